"""Controller and gripper tests: tracking of a fast swing within torque limits,
self-collision during a swing, velocity braking, finger coupling, grip force
limit, finite finger speed."""
import os
import sys

import numpy as np
from arm_ik import tcp_ik  # bench/tools (root conftest.py)
import pybullet as p
import pytest

from bottleflip_core.scenario import ARM_JOINT_NAMES, load_scenario
from bottleflip_core.trajectory import JointTrajectoryData
from bottleflip_sim.world import World


@pytest.fixture(scope='module')
def world():
    w = World(load_scenario(), rate=0.0)
    yield w
    w.close()


def fast_swing(q0, amplitude_rad, vel_limits, fraction=0.9):
    """Min-jerk out-and-back swing of every joint whose peak speed is
    `fraction` of its limit (rad, rad/s)."""
    amp = np.asarray(amplitude_rad, float)
    T = float(np.max(1.875 * np.abs(amp) / (fraction * vel_limits)))
    t = np.linspace(0, T, 9)
    s = t / T
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    d = (30 * s**2 - 60 * s**3 + 30 * s**4) / T
    dd = (60 * s - 180 * s**2 + 120 * s**3) / T**2
    q = q0 + np.outer(shape, amp)
    tr_out = (t, q, np.outer(d, amp), np.outer(dd, amp))
    # hold 50 ms at the far end (a knot at rest)
    t2 = np.concatenate([t, [T + 0.05], T + 0.05 + t[1:]])
    q2 = np.vstack([q, q[-1], q[-1] - np.outer(shape[1:], amp)])
    qd2 = np.vstack([tr_out[2], np.zeros(7), -np.outer(d[1:], amp)])
    qdd2 = np.vstack([tr_out[3], np.zeros(7), -np.outer(dd[1:], amp)])
    return JointTrajectoryData(ARM_JOINT_NAMES, t2, q2, qd2, qdd2)


sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))


def test_fast_swing_tracks_within_2mrad_and_respects_torque_limits(world):
    world.reset()
    q0, _ = world.arm_state()
    amp = np.array([1.0, -0.5, 0.8, 0.5, 0.8, -0.8, 0.8])
    tr = fast_swing(q0, amp, world.sc.velocity_limits)
    applied, contacts = [], []

    def hook(w):
        applied.append([s[3] for s in p.getJointStates(w.robot, w.arm_idx, physicsClientId=w.client)])
        contacts.extend(w.robot_self_contacts())
    world.step_hooks.append(hook)
    try:
        res = world.execute(tr, [])
    finally:
        world.step_hooks.clear()
    assert res.success, res.message
    assert not contacts and res.self_collision_steps == 0
    assert res.max_tracking_error < 0.002                      # rad, peak speeds at 90 % of limits
    tau = np.abs(np.asarray(applied))
    assert np.all(tau <= world.sc.torque_limits * (1 + 1e-9))  # never above the profile's limits
    assert np.abs(world.arm_state()[0] - q0).max() < 0.002     # back home


def test_self_collision_of_a_folding_wrist_shows_up(world):
    """Joint 6 driven to 2.04 rad folds link 7 onto link 5: the contact must
    exist in the simulation (and disturb the tracking)."""
    world.reset()
    q0, _ = world.arm_state()
    tr = fast_swing(q0, np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.8, 0.0]), world.sc.velocity_limits)
    contacts = set()
    world.step_hooks.append(lambda w: contacts.update(w.robot_self_contacts()))
    try:
        res = world.execute(tr, [])
    finally:
        world.step_hooks.clear()
    assert ('lbr_iiwa_link_5', 'lbr_iiwa_link_7') in contacts
    assert ('lbr_iiwa_link_5', 'lbr_iiwa_link_7') in res.self_collision_pairs
    assert res.self_collision_steps > 10                       # reported in the result too
    assert res.max_tracking_error > 0.01                       # blocked by the contact (rad)


def test_dense_sampling_matches_trajectory_sample():
    from bottleflip_sim.world import sample_dense
    rng = np.random.default_rng(1)
    t = np.array([0.1, 0.4, 0.9, 1.5])
    q = rng.normal(size=(4, 7))
    for qd, qdd in ((None, None), (rng.normal(size=(4, 7)), None),
                    (rng.normal(size=(4, 7)), rng.normal(size=(4, 7)))):
        tr = JointTrajectoryData(ARM_JOINT_NAMES, t, q, qd, qdd)
        times = np.linspace(0.0, 1.7, 171)
        Q, QD, QDD = sample_dense(tr, times)
        for i, ti in enumerate(times):
            q1, qd1, qdd1 = tr.sample(float(ti))
            assert np.abs(Q[i] - q1).max() < 1e-12 and np.abs(QD[i] - qd1).max() < 1e-9
            assert np.abs(QDD[i] - qdd1).max() < 1e-6


