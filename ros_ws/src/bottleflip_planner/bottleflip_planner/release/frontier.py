"""The physical frontier of one-flip throws: an optimistic bound, computed
independently of the planner's release NLPs, on whether ANY one-flip release
state the arm can hold reaches a target.

No ROS import. For a target (distance D from the base axis, platform height
z_t, azimuth) and a robot profile it minimises r = max_i |qd_i| / qd_max_i over
every arm configuration q (URDF position limits, no margin), joint velocity
qd, flight time T and landing angle a, subject only to

* kinematics: TCP pose and twist from q, qd (Pinocchio model of
  bottleflip_core.robot_model, CasADi forward kinematics);
* grasp: 'cap' = the top-down cap grasp (bottle axis z_B = -z_G, TCP on the
  axis 0.15 m from the COM, flip axis along +-y_G, either bottle yaw) or
  'free' = held at the cap with any orientation (z_B anywhere in the flip
  plane, the tilt th0 a variable);
* a planar backflip: the gripper turns about the horizontal flip axis
  y = z x d only (d: horizontal unit from the released COM towards the
  target), the COM moves in the vertical plane of d; the bottle flies with
  the arm's state plus the release residual (planner.yaml, measured release
  physics; zero by option);
* the flight of bottleflip_planner.release.flight / the planner's landing
  geometry: rim edge on the platform plane at T while falling,
  a = th0 + w T + 2 pi (w < 0), total rotation |w| T within 360 +- 60 deg
  (DESIGN.md's success bound), a within the union of the calibrated landing
  model's stable window (landing.stable_window) for the landing state
  (vx, vz, w), tabulated on a grid and interpolated linearly, widened by
  WINDOW_SLACK_RAD (`window_interpolants`), settled base centre within the
  platform footprint along d (|error| <= half width - base radius);
* r <= 1 for "possible" (r is reported also above 1: how much more than the
  limits a throw needs).

Everything else is relaxed: accelerations, torques, the swing that must
reach the state, grasp friction, collisions, the planner's margins. The
search over q is multi-start local (IPOPT from random and library
configurations, continued along distance): a missed configuration can only
make the reported minimum too high. The problem is invariant under a turn of
the whole scene about the base z axis (joint 1) and under the mirror y -> -y
(joints 1, 3, 5, 7 negated); with joint 1's symmetric +-170 deg limits every
solution at azimuth 0 gives one at every azimuth in [-170, 170] deg
(`rotate_solution`), so the bound is computed at azimuth 0 and holds at
every azimuth of the planner's +-90 deg box.

Frames: W world (robot base, z up); G gripper TCP; B bottle. Units SI.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from bottleflip_core import robot_model as rm
from bottleflip_planner.kinematics import CasadiKinematics
from bottleflip_planner.release import landing
from bottleflip_planner.release.flight import BottleParams
# the throw-seed configurations of the planner's reach search (joint-space
# start points only; the search itself is this module's)
from bottleflip_planner.release.reach import THROW_SEED_LIBRARY

GRASPS = ('cap', 'free')


@dataclass(frozen=True)
class SiteGrasp:
    """A grasp of the bottle's `kind` cylinder ('cap' or 'body') with the TCP at
    tcp_height_m on the bottle axis and the gripper's tilt about the pad normal
    anywhere in [tilt_lo_rad, tilt_hi_rad] (bottleflip_planner.grasp.grasp_family:
    the flip about y_B, the axis the pads hold by pressure)."""

    kind: str
    tcp_height_m: float
    tilt_lo_rad: float
    tilt_hi_rad: float

    @property
    def name(self) -> str:
        return (f"{self.kind}@{self.tcp_height_m * 1000:.0f}mm"
                f"[{math.degrees(self.tilt_lo_rad):.0f},{math.degrees(self.tilt_hi_rad):.0f}]deg")


def site_grasps(scenario) -> list:
    """The grasp sites the bound tries for 'any supported grasp': the planner's
    top-down cap grasp with the tilts its fingers allow at z_B 0.18 m, the cap
    held 5 mm higher (the fingers clear the neck at any tilt up to the range
    grasp_family finds), and the body at three heights. Each with the tilt
    range `grasp_family.tilt_range` finds for it."""
    from bottleflip_planner.grasp import grasp_family as GF
    b = scenario.bottle
    out = []
    for kind, h, nominal in (('cap', P_GB_Z_M, 0.0), ('cap', P_GB_Z_M + 0.005, 0.0),
                             ('body', 0.05, math.pi / 2), ('body', 0.09, math.pi / 2),
                             ('body', 0.13, math.pi / 2)):
        rng = GF.tilt_range(b, kind, h, nominal)
        if rng is not None:
            out.append(SiteGrasp(kind, h, rng[0], rng[1]))
    return out
TWO_PI = 2.0 * math.pi
FLIP_TOLERANCE_RAD = math.radians(60.0)      # DESIGN.md: 360 +- 60 deg per flip
P_GB_Z_M = 0.18                               # TCP on the bottle axis at the cap grasp
MIRROR = np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0])


# Landing-state grid of the stable-window table (vx m/s, vz m/s at impact, w rad/s)
WINDOW_GRID = (np.arange(0.0, 4.41, 0.4), np.arange(-9.0, -0.99, 0.5), np.arange(-14.0, -1.99, 1.5))
WINDOW_SLACK_RAD = math.radians(1.5)
NO_WINDOW = (1.5, -0.5)          # (lo, hi) rad where nothing stands: an empty window


@functools.lru_cache(maxsize=8)
def window_table(mass_kg, inertia, com_z_m, base_radius_m, gravity, mu) -> dict:
    """The calibrated landing model's backflip stable window
    (landing.stable_window, 0.5 deg steps) on WINDOW_GRID: dict(lo, hi)
    arrays (rad) of shape (len vx, len vz, len w); NO_WINDOW where no
    impact angle stands."""
    params = BottleParams(mass_kg, inertia, com_z_m, base_radius_m, 0.19, gravity)
    gx, gz, gw = WINDOW_GRID
    lo = np.empty((len(gx), len(gz), len(gw)))
    hi = np.empty_like(lo)
    for i, vx in enumerate(gx):
        for j, vz in enumerate(gz):
            for k, w in enumerate(gw):
                win = landing.stable_window(vx, vz, w, params, mu, lo_rad=-0.35, hi_rad=1.2,
                                            step_rad=math.radians(0.5))
                lo[i, j, k], hi[i, j, k] = (win[0], win[1]) if win is not None else NO_WINDOW
    return {'lo': lo, 'hi': hi}


def window_for(scenario) -> dict:
    """window_table for the scenario's bottle and platform friction."""
    b = scenario.bottle
    return window_table(b.mass_kg, tuple(b.inertia_com_kg_m2), b.com_z_m, b.body_radius_m,
                        scenario.sim.gravity_m_s2, b.friction)


