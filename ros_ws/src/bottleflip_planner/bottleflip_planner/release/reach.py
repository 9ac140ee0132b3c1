"""How much of a release twist the arm can produce at a release pose: the
largest scale s such that some configuration q puts the TCP at the release
pose and some joint velocity |qd_i| <= qd_max_i gives the TCP s times the
release spatial velocity. s >= 1 is necessary (not sufficient: the swing
must also get there within the torque, grasp and clearance limits) for
plan_swing to succeed. Used to map the reachable release region. No ROS.

Frames: W world; G gripper_tcp; B bottle. Units SI.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from bottleflip_core import robot_model as rm

from bottleflip_planner.kinematics import CasadiKinematics

_SOLVERS: dict = {}


@dataclass
class ReachResult:
    """scale: largest feasible multiple of the release twist (0 if the pose
    is unreachable); q (rad), qd (rad/s) at that optimum; success flag."""

    scale: float
    q: np.ndarray
    qd: np.ndarray
    success: bool


def _solver(scenario, position_margin_rad):
    key = (scenario.robot.key(), position_margin_rad)
    if key in _SOLVERS:
        return _SOLVERS[key]
    model = rm.pinocchio_model(scenario)
    kin = CasadiKinematics(model)
    q = ca.SX.sym('q', 7)
    qd = ca.SX.sym('qd', 7)
    s = ca.SX.sym('s')
    P_R = ca.SX.sym('R', 3, 3)
    P_p = ca.SX.sym('p', 3)
    P_V = ca.SX.sym('V', 6)
    P_V0 = ca.SX.sym('V0', 6)
    P_q0 = ca.SX.sym('q0', 7)
    R, p = kin.frame_pose(rm.TCP_FRAME)(q)
    lin, ang = kin.frame_velocity(rm.TCP_FRAME)(q, qd)
    E = ca.mtimes(P_R.T, R)
    g = ca.vertcat(p - P_p, ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]) / 2,
                   ca.vertcat(lin, ang) - P_V0 - s * P_V, ca.trace(E))
    vmax = scenario.velocity_limits
    f = -s + 1e-3 * ca.sumsqr(q - P_q0) + 1e-4 * ca.sumsqr(qd / vmax)
    nlp = {'x': ca.vertcat(q, qd, s), 'p': ca.vertcat(ca.vec(P_R), P_p, P_V0, P_V, P_q0), 'f': f, 'g': g}
    solver = ca.nlpsol('reach', 'ipopt', nlp, {'ipopt': {'print_level': 0, 'max_iter': 200, 'sb': 'yes',
                                                         'tol': 1e-7}, 'print_time': False})
    lo = np.concatenate([model.lowerPositionLimit + position_margin_rad, -vmax, [0.0]])
    hi = np.concatenate([model.upperPositionLimit - position_margin_rad, vmax, [50.0]])
    lbg = np.concatenate([np.zeros(12), [1.0]])
    ubg = np.concatenate([np.zeros(12), [np.inf]])
    _SOLVERS[key] = (solver, lo, hi, lbg, ubg, model)
    return _SOLVERS[key]


def max_twist_scale(scenario, X_WG: np.ndarray, v_WG: np.ndarray, w_WG: np.ndarray,
                    q_seeds, position_margin_rad: float = 0.05, v0_WG=None, w0_WG=None) -> ReachResult:
    """Largest s such that the TCP can be at X_WG (4x4, W) moving with the
    spatial velocity (v0_WG + s v_WG, w0_WG + s w_WG) (m/s, rad/s, W; v0, w0
    default 0) within the joint position and velocity limits of the
    scenario's profile. q_seeds: start configurations (rad)."""
    solver, lo, hi, lbg, ubg, model = _solver(scenario, position_margin_rad)
    best = ReachResult(0.0, np.asarray(q_seeds[0], float), np.zeros(7), False)
    par = np.concatenate([np.asarray(X_WG)[:3, :3].T.ravel(), np.asarray(X_WG)[:3, 3],
                          np.zeros(3) if v0_WG is None else v0_WG, np.zeros(3) if w0_WG is None else w0_WG,
                          v_WG, w_WG,
                          np.asarray(q_seeds[0], float)])
    seeds = []
    for q0 in q_seeds:
        # The pose error's saddle at a half turn: seed the wrist both ways.
        q0 = np.asarray(q0, float)
        seeds.append(q0)
        q1 = q0.copy()
        q1[6] = q0[6] - np.pi if q0[6] > 0 else q0[6] + np.pi
        seeds.append(q1)
    for q0 in seeds:
        par[-7:] = q0
        x0 = np.concatenate([np.clip(q0, lo[:7], hi[:7]), np.zeros(7), [0.5]])
        sol = solver(x0=x0, p=par, lbx=lo, ubx=hi, lbg=lbg, ubg=ubg)
        x = np.asarray(sol['x']).ravel()
        G = np.asarray(sol['g']).ravel()
        viol = max(np.max(np.abs(G[:12])), max(0.0, 1.0 - G[12]))
        ok = viol < 1e-6
        if ok and x[14] > best.scale:
            best = ReachResult(float(x[14]), x[:7], x[7:14], True)
    return best


