"""perception_node: depth (+ colour) images and joint states in, cap pose out.

Subscribes /camera/depth/image_raw (32FC1 m, or 16UC1 mm), /camera/color/image_raw
(rgb8, optional), /camera/camera_info and /joint_states. For each processed
depth frame (at most process_rate_hz by header stamps) it looks up the arm
configuration at the image stamp (own time matching; message_filters is not
in the wheels), computes X_WC by forward kinematics, runs
cap_detector.detect_cap and publishes

* /perception/detection (bottleflip_interfaces/CapDetection) for every
  processed frame, with status ok / not visible / bad image / stale input
  and the reason;
* /perception/cap_pose (geometry_msgs/PoseWithCovarianceStamped, frame
  world) when the status is ok.

The node only translates messages; the algorithm is in cap_detector.py. It
never reads the simulator's evaluation topics. use_sim_time is honoured
(stamps are taken from the images).
"""
from __future__ import annotations

import math
import time

import numpy as np
import rclpy
import rclpy.executors
from bottleflip_interfaces.msg import CapDetection as CapDetectionMsg
from geometry_msgs.msg import PoseWithCovarianceStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image, JointState

from bottleflip_core.camera_model import CameraModel
from bottleflip_core.scenario import load_scenario

from bottleflip_perception.bottle_fit import BottleShape, quat_xyzw_from_R
from bottleflip_perception.camera_pose import CameraPoseFromJoints
from bottleflip_perception.cap_detector import BAD_IMAGE, OK, STALE_INPUT, CapDetection, detect_cap, load_detector_params
from bottleflip_perception.frame_sync import JointStateHistory
from bottleflip_perception.image_codec import ImageFormatError, color_to_numpy, depth_to_numpy

WORLD_FRAME = 'world'
# Rotation about the bottle axis is unobservable (the bottle is round): its
# variance in the published covariance (rad^2).
YAW_VARIANCE_RAD2 = math.pi ** 2


