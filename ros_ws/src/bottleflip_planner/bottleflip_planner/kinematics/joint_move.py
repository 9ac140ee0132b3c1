"""Point-to-point joint motion: a synchronised quintic rest-to-rest move that
respects the velocity and acceleration limits. No ROS import."""
from __future__ import annotations

import math

import numpy as np
from bottleflip_core.trajectory import JointTrajectoryData

# Peak |qd| and |qdd| of the rest-to-rest quintic s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5.
_QUINTIC_PEAK_VEL = 15.0 / 8.0
_QUINTIC_PEAK_ACC = 10.0 / math.sqrt(3.0)


def move_duration(q0, q1, v_max, a_max, min_duration_s: float = 0.2) -> float:
    """Shortest duration (s) of the quintic move q0 -> q1 (rad) within v_max
    (rad/s) and a_max (rad/s^2), per joint."""
    dq = np.abs(np.asarray(q1, float) - np.asarray(q0, float))
    t_v = _QUINTIC_PEAK_VEL * dq / np.asarray(v_max, float)
    t_a = np.sqrt(_QUINTIC_PEAK_ACC * dq / np.asarray(a_max, float))
    return float(max(min_duration_s, t_v.max(initial=0.0), t_a.max(initial=0.0)))


def joint_move(joint_names, q0, q1, v_max, a_max, limit_fraction: float = 0.5,
               knot_dt_s: float = 0.02) -> JointTrajectoryData:
    """Rest-to-rest move from q0 to q1 (rad) at `limit_fraction` of the limits,
    knots every knot_dt_s with q, qd, qdd."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    if q0.shape != q1.shape or not (np.all(np.isfinite(q0)) and np.all(np.isfinite(q1))):
        raise ValueError('joint_move: q0 and q1 must be finite vectors of the same size')
    T = move_duration(q0, q1, np.asarray(v_max) * limit_fraction, np.asarray(a_max) * limit_fraction)
    n = max(2, int(math.ceil(T / knot_dt_s)) + 1)
    tau = np.linspace(0.0, 1.0, n)
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    sd = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
    sdd = (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2
    d = q1 - q0
    return JointTrajectoryData(list(joint_names), tau * T, q0 + np.outer(s, d), np.outer(sd, d), np.outer(sdd, d))
