"""Swing trajectory optimisation: from rest at the post-grasp configuration to
the release state (bottle pose and spatial velocity at one instant), then
braking to rest, within the arm's and the grasp's limits. No ROS import.

Formulation (CasADi + IPOPT, the NLP built once per scenario/profile/grasp/
options and cached; the release state and start configuration are
parameters):
* Knots k = 0..N of (q, qd, qdd) with constant jerk on every interval: q is
  cubic between knots, which is exactly what the simulator's quintic Hermite
  interpolation of (q, qd, qdd) knots reproduces (a cubic is a quintic).
* Intervals: n_swing of length h_swing (free) up to the release knot, one
  fixed "coast" interval (the bottle leaves the opening fingers), n_brake of
  length h_brake (free) to rest.
* Constraints: start at rest at q_start; release knot: TCP pose = X_WB X_BG
  and TCP spatial velocity = the bottle's (rigid grasp); end at rest; joint
  position/velocity/acceleration bounds at knots and mid-interval; joint
  torques (RNEA with gripper, and the bottle until release) at knots; grasp
  wrench utilisation (grasp_wrench.py) at the swing knots; clearance >=
  margin (soft-min of all sphere pairs, collision_model.py) at all knots; in
  the coast interval the cap stays between the pads (x_G, y_G) while the
  bottle flies ballistically.
* Grasp wrench also at mid-interval; bottle spin about its own axis bounded
  (|w . z_G| <= max_spin_rad_s, z_B for a tilted grasp): the simulated pads creep under spin.
* Cost: integral of squared normalised joint acceleration + jerk + time +
  spin + the pad wrench at release ("unloaded release": the bottle is nearly
  ballistic when the pads open, so the separation instant matters little).
* Release configuration: the least joint-velocity (q, qd) for the release
  twist (release_reach.py: IK seeds + null space + refinement, both bottle
  yaws, the wrist-turned twins, and the release planner's own q_release if it
  hands one over in release.meta).
After the solve every limit is re-checked densely (every check_dt_s along
the interpolated trajectory); violations tighten the violated limit and the
NLP is re-solved from the previous solution (at most max_repairs times), else
SwingInfeasible names the violated limit. The arm after release is checked
against the bottle's predicted flight (flight_clearance.py); a plan that
comes within flight_clearance_margin_m of it moves on to the next release
configuration.

Frames: W world (robot base, z up), G gripper_tcp, B bottle. Units SI.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np
import pinocchio as pin

from bottleflip_core import robot_model as rm
from bottleflip_core.scenario import ARM_JOINT_NAMES
from bottleflip_core.trajectory import JointTrajectoryData, sample_knots

from bottleflip_planner.casadi_compile import compiled
from bottleflip_planner.grasp.grasp_family import is_tilted
from bottleflip_planner.swing.collision_model import ClearanceFunctions, build_collision_model
from bottleflip_planner.swing.flight_clearance import FlightClearance
from bottleflip_planner.swing.grasp_wrench import GraspCapacity, grasp_utilisation_squared, grasp_wrench_G
from bottleflip_planner.kinematics import CasadiKinematics
from bottleflip_core.release_state import ReleaseState
from bottleflip_core.rotations import rotation_about

GRAVITY_W_M_S2 = np.array([0.0, 0.0, -9.81])


def default_X_GB() -> np.ndarray:
    """The top-down cap grasp: bottle frame B in the TCP frame G (4x4, m):
    p_GB = (0, 0, 0.18), R_GB = diag(1, -1, -1)."""
    X = np.eye(4)
    X[:3, :3] = np.diag([1.0, -1.0, -1.0])
    X[2, 3] = 0.18
    return X


class SwingInfeasible(RuntimeError):
    """No swing satisfies the limits; `reason` names the violated limit."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


@dataclass(frozen=True)
class SwingOptions:
    """Options of plan_swing (durations s, distances m, ratios 1)."""

    n_swing: int = 20               # intervals from start to release
    n_brake: int = 8                # intervals from the coast to rest
    coast_s: float = 0.03           # fixed interval after release (0: none)
    coast_tolerance_m: float = 0.004  # cap drift between the pads during the coast
    swing_time_bounds_s: tuple = (0.35, 2.0)
    brake_time_bounds_s: tuple = (0.15, 1.2)
    clearance_margin_m: float = 0.03
    softmin_sharpness_per_m: float = 400.0
    grasp_safety_factor: float = 1.5   # capacity / demand >= this
    twist_capacity_factor: float = 0.25  # derating of the x_G twist capacity (see _SwingProblem)
    release_force_max_n: float | None = None  # hard bound on |pad force| at release (None: only the cost)
    weight_release_force: float = 0.3         # cost on the pad wrench at release (unloaded release)
    release_torque_max_nm: float = 0.2
    # Hard bound on the pad torque about the flip axis y_G at release (N m; None:
    # none). That torque vanishes while the pads open, over a time that jitters by
    # ~0.3 ms, so it sets the scatter of the bottle's pitch rate in flight.
    release_pitch_torque_max_nm: float | None = 0.03
    max_spin_rad_s: float = 1.5          # |w . z_G| while holding
    weight_spin: float = 0.05
    grasp_check_midpoints: bool = True   # grasp wrench also at mid-interval in the NLP
    torque_fraction: float = 0.95      # of the profile's torque limits
    velocity_fraction: float = 0.95    # of the profile velocity limits (the sim controller brakes at 1.0)
    acceleration_fraction: float = 1.0
    position_margin_rad: float = 0.02  # inside the URDF joint limits
    weight_jerk: float = 1e-4
    weight_time: float = 0.5
    check_dt_s: float = 0.002
    # After release: the arm and the opening fingers against the bottle's predicted flight
    # (flight_clearance.py), sampled every flight_check_dt_s for flight_check_horizon_s.
    # 0: no predicted contact (the cap's covering spheres stand 4 mm proud of the cap); the
    # cap, still between the pads when the coast ends, is the nearest: 4.8-5.8 mm in plans.
    flight_clearance_margin_m: float = 0.0
    flight_check_dt_s: float = 0.005
    flight_check_horizon_s: float = 0.3   # by then the bottle is > 0.9 m past the arm's reach
    max_repairs: int = 2
    allow_bottle_yaw_flip: bool = True  # the bottle is axisymmetric: B and B*Rz(pi) are one state
    max_iter: int = 250
    max_cpu_time_s: float = 2.0         # per IPOPT solve
    hessian_approximation: str = 'limited-memory'   # or 'exact' (fewer iterations, slower ones)
    max_candidates: int = 2             # release configurations tried
    n_random_seeds: int = 16            # random IK seeds of the release configuration search
    release_pos_tol_m: float = 1e-4
    release_rot_tol_rad: float = 1e-3
    release_vel_tol: float = 1e-3      # m/s and rad/s
    # False: the release configuration by local refinement (reach.release_configuration)
    # from q_start, home_q and the release planner's own (release.meta q_release, for the
    # bottle yaw it holds) instead of the global search (release_configuration_search:
    # 16 random IK seeds, 1-2 s); the search runs when the meta holds no matching pair or
    # the best needs more than velocity_fraction (planner.yaml throw.release_configuration).
    release_configuration_search: bool = True


