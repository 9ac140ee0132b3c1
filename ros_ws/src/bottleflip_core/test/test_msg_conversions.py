"""Round trips of msg_conversions for time, poses, trajectories, gripper
events, release states, measured bottle states, throw outcomes and joint
states, and the rejection of bad input with the field named. (Camera images,
camera info and cap detections: test_msg_conversions_perception.py.) Needs
the ROS environment for the message types: source scripts/env.sh."""
import math

import numpy as np
import pytest
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Pose
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from bottleflip_interfaces.msg import GripperEvent as GripperEventMsg
from bottleflip_interfaces.msg import ReleaseState as ReleaseStateMsg

from bottleflip_core import msg_conversions as mc
from bottleflip_core.release_state import ReleaseState
from bottleflip_core.rotations import rotation_about
from bottleflip_core.scenario import ARM_JOINT_NAMES, FINGER_JOINT_NAMES
from bottleflip_core.throw_outcome import BottleState, ThrowOutcomeData
from bottleflip_core.trajectory import GripperEvent, JointTrajectoryData, TrajectoryError

RNG = np.random.default_rng(11)


def _X(axis=(0.3, -1.0, 0.2), angle=2.9, p=(0.5, -0.2, 0.1)):
    X = np.eye(4)
    X[:3, :3] = rotation_about(axis, angle)
    X[:3, 3] = p
    return X


# ---- time -------------------------------------------------------------------------------------
@pytest.mark.parametrize('t', [0.0, 1e-9, 0.25, 12.3456789, 0.9999999999, 1234567.000000001, -1.5])
def test_duration_round_trip_to_the_nanosecond(t):
    d = mc.sec_to_duration(t)
    assert 0 <= d.nanosec < 1_000_000_000
    assert abs(mc.duration_to_sec(d) - t) <= 0.5e-9 + abs(t) * 1e-15


def test_stamp_round_trip_and_carry():
    for t in (0.0, 0.004, 12.3456789, 86400.5):
        st = mc.sec_to_stamp(t)
        assert abs(mc.stamp_to_sec(st) - t) <= 0.5e-9 + t * 1e-15
    st = mc.sec_to_stamp(2.9999999999)                       # rounds up: carried into sec
    assert (st.sec, st.nanosec) == (3, 0)
    st = mc.sec_to_stamp(12.3456789)
    assert st.sec == 12 and abs(st.nanosec - 345678900) <= 1


def test_bad_times_are_rejected_naming_the_field():
    with pytest.raises(mc.TimeError, match=r'^duration.nanosec: 1000000000 outside \[0, 1e9\)'):
        mc.duration_to_sec(Duration(sec=1, nanosec=1_000_000_000))
    with pytest.raises(mc.TimeError, match=r'^image.header.stamp.nanosec: 2000000000'):
        mc.stamp_to_sec(Time(sec=1, nanosec=2_000_000_000), 'image.header.stamp')
    for bad in (math.nan, math.inf):
        with pytest.raises(mc.TimeError, match='release_time: .* not finite'):
            mc.sec_to_duration(bad, 'release_time')
        with pytest.raises(mc.TimeError, match='not finite'):
            mc.sec_to_stamp(bad)
    with pytest.raises(mc.TimeError, match="before the clock's start"):
        mc.sec_to_stamp(-0.5)
    with pytest.raises(mc.TimeError, match='not a number'):
        mc.sec_to_duration('soon')


# ---- poses ------------------------------------------------------------------------------------
def test_pose_round_trip():
    for X in (_X(), _X((1, 0, 0), math.pi), _X((0, 0, 1), 0.0), _X((0, 1, 1), -3.1)):
        assert np.max(np.abs(mc.pose_to_X(mc.X_to_pose(X)) - X)) < 1e-12
    m = mc.X_to_pose_stamped(_X(), mc.sec_to_stamp(3.5), 'world')
    assert m.header.frame_id == 'world' and (m.header.stamp.sec, m.header.stamp.nanosec) == (3, 500_000_000)
    assert np.max(np.abs(mc.pose_stamped_to_X(m, 'bottle_pose') - _X())) < 1e-12


