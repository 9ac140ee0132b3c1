"""Grasp planning: approach, top-down cap grasp and lift of the bottle.

Waypoints (TCP frame G, see docs/ARCHITECTURE.md):
  start q -> pre-grasp (gripper open, TCP `pregrasp_height_m` above the grasp
  point along the bottle axis; joint-space move) -> grasp (straight Cartesian
  descent along the axis, TCP at z_B = cap top - `tcp_below_cap_top_m`) ->
  close (hold while the fingers travel at the gripper's speed and the force
  builds) -> lift (straight up in W by `lift_height_m`).

Each segment is a joint path q(s), s in [0, 1] (natural cubic spline through
IK samples of the Cartesian line, or a straight joint-space line), timed by a
rest-to-rest quintic s(t) whose duration is the smallest one that keeps the
joint velocities and accelerations inside a fraction of the profile's limits
and the TCP speed/acceleration inside the near-bottle bounds. Knots carry
exact q, qd, qdd of that timing, so the simulator's quintic Hermite sampling
reproduces it.

Frames: W world (robot base, z up), G gripper_tcp, B bottle (origin at the
base-disc centre, z_B towards the cap). Units SI. No ROS import.
"""
from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field, fields, replace

import numpy as np
import pinocchio as pin

from bottleflip_core import robot_model as rm
from bottleflip_core.scenario import ARM_JOINT_NAMES, Scenario
from bottleflip_core.trajectory import GripperEvent, JointTrajectoryData, quintic_hermite

from bottleflip_planner.grasp.grasp_family import R_x
from bottleflip_planner.kinematics import fk, solve_ik

# Rest-to-rest quintic s(t) = 10 tau^3 - 15 tau^4 + 6 tau^5: peak ds/dtau and
# |d2s/dtau2|.
QUINTIC_PEAK_VEL = 15.0 / 8.0
QUINTIC_PEAK_ACC = 10.0 / math.sqrt(3.0)
# Radius (m) of the spheres that stand in for the arm links 3..7 in the check
# against the platform top (the iiwa links are about 0.12-0.14 m across).
LINK_RADIUS_M = 0.07
ARM_LINKS_CHECKED = [f'lbr_iiwa_link_{i}' for i in range(3, 8)]
# Geometric checks: one sample per this much joint travel (rad).
CHECK_STEP_RAD = 0.01
# Dense re-check of the timed trajectory (what the 1 kHz controller samples), s.
CHECK_DT_S = 0.002


