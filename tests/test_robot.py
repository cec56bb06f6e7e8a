"""Robot kinematics, trajectory timing and execution in physics (bogie_sim.robot.servo).

Tracking tolerances come from the servo law. A PD position loop
``m qdd = kp (r - q) - kv qd`` following a ramp ``r = v t`` settles to
``q = r - (kv / kp) v``: every axis lags its reference by ``tau v`` with
``tau = kv / kp = 2 zeta sqrt(m / kp)`` (``Trace.info`` holds the gains the
run used). So the torch error is predicted sample by sample as
``-J diag(tau) J^-1 v_ref`` (the identity Jacobian for the gantry), and the
neglected terms are second order: ``v^2 / (R omega_n^2)`` on a curve of radius
``R``, under a micrometre here. The tests allow 10 um on top of the
prediction.
"""

from __future__ import annotations

import types
from pathlib import Path

import mujoco
import numpy as np
import pytest

from bogie_sim.trials import metrics

from bogie_sim.robot import servo as robot
from bogie_sim.config import RobotConfig
from bogie_sim.robot.kinematics import ArmKinematics, GantryKinematics, UnreachableError

MODELS = Path(__file__).resolve().parents[1] / "models"
PREDICTION_TOL_MM = 0.01


@pytest.fixture(scope="module")
def gantry():
    return mujoco.MjModel.from_xml_path(str(MODELS / "gantry.xml"))


@pytest.fixture(scope="module")
def arm():
    return mujoco.MjModel.from_xml_path(str(MODELS / "arm.xml"))


def make_path(points_mm, lead_mm=5.0, speed=8.0, step_mm=1.0):
    """A WeldPath stand-in (docs/contracts.md fields), resampled to ``step_mm``."""
    points_mm = np.asarray(points_mm, dtype=float)
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points_mm, axis=0).T))])
    s = np.linspace(0.0, arc[-1], int(round(arc[-1] / step_mm)) + 1)
    points = np.column_stack([np.interp(s, arc, points_mm[:, 0]), np.interp(s, arc, points_mm[:, 1])])
    welding = (s >= lead_mm - 1e-9) & (s <= arc[-1] - lead_mm + 1e-9)
    return types.SimpleNamespace(points_mm=points, z_mm=10.0, gap_width_mm=np.full(len(s), 1.5),
                                 welding=welding, travel_speed_mm_s=speed)


def line(start_mm, angle_deg, length_mm):
    u = np.array([np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))])
    return np.array([start_mm, np.asarray(start_mm) + length_mm * u])


def arc_points(centre_mm, radius_mm, start_deg, stop_deg, count=400):
    a = np.radians(np.linspace(start_deg, stop_deg, count))
    return np.column_stack([centre_mm[0] + radius_mm * np.cos(a), centre_mm[1] + radius_mm * np.sin(a)])


def predicted_lag_mm(trace, kin, elbow="up"):
    """``-J diag(kv/kp) J^-1 v_ref`` at the welding samples, mm (see the module docstring)."""
    tau = np.asarray(trace.info["kv"]) / trace.info["kp"]
    v = np.gradient(trace.commanded_mm, trace.t, axis=0)[trace.welding]
    if isinstance(kin, GantryKinematics):
        return -v * tau
    q = kin.ik(trace.commanded_mm[trace.welding] * 1e-3, elbow=elbow)
    jac = kin.jacobian(q)
    qdot = np.linalg.solve(jac, v[..., None])[..., 0]
    return -np.einsum("mij,mj->mi", jac, qdot * tau)


# ---------------------------------------------------------------- kinematics
def test_arm_ik_round_trip_both_elbows(arm):
    kin = ArmKinematics.from_model(arm)
    x, y = np.meshgrid(np.linspace(-0.3, 0.3, 25), np.linspace(-0.2, 0.2, 17))
    targets = np.column_stack([x.ravel(), y.ravel()])
    for elbow, sign in (("up", -1.0), ("down", 1.0)):
        q = kin.ik(targets, elbow=elbow)
        np.testing.assert_allclose(kin.fk(q), targets, atol=1e-12)
        assert np.all(np.sign(q[:, 1]) == sign), elbow


def test_arm_jacobian_matches_finite_differences(arm):
    kin = ArmKinematics.from_model(arm)
    q = kin.ik(np.array([[0.1, 0.05], [-0.25, -0.15]]), elbow="down")
    eps = 1e-7
    numeric = np.stack([(kin.fk(q + eps * np.eye(2)[j]) - kin.fk(q - eps * np.eye(2)[j])) / (2 * eps)
                        for j in range(2)], axis=-1)
    np.testing.assert_allclose(kin.jacobian(q), numeric, atol=1e-7)


