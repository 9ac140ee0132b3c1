"""Release-state planner: where, how fast and how rotated the bottle must leave
the gripper to flip `flips` times and land upright on the target platform.

No ROS import. A small NLP (CasADi + IPOPT, built once per option set and
cached) over the throw's vertical plane, with the EXACT free flight (ballistic
COM, constant pitch rate about the horizontal flip axis y_B): variables

    x = [T, rho0, z0, th0, w, vr, vz]

T flight time to first contact (s); (rho0, z0) release COM, rho along the
throw direction d_W from the base z-axis, z world height (m); th0 release
pitch (rad, rotation about y_B = e_z x d_W, + = top towards the target); w pitch
rate (rad/s, + = forward flip); (vr, vz) COM velocity (m/s).

Constraints: the leading rim edge touches the platform top at T with the
impact angle at the centre of the (simulator-calibrated, see landing.py)
stable window, the settled footprint at the target centre, `flips` turns
(within a margin of DESIGN.md's 360 +- 60 deg), the gripper TCP inside a
conservative reachable region, COM and TCP speeds and the pitch rate below the
profile's limits (`DEFAULT_OPTIONS`). The objective prefers slow pitch rates
and speeds (less sensitivity to release-time and speed errors) and wide
stable windows. After the solve the plan is re-checked with the exact 3-D
flight and the landing model, and the time and speed tolerances are measured
by perturbation.

Frames: W world (robot base, z up); B bottle (origin base-disc centre, z_B to
the cap); G gripper TCP, X_GB: p_GB = (0, 0, 0.18), R_GB = diag(1, -1, -1).
"""
from __future__ import annotations

import copy
import math
import time

import casadi as ca
import numpy as np

from bottleflip_planner import landing as landing_model
from bottleflip_planner.flight import BottleParams
from bottleflip_planner.release_state import ReleaseState

TWO_PI = 2.0 * math.pi

# One place for the reachability region and the limits (per robot profile).
# rho = horizontal distance from the base z-axis, z = height above the base (m).
DEFAULT_OPTIONS = {
    'common': {
        'tcp_rho_m': (0.45, 0.80),        # release TCP horizontal distance from base axis
        'tcp_z_m': (0.30, 1.10),          # release TCP height above the base
        'pitch_rad': (math.radians(-45.0), math.radians(45.0)),   # release pitch th0
        'flight_time_s': (0.25, 1.5),
        'flip_margin_rad': math.radians(45.0),   # |w T - 2 pi flips| bound (success: 60 deg)
        'min_window_rad': math.radians(8.0),     # narrowest acceptable stable window
        'min_vr_m_s': 0.05,               # the bottle must move towards the target
        'p_GB_z_m': 0.18,                 # TCP on the bottle axis (grasp), bottle frame
        'weights': {'w': 1.0, 'v': 0.5, 'v_tcp': 0.5, 'window': 1.0, 'pitch': 0.1},
        'max_azimuth_rad': math.radians(90.0),
        'mu': None,                       # rim-platform friction, default scenario bottle
    },
    # With 2.5 m/s and 0.9 m release heights one flip cannot reach a z = 0
    # platform at all (the flip needs T >= 0.7 s at 8 rad/s): see the status file.
    'iiwa7': {'v_cm_max_m_s': 3.0, 'v_tcp_max_m_s': 3.2, 'w_max_rad_s': 8.0},
    'iiwa14': {'v_cm_max_m_s': 2.6, 'v_tcp_max_m_s': 2.8, 'w_max_rad_s': 6.5},
}