_CONF_SOLVERS: dict = {}
ROOM_ACCEL_FRACTION = 0.9


def _conf_solver(scenario, position_margin_rad):
    key = (scenario.robot.key(), position_margin_rad)
    if key in _CONF_SOLVERS:
        return _CONF_SOLVERS[key]
    model = rm.pinocchio_model(scenario)
    kin = CasadiKinematics(model)
    q = ca.SX.sym('q', 7)
    qd = ca.SX.sym('qd', 7)
    r = ca.SX.sym('r')
    P_R = ca.SX.sym('R', 3, 3)
    P_p = ca.SX.sym('p', 3)
    P_V = ca.SX.sym('V', 6)
    P_q0 = ca.SX.sym('q0', 7)
    R, p = kin.frame_pose(rm.TCP_FRAME)(q)
    lin, ang = kin.frame_velocity(rm.TCP_FRAME)(q, qd)
    E = ca.mtimes(P_R.T, R)
    vmax = scenario.velocity_limits
    # Room to run up to and brake from qd: the distance to each joint limit must cover
    # qd^2 / (2 a) with a = ROOM_ACCEL_FRACTION of the planner's acceleration limits.
    a_room = ROOM_ACCEL_FRACTION * scenario.acceleration_limits
    room = qd**2 / (2 * a_room)
    g = ca.vertcat(p - P_p, ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]) / 2,
                   ca.vertcat(lin, ang) - P_V, ca.trace(E), qd / vmax - r, qd / vmax + r,
                   ca.DM(model.upperPositionLimit) - q - room, q - ca.DM(model.lowerPositionLimit) - room)
    f = r + 1e-3 * ca.sumsqr(q - P_q0) + 1e-3 * ca.sumsqr(qd / vmax)
    nlp = {'x': ca.vertcat(q, qd, r), 'p': ca.vertcat(ca.vec(P_R), P_p, P_V, P_q0), 'f': f, 'g': g}
    solver = ca.nlpsol('release_conf', 'ipopt', nlp,
                       {'ipopt': {'print_level': 0, 'max_iter': 150, 'sb': 'yes', 'tol': 1e-8},
                        'print_time': False})
    lo = np.concatenate([model.lowerPositionLimit + position_margin_rad, -5 * vmax, [0.0]])
    hi = np.concatenate([model.upperPositionLimit - position_margin_rad, 5 * vmax, [5.0]])
    lbg = np.concatenate([np.zeros(12), [1.0], np.full(7, -np.inf), np.zeros(7), np.zeros(14)])
    ubg = np.concatenate([np.zeros(12), [np.inf], np.zeros(7), np.full(7, np.inf), np.full(14, np.inf)])
    _CONF_SOLVERS[key] = (solver, lo, hi, lbg, ubg)
    return _CONF_SOLVERS[key]


