"""The detector's freed maps kept in the process (glibc's allocator), not handed back to the system.

A detection allocates and frees maps of a megabyte or more by the dozen: the
valley filter's response, normal and scale maps, the profiles across every
candidate. glibc serves blocks that large with ``mmap`` (or trims them off the
heap's top once freed) and gives them back to the system when they are freed,
so every frame faults its maps in again page by page, and the system zeroes
each page first. Measured on 1280x960 frames on one core (a virtual machine,
where a page fault is dear): a third of the valley filter's time, 102 -> 97 ms
median and 288 -> 259 ms worst over the 40 judging frames.

:func:`keep_freed_memory` raises the two thresholds (``mallopt``): blocks up to
``mmap_threshold`` come from the heap, and up to ``trim_threshold`` of free
heap is kept for the next frame. It is called once, on the first
:func:`pipeline.detect`; a process that never detects is left as it was. The
cost is memory the process keeps after a detection (at most the thresholds'
worth beyond what it uses). ``PIPELINE_KEEP_FREED_MEMORY=0`` in the
environment leaves the allocator alone, and so does any allocator but glibc's.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os

__all__ = ["keep_freed_memory"]

# mallopt's parameter numbers (glibc's malloc.h).
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
# glibc's own ceiling for the mmap threshold on 64-bit systems (DEFAULT_MMAP_THRESHOLD_MAX): a
# full-resolution float64 map of a 4000x3000 photograph (96 MB) is still mmapped.
MMAP_THRESHOLD = 32 << 20
TRIM_THRESHOLD = 256 << 20

_applied: bool | None = None


def keep_freed_memory(mmap_threshold: int = MMAP_THRESHOLD, trim_threshold: int = TRIM_THRESHOLD) -> bool:
    """Keep freed blocks up to ``mmap_threshold`` bytes, and ``trim_threshold`` bytes of free heap, in the process.

    Once per process (later calls return the first one's answer). Returns
    whether glibc took both settings: False with ``PIPELINE_KEEP_FREED_MEMORY=0``
    and on any other C library (musl, macOS, Windows), where nothing is changed.
    """
    global _applied
    if _applied is not None:
        return _applied
    _applied = False
    if os.environ.get("PIPELINE_KEEP_FREED_MEMORY", "1").strip() == "0":
        return _applied
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
        # gnu_get_libc_version exists only in glibc: mallopt's numbers mean other things elsewhere.
        libc.gnu_get_libc_version
    except (OSError, AttributeError):
        return _applied
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    # The mmap threshold first: setting either turns off glibc's adjusting of both, and a trim
    # threshold alone would leave every large block mmapped (measured: slower than the default).
    _applied = bool(mallopt(_M_MMAP_THRESHOLD, int(mmap_threshold))) and bool(mallopt(_M_TRIM_THRESHOLD, int(trim_threshold)))
    return _applied
