"""Arm-aware release planning: the release NLP of flight_nlp.py plus the arm's
release configuration q and joint velocity qd as variables, so that the
release pose and twist are produced by the iiwa within its joint position and
velocity limits (a necessary condition for the swing; torque, grasp slip and
clearance over the whole swing remain the swing planner's job).

No ROS import. Variables x = [T, a_u, e, z0, th0, w, vs, vz, q (7), qd (7)]
(see flight_nlp.py for the first eight). Extra constraints: FK(q) = X_WG of the
release (TCP = X_WB X_BG, X_GB: p = (0, 0, 0.18), R = diag(1, -1, -1), the
bottle yaw flip B Rz(pi) allowed), TCP twist J(q) qd = (v_WG, w_WG),
|qd_i| <= velocity_fraction qd_max_i, q within the joint limits.
Solve time is tens of ms (the 14 arm variables and the FK make it larger).

Water that slides (water_flight.py): the flight stays a constant pitch rate
in the NLP, but the flip it turns is k w T, the rim geometry at impact uses
the COM height h_T and the landing window the spin s_w w, with (k, h_T, s_w)
the NLP parameters water_flight.water_terms evaluates at the last solution;
plan_release_arm re-solves until the predicted flip settles (rigid: 1, the
rest COM, 1: the rigid plan).

Frames: W world (robot base, z up); B bottle; G gripper TCP. Units SI.
"""
from __future__ import annotations

import dataclasses
import math
import time

import casadi as ca
import numpy as np

from bottleflip_planner.release import bound_seeds as BS
from bottleflip_planner.release import landing as landing_model
from bottleflip_planner.release import flight_nlp as REL
from bottleflip_planner.release import robust_aim as RA
from bottleflip_planner.release import water_flight as WF
from bottleflip_planner.release.flight import BottleParams
from bottleflip_planner.release.residual import commanded_release
from bottleflip_core.release_state import ReleaseState
from bottleflip_core.targets import TargetError, check_target

_ARM: dict = {}


def _arm_functions(scenario):
    from bottleflip_core import robot_model as rm

    from bottleflip_planner.kinematics import CasadiKinematics
    key = scenario.robot.key()
    if key not in _ARM:
        model = rm.pinocchio_model(scenario)
        kin = CasadiKinematics(model)
        _ARM[key] = (model, kin.frame_pose(rm.TCP_FRAME), kin.frame_velocity(rm.TCP_FRAME))
    return _ARM[key]


def _bottle_vector(scenario, opts, window=None) -> list:
    """The bottle's NLP parameters: COM height on its axis (m) and the stable
    window's fit (flight_nlp.window_fit: hi, then lo coefficients) of the
    bottle `window` (BottleParams: the water's at impact,
    water_flight.WaterTerms.window_params; None: the scenario's)."""
    params = BottleParams.from_scenario(scenario)
    fit = REL.window_fit(params if window is None else window, opts['mu'], REL.flip_sense_sign(opts))
    return [float(params.com_z_m), *(float(v) for v in fit['hi']), *(float(v) for v in fit['lo'])]


def _warm_key(flips: int, z_t: float, params: BottleParams) -> tuple:
    """The warm-start library of one bottle, flip count and platform height."""
    return (flips, round(z_t, 2), repr(params))


def _entry_key(scenario, params: BottleParams, opts: dict, yaw_sign: float) -> tuple:
    """The cached NLP's key: the bottle's mass and COM height are parameters of
    the NLP (_bottle_vector), so an identified bottle shares the nominal one's
    NLP and its warm-start library."""
    shape = dataclasses.replace(params, mass_kg=0.0, com_z_m=0.0)
    return (REL.options_key(opts), repr(shape), yaw_sign, scenario.profile_name)