def release_configuration(scenario, X_WG: np.ndarray, v_WG: np.ndarray, w_WG: np.ndarray,
                          q_seeds, position_margin_rad: float = 0.05):
    """Configuration q (rad) and joint velocity qd (rad/s) that put the TCP at
    X_WG (4x4, W) with spatial velocity (v_WG m/s, w_WG rad/s, W) using the
    least max_i |qd_i| / qd_max_i (returned as `ratio`; > 1 means the
    release twist exceeds the velocity limits there). Tries every seed (and
    its wrist turned by pi); returns [(ratio, q, qd)] sorted, best first."""
    solver, lo, hi, lbg, ubg = _conf_solver(scenario, position_margin_rad)
    X_WG = np.asarray(X_WG, float)
    out = []
    for q0 in q_seeds:
        q0 = np.asarray(q0, float)
        q1 = q0.copy()
        q1[6] = q0[6] - np.pi if q0[6] > 0 else q0[6] + np.pi
        for s in (q0, q1):
            par = np.concatenate([X_WG[:3, :3].T.ravel(), X_WG[:3, 3], v_WG, w_WG, s])
            x0 = np.concatenate([np.clip(s, lo[:7], hi[:7]), np.zeros(7), [1.0]])
            sol = solver(x0=x0, p=par, lbx=lo, ubx=hi, lbg=lbg, ubg=ubg)
            x = np.asarray(sol['x']).ravel()
            G = np.asarray(sol['g']).ravel()
            if np.max(np.abs(G[:12])) < 1e-6 and G[12] > 0.999 and np.min(G[27:]) > -1e-6:
                out.append((float(np.max(np.abs(x[7:14]) / scenario.velocity_limits)), x[:7], x[7:14]))
    out.sort(key=lambda c: c[0])
    return out


def _min_max_ratio_nullspace(J: np.ndarray, V: np.ndarray, vmax: np.ndarray):
    """qd = argmin max_i |qd_i|/vmax_i subject to J qd = V for a 6x7 J of
    full rank (one-dimensional null space): a convex 1-D problem, solved by
    ternary search. Returns (ratio, qd)."""
    qd_p = np.linalg.lstsq(J, V, rcond=None)[0]
    n = np.linalg.svd(J)[2][-1]
    f = (lambda lam: np.max(np.abs(qd_p + lam * n) / vmax))
    a, b = -50.0, 50.0
    for _ in range(80):
        m1, m2 = a + (b - a) / 3, b - (b - a) / 3
        if f(m1) < f(m2):
            b = m2
        else:
            a = m1
    lam = (a + b) / 2
    return f(lam), qd_p + lam * n


def release_configuration_search(scenario, X_WG: np.ndarray, v_WG: np.ndarray, w_WG: np.ndarray,
                                 q_seeds, n_random: int = 24, n_refine: int = 3,
                                 position_margin_rad: float = 0.05, seed: int = 0):
    """Global-ish search for the release configuration with the least joint
    velocity ratio: IK (Pinocchio DLS) from the given seeds and n_random
    random ones, the best null-space joint velocity at each, then the
    n_refine best refined by release_configuration. Returns
    [(ratio, q, qd)] sorted, best first (ratio as in release_configuration)."""
    import pinocchio as pin

    from bottleflip_planner.kinematics import solve_ik
    key = ('model', scenario.profile_name)
    if key not in _CONF_SOLVERS:
        _CONF_SOLVERS[key] = rm.pinocchio_model(scenario)
    model = _CONF_SOLVERS[key]
    data = model.createData()
    fid = model.getFrameId(rm.TCP_FRAME)
    lo = model.lowerPositionLimit + position_margin_rad
    hi = model.upperPositionLimit - position_margin_rad
    rng = np.random.default_rng(seed)
    seeds = [np.asarray(s, float) for s in q_seeds] + [rng.uniform(lo, hi) for _ in range(n_random)]
    V = np.concatenate([v_WG, w_WG])
    vmax = scenario.velocity_limits
    found = []
    for s in seeds:
        r = solve_ik(model, rm.TCP_FRAME, X_WG, np.clip(s, lo, hi), q_lower=lo, q_upper=hi,
                     restarts=0, max_iter=60)
        if not r.success:
            continue
        pin.computeJointJacobians(model, data, r.q)
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        ratio, qd = _min_max_ratio_nullspace(J, V, vmax)
        found.append((ratio, r.q, qd))
    found.sort(key=lambda c: c[0])
    out = []
    for ratio, q, qd in found[:n_refine]:
        ref = release_configuration(scenario, X_WG, v_WG, w_WG, [q], position_margin_rad)
        out.extend(ref if ref else [(ratio, q, qd)])
    out.sort(key=lambda c: c[0])
    return out


