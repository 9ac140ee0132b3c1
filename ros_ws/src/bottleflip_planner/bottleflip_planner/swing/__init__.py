"""Swing planning: the joint trajectory from rest at the grasp to the release
state, minimising effort, with the joint limits, the grasp's friction limit
(`grasp_wrench`) and self-collision clearance (`collision_model`) as
constraints (`swing_nlp`).

Public entry: `plan_swing(scenario, q_start, release, X_GB, options)`.
"""
from bottleflip_planner.swing.swing_nlp import (SwingInfeasible, SwingOptions, SwingPlan, default_X_GB,
                                                plan_swing)

__all__ = ['plan_swing', 'SwingInfeasible', 'SwingOptions', 'SwingPlan', 'default_X_GB']