def test_gantry_ik_is_tip_minus_origin(gantry):
    kin = GantryKinematics.from_model(gantry)
    targets = np.array([[0.1, -0.2], [-0.55, 0.45]])
    np.testing.assert_allclose(kin.fk(kin.ik(targets)), targets, atol=1e-15)
    np.testing.assert_allclose(kin.ik(targets), targets)  # contract: tip at (qx, qy)


@pytest.mark.parametrize("point, reason, words", [
    ((0.0, 0.40), "out_of_reach", "out of reach"),
    ((0.02, -0.55), "inside_inner_radius", "inner radius"),
    ((0.0, 0.298), "near_singular", "from straight"),
])
def test_arm_refuses_unreachable_with_a_clear_error(arm, point, reason, words):
    kin = ArmKinematics.from_model(arm)
    targets = np.array([[0.0, 0.0], [0.1, 0.1], point])
    with pytest.raises(UnreachableError) as info:
        kin.ik(targets, elbow="up", label="waypoint")
    error = info.value
    assert error.reason == reason and error.index == 2
    assert words in str(error)
    assert f"waypoint 2 of 3 at ({point[0] * 1e3:.1f}, {point[1] * 1e3:.1f}) mm" in str(error)
    np.testing.assert_allclose(error.point_mm, np.array(point) * 1e3)


def test_gantry_refuses_points_outside_travel(gantry):
    kin = GantryKinematics.from_model(gantry)
    with pytest.raises(UnreachableError, match=r"point 1 of 2 at \(700.0, 0.0\) mm .* x travel"):
        kin.ik(np.array([[0.0, 0.0], [0.7, 0.0]]))


def test_execute_refuses_unreachable_path_before_simulating(arm):
    path = make_path(np.array([[0.0, 0.2], [0.0, 0.4]]) * 1e3)
    with pytest.raises(UnreachableError, match="waypoint .* out of reach"):
        robot.execute(arm, path, RobotConfig(model="arm"), 0)


def test_execute_names_a_model_mismatch(gantry):
    with pytest.raises(ValueError, match="robot.model = 'arm'"):
        robot.execute(gantry, make_path(line((-400, -350), 0, 20)), RobotConfig(model="arm"), 0)


# -------------------------------------------------------------------- timing
def test_trapezoid_profile_limits_speed_and_acceleration():
    v, a, dt, length = 0.08, 0.2, 1e-3, 0.1
    s, sdot, _ = robot.time_polyline(np.array([[0.0, 0.0], [length, 0.0]]), v, a, dt)
    assert s[0] == 0.0 and s[-1] == pytest.approx(length) and sdot[0] == 0.0 and sdot[-1] == 0.0
    assert sdot.max() <= v * (1 + 1e-9)
    assert np.abs(np.diff(sdot) / dt).max() <= a * 1.01
    # Rest to rest: L / v plus the time lost ramping (v / a).
    assert (len(s) - 1) * dt == pytest.approx(length / v + v / a, abs=2e-3)
    np.testing.assert_allclose(np.diff(s) / dt, 0.5 * (sdot[1:] + sdot[:-1]), atol=1e-5)


def test_corner_speed_is_limited_by_curvature():
    v, a, dt = 0.08, 0.2, 1e-3
    leg = np.arange(0.0, 0.05001, 0.001)  # long enough to reach v between ramps
    corner = np.vstack([np.column_stack([leg, 0 * leg]), np.column_stack([0 * leg[1:] + 0.05, leg[1:]])])
    s, sdot, vertex_s = robot.time_polyline(corner, v, a, dt)
    kappa = (np.pi / 2) / 0.001  # turning angle over the mean of the adjacent segments
    at_corner = np.abs(s - 0.05) < 1e-4
    assert at_corner.any() and sdot[at_corner].min() <= np.sqrt(a / kappa) * 1.05
    assert sdot.max() > 0.9 * v  # the straight legs still cruise