# Throwing configurations found by maximising the backflip pitch rate at 1.5-3.2 m/s
# (throw along +x, release point 0.3-0.45 m to the side): seeds for the release search.
THROW_SEED_LIBRARY = np.array([
    [0.55, 0.94, -0.39, 0.09, -2.89, -2.04, -2.65], [0.52, 1.12, -0.32, 0.29, 0.17, 2.02, 0.52],
    [2.63, -1.25, 0.16, 0.11, -0.27, -1.98, 2.61], [2.58, -0.83, -2.87, -0.53, 2.82, -2.04, -0.46],
    [0.65, 1.32, -0.17, -0.09, 0.27, 1.88, 0.66], [2.48, -1.04, 0.32, 0.29, -0.44, -2.04, -0.62],
    [0.77, 0.96, 1.42, 1.31, -2.14, 1.85, 2.47], [0.59, 1.34, 1.38, 1.19, -1.71, 1.83, 2.51]])


def throw_seeds(azimuth_rad: float = 0.0):
    """THROW_SEED_LIBRARY turned to a throw azimuth (joint 1) and mirrored
    (roll joints 1, 3, 5, 7 negated: the release point on the other side)."""
    out = []
    for q in THROW_SEED_LIBRARY:
        for mirror in (False, True):
            s = q * np.array([-1, 1, -1, 1, -1, 1, -1]) if mirror else q.copy()
            s[0] = (s[0] + azimuth_rad + np.pi) % (2 * np.pi) - np.pi
            out.append(s)
    return out


def arm_release_constraints(scenario, R_WG, p_WG, v_WG, w_WG, velocity_fraction: float = 0.9):
    """Constraints that make a symbolic release TCP state executable by the
    arm, to embed in another CasADi NLP (e.g. the release optimisation).

    R_WG (3x3), p_WG (3) m, v_WG (3) m/s, w_WG (3) rad/s: CasADi expressions
    of the TCP pose and spatial velocity at release (world). Returns a dict:
    'x' (SX 14: q rad, qd rad/s, new decision variables), 'g' (SX), 'lbg',
    'ubg', 'lbx', 'ubx' (numpy): FK(q) = pose, J(q) qd = twist, |qd_i| <=
    velocity_fraction * qd_max_i, q inside the limits. Seed q with
    release_configuration_search(...) and qd with its result."""
    model = rm.pinocchio_model(scenario)
    kin = CasadiKinematics(model)
    q = ca.SX.sym('q_rel', 7)
    qd = ca.SX.sym('qd_rel', 7)
    R, p = kin.frame_pose(rm.TCP_FRAME)(q)
    lin, ang = kin.frame_velocity(rm.TCP_FRAME)(q, qd)
    E = ca.mtimes(R_WG.T, R)
    room = qd**2 / (2 * ROOM_ACCEL_FRACTION * scenario.acceleration_limits)
    g = ca.vertcat(p - p_WG, ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]) / 2,
                   lin - v_WG, ang - w_WG, ca.trace(E),
                   ca.DM(model.upperPositionLimit) - q - room, q - ca.DM(model.lowerPositionLimit) - room)
    vmax = scenario.velocity_limits * velocity_fraction
    return {'x': ca.vertcat(q, qd), 'g': g,
            'lbg': np.concatenate([np.zeros(12), [1.0], np.zeros(14)]),
            'ubg': np.concatenate([np.zeros(12), [np.inf], np.full(14, np.inf)]),
            'lbx': np.concatenate([model.lowerPositionLimit + 0.05, -vmax]),
            'ubx': np.concatenate([model.upperPositionLimit - 0.05, vmax])}