def _build(scenario, params: BottleParams, opts: dict, fit: dict, yaw_sign: float):
    """The arm-aware release NLP for the bottle's shape (params; its COM height
    and window fit `fit` only size the parameter vector: they are parameters)."""
    model, fpose, fvel = _arm_functions(scenario)
    names = ('T', 'a_u', 'e', 'z0', 'th0', 'w', 'vs', 'vz')
    T, a_u, e, z0, th0, w, vs, vz = [ca.SX.sym(n) for n in names]
    q = ca.SX.sym('q', 7)
    qd = ca.SX.sym('qd', 7)
    x = ca.vertcat(T, a_u, e, z0, th0, w, vs, vz, q, qd)
    rho_t, z_t, flips, a_bias, settle, psi = [ca.SX.sym(n) for n in
                                              ('rho_t', 'z_t', 'flips', 'a_bias', 'settle', 'psi')]
    # release residual (residual.py): free flight minus the held state
    r_al, r_up, r_w = [ca.SX.sym(n) for n in ('r_al', 'r_up', 'r_w')]
    # the sliding water (water_flight.WaterTerms): flip scale, COM height at impact, spin scale at impact
    k_rot, hc_T, w_sc = [ca.SX.sym(n) for n in ('k_rot', 'hc_T', 'w_sc')]
    # the bottle (_bottle_vector): COM height and the stable window's fit
    hc = ca.SX.sym('hc')
    fit_hi, fit_lo = ca.SX.sym('fit_hi', len(fit['hi'])), ca.SX.sym('fit_lo', len(fit['lo']))
    p = ca.vertcat(rho_t, z_t, flips, a_bias, settle, psi, r_al, r_up, r_w, k_rot, hc_T, w_sc, hc, fit_hi, fit_lo)
    sg = REL.flip_sense_sign(opts)
    g0 = params.gravity_m_s2
    R = params.base_radius_m
    Lg = opts['p_GB_z_m'] - hc
    Dx, Dy = rho_t - a_u, -e
    dist = ca.sqrt(Dx * Dx + Dy * Dy + 1e-12)
    du, dn = Dx / dist, Dy / dist
    a = th0 + k_rot * w * T - sg * REL.TWO_PI * flips
    s_e = vs * T - hc_T * ca.sin(a) + R * ca.cos(a)
    z_e = z0 + vz * T - 0.5 * g0 * T * T - hc_T * ca.cos(a) - R * ca.sin(a)
    vzT = vz - g0 * T
    f = ca.vertcat(*REL.window_features(vs, vzT, w_sc * w))
    hi = ca.dot(fit_hi, f)
    lo = REL.softplus0(ca.dot(fit_lo, f))
    # world vectors
    u = ca.vertcat(ca.cos(psi), ca.sin(psi), 0)
    nv = ca.vertcat(-ca.sin(psi), ca.cos(psi), 0)
    ez = ca.DM([0, 0, 1])
    d = du * u + dn * nv
    yb = ca.vertcat(-d[1], d[0], 0)
    zb = ca.sin(th0) * d + ca.cos(th0) * ez
    xb = ca.cos(th0) * d - ca.sin(th0) * ez
    p_cm = a_u * u + e * nv + z0 * ez
    p_WG = p_cm + Lg * zb
    R_WG = ca.horzcat(yaw_sign * xb, -yaw_sign * yb, -zb)
    tilt = float(opts['grasp_tilt_rad'])
    if tilt != 0.0:
        # the gripper tilted about its pad normal x_G (grasp_family): R_WG = R_WG(top-down) R_x(-tilt)
        c, s = math.cos(tilt), math.sin(tilt)
        R_WG = ca.mtimes(R_WG, ca.DM([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]]))
    # The arm holds the bottle at the commanded state; it flies with the
    # planned one (vs, vz, w) = commanded + residual.
    v_cmd = (vs - r_al) * d + (vz - r_up) * ez
    w_cmd = w - r_w
    v_WG = v_cmd + w_cmd * Lg * xb
    w_WG = w_cmd * yb
    Rq, pq = fpose(q)
    lin, ang = fvel(q, qd)
    E = ca.mtimes(R_WG.T, Rq)
    g, lbg, ubg = [], [], []

    def add(expr, lb, ub):
        n = expr.numel()
        g.append(expr)
        lbg.extend([lb] * n)
        ubg.extend([ub] * n)
    add(z_e - z_t, 0.0, 0.0)
    add(s_e + settle - dist, 0.0, 0.0)
    add(a - 0.5 * (lo + hi) - a_bias, 0.0, 0.0)
    add(hi - lo, opts['min_window_rad'], ca.inf)
    add(vs * vs + vz * vz, 0.0, opts['v_cm_max_m_s'] ** 2)
    add(sg * k_rot * w * T - REL.TWO_PI * flips, -opts['flip_margin_rad'], opts['flip_margin_rad'])
    add(vzT, -ca.inf, -0.5)
    add(du, 0.05, ca.inf)
    add(p_WG[2], *opts['arm_tcp_z_m'])
    add(pq - p_WG, 0.0, 0.0)
    add(ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]) / 2, 0.0, 0.0)
    add(ca.trace(E), 1.0, ca.inf)
    add(lin - v_WG, 0.0, 0.0)
    add(ang - w_WG, 0.0, 0.0)
    vmax = np.asarray(scenario.velocity_limits, float)
    W = opts['weights']
    J = (W['w'] * (w / opts['w_max_rad_s']) ** 2
         + W['v'] * (vs * vs + vz * vz) / opts['v_cm_max_m_s'] ** 2
         - W['window'] * (hi - lo) / math.radians(20.0)
         + W['pitch'] * (th0 / math.radians(30.0)) ** 2
         + opts['weight_joint_velocity'] * ca.sumsqr(qd / vmax) / 7.0
         + 1e-3 * ca.sumsqr(q - ca.DM(scenario.home_q)))
    wlo, whi = (-opts['w_max_rad_s'], 0.0) if sg < 0 else (0.0, opts['w_max_rad_s'])
    lat = opts['lateral_offset_m']
    qlo = model.lowerPositionLimit + opts['joint_margin_rad']
    qhi = model.upperPositionLimit - opts['joint_margin_rad']
    vf = opts['velocity_fraction']
    lbx = np.concatenate([[opts['flight_time_s'][0], -1.0, lat[0], -1.0, opts['pitch_rad'][0], wlo,
                           opts['min_vr_m_s'], -opts['v_cm_max_m_s']], qlo, -vf * vmax])
    ubx = np.concatenate([[opts['flight_time_s'][1], 2.0, lat[1], 3.0, opts['pitch_rad'][1], whi,
                           opts['v_cm_max_m_s'], opts['v_cm_max_m_s']], qhi, vf * vmax])
    nlp = {'x': x, 'p': p, 'f': J, 'g': ca.vertcat(*g)}
    solver = ca.nlpsol('release_arm', 'ipopt', nlp,
                       {'ipopt.print_level': 0, 'print_time': False, 'ipopt.sb': 'yes',
                        'ipopt.tol': 1e-8, 'ipopt.max_iter': 400})
    return dict(solver=solver, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, warm={})