def window_interpolants(scenario):
    """CasADi linear interpolants (lo, hi) of window_for over WINDOW_GRID,
    widened by WINDOW_SLACK_RAD (optimistic between grid points)."""
    tab = window_for(scenario)
    # CasADi wants the first grid axis fastest: Fortran order
    return _interpolants(tab, -WINDOW_SLACK_RAD)


def _interpolants(tab, inset_rad):
    grid = [list(g) for g in WINDOW_GRID]
    lo = ca.interpolant('win_lo', 'linear', grid, (tab['lo'] + inset_rad).ravel(order='F'))
    hi = ca.interpolant('win_hi', 'linear', grid, (tab['hi'] - inset_rad).ravel(order='F'))
    return lo, hi


def exact_window(scenario, vx, vz, w):
    """(lo, hi) rad of the calibrated model's stable window for one landing
    state (None: nothing stands); the check of a bound's optimum."""
    params = BottleParams.from_scenario(scenario)
    win = landing.stable_window(vx, vz, w, params, scenario.bottle.friction, lo_rad=-0.35, hi_rad=1.2,
                                step_rad=math.radians(0.5))
    return None if win is None else (win[0], win[1])


@dataclass
class BoundResult:
    """Least joint-velocity ratio r of any one-flip release to the target
    (inf: no release found at all); possible = r <= 1. q (rad), qd (rad/s),
    T (s), a (rad, landing angle), th0 (rad, release tilt) of the best."""

    ratio: float
    possible: bool
    q: np.ndarray | None = None
    qd: np.ndarray | None = None
    T: float = math.nan
    a: float = math.nan
    th0: float = math.nan
    info: dict = field(default_factory=dict)


