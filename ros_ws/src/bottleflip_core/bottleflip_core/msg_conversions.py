"""Conversions between ROS messages and the plain data of the libraries.

This is adapter code (it imports message types); the algorithms never import it.
Shared by the sim, planner, perception and executive nodes.
"""
from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from bottleflip_core.trajectory import JointTrajectoryData, TrajectoryError
from bottleflip_core.rotations import R_from_quat, quat_from_R


# ---- time -------------------------------------------------------------------
def duration_to_sec(d: Duration) -> float:
    return float(d.sec) + float(d.nanosec) * 1e-9


def sec_to_duration(t: float) -> Duration:
    if not math.isfinite(t):
        raise ValueError(f'duration {t} is not finite')
    sec = math.floor(t)
    nsec = int(round((t - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return Duration(sec=int(sec), nanosec=nsec)


# ---- poses --------------------------------------------------------------------
class PoseError(ValueError):
    """A pose message that cannot be used; the message says which part."""


def pose_to_X(pose: Pose, field: str = 'pose', require_unit_quaternion: bool = True) -> np.ndarray:
    """geometry_msgs/Pose -> 4x4. Rejects NaN and (optionally) non-unit quaternions."""
    p, o = pose.position, pose.orientation
    vals = [p.x, p.y, p.z, o.x, o.y, o.z, o.w]
    if not all(math.isfinite(v) for v in vals):
        raise PoseError(f'{field}: contains NaN or infinity')
    n = math.sqrt(o.x ** 2 + o.y ** 2 + o.z ** 2 + o.w ** 2)
    if require_unit_quaternion and abs(n - 1.0) > 1e-3:
        raise PoseError(f'{field}.orientation: quaternion norm {n:.4f} is not 1 (allowed 1 +- 0.001)')
    if n < 1e-9:
        raise PoseError(f'{field}.orientation: zero quaternion')
    X = np.eye(4)
    X[:3, :3] = R_from_quat([o.x, o.y, o.z, o.w])
    X[:3, 3] = [p.x, p.y, p.z]
    return X


def X_to_pose(X) -> Pose:
    X = np.asarray(X, float)
    q = quat_from_R(X[:3, :3])
    return Pose(position=Point(x=float(X[0, 3]), y=float(X[1, 3]), z=float(X[2, 3])),
                orientation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])))


def vec3(v) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def point(v) -> Point:
    return Point(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def np3(m) -> np.ndarray:
    return np.array([m.x, m.y, m.z], float)


# ---- trajectories --------------------------------------------------------------
def traj_to_msg(traj: JointTrajectoryData, frame_id: str = 'world') -> JointTrajectory:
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


def msg_to_traj(msg: JointTrajectory) -> JointTrajectoryData:
    """JointTrajectory -> JointTrajectoryData; raises TrajectoryError naming the bad point."""
    n = len(msg.joint_names)
    if n == 0:
        raise TrajectoryError('joint_names is empty')
    if not msg.points:
        raise TrajectoryError('trajectory has no points')
    t, q, qd, qdd = [], [], [], []
    have_v = all(len(p.velocities) == n for p in msg.points)
    have_a = all(len(p.accelerations) == n for p in msg.points)
    for i, p in enumerate(msg.points):
        if len(p.positions) != n:
            raise TrajectoryError(f'point {i}: {len(p.positions)} positions for {n} joint names')
        if p.velocities and len(p.velocities) != n:
            raise TrajectoryError(f'point {i}: {len(p.velocities)} velocities for {n} joint names')
        if p.accelerations and len(p.accelerations) != n:
            raise TrajectoryError(f'point {i}: {len(p.accelerations)} accelerations for {n} joint names')
        t.append(duration_to_sec(p.time_from_start))
        q.append(list(p.positions))
        if have_v:
            qd.append(list(p.velocities))
        if have_a:
            qdd.append(list(p.accelerations))
    return JointTrajectoryData(list(msg.joint_names), np.array(t), np.array(q),
                               np.array(qd) if have_v else None, np.array(qdd) if have_a and have_v else None)


def gripper_events_to_msgs(events):
    from bottleflip_interfaces.msg import GripperEvent
    out = []
    for e in events:
        m = GripperEvent()
        m.time_from_start = sec_to_duration(float(e['t']))
        m.command = GripperEvent.OPEN if e['command'] == 'open' else GripperEvent.CLOSE
        m.width_m = float(e.get('width_m', 0.0))
        m.force_n = float(e.get('force_n', 0.0))
        m.is_release = bool(e.get('is_release', False))
        out.append(m)
    return out


def msgs_to_gripper_events(msgs):
    from bottleflip_interfaces.msg import GripperEvent
    out = []
    for i, m in enumerate(msgs):
        if m.command not in (GripperEvent.OPEN, GripperEvent.CLOSE):
            raise TrajectoryError(f'gripper event {i}: command {m.command} is neither OPEN (0) nor CLOSE (1)')
        vals = (duration_to_sec(m.time_from_start), m.width_m, m.force_n)
        if not all(math.isfinite(v) for v in vals):
            raise TrajectoryError(f'gripper event {i}: NaN or infinite value')
        out.append({'t': vals[0], 'command': 'open' if m.command == GripperEvent.OPEN else 'close',
                    'width_m': float(m.width_m), 'force_n': float(m.force_n), 'is_release': bool(m.is_release)})
    return out


# ---- release states --------------------------------------------------------------
def release_to_msg(rs, frame_id: str = 'world'):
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
    return m


def msg_to_release(m):
    from bottleflip_core.release_state import ReleaseState
    X = pose_to_X(m.pose.pose, 'release.pose.pose')
    vals = [m.velocity.angular.x, m.velocity.angular.y, m.velocity.angular.z,
            m.velocity.linear.x, m.velocity.linear.y, m.velocity.linear.z, m.flight_time]
    if not all(math.isfinite(v) for v in vals):
        raise PoseError('release.velocity / flight_time: NaN or infinity')
    return ReleaseState(X_WB=X, w_WB=np3(m.velocity.angular), v_WBcm=np3(m.velocity.linear),
                        p_WBcm=np3(m.com_position), flight_time=float(m.flight_time), flips=int(m.flips),
                        impact_angle=float(m.impact_angle), landing_point=np3(m.landing_point),
                        impact_velocity=np3(m.impact_velocity),
                        release_time_tolerance=float(m.release_time_tolerance),
                        velocity_tolerance=float(m.velocity_tolerance))
