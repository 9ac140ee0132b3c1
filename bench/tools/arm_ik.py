"""TCP inverse kinematics for simulator tests and benchmarks: the planner's one
damped-least-squares IK (bottleflip_planner.kinematics.solve_ik) on the
scenario's Pinocchio model. The simulator package itself has no IK (it must
not import the planner); its tests and benchmarks use this."""
from __future__ import annotations

import numpy as np

from bottleflip_core import robot_model as rm
from bottleflip_planner.kinematics import solve_ik

_MODELS: dict = {}


def tcp_ik(scenario, X_WG_target: np.ndarray, q0: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Arm angles (7, rad) putting the TCP frame G at X_WG_target (4x4, world,
    m), searched locally from q0 (no random restarts, so the answer stays near
    q0). Returns (q, position error m, rotation error rad)."""
    key = scenario.key()
    if key not in _MODELS:
        _MODELS[key] = rm.pinocchio_model(scenario)
    r = solve_ik(_MODELS[key], rm.TCP_FRAME, np.asarray(X_WG_target, float), np.asarray(q0, float), restarts=0)
    return r.q, r.pos_err_m, r.rot_err_rad