def test_bad_poses_are_rejected_naming_the_field():
    nan = mc.X_to_pose(_X())
    nan.position.y = math.nan
    with pytest.raises(mc.PoseError, match='^cap_pose.position: contains NaN'):
        mc.pose_to_X(nan, 'cap_pose')
    zero = Pose()
    zero.orientation.w = 0.0
    for unit in (True, False):
        with pytest.raises(mc.PoseError, match=r'^cap_pose.orientation: zero quaternion'):
            mc.pose_to_X(zero, 'cap_pose', require_unit_quaternion=unit)
    long = mc.X_to_pose(_X())
    o = long.orientation
    o.x, o.y, o.z, o.w = 2 * o.x, 2 * o.y, 2 * o.z, 2 * o.w
    with pytest.raises(mc.PoseError, match='quaternion norm'):
        mc.pose_to_X(long)
    assert np.max(np.abs(mc.pose_to_X(long, require_unit_quaternion=False) - _X())) < 1e-12   # normalised
    with pytest.raises(mc.PoseError, match=r'final_X_WB: expected a finite 4x4 pose, got shape \(3, 3\)'):
        mc.X_to_pose(np.eye(3), 'final_X_WB')
    bad = _X()
    bad[0, 0] = math.inf
    with pytest.raises(mc.PoseError, match='^pose: expected a finite'):
        mc.X_to_pose(bad)
    other = mc.X_to_pose_stamped(_X(), frame_id='map')
    with pytest.raises(mc.PoseError, match="target.header.frame_id: unknown frame 'map'"):
        mc.pose_stamped_to_X(other, 'target')


def test_reset_poses_default_means_default_and_nothing_is_repaired():
    assert mc.optional_pose_to_X(Pose(), 'bottle_pose') is None          # default Pose: zero position, w = 1
    zero = Pose()
    zero.orientation.w = 0.0
    assert mc.optional_pose_to_X(zero, 'bottle_pose') is None            # all-zero: also the default
    m = Pose()
    m.position.x, m.position.y = 1.7, 0.2
    m.orientation.w = 1.0
    assert np.array_equal(mc.optional_pose_to_X(m, 'target_pose')[:3, 3], [1.7, 0.2, 0.0])
    m.orientation.w = 0.0                                                # a position with a zero quaternion
    with pytest.raises(mc.PoseError, match='^target_pose.orientation: zero quaternion'):
        mc.optional_pose_to_X(m, 'target_pose')
    m = mc.X_to_pose(_X())
    o = m.orientation
    o.x, o.y, o.z, o.w = 5 * o.x, 5 * o.y, 5 * o.z, 5 * o.w               # norm 5: refused, not normalised
    with pytest.raises(mc.PoseError, match=r'^bottle_pose.orientation: quaternion norm 5.0 is not 1'):
        mc.optional_pose_to_X(m, 'bottle_pose')
    m.orientation.z = math.nan
    with pytest.raises(mc.PoseError, match='^bottle_pose.orientation: contains NaN'):
        mc.optional_pose_to_X(m, 'bottle_pose')
    turned = Pose()
    turned.orientation.z, turned.orientation.w = 1.0, 0.0                # zero position, not the identity
    with pytest.raises(mc.PoseError, match=r'^bottle_pose: position \(0, 0, 0\) means "the default"'):
        mc.optional_pose_to_X(turned, 'bottle_pose')


def test_vectors_and_points():
    v = np.array([0.1, -2.0, 3.5])
    assert np.array_equal(mc.np3(mc.vec3(v)), v) and np.array_equal(mc.np3(mc.point(v)), v)
    with pytest.raises(ValueError, match='landing_point: expected 3 numbers, got 4'):
        mc.point([1, 2, 3, 4], 'landing_point')
    with pytest.raises(ValueError, match='w_WB: expected 3 numbers, got 2'):
        mc.vec3([1, 2], 'w_WB')
    with pytest.raises(ValueError, match='com_position: contains NaN'):
        mc.np3(mc.point([0, math.nan, 0]), 'com_position')


# ---- trajectories -----------------------------------------------------------------------------
def test_trajectory_round_trip():
    t = np.array([0.0, 0.1234567891, 0.5, 2.0])
    q = RNG.normal(size=(4, 7))
    for qd, qdd in ((None, None), (RNG.normal(size=(4, 7)), None), (RNG.normal(size=(4, 7)), RNG.normal(size=(4, 7)))):
        tr = JointTrajectoryData(list(ARM_JOINT_NAMES), t, q, qd, qdd)
        msg = mc.traj_to_msg(tr)
        assert msg.header.frame_id == 'world' and len(msg.points) == 4
        back = mc.msg_to_traj(msg)
        assert back.joint_names == ARM_JOINT_NAMES and np.max(np.abs(back.t - t)) <= 0.5e-9
        assert np.array_equal(back.q, q)
        for a, b in ((back.qd, qd), (back.qdd, qdd)):
            assert (a is None and b is None) or np.array_equal(a, b)


