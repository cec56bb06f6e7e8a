"""The C extension ``pipeline._native`` (the robust detector's kernels); everything else is in pyproject.toml."""

import numpy
from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "pipeline._native",
            ["pipeline/_native.c"],
            include_dirs=[numpy.get_include()],
            # No fast-math and no fused multiply-adds: the same bits on every machine and build.
            extra_compile_args=["-O3", "-ffp-contract=off"],
        )
    ],
)
