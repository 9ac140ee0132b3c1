"""A throw correction: what the planner is told on top of its model, learned
from earlier landings (bottleflip_executive/throw_learning.py, issue 14).

Two small inputs the planner already has, so nothing inside the release or
swing optimisation changes:
- the aim point: the target shifted in the throw frame (d: horizontal unit
  vector from the robot base, at the world origin, to the target; l = z x d)
  by aim_along_m along d and aim_lateral_m along l;
- the release residual's flip rate: dw_flip_rad_s is added to
  ReleaseResidual.dw_flip_rad_s (the planner plans the free flight with the
  residual and commands the arm `planned - residual`).

No ROS import. Units m, rad/s; frame world W (z up).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FIELDS = ('aim_along_m', 'aim_lateral_m', 'dw_flip_rad_s')
# Larger corrections are refused: beyond them the planner's model is not what is wrong.
MAX_AIM_M = 0.5
MAX_DW_FLIP_RAD_S = 1.0


@dataclass(frozen=True)
class ThrowCorrection:
    """Aim shift (m, throw frame) and change of the release residual's flip rate (rad/s)."""

    aim_along_m: float = 0.0
    aim_lateral_m: float = 0.0
    dw_flip_rad_s: float = 0.0

    def __post_init__(self):
        for k, limit in zip(FIELDS, (MAX_AIM_M, MAX_AIM_M, MAX_DW_FLIP_RAD_S)):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f'throw correction {k}: must be a finite number, got {v!r}')
            if abs(v) > limit:
                raise ValueError(f'throw correction {k}: {v:.3g} outside [-{limit}, {limit}]')

    def is_zero(self) -> bool:
        return not (self.aim_along_m or self.aim_lateral_m or self.dw_flip_rad_s)

    def as_dict(self) -> dict:
        return {k: float(getattr(self, k)) for k in FIELDS}


def throw_frame_W(p_W_target) -> tuple[np.ndarray, np.ndarray]:
    """(d, l): unit horizontal direction from the robot base (world origin) to
    the target, and l = z x d (world). ValueError for a target above the base."""
    p = np.asarray(p_W_target, float)
    d = np.array([p[0], p[1], 0.0])
    n = np.linalg.norm(d)
    if n < 1e-6:
        raise ValueError('throw frame: target straight above the robot base')
    d /= n
    return d, np.cross([0.0, 0.0, 1.0], d)


def aim_point(p_W_target, correction: ThrowCorrection) -> np.ndarray:
    """The point to plan the throw for (world, m): p_W_target moved by the correction's aim shift."""
    p = np.asarray(p_W_target, float)
    if correction.aim_along_m == 0.0 and correction.aim_lateral_m == 0.0:
        return p.copy()
    d, l = throw_frame_W(p)
    return p + correction.aim_along_m * d + correction.aim_lateral_m * l


__all__ = ['ThrowCorrection', 'throw_frame_W', 'aim_point', 'FIELDS', 'MAX_AIM_M', 'MAX_DW_FLIP_RAD_S']
