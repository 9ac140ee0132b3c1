"""World tests: free-flight physics, resting and tipping bottles, grasp and hold,
determinism, camera geometry, and rejection of bad input. Bounds are stated
next to each assertion."""
import math

import numpy as np
import pybullet as p
from arm_ik import tcp_ik  # bench/tools (root conftest.py)
import pytest

from bottleflip_core.camera_model import deproject, project
from bottleflip_core.scenario import ARM_JOINT_NAMES, load_scenario
from bottleflip_core.trajectory import GripperEvent, JointTrajectoryData, TrajectoryError
from bottleflip_sim.world import World, WorldError

G_W = np.array([0.0, 0.0, -9.81])
# Grasp orientation: z_G down, x_G (closing) along -x_W, y_G along +y_W.
R_WG_DOWN = np.array([[-1.0, 0, 0], [0, 1.0, 0], [0, 0, -1.0]])


@pytest.fixture(scope='module')
def world():
    w = World(load_scenario(), rate=0.0)
    yield w
    w.close()


def _Ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _X(R, p):
    X = np.eye(4)
    X[:3, :3] = R
    X[:3, 3] = p
    return X


def rest_to_rest(knots):
    """Trajectory through (t, q) knots, at rest at each (quintic, zero qd/qdd)."""
    t = [k[0] for k in knots]
    q = np.array([k[1] for k in knots])
    return JointTrajectoryData(ARM_JOINT_NAMES, t, q, np.zeros_like(q), np.zeros_like(q))


def grasp_and_lift(w, hold_s=0.2, lift_z=0.35):
    """Approach the bottle from above, close on the cap (TCP at z_B = 0.18), lift."""
    X_WB = w.bottle_pose()
    def X_WG(dz):
        return _X(R_WG_DOWN, X_WB[:3, 3] + [0, 0, dz])
    q0, _ = w.arm_state()
    q_pre, e1, _ = tcp_ik(w.sc, X_WG(0.28), q0)
    q_g, e2, _ = tcp_ik(w.sc, X_WG(0.18), q_pre)
    q_up, e3, _ = tcp_ik(w.sc, X_WG(lift_z), q_g)
    assert max(e1, e2, e3) < 1e-4
    tr = rest_to_rest([(0.0, q0), (1.0, q_pre), (1.8, q_g), (2.3, q_g), (3.1, q_up),
                       (3.1 + hold_s, q_up)])
    res = w.execute(tr, [GripperEvent(0.0, 'open', 0.08, 80.0), GripperEvent(1.85, 'close', 0.0, 80.0)])
    assert res.success, res.message
    return res, q_up


def test_free_flight_follows_the_parabola_within_1mm(world):
    world.reset()
    X = _X(_Ry(0.3), [1.0, 0.8, 0.5])
    s0 = world.spawn_free_bottle(X, [0.5, 8.0, 0.3], [2.0, 0.0, 2.0])
    I = np.diag(world.sc.bottle.inertia_com_kg_m2)
    L0 = s0.X_WB[:3, :3] @ I @ s0.X_WB[:3, :3].T @ s0.w_WB
    world.step(500)
    s = world.bottle_state()
    t = 500 * world.dt
    assert abs(s.t - s0.t - t) < 1e-9
    err = np.linalg.norm(s.p_WBcm - (s0.p_WBcm + s0.v_WBcm * t + 0.5 * G_W * t * t))
    assert err < 1e-3                                   # 1 mm over 0.5 s (DESIGN: ballistic)
    assert np.linalg.norm(s.v_WBcm - (s0.v_WBcm + G_W * t)) < 1e-3
    L = s.X_WB[:3, :3] @ I @ s.X_WB[:3, :3].T @ s.w_WB  # no damping: angular momentum kept
    assert np.linalg.norm(L - L0) / np.linalg.norm(L0) < 0.005


def test_upright_bottle_at_rest_stays_upright(world):
    world.reset()
    X = _X(np.eye(3), world.target_center)
    world.spawn_free_bottle(X)
    out = world.run_until_settled(max_time_s=2.0)
    X1 = world.bottle_pose()
    assert np.linalg.norm(X1[:3, 3] - X[:3, 3]) < 1e-3   # < 1 mm drift
    assert out.tilt < math.radians(0.5)
    assert out.upright and out.on_target and out.failure_reason == 'wrong_flip_count'


