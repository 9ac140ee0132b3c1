"""Unit tests of bottleflip_planner.grasp (no ROS, no simulator)."""
import math

import numpy as np
import pytest

from bottleflip_planner.grasp.grasp_plan import GraspInfeasible, GraspOptions, plan_grasp
from bottleflip_planner.kinematics.ik import fk
from bottleflip_core import robot_model as rm
from bottleflip_core.scenario import load_scenario

CAP_TOP_Z_B = 0.19


@pytest.fixture(scope='module')
def sc():
    return load_scenario()


@pytest.fixture(scope='module')
def model(sc):
    return rm.pinocchio_model(sc)


@pytest.fixture(scope='module')
def nominal(sc):
    return plan_grasp(sc, np.array([0.55, 0.0, CAP_TOP_Z_B]), sc.home_q)


def _dense(traj, dt=0.001):
    ts = np.arange(traj.t[0], traj.t[-1], dt)
    out = [traj.sample(float(t)) for t in ts]
    return ts, np.array([o[0] for o in out]), np.array([o[1] for o in out]), np.array([o[2] for o in out])


def test_limits_hold_densely_between_knots(sc, model, nominal):
    """At 1 kHz (what the controller samples), every joint stays inside its
    position, velocity and acceleration limits."""
    ts, q, qd, qdd = _dense(nominal.traj)
    assert np.max(np.abs(qd) / sc.velocity_limits) <= 1.0
    assert np.max(np.abs(qdd) / sc.acceleration_limits) <= 1.0
    assert np.all(q >= model.lowerPositionLimit) and np.all(q <= model.upperPositionLimit)
    # Starts at q_start, at rest, and ends at rest at q_post_grasp.
    assert np.abs(nominal.traj.q[0] - sc.home_q).max() < 1e-9
    assert np.abs(nominal.traj.qd[0]).max() < 1e-9 and np.abs(nominal.traj.qd[-1]).max() < 1e-9
    assert np.abs(nominal.traj.q[-1] - nominal.q_post_grasp).max() < 1e-9
    # Velocity is continuous at 1 ms resolution (no jumps between segments).
    assert np.max(np.abs(np.diff(qd, axis=0))) < 0.05


def test_grasp_pose_and_frames(model, nominal):
    p_cap = np.array([0.55, 0.0, CAP_TOP_Z_B])
    t_c = nominal.t_close
    q_c, qd_c, _ = nominal.traj.sample(t_c)
    X_WG = fk(model, rm.TCP_FRAME, q_c)
    assert np.linalg.norm(X_WG[:3, 3] - (p_cap - [0, 0, 0.01])) < 1e-4
    assert np.abs(qd_c).max() < 1e-9                # at rest when the fingers close
    assert X_WG[:3, 2] @ np.array([0, 0, -1.0]) > math.cos(math.radians(0.05))  # z_G down
    assert abs(X_WG[1, 0]) < 1e-4                    # x_G in the vertical x-z plane (base, bottle)
    expect = np.eye(4)
    expect[:3, :3] = np.diag([1.0, -1.0, -1.0])
    expect[2, 3] = 0.18
    assert np.abs(nominal.X_GB - expect).max() < 1e-9


def test_descent_stays_on_the_bottle_axis(model, nominal):
    """TCP during the descent: within 2 mm of the axis line through the cap."""
    ta, tb = nominal.segments['descent']
    p_cap = np.array([0.55, 0.0, CAP_TOP_Z_B])
    worst = 0.0
    for t in np.arange(ta, tb, 0.002):
        q, _, _ = nominal.traj.sample(float(t))
        p = fk(model, rm.TCP_FRAME, q)[:3, 3]
        worst = max(worst, float(np.hypot(*(p[:2] - p_cap[:2]))))
    assert worst < 0.002
    # ... and its start is the pre-grasp point 0.12 m above the grasp point.
    q, _, _ = nominal.traj.sample(ta)
    assert abs(fk(model, rm.TCP_FRAME, q)[2, 3] - (CAP_TOP_Z_B - 0.01 + 0.12)) < 1e-4


