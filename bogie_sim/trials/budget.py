"""What a command will cost, estimated before it starts, and the budget it must stay within.

Every setting of an experiment is allowed on its own, but some combinations
exhaust a machine: an 8192x8192 render (about 8 GB and over a minute), a
0.06 mm texel over the whole table (hundreds of millions of texels), a travel
speed of 0.11 mm/s along a 1.5 m seam (hours of simulated physics), a random
sweep of a million samples. The CLI asks this module first and refuses,
naming the estimate and the setting to change, when a figure is above its
budget; ``--over-budget`` runs it anyway.

The budget (docs/guard.md):

- one trial: at most ``TRIAL_MEMORY_BYTES`` (4 GiB) and ``TRIAL_SECONDS``
  (10 minutes);
- one command (a run, the paper suite, a sweep on its workers): at most
  ``COMMAND_SECONDS`` (24 hours).

The estimates are linear models whose coefficients come from the timings of
``bogie-sim bench --testbed`` (README "Speed": 1280x960 renders in 0.51 s,
detects in 0.15 s; physics at 1 kHz runs about 9 us per step) and from
``tracemalloc`` peaks of the texture generator (about 56 bytes per texel);
they are meant to be right within a factor of two, which is enough to tell a
10-second trial from a 10-hour one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pipeline.units import MM

__all__ = ["BudgetError", "Estimate", "estimate_experiment", "estimate_suite", "estimate_sweep",
           "TRIAL_MEMORY_BYTES", "TRIAL_SECONDS", "COMMAND_SECONDS"]

GIB = 1024**3
TRIAL_MEMORY_BYTES = 4 * GIB
TRIAL_SECONDS = 600.0
COMMAND_SECONDS = 24 * 3600.0

# Cost coefficients (see the module docstring for where they come from).
SECONDS_PER_PIXEL = 0.6e-6  # render, sensor effects, contrast and detection of one camera pixel
BYTES_PER_PIXEL = 120  # GL buffers, depth, labels, float sensor effects, stage images
SECONDS_PER_TEXEL = 1.0e-6
BYTES_PER_TEXEL = 60
SECONDS_PER_PHYSICS_STEP = 10e-6
BYTES_PER_TRACE_SAMPLE = 64  # t, commanded and actual x y, phase, welding
BASE_SECONDS = 0.3  # scene compile, planning, metrics
BASE_BYTES = 400 * 1024**2  # the interpreter with numpy, OpenCV, MuJoCo and a GL context
WORKER_START_SECONDS = 5.0
# models/table.xml: the table top is 1200 x 900 mm; no texture is larger.
TABLE_MM = (1200.0, 900.0)
TEXTURE_MARGIN_MM = 30.0
HAND_EYE_REACH_MM = 200.0
# Approach from the parking pose and back, and the dwells: a table's diagonal each way.
TRAVEL_OUTSIDE_WELD_MM = 2 * math.hypot(*TABLE_MM)
DWELL_S = 2.0
# A scan's view ([scan]): shading, shadows and occlusion of a long scene cost more than its
# pixels: 6 to 20 s (mean 12 s) per 640x480 view of the 1.5 m example on a shared 2-core machine.
SECONDS_PER_SCAN_VIEW = 8.0
# The hand-eye view's footprint along the seam: 50 deg vertical field of view from 190 mm
# above the plates (models/gantry.xml), per image row of the default 480.
HAND_EYE_HEIGHT_MM = 190.0
# Points of a sweep whose cost is estimated one by one; more are scaled from them.
SWEEP_SAMPLE_POINTS = 200


class BudgetError(ValueError):
    """A command's estimated cost is above the budget; the message names the estimate and the setting."""


