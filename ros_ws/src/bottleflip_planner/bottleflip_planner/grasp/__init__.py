"""Grasp planning: approach, grasp and lift motions from a perceived cap pose
(`grasp_plan`).

Public entry: `plan_grasp(scenario, p_W_cap, q_start, axis_W=None, ...)`.
"""
from bottleflip_planner.grasp.grasp_plan import GraspInfeasible, GraspOptions, GraspPlan, plan_grasp

__all__ = ['plan_grasp', 'GraspInfeasible', 'GraspOptions', 'GraspPlan']
