"""Milliseconds per stage, for ``Detection.timings_ms``."""

from __future__ import annotations

import time

__all__ = ["StageTimer"]


class StageTimer:
    """Accumulates wall milliseconds per stage name; ``lap(name)`` closes the stage that just ran."""

    def __init__(self):
        self.ms: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.ms[name] = self.ms.get(name, 0.0) + (now - self._t) * 1000.0
        self._t = now