@dataclass
class Estimate:
    """Estimated cost of one trial or one command.

    Attributes
    ----------
    seconds : float
        Wall time of the whole command (trials divided over the workers).
    trial_seconds, trial_bytes : float
        The most expensive trial's time and peak memory.
    drivers : list of (str, str)
        ``(setting, why)`` for what makes the cost large, most expensive first.
    over : list of str
        Which budgets are exceeded, each with its figure; empty when within budget.
    """

    seconds: float
    trial_seconds: float
    trial_bytes: float
    drivers: list = field(default_factory=list)
    trials: int = 1
    source: str = ""

    @property
    def over(self) -> list[str]:
        over = []
        if self.trial_bytes > TRIAL_MEMORY_BYTES:
            over.append(f"one trial needs about {self.trial_bytes / GIB:.1f} GiB of memory "
                        f"(budget {TRIAL_MEMORY_BYTES / GIB:.0f} GiB)")
        if self.trial_seconds > TRIAL_SECONDS:
            over.append(f"one trial takes about {_duration(self.trial_seconds)} "
                        f"(budget {_duration(TRIAL_SECONDS)})")
        if self.seconds > COMMAND_SECONDS:
            over.append(f"{self.trials} trials take about {_duration(self.seconds)} "
                        f"(budget {_duration(COMMAND_SECONDS)})")
        return over

    def summary(self) -> str:
        """One line: trials, time, peak memory of a trial, and whether it is within budget."""
        prefix = f"{self.source}: " if self.source else ""
        within = "over budget: " + ", ".join(self.over) if self.over else "within budget"
        return (f"{prefix}{self.trials} trial(s), about {_duration(self.seconds)} "
                f"(the longest trial {_duration(self.trial_seconds)}, {self.trial_bytes / GIB:.2f} GiB); {within}")

    def refusal(self) -> str:
        """One line: what is over budget, the setting to change, and how to run it anyway."""
        prefix = f"{self.source}: " if self.source else ""
        fix = "; ".join(f"change {setting} ({why})" for setting, why in self.drivers)
        return (f"{prefix}over budget: {', '.join(self.over)}; {fix or 'make the run smaller'}; "
                f"or run it anyway with --over-budget (see docs/guard.md)")


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 2 * 3600:
        return f"{seconds / 60:.0f} min"
    if seconds < 3 * 86400:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.0f} days"


def _texture_area_mm2(config) -> float:
    """Upper bound of the textured area: the fixed camera's view plus the workpiece and its margins."""
    cam, wp = config.camera, config.workpiece
    tilt = math.radians(cam.tilt_deg)
    # A tilted view stretches its far side: 1 / cos^2 is generous up to the 60 deg allowed.
    view_v = 2.0 * cam.height_mm * math.tan(math.radians(cam.fovy_deg) / 2.0) / max(math.cos(tilt) ** 2, 0.05)
    view_u = view_v * cam.width / cam.height
    # A long seam grows the table with it (bogie_sim.world.workspace).
    table = (max(TABLE_MM[0], wp.length_mm + 600.0), TABLE_MM[1])
    view = min(view_u, table[0]) * min(view_v, table[1])
    reach = TEXTURE_MARGIN_MM + (HAND_EYE_REACH_MM if config.hand_eye.enabled else 0.0)
    sag_mm = abs(wp.curvature_per_m) * (wp.length_mm * MM) ** 2 / 8.0 / MM
    across = wp.core_width_mm + wp.platband_width_mm + sag_mm
    piece = min(wp.length_mm + 2 * reach, table[0]) * min(across + 2 * reach, table[1])
    # Plates have their own textures on top of the table's.
    plates = wp.length_mm * (wp.core_width_mm + wp.platband_width_mm) * 1.3
    return min(view + piece, table[0] * table[1]) + plates


def scan_views(config) -> int:
    """About how many views a scan of the experiment's seam takes (0 without ``[scan]``)."""
    scan, eye = config.scan, config.hand_eye
    if not scan.enabled:
        return 0
    footprint = 2.0 * HAND_EYE_HEIGHT_MM * math.tan(math.radians(eye.fovy_deg) / 2.0)
    spacing = scan.view_spacing_mm or footprint * (1.0 - scan.overlap)
    return int(math.ceil((config.workpiece.length_mm * 1.05 + 2 * scan.end_margin_mm) / max(spacing, 1.0))) + 1


def _trial_cost(config, physics: bool = True) -> tuple[float, float, list]:
    """``(seconds, peak bytes, drivers)`` of one trial of ``config``."""
    cam = config.camera
    pixels = cam.width * cam.height
    other_pixels = config.hand_eye.width * config.hand_eye.height if config.hand_eye.enabled else 0
    views = scan_views(config)
    texels = _texture_area_mm2(config) / config.surface.texel_mm**2
    robot = config.robot
    physics = physics and config.workpiece.kind == "joint"  # a seam-free scene welds nothing
    seam_mm = config.workpiece.length_mm * 1.2
    simulated_s = (seam_mm / robot.travel_speed_mm_s + TRAVEL_OUTSIDE_WELD_MM / robot.approach_speed_mm_s
                   + DWELL_S) if physics else 0.0
    step_s = min(1e-3, 1.0 / robot.record_hz)
    steps = simulated_s / step_s
    samples = simulated_s * robot.record_hz
    costs = {
        "pixels": ((pixels + other_pixels) * SECONDS_PER_PIXEL, (pixels + other_pixels) * BYTES_PER_PIXEL),
        "texels": (texels * SECONDS_PER_TEXEL, texels * BYTES_PER_TEXEL),
        "physics": (steps * SECONDS_PER_PHYSICS_STEP, samples * BYTES_PER_TRACE_SAMPLE),
        "scan": (views * (other_pixels * SECONDS_PER_PIXEL + SECONDS_PER_SCAN_VIEW),
                 other_pixels * BYTES_PER_PIXEL if views else 0.0),
    }
    seconds = BASE_SECONDS + sum(t for t, _ in costs.values())
    peak = BASE_BYTES + max(b for _, b in costs.values())
    why = {
        "pixels": ("camera.width and camera.height to fewer pixels" + (" (or hand_eye.width, hand_eye.height)" if other_pixels else ""),
                   f"{cam.width}x{cam.height} px"),
        "texels": ("surface.texel_mm to a larger size", f"{texels / 1e6:.0f} M texels at {config.surface.texel_mm} mm"),
        "physics": ("robot.travel_speed_mm_s to a higher or robot.record_hz to a lower value",
                    f"{simulated_s / 60:.0f} min of simulated welding, {samples / 1e6:.1f} M trace samples"),
        "scan": ("scan.overlap to a lower value (or hand_eye.width and hand_eye.height)", f"{views} hand-eye views"),
    }
    def share(k):  # of the budget this part alone takes
        return max(costs[k][0] / TRIAL_SECONDS, costs[k][1] / TRIAL_MEMORY_BYTES)

    ranked = sorted(costs, key=share, reverse=True)
    # Name what matters: the largest part, and any other that alone takes a quarter of the budget.
    return seconds, peak, [why[k] for i, k in enumerate(ranked) if i == 0 or share(k) > 0.25]


