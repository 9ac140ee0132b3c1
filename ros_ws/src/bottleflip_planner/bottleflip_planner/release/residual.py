"""Release residual: how the bottle's free flight differs from the state the
arm holds it in at the planned release instant, as a calibrated constant.

The pads do not let go of the cap perfectly: while the fingers open the cap
creeps in the grasp, and the bottle leaves with a slightly different COM
velocity and pitch rate than the TCP twist implies. Across throws the
difference is systematic (bench/results/release_residual.json). The planner
plans the bottle's free-flight state, and commands the arm
`commanded = free flight - residual`, so that what flies is what was planned.
The calibrated value is planner.yaml's `release_residual` (planner_config.py);
the arm-aware release NLP (arm_nlp.py) plans with it, and
throw_planner.plan_swing_for_release commands the swing with it.

Components, in the throw frame of the planned release (d: unit horizontal
COM velocity, a = z x d the flip axis, z up):
  dv_along_m_s  COM velocity along d
  dv_up_m_s     COM velocity along z
  dw_flip_rad_s angular velocity about a
No ROS import.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from bottleflip_core.release_state import ReleaseState

FIELDS = ('dv_along_m_s', 'dv_up_m_s', 'dw_flip_rad_s')


@dataclass(frozen=True)
class ReleaseResidual:
    """Actual free flight minus commanded (held) release state (m/s, rad/s)."""

    dv_along_m_s: float = 0.0
    dv_up_m_s: float = 0.0
    dw_flip_rad_s: float = 0.0

    def __post_init__(self):
        for k in FIELDS:
            v = getattr(self, k)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f'release residual {k}: must be a finite number, got {v!r}')
            if abs(v) > 1.0:
                raise ValueError(f'release residual {k}: {v} is implausibly large (|.| > 1)')

    def as_vector(self) -> list:
        return [self.dv_along_m_s, self.dv_up_m_s, self.dw_flip_rad_s]

    def is_zero(self) -> bool:
        return not any(self.as_vector())


def throw_frame(v_WBcm) -> tuple[np.ndarray, np.ndarray]:
    """(d, a): unit horizontal direction of the COM velocity and the flip axis
    a = z x d (world)."""
    v = np.asarray(v_WBcm, float)
    d = np.array([v[0], v[1], 0.0])
    n = np.linalg.norm(d)
    if n < 1e-6:
        raise ValueError('release residual: the release has no horizontal velocity')
    d /= n
    return d, np.cross([0.0, 0.0, 1.0], d)


def commanded_release(rs: ReleaseState, residual: ReleaseResidual) -> ReleaseState:
    """The state the arm must hold the bottle in at release so that the bottle
    flies as `rs` (same pose; velocities minus the residual)."""
    if residual.is_zero():
        return rs
    d, a = throw_frame(rs.v_WBcm)
    v = (np.asarray(rs.v_WBcm, float) - residual.dv_along_m_s * d
         - residual.dv_up_m_s * np.array([0.0, 0.0, 1.0]))
    w = np.asarray(rs.w_WB, float) - residual.dw_flip_rad_s * a
    return replace(rs, v_WBcm=v, w_WB=w, meta=dict(rs.meta, commanded_for_residual=residual))


def measure(planned: dict, actual: dict, dt_s: float = 0.0, g_m_s2: float = 9.81,
            commanded: dict | None = None) -> dict:
    """Residual components of one throw. planned: the free-flight release the
    planner wanted, actual: the bottle when it left the pads dt_s later (dicts
    with 'v_WBcm', 'w_WB'; m/s, rad/s, world). The planned state is carried
    along its ballistic flight by dt_s first. commanded: the state the arm was
    commanded to (default: planned, i.e. planned with a zero residual); the
    result is actual - commanded, the residual to calibrate."""
    ref = commanded if commanded is not None else planned
    d, a = throw_frame(planned['v_WBcm'])
    v_ref = np.asarray(ref['v_WBcm'], float) + np.array([0.0, 0.0, -g_m_s2]) * dt_s
    dv = np.asarray(actual['v_WBcm'], float) - v_ref
    dw = np.asarray(actual['w_WB'], float) - np.asarray(ref['w_WB'], float)
    return {'dv_along_m_s': float(dv @ d), 'dv_up_m_s': float(dv[2]), 'dw_flip_rad_s': float(dw @ a)}


def fit(samples: list) -> dict:
    """Mean, standard deviation and count of each component over `samples`
    (dicts from `measure`); raises ValueError when there are fewer than 3."""
    rows = [s for s in samples if all(math.isfinite(s.get(k, float('nan'))) for k in FIELDS)]
    if len(rows) < 3:
        raise ValueError(f'release residual fit: needs at least 3 throws with a release, got {len(rows)}')
    out = {'n': len(rows)}
    for k in FIELDS:
        x = np.array([r[k] for r in rows])
        out[k] = {'mean': float(x.mean()), 'sd': float(x.std(ddof=1)),
                  'sem': float(x.std(ddof=1) / math.sqrt(len(x)))}
    return out


__all__ = ['ReleaseResidual', 'commanded_release', 'measure', 'fit', 'throw_frame', 'FIELDS']