def _flight_expressions(p_G, R_G, lin, ang, phi, th0_free, grasp, residual, params, p_t):
    """Symbolic release quantities (CasADi) for throw direction angle phi."""
    d = ca.vertcat(ca.cos(phi), ca.sin(phi), 0)
    ez = ca.DM([0, 0, 1])
    yb = ca.vertcat(-ca.sin(phi), ca.cos(phi), 0)           # flip axis z x d
    Lg = P_GB_Z_M - params.com_z_m
    if grasp == 'cap':
        zb = -R_G[:, 2]
    elif isinstance(grasp, SiteGrasp):
        # th0_free is the tilt beta about x_G: z_B = R_G R_x(beta) (-e_z)
        Lg = grasp.tcp_height_m - params.com_z_m
        zb = ca.sin(th0_free) * R_G[:, 1] - ca.cos(th0_free) * R_G[:, 2]
    else:
        zb = ca.sin(th0_free) * d + ca.cos(th0_free) * ez
    p_cm = p_G - Lg * zb
    v_arm = lin + ca.cross(ang, p_cm - p_G)
    w = ca.dot(ang, yb)
    # the bottle flies with the held state plus the release residual (throw frame)
    vs = ca.dot(v_arm, d) + residual[0]
    vz = v_arm[2] + residual[1]
    wf = w + residual[2]
    th0 = ca.atan2(ca.dot(zb, d), zb[2])
    h = ca.vertcat(p_t[0] - p_cm[0], p_t[1] - p_cm[1])
    dist = h[0] * d[0] + h[1] * d[1]
    cross = h[0] * d[1] - h[1] * d[0]
    return dict(d=d, yb=yb, zb=zb, p_cm=p_cm, v_arm=v_arm, w=wf, vs=vs, vz=vz, th0=th0,
                dist=dist, cross=cross)


_SOLVERS: dict = {}


# The water's flight table (fill given): |w| at release (rad/s) x flight time (s)
WATER_GRID = (np.arange(2.0, 14.01, 0.25), 0.025, 100)      # w values; T step and count (T 0..2.5 s)
# the exact water flight at the optimum's own (w, T) must give the flip within the bound to this
WATER_CHECK_TOL_RAD = math.radians(0.3)
# Margins.window_inset_rad of the flip-only bound: the stable window so widened that any impact
# angle passes (the landing of a bottle whose water sits at the shoulder is not modelled; leaving
# the window out can only make the bound more optimistic)
NO_WINDOW_INSET_RAD = -10.0


def water_scenario(scenario, fill: float):
    """The scenario with its bottle's water sliding at fill fraction `fill`."""
    return scenario.with_overrides({'bottle': {'water': {'model': 'slosh', 'fill_fraction': float(fill)}}})


@functools.lru_cache(maxsize=16)
def _water_table_cached(scenario_key, fill, split):
    ws, t_step, n = WATER_GRID
    flip = np.zeros((len(ws), n + 1))
    com = np.full((len(ws), n + 1), split.com_total_z)
    wend = np.ones((len(ws), n + 1))
    from bottleflip_core.sloshing_water import planar_flight_series
    for i, w in enumerate(ws):
        for j, fl in enumerate(planar_flight_series(split, w, t_step, n), start=1):
            flip[i, j], com[i, j], wend[i, j] = fl.rotation_rad, fl.com_z_m, fl.omega_rad_s / w
    return {'w': ws, 'T': t_step * np.arange(n + 1), 'flip': flip, 'com_z': com, 'omega_scale': wend}


def water_table(scenario, fill: float) -> dict | None:
    """The sliding water's free flight (bottleflip_core.sloshing_water.planar_flight,
    the water settled low and at rest at release) tabulated on WATER_GRID:
    dict(w, T, flip rad, com_z m at T, omega_scale |w(T)|/|w0|), arrays of
    shape (len w, len T); None when the water at that fill cannot slide
    (the rigid bottle)."""
    from bottleflip_planner.release.water_flight import water_split
    split = water_split(water_scenario(scenario, fill))
    if split is None:
        return None
    return _water_table_cached(scenario.bottle.key(), round(float(fill), 6), split)


def _water_interpolants(tab):
    grid = [list(tab['w']), list(tab['T'])]
    return tuple(ca.interpolant(f'water_{k}', 'linear', grid, tab[k].ravel(order='F'))
                 for k in ('flip', 'com_z', 'omega_scale'))


