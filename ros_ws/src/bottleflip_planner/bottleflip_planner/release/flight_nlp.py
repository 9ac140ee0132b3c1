"""Release-state planner: where, how fast and how rotated the bottle must leave
the gripper to flip `flips` times and land upright on the target platform.

No ROS import. A small NLP (CasADi + IPOPT, built once per option set and
cached) with the EXACT free flight (ballistic COM, constant pitch rate about
the horizontal flip axis y_B = e_z x d_W, d_W = horizontal unit from the
release point to the target). Variables

    x = [T, a_u, e, z0, th0, w, vs, vz]

T flight time to first contact (s); (a_u, e) release COM horizontal position
along u (unit base -> target) and lateral n = e_z x u (m); z0 COM height (m);
th0 release pitch (rad, rotation about y_B from upright, + = top towards the
target); w signed pitch rate about y_B (rad/s; + = forward flip, top towards
the target; - = BACKFLIP, the default: with the top-down cap grasp the arm can
only spin the bottle backwards, see docs/status/swing.md); (vs, vz) COM
velocity along d_W and up (m/s).

Constraints: the leading rim edge touches the platform top at T (the stable
landings are under-rotated for backflips, over-rotated for forward flips, both
leading edge first, tilt a > 0 towards the target) with the tilt at the centre
of the simulator-calibrated stable window (landing.py), the settled footprint
at the target centre, `flips` turns (within a margin of DESIGN.md's 360 +- 60
deg), the gripper TCP inside a conservative reachable region, COM and TCP
speeds and the pitch rate below the profile's limits (`DEFAULT_OPTIONS`).
The objective prefers slow pitch rates and speeds (less sensitivity to
release-time and speed errors) and wide stable windows. After the solve the
plan is re-checked with the exact flight and the landing model, and the
time and speed tolerances are measured by perturbation.

Frames: W world (robot base, z up); B bottle (origin base-disc centre, z_B to
the cap, x_B towards the target when upright); G gripper TCP,
X_GB: p_GB = (0, 0, 0.18), R_GB = diag(1, -1, -1) (so y_G = -y_B).
"""
from __future__ import annotations

import copy
import math
import time

import casadi as ca
import numpy as np

from bottleflip_planner.release import landing as landing_model
from bottleflip_planner.release.flight import BottleParams
from bottleflip_core.release_state import ReleaseState
from bottleflip_core.targets import TargetError, check_target

TWO_PI = 2.0 * math.pi