# At 95-97 % of the iiwa7 joint velocity limits one backflip to a z = 0
# platform turns ~304 deg (DESIGN.md's success bound is 300): with the planar
# default 315 deg (flip margin 45) no arm-feasible release exists. With the
# release residual compensated the flown flip matches the plan (the simulator
# counts from the open command, ~2.4 deg earlier), so a 56 deg margin leaves
# ~6 deg to the bound against a ~3 deg scatter.
ARM_DEFAULTS = {
    'flip_margin_rad': math.radians(56.0),
    'lateral_offset_m': (-0.6, 0.6),
    'pitch_rad': (math.radians(-45.0), math.radians(45.0)),
    'arm_tcp_z_m': (0.15, 1.2),
    # ... in the solves from the bound's starts: far throws (3.25 m at z 0) want the
    # TCP as low as 0.13 m; collisions are the swing's to judge (its clearance
    # constraints and dense check)
    'bound_arm_tcp_z_m': (0.05, 1.2),
    'velocity_fraction': 0.93,       # of the joint velocity limits at release (swing: <= 0.9 usually swingable)
    'joint_margin_rad': 0.05,
    'weight_joint_velocity': 0.5,
    'v_cm_max_m_s': 5.0,
    'w_max_rad_s': 10.0,
    'warmup_distances_m': (1.4, 1.8, 2.1),   # canonical targets solved on first use per height
    # Impact angle aimed at, relative to the centre of the model's stable window
    # (rad; + = more under-rotated): the pitch-rate scatter at release has a longer
    # over-rotated tail, so the aim sits 1.5 deg towards the under-rotated edge
    # (bench/results/landing_window_arm.json: where the campaign's bottles stood).
    'impact_bias_rad': math.radians(1.5),
    # A platform height new to the process: start from the solutions of the nearest
    # height already solved (their heights differ, their releases barely) instead of
    # first solving the warmup_distances_m targets there (1.7-3.3 s, docs/ARCHITECTURE.md
    # "Planning time"); the canonical targets still run when no height is solved yet.
    'warm_start_other_heights': False,
    # A bottle new to the process (an identified one) at a height another bottle has solved:
    # start from the first bottle's solutions instead of its own canonical warm-up
    # (_solve_both_yaws; bench/bench_identified_release.py measures both).
    'warm_start_from_first_bottle': True,
    # Starts from the physical bound's global search with the attempt's margins
    # (bound_seeds.py) when the NLP's own starts solve neither bottle yaw: short throws
    # and platform heights whose canonical targets fail (+0.3 m) have none that
    # converge (bench/results/diagnose_reach.json). Where the own starts solve,
    # nothing changes (_passes).
    'bound_seeds': True,
    # Impact aims (rad, as impact_bias_rad) tried in order when none solves with the
    # attempt's own: short throws (1.1-1.4 m) reach the window's centre only with
    # more than the velocity fraction, 3 deg towards its over-rotated side within it.
    'fallback_impact_bias_rad': (0.0, math.radians(-3.0)),
    # The grasp: the gripper turned by this about its pad normal x_G from the top-down cap
    # grasp (rad; bottleflip_planner.grasp.grasp_family), the TCP at p_GB_z_m on the bottle axis.
    # The bottle flips about y_B, the axis the pads hold by their pressure, at every tilt.
    'grasp_tilt_rad': 0.0,
    # The bound's starts before the NLP's own (which come from the planar NLP put through the
    # top-down grasp's IK search: for a tilted grasp they find the shoulder-flipped arm).
    'bound_seeds_first': False,
}
_SOLVERS: dict = {}
# Row of the flip constraint sg k w T - 2 pi flips in [-margin, margin] in _build's g.
_FLIP_ROW = 5
# Row of the release TCP height p_WG z in arm_tcp_z_m in _build's g.
_TCP_ROW = 8