@dataclass
class SwingPlan:
    """A planned swing. traj: arm trajectory (ARM_JOINT_NAMES, knots of q, qd,
    qdd for quintic interpolation), t from the swing's start (s); t_release:
    release instant (s); X_WB_release: the bottle pose the plan releases at
    (may be the given X_WB turned by pi about z_B: the same physical state);
    solve_time: wall time of plan_swing (s); diagnostics: dense-check results."""

    traj: JointTrajectoryData
    t_release: float
    solve_time: float
    X_WB_release: np.ndarray
    q_release: np.ndarray
    qd_release: np.ndarray
    diagnostics: dict = field(default_factory=dict)


# ---------------------------------------------------------------------------
def _se3(X):
    return pin.SE3(np.asarray(X[:3, :3]), np.asarray(X[:3, 3]))


def _rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def ballistic_point_W(release: ReleaseState, p_B: np.ndarray, t: float,
                      gravity_W=GRAVITY_W_M_S2) -> np.ndarray:
    """World position (m) at time t (s) after release of the point fixed at
    p_B (m, bottle frame) of a free bottle: COM ballistic, constant angular
    velocity (valid for rotation about a principal axis, as in a flip)."""
    X = release.X_WB
    r_W = X[:3, :3] @ np.asarray(p_B, float) + X[:3, 3] - release.p_WBcm
    p_cm = release.p_WBcm + release.v_WBcm * t + 0.5 * np.asarray(gravity_W) * t * t
    return p_cm + rotation_about(release.w_WB, float(np.linalg.norm(release.w_WB)) * t) @ r_W


