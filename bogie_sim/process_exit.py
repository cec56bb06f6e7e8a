"""A process's exit without the garbage collector's last passes over its heap.

A ``reproduce`` worker that loaded matplotlib, numba, SciPy, pydantic and
MuJoCo holds about a million Python objects. While the interpreter shuts
down it collects them again and again (about 0.5 s of a worker's exit,
measured, on a path the suite waits on), freeing nothing the system would
not take back at once.
"""

from __future__ import annotations

import atexit
import gc

__all__ = ["skip_final_collection"]

_registered = False


def skip_final_collection() -> None:
    """At interpreter exit, after the other exit handlers, freeze the heap (``gc.freeze``): the shutdown's
    collections then skip it. Cheap to call again; nothing changes before the exit.

    Objects are still freed by reference counting as the modules are torn
    down; only cyclic garbage left at exit is not collected, as Python
    already does not promise. The exit handlers (files flushed, renderers
    freed) have run by then: this one is registered first, so it runs last.
    """
    global _registered
    if not _registered:
        atexit.register(gc.freeze)
        _registered = True
