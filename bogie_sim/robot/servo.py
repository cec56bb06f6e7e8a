"""Trajectory timing, servo control and execution of a weld path in MuJoCo physics.

``execute(model, path, config, rng) -> Trace`` (docs/contracts.md) runs the
planned weld with the robot of ``models/gantry.xml`` or ``models/arm.xml``:

1. **Motion.** From the robot's parking pose (the model's ``home`` keyframe) a
   point-to-point *approach* in joint space to the path's first waypoint; a
   settle dwell; the *weld* along the waypoints at the path's travel speed (or
   each waypoint's own, ``path.speed_mm_s``); a
   dwell at the end; a *retract* back home. Every move starts and ends at rest
   with a trapezoidal speed profile limited by ``max_accel_mm_s2``; along the
   weld, corners are slowed so that the centripetal acceleration ``v^2 kappa``
   stays within the same limit (at 8 mm/s that binds only below a 0.3 mm
   radius, i.e. on kinks of a noisy detection). Only weld samples between two
   waypoints flagged ``welding`` are welding; approach, dwells, lead-in,
   lead-out and retract are not (the end dwell keeps the arc on when the last
   waypoint is welding: crater fill).
2. **Servo.** Each joint is a PD position loop at 1 kHz on the *motor* side of
   a transmission with play (see the model files):
   ``tau = kp (q_ref - q_enc) - kv qdot_motor`` with ``q_enc`` the encoder's
   quantised motor position. It is implemented with MuJoCo's position
   actuator, whose force is ``kp (ctrl - q) - kv qdot``: setting
   ``ctrl = q_ref + (q - q_enc)`` gives the law above, and MuJoCo's
   ``implicitfast`` integrator then treats the ``kv`` damping implicitly, so
   the stiff gains are stable at a 1 ms step. The approach and the retract,
   which no metric reads, are stepped at up to the record period
   (:func:`transit_stride`): a third fewer steps for a weld of the paper's
   length, the weld itself unchanged to a few micrometres. A drive train
   without play, friction or encoder (the default robot) is a linear loop:
   its weld is stepped at up to the record period as well
   (:func:`weld_stride`, within :func:`weld_step_error_mm`, 0.04 mm for the
   gantry, measured under a micrometre on the paper's tests). The damping acts on the true
   motor velocity (a tachometer / high-resolution velocity observer), not on
   a differentiated quantised position.
   ``kv = 2 damping_ratio sqrt(kp m_eff)``, ``m_eff`` the inertia the motor
   moves once the play is taken up, from MuJoCo's mass matrix (for the arm the
   largest along the path, so no part of it is less damped than asked).
3. **Imperfections** (RobotConfig):

   - ``base_offset_mm``: the robot's root body (the tree holding
     ``torch_tip``) is translated in the physics model while the controller
     keeps the nominal kinematics it computed the joint targets with, so the
     whole torch path is the commanded one shifted by the offset (for the
     arm as for the gantry: the translation moves the shoulder, the joint
     angles stay the same);
   - ``encoder_resolution_mm``: the motor encoder's count, with a random zero
     phase per axis; for the arm converted to an angle through the joint's
     lever arm (shoulder: distance to the tip mid-path; elbow: forearm length);
   - ``friction``: Coulomb friction of the guides / joint bearings as the load
     joint's ``frictionloss`` (N for the gantry, N m for the arm);
   - ``backlash_mm``: the dead band of the transmission, the range of the
     ``*_backlash`` tendon (load minus motor): inside it the motor moves
     without moving the load, at its ends the drive pushes (the load starts at
     a random place in the band; for the arm the band is an angle, through
     the same lever arms as the encoder). The encoder is on the motor, as on
     a semi-closed-loop drive, so the controller does not see the play.

A PD servo without feed-forward lags a ramp: at constant speed ``v`` the
motor's force balance ``kp e = kv v`` gives the steady-state following error
``e = v kv / kp`` along each axis (0.27 mm on x and 0.58 mm on y for the
gantry at 8 mm/s with the default gains; :func:`following_error_mm`), plus
``F_friction / kp`` with friction. ``velocity_feedforward=True`` adds
``kv / kp * qdot_ref`` to the command and removes that lag.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field
from typing import Literal

import mujoco
import numpy as np

from bogie_sim.config import RobotConfig
from bogie_sim.robot.kinematics import (
    ArmKinematics,
    GantryKinematics,
    UnreachableError,
    kinematics_from_model,
)
from pipeline.units import MM

__all__ = [
    "Trace",
    "Motion",
    "UnreachableError",
    "execute",
    "plan_motion",
    "time_polyline",
    "servo_setup",
    "following_error_mm",
    "home_joints",
    "SERVO_PERIOD_S",
    "SETTLE_S",
    "weld_stride",
    "weld_step_error_mm",
]

# Servo rate of an industrial drive's position loop (1 kHz) and the physics
# step: one control update per step, so the controller sees every step.
SERVO_PERIOD_S = 1e-3
# Dwell at the seam start (arc strike while the servo settles from the
# approach: a critically damped axis settles in ~5/omega_n = 0.2 s) and at
# the end (crater fill, and the servo catches up its lag before retracting).
SETTLE_S = 0.3
# Arc-length grid of the speed profile: fine against the shortest ramp
# (8 mm/s at 200 mm/s^2 accelerates over 0.16 mm).
PROFILE_STEP_M = 0.02 * MM
# Samples of a point-to-point joint move, to measure its tip path.
JOINT_MOVE_SAMPLES = 256
# The approach and the retract are stepped coarser than the weld, at up to
# the record period: no metric reads them, only the state they leave at the
# settle dwell, which damps any difference (see :func:`transit_stride`). The
# largest ``omega_n dt`` of that coarse step: semi-implicit Euler with the
# damping implicit is stable below 2, and at 0.5 the servo's response to a
# ramp is still within a few per cent of the continuous one.
TRANSIT_OMEGA_DT = 0.5
# The weld of a stiff, frictionless drive train (no play, friction or encoder) is stepped coarser than the
# servo's 1 kHz too, at up to the record period: the largest ``omega_n dt`` of that step (see
# :func:`weld_stride`). A linear servo's ramp lag is exact at any step (``kp e = kv v`` holds between the
# steps of semi-implicit Euler as in continuous time), and its transients differ by at most
# ``a_max dt / omega_n`` (:func:`weld_step_error_mm`): 0.04 mm at 5 ms for the paper's gantry.
WELD_OMEGA_DT = 0.3
# Without an encoder the servo's command does not depend on the state: it is stepped by
# ``mujoco.rollout`` (C) instead of a Python loop of ``mj_step`` (a third of the loop's time).
OPEN_LOOP_ROLLOUT = True

APPROACH, SETTLE, WELD, RETRACT = 0, 1, 2, 3


@dataclass
class Trace:
    """The torch in physics, sampled at ``>= RobotConfig.record_hz``.

    Attributes
    ----------
    t : ndarray, shape (N,), float64
        Seconds from the start of the approach.
    commanded_mm : ndarray, shape (N, 2), float64
        World ``(x, y)`` the controller commands (nominal kinematics of the
        reference), mm.
    actual_mm : ndarray, shape (N, 2), float64
        World ``(x, y)`` of the ``torch_tip`` site in physics, mm.
    welding : ndarray, shape (N,), bool
        Arc on: the weld move between two ``welding`` waypoints (and the end
        dwell after a welding last waypoint).
    phase : ndarray, shape (N,), int8
        0 approach, 1 dwell, 2 weld, 3 retract. Extension of the contract.
    info : dict
        Servo gains, step counts, wall time. Extension of the contract.
    """

    t: np.ndarray
    commanded_mm: np.ndarray
    actual_mm: np.ndarray
    welding: np.ndarray
    phase: np.ndarray | None = None
    info: dict = field(default_factory=dict)


@dataclass
class Motion:
    """The joint reference at the servo rate, before physics.

    Attributes
    ----------
    t : ndarray, shape (M,)
        Servo ticks, seconds (``k * dt``).
    q : ndarray, shape (M, 2)
        Joint reference (m for the gantry, rad for the arm).
    qdot : ndarray, shape (M, 2)
        Its time derivative (for velocity feed-forward).
    xy : ndarray, shape (M, 2)
        World tip position of the reference through the nominal kinematics, m.
    welding : ndarray, shape (M,), bool
    phase : ndarray, shape (M,), int8
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    xy: np.ndarray
    welding: np.ndarray
    phase: np.ndarray