class _SwingProblem:
    """The cached NLP for one (scenario profile, grasp, options). The held
    bottle's mass and COM height are NLP parameters (the last two of params()):
    an identified bottle reuses the NLP of the nominal one (_BottleProblem)."""

    def __init__(self, scenario, X_GB, opts: SwingOptions):
        self.opts = opts
        self.scenario = scenario.copy()
        self.model = rm.pinocchio_model(scenario)
        self.kin = CasadiKinematics(self.model)
        self.X_GB = np.asarray(X_GB, float)
        # the held bottle's axis in G where the grasp is tilted about the pad normal (None: -z_G)
        self.axis_G = ca.DM(self.X_GB[:3, 2]) if is_tilted(self.X_GB) else None
        cap = GraspCapacity.from_scenario(scenario, X_GB)
        # The twist about the pad normal (x_G) is the weak axis: PyBullet's pad-cap contact
        # resists it far less than the line-contact model (measured slip), so it is derated.
        self.cap = replace(cap, twist_x_nm=cap.twist_x_nm * opts.twist_capacity_factor)
        b = scenario.bottle
        self.m_b = b.mass_kg
        self.p_Bcm = np.array([0.0, 0.0, b.com_z_m])
        self.I_Bcm = np.diag(np.asarray(b.inertia_com_kg_m2, float))
        self.vmax = scenario.velocity_limits
        self.tmax = scenario.torque_limits
        self.amax = scenario.acceleration_limits
        self.qlo = np.asarray(self.model.lowerPositionLimit, float)
        self.qhi = np.asarray(self.model.upperPositionLimit, float)
        cm = build_collision_model(scenario)
        self.flight = FlightClearance(self.kin, cm, scenario)
        self.clear_b = ClearanceFunctions(self.kin, cm, X_GB, with_bottle=True)
        self.clear_nb = ClearanceFunctions(self.kin, cm, X_GB, with_bottle=False)
        self.n1 = opts.n_swing
        self.nc = 1 if opts.coast_s > 0 else 0
        self.n2 = opts.n_brake
        self.N = self.n1 + self.nc + self.n2
        self._build()

    # -- helpers --------------------------------------------------------------
    def interval_lengths(self, h1, h2):
        return [h1] * self.n1 + [self.opts.coast_s] * self.nc + [h2] * self.n2

    def _softmin(self, d):
        beta = self.opts.softmin_sharpness_per_m
        d = ca.fmax(d, -0.5)
        return -ca.log(ca.sum1(ca.exp(-beta * d)) + np.exp(-beta * 1.0)) / beta

    def _build(self):
        o, n, N = self.opts, 7, self.N
        Q = ca.SX.sym('Q', n, N + 1)
        QD = ca.SX.sym('QD', n, N + 1)
        QDD = ca.SX.sym('QDD', n, N + 1)
        h1 = ca.SX.sym('h1')
        h2 = ca.SX.sym('h2')
        x = ca.vertcat(ca.vec(Q), ca.vec(QD), ca.vec(QDD), h1, h2)
        # Parameters: q_start, R_WG*, p_WG*, v_WG*, w_WG*, cap at the coast mid/end, margins.
        P_q0 = ca.SX.sym('q0', n)
        P_R = ca.SX.sym('R', 3, 3)
        P_p = ca.SX.sym('p', 3)
        P_v = ca.SX.sym('v', 3)
        P_w = ca.SX.sym('w', 3)
        P_cap = ca.SX.sym('cap', 3, 2)
        P_marg = ca.SX.sym('marg', 4)   # clearance margin, torque fraction, grasp u^2 max, vel fraction
        P_bot = ca.SX.sym('bottle', 2)  # held bottle: mass (kg), COM height on its axis (m)
        p = ca.vertcat(P_q0, ca.vec(P_R), P_p, P_v, P_w, ca.vec(P_cap), P_marg, P_bot)
        m_b, p_Bcm = P_bot[0], ca.vertcat(0.0, 0.0, P_bot[1])
        self.np_ = p.shape[0]
        g, lbg, ubg, labels = [], [], [], []

        def add(expr, lo, hi, label):
            expr = ca.vec(expr)
            m = expr.shape[0]
            g.append(expr)
            lbg.extend(np.broadcast_to(lo, (m,)).tolist())
            ubg.extend(np.broadcast_to(hi, (m,)).tolist())
            labels.extend([label] * m)

        hs = self.interval_lengths(h1, h2)
        vmax, amax = ca.DM(self.vmax), ca.DM(self.amax)
        cost = 0
        rnea = self.kin.inverse_dynamics()
        pose = self.kin.frame_pose(rm.TCP_FRAME)
        vel = self.kin.frame_velocity(rm.TCP_FRAME)
        acc = self.kin.frame_acceleration(rm.TCP_FRAME)
        qs_, vs_ = ca.SX.sym('q', n), ca.SX.sym('qd', n)
        J_tcp = ca.Function('J_tcp', [qs_], [ca.jacobian(ca.vertcat(*vel(qs_, vs_)), vs_)])

        def held_torque(q, v, a, R, F, nG):
            # Joint torques holding the bottle: the arm's own plus J^T of the pads' wrench on
            # the bottle (F, nG about the TCP in G; its reaction loads the gripper).
            return rnea(q, v, a) + ca.mtimes(J_tcp(q).T, ca.vertcat(ca.mtimes(R, F), ca.mtimes(R, nG)))
        add(Q[:, 0] - P_q0, 0, 0, 'start configuration')
        add(QD[:, 0], 0, 0, 'start at rest')
        add(QDD[:, 0], 0, 0, 'start at rest')
        for k in range(N):
            h = hs[k]
            q0, v0, a0 = Q[:, k], QD[:, k], QDD[:, k]
            q1, v1, a1 = Q[:, k + 1], QD[:, k + 1], QDD[:, k + 1]
            add(q1 - q0 - h * v0 - h**2 / 3 * a0 - h**2 / 6 * a1, 0, 0, 'integration')
            add(v1 - v0 - h / 2 * (a0 + a1), 0, 0, 'integration')
            qm = q0 + h / 2 * v0 + h**2 * (5 * a0 + a1) / 48
            vm = v0 + h * (3 * a0 + a1) / 8
            add(qm, self.qlo + o.position_margin_rad, self.qhi - o.position_margin_rad,
                'joint position limit')
            add(vm / vmax - P_marg[3], -np.inf, 0, 'joint velocity limit')
            add(vm / vmax + P_marg[3], 0, np.inf, 'joint velocity limit')
            if k < self.n1 and o.grasp_check_midpoints:
                am = (a0 + a1) / 2
                R, _ = pose(qm)
                lin, ang = vel(qm, vm)
                a_lin, a_ang = acc(qm, vm, am)
                F, nG = grasp_wrench_G(R, a_lin, ang, a_ang, self.X_GB, m_b, p_Bcm, self.I_Bcm)
                add(grasp_utilisation_squared(F, nG, self.cap) - P_marg[2], -np.inf, 0,
                    'grasp wrench (slip)')
            an0, an1 = a0 / amax, a1 / amax
            cost += h * ca.sumsqr(an0 + an1) / 4 + h * (ca.sumsqr(an0) + ca.sumsqr(an1)) / 4
            cost += o.weight_jerk * ca.sumsqr(an1 - an0) / h
        cost += o.weight_time * (self.n1 * h1 + self.n2 * h2)
        for k in range(N + 1):
            qk, vk, ak = Q[:, k], QD[:, k], QDD[:, k]
            add(vk / vmax - P_marg[3], -np.inf, 0, 'joint velocity limit')
            add(vk / vmax + P_marg[3], 0, np.inf, 'joint velocity limit')
            held = k <= self.n1
            if held:
                R, _ = pose(qk)
                lin, ang = vel(qk, vk)
                a_lin, a_ang = acc(qk, vk, ak)
                F, nG = grasp_wrench_G(R, a_lin, ang, a_ang, self.X_GB, m_b, p_Bcm, self.I_Bcm)
                tau = held_torque(qk, vk, ak, R, F, nG)
            else:
                tau = rnea(qk, vk, ak)
            add(tau / ca.DM(self.tmax) - P_marg[1], -np.inf, 0, 'joint torque limit')
            add(tau / ca.DM(self.tmax) + P_marg[1], 0, np.inf, 'joint torque limit')
            d = (self.clear_b if held else self.clear_nb).fn(qk)
            add(self._softmin(d) - P_marg[0], 0, np.inf, 'clearance')
            if held:
                # Spinning the held bottle about its own axis is useless motion (it is
                # axisymmetric) and makes the simulated pads creep: penalise and bound it.
                # (the bottle axis is -z_G for the top-down grasp, R_GB z_B for a tilted one)
                spin = ca.dot(ang, R[:, 2] if self.axis_G is None else ca.mtimes(R, self.axis_G))
                add(spin, -o.max_spin_rad_s, o.max_spin_rad_s, 'bottle spin about its axis')
                cost += o.weight_spin * spin**2 * (h1 if k < self.n1 else 0.0)
                add(grasp_utilisation_squared(F, nG, self.cap) - P_marg[2], -np.inf, 0,
                    'grasp wrench (slip)')
        # Release knot.
        kr = self.n1
        # Unloaded release: the pads should carry (almost) nothing when they open, so the
        # bottle is already ballistic and the exact separation instant hardly matters.
        R, _ = pose(Q[:, kr])
        lin, ang = vel(Q[:, kr], QD[:, kr])
        a_lin, a_ang = acc(Q[:, kr], QD[:, kr], QDD[:, kr])
        F, nG = grasp_wrench_G(R, a_lin, ang, a_ang, self.X_GB, m_b, p_Bcm, self.I_Bcm)
        weight_n = m_b * 9.81
        cost += o.weight_release_force * (ca.sumsqr(F) / weight_n**2 + ca.sumsqr(nG) / (0.1 * weight_n)**2)
        if o.release_pitch_torque_max_nm is not None:
            add(nG[1], -o.release_pitch_torque_max_nm, o.release_pitch_torque_max_nm,
                'release pitch torque (unloaded release)')
        if o.release_force_max_n is not None:
            add(ca.sumsqr(F), 0, o.release_force_max_n**2, 'release force (unloaded release)')
            add(ca.sumsqr(nG), 0, o.release_torque_max_nm**2, 'release force (unloaded release)')
        R, pG = pose(Q[:, kr])
        lin, ang = vel(Q[:, kr], QD[:, kr])
        add(pG - P_p, 0, 0, 'release position')
        E = ca.mtimes(P_R.T, R)
        add(ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]) / 2, 0, 0,
            'release orientation')
        add(ca.trace(E), 1.0, np.inf, 'release orientation')
        add(lin - P_v, 0, 0, 'release velocity')
        add(ang - P_w, 0, 0, 'release angular velocity')
        # Coast: the cap (the bottle point at the TCP at release) stays between the pads.
        if self.nc:
            hcs = o.coast_s
            q0, v0, a0 = Q[:, kr], QD[:, kr], QDD[:, kr]
            q1, a1 = Q[:, kr + 1], QDD[:, kr + 1]
            qm = q0 + hcs / 2 * v0 + hcs**2 * (5 * a0 + a1) / 48
            for j, qq in enumerate((qm, q1)):
                Rc, pc = pose(qq)
                rel = ca.mtimes(Rc.T, P_cap[:, j] - pc)
                tol = o.coast_tolerance_m
                add(rel[:2], -tol, tol, 'coast: cap leaves the pads sideways')
                add(rel[2], -tol, np.inf, 'coast: cap pushed into the palm')
        add(QD[:, N], 0, 0, 'end at rest')
        add(QDD[:, N], 0, 0, 'end at rest')
        G = ca.vertcat(*g)
        self.lbg, self.ubg, self.labels = np.array(lbg), np.array(ubg), labels
        n_pts = N + 1
        self.nx = x.shape[0]
        lbx = np.concatenate([np.tile(self.qlo + o.position_margin_rad, n_pts),
                              np.tile(-self.vmax * 1.0, n_pts),
                              np.tile(-self.amax * o.acceleration_fraction, n_pts),
                              [o.swing_time_bounds_s[0] / self.n1, o.brake_time_bounds_s[0] / self.n2]])
        ubx = np.concatenate([np.tile(self.qhi - o.position_margin_rad, n_pts),
                              np.tile(self.vmax * 1.0, n_pts),
                              np.tile(self.amax * o.acceleration_fraction, n_pts),
                              [o.swing_time_bounds_s[1] / self.n1, o.brake_time_bounds_s[1] / self.n2]])
        self.lbx, self.ubx = lbx, ubx
        nlp = {'x': x, 'p': p, 'f': cost, 'g': G}
        ipopt = {'print_level': 0, 'max_iter': o.max_iter, 'tol': 1e-6,
                 'acceptable_tol': 1e-4, 'acceptable_iter': 5, 'constr_viol_tol': 1e-6,
                 'mu_strategy': 'adaptive', 'sb': 'yes', 'max_cpu_time': o.max_cpu_time_s}
        if o.hessian_approximation != 'exact':
            ipopt['hessian_approximation'] = o.hessian_approximation
        self.solver = ca.nlpsol('swing', 'ipopt', nlp, {'ipopt': ipopt, 'print_time': False})
        # Dense-check function: torques (held / released) and grasp utilisations at one sample.
        qs, vs, as_ = ca.SX.sym('q', n), ca.SX.sym('qd', n), ca.SX.sym('qdd', n)
        R, _ = pose(qs)
        lin, ang = vel(qs, vs)
        a_lin, a_ang = acc(qs, vs, as_)
        F, nG = grasp_wrench_G(R, a_lin, ang, a_ang, self.X_GB, m_b, p_Bcm, self.I_Bcm)
        self.check_bottle_fn = ca.Function('check', [qs, vs, as_, P_bot],
                                           [held_torque(qs, vs, as_, R, F, nG), rnea(qs, vs, as_),
                                            grasp_utilisation_squared(F, nG, self.cap)])
        self.bottle = np.array([self.m_b, self.p_Bcm[2]])
        self.check_fn = self.bound_check_fn(self.bottle)
        self.G_fn = ca.Function('G', [x, p], [G])
        self._dense = None

    def dense_fns(self) -> dict:
        """The dense check's per-sample functions as compiled code (casadi_compile; built on
        first use, cached on disk): 'check' (q, qd, qdd, bottle) -> (held torques, free
        torques, grasp utilisations squared) and 'clear_b' / 'clear_nb' q -> the least
        clearance over every pair, held / after release."""
        if self._dense is None:
            q = ca.SX.sym('q', 7)
            self._dense = {
                'check': compiled(ca.Function('bf_swing_check', self.check_bottle_fn.sx_in(),
                                              self.check_bottle_fn.call(self.check_bottle_fn.sx_in()))),
                'clear_b': compiled(ca.Function('bf_clear_held', [q], [ca.mmin(self.clear_b.fn(q))])),
                'clear_nb': compiled(ca.Function('bf_clear_free', [q], [ca.mmin(self.clear_nb.fn(q))]))}
        return self._dense

    # -- packing --------------------------------------------------------------
    def pack(self, Q, QD, QDD, h1, h2):
        return np.concatenate([Q.ravel(), QD.ravel(), QDD.ravel(), [h1, h2]])

    def unpack(self, x):
        n, m = 7, self.N + 1
        x = np.asarray(x).ravel()
        Q = x[:n * m].reshape(m, n)
        QD = x[n * m:2 * n * m].reshape(m, n)
        QDD = x[2 * n * m:3 * n * m].reshape(m, n)
        return Q, QD, QDD, float(x[-2]), float(x[-1])

    def params(self, q0, X_WG, v_WG, w_WG, caps, margins):
        return np.concatenate([q0, X_WG[:3, :3].T.ravel(), X_WG[:3, 3], v_WG, w_WG,
                               np.asarray(caps).ravel(), margins, self.bottle])

    def bound_check_fn(self, bottle):
        """The dense-check function (q, qd, qdd) -> (held torques, free torques, grasp
        utilisations squared) for the bottle (mass kg, COM height m)."""
        n = 7
        q, v, a = ca.MX.sym('q', n), ca.MX.sym('qd', n), ca.MX.sym('qdd', n)
        return ca.Function('check', [q, v, a], self.check_bottle_fn(q, v, a, ca.DM(np.asarray(bottle, float))))