@pytest.mark.parametrize('tilt_deg, falls', [(40.0, False), (50.0, True)])
def test_tipped_bottle_falls_only_past_its_balance_angle(world, tilt_deg, falls):
    """Balance angle atan(r / com_z) = atan(0.03 / 0.03) = 45 deg."""
    world.reset()
    r = world.sc.bottle.body_radius_m
    th = math.radians(tilt_deg)
    # Rest on the base edge at +x_B: that edge point sits on the platform top.
    p = world.target_center + np.array([-r * math.cos(th), 0.0, r * math.sin(th)])
    world.spawn_free_bottle(_X(_Ry(th), p))
    world.run_until_settled(max_time_s=3.0)
    tilt = math.degrees(math.acos(np.clip(world.bottle_pose()[2, 2], -1, 1)))
    if falls:
        assert tilt > 60.0       # lying (or hanging off the platform)
    else:
        assert tilt < 2.0        # back on its base


def test_grasp_lift_and_hold_5s_slip_below_1mm(world):
    world.reset()
    res, _ = grasp_and_lift(world, hold_s=5.0)
    slip_t, slip_r = world.slip_since_grasp()
    assert world.X_GB_grasp is not None
    assert 'finger' in world.bottle_contacts()
    assert world.bottle_pose()[2, 3] > 0.10              # lifted off the platform (top at z=0)
    assert slip_t < 1e-3                                 # < 1 mm slip over lift + 5 s hold
    assert slip_r < math.radians(1.0)
    assert abs(world.X_GB()[2, 3] - 0.18) < 2e-3         # held at the cap (TCP at z_B = 0.18)


def simple_throw(w):
    """Grasp, lift, then a fast shoulder/elbow swing forward releasing at its peak speed."""
    _, q_up = grasp_and_lift(w, hold_s=0.1, lift_z=0.40)
    q_a = q_up.copy()
    q_b = q_up.copy()
    q_b[1] += 0.7
    q_b[3] += 0.6
    T = 0.8
    t = np.linspace(0, T, 7)
    s = t / T
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5          # min-jerk
    dshape = (30 * s**2 - 60 * s**3 + 30 * s**4) / T
    ddshape = (60 * s - 180 * s**2 + 120 * s**3) / T**2
    dq = q_b - q_a
    tr = JointTrajectoryData(ARM_JOINT_NAMES, t, q_a + np.outer(shape, dq), np.outer(dshape, dq),
                             np.outer(ddshape, dq))
    return w.execute(tr, [GripperEvent(0.38, 'open', 0.06, 80.0, is_release=True)], is_throw=True)


def test_same_seed_replays_within_1mm(world):
    finals = []
    for _ in range(2):
        world.reset(randomize=True, seed=7)
        res = simple_throw(world)
        assert res.success, res.message
        assert res.outcome is not None and res.release_actual is not None
        finals.append(world.bottle_pose())
    assert np.linalg.norm(finals[0][:3, 3] - finals[1][:3, 3]) < 1e-3
    assert np.linalg.norm(finals[0][:3, :3] - finals[1][:3, :3]) < 1e-3


def test_camera_deprojects_cap_top_within_2mm(world):
    world.reset()
    rgb, depth, X_WC = world.render_camera(noise=False)
    model = world.camera_model
    assert rgb.shape == (model.height, model.width, 3) and depth.shape == (model.height, model.width)
    cap_top_B = [0.0, 0.0, world.sc.bottle.cap_top_z_m, 1.0]
    p_W = (world.bottle_pose() @ cap_top_B)[:3]
    p_C = (np.linalg.inv(X_WC) @ np.r_[p_W, 1.0])[:3]
    u, v = project(p_C, model)
    ui, vi = int(round(float(u))), int(round(float(v)))
    assert 0 <= ui < model.width and 0 <= vi < model.height
    z = float(depth[vi, ui])
    p_W_est = (X_WC @ np.r_[deproject(ui, vi, z, model), 1.0])[:3]
    assert np.linalg.norm(p_W_est - p_W) < 2e-3       # pixel rounding + depth buffer


