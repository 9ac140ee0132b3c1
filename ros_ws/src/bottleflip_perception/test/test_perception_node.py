"""perception_node in its own process: rendered frames in, detections out.

The test plays the simulator: it publishes /camera/camera_info,
/joint_states and /camera/depth/image_raw (rendered from a known scene) and
checks /perception/detection and /perception/cap_pose. Needs the ROS
environment (source scripts/env.sh)."""
import os
import subprocess
import sys
import time

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from perception_scene import PerceptionScene  # noqa: E402

import rclpy  # noqa: E402
from bottleflip_interfaces.msg import CapDetection  # noqa: E402
from geometry_msgs.msg import PoseWithCovarianceStamped  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from sensor_msgs.msg import CameraInfo, Image, JointState  # noqa: E402

from bottleflip_core.image_codec import depth_to_bytes  # noqa: E402
from bottleflip_core.scenario import ARM_JOINT_NAMES  # noqa: E402

PKG_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope='module')
def ros():
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(100 + os.getpid() % 100)
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    env['FASTDDS_BUILTIN_TRANSPORTS'] = 'SHM'
    env['PYTHONPATH'] = PKG_DIR + os.pathsep + env.get('PYTHONPATH', '')
    proc = subprocess.Popen([sys.executable, '-m', 'bottleflip_perception.perception_node',
                             '--ros-args', '-p', 'process_rate_hz:=0.0', '-p', 'log_throttle_s:=0.5'],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    rclpy.init()
    node = rclpy.create_node('perception_node_test')
    got = {'det': [], 'pose': []}
    node.create_subscription(CapDetection, '/perception/detection', lambda m: got['det'].append(m), 10)
    node.create_subscription(PoseWithCovarianceStamped, '/perception/cap_pose',
                             lambda m: got['pose'].append(m), 10)
    pubs = dict(info=node.create_publisher(CameraInfo, '/camera/camera_info', qos_profile_sensor_data),
                js=node.create_publisher(JointState, '/joint_states', qos_profile_sensor_data),
                depth=node.create_publisher(Image, '/camera/depth/image_raw', qos_profile_sensor_data))
    scene = PerceptionScene()
    yield node, pubs, got, scene, proc
    scene.close()
    node.destroy_node()
    rclpy.shutdown()
    proc.terminate()
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:
        proc.kill()


def _stamp(msg, t):
    msg.header.stamp.sec = int(t)
    msg.header.stamp.nanosec = int(round((t - int(t)) * 1e9))


def _send(node, pubs, scene, depth, t_img, t_js, with_info=True):
    if with_info:
        info = CameraInfo()
        _stamp(info, t_img)
        info.width, info.height = scene.model.width, scene.model.height
        info.k = [float(v) for v in scene.model.K.reshape(-1)]
        pubs['info'].publish(info)
    js = JointState()
    _stamp(js, t_js)
    js.name = list(ARM_JOINT_NAMES)
    js.position = [float(v) for v in scene.q]
    pubs['js'].publish(js)
    img = Image()
    _stamp(img, t_img)
    img.encoding, img.height, img.width, img.step, data = depth_to_bytes(depth)
    img.data = data
    pubs['depth'].publish(img)


def _send_until(node, pubs, scene, depth, t_img, t_js, got, n, with_info=True, timeout_s=20.0):
    """Send one frame, again every 0.5 s (the same stamps: a repeat of a
    processed frame is dropped by the node's rate rule) until detection n+1
    arrives: the topics are best effort (sensor data QoS), a message can be lost."""
    t_end = time.monotonic() + timeout_s
    while len(got['det']) <= n and time.monotonic() < t_end:
        _send(node, pubs, scene, depth, t_img, t_js, with_info)
        for _ in range(10):
            rclpy.spin_once(node, timeout_sec=0.05)
            if len(got['det']) > n:
                break
    return len(got['det']) > n


def _wait(node, got, n, timeout_s=20.0):
    t_end = time.monotonic() + timeout_s
    while len(got['det']) < n and time.monotonic() < t_end:
        rclpy.spin_once(node, timeout_sec=0.05)
    return len(got['det']) >= n


def test_node_detects_reports_bad_and_stale(ros):
    node, pubs, got, scene, proc = ros
    scene.place_upright(0.03, -0.02, 0.7)
    _, depth = scene.render(rng=np.random.default_rng(0), noise=True)
    # Discovery: every publisher matched with the node's subscription (a message
    # published before its topic is matched is lost, and each topic matches on its own),
    t_end = time.monotonic() + 30.0
    while any(p.get_subscription_count() < 1 for p in pubs.values()) and time.monotonic() < t_end:
        rclpy.spin_once(node, timeout_sec=0.05)
    assert all(p.get_subscription_count() >= 1 for p in pubs.values()), \
        {k: p.get_subscription_count() for k, p in pubs.items()}
    # then resend the first frame (without camera_info) until the node answers.
    t = 10.0
    t_end = time.monotonic() + 30.0
    while not got['det'] and time.monotonic() < t_end:
        t += 0.2
        _send(node, pubs, scene, depth, t, t, with_info=False)
        for _ in range(10):
            rclpy.spin_once(node, timeout_sec=0.05)
    assert got['det'], 'no detection from perception_node'
    assert got['det'][-1].status == CapDetection.BAD_IMAGE and 'camera_info' in got['det'][-1].message
    # With camera_info: a detection.
    n = len(got['det'])
    t += 0.2
    assert _send_until(node, pubs, scene, depth, t, t, got, n)
    ok = got['det'][-1]
    assert ok.status == CapDetection.OK, ok.message
    assert _wait(node, {'det': got['pose']}, 1, 5.0)
    pose = got['pose'][-1]
    p = np.array([pose.pose.pose.position.x, pose.pose.pose.position.y, pose.pose.pose.position.z])
    assert np.linalg.norm(p - scene.p_W_cap_true()) < 0.003
    assert pose.header.frame_id == 'world'
    assert pose.pose.covariance[0] > 0 and abs(ok.tilt) < np.radians(3)
    # An all-NaN image: bad image, and the node keeps running.
    n = len(got['det'])
    assert _send_until(node, pubs, scene, np.full_like(depth, np.nan), t + 1.0, t + 1.0, got, n)
    assert got['det'][-1].status == CapDetection.BAD_IMAGE, got['det'][-1].message
    # A depth image of another size than camera_info says: bad image.
    n = len(got['det'])
    assert _send_until(node, pubs, scene, depth[::2, ::2].copy(), t + 2.0, t + 2.0, got, n, with_info=False)
    assert got['det'][-1].status == CapDetection.BAD_IMAGE and 'camera_info' in got['det'][-1].message
    # Joint states 1 s older than the image: stale input.
    n = len(got['det'])
    assert _send_until(node, pubs, scene, depth, t + 4.0, t + 3.0, got, n)
    assert got['det'][-1].status == CapDetection.STALE_INPUT, got['det'][-1].message
    assert 'stale' in got['det'][-1].message
    # A malformed stamp (nanosec >= 1e9): the frame is dropped with a warning, the node keeps running.
    n = len(got['det'])
    img = Image()
    img.header.stamp.sec, img.header.stamp.nanosec = int(t + 5.0), 1_500_000_000
    img.encoding, img.height, img.width, img.step, img.data = depth_to_bytes(depth)
    pubs['depth'].publish(img)
    for _ in range(20):
        rclpy.spin_once(node, timeout_sec=0.05)
    assert len(got['det']) == n
    assert proc.poll() is None