# ------------------------------------------------------------------ timing
def _speed_profile(length: float, speed: float, accel: float, corner_s=None, corner_v=None):
    """Rest-to-rest speed on a uniform arc-length grid.

    ``v^2`` may grow by at most ``2 a ds`` per grid step forwards and
    backwards (a forward and a backward pass, both as running minima, so no
    Python loop over the grid), and never exceeds ``speed^2`` or a corner's
    ``corner_v^2``. Between grid nodes the acceleration is constant.
    """
    count = max(2, int(math.ceil(length / PROFILE_STEP_M)) + 1)
    s = np.linspace(0.0, length, count)
    # A callable gives each grid node its own cruise speed (a program whose speed varies along the weld).
    limit = speed(s) ** 2 if callable(speed) else np.full(count, speed * speed)
    if corner_s is not None and len(corner_s):
        nodes = np.clip(np.rint(corner_s / (length / (count - 1))).astype(int), 0, count - 1)
        np.minimum.at(limit, nodes, corner_v * corner_v)
    limit[0] = limit[-1] = 0.0
    ramp = 2.0 * accel * s
    forward = ramp + np.minimum.accumulate(limit - ramp)
    backward = np.minimum.accumulate((forward + ramp)[::-1])[::-1] - ramp
    return s, np.sqrt(np.maximum(backward, 0.0))