def test_bad_trajectories_are_rejected_naming_the_point():
    def msg(n_pos=7, n_vel=7, nanosec=0):
        m = JointTrajectory()
        m.joint_names = list(ARM_JOINT_NAMES)
        for i in range(2):
            m.points.append(JointTrajectoryPoint(positions=[0.0] * 7, velocities=[0.0] * 7))
            m.points[-1].time_from_start.sec = i
        m.points[1].positions = [0.0] * n_pos
        m.points[1].velocities = [0.0] * n_vel
        m.points[1].time_from_start.nanosec = nanosec
        return m
    for kw, expect in (({'n_pos': 6}, 'point 1: 6 positions for 7 joint names'),
                       ({'n_vel': 8}, 'point 1: 8 velocities for 7 joint names'),
                       ({'nanosec': 1_000_000_000}, r'point 1: time_from_start.nanosec: 1000000000 outside')):
        with pytest.raises(TrajectoryError, match=expect):
            mc.msg_to_traj(msg(**kw))
    with pytest.raises(TrajectoryError, match='point 1: 0 velocities for 7 joint names'):
        mc.msg_to_traj(msg(n_vel=0))                                     # never dropped silently
    m = msg()
    m.joint_names = []
    with pytest.raises(TrajectoryError, match='joint_names is empty'):
        mc.msg_to_traj(m)
    m = msg()
    m.points = []
    with pytest.raises(TrajectoryError, match='no points'):
        mc.msg_to_traj(m)


# ---- gripper events ---------------------------------------------------------------------------
def test_gripper_events_round_trip():
    events = [GripperEvent(0.0, 'open', 0.08, 80.0), GripperEvent(1.2345678901, 'close', 0.02, 40.0),
              GripperEvent(2.5, 'open', 0.06, 0.0, is_release=True)]
    msgs = mc.gripper_events_to_msgs(events)
    assert [m.command for m in msgs] == [GripperEventMsg.OPEN, GripperEventMsg.CLOSE, GripperEventMsg.OPEN]
    back = mc.msgs_to_gripper_events(msgs)
    assert all(isinstance(e, GripperEvent) for e in back)
    for a, b in zip(back, events):
        assert (a.command, a.width_m, a.force_n, a.is_release) == (b.command, b.width_m, b.force_n, b.is_release)
        assert abs(a.time_from_start_s - b.time_from_start_s) <= 0.5e-9
    assert mc.msgs_to_gripper_events([]) == []


def test_bad_gripper_events_are_rejected_naming_the_event_and_field():
    def ev(**kw):
        m = GripperEventMsg(command=GripperEventMsg.OPEN, width_m=0.05, force_n=10.0)
        for k, v in kw.items():
            if k == 'nanosec':
                m.time_from_start.nanosec = v
            else:
                setattr(m, k, v)
        return m
    ok = ev()
    for kw, expect in (({'command': 5}, 'gripper event 1: command 5 is neither OPEN (0) nor CLOSE (1)'),
                       ({'width_m': math.nan}, 'gripper event 1: width_m = nan must be finite'),
                       ({'force_n': -1.0}, 'gripper event 1: force_n = -1.0 must be finite and >= 0'),
                       ({'nanosec': 1_500_000_000}, 'gripper event 1: time_from_start.nanosec: 1500000000'),
                       ({'command': GripperEventMsg.CLOSE, 'is_release': True},
                        'gripper event 1: is_release needs an open command')):
        with pytest.raises(TrajectoryError, match=expect.replace('(', r'\(').replace(')', r'\)')):
            mc.msgs_to_gripper_events([ok, ev(**kw)])
    with pytest.raises(TrajectoryError, match='gripper event 0: expected a GripperEvent, got dict'):
        mc.gripper_events_to_msgs([{'t': 0.0, 'command': 'open'}])