def test_motion_phases_and_welding_flags(gantry):
    kin = GantryKinematics.from_model(gantry)
    path = make_path(line((-400, -350), 0, 40))
    q_home = robot.home_joints(gantry, "gantry")
    motion = robot.plan_motion(kin, path, RobotConfig(), q_home)
    np.testing.assert_allclose(motion.q[0], q_home)
    np.testing.assert_allclose(motion.q[-1], q_home)
    runs = motion.phase[np.concatenate([[True], np.diff(motion.phase) != 0])]
    assert runs.tolist() == [robot.APPROACH, robot.SETTLE, robot.WELD, robot.SETTLE, robot.RETRACT]
    # The last waypoint is lead-out, so the end dwell is not welding either.
    assert not motion.welding[motion.phase != robot.WELD].any()
    weld_x = motion.xy[motion.welding, 0] * 1e3
    # Arc on only between the first and last welding waypoints (lead-in and -out off).
    assert weld_x.min() >= -400 + 5 - 1e-6 and weld_x.max() <= -360 - 5 + 1e-6


# ------------------------------------------------------------------- physics
@pytest.mark.parametrize("angle_deg", [0.0, 30.0])
def test_gantry_follows_straight_line_with_predicted_lag(gantry, angle_deg):
    path = make_path(line((-400, -350), angle_deg, 60))
    config = RobotConfig()
    trace = robot.execute(gantry, path, config, 0)
    weld = trace.welding
    assert weld.sum() > 0 and np.all(np.diff(trace.t) <= 1.0 / config.record_hz + 1e-12)
    lag = predicted_lag_mm(trace, GantryKinematics.from_model(gantry))
    error = trace.actual_mm - trace.commanded_mm
    np.testing.assert_allclose(error[weld], lag, atol=PREDICTION_TOL_MM)
    # The lag per axis differs (the y axis carries the bridge), so on a
    # diagonal part of it is across the path: v |tau_x - tau_y| sin a cos a.
    tau = np.asarray(trace.info["kv"]) / trace.info["kp"]
    a = np.radians(angle_deg)
    cross = 8.0 * abs(tau[0] - tau[1]) * np.sin(a) * np.cos(a)
    result = metrics.score_trial(trace, path.points_mm, path)
    assert result["tracking_cte_max_mm"] == pytest.approx(cross, abs=PREDICTION_TOL_MM)
    np.testing.assert_allclose(robot.following_error_mm(gantry, config, (np.cos(a), np.sin(a))),
                               -8.0 * tau * [np.cos(a), np.sin(a)])


def test_gantry_follows_curve_with_predicted_lag(gantry):
    path = make_path(arc_points((-400, -300), 60.0, -90, 0))  # R 60 mm, 94 mm long
    trace = robot.execute(gantry, path, RobotConfig(), 1)
    weld = trace.welding
    lag = predicted_lag_mm(trace, GantryKinematics.from_model(gantry))
    error = trace.actual_mm - trace.commanded_mm
    np.testing.assert_allclose(error[weld], lag, atol=PREDICTION_TOL_MM)
    tau = np.asarray(trace.info["kv"]) / trace.info["kp"]
    bound = 8.0 * abs(tau[0] - tau[1]) / 2  # worst case at 45 degrees
    assert metrics.score_trial(trace, path.points_mm, path)["tracking_cte_max_mm"] <= bound + PREDICTION_TOL_MM