class GraspInfeasible(ValueError):
    """No grasp plan; `reason` names the bad input or the failed check."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


@dataclass
class GraspOptions:
    """Tunable parameters of plan_grasp (SI units)."""

    open_width_m: float = 0.08           # pad-to-pad opening for the descent
    pregrasp_height_m: float = 0.12      # TCP above the grasp point, along the axis
    tcp_below_cap_top_m: float = 0.01    # grasp depth: TCP below the cap top
    lift_height_m: float = 0.15          # TCP rise after closing (world z)
    approach_limit_fraction: float = 0.5  # of the profile's velocity/acceleration limits
    near_limit_fraction: float = 0.3     # same, for descent and lift
    descent_speed_m_s: float = 0.08      # peak TCP speed while descending
    lift_speed_m_s: float = 0.15         # peak TCP speed while lifting
    cartesian_accel_m_s2: float = 0.5    # peak TCP acceleration near the bottle
    grip_settle_s: float = 0.3           # after the fingers reach the cap: force build-up
    path_step_m: float = 0.005           # spacing of IK samples on Cartesian lines
    knot_dt_s: float = 0.02              # spacing of trajectory knots
    clearance_margin_m: float = 0.003    # open fingers/body vs bottle surface
    joint_limit_margin_rad: float = 0.05  # IK stays this far inside the URDF limits
    platform_margin_m: float = 0.0       # cap axis may be this far outside the platform top
    bottle_height_tolerance_m: float = 0.05  # bottle base vs platform top height
    max_axis_tilt_deg: float = 30.0      # bottle axis vs vertical
    snap_vertical_deg: float = 0.0       # axes tilted less than this are taken as vertical
                                         # (a bottle standing on a flat top; 0 = off)
    max_path_deviation_m: float = 0.002  # TCP from the axis line during the descent
    retreat_height_m: float = 0.05       # if the direct approach collides: rise this far above
                                         # the pre-grasp height first (straight up)
    x_G_sign: int | None = None          # +1 / -1 = x_G along +/- the chosen yaw; None = best
    seed: int = 0                        # IK restarts
    # The gripper turned by this about its pad normal x_G from the top-down grasp (rad;
    # grasp_family): the approach and descent run along the tilted z_G, the bottle stands.
    tilt_rad: float = 0.0


@dataclass
class GraspPlan:
    """A grasp motion. traj: arm joints ARM_JOINT_NAMES (t s, q rad, qd rad/s,
    qdd rad/s^2); gripper_events: [GripperEvent] on traj's time axis;
    q_post_grasp: (7,) rad at the end of the lift; X_GB: bottle in the TCP frame as grasped (4x4, m); t_close: s,
    time of the close command; solve_time: s (wall clock)."""

    traj: JointTrajectoryData
    gripper_events: list      # [GripperEvent]
    q_post_grasp: np.ndarray
    X_GB: np.ndarray
    t_close: float
    solve_time: float
    X_WG_grasp: np.ndarray = field(default_factory=lambda: np.eye(4))
    X_WB: np.ndarray = field(default_factory=lambda: np.eye(4))
    segments: dict = field(default_factory=dict)  # name -> (t0, t1) s
    min_clearance_m: float = math.inf
    x_G_sign: int = -1            # x_G = sign * (radial or yaw direction)


# ---------------------------------------------------------------------------
# Geometry
# ---------------------------------------------------------------------------
def bottle_geometry(scenario: Scenario) -> dict:
    """Bottle profile from the scenario (bottle frame B, m)."""
    b = scenario.bottle
    cap_len, cap_z = b.cap_length_m, b.cap_z_m
    return {
        'body_r': b.body_radius_m, 'body_len': b.body_length_m,
        'neck_r': b.neck_radius_m, 'neck_z': b.neck_z_m,
        'cap_r': b.cap_radius_m, 'cap_z0': cap_z - cap_len / 2,
        'cap_top': cap_z + cap_len / 2,
    }


def bottle_radius_at(geo: dict, z_B: np.ndarray) -> np.ndarray:
    """Radius (m) of the bottle's solid at heights z_B (m, bottle frame); -inf
    where there is no bottle (below the base or above the cap)."""
    z = np.asarray(z_B, float)
    r = np.full(z.shape, -np.inf)
    body = (z >= 0) & (z <= geo['body_len'])
    r[body] = geo['body_r']
    dz = z - geo['neck_z']
    neck = np.abs(dz) <= geo['neck_r']
    r[neck] = np.maximum(r[neck], np.sqrt(np.maximum(geo['neck_r']**2 - dz[neck]**2, 0.0)))
    cap = (z >= geo['cap_z0']) & (z <= geo['cap_top'])
    r[cap] = np.maximum(r[cap], geo['cap_r'])
    return r


def _box_points(center, size, n=(3, 3, 3)) -> np.ndarray:
    """Grid of points (k x 3) filling a box (its faces included)."""
    axes = [np.linspace(c - s / 2, c + s / 2, k) for c, s, k in zip(center, size, n)]
    g = np.meshgrid(*axes, indexing='ij')
    return np.stack([a.ravel() for a in g], axis=1)


@functools.lru_cache(maxsize=16)
def gripper_points(width_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Points of the gripper body and of the two fingers at opening width_m
    (pad-to-pad, m), in the gripper_body frame (m): (body_pts, finger_pts)."""
    bx, by, bz = rm.BODY_SIZE
    body = _box_points((0, 0, bz / 2), rm.BODY_SIZE, (7, 3, 4))
    zc = bz + rm.FINGER_LEN / 2
    fingers = []
    for side in (+1, -1):
        xc = side * (width_m / 2 + rm.FINGER_THICK / 2)
        fingers.append(_box_points((xc, 0, zc), (rm.FINGER_THICK, rm.FINGER_DEPTH, rm.FINGER_LEN),
                                   (2, 3, 8)))
    return body, np.vstack(fingers)


@functools.lru_cache(maxsize=16)
def _gripper_cloud(width_m: float) -> np.ndarray:
    body, fingers = gripper_points(width_m)
    return np.vstack([body, fingers])


