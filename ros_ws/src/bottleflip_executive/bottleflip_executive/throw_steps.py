"""Pieces of the throw steps that both backends share, without ROS: the move
to the observation pose, and the cap frame handed to the grasp planner.

Frames: world W; joints in ARM_JOINT_NAMES order (rad).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from bottleflip_core.scenario import ARM_JOINT_NAMES
from bottleflip_core.trajectory import JointTrajectoryData

from bottleflip_planner.kinematics import joint_move
from bottleflip_planner.payload_id import (WATER_HOLD_SETTLE_S, IdentificationError, hold_plan, identify,
                                           identify_fill)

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
# limits, then settle, then average the joint torque sensors over the sample window
# (payload_id.HOLD_SETTLE_S / HOLD_SAMPLE_S, longer with the water: hold_plan).
HOLD_MOVE_FRACTION = 0.3


def hold_move(sc, q_from, q_goal) -> JointTrajectoryData:
    """The slow joint move (HOLD_MOVE_FRACTION of the limits) between two
    identification hold poses (payload_id.hold_poses), rad."""
    return joint_move(ARM_JOINT_NAMES, np.asarray(q_from, float), np.asarray(q_goal, float), sc.velocity_limits,
                      sc.acceleration_limits, limit_fraction=HOLD_MOVE_FRACTION)


@dataclass(frozen=True)
class Identification:
    """What the holds identified: estimate (PayloadEstimate, base down: the
    mass and rest COM the throw is planned with), and with the water
    cap_down (PayloadEstimate of the cap-down holds) and fill
    (sloshing_water.FillEstimate); None without. fill_skipped: why the water
    holds were not made ('' when they were or were not asked for): the fill
    then comes from the mass, as with identify_fill 'mass'."""

    estimate: object
    cap_down: object = None
    fill: object = None
    fill_skipped: str = ''


def identify_held_bottle(sc, q_lift, q_lower, q_upper, identify_fill_mode: str, move, sample, torque_model,
                         X_GB) -> Identification:
    """Both backends' identification holds (payload_id.hold_plan): for each
    hold, move(q_goal) (raises on failure) and sample(settle_s, sample_s) ->
    (q (7,), q_fingers (2,), tau (7,)) averaged while held still; then back
    to q_lift (after cap-down holds, sample-free WATER_HOLD_SETTLE_S for the
    water to run back: sample(settle, 0.0)); then identify. Raises
    payload_id.IdentificationError when the holds do not determine the
    bottle. When the arm cannot hold it cap-down (joint 6 or 7 without the
    room), the mass-only holds are made and fill_skipped says why."""
    skipped = ''
    try:
        holds = hold_plan(np.asarray(q_lift, float), q_lower, q_upper, identify_fill_mode, torque_model)
    except IdentificationError as e:
        skipped = f'no cap-down holds ({e}): the fill comes from the mass'
        holds = hold_plan(np.asarray(q_lift, float), q_lower, q_upper, 'mass')
    got = {'down': [], 'up': []}
    for h in holds:
        move(h.q)
        got[h.group].append(sample(h.settle_s, h.sample_s))
    move(np.asarray(q_lift, float))
    if got['up']:
        sample(WATER_HOLD_SETTLE_S, 0.0)
        down, up, fill = identify_fill(torque_model, got['down'], got['up'], X_GB, sc.bottle)
        return Identification(down, up, fill)
    return Identification(identify(torque_model, got['down'], X_GB), fill_skipped=skipped)
