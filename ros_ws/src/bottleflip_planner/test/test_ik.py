"""Unit tests of bottleflip_planner.ik (no ROS)."""
import numpy as np
import pinocchio as pin
import pytest

from bottleflip_planner.kinematics.ik import fk, pose_error, solve_ik
from bottleflip_core import robot_model as rm
from bottleflip_core.scenario import load_scenario

TCP = rm.TCP_FRAME


@pytest.fixture(scope='module')
def model():
    return rm.pinocchio_model(load_scenario())


def test_fk_matches_pinocchio(model):
    q = load_scenario().home_q
    d = model.createData()
    pin.framesForwardKinematics(model, d, q)
    X = fk(model, TCP, q)
    assert np.abs(X - d.oMf[model.getFrameId(TCP)].homogeneous).max() < 1e-12


def test_round_trip_random_reachable_poses(model):
    """Poses of random configurations (inside 90 % of the joint ranges) are
    found again to 1e-5 m / 1e-4 rad, starting from the home configuration."""
    rng = np.random.default_rng(7)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    q_home = load_scenario().home_q
    n_ok = 0
    worst_pos = worst_rot = 0.0
    for _ in range(30):
        q_true = rng.uniform(mid - 0.9 * half, mid + 0.9 * half)
        X = fk(model, TCP, q_true)
        r = solve_ik(model, TCP, X, q_home, seed=3)
        dp, dr = pose_error(fk(model, TCP, r.q), X)
        assert dp == pytest.approx(r.pos_err_m, abs=1e-9)
        assert np.all(r.q >= lo - 1e-12) and np.all(r.q <= hi + 1e-12)
        if r.success:
            n_ok += 1
            worst_pos, worst_rot = max(worst_pos, dp), max(worst_rot, dr)
    assert n_ok == 30
    assert worst_pos <= 1e-5
    assert worst_rot <= 1e-4


def test_position_only(model):
    q_home = load_scenario().home_q
    X = np.eye(4)
    X[:3, 3] = [0.5, 0.2, 0.3]
    r = solve_ik(model, TCP, X, q_home, position_only=True)
    assert r.success
    assert np.linalg.norm(fk(model, TCP, r.q)[:3, 3] - X[:3, 3]) <= 1e-5


def test_unreachable_pose_reports_failure_and_error(model):
    """2.0 m from the base is beyond the arm's ~1.2 m reach: no success, and
    the reported error is at least the distance beyond the reach."""
    X = np.eye(4)
    X[:3, 3] = [2.0, 0.0, 0.3]
    r = solve_ik(model, TCP, X, load_scenario().home_q, restarts=2)
    assert not r.success
    assert r.pos_err_m > 0.5
    assert np.isfinite(r.rot_err_rad)


def test_deterministic_given_seed(model):
    X = fk(model, TCP, np.array([1.0, -0.5, 0.3, 1.2, -0.4, 0.8, 0.2]))
    # A start far away forces restarts.
    q0 = np.array([-2.5, 1.5, 2.5, -1.9, 2.5, -1.9, 2.9])
    r1 = solve_ik(model, TCP, X, q0, seed=11)
    r2 = solve_ik(model, TCP, X, q0, seed=11)
    assert r1.success and r2.success
    assert np.abs(r1.q - r2.q).max() == 0.0
    assert r1.iterations == r2.iterations


def test_respects_narrowed_limits(model):
    q_home = load_scenario().home_q
    lo = model.lowerPositionLimit.copy()
    hi = model.upperPositionLimit.copy()
    lo[0], hi[0] = -0.1, 0.1
    X = fk(model, TCP, q_home)
    r = solve_ik(model, TCP, X, q_home + 0.05, q_lower=lo, q_upper=hi)
    assert r.success
    assert -0.1 - 1e-12 <= r.q[0] <= 0.1 + 1e-12


def test_bad_inputs_raise(model):
    q_home = load_scenario().home_q
    with pytest.raises(ValueError, match='frame_name'):
        solve_ik(model, 'no_such_frame', np.eye(4), q_home)
    X = np.eye(4)
    X[0, 3] = np.nan
    with pytest.raises(ValueError, match='X_W_target'):
        solve_ik(model, TCP, X, q_home)
    with pytest.raises(ValueError, match='q_init'):
        solve_ik(model, TCP, np.eye(4), q_home[:6])