def _grasp_frame(axis_W: np.ndarray, x_dir_W: np.ndarray) -> np.ndarray:
    """R_WG with z_G = -axis_W and x_G = x_dir_W made perpendicular to the axis."""
    z_G = -axis_W
    x_G = x_dir_W - (x_dir_W @ z_G) * z_G
    n = np.linalg.norm(x_G)
    if n < 1e-6:
        raise GraspInfeasible('yaw_W: finger direction is parallel to the bottle axis')
    x_G /= n
    y_G = np.cross(z_G, x_G)
    return np.column_stack([x_G, y_G, z_G])


def _pose(R, p) -> np.ndarray:
    X = np.eye(4)
    X[:3, :3] = R
    X[:3, 3] = p
    return X


# ---------------------------------------------------------------------------
# Paths and timing
# ---------------------------------------------------------------------------
class _SplinePath:
    """Natural cubic spline q(s) through joint samples at uniform s in [0, 1]."""

    def __init__(self, Q: np.ndarray):
        self.Q = np.asarray(Q, float)
        n = len(self.Q) - 1
        self.n = n
        self.h = 1.0 / n
        M = np.zeros_like(self.Q)
        if n >= 2:
            A = np.zeros((n - 1, n - 1))
            idx = np.arange(n - 1)
            A[idx, idx] = 4.0
            A[idx[1:], idx[:-1]] = 1.0
            A[idx[:-1], idx[1:]] = 1.0
            rhs = 6.0 / self.h**2 * (self.Q[:-2] - 2 * self.Q[1:-1] + self.Q[2:])
            M[1:-1] = np.linalg.solve(A, rhs)
        self.M = M

    def eval(self, s: np.ndarray):
        """(q, dq/ds, d2q/ds2) at path parameters s (k,) -> three (k, nq)."""
        s = np.clip(np.asarray(s, float), 0.0, 1.0)
        i = np.minimum((s / self.h).astype(int), self.n - 1)
        h = self.h
        a = ((i + 1) * h - s)[:, None]
        b = (s - i * h)[:, None]
        Mi, Mj, yi, yj = self.M[i], self.M[i + 1], self.Q[i], self.Q[i + 1]
        ci = yi / h - Mi * h / 6
        cj = yj / h - Mj * h / 6
        q = Mi * a**3 / (6 * h) + Mj * b**3 / (6 * h) + ci * a + cj * b
        dq = -Mi * a**2 / (2 * h) + Mj * b**2 / (2 * h) - ci + cj
        ddq = Mi * a / h + Mj * b / h
        return q, dq, ddq


def _quintic_s(tau):
    tau = np.clip(tau, 0.0, 1.0)
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    ds = 30 * tau**2 * (1 - tau)**2
    dds = 60 * tau * (1 - tau) * (1 - 2 * tau)
    return s, ds, dds


def _segment_duration(path: _SplinePath, v_max, a_max, length_m=0.0, v_cart=None,
                      a_cart=None, t_min=0.0) -> float:
    """Shortest rest-to-rest quintic duration (s) keeping |qd| <= v_max,
    |qdd| <= a_max (rad/s, rad/s^2, per joint) and, for a Cartesian path of
    length_m, the TCP speed/acceleration under v_cart / a_cart."""
    tau = np.linspace(0.0, 1.0, 401)
    s, ds, dds = _quintic_s(tau)
    _, dq, ddq = path.eval(s)
    # qd = dq ds / T ; qdd = (ddq ds^2 + dq dds) / T^2
    T_v = float(np.max(np.abs(dq * ds[:, None]) / v_max))
    T_a = math.sqrt(float(np.max(np.abs(ddq * ds[:, None]**2 + dq * dds[:, None]) / a_max)))
    T = max(T_v, T_a, t_min)
    if length_m > 0 and v_cart:
        T = max(T, QUINTIC_PEAK_VEL * length_m / v_cart)
    if length_m > 0 and a_cart:
        T = max(T, math.sqrt(QUINTIC_PEAK_ACC * length_m / a_cart))
    return max(T, 1e-3)


def _segment_knots(path: _SplinePath, T: float, knot_dt: float):
    """Knots (t, q, qd, qdd) of path timed by the quintic over T seconds."""
    k = max(2, int(math.ceil(T / knot_dt)) + 1)
    t = np.linspace(0.0, T, k)
    s, ds, dds = _quintic_s(t / T)
    q, dq, ddq = path.eval(s)
    qd = dq * (ds / T)[:, None]
    qdd = ddq * (ds**2 / T**2)[:, None] + dq * (dds / T**2)[:, None]
    return t, q, qd, qdd


