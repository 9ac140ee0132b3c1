"""Executing a joint trajectory with timed gripper events in the 1 kHz loop.

`check_trajectory` and `check_gripper_events` reject bad input before
anything is simulated (TrajectoryError naming the point or event and the
reason). `TrajectoryRun` then drives a World through the motion, one
physics step per control step: gripper events fire at their time, the arm
follows the densely sampled references, tracking errors, slip, collisions
and (for a throw) the release and the bottle's flight are measured; after
the motion it waits for a throw to settle (ThrowMonitor, outcome.py) or for
the fingers to stop. No ROS import.

Limits (bottleflip_core.request_limits): a trajectory at most
MAX_TRAJECTORY_DURATION_S long with at most MAX_TRAJECTORY_POINTS points, at
most MAX_GRIPPER_EVENTS gripper events, each on the trajectory's time axis
(not after its last point). A `StopRequest` set from another thread (the
simulator's shutdown, an abort) ends a running execution at the next 1 kHz
step with success=False and the reason.

Joint angles rad, velocities rad/s, times s from the trajectory's start,
joints in ARM_JOINT_NAMES order; frames as in world.py.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bottleflip_core import request_limits as lim
from bottleflip_core.request_limits import fmt
from bottleflip_core.scenario import ARM_JOINT_NAMES
from bottleflip_core.trajectory import (GripperEvent, JointTrajectoryData, TrajectoryError, cubic_hermite,
                                        quintic_hermite)
from bottleflip_sim.outcome import BottleState, ThrowMonitor, ThrowOutcomeData

# A trajectory must start within this distance (rad) of the arm's current
# position: the controller would otherwise jump.
START_TOLERANCE_RAD = 0.02
# Dense re-check of the interpolated trajectory: sampled velocities may exceed
# the knots' by this fraction before the trajectory is rejected.
SAMPLED_VELOCITY_MARGIN = 0.02
# After a non-throw motion, wait at most this long (s) for moving fingers to stop.
GRIPPER_SETTLE_TIMEOUT_S = 0.5
# A held bottle that touches no finger for this long (s) before the release has been dropped.
DROP_DETECT_S = 0.02


@dataclass
class ExecutionResult:
    """Result of World.execute (see ExecuteTrajectory.srv). Tracking errors:
    max |q_ref - q| over the arm joints (rad), over the motion and at the
    bottle's separation from the fingers after the release command. Slip: bottle
    pose in the TCP frame G when the grip closed vs. at the release command
    (m, rad). release_command_state: bottle at the is_release open command;
    release_actual: bottle when it last touched the robot (free flight from
    there); release_water: a sloshing bottle's water (s m, sd m/s) then (None:
    rigid). duration: sim time (s)."""

    success: bool
    message: str = ''
    max_tracking_error: float = 0.0
    release_tracking_error: float = float('nan')
    release_actual: BottleState | None = None
    release_command_state: BottleState | None = None
    release_water: tuple | None = None
    slip_translation: float = float('nan')
    slip_rotation: float = float('nan')
    outcome: ThrowOutcomeData | None = None
    duration: float = 0.0
    start_time: float = float('nan')    # sim time of the trajectory's t = 0, s
    torque_saturated_steps: int = 0
    velocity_limited_steps: int = 0
    # Collisions during the motion: steps with robot self-contact (finger-finger
    # excluded) and the link pairs involved; steps in which the bottle touched
    # a robot link other than the fingers (e.g. the swing hit the arm).
    self_collision_steps: int = 0
    self_collision_pairs: tuple = ()
    bottle_arm_contact_steps: int = 0


class StopRequest:
    """A request, from any thread, to stop the execution that is running:
    set(reason) makes TrajectoryRun end at its next physics step (success
    False, message 'stopped at t=... s: <reason>'), and refuse to start while
    set; clear() withdraws it. (A str attribute: reads and writes are atomic.)"""

    def __init__(self):
        self._reason = None

    def set(self, reason: str) -> None:
        self._reason = str(reason)

    def clear(self) -> None:
        self._reason = None

    @property
    def reason(self) -> str | None:
        """The reason given to set(), None when no stop is requested."""
        return self._reason


def _water(world):
    """(s m, sd m/s) of a sloshing bottle's water, None for a rigid bottle."""
    s, sd = world.water_state()
    return None if s != s else (float(s), float(sd))


