"""WSG 50-like parallel gripper: two prismatic fingers, force-limited position
control at a finite speed. The object is held only by contact and friction.

Joint value of each finger = distance of its pad from the centre line (m,
0..0.055); the opening width is the sum. The real WSG 50 couples its jaws
mechanically (one drive, a belt): a gear constraint between the two finger
joints keeps them symmetric, so a held object cannot push the finger pair
sideways. That constraint is between robot links only, never the bottle.
No ROS import.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from bottleflip_core.robot_model import FINGER_MAX_TRAVEL

# A closing gripper is "holding" once both fingers are slower than this (m/s)
# while still apart by more than EMPTY_WIDTH_M (something is between them).
GRIP_STOPPED_SPEED_M_S = 0.002
EMPTY_WIDTH_M = 0.002
# Force (N) of the symmetry (gear) constraint between the fingers.
COUPLING_FORCE_N = 2000.0


@dataclass
class GripperCommand:
    """The active gripper command: 'open' or 'close', the target width (m,
    pad-to-pad) and the force limit (N, each jaw on the object)."""

    mode: str
    width_m: float
    force_n: float


class Gripper:
    """Controls the two finger joints of the robot in PyBullet."""

    def __init__(self, client: int, robot: int, finger_joint_indices: list, spec):
        """spec: the scenario's GripperSpec (max_force_n N, max_width_m m, speed_m_s m/s)."""
        self.client = client
        self.robot = robot
        self.fingers = list(finger_joint_indices)
        self.max_force_n = float(spec.max_force_n)
        self.max_width_m = min(float(spec.max_width_m), 2 * FINGER_MAX_TRAVEL)
        # speed_m_s is the opening speed of both fingers together.
        self.finger_speed_m_s = float(spec.speed_m_s) / 2.0
        self.command = GripperCommand('open', self.max_width_m, self.max_force_n)
        # Dead time of an open command, physics steps (scenario.sim.gripper_open_delay_s;
        # set by World): the fingers start to open this many steps after open().
        self.open_delay_steps = 0
        self._pending_steps = -1
        # Set by _apply when an open command reaches the fingers (after its dead
        # time); World.update_grip takes it to reset the pad contacts.
        self.open_started = False
        self._coupling = p.createConstraint(
            robot, self.fingers[0], robot, self.fingers[1], jointType=p.JOINT_GEAR,
            jointAxis=[1, 0, 0], parentFramePosition=[0, 0, 0], childFramePosition=[0, 0, 0],
            physicsClientId=client)
        # gearRatio -1 makes the two joint values equal (checked by
        # test_controller.py: one driven finger, the other follows).
        p.changeConstraint(self._coupling, gearRatio=-1.0, maxForce=COUPLING_FORCE_N,
                           erp=0.2, physicsClientId=client)

    # ---- commands ---------------------------------------------------------
    def open(self, width_m: float | None = None, force_n: float | None = None) -> None:
        """Open to `width_m` (pad-to-pad, m; default the maximum) at the
        gripper's speed."""
        w = self.max_width_m if width_m is None or width_m <= 0 else float(width_m)
        w = float(np.clip(w, 0.0, self.max_width_m))
        f = self.max_force_n if force_n is None or force_n <= 0 else min(float(force_n), self.max_force_n)
        self.command = GripperCommand('open', w, f)
        if self.open_delay_steps > 0:
            self._pending_steps = self.open_delay_steps      # tick() applies it
        else:
            self._apply()

    def close(self, force_n: float | None = None) -> None:
        """Close until the jaws press with `force_n` (N, each jaw; at most the
        gripper's max_force_n)."""
        f = self.max_force_n if force_n is None or force_n <= 0 else min(float(force_n), self.max_force_n)
        self.command = GripperCommand('close', 0.0, f)
        self._pending_steps = -1
        self._apply()

    def tick(self) -> None:
        """Before each physics step: start a delayed open when its dead time is over."""
        if self._pending_steps == 0:          # open_delay_steps whole steps have passed
            self._pending_steps = -1
            self._apply()
        elif self._pending_steps > 0:
            self._pending_steps -= 1

    def _apply(self) -> None:
        target = self.command.width_m / 2.0
        self.open_started = self.command.mode == 'open'
        for j in self.fingers:  # finite speed: the motor's velocity bound
            p.setJointMotorControl2(self.robot, j, p.POSITION_CONTROL, targetPosition=target,
                                    force=self.command.force_n, maxVelocity=self.finger_speed_m_s,
                                    positionGain=0.3, velocityGain=1.0,
                                    physicsClientId=self.client)

    # ---- state ------------------------------------------------------------
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q m, qd m/s) of the two finger joints."""
        st = p.getJointStates(self.robot, self.fingers, physicsClientId=self.client)
        return np.array([s[0] for s in st]), np.array([s[1] for s in st])

    def width(self) -> float:
        """Current pad-to-pad opening, m."""
        return float(np.sum(self.state()[0]))

    def is_holding(self) -> bool:
        """True when a close command has come to rest on an object."""
        q, qd = self.state()
        return (self.command.mode == 'close' and float(np.max(np.abs(qd))) < GRIP_STOPPED_SPEED_M_S
                and float(np.sum(q)) > EMPTY_WIDTH_M)

    def reset(self, width_m: float | None = None) -> None:
        """Set the fingers open (reset time only, never during a motion)."""
        w = self.max_width_m if width_m is None else float(np.clip(width_m, 0, self.max_width_m))
        for j in self.fingers:
            p.resetJointState(self.robot, j, w / 2.0, 0.0, physicsClientId=self.client)
        self.command = GripperCommand('open', w, self.max_force_n)
        self._pending_steps = -1
        self._apply()