def sample_dense(traj: JointTrajectoryData, t: np.ndarray):
    """(q, qd, qdd), each (len(t), n), of traj at times t (s), interpolated
    exactly as JointTrajectoryData.sample does (quintic Hermite between knots
    with qd and qdd), but vectorised. Times must lie in [t0, tN]."""
    ts = traj.t
    k = np.clip(np.searchsorted(ts, t, side='right') - 1, 0, len(ts) - 2)
    h = (ts[k + 1] - ts[k])[:, None]
    s = (np.asarray(t, float)[:, None] - ts[k][:, None]) / h
    return quintic_hermite(traj.q[k], traj.qd[k], traj.qdd[k], traj.q[k + 1], traj.qd[k + 1],
                    traj.qdd[k + 1], h, s)


# ---------------------------------------------------------------------------
# The planner
# ---------------------------------------------------------------------------
_MODEL_CACHE: dict = {}


def _model(scenario: Scenario):
    key = rm.robot_urdf_xml(scenario)
    m = _MODEL_CACHE.get(key)
    if m is None:
        if len(_MODEL_CACHE) > 4:
            _MODEL_CACHE.clear()
        m = rm.pinocchio_model(scenario)
        _MODEL_CACHE[key] = m
    return m


def _as_options(options) -> GraspOptions:
    if options is None:
        return GraspOptions()
    if isinstance(options, GraspOptions):
        return options
    if isinstance(options, dict):
        known = {f.name for f in fields(GraspOptions)}
        bad = sorted(set(options) - known)
        if bad:
            raise GraspInfeasible(f'options: unknown field(s) {bad}, known: {sorted(known)}')
        return replace(GraspOptions(), **options)
    raise GraspInfeasible('options: must be None, a dict or GraspOptions')


def _check_inputs(scenario, p_W_cap, q_start, axis_W, yaw_W, opt, model):
    p = np.asarray(p_W_cap, float).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise GraspInfeasible(f'p_W_cap: must be 3 finite numbers (m, world), got {p_W_cap!r}')
    q = np.asarray(q_start, float).reshape(-1)
    if q.shape != (7,) or not np.all(np.isfinite(q)):
        raise GraspInfeasible(f'q_start: must be 7 finite joint angles (rad), got {q_start!r}')
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    bad = np.flatnonzero((q < lo - 1e-6) | (q > hi + 1e-6))
    if bad.size:
        j = int(bad[0])
        raise GraspInfeasible(f'q_start: {ARM_JOINT_NAMES[j]} = {q[j]:.4f} rad outside '
                              f'[{lo[j]:.4f}, {hi[j]:.4f}]')
    if axis_W is None:
        a = np.array([0.0, 0.0, 1.0])
    else:
        a = np.asarray(axis_W, float).reshape(-1)
        if a.shape != (3,) or not np.all(np.isfinite(a)) or np.linalg.norm(a) < 1e-9:
            raise GraspInfeasible(f'axis_W: must be a finite non-zero 3-vector, got {axis_W!r}')
        a = a / np.linalg.norm(a)
    tilt = math.degrees(math.acos(float(np.clip(a[2], -1, 1))))
    if tilt < opt.snap_vertical_deg:
        a = np.array([0.0, 0.0, 1.0])
    if tilt > opt.max_axis_tilt_deg:
        raise GraspInfeasible(f'axis_W: bottle tilted {tilt:.1f} deg from vertical, '
                              f'allowed [0, {opt.max_axis_tilt_deg:.1f}] deg')
    if yaw_W is not None and not (isinstance(yaw_W, (int, float)) and math.isfinite(yaw_W)):
        raise GraspInfeasible(f'yaw_W: must be a finite angle (rad) or None, got {yaw_W!r}')
    if not (isinstance(opt.tilt_rad, (int, float)) and math.isfinite(opt.tilt_rad)
            and abs(opt.tilt_rad) <= math.pi / 2):
        raise GraspInfeasible(f'options.tilt_rad: must be a finite angle within +-pi/2 rad, got {opt.tilt_rad!r}')
    for name in ('open_width_m', 'pregrasp_height_m', 'lift_height_m', 'descent_speed_m_s',
                 'lift_speed_m_s', 'cartesian_accel_m_s2', 'path_step_m', 'knot_dt_s'):
        v = getattr(opt, name)
        if not (math.isfinite(v) and v > 0):
            raise GraspInfeasible(f'options.{name}: must be > 0, got {v}')
    # The bottle must stand on the start platform.
    geo = bottle_geometry(scenario)
    sp = scenario.start_platform
    c = np.asarray(sp.center_xyz, float)
    half = np.asarray(sp.size_xyz, float)[:2] / 2 + opt.platform_margin_m
    p_WBo = p - a * geo['cap_top']
    d = p_WBo[:2] - c[:2]
    if np.any(np.abs(d) > half):
        raise GraspInfeasible(
            f'p_W_cap: bottle base at x={p_WBo[0]:.3f}, y={p_WBo[1]:.3f} m is off the start '
            f'platform (x in [{c[0] - half[0]:.3f}, {c[0] + half[0]:.3f}], '
            f'y in [{c[1] - half[1]:.3f}, {c[1] + half[1]:.3f}] m)')
    dz = p_WBo[2] - c[2]
    if abs(dz) > opt.bottle_height_tolerance_m:
        z_lo = c[2] + geo['cap_top'] * a[2] - opt.bottle_height_tolerance_m
        z_hi = c[2] + geo['cap_top'] * a[2] + opt.bottle_height_tolerance_m
        raise GraspInfeasible(f'p_W_cap: cap top z = {p[2]:.3f} m is not that of a bottle standing '
                              f'on the start platform (z in [{z_lo:.3f}, {z_hi:.3f}] m)')
    open_max = scenario.gripper.max_width_m
    if not 2 * geo['cap_r'] + 2 * opt.clearance_margin_m < opt.open_width_m <= open_max:
        raise GraspInfeasible(f'options.open_width_m: {opt.open_width_m} m must exceed the cap '
                              f'diameter {2 * geo["cap_r"]:.3f} m and be at most {open_max} m')
    return p, q, a, geo