def sample_dense(traj: JointTrajectoryData, times: np.ndarray):
    """Vectorised JointTrajectoryData.sample: (q, qd, qdd) arrays of shape
    (len(times), n) at the times (s), with the same interpolation and the same
    hold-at-the-ends rule (zero velocity and acceleration outside [t0, tN])."""
    ts = traj.t
    times = np.asarray(times, float)
    n = traj.q.shape[1]
    Q = np.empty((len(times), n))
    QD = np.zeros((len(times), n))
    QDD = np.zeros((len(times), n))
    before = times <= ts[0]
    after = times >= ts[-1]
    Q[before] = traj.q[0]
    Q[after & ~before] = traj.q[-1]
    inside = ~(before | after)
    if len(ts) > 1 and np.any(inside):
        tt = times[inside]
        k = np.searchsorted(ts, tt, side='right') - 1
        h = (ts[k + 1] - ts[k])[:, None]
        s = ((tt - ts[k])[:, None]) / h
        q0, q1 = traj.q[k], traj.q[k + 1]
        if traj.qd is None:
            v = (q1 - q0) / h
            Q[inside], QD[inside] = q0 + s * (q1 - q0), v
        elif traj.qdd is not None:
            Q[inside], QD[inside], QDD[inside] = quintic_hermite(q0, traj.qd[k], traj.qdd[k], q1, traj.qd[k + 1],
                                                                 traj.qdd[k + 1], h, s)
        else:
            Q[inside], QD[inside], QDD[inside] = cubic_hermite(q0, traj.qd[k], q1, traj.qd[k + 1], h, s)
    return Q, QD, QDD


def check_trajectory(traj: JointTrajectoryData, q_now: np.ndarray, q_lower: np.ndarray, q_upper: np.ndarray,
                     qd_max: np.ndarray, dt: float) -> JointTrajectoryData:
    """Check a trajectory against the position limits q_lower/q_upper (rad),
    the velocity limits qd_max (rad/s; at the knots and in the interpolation
    sampled every dt s), the arm joint names and the arm's current position
    q_now (rad, within START_TOLERANCE_RAD). Returns it in ARM_JOINT_NAMES
    order; raises TrajectoryError naming the point and the reason."""
    if not isinstance(traj, JointTrajectoryData):
        raise TrajectoryError('trajectory: expected JointTrajectoryData')
    if len(traj.t) > lim.MAX_TRAJECTORY_POINTS:
        raise TrajectoryError(lim.over_limit('trajectory', len(traj.t), lim.MAX_TRAJECTORY_POINTS, '', 'points'))
    if len(traj.t) and np.all(np.isfinite(traj.t)) and traj.t[-1] > lim.MAX_TRAJECTORY_DURATION_S:
        raise TrajectoryError(lim.over_limit('trajectory', traj.t[-1], lim.MAX_TRAJECTORY_DURATION_S, 's', 'long'))
    if len(set(traj.joint_names)) != len(traj.joint_names):
        raise TrajectoryError(f'joint_names: duplicates in {fmt(traj.joint_names)}')
    traj.validate(q_lower=None, q_upper=None, qd_max=None, expected_names=ARM_JOINT_NAMES)
    tr = traj.reordered(ARM_JOINT_NAMES)
    tr.validate(q_lower=q_lower, q_upper=q_upper, qd_max=qd_max, expected_names=ARM_JOINT_NAMES)
    d = np.abs(tr.q[0] - q_now)
    if np.max(d) > START_TOLERANCE_RAD:
        j = int(np.argmax(d))
        raise TrajectoryError(f'point 0: position of {ARM_JOINT_NAMES[j]} = {fmt(tr.q[0, j])} rad is '
                              f'{fmt(d[j])} rad from the current {q_now[j]:.4f} rad '
                              f'(tolerance {START_TOLERANCE_RAD} rad)')
    vmax = qd_max * (1 + SAMPLED_VELOCITY_MARGIN)
    times = np.arange(tr.t[0], tr.t[-1], dt)
    Q, QD, _ = sample_dense(tr, times)
    bad_v = np.abs(QD) > vmax
    bad_q = (Q < q_lower - 1e-6) | (Q > q_upper + 1e-6)
    if np.any(bad_v):
        i, j = (int(v) for v in np.argwhere(bad_v)[0])
        t = times[i]
        k = int(np.searchsorted(tr.t, t, side='right') - 1)
        raise TrajectoryError(f'segment {k}->{k + 1} (t={t:.3f} s): interpolated velocity of '
                              f'{ARM_JOINT_NAMES[j]} = {QD[i, j]:.3f} rad/s exceeds the limit '
                              f'{qd_max[j]:.3f} rad/s')
    if np.any(bad_q):
        i, j = (int(v) for v in np.argwhere(bad_q)[0])
        raise TrajectoryError(f't={times[i]:.3f} s: interpolated position of {ARM_JOINT_NAMES[j]} = '
                              f'{Q[i, j]:.4f} rad outside [{q_lower[j]:.4f}, '
                              f'{q_upper[j]:.4f}]')
    return tr


