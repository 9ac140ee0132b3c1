"""Conversions between ROS messages and the plain data of the libraries.

This is adapter code (it imports message types); the algorithms never import it.
Shared by the sim, planner, perception and executive nodes: the one place a
message becomes a core type and back, one function per conversion. Message ->
core conversions check their input and raise a ValueError subclass whose
message names the bad field (PoseError, TrajectoryError, JointStateError, ...).
Strict: no field is silently ignored or repaired (a non-unit quaternion, a
velocity array of the wrong length, nanosec >= 1e9 are errors), and requests
over bottleflip_core.request_limits are refused before any work. Numbers in
messages have 4 significant digits (request_limits.fmt).
"""
from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from bottleflip_core import request_limits as lim
from bottleflip_core.request_limits import fmt
from bottleflip_core.trajectory import GripperEvent, JointTrajectoryData, TrajectoryError
from bottleflip_core.rotations import R_from_quat, X_from, quat_from_R


# ---- time -------------------------------------------------------------------
class TimeError(ValueError):
    """A time or duration that cannot be used; the message names the field."""


def _sec_nanosec(t: float, field: str) -> tuple[int, int]:
    """(sec, nanosec in [0, 1e9)) of t (s), rounded to the nanosecond."""
    try:
        t = float(t)
    except (TypeError, ValueError):
        raise TimeError(f'{field}: {t!r} is not a number') from None
    if not math.isfinite(t):
        raise TimeError(f'{field}: {fmt(t)} s is not finite')
    sec = math.floor(t)
    nsec = int(round((t - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return int(sec), nsec


def _checked_sec(m, field: str) -> float:
    if not 0 <= m.nanosec < 1_000_000_000:
        raise TimeError(f'{field}.nanosec: {fmt(m.nanosec)} outside [0, 1e9)')
    return float(m.sec) + float(m.nanosec) * 1e-9


def duration_to_sec(d: Duration, field: str = 'duration') -> float:
    """builtin_interfaces/Duration -> s. Raises TimeError naming `field` for
    nanosec >= 1e9."""
    return _checked_sec(d, field)


def sec_to_duration(t: float, field: str = 'duration') -> Duration:
    """s (finite; may be negative) -> builtin_interfaces/Duration, to the
    nanosecond. Raises TimeError naming `field` for NaN or infinity."""
    sec, nsec = _sec_nanosec(t, field)
    return Duration(sec=sec, nanosec=nsec)


def sec_to_stamp(t: float, field: str = 'stamp'):
    """Sim time t (s, finite, >= 0) -> builtin_interfaces/Time, to the
    nanosecond. Raises TimeError naming `field`."""
    from builtin_interfaces.msg import Time
    sec, nsec = _sec_nanosec(t, field)
    if sec < 0:
        raise TimeError(f'{field}: {fmt(t)} s is before the clock\'s start (0 s)')
    return Time(sec=sec, nanosec=nsec)


# ---- joint states ----------------------------------------------------------------
class JointStateError(ValueError):
    """A joint state message that cannot be used; the message names the field."""


# ---- poses --------------------------------------------------------------------
class PoseError(ValueError):
    """A pose message that cannot be used; the message says which part."""


def pose_to_X(pose: Pose, field: str = 'pose', require_unit_quaternion: bool = True) -> np.ndarray:
    """geometry_msgs/Pose -> 4x4. Rejects NaN and (optionally) non-unit quaternions."""
    p, o = pose.position, pose.orientation
    for part, vals in (('position', (p.x, p.y, p.z)), ('orientation', (o.x, o.y, o.z, o.w))):
        if not all(math.isfinite(v) for v in vals):
            raise PoseError(f'{field}.{part}: contains NaN or infinity ({fmt(list(vals))})')
    n = math.hypot(o.x, o.y, o.z, o.w)   # no overflow for 1e308
    if n < 1e-9:
        raise PoseError(f'{field}.orientation: zero quaternion (the identity is w = 1)')
    if require_unit_quaternion and abs(n - 1.0) > 1e-3:
        raise PoseError(f'{field}.orientation: quaternion norm {fmt(n)} is not 1 (allowed 1 +- 0.001)')
    X = np.eye(4)
    X[:3, :3] = R_from_quat([o.x, o.y, o.z, o.w])
    X[:3, 3] = [p.x, p.y, p.z]
    return X


def is_default_pose(pose: Pose) -> bool:
    """True for a geometry_msgs/Pose left at its default: position (0, 0, 0)
    and the identity orientation (0, 0, 0, 1) or an all-zero one."""
    p, o = pose.position, pose.orientation
    return (p.x, p.y, p.z) == (0, 0, 0) and (o.x, o.y, o.z) == (0, 0, 0) and o.w in (0.0, 1.0)


def optional_pose_to_X(pose: Pose, field: str = 'pose') -> np.ndarray | None:
    """geometry_msgs/Pose of a ResetScene request -> 4x4, or None for a pose
    left at its default (is_default_pose: "use the scenario's default"; no
    bottle or target can be at the robot base). Any other pose must be a
    valid one: finite, with a unit quaternion (nothing is normalised; a zero
    position with another orientation is an error too). Raises PoseError
    naming `field`."""
    if is_default_pose(pose):
        return None
    p = pose.position
    if (p.x, p.y, p.z) == (0, 0, 0):
        raise PoseError(f'{field}: position (0, 0, 0) means "the default" and needs the identity '
                        f'orientation (w = 1); a bottle or target cannot be at the robot base')
    return pose_to_X(pose, field)


def X_to_pose(X, field: str = 'pose') -> Pose:
    """4x4 pose (m) -> geometry_msgs/Pose (unit quaternion). Raises PoseError
    naming `field` when X is not a finite 4x4 matrix."""
    X = np.asarray(X, float)
    if X.shape != (4, 4) or not np.all(np.isfinite(X)):
        raise PoseError(f'{field}: expected a finite 4x4 pose, got shape {X.shape}')
    q = quat_from_R(X[:3, :3])
    return Pose(position=Point(x=float(X[0, 3]), y=float(X[1, 3]), z=float(X[2, 3])),
                orientation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])))