def _ik_line(model, X_W_from, X_W_to, q_seed, lo, hi, opt, what):
    """IK samples along the straight TCP line from X_W_from to X_W_to (same
    orientation), warm-started one from the next."""
    L = float(np.linalg.norm(X_W_to[:3, 3] - X_W_from[:3, 3]))
    n = max(2, int(math.ceil(L / opt.path_step_m)))
    Q = [q_seed]
    q = q_seed
    for k in range(1, n + 1):
        X = X_W_from.copy()
        X[:3, 3] = X_W_from[:3, 3] + (X_W_to[:3, 3] - X_W_from[:3, 3]) * k / n
        r = solve_ik(model, rm.TCP_FRAME, X, q, lo, hi, restarts=0, seed=opt.seed)
        if not r.success:
            raise GraspInfeasible(f'{what}: IK failed at {100 * k / n:.0f}% of the line '
                                  f'(error {r.pos_err_m * 1000:.2f} mm, {r.rot_err_rad:.4f} rad)')
        jump = float(np.max(np.abs(r.q - q)))
        if jump > 0.1:
            raise GraspInfeasible(f'{what}: joint path jumps {jump:.3f} rad between samples '
                                  f'(near a singularity or a joint limit)')
        Q.append(r.q)
        q = r.q
    return np.array(Q), L


def _clearance(model, data, q, width_m, X_BW, geo, z_top, check_bottle):
    """Smallest clearances (m) at configuration q: (bottle, platform).
    Bottle: open gripper/body points vs the bottle surface (positive = free).
    Platform: arm links (spheres) and gripper points above the platform top."""
    pin.framesForwardKinematics(model, data, q)
    X_WGb = data.oMf[model.getFrameId(rm.GRIPPER_BODY)]
    pts = _gripper_cloud(float(width_m)) @ X_WGb.rotation.T + X_WGb.translation
    plat = float(np.min(pts[:, 2])) - z_top
    for name in ARM_LINKS_CHECKED:
        plat = min(plat, float(data.oMf[model.getFrameId(name)].translation[2]) - LINK_RADIUS_M - z_top)
    bot = math.inf
    if check_bottle:
        pB = pts @ X_BW[:3, :3].T + X_BW[:3, 3]
        r = bottle_radius_at(geo, pB[:, 2])
        inside = np.isfinite(r)
        if np.any(inside):
            d = np.hypot(pB[inside, 0], pB[inside, 1]) - r[inside]
            bot = float(np.min(d))
        # Above the cap top: distance to the cap's top disc.
        above = pB[:, 2] > geo['cap_top']
        if np.any(above):
            rad = np.hypot(pB[above, 0], pB[above, 1])
            dz = pB[above, 2] - geo['cap_top']
            dr = np.maximum(rad - geo['cap_r'], 0.0)
            bot = min(bot, float(np.min(np.hypot(dz, dr))))
    return bot, plat