def forget_warm_start(q_release, tol: float = 1e-9) -> int:
    """Remove the solutions whose release configuration is q_release (7, rad) from
    every warm-start library; returns how many were removed. For a release the
    caller skipped (throw_planner: a shoulder-flipped arm): kept, it is found again
    for the next targets, which start from the two nearest solutions."""
    q = np.asarray(q_release, float)
    removed = 0
    for entry in _SOLVERS.values():
        for lib in entry.get('warm', {}).values():
            keep = [e for e in lib if np.max(np.abs(np.asarray(e[2][8:15], float) - q)) > tol]
            removed += len(lib) - len(keep)
            lib[:] = keep          # in place: a bottle's `roots` share these lists
    return removed


def clear_warm_starts() -> None:
    """Empty every warm-start library (the built NLPs stay): the next solve starts
    as in a fresh process (envelope_build: a probe must not depend on the ones before)."""
    for entry in _SOLVERS.values():
        entry.get('warm', {}).clear()
        entry.get('roots', {}).clear()


def plan_release_arm(scenario, p_W_target: np.ndarray, flips: int = 1,
                     options: dict | None = None, q_seed=None) -> ReleaseState:
    """Release state whose pose and twist the arm produces within its joint
    position and velocity limits. Arguments as release.plan_release (options
    also take ARM_DEFAULTS keys and 'release_residual', a ReleaseResidual:
    default planner.yaml's release_residual); q_seed: (7,) rad start configuration for
    the release IK (default: a search with reach.py). meta['q_release'],
    meta['qd_release'] (rad, rad/s) and meta['joint_velocity_ratio'] (max
    |qd_i| / limit_i) are filled. Raises release.ReleaseInfeasible."""
    t_start = time.perf_counter()
    options = dict(options or {})
    residual = options.pop('release_residual', None)
    if residual is None:
        from bottleflip_planner.planner_config import default_planner_config
        residual = default_planner_config().release_residual
    r_vec = tuple(residual.as_vector())
    robust = bool(options.pop('robust_aim', False))
    scatter = options.pop('release_scatter', None) or RA.MEASURED_SCATTER
    opts = REL.release_options(scenario, {**ARM_DEFAULTS, **options})
    params = BottleParams.from_scenario(scenario)
    fit = REL.window_fit(params, opts['mu'], REL.flip_sense_sign(opts))
    p_t = np.asarray(p_W_target, float).reshape(3)
    psi = math.atan2(p_t[1], p_t[0])
    rho_t = math.hypot(p_t[0], p_t[1])
    try:
        check_target(p_t, opts['target_limits'])
    except TargetError as e:
        raise REL.ReleaseInfeasible(str(e)) from None
    settle = landing_model.CALIBRATION['settle_offset_m']
    vmax = np.asarray(scenario.velocity_limits, float)
    water = WF.water_split(scenario)
    half = 0.5 * min(scenario.target_platform.size_xyz[:2])
    rejected = False
    for starts, used_bias in _passes(opts):
        terms, flips_deg = WF.RIGID, []
        for _ in range(WF.WATER_MAX_ITERATIONS if water is not None else 1):
            w_vec = terms.as_vector(params.com_z_m)
            best = _solve_both_yaws(scenario, params, opts, fit, p_t, psi, rho_t, flips, q_seed, settle,
                                    r_vec + w_vec, vmax, a_bias=used_bias, starts=starts,
                                    window=terms.window_params(params))
            if best is None:
                break
            q = REL.unpack_solution(best[1][:8], rho_t)
            planned = terms.rotation_scale * abs(q['w']) * q['T']     # the flip this solve assumed
            terms = WF.water_terms(water, q['w'], q['T'])             # ... and the water's at its (w, T)
            if water is None:
                break
            flips_deg.append(math.degrees(terms.rotation_rad))
            if abs(terms.rotation_rad - planned) < WF.WATER_ITERATION_TOL_RAD:
                break
        if best is None:
            continue
        if _lands(best[1], terms, water, params, opts, p_t[2], rho_t, flips, half)[0]:
            break
        rejected, best = True, None        # the next pass, or the rejection below
    if best is None and rejected:
        raise REL.ReleaseInfeasible('infeasible: the exact landing check rejects the optimum')
    if best is None:
        why = ''
        if water is not None and flips_deg:
            why = (f'; with the water at fill {scenario.bottle.water.fill_fraction:.2f} the last release '
                   f'turned {flips_deg[-1]:.0f} deg of the rigid {math.degrees(terms.rigid_rotation_rad):.0f}'
                   f' deg: the flip it needs is beyond the arm')
        raise REL.ReleaseInfeasible(
            f'infeasible: no release the arm can produce within {opts["velocity_fraction"]:.0%} '
            f'of its joint velocity limits reaches {rho_t:.2f} m at height {p_t[2]:.2f} m '
            f'with {flips} {opts["flip_sense"]} flip(s){why}')
    aim = None
    if robust:
        best, terms, aim = _robust_choice(best, terms, water, scenario, params, opts, p_t, psi, rho_t, flips,
                                          q_seed, settle, r_vec, vmax, half, scatter)
    _, xv, ratio, yaw_sign = best
    q = REL.unpack_solution(xv[:8], rho_t)
    sg = REL.flip_sense_sign(opts)
    rs = REL.to_release_state(q, psi, params, rho_t, p_t[2], flips, sg)
    # the checks see the flight as the water makes it: the flip it turns, the
    # rim where the COM then sits, the spin at impact (rigid: the plan itself)
    k, hc_T, w_sc = terms.as_vector(params.com_z_m)
    params_T = dataclasses.replace(params, com_z_m=hc_T)
    q_T = dict(q, w=k * q['w'])
    ok, margin = _lands(xv, terms, water, params, opts, p_t[2], rho_t, flips, half)
    if not ok:
        raise REL.ReleaseInfeasible('infeasible: the exact landing check rejects the optimum')
    a = q['th0'] + q_T['w'] * q['T'] - sg * REL.TWO_PI * flips
    rs.impact_angle = sg * a
    win = landing_model.stable_window_near(a, q['vs'], q['vz'] - params.gravity_m_s2 * q['T'],
                                           w_sc * q['w'], terms.window_params(params), opts['mu'])
    rs.release_time_tolerance, rs.velocity_tolerance = REL.release_tolerances(q_T, params_T, opts, p_t[2],
                                                                              flips, half, win)
    m = _margins(q, terms, params, opts, p_t[2], flips, half, scatter)
    rs.meta['margins'] = None if m is None else m.to_dict()
    rs.meta['robust_aim'] = aim
    if water is not None:
        rs.meta['water'] = dict(fill_fraction=float(scenario.bottle.water.fill_fraction),
                                predicted_flip_rad=terms.rotation_rad,
                                rigid_flip_rad=terms.rigid_rotation_rad,
                                omega_impact_rad_s=w_sc * abs(q['w']), com_z_impact_m=hc_T,
                                water_s_impact_m=terms.s_T_m, iterations=len(flips_deg),
                                flips_deg=flips_deg)
    X_WG = REL.X_WG_from_X_WB(rs.X_WB, opts['p_GB_z_m'], opts['grasp_tilt_rad'])
    if yaw_sign < 0:
        rs.X_WB = rs.X_WB @ np.diag([-1.0, -1.0, 1.0, 1.0])    # B Rz(pi): same bottle
        X_WG = REL.X_WG_from_X_WB(rs.X_WB, opts['p_GB_z_m'], opts['grasp_tilt_rad'])
    # the TCP twist the arm is commanded to (the bottle flies with rs = that + residual)
    cmd = commanded_release(rs, residual)
    v_WG = cmd.v_WBcm + np.cross(cmd.w_WB, X_WG[:3, 3] - cmd.p_WBcm)
    rs.meta.update(solve_time_s=time.perf_counter() - t_start, window=win[:2] if win else None,
                   release_residual=residual,
                   X_WG=X_WG, p_WG=X_WG[:3, 3].copy(), v_WG=v_WG, w_WG=cmd.w_WB.copy(),
                   q_release=xv[8:15].copy(), qd_release=xv[15:22].copy(),
                   joint_velocity_ratio=ratio, lateral_offset_m=q['e'],
                   flip_sense=opts['flip_sense'], landing_margin=margin,
                   impact_bias_rad=aim['impact_bias_deg'] * math.pi / 180 if aim else used_bias,
                   release_starts=starts)
    return rs


