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
