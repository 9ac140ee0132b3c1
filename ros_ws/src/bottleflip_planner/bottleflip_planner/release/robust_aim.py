"""Robust aiming: margins of a release plan under the measured release scatter.

No ROS import. The arm does not release exactly the planned state: over the
nominal 200-throw campaign the actual release (the bottle when it last
touched the fingers) differed from the plan by 1-sigma 0.010 m/s along the
throw, 0.011 m/s up and 0.092 rad/s in pitch rate, strongly correlated
(bench/release_scatter.py, bench/results/release_scatter.json; planner.yaml
`release_scatter`). Propagated through the exact planar flight (first rim
contact), that scatter spreads

  a    the impact tilt, against both edges of the stable landing window,
  Phi  the flip, against DESIGN.md's lower bound 360 deg - 60 deg per flip,
  s    the settled landing point, against the platform edge,

and `release_margins` gives each margin in standard deviations (z); the
plan's robustness is the smallest. `plan_release_arm(..., options={'robust_aim':
True})` solves the release NLP for a few aims (the impact bias inside the
window and a flip demanded above the first attempt's bound) and keeps the
one with the largest smallest margin (arm_nlp.py). Linear propagation: the
window edges are taken at the nominal landing (they move ~0.1 deg per
0.1 rad/s, against 4-5 deg of impact-angle scatter).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bottleflip_planner.release import flight_nlp as REL
from bottleflip_planner.release import landing as landing_model

FLIP_BOUND_RAD = math.radians(60.0)       # DESIGN.md: one flip is 360 +- 60 deg
# The aims robust aiming tries (arm_nlp): first a flip demanded this much above
# the attempt's bound (rad), then, at the best of those, these impact biases
# inside the window (rad, + = more under-rotated, as ARM_DEFAULTS['impact_bias_rad']).
FLIP_EXTRA_RAD = tuple(math.radians(v) for v in (0.0, 3.0, 6.0, 9.0))
IMPACT_BIAS_RAD = tuple(math.radians(v) for v in (-1.5, 0.0, 1.5, 3.0, 4.5))


@dataclass(frozen=True)
class ReleaseScatter:
    """Covariance of the release error (along-throw COM speed m/s, upward COM
    speed m/s, pitch rate rad/s with + = more flip), 3x3."""

    cov: tuple

    @staticmethod
    def from_sd_corr(sd, corr) -> 'ReleaseScatter':
        sd = np.asarray(sd, float)
        c = np.asarray(corr, float)
        if sd.shape != (3,) or c.shape != (3, 3):
            raise ValueError('release_scatter: sd needs 3 values (along, up, pitch rate), corr a 3x3 matrix')
        if np.any(sd < 0) or not np.allclose(c, c.T) or np.any(np.linalg.eigvalsh(c) < -1e-9):
            raise ValueError('release_scatter: sd must be >= 0 and corr a symmetric positive semi-definite matrix')
        return ReleaseScatter(tuple(map(tuple, (np.outer(sd, sd) * c).tolist())))


@dataclass(frozen=True)
class Margins:
    """Margins (rad, rad, m) and their z (margin / 1-sigma) of a plan:
    lo/hi window edges of the impact tilt, flip above its bound, landing point
    inside the platform; sigma_* the propagated 1-sigma spreads."""

    margin_lo_rad: float
    margin_hi_rad: float
    margin_flip_rad: float
    margin_pos_m: float
    sigma_a_rad: float
    sigma_flip_rad: float
    sigma_pos_m: float

    @property
    def z(self) -> dict:
        return {'window_lo': self.margin_lo_rad / self.sigma_a_rad, 'window_hi': self.margin_hi_rad / self.sigma_a_rad,
                'flip': self.margin_flip_rad / self.sigma_flip_rad, 'position': self.margin_pos_m / self.sigma_pos_m}

    @property
    def z_min(self) -> float:
        return min(self.z.values())

    def to_dict(self) -> dict:
        return {'z': self.z, 'z_min': self.z_min, 'margin_lo_deg': math.degrees(self.margin_lo_rad),
                'margin_hi_deg': math.degrees(self.margin_hi_rad), 'margin_flip_deg': math.degrees(self.margin_flip_rad),
                'margin_pos_m': self.margin_pos_m, 'sigma_a_deg': math.degrees(self.sigma_a_rad),
                'sigma_flip_deg': math.degrees(self.sigma_flip_rad), 'sigma_pos_m': self.sigma_pos_m}


# bench/results/release_scatter.json (python bench/release_scatter.py: 195 of the
# 200 releases of bench/results/campaign200, 5 outliers beyond 6 robust sigma)
MEASURED_SCATTER = ReleaseScatter.from_sd_corr((0.0103, 0.0112, 0.0923),
                                               ((1.0, 0.46, 0.84), (0.46, 1.0, 0.63), (0.84, 0.63, 1.0)))


def _landing(q_T, params_T, z_t, flips, sg):
    """(tilt a rad, flip rad, settled landing point along the throw m) of the
    in-plane release q_T (flight_nlp.unpack_solution keys, w the effective
    spin), or None when the rim never meets the platform plane."""
    imp = REL.planar_impact(0.0, q_T['z0'], q_T['th0'], q_T['w'], q_T['vs'], q_T['vz'], z_t, params_T, q_T['T'])
    if imp is None:
        return None
    t, th, s_e, _ = imp
    return (th - sg * REL.TWO_PI * flips, abs(q_T['w']) * t,
            s_e + landing_model.CALIBRATION['settle_offset_m'])


def release_margins(q_T: dict, params_T, opts: dict, z_t: float, flips: int, half_size_m: float,
                    window, scatter: ReleaseScatter, spin_gain: float = 1.0) -> Margins | None:
    """Margins of the release q_T (unpack_solution keys; w: the spin that turns
    the predicted flip, rad/s) to the window (lo, hi[, centre]) rad, to the
    flip bound and to the platform edge, and their spreads under `scatter`.
    params_T: the bottle with its COM where it is at impact; spin_gain:
    d(effective spin) / d(release spin) (the water's rotation scale).
    None when the nominal flight never lands or there is no window."""
    sg = REL.flip_sense_sign(opts)
    nom = _landing(q_T, params_T, z_t, flips, sg)
    if nom is None or window is None:
        return None
    eps = (1e-3, 1e-3, 1e-3)
    J = np.zeros((3, 3))
    for j, (key, e) in enumerate(zip(('vs', 'vz', 'w'), eps)):
        cols = []
        for sgn in (1.0, -1.0):
            q = dict(q_T)
            # + pitch rate = more flip: the spin grows in its own sense
            q[key] = q[key] + sgn * e * (spin_gain * sg if key == 'w' else 1.0)
            out = _landing(q, params_T, z_t, flips, sg)
            if out is None:
                return None
            cols.append(np.asarray(out))
        J[:, j] = (cols[0] - cols[1]) / (2 * e)
    C = J @ np.asarray(scatter.cov, float) @ J.T
    sig = np.sqrt(np.maximum(np.diag(C), 1e-12))
    a, flip, s = nom
    lo, hi = window[0], window[1]
    pos_half = half_size_m - params_T.base_radius_m - opts['position_margin_m']
    return Margins(a - lo, hi - a, flip - (REL.TWO_PI * flips - FLIP_BOUND_RAD), pos_half - abs(s - q_T['dist']),
                   float(sig[0]), float(sig[1]), float(sig[2]))
