"""Message conversions of throw targets, stamped poses and joint states:
round trips and the refusals that name the field."""
import math

import numpy as np
import pytest

from bottleflip_core import msg_conversions as mc
from bottleflip_core.rotations import rotation_about
from bottleflip_core.scenario import ARM_JOINT_NAMES, FINGER_JOINT_NAMES


def test_target_round_trip():
    p = np.array([2.1, -0.35, 0.05])
    m = mc.position_to_pose_stamped(p)
    assert m.header.frame_id == 'world' and m.pose.orientation.w == 1.0
    assert np.array_equal(mc.target_from_msg(m), p)


@pytest.mark.parametrize('edit, match', [
    (lambda m: setattr(m.header, 'frame_id', 'map'), "target.header.frame_id: unknown frame 'map', expected 'world'"),
    (lambda m: setattr(m.header, 'frame_id', ''), "target.header.frame_id: empty, expected 'world'"),
    (lambda m: setattr(m.pose.position, 'x', math.inf), 'target.pose.position: contains NaN or infinity'),
    (lambda m: setattr(m.pose.orientation, 'w', 0.5), 'target.pose.orientation: quaternion norm'),
])
def test_bad_targets_name_the_field(edit, match):
    m = mc.position_to_pose_stamped([2.0, 0.0, 0.0])
    edit(m)
    with pytest.raises(mc.PoseError, match=match):
        mc.target_from_msg(m)


def test_pose_stamped_round_trip_keeps_the_orientation():
    X = np.eye(4)
    X[:3, :3] = rotation_about([0.3, -0.2, 1.0], 0.7)
    X[:3, 3] = [0.55, 0.02, 0.19]
    m = mc.position_to_pose_stamped(X[:3, 3])
    m.pose = mc.X_to_pose(X)
    assert np.max(np.abs(mc.pose_stamped_to_X(m, 'cap_pose') - X)) < 1e-12
    m.header.frame_id = 'base'
    with pytest.raises(mc.PoseError, match="cap_pose.header.frame_id: unknown frame 'base'"):
        mc.pose_stamped_to_X(m, 'cap_pose')


def test_joint_state_round_trip_and_extra_joints():
    q = np.linspace(-1.0, 1.2, 7)
    js = mc.q_to_joint_state(q)
    assert list(js.name) == ARM_JOINT_NAMES
    assert np.array_equal(mc.joint_state_to_q(js), q)
    # the simulator's /joint_states: fingers too, in another order
    js.name = list(FINGER_JOINT_NAMES) + list(reversed(ARM_JOINT_NAMES))
    js.position = [0.01, 0.01] + [float(v) for v in reversed(q)]
    assert np.array_equal(mc.joint_state_to_q(js, '/joint_states'), q)
    assert mc.joint_state_to_q(type(js)()) is None       # empty = "not given"


@pytest.mark.parametrize('names, pos, match', [
    (ARM_JOINT_NAMES, [0.0] * 6, 'start: 7 names but 6 positions'),
    (ARM_JOINT_NAMES[:6], [0.0] * 6, r"start: missing arm joints \['lbr_iiwa_joint_7'\]"),
    (ARM_JOINT_NAMES, [0.0] * 6 + [math.nan], 'NaN or infinity'),
])
def test_bad_joint_states_name_the_field(names, pos, match):
    js = mc.q_to_joint_state([0.0] * 7)
    js.name, js.position = list(names), list(pos)
    with pytest.raises(mc.JointStateError, match=match):
        mc.joint_state_to_q(js)
