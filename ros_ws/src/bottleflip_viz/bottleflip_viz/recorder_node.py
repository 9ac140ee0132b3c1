"""The recorder node: ROS 2 bags (MCAP) of throws.

Subscribes (serialized, never decoded) to the throw's topics and, while a
recording runs, writes each message with log time = this node's sim time
(use_sim_time on /clock) at receipt. recorder/start (StartRecording) opens
<directory>/<name>.mcap, first with the last message of each latched topic
(phase, target, plans); recorder/stop (std_srvs/Trigger) closes it and
answers its path and message counts. With `output_dir` set it records from
start-up to shutdown. Bag layout: bag_file.py.
"""
from __future__ import annotations

import importlib
import os
import sys
import threading
import time
from datetime import datetime, timezone

import rclpy
from bottleflip_core.node_startup import exit_code_for
from bottleflip_interfaces.srv import StartRecording
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from std_srvs.srv import Trigger

from bottleflip_viz.bag_file import BagWriter

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
RELIABLE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
# topic (relative) -> (type, QoS kind): what a throw bag holds
TOPICS = {
    'clock': ('rosgraph_msgs/msg/Clock', 'reliable'),
    'joint_states': ('sensor_msgs/msg/JointState', 'sensor'),
    'camera/color/image_raw': ('sensor_msgs/msg/Image', 'sensor'),
    'camera/depth/image_raw': ('sensor_msgs/msg/Image', 'sensor'),
    'camera/camera_info': ('sensor_msgs/msg/CameraInfo', 'sensor'),
    'perception/detection': ('bottleflip_interfaces/msg/CapDetection', 'reliable'),
    'perception/cap_pose': ('geometry_msgs/msg/PoseWithCovarianceStamped', 'reliable'),
    'sim/bottle_pose': ('geometry_msgs/msg/PoseStamped', 'sensor'),
    'sim/throw_outcome': ('bottleflip_interfaces/msg/ThrowOutcome', 'reliable'),
    'executive/phase': ('std_msgs/msg/String', 'latched'),
    'executive/target': ('geometry_msgs/msg/PoseStamped', 'latched'),
    'executive/planned_swing': ('trajectory_msgs/msg/JointTrajectory', 'latched'),
    'executive/planned_release': ('bottleflip_interfaces/msg/ReleaseState', 'latched'),
    'executive/throw_outcome': ('bottleflip_interfaces/msg/ThrowOutcome', 'reliable'),
    'viz/markers': ('visualization_msgs/msg/MarkerArray', 'reliable'),
}
QOS = {'sensor': qos_profile_sensor_data, 'reliable': RELIABLE, 'latched': LATCHED}
# rosbag2's offered_qos_profiles metadata per QoS kind
QOS_YAML = {k: (f'- history: 1\n  depth: {q.depth}\n  reliability: {int(q.reliability)}\n'
                f'  durability: {int(q.durability)}\n') for k, q in QOS.items()}
STOP_DRAIN_S = 0.5   # on stop, messages already in flight get this long to arrive (wall s)


def get_message(type_name: str):
    """The Python class of 'pkg/msg/Name'."""
    pkg, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def bag_name_now() -> str:
    return 'throw_' + datetime.now(timezone.utc).strftime('%Y%m%dT%H%M%S_%fZ')


class RecorderNode(Node):
    def __init__(self):
        super().__init__('bottleflip_recorder')
        self.declare_parameter('output_dir', '', descriptor=ParameterDescriptor(
            description="record from start-up to shutdown into this directory ('' = only on recorder/start)"))
        self.lock = threading.Lock()
        self.bag: BagWriter | None = None
        self.latched: dict = {}   # topic -> (log_time_ns, bytes) of the last latched message
        self.topics = {}
        for rel, (type_name, kind) in TOPICS.items():
            topic = self.resolve_topic_name(rel)
            self.topics[topic] = (type_name, kind)
            self.create_subscription(get_message(type_name), topic, lambda data, t=topic: self.on_message(t, data),
                                     QOS[kind], raw=True)
        group = MutuallyExclusiveCallbackGroup()
        self.create_service(StartRecording, 'recorder/start', self.on_start, callback_group=group)
        self.create_service(Trigger, 'recorder/stop', self.on_stop, callback_group=group)
        out = str(self.get_parameter('output_dir').value)
        if out:
            ok, msg, _ = self.start(out, '')
            if not ok:
                raise ValueError(f'output_dir: {msg}')
        self.get_logger().info(f'recorder ready: {len(self.topics)} topics; call '
                               f'{self.resolve_service_name("recorder/start")} (bottleflip_interfaces/srv/'
                               'StartRecording) or set output_dir')

    def now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def on_message(self, topic: str, data: bytes) -> None:
        t = self.now_ns()
        with self.lock:
            if self.topics[topic][1] == 'latched':
                self.latched[topic] = (t, data)
            if self.bag is not None:
                self.bag.write(topic, t, data)

    def start(self, directory: str, name: str) -> tuple[bool, str, str]:
        """Open a bag; (ok, message, path)."""
        if not directory:
            return False, 'directory: empty (give the directory to write the bag in)', ''
        name = name or bag_name_now()
        if '/' in name or name in ('.', '..'):
            return False, f'name: {name!r} is not a file name', ''
        path = os.path.join(os.path.abspath(os.path.expanduser(directory)), name + '.mcap')
        with self.lock:
            if self.bag is not None:
                return False, f'busy: already recording to {self.bag.path} (call recorder/stop first)', ''
            if os.path.exists(path):
                return False, f'{path} exists (choose another name)', ''
            try:
                bag = BagWriter(path)
                for topic, (type_name, kind) in self.topics.items():
                    bag.add_topic(topic, type_name, QOS_YAML[kind])
            except (OSError, FileNotFoundError) as e:
                return False, f'directory: cannot write {path}: {e}', ''
            now = self.now_ns()
            for topic, (_t, data) in self.latched.items():
                bag.write(topic, now, data)
            self.bag = bag
        self.get_logger().info(f'recording to {path}')
        return True, f'recording to {path}', path

    def on_start(self, req, resp):
        resp.success, resp.message, resp.path = self.start(req.directory, req.name)
        if not resp.success:
            self.get_logger().warn(f'recorder/start refused: {resp.message}')
        return resp

    def stop(self) -> tuple[bool, str]:
        with self.lock:
            bag, self.bag = self.bag, None
        if bag is None:
            return False, 'not recording'
        bag.close()
        n = sum(bag.counts.values())
        text = (f'{bag.path}: {n} messages on {sum(1 for c in bag.counts.values() if c)} topics '
                f'({", ".join(f"{t} {c}" for t, c in sorted(bag.counts.items()) if c)})')
        self.get_logger().info(f'bag closed: {text}')
        return True, text

    def on_stop(self, _req, resp):
        if self.bag is not None:
            time.sleep(STOP_DRAIN_S)   # the other callback group keeps writing meanwhile
        resp.success, resp.message = self.stop()
        return resp


def main(args=None):
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = RecorderNode()
        ex = MultiThreadedExecutor(num_threads=2)
        ex.add_node(node)
        ex.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # noqa: BLE001 - bad input: one line and exit code 2; a bug re-raises
        code = exit_code_for('bottleflip_recorder', exc)
    finally:
        if node is not None:
            node.stop()
            node.destroy_node()
        rclpy.try_shutdown()
    if code:
        sys.exit(code)


if __name__ == '__main__':
    main()