class _BottleProblem:
    """A _SwingProblem's NLP with one held bottle (its mass and COM height as the NLP
    parameters, the dense check and the release wrench evaluated with them); every
    other attribute is the shared problem's."""

    def __init__(self, base: _SwingProblem, mass_kg: float, com_z_m: float):
        self._base = base
        self.m_b = float(mass_kg)
        self.p_Bcm = np.array([0.0, 0.0, float(com_z_m)])
        self.bottle = np.array([self.m_b, float(com_z_m)])
        self.check_fn = base.bound_check_fn(self.bottle)

    def params(self, q0, X_WG, v_WG, w_WG, caps, margins):
        return np.concatenate([self._base.params(q0, X_WG, v_WG, w_WG, caps, margins)[:-2], self.bottle])

    def __getattr__(self, name):
        return getattr(self._base, name)


_PROBLEMS: dict = {}
_BOTTLE_PROBLEMS: dict = {}


def _bottle_shape_key(bottle) -> str:
    """The bottle's key without what the NLP takes as parameters (mass, COM height) or
    does not use (the water model: the swing holds the bottle as one rigid body)."""
    import hashlib
    import json
    d = bottle.to_dict()
    for k in ('mass_kg', 'com_z_m', 'water'):
        d.pop(k, None)
    return hashlib.sha256(json.dumps(d, sort_keys=True, separators=(',', ':'), default=repr).encode()).hexdigest()


def _problem(scenario, X_GB, opts) -> _SwingProblem:
    # A measured grasp a few mm / deg off the nominal one reuses the nominal NLP (the
    # dynamics, grasp and clearance terms barely change; the release pose target uses the
    # exact X_GB): a rebuild costs seconds.
    X_nom = default_X_GB()
    dR = X_nom[:3, :3].T @ np.asarray(X_GB)[:3, :3]
    ang = np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1))
    ang_pi = np.arccos(np.clip((np.trace(_rot_z(np.pi)[:3, :3] @ dR) - 1) / 2, -1, 1))
    if np.linalg.norm(np.asarray(X_GB)[:3, 3] - X_nom[:3, 3]) < 0.005 and min(ang, ang_pi) < np.radians(3):
        X_GB = X_nom if ang <= ang_pi else X_nom @ _rot_z(np.pi)
    sc = scenario
    key = (sc.robot.key(), sc.gripper.key(), _bottle_shape_key(sc.bottle), sc.start_platform.key(),
           sc.target_platform.key(), sc.floor.key(), np.asarray(X_GB).round(9).tobytes(), opts)
    if key not in _PROBLEMS:
        _PROBLEMS[key] = _SwingProblem(scenario, X_GB, opts)
    base = _PROBLEMS[key]
    bottle = (float(sc.bottle.mass_kg), float(sc.bottle.com_z_m))
    if bottle == tuple(base.bottle):
        return base
    bkey = (key, bottle)
    if bkey not in _BOTTLE_PROBLEMS:
        if len(_BOTTLE_PROBLEMS) > 64:      # identified bottles: one per throw; keep the cache small
            _BOTTLE_PROBLEMS.clear()
        _BOTTLE_PROBLEMS[bkey] = _BottleProblem(base, *bottle)
    return _BOTTLE_PROBLEMS[bkey]