def _t(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


class PerceptionNode(Node):
    """Thin adapter around cap_detector.detect_cap."""

    def __init__(self):
        super().__init__('perception_node')
        d = self.declare_parameter
        d('scenario', '')                # scenario YAML ('' = packaged default), as in every node
        d('params_path', '')             # perception.yaml ('' = packaged default)
        d('max_joint_state_age_s', 0.05)
        d('process_rate_hz', 5.0)        # 0 = every depth frame
        d('max_color_depth_dt_s', 0.02)  # colour used only when its stamp matches
        d('joint_wait_s', 0.1)           # wall time to wait for the joint state of an image
        d('log_throttle_s', 2.0)
        gp = self.get_parameter
        path = gp('scenario').value or None
        self.sc = load_scenario(path)
        self.params = load_detector_params(gp('params_path').value or None)
        self.max_js_age = float(gp('max_joint_state_age_s').value)
        rate = float(gp('process_rate_hz').value)
        self.min_period = 1.0 / rate if rate > 0 else 0.0
        self.max_color_dt = float(gp('max_color_depth_dt_s').value)
        self.joint_wait = float(gp('joint_wait_s').value)
        self.throttle = float(gp('log_throttle_s').value)

        self.shape = BottleShape.from_scenario(self.sc)
        self.scenario_camera = CameraModel.from_scenario(self.sc)
        self.camera: CameraModel | None = None
        self.fk = CameraPoseFromJoints(self.sc)
        self.joints = JointStateHistory()
        self.last_color = None            # (t, rgb)
        self.pending = None               # (t, depth msg) awaiting its joint state
        self.pending_since = 0.0
        self.last_processed_t = -math.inf
        self.frames = 0

        self.pub_det = self.create_publisher(CapDetectionMsg, '/perception/detection', 10)
        self.pub_pose = self.create_publisher(PoseWithCovarianceStamped, '/perception/cap_pose', 10)
        self.create_subscription(Image, '/camera/depth/image_raw', self.on_depth, qos_profile_sensor_data)
        self.create_subscription(Image, '/camera/color/image_raw', self.on_color, qos_profile_sensor_data)
        self.create_subscription(CameraInfo, '/camera/camera_info', self.on_info, qos_profile_sensor_data)
        self.create_subscription(JointState, '/joint_states', self.on_joints, qos_profile_sensor_data)
        # Steady clock: waiting for an in-flight joint state is about wall time,
        # also when the sim clock is paused.
        self.create_timer(0.02, self.on_wait_timer, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f'perception_node: scenario {path or "default"}, max joint-state age '
            f'{self.max_js_age * 1000:.0f} ms, rate {rate:g} Hz')

    # ---- inputs ---------------------------------------------------------------
    def on_info(self, msg: CameraInfo) -> None:
        """Camera intrinsics (K, size) from camera_info; range and noise from the scenario."""
        K = np.asarray(msg.k, float).reshape(3, 3)
        if msg.width == 0 or msg.height == 0 or K[0, 0] <= 0 or K[1, 1] <= 0:
            self._warn(f'camera_info ignored: size {msg.width}x{msg.height}, fx {K[0, 0]:g}')
            return
        s = self.scenario_camera
        if self.camera is None or (self.camera.width, self.camera.height) != (msg.width, msg.height) \
                or not np.allclose(self.camera.K, K):
            self.camera = CameraModel.from_K(
                K, msg.width, msg.height, near_m=s.near_m, far_m=s.far_m,
                noise_enabled=s.noise_enabled, sigma_base_m=s.sigma_base_m,
                sigma_quad_per_m=s.sigma_quad_per_m, dropout_fraction=s.dropout_fraction)
            self.get_logger().info(f'camera_info: {msg.width}x{msg.height}, fx {K[0, 0]:.1f}, '
                                   f'cx {K[0, 2]:.1f}, cy {K[1, 2]:.1f}')

    def on_color(self, msg: Image) -> None:
        """Keep the latest colour image (only its size is checked by the detector)."""
        try:
            rgb = color_to_numpy(msg.encoding, msg.height, msg.width, msg.step, msg.data)
        except ImageFormatError as e:
            self._warn(str(e))
            return
        self.last_color = (_t(msg.header.stamp), rgb)

    def on_joints(self, msg: JointState) -> None:
        """Arm joint angles (rad) into the history; releases a waiting depth frame."""
        q = self.fk.q_from_named(msg.name, msg.position)
        if q is None:
            return   # e.g. a gripper-only joint state
        self.joints.add(_t(msg.header.stamp), q)
        if self.pending is not None and self.joints.covers(self.pending[0]):
            t, msg_d = self.pending
            self.pending = None
            self.process(t, msg_d)

    def on_depth(self, msg: Image) -> None:
        """A depth frame: process now if its joint state is here, else wait briefly."""
        t = _t(msg.header.stamp)
        if t < self.last_processed_t:       # clock reset (sim reset): start over
            self.last_processed_t = -math.inf
        if t - self.last_processed_t < self.min_period - 1e-9:
            return
        if self.pending is not None:
            # The previous frame never got a joint state after it: use what there is.
            t0, msg0 = self.pending
            self.pending = None
            self.process(t0, msg0)
        if self.joints.covers(t):
            self.process(t, msg)
        else:
            # The joint state for this stamp may still be on its way.
            self.pending = (t, msg)
            self.pending_since = time.monotonic()

    def on_wait_timer(self) -> None:
        """Process a frame whose joint state did not arrive within joint_wait_s
        (wall time): the lookup then uses the nearest state or reports stale."""
        if self.pending is not None and time.monotonic() - self.pending_since >= self.joint_wait:
            t, msg = self.pending
            self.pending = None
            self.process(t, msg)

    # ---- processing -----------------------------------------------------------
    def process(self, t: float, msg: Image) -> None:
        """Detect the cap in depth frame `msg` stamped t (s) and publish the result."""
        self.last_processed_t = t
        self.frames += 1
        header = msg.header
        if self.camera is None:
            return self.publish(header, CapDetection(BAD_IMAGE, 'bad input: no camera_info received yet'))
        try:
            depth = depth_to_numpy(msg.encoding, msg.height, msg.width, msg.step, msg.data,
                                   bool(msg.is_bigendian))
        except ImageFormatError as e:
            return self.publish(header, CapDetection(BAD_IMAGE, f'bad image: {e}'))
        q, reason = self.joints.lookup(t, self.max_js_age)
        if q is None:
            return self.publish(header, CapDetection(STALE_INPUT, reason))
        rgb = None
        if self.last_color is not None and abs(self.last_color[0] - t) <= self.max_color_dt:
            rgb = self.last_color[1]
        X_WC = self.fk.X_WC(q)
        det = detect_cap(depth, self.camera, X_WC, self.shape, self.params, rgb=rgb)
        self.publish(header, det)

    def publish(self, header, det: CapDetection) -> None:
        """CapDetection always; PoseWithCovarianceStamped (world) when ok."""
        out = CapDetectionMsg()
        out.header.stamp = header.stamp
        out.header.frame_id = WORLD_FRAME
        out.status = int(det.status)
        out.message = det.message
        out.cap_points = int(det.cap_points)
        out.bottle_points = int(det.bottle_points)
        out.tilt = float(det.tilt_rad) if math.isfinite(det.tilt_rad) else float('nan')
        if det.axis_W is not None:
            out.axis.x, out.axis.y, out.axis.z = (float(v) for v in det.axis_W)
        if det.p_W_cap is not None and det.X_WB is not None:
            out.cap = self._pose_with_cov(det)
        self.pub_det.publish(out)
        if det.status == OK:
            pose = PoseWithCovarianceStamped()
            pose.header = out.header
            pose.pose = out.cap
            self.pub_pose.publish(pose)
        else:
            self._warn(det.message)

    def _pose_with_cov(self, det: CapDetection):
        from geometry_msgs.msg import PoseWithCovariance
        pc = PoseWithCovariance()
        p = det.p_W_cap
        pc.pose.position.x, pc.pose.position.y, pc.pose.position.z = (float(v) for v in p)
        R = det.X_WB[:3, :3]
        qx, qy, qz, qw = quat_xyzw_from_R(R)
        pc.pose.orientation.x, pc.pose.orientation.y = float(qx), float(qy)
        pc.pose.orientation.z, pc.pose.orientation.w = float(qz), float(qw)
        C = np.zeros((6, 6))
        C[:3, :3] = det.cov_cap
        # Rotation covariance about the world axes: the axis tilts (about x_B,
        # y_B) from the fit, the yaw about z_B unobservable.
        tilt = det.cov_tilt_rad2 if det.cov_tilt_rad2 is not None else np.eye(2) * 1e-2
        C[3:, 3:] = R[:, :2] @ tilt @ R[:, :2].T + YAW_VARIANCE_RAD2 * np.outer(R[:, 2], R[:, 2])
        pc.covariance = [float(v) for v in C.reshape(-1)]
        return pc

    def _warn(self, text: str) -> None:
        self.get_logger().warn(text, throttle_duration_sec=self.throttle)


def main(args=None):
    rclpy.init(args=args)
    node = PerceptionNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == '__main__':
    main()
