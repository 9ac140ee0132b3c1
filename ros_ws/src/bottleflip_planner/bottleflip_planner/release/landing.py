"""Landing condition of the bottle, derived from impact mechanics.

No ROS import. Planar model in the throw's vertical plane (x = horizontal throw
direction d_W, z = up, flip axis y = z x d, positive rotation = forward flip,
top towards the target). The bottle is a rigid body with its spin inertia
(not a point mass): I = Iyy about the COM, COM at height hc on the axis, base
radius R.

1. First contact on one rim edge (s = +1 leading/front edge if the bottle is
   over-rotated, impact_angle > 0; s = -1 trailing edge if under-rotated).
2. Plastic impact about that edge. If the friction cone holds, the angular
   momentum about the contact point is conserved, L = I w + m (r x v)_y, and
   the bottle pivots with w+ = L / (I + m |r|^2). If the required tangential
   impulse exceeds mu * normal impulse, a sliding (Routh) impact is used.
3. Rocking about the edge (energy conserved): it tips over the edge when the
   COM passes above it (tilt alpha = atan(R / hc) from upright), otherwise it
   rotates back onto the base; the flat impact transfers to the opposite edge
   (angular momentum about the new edge: w' = e w, e = (I + m(hc^2 - R^2)) /
   (I + m(hc^2 + R^2))), and so on until the energy is gone.

`landing_outcome` returns stands / falls with an energy margin. The window of
impact angles where the pure model predicts "stands" is corrected against
PyBullet by `CALIBRATION` (see bench/results/release_landing_validation.json
and the release helper's status file).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bottleflip_planner.release.flight import BottleParams


@dataclass
class LandingOutcome:
    """Result of the landing model."""

    stands: bool
    margin: float              # >0 stands, <0 falls; min over phases of 1 - E_kin / E_barrier
    reason: str                # 'stands', 'tips_forward', 'tips_backward', 'hop', ...
    w_after_impact: float      # rad/s about the first edge (+ = forward)
    first_edge: int            # +1 leading, -1 trailing
    slid: bool                 # the first impact left the friction cone
    max_tilt: float            # rad, largest |tilt| during rocking (capped at pi/2)
    phases: list = field(default_factory=list)


def _geom(params: BottleParams):
    R = params.base_radius_m
    hc = params.com_z_m
    I = params.inertia_com_kg_m2[1]
    m = params.mass_kg
    return R, hc, I, m


def _r_edge_to_com(theta: float, s: int, R: float, hc: float) -> np.ndarray:
    """(x, z) vector (m) from rim edge s to the COM at tilt theta (rad, + = top forward)."""
    return np.array(_r_xz(theta, s, R, hc))


def _r_xz(theta, s, R, hc):
    c, sn = math.cos(theta), math.sin(theta)
    return (-s * R * c + hc * sn, s * R * sn + hc * c)


def impact_about_edge(theta: float, s: int, vx: float, vz: float, w: float,
                      params: BottleParams, mu: float) -> tuple[float, bool, np.ndarray]:
    """Plastic impact of rim edge s at tilt theta (rad) with COM velocity
    (vx, vz) m/s and spin w rad/s (planar). Returns (w+ rad/s, slid, v+ (2,) m/s)."""
    R, hc, I, m = _geom(params)
    rx, rz = _r_xz(theta, s, R, hc)
    Ic = I + m * (rx * rx + rz * rz)
    L = I * w + m * (rz * vx - rx * vz)
    wp = L / Ic
    vpx, vpz = wp * rz, -wp * rx
    Px, Pz = m * (vpx - vx), m * (vpz - vz)
    if Pz > 0 and abs(Px) <= mu * Pz:
        return wp, False, np.array([vpx, vpz])
    # sliding impact: impulse on the friction cone edge opposing the slip of the
    # contact point; the normal impulse makes the contact's normal velocity zero.
    vcx = vx - w * rz                       # contact point velocity, x
    sigma = 1.0 if vcx > 0 else -1.0
    dx = -sigma * mu                        # impulse direction (dx, 1) per unit Pz
    # rc = contact - COM = -r; angular impulse per Pz about the COM: (rc x d)_y
    torque_per_Pz = (-rz) * dx - (-rx) * 1.0
    a = 1.0 / m + torque_per_Pz / I * rx    # contact z-velocity = v_z + w r_x
    b = vz + w * rx
    Pz = max(0.0, -b / a) if abs(a) > 1e-12 else 0.0
    vp = np.array([vx + dx * Pz / m, vz + Pz / m])
    wp = w + torque_per_Pz * Pz / I
    return wp, True, vp


def _rock(theta0: float, w0: float, s: int, params: BottleParams, max_phases: int = 30,
          e_scale: float = 1.0):
    """Rocking from tilt theta0 with w0 about edge s until rest or a tip-over.

    Returns (stands, margin, reason, max_tilt, phases)."""
    R, hc, I, m = _geom(params)
    g = params.gravity_m_s2
    rho = math.hypot(R, hc)
    alpha = math.atan2(R, hc)
    Ic = I + m * rho * rho
    e_flat = (I + m * (hc * hc - R * R)) / Ic * e_scale
    E_bar_flat = m * g * (rho - hc)      # barrier from flat to tipping, J
    margin = math.inf
    max_tilt = abs(theta0)
    phases = []

    def zc(theta, s_):
        return s_ * R * math.sin(theta) + hc * math.cos(theta)

    theta, w = theta0, w0
    for _ in range(max_phases):
        # COM height over edge s as a function of tilt; tipping at theta = s*alpha
        z_now = zc(theta, s)
        E = 0.5 * Ic * w * w
        moving_out = (w * s > 0)         # towards the tipping point of edge s
        beyond = (theta * s > alpha)     # already past the edge's vertical
        if beyond:
            # COM past the edge: needs to climb back over the top
            need = m * g * (rho - z_now)
            if moving_out or E < need:
                phases.append(('tip', s, theta, w))
                return False, -1.0 if moving_out else -(need - E) / max(need, 1e-12), \
                    ('tips_forward' if s > 0 else 'tips_backward'), math.pi / 2, phases
            E_flat = E - need + m * g * (rho - hc)
        else:
            if moving_out:
                need = m * g * (rho - z_now)
                margin = min(margin, 1.0 - E / max(need, 1e-12))
                if E >= need:
                    phases.append(('tip', s, theta, w))
                    return False, margin, ('tips_forward' if s > 0 else 'tips_backward'), \
                        math.pi / 2, phases
                # max tilt reached: z(theta_max) = z_now + E / (m g)
                zmax = z_now + E / (m * g)
                max_tilt = max(max_tilt, alpha - math.acos(min(1.0, zmax / rho)))
            E_flat = E + m * g * (z_now - hc)
        # back onto the base: flat impact, transfer to the opposite edge
        w_flat = math.sqrt(max(0.0, 2.0 * E_flat / Ic)) * (-s)
        phases.append(('flat', s, theta, w_flat))
        w_new = e_flat * w_flat
        s = -s
        theta = 0.0
        w = w_new
        E = 0.5 * Ic * w * w
        margin = min(margin, 1.0 - E / E_bar_flat)
        if E >= E_bar_flat:
            return False, margin, ('tips_forward' if s > 0 else 'tips_backward'), math.pi / 2, \
                phases
        max_tilt = max(max_tilt, alpha - math.acos(min(1.0, (hc + E / (m * g)) / rho)))
        if abs(e_flat) < 1.0 or E < 1e-4 * E_bar_flat:
            # below the barrier after a flat impact: every later rocking phase
            # returns to flat with this energy and loses a factor e^2 more: it stands
            return True, margin, 'stands', max_tilt, phases
    return True, margin, 'stands', max_tilt, phases


def landing_outcome(impact_angle: float, vx: float, vz: float, w: float,
                    params: BottleParams, mu: float = 0.8,
                    e_scale: float = 1.0) -> LandingOutcome:
    """Does the bottle stand after its first rim contact?

    impact_angle: signed tilt (rad) of z_B from vertical about the flip axis at
    first contact, + = over-rotated (leading edge first). vx: horizontal COM
    velocity along the throw direction (m/s, + = towards the target); vz:
    vertical COM velocity (m/s, negative = falling); w: pitch rate (rad/s,
    + = forward flip). mu: rim-platform Coulomb friction. e_scale: factor on
    the ideal flat-impact edge-transfer ratio (1 = pure model)."""
    s = 1 if impact_angle >= 0.0 else -1
    wp, slid, vp = impact_about_edge(impact_angle, s, vx, vz, w, params, mu)
    R, hc, I, m = _geom(params)
    rx, rz = _r_xz(impact_angle, s, R, hc)
    # lift-off check right after the impact: normal force while pivoting
    Ic = I + m * (rx * rx + rz * rz)
    N = m * (params.gravity_m_s2 - wp * wp * rz - m * params.gravity_m_s2 * rx * rx / Ic)
    stands, margin, reason, max_tilt, phases = _rock(impact_angle, wp, s, params,
                                                     e_scale=e_scale)
    if N < 0.0 and stands:
        reason = 'stands_after_hop'
    return LandingOutcome(stands, margin, reason, wp, s, slid, max_tilt, phases)


# Correction of the pure model against PyBullet (see `CALIBRATION` use in
# `stable_window`). Filled in from the validation grid (status file, bench).
# Fitted on the 1920-landing PyBullet grid of bench/bench_landing_validation.py
# (impact angle -4..35 deg, vx 0.5..2, vz -2.5..-4 m/s, w 6..9 rad/s, mu 0.8):
# pure model 92.6 % agreement; with this calibration 97.9 %. PyBullet's flat
# (both-edge) impact dissipates less than the ideal plastic edge transfer
# (e = 0.54 for the default bottle -> 0.67), which raises the lower edge of the
# window for steep landings; the 0.5 deg offset trims the upper edge. The same
# calibration, unchanged, agrees 96.6 % with 2160 PyBullet BACKFLIP landings
# (w -4..-8 rad/s, vx 0.5..2, vz -3..-5 m/s, tilt -10..49 deg): for backflips the
# stable window is under-rotated, leading edge first, about 20..40 deg.
# Sign conventions are the model's (tilt + = top towards the target, w + =
# forward flip), so forward and backflips are the same equations.
CALIBRATION = {
    'angle_offset_rad': math.radians(0.5),  # added to the impact angle before the model
    'flat_transfer_scale': 1.25,  # multiplies the flat-impact edge-transfer ratio e
    'margin_shrink': 0.0,         # required model margin for "stands" in planning
    # settled base centre minus first-contact point along the throw direction
    # (pivot about the leading edge, then back onto the base): measured -27..-30 mm.
    'settle_offset_m': -0.029,
}


def calibrated_outcome(impact_angle, vx, vz, w, params, mu=0.8) -> LandingOutcome:
    """`landing_outcome` with the simulator calibration applied (planner use)."""
    return landing_outcome(impact_angle + CALIBRATION['angle_offset_rad'], vx, vz, w, params, mu,
                           CALIBRATION['flat_transfer_scale'])


def stable_window(vx: float, vz: float, w: float, params: BottleParams, mu: float = 0.8,
                  lo_rad: float = -0.6, hi_rad: float = 0.8, step_rad: float = math.radians(0.5),
                  min_margin: float | None = None):
    """Impact-angle window (rad) where the calibrated model predicts a stand for
    the landing velocity (vx, vz m/s) and pitch rate w (rad/s).

    Returns (lo, hi, centre) of the widest contiguous stable interval, or None."""
    mm = CALIBRATION['margin_shrink'] if min_margin is None else min_margin
    angles = np.arange(lo_rad, hi_rad + 1e-12, step_rad)
    ok = [calibrated_outcome(a, vx, vz, w, params, mu) for a in angles]
    flags = [o.stands and o.margin >= mm for o in ok]
    best, cur = None, None
    for a, f in zip(angles, flags):
        if f:
            cur = (cur[0], a) if cur else (a, a)
            if best is None or cur[1] - cur[0] > best[1] - best[0]:
                best = cur
        else:
            cur = None
    if best is None:
        return None
    return best[0], best[1], 0.5 * (best[0] + best[1])


def stable_window_near(a0: float, vx: float, vz: float, w: float, params: BottleParams,
                       mu: float = 0.8, step_rad: float = math.radians(1.5),
                       tol_rad: float = math.radians(0.1), max_rad: float = 1.0):
    """Edges (lo, hi, centre) in rad of the calibrated stable window that
    contains the impact angle a0 (rad), by stepping out from a0 and
    bisecting to tol_rad; None if a0 itself is not stable. Landing state as in
    `landing_outcome` (vx, vz m/s, w rad/s)."""
    def ok(a):
        return calibrated_outcome(a, vx, vz, w, params, mu).stands
    if not ok(a0):
        return None
    edges = []
    for sgn in (-1.0, 1.0):
        inside, k = a0, 1
        while True:
            a = a0 + sgn * k * step_rad
            if abs(a - a0) > max_rad or not ok(a):
                break
            inside, k = a, k + 1
        outside = a0 + sgn * k * step_rad
        while abs(outside - inside) > tol_rad:
            mid = 0.5 * (inside + outside)
            if ok(mid):
                inside = mid
            else:
                outside = mid
        edges.append(inside)
    return edges[0], edges[1], 0.5 * (edges[0] + edges[1])