def release_velocity_ratio(scenario, release, X_GB, n_random: int = 16):
    """Least max_i |qd_i| / qd_max_i (1) with which the arm can hold the
    bottle at `release` (ReleaseState, world) with the grasp X_GB (4x4),
    over both bottle yaws, library seeds and random IK seeds. Returns
    (ratio, q (rad), qd (rad/s), yaw_flipped); ratio = inf if the pose is
    unreachable. <= ~0.95 is needed for plan_swing; ~0.1-0.6 s."""
    from dataclasses import replace
    best = (np.inf, None, None, False)
    az = float(np.arctan2(release.p_WBcm[1], release.p_WBcm[0]))
    for yaw in (0.0, np.pi):
        Rz = np.eye(4)
        Rz[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
        rel = replace(release, X_WB=release.X_WB @ Rz)
        X_WG = rel.X_WB @ np.linalg.inv(X_GB)
        w = np.asarray(rel.w_WB, float)
        v = np.asarray(rel.v_WBcm, float) + np.cross(w, X_WG[:3, 3] - rel.p_WBcm)
        found = release_configuration_search(scenario, X_WG, v, w, [scenario.home_q] + throw_seeds(az - 0.5),
                                             n_random=n_random)
        if found and found[0][0] < best[0]:
            best = (found[0][0], found[0][1], found[0][2], bool(yaw))
    return best


_THROW_SOLVERS: dict = {}


def _throw_solver(scenario, velocity_fraction, landing_window_rad, max_tilt_rad, fixed_distance=False):
    key = (scenario.robot.key(), velocity_fraction,
           tuple(landing_window_rad), max_tilt_rad, fixed_distance)
    if key in _THROW_SOLVERS:
        return _THROW_SOLVERS[key]
    model = rm.pinocchio_model(scenario)
    kin = CasadiKinematics(model)
    q, qd, T = ca.SX.sym('q', 7), ca.SX.sym('qd', 7), ca.SX.sym('T')
    P_d = ca.SX.sym('d', 3)      # horizontal unit towards the target
    P_z = ca.SX.sym('z')         # COM height at landing (platform top + com_z)
    P_D = ca.SX.sym('D')         # target distance (fixed_distance mode)
    r = ca.SX.sym('r')           # max joint velocity ratio (fixed_distance mode)
    R, p = kin.frame_pose(rm.TCP_FRAME)(q)
    lin, ang = kin.frame_velocity(rm.TCP_FRAME)(q, qd)
    X_GB = np.eye(4)
    X_GB[:3, :3] = np.diag([1.0, -1.0, -1.0])
    X_GB[2, 3] = 0.18
    z_B = R @ ca.DM(X_GB[:3, :3][:, 2])
    r_cm = R @ ca.DM(X_GB[:3, :3] @ [0, 0, scenario.bottle.com_z_m] + X_GB[:3, 3])
    p_cm = p + r_cm
    v_cm = lin + ca.cross(ang, r_cm)
    w_n = ca.sqrt(ca.sumsqr(ang) + 1e-9)
    a = ang / w_n
    e_z = ca.DM([0, 0, 1])
    th0 = ca.atan2(ca.dot(z_B, ca.cross(a, e_z)), z_B[2])
    land = p_cm + v_cm * T + ca.DM([0, 0, -9.81 / 2]) * T**2
    n_perp = ca.cross(e_z, P_d)
    vmax = scenario.velocity_limits * velocity_fraction
    room = qd**2 / (2 * ROOM_ACCEL_FRACTION * scenario.acceleration_limits)
    g = ca.vertcat(ca.DM(model.upperPositionLimit) - q - room, q - ca.DM(model.lowerPositionLimit) - room,
                   ca.dot(land, n_perp), land[2] - P_z, z_B[2] - np.cos(max_tilt_rad), ang[2], ca.dot(ang, z_B),
                   th0 + w_n * T - 2 * np.pi, ca.dot(ang, ca.cross(e_z, v_cm)), p[2],
                   ca.sqrt(p[0]**2 + p[1]**2))
    lbg = np.r_[np.zeros(14), 0, 0, 0, 0, 0, landing_window_rad[0], -np.inf, 0.25, 0.45]
    ubg = np.r_[np.full(14, np.inf), 0, 0, np.inf, 0, 0, landing_window_rad[1], -0.1, 0.7, 0.85]
    if fixed_distance:
        # Least joint-velocity ratio r for a target at distance D: the arm's easiest throw.
        vlim = ca.DM(scenario.velocity_limits)
        g = ca.vertcat(g, ca.dot(land, P_d) - P_D, qd / vlim - r, qd / vlim + r)
        lbg = np.r_[lbg, 0, np.full(7, -np.inf), np.zeros(7)]
        ubg = np.r_[ubg, 0, np.zeros(7), np.full(7, np.inf)]
        nlp = {'x': ca.vertcat(q, qd, T, r), 'p': ca.vertcat(P_d, P_z, P_D),
               'f': r + 1e-4 * ca.sumsqr(qd / vmax), 'g': g}
    else:
        nlp = {'x': ca.vertcat(q, qd, T), 'p': ca.vertcat(P_d, P_z),
               'f': -ca.dot(land, P_d) + 1e-4 * ca.sumsqr(qd / vmax), 'g': g}
    solver = ca.nlpsol('throw', 'ipopt', nlp, {'ipopt': {'print_level': 0, 'sb': 'yes', 'max_iter': 400},
                                               'print_time': False})
    lbx = np.r_[model.lowerPositionLimit + 0.05, -vmax, 0.3]
    ubx = np.r_[model.upperPositionLimit - 0.05, vmax, 1.5]
    if fixed_distance:
        lbx, ubx = np.r_[lbx, 0.0], np.r_[ubx, velocity_fraction]
    _THROW_SOLVERS[key] = (solver, lbg, ubg, lbx, ubx, model, X_GB)
    return _THROW_SOLVERS[key]


def easiest_backflip_release(scenario, p_W_target: np.ndarray, velocity_fraction: float = 0.95,
                             landing_window_rad=(np.radians(-35.0), 0.0), max_tilt_rad: float = np.radians(30.0),
                             n_random: int = 8, seed: int = 0):
    """The one-backflip release for the target p_W_target (platform top
    centre, W, m) that needs the least max_i |qd_i| / qd_max_i (same model
    as max_backflip_distance). Returns (ratio, ReleaseState or None, q, qd);
    ratio = inf when none is found within velocity_fraction."""
    solver, lbg, ubg, lbx, ubx, model, X_GB = _throw_solver(scenario, velocity_fraction, landing_window_rad,
                                                           max_tilt_rad, fixed_distance=True)
    p_t = np.asarray(p_W_target, float)
    az = float(np.arctan2(p_t[1], p_t[0]))
    d = np.array([np.cos(az), np.sin(az), 0.0])
    par = np.r_[d, p_t[2] + scenario.bottle.com_z_m, np.hypot(p_t[0], p_t[1])]
    rng = np.random.default_rng(seed)
    seeds = throw_seeds(az) + [rng.uniform(lbx[:7] * 0.9, ubx[:7] * 0.9) for _ in range(n_random)]
    best = (np.inf, None)
    for s in seeds:
        x0 = np.r_[s, rng.uniform(lbx[7:14], ubx[7:14]) * 0.5, 0.7, velocity_fraction]
        sol = solver(x0=x0, p=par, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        if solver.stats()['success'] and float(sol['x'][-1]) < best[0]:
            best = (float(sol['x'][-1]), np.asarray(sol['x']).ravel())
    ratio, x = best
    if x is None:
        return np.inf, None, None, None
    return ratio, _release_from(model, X_GB, scenario, x[:7], x[7:14], float(x[14])), x[:7], x[7:14]


def _release_from(model, X_GB, scenario, q, qd, T):
    import pinocchio as pin

    from bottleflip_core.release_state import ReleaseState
    data = model.createData()
    fid = model.getFrameId(rm.TCP_FRAME)
    pin.forwardKinematics(model, data, q, qd)
    pin.updateFramePlacements(model, data)
    X_WG = data.oMf[fid].homogeneous
    V = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    X_WB = X_WG @ X_GB
    p_cm = X_WB[:3, :3] @ [0, 0, scenario.bottle.com_z_m] + X_WB[:3, 3]
    v_cm = V.linear + np.cross(V.angular, p_cm - X_WG[:3, 3])
    return ReleaseState(X_WB=X_WB, w_WB=V.angular.copy(), v_WBcm=v_cm, p_WBcm=p_cm, flight_time=T,
                        meta={'source': 'release_reach', 'q': q, 'qd': qd})


def max_backflip_distance(scenario, z_target_m: float, azimuth_rad: float, velocity_fraction: float = 0.85,
                          landing_window_rad=(np.radians(-35.0), 0.0), max_tilt_rad: float = np.radians(30.0),
                          n_random: int = 12, seed: int = 0):
    """Arm-side reach of a one-backflip throw: the largest horizontal
    distance D (m, from the base axis, along azimuth_rad) at which the
    ballistic COM of a bottle released by the arm reaches the platform height
    z_target_m (top, W), with the arm within velocity_fraction of its joint
    velocity limits (and room to run up / brake), bottle tilt <= max_tilt,
    no spin, and the landing angle th0 + |w| T - 2 pi inside
    landing_window_rad (backflip lands under-rotated). A simple landing
    proxy: the release planner's landing model is the judge.
    Returns (D, ReleaseState or None, q (rad), qd (rad/s))."""
    import pinocchio as pin

    from bottleflip_core.release_state import ReleaseState
    solver, lbg, ubg, lbx, ubx, model, X_GB = _throw_solver(scenario, velocity_fraction,
                                                           landing_window_rad, max_tilt_rad)
    d = np.array([np.cos(azimuth_rad), np.sin(azimuth_rad), 0.0])
    par = np.r_[d, z_target_m + scenario.bottle.com_z_m]
    rng = np.random.default_rng(seed)
    seeds = throw_seeds(azimuth_rad) + [rng.uniform(lbx[:7] * 0.9, ubx[:7] * 0.9) for _ in range(n_random)]
    best = (-np.inf, None)
    for s in seeds:
        x0 = np.r_[s, rng.uniform(lbx[7:14], ubx[7:14]) * 0.5, 0.7]
        sol = solver(x0=x0, p=par, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        if solver.stats()['success'] and -float(sol['f']) > best[0]:
            best = (-float(sol['f']), np.asarray(sol['x']).ravel())
    D, x = best
    if x is None:
        return 0.0, None, None, None
    q, qd, T = x[:7], x[7:14], float(x[14])
    data = model.createData()
    fid = model.getFrameId(rm.TCP_FRAME)
    pin.forwardKinematics(model, data, q, qd)
    pin.updateFramePlacements(model, data)
    X_WG = data.oMf[fid].homogeneous
    V = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    X_WB = X_WG @ X_GB
    p_cm = X_WB[:3, :3] @ [0, 0, scenario.bottle.com_z_m] + X_WB[:3, 3]
    v_cm = V.linear + np.cross(V.angular, p_cm - X_WG[:3, 3])
    rel = ReleaseState(X_WB=X_WB, w_WB=V.angular.copy(), v_WBcm=v_cm, p_WBcm=p_cm, flight_time=T,
                       meta={'source': 'release_reach.max_backflip_distance', 'q': q, 'qd': qd})
    p_land = p_cm + v_cm * T + 0.5 * np.array([0.0, 0.0, -9.81]) * T * T
    return float(np.dot(p_land, d)), rel, q, qd