def X_to_pose_stamped(X, stamp=None, frame_id: str = 'world'):
    """4x4 pose (m) in `frame_id` -> geometry_msgs/PoseStamped (stamp: a
    builtin_interfaces/Time, e.g. sec_to_stamp(t))."""
    from geometry_msgs.msg import PoseStamped
    m = PoseStamped()
    if stamp is not None:
        m.header.stamp = stamp
    m.header.frame_id = frame_id
    m.pose = X_to_pose(X)
    return m


def _three(v, field: str) -> np.ndarray:
    a = np.asarray(v, float).reshape(-1)
    if a.shape != (3,):
        raise ValueError(f'{field}: expected 3 numbers, got {a.size}')
    return a


def vec3(v, field: str = 'vector') -> Vector3:
    """3 numbers -> geometry_msgs/Vector3 (ValueError naming `field` for another length)."""
    x, y, z = (float(c) for c in _three(v, field))
    return Vector3(x=x, y=y, z=z)


def point(v, field: str = 'point') -> Point:
    """3 numbers (m) -> geometry_msgs/Point (ValueError naming `field` for another length)."""
    x, y, z = (float(c) for c in _three(v, field))
    return Point(x=x, y=y, z=z)


def np3(m, field: str | None = None) -> np.ndarray:
    """geometry_msgs/Point or Vector3 -> (3,) array; with `field`, NaN or
    infinity raise a ValueError naming it."""
    a = np.array([m.x, m.y, m.z], float)
    if field is not None and not np.all(np.isfinite(a)):
        raise ValueError(f'{field}: contains NaN or infinity ({fmt(a)})')
    return a


# ---- trajectories --------------------------------------------------------------
def traj_to_msg(traj: JointTrajectoryData, frame_id: str = 'world') -> JointTrajectory:
    """JointTrajectoryData (t s, q rad, qd rad/s, qdd rad/s^2) ->
    trajectory_msgs/JointTrajectory (velocities / accelerations when given)."""
    msg = JointTrajectory()
    msg.header.frame_id = frame_id
    msg.joint_names = list(traj.joint_names)
    for i, t in enumerate(traj.t):
        pt = JointTrajectoryPoint()
        pt.positions = [float(v) for v in traj.q[i]]
        if traj.qd is not None:
            pt.velocities = [float(v) for v in traj.qd[i]]
        if traj.qdd is not None:
            pt.accelerations = [float(v) for v in traj.qdd[i]]
        pt.time_from_start = sec_to_duration(float(t))
        msg.points.append(pt)
    return msg


def msg_to_traj(msg: JointTrajectory, field: str = 'trajectory') -> JointTrajectoryData:
    """JointTrajectory -> JointTrajectoryData. Strict: velocities on every
    point or on none, accelerations likewise and only with velocities, no
    efforts, one value per joint name, header.stamp 0 (the simulator starts a
    trajectory at once), header.frame_id '' or 'world'; at most
    request_limits.MAX_TRAJECTORY_POINTS points and
    MAX_TRAJECTORY_DURATION_S long (checked before anything is converted).
    Raises TrajectoryError naming the field (prefix `field`) or the point.
    Values (finite, increasing times, limits) are checked by
    JointTrajectoryData.validate (the simulator does)."""
    n = len(msg.joint_names)
    if n == 0:
        raise TrajectoryError(f'{field}: joint_names is empty')
    npts = len(msg.points)
    if npts == 0:
        raise TrajectoryError(f'{field}.points: empty (the trajectory has no points)')
    if npts > lim.MAX_TRAJECTORY_POINTS:
        raise TrajectoryError(lim.over_limit(f'{field}.points', npts, lim.MAX_TRAJECTORY_POINTS, '', 'points'))
    if msg.header.frame_id not in ('', 'world'):
        raise TrajectoryError(f"{field}.header.frame_id: '{fmt(msg.header.frame_id)}', expected '' or 'world'")
    st = msg.header.stamp
    if st.sec != 0 or st.nanosec != 0:
        raise TrajectoryError(f'{field}.header.stamp: {st.sec} s {st.nanosec} ns; a start time is not '
                              f'supported (the trajectory starts at once), leave it 0')
    try:
        t_end = duration_to_sec(msg.points[-1].time_from_start, f'point {npts - 1}: time_from_start')
    except TimeError as exc:
        raise TrajectoryError(str(exc)) from None
    if t_end > lim.MAX_TRAJECTORY_DURATION_S:
        raise TrajectoryError(lim.over_limit(field, t_end, lim.MAX_TRAJECTORY_DURATION_S, 's', 'long'))
    have_v = len(msg.points[0].velocities) > 0
    have_a = len(msg.points[0].accelerations) > 0
    if have_a and not have_v:
        raise TrajectoryError('point 0: accelerations without velocities')
    t, q, qd, qdd = [], [], [], []
    for i, p in enumerate(msg.points):
        where = f'point {i}'
        if len(p.positions) != n:
            raise TrajectoryError(f'{where}: {len(p.positions)} positions for {n} joint names')
        for part, have in (('velocities', have_v), ('accelerations', have_a)):
            k = len(getattr(p, part))
            if have and k != n:
                raise TrajectoryError(f'{where}: {k} {part} for {n} joint names')
            if not have and k:
                raise TrajectoryError(f'{where}: {k} {part}, but point 0 has none '
                                      f'(give them on every point or on none)')
        if len(p.effort):
            raise TrajectoryError(f'{where}: {len(p.effort)} effort values; efforts are not used, leave them empty')
        try:
            t.append(duration_to_sec(p.time_from_start, f'{where}: time_from_start'))
        except TimeError as exc:
            raise TrajectoryError(str(exc)) from None
        q.append(list(p.positions))
        if have_v:
            qd.append(list(p.velocities))
        if have_a:
            qdd.append(list(p.accelerations))
    return JointTrajectoryData(list(msg.joint_names), np.array(t), np.array(q),
                               np.array(qd) if have_v else None, np.array(qdd) if have_a else None)


