"""The arm's 1 kHz joint controller: computed torque with PD feedback.

    tau = ID(q, qd, qdd_ref + Kp (q_ref - q) + Kd (qd_ref - qd)),  clipped to the
    profile's torque limits,

where ID is the recursive Newton-Euler inverse dynamics (Pinocchio) of the
robot URDF - the same inertias PyBullet simulates (loaded with
URDF_USE_INERTIA_FROM_FILE; test_controller.py checks they agree) - plus,
while a grasp is held, the nominal payload: the bottle's mass and inertia at
the nominal grasp, like the load data of a real KUKA controller (never the
bottle's measured state). Velocity limits are enforced on the measured state:
a joint faster than its limit gets a braking acceleration instead of the
reference. Joint angles in rad, velocities rad/s, torques N m, in the order
of `ARM_JOINT_NAMES`. No ROS import.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pybullet as p

from bottleflip_core.robot_model import TCP_FRAME, pinocchio_model
from bottleflip_core.scenario import ARM_JOINT_NAMES, FINGER_JOINT_NAMES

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
                 scenario, omega_rad_s: float = DEFAULT_OMEGA_RAD_S, zeta: float = DEFAULT_ZETA):
        self.client = client
        self.robot = robot
        self.arm = list(arm_joint_indices)
        self.fingers = list(finger_joint_indices)
        self.tau_max = np.asarray(scenario.torque_limits, float)
        self.qd_max = np.asarray(scenario.velocity_limits, float)
        self.kp = np.full(7, omega_rad_s ** 2)
        self.kd = np.full(7, 2.0 * zeta * omega_rad_s)
        self.model = pinocchio_model(scenario, fingers_m=None)
        self.data = self.model.createData()
        names = ARM_JOINT_NAMES + FINGER_JOINT_NAMES
        # Where the arm + finger joints (ARM_JOINT_NAMES + FINGER_JOINT_NAMES
        # order) sit in the model's configuration and velocity vectors.
        self.q_index = np.array([self.model.joints[self.model.getJointId(n)].idx_q for n in names])
        self.v_index = np.array([self.model.joints[self.model.getJointId(n)].idx_v for n in names])
        self._j7 = self.model.getJointId(ARM_JOINT_NAMES[-1])
        self._inertia_j7 = self.model.inertias[self._j7].copy()
        self._X_J7_G = self.model.frames[self.model.getFrameId(TCP_FRAME)].placement
        self.payload_kg = 0.0
        self._q = np.zeros(self.model.nq)
        self._v = np.zeros(self.model.nv)
        self._a = np.zeros(self.model.nv)

    def set_payload(self, mass_kg: float, p_G_com: np.ndarray, I_com_G: np.ndarray) -> None:
        """Payload held by the gripper: mass (kg), COM in the TCP frame G (m),
        inertia about the COM in G axes (kg m^2)."""
        Y_G = pin.Inertia(float(mass_kg), np.asarray(p_G_com, float), np.asarray(I_com_G, float))
        self.model.inertias[self._j7] = self._inertia_j7 + self._X_J7_G.act(Y_G)
        self.payload_kg = float(mass_kg)

    def clear_payload(self) -> None:
        """No payload (gripper empty)."""
        self.model.inertias[self._j7] = self._inertia_j7.copy()
        self.payload_kg = 0.0

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                         q_fingers: np.ndarray, qd_fingers: np.ndarray) -> np.ndarray:
        """Arm torques (N m) realising qdd (rad/s^2) at (q, qd), fingers at rest
        relative to the hand, payload included."""
        iq, iv = self.q_index, self.v_index
        self._q[iq[:7]], self._q[iq[7:]] = q, q_fingers
        self._v[iv[:7]], self._v[iv[7:]] = qd, qd_fingers
        self._a[iv[:7]] = qdd        # finger entries stay 0
        tau = pin.rnea(self.model, self.data, self._q, self._v, self._a)
        return np.asarray(tau)[self.v_index[:7]]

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
        limited = bool(over.any())
        if limited:
            excess = qd - np.sign(qd) * self.qd_max
            qdd_cmd = np.where(over, -VELOCITY_BRAKE_GAIN_1_S * excess, qdd_cmd)
        tau = self.inverse_dynamics(q, qd, qdd_cmd, q_fingers, qd_fingers)
        saturated = bool((np.abs(tau) > self.tau_max).any())
        if saturated:
            tau = np.clip(tau, -self.tau_max, self.tau_max)
        return ControlOutput(tau=tau, torque_saturated=saturated, velocity_limited=limited)

    def apply(self, tau: np.ndarray) -> None:
        """Send arm torques (N m) for the next physics step."""
        p.setJointMotorControlArray(self.robot, self.arm, p.TORQUE_CONTROL,
                                    forces=np.asarray(tau, float).tolist(),
                                    physicsClientId=self.client)