def _lands(xv, terms, water, params, opts, z_t, rho_t, flips, half):
    """The exact landing check of the NLP solution xv with the water terms:
    (ok, margin) of flight_nlp.landing_ok (rigid) or _landing_ok_water."""
    q = REL.unpack_solution(xv[:8], rho_t)
    if water is None:
        return REL.landing_ok(0.0, q['z0'], q['th0'], q['w'], q['vs'], q['vz'], z_t,
                              q['dist'], params, opts, q['T'], flips, half)
    k, hc_T, w_sc = terms.as_vector(params.com_z_m)
    params_T = dataclasses.replace(params, com_z_m=hc_T)
    return _landing_ok_water(dict(q, w=k * q['w']), w_sc / k, terms.window_params(params), params_T, opts, z_t,
                             flips, half)


def _passes(opts) -> list:
    """(starts, impact aim) of the release solves tried in order until one
    solves: the NLP's own starts with the attempt's aim (the planner as it was:
    where that solves nothing below changes), then the physical bound's starts
    (bound_seeds.py) with that aim and with each fallback aim."""
    b0 = opts['impact_bias_rad']
    later = 'bound' if opts['bound_seeds'] else 'own'
    out = [('own', b0)]
    if opts['bound_seeds']:
        out.append(('bound', b0))
        if opts['bound_seeds_first']:
            out.reverse()
    out.extend((later, float(b)) for b in opts['fallback_impact_bias_rad'])
    return out