def gripper_events_to_msgs(events) -> list:
    """GripperEvents (bottleflip_core.trajectory) -> bottleflip_interfaces/GripperEvent messages."""
    from bottleflip_interfaces.msg import GripperEvent as GripperEventMsg
    out = []
    for i, e in enumerate(events):
        if not isinstance(e, GripperEvent):
            raise TrajectoryError(f'gripper event {i}: expected a GripperEvent, got {type(e).__name__}')
        m = GripperEventMsg()
        m.time_from_start = sec_to_duration(e.time_from_start_s)
        m.command = GripperEventMsg.OPEN if e.command == 'open' else GripperEventMsg.CLOSE
        m.width_m = float(e.width_m)
        m.force_n = float(e.force_n)
        m.is_release = bool(e.is_release)
        out.append(m)
    return out


def msgs_to_gripper_events(msgs, field: str = 'gripper_events') -> list:
    """bottleflip_interfaces/GripperEvent messages -> GripperEvents. Raises
    TrajectoryError naming the event ('gripper event i') and field: more than
    request_limits.MAX_GRIPPER_EVENTS events, a command neither OPEN nor
    CLOSE, NaN, infinity or a negative value, nanosec >= 1e9, or is_release
    on a CLOSE. (Times against the trajectory: bottleflip_sim.execution.)"""
    from bottleflip_interfaces.msg import GripperEvent as GripperEventMsg
    if len(msgs) > lim.MAX_GRIPPER_EVENTS:
        raise TrajectoryError(lim.over_limit(field, len(msgs), lim.MAX_GRIPPER_EVENTS, '', 'events'))
    commands = {GripperEventMsg.OPEN: 'open', GripperEventMsg.CLOSE: 'close'}
    out = []
    for i, m in enumerate(msgs):
        where = f'gripper event {i}'
        if m.command not in commands:
            raise TrajectoryError(f'{where}: command {m.command} is neither OPEN (0) nor CLOSE (1)')
        try:
            t = duration_to_sec(m.time_from_start, f'{where}: time_from_start')
            out.append(GripperEvent(t, commands[m.command], float(m.width_m), float(m.force_n),
                                    bool(m.is_release)))
        except TimeError as exc:
            raise TrajectoryError(str(exc)) from None
        except TrajectoryError as exc:
            raise TrajectoryError(f'{where}: {str(exc).removeprefix("gripper event: ")}') from None
    return out


# ---- release states --------------------------------------------------------------
def release_to_msg(rs, frame_id: str = 'world'):
    """A planned ReleaseState (bottleflip_core.release_state; world frame, SI)
    -> bottleflip_interfaces/ReleaseState."""
    from bottleflip_interfaces.msg import ReleaseState as ReleaseStateMsg
    m = ReleaseStateMsg()
    m.pose.header.frame_id = frame_id
    m.pose.pose = X_to_pose(rs.X_WB)
    m.velocity.angular = vec3(rs.w_WB)
    m.velocity.linear = vec3(rs.v_WBcm)
    m.com_position = point(rs.p_WBcm)
    m.flight_time = float(rs.flight_time)
    m.flips = int(rs.flips)
    m.impact_angle = float(rs.impact_angle)
    m.landing_point = point(rs.landing_point)
    m.impact_velocity = vec3(rs.impact_velocity)
    m.release_time_tolerance = float(rs.release_time_tolerance)
    m.velocity_tolerance = float(rs.velocity_tolerance)
    m.impact_spin_rate = float(rs.impact_spin() or 0.0)
    return m