# ---- release states ---------------------------------------------------------------------------
def test_planned_release_state_round_trip():
    X = _X()
    rs = ReleaseState(X_WB=X, w_WB=np.array([0.1, -12.0, 0.3]), v_WBcm=np.array([2.0, 0.1, 3.0]),
                      p_WBcm=X[:3, 3] + X[:3, 2] * 0.03, flight_time=0.61, flips=1, impact_angle=0.2,
                      landing_point=np.array([1.9, 0.3, 0.0]), impact_velocity=np.array([2.0, 0.1, -3.1]),
                      release_time_tolerance=0.004, velocity_tolerance=0.05)
    back = mc.msg_to_release(mc.release_to_msg(rs))
    assert np.max(np.abs(back.X_WB - X)) < 1e-12
    for k in ('w_WB', 'v_WBcm', 'p_WBcm', 'landing_point', 'impact_velocity'):
        assert np.array_equal(getattr(back, k), getattr(rs, k)), k
    for k in ('flight_time', 'flips', 'impact_angle', 'release_time_tolerance', 'velocity_tolerance'):
        assert getattr(back, k) == getattr(rs, k), k
    m = mc.release_to_msg(rs)
    m.velocity.linear.x = math.nan
    with pytest.raises(mc.PoseError, match='release.velocity'):
        mc.msg_to_release(m)


def test_planned_spin_at_impact_round_trip():
    """ReleaseState.impact_spin: a water plan's spin at impact (meta['water'])
    travels in impact_spin_rate; a rigid plan sends 0 and reads back None;
    a negative or non-finite value is refused by name."""
    X = _X()
    rs = ReleaseState(X_WB=X, w_WB=np.array([0.0, -7.0, 0.0]), v_WBcm=np.array([2.0, 0.1, 3.0]),
                      p_WBcm=X[:3, 3], flight_time=0.78, meta={'water': {'omega_impact_rad_s': 5.9}})
    m = mc.release_to_msg(rs)
    assert m.impact_spin_rate == 5.9
    assert mc.msg_to_release(m).impact_spin() == 5.9
    rs.meta = {}
    assert rs.impact_spin() is None and mc.release_to_msg(rs).impact_spin_rate == 0.0
    assert mc.msg_to_release(mc.release_to_msg(rs)).impact_spin() is None
    for bad, expect in ((-1.0, 'must be >= 0'), (math.nan, 'is not finite')):
        m.impact_spin_rate = bad
        with pytest.raises(mc.PoseError, match=f'release.impact_spin_rate: .*{expect}'):
            mc.msg_to_release(m)


def _bottle_state(t=3.25):
    X = _X()
    return BottleState(X, np.array([0.2, -11.0, 0.1]), np.array([2.1, 0.2, 2.9]), X[:3, 3] + 0.03 * X[:3, 2], t)


def test_measured_bottle_state_round_trip():
    s = _bottle_state()
    m = mc.bottle_state_to_release_msg(s, 0.58)
    assert m.pose.header.frame_id == 'world' and m.flight_time == 0.58
    back = mc.release_msg_to_bottle_state(m)
    assert np.max(np.abs(back.X_WB - s.X_WB)) < 1e-12 and abs(back.t - s.t) <= 0.5e-9
    for k in ('w_WB', 'v_WBcm', 'p_WBcm'):
        assert np.array_equal(getattr(back, k), getattr(s, k)), k
    empty = mc.bottle_state_to_release_msg(None)
    assert empty == ReleaseStateMsg() and mc.release_msg_to_bottle_state(empty) is None
    m.com_position.z = math.inf
    with pytest.raises(ValueError, match='^release.com_position: contains NaN or infinity'):
        mc.release_msg_to_bottle_state(m)
    with pytest.raises(ValueError, match=r'release.w_WB: expected 3 numbers'):
        mc.bottle_state_to_release_msg(BottleState(s.X_WB, np.zeros(2), s.v_WBcm, s.p_WBcm, 1.0))


