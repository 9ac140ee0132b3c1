"""Joint trajectories as plain arrays, their interpolation, and the timed
gripper events that go with them.

The planners produce knots (t, q, qd[, qdd]); the simulator's controller
samples them at 1 kHz. Between knots: quintic Hermite when accelerations are
given (continuous acceleration, what a computed-torque controller wants),
cubic Hermite otherwise. A motion's gripper commands are `GripperEvent`s on
the same time axis (s from the trajectory's start). No ROS import.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bottleflip_core.request_limits import fmt

# The gripper commands of a GripperEvent (GripperEvent.msg: OPEN=0, CLOSE=1).
GRIPPER_COMMANDS = ('open', 'close')


class TrajectoryError(ValueError):
    """A malformed trajectory or gripper event; the message names the point
    or field and the reason."""


@dataclass(frozen=True)
class GripperEvent:
    """A timed gripper command on a trajectory's time axis (GripperEvent.msg).

    time_from_start_s: s from the trajectory's start, finite, >= 0.
    command: 'open' | 'close'.
    width_m: OPEN: pad-to-pad opening to open to (m, 0 = the gripper's
      maximum); CLOSE: ignored (the fingers close until the force is reached).
    force_n: force limit (N, each jaw; 0 = the gripper's maximum).
    is_release: the OPEN that releases the bottle in a throw.

    Checked on construction (TrajectoryError naming the field); the limits of a
    particular gripper (max width and force) are checked by the simulator."""

    time_from_start_s: float
    command: str
    width_m: float = 0.0
    force_n: float = 0.0
    is_release: bool = False

    def __post_init__(self):
        for name in ('time_from_start_s', 'width_m', 'force_n'):
            v = getattr(self, name)
            try:
                v = float(v)
            except (TypeError, ValueError):
                raise TrajectoryError(f'gripper event: {name} must be a number, got {fmt(v)}') from None
            if not math.isfinite(v) or v < 0:
                raise TrajectoryError(f'gripper event: {name} = {fmt(v)} must be finite and >= 0')
            object.__setattr__(self, name, v)
        if self.command not in GRIPPER_COMMANDS:
            raise TrajectoryError(f"gripper event: command '{fmt(self.command)}' is not 'open' or 'close'")
        if not isinstance(self.is_release, (bool, np.bool_)):
            raise TrajectoryError(f'gripper event: is_release must be a bool, got {fmt(self.is_release)}')
        object.__setattr__(self, 'is_release', bool(self.is_release))
        if self.is_release and self.command != 'open':
            raise TrajectoryError('gripper event: is_release needs an open command')


@dataclass
class JointTrajectoryData:
    """Knots of a joint trajectory. t: (N,) s from start, strictly increasing,
    t[0] >= 0; q, qd, qdd: (N, n) rad, rad/s, rad/s^2 (qd/qdd may be None)."""

    joint_names: list
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray | None = None
    qdd: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.t = np.asarray(self.t, float)
        self.q = np.atleast_2d(np.asarray(self.q, float))
        if self.qd is not None:
            self.qd = np.atleast_2d(np.asarray(self.qd, float))
        if self.qdd is not None:
            self.qdd = np.atleast_2d(np.asarray(self.qdd, float))

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def validate(self, q_lower=None, q_upper=None, qd_max=None, expected_names=None) -> None:
        """Raise TrajectoryError naming the first bad point and why."""
        n = len(self.joint_names)
        if expected_names is not None:
            missing = [j for j in expected_names if j not in self.joint_names]
            extra = [j for j in self.joint_names if j not in expected_names]
            if missing or extra:
                raise TrajectoryError(f'joint_names: missing {fmt(missing)}, unknown {fmt(extra)}')
        if len(self.t) == 0:
            raise TrajectoryError('trajectory has no points')
        if self.q.shape != (len(self.t), n):
            raise TrajectoryError(f'positions: expected {len(self.t)} x {n}, got {self.q.shape}')
        for name, a in (('velocities', self.qd), ('accelerations', self.qdd)):
            if a is not None and a.shape != self.q.shape:
                raise TrajectoryError(f'{name}: expected {self.q.shape}, got {a.shape}')
        for i in range(len(self.t)):
            if not np.isfinite(self.t[i]) or self.t[i] < 0:
                raise TrajectoryError(f'point {i}: time_from_start {fmt(self.t[i])} is not a finite value >= 0')
            if i and self.t[i] <= self.t[i - 1]:
                raise TrajectoryError(f'point {i}: time_from_start {self.t[i]:.6g} s is not after '
                                      f'point {i - 1} ({self.t[i - 1]:.6g} s)')
            for name, a in (('position', self.q), ('velocity', self.qd), ('acceleration', self.qdd)):
                if a is not None and not np.all(np.isfinite(a[i])):
                    j = int(np.flatnonzero(~np.isfinite(a[i]))[0])
                    raise TrajectoryError(f'point {i}: {name} of {self.joint_names[j]} is not finite')
            if q_lower is not None:
                bad = np.flatnonzero((self.q[i] < q_lower - 1e-6) | (self.q[i] > q_upper + 1e-6))
                if bad.size:
                    j = int(bad[0])
                    raise TrajectoryError(
                        f'point {i}: position of {self.joint_names[j]} = {fmt(self.q[i, j])} rad outside '
                        f'[{q_lower[j]:.4f}, {q_upper[j]:.4f}]')
            if qd_max is not None and self.qd is not None:
                bad = np.flatnonzero(np.abs(self.qd[i]) > qd_max * (1 + 1e-3))
                if bad.size:
                    j = int(bad[0])
                    raise TrajectoryError(
                        f'point {i}: velocity of {self.joint_names[j]} = {fmt(self.qd[i, j])} rad/s exceeds '
                        f'the limit {qd_max[j]:.4f} rad/s')

    def reordered(self, names: list) -> 'JointTrajectoryData':
        idx = [self.joint_names.index(n) for n in names]
        pick = (lambda a: None if a is None else a[:, idx])
        return JointTrajectoryData(list(names), self.t.copy(), self.q[:, idx], pick(self.qd),
                                   pick(self.qdd), dict(self.meta))

    def sample(self, t: float):
        """(q, qd, qdd) at time t (s); held constant outside [t0, tN]."""
        ts = self.t
        if t <= ts[0] or len(ts) == 1:
            return self.q[0].copy(), np.zeros(self.q.shape[1]), np.zeros(self.q.shape[1])
        if t >= ts[-1]:
            qd = self.qd[-1].copy() if self.qd is not None else np.zeros(self.q.shape[1])
            return self.q[-1].copy(), qd * 0.0, np.zeros(self.q.shape[1])
        k = int(np.searchsorted(ts, t, side='right') - 1)
        h = ts[k + 1] - ts[k]
        s = (t - ts[k]) / h
        q0, q1 = self.q[k], self.q[k + 1]
        v0 = self.qd[k] if self.qd is not None else (q1 - q0) / h * 0
        v1 = self.qd[k + 1] if self.qd is not None else (q1 - q0) / h * 0
        if self.qd is None:  # linear interpolation of positions (first-order hold)
            v = (q1 - q0) / h
            return q0 + s * (q1 - q0), v, np.zeros_like(v)
        if self.qdd is not None:
            a0, a1 = self.qdd[k], self.qdd[k + 1]
            return quintic_hermite(q0, v0, a0, q1, v1, a1, h, s)
        return cubic_hermite(q0, v0, q1, v1, h, s)


def cubic_hermite(q0, v0, q1, v1, h, s):
    """Cubic Hermite segment of duration h (s) from (q0, v0) to (q1, v1) at
    normalised time s in [0, 1]: returns (q, qd, qdd) in the joints' units."""
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    h01 = -2 * s**3 + 3 * s**2
    h11 = s**3 - s**2
    q = h00 * q0 + h10 * h * v0 + h01 * q1 + h11 * h * v1
    d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
    qd = (d00 * q0 + d10 * h * v0 + d01 * q1 + d11 * h * v1) / h
    e00, e10, e01, e11 = 12 * s - 6, 6 * s - 4, -12 * s + 6, 6 * s - 2
    qdd = (e00 * q0 + e10 * h * v0 + e01 * q1 + e11 * h * v1) / h**2
    return q, qd, qdd


def quintic_hermite(q0, v0, a0, q1, v1, a1, h, s):
    """Quintic Hermite segment of duration h (s) from (q0, v0, a0) to
    (q1, v1, a1) at normalised time s in [0, 1]: returns (q, qd, qdd)."""
    # Coefficients of p(s) = sum c_i s^i on s in [0,1] with derivatives scaled by h.
    V0, V1, A0, A1 = v0 * h, v1 * h, a0 * h * h, a1 * h * h
    c0, c1, c2 = q0, V0, A0 / 2
    c3 = 10 * (q1 - q0) - 6 * V0 - 4 * V1 - 1.5 * A0 + 0.5 * A1
    c4 = -15 * (q1 - q0) + 8 * V0 + 7 * V1 + 1.5 * A0 - A1
    c5 = 6 * (q1 - q0) - 3 * V0 - 3 * V1 - 0.5 * A0 + 0.5 * A1
    q = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
    dq = c1 + s * (2 * c2 + s * (3 * c3 + s * (4 * c4 + s * 5 * c5)))
    ddq = 2 * c2 + s * (6 * c3 + s * (12 * c4 + s * 20 * c5))
    return q, dq / h, ddq / (h * h)


def sample_knots(traj: JointTrajectoryData, ts: np.ndarray):
    """traj.sample at every time of ts (s, sorted, within [t0, tN]) at once:
    (Q, QD, QDD), len(ts) x 7; the same quintic Hermite, vectorised (the swing's
    dense check and flight check sample every 2 ms with it)."""
    t = traj.t
    ts = np.asarray(ts, float)
    k = np.clip(np.searchsorted(t, ts, side='right') - 1, 0, len(t) - 2)
    h = (t[k + 1] - t[k])[:, None]
    s = np.clip((ts - t[k])[:, None] / h, 0.0, 1.0)
    Q, QD, QDD = quintic_hermite(traj.q[k], traj.qd[k], traj.qdd[k], traj.q[k + 1], traj.qd[k + 1],
                                 traj.qdd[k + 1], h, s)
    # traj.sample holds the end point at rest, with zero acceleration, at t >= tN
    end = ts >= t[-1]
    Q[end], QD[end], QDD[end] = traj.q[-1], 0.0, 0.0
    return Q, QD, QDD