def _check_path(ctx, name, path: _SplinePath, widths, check_bottle: bool) -> float:
    """Clearance along a joint path at finger widths `widths` (m): raises
    GraspInfeasible on contact with the platform top or (check_bottle) the
    bottle; returns the smallest bottle clearance (m)."""
    model, data, X_BW, geo, z_top, opt = ctx
    travel = float(np.max(np.abs(np.diff(path.Q, axis=0)).sum(axis=0)))   # rad, worst joint
    n = max(20, int(math.ceil(travel / CHECK_STEP_RAD)), 4 * len(path.Q))
    worst = math.inf
    s_grid = np.linspace(0.0, 1.0, n)
    Q, _, _ = path.eval(s_grid)
    for s, q in zip(s_grid, Q):
        for w in widths:
            bot, plat = _clearance(model, data, q, w, X_BW, geo, z_top, check_bottle)
            if plat < 0:
                raise GraspInfeasible(f'{name}: robot {-plat * 1000:.1f} mm below the platform top '
                                      f'at {100 * s:.0f}% of the segment')
            if bot < opt.clearance_margin_m:
                raise GraspInfeasible(f'{name}: open gripper (width {w * 1000:.0f} mm) within '
                                      f'{bot * 1000:.1f} mm of the bottle (need '
                                      f'{opt.clearance_margin_m * 1000:.1f} mm) at {100 * s:.0f}% '
                                      f'of the segment')
            worst = min(worst, bot)
    return worst


def plan_grasp(scenario: Scenario, p_W_cap: np.ndarray, q_start: np.ndarray, axis_W=None,
               yaw_W: float | None = None, options=None) -> GraspPlan:
    """Plan approach, top-down grasp of the cap, and lift.

    p_W_cap: (3,) cap TOP centre in world W, m. q_start: (7,) arm joints, rad
    (ARM_JOINT_NAMES order), the state the trajectory starts from (t = 0).
    axis_W: bottle axis z_B in W (default vertical). yaw_W: direction (rad,
    about world z) of the finger closing axis x_G projected on the horizontal
    plane; None puts the fingers in the vertical plane through the robot base
    and the bottle (the throw's plane), x_G pointing towards or away from the
    base, whichever needs less joint motion. options: GraspOptions or a dict
    of its fields. Raises GraspInfeasible(reason) when the inputs are bad or no
    collision-free plan within the limits exists."""
    t_wall = time.perf_counter()
    opt = _as_options(options)
    model = _model(scenario)
    p_cap, q0, axis, geo = _check_inputs(scenario, p_W_cap, q_start, axis_W, yaw_W, opt, model)
    lo = model.lowerPositionLimit + opt.joint_limit_margin_rad
    hi = model.upperPositionLimit - opt.joint_limit_margin_rad

    # Bottle frame and grasp pose.
    p_WBo = p_cap - axis * geo['cap_top']
    z_GB = geo['cap_top'] - opt.tcp_below_cap_top_m       # TCP height on the bottle axis
    p_WG = p_WBo + axis * z_GB
    if yaw_W is None:
        radial = np.array([p_WBo[0], p_WBo[1], 0.0])
        if np.linalg.norm(radial) < 0.05:
            raise GraspInfeasible('p_W_cap: bottle is over the robot base, no radial direction')
        x_dir = radial / np.linalg.norm(radial)
    else:
        x_dir = np.array([math.cos(yaw_W), math.sin(yaw_W), 0.0])
    signs = [opt.x_G_sign] if opt.x_G_sign in (1, -1) else [-1, 1]

    candidates, reasons = [], []
    for sign in signs:
        R_WG = _grasp_frame(axis, sign * x_dir)
        if opt.tilt_rad:
            R_WG = R_WG @ R_x(-opt.tilt_rad)
        X_WPre = _pose(R_WG, p_WG - R_WG[:, 2] * opt.pregrasp_height_m)
        r = solve_ik(model, rm.TCP_FRAME, X_WPre, q0, lo, hi, restarts=12, seed=opt.seed)
        if not r.success:
            reasons.append(f'x_G sign {sign:+d}: pre-grasp pose unreachable '
                           f'(error {r.pos_err_m * 1000:.1f} mm, {math.degrees(r.rot_err_rad):.2f} deg)')
            continue
        cost = float(np.max(np.abs(r.q - q0) / scenario.velocity_limits))
        candidates.append((cost, sign, R_WG, r.q))
    for _, sign, R_WG, q_pre in sorted(candidates, key=lambda c: c[0]):
        try:
            plan = _plan_with_grasp_frame(scenario, model, opt, geo, q0, p_WBo, p_WG, axis, R_WG,
                                          q_pre, lo, hi)
        except GraspInfeasible as e:
            reasons.append(f'x_G sign {sign:+d}: {e.reason}' if len(signs) > 1 else e.reason)
            continue
        plan.x_G_sign = sign
        plan.solve_time = time.perf_counter() - t_wall
        return plan
    raise GraspInfeasible('; '.join(reasons))


