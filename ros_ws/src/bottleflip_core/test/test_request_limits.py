"""Request limits and strict request conversions (request_limits.py,
msg_conversions.py): every over-limit or malformed field is refused naming
the field, its value and the limit, in short human numbers; nothing is
ignored or repaired."""
import math

import numpy as np
import pytest
from bottleflip_interfaces.msg import GripperEvent as GripperEventMsg
from bottleflip_interfaces.srv import ResetScene
from geometry_msgs.msg import PoseStamped
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from bottleflip_core import msg_conversions as mc
from bottleflip_core import request_limits as lim
from bottleflip_core.scenario import ARM_JOINT_NAMES
from bottleflip_core.targets import TargetError, TargetLimits
from bottleflip_core.trajectory import TrajectoryError

LIMITS = TargetLimits(1.0, 4.0, math.pi / 2, -0.6, 0.6)


def test_numbers_in_messages_are_short():
    assert lim.fmt(1e308) == '1e+308' and lim.fmt(3600.0) == '3600.0' and lim.fmt(float('nan')) == 'nan'
    assert lim.fmt(math.pi) == '3.142'
    assert lim.fmt(np.array([1.0, 2.5, 3.0])) == '[1.0, 2.5, 3.0]'
    assert lim.fmt(list(range(20))).endswith(', ...]')
    assert lim.over_limit('trajectory', 3600.0, 30.0, 's', 'long') == 'trajectory: 3600.0 s long, limit 30.0 s'


@pytest.mark.parametrize('n, match', [(0, r'flips: 0 not in \[1, 3\]'), (99999999999, 'flips: 99999999999 not in'),
                                      (True, 'flips: True is not a whole number'), (1.5, 'not a whole number')])
def test_flips_limit(n, match):
    with pytest.raises(ValueError, match=match):
        lim.check_flips(n)


def test_flips_in_range():
    assert [lim.check_flips(n) for n in (1, 2, 3, np.int32(2))] == [1, 2, 3, 2]


def test_throw_request_checked_before_anything_moves():
    lim.check_throw_request(None, 1, True, False, LIMITS)                   # the scenario's target
    lim.check_throw_request(np.array([2.0, 0.0, 0.0]), 1, True, True, LIMITS)
    with pytest.raises(TargetError, match=r'^target: target too far: 1e\+308 m from the base'):
        lim.check_throw_request(np.array([1e308, 0.0, 0.0]), 1, True, False, LIMITS)
    with pytest.raises(ValueError, match='randomize_bottle: set without reset_scene'):
        lim.check_throw_request(None, 1, False, True, LIMITS)
    with pytest.raises(ValueError, match='flips: 5 not in'):
        lim.check_throw_request(None, 5, True, False, LIMITS)


def _traj(n_points=3, dt=1.0, vel=True):
    m = JointTrajectory()
    m.joint_names = list(ARM_JOINT_NAMES)
    for i in range(n_points):
        p = JointTrajectoryPoint(positions=[0.0] * 7, velocities=[0.0] * 7 if vel else [])
        p.time_from_start.sec = int(i * dt)
        m.points.append(p)
    return m


def test_trajectory_limits_refused_before_conversion():
    with pytest.raises(TrajectoryError, match=r'^trajectory: 3600.0 s long, limit 30.0 s$'):
        mc.msg_to_traj(_traj(2, 3600.0))
    with pytest.raises(TrajectoryError, match=rf'^trajectory.points: {lim.MAX_TRAJECTORY_POINTS + 1} points, limit'):
        mc.msg_to_traj(_traj(lim.MAX_TRAJECTORY_POINTS + 1, 0.0))
    assert mc.msg_to_traj(_traj(3, 1.0)).duration == 2.0


@pytest.mark.parametrize('edit, match', [
    (lambda m: m.points[1].velocities.pop(), 'point 1: 6 velocities for 7 joint names'),
    (lambda m: setattr(m.points[2], 'velocities', []), 'point 2: 0 velocities for 7 joint names'),
    (lambda m: setattr(m.points[0], 'accelerations', [0.0] * 7), 'point 1: 0 accelerations for 7 joint names'),
    (lambda m: setattr(m.points[1], 'accelerations', [0.0] * 7), 'point 1: 7 accelerations, but point 0 has none'),
    (lambda m: setattr(m.points[1], 'effort', [1.0] * 7), 'point 1: 7 effort values; efforts are not used'),
    (lambda m: setattr(m.points[1].time_from_start, 'nanosec', 4_000_000_000),
     r'point 1: time_from_start.nanosec: 4000000000 outside \[0, 1e9\)'),
    (lambda m: setattr(m.header.stamp, 'sec', 5), 'trajectory.header.stamp: 5 s 0 ns; a start time is not supported'),
    (lambda m: setattr(m.header, 'frame_id', 'map'), "trajectory.header.frame_id: 'map', expected '' or 'world'"),
])
def test_trajectory_fields_are_not_ignored(edit, match):
    m = _traj()
    edit(m)
    with pytest.raises(TrajectoryError, match=match):
        mc.msg_to_traj(m)