def msg_to_release(m, field: str = 'release'):
    """bottleflip_interfaces/ReleaseState (a planned one, e.g. /plan_release's
    answer) -> a planned ReleaseState. Checks every field it carries: the
    pose (frame 'world', unit quaternion, within the arm's workspace:
    workspace_pose_stamped_to_X), velocities, COM, landing point,
    impact velocity, flight time and tolerances finite, flight_time > 0,
    flips in request_limits [MIN_FLIPS, MAX_FLIPS]. Raises PoseError naming
    the field."""
    from bottleflip_core.release_state import ReleaseState
    X = workspace_pose_stamped_to_X(m.pose, f'{field}.pose')
    try:
        vecs = {k: np3(v, f'{field}.{k}') for k, v in (
            ('velocity.angular', m.velocity.angular), ('velocity.linear', m.velocity.linear),
            ('com_position', m.com_position), ('landing_point', m.landing_point),
            ('impact_velocity', m.impact_velocity))}
        lim.check_flips(m.flips, f'{field}.flips')
    except ValueError as e:
        raise PoseError(str(e)) from None
    for k in ('flight_time', 'impact_angle', 'release_time_tolerance', 'velocity_tolerance', 'impact_spin_rate'):
        if not math.isfinite(getattr(m, k)):
            raise PoseError(f'{field}.{k}: {fmt(getattr(m, k))} is not finite')
    if not m.flight_time > 0:
        raise PoseError(f'{field}.flight_time: {fmt(m.flight_time)} s, must be > 0')
    if m.impact_spin_rate < 0:
        raise PoseError(f'{field}.impact_spin_rate: {fmt(m.impact_spin_rate)} rad/s, must be >= 0 (0: the release\'s)')
    meta = {'impact_spin_rad_s': float(m.impact_spin_rate)} if m.impact_spin_rate > 0 else {}
    return ReleaseState(X_WB=X, w_WB=vecs['velocity.angular'], v_WBcm=vecs['velocity.linear'],
                        p_WBcm=vecs['com_position'], flight_time=float(m.flight_time), flips=int(m.flips),
                        impact_angle=float(m.impact_angle), landing_point=vecs['landing_point'],
                        impact_velocity=vecs['impact_velocity'],
                        release_time_tolerance=float(m.release_time_tolerance),
                        velocity_tolerance=float(m.velocity_tolerance), meta=meta)


# ---- measured bottle states and throw outcomes (the simulator's) ------------------
def bottle_state_to_release_msg(state, flight_time: float = float('nan'), outcome=None,
                                frame_id: str = 'world'):
    """A measured BottleState (bottleflip_core.throw_outcome: X_WB, w_WB,
    v_WBcm, p_WBcm in world, t sim s) -> bottleflip_interfaces/ReleaseState,
    stamped with state.t; flight_time s (NaN: not known). With a
    ThrowOutcomeData also the measured flips, impact angle and impact velocity
    (last free-flight state) and the settled landing point. state None ->
    an empty message."""
    from bottleflip_interfaces.msg import ReleaseState as ReleaseStateMsg
    m = ReleaseStateMsg()
    if state is None:
        return m
    m.pose = X_to_pose_stamped(state.X_WB, sec_to_stamp(state.t, 'release.t'), frame_id)
    m.velocity.angular = vec3(state.w_WB, 'release.w_WB')
    m.velocity.linear = vec3(state.v_WBcm, 'release.v_WBcm')
    m.com_position = point(state.p_WBcm, 'release.p_WBcm')
    m.flight_time = float(flight_time)
    if outcome is not None:
        m.flips = int(round(outcome.flip_angle / (2 * math.pi)))
        m.impact_angle = float(outcome.impact_angle)
        if outcome.impact_state is not None:
            m.impact_velocity = vec3(outcome.impact_state.v_WBcm, 'outcome.impact_state.v_WBcm')
        m.landing_point = point(np.asarray(outcome.final_X_WB)[:3, 3], 'outcome.final_X_WB')
    return m


def release_msg_to_bottle_state(m, field: str = 'release'):
    """bottleflip_interfaces/ReleaseState of a measured release -> BottleState
    (t from the pose stamp), or None for an empty message (all-zero pose and
    stamp). Raises PoseError naming the field for a bad pose and ValueError
    for NaN velocities or COM."""
    from bottleflip_core.throw_outcome import BottleState
    p, o, st = m.pose.pose.position, m.pose.pose.orientation, m.pose.header.stamp
    if (p.x, p.y, p.z, o.x, o.y, o.z, o.w, st.sec, st.nanosec) == (0, 0, 0, 0, 0, 0, 1, 0, 0):
        return None
    return BottleState(pose_to_X(m.pose.pose, f'{field}.pose.pose'),
                       np3(m.velocity.angular, f'{field}.velocity.angular'),
                       np3(m.velocity.linear, f'{field}.velocity.linear'),
                       np3(m.com_position, f'{field}.com_position'),
                       stamp_to_sec(st, f'{field}.pose.header.stamp'))