def test_open_fingers_clear_cap_and_body(model, nominal):
    """During approach and descent the open finger pads (inner faces at
    +-0.04 m in x_G) stay >= 5 mm clear of the cap (r 0.01) and body (r 0.03)."""
    ta, tb = nominal.segments['descent']
    p_axis = np.array([0.55, 0.0])
    worst = np.inf
    for t in np.arange(0.0, tb, 0.005):
        q, _, _ = nominal.traj.sample(float(t))
        X = fk(model, rm.GRIPPER_BODY, q)
        z_tip = rm.BODY_SIZE[2] + rm.FINGER_LEN
        for side in (+1, -1):
            for y in (-rm.FINGER_DEPTH / 2, rm.FINGER_DEPTH / 2):
                for z in np.linspace(rm.BODY_SIZE[2], z_tip, 8):
                    p = X[:3, :3] @ np.array([side * 0.04, y, z]) + X[:3, 3]
                    if p[2] > CAP_TOP_Z_B + 0.005:
                        continue       # above the bottle
                    r_bottle = 0.01 if p[2] > 0.17 else 0.03
                    worst = min(worst, float(np.hypot(*(p[:2] - p_axis))) - r_bottle)
    assert worst >= 0.005
    assert nominal.min_clearance_m >= 0.003


def test_gripper_events_wait_for_the_fingers(sc, nominal):
    ev = nominal.gripper_events
    assert [e.command for e in ev] == ['open', 'close']
    assert all(e.is_release is False for e in ev)
    assert ev[0].time_from_start_s == 0.0 and ev[0].width_m == pytest.approx(0.08)
    assert ev[1].time_from_start_s == pytest.approx(nominal.t_close) and ev[1].width_m == pytest.approx(0.02)
    assert ev[1].force_n == pytest.approx(sc.gripper.grip_force_n)
    # Opening from closed (0.08 m at 0.42 m/s) is done before the descent.
    assert nominal.segments['descent'][0] >= 0.08 / sc.gripper.speed_m_s
    # The lift starts only after the fingers could travel 0.08 -> 0.02 m.
    wait = nominal.segments['lift'][0] - nominal.t_close
    assert wait >= (0.08 - 0.02) / sc.gripper.speed_m_s + 0.1


def test_lift_goes_straight_up(model, nominal):
    ta, tb = nominal.segments['lift']
    p0 = fk(model, rm.TCP_FRAME, nominal.traj.sample(ta)[0])[:3, 3]
    p1 = fk(model, rm.TCP_FRAME, nominal.q_post_grasp)[:3, 3]
    assert p1[2] - p0[2] == pytest.approx(0.15, abs=1e-4)
    worst = 0.0
    for t in np.arange(ta, tb, 0.005):
        p = fk(model, rm.TCP_FRAME, nominal.traj.sample(float(t))[0])[:3, 3]
        worst = max(worst, float(np.hypot(*(p[:2] - p0[:2]))))
    assert worst < 0.002


def test_random_caps_on_the_platform(sc, model):
    rng = np.random.default_rng(5)
    for _ in range(4):
        p = np.array([0.55, 0.0, CAP_TOP_Z_B]) + np.r_[rng.uniform(-0.05, 0.05, 2), 0.0]
        plan = plan_grasp(sc, p, sc.home_q)
        X = fk(model, rm.TCP_FRAME, plan.traj.sample(plan.t_close)[0])
        assert np.linalg.norm(X[:3, 3] - (p - [0, 0, 0.01])) < 1e-4
        # Default yaw: x_G in the vertical plane through the base and the bottle.
        radial = p[:2] / np.linalg.norm(p[:2])
        assert abs(X[0, 0] * -radial[1] + X[1, 0] * radial[0]) < 1e-4