class ReleaseInfeasible(ValueError):
    """No release state satisfies the constraints; `reason` names why
    ('too close', 'too far', 'behind the robot', 'infeasible: ...')."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


def release_options(scenario, options: dict | None = None) -> dict:
    """The merged options: common defaults, the active profile's limits, then
    `options` (any key of DEFAULT_OPTIONS['common'] or of a profile)."""
    out = copy.deepcopy(DEFAULT_OPTIONS['common'])
    prof = scenario.profile_name
    out.update(copy.deepcopy(DEFAULT_OPTIONS.get(prof, DEFAULT_OPTIONS['iiwa7'])))
    if options:
        for k, v in options.items():
            if k == 'weights':
                out['weights'] = {**out['weights'], **v}
            else:
                out[k] = v
    if out['mu'] is None:
        out['mu'] = float(scenario.bottle.get('friction', 0.8))
    return out


# ---------------------------------------------------------------------------
# Stable-window surrogate for the NLP: lo/hi edges of the calibrated model's
# window fitted as smooth functions of the landing state (vx, vz, w).
_WINDOW_FITS: dict = {}


def _features(vx, vz, w):
    return [1.0, vx, vz, w, vx * vz, vx * vx, vz * vz]


def window_fit(params: BottleParams, mu: float):
    """Least-squares fits of the stable-window edges (rad) of the calibrated
    landing model over vx 0.2..2.5 m/s, vz -1.8..-4.8 m/s, w 4..10 rad/s.

    Returns dict(hi=coef, lo=coef, rms_hi, rms_lo) (features 1, vx, vz, w,
    vx vz, vx^2, vz^2). Cached per (bottle, mu)."""
    key = (params.mass_kg, tuple(params.inertia_com_kg_m2), params.com_z_m, params.base_radius_m,
           round(mu, 4), tuple(sorted(landing_model.CALIBRATION.items())))
    if key in _WINDOW_FITS:
        return _WINDOW_FITS[key]
    A, hi, lo = [], [], []
    for vx in np.linspace(0.2, 2.5, 7):
        for vz in np.linspace(-1.8, -4.8, 6):
            for w in (4.0, 7.0, 10.0):
                win = landing_model.stable_window(vx, vz, w, params, mu, lo_rad=-0.2, hi_rad=0.8,
                                                  step_rad=math.radians(1.0))
                if win is None:
                    continue
                A.append(_features(vx, vz, w))
                hi.append(win[1])
                lo.append(max(win[0], 0.0))
    A = np.asarray(A)
    c_hi = np.linalg.lstsq(A, np.asarray(hi), rcond=None)[0]
    c_lo = np.linalg.lstsq(A, np.asarray(lo), rcond=None)[0]
    fit = dict(hi=c_hi, lo=c_lo,
               rms_hi=float(np.sqrt(np.mean((A @ c_hi - hi) ** 2))),
               rms_lo=float(np.sqrt(np.mean((A @ c_lo - lo) ** 2))))
    _WINDOW_FITS[key] = fit
    return fit


def _softplus0(x, k=60.0):
    """Smooth max(x, 0) (rad scale, sharpness k 1/rad)."""
    return ca.log(1 + ca.exp(k * x)) / k


# ---------------------------------------------------------------------------
_SOLVERS: dict = {}


def _build_solver(params: BottleParams, opts: dict, fit: dict):
    """CasADi/IPOPT solver of the planar release NLP (parameters: rho_t, z_t,
    flips, angle bias, settle offset)."""
    T, rho0, z0, th0, w, vr, vz = [ca.SX.sym(n) for n in
                                   ('T', 'rho0', 'z0', 'th0', 'w', 'vr', 'vz')]
    x = ca.vertcat(T, rho0, z0, th0, w, vr, vz)
    rho_t, z_t, flips, a_bias, settle = [ca.SX.sym(n) for n in
                                         ('rho_t', 'z_t', 'flips', 'a_bias', 'settle')]
    p = ca.vertcat(rho_t, z_t, flips, a_bias, settle)
    g0 = params.gravity_m_s2
    R, hc = params.base_radius_m, params.com_z_m
    Lg = opts['p_GB_z_m'] - hc          # COM to TCP along z_B
    a = th0 + w * T - TWO_PI * flips    # impact angle
    rho_c = rho0 + vr * T
    z_c = z0 + vz * T - 0.5 * g0 * T * T
    rho_e = rho_c - hc * ca.sin(a) + R * ca.cos(a)      # leading rim edge
    z_e = z_c - hc * ca.cos(a) - R * ca.sin(a)
    vzT = vz - g0 * T
    f = ca.vertcat(*_features(vr, vzT, w))
    hi = ca.dot(ca.DM(fit['hi']), f)
    lo = _softplus0(ca.dot(ca.DM(fit['lo']), f))
    tcp_rho = rho0 + Lg * ca.sin(th0)
    tcp_z = z0 + Lg * ca.cos(th0)
    vt_r = vr + w * Lg * ca.cos(th0)
    vt_z = vz - w * Lg * ca.sin(th0)
    g, lbg, ubg = [], [], []

    def add(expr, lb, ub):
        g.append(expr)
        lbg.append(lb)
        ubg.append(ub)
    add(z_e - z_t, 0.0, 0.0)
    add(rho_e + settle - rho_t, 0.0, 0.0)
    add(a - 0.5 * (lo + hi) - a_bias, 0.0, 0.0)
    add(hi - lo, opts['min_window_rad'], ca.inf)
    add(tcp_rho, *opts['tcp_rho_m'])
    add(tcp_z, *opts['tcp_z_m'])
    add(vr * vr + vz * vz, 0.0, opts['v_cm_max_m_s'] ** 2)
    add(vt_r * vt_r + vt_z * vt_z, 0.0, opts['v_tcp_max_m_s'] ** 2)
    add(w * T - TWO_PI * flips, -opts['flip_margin_rad'], opts['flip_margin_rad'])
    add(vzT, -ca.inf, -0.5)
    W = opts['weights']
    J = (W['w'] * (w / opts['w_max_rad_s']) ** 2
         + W['v'] * (vr * vr + vz * vz) / opts['v_cm_max_m_s'] ** 2
         + W['v_tcp'] * (vt_r * vt_r + vt_z * vt_z) / opts['v_tcp_max_m_s'] ** 2
         - W['window'] * (hi - lo) / math.radians(20.0)
         + W['pitch'] * (th0 / math.radians(45.0)) ** 2)
    lbx = [opts['flight_time_s'][0], 0.0, 0.0, opts['pitch_rad'][0], 0.0,
           opts['min_vr_m_s'], -opts['v_cm_max_m_s']]
    ubx = [opts['flight_time_s'][1], 2.0, 2.0, opts['pitch_rad'][1], opts['w_max_rad_s'],
           opts['v_cm_max_m_s'], opts['v_cm_max_m_s']]
    nlp = {'x': x, 'p': p, 'f': J, 'g': ca.vertcat(*g)}
    ipopt = {'ipopt.print_level': 0, 'print_time': False, 'ipopt.sb': 'yes',
             'ipopt.tol': 1e-9, 'ipopt.acceptable_tol': 1e-6, 'ipopt.max_iter': 200,
             'ipopt.warm_start_init_point': 'yes', 'ipopt.mu_init': 1e-3}
    solver = ca.nlpsol('release', 'ipopt', nlp, ipopt)
    return dict(solver=solver, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, warm={})


def _solver_for(scenario, opts):
    params = BottleParams.from_scenario(scenario)
    fit = window_fit(params, opts['mu'])
    key = repr(sorted((k, v if not isinstance(v, dict) else sorted(v.items()))
                      for k, v in opts.items())) + repr(params)
    if key not in _SOLVERS:
        _SOLVERS[key] = _build_solver(params, opts, fit)
    return _SOLVERS[key], params


def _initial_guess(rho_t, z_t, flips, opts):
    """A ballistic guess: mid-region release, T for the pitch-rate budget."""
    T = min(opts['flight_time_s'][1], max(opts['flight_time_s'][0],
            TWO_PI * flips / (0.85 * opts['w_max_rad_s'])))
    rho0 = 0.5 * sum(opts['tcp_rho_m'])
    z0 = 0.5 * sum(opts['tcp_z_m'])
    vr = (rho_t - rho0) / T
    vz = (z_t + 0.03 - z0 + 0.5 * 9.81 * T * T) / T
    return [T, rho0, z0, 0.2, (TWO_PI * flips + 0.2 - 0.2) / T, vr, vz]


def _solve(entry, p_vec, x0):
    s = entry['solver']
    kw = dict(x0=x0, p=p_vec, lbx=entry['lbx'], ubx=entry['ubx'], lbg=entry['lbg'],
              ubg=entry['ubg'])
    res = s(**kw)
    st = s.stats()
    return res, st['success'] or st.get('return_status') in ('Solve_Succeeded',
                                                             'Solved_To_Acceptable_Level'), st


# ---------------------------------------------------------------------------
def _planar_to_release(xv, psi, params, opts, rho_t, z_t, flips) -> ReleaseState:
    T, rho0, z0, th0, w, vr, vz = [float(v) for v in xv]
    d = np.array([math.cos(psi), math.sin(psi), 0.0])
    y = np.array([-math.sin(psi), math.cos(psi), 0.0])
    ez = np.array([0.0, 0.0, 1.0])
    zb = math.sin(th0) * d + math.cos(th0) * ez
    xb = math.cos(th0) * d - math.sin(th0) * ez
    X = np.eye(4)
    X[:3, :3] = np.column_stack([xb, y, zb])
    p_cm = rho0 * d + z0 * ez
    X[:3, 3] = p_cm - params.com_z_m * zb
    g0 = params.gravity_m_s2
    a = th0 + w * T - TWO_PI * flips
    landing = (rho_t * d + z_t * ez)
    rs = ReleaseState(X_WB=X, w_WB=w * y, v_WBcm=vr * d + vz * ez, p_WBcm=p_cm,
                      flight_time=T, flips=int(flips), impact_angle=a, landing_point=landing,
                      impact_velocity=vr * d + (vz - g0 * T) * ez)
    return rs


def _planar_impact(rho0, z0, th0, w, vr, vz, z_t, params, T_guess):
    """Exact planar first contact of the leading/trailing rim (Newton on the
    lowest-rim height, started at T_guess). Returns (t, a, rho_edge, vzT) or None."""
    g0, R, hc = params.gravity_m_s2, params.base_radius_m, params.com_z_m

    def gap(t):
        th = th0 + w * t
        zc = z0 + vz * t - 0.5 * g0 * t * t
        return zc - hc * math.cos(th) - R * abs(math.sin(th)) - z_t
    t = T_guess
    for _ in range(30):
        h = 1e-7
        gv = gap(t)
        dg = (gap(t + h) - gap(t - h)) / (2 * h)
        if abs(dg) < 1e-9:
            return None
        step = gv / dg
        t -= step
        if abs(step) < 1e-12:
            break
    if not (0.0 < t < 5.0) or abs(gap(t)) > 1e-9:
        return None
    th = th0 + w * t
    rho_c = rho0 + vr * t
    s = 1.0 if math.sin(th) >= 0 else -1.0
    return t, th, rho_c - hc * math.sin(th) + s * R * math.cos(th), vz - g0 * t


def _landing_ok(rho0, z0, th0, w, vr, vz, z_t, rho_t, params, opts, T_guess, flips,
                half_size_m):
    """Exact landing check of a planar release: (ok, margin)."""
    imp = _planar_impact(rho0, z0, th0, w, vr, vz, z_t, params, T_guess)
    if imp is None:
        return False, -1.0
    t, th, rho_e, vzT = imp
    a = th - TWO_PI * flips
    if abs(w * t - TWO_PI * flips) > math.radians(60.0):
        return False, -1.0
    out = landing_model.calibrated_outcome(a, vr, vzT, w, params, opts['mu'])
    settle = rho_e + landing_model.CALIBRATION['settle_offset_m']
    pos_ok = abs(settle - rho_t) <= half_size_m - params.base_radius_m
    return bool(out.stands and pos_ok), out.margin


def _tolerances(xv, params, opts, rho_t, z_t, flips, half_size_m):
    """Largest release-time error (s) and release-speed error (m/s) for which
    the exact flight + calibrated landing still stand on the target. A
    release-time error dt is modelled as the arm carrying the bottle dt
    longer (or shorter) at its release velocity and pitch rate."""
    T, rho0, z0, th0, w, vr, vz = [float(v) for v in xv]
    Lg = opts['p_GB_z_m'] - params.com_z_m

    def ok_dt(dt):
        # TCP moves on with the release velocity; the bottle rotates with it
        vt_r = vr + w * Lg * math.cos(th0)
        vt_z = vz - w * Lg * math.sin(th0)
        th = th0 + w * dt
        tcp_r = rho0 + Lg * math.sin(th0) + vt_r * dt
        tcp_z = z0 + Lg * math.cos(th0) + vt_z * dt
        r0, zz0 = tcp_r - Lg * math.sin(th), tcp_z - Lg * math.cos(th)
        return _landing_ok(r0, zz0, th, w, vr, vz, z_t, rho_t, params, opts, T - dt, flips,
                           half_size_m)[0]

    def ok_dv(dv):
        sp = math.hypot(vr, vz)
        k = (sp + dv) / sp
        return _landing_ok(rho0, z0, th0, w, vr * k, vz * k, z_t, rho_t, params, opts, T, flips,
                           half_size_m)[0]

    def edge(fun, step, n_bisect=12, limit=None):
        if not fun(0.0):
            return 0.0
        lo, hi = 0.0, step
        while fun(hi):
            lo, hi = hi, hi * 2
            if limit is not None and hi > limit:
                return lo
        for _ in range(n_bisect):
            mid = 0.5 * (lo + hi)
            if fun(mid):
                lo = mid
            else:
                hi = mid
        return lo
    t_tol = min(edge(ok_dt, 0.004, limit=0.3), edge(lambda d: ok_dt(-d), 0.004, limit=0.3))
    v_tol = min(edge(ok_dv, 0.02, limit=2.0), edge(lambda d: ok_dv(-d), 0.02, limit=2.0))
    return t_tol, v_tol


def plan_release(scenario, p_W_target: np.ndarray, flips: int = 1,
                 options: dict | None = None) -> ReleaseState:
    """Plan the release state for a throw to the target platform.

    scenario: bottleflip_sim Scenario (bottle, profile limits). p_W_target:
    target platform top centre (world, m, (3,)). flips: full forward flips in
    flight (>= 1). options: overrides of DEFAULT_OPTIONS (see
    `release_options`), e.g. {'tcp_z_m': (0.3, 1.0)}, plus
    'target_half_size_m' (default: half the scenario's target platform width).

    Returns a ReleaseState (world frame; impact_angle + = leading edge first;
    landing_point = settled bottle-frame origin; tolerances measured by
    perturbing the exact flight + landing model). meta holds solve_time_s,
    window (lo, hi) rad, tcp release position p_WG, v_WG, and X_WG.
    Raises ReleaseInfeasible('too close' | 'too far' | 'behind the robot' |
    'infeasible: ...')."""
    t_start = time.perf_counter()
    opts = release_options(scenario, options)
    p_t = np.asarray(p_W_target, float).reshape(3)
    flips = int(flips)
    if flips < 1:
        raise ReleaseInfeasible(f'infeasible: flips must be >= 1, got {flips}')
    psi = math.atan2(p_t[1], p_t[0])
    rho_t = math.hypot(p_t[0], p_t[1])
    if abs(psi) > opts['max_azimuth_rad'] + 1e-9:
        raise ReleaseInfeasible(f'behind the robot: target azimuth {math.degrees(psi):.1f} deg, '
                                f'allowed |azimuth| <= {math.degrees(opts["max_azimuth_rad"]):.0f}'
                                ' deg')
    if rho_t < opts['tcp_rho_m'][1] + 0.1:
        raise ReleaseInfeasible(f'too close: target {rho_t:.2f} m from the base axis, the '
                                f'release region reaches {opts["tcp_rho_m"][1]:.2f} m; need '
                                f'>= {opts["tcp_rho_m"][1] + 0.1:.2f} m')
    entry, params = _solver_for(scenario, opts)
    half = float(opts.get('target_half_size_m',
                          0.5 * min(scenario.raw['target_platform']['size_xyz'][:2])))
    settle = landing_model.CALIBRATION['settle_offset_m']
    wkey = (flips, round(p_t[2], 2))
    x0 = entry['warm'].get(wkey) or _initial_guess(rho_t, p_t[2], flips, opts)
    bias = 0.0
    xv = None
    for _ in range(3):     # outer loop: correct the window-fit error at the solution
        res, ok, st = _solve(entry, [rho_t, p_t[2], flips, bias, settle], x0)
        if not ok:
            res, ok, st = _solve(entry, [rho_t, p_t[2], flips, bias, settle],
                                 _initial_guess(rho_t, p_t[2], flips, opts))
        if not ok:
            break
        xv = np.asarray(res['x']).ravel()
        T, rho0, z0, th0, w, vr, vz = xv
        win = landing_model.stable_window(vr, vz - params.gravity_m_s2 * T, w, params,
                                          opts['mu'], lo_rad=-0.2, hi_rad=0.8,
                                          step_rad=math.radians(0.5))
        a = th0 + w * T - TWO_PI * flips
        if win is None:
            break
        err = win[2] - a
        if abs(err) < math.radians(1.0):
            break
        bias += err
        x0 = list(xv)
    if xv is None or not ok:
        raise ReleaseInfeasible(_diagnose(rho_t, p_t[2], flips, opts, entry,
                                          st.get('return_status', '?')))
    entry['warm'][wkey] = list(xv)
    T, rho0, z0, th0, w, vr, vz = [float(v) for v in xv]
    rs = _planar_to_release(xv, psi, params, opts, rho_t, p_t[2], flips)
    ok_land, margin = _landing_ok(rho0, z0, th0, w, vr, vz, p_t[2], rho_t, params, opts, T,
                                  flips, half)
    if not ok_land:
        raise ReleaseInfeasible('infeasible: the exact landing check rejects the optimum '
                                f'(margin {margin:.2f})')
    t_tol, v_tol = _tolerances(xv, params, opts, rho_t, p_t[2], flips, half)
    rs.release_time_tolerance = t_tol
    rs.velocity_tolerance = v_tol
    Lg = opts['p_GB_z_m']
    X_WG = _inv_X_BG_fix(rs.X_WB, Lg)
    v_WG = rs.v_WBcm + np.cross(rs.w_WB, X_WG[:3, 3] - rs.p_WBcm)
    rs.landing_point = rs.landing_point.copy()
    rs.meta.update(solve_time_s=time.perf_counter() - t_start, window=win[:2] if win else None,
                   landing_margin=margin, X_WG=X_WG, p_WG=X_WG[:3, 3].copy(), v_WG=v_WG,
                   w_WG=rs.w_WB.copy(), azimuth=psi, ipopt_iterations=st.get('iter_count'),
                   options=opts)
    return rs


def _inv_X_BG_fix(X_WB, p_GB_z):
    """X_WG from X_WB for the top-down cap grasp X_GB = (R_GB = diag(1,-1,-1),
    p_GB = (0, 0, p_GB_z)): X_WG = X_WB X_GB^-1."""
    R_GB = np.diag([1.0, -1.0, -1.0])
    X_GB = np.eye(4)
    X_GB[:3, :3] = R_GB
    X_GB[:3, 3] = [0.0, 0.0, p_GB_z]
    X_BG = np.eye(4)
    X_BG[:3, :3] = R_GB.T
    X_BG[:3, 3] = -R_GB.T @ X_GB[:3, 3]
    return X_WB @ X_BG


def _diagnose(rho_t, z_t, flips, opts, entry, status):
    """Why no release exists: compare with the reachable range at this height."""
    rng = reachable_range(entry, z_t, flips, opts)
    if rng is None:
        return (f'infeasible: no release reaches any target at height {z_t:.2f} m with '
                f'{flips} flip(s) within the limits (IPOPT: {status})')
    lo, hi = rng
    if rho_t > hi:
        return f'too far: target {rho_t:.2f} m, reachable {lo:.2f}..{hi:.2f} m at height ' \
               f'{z_t:.2f} m with {flips} flip(s)'
    if rho_t < lo:
        return f'too close: target {rho_t:.2f} m, reachable {lo:.2f}..{hi:.2f} m at height ' \
               f'{z_t:.2f} m with {flips} flip(s)'
    return f'infeasible: IPOPT {status} for target {rho_t:.2f} m (reachable {lo:.2f}..' \
           f'{hi:.2f} m)'


_RANGES: dict = {}


def reachable_range(entry, z_t, flips, opts):
    """(min, max) target distance (m) reachable at platform height z_t (m) with
    `flips`, found by bisection on the release NLP's feasibility. Cached."""
    key = (id(entry['solver']), round(z_t, 3), flips)
    if key in _RANGES:
        return _RANGES[key]
    settle = landing_model.CALIBRATION['settle_offset_m']

    def feasible(r):
        res, ok, _ = _solve(entry, [r, z_t, flips, 0.0, settle],
                            _initial_guess(r, z_t, flips, opts))
        return ok
    grid = np.arange(opts['tcp_rho_m'][1] + 0.1, 4.01, 0.1)
    ok = [r for r in grid if feasible(r)]
    if not ok:
        _RANGES[key] = None
        return None
    lo, hi = min(ok), max(ok)
    a, b = hi, hi + 0.1
    for _ in range(6):
        m = 0.5 * (a + b)
        a, b = (m, b) if feasible(m) else (a, m)
    _RANGES[key] = (float(lo), float(a))
    return _RANGES[key]


def max_range(scenario, z_t: float = 0.0, flips: int = 1, options: dict | None = None):
    """(min, max) reachable target distance (m) from the base axis at platform
    height z_t (m) for the active profile and options."""
    opts = release_options(scenario, options)
    entry, _ = _solver_for(scenario, opts)
    return reachable_range(entry, z_t, flips, opts)