def _quintic_segment(q0, v0, a0, q1, v1, a1, T, ts):
    """Samples (q, qd, qdd) of the quintic from (q0,v0,a0) to (q1,v1,a1) in T s."""
    from bottleflip_core.trajectory import quintic_hermite
    out = [quintic_hermite(q0, v0, a0, q1, v1, a1, T, s) for s in np.asarray(ts) / T]
    return (np.array([o[0] for o in out]), np.array([o[1] for o in out]), np.array([o[2] for o in out]))


def _release_velocity_joints(model, q, V_des, vmax):
    """Joint velocities (rad/s) giving TCP spatial velocity V_des = [v; w] (W)
    with the least sum of (qd_i / vmax_i)^2."""
    d = model.createData()
    pin.computeJointJacobians(model, d, q)
    J = pin.getFrameJacobian(model, d, model.getFrameId(rm.TCP_FRAME), pin.LOCAL_WORLD_ALIGNED)
    Winv = np.diag(vmax**2)
    return Winv @ J.T @ np.linalg.solve(J @ Winv @ J.T + 1e-9 * np.eye(6), V_des)


# ---------------------------------------------------------------------------
def tcp_release_target(release: ReleaseState, X_GB: np.ndarray):
    """TCP pose X_WG (4x4) and spatial velocity (v_WG m/s, w_WG rad/s, W)
    that hold the bottle at the release state with the grasp X_GB."""
    X_WG = release.X_WB @ np.linalg.inv(X_GB)
    w = np.asarray(release.w_WB, float)
    v = np.asarray(release.v_WBcm, float) + np.cross(w, X_WG[:3, 3] - release.p_WBcm)
    return X_WG, v, w


def dense_check(problem: _SwingProblem, traj: JointTrajectoryData, t_release: float,
                dt: float) -> dict:
    """Evaluate every limit along the interpolated trajectory (the simulator's
    quintic Hermite) every dt s and at the knots: joint positions, velocities,
    accelerations, torques (with the bottle until t_release, s), grasp
    utilisation (until release) and clearances. Returns the worst values;
    ratios are demand / limit."""
    ts = np.unique(np.concatenate([np.arange(0.0, traj.duration + 1e-12, dt), traj.t]))
    Q, QD, QDD = sample_knots(traj, ts)
    held = ts <= t_release + 1e-9
    n = len(ts)
    fns = problem.dense_fns()
    tau_b, tau_f, u2 = (np.asarray(a) for a in fns['check'].map(n)(Q.T, QD.T, QDD.T, problem.bottle))
    tau = np.where(held[None, :], tau_b, tau_f)
    u = np.sqrt(np.maximum(u2[:, held], 0.0)) if np.any(held) else np.zeros((3, 1))
    res = {'n_samples': int(n),
           'min_position_margin_rad': float(np.min(np.minimum(Q - problem.qlo, problem.qhi - Q))),
           'max_velocity_ratio': float(np.max(np.abs(QD) / problem.vmax)),
           'max_acceleration_ratio': float(np.max(np.abs(QDD) / problem.amax)),
           'max_torque_ratio': float(np.max(np.abs(tau) / problem.tmax[:, None])),
           'max_torque_nm': np.max(np.abs(tau), axis=1).tolist(),
           'max_grasp_friction_ratio': float(u[0].max()),
           'max_grasp_normal_ratio': float(u[1].max()),
           'max_grasp_pitch_ratio': float(u[2].max()),
           'max_grasp_ratio': float(u.max()),
           'min_clearance_m': np.inf, 'min_clearance_pair': ''}
    for flag, cf, fmin in ((True, problem.clear_b, fns['clear_b']), (False, problem.clear_nb, fns['clear_nb'])):
        sel = held == flag
        if not np.any(sel):
            continue
        # The least clearance over the pairs per sample (compiled); the pair's name from
        # the full vector at the worst sample only.
        dmin = np.asarray(fmin.map(int(sel.sum()))(Q[sel].T)).ravel()
        j = int(np.argmin(dmin))
        if dmin[j] < res['min_clearance_m']:
            res['min_clearance_m'] = float(dmin[j])
            res['min_clearance_pair'] = cf.labels[int(np.argmin(np.asarray(cf.fn(Q[sel][j])).ravel()))]
            res['min_clearance_t_s'] = float(ts[sel][j])
    return res


def _violations(res: dict, p: _SwingProblem, o: SwingOptions) -> list:
    """(limit name, amount) of every violated limit in a dense-check result."""
    out = []
    tol = 1e-3
    if res['min_position_margin_rad'] < -1e-6:
        out.append(('joint position limit', -res['min_position_margin_rad']))
    if res['max_velocity_ratio'] > 1 + tol:
        out.append(('joint velocity limit', res['max_velocity_ratio'] - 1))
    if res['max_acceleration_ratio'] > 1 + tol:
        out.append(('joint acceleration limit', res['max_acceleration_ratio'] - 1))
    if res['max_torque_ratio'] > 1 + tol:
        out.append(('joint torque limit', res['max_torque_ratio'] - 1))
    if res['max_grasp_ratio'] > 1 / o.grasp_safety_factor + tol:
        out.append(('grasp wrench (slip)', res['max_grasp_ratio'] * o.grasp_safety_factor - 1))
    if res['min_clearance_m'] < o.clearance_margin_m - 2e-3:
        out.append(('clearance', o.clearance_margin_m - res['min_clearance_m']))
    if res.get('min_flight_clearance_m', np.inf) < o.flight_clearance_margin_m:
        out.append(('flight clearance', o.flight_clearance_margin_m - res['min_flight_clearance_m']))
    return out


