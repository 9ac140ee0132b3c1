"""The simulator node's streams: its publishers and the one callback the
physics thread calls for each due stream (sim_server.SimServer's `publish`).
A ROS adapter (rclpy, message types), used by sim_node.py.

Streams: /clock, /joint_states, /sim/bottle_pose, the wrist camera
(camera/color/image_raw, camera/depth/image_raw, camera/camera_info: rendered
only while somebody subscribes) and the scene camera (scene_camera/...:
reliable and transient local, its frames are rare; rendered for a periodic
frame only while somebody subscribes, always for a requested one), plus the
throw outcome publisher (/sim/throw_outcome) the node's execute callback uses.

Publishing happens on the physics thread, so a publish is time the physics
does not advance: the node publishes in Fast DDS's asynchronous mode (see
sim_node.py and docs/ARCHITECTURE.md, "The simulator's physics thread in the node").
"""
from __future__ import annotations

from geometry_msgs.msg import PoseStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState

from bottleflip_core import msg_conversions as mc
from bottleflip_core.robot_model import CAMERA_FRAME
from bottleflip_core.scene_camera import SCENE_CAMERA_FRAME
from bottleflip_interfaces.msg import ThrowOutcome

WORLD_FRAME = 'world'
# History of the scene camera's topics (frames): the impact frames and the settled landing's.
SCENE_CAMERA_DEPTH = 4


class SimPublishers:
    """The publishers of `node` (an rclpy Node); `publish(stream, world)` sends
    one stream's messages stamped with the world's sim time. depth_noise: the
    cameras render their depth with the scenario's noise."""

    def __init__(self, node, depth_noise: bool):
        self.depth_noise = bool(depth_noise)
        reliable = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
        sensor = qos_profile_sensor_data
        self.clock = node.create_publisher(Clock, '/clock', reliable)
        self.joint_states = node.create_publisher(JointState, 'joint_states', sensor)
        self.rgb = node.create_publisher(Image, 'camera/color/image_raw', sensor)
        self.depth = node.create_publisher(Image, 'camera/depth/image_raw', sensor)
        self.info = node.create_publisher(CameraInfo, 'camera/camera_info', sensor)
        self.pose = node.create_publisher(PoseStamped, 'sim/bottle_pose', sensor)
        # The scene camera: rare frames, kept for a late subscriber (reliable, transient local).
        # Depth SCENE_CAMERA_DEPTH: the two impact frames come 20 ms of sim time apart, often
        # within a millisecond of wall time; with a history of one the second replaced the first
        # before a loaded subscriber had taken it (the executive then had no view of the flight).
        latched = QoSProfile(depth=SCENE_CAMERA_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.scene_rgb = node.create_publisher(Image, 'scene_camera/color/image_raw', latched)
        self.scene_depth = node.create_publisher(Image, 'scene_camera/depth/image_raw', latched)
        self.scene_info = node.create_publisher(CameraInfo, 'scene_camera/camera_info', latched)
        self.scene_pose = node.create_publisher(PoseStamped, 'scene_camera/pose', latched)
        self.outcome = node.create_publisher(ThrowOutcome, 'sim/throw_outcome', 10)

    def publish(self, stream: str, world) -> None:
        """One due stream (sim_server's names: clock, joint_states, bottle_pose,
        camera, scene_camera, scene_camera_now), on the physics thread."""
        stamp = mc.sec_to_stamp(world.t)
        if stream == 'clock':
            self.clock.publish(Clock(clock=stamp))
        elif stream == 'joint_states':
            self.joint_states.publish(mc.joint_state_to_msg(*world.joint_state(), stamp=stamp))
        elif stream == 'bottle_pose':
            self.pose.publish(mc.X_to_pose_stamped(world.bottle_pose(), stamp, WORLD_FRAME))
        elif stream == 'camera' and any(p.get_subscription_count() for p in (self.rgb, self.depth, self.info)):
            # Rendering is the expensive part of a step: only when somebody listens.
            rgb, depth, _ = world.render_camera(noise=self.depth_noise)
            self.rgb.publish(mc.rgb_to_image(rgb, stamp, CAMERA_FRAME))
            self.depth.publish(mc.depth_to_image(depth, stamp, CAMERA_FRAME))
            self.info.publish(mc.camera_model_to_info(world.camera_model, stamp, CAMERA_FRAME))
        elif stream == 'scene_camera_now' or (stream == 'scene_camera' and any(
                p.get_subscription_count() for p in (self.scene_rgb, self.scene_depth))):
            rgb, depth, X_WS = world.render_scene_camera(noise=self.depth_noise)
            self.scene_pose.publish(mc.X_to_pose_stamped(X_WS, stamp, WORLD_FRAME))
            self.scene_info.publish(mc.camera_model_to_info(world.scene_camera_model, stamp, SCENE_CAMERA_FRAME))
            self.scene_rgb.publish(mc.rgb_to_image(rgb, stamp, SCENE_CAMERA_FRAME))
            self.scene_depth.publish(mc.depth_to_image(depth, stamp, SCENE_CAMERA_FRAME))