def _plan_with_grasp_frame(scenario, model, opt, geo, q0, p_WBo, p_WG, axis, R_WG, q_pre,
                           lo, hi) -> GraspPlan:
    """The motion for one grasp orientation R_WG (TCP at p_WG, W, m) whose
    pre-grasp IK solution q_pre is known; raises GraspInfeasible."""
    data = model.createData()
    z_top = float(scenario.p_W_start[2])
    X_WG = _pose(R_WG, p_WG)
    X_WPre = _pose(R_WG, p_WG - R_WG[:, 2] * opt.pregrasp_height_m)     # back along the approach z_G
    # x_B = x_G, z_B = axis (top-down: -z_G)
    R_WB = R_WG @ R_x(opt.tilt_rad) @ np.diag([1.0, -1.0, -1.0])
    X_WB = _pose(R_WB, p_WBo)
    X_BW = np.linalg.inv(X_WB)
    X_GB = np.linalg.inv(X_WG) @ X_WB

    # Joint paths: (retreat,) approach, descent, lift. Clearance is geometry
    # only, so each path is checked on a dense grid of its parameter s before
    # it is timed.
    width_open = opt.open_width_m
    width_max = scenario.gripper.max_width_m
    ctx = (model, data, X_BW, geo, z_top, opt)
    Q_desc, L_desc = _ik_line(model, X_WPre, X_WG, q_pre, lo, hi, opt, 'descent')
    q_grasp = Q_desc[-1]
    p_desc = _SplinePath(Q_desc)
    clear_desc = _check_path(ctx, 'descent', p_desc, (width_open,), True)
    X_WLift = X_WG.copy()
    X_WLift[2, 3] += opt.lift_height_m
    Q_lift, L_lift = _ik_line(model, X_WG, X_WLift, q_grasp, lo, hi, opt, 'lift')
    p_lift = _SplinePath(Q_lift)
    cap_width = 2 * geo['cap_r']
    _check_path(ctx, 'lift', p_lift, (cap_width,), False)

    # The gripper may start anywhere between closed and fully open.
    widths_start = (width_open, width_max)
    pre_segments = []
    p_app = _SplinePath(np.array([q0, q_pre]))
    try:
        clear_app = _check_path(ctx, 'approach', p_app, widths_start, True)
        pre_segments.append(('approach', p_app, 0.0, 'far'))
    except GraspInfeasible as direct:
        # Start near the bottle or low: first straight up, then across.
        X_WS = fk(model, rm.TCP_FRAME, q0)
        X_WR = X_WS.copy()
        X_WR[2, 3] = max(X_WS[2, 3], X_WPre[2, 3]) + opt.retreat_height_m
        try:
            Q_ret, L_ret = _ik_line(model, X_WS, X_WR, q0, lo, hi, opt, 'retreat')
            p_ret = _SplinePath(Q_ret)
            c1 = _check_path(ctx, 'retreat', p_ret, widths_start, True)
            p_app = _SplinePath(np.array([Q_ret[-1], q_pre]))
            c2 = _check_path(ctx, 'approach', p_app, widths_start, True)
        except GraspInfeasible as via:
            raise GraspInfeasible(f'{direct.reason}; via a retreat: {via.reason}') from None
        clear_app = min(c1, c2)
        pre_segments += [('retreat', p_ret, L_ret, 'near'), ('approach', p_app, 0.0, 'far')]

    v_lim, a_lim = scenario.velocity_limits, scenario.acceleration_limits
    g = scenario.gripper
    speed = g.speed_m_s
    t_open = width_open / speed + 0.1   # worst case: opening from closed
    fa, fn = opt.approach_limit_fraction, opt.near_limit_fraction
    plan_segments = []
    for name, path, L, zone in pre_segments:
        if zone == 'far':
            T = _segment_duration(path, fa * v_lim, fa * a_lim)
        else:
            T = _segment_duration(path, fn * v_lim, fn * a_lim, L, opt.lift_speed_m_s,
                                  opt.cartesian_accel_m_s2)
        plan_segments.append((name, path, T))
    # The fingers must be open before the descent starts.
    T_pre = sum(T for _, _, T in plan_segments)
    if T_pre < t_open:
        name, path, T = plan_segments[-1]
        plan_segments[-1] = (name, path, T + t_open - T_pre)
    T_desc = _segment_duration(p_desc, fn * v_lim, fn * a_lim, L_desc, opt.descent_speed_m_s,
                               opt.cartesian_accel_m_s2)
    T_lift = _segment_duration(p_lift, fn * v_lim, fn * a_lim, L_lift, opt.lift_speed_m_s,
                               opt.cartesian_accel_m_s2)
    T_close = (width_open - cap_width) / speed + opt.grip_settle_s
    plan_segments += [('descent', p_desc, T_desc), ('close', None, T_close), ('lift', p_lift, T_lift)]

    # Assemble knots (segments meet at rest, so junction knots coincide).
    ts, qs, qds, qdds = [np.zeros(1)], [q0[None]], [np.zeros((1, 7))], [np.zeros((1, 7))]
    t_off = 0.0
    segments = {}
    for name, path, T in plan_segments:
        if path is None:   # hold
            t, q = np.array([0.0, T]), np.vstack([qs[-1][-1]] * 2)
            qd = qdd = np.zeros((2, 7))
        else:
            t, q, qd, qdd = _segment_knots(path, T, opt.knot_dt_s)
        ts.append(t[1:] + t_off), qs.append(q[1:]), qds.append(qd[1:]), qdds.append(qdd[1:])
        segments[name] = (t_off, t_off + T)
        t_off += T
    t_close = segments['close'][0]
    traj = JointTrajectoryData(list(ARM_JOINT_NAMES), np.concatenate(ts), np.vstack(qs),
                               np.vstack(qds), np.vstack(qdds),
                               meta={'source': 'grasp', 'segments': dict(segments)})

    # Checks on the executed (interpolated) motion, densely sampled.
    t_dense = np.arange(0.0, traj.duration, CHECK_DT_S)
    q_d, qd_d, qdd_d = sample_dense(traj, t_dense)
    for what, val, lim in (('velocity', qd_d, v_lim), ('acceleration', qdd_d, a_lim)):
        over = np.abs(val) / lim
        if np.max(over) > 1.0 + 1e-6:
            i, j = np.unravel_index(int(np.argmax(over)), over.shape)
            raise GraspInfeasible(f'timing: {what} of {ARM_JOINT_NAMES[j]} = {val[i, j]:.3f} '
                                  f'exceeds the limit {lim[j]:.3f} at t = {t_dense[i]:.3f} s')
    ta, tb = segments['descent']
    tcp_id = model.getFrameId(rm.TCP_FRAME)
    in_desc = np.flatnonzero((t_dense >= ta) & (t_dense <= tb))
    p_tcp = np.empty((len(in_desc), 3))
    for n, i in enumerate(in_desc):
        pin.framesForwardKinematics(model, data, q_d[i])
        p_tcp[n] = data.oMf[tcp_id].translation
    approach = -R_WG[:, 2]                    # the descent line through the grasp point (top-down: the axis)
    dev = np.linalg.norm(np.cross(p_tcp - p_WG, approach), axis=1)
    if dev.size and np.max(dev) > opt.max_path_deviation_m:
        i = int(np.argmax(dev))
        raise GraspInfeasible(f'descent: TCP {dev[i] * 1000:.2f} mm off the bottle axis '
                              f'at t = {t_dense[in_desc[i]]:.3f} s')

    force = g.grip_force_n
    events = [GripperEvent(0.0, 'open', width_open, force), GripperEvent(t_close, 'close', cap_width, force)]
    return GraspPlan(traj=traj, gripper_events=events, q_post_grasp=Q_lift[-1].copy(), X_GB=X_GB,
                     t_close=t_close, solve_time=0.0, X_WG_grasp=X_WG,
                     X_WB=X_WB, segments=segments, min_clearance_m=min(clear_app, clear_desc))
