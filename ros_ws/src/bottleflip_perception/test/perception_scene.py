"""A rendered test scene with known ground truth (tests and bench only).

PyBullet world with the robot at a joint configuration (so its fingers can
appear in the image), both platforms, the floor and one bottle placed at a
known pose. The bottle's ground truth is the pose we placed it at.
"""
from __future__ import annotations

import numpy as np
import pybullet as p

from bottleflip_sim import bodies
from bottleflip_core import robot_model
from bottleflip_core.camera_model import CameraModel
from bottleflip_sim.camera import render
from bottleflip_core.rotations import X_from, rotation_about  # noqa: F401 (X_from re-exported to the tests)
from bottleflip_core.scenario import ARM_JOINT_NAMES, FINGER_JOINT_NAMES, load_scenario

from bottleflip_perception.bottle_fit import BottleShape
from bottleflip_perception.camera_pose import CameraPoseFromJoints


R_axis_angle = rotation_about   # (axis, angle rad) -> 3x3, the one Rodrigues of bottleflip_core


class PerceptionScene:
    """Robot + platforms + floor + bottle in a DIRECT PyBullet client."""

    def __init__(self, scenario=None, with_robot: bool = True, fingers_m: float = 0.045):
        self.sc = scenario or load_scenario()
        self.model = CameraModel.from_scenario(self.sc)
        self.shape = BottleShape.from_scenario(self.sc)
        self.fk = CameraPoseFromJoints(self.sc)
        self.client = p.connect(p.DIRECT)
        c = self.client
        self.robot = None
        if with_robot:
            self.robot = p.loadURDF(robot_model.write_robot_urdf(self.sc), useFixedBase=True,
                                    physicsClientId=c)
            self._jid = {p.getJointInfo(self.robot, i, physicsClientId=c)[1].decode(): i
                         for i in range(p.getNumJoints(self.robot, physicsClientId=c))}
            for n in FINGER_JOINT_NAMES:
                p.resetJointState(self.robot, self._jid[n], fingers_m, physicsClientId=c)
        for platform in (self.sc.start_platform, self.sc.target_platform):
            bodies.create_platform(c, platform.center_xyz, platform.size_xyz)
        bodies.create_floor(c, self.sc.floor.z_m)
        self.bottle = bodies.create_bottle(c, self.sc, self.sc.p_W_start)
        self.X_WB = X_from(p=self.sc.p_W_start)
        self.set_q(self.sc.home_q)

    def set_q(self, q_arm) -> np.ndarray:
        """Put the arm at q_arm (rad); returns X_WC by forward kinematics."""
        self.q = np.asarray(q_arm, float)
        if self.robot is not None:
            for n, qi in zip(ARM_JOINT_NAMES, self.q):
                p.resetJointState(self.robot, self._jid[n], qi, physicsClientId=self.client)
        self.X_WC = self.fk.X_WC(self.q)
        return self.X_WC

    def place_bottle(self, X_WB: np.ndarray) -> None:
        """Put the bottle frame at X_WB (4x4, world); this is the ground truth."""
        self.X_WB = np.asarray(X_WB, float).copy()
        bodies.set_bottle_state(self.client, self.bottle, self.X_WB, np.zeros(3), np.zeros(3))

    def place_upright(self, dx=0.0, dy=0.0, yaw=0.0) -> None:
        """Upright on the start platform, offset (dx, dy) m from its centre."""
        self.place_bottle(X_from(R_axis_angle([0, 0, 1], yaw), self.sc.p_W_start + [dx, dy, 0.0]))

    def p_W_cap_true(self) -> np.ndarray:
        return self.X_WB[:3, 3] + self.shape.cap_top_z * self.X_WB[:3, 2]

    def render(self, rng=None, noise=True):
        return render(self.client, self.X_WC, self.model, rng=rng, noise=noise)

    def close(self) -> None:
        p.disconnect(self.client)