def test_bad_trajectories_rejected_and_world_keeps_working(world):
    world.reset()
    X0 = world.bottle_pose()
    q0, _ = world.arm_state()
    q1 = q0 + 0.1
    good = rest_to_rest([(0.0, q0), (1.0, q1)])
    cases = {
        'joint_names': JointTrajectoryData(['a'] + ARM_JOINT_NAMES[1:], good.t, good.q),
        'is not after': JointTrajectoryData(ARM_JOINT_NAMES, [0.0, 0.0], good.q),
        'not finite': JointTrajectoryData(ARM_JOINT_NAMES, good.t, np.vstack([q0, q1 * np.nan])),
        'exceeds the limit': JointTrajectoryData(ARM_JOINT_NAMES, good.t, good.q,
                                                 np.vstack([np.zeros(7), np.full(7, 5.0)])),
        'interpolated velocity': rest_to_rest([(0.0, q0), (0.2, q0 + 0.5)]),
        'outside': rest_to_rest([(0.0, q0), (1.0, q0 + np.r_[0, 3.0, 0, 0, 0, 0, 0])]),
        'from the current': rest_to_rest([(0.0, q0 + 0.3), (1.0, q1)]),
    }
    t0 = world.t
    for expect, tr in cases.items():
        res = world.execute(tr, [])
        assert not res.success and expect in res.message, (expect, res.message)
    bad_events = {     # against this gripper's limits, or not a GripperEvent
        'force_n 200.0 outside [0, 80.0] N': [GripperEvent(0.1, 'close', 0.0, 200.0)],
        'width_m 0.5 outside': [GripperEvent(0.1, 'open', 0.5, 10.0)],
        'gripper event 1: expected a GripperEvent, got tuple': [GripperEvent(0.1, 'open'),
                                                                (0.2, 'open', 0.05, 10.0, False)],
        'more than one is_release': [GripperEvent(0.1, 'open', is_release=True),
                                     GripperEvent(0.2, 'open', is_release=True)],
    }
    for expect, ev in bad_events.items():
        res = world.execute(good, ev)
        assert not res.success and expect in res.message, (expect, res.message)
    res = world.execute(good, [], is_throw=True)
    assert not res.success and 'is_release' in res.message
    assert world.t == t0                                  # nothing was simulated
    assert np.abs(world.arm_state()[0] - q0).max() < 1e-9
    res = world.execute(good, [])
    assert res.success and res.max_tracking_error < 0.01
    assert np.abs(world.arm_state()[0] - q1).max() < 0.005
    assert np.linalg.norm(world.bottle_pose()[:3, 3] - X0[:3, 3]) < 1e-3


def test_bad_resets_rejected_and_world_unchanged(world):
    world.reset()
    X0 = world.bottle_pose()
    target0 = world.target_center.copy()
    off = _X(np.eye(3), world.start_center + [0.09, 0, 0])      # footprint over the edge
    nan_pose = np.full((4, 4), np.nan)
    for kwargs, field in (({'bottle_pose': nan_pose}, 'bottle_pose'),
                          ({'bottle_pose': off}, 'bottle_pose'),
                          ({'bottle_pose': _X(_Ry(0.5), world.start_center)}, 'bottle_pose'),
                          ({'target_xyz': [0.3, 0.0, 0.0]}, 'target_pose'),
                          ({'target_xyz': [np.nan, 0.0, 0.0]}, 'target_pose'),
                          ({'target_xyz': [0.55, 0.05, 0.0]}, 'target_pose')):
        with pytest.raises(WorldError, match=field):
            world.reset(**kwargs)
    assert np.allclose(world.bottle_pose(), X0) and np.allclose(world.target_center, target0)
    info = world.reset(target_xyz=[2.0, 0.5, 0.1], randomize=True, seed=3)
    assert np.allclose(world.target_center, [2.0, 0.5, 0.1])
    d = info['X_WB'][:2, 3] - world.start_center[:2]
    assert np.all(np.abs(d) <= world.sc.bottle.random_xy_offset_m + 1e-12)
    world.step(200)   # bottle rests on the start platform
    assert np.linalg.norm(world.bottle_pose()[:3, 3] - info['X_WB'][:3, 3]) < 1e-3
    assert np.allclose(world.reset(randomize=True, seed=3)['X_WB'], info['X_WB'])


