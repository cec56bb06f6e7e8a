"""A table and gantry large enough for the workpiece: scale ``models/table.xml`` and ``gantry.xml`` in the spec.

The models hold a 1.2 m x 0.9 m table and a gantry that travels over it
(docs: the models' own comments). A long seam (up to 2 m, welded from a scan)
does not fit: :func:`fit_workspace` grows the table top, its legs, the
gantry's rails, posts, bridge and the travel of its axes in the composed
``MjSpec`` so that the workpiece and the hand-eye camera's reach around it
lie inside, and leaves every scene that already fits untouched (the same
bytes as before for every existing experiment). Masses and servo gains stay:
the bridge's rated mass is what the gains were tuned for (a longer real
bridge would be stiffened to the same moving mass, which is what the
testbed models).
"""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["fit_workspace", "WORKSPACE_MARGIN_M"]

# Table beyond the workpiece on every side: the hand-eye camera's view around
# a seam end (scene.HAND_EYE_REACH_M) plus its offset from the torch.
WORKSPACE_MARGIN_M = 0.3
# Gantry frame outside the table top (models/gantry.xml: rails 0.1 m beyond
# the table's x edges, running 0.11 m past its y edges).
RAIL_OUTSIDE_X_M = 0.1
RAIL_PAST_Y_M = 0.11
POST_INSIDE_RAIL_END_M = 0.03
LEG_INSET_M = 0.05


def _half_sizes(spec: mujoco.MjSpec) -> tuple[float, float]:
    sx, sy, _ = spec.geom("table_top").size
    return float(sx), float(sy)


def fit_workspace(spec: mujoco.MjSpec, extent_m: tuple[float, float, float, float],
                  margin_m: float = WORKSPACE_MARGIN_M) -> bool:
    """Grow the table (and a gantry over it) to hold ``extent_m`` with ``margin_m`` around it.

    Parameters
    ----------
    spec : mujoco.MjSpec
        The composed scene (``models/scene.xml`` or ``scene_arm.xml``), before compiling.
    extent_m : (xmin, ymin, xmax, ymax)
        The workpiece's extent on the table, metres.
    margin_m : float
        Table needed beyond it on each side.

    Returns
    -------
    bool
        Whether anything changed.

    Raises
    ------
    ValueError
        When the scene's robot is the arm, whose reach is its links' (the
        message says to use the gantry), or a model lacks the table's geoms.
    """
    if spec.geom("table_top") is None or spec.geom("table_slab") is None:
        raise ValueError("the scene model needs the geoms 'table_top' and 'table_slab' of models/table.xml")
    old_x, old_y = _half_sizes(spec)
    xmin, ymin, xmax, ymax = extent_m
    need_x = max(abs(xmin), abs(xmax)) + margin_m
    need_y = max(abs(ymin), abs(ymax)) + margin_m
    if need_x <= old_x and need_y <= old_y:
        return False
    if spec.body("gantry_base") is None:
        raise ValueError(f"the workpiece spans {1000 * (xmax - xmin):.0f} x {1000 * (ymax - ymin):.0f} mm, beyond "
                         "the table; only robot.model = 'gantry' scales with it (set robot.model = \"gantry\")")
    sx, sy = max(old_x, need_x), max(old_y, need_y)
    for name in ("table_top", "table_slab", "table_surface"):
        geom = spec.geom(name)
        if geom is not None:
            geom.size = [sx, sy, geom.size[2]]
    for geom in spec.geoms:
        if geom.name.startswith("table_leg_"):
            geom.pos = [np.sign(geom.pos[0]) * (sx - LEG_INSET_M), np.sign(geom.pos[1]) * (sy - LEG_INSET_M),
                        geom.pos[2]]
    rail_x = sx + RAIL_OUTSIDE_X_M
    for geom in spec.geoms:
        name = geom.name
        if name.startswith("rail_"):
            geom.pos = [np.sign(geom.pos[0]) * rail_x, geom.pos[1], geom.pos[2]]
            geom.size = [geom.size[0], sy + RAIL_PAST_Y_M, geom.size[2]]
        elif name.startswith("post_"):
            geom.pos = [np.sign(geom.pos[0]) * rail_x,
                        np.sign(geom.pos[1]) * (sy + RAIL_PAST_Y_M - POST_INSIDE_RAIL_END_M), geom.pos[2]]
        elif name.startswith("bridge_shoe_") or name == "y_motor_housing":
            geom.pos = [np.sign(geom.pos[0]) * rail_x, geom.pos[1], geom.pos[2]]
        elif name == "bridge_beam":
            geom.size = [rail_x + 0.04, geom.size[1], geom.size[2]]
    # The torch travels over the whole top (the carriage's x, the bridge's y, and their motor sides).
    for name, half in (("x", sx), ("x_motor", sx), ("y", sy + 0.05), ("y_motor", sy + 0.05)):
        joint = spec.joint(name)
        if joint is not None:
            lo, hi = joint.range
            joint.range = [min(lo, -half), max(hi, half)]
    return True
