"""The C extensions ``pipeline._native`` (the robust detector's kernels) and ``bogie_sim.world._raster`` (the
renderer's height-field marches); everything else is in pyproject.toml."""

import numpy
from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "pipeline._native",
            ["pipeline/_native.c"],
            include_dirs=[numpy.get_include()],
            # No fast-math and no fused multiply-adds: the same bits on every machine and build. No errno
            # from sqrt and no trapping comparisons (the values are the same): then the valley filter's
            # row loop vectorises.
            extra_compile_args=["-O3", "-ffp-contract=off", "-fno-math-errno", "-fno-trapping-math"],
        ),
        Extension(
            "bogie_sim.world._raster",
            ["bogie_sim/world/_raster.c"],
            include_dirs=[numpy.get_include()],
            # The same bits as the numba kernels it replaces: no fast-math, no fused multiply-adds.
            extra_compile_args=["-O3", "-ffp-contract=off"],
        ),
    ],
)
