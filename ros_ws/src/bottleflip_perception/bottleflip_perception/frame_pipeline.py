"""One depth frame to one CapDetection, with the node's inputs held between
frames (camera intrinsics, recent joint states, latest colour image).

No ROS import: perception_node converts the messages and calls this. Frames:
W world, C camera optical (X_WC by forward kinematics of the arm joint
state at the image stamp). Units: m, rad, stamps in s.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from bottleflip_core.camera_model import CameraModel
from bottleflip_core.image_codec import ImageFormatError
from bottleflip_core.scenario import Scenario

from bottleflip_perception.bottle_fit import BottleShape
from bottleflip_perception.camera_pose import CameraPoseFromJoints
from bottleflip_perception.cap_detector import BAD_IMAGE, STALE_INPUT, CapDetection, DetectorParams, detect_cap
from bottleflip_perception.frame_sync import JointStateHistory


class FramePipeline:
    """Inputs of the detector and the checks before it, in this order: no
    camera_info yet -> BAD_IMAGE; undecodable depth -> BAD_IMAGE; no joint
    state within max_joint_state_age_s of the stamp -> STALE_INPUT; otherwise
    detect_cap (with the colour image when its stamp is within
    max_color_depth_dt_s of the depth stamp)."""

    def __init__(self, scenario: Scenario, params: DetectorParams, max_joint_state_age_s: float = 0.05,
                 max_color_depth_dt_s: float = 0.02):
        self.params = params
        self.max_joint_state_age_s = float(max_joint_state_age_s)
        self.max_color_depth_dt_s = float(max_color_depth_dt_s)
        self.shape = BottleShape.from_scenario(scenario)
        # Range and noise of the camera come from the scenario, K and size from camera_info.
        self.scenario_camera = CameraModel.from_scenario(scenario)
        self.camera: CameraModel | None = None
        self.fk = CameraPoseFromJoints(scenario)
        self.joints = JointStateHistory()
        self.last_color = None            # (t, HxWx3 uint8 RGB)
        self.frames = 0

    def set_camera(self, camera: CameraModel) -> bool:
        """Use this camera model from now on; True when it differs (size or K)
        from the current one."""
        cur = self.camera
        if cur is not None and (cur.width, cur.height) == (camera.width, camera.height) \
                and np.allclose(cur.K, camera.K):
            return False
        self.camera = camera
        return True

    def add_color(self, t: float, rgb: np.ndarray) -> None:
        """Latest colour image (stamp t, s); only its size is checked by the detector."""
        self.last_color = (float(t), rgb)

    def add_joint_state(self, t: float, names, positions) -> bool:
        """Joint state stamped t (s), names and positions (rad). False (and
        ignored) when it lacks an arm joint or one is not finite, e.g. a
        gripper-only joint state."""
        q = self.fk.q_from_named(names, positions)
        if q is None:
            return False
        self.joints.add(t, q)
        return True

    def detect(self, t: float, decode_depth: Callable[[], np.ndarray]) -> CapDetection:
        """Detection for the depth frame stamped t (s). decode_depth() returns
        the HxW float depth (m) or raises ImageFormatError; it is called only
        once camera_info is known."""
        self.frames += 1
        if self.camera is None:
            return CapDetection(BAD_IMAGE, 'bad input: no camera_info received yet')
        try:
            depth = decode_depth()
        except ImageFormatError as e:
            return CapDetection(BAD_IMAGE, f'bad image: {e}')
        q, reason = self.joints.lookup(t, self.max_joint_state_age_s)
        if q is None:
            return CapDetection(STALE_INPUT, reason)
        rgb = None
        if self.last_color is not None and abs(self.last_color[0] - t) <= self.max_color_depth_dt_s:
            rgb = self.last_color[1]
        return detect_cap(depth, self.camera, self.fk.X_WC(q), self.shape, self.params, rgb=rgb)