@pytest.mark.parametrize("elbow", ["up", "down"])
def test_arm_follows_curve_with_predicted_lag(arm, elbow):
    path = make_path(arc_points((-200, -100), 80.0, 180, 240))  # R 80 mm, 84 mm long
    trace = robot.execute(arm, path, RobotConfig(model="arm", elbow=elbow), 2)
    weld = trace.welding
    lag = predicted_lag_mm(trace, ArmKinematics.from_model(arm), elbow)
    error = trace.actual_mm - trace.commanded_mm
    np.testing.assert_allclose(error[weld], lag, atol=PREDICTION_TOL_MM)
    middle = np.flatnonzero(weld)[weld.sum() // 2]
    heading = np.diff(trace.commanded_mm[middle - 1:middle + 2:2], axis=0)[0]
    expected = robot.following_error_mm(arm, RobotConfig(model="arm", elbow=elbow), heading,
                                        trace.commanded_mm[middle])
    np.testing.assert_allclose(error[middle], expected, atol=PREDICTION_TOL_MM)


def test_velocity_feedforward_removes_the_lag(gantry):
    path = make_path(line((-400, -350), 30, 40))
    trace = robot.execute(gantry, path, RobotConfig(), 0, velocity_feedforward=True)
    error = trace.actual_mm - trace.commanded_mm
    assert np.abs(error[trace.welding]).max() < 0.005


def test_imperfections_shift_the_torch_as_modelled(gantry):
    """Offset, friction, backlash and encoder on a +x weld with y standing still.

    x trails by the lag, the friction's F / kp and half the play (the motor
    pushes the carriage from behind); y holds the same F / kp and play short
    of its approach (the approach ran in +y) - all within one encoder count.
    """
    friction, play, count = 20.0, 0.3, 0.05
    config = RobotConfig(base_offset_mm=(1.5, -2.0), friction=friction, backlash_mm=play,
                         encoder_resolution_mm=count)
    path = make_path(line((-400, -300), 0, 40))
    trace = robot.execute(gantry, path, config, 5)
    error = (trace.actual_mm - trace.commanded_mm)[trace.welding]
    lag = -robot.following_error_mm(gantry, config)[0]
    short = friction / config.kp * 1e3 + play / 2
    np.testing.assert_allclose(error[:, 0], 1.5 - lag - short, atol=count)
    np.testing.assert_allclose(error[:, 1], -2.0 - short, atol=count)


def test_same_seed_same_trace_and_model_untouched(gantry):
    config = RobotConfig(encoder_resolution_mm=0.05, backlash_mm=0.2, friction=5.0, base_offset_mm=(1, 1))
    path = make_path(line((-400, -350), 10, 20))
    before = (gantry.body_pos.copy(), gantry.actuator_gainprm.copy(), gantry.dof_frictionloss.copy(),
              gantry.tendon_range.copy(), gantry.opt.timestep)
    first = robot.execute(gantry, path, config, np.random.default_rng(7))
    second = robot.execute(gantry, path, config, np.random.default_rng(7))
    other = robot.execute(gantry, path, config, np.random.default_rng(8))
    np.testing.assert_array_equal(first.actual_mm, second.actual_mm)
    assert not np.array_equal(first.actual_mm, other.actual_mm)
    after = (gantry.body_pos, gantry.actuator_gainprm, gantry.dof_frictionloss, gantry.tendon_range)
    for a, b in zip(before[:4], after):
        np.testing.assert_array_equal(a, b)
    assert gantry.opt.timestep == before[4]



def test_contacts_are_skipped_only_where_none_can_form_and_the_trace_is_the_same(monkeypatch):
    # The workshop's colliding geoms (floor, table top) are static: no contact can form, so the
    # physics runs with collision detection off, and must give the very trace it gives with it on.
    scene = mujoco.MjModel.from_xml_path(str(MODELS / "scene.xml"))
    assert not robot._can_touch(scene)
    path = make_path(line((-400, -350), 10, 20))
    config = RobotConfig(encoder_resolution_mm=0.05, backlash_mm=0.2, friction=5.0)
    skipped = robot.execute(scene, path, config, np.random.default_rng(3))
    monkeypatch.setattr(robot, "_can_touch", lambda model: True)
    checked = robot.execute(scene, path, config, np.random.default_rng(3))
    np.testing.assert_array_equal(skipped.actual_mm, checked.actual_mm)
    moving = scene.geom("torch_nozzle").id
    scene.geom_contype[moving] = 1  # a torch that can touch the table: contacts stay on
    monkeypatch.undo()
    assert robot._can_touch(scene)


def test_coarse_approach_and_retract_leave_the_weld_as_fine_steps_do(gantry, monkeypatch):
    """The approach and retract at the record period against every one at 1 ms.

    The servo is linear without imperfections: whatever the coarse approach
    leaves different at its end (position ``x0``, rate ``v0``, both bounded
    by their largest difference over the approach) decays through the settle
    dwell ``T`` no slower than a critically damped axis' envelope
    ``(x0 (1 + w T) + v0 T) exp(-w T)``, ``w`` the slower axis'
    ``sqrt(kp / m_eff)``. With friction, play and an encoder the controller
    sees the motor only to a count: two runs whose motors differ by less
    than a count get the same commands, so up to one count may persist.
    """
    path = make_path(line((-400, -350), 20, 30))
    cases = [(RobotConfig(), None),
             (RobotConfig(friction=20.0, backlash_mm=0.3, encoder_resolution_mm=0.05), 0.05)]
    for config, count in cases:
        monkeypatch.setattr(robot, "WELD_OMEGA_DT", 0.0)  # the weld at 1 kHz in both: the transit apart
        coarse = robot.execute(gantry, path, config, 4)
        monkeypatch.setattr(robot, "TRANSIT_OMEGA_DT", 0.0)
        fine = robot.execute(gantry, path, config, 4)
        monkeypatch.undo()
        assert coarse.info["transit_dt_s"] == pytest.approx(1.0 / config.record_hz)
        assert fine.info["transit_dt_s"] == pytest.approx(robot.SERVO_PERIOD_S)
        assert coarse.info["steps"] < 0.8 * fine.info["steps"]
        np.testing.assert_array_equal(coarse.t, fine.t)
        difference = np.hypot(*(coarse.actual_mm - fine.actual_mm).T)
        approach = coarse.phase == robot.APPROACH
        assert difference[approach].max() > 0.0  # the approach did run coarser
        if count is None:
            omega = np.sqrt(coarse.info["kp"] / np.max(coarse.info["m_eff"]))
            rate = np.abs(np.diff(difference[approach])).max() * config.record_hz
            tol = (difference[approach].max() * (1 + omega * robot.SETTLE_S) + rate * robot.SETTLE_S) \
                * np.exp(-omega * robot.SETTLE_S)
        else:
            tol = count
        assert difference[coarse.welding].max() <= tol
        for key in ("cte_max_mm", "cte_rmse_mm", "tracking_cte_max_mm"):
            a = metrics.score_trial(coarse, path.points_mm, path)[key]
            b = metrics.score_trial(fine, path.points_mm, path)[key]
            assert a == pytest.approx(b, abs=tol)


def test_a_stiff_drive_train_is_welded_at_the_record_period_within_its_step_error(gantry, arm, monkeypatch):
    """The gantry's weld without play, friction or encoder at 5 ms steps against the 1 kHz one.

    The servo is a linear PD loop: its ramp lag is the same at any step, and
    its transients (the path's accelerations, at most ``max_accel_mm_s2``)
    differ by at most ``a_max dt / omega_n`` (``robot.weld_step_error_mm``:
    36 um for the gantry's bridge). The trace and the metrics stay within
    that bound. With play, or where the stiffest axis' ``omega_n dt`` would
    pass ``WELD_OMEGA_DT`` (the arm's light forearm), the weld keeps the 1 kHz step.
    """
    path = make_path(arc_points((-400, -300), 60.0, -90, 0))  # both axes accelerate along the curve
    config = RobotConfig()
    coarse = robot.execute(gantry, path, config, 5)
    monkeypatch.setattr(robot, "WELD_OMEGA_DT", 0.0)
    fine = robot.execute(gantry, path, config, 5)
    monkeypatch.undo()
    assert coarse.info["weld_dt_s"] == pytest.approx(1.0 / config.record_hz)
    assert fine.info["weld_dt_s"] == pytest.approx(robot.SERVO_PERIOD_S)
    assert coarse.info["steps"] < 0.5 * fine.info["steps"]
    np.testing.assert_array_equal(coarse.t, fine.t)
    gains = {"kp": coarse.info["kp"], "m_eff": np.asarray(coarse.info["m_eff"])}
    tol = robot.weld_step_error_mm(gains, config.max_accel_mm_s2, coarse.info["weld_dt_s"])
    assert 0.0 < tol < 0.05
    difference = np.hypot(*(coarse.actual_mm - fine.actual_mm).T)
    assert difference[coarse.welding].max() > 0.0  # the weld did run coarser
    assert difference[coarse.welding].max() <= tol
    for key in ("cte_max_mm", "cte_rmse_mm", "tracking_cte_max_mm", "coverage"):
        a = metrics.score_trial(coarse, path.points_mm, path)[key]
        b = metrics.score_trial(fine, path.points_mm, path)[key]
        assert a == pytest.approx(b, abs=tol)
    played = robot.execute(gantry, path, RobotConfig(backlash_mm=0.2), 5)
    assert played.info["weld_dt_s"] == pytest.approx(robot.SERVO_PERIOD_S)
    stiff = robot.execute(arm, make_path(arc_points((-200, -100), 80.0, 180, 220)), RobotConfig(model="arm"), 5)
    omega = np.sqrt(stiff.info["kp"] / np.min(stiff.info["m_eff"]))
    assert omega * 5e-3 > robot.WELD_OMEGA_DT and stiff.info["weld_dt_s"] == pytest.approx(robot.SERVO_PERIOD_S)


def test_an_open_loop_command_is_rolled_out_to_the_bit_of_the_stepping_loop(gantry, monkeypatch):
    """Without an encoder the command is open loop: mujoco.rollout must step it exactly as mj_step does."""
    path = make_path(line((-400, -350), 10, 20))
    config = RobotConfig(friction=5.0, backlash_mm=0.2, base_offset_mm=(1.0, -1.0))
    rolled = robot.execute(gantry, path, config, 6)
    monkeypatch.setattr(robot, "OPEN_LOOP_ROLLOUT", False)
    stepped = robot.execute(gantry, path, config, 6)
    np.testing.assert_array_equal(rolled.actual_mm, stepped.actual_mm)
    np.testing.assert_array_equal(rolled.t, stepped.t)