def test_explicit_yaw_and_tilted_axis(sc, model):
    p = np.array([0.55, 0.02, CAP_TOP_Z_B])
    plan = plan_grasp(sc, p, sc.home_q, yaw_W=0.5)
    X = fk(model, rm.TCP_FRAME, plan.traj.sample(plan.t_close)[0])
    d = (math.atan2(X[1, 0], X[0, 0]) - 0.5) % math.pi   # x_G along +-yaw
    assert min(d, math.pi - d) < 1e-3
    tilt = math.radians(8)
    axis = np.array([math.sin(tilt), 0.0, math.cos(tilt)])
    p_tilt = np.array([0.55, 0.0, 0.0]) + CAP_TOP_Z_B * axis
    plan = plan_grasp(sc, p_tilt, sc.home_q, axis_W=axis)
    X = fk(model, rm.TCP_FRAME, plan.traj.sample(plan.t_close)[0])
    assert X[:3, 2] @ -axis > math.cos(math.radians(0.05))
    assert np.linalg.norm(X[:3, 3] - (p_tilt - 0.01 * axis)) < 1e-4


@pytest.mark.parametrize('kwargs, words', [
    ({'p_W_cap': [np.nan, 0.0, 0.19]}, 'p_W_cap'),
    ({'p_W_cap': [0.55, 0.0]}, 'p_W_cap'),
    ({'p_W_cap': [0.80, 0.0, 0.19]}, 'off the start platform'),
    ({'p_W_cap': [0.55, 0.0, 0.40]}, 'cap top z'),
    ({'q_start': np.zeros(6)}, 'q_start'),
    ({'q_start': np.array([0, 0, 0, -2.5, 0, 0, 0.0])}, 'lbr_iiwa_joint_4'),
    ({'axis_W': [1.0, 0.0, 0.2]}, 'tilted'),
    ({'axis_W': [0.0, 0.0, 0.0]}, 'axis_W'),
    ({'yaw_W': float('nan')}, 'yaw_W'),
    ({'options': {'no_such_option': 1}}, 'unknown field'),
    ({'options': {'open_width_m': 0.015}}, 'open_width_m'),
])
def test_bad_inputs_raise_with_reasons(sc, kwargs, words):
    args = {'p_W_cap': np.array([0.55, 0.0, CAP_TOP_Z_B]), 'q_start': sc.home_q}
    args.update(kwargs)
    with pytest.raises(GraspInfeasible, match=words) as e:
        plan_grasp(sc, **args)
    assert e.value.reason


def test_unreachable_platform_raises(sc):
    """A start platform moved 1.6 m away: the bottle on it is out of reach."""
    far = sc.with_overrides({'start_platform': {'center_xyz': [1.6, 0.0, 0.0]}})
    with pytest.raises(GraspInfeasible, match='unreachable'):
        plan_grasp(far, np.array([1.6, 0.0, CAP_TOP_Z_B]), sc.home_q,
                   options=GraspOptions(seed=1))


@pytest.mark.parametrize('offset_xy, yaw', [((0.0, 0.0), 0.0), ((0.04, -0.035), 1.1)])
def test_sim_picks_up_and_holds_the_bottle(sc, offset_xy, yaw):
    """In the PyBullet world (contact and friction only): the executed plan
    lifts the bottle > 0.1 m, it slips < 1 mm in the gripper over the lift and
    a further 0.5 s hold, and it sits at the planned grasp height in G."""
    from bottleflip_sim.world import World
    world = World(sc)
    try:
        X = np.eye(4)
        X[:3, :3] = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0],
                              [0, 0, 1]])
        X[:3, 3] = sc.p_W_start + [offset_xy[0], offset_xy[1], 0.0]
        world.reset(bottle_pose=X)
        X0 = world.bottle_pose()
        q, _ = world.arm_state()
        plan = plan_grasp(sc, X0[:3, 3] + CAP_TOP_Z_B * X0[:3, 2], q)
        t0 = world.t
        first_touch = []

        def watch(w):   # first robot contact with the bottle, and the bottle's motion until then
            if not first_touch and 'robot' in w.bottle_contacts():
                first_touch.append((w.t - t0, float(np.linalg.norm(w.bottle_pose()[:3, 3] - X0[:3, 3]))))
        world.step_hooks.append(watch)
        res = world.execute(plan.traj, plan.gripper_events)
        world.step_hooks.remove(watch)
        assert res.success, res.message
        # Approach and descent touch nothing: the first contact comes after the
        # close command, and the bottle has not moved before it (< 0.5 mm).
        assert first_touch and first_touch[0][0] > plan.t_close
        assert first_touch[0][1] < 0.0005
        world.step(500)
        X1 = world.bottle_pose()
        assert X1[2, 3] - X0[2, 3] > 0.1
        slip_m, slip_rad = world.slip_since_grasp()
        assert slip_m < 0.001
        assert slip_rad < math.radians(1.0)
        assert 'finger' in world.bottle_contacts() and 'start' not in world.bottle_contacts()
        # Bottle origin where the plan put it in G (yaw about the axis is free).
        assert np.linalg.norm(world.X_GB()[:3, 3] - plan.X_GB[:3, 3]) < 0.002
        assert world.X_GB()[2, 2] < -math.cos(math.radians(2.0))   # z_B = -z_G
    finally:
        world.close()