def throw_outcome_to_msg(out, stamp=None, seed: int = 0, frame_id: str = 'world'):
    """A ThrowOutcomeData (bottleflip_core.throw_outcome) -> bottleflip_interfaces/
    ThrowOutcome; release_actual carries the separation state (out.release)
    with the flight time, flips, impact angle and velocity and landing point.
    seed: the scene's seed (kept modulo 2^32)."""
    from bottleflip_interfaces.msg import ThrowOutcome
    m = ThrowOutcome()
    if stamp is not None:
        m.header.stamp = stamp
    m.header.frame_id = frame_id
    m.success, m.upright, m.on_target = bool(out.success), bool(out.upright), bool(out.on_target)
    m.flip_angle, m.landing_error, m.tilt = float(out.flip_angle), float(out.landing_error), float(out.tilt)
    m.settle_time, m.failure_reason = float(out.settle_time), str(out.failure_reason)
    m.final_pose = X_to_pose(out.final_X_WB, 'outcome.final_X_WB')
    m.release_actual = bottle_state_to_release_msg(out.release, out.flight_time, out, frame_id)
    m.slip_translation, m.slip_rotation = float(out.slip_translation), float(out.slip_rotation)
    m.flight_time = float(out.flight_time)
    m.seed = int(seed) & 0xFFFFFFFF
    return m


def execution_to_response(res, resp, t_now: float, seed: int = 0, frame_id: str = 'world'):
    """Fill an ExecuteTrajectory response from the simulator's ExecutionResult
    (bottleflip_sim.execution): verdict, tracking errors, duration, start time,
    slip and the measured release (bottle_state_to_release_msg with the
    outcome's flight time); for an accepted execution that reported one also
    the outcome (throw_outcome_to_msg stamped t_now, sim s, with the scene's
    seed). Returns resp."""
    resp.success, resp.message = bool(res.success), res.message
    resp.max_tracking_error, resp.duration = float(res.max_tracking_error), float(res.duration)
    resp.start_time = float(res.start_time)
    resp.release_tracking_error = float(res.release_tracking_error)
    resp.slip_translation, resp.slip_rotation = float(res.slip_translation), float(res.slip_rotation)
    flight = res.outcome.flight_time if res.outcome is not None else float('nan')
    resp.release_actual = bottle_state_to_release_msg(res.release_actual, flight, res.outcome, frame_id)
    if res.success and res.outcome is not None:
        resp.outcome = throw_outcome_to_msg(res.outcome, sec_to_stamp(t_now), seed, frame_id)
    return resp


def msg_to_throw_outcome(m):
    """bottleflip_interfaces/ThrowOutcome -> ThrowOutcomeData with what the
    message carries: the verdict, angles, errors, times, final pose, slip and
    the release (separation) state; impact_angle from release_actual.
    Not carried: flip_axis_W, first_impact_with and impact_state (only its
    COM velocity, in release_actual.impact_velocity). The seed is m.seed.
    Raises PoseError / ValueError naming the field for bad poses."""
    from bottleflip_core.throw_outcome import ThrowOutcomeData
    out = ThrowOutcomeData(success=bool(m.success), upright=bool(m.upright), on_target=bool(m.on_target),
                           flip_angle=float(m.flip_angle), landing_error=float(m.landing_error),
                           tilt=float(m.tilt), settle_time=float(m.settle_time),
                           failure_reason=str(m.failure_reason),
                           final_X_WB=pose_to_X(m.final_pose, 'outcome.final_pose'),
                           flight_time=float(m.flight_time),
                           slip_translation=float(m.slip_translation), slip_rotation=float(m.slip_rotation))
    out.release = release_msg_to_bottle_state(m.release_actual, 'outcome.release_actual')
    out.impact_angle = float(m.release_actual.impact_angle)
    return out


def joint_state_to_msg(names, q, qd=None, effort=None, stamp=None):
    """Joint names, positions (rad | m), velocities (rad/s | m/s) and efforts
    (N m | N), one per name (qd, effort optional) -> sensor_msgs/JointState.
    Raises JointStateError naming the field for mismatched lengths."""
    from sensor_msgs.msg import JointState
    m = JointState()
    if stamp is not None:
        m.header.stamp = stamp
    m.name = [str(n) for n in names]
    for field, v in (('position', q), ('velocity', qd), ('effort', effort)):
        if v is None:
            continue
        v = np.asarray(v, float).reshape(-1)
        if len(v) != len(m.name):
            raise JointStateError(f'joint_state.{field}: {len(v)} values for {len(m.name)} names')
        setattr(m, field, v.tolist())
    return m


def msg_to_joint_state(m, field: str = 'joint_state') -> tuple:
    """sensor_msgs/JointState -> (names, q, qd, effort) arrays in the message's
    order (qd, effort None when the message has none). Raises
    JointStateError naming the field for mismatched lengths, NaN or infinity."""
    names = list(m.name)
    out = [names]
    for part in ('position', 'velocity', 'effort'):
        v = np.array(getattr(m, part), float)
        if part != 'position' and v.size == 0:
            out.append(None)
            continue
        if v.size != len(names):
            raise JointStateError(f'{field}.{part}: {v.size} values for {len(names)} names')
        if not np.all(np.isfinite(v)):
            raise JointStateError(f'{field}.{part}: contains NaN or infinity')
        out.append(v)
    return tuple(out)


