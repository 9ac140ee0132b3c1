"""The arm's 1 kHz joint controller: computed torque with PD feedback.

    tau = ID(q, qd, qdd_ref + Kp (q_ref - q) + Kd (qd_ref - qd)),  clipped to the
    profile's torque limits,

where ID is PyBullet's inverse dynamics of the robot model (the held bottle is
not in the model: the PD term absorbs it). Velocity limits are enforced on the
measured state: a joint that is faster than its limit gets a braking
acceleration instead of the reference. Joint angles in rad, velocities rad/s,
torques N m, in the order of `ARM_JOINT_NAMES`. No ROS import.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

# Closed-loop natural frequency (rad/s) and damping ratio of the error dynamics.
# 40 rad/s keeps the discrete loop (1 kHz, one step of delay) far from
# instability (Kd * dt = 0.064 << 2) while the tracking error of a fast swing
# stays in the milliradian range.
DEFAULT_OMEGA_RAD_S = 40.0
DEFAULT_ZETA = 1.0
# Braking gain (1/s) applied to the velocity excess over a joint's limit.
VELOCITY_BRAKE_GAIN_1_S = 200.0


@dataclass
class ControlOutput:
    """One control step: arm torques (N m), whether any torque was clipped at
    its limit, and whether a velocity limit was active."""

    tau: np.ndarray
    torque_saturated: bool
    velocity_limited: bool


class JointController:
    """Computed-torque joint controller for the 7 arm joints of a PyBullet robot.

    The robot's movable joints are the 7 arm joints followed by the 2 finger
    joints (PyBullet's inverse dynamics needs all of them); the fingers' own
    commands come from the gripper, here they only enter the dynamics."""

    def __init__(self, client: int, robot: int, arm_joint_indices: list, finger_joint_indices: list,
                 torque_limits_nm: np.ndarray, velocity_limits_rad_s: np.ndarray,
                 omega_rad_s: float = DEFAULT_OMEGA_RAD_S, zeta: float = DEFAULT_ZETA):
        self.client = client
        self.robot = robot
        self.arm = list(arm_joint_indices)
        self.fingers = list(finger_joint_indices)
        self.tau_max = np.asarray(torque_limits_nm, float)
        self.qd_max = np.asarray(velocity_limits_rad_s, float)
        self.kp = np.full(7, omega_rad_s ** 2)
        self.kd = np.full(7, 2.0 * zeta * omega_rad_s)

    def disable_default_motors(self) -> None:
        """PyBullet gives every joint a velocity motor (target 0); switch them
        off for the arm so that TORQUE_CONTROL drives it alone."""
        p.setJointMotorControlArray(self.robot, self.arm, p.VELOCITY_CONTROL,
                                    targetVelocities=[0.0] * 7, forces=[0.0] * 7,
                                    physicsClientId=self.client)

    def compute(self, q: np.ndarray, qd: np.ndarray, q_ref: np.ndarray, qd_ref: np.ndarray,
                qdd_ref: np.ndarray, q_fingers: np.ndarray, qd_fingers: np.ndarray) -> ControlOutput:
        """Torques (N m) for measured arm state (q rad, qd rad/s), reference
        (q_ref, qd_ref, qdd_ref rad/s^2) and the finger state (m, m/s)."""
        qdd_cmd = qdd_ref + self.kp * (q_ref - q) + self.kd * (qd_ref - qd)
        over = np.abs(qd) > self.qd_max
        if np.any(over):
            excess = qd - np.sign(qd) * self.qd_max
            qdd_cmd = np.where(over, -VELOCITY_BRAKE_GAIN_1_S * excess, qdd_cmd)
        q_all = np.concatenate([q, q_fingers]).tolist()
        qd_all = np.concatenate([qd, qd_fingers]).tolist()
        qdd_all = np.concatenate([qdd_cmd, np.zeros(len(self.fingers))]).tolist()
        tau_all = p.calculateInverseDynamics(self.robot, q_all, qd_all, qdd_all,
                                             physicsClientId=self.client)
        tau = np.asarray(tau_all[:7], float)
        tau_c = np.clip(tau, -self.tau_max, self.tau_max)
        return ControlOutput(tau=tau_c, torque_saturated=bool(np.any(tau_c != tau)),
                             velocity_limited=bool(np.any(over)))

    def apply(self, tau: np.ndarray) -> None:
        """Send arm torques (N m) for the next physics step."""
        p.setJointMotorControlArray(self.robot, self.arm, p.TORQUE_CONTROL,
                                    forces=np.asarray(tau, float).tolist(),
                                    physicsClientId=self.client)