def _unloaded_release_qdd(p: _SwingProblem, q, qd, w_WG):
    """Joint accelerations (rad/s^2, least norm) at the release configuration
    for which the held bottle is ballistic: COM acceleration g, no angular
    acceleration (the pads carry nothing)."""
    m, d = p.model, p.model.createData()
    fid = m.getFrameId(rm.TCP_FRAME)
    pin.forwardKinematics(m, d, q, qd, np.zeros(7))
    pin.computeJointJacobians(m, d, q)
    pin.updateFramePlacements(m, d)
    drift = pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
    J = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
    R = d.oMf[fid].rotation
    r_W = R @ (p.X_GB[:3, :3] @ p.p_Bcm + p.X_GB[:3, 3])       # TCP -> COM
    # a_cm = a_G + w x (w x r) = g  (alpha = 0)
    a_G = GRAVITY_W_M_S2 - np.cross(w_WG, np.cross(w_WG, r_W))
    A = np.concatenate([a_G, np.zeros(3)]) - np.concatenate([drift.linear, drift.angular])
    return np.linalg.lstsq(J, A, rcond=None)[0]


def _initial_guess(p: _SwingProblem, q_start, q_rel, qd_rel, qdd_rel=None):
    """Wind-up guess: rest-to-rest quintic from q_start to a wind-up
    configuration q_w = q_rel - qd_rel T_b / 2, then a constant-acceleration
    run-up of T_b to (q_rel, qd_rel), a coast at qd_rel, and a quintic brake
    to rest. Knots are resampled on the NLP's grid."""
    o = p.opts
    lo, hi = p.qlo + 0.05, p.qhi - 0.05
    T_b = float(np.max(np.abs(qd_rel) / (0.5 * p.amax)))
    T_b = max(T_b, 0.15)
    q_w = np.clip(q_rel - qd_rel * T_b / 2, lo, hi)
    T_a = float(np.max(np.abs(q_w - q_start) / (0.6 * p.vmax))) * 1.875 + 0.1
    T1 = float(np.clip(T_a + T_b, o.swing_time_bounds_s[0] + 1e-3, o.swing_time_bounds_s[1] - 1e-3))
    T_a = max(T1 - T_b, 0.05)
    ts = np.linspace(0, T1, p.n1 + 1)
    Q1, QD1, QDD1 = [], [], []
    for t in ts:
        if t <= T_a:
            q, qd, qdd = _quintic_segment(q_start, 0 * q_start, 0 * q_start, q_w, 0 * q_w, 0 * q_w, T_a, [t])
            q, qd, qdd = q[0], qd[0], qdd[0]
        else:
            tb = min(t - T_a, T_b)
            # Constant acceleration from q_w at rest reaching q_rel, qd_rel at T_b (when q_w was not clipped).
            acc = (qd_rel - 0) / T_b
            q = q_w + 0.5 * acc * tb**2
            qd = acc * tb
            qdd = acc
        Q1.append(q)
        QD1.append(qd)
        QDD1.append(qdd)
    Q1[-1], QD1[-1] = q_rel, qd_rel
    if qdd_rel is not None:
        QDD1[-1] = np.clip(qdd_rel, -p.amax, p.amax)
    T2 = float(np.clip(np.max(np.abs(qd_rel) / (0.5 * p.amax)), o.brake_time_bounds_s[0] + 0.05,
                       o.brake_time_bounds_s[1] - 0.05))
    hc = o.coast_s if p.nc else 0.0
    q_c = q_rel + qd_rel * hc
    q_end = np.clip(q_c + qd_rel * T2 / 2, lo, hi)
    parts_q, parts_qd, parts_qdd = [np.array(Q1)], [np.array(QD1)], [np.array(QDD1)]
    if p.nc:
        parts_q.append(q_c[None])
        parts_qd.append(qd_rel[None])
        parts_qdd.append(np.zeros((1, 7)))
    ts2 = np.linspace(0, T2, p.n2 + 1)[1:]
    q2, qd2, qdd2 = _quintic_segment(q_c, qd_rel, 0 * q_c, q_end, 0 * q_c, 0 * q_c, T2, ts2)
    parts_q.append(q2)
    parts_qd.append(qd2)
    parts_qdd.append(qdd2)
    return np.vstack(parts_q), np.vstack(parts_qd), np.vstack(parts_qdd), T1 / p.n1, T2 / p.n2


def _matches_release(p: _SwingProblem, q, qd, X_WG, v, w, tol: float = 1e-5) -> bool:
    """Whether (q rad, qd rad/s) puts the TCP at X_WG with twist (v, w)."""
    d = p.model.createData()
    fid = p.model.getFrameId(rm.TCP_FRAME)
    pin.forwardKinematics(p.model, d, q, qd)
    pin.updateFramePlacements(p.model, d)
    V = pin.getFrameVelocity(p.model, d, fid, pin.LOCAL_WORLD_ALIGNED)
    return (np.abs(d.oMf[fid].homogeneous - X_WG).max() < tol and np.abs(V.linear - v).max() < tol
            and np.abs(V.angular - w).max() < tol)


def _release_candidates(p: _SwingProblem, q_start, release, X_GB, opts, home_q):
    """Release configurations (q, qd) for the release TCP pose and twist (both
    bottle yaws if allowed) with the least joint-velocity ratio, ranked by
    that ratio (plus a small preference for configurations near q_start)."""
    from bottleflip_planner.release import release_configuration_search
    from bottleflip_planner.release.reach import release_configuration
    yaws = [0.0, np.pi] if opts.allow_bottle_yaw_flip else [0.0]
    cands = []
    local_yaw = None if opts.release_configuration_search else _handed_over_yaw(p, release, X_GB, yaws)
    for yaw in yaws:
        if local_yaw is not None and yaw != local_yaw:
            continue            # the other yaw's candidates are the twins below
        rel = replace(release, X_WB=release.X_WB @ _rot_z(yaw))
        X_WG, v, w = tcp_release_target(rel, X_GB)
        if local_yaw is not None:
            # Local: the release NLP's configuration has no room to run up and brake;
            # refine (least velocity ratio with that room) from the seeds the global
            # search finds its best from (q_start, home_q) and from the NLP's own, each
            # also with the wrist turned (reach.release_configuration).
            found = release_configuration(p.scenario, X_WG, v, w,
                                          [q_start, home_q, np.asarray(release.meta['q_release'], float)],
                                          position_margin_rad=opts.position_margin_rad + 0.03)
            for ratio, q, qd in found:
                if not any(np.linalg.norm(q - c[7]) < 0.05 for c in cands):
                    cands.append((ratio + 0.1 * np.linalg.norm(q - q_start), ratio, yaw, rel, X_WG, v, w, q, qd))
            continue
        seeds = [q_start, home_q]
        # A release planner that modelled the arm hands over its configuration (meta).
        for key in ('q_release', 'q'):
            q_meta = release.meta.get(key) if isinstance(release.meta, dict) else None
            if q_meta is not None and np.shape(q_meta) == (7,):
                seeds.insert(0, np.asarray(q_meta, float))
                break
        found = release_configuration_search(p.scenario, X_WG, v, w, seeds,
                                             n_random=opts.n_random_seeds,
                                             position_margin_rad=opts.position_margin_rad + 0.03)
        q_m = release.meta.get('q_release') if isinstance(release.meta, dict) else None
        qd_m = release.meta.get('qd_release') if isinstance(release.meta, dict) else None
        if q_m is not None and qd_m is not None and np.shape(q_m) == (7,) and np.shape(qd_m) == (7,):
            q_m, qd_m = np.asarray(q_m, float), np.asarray(qd_m, float)
            if _matches_release(p, q_m, qd_m, X_WG, v, w):
                found = [(float(np.max(np.abs(qd_m) / p.vmax)), q_m, qd_m)] + list(found)
        for ratio, q, qd in found:
            if any(np.linalg.norm(q - c[7]) < 0.05 for c in cands):
                continue
            score = ratio + 0.1 * np.linalg.norm(q - q_start)
            cands.append((score, ratio, yaw, rel, X_WG, v, w, q, qd))
    if len(yaws) == 2 and not is_tilted(X_GB):
        # Twins: the same arm configuration with the wrist turned by pi holds the
        # other bottle yaw with identical joint velocities (B*Rz(pi) is the same bottle).
        # Not for a grasp tilted about the pad normal: there the bottle axis is not z_G, and
        # turning the wrist about z_G holds the tilt negated, not the other yaw.
        rels = {yaw: replace(release, X_WB=release.X_WB @ _rot_z(yaw)) for yaw in yaws}
        for c in list(cands):
            yaw2 = np.pi - c[2]
            for dq7 in (np.pi, -np.pi):
                q2 = c[7].copy()
                q2[6] += dq7
                if not (p.qlo[6] + opts.position_margin_rad < q2[6] < p.qhi[6] - opts.position_margin_rad):
                    continue
                if any(np.linalg.norm(q2 - d[7]) < 0.05 for d in cands):
                    continue
                X_WG, v, w = tcp_release_target(rels[yaw2], X_GB)
                score = c[1] + 0.1 * np.linalg.norm(q2 - q_start)
                cands.append((score, c[1], yaw2, rels[yaw2], X_WG, v, w, q2, c[8].copy()))
    cands.sort(key=lambda c: c[0])
    if local_yaw is not None and (not cands or cands[0][1] > opts.velocity_fraction):
        return _release_candidates(p, q_start, release, X_GB, replace(opts, release_configuration_search=True),
                                   home_q)
    return cands


