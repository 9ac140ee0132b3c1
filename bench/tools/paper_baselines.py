"""The source paper's release-state optimisations, as benchmark baselines.

No ROS import. Brand and Bradley, "Precise Robotic Throwing of an Adversarial
Object", section III.C: T = 500 forward-Euler collocation of the free flight
in (position, roll-pitch-yaw) with a free time step h, solved here with
CasADi/IPOPT.

- `plan_release_naive` (equations 1): find X, V, h with X_0 = X_initial,
  X_T = X_target (upright, pitch_T = pitch_0 + 2 pi flips), X_{t+1} = X_t + h V_t,
  h_min <= h <= h_max. The paper lists only the position update; the gravity
  update V_{t+1} = V_t + h (0, 0, -g, 0, 0, 0) is its "free-body dynamics" and
  is included (without it V would be unconstrained).
- `plan_release_rimless` (equations 2-5): the trailing-edge rimless-wheel
  landing condition, impact angle 0..pi/6 (under-rotated), theta_dot_A >= 0,
  theta_dot_C bound, cost V_0' V_0. Equations (3) as printed (2 g / l^2) are
  kept literally; note that for the default bottle (R = hc, alpha = 45 deg)
  cos(2 alpha) = 0, so (4)-(5) hold trivially.

Position in X is the bottle's COM (the point that really is ballistic), the
orientation is (roll, pitch, yaw) with yaw = target azimuth, so pitch is the
rotation about y_B = e_z x d_W (+ = forward flip), as in release.py.
X_initial: an upright bottle with the TCP at `release_tcp_rho_z` in the throw
plane (the paper fixed the release pose). Frames: W world (z up); SI units.
"""
from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np

from bottleflip_planner.release.flight import BottleParams
from bottleflip_planner.release.flight_nlp import ReleaseInfeasible
from bottleflip_core.release_state import ReleaseState

TWO_PI = 2.0 * math.pi
BASELINE_DEFAULTS = {
    'n_steps': 500,
    'flight_time_s': (0.4, 1.2),         # T h bounds -> h_min, h_max
    'release_tcp_rho_z': (0.60, 0.65),    # TCP of X_initial in the throw plane (m)
    'p_GB_z_m': 0.18,
    'impact_angle_max_rad': math.pi / 6,
}
_CACHE: dict = {}


def _build(kind: str, n: int, params: BottleParams, opts: dict):
    X = ca.MX.sym('X', 6, n + 1)
    V = ca.MX.sym('V', 6, n)
    h = ca.MX.sym('h')
    X_init = ca.MX.sym('X_init', 6)
    X_tgt = ca.MX.sym('X_tgt', 6)
    g0 = params.gravity_m_s2
    grav = ca.DM([0, 0, -g0, 0, 0, 0])
    cons, lbg, ubg = [], [], []

    def eq(e):
        cons.append(ca.vec(e))
        lbg.extend([0.0] * e.numel())
        ubg.extend([0.0] * e.numel())
    eq(X[:, 0] - X_init)
    eq(X[:, 1:] - X[:, :-1] - h * V)
    eq(V[:, 1:] - V[:, :-1] - h * ca.repmat(grav, 1, n - 1))
    f = 0
    if kind == 'naive':
        eq(X[:, n] - X_tgt)
    else:
        eq(X[0:3, n] - X_tgt[0:3])
        eq(X[3, n] - X_tgt[3])       # roll
        eq(X[5, n] - X_tgt[5])       # yaw
        # impact angle: under-rotation of the pitch, theta_imp = pitch_target - pitch_T
        th_imp = X_tgt[4] - X[4, n]
        cons.append(th_imp)
        lbg.append(0.0)
        ubg.append(opts['impact_angle_max_rad'])
        R, hc = params.base_radius_m, params.com_z_m
        ell = math.hypot(R, hc)
        alpha = math.atan2(R, hc)
        # velocity just before impact, in the throw plane (x along d, z up)
        yaw = X_tgt[5]
        v_last = V[0:3, n - 1] + h * ca.DM([0, 0, -g0])
        vx = ca.cos(yaw) * v_last[0] + ca.sin(yaw) * v_last[1]
        vz_down = -v_last[2]
        thA = alpha - th_imp
        thdA = (vx * ca.cos(thA) + vz_down * ca.sin(thA)) / ell              # (2)
        thdB = ca.sqrt(thdA ** 2 + 2 * g0 / ell ** 2 * ca.cos(thA))          # (3) as printed
        thdC = thdB * math.cos(2 * alpha)                                     # (4)
        cons += [thdA, thdC]
        lbg += [0.0, -ca.inf]
        ubg += [ca.inf, math.sqrt(2 * g0 / ell * (1 - math.cos(-alpha)))]    # (5)
        f = ca.sumsqr(V[:, 0])
    x = ca.veccat(X, V, h)
    nlp = {'x': x, 'p': ca.vertcat(X_init, X_tgt), 'f': f, 'g': ca.vertcat(*cons)}
    solver = ca.nlpsol(f'paper_{kind}', 'ipopt', nlp,
                       {'ipopt.print_level': 0, 'print_time': False, 'ipopt.sb': 'yes',
                        'ipopt.max_iter': 300})
    nx = x.numel()
    lbx = -np.inf * np.ones(nx)
    ubx = np.inf * np.ones(nx)
    lbx[-1] = opts['flight_time_s'][0] / n
    ubx[-1] = opts['flight_time_s'][1] / n
    return dict(solver=solver, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, n=n)