# ---- throw targets and arm joint positions -----------------------------------------
def pose_stamped_to_X(msg, field: str = 'pose', frame_id: str = 'world') -> np.ndarray:
    """geometry_msgs/PoseStamped -> 4x4 in `frame_id`; raises PoseError naming
    the field on another frame, NaN or a non-unit quaternion."""
    fid = msg.header.frame_id
    if fid != frame_id:
        if not fid:
            raise PoseError(f"{field}.header.frame_id: empty, expected '{frame_id}'")
        raise PoseError(f"{field}.header.frame_id: unknown frame '{fmt(fid)}', expected '{frame_id}'")
    try:
        stamp_to_sec(msg.header.stamp, f'{field}.header.stamp')
    except TimeError as e:
        raise PoseError(str(e)) from None
    return pose_to_X(msg.pose, f'{field}.pose')


def workspace_pose_stamped_to_X(msg, field: str = 'pose') -> np.ndarray:
    """pose_stamped_to_X in 'world' for a pose the arm is asked to reach (a
    cap, a release): also refused when farther than
    request_limits.MAX_WORKSPACE_DISTANCE_M from the robot base. Raises
    PoseError naming the field."""
    X = pose_stamped_to_X(msg, field)
    d = math.hypot(*X[:3, 3])   # no overflow for 1e308
    if d > lim.MAX_WORKSPACE_DISTANCE_M:
        raise PoseError(lim.over_limit(f'{field}.pose.position', d, lim.MAX_WORKSPACE_DISTANCE_M, 'm',
                                       'from the robot base') + " (the arm's workspace)")
    return X


def target_from_msg(msg, field: str = 'target', frame_id: str = 'world') -> np.ndarray:
    """geometry_msgs/PoseStamped of a target platform's top centre -> p_W (3,)
    m. Checks the frame (must be `frame_id`) and the pose (finite, unit
    quaternion); where a target may be is bottleflip_core.targets.check_target's
    job. Raises PoseError naming the field."""
    return pose_stamped_to_X(msg, field, frame_id)[:3, 3].copy()


def throw_target_from_msg(msg, field: str = 'target') -> np.ndarray | None:
    """The target of a /throw request (geometry_msgs/PoseStamped) -> p_W (3,)
    m, or None for "the scenario's target". The rule: a target left entirely
    at its default (empty frame_id, zero stamp, zero position, identity or
    all-zero orientation) means the scenario's target; an empty frame_id with
    anything else set is an error (nothing is guessed), and any other target
    must be a valid one (target_from_msg). Raises PoseError naming the field."""
    st = msg.header.stamp
    if not msg.header.frame_id:
        if is_default_pose(msg.pose) and st.sec == 0 and st.nanosec == 0:
            return None
        raise PoseError(f"{field}.header.frame_id: empty but a target is set; use 'world' (or leave "
                        f"the whole target at its default for the scenario's target)")
    return target_from_msg(msg, field)


def reset_request_to_args(req) -> dict:
    """A ResetScene request -> dict(X_WB: 4x4 | None, randomize: bool,
    p_W_target: (3,) | None, seed: int) for the simulator (None = the
    scenario's default). A bottle_pose given together with randomize_bottle
    is an error (it would be ignored), so is a rotated target_pose (the
    platform is placed axis-aligned). Raises PoseError naming the field."""
    randomize = bool(req.randomize_bottle)
    if randomize and not is_default_pose(req.bottle_pose):
        raise PoseError('bottle_pose: set together with randomize_bottle (it would be ignored); '
                        'leave one of them at its default')
    X_WB = None if randomize else optional_pose_to_X(req.bottle_pose, 'bottle_pose')
    X_WT = optional_pose_to_X(req.target_pose, 'target_pose')
    if X_WT is not None and not np.allclose(X_WT[:3, :3], np.eye(3), atol=2e-3):
        raise PoseError('target_pose.orientation: the platform is placed axis-aligned; '
                        'give the identity (w = 1)')
    return {'X_WB': X_WB, 'randomize': randomize, 'p_W_target': None if X_WT is None else X_WT[:3, 3].copy(),
            'seed': int(req.seed)}


def reset_info_to_response(info: dict, resp):
    """Fill a ResetScene response's bottle and target poses from the simulator's
    reset answer (X_WB 4x4, target_xyz (3,) m: the platform axis-aligned); returns resp."""
    resp.bottle_pose = X_to_pose(info['X_WB'])
    resp.target_pose = X_to_pose(X_from(p=info['target_xyz']))
    return resp


def bottle_in_gripper_from_request(req) -> np.ndarray | None:
    """X_GB (4x4) of a planner request's bottle_in_gripper (PlanThrow,
    PlanSwing), or None for the nominal (default) grasp; a bottle_in_gripper set
    without use_bottle_in_gripper is refused (it would be ignored). Raises
    PoseError naming the field."""
    if req.use_bottle_in_gripper:
        return pose_to_X(req.bottle_in_gripper, 'bottle_in_gripper')
    if not is_default_pose(req.bottle_in_gripper):
        raise PoseError('bottle_in_gripper: set, but use_bottle_in_gripper is false (it would be ignored)')
    return None


def position_to_pose_stamped(p, frame_id: str = 'world'):
    """A position p (3,) m in `frame_id` (a target platform's top centre, a
    cap) -> geometry_msgs/PoseStamped with the identity orientation."""
    from geometry_msgs.msg import PoseStamped
    m = PoseStamped()
    m.header.frame_id = frame_id
    m.pose.position = point(p)
    m.pose.orientation.w = 1.0
    return m


