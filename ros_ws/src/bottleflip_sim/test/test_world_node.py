"""The sim node across processes: services answer (bad requests with the
reason), /clock and /joint_states keep flowing during a long execute, the
camera topics carry the render's intrinsics. Needs the ROS environment
(`source scripts/env.sh` after the workspace build)."""
import os
import random
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import rclpy  # noqa: E402 - ROS is required (no skip)
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import CameraInfo, Image, JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectoryPoint  # noqa: E402

from bottleflip_interfaces.msg import GripperEvent  # noqa: E402
from bottleflip_interfaces.srv import ExecuteTrajectory, ResetScene  # noqa: E402
from bottleflip_core.camera_model import CameraModel  # noqa: E402
from bottleflip_core.scenario import ARM_JOINT_NAMES, load_scenario  # noqa: E402

PKG = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope='module')
def ros():
    domain = str(random.randint(100, 200))
    env = dict(os.environ, ROS_DOMAIN_ID=domain, FASTDDS_BUILTIN_TRANSPORTS='SHM',
               PYTHONPATH=PKG + os.pathsep + os.environ.get('PYTHONPATH', ''))
    proc = subprocess.Popen([sys.executable, '-m', 'bottleflip_sim.sim_node', '--ros-args',
                             '-p', 'rate:=1.0', '-p', 'camera_rate_hz:=5.0'],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    os.environ['ROS_DOMAIN_ID'] = domain
    os.environ['FASTDDS_BUILTIN_TRANSPORTS'] = 'SHM'
    rclpy.init()
    node = Node('test_sim_node_client')
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    th = threading.Thread(target=ex.spin, daemon=True)
    th.start()
    yield node, proc
    ex.shutdown()
    node.destroy_node()
    rclpy.shutdown()
    if proc.poll() is None:
        proc.kill()
        proc.wait()


def _call(client, req, timeout=60.0):
    fut = client.call_async(req)
    t = time.monotonic()
    while not fut.done() and time.monotonic() - t < timeout:
        time.sleep(0.01)
    assert fut.done(), 'service did not answer'
    return fut.result()


def test_node_services_topics_and_shutdown(ros):
    node, proc = ros
    got = {'clock': [], 'js': [], 'depth': [], 'info': []}
    node.create_subscription(Clock, '/clock', lambda m: got['clock'].append(
        (time.monotonic(), m.clock.sec + 1e-9 * m.clock.nanosec)), 10)
    node.create_subscription(JointState, '/joint_states', lambda m: got['js'].append(
        (time.monotonic(), m)), qos_profile_sensor_data)
    node.create_subscription(Image, '/camera/depth/image_raw', lambda m: got['depth'].append(m),
                             qos_profile_sensor_data)
    node.create_subscription(CameraInfo, '/camera/camera_info', lambda m: got['info'].append(m),
                             qos_profile_sensor_data)
    reset = node.create_client(ResetScene, '/sim/reset')
    execute = node.create_client(ExecuteTrajectory, '/sim/execute_trajectory')
    assert reset.wait_for_service(timeout_sec=30) and execute.wait_for_service(timeout_sec=30)

    bad = ResetScene.Request()
    bad.target_pose.position.x = 0.3
    r = _call(reset, bad)
    assert not r.success and 'target_pose' in r.message
    bad = ResetScene.Request()
    bad.bottle_pose.position.x = float('nan')
    r = _call(reset, bad)
    assert not r.success and 'bottle_pose.position: contains NaN' in r.message
    good = ResetScene.Request()
    good.randomize_bottle, good.seed = True, 4
    good.target_pose.position.x, good.target_pose.position.y = 1.7, 0.2
    r = _call(reset, good)
    assert r.success and abs(r.target_pose.position.x - 1.7) < 1e-9
    assert abs(r.bottle_pose.position.x - 0.55) <= 0.05 + 1e-9

    bad_traj = ExecuteTrajectory.Request()
    bad_traj.trajectory.joint_names = ['nope']
    r = _call(execute, bad_traj)                                     # rejected by the converter
    assert not r.success and 'no points' in r.message
    bad_traj.trajectory.points.append(JointTrajectoryPoint(positions=[0.0]))
    r = _call(execute, bad_traj)                                     # rejected by the world
    assert not r.success and 'joint_names' in r.message
    bad_traj.gripper_events.append(GripperEvent(command=7))
    r = _call(execute, bad_traj)
    assert not r.success and 'gripper event 0: command 7' in r.message

    q0 = load_scenario().home_q
    req = ExecuteTrajectory.Request()
    req.trajectory.joint_names = ARM_JOINT_NAMES
    for t, q in ((0.0, q0), (2.0, q0 + 0.15)):
        pt = JointTrajectoryPoint()
        pt.positions = [float(v) for v in q]
        pt.velocities = [0.0] * 7
        pt.accelerations = [0.0] * 7
        pt.time_from_start.sec = int(t)
        req.trajectory.points.append(pt)
    t0 = time.monotonic()
    r = _call(execute, req)
    t1 = time.monotonic()
    assert r.success, r.message
    assert r.max_tracking_error < 0.005 and abs(r.duration - 2.0) < 0.1
    during = [c for c in got['clock'] if t0 < c[0] < t1]
    js = [m for (tw, m) in got['js'] if t0 < tw < t1]
    assert len(during) > 10 and during[-1][1] - during[0][1] > 1.0    # sim time advanced > 1 s
    assert len(js) > 10 and len(js[-1].name) == 9
    assert np.abs(np.array(js[-1].position[:7]) - (q0 + 0.15)).max() < 0.05
    # The camera topics are matched by discovery on their own; on a loaded machine (a CI run
    # beside a campaign) none had arrived by the end of the 2 s motion once: wait for them.
    t_wait = time.monotonic()
    while not (got['depth'] and got['info']) and time.monotonic() - t_wait < 15.0:
        time.sleep(0.1)
    assert got['depth'] and got['info'], (f"camera topics silent {time.monotonic() - t0:.1f} s after the motion "
                                          f"started: depth {len(got['depth'])}, info {len(got['info'])}")
    model = CameraModel.from_scenario(load_scenario())
    info, depth = got['info'][-1], got['depth'][-1]
    assert np.allclose(np.array(info.k).reshape(3, 3), model.K)
    assert info.header.frame_id == 'camera_optical' and depth.encoding == '32FC1'
    assert (depth.width, depth.height) == (model.width, model.height)
    assert proc.poll() is None                                       # still serving
    proc.send_signal(signal.SIGINT)                                  # Ctrl-C: clean exit
    proc.wait(timeout=15)
    log = proc.stdout.read()
    assert proc.returncode == 0, log
    assert 'Traceback' not in log, log

