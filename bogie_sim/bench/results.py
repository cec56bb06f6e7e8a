"""The benchmark file: issue 14's figures, each with its goal, parts and ratio, kept to compare later changes with.

``bogie-sim bench --startup`` and ``--throughput`` each rewrite their own
section of one JSON file (``bench/results.json`` by default) and leave the
other's. Each section records when and on what it was measured: the
version and commit, the CPU count and the load average before and after,
since a shared machine's figures are only comparable through their ratios.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

__all__ = ["DEFAULT_PATH", "record_section", "machine", "load_1min", "Runs"]

DEFAULT_PATH = Path("bench") / "results.json"


def machine() -> dict:
    """CPU count and the 1-minute load average now."""
    return {"cpus": os.cpu_count(), "load_1min": load_1min()}


def load_1min() -> float:
    """The 1-minute load average now (how many processes wanted the CPUs)."""
    return round(os.getloadavg()[0], 2)


class Runs:
    """Wall and CPU seconds of repeated runs of one figure, with the load average before and after them.

    ``add(wall, cpu)`` per run; :meth:`summary` gives their medians and the
    load, the fields every figure of the benchmark file carries, so that a
    reader can tell a slow machine from slow code: on a loaded machine the
    wall time grows with the load, the CPU seconds far less.
    """

    def __init__(self) -> None:
        self.walls: list[float] = []
        self.cpus: list[float] = []
        self.load_before = load_1min()

    def add(self, wall: float, cpu: float) -> None:
        self.walls.append(float(wall))
        self.cpus.append(float(cpu))

    def summary(self, scale: float = 1.0) -> dict:
        """Medians (times ``scale``, e.g. per image), the number of runs and the load around them."""
        import statistics

        return {"value": statistics.median(self.walls) * scale, "wall_s": statistics.median(self.walls) * scale,
                "cpu_s": statistics.median(self.cpus) * scale, "runs": len(self.walls),
                "load_1min": [self.load_before, load_1min()]}


def record_section(path: str | Path, section: str, figures: dict, before: dict, repeats: int) -> Path:
    """Write ``figures`` as ``section`` of the JSON file at ``path`` (atomically), keeping its other sections."""
    from bogie_sim.files import write_json_atomic
    from bogie_sim.provenance import provenance

    path = Path(path)
    data = {}
    if path.is_file():
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            data = {}  # a file this command cannot read is replaced, not merged
    data[section] = {"figures": figures, "repeats": repeats, "statistic": "median",
                     "measured": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                     "machine_before": before, "machine_after": machine(), "provenance": provenance()}
    return write_json_atomic(path, data)