def check_gripper_events(events, max_width_m: float, max_force_n: float, t_end_s: float | None = None) -> list:
    """The GripperEvents sorted by time (stable), after checking their number
    (at most request_limits.MAX_GRIPPER_EVENTS), each against the gripper's
    limits (width_m <= max_width_m m, force_n <= max_force_n N) and, with
    t_end_s (the trajectory's duration, s), its time (not after the last
    point), and that at most one is the release. Raises TrajectoryError
    naming the event's index and the reason."""
    events = list(events or [])
    if len(events) > lim.MAX_GRIPPER_EVENTS:
        raise TrajectoryError(lim.over_limit('gripper_events', len(events), lim.MAX_GRIPPER_EVENTS, '', 'events'))
    out = []
    for i, ev in enumerate(events):
        if not isinstance(ev, GripperEvent):
            raise TrajectoryError(f'gripper event {i}: expected a GripperEvent, got {type(ev).__name__}')
        if ev.width_m > float(max_width_m) + 1e-9:
            raise TrajectoryError(f'gripper event {i}: width_m {fmt(ev.width_m)} outside [0, {max_width_m}] m')
        if ev.force_n > float(max_force_n) + 1e-9:
            raise TrajectoryError(f'gripper event {i}: force_n {fmt(ev.force_n)} outside [0, {max_force_n}] N')
        if t_end_s is not None and ev.time_from_start_s > float(t_end_s) + lim.GRIPPER_EVENT_AFTER_END_S + 1e-9:
            raise TrajectoryError(f'gripper event {i}: time_from_start {fmt(ev.time_from_start_s)} s is after the '
                                  f'trajectory\'s last point ({fmt(t_end_s)} s)')
        out.append(ev)
    if sum(e.is_release for e in out) > 1:
        raise TrajectoryError('gripper events: more than one is_release event')
    return sorted(out, key=lambda e: e.time_from_start_s)