def _handed_over_yaw(p: _SwingProblem, release, X_GB, yaws):
    """The bottle yaw (of `yaws`, rad) for which the release planner's own
    (q_release, qd_release) in release.meta holds the release; None if none does."""
    meta = release.meta if isinstance(release.meta, dict) else {}
    q_m, qd_m = meta.get('q_release'), meta.get('qd_release')
    if q_m is None or qd_m is None or np.shape(q_m) != (7,) or np.shape(qd_m) != (7,):
        return None
    for yaw in yaws:
        X_WG, v, w = tcp_release_target(replace(release, X_WB=release.X_WB @ _rot_z(yaw)), X_GB)
        if _matches_release(p, np.asarray(q_m, float), np.asarray(qd_m, float), X_WG, v, w):
            return yaw
    return None


def plan_swing(scenario, q_start: np.ndarray, release: ReleaseState, X_GB: np.ndarray | None = None,
               options: SwingOptions | None = None) -> SwingPlan:
    """Plan the swing from rest at q_start (7,) rad (holding the bottle with
    the grasp X_GB, 4x4 B in G; default default_X_GB()) to `release`
    (world frame W) and braking to rest. Returns a SwingPlan whose trajectory
    passed the dense limit check; raises SwingInfeasible(reason) otherwise.

    First tries an unloaded release (pad force <= options.release_force_max_n
    and pitch torque <= options.release_pitch_torque_max_nm at the release
    instant, robust to the release timing); if that fails, plans without
    them (diagnostics['unloaded_release'] says which)."""
    t0 = time.perf_counter()
    opts = options or SwingOptions()
    try:
        plan = _plan_swing_once(scenario, q_start, release, X_GB, opts)
        plan.diagnostics['unloaded_release'] = (opts.release_force_max_n is not None
                                                or opts.release_pitch_torque_max_nm is not None)
    except SwingInfeasible as e:
        unloaded = opts.release_force_max_n is not None or opts.release_pitch_torque_max_nm is not None
        if not unloaded or not e.reason.startswith('optimisation failed'):
            raise
        plan = _plan_swing_once(scenario, q_start, release, X_GB,
                                replace(opts, release_force_max_n=None, release_pitch_torque_max_nm=None))
        plan.diagnostics['unloaded_release'] = False
    plan.solve_time = time.perf_counter() - t0
    return plan