def _solve_both_yaws(scenario, params, opts, fit, p_t, psi, rho_t, flips, q_seed, settle, p_extra, vmax,
                     a_bias=None, starts='own', window=None):
    """The better of the two bottle yaws (B and B Rz(pi)): (cost, x, joint
    velocity ratio, yaw sign), or None when neither solves. p_extra: the
    residual and water parameters of the NLP; a_bias: the impact aim (rad, None: opts');
    starts: 'own' or 'bound' (_solve_one); window: the bottle the landing
    window is fitted for (None: the scenario's)."""
    best = None
    for yaw_sign in (1.0, -1.0):
        key = _entry_key(scenario, params, opts, yaw_sign)
        if key not in _SOLVERS:
            _SOLVERS[key] = _build(scenario, params, opts, fit, yaw_sign)
        entry = _SOLVERS[key]
        # Warm starts per bottle: another bottle's solutions in a bottle's own library lead its
        # solver to other local optima (lateral offset) than the canonical targets' (the planner
        # before the bottle became a parameter); the canonical warm-up costs 0.1-0.5 s, the NLP
        # build it saves seconds.
        wkey = _warm_key(flips, p_t[2], params)
        lib = entry['warm'].setdefault(wkey, [])
        roots = entry.setdefault('roots', {})     # (flips, height) -> (bottle, library) of the first there
        if not lib and opts['warm_start_other_heights']:
            others = [(abs(k[1] - p_t[2]), v) for k, v in entry['warm'].items()
                      if k[0] == flips and k[2] == repr(params) and v]
            if others:
                lib.extend(min(others, key=lambda o: o[0])[1][-16:])
        guesses = lib
        root = _first_bottle_library(key, wkey) if not lib and opts['warm_start_from_first_bottle'] else None
        if root:
            # A bottle new at a height another bottle (the first there: the nominal one, whose
            # /plan_release check ran first) has solved: start from that bottle's solutions, a
            # continuation in the bottle's mass and COM height. The canonical warm-up with the new
            # bottle's own starts found other optima, releases the swing could not reach from the
            # grasp (12 % of the randomised throws failed to plan: bench/results/identified_release.json).
            guesses = root
        elif not lib:
            # first use at this height: solve a few canonical targets (azimuth 0)
            # so later targets start from a turned neighbour (see _solve_one)
            for rho_c in opts['warmup_distances_m']:
                # (their own starts only: the library the targets start from stays as it was)
                _solve_one(entry, scenario, opts, rho_c, p_t[2], flips, 0.0, yaw_sign, q_seed,
                           settle, lib, p_extra[:3] + _rigid_water(params))
            if lib:
                roots.setdefault(wkey[:2], (wkey[2], lib))
        sol = _solve_one(entry, scenario, opts, rho_t, p_t[2], flips, psi, yaw_sign, q_seed,
                         settle, lib, p_extra, a_bias=a_bias, starts=starts, guess_lib=guesses, window=window)
        if sol is not None:
            f_val, xv = sol
            ratio = float(np.max(np.abs(xv[15:22]) / vmax))
            if best is None or f_val < best[0]:
                best = (f_val, xv, ratio, yaw_sign)
    return best


def _first_bottle_library(key: tuple, wkey: tuple) -> list | None:
    """The solutions of the first bottle solved at wkey's flips and height by
    the NLP `key`, else by another attempt's NLP of the same bottle shape, yaw
    and profile (its options differ, its variables are the same: the later
    attempts of a throw are not planned for the nominal bottle first); None
    when there is none or that bottle is wkey's own (it warms up as before)."""
    entries = [_SOLVERS[key]] + [e for k, e in _SOLVERS.items() if k != key and k[1:] == key[1:]]
    for e in entries:
        root = e.get('roots', {}).get(wkey[:2])
        if root:
            return root[1] if root[0] != wkey[2] else None
    return None


def _margins(q, terms, params, opts, z_t, flips, half, scatter):
    """robust_aim.Margins of the in-plane release q with the water terms."""
    k, hc_T, w_sc = terms.as_vector(params.com_z_m)
    params_T = dataclasses.replace(params, com_z_m=hc_T)
    q_T = dict(q, w=k * q['w'])
    sg = REL.flip_sense_sign(opts)
    a = q['th0'] + q_T['w'] * q['T'] - sg * REL.TWO_PI * flips
    win = landing_model.stable_window_near(a, q['vs'], q['vz'] - params.gravity_m_s2 * q['T'],
                                           w_sc * q['w'], terms.window_params(params), opts['mu'])
    return RA.release_margins(q_T, params_T, opts, z_t, flips, half, win, scatter, spin_gain=k)