# ---- throw outcomes ---------------------------------------------------------------------------
def test_throw_outcome_round_trip():
    rel, imp = _bottle_state(3.25), _bottle_state(3.83)
    out = ThrowOutcomeData(success=True, upright=True, on_target=True, flip_angle=6.4, landing_error=0.012,
                           tilt=0.01, settle_time=0.35, failure_reason='',
                           final_X_WB=_X((0, 0, 1), 0.3, (1.9, 0.3, 0.0)),
                           flight_time=0.58, release=rel, flip_axis_W=np.array([0.0, 1.0, 0.0]),
                           first_impact_with='target', slip_translation=0.0004, slip_rotation=0.002,
                           impact_state=imp, impact_angle=0.21)
    m = mc.throw_outcome_to_msg(out, mc.sec_to_stamp(4.5), seed=2 ** 32 + 7)
    assert m.seed == 7 and m.header.frame_id == 'world' and m.header.stamp.sec == 4
    r = m.release_actual
    assert r.flips == 1 and r.impact_angle == 0.21 and r.flight_time == 0.58
    assert np.array_equal(mc.np3(r.impact_velocity), imp.v_WBcm)
    assert np.array_equal(mc.np3(r.landing_point), out.final_X_WB[:3, 3])
    back = mc.msg_to_throw_outcome(m)
    for k in ('success', 'upright', 'on_target', 'flip_angle', 'landing_error', 'tilt', 'settle_time',
              'failure_reason', 'flight_time', 'slip_translation', 'slip_rotation', 'impact_angle'):
        assert getattr(back, k) == getattr(out, k), k
    assert np.max(np.abs(back.final_X_WB - out.final_X_WB)) < 1e-12
    assert np.max(np.abs(back.release.X_WB - rel.X_WB)) < 1e-12 and np.array_equal(back.release.w_WB, rel.w_WB)
    assert abs(back.release.t - rel.t) <= 0.5e-9
    assert back.impact_state is None and back.first_impact_with == ''          # not carried
    # A throw that never released: NaN times and no release state survive.
    failed = ThrowOutcomeData(failure_reason='no_release')
    back = mc.msg_to_throw_outcome(mc.throw_outcome_to_msg(failed))
    assert back.failure_reason == 'no_release' and back.release is None and math.isnan(back.flight_time)
    o = m.final_pose.orientation
    o.x, o.y, o.z, o.w = 0.0, 0.0, 0.0, 0.0
    with pytest.raises(mc.PoseError, match='^outcome.final_pose.orientation'):
        mc.msg_to_throw_outcome(m)


# ---- joint states -----------------------------------------------------------------------------
def test_joint_state_round_trip():
    names = ARM_JOINT_NAMES + FINGER_JOINT_NAMES
    q, qd, eff = RNG.normal(size=9), RNG.normal(size=9), RNG.normal(size=9)
    m = mc.joint_state_to_msg(names, q, qd, eff, stamp=mc.sec_to_stamp(1.5))
    assert m.header.stamp.sec == 1 and m.name == names
    n2, q2, qd2, e2 = mc.msg_to_joint_state(m)
    assert n2 == names and np.array_equal(q2, q) and np.array_equal(qd2, qd) and np.array_equal(e2, eff)
    assert mc.msg_to_joint_state(mc.joint_state_to_msg(names, q))[2:] == (None, None)
    assert np.array_equal(mc.joint_state_to_q(m), q[:7])                  # the arm joints, by name
    assert np.array_equal(mc.joint_state_to_q(mc.q_to_joint_state(q[:7])), q[:7])


def test_bad_joint_states_are_rejected_naming_the_field():
    names = list(ARM_JOINT_NAMES)
    with pytest.raises(mc.JointStateError, match=r'joint_state.velocity: 6 values for 7 names'):
        mc.joint_state_to_msg(names, np.zeros(7), np.zeros(6))
    m = JointState(name=names, position=[0.0] * 7, velocity=[0.0] * 8)
    with pytest.raises(mc.JointStateError, match=r'^js.velocity: 8 values for 7 names'):
        mc.msg_to_joint_state(m, 'js')
    m = JointState(name=names, position=[0.0] * 6 + [math.nan])
    with pytest.raises(mc.JointStateError, match=r'^joint_state.position: contains NaN'):
        mc.msg_to_joint_state(m)
    with pytest.raises(mc.JointStateError, match=r'^start: joint positions contain NaN'):
        mc.joint_state_to_q(m)


def test_throw_correction_round_trip_and_refusals():
    from bottleflip_core.throw_correction import ThrowCorrection
    c = ThrowCorrection(aim_along_m=-0.031, aim_lateral_m=0.012, dw_flip_rad_s=-0.2)
    assert mc.msg_to_throw_correction(mc.throw_correction_to_msg(c)) == c
    m = mc.throw_correction_to_msg(c)
    m.aim_lateral_m = 0.7
    with pytest.raises(mc.ThrowCorrectionError, match=r'correction: throw correction aim_lateral_m: 0.7 outside'):
        mc.msg_to_throw_correction(m)