def time_polyline(points_m, speed: float, accel: float, dt: float, corner_limit: bool = True):
    """Arc length along a polyline at servo ticks, rest to rest.

    Parameters
    ----------
    points_m : ndarray, shape (N, 2)
        Vertices, metres, in travel order (consecutive duplicates allowed).
    speed : float or ndarray, shape (N,)
        Cruise speed, m/s; per vertex, the speed of the segment arriving at
        it (``speed[0]`` unused): each segment is no faster than its own, and
        the profile slows down ahead of a slower one.
    accel : float
        Acceleration limit, m/s^2: along the path at start and end, and
        centripetal at corners (``v <= sqrt(accel / kappa)``, ``kappa`` the
        turning angle over the mean of the adjacent segment lengths).
    dt : float
        Sampling period, s.
    corner_limit : bool
        Apply the curvature limit (off for straight point-to-point moves).

    Returns
    -------
    s : ndarray, shape (K,)
        Arc length from the first vertex at ``t = k dt``, ``k = 0 .. K-1``;
        the last sample is at the end, at rest.
    sdot : ndarray, shape (K,)
        Speed along the path.
    vertex_s : ndarray, shape (N,)
        Arc length of each vertex.
    """
    points = np.asarray(points_m, dtype=np.float64)
    seg = np.diff(points, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    vertex_s = np.concatenate([[0.0], np.cumsum(seg_len)])
    length = float(vertex_s[-1])
    if length <= 0.0:
        return np.zeros(1), np.zeros(1), vertex_s
    corner_s = corner_v = None
    moving = seg_len > 0.0
    if corner_limit and moving.sum() >= 2:
        heading = np.arctan2(seg[moving, 1], seg[moving, 0])
        turn = np.abs(np.angle(np.exp(1j * np.diff(heading))))
        lengths = seg_len[moving]
        kappa = turn / (0.5 * (lengths[:-1] + lengths[1:]))
        bent = kappa > 0.0
        corner_s = vertex_s[1:][moving][:-1][bent]
        corner_v = np.sqrt(accel / kappa[bent])
    cruise = speed
    if np.ndim(speed):
        seg_speed = np.asarray(speed, dtype=np.float64)[1:]

        def cruise(s_nodes):
            # A node on a vertex belongs to both segments: the slower one rules it.
            right = np.clip(np.searchsorted(vertex_s, s_nodes, side="right") - 1, 0, len(seg_speed) - 1)
            left = np.clip(np.searchsorted(vertex_s, s_nodes, side="left") - 1, 0, len(seg_speed) - 1)
            return np.minimum(seg_speed[right], seg_speed[left])
    s_grid, v_grid = _speed_profile(length, cruise, accel, corner_s, corner_v)
    ds = s_grid[1] - s_grid[0]
    seg_t = 2.0 * ds / (v_grid[:-1] + v_grid[1:])
    node_t = np.concatenate([[0.0], np.cumsum(seg_t)])
    ticks = np.arange(int(math.ceil(node_t[-1] / dt)) + 1) * dt
    i = np.clip(np.searchsorted(node_t, ticks, side="right") - 1, 0, len(seg_t) - 1)
    tau = np.minimum(ticks - node_t[i], seg_t[i])
    a = (v_grid[i + 1] ** 2 - v_grid[i] ** 2) / (2.0 * ds)
    s = np.minimum(s_grid[i] + v_grid[i] * tau + 0.5 * a * tau * tau, length)
    sdot = np.maximum(v_grid[i] + a * tau, 0.0)
    s[-1], sdot[-1] = length, 0.0
    return s, sdot, vertex_s


def _interp_rows(x, xp, fp):
    return np.column_stack([np.interp(x, xp, fp[:, j]) for j in range(fp.shape[1])])


def _joint_move(kin, q_from, q_to, speed, accel, dt):
    """Point-to-point move on the straight joint-space line, timed on the tip.

    Its length element is the larger of the tip's displacement and the
    joints' (times the forearm length for the arm), so the joints stay slow
    where the line passes near a singularity and the tip hardly moves.
    """
    u = np.linspace(0.0, 1.0, JOINT_MOVE_SAMPLES)
    q_line = q_from + u[:, None] * (q_to - q_from)
    tip = kin.fk(q_line)
    scale = kin.l2_m if isinstance(kin, ArmKinematics) else 1.0
    d_tip = np.hypot(*np.diff(tip, axis=0).T)
    d_joint = scale * np.abs(np.diff(q_line, axis=0)).max(axis=1)
    pseudo = np.concatenate([[0.0], np.cumsum(np.maximum(d_tip, d_joint))])
    if pseudo[-1] <= 1e-9:
        return np.empty((0, 2))
    line = np.column_stack([pseudo, np.zeros_like(pseudo)])[[0, -1]]
    s, _, _ = time_polyline(line, speed, accel, dt, corner_limit=False)
    return q_from + np.interp(s, pseudo, u)[:, None] * (q_to - q_from)


def _check_path(path):
    points = np.asarray(getattr(path, "points_mm", None), dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2 or len(points) < 2:
        raise ValueError(f"path.points_mm: expected shape (N, 2) with N >= 2 (world x, y in mm), "
                         f"got {points.shape}")
    if not np.all(np.isfinite(points)):
        raise ValueError("path.points_mm: holds NaN or inf; the planner must drop those points")
    welding = np.asarray(getattr(path, "welding", np.ones(len(points), bool)), dtype=bool)
    if welding.shape != (len(points),):
        raise ValueError(f"path.welding: expected shape ({len(points)},), got {welding.shape}")
    speed = getattr(path, "travel_speed_mm_s", None)
    speed = float("nan") if speed is None else float(speed)
    if not speed > 0.0:
        raise ValueError(f"path.travel_speed_mm_s: expected > 0, got {speed}")
    per_point = getattr(path, "speed_mm_s", None)
    if per_point is not None:
        # Speed varying along the weld (a gap-adaptive program): one per waypoint.
        speed = np.asarray(per_point, dtype=np.float64).reshape(-1)
        if speed.shape != (len(points),) or not np.all(np.isfinite(speed) & (speed > 0.0)):
            raise ValueError(f"path.speed_mm_s: expected ({len(points)},) speeds > 0, got shape {speed.shape}")
    # Consecutive duplicates carry no direction and would stall the timing.
    keep = np.concatenate([[True], np.hypot(*np.diff(points, axis=0).T) > 1e-9])
    return points[keep] * MM, welding[keep], (speed[keep] if np.ndim(speed) else speed) * MM


def plan_motion(kin, path, config: RobotConfig, q_home, dt: float = SERVO_PERIOD_S) -> Motion:
    """The servo reference for ``path``: approach, dwell, weld, dwell, retract.

    Parameters
    ----------
    kin : GantryKinematics or ArmKinematics
        Nominal kinematics (what the controller believes).
    path : WeldPath-like
        ``points_mm`` (N, 2), ``welding`` (N,) bool, ``travel_speed_mm_s``.
    config : RobotConfig
        ``max_accel_mm_s2``, ``approach_speed_mm_s``, ``elbow``.
    q_home : array_like, shape (2,)
        Parking pose, joint space; the approach starts and the retract ends there.
    dt : float
        Servo period, s.

    Raises
    ------
    UnreachableError
        When a waypoint is out of the robot's reach (the message names it).
    """
    points, flags, speed = _check_path(path)
    accel = config.max_accel_mm_s2 * MM
    approach_speed = config.approach_speed_mm_s * MM
    ik = (lambda xy, label: kin.ik(xy, label=label)) if isinstance(kin, GantryKinematics) else (
        lambda xy, label: kin.ik(xy, elbow=config.elbow, label=label))
    q_way = ik(points, "waypoint")
    q_home = np.asarray(q_home, dtype=np.float64).reshape(2)

    s, _, vertex_s = time_polyline(points, speed, accel, dt)
    weld_xy = _interp_rows(s, vertex_s, points)
    weld_q = ik(weld_xy, "weld reference sample")
    seg = np.clip(np.searchsorted(vertex_s, s, side="right") - 1, 0, len(points) - 2)
    weld_on = flags[seg] & flags[seg + 1]

    settle = int(round(SETTLE_S / dt))
    approach = _joint_move(kin, q_home, q_way[0], approach_speed, accel, dt)
    retract = _joint_move(kin, q_way[-1], q_home, approach_speed, accel, dt)
    pieces = [
        (approach, False, APPROACH),
        (np.repeat(q_way[:1], settle, axis=0), False, SETTLE),
        (weld_q, weld_on, WELD),
        (np.repeat(q_way[-1:], settle, axis=0), bool(flags[-1]), SETTLE),
        (retract, False, RETRACT),
    ]
    q = np.concatenate([p[0] for p in pieces])
    welding = np.concatenate([np.broadcast_to(p[1], len(p[0])) for p in pieces]).astype(bool)
    phase = np.concatenate([np.full(len(p[0]), p[2], np.int8) for p in pieces])
    qdot = np.gradient(q, dt, axis=0) if len(q) > 1 else np.zeros_like(q)
    return Motion(t=np.arange(len(q)) * dt, q=q, qdot=qdot, xy=kin.fk(q), welding=welding, phase=phase)


# ------------------------------------------------------------------- servo
@dataclass
class _Axis:
    joint: str
    load_qpos: int
    load_dof: int
    motor_qpos: int
    motor_dof: int
    actuator: int
    tendon: int  # -1: no backlash tendon in the model


def _id(model, kind, name):
    return mujoco.mj_name2id(model, kind, name)


def _axes(model: mujoco.MjModel, joints) -> list[_Axis]:
    axes = []
    for name in joints:
        jid = _id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        aid = _id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{name}_servo")
        if aid < 0:
            raise ValueError(f"the model has no actuator '{name}_servo' (docs/contracts.md)")
        motor = int(model.actuator_trnid[aid, 0])  # the joint the servo drives
        axes.append(_Axis(name, int(model.jnt_qposadr[jid]), int(model.jnt_dofadr[jid]),
                          int(model.jnt_qposadr[motor]), int(model.jnt_dofadr[motor]), aid,
                          _id(model, mujoco.mjtObj.mjOBJ_TENDON, f"{name}_backlash")))
    return axes


def home_joints(model: mujoco.MjModel, kind: Literal["gantry", "arm"]) -> np.ndarray:
    """The parking pose (load joints, shape (2,)) from the model's ``home`` keyframe.

    Falls back to ``qpos0`` when the model has no ``home`` key.
    """
    joints = ("x", "y") if kind == "gantry" else ("shoulder", "elbow")
    key = _id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    qpos = model.key_qpos[key] if key >= 0 else model.qpos0
    return np.array([qpos[model.jnt_qposadr[_id(model, mujoco.mjtObj.mjOBJ_JOINT, j)]] for j in joints])


def _set_joints(model, data, axes, q, play=None):
    data.qpos[:] = model.qpos0
    for i, axis in enumerate(axes):
        data.qpos[axis.motor_qpos] = q[i]
        data.qpos[axis.load_qpos] = q[i] + (0.0 if play is None else play[i])


def _effective_inertia(model, axes, q_samples) -> np.ndarray:
    """Per axis, the largest ``e^T M e`` over ``q_samples``, ``e`` = motor + load dof."""
    data = mujoco.MjData(model)
    full = np.zeros((model.nv, model.nv))
    best = np.zeros(len(axes))
    for q in q_samples:
        _set_joints(model, data, axes, q)
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, full)
        for i, axis in enumerate(axes):
            e = np.zeros(model.nv)
            e[axis.load_dof] = 1.0
            if axis.motor_dof != axis.load_dof:
                e[axis.motor_dof] = 1.0
            best[i] = max(best[i], e @ full @ e)
    return best


def servo_setup(model: mujoco.MjModel, config: RobotConfig, kin, q_samples) -> dict:
    """Servo gains and imperfections of ``config`` in the model's joint units.

    Parameters
    ----------
    model : MjModel
        The scene (or the bare robot).
    config : RobotConfig
    kin : GantryKinematics or ArmKinematics
    q_samples : ndarray, shape (K, 2)
        Joint configurations of the path (inertia and lever arms are taken there).

    Returns
    -------
    dict
        ``kp`` (scalar), ``kv`` (2,), ``m_eff`` (2,), ``lever_m`` (2,) metres of
        tip motion per joint unit, ``encoder`` (2,), ``backlash`` (2,) and
        ``friction`` (2,) in joint units.
    """
    axes = _axes(model, kin.joints)
    q_samples = np.asarray(q_samples, dtype=np.float64).reshape(-1, 2)
    m_eff = _effective_inertia(model, axes, q_samples)
    kp = float(config.kp)
    kv = 2.0 * config.damping_ratio * np.sqrt(kp * m_eff)
    if isinstance(kin, ArmKinematics):
        middle = q_samples[len(q_samples) // 2]
        lever = np.array([np.hypot(*(kin.fk(middle)[0] - kin.shoulder_m)), kin.l2_m])
    else:
        lever = np.ones(2)
    return {
        "kp": kp, "kv": kv, "m_eff": m_eff, "lever_m": lever,
        "encoder": config.encoder_resolution_mm * MM / lever,
        "backlash": config.backlash_mm * MM / lever,
        "friction": np.full(2, float(config.friction)),
    }


def following_error_mm(model: mujoco.MjModel, config: RobotConfig, direction=(1.0, 0.0),
                       at_mm=(0.0, 0.0)) -> np.ndarray:
    """Steady-state torch error (actual - commanded) of the PD servo at constant speed.

    Each joint settles where the servo force balances the damping,
    ``kp e_j = kv_j qdot_j``: it lags by ``tau_j qdot_j`` with
    ``tau_j = kv_j / kp = 2 zeta sqrt(m_eff / kp)``. At the tip that is
    ``-J diag(tau) J^-1 v`` (``J`` the identity for the gantry), for travel at
    ``config.travel_speed_mm_s`` along ``direction`` through ``at_mm``.
    Without velocity feed-forward and friction; friction adds ``F / kp`` per
    joint against the motion.

    Returns
    -------
    ndarray, shape (2,)
        World (x, y) error in mm; it points backwards along the travel.
    """
    kin = kinematics_from_model(model, config.model)
    at = np.asarray(at_mm, dtype=np.float64).reshape(1, 2) * MM
    q = kin.ik(at) if isinstance(kin, GantryKinematics) else kin.ik(at, elbow=config.elbow)
    gains = servo_setup(model, config, kin, q)
    tau = gains["kv"] / gains["kp"]
    unit = np.asarray(direction, dtype=np.float64)
    velocity = config.travel_speed_mm_s * unit / np.linalg.norm(unit)
    jac = kin.jacobian(q)[0]
    return -jac @ (tau * np.linalg.solve(jac, velocity))


def _can_touch(model: mujoco.MjModel) -> bool:
    """Whether any contact can form: a colliding geom on a body that moves (not welded to the world).

    MuJoCo never collides two geoms of bodies welded together, and the world
    is one such weld: when every geom with a ``contype`` or ``conaffinity``
    is static (the floor, the table top), there are never contacts.
    """
    colliding = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    return bool(np.any(model.body_weldid[model.geom_bodyid[colliding]] != 0))


def _prepare_model(model: mujoco.MjModel, config: RobotConfig, axes, gains, dt) -> mujoco.MjModel:
    """A copy of ``model`` with the servo and imperfections of ``config``.

    The caller's model is left as it is: the scene stays the nominal one, and
    repeated trials with different RobotConfigs do not accumulate changes.
    """
    sim = copy.copy(model)
    sim.opt.timestep = dt
    sim.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    if not _can_touch(sim):
        # Collision detection finds nothing here yet costs about 40 % of a step of the
        # whole scene (26 -> 15 us measured); off, every step is the same to the bit.
        sim.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    for i, axis in enumerate(axes):
        a = axis.actuator
        if sim.actuator_biastype[a] != mujoco.mjtBias.mjBIAS_AFFINE:
            raise ValueError(f"actuator '{axis.joint}_servo' must be a <position> actuator "
                             f"(models/{config.model}.xml)")
        sim.actuator_gainprm[a, 0] = gains["kp"]
        sim.actuator_biasprm[a, 1] = -gains["kp"]
        sim.actuator_biasprm[a, 2] = -gains["kv"][i]
        sim.dof_frictionloss[axis.load_dof] = gains["friction"][i]
        if axis.tendon >= 0:
            half = 0.5 * gains["backlash"][i]
            sim.tendon_range[axis.tendon] = (-half, half)
        elif gains["backlash"][i] > 0.0:
            raise ValueError(f"robot.backlash_mm > 0 needs the tendon '{axis.joint}_backlash' in the "
                             f"model (see models/gantry.xml); set robot.backlash_mm = 0")
    return sim


def transit_stride(gains: dict, dt: float, every: int) -> int:
    """Servo ticks per physics step on the approach and the retract: the largest divisor of ``every`` allowed.

    Physics needs 1 kHz on the weld of a drive train with play or friction: the play is a tendon
    limit with a 2 ms time constant (models/gantry.xml), and MuJoCo softens
    any constraint to at least twice the step, so a 2 ms step halves the
    drive train's stiffness there (measured: 0.16 mm more torch error with
    0.5 mm play and 20 N friction). The approach and the retract are never
    scored; they must only leave the robot where the fine steps would, and
    stay stable: the stiffest axis' ``omega_n = sqrt(kp / m_eff)`` times
    the step stays within :data:`TRANSIT_OMEGA_DT`. A divisor of the record
    stride, so that every recorded tick is still the start of a step.
    """
    return _largest_stride(gains, dt, every, TRANSIT_OMEGA_DT)


def _largest_stride(gains: dict, dt: float, every: int, omega_dt: float) -> int:
    """The largest divisor of ``every`` whose step keeps the stiffest axis' ``omega_n dt`` within ``omega_dt``."""
    omega = math.sqrt(gains["kp"] / float(np.min(gains["m_eff"])))
    for stride in range(every, 0, -1):
        if every % stride == 0 and omega * stride * dt <= omega_dt:
            return stride
    return 1


def weld_stride(gains: dict, dt: float, every: int) -> int:
    """Servo ticks per physics step on the weld and its dwells: the largest divisor of ``every`` allowed.

    1 (the servo's own 1 kHz) when the drive train has play, friction or an
    encoder: the play and the guides' friction are constraints with a 2 ms
    time constant that switch (take up, stick, slip) along the weld, and the
    encoder's count closes the loop at the servo rate (see
    :func:`transit_stride`). Without them the servo is a linear PD loop
    whose drive train holds together: coarser steps leave its steady ramp
    lag exact and change its transients by at most
    :func:`weld_step_error_mm`, as long as the stiffest axis'
    ``omega_n dt`` stays within :data:`WELD_OMEGA_DT`.
    """
    if np.any(gains["backlash"] > 0.0) or np.any(gains["friction"] > 0.0) or np.any(gains["encoder"] > 0.0):
        return 1
    return _largest_stride(gains, dt, every, WELD_OMEGA_DT)


def weld_step_error_mm(gains: dict, accel_mm_s2: float, step_s: float) -> float:
    """Bound on how far a weld stepped at ``step_s`` strays from the 1 kHz one, mm: ``a_max dt / omega_n``.

    The servo's following error obeys ``e'' + 2 zeta omega e' + omega^2 e = -r''``
    with ``|r''| <= a_max`` (the profile's acceleration limit): its transient
    is at most ``a_max / omega^2``, and first-order steps err on it by
    ``omega dt`` of that. The slowest axis (the smallest ``omega_n``) bounds it.
    """
    omega = math.sqrt(gains["kp"] / float(np.max(gains["m_eff"])))
    return float(accel_mm_s2 * step_s / omega)


def _check_warnings(data: mujoco.MjData) -> None:
    names = [w for w in mujoco.mjtWarning.__members__ if w.startswith("mjWARN_")]
    raised = {n: data.warning[int(getattr(mujoco.mjtWarning, n))].number for n in names}
    raised = {n: c for n, c in raised.items() if c}
    if raised or not np.all(np.isfinite(data.qpos)):
        raise RuntimeError(f"the physics went unstable while executing the path (MuJoCo warnings "
                           f"{raised or 'none'}, qpos finite: {bool(np.all(np.isfinite(data.qpos)))}); "
                           f"lower robot.kp or raise robot.damping_ratio")


def execute(model: mujoco.MjModel, path, config: RobotConfig, rng=None, *,
            velocity_feedforward: bool = False) -> Trace:
    """Run ``path`` with the robot in ``model`` in MuJoCo physics.

    Parameters
    ----------
    model : MjModel
        A compiled model holding ``models/gantry.xml`` or ``models/arm.xml``
        (alone or in the whole scene); the robot's joints, actuators and the
        ``torch_tip`` site are found by name. It is not modified.
    path : WeldPath-like
        ``points_mm`` (N, 2) world mm in travel order, ``welding`` (N,) bool,
        ``travel_speed_mm_s`` (``z_mm`` and ``gap_width_mm`` are not used: the
        torch works at the model's fixed height).
    config : RobotConfig
        Servo gains, speed and acceleration limits, imperfections.
    rng : numpy.random.Generator, int or None
        Draws the encoders' zero phase and where each load starts in its
        backlash band (only used when those imperfections are on).
    velocity_feedforward : bool
        Add ``kv/kp * qdot_ref`` to the servo command (removes the ramp lag).

    Returns
    -------
    Trace
        Sampled every ``floor(1 / (record_hz dt))`` servo ticks.

    Raises
    ------
    UnreachableError
        A waypoint outside the workspace (before anything is simulated).
    ValueError
        The model holds the other robot, or the path is malformed.
    RuntimeError
        The simulation went unstable.
    """
    wall = time.perf_counter()
    rng = np.random.default_rng(rng)
    kin = kinematics_from_model(model, config.model)
    axes = _axes(model, kin.joints)
    # The servo runs at >= 1 kHz; recording faster than that needs a finer step.
    dt = min(SERVO_PERIOD_S, 1.0 / config.record_hz)
    q_home = home_joints(model, config.model)
    motion = plan_motion(kin, path, config, q_home, dt)
    weld_q = motion.q[motion.phase == WELD]
    gains = servo_setup(model, config, kin, weld_q[:: max(1, len(weld_q) // 16)])
    sim = _prepare_model(model, config, axes, gains, dt)

    site = _id(sim, mujoco.mjtObj.mjOBJ_SITE, "torch_tip")
    root = sim.body_rootid[sim.site_bodyid[site]]
    sim.body_pos[root, :2] += np.asarray(config.base_offset_mm, dtype=np.float64) * MM

    data = mujoco.MjData(sim)
    play = rng.uniform(-0.5, 0.5, 2) * gains["backlash"]
    _set_joints(sim, data, axes, q_home, play)
    phase_enc = rng.uniform(0.0, 1.0, 2) * gains["encoder"]
    command = motion.q.copy()
    if velocity_feedforward:
        command += motion.qdot * (gains["kv"] / gains["kp"])
    for i, axis in enumerate(axes):
        data.ctrl[axis.actuator] = command[0, i]
    mujoco.mj_forward(sim, data)

    every = max(1, int(math.floor(1.0 / (config.record_hz * dt) + 1e-9)))
    ticks = np.arange(0, len(command), every)
    actual = np.empty((len(ticks), 2))
    stride = transit_stride(gains, dt, every)
    weld = weld_stride(gains, dt, every)
    segments = _segments(motion.phase, every, stride, weld)
    _run_servo(sim, data, axes, command, gains["encoder"], phase_enc, site, every, actual, segments, dt)
    _check_warnings(data)

    wall = time.perf_counter() - wall
    return Trace(
        t=motion.t[ticks], commanded_mm=motion.xy[ticks] / MM, actual_mm=actual / MM,
        welding=motion.welding[ticks].copy(), phase=motion.phase[ticks].copy(),
        info={"kind": kin.kind, "kp": gains["kp"], "kv": gains["kv"].tolist(),
              "m_eff": gains["m_eff"].tolist(), "dt_s": dt, "transit_dt_s": stride * dt,
              "weld_dt_s": weld * dt,
              "steps": int(sum(len(range(*segment)) for segment in segments)), "ticks": int(len(command)),
              "record_every": every, "sim_time_s": float(len(command) * dt), "wall_s": wall,
              "velocity_feedforward": bool(velocity_feedforward)},
    )


def _segments(phase: np.ndarray, every: int, stride: int, weld: int = 1) -> list[tuple[int, int, int]]:
    """``(start, stop, stride)`` tick ranges: the approach and the retract at ``stride``, the rest at ``weld``.

    The boundaries are rounded up to a recorded tick, so each coarse step
    starts on a multiple of its stride (a divisor of ``every``) and every
    recorded tick starts a step.
    """
    count = len(phase)
    if stride <= 1 and weld <= 1:
        return [(0, count, 1)]
    if stride == weld:
        return [(0, count, stride)]
    not_approach = np.flatnonzero(phase != APPROACH)
    retract = np.flatnonzero(phase == RETRACT)
    fine_start = int(not_approach[0]) if len(not_approach) else count
    fine_stop = int(retract[0]) if len(retract) else count
    fine_start = min(-(-fine_start // every) * every, count)
    fine_stop = max(min(-(-fine_stop // every) * every, count), fine_start)
    return [(0, fine_start, stride), (fine_start, fine_stop, weld), (fine_stop, count, stride)]


def _run_servo(sim, data, axes, command, encoder, phase, site, every, out, segments, dt) -> None:
    """Step physics over ``segments`` of servo ticks, recording the tip every ``every`` ticks.

    A segment ``(start, stop, stride)`` steps ``stride * dt`` at a time with
    the command of the tick it starts on. The loop body uses Python floats:
    numpy on 2-element arrays costs several microseconds per call, as much
    as MuJoCo's whole step for this model. After ``mj_step`` the site
    position is that of the state the step started from, i.e. of tick ``k``,
    which is what is recorded with ``command[k]``.
    """
    a0, a1 = axes[0].actuator, axes[1].actuator
    m0, m1 = axes[0].motor_qpos, axes[1].motor_qpos
    ctrl, qpos, site_xpos = data.ctrl, data.qpos, data.site_xpos
    c0, c1 = command[:, 0].tolist(), command[:, 1].tolist()
    res0, res1 = float(encoder[0]), float(encoder[1])
    ph0, ph1 = float(phase[0]), float(phase[1])
    step, floor = mujoco.mj_step, math.floor
    row = 0
    quantised = res0 > 0.0 or res1 > 0.0
    if not quantised and OPEN_LOOP_ROLLOUT:
        # An open-loop command: MuJoCo's rollout steps it in C, the same steps to the bit.
        _rollout_segments(sim, data, axes, command, site, every, out, segments, dt)
        return
    for start, stop, stride in segments:
        sim.opt.timestep = stride * dt
        for k in range(start, stop, stride):
            if quantised:
                # ctrl = q_ref + (q - q_enc): the position actuator's kp (ctrl - q)
                # becomes kp (q_ref - q_enc), a PD loop on the encoder count.
                q0, q1 = qpos[m0], qpos[m1]
                e0 = floor((q0 - ph0) / res0 + 0.5) * res0 + ph0 if res0 > 0.0 else q0
                e1 = floor((q1 - ph1) / res1 + 0.5) * res1 + ph1 if res1 > 0.0 else q1
                ctrl[a0] = c0[k] + (q0 - e0)
                ctrl[a1] = c1[k] + (q1 - e1)
            else:
                ctrl[a0] = c0[k]
                ctrl[a1] = c1[k]
            step(sim, data)
            if k % every == 0:
                out[row, 0] = site_xpos[site, 0]
                out[row, 1] = site_xpos[site, 1]
                row += 1
    sim.opt.timestep = dt


def _tip_sensor(sim: mujoco.MjModel, site: int) -> int | None:
    """Where the ``torch_tip_pos`` sensor (the tip's world position) starts in ``sensordata``; None without it."""
    sensor = _id(sim, mujoco.mjtObj.mjOBJ_SENSOR, "torch_tip_pos")
    if (sensor < 0 or sim.sensor_type[sensor] != mujoco.mjtSensor.mjSENS_FRAMEPOS
            or sim.sensor_objid[sensor] != site or sim.sensor_refid[sensor] >= 0
            or sim.sensor_noise[sensor] != 0.0 or sim.sensor_cutoff[sensor] != 0.0):
        return None
    return int(sim.sensor_adr[sensor])


def _rollout_segments(sim, data, axes, command, site, every, out, segments, dt) -> None:
    """:func:`_run_servo` without an encoder: each segment one ``mujoco.rollout`` call, the tip from the states.

    The tip recorded at tick ``k`` is that of the state the step of tick
    ``k`` starts from: the model's ``torch_tip_pos`` sensor, which
    ``mj_step`` computes from that state before it integrates (the rollout
    returns it per step); in a model without it, the rollout's state before
    the step put through MuJoCo's kinematics, as ``mj_step`` does.
    """
    from mujoco import rollout

    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(sim, spec))
    qpos_at = 1  # the state vector: time, then qpos
    scratch = mujoco.MjData(sim)
    sensor = _tip_sensor(sim, site)
    row = 0
    for start, stop, stride in segments:
        ticks = np.arange(start, stop, stride)
        if not len(ticks):
            continue
        sim.opt.timestep = stride * dt
        control = np.tile(data.ctrl, (len(ticks), 1))
        control[:, axes[0].actuator] = command[ticks, 0]
        control[:, axes[1].actuator] = command[ticks, 1]
        mujoco.mj_getState(sim, data, state, spec)
        # The solver's warm start carries over, as it does from one mj_step to the next.
        after, sensed = rollout.rollout(sim, data, state[None], control[None],
                                        initial_warmstart=data.qacc_warmstart[None].copy())
        recorded = np.flatnonzero(ticks % every == 0)
        if sensor is not None:
            out[row:row + len(recorded)] = sensed[0, recorded, sensor:sensor + 2]
            row += len(recorded)
            _check_warnings(data)
            continue
        before = np.concatenate([state[None], after[0, :-1]])
        for index in recorded:
            scratch.qpos[:] = before[index, qpos_at:qpos_at + sim.nq]
            mujoco.mj_kinematics(sim, scratch)
            out[row] = scratch.site_xpos[site, :2]
            row += 1
        _check_warnings(data)
    sim.opt.timestep = dt