def test_rate_paces_sim_time_against_wall_time(world):
    import time
    world.reset()
    world.set_rate(1.0)                 # real time: 0.5 s sim needs >= 0.5 s wall
    try:
        t = time.perf_counter()
        world.step(int(round(0.5 / world.dt)))
        wall = time.perf_counter() - t
    finally:
        world.set_rate(0.0)
    assert wall >= 0.495               # (the last 2 ms may be left un-slept)
    t = time.perf_counter()
    world.step(int(round(0.5 / world.dt)))     # as fast as possible: no sleeping
    assert time.perf_counter() - t < wall
    with pytest.raises(WorldError, match='rate'):
        world.set_rate(float('nan'))


def test_bottle_flying_into_the_robot_is_hit_robot(world):
    world.reset()
    X_WG = world.X_WG()
    X = _X(np.eye(3), X_WG[:3, 3] + [0.0, 0.4, 0.0])
    world.spawn_free_bottle(X, [0, 0, 0], [0.0, -3.0, 0.5], ignore_robot=False)
    out = world.run_until_settled()
    assert out.first_impact_with == 'robot' and out.failure_reason == 'hit_robot'
    assert not out.success


def test_throw_without_a_grasp_is_dropped_before_release(world):
    world.reset()
    q0, _ = world.arm_state()
    q1 = q0.copy()
    q1[1] -= 0.3                          # lift the empty gripper away
    res = world.execute(rest_to_rest([(0.0, q0), (1.0, q1)]),
                        [GripperEvent(0.5, 'open', 0.08, 80.0, is_release=True)], is_throw=True)
    assert res.success
    assert res.outcome.failure_reason == 'dropped_before_release'
    assert math.isnan(res.slip_translation)


@pytest.mark.parametrize('over_deg, reason', [(0.0, 'fell_over'), (15.0, '')])
def test_spawned_one_flip_throw_is_judged(world, over_deg, reason):
    """A free bottle launched upright with one flip (+ over_deg) in 0.7 s onto
    the target: landing exactly upright falls over, 15 deg over-rotated
    (leading edge first) stands (DESIGN.md, 'measured warning')."""
    world.reset()
    T = 0.7
    p_land_cm = world.target_center + [0.0, 0.0, world.sc.bottle.com_z_m]
    p0_cm = p_land_cm + [-0.75, 0.0, 0.3]
    v = (p_land_cm - p0_cm - 0.5 * G_W * T * T) / T
    w_y = (2 * math.pi + math.radians(over_deg)) / T
    X = _X(np.eye(3), p0_cm - [0.0, 0.0, world.sc.bottle.com_z_m])
    world.spawn_free_bottle(X, [0.0, w_y, 0.0], v)
    out = world.run_until_settled()
    assert out.failure_reason == reason, out.summary()
    assert abs(out.flight_time - T) < 0.01                       # s
    assert abs(math.degrees(out.flip_angle) - (360 + over_deg)) < 1.0
    assert abs(math.degrees(out.impact_angle) - over_deg) < 1.5   # last flight step before contact
    assert out.success == (reason == '')


def test_gripper_event_checks_its_fields_on_construction():
    """One event type, validated where it is built: each bad field is named."""
    cases = {"command 'squeeze' is not 'open' or 'close'": dict(command='squeeze'),
             'time_from_start_s = nan must be finite': dict(time_from_start_s=float('nan')),
             'time_from_start_s = -0.1 must be finite and >= 0': dict(time_from_start_s=-0.1),
             'width_m = inf': dict(width_m=float('inf')),
             'force_n must be a number': dict(force_n='strong'),
             'is_release needs an open command': dict(command='close', is_release=True),
             'is_release must be a bool': dict(is_release='yes')}
    for expect, bad in cases.items():
        kw = dict(time_from_start_s=0.1, command='open', width_m=0.05, force_n=10.0, is_release=False)
        kw.update(bad)
        with pytest.raises(TrajectoryError, match=expect.replace('(', r'\(')):
            GripperEvent(**kw)
    e = GripperEvent(1, 'close', force_n=np.float64(20))
    assert (e.time_from_start_s, e.width_m, e.force_n, e.is_release) == (1.0, 0.0, 20.0, False)
    assert all(type(v) is float for v in (e.time_from_start_s, e.width_m, e.force_n))