def _solver(scenario, key):
    if key in _SOLVERS:
        return _SOLVERS[key]
    grasp, residual, platform_half = key[1], key[3], key[6]
    flip_tol, window_inset, fill = key[7], key[8], key[9]
    params = BottleParams.from_scenario(scenario)
    model = rm.pinocchio_model(scenario)
    kin = CasadiKinematics(model)
    q = ca.SX.sym('q', 7)
    qd = ca.SX.sym('qd', 7)
    T, a, r, phi, th0f = (ca.SX.sym(n) for n in ('T', 'a', 'r', 'phi', 'th0f'))
    D, z_t = ca.SX.sym('D'), ca.SX.sym('z_t')
    p_t = ca.vertcat(D, 0, z_t)
    R_G, p_G = kin.frame_pose(rm.TCP_FRAME)(q)
    lin, ang = kin.frame_velocity(rm.TCP_FRAME)(q, qd)
    e = _flight_expressions(p_G, R_G, lin, ang, phi, th0f, grasp, residual, params, p_t)
    R, hc, g0 = params.base_radius_m, params.com_z_m, params.gravity_m_s2
    tab = None if fill is None else water_table(scenario, fill)
    if tab is None:
        flip, k_w = -e['w'] * T, 1.0              # rigid: the flip |w| T (w < 0: a backflip)
    else:
        # the water's flip, COM height and spin at impact from the tabulated flight
        f_flip, f_com, f_kw = _water_interpolants(tab)
        wT = ca.vertcat(ca.fmin(ca.fmax(-e['w'], tab['w'][0]), tab['w'][-1]), ca.fmin(T, tab['T'][-1]))
        flip, hc, k_w = f_flip(wT), f_com(wT), f_kw(wT)
    s_e = e['vs'] * T - hc * ca.sin(a) + R * ca.cos(a)
    z_e = e['p_cm'][2] + e['vz'] * T - 0.5 * g0 * T * T - hc * ca.cos(a) - R * ca.sin(a)
    settle = landing.CALIBRATION['settle_offset_m']
    vmax = np.asarray(scenario.velocity_limits, float)
    g, lbg, ubg = [], [], []

    def add(expr, lb, ub):
        g.append(expr)
        lbg.append(lb)
        ubg.append(ub)
    add(e['cross'], 0.0, 0.0)                                  # the target on the throw line
    add(e['dist'], 0.05, ca.inf)                               # ... ahead of the release
    add(ca.dot(ang, e['d']), 0.0, 0.0)                        # turning about the flip axis only
    add(ang[2], 0.0, 0.0)
    add(ca.dot(e['v_arm'], e['yb']), 0.0, 0.0)                # COM in the flip plane
    if grasp == 'cap':
        add(ca.dot(R_G[:, 1], e['d']), 0.0, 0.0)              # flip axis along +-y_G
        add(R_G[2, 1], 0.0, 0.0)
    elif isinstance(grasp, SiteGrasp):
        f_W = ca.cos(th0f) * R_G[:, 1] + ca.sin(th0f) * R_G[:, 2]   # y_B: the pads' flip axis
        add(ca.dot(f_W, e['d']), 0.0, 0.0)
        add(f_W[2], 0.0, 0.0)
    add(a - (e['th0'] - flip + TWO_PI), 0.0, 0.0)             # one backflip
    add(flip, TWO_PI - flip_tol, TWO_PI + flip_tol)
    add(z_e - z_t, 0.0, 0.0)                                   # rim on the platform plane
    add(e['vz'] - g0 * T, -ca.inf, 0.0)                        # ... while falling
    add(s_e + settle - e['dist'], -platform_half, platform_half)
    vx_l = ca.fmin(ca.fmax(e['vs'], WINDOW_GRID[0][0]), WINDOW_GRID[0][-1])
    vz_l = ca.fmin(ca.fmax(e['vz'] - g0 * T, WINDOW_GRID[1][0]), WINDOW_GRID[1][-1])
    w_l = ca.fmin(ca.fmax(k_w * e['w'], WINDOW_GRID[2][0]), WINDOW_GRID[2][-1])
    f_lo, f_hi = _interpolants(window_for(scenario), window_inset)
    feat = ca.vertcat(vx_l, vz_l, w_l)
    add(a - f_lo(feat), 0.0, ca.inf)                           # inside the stable window
    add(f_hi(feat) - a, 0.0, ca.inf)
    for i in range(7):
        add(qd[i] / vmax[i] - r, -ca.inf, 0.0)
        add(qd[i] / vmax[i] + r, 0.0, ca.inf)
    x = ca.vertcat(q, qd, T, a, r, phi, th0f)
    f = r + 1e-4 * ca.sumsqr(qd / vmax) / 7.0
    nlp = {'x': x, 'p': ca.vertcat(D, z_t), 'f': f, 'g': ca.vertcat(*g)}
    solver = ca.nlpsol('frontier_' + (grasp if isinstance(grasp, str) else grasp.kind), 'ipopt', nlp,
                       {'ipopt.print_level': 0, 'print_time': False, 'ipopt.sb': 'yes',
                        'ipopt.tol': 1e-8, 'ipopt.max_iter': 300})
    th_lo, th_hi = (0.0, 0.0) if grasp == 'cap' else (-math.pi / 2 - 0.5, math.pi / 2 + 0.5)
    if isinstance(grasp, SiteGrasp):
        th_lo, th_hi = grasp.tilt_lo_rad, grasp.tilt_hi_rad
    lbx = np.concatenate([model.lowerPositionLimit, -3 * vmax, [0.15, -0.4, 0.0, -1.2, th_lo]])
    ubx = np.concatenate([model.upperPositionLimit, 3 * vmax, [2.5, 1.2, 3.0, 1.2, th_hi]])
    _SOLVERS[key] = (solver, lbx, ubx, np.array(lbg, float), np.array(ubg, float), model)
    return _SOLVERS[key]


