"""Start points for the arm-aware release NLP (arm_nlp.py) from the physical
bound's global search (frontier.py), for targets where its own starts do not
converge (issue 12, item 2).

No ROS import. The release NLP is a local solve: it starts from solved
neighbours, then from the planar NLP's release put through reach.py's IK
search. Where no neighbour is solved yet (a platform height whose canonical
warm-up targets all fail, e.g. +0.3 m for the iiwa 7) or those starts lead
nowhere (short throws, 1.0-1.4 m), it finds nothing although releases within
its constraints exist (bench/diagnose_reach.py, bench/results/diagnose_reach.json).
The bound searches every arm configuration from many starts (16 library
configurations and their mirrors plus random ones) for the least joint
velocity ratio of any one-flip release; with the planner's margins
(`planner_margins`: the attempt's flip margin, the landing angle inside the
exact stable window by the landing check's angle margin, the settled bottle
within 10 mm of the target centre) its optimum is nearly a point of the
release NLP, and a start from it converges.

The bound is solved at azimuth 0 and turned to the target's azimuth
(frontier.rotate_solution); the result is converted to the NLP's decision
vector x = [T, a_u, e, z0, th0, w, vs, vz, q (7), qd (7)] (flight_nlp.py,
arm_nlp.py) for the requested bottle yaw (the other yaw: joint 7 turned by
pi, the same TCP position and twist). Cached per target: the two yaws and a
re-solve share one bound solve (0.5-3 s).

Frames: W world (robot base, z up); G gripper TCP; B bottle. Units SI.
"""
from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np

from bottleflip_planner.release import frontier as F

POSITION_HALF_M = 0.01        # settled bottle within this of the target centre (the NLP: 0)
N_RANDOM = 6                  # random starts of the bound's search on top of its library
_CACHE: OrderedDict = OrderedDict()
_CACHE_SIZE = 32


def planner_margins(flip_margin_rad: float, angle_margin_rad: float) -> F.Margins:
    """frontier.Margins of a release NLP with this flip margin (rad) and
    landing-check angle margin (rad)."""
    return F.Margins(flip_tolerance_rad=float(flip_margin_rad), window_inset_rad=float(angle_margin_rad),
                     position_half_m=POSITION_HALF_M)


def bound_grasp(p_GB_z_m: float, tilt_rad: float):
    """The bound's grasp for the release NLP's: 'cap' (the top-down grasp at
    frontier.P_GB_Z_M) or a frontier.SiteGrasp of the cap at that height with
    the tilt fixed."""
    if float(tilt_rad) == 0.0 and abs(float(p_GB_z_m) - F.P_GB_Z_M) < 1e-12:
        return 'cap'
    return F.SiteGrasp('cap', float(p_GB_z_m), float(tilt_rad), float(tilt_rad))


def bound_release(scenario, rho_t: float, z_t: float, residual, margins: F.Margins, grasp='cap'):
    """frontier.min_velocity_ratio for a target at distance rho_t (m) and
    platform height z_t (m), azimuth 0, with the margins and grasp; cached.
    Warm-started from the cached solutions at the same height (nearest
    distance first)."""
    key = (scenario.robot.key(), scenario.bottle.key(), round(float(rho_t), 4), round(float(z_t), 4),
           tuple(round(float(v), 6) for v in residual), margins, grasp)
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    same = [(abs(k[2] - key[2]), v) for k, v in _CACHE.items()
            if k[:2] == key[:2] and k[3:] == key[3:] and v.q is not None]
    warm = [v.info['x'] for _, v in sorted(same, key=lambda s: s[0])[:2]]
    r = F.min_velocity_ratio(scenario, float(rho_t), float(z_t), grasp, residual=residual, n_random=N_RANDOM,
                             warm=warm, margins=margins)
    _CACHE[key] = r
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return r


def release_x(scenario, q, qd, T: float, a: float, rho_t: float, z_t: float, psi: float, phi: float,
              residual, yaw_sign: float, grasp='cap'):
    """The arm NLP's decision vector (list of 22) of the release (q, qd) at
    flight time T (s) with landing angle a (rad) to the target at (rho_t, psi,
    z_t), held with bottle yaw yaw_sign (+1: R_WG = (x_B, -y_B, -z_B), -1: the
    bottle turned by pi about its axis); phi: the throw direction (rad, W).
    None when that yaw needs joint 7 beyond its limits."""
    import pinocchio as pin

    from bottleflip_core import robot_model as rm
    model = rm.pinocchio_model(scenario)
    q = np.asarray(q, float).copy()
    qd = np.asarray(qd, float)
    tilt = grasp.tilt_lo_rad if isinstance(grasp, F.SiteGrasp) else 0.0
    ev = F.evaluate(scenario, q, qd, T, a, rho_t, psi, z_t, grasp, residual, phi=phi, th0_free=tilt)
    d = ev['d']
    th0 = ev['th0']
    xb = math.cos(th0) * d - math.sin(th0) * np.array([0.0, 0.0, 1.0])
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    R_G = data.oMf[model.getFrameId(rm.TCP_FRAME)].rotation
    have = 1.0 if float(R_G[:, 0] @ xb) >= 0 else -1.0
    if have != yaw_sign:
        # the TCP sits on joint 7's axis: turning it by pi keeps the TCP position and twist
        lo, hi = model.lowerPositionLimit[6], model.upperPositionLimit[6]
        for turn in (math.pi, -math.pi):
            if lo < q[6] + turn < hi:
                q[6] += turn
                break
        else:
            return None
    u = np.array([math.cos(psi), math.sin(psi), 0.0])
    n = np.array([-math.sin(psi), math.cos(psi), 0.0])
    p_cm = ev['p_cm']
    return [float(T), float(p_cm @ u), float(p_cm @ n), float(p_cm[2]), float(th0), float(ev['w']),
            float(ev['vs']), float(ev['vz'])] + [float(v) for v in q] + [float(v) for v in qd]


def seed_guesses(scenario, rho_t: float, z_t: float, flips: int, psi: float, yaw_sign: float, residual,
                 margins: F.Margins, grasp='cap') -> list:
    """Start points (decision vectors) for the release NLP from the bound with
    margins (one flip only: the bound knows no other; [] otherwise or when the
    bound finds no release)."""
    if int(flips) != 1:
        return []
    r = bound_release(scenario, rho_t, z_t, residual, margins, grasp)
    if r.q is None:
        return []
    if isinstance(grasp, F.SiteGrasp):
        # turned by joint 1 only: the mirrored solution holds the tilt negated (another grasp)
        q, qd, phi = r.q.copy(), r.qd.copy(), r.info['phi'] + psi
        q[0] += psi
        from bottleflip_core import robot_model as rm
        model = rm.pinocchio_model(scenario)
        if not model.lowerPositionLimit[0] <= q[0] <= model.upperPositionLimit[0]:
            return []
    else:
        q, qd, phi = F.rotate_solution(r.q, r.qd, psi, r.info['phi'])
    x = release_x(scenario, q, qd, r.T, r.a, rho_t, z_t, psi, phi, residual, yaw_sign, grasp)
    return [] if x is None else [x]


__all__ = ['seed_guesses', 'bound_release', 'bound_grasp', 'release_x', 'planner_margins', 'POSITION_HALF_M']
