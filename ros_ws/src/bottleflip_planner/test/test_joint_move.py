import numpy as np

from bottleflip_planner.kinematics.joint_move import joint_move, move_duration


def test_quintic_move_respects_limits_densely():
    v = np.array([1.7, 1.7, 1.7, 2.2, 2.4, 3.1, 3.1])
    a = np.full(7, 10.0)
    q0 = np.zeros(7)
    q1 = np.array([0.5, -0.4, 1.0, -1.2, 0.3, 0.8, -2.0])
    tr = joint_move([f'j{i}' for i in range(7)], q0, q1, v, a, limit_fraction=0.5)
    assert np.allclose(tr.q[0], q0) and np.allclose(tr.q[-1], q1, atol=1e-12)
    ts = np.linspace(0, tr.duration, 2000)
    samples = [tr.sample(t) for t in ts]
    qd = np.array([s[1] for s in samples])
    qdd = np.array([s[2] for s in samples])
    assert np.all(np.abs(qd) <= 0.5 * v * (1 + 1e-6)), np.abs(qd).max(axis=0) / v
    assert np.all(np.abs(qdd) <= 0.5 * a * (1 + 1e-3)), np.abs(qdd).max(axis=0) / a
    # the limiting joint reaches its bound (the move is as fast as allowed)
    assert np.max(np.abs(qd).max(axis=0) / (0.5 * v)) > 0.95 or np.max(np.abs(qdd).max(axis=0) / (0.5 * a)) > 0.95


def test_zero_move_has_minimum_duration():
    assert abs(move_duration(np.zeros(3), np.zeros(3), np.ones(3), np.ones(3)) - 0.2) < 1e-12