@dataclass(frozen=True)
class Margins:
    """Tighter demands than the physics' for a bound with the planner's margins
    (None: the physical bound's own): the flip |w| T within 360 +- flip_tolerance
    deg, the landing angle at least window_inset inside the exact stable window
    (the physical bound: -WINDOW_SLACK_RAD, i.e. widened), the settled base centre
    within position_half_m of the target along d (physical: the platform half
    width less the base radius)."""

    flip_tolerance_rad: float = FLIP_TOLERANCE_RAD
    window_inset_rad: float = -WINDOW_SLACK_RAD
    position_half_m: float | None = None


def _key(scenario, grasp, residual, margins=None, fill=None):
    b = scenario.bottle
    m = margins or Margins()
    half = 0.5 * min(scenario.target_platform.size_xyz[:2]) - b.body_radius_m
    if m.position_half_m is not None:
        half = min(half, float(m.position_half_m))
    return (scenario.robot.key(), grasp, scenario.bottle.key(), tuple(float(v) for v in residual),
            scenario.sim.gravity_m_s2, (b.mass_kg, tuple(b.inertia_com_kg_m2), b.com_z_m, b.body_radius_m),
            half, float(m.flip_tolerance_rad), float(m.window_inset_rad),
            None if fill is None else round(float(fill), 6))


def default_residual():
    """The release residual of the packaged planner.yaml (along, up, flip) in
    m/s, m/s, rad/s: how the simulated bottle leaves the pads."""
    from bottleflip_planner.planner_config import default_planner_config
    return tuple(float(v) for v in default_planner_config().release_residual.as_vector())


def seeds(scenario, n_random: int, rng) -> list:
    """Start configurations: the reach library (and mirrors) turned to
    azimuth 0 and n_random uniform ones inside the position limits."""
    model = rm.pinocchio_model(scenario)
    out = []
    for qs in THROW_SEED_LIBRARY:
        out.append(np.array(qs, float))
        out.append(np.array(qs, float) * MIRROR)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    out.extend(rng.uniform(0.9 * lo, 0.9 * hi) for _ in range(n_random))
    return out