class TrajectoryRun:
    """One execution of a checked trajectory `tr` (ARM_JOINT_NAMES order) with
    checked, time-sorted gripper `events` on `world` (a World: control_step,
    update_grip, state and contact queries). `monitor`: the ThrowMonitor of a
    throw, None for any other motion. `run()` simulates and returns the
    ExecutionResult (duration not yet filled in: the caller's clock).
    stop: a StopRequest checked every step (None: world.stop_request if the
    world has one)."""

    def __init__(self, world, tr: JointTrajectoryData, events: list, monitor: ThrowMonitor | None,
                 stop: StopRequest | None = None):
        self.world = world
        self.tr = tr
        self.pending = list(events)
        self.monitor = monitor
        self.stop = stop if stop is not None else getattr(world, 'stop_request', None)
        self.res = ExecutionResult(success=True)
        self.release_err_pending = False   # release commanded, bottle still touches the robot
        self.self_pairs = set()

    def run(self) -> ExecutionResult:
        w, res = self.world, self.res
        t_end = max(self.tr.duration, max((e.time_from_start_s for e in self.pending), default=0.0))
        n_steps = int(round(t_end / w.dt)) + 1
        # References of every control step at once (the loop only indexes them).
        Q_ref, QD_ref, QDD_ref = sample_dense(self.tr, np.arange(n_steps) * w.dt)
        no_finger_s = 0.0
        monitor = self.monitor
        stop = self.stop
        for k in range(n_steps):
            if stop is not None and stop.reason is not None:
                return self._stopped(k * w.dt, t_end)
            self._fire_events(k * w.dt)
            q_ref = Q_ref[k]
            q, out = w.control_step(q_ref, QD_ref[k], QDD_ref[k])
            err = float(np.max(np.abs(q_ref - q)))
            res.max_tracking_error = max(res.max_tracking_error, err)
            res.torque_saturated_steps += out.torque_saturated
            res.velocity_limited_steps += out.velocity_limited
            w.update_grip()
            touching = w.bottle_contacts()
            pairs = w.robot_self_contacts()
            if pairs:
                res.self_collision_steps += 1
                self.self_pairs.update(pairs)
            if 'arm' in touching:
                res.bottle_arm_contact_steps += 1
            if w.holding and monitor is not None and not monitor.released:
                no_finger_s = 0.0 if 'finger' in touching else no_finger_s + w.dt
                if no_finger_s >= DROP_DETECT_S:
                    monitor.mark_dropped()
            if monitor is not None and monitor.released:
                monitor.update(w.bottle_state(), w.dt, touching)
            if self.release_err_pending and 'robot' not in touching:
                res.release_tracking_error = err
                res.release_actual = w.bottle_state()
                res.release_water = _water(w)
                self.release_err_pending = False
        res.self_collision_pairs = tuple(sorted(self.self_pairs))
        w.q_hold = self.tr.q[-1].copy()
        if monitor is not None:
            self._settle_throw()
        else:
            self._settle_gripper()
        if stop is not None and stop.reason is not None:
            return self._stopped(t_end, t_end)
        if res.self_collision_steps:
            res.message += (f'; robot self-collision in {res.self_collision_steps} steps: '
                            f'{[" / ".join(pr) for pr in res.self_collision_pairs]}')
        if res.bottle_arm_contact_steps:
            res.message += f'; bottle touched the arm (not the fingers) in {res.bottle_arm_contact_steps} steps'
        return res

    def _stopped(self, t_rel: float, t_end: float) -> ExecutionResult:
        """End the execution on a StopRequest: the arm holds where it is."""
        res, w = self.res, self.world
        w.q_hold = w.arm_state()[0].copy()
        res.success = False
        res.outcome = None
        res.message = f'stopped at t={t_rel:.3f} s of {t_end:.3f} s: {self.stop.reason}'
        res.self_collision_pairs = tuple(sorted(self.self_pairs))
        return res

    def _fire_events(self, t_rel: float) -> None:
        """Send the gripper the events due at t_rel (s from the start)."""
        w, res, monitor = self.world, self.res, self.monitor
        while self.pending and self.pending[0].time_from_start_s <= t_rel + 1e-9:
            ev = self.pending.pop(0)
            if ev.command == 'close':
                w.gripper.close(ev.force_n)
                continue
            if ev.is_release:
                res.release_command_state = w.bottle_state()
                res.slip_translation, res.slip_rotation = w.slip_since_grasp()
                if monitor is not None:
                    monitor.release(res.release_command_state)
                    if not w.holding:
                        monitor.mark_dropped()
                self.release_err_pending = True
            w.gripper.open(ev.width_m if ev.width_m > 0 else None, ev.force_n or None)

    def _settle_throw(self) -> None:
        """After a throw's motion: hold the arm until the bottle settles or the
        monitor times out, then judge the throw."""
        w, res, monitor = self.world, self.res, self.monitor
        z = np.zeros(7)
        while not monitor.done:
            if self.stop is not None and self.stop.reason is not None:
                return
            w.control_step(w.q_hold, z, z)
            touching = w.bottle_contacts()
            monitor.update(w.bottle_state(), w.dt, touching)
            if self.release_err_pending and 'robot' not in touching:
                q, _ = w.arm_state()
                res.release_tracking_error = float(np.max(np.abs(w.q_hold - q)))
                res.release_actual = w.bottle_state()
                res.release_water = _water(w)
                self.release_err_pending = False
            if not monitor.released:  # nothing was released: stop waiting
                break
        res.outcome = monitor.outcome()
        res.outcome.slip_translation = res.slip_translation
        res.outcome.slip_rotation = res.slip_rotation
        if res.release_actual is None:
            res.release_actual = res.release_command_state
        res.message = res.outcome.summary()

    def _settle_gripper(self) -> None:
        """After any other motion: hold the arm until the fingers stop (at most
        GRIPPER_SETTLE_TIMEOUT_S)."""
        w, res = self.world, self.res
        z = np.zeros(7)
        t_wait = 0.0
        while t_wait < GRIPPER_SETTLE_TIMEOUT_S:
            if self.stop is not None and self.stop.reason is not None:
                return
            _, qdf = w.gripper.state()
            if np.max(np.abs(qdf)) < 1e-3 and (w.gripper.command.mode == 'open'
                                               or w.gripper.is_holding() or w.gripper.width() < 1e-3):
                break
            w.control_step(w.q_hold, z, z)
            w.update_grip()
            t_wait += w.dt
        res.message = 'motion done'
        if res.release_actual is None and res.release_command_state is not None:
            res.release_actual = res.release_command_state