def _robust_choice(best, terms, water, scenario, params, opts, p_t, psi, rho_t, flips, q_seed, settle, r_vec,
                   vmax, half, scatter):
    """Re-solve the release for the aims of robust_aim.py (a flip demanded
    above the bound, then the impact bias) with the chosen bottle yaw and keep
    the one whose smallest margin under the scatter is largest. Returns
    (best, water terms, aim record)."""
    yaw_sign = best[3]
    entry = _SOLVERS[_entry_key(scenario, params, opts, yaw_sign)]
    lib = entry['warm'][_warm_key(flips, p_t[2], params)]

    def score(cand, cand_terms):
        q = REL.unpack_solution(cand[1][:8], rho_t)
        m = _margins(q, cand_terms, params, opts, p_t[2], flips, half, scatter)
        return -math.inf if m is None else m.z_min

    def solve(bias, extra):
        t = terms
        sol = None
        for _ in range(WF.WATER_MAX_ITERATIONS if water is not None else 1):
            sol = _solve_one(entry, scenario, opts, rho_t, p_t[2], flips, psi, yaw_sign, q_seed, settle, lib,
                             r_vec + t.as_vector(params.com_z_m), a_bias=bias, flip_extra_rad=extra,
                             window=t.window_params(params))
            if sol is None or water is None:
                break
            q = REL.unpack_solution(sol[1][:8], rho_t)
            planned = t.rotation_scale * abs(q['w']) * q['T']
            t = WF.water_terms(water, q['w'], q['T'])
            if abs(t.rotation_rad - planned) < WF.WATER_ITERATION_TOL_RAD:
                break
        if sol is None:
            return None
        return (sol[0], sol[1], float(np.max(np.abs(sol[1][15:22]) / vmax)), yaw_sign), t
    base_bias = opts['impact_bias_rad']
    z0 = score(best, terms)
    chosen = (best, terms, z0, base_bias, 0.0)
    tried = [(math.degrees(base_bias), 0.0, z0)]
    for extra in RA.FLIP_EXTRA_RAD[1:]:
        r = solve(base_bias, extra)
        z = -math.inf if r is None else score(*r)
        tried.append((math.degrees(base_bias), math.degrees(extra), z))
        if r is not None and z > chosen[2]:
            chosen = (r[0], r[1], z, base_bias, extra)
    for bias in RA.IMPACT_BIAS_RAD:
        if abs(bias - base_bias) < 1e-9:
            continue
        r = solve(bias, chosen[4])
        z = -math.inf if r is None else score(*r)
        tried.append((math.degrees(bias), math.degrees(chosen[4]), z))
        if r is not None and z > chosen[2]:
            chosen = (r[0], r[1], z, bias, chosen[4])
    aim = {'impact_bias_deg': math.degrees(chosen[3]), 'flip_extra_deg': math.degrees(chosen[4]),
           'z_min': chosen[2], 'z_min_first': z0,
           'tried': [{'impact_bias_deg': b, 'flip_extra_deg': x, 'z_min': (None if z == -math.inf else z)}
                     for b, x, z in tried]}
    return chosen[0], chosen[1], aim


def _landing_ok_water(q_T, w_impact_scale, params, params_T, opts, z_t, flips, half_size_m):
    """flight_nlp.landing_ok for the sloshing bottle: first contact of the rim
    with the spin k w that turns the predicted flip by T (q_T) and the COM at
    its impact height on the axis (params_T), the landing judged by the
    calibrated rigid model of the bottle as it is at impact (params:
    WaterTerms.window_params, the NLP's window fit) at the impact spin.
    (ok, margin)."""
    imp = REL.planar_impact(0.0, q_T['z0'], q_T['th0'], q_T['w'], q_T['vs'], q_T['vz'], z_t, params_T, q_T['T'])
    if imp is None:
        return False, -1.0
    t, th, s_e, vzT = imp
    a = th - REL.flip_sense_sign(opts) * REL.TWO_PI * flips
    if abs(abs(q_T['w']) * t - REL.TWO_PI * flips) > math.radians(60.0):
        return False, -1.0
    w_imp = w_impact_scale * q_T['w']
    out = landing_model.calibrated_outcome(a, q_T['vs'], vzT, w_imp, params, opts['mu'])
    settle = s_e + landing_model.CALIBRATION['settle_offset_m']
    pos_ok = abs(settle - q_T['dist']) <= half_size_m - params.base_radius_m - opts['position_margin_m']
    dm = opts['angle_margin_rad']
    robust = dm <= 0 or all(landing_model.calibrated_outcome(a + sgn * dm, q_T['vs'], vzT, w_imp, params,
                                                             opts['mu']).stands for sgn in (-1.0, 1.0))
    return bool(out.stands and pos_ok and robust), out.margin


def _rigid_water(params) -> tuple:
    return WF.RIGID.as_vector(params.com_z_m)