def min_velocity_ratio(scenario, distance_m: float, height_m: float, grasp: str = 'cap',
                       residual=None, n_random: int = 12, warm: list | None = None,
                       seed: int = 0, margins: Margins | None = None, fill: float | None = None) -> BoundResult:
    """The least joint-velocity ratio of any one-backflip release landing a
    target at distance_m (from the base axis, azimuth 0: the bound is azimuth
    independent, see the module docstring) on a platform top at height_m, with
    grasp 'cap' or 'free'. residual: (along m/s, up m/s, flip rad/s) added to
    the held state (None: planner.yaml's). warm: extra start points (full
    decision vectors, e.g. a neighbour's BoundResult.info['x']). margins: a
    Margins for the bound under the planner's margins (None: the physical one).
    fill: the bottle's water slides at this fill fraction (None: rigid): the
    flip, the COM at impact and the spin the window sees come from the
    tabulated water flight (`water_table`); the optimum is then re-checked
    with the exact flight at its own (w, T) and counts as possible only if
    that flip is within the bound to WATER_CHECK_TOL_RAD (info['water'])."""
    if not isinstance(grasp, SiteGrasp) and grasp not in GRASPS:
        raise ValueError(f"grasp must be one of {GRASPS} or a SiteGrasp, got {grasp!r}")
    res = default_residual() if residual is None else tuple(float(v) for v in residual)
    key = _key(scenario, grasp, res, margins, fill)
    solver, lbx, ubx, lbg, ubg, model = _solver(scenario, key)
    vmax = np.asarray(scenario.velocity_limits, float)
    rng = np.random.default_rng(seed)
    a_mid = math.radians(20.0)
    starts = list(warm or [])
    th_starts = [0.3]
    if isinstance(grasp, SiteGrasp):
        th_starts = list(np.linspace(grasp.tilt_lo_rad, grasp.tilt_hi_rad, 3))
    for i, qs in enumerate(seeds(scenario, n_random, rng)):
        qd0 = rng.uniform(-0.7, 0.7, 7) * vmax
        starts.append(np.concatenate([qs, qd0, [0.7, a_mid, 1.0, 0.0, th_starts[i % len(th_starts)]]]))
    best, n_ok = None, 0
    for x0 in starts:
        x0 = np.clip(np.asarray(x0, float), lbx, ubx)
        sol = solver(x0=x0, p=[distance_m, height_m], lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        if not solver.stats()['success']:
            continue
        x = np.asarray(sol['x']).ravel()
        n_ok += 1
        if best is None or x[16] < best[16]:
            best = x
    if best is None:
        return BoundResult(math.inf, False, info={'starts': len(starts), 'converged': 0})
    q, qd = best[:7], best[7:14]
    ratio = float(np.max(np.abs(qd) / vmax))
    ev = evaluate(scenario, q, qd, best[14], best[15], distance_m, 0.0, height_m, grasp, res,
                  th0_free=best[18], phi=best[17], fill=fill)
    win = exact_window(scenario, ev['vs'], ev['vz'] - scenario.sim.gravity_m_s2 * best[14],
                       ev['omega_scale_T'] * ev['w'])
    # how far (rad) the optimum's landing angle lies outside the exact window (<= 0: inside)
    outside = math.inf if win is None else max(win[0] - best[15], best[15] - win[1])
    flip_tol = (margins or Margins()).flip_tolerance_rad
    flip_ok = abs(ev['flip_rad'] - TWO_PI) <= flip_tol + WATER_CHECK_TOL_RAD
    water = None if fill is None else {
        'fill': float(fill), 'slides': water_table(scenario, fill) is not None,
        'flip_deg': math.degrees(ev['flip_rad']), 'rigid_flip_deg': math.degrees(abs(ev['w']) * best[14]),
        'omega_end_rad_s': abs(ev['w']) * ev['omega_scale_T'], 'com_z_T_m': ev['com_z_T_m'], 'flip_ok': flip_ok}
    return BoundResult(ratio, ratio <= 1.0 + 1e-6 and flip_ok, q, qd, float(best[14]), float(best[15]),
                       float(ev['th0']), info={'x': best.tolist(), 'starts': len(starts),
                                               'converged': n_ok, 'residual': res,
                                               'max_violation': ev['max_violation'],
                                               'exact_window_deg': None if win is None else
                                               [math.degrees(v) for v in win],
                                               'window_excess_deg': math.degrees(outside),
                                               'vs': ev['vs'], 'vz': ev['vz'], 'w': ev['w'],
                                               'phi': float(best[17]), 'water': water})


def evaluate(scenario, q, qd, T, a, distance_m, azimuth_rad, height_m, grasp='cap', residual=(0.0, 0.0, 0.0),
             th0_free=0.0, phi=None, window=None, fill=None) -> dict:
    """The constraints of the bound evaluated in plain numpy (Pinocchio FK) for
    one candidate at a target at any azimuth: the throw direction is taken
    from the released COM to the target. Returns the flight quantities and
    'max_violation' (m, rad or 1; 0 = feasible), used by the tests to check
    that a solution turned or mirrored stays one, and that a planner's release
    is a point of the relaxation. phi: the throw direction's angle (rad, W;
    None: from the COM towards the target, iterated for 'free'). fill: the
    water slides at this fill (the exact flight, planar_flight at (w, T))."""
    import pinocchio as pin
    params = BottleParams.from_scenario(scenario)
    model = rm.pinocchio_model(scenario)
    data = model.createData()
    fid = model.getFrameId(rm.TCP_FRAME)
    q, qd = np.asarray(q, float), np.asarray(qd, float)
    pin.forwardKinematics(model, data, q, qd)
    pin.updateFramePlacements(model, data)
    X = data.oMf[fid]
    V = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    R_G, p_G, lin, ang = X.rotation, X.translation, V.linear, V.angular
    p_t = np.array([distance_m * math.cos(azimuth_rad), distance_m * math.sin(azimuth_rad), height_m])
    Lg = P_GB_Z_M - params.com_z_m
    ez = np.array([0.0, 0.0, 1.0])
    # direction from the COM to the target: for 'free' the COM depends on d (fixed point)
    zb = -R_G[:, 2]
    if isinstance(grasp, SiteGrasp):
        Lg = grasp.tcp_height_m - params.com_z_m
        zb = math.sin(th0_free) * R_G[:, 1] - math.cos(th0_free) * R_G[:, 2]
    d = np.array([math.cos(azimuth_rad), math.sin(azimuth_rad), 0.0]) if phi is None else \
        np.array([math.cos(phi), math.sin(phi), 0.0])
    for _ in range(50):
        if grasp == 'free':
            zb = math.sin(th0_free) * d + math.cos(th0_free) * ez
        p_cm = p_G - Lg * zb
        h = (p_t - p_cm)[:2]
        if phi is not None:
            break
        d_new = np.array([h[0], h[1], 0.0]) / max(np.linalg.norm(h), 1e-12)
        if np.linalg.norm(d_new - d) < 1e-13:
            break
        d = d_new
    yb = np.cross(ez, d)
    v_arm = lin + np.cross(ang, p_cm - p_G)
    vs = float(v_arm @ d) + residual[0]
    vz = float(v_arm[2]) + residual[1]
    w = float(ang @ yb) + residual[2]
    th0 = math.atan2(float(zb @ d), float(zb[2]))
    dist = float(h @ d[:2])
    R, hc, g0 = params.base_radius_m, params.com_z_m, params.gravity_m_s2
    flip, k_w = abs(w) * T, 1.0
    if fill is not None:
        from bottleflip_planner.release.water_flight import water_split, water_terms
        split = water_split(water_scenario(scenario, fill))
        if split is not None:
            wt = water_terms(split, w, T)
            flip, k_w = wt.rotation_rad, wt.omega_scale_T
            hc = wt.as_vector(hc)[1]
    s_e = vs * T - hc * math.sin(a) + R * math.cos(a)
    z_e = p_cm[2] + vz * T - 0.5 * g0 * T * T - hc * math.cos(a) - R * math.sin(a)
    half = 0.5 * min(scenario.target_platform.size_xyz[:2]) - params.base_radius_m
    win = exact_window(scenario, vs, vz - g0 * T, k_w * w) if window is None else window
    win = NO_WINDOW if win is None else win
    lo_q, hi_q = model.lowerPositionLimit, model.upperPositionLimit
    viol = {
        'throw_line': abs(float(h[0] * d[1] - h[1] * d[0])) + max(0.0, 0.05 - dist),
        'planar_w': max(abs(float(ang @ d)), abs(float(ang[2]))),
        'planar_v': abs(float(v_arm @ yb)),
        'flip_axis': _flip_axis_violation(R_G, d, grasp, th0_free),
        'landing_angle': abs(a - (th0 - math.copysign(flip, -w) + TWO_PI)),
        'flip_count': max(0.0, abs(math.copysign(flip, -w) - TWO_PI) - FLIP_TOLERANCE_RAD),
        'height': abs(z_e - height_m),
        'falling': max(0.0, vz - g0 * T),
        'distance': max(0.0, abs(s_e + landing.CALIBRATION['settle_offset_m'] - dist) - half),
        'window': max(0.0, win[0] - WINDOW_SLACK_RAD - a, a - win[1] - WINDOW_SLACK_RAD),
        'joint_limits': float(max(0.0, np.max(lo_q - q), np.max(q - hi_q))),
    }
    vmax = np.asarray(scenario.velocity_limits, float)
    return dict(vs=vs, vz=vz, w=w, th0=th0, dist=dist, p_cm=p_cm, d=d, violations=viol,
                flip_rad=math.copysign(flip, -w), omega_scale_T=k_w, com_z_T_m=hc,
                max_violation=max(viol.values()), ratio=float(np.max(np.abs(qd) / vmax)))


def _flip_axis_violation(R_G, d, grasp, tilt):
    if grasp == 'cap':
        f = R_G[:, 1]
    elif isinstance(grasp, SiteGrasp):
        f = math.cos(tilt) * R_G[:, 1] + math.sin(tilt) * R_G[:, 2]
        # the gripper turned half a turn about z_G (fingers swapped) holds tilt -beta as beta:
        # a mirrored solution (rotate_solution) carries the tilt negated
        if not any(grasp.tilt_lo_rad - 1e-6 <= t <= grasp.tilt_hi_rad + 1e-6 for t in (tilt, -tilt)):
            return math.inf
    else:
        return 0.0
    return max(abs(float(f @ d)), abs(float(f[2])))


def rotate_solution(q, qd, azimuth_rad: float, phi: float = 0.0):
    """A solution at azimuth 0 (throw direction phi, rad) turned to
    azimuth_rad: joint 1 turned by the azimuth, mirrored first (joints 1, 3,
    5, 7 and their rates negated, phi -> -phi) when that keeps joint 1 nearer
    its centre. Returns (q, qd, phi)."""
    q, qd = np.asarray(q, float), np.asarray(qd, float)
    cands = [(q.copy(), qd.copy(), phi), (q * MIRROR, qd * MIRROR, -phi)]
    out = []
    for qq, qqd, ph in cands:
        qq = qq.copy()
        qq[0] += azimuth_rad
        out.append((abs(qq[0]), qq, qqd, ph + azimuth_rad))
    out.sort(key=lambda c: c[0])
    return out[0][1], out[0][2], out[0][3]


def speed_certificate(scenario, distance_m: float, height_m: float) -> dict:
    """A closed-form certificate that no throw reaches the target: the COM
    speed any configuration can give is at most sum_i qd_max_i * rho_i
    (rho_i: an upper bound on the distance from joint i's axis to the COM,
    the sum of the link offsets after it plus the TCP-COM lever); the release
    COM is at most `reach` from the base axis and `z_max` high. The farthest
    drag-free landing at height_m from there is reach + the ballistic range
    of that speed. Returns dict(v_max_m_s, range_m, impossible)."""
    model = rm.pinocchio_model(scenario)
    params = BottleParams.from_scenario(scenario)
    fid = model.getFrameId(rm.TCP_FRAME)
    # chain offsets: joint placements after joint i and the TCP frame offset
    offs = [float(np.linalg.norm(model.jointPlacements[j].translation)) for j in range(1, model.njoints)]
    tcp = float(np.linalg.norm(model.frames[fid].placement.translation))
    lever = P_GB_Z_M - params.com_z_m
    rho = [sum(offs[i + 1:]) + tcp + lever for i in range(7)]
    vmax = np.asarray(scenario.velocity_limits, float)
    v = float(np.sum(vmax * np.asarray(rho)))
    reach = sum(offs[1:]) + tcp + lever
    z_max = offs[0] + reach
    g = params.gravity_m_s2
    h = z_max - height_m
    best = 0.0
    for th in np.linspace(0.0, math.pi / 2, 901):
        vx, vz = v * math.cos(th), v * math.sin(th)
        t = (vz + math.sqrt(vz * vz + 2 * g * max(h, 0.0))) / g
        best = max(best, vx * t)
    rng = reach + best
    return dict(v_max_m_s=v, range_m=rng, impossible=distance_m > rng)


__all__ = ['BoundResult', 'GRASPS', 'Margins', 'min_velocity_ratio', 'water_table', 'water_scenario',
           'WATER_GRID', 'WATER_CHECK_TOL_RAD', 'NO_WINDOW_INSET_RAD', 'evaluate', 'rotate_solution', 'NO_WINDOW', 'WINDOW_GRID',
           'WINDOW_SLACK_RAD', 'FLIP_TOLERANCE_RAD',
           'window_table', 'window_for', 'window_interpolants', 'exact_window', 'speed_certificate', 'default_residual', 'seeds']
