"""The steps' shared pieces (no ROS): the observation move and the cap frame."""
import numpy as np
import pytest

from bottleflip_core.scenario import ARM_JOINT_NAMES, load_scenario
from bottleflip_executive.throw_steps import OBSERVE_LIMIT_FRACTION, cap_frame_W, observation_move

SC = load_scenario()


def test_no_move_when_at_the_observation_pose():
    assert observation_move(SC, SC.home_q) is None
    assert observation_move(SC, SC.home_q + 0.009) is None


def test_observation_move_reaches_home_within_the_limits():
    q0 = SC.home_q + np.array([0.3, -0.2, 0.1, 0.25, 0.0, -0.3, 0.5])
    tr = observation_move(SC, q0)
    assert tr.joint_names == ARM_JOINT_NAMES
    assert np.allclose(tr.q[0], q0, atol=1e-12) and np.allclose(tr.q[-1], SC.home_q, atol=1e-12)
    assert np.allclose(tr.qd[[0, -1]], 0.0, atol=1e-12)           # rest to rest
    assert np.all(np.abs(tr.qd) <= OBSERVE_LIMIT_FRACTION * SC.velocity_limits * (1 + 1e-6))
    assert np.all(np.abs(tr.qdd) <= OBSERVE_LIMIT_FRACTION * SC.acceleration_limits * (1 + 1e-6))


@pytest.mark.parametrize('axis', [[0.0, 0.0, 1.0], [0.1, -0.05, 0.99], [0.0, 1.0, 0.0], [0.0, -2.0, 0.0]])
def test_cap_frame_has_z_along_the_bottle_axis(axis):
    p = np.array([0.55, -0.02, 0.19])
    X = cap_frame_W(p, axis)
    R = X[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    assert np.allclose(R[:, 2], np.asarray(axis) / np.linalg.norm(axis), atol=1e-12)
    assert np.array_equal(X[:3, 3], p) and np.array_equal(X[3], [0, 0, 0, 1])


def _held(tm, m=0.47, com_up=0.0):
    """sample(settle, duration) of a fake arm holding a bottle of mass m whose
    COM is 0.144 m below the TCP (com_up m higher while cap-down), and the
    log of every call."""
    log = []
    state = {'q': None}
    R_GB = np.diag([1.0, -1.0, -1.0])

    def move(q):
        log.append(('move', np.array(q, float)))
        state['q'] = np.array(q, float)

    def sample(settle_s, sample_s):
        log.append(('sample', settle_s, sample_s))
        if sample_s == 0.0:
            return None
        q, qf = state['q'], np.array([0.01, 0.01])
        tm.pin.framesForwardKinematics(tm.model, tm.data, tm._q(q, qf))
        z_W = np.asarray(tm.data.oMf[tm.frame].rotation) @ R_GB[:, 2]
        c_G = np.array([0.0, 0.0, 0.144 - (com_up if z_W[2] < 0 else 0.0)])
        tau = tm.gravity(q, qf) + tm.regressor(q, qf) @ np.r_[m, m * c_G]
        return q, qf, tau
    return move, sample, log


def test_identification_holds_base_down_then_cap_down_and_comes_back():
    """identify_held_bottle with 'water': four base-down holds, two cap-down,
    back to the lift pose, then a sample-free wait for the water to run back;
    the estimate and the shift come from those holds (exact torques: the
    shift within 1e-6 m)."""
    from bottleflip_core.robot_model import pinocchio_model
    from bottleflip_executive.throw_steps import identify_held_bottle
    from bottleflip_planner.payload_id import WATER_HOLD_SETTLE_S, TorqueModel
    tm = TorqueModel(pinocchio_model(SC, fingers_m=None))
    lo, hi = np.asarray(tm.model.lowerPositionLimit)[:7], np.asarray(tm.model.upperPositionLimit)[:7]
    q_lift = np.array([-0.057, 0.356, -0.015, -1.642, 0.042, 1.149, -0.047])
    X_GB = np.eye(4)
    X_GB[:3, :3] = np.diag([1.0, -1.0, -1.0])
    X_GB[:3, 3] = [0.0, 0.0, 0.18]
    move, sample, log = _held(tm, com_up=0.012)
    ident = identify_held_bottle(SC, q_lift, lo, hi, 'water', move, sample, tm, X_GB)
    moves = [e[1] for e in log if e[0] == 'move']
    assert len(moves) == 7 and np.allclose(moves[-1], q_lift)
    assert log[-1] == ('sample', WATER_HOLD_SETTLE_S, 0.0)
    assert ident.estimate.mass_kg == pytest.approx(0.47, abs=1e-9)
    assert ident.fill.shift_m == pytest.approx(0.012, abs=1e-6) and not ident.fill_skipped


def test_without_room_for_the_cap_down_holds_the_fill_comes_from_the_mass():
    """Joint 6 without 1.72 rad of room either way: the mass-only holds, no
    fill estimate, and fill_skipped says why (the throw goes on with the fill
    the mass gives)."""
    from bottleflip_core.robot_model import pinocchio_model
    from bottleflip_executive.throw_steps import identify_held_bottle
    from bottleflip_planner.payload_id import TorqueModel
    tm = TorqueModel(pinocchio_model(SC, fingers_m=None))
    lo, hi = np.asarray(tm.model.lowerPositionLimit)[:7].copy(), np.asarray(tm.model.upperPositionLimit)[:7].copy()
    lo[5], hi[5] = -1.0, 1.6
    q_lift = np.array([-0.057, 0.356, -0.015, -1.642, 0.042, 0.3, -0.047])
    X_GB = np.eye(4)
    X_GB[:3, :3] = np.diag([1.0, -1.0, -1.0])
    X_GB[:3, 3] = [0.0, 0.0, 0.18]
    move, sample, log = _held(tm)
    ident = identify_held_bottle(SC, q_lift, lo, hi, 'water', move, sample, tm, X_GB)
    assert ident.fill is None and 'cannot turn the bottle cap-down' in ident.fill_skipped
    assert 'the fill comes from the mass' in ident.fill_skipped
    assert len([e for e in log if e[0] == 'move']) == 4
    assert ident.estimate.mass_kg == pytest.approx(0.47, abs=1e-9)
