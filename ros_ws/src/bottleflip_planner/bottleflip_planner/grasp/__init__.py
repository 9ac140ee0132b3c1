"""Grasp planning: approach, grasp and lift motions from a perceived cap pose
(`grasp_plan`).

Public entry: `plan_grasp(scenario, X_WCap, q_start, options)`.
"""
from bottleflip_planner.grasp.grasp_plan import GraspInfeasible, GraspOptions, plan_grasp

__all__ = ['plan_grasp', 'GraspInfeasible', 'GraspOptions']