def test_start_beside_the_bottle_retreats_first(sc, model):
    """Start with the TCP 10 cm in front of the cap axis and 9 cm below the
    cap top: the direct joint-space approach would sweep the open fingers
    through the bottle, so the plan first rises straight up; the open
    fingers (either width the gripper may start with) keep >= 3 mm clear."""
    from bottleflip_planner.kinematics.ik import solve_ik
    X = fk(model, rm.TCP_FRAME, sc.home_q)
    X[:3, 3] = [0.65, 0.0, 0.10]
    q_low = solve_ik(model, rm.TCP_FRAME, X, sc.home_q).q
    plan = plan_grasp(sc, np.array([0.55, 0.0, CAP_TOP_Z_B]), q_low)
    assert list(plan.segments) == ['retreat', 'approach', 'descent', 'close', 'lift']
    assert plan.min_clearance_m >= 0.003
    ta, tb = plan.segments['retreat']
    p0 = fk(model, rm.TCP_FRAME, plan.traj.sample(ta)[0])[:3, 3]
    p1 = fk(model, rm.TCP_FRAME, plan.traj.sample(tb)[0])[:3, 3]
    assert np.hypot(*(p1[:2] - p0[:2])) < 1e-4           # straight up
    assert p1[2] >= CAP_TOP_Z_B - 0.01 + 0.12 + 0.05 - 1e-4  # above the pre-grasp height
    _, qd, qdd = _dense(plan.traj)[1:]
    assert np.max(np.abs(qd) / sc.velocity_limits) <= 1.0
    assert np.max(np.abs(qdd) / sc.acceleration_limits) <= 1.0
    # Without the retreat there is no collision-free plan: check the claim.
    from bottleflip_planner.grasp import grasp_plan as g
    ctx = (model, model.createData(), np.linalg.inv(plan.X_WB), g.bottle_geometry(sc), 0.0,
           GraspOptions())
    q_pre = plan.traj.sample(plan.segments['descent'][0])[0]
    with pytest.raises(GraspInfeasible, match='bottle'):
        g._check_path(ctx, 'approach', g._SplinePath(np.array([q_low, q_pre])), (0.08, 0.11), True)


def test_x_G_sign_and_vertical_snap_options(sc, model):
    p = np.array([0.55, 0.0, CAP_TOP_Z_B])
    for sign in (+1, -1):
        plan = plan_grasp(sc, p, sc.home_q, options={'x_G_sign': sign})
        X = fk(model, rm.TCP_FRAME, plan.traj.sample(plan.t_close)[0])
        assert plan.x_G_sign == sign
        assert X[:3, 0] @ np.array([sign, 0.0, 0.0]) > 0.9999     # radial = +x here
    # A 3 deg perceived tilt is used as given, or snapped to vertical below 5 deg.
    tilt = math.radians(3.0)
    axis = np.array([0.0, math.sin(tilt), math.cos(tilt)])
    as_given = plan_grasp(sc, p, sc.home_q, axis_W=axis)
    snapped = plan_grasp(sc, p, sc.home_q, axis_W=axis, options={'snap_vertical_deg': 5.0})
    z_given = fk(model, rm.TCP_FRAME, as_given.traj.sample(as_given.t_close)[0])[:3, 2]
    z_snap = fk(model, rm.TCP_FRAME, snapped.traj.sample(snapped.t_close)[0])[:3, 2]
    assert abs(math.degrees(math.acos(-z_given[2])) - 3.0) < 0.01
    assert math.degrees(math.acos(-z_snap[2])) < 0.01