def _poses(scenario, p_W_target, flips, opts, params):
    p_t = np.asarray(p_W_target, float).reshape(3)
    psi = math.atan2(p_t[1], p_t[0])
    d = np.array([math.cos(psi), math.sin(psi), 0.0])
    rho_g, z_g = opts['release_tcp_rho_z']
    Lg = opts['p_GB_z_m'] - params.com_z_m
    p_cm0 = rho_g * d + np.array([0.0, 0.0, z_g - Lg])        # upright: COM below TCP
    X_init = np.concatenate([p_cm0, [0.0, 0.0, psi]])
    p_cmT = p_t + np.array([0.0, 0.0, params.com_z_m])
    X_tgt = np.concatenate([p_cmT, [0.0, TWO_PI * flips, psi]])
    return X_init, X_tgt, psi, d


def _plan(kind, scenario, p_W_target, flips=1, options=None) -> ReleaseState:
    t0 = time.perf_counter()
    opts = {**BASELINE_DEFAULTS, **(options or {})}
    params = BottleParams.from_scenario(scenario)
    n = int(opts['n_steps'])
    key = (kind, n, repr(params), repr(sorted(opts.items())))
    if key not in _CACHE:
        _CACHE[key] = _build(kind, n, params, opts)
    e = _CACHE[key]
    X_init, X_tgt, psi, d = _poses(scenario, p_W_target, flips, opts, params)
    # straight-line initial guess
    Tg = 0.5 * sum(opts['flight_time_s'])
    h = Tg / n
    s = np.linspace(0, 1, n + 1)
    Xg = X_init[:, None] + (X_tgt - X_init)[:, None] * s[None, :]
    Vg = np.tile(((X_tgt - X_init) / Tg)[:, None], (1, n))
    x0 = np.concatenate([Xg.ravel(order='F'), Vg.ravel(order='F'), [h]])
    t_build = time.perf_counter()
    res = e['solver'](x0=x0, p=np.concatenate([X_init, X_tgt]), lbx=e['lbx'], ubx=e['ubx'],
                      lbg=e['lbg'], ubg=e['ubg'])
    st = e['solver'].stats()
    if not st['success']:
        raise ReleaseInfeasible(f"infeasible: paper {kind} baseline, IPOPT {st['return_status']}")
    xv = np.asarray(res['x']).ravel()
    X = xv[:6 * (n + 1)].reshape((6, n + 1), order='F')
    V = xv[6 * (n + 1):6 * (n + 1) + 6 * n].reshape((6, n), order='F')
    h = float(xv[-1])
    # release state: COM X_0, V_0; orientation from rpy (roll, pitch, yaw)
    r, pch, y = X[3:, 0]
    Rm = _rpy(r, pch, y)
    Xw = np.eye(4)
    Xw[:3, :3] = Rm
    Xw[:3, 3] = X[:3, 0] - params.com_z_m * Rm[:, 2]
    # rpy rates -> world angular velocity: w = yd e_z + pd Rz e_y + rd Rz Ry e_x
    y_axis = _rpy(0.0, 0.0, y)[:, 1]
    x_axis = _rpy(0.0, pch, y)[:, 0]
    w = V[5, 0] * np.array([0.0, 0.0, 1.0]) + V[4, 0] * y_axis + V[3, 0] * x_axis
    T = h * n
    rs = ReleaseState(X_WB=Xw, w_WB=w, v_WBcm=V[:3, 0].copy(), p_WBcm=X[:3, 0].copy(),
                      flight_time=T, flips=int(flips),
                      impact_angle=float(X[4, n] - TWO_PI * flips),
                      landing_point=np.asarray(p_W_target, float).copy(),
                      impact_velocity=V[:3, n - 1] + h * np.array([0, 0, -params.gravity_m_s2]))
    rs.meta.update(solve_time_s=time.perf_counter() - t0,
                   ipopt_time_s=time.perf_counter() - t_build, kind=f'paper_{kind}', h=h,
                   ipopt_iterations=st.get('iter_count'))
    return rs


def _rpy(r, p, y):
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), \
        math.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def plan_release_naive(scenario, p_W_target, flips: int = 1, options: dict | None = None):
    """Paper equations (1): T=500 forward-Euler constraint satisfaction, landing
    upright at the target (world, m). Returns a ReleaseState (meta: solve_time_s)."""
    return _plan('naive', scenario, p_W_target, flips, options)


def plan_release_rimless(scenario, p_W_target, flips: int = 1, options: dict | None = None):
    """Paper equations (2)-(5): T=500 forward Euler + rimless-wheel trailing-edge
    landing (impact angle 0..pi/6 under-rotated), cost V_0'V_0. Target in
    world (m). Returns a ReleaseState (impact_angle <= 0: trailing edge first)."""
    return _plan('rimless', scenario, p_W_target, flips, options)