# One place for the reachability region and the limits (per robot profile).
# rho = horizontal distance from the base z-axis, z = height above the base (m).
# Agreed with the swing helper (docs/status/swing.md): backflips, |w| <= 6.5
# rad/s (iiwa7) / 5.5 (iiwa14), TCP heights above ~0.65 m unreachable with the
# bottle hanging below the TCP, bottle tilt <= 30 deg, the release point may
# sit 0.3-0.45 m beside the throw line (the arm then reaches higher |w|).
DEFAULT_OPTIONS = {
    'common': {
        'flip_sense': 'back',             # 'back' (w < 0, default) | 'forward' (w > 0)
        'tcp_rho_m': (0.45, 0.80),        # release TCP horizontal distance from base axis
        'tcp_z_m': (0.30, 0.65),          # release TCP height above the base
        # release COM offset from the base-target line (+ = left of it, n = e_z x u);
        # the swing reaches |w| ~8 rad/s only with the arm beside the throw line
        'lateral_offset_m': (0.30, 0.45),
        'pitch_rad': (math.radians(-30.0), math.radians(30.0)),   # release pitch th0
        'flight_time_s': (0.25, 1.6),
        'flip_margin_rad': math.radians(45.0),   # | |w| T - 2 pi flips | bound (success: 60)
        'min_window_rad': math.radians(8.0),     # narrowest acceptable stable window
        'min_vr_m_s': 0.05,               # the bottle must move towards the target
        'p_GB_z_m': 0.18,                 # TCP on the bottle axis (grasp), bottle frame
        'weights': {'w': 1.0, 'v': 0.5, 'v_tcp': 0.5, 'window': 1.0, 'pitch': 0.1,
                    'lateral': 0.05},
        # where a target may be (bottleflip_core.targets.TargetLimits); None = planner.yaml's
        'target_limits': None,
        'mu': None,                       # rim-platform friction, default scenario bottle
        'angle_margin_rad': math.radians(1.5),   # model-vs-sim window edge error (checks)
        'position_margin_m': 0.01,        # footprint margin inside the platform edge
    },
    # |w| limits: the swing helper's velocity-limit ceilings with the lateral
    # offset are 8.0 (iiwa7, 2.5 m/s) and 6.45 (iiwa14); 7.5 keeps a margin. With
    # 6.5 no one-flip throw reaches a z >= 0 platform (flight time too short).
    'iiwa7': {'v_cm_max_m_s': 3.5, 'v_tcp_max_m_s': 3.5, 'w_max_rad_s': 7.5},
    'iiwa14': {'v_cm_max_m_s': 3.5, 'v_tcp_max_m_s': 3.5, 'w_max_rad_s': 6.0},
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
        out['mu'] = scenario.bottle.friction
    if out['target_limits'] is None:
        from bottleflip_planner.planner_config import default_planner_config
        out['target_limits'] = default_planner_config().targets
    if out['flip_sense'] not in ('back', 'forward'):
        raise ValueError(f"flip_sense: 'back' or 'forward', got {out['flip_sense']!r}")
    return out


def flip_sense_sign(opts) -> float:
    return -1.0 if opts['flip_sense'] == 'back' else 1.0


# ---------------------------------------------------------------------------
# Stable-window surrogate for the NLP: lo/hi edges of the calibrated model's
# window fitted as smooth functions of the landing state (vx, vz, w).
_WINDOW_FITS: dict = {}


def window_features(vx, vz, w):
    return [1.0, vx, vz, w, vx * vz, vx * vx, vz * vz]


def window_fit(params: BottleParams, mu: float, sense: float = -1.0):
    """Least-squares fits of the stable-window edges (rad) of the calibrated
    landing model over vx 0.2..2.5 m/s, vz -1.8..-5.8 m/s, |w| 3..10 rad/s
    with the sign `sense` (-1 backflip, +1 forward).

    Returns dict(hi=coef, lo=coef, rms_hi, rms_lo) (features 1, vx, vz, w,
    vx vz, vx^2, vz^2). Cached per (bottle, mu, sense, calibration)."""
    key = (params.mass_kg, tuple(params.inertia_com_kg_m2), params.com_z_m, params.base_radius_m,
           round(mu, 4), sense, tuple(sorted(landing_model.CALIBRATION.items())))
    if key in _WINDOW_FITS:
        return _WINDOW_FITS[key]
    A, hi, lo = [], [], []
    for vx in np.linspace(0.2, 2.5, 7):
        for vz in np.linspace(-1.8, -5.8, 7):
            for w_abs in (3.0, 6.0, 10.0):
                w = sense * w_abs
                win = landing_model.stable_window(vx, vz, w, params, mu, lo_rad=-0.2,
                                                  hi_rad=0.9, step_rad=math.radians(1.0))
                if win is None:
                    continue
                A.append(window_features(vx, vz, w))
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


def softplus0(x, k=60.0):
    """Smooth max(x, 0) (rad scale, sharpness k 1/rad)."""
    return ca.log(1 + ca.exp(k * x)) / k


# ---------------------------------------------------------------------------
_SOLVERS: dict = {}


def _build_solver(params: BottleParams, opts: dict, fit: dict):
    """CasADi/IPOPT solver of the release NLP (parameters: rho_t, z_t, flips,
    angle bias, settle offset)."""
    names = ('T', 'a_u', 'e', 'z0', 'th0', 'w', 'vs', 'vz')
    T, a_u, e, z0, th0, w, vs, vz = [ca.SX.sym(n) for n in names]
    x = ca.vertcat(T, a_u, e, z0, th0, w, vs, vz)
    rho_t, z_t, flips, a_bias, settle = [ca.SX.sym(n) for n in
                                         ('rho_t', 'z_t', 'flips', 'a_bias', 'settle')]
    p = ca.vertcat(rho_t, z_t, flips, a_bias, settle)
    sg = flip_sense_sign(opts)
    g0 = params.gravity_m_s2
    R, hc = params.base_radius_m, params.com_z_m
    Lg = opts['p_GB_z_m'] - hc          # COM to TCP along z_B
    Dx, Dy = rho_t - a_u, -e            # release COM -> target, in (u, n)
    dist = ca.sqrt(Dx * Dx + Dy * Dy + 1e-12)
    du, dn = Dx / dist, Dy / dist
    a = th0 + w * T - sg * TWO_PI * flips      # tilt at impact, + = top towards target
    s_e = vs * T - hc * ca.sin(a) + R * ca.cos(a)        # leading rim edge along d
    z_e = z0 + vz * T - 0.5 * g0 * T * T - hc * ca.cos(a) - R * ca.sin(a)
    vzT = vz - g0 * T
    f = ca.vertcat(*window_features(vs, vzT, w))
    hi = ca.dot(ca.DM(fit['hi']), f)
    lo = softplus0(ca.dot(ca.DM(fit['lo']), f))
    tcp_u = a_u + Lg * ca.sin(th0) * du
    tcp_n = e + Lg * ca.sin(th0) * dn
    tcp_z = z0 + Lg * ca.cos(th0)
    vt_s = vs + w * Lg * ca.cos(th0)
    vt_z = vz - w * Lg * ca.sin(th0)
    g, lbg, ubg = [], [], []

    def add(expr, lb, ub):
        g.append(expr)
        lbg.append(lb)
        ubg.append(ub)
    add(z_e - z_t, 0.0, 0.0)
    add(s_e + settle - dist, 0.0, 0.0)
    add(a - 0.5 * (lo + hi) - a_bias, 0.0, 0.0)
    add(hi - lo, opts['min_window_rad'], ca.inf)
    add(tcp_u * tcp_u + tcp_n * tcp_n, opts['tcp_rho_m'][0] ** 2, opts['tcp_rho_m'][1] ** 2)
    add(tcp_z, *opts['tcp_z_m'])
    add(vs * vs + vz * vz, 0.0, opts['v_cm_max_m_s'] ** 2)
    add(vt_s * vt_s + vt_z * vt_z, 0.0, opts['v_tcp_max_m_s'] ** 2)
    add(sg * w * T - TWO_PI * flips, -opts['flip_margin_rad'], opts['flip_margin_rad'])
    add(vzT, -ca.inf, -0.5)
    add(du, 0.05, ca.inf)               # thrown away from the robot
    W = opts['weights']
    J = (W['w'] * (w / opts['w_max_rad_s']) ** 2
         + W['v'] * (vs * vs + vz * vz) / opts['v_cm_max_m_s'] ** 2
         + W['v_tcp'] * (vt_s * vt_s + vt_z * vt_z) / opts['v_tcp_max_m_s'] ** 2
         - W['window'] * (hi - lo) / math.radians(20.0)
         + W['pitch'] * (th0 / math.radians(30.0)) ** 2
         + W['lateral'] * (e / 0.45) ** 2)
    wlo, whi = (-opts['w_max_rad_s'], 0.0) if sg < 0 else (0.0, opts['w_max_rad_s'])
    lat = opts['lateral_offset_m']
    lbx = [opts['flight_time_s'][0], 0.0, lat[0], -1.0, opts['pitch_rad'][0], wlo,
           opts['min_vr_m_s'], -opts['v_cm_max_m_s']]
    ubx = [opts['flight_time_s'][1], 2.0, lat[1], 3.0, opts['pitch_rad'][1], whi,
           opts['v_cm_max_m_s'], opts['v_cm_max_m_s']]
    nlp = {'x': x, 'p': p, 'f': J, 'g': ca.vertcat(*g)}
    ipopt = {'ipopt.print_level': 0, 'print_time': False, 'ipopt.sb': 'yes',
             'ipopt.tol': 1e-9, 'ipopt.acceptable_tol': 1e-6, 'ipopt.max_iter': 200,
             'ipopt.warm_start_init_point': 'yes', 'ipopt.mu_init': 1e-2}
    solver = ca.nlpsol('release', 'ipopt', nlp, ipopt)
    return dict(solver=solver, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, warm={})


def options_key(opts) -> str:
    return repr(sorted((k, v if not isinstance(v, dict) else sorted(v.items()))
                       for k, v in opts.items()))


def solver_for(scenario, opts):
    params = BottleParams.from_scenario(scenario)
    fit = window_fit(params, opts['mu'], flip_sense_sign(opts))
    key = options_key(opts) + repr(params)
    if key not in _SOLVERS:
        _SOLVERS[key] = _build_solver(params, opts, fit)
    return _SOLVERS[key], params


def _initial_guess(rho_t, z_t, flips, opts, lateral=None):
    """A ballistic guess: mid-region release, T for the pitch-rate budget."""
    sg = flip_sense_sign(opts)
    T = min(opts['flight_time_s'][1], max(opts['flight_time_s'][0],
            (TWO_PI * flips - 0.5 * opts['flip_margin_rad']) / (0.95 * opts['w_max_rad_s'])))
    lat = opts['lateral_offset_m']
    e = 0.5 * (lat[0] + lat[1]) if lateral is None else lateral
    a_u = 0.5 * sum(opts['tcp_rho_m'])
    z0 = opts['tcp_z_m'][1] - (opts['p_GB_z_m'] - 0.03)
    dist = math.hypot(rho_t - a_u, e)
    a = 0.4
    vs = (dist - 0.029) / T
    vz = (z_t + 0.04 - z0 + 0.5 * 9.81 * T * T) / T
    th0 = 0.0
    w = (sg * TWO_PI * flips + a - th0) / T
    return [T, a_u, e, z0, th0, w, vs, vz]


def _solve(entry, p_vec, x0, lam=None):
    s = entry['solver']
    kw = {} if lam is None else {'lam_x0': lam[0], 'lam_g0': lam[1]}
    res = s(x0=x0, p=p_vec, lbx=entry['lbx'], ubx=entry['ubx'], lbg=entry['lbg'],
            ubg=entry['ubg'], **kw)
    st = s.stats()
    ok = st['success'] or st.get('return_status') in ('Solve_Succeeded',
                                                      'Solved_To_Acceptable_Level')
    return res, ok, st


# ---------------------------------------------------------------------------
def unpack_solution(xv, rho_t):
    """Release quantities in the throw plane from the NLP solution."""
    T, a_u, e, z0, th0, w, vs, vz = [float(v) for v in xv]
    Dx, Dy = rho_t - a_u, -e
    dist = math.hypot(Dx, Dy)
    return dict(T=T, a_u=a_u, e=e, z0=z0, th0=th0, w=w, vs=vs, vz=vz, dist=dist,
                du=Dx / dist, dn=Dy / dist)


def to_release_state(q, psi, params, rho_t, z_t, flips, sense) -> ReleaseState:
    u = np.array([math.cos(psi), math.sin(psi), 0.0])
    n = np.array([-math.sin(psi), math.cos(psi), 0.0])
    ez = np.array([0.0, 0.0, 1.0])
    d = q['du'] * u + q['dn'] * n
    y = np.cross(ez, d)
    th0 = q['th0']
    zb = math.sin(th0) * d + math.cos(th0) * ez
    xb = math.cos(th0) * d - math.sin(th0) * ez
    X = np.eye(4)
    X[:3, :3] = np.column_stack([xb, y, zb])
    p_cm = q['a_u'] * u + q['e'] * n + q['z0'] * ez
    X[:3, 3] = p_cm - params.com_z_m * zb
    g0 = params.gravity_m_s2
    T = q['T']
    a = th0 + q['w'] * T - sense * TWO_PI * flips
    landing = rho_t * u + z_t * ez
    return ReleaseState(X_WB=X, w_WB=q['w'] * y, v_WBcm=q['vs'] * d + q['vz'] * ez,
                        p_WBcm=p_cm, flight_time=T, flips=int(flips),
                        impact_angle=sense * a, landing_point=landing,
                        impact_velocity=q['vs'] * d + (q['vz'] - g0 * T) * ez)


def planar_impact(s0, z0, th0, w, vs, vz, z_t, params, T_guess):
    """Exact planar first contact of the lowest rim edge with z = z_t (Newton
    on the lowest-rim height from T_guess). s0: COM coordinate along d (m).
    Returns (t, theta_T, s_edge, vzT) or None."""
    g0, R, hc = params.gravity_m_s2, params.base_radius_m, params.com_z_m

    def gap(t):
        th = th0 + w * t
        zc = z0 + vz * t - 0.5 * g0 * t * t
        return zc - hc * math.cos(th) - R * abs(math.sin(th)) - z_t

    def dgap(t):
        th = th0 + w * t
        sg = 1.0 if math.sin(th) >= 0 else -1.0
        return vz - g0 * t + hc * w * math.sin(th) - sg * R * w * math.cos(th)
    t = T_guess
    for _ in range(30):
        dg = dgap(t)
        if abs(dg) < 1e-9:
            return None
        step = gap(t) / dg
        t -= step
        if abs(step) < 1e-13:
            break
    if not (0.0 < t < 5.0) or abs(gap(t)) > 1e-9:
        return None
    th = th0 + w * t
    s_c = s0 + vs * t
    s = 1.0 if math.sin(th) >= 0 else -1.0
    return t, th, s_c - hc * math.sin(th) + s * R * math.cos(th), vz - g0 * t


def landing_ok(s0, z0, th0, w, vs, vz, z_t, dist, params, opts, T_guess, flips,
                half_size_m):
    """Exact landing check of an in-plane release: (ok, model margin). dist:
    horizontal distance release COM -> target centre along d (m)."""
    imp = planar_impact(s0, z0, th0, w, vs, vz, z_t, params, T_guess)
    if imp is None:
        return False, -1.0
    t, th, s_e, vzT = imp
    sg = flip_sense_sign(opts)
    a = th - sg * TWO_PI * flips
    if abs(abs(w) * t - TWO_PI * flips) > math.radians(60.0):
        return False, -1.0
    out = landing_model.calibrated_outcome(a, vs, vzT, w, params, opts['mu'])
    settle = s_e + landing_model.CALIBRATION['settle_offset_m']
    pos_ok = abs(settle - dist) <= half_size_m - params.base_radius_m - opts['position_margin_m']
    # the model's window edges are within ~1.5 deg of the simulator's: demand
    # the landing stays stable that far on both sides
    dm = opts['angle_margin_rad']
    robust = dm <= 0 or all(landing_model.calibrated_outcome(a + sgn * dm, vs, vzT, w, params,
                                                             opts['mu']).stands
                            for sgn in (-1.0, 1.0))
    return bool(out.stands and pos_ok and robust), out.margin


def release_tolerances(q, params, opts, z_t, flips, half_size_m, win):
    """Largest release-time error (s) and release-speed error (m/s) for which
    the exact flight + calibrated landing still stand on the target. A
    release-time error dt is modelled as the arm carrying the bottle dt
    longer (or shorter) with its release velocity and pitch rate."""
    T, z0, th0, w, vs, vz, dist = (q[k] for k in ('T', 'z0', 'th0', 'w', 'vs', 'vz', 'dist'))
    Lg = opts['p_GB_z_m'] - params.com_z_m
    dm = opts['angle_margin_rad']
    sg = flip_sense_sign(opts)
    pos_half = half_size_m - params.base_radius_m - opts['position_margin_m']
    settle_off = landing_model.CALIBRATION['settle_offset_m']

    def state_dt(dt):
        vt_s = vs + w * Lg * math.cos(th0)
        vt_z = vz - w * Lg * math.sin(th0)
        th = th0 + w * dt
        tcp_s = Lg * math.sin(th0) + vt_s * dt
        tcp_z = z0 + Lg * math.cos(th0) + vt_z * dt
        return tcp_s - Lg * math.sin(th), tcp_z - Lg * math.cos(th), th, w, vs, vz, T - dt

    def state_dv(dv):
        k = (math.hypot(vs, vz) + dv) / math.hypot(vs, vz)
        return 0.0, z0, th0, w, vs * k, vz * k, T

    def ok_state(st):
        return landing_ok(*st[:6], z_t, dist, params, opts, st[6], flips, half_size_m)[0]

    def slack(st):
        """Smallest normalised distance to a window edge or the platform edge."""
        s0, zz0, th, ww, vvs, vvz, tg = st
        imp = planar_impact(s0, zz0, th, ww, vvs, vvz, z_t, params, tg)
        if imp is None:
            return -1.0
        t, thT, s_e, _ = imp
        a = thT - sg * TWO_PI * flips
        sa = min(a - (win[0] + dm), (win[1] - dm) - a) / max(0.5 * (win[1] - win[0]) - dm, 1e-3)
        sp = (pos_half - abs(s_e + settle_off - dist)) / max(pos_half, 1e-3)
        return min(sa, sp)

    def fast_edge(state_fun, sign, step, limit):
        """Bracket and bisect the (cheap, flight-only) slack for the edge, then
        verify with the full landing check."""
        if win is None or slack(state_fun(0.0)) <= 0:
            return None
        lo, hi = 0.0, step
        while slack(state_fun(sign * hi)) > 0:
            lo, hi = hi, 2 * hi
            if hi > limit:
                return None
        for _ in range(12):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if slack(state_fun(sign * mid)) > 0 else (lo, mid)
        d = 0.97 * lo
        return d if ok_state(state_fun(sign * d)) else None

    def bisect_edge(state_fun, sign, step, limit, n_bisect=7):
        if not ok_state(state_fun(0.0)):
            return 0.0
        lo, hi = 0.0, step
        while ok_state(state_fun(sign * hi)):
            lo, hi = hi, hi * 2
            if hi > limit:
                return lo
        for _ in range(n_bisect):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if ok_state(state_fun(sign * mid)) else (lo, mid)
        return lo

    def tol(state_fun, step, limit):
        vals = []
        for sign in (1.0, -1.0):
            d = fast_edge(state_fun, sign, step, limit)
            vals.append(d if d is not None else bisect_edge(state_fun, sign, step, limit))
        return min(vals)
    return tol(state_dt, 0.004, 0.3), tol(state_dv, 0.02, 2.0)


def plan_release(scenario, p_W_target: np.ndarray, flips: int = 1,
                 options: dict | None = None) -> ReleaseState:
    """Plan the release state for a throw to the target platform.

    scenario: bottleflip_sim Scenario (bottle, profile limits). p_W_target:
    target platform top centre (world, m, (3,)). flips: full flips in flight
    (>= 1). options: overrides of DEFAULT_OPTIONS (see `release_options`),
    e.g. {'tcp_z_m': (0.3, 0.6), 'lateral_offset_m': (0.3, 0.45),
    'flip_sense': 'forward'}, plus 'target_half_size_m' (default: half the
    scenario's target platform width). The arm-aware variant (the arm's
    joint velocity limits enforced at the release; ~0.1-0.5 s instead of
    ~5 ms) is `arm_nlp.plan_release_arm`; `bottleflip_planner.release.plan`
    chooses between them.

    Returns a ReleaseState in world: X_WB, w_WB (rad/s), v_WBcm (m/s), p_WBcm;
    flight_time (s); impact_angle (rad, + = over-rotated past upright in the
    flip sense: for the default backflip the planned landing is UNDER-rotated,
    impact_angle < 0, leading edge first); landing_point = settled bottle-frame
    origin; release_time_tolerance (s) and velocity_tolerance (m/s) measured
    by perturbing the exact flight + landing model. meta: solve_time_s,
    ipopt_time_s, window (lo, hi) of the tilt towards the target (rad),
    X_WG (4x4 TCP pose), p_WG, v_WG (TCP linear velocity), w_WG,
    lateral_offset_m, flip_sense, throw_direction_W.
    Raises ReleaseInfeasible('too close' | 'too far' | 'behind the robot' |
    'infeasible: ...')."""
    t_start = time.perf_counter()
    opts = release_options(scenario, options)
    sg = flip_sense_sign(opts)
    p_t = np.asarray(p_W_target, float).reshape(3)
    flips = int(flips)
    if flips < 1:
        raise ReleaseInfeasible(f'infeasible: flips must be >= 1, got {flips}')
    psi = math.atan2(p_t[1], p_t[0])
    rho_t = math.hypot(p_t[0], p_t[1])
    try:
        check_target(p_t, opts['target_limits'])
    except TargetError as e:
        raise ReleaseInfeasible(str(e)) from None
    entry, params = solver_for(scenario, opts)
    half = float(opts.get('target_half_size_m',
                          0.5 * min(scenario.target_platform.size_xyz[:2])))
    settle = landing_model.CALIBRATION['settle_offset_m']
    wkey = (flips, round(p_t[2], 2))
    guesses = []
    if wkey in entry['warm']:
        guesses.append(entry['warm'][wkey])
    lam_warm = entry.setdefault('lam', {}).get(wkey)
    lat = opts['lateral_offset_m']
    guesses += [_initial_guess(rho_t, p_t[2], flips, opts, lateral=e)
                for e in (lat[1], lat[0], 0.5 * (lat[0] + lat[1]))]
    # window-fit error at the last solution for this height: usually the same
    bias = entry.setdefault('bias', {}).get(wkey, 0.0)
    xv, ok, st, win = None, False, {}, None
    t_ipopt = 0.0
    for i, x0 in enumerate(guesses):
        t0 = time.perf_counter()
        res, ok, st = _solve(entry, [rho_t, p_t[2], flips, bias, settle], x0,
                             lam_warm if (i == 0 and wkey in entry['warm']) else None)
        t_ipopt += time.perf_counter() - t0
        if ok:
            break
    for _ in range(3):     # outer loop: correct the window-fit error at the solution
        if not ok:
            break
        xv = np.asarray(res['x']).ravel()
        q = unpack_solution(xv, rho_t)
        a = q['th0'] + q['w'] * q['T'] - sg * TWO_PI * flips
        vzT = q['vz'] - params.gravity_m_s2 * q['T']
        win = landing_model.stable_window_near(a, q['vs'], vzT, q['w'], params, opts['mu'])
        if win is None:   # planned angle outside the window: full scan
            win = landing_model.stable_window(q['vs'], vzT, q['w'], params, opts['mu'],
                                              lo_rad=-0.2, hi_rad=0.9,
                                              step_rad=math.radians(0.5))
        if win is None:
            break
        err = win[2] - a
        if abs(err) < math.radians(1.0):
            break
        bias += err
        t0 = time.perf_counter()
        res, ok, st = _solve(entry, [rho_t, p_t[2], flips, bias, settle], list(xv))
        t_ipopt += time.perf_counter() - t0
    if xv is None or not ok:
        raise ReleaseInfeasible(_diagnose(rho_t, p_t[2], flips, opts, entry,
                                          st.get('return_status', '?')))
    entry['warm'][wkey] = list(xv)
    entry['bias'][wkey] = bias
    entry['lam'][wkey] = (np.asarray(res['lam_x']).ravel(), np.asarray(res['lam_g']).ravel())
    q = unpack_solution(xv, rho_t)
    rs = to_release_state(q, psi, params, rho_t, p_t[2], flips, sg)
    ok_land, margin = landing_ok(0.0, q['z0'], q['th0'], q['w'], q['vs'], q['vz'], p_t[2],
                                  q['dist'], params, opts, q['T'], flips, half)
    if not ok_land:
        raise ReleaseInfeasible('infeasible: the exact landing check rejects the optimum '
                                f'(margin {margin:.2f})')
    t_tol, v_tol = release_tolerances(q, params, opts, p_t[2], flips, half, win)
    rs.release_time_tolerance = t_tol
    rs.velocity_tolerance = v_tol
    X_WG = X_WG_from_X_WB(rs.X_WB, opts['p_GB_z_m'])
    v_WG = rs.v_WBcm + np.cross(rs.w_WB, X_WG[:3, 3] - rs.p_WBcm)
    rs.meta.update(solve_time_s=time.perf_counter() - t_start, ipopt_time_s=t_ipopt,
                   window=win[:2] if win else None, landing_margin=margin, X_WG=X_WG,
                   p_WG=X_WG[:3, 3].copy(), v_WG=v_WG, w_WG=rs.w_WB.copy(), azimuth=psi,
                   lateral_offset_m=q['e'], flip_sense=opts['flip_sense'],
                   throw_direction_W=np.cross(rs.X_WB[:3, 1], [0.0, 0.0, 1.0]),
                   ipopt_iterations=st.get('iter_count'), first_edge='leading')
    return rs


def X_WG_from_X_WB(X_WB: np.ndarray, p_GB_z: float = 0.18, tilt_rad: float = 0.0) -> np.ndarray:
    """X_WG (4x4) from X_WB for the cap grasp with the TCP at z_B = p_GB_z m on
    the bottle axis, the gripper tilted by tilt_rad about the pad normal x_G
    (bottleflip_planner.grasp.grasp_family; 0: the top-down grasp X_GB = (R_GB =
    diag(1, -1, -1), p_GB = (0, 0, p_GB_z))): X_WG = X_WB X_GB^-1."""
    c, s = math.cos(tilt_rad), math.sin(tilt_rad)
    R_GB = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]) @ np.diag([1.0, -1.0, -1.0])
    X_BG = np.eye(4)
    X_BG[:3, :3] = R_GB.T
    X_BG[:3, 3] = np.array([0.0, 0.0, p_GB_z])
    return X_WB @ X_BG


