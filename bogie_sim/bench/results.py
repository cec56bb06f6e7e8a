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

__all__ = ["DEFAULT_PATH", "record_section", "machine"]

DEFAULT_PATH = Path("bench") / "results.json"


def machine() -> dict:
    """CPU count and the 1-minute load average now."""
    return {"cpus": os.cpu_count(), "load_1min": round(os.getloadavg()[0], 2)}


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