def test_accelerations_need_velocities():
    m = _traj(vel=False)
    for p in m.points:
        p.accelerations = [0.0] * 7
    with pytest.raises(TrajectoryError, match='point 0: accelerations without velocities'):
        mc.msg_to_traj(m)


def test_gripper_event_count_limit():
    ev = [GripperEventMsg() for _ in range(lim.MAX_GRIPPER_EVENTS + 1)]
    with pytest.raises(TrajectoryError, match=rf'^gripper_events: {lim.MAX_GRIPPER_EVENTS + 1} events, limit'):
        mc.msgs_to_gripper_events(ev)
    assert len(mc.msgs_to_gripper_events(ev[:2])) == 2


def _target(x=0.0, frame='', qw=1.0):
    m = PoseStamped()
    m.header.frame_id = frame
    m.pose.position.x = x
    m.pose.orientation.w = qw
    return m


def test_throw_target_rule():
    assert mc.throw_target_from_msg(_target()) is None                       # all default: the scenario's
    assert mc.throw_target_from_msg(_target(qw=0.0)) is None
    assert np.array_equal(mc.throw_target_from_msg(_target(2.0, 'world')), [2.0, 0.0, 0.0])
    with pytest.raises(mc.PoseError, match=r"^target.header.frame_id: empty but a target is set; use 'world'"):
        mc.throw_target_from_msg(_target(2.0))
    with pytest.raises(mc.PoseError, match='^target.pose.orientation: zero quaternion'):
        mc.throw_target_from_msg(_target(2.0, 'world', 0.0))
    stamped = _target(2.0, 'world')
    stamped.header.stamp.nanosec = 1_000_000_000
    with pytest.raises(mc.PoseError, match=r'^target.header.stamp.nanosec: 1000000000 outside'):
        mc.throw_target_from_msg(stamped)


def test_reset_request_strict():
    req = ResetScene.Request()
    a = mc.reset_request_to_args(req)
    assert a['X_WB'] is None and a['p_W_target'] is None and not a['randomize']
    req.bottle_pose.position.x, req.bottle_pose.position.y = 0.7, 0.0
    req.bottle_pose.orientation.w = 5.0                                        # norm 5: refused, not normalised
    with pytest.raises(mc.PoseError, match=r'^bottle_pose.orientation: quaternion norm 5.0 is not 1'):
        mc.reset_request_to_args(req)
    req.bottle_pose.orientation.w = 1.0
    req.randomize_bottle = True
    with pytest.raises(mc.PoseError, match='^bottle_pose: set together with randomize_bottle'):
        mc.reset_request_to_args(req)
    req = ResetScene.Request()
    req.target_pose.position.x = 2.0
    req.target_pose.orientation.z, req.target_pose.orientation.w = 1.0, 0.0
    with pytest.raises(mc.PoseError, match='^target_pose.orientation: the platform is placed axis-aligned'):
        mc.reset_request_to_args(req)
    req.target_pose.orientation.z, req.target_pose.orientation.w = 0.0, 1.0
    assert np.array_equal(mc.reset_request_to_args(req)['p_W_target'], [2.0, 0.0, 0.0])


def test_release_state_fields_checked():
    from bottleflip_core.release_state import ReleaseState
    X = np.eye(4)
    X[:3, 3] = [0.5, 0.0, 0.8]
    rs = ReleaseState(X_WB=X, w_WB=np.array([0, -7.0, 0]), v_WBcm=np.array([3.0, 0, 2.0]),
                      p_WBcm=np.array([0.5, 0, 0.83]), flight_time=0.6, flips=1, impact_angle=-0.3,
                      landing_point=np.array([2.0, 0, 0]), impact_velocity=np.array([3.0, 0, -3.0]),
                      release_time_tolerance=0.002, velocity_tolerance=0.05)
    assert mc.msg_to_release(mc.release_to_msg(rs)).flight_time == 0.6
    for edit, match in ((lambda m: setattr(m.pose.header, 'frame_id', 'map'), "release.pose.header.frame_id"),
                        (lambda m: setattr(m, 'flips', 99), r'release.flips: 99 not in \[1, 3\]'),
                        (lambda m: setattr(m.com_position, 'x', math.nan), 'release.com_position: contains NaN'),
                        (lambda m: setattr(m, 'flight_time', -1.0), 'release.flight_time: -1.0 s, must be > 0'),
                        (lambda m: setattr(m.velocity.linear, 'z', math.inf), 'release.velocity.linear')):
        m = mc.release_to_msg(rs)
        edit(m)
        with pytest.raises(mc.PoseError, match=match):
            mc.msg_to_release(m)