def _diagnose(rho_t, z_t, flips, opts, entry, status):
    """Why no release exists: compare with the reachable range at this height."""
    rng = reachable_range(entry, z_t, flips, opts)
    if rng is None:
        return (f'infeasible: no release reaches any target at height {z_t:.2f} m with '
                f'{flips} flip(s) within the limits (|w| <= {opts["w_max_rad_s"]} rad/s, '
                f'speed <= {opts["v_cm_max_m_s"]} m/s, TCP z {opts["tcp_z_m"]}; IPOPT: {status})')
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
    `flips`, found by scanning and bisecting the release NLP's feasibility. Cached."""
    key = (id(entry['solver']), round(z_t, 3), flips)
    if key in _RANGES:
        return _RANGES[key]
    settle = landing_model.CALIBRATION['settle_offset_m']
    lat = opts['lateral_offset_m']

    def feasible(r):
        for e in (lat[1], lat[0], 0.5 * (lat[0] + lat[1])):
            _, ok, _ = _solve(entry, [r, z_t, flips, 0.0, settle],
                              _initial_guess(r, z_t, flips, opts, lateral=e))
            if ok:
                return True
        return False
    lim = opts['target_limits']
    grid = np.arange(lim.min_distance_m, lim.max_distance_m + 0.01, 0.1)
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
    height z_t (m) for the active profile and options; None if none."""
    opts = release_options(scenario, options)
    entry, _ = solver_for(scenario, opts)
    return reachable_range(entry, z_t, flips, opts)


def main(argv=None):
    """Command line: python -m bottleflip_planner.release X Y Z [flips] [profile]."""
    import sys
    from bottleflip_core.scenario import load_scenario
    args = sys.argv[1:] if argv is None else argv
    if len(args) < 3:
        print('usage: python -m bottleflip_planner.release X Y Z [flips] [profile]')
        return 2
    sc = load_scenario()
    if len(args) > 4:
        sc = sc.with_profile(args[4])
    try:
        rs = plan_release(sc, np.array([float(v) for v in args[:3]]),
                          int(args[3]) if len(args) > 3 else 1)
    except ReleaseInfeasible as e:
        print(f'infeasible: {e.reason}')
        return 1
    np.set_printoptions(precision=4, suppress=True)
    print(f'flight_time {rs.flight_time:.3f} s, impact_angle {math.degrees(rs.impact_angle):.1f} '
          f'deg, tolerances {rs.release_time_tolerance*1e3:.1f} ms / '
          f'{rs.velocity_tolerance:.3f} m/s, solve {rs.meta["solve_time_s"]*1e3:.1f} ms')
    print('X_WB\n', rs.X_WB, '\nw_WB', rs.w_WB, '\nv_WBcm', rs.v_WBcm,
          '\np_WG', rs.meta['p_WG'], '\nv_WG', rs.meta['v_WG'])
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
