"""perception_node: depth (+ colour) images and joint states in, cap pose out.

Subscribes /camera/depth/image_raw (32FC1 m, or 16UC1 mm), /camera/color/image_raw
(rgb8, optional), /camera/camera_info and /joint_states; publishes

* /perception/detection (bottleflip_interfaces/CapDetection) for every
  processed frame, with status ok / not visible / bad image / stale input
  and the reason;
* /perception/cap_pose (geometry_msgs/PoseWithCovarianceStamped, frame
  world) when the status is ok.

Only adapter code: which frames are processed and when is
frame_sync.FrameScheduler, the checks and the detection frame_pipeline.FramePipeline
(cap_detector.detect_cap), the published cap frame and covariance cap_pose,
the message conversions bottleflip_core.msg_conversions. It never reads the
simulator's evaluation topics. use_sim_time is honoured (stamps are taken
from the images).
"""
from __future__ import annotations

import sys
import time

import rclpy
import rclpy.executors
from bottleflip_interfaces.msg import CapDetection as CapDetectionMsg
from geometry_msgs.msg import PoseWithCovarianceStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from std_msgs.msg import Empty
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import LivelinessPolicy, QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image, JointState

from bottleflip_core import msg_conversions as mc
from bottleflip_core.liveliness import ALIVE_TOPICS, LEASE_S
from bottleflip_core.node_startup import exit_code_for
from bottleflip_core.image_codec import ImageFormatError
from bottleflip_core.scenario import load_scenario

from bottleflip_perception.cap_detector import OK, CapDetection, load_detector_params
from bottleflip_perception.cap_pose import X_W_cap, cap_pose_covariance
from bottleflip_perception.frame_pipeline import FramePipeline
from bottleflip_perception.frame_sync import FrameScheduler

WORLD_FRAME = 'world'
PARAMETERS = (  # name, default, description
    ('scenario', '', 'scenario YAML ("" = packaged default), as in every node'),
    ('params_path', '', 'detector tunables, perception.yaml ("" = packaged default)'),
    ('max_joint_state_age_s', 0.05, 'a joint state further than this from the image stamp is stale, s'),
    ('process_rate_hz', 5.0, 'at most this many depth frames per second by stamps (0 = every frame)'),
    ('max_color_depth_dt_s', 0.02, 'the colour image is used only when its stamp is this close to the depth, s'),
    ('joint_wait_s', 0.1, 'wall time a depth frame waits for the joint state of its stamp, s'),
    ('log_throttle_s', 2.0, 'at most one warning per this many seconds, s'),
)