def _solve_one(entry, scenario, opts, rho_t, z_t, flips, psi, yaw_sign, q_seed, settle, lib,
               p_extra=None, a_bias=None, flip_extra_rad=0.0, starts='own', guess_lib=None, window=None):
    """Solve the arm-aware NLP for one target; start from the two library
    solutions nearest in distance (turned by the azimuth difference: the
    scene is symmetric about the base z-axis, so a release for a target at the
    same distance, turned with joint 1, is feasible), then from seeds.
    p_extra: the residual (3) and water (3) parameters (None: zero residual,
    rigid bottle); a_bias: the impact bias (rad; None: opts'); flip_extra_rad:
    the flip demanded above the attempt's bound (rad); starts: after the two
    library neighbours 'own' = the planar NLP's release through reach.py's IK
    search (_seed_guesses), 'bound' = the physical bound's optimum with the
    attempt's margins (bound_seeds.py); guess_lib: the library the neighbours
    come from (None: lib); window: the bottle the landing window is fitted for
    (_bottle_vector). Returns (cost, x) or None; appends successes to lib."""
    near = sorted(lib if guess_lib is None else guess_lib, key=lambda e_: abs(e_[0] - rho_t))[:2]

    if p_extra is None:
        p_extra = (0.0, 0.0, 0.0, 1.0, scenario.bottle.com_z_m, 1.0)

    def guesses():
        for rho_l, psi_l, xv_l in near:
            yield _rotate_guess((xv_l, psi_l), psi)
        if starts == 'own':
            yield from _seed_guesses(scenario, rho_t, z_t, flips, psi, opts, yaw_sign, q_seed)
        else:
            yield from BS.seed_guesses(scenario, rho_t, z_t, flips, psi, yaw_sign, p_extra[:3],
                                       BS.planner_margins(opts['flip_margin_rad'] + flip_extra_rad,
                                                          opts['angle_margin_rad']),
                                       grasp=BS.bound_grasp(opts['p_GB_z_m'], opts['grasp_tilt_rad']))
    bottle_p = _bottle_vector(scenario, opts, window)
    for x0 in guesses():
        lbg, ubg = list(entry['lbg']), list(entry['ubg'])
        if flip_extra_rad:
            lbg[_FLIP_ROW] += float(flip_extra_rad)
        if starts == 'bound':
            lbg[_TCP_ROW], ubg[_TCP_ROW] = opts['bound_arm_tcp_z_m']
        res = entry['solver'](x0=x0, p=[rho_t, z_t, flips, opts['impact_bias_rad'] if a_bias is None else a_bias,
                                        settle, psi, *p_extra, *bottle_p],
                              lbx=entry['lbx'], ubx=entry['ubx'], lbg=lbg,
                              ubg=ubg)
        if entry['solver'].stats()['success']:
            xv = np.asarray(res['x']).ravel()
            lib.append((rho_t, psi, list(xv)))
            del lib[:-64]
            return float(res['f']), xv
    return None


def _rotate_guess(warm, psi_new):
    """Warm start from a solution at another azimuth: joint 1 turns with it."""
    xv, psi_old = warm
    x = list(xv)
    x[8] = x[8] + (psi_new - psi_old)
    return x


def _seed_guesses(scenario, rho_t, z_t, flips, psi, opts, yaw_sign, q_seed):
    """Initial points: the planar NLP's solution with relaxed limits, its
    release configuration from reach.py's search (velocity scaled into
    the limits)."""
    from bottleflip_planner.release.reach import release_configuration_search
    out = []
    p_t = np.array([rho_t * math.cos(psi), rho_t * math.sin(psi), z_t])
    # the release beside the throw line, on the side away from the target's azimuth first
    sides = [(0.3, 0.45), (-0.45, -0.3)] if psi <= 0 else [(-0.45, -0.3), (0.3, 0.45)]
    for lat in sides:
        relaxed = {k: opts[k] for k in ('flip_sense', 'pitch_rad', 'target_limits')}
        relaxed.update({'tcp_z_m': (0.3, 0.65), 'lateral_offset_m': lat,
                        'w_max_rad_s': 7.0, 'v_cm_max_m_s': 4.5, 'v_tcp_max_m_s': 4.5})
        try:
            rs = REL.plan_release(scenario, p_t, flips, relaxed)
        except REL.ReleaseInfeasible:
            continue
        ent, _ = REL.solver_for(scenario, REL.release_options(scenario, relaxed))
        xr = ent['warm'].get((flips, round(z_t, 2)))
        if xr is None:
            continue
        X_WB = rs.X_WB if yaw_sign > 0 else rs.X_WB @ np.diag([-1.0, -1.0, 1.0, 1.0])
        X_WG = REL.X_WG_from_X_WB(X_WB, opts['p_GB_z_m'], opts['grasp_tilt_rad'])
        v_WG = rs.v_WBcm + np.cross(rs.w_WB, X_WG[:3, 3] - rs.p_WBcm)
        seeds = [scenario.home_q] if q_seed is None else [np.asarray(q_seed, float)]
        cands = release_configuration_search(scenario, X_WG, v_WG, rs.w_WB, seeds, n_random=12,
                                             n_refine=2)
        for ratio, qv, qdv in cands[:2]:
            scale = min(1.0, 0.85 / max(ratio, 1e-9))
            out.append(list(xr) + list(qv) + list(qdv * scale))
    return out