def _plan_swing_once(scenario, q_start: np.ndarray, release: ReleaseState, X_GB: np.ndarray | None,
                     opts: SwingOptions) -> SwingPlan:
    """Plan the swing from rest at q_start (7,) rad (holding the bottle with
    the grasp X_GB, 4x4 B in G; default default_X_GB()) to `release`
    (world frame W) and braking to rest. Returns a SwingPlan whose trajectory
    passed the dense limit check; raises SwingInfeasible(reason) otherwise."""
    t0 = time.perf_counter()
    X_GB = default_X_GB() if X_GB is None else np.asarray(X_GB, float)
    q_start = np.asarray(q_start, float).ravel()
    if q_start.shape != (7,) or not np.all(np.isfinite(q_start)):
        raise SwingInfeasible('q_start: needs 7 finite joint angles (rad)')
    p = _problem(scenario, X_GB, opts)
    if np.any(q_start < p.qlo) or np.any(q_start > p.qhi):
        raise SwingInfeasible('q_start: outside the joint position limits')
    t_build = time.perf_counter() - t0
    cands = _release_candidates(p, q_start, release, X_GB, opts, scenario.home_q)
    if not cands:
        raise SwingInfeasible('release pose: the TCP pose X_WB X_BG is not reachable within the '
                              'joint position limits')
    t_ik = time.perf_counter() - t0 - t_build
    last_reason = None
    n_solves = 0
    usable = [c for c in cands if c[1] <= opts.velocity_fraction]
    if not usable:
        cands = cands[:1]
    else:
        cands = usable
    for (score, ratio, yaw, rel, X_WG, v, w, q_rel, qd_rel) in cands[:opts.max_candidates]:
        if ratio > opts.velocity_fraction:
            last_reason = (f'joint velocity limit: the release twist needs {ratio:.2f} x the joint '
                           f'velocity limits even at the best release configuration')
            continue
        caps = [ballistic_point_W(rel, X_GB[:3, :3].T @ -X_GB[:3, 3], t)
                for t in (opts.coast_s / 2, opts.coast_s)]
        margins = {'clearance': opts.clearance_margin_m, 'torque': opts.torque_fraction,
                   'grasp': 1.0 / opts.grasp_safety_factor, 'velocity': opts.velocity_fraction}
        qdd_rel = _unloaded_release_qdd(p, q_rel, qd_rel, w) if opts.weight_release_force > 0 else None
        x0 = p.pack(*_initial_guess(p, q_start, q_rel, qd_rel, qdd_rel))
        for repair in range(opts.max_repairs + 1):
            par = p.params(q_start, X_WG, v, w, caps,
                           [margins['clearance'], margins['torque'], margins['grasp']**2,
                            margins['velocity']])
            sol = p.solver(x0=x0, p=par, lbx=p.lbx, ubx=p.ubx, lbg=p.lbg, ubg=p.ubg)
            n_solves += 1
            stats = p.solver.stats()
            x = np.asarray(sol['x']).ravel()
            G = np.asarray(sol['g']).ravel()
            viol = np.maximum(p.lbg - G, 0) + np.maximum(G - p.ubg, 0)
            if not stats['success'] and viol.max() > 1e-5:
                i = int(np.argmax(viol))
                last_reason = (f'optimisation failed ({stats["return_status"]}): most violated '
                               f'constraint: {p.labels[i]} (by {viol[i]:.3g})')
                break
            Q, QD, QDD, h1, h2 = p.unpack(x)
            hs = p.interval_lengths(h1, h2)
            t = np.concatenate([[0.0], np.cumsum(hs)])
            traj = JointTrajectoryData(list(ARM_JOINT_NAMES), t, Q, QD, QDD,
                                       meta={'source': 'swing.plan_swing'})
            t_rel = float(t[p.n1])
            res = dense_check(p, traj, t_rel, opts.check_dt_s)
            res.update(p.flight(traj, t_rel, rel, opts.coast_s, opts.flight_check_dt_s,
                                opts.flight_check_horizon_s))
            bad = _violations(res, p, opts)
            if any(name == 'flight clearance' for name, _ in bad):
                # The NLP does not see the flight: another release configuration may.
                last_reason = (f"the arm after release comes within {res['min_flight_clearance_m'] * 1e3:.0f} mm "
                               f"of the flying bottle ({res['min_flight_clearance_pair']}, "
                               f"{res['min_flight_clearance_t_s']:.3f} s after release)")
                break
            if not bad:
                res.update({'ipopt_status': stats['return_status'], 'ipopt_iterations': stats['iter_count'],
                            'n_solves': n_solves, 'repairs': repair, 'bottle_yaw_flipped': bool(yaw),
                            'swing_duration_s': t_rel, 'total_duration_s': float(t[-1]),
                            'build_time_s': t_build, 'ik_time_s': t_ik, 'cost': float(sol['f'])})
                res.update(_release_errors(p, Q[p.n1], QD[p.n1], QDD[p.n1], X_WG, v, w))
                return SwingPlan(traj, t_rel, time.perf_counter() - t0, rel.X_WB.copy(),
                                 Q[p.n1].copy(), QD[p.n1].copy(), res)
            last_reason = '; '.join(f'{name} violated between knots (by {amt:.3g})' for name, amt in bad)
            for name, amt in bad:
                if name == 'joint velocity limit':
                    margins['velocity'] *= 1 / (1 + amt) * 0.995
                elif name == 'joint torque limit':
                    margins['torque'] *= 1 / (1 + amt) * 0.99
                elif name == 'grasp wrench (slip)':
                    margins['grasp'] *= 1 / (1 + amt) * 0.99
                elif name == 'clearance':
                    margins['clearance'] += amt + 0.005
            x0 = x
    raise SwingInfeasible(last_reason or 'no release configuration candidate')


def swing_problem(scenario, X_GB=None, options: SwingOptions | None = None) -> _SwingProblem:
    """The cached swing problem plan_swing uses for this scenario, grasp X_GB
    (4x4, B in G; None = nominal) and options (its model, limits, collision and
    flight-clearance functions; the NLP itself is built with it, once)."""
    X_GB = default_X_GB() if X_GB is None else np.asarray(X_GB, float)
    return _problem(scenario, X_GB, options or SwingOptions())


def verify_swing(problem: _SwingProblem, traj: JointTrajectoryData, t_release: float, release: ReleaseState,
                 X_WG, v_WG, w_WG, opts: SwingOptions) -> tuple:
    """Every check plan_swing applies to a solved swing, on any trajectory:
    the dense check (joint position, velocity, acceleration, torque limits,
    grasp wrench, clearance, every opts.check_dt_s), the arm after release
    against the flight of `release` (the commanded state, W), and the TCP
    state at t_release against (X_WG 4x4, v_WG m/s, w_WG rad/s; within
    opts.release_*_tol). Returns (diagnostics dict, [(limit name, amount)]
    of every violated limit; empty = plan_swing would accept it)."""
    res = dense_check(problem, traj, t_release, opts.check_dt_s)
    res.update(problem.flight(traj, t_release, release, opts.coast_s, opts.flight_check_dt_s,
                              opts.flight_check_horizon_s))
    bad = _violations(res, problem, opts)
    q, qd, qdd = traj.sample(t_release)
    res.update(_release_errors(problem, q, qd, qdd, X_WG, v_WG, w_WG))
    for name, key, tol in (('release position', 'release_position_error_m', opts.release_pos_tol_m),
                           ('release orientation', 'release_rotation_error_rad', opts.release_rot_tol_rad),
                           ('release velocity', 'release_velocity_error_m_s', opts.release_vel_tol),
                           ('release angular velocity', 'release_angular_velocity_error_rad_s',
                            opts.release_vel_tol)):
        if res[key] > tol:
            bad.append((name, res[key] - tol))
    return res, bad


def _release_errors(p, q, qd, qdd, X_WG, v, w):
    d = p.model.createData()
    fid = p.model.getFrameId(rm.TCP_FRAME)
    pin.forwardKinematics(p.model, d, q, qd, qdd)
    pin.updateFramePlacements(p.model, d)
    X = d.oMf[fid]
    V = pin.getFrameVelocity(p.model, d, fid, pin.LOCAL_WORLD_ALIGNED)
    A = pin.getFrameClassicalAcceleration(p.model, d, fid, pin.LOCAL_WORLD_ALIGNED)
    F, nG = grasp_wrench_G(X.rotation, A.linear, V.angular, A.angular, p.X_GB, p.m_b, p.p_Bcm, p.I_Bcm)
    dR = X.rotation.T @ X_WG[:3, :3]
    return {'release_pad_force_n': float(np.linalg.norm(F)), 'release_pad_torque_nm': float(np.linalg.norm(nG)),
            'release_pad_torque_G_nm': [float(v) for v in np.ravel(nG)],
            'release_pad_force_G_n': [float(v) for v in np.ravel(F)],
            'release_position_error_m': float(np.linalg.norm(X.translation - X_WG[:3, 3])),
            'release_rotation_error_rad': float(np.linalg.norm(pin.log3(dR))),
            'release_velocity_error_m_s': float(np.linalg.norm(V.linear - v)),
            'release_angular_velocity_error_rad_s': float(np.linalg.norm(V.angular - w))}