def joint_state_to_q(msg, field: str = 'start', joint_names=None) -> np.ndarray | None:
    """sensor_msgs/JointState -> positions (rad) of `joint_names` in that order
    (default the 7 arm joints, ARM_JOINT_NAMES); other joints (fingers) are
    ignored. An empty message -> None ("not given"). Raises JointStateError
    naming the field on mismatched lengths, missing joints, NaN or infinity."""
    from bottleflip_core.scenario import ARM_JOINT_NAMES
    names = list(ARM_JOINT_NAMES if joint_names is None else joint_names)
    if not msg.name and not msg.position:
        return None
    if len(msg.name) != len(msg.position):
        raise JointStateError(f'{field}: {len(msg.name)} names but {len(msg.position)} positions')
    have = list(msg.name)
    missing = [j for j in names if j not in have]
    if missing:
        raise JointStateError(f'{field}: missing arm joints {missing}')
    q = np.array([msg.position[have.index(j)] for j in names], float)
    if not np.all(np.isfinite(q)):
        raise JointStateError(f'{field}: joint positions contain NaN or infinity')
    return q


def q_to_joint_state(q, joint_names=None):
    """Arm joint positions (rad) -> sensor_msgs/JointState (default names: the
    7 arm joints, ARM_JOINT_NAMES), e.g. a request's start state."""
    from bottleflip_core.scenario import ARM_JOINT_NAMES
    return joint_state_to_msg(ARM_JOINT_NAMES if joint_names is None else joint_names, q)


# ---- camera images, camera info, perception results --------------------------------
# The image buffer layout is bottleflip_core.image_codec (tested without ROS).
def stamp_to_sec(stamp, field: str = 'stamp') -> float:
    """builtin_interfaces/Time -> s, on the clock of the stamp (sim time with
    use_sim_time). Raises TimeError naming `field` for nanosec >= 1e9."""
    return _checked_sec(stamp, field)


def image_to_depth(msg) -> np.ndarray:
    """sensor_msgs/Image (32FC1 m, or 16UC1 mm) -> HxW float32 depth (m along
    the optical z), NaN where invalid. Raises image_codec.ImageFormatError."""
    from bottleflip_core.image_codec import depth_to_numpy
    return depth_to_numpy(msg.encoding, msg.height, msg.width, msg.step, msg.data, bool(msg.is_bigendian))


def image_to_rgb(msg) -> np.ndarray:
    """sensor_msgs/Image (rgb8, bgr8, rgba8, bgra8) -> HxWx3 uint8 RGB.
    Raises image_codec.ImageFormatError."""
    from bottleflip_core.image_codec import color_to_numpy
    return color_to_numpy(msg.encoding, msg.height, msg.width, msg.step, msg.data)


def depth_to_image(depth, stamp=None, frame_id: str = 'camera_optical'):
    """HxW depth (m) -> sensor_msgs/Image 32FC1 little-endian (NaN stays NaN)."""
    from sensor_msgs.msg import Image
    from bottleflip_core.image_codec import depth_to_bytes
    m = Image()
    if stamp is not None:
        m.header.stamp = stamp
    m.header.frame_id = frame_id
    m.encoding, m.height, m.width, m.step, data = depth_to_bytes(depth)
    m.is_bigendian = False
    m.data = data
    return m


def rgb_to_image(rgb, stamp=None, frame_id: str = 'camera_optical'):
    """HxWx3 uint8 RGB -> sensor_msgs/Image rgb8."""
    from sensor_msgs.msg import Image
    from bottleflip_core.image_codec import color_to_bytes
    m = Image()
    if stamp is not None:
        m.header.stamp = stamp
    m.header.frame_id = frame_id
    m.encoding, m.height, m.width, m.step, data = color_to_bytes(rgb)
    m.data = data
    return m


def camera_info_to_model(msg, like=None):
    """sensor_msgs/CameraInfo -> CameraModel: K and size from the message,
    clipping range and depth noise from `like` (a CameraModel, e.g. the
    scenario's; None = the CameraModel defaults). Raises ValueError naming the
    bad field when the size is zero or fx, fy are not positive."""
    from bottleflip_core.camera_model import CameraModel
    K = np.asarray(msg.k, float).reshape(3, 3)
    if msg.width == 0 or msg.height == 0 or not K[0, 0] > 0 or not K[1, 1] > 0:
        raise ValueError(f'camera_info: size {msg.width}x{msg.height}, fx {K[0, 0]:g} '
                         f'(needs a size > 0 and k[0], k[4] > 0)')
    if like is None:
        return CameraModel.from_K(K, msg.width, msg.height)
    return CameraModel.from_K(K, msg.width, msg.height, near_m=like.near_m, far_m=like.far_m,
                              noise_enabled=like.noise_enabled, sigma_base_m=like.sigma_base_m,
                              sigma_quad_per_m=like.sigma_quad_per_m, dropout_fraction=like.dropout_fraction)


