"""A detection's freed maps stay in the process: the next frame does not fault its pages in again.

glibc hands a freed block of a megabyte or more back to the system, and the
next allocation of it is zeroed and faulted in page by page: on the frames of
the 1280x960 judging set a third of the valley filter's time. After
:func:`pipeline.memory.keep_freed_memory` (which :func:`pipeline.detect`
calls once), maps allocated, written and freed frame after frame cost page
faults on the first only. Each case runs in a fresh interpreter: the setting
is per process, and this one has detected already.
"""

import os
import subprocess
import sys

import pytest

# 20 frames of four 4 MB maps, each written whole and freed: the minor page faults they cost (ru_minflt).
_FRAMES = """
import resource, sys
import numpy as np
import pipeline.memory
applied = pipeline.memory.keep_freed_memory() if sys.argv[1] == "keep" else False
def frame():
    maps = [np.empty((1024, 1024), np.float32) for _ in range(4)]
    for m in maps:
        m[...] = 1.0
frame()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(20):
    frame()
print(applied, resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""
PAGES_PER_FRAME = 4 * 1024 * 1024 * 4 // 4096  # four 4 MB maps in 4 kB pages


def _faults(mode: str, **env) -> tuple[bool, int]:
    out = subprocess.run([sys.executable, "-c", _FRAMES, mode], capture_output=True, text=True, check=True,
                         env={**os.environ, **env}).stdout.split()
    return out[0] == "True", int(out[1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's allocator")
def test_freed_maps_are_not_faulted_in_again_frame_after_frame():
    applied, kept = _faults("keep")
    if not applied:
        pytest.skip("not glibc: the allocator is left as it is")
    _, default = _faults("default")
    # Kept, the 20 frames reuse the first frame's pages: next to none of the 20 x 4096 written fault.
    assert kept <= 0.02 * 20 * PAGES_PER_FRAME
    # glibc's default hands them back and faults them in again every frame (fewer faults where
    # transparent huge pages back some of them, but many times the kept count).
    assert default >= 10 * max(kept, 100)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's allocator")
def test_the_environment_leaves_the_allocator_alone():
    applied, faults = _faults("keep", PIPELINE_KEEP_FREED_MEMORY="0")
    assert applied is False
    _, kept = _faults("keep")
    assert faults >= 10 * max(kept, 100)


def test_the_first_detection_keeps_freed_memory_and_importing_does_not():
    code = ("import numpy as np, pipeline, pipeline.memory as m\n"
            "before = m._applied\n"
            "pipeline.detect(np.full((64, 64, 3), 128, np.uint8))\n"
            "print(before, m._applied is not None)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["None", "True"]
