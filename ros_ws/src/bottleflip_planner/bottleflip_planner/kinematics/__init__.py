"""Kinematics: damped-least-squares IK and FK on the Pinocchio model (`ik`),
symbolic forward kinematics for CasADi built from the same model
(`casadi_fk`), and rest-to-rest joint-space moves (`joint_move`).

Public entries: `solve_ik`, `fk`, `CasadiKinematics`, `joint_move`.
"""
from bottleflip_planner.kinematics.casadi_fk import CasadiKinematics, bottle_payload
from bottleflip_planner.kinematics.ik import fk, solve_ik
from bottleflip_planner.kinematics.joint_move import joint_move, move_duration

__all__ = ['solve_ik', 'fk', 'CasadiKinematics', 'bottle_payload', 'joint_move', 'move_duration']