def camera_model_to_info(model, stamp=None, frame_id: str = 'camera_optical'):
    """CameraModel -> sensor_msgs/CameraInfo (plumb_bob, no distortion, P = [K | 0])."""
    from sensor_msgs.msg import CameraInfo
    m = CameraInfo()
    if stamp is not None:
        m.header.stamp = stamp
    m.header.frame_id = frame_id
    m.height, m.width = int(model.height), int(model.width)
    m.distortion_model = 'plumb_bob'
    m.d = [0.0] * 5
    K = model.K
    m.k = K.reshape(-1).tolist()
    m.r = np.eye(3).reshape(-1).tolist()
    m.p = [K[0, 0], 0.0, K[0, 2], 0.0, 0.0, K[1, 1], K[1, 2], 0.0, 0.0, 0.0, 1.0, 0.0]
    return m


def pose_cov_to_msg(X, cov):
    """4x4 pose and 6x6 covariance (m^2, rad^2; x, y, z, rot about x, y, z)
    -> geometry_msgs/PoseWithCovariance."""
    from geometry_msgs.msg import PoseWithCovariance
    m = PoseWithCovariance()
    m.pose = X_to_pose(X)
    m.covariance = [float(v) for v in np.asarray(cov, float).reshape(-1)]
    return m


def msg_to_pose_cov(m, field: str = 'pose') -> tuple:
    """geometry_msgs/PoseWithCovariance -> (4x4 pose, 6x6 covariance);
    raises PoseError naming `field` for a bad pose."""
    return pose_to_X(m.pose, f'{field}.pose'), np.array(m.covariance, float).reshape(6, 6)


def cap_detection_to_msg(det, X_W_cap=None, cov=None, stamp=None, frame_id: str = 'world'):
    """A perception CapDetection (status, message, cap_points, bottle_points,
    tilt_rad, axis_W; world frame, m, rad) -> bottleflip_interfaces/CapDetection.
    The cap pose (4x4 in world, 6x6 covariance) is filled when X_W_cap is
    given; an infinite tilt is sent as NaN."""
    from bottleflip_interfaces.msg import CapDetection
    m = CapDetection()
    if stamp is not None:
        m.header.stamp = stamp
    m.header.frame_id = frame_id
    m.status = int(det.status)
    m.message = det.message
    m.cap_points = int(det.cap_points)
    m.bottle_points = int(det.bottle_points)
    m.tilt = float(det.tilt_rad) if math.isfinite(det.tilt_rad) else float('nan')
    if det.axis_W is not None:
        m.axis = vec3(det.axis_W)
    if X_W_cap is not None:
        m.cap = pose_cov_to_msg(X_W_cap, cov)
    return m


def throw_report_to_response(rep, resp):
    """Fill a Throw response from the sequencer's ThrowReport (outcome, cap,
    planned release, phase durations); returns resp."""
    resp.success, resp.message, resp.phase = rep.success, rep.message, rep.phase
    if rep.outcome is not None:
        resp.outcome = rep.outcome
    if rep.cap is not None and rep.cap.p_W_cap is not None:
        resp.cap_pose = position_to_pose_stamped(rep.cap.p_W_cap)
    if rep.release_planned is not None:
        resp.release_planned = rep.release_planned
    resp.phase_names = list(rep.phase_durations)
    resp.phase_durations = [float(v) for v in rep.phase_durations.values()]
    resp.total_time = float(rep.total_time)
    resp.release_lead_s = float(rep.release_lead_s)
    return resp


def throw_answer_to_response(ans, resp):
    """Fill a Throw response from the executive's ThrowAnswer
    (bottleflip_executive/throw_service.py): its report (throw_report_to_response;
    none for a refused request), verdict, bag, gripper calibration and
    identified payload; returns resp."""
    if ans.report is not None:
        throw_report_to_response(ans.report, resp)
    resp.success, resp.message, resp.phase = bool(ans.success), ans.message, ans.phase
    resp.bag_path = ans.bag_path
    if ans.gripper_calibration is not None:
        resp.gripper_calibration = ans.gripper_calibration
    if ans.payload_identified:
        resp.payload_identified = True
        resp.payload_mass_kg, resp.payload_com_z_m = float(ans.payload_mass_kg), float(ans.payload_com_z_m)
        resp.payload_fill_fraction = float(ans.payload_fill_fraction)
    return resp


# ---- throw correction (issue 14) ------------------------------------------------
class ThrowCorrectionError(ValueError):
    """A throw correction that cannot be used; the message names the field."""


def throw_correction_to_msg(c):
    """bottleflip_core.throw_correction.ThrowCorrection -> bottleflip_interfaces/ThrowCorrection."""
    from bottleflip_interfaces.msg import ThrowCorrection
    return ThrowCorrection(aim_along_m=float(c.aim_along_m), aim_lateral_m=float(c.aim_lateral_m),
                           dw_flip_rad_s=float(c.dw_flip_rad_s))


def msg_to_throw_correction(m, field: str = 'correction'):
    """bottleflip_interfaces/ThrowCorrection -> ThrowCorrection; ValueError
    naming the field when a value is not finite or beyond its limit."""
    from bottleflip_core.throw_correction import ThrowCorrection
    try:
        return ThrowCorrection(aim_along_m=float(m.aim_along_m), aim_lateral_m=float(m.aim_lateral_m),
                               dw_flip_rad_s=float(m.dw_flip_rad_s))
    except ValueError as e:
        raise ThrowCorrectionError(f'{field}: {e}') from None