class PerceptionNode(Node):
    """Thin adapter around FrameScheduler and FramePipeline."""

    def __init__(self):
        super().__init__('perception_node')
        for name, default, text in PARAMETERS:
            self.declare_parameter(name, default, descriptor=ParameterDescriptor(description=text))
        p = {name: self.get_parameter(name).value for name, _, _ in PARAMETERS}
        path = p['scenario'] or None
        self.pipeline = FramePipeline(load_scenario(path), load_detector_params(p['params_path'] or None),
                                      max_joint_state_age_s=float(p['max_joint_state_age_s']),
                                      max_color_depth_dt_s=float(p['max_color_depth_dt_s']))
        self.scheduler = FrameScheduler(self.pipeline.joints, float(p['process_rate_hz']),
                                        float(p['joint_wait_s']))
        self.throttle = float(p['log_throttle_s'])

        self.pub_det = self.create_publisher(CapDetectionMsg, 'perception/detection', 10)
        self.pub_pose = self.create_publisher(PoseWithCovarianceStamped, 'perception/cap_pose', 10)
        self.create_subscription(Image, 'camera/depth/image_raw', self.on_depth, qos_profile_sensor_data)
        self.create_subscription(Image, 'camera/color/image_raw', self.on_color, qos_profile_sensor_data)
        self.create_subscription(CameraInfo, 'camera/camera_info', self.on_info, qos_profile_sensor_data)
        self.create_subscription(JointState, 'joint_states', self.on_joints, qos_profile_sensor_data)
        # Steady clock: waiting for an in-flight joint state is about wall time,
        # also when the sim clock is paused.
        self.create_timer(0.02, self.on_wait_timer, clock=Clock(clock_type=ClockType.STEADY_TIME))
        # Liveliness only, never published: the executive notices within ~1 s when this node dies
        # (bottleflip_core/liveliness.py). Created last: alive means started and serving.
        self.create_publisher(Empty, ALIVE_TOPICS['perception'], QoSProfile(
            depth=1, liveliness=LivelinessPolicy.AUTOMATIC, liveliness_lease_duration=Duration(seconds=LEASE_S)))
        self.get_logger().info(
            f'perception_node: scenario {path or "default"}, max joint-state age '
            f'{self.pipeline.max_joint_state_age_s * 1000:.0f} ms, rate {float(p["process_rate_hz"]):g} Hz')

    # ---- inputs ---------------------------------------------------------------
    def on_info(self, msg: CameraInfo) -> None:
        """Camera intrinsics (K, size) from camera_info; range and noise from the scenario."""
        try:
            camera = mc.camera_info_to_model(msg, like=self.pipeline.scenario_camera)
        except ValueError as e:
            return self._warn(f'{e}: ignored')
        if self.pipeline.set_camera(camera):
            self.get_logger().info(f'camera_info: {camera.width}x{camera.height}, fx {camera.fx:.1f}, '
                                   f'cx {camera.cx:.1f}, cy {camera.cy:.1f}')

    def on_color(self, msg: Image) -> None:
        """Keep the latest colour image (only its size is checked by the detector)."""
        t = self._stamp(msg, 'colour image stamp')
        try:
            if t is not None:
                self.pipeline.add_color(t, mc.image_to_rgb(msg))
        except ImageFormatError as e:
            self._warn(str(e))

    def on_joints(self, msg: JointState) -> None:
        """Arm joint angles (rad) into the history; releases a waiting depth frame."""
        t = self._stamp(msg, 'joint state stamp')
        if t is not None and self.pipeline.add_joint_state(t, msg.name, msg.position):
            self.process(self.scheduler.on_joint_state())

    def on_depth(self, msg: Image) -> None:
        """A depth frame: processed now if its joint state is here, else after a short wait."""
        t = self._stamp(msg, 'depth image stamp')
        if t is not None:
            self.process(self.scheduler.on_depth(t, msg, time.monotonic()))

    def on_wait_timer(self) -> None:
        """A frame whose joint state did not arrive within joint_wait_s (wall time)."""
        self.process(self.scheduler.on_timer(time.monotonic()))

    # ---- processing -----------------------------------------------------------
    def process(self, frames: list) -> None:
        """Detect the cap in each (stamp s, depth Image) and publish the results."""
        for t, msg in frames:
            self.publish(msg.header, self.pipeline.detect(t, lambda: mc.image_to_depth(msg)))

    def publish(self, header, det: CapDetection) -> None:
        """CapDetection always; PoseWithCovarianceStamped (world) when ok."""
        out = mc.cap_detection_to_msg(det, X_W_cap(det), cap_pose_covariance(det),
                                      stamp=header.stamp, frame_id=WORLD_FRAME)
        self.pub_det.publish(out)
        if det.status == OK:
            self.pub_pose.publish(PoseWithCovarianceStamped(header=out.header, pose=out.cap))
        else:
            self._warn(det.message)

    def _stamp(self, msg, field: str) -> float | None:
        """Header stamp of msg (s); None (message dropped, warned) when malformed."""
        try:
            return mc.stamp_to_sec(msg.header.stamp, field)
        except mc.TimeError as e:
            self._warn(f'{e}: message dropped')
            return None

    def _warn(self, text: str) -> None:
        self.get_logger().warn(text, throttle_duration_sec=self.throttle)


def main(args=None):
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = PerceptionNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    except Exception as exc:  # noqa: BLE001 - bad input: one line and exit code 2; a bug re-raises
        code = exit_code_for('perception_node', exc)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if code:
        sys.exit(code)


if __name__ == '__main__':
    main()
