"""Scene content without ROS: bodies where the robot model and scenario put
them, the predicted arc ending at the planned landing, the trace and outcome."""
import numpy as np
import pytest

from bottleflip_core import robot_model
from bottleflip_core.release_state import ReleaseState
from bottleflip_core.scenario import ARM_JOINT_NAMES, load_scenario
from bottleflip_viz.scene_content import (SceneContent, flight_arc, frustum_lines, outcome_text, segment_pose,
                                         translation)


@pytest.fixture(scope='module')
def sc():
    return load_scenario()


def by_name(shapes):
    return {s.name: s for s in shapes}


def test_robot_links_follow_forward_kinematics(sc):
    import pinocchio as pin
    scene = SceneContent(sc)
    q = np.array(sc.robot.home_q) + 0.1
    scene.set_joint_state(ARM_JOINT_NAMES, q)
    shapes = by_name(scene.shapes())
    model = robot_model.pinocchio_model(sc)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    p_body = data.oMf[model.getFrameId(robot_model.GRIPPER_BODY)].translation
    # the last link segment ends at the gripper body origin (the flange)
    link7 = shapes['robot/lbr_iiwa_link_7']
    tip = link7.X_W[:3, 3] + link7.X_W[:3, 2] * link7.size[2] / 2
    assert np.linalg.norm(tip - p_body) < 1e-6
    assert {'gripper/body', 'gripper/wsg_finger_left', 'gripper/wsg_finger_right', 'camera/frustum',
            'start_platform/box', 'target_platform/box'} <= set(shapes)
    # 8 segments of the frustum, all starting from the camera optical centre every other point
    fr = shapes['camera/frustum'].points
    assert fr.shape == (16, 3)
    p_cam = data.oMf[model.getFrameId(robot_model.CAMERA_FRAME)].translation
    assert np.linalg.norm(fr[0] - p_cam) < 1e-6


def test_platform_top_at_scenario_and_target_moves(sc):
    scene = SceneContent(sc)
    s = by_name(scene.shapes())
    box = s['target_platform/box']
    assert box.X_W[2, 3] + box.size[2] / 2 == pytest.approx(sc.p_W_target[2])
    scene.set_target([2.3, -0.2, 0.1])
    box = by_name(scene.shapes())['target_platform/box']
    assert box.X_W[:2, 3] == pytest.approx([2.3, -0.2])
    assert box.X_W[2, 3] + box.size[2] / 2 == pytest.approx(0.1)


def test_bottle_shapes_at_pose(sc):
    scene = SceneContent(sc)
    assert 'bottle/body' not in by_name(scene.shapes())
    X = translation([0.5, 0.1, 0.0])
    scene.set_bottle_pose(X)
    s = by_name(scene.shapes())
    assert s['bottle/body'].X_W[:3, 3] == pytest.approx([0.5, 0.1, sc.bottle.body_length_m / 2])
    assert s['bottle/cap'].X_W[2, 3] == pytest.approx(sc.bottle.cap_z_m)


def test_flight_arc_is_ballistic():
    p0, v0, T = np.array([0.5, 0, 0.8]), np.array([2.0, 0.5, 1.0]), 0.7
    pts = flight_arc(p0, v0, T, 9.81, n=15)
    assert pts[0] == pytest.approx(p0)
    assert pts[-1] == pytest.approx(p0 + v0 * T + [0, 0, -0.5 * 9.81 * T ** 2])
    # constant second difference = g dt^2
    dt = T / 14
    assert np.diff(pts[:, 2], 2) == pytest.approx(np.full(13, -9.81 * dt ** 2))


def test_plan_trace_and_outcome(sc):
    scene = SceneContent(sc)
    q0 = np.array(sc.robot.home_q)
    q_swing = np.linspace(q0, q0 + 0.3, 200)
    rel = ReleaseState(X_WB=np.eye(4), w_WB=np.zeros(3), v_WBcm=np.array([3.0, 0, 2.0]),
                       p_WBcm=np.array([0.6, 0, 0.9]), flight_time=0.8)
    scene.set_phase('plan_throw')
    scene.set_planned_swing(q_swing)
    scene.set_planned_release(rel)
    scene.set_phase('swing')
    for x in np.linspace(0.6, 2.0, 30):
        scene.set_bottle_pose(translation([x, 0, 0.5]))
    scene.set_outcome(True, 'success: landed 12 mm from the target centre')
    s = by_name(scene.shapes())
    assert len(s['swing/tcp_path'].points) == 60
    assert s['swing/tcp_path'].points[-1] == pytest.approx(scene.robot.tcp_path(q_swing[-1:])[0])
    assert s['release/point'].X_W[:3, 3] == pytest.approx(rel.p_WBcm)
    assert s['arc/predicted'].points[-1][0] == pytest.approx(0.6 + 3.0 * 0.8)
    assert len(s['trace/actual'].points) == 30
    assert s['outcome/text'].text.startswith('success')
    assert s['outcome/text'].rgba[1] > s['outcome/text'].rgba[0]
    scene.set_phase('reset')     # the next throw starts clean
    s = by_name(scene.shapes())
    assert not {'swing/tcp_path', 'release/point', 'arc/predicted', 'trace/actual'} & set(s)
    assert s['outcome/text'].text == 'phase: reset'


def test_segment_pose_axis():
    X, L = segment_pose([0, 0, 0], [0, 3, 4])
    assert L == pytest.approx(5.0)
    assert X[:3, 2] == pytest.approx([0, 0.6, 0.8])
    assert X[:3, :3] @ X[:3, :3].T == pytest.approx(np.eye(3))


def test_frustum_corners_at_depth():
    pts = frustum_lines(np.eye(4), 320, 240, 277.0, 277.0, 160.0, 120.0, depth_m=0.5)
    assert pts[1] == pytest.approx([-160 / 277 * 0.5, -120 / 277 * 0.5, 0.5])


def test_outcome_text_units():
    t = outcome_text(False, 'fell_over', 0.0234, np.radians(305.0), np.radians(80.0))
    assert t == 'failed: fell_over, landed 23 mm from the target centre, flip 305 deg, tilt 80.0 deg'