def test_opening_pads_drop_their_contacts_and_anchors(world):
    """gripper.pad_contact_reset: 2 ms after the fingers start to open nothing of
    the robot touches the cap (pads 0.4 mm off it; PyBullet's cached, possibly
    stale, anchored points are gone), the pads are unanchored until the next
    close, and the bottle-finger pairs collide again (the filter lasts one step)."""
    world.reset()
    grasp_and_lift(world, hold_s=0.1)
    assert 'finger' in world.bottle_contacts() and world._pad_anchors
    world.gripper.open()
    world.step(int(round(0.002 / world.dt)))
    assert 'robot' not in world.bottle_contacts()
    assert not world._pad_anchors and not world._pad_filter_step
    world.gripper.close()
    world.step(1)
    assert world._pad_anchors
    world.step(int(round(0.06 / world.dt)))   # the fingers close again on the (slightly fallen) cap ...
    assert 'finger' in world.bottle_contacts()
    assert world.gripper.width() > 0.018   # ... and stop on it: the pairs collide again (cap 20 mm)


def test_controller_runs_at_its_rate_under_faster_physics(world):
    """sim.physics_rate_hz 2000, control_rate_hz 1000: the computed torque is
    held over two physics steps (the KUKA's 1 kHz loop), then recomputed."""
    assert world.control_every == 2 and abs(world.dt - 0.0005) < 1e-12
    world.reset()
    q0, _ = world.arm_state()
    z = np.zeros(7)
    taus = []
    for k in range(6):
        world.control_step(q0 + 0.05 * (k + 1), z, z)    # a reference that moves every step
        taus.append(world.tau_applied.copy())
    assert np.array_equal(taus[0], taus[1]) and np.array_equal(taus[2], taus[3])
    assert not np.allclose(taus[1], taus[2], atol=1e-6) and not np.allclose(taus[3], taus[4], atol=1e-6)


def _pad_normal_angles_deg(w):
    """Angle of each bottle-pad contact normal to the pads' normal x_G, deg."""
    x_G = w.X_WG()[:3, 0]
    return [math.degrees(math.acos(min(1.0, abs(float(np.dot(c[7], x_G))))))
            for c in p.getContactPoints(w.bottle, w.robot, physicsClientId=w.client)
            if c[4] in w.finger_link_ids]


def test_motion_of_a_holding_gripper_starts_with_fresh_pad_contacts(world):
    """gripper.pad_contact_reset: PyBullet keeps an anchored pad contact's
    world-frame normal while the wrist turns. The motion back from a tilted
    hold (joint 6 -0.7 rad) starts with contacts made there, so back at the
    start pose their normals are > 20 deg off the pads' normal x_G (measured
    39-88 deg). The next commanded motion drops them for one physics step
    first: its pads push along their own normal (< 2 deg), and the refresh
    moves the bottle in the grasp by < 0.2 mm and 0.2 deg."""
    world.reset()
    _, q_up = grasp_and_lift(world, hold_s=0.1)
    q_tilt = q_up.copy()
    q_tilt[5] = q_up[5] - 0.7
    for q_goal in (q_tilt, q_up):
        res = world.execute(rest_to_rest([(0.0, world.arm_state()[0]), (1.5, q_goal), (2.5, q_goal)]), [])
        assert res.success, res.message
    assert max(_pad_normal_angles_deg(world)) > 20.0          # stale normals left by the tilt
    slip0 = np.array(world.slip_since_grasp())
    res = world.execute(rest_to_rest([(0.0, q_up), (0.2, q_up)]), [])
    assert res.success, res.message
    angles = _pad_normal_angles_deg(world)
    assert len(angles) >= 2 and max(angles) < 2.0, angles
    moved = np.array(world.slip_since_grasp()) - slip0
    assert abs(moved[0]) < 2e-4 and abs(moved[1]) < math.radians(0.2), moved
    assert 'finger' in world.bottle_contacts()