def estimate_experiment(config, physics: bool = True, source: str = "") -> Estimate:
    """Cost of one trial (``physics=False``: a render only)."""
    seconds, peak, drivers = _trial_cost(config, physics)
    return Estimate(seconds=seconds, trial_seconds=seconds, trial_bytes=peak, drivers=drivers,
                    source=source or config.name)


def estimate_suite(configs: list, runs_per_config: int = 1, source: str = "") -> Estimate:
    """Cost of running every config in order, ``runs_per_config`` times (one per method)."""
    costs = [_trial_cost(c) for c in configs]
    worst = max(costs, key=lambda c: (c[0], c[1]))
    total = sum(c[0] for c in costs) * runs_per_config
    return Estimate(seconds=total, trial_seconds=max(c[0] for c in costs), trial_bytes=max(c[1] for c in costs),
                    drivers=worst[2], trials=len(configs) * runs_per_config, source=source)


def _sweep_points(sweep) -> tuple[int, list[dict]]:
    """``(number of points, a spread of at most SWEEP_SAMPLE_POINTS of them)``, without expanding the sweep."""
    import numpy as np

    if sweep.mode == "grid":
        grids = [a.grid() for a in sweep.axes]
        count = math.prod(len(g) for g in grids)
        picks = sorted({int(i) for i in np.linspace(0, count - 1, min(count, SWEEP_SAMPLE_POINTS))})
        points = []
        for index in picks:
            point = {}
            for axis, grid in zip(reversed(sweep.axes), reversed(grids)):  # itertools.product order
                index, digit = divmod(index, len(grid))
                point[axis.field] = grid[digit]
            points.append(point)
        return count, points
    # The same draws as sweep.expand, for the first points.
    rng = np.random.default_rng(np.random.SeedSequence([sweep.seed_start, 0x5EE9]))
    points = [{a.field: a.sample(rng) for a in sweep.axes} for _ in range(min(sweep.samples, SWEEP_SAMPLE_POINTS))]
    return sweep.samples, points


def estimate_sweep(sweep, base, workers: int = 2, source: str = "sweep") -> Estimate:
    """Cost of a whole sweep on ``workers`` processes, from a spread of its points.

    Points that do not validate are left out here: ``expand`` reports them.
    Finished trials of a resumed sweep are counted too (a bound, not a debt).
    """
    from bogie_sim.config import ConfigError, with_overrides

    count, points = _sweep_points(sweep)
    costs = []
    for point in points:
        try:
            costs.append(_trial_cost(with_overrides(base, point)))
        except ConfigError:
            continue
    if not costs:
        costs = [_trial_cost(base)]
    runs = sweep.seeds * len(sweep.methods or [base.pipeline.detector.method])
    trials = count * runs
    mean_s = sum(c[0] for c in costs) / len(costs)
    worst = max(costs, key=lambda c: (c[0], c[1]))
    seconds = trials * mean_s / max(workers, 1) + WORKER_START_SECONDS
    drivers = list(worst[2])
    if seconds > COMMAND_SECONDS:
        drivers.insert(0, ("'samples', 'seeds', axis 'steps' or 'methods' in the sweep file to fewer, or --workers to more",
                           f"{trials} trials"))
    return Estimate(seconds=seconds, trial_seconds=worst[0], trial_bytes=max(c[1] for c in costs),
                    drivers=drivers, trials=trials, source=source)