def test_torques_clip_and_overspeed_brakes(world):
    world.reset()
    c = world.controller
    q, qd = world.arm_state()
    qf, qdf = world.gripper.state()
    out = c.compute(q, qd, q + 1.0, qd, np.zeros(7), qf, qdf)   # 1 rad error on every joint
    assert out.torque_saturated
    assert np.all(np.abs(out.tau) <= world.sc.torque_limits + 1e-12)
    over = np.zeros(7)
    over[3] = world.sc.velocity_limits[3] * 1.2                   # joint 4 too fast, forwards
    out = c.compute(q, over, q, over, np.zeros(7), qf, qdf)       # reference says keep going
    assert out.velocity_limited
    out_ok = c.compute(q, over * 0, q, over * 0, np.zeros(7), qf, qdf)
    assert out.tau[3] < out_ok.tau[3] - 1.0                       # braking torque on joint 4 (N m)


def _lift_bottle(world):
    import test_world
    return test_world.grasp_and_lift(world, hold_s=0.3)


def test_grip_force_at_most_the_limit_and_fingers_symmetric(world):
    world.reset()
    _lift_bottle(world)
    left, right = world.finger_idx
    f_left = sum(cp[9] for cp in p.getContactPoints(world.bottle, world.robot, -1, left,
                                                       physicsClientId=world.client))
    f_right = sum(cp[9] for cp in p.getContactPoints(world.bottle, world.robot, -1, right,
                                                        physicsClientId=world.client))
    f_max = world.sc.gripper.max_force_n
    assert 0.8 * f_max < f_left < 1.05 * f_max               # squeezes with the commanded 80 N
    assert 0.8 * f_max < f_right < 1.05 * f_max
    q_f, _ = world.gripper.state()
    assert abs(q_f[0] - q_f[1]) < 5e-4                         # jaws coupled (< 0.5 mm asymmetry)
    assert abs(world.gripper.width() - 2 * world.sc.bottle.cap_radius_m) < 1e-3


def test_fingers_open_at_the_gripper_speed(world):
    world.reset()
    world.gripper.reset(0.02)
    world.step(5)
    t0 = world.t
    world.gripper.open(0.08)
    while world.gripper.width() < 0.02 + 0.95 * 0.06 and world.t - t0 < 1.0:
        world.step()
    t_open = world.t - t0
    t_ideal = 0.95 * 0.06 / world.sc.gripper.speed_m_s      # 0.136 s at 0.42 m/s
    assert t_ideal * 0.95 < t_open < t_ideal * 1.2
    world.step(300)
    assert abs(world.gripper.width() - 0.08) < 1e-3


def test_controller_dynamics_equal_the_simulated_robot(world):
    """Pinocchio RNEA of the controller vs. PyBullet's own inverse dynamics of
    the simulated robot (no payload): same URDF inertias, torques within 1e-6 N m."""
    world.reset()
    c = world.controller
    rng = np.random.default_rng(4)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7), rng.uniform(-3, 3, 7)
        qf = np.array([0.012, 0.012])
        tau_pin = c.inverse_dynamics(q, qd, qdd, qf, np.zeros(2))
        tau_pb = np.asarray(p.calculateInverseDynamics(
            world.robot, np.r_[q, qf].tolist(), np.r_[qd, 0, 0].tolist(), np.r_[qdd, 0, 0].tolist(),
            physicsClientId=world.client))[:7]
        assert np.abs(tau_pin - tau_pb).max() < 1e-6
    m, p_G, I_G = world.nominal_payload()
    c.set_payload(m, p_G, I_G)
    q = world.sc.home_q
    dtau = c.inverse_dynamics(q, np.zeros(7), np.zeros(7), qf, np.zeros(2))
    c.clear_payload()
    dtau -= c.inverse_dynamics(q, np.zeros(7), np.zeros(7), qf, np.zeros(2))
    # Static load of 0.5 kg hanging ~0.45 m in front of joint 2's axis: about m g 0.45 = 2.2 N m.
    assert 1.5 < abs(dtau[1]) < 3.0


def test_ik_helper_reaches_the_pose_in_the_simulated_robot(world):
    """tcp_ik (the planner's Pinocchio IK) vs. PyBullet's TCP link after executing the answer: < 1 mm."""
    world.reset()
    X_target = world.X_WG()
    X_target[:3, 3] += [0.05, 0.08, -0.06]
    q, pos_err, rot_err = tcp_ik(world.sc, X_target, world.arm_state()[0])
    assert pos_err < 1e-4 and rot_err < 1e-3
    q0, _ = world.arm_state()
    import test_world
    res = world.execute(test_world.rest_to_rest([(0.0, q0), (1.0, q), (1.3, q)]), [])
    assert res.success
    assert np.linalg.norm(world.X_WG()[:3, 3] - X_target[:3, 3]) < 1e-3
