"""Pieces of the throw steps that both backends share, without ROS: the move
to the observation pose, and the cap frame handed to the grasp planner.

Frames: world W; joints in ARM_JOINT_NAMES order (rad).
"""
from __future__ import annotations

import numpy as np
from bottleflip_core.scenario import ARM_JOINT_NAMES
from bottleflip_core.trajectory import JointTrajectoryData

from bottleflip_planner.kinematics import joint_move

# The arm is at the observation pose (home_q) when no joint is farther than this, rad.
AT_OBSERVE_TOLERANCE_RAD = 0.01
# The observation move runs at this fraction of the velocity and acceleration limits.
OBSERVE_LIMIT_FRACTION = 0.4


def observation_move(scenario, q) -> JointTrajectoryData | None:
    """The joint move from rest at q (7, rad) to the camera's observation pose
    scenario.home_q at OBSERVE_LIMIT_FRACTION of the velocity and
    acceleration limits; None when the arm is already there."""
    q = np.asarray(q, float)
    home = scenario.home_q
    if np.max(np.abs(q - home)) <= AT_OBSERVE_TOLERANCE_RAD:
        return None
    return joint_move(ARM_JOINT_NAMES, q, home, scenario.velocity_limits, scenario.acceleration_limits,
                      OBSERVE_LIMIT_FRACTION)


def cap_frame_W(p_W_cap, axis_W) -> np.ndarray:
    """The perceived cap as a pose X_W_cap (4x4, W): origin at the cap's top
    centre p_W_cap (m), z along the bottle axis axis_W (base -> cap), x
    horizontal (y_W x z; x_W when the axis is along y_W). /plan_grasp reads the
    bottle axis from this z."""
    z = np.asarray(axis_W, float) / np.linalg.norm(axis_W)
    x = np.cross([0.0, 1.0, 0.0], z)
    if np.linalg.norm(x) < 1e-6:
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    X = np.eye(4)
    X[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    X[:3, 3] = p_W_cap
    return X


# Payload identification (issue 13, both backends): hold moves at this share of the joint
# limits, then settle, then average the joint torque sensors over the sample window (s).
HOLD_MOVE_FRACTION = 0.3
HOLD_SETTLE_S = 0.3
HOLD_SAMPLE_S = 0.3


def hold_move(sc, q_from, q_goal) -> JointTrajectoryData:
    """The slow joint move (HOLD_MOVE_FRACTION of the limits) between two
    identification hold poses (payload_id.hold_poses), rad."""
    return joint_move(ARM_JOINT_NAMES, np.asarray(q_from, float), np.asarray(q_goal, float), sc.velocity_limits,
                      sc.acceleration_limits, limit_fraction=HOLD_MOVE_FRACTION)
