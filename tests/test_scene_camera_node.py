"""The sim node's scene camera: on /scene_camera/render it publishes colour,
depth, camera info and the camera pose (stamped, in the scene camera frame),
and the landed-bottle perception finds the bottle in the depth image that
came over ROS where the reset put it. The camera is aimed at the start
platform here (scenario parent: world), where a reset places a bottle; the
default scenario aims it at the target. Real node process."""
import numpy as np
import yaml
from geometry_msgs.msg import PoseStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, Image
from std_srvs.srv import Trigger

from bottleflip_core import msg_conversions as mc
from bottleflip_core.scenario import load_scenario
from bottleflip_core.scene_camera import SCENE_CAMERA_FRAME, scene_camera_pose
from bottleflip_interfaces.srv import ResetScene
from bottleflip_perception.bottle_fit import BottleShape
from bottleflip_perception.landed_bottle import LandingScene, observe_landed_bottle

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
OVERRIDE = {'scene_camera': {'parent': 'world', 'xyz': [0.55, -0.55, 0.95], 'look_at_xyz': [0.55, 0.0, 0.0],
                             'rate_hz': 0.0}}


def test_scene_camera_render_on_request_and_the_bottle_in_it(ros, tmp_path):
    path = tmp_path / 'scene_camera_at_start.yaml'
    path.write_text(yaml.safe_dump(OVERRIDE))
    sc = load_scenario(str(path))
    ros.start_node('bottleflip_sim', 'bottleflip_sim', {'scenario': str(path), 'camera_rate_hz': 0.0,
                                                        'rate': 0.0})
    ros.wait_for_service('/sim/reset', timeout=60.0)
    req = ResetScene.Request()
    req.randomize_bottle, req.seed = True, 5
    res = ros.call(ResetScene, '/sim/reset', req)
    assert res.success, res.message
    X_WB_true = mc.pose_to_X(res.bottle_pose)              # scoring only
    ok = ros.call(Trigger, '/scene_camera/render', Trigger.Request())
    assert ok.success and 'published at sim time' in ok.message, ok.message
    depth_msg = ros.collect(Image, '/scene_camera/depth/image_raw', qos=LATCHED, timeout=30.0)[-1]
    rgb_msg = ros.collect(Image, '/scene_camera/color/image_raw', qos=LATCHED, timeout=30.0)[-1]
    info = ros.collect(CameraInfo, '/scene_camera/camera_info', qos=LATCHED, timeout=30.0)[-1]
    pose = ros.collect(PoseStamped, '/scene_camera/pose', qos=LATCHED, timeout=30.0)[-1]
    for m in (depth_msg, rgb_msg, info):
        assert m.header.frame_id == SCENE_CAMERA_FRAME
    assert pose.header.frame_id == 'world'
    assert depth_msg.header.stamp == info.header.stamp == pose.header.stamp
    assert mc.stamp_to_sec(depth_msg.header.stamp) > 0.0
    assert (depth_msg.height, depth_msg.width, depth_msg.encoding) == (360, 480, '32FC1')
    assert rgb_msg.encoding == 'rgb8'
    model = mc.camera_info_to_model(info)
    assert (model.fx, model.cx, model.width) == (sc.scene_camera.fx, sc.scene_camera.cx, sc.scene_camera.width)
    X_WS = mc.pose_stamped_to_X(pose)
    assert np.allclose(X_WS, scene_camera_pose(sc), atol=1e-6)
    depth = mc.image_to_depth(depth_msg)
    scene = LandingScene(sc.p_W_start, np.asarray(sc.start_platform.size_xyz), sc.floor.z_m)
    seen = observe_landed_bottle(depth, model, X_WS, scene, BottleShape.from_scenario(sc))
    assert seen.status == 'upright' and seen.on_platform, seen.message
    assert np.linalg.norm(seen.p_W_base[:2] - X_WB_true[:2, 3]) < 0.006     # m
    assert np.degrees(seen.tilt_rad) < 3.0
