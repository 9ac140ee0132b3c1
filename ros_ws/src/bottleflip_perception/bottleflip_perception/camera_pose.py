"""Camera pose in world from joint positions: forward kinematics with Pinocchio
on the shared robot model (same URDF and camera mount as the simulator).

No ROS import. Frames: W = world (robot base), C = camera_optical
(z forward, x right, y down).
"""
from __future__ import annotations

import numpy as np

from bottleflip_core import robot_model
from bottleflip_core.scenario import ARM_JOINT_NAMES, Scenario


class CameraPoseFromJoints:
    """X_WC (4x4, m) from the 7 arm joint angles (rad).

    The camera is fixed to the gripper body, so the finger joints do not move
    it: the 7-dof model (fingers locked) gives the same X_WC as the 9-dof one."""

    def __init__(self, scenario: Scenario):
        import pinocchio as pin
        self._pin = pin
        self.model = robot_model.pinocchio_model(scenario)
        self.data = self.model.createData()
        self.frame_id = self.model.getFrameId(robot_model.CAMERA_FRAME)
        self.joint_names = list(ARM_JOINT_NAMES)
        # Index in q of each arm joint (Pinocchio orders joints by the tree).
        self._idx_q = [self.model.joints[self.model.getJointId(n)].idx_q for n in self.joint_names]

    def X_WC(self, q_arm: np.ndarray) -> np.ndarray:
        """Pose of the camera optical frame in world (4x4) for arm joint angles
        q_arm (7, rad, in ARM_JOINT_NAMES order)."""
        q = self._pin.neutral(self.model)
        q[self._idx_q] = np.asarray(q_arm, float)
        self._pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.frame_id].homogeneous.copy()

    def q_from_named(self, names, positions) -> np.ndarray | None:
        """Arm joint vector (7, rad) from a name/position list (e.g. a
        JointState); None when an arm joint is missing or not finite."""
        lookup = dict(zip(names, positions))
        try:
            q = np.array([float(lookup[n]) for n in self.joint_names])
        except KeyError:
            return None
        return q if np.all(np.isfinite(q)) else None
