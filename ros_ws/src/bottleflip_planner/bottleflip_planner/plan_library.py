"""A library of solved throws over the envelope, deformed onto a new target:
the fast path of /plan_throw (issue 15). No ROS import.

Library (built by bench/build_plan_library.py, one JSON file per key in
config/plan_library/ or the cache dir): for each grid cell (distance D m,
platform height z m) at azimuth 0 the NLP path's whole throw (throw_planner:
release NLP + swing NLP + dense check) from the default start (the post-grasp
configuration at the start platform): its swing knots (t, q, qd, qdd), the
release knot, and the commanded release TCP state (X_WG, v_WG, w_WG).

Query (`fast_swing`): the release state comes from the release NLP as
before; the nearest library swings (in the release TCP state, throw frame)
are
1. turned to the target's azimuth psi with joint 1 (the robot, the floor and
   the target platform turn with the throw; the start platform does not, so
   the dense check's clearance decides);
2. deformed onto the new release state: differential IK at the release knot
   (Newton on the TCP pose, least velocity-weighted joint velocity change for
   the twist, the library's joint accelerations), the correction spread
   over the run-up by one quintic from (start offset, 0, 0) at t = 0 to the
   release correction (q, qd, qdd) at t_release and over the braking by one
   quintic to rest (its end position chosen for the least squared
   acceleration);
3. when the start offset (mostly joint 1: -psi) cannot be absorbed by the
   run-up within the velocity limits, a rest-to-rest quintic from q_start to
   the turned library start goes first ("turn, then throw");
4. verified with everything plan_swing verifies (swing_nlp.verify_swing:
   dense check of joint position / velocity / acceleration / torque limits,
   grasp wrench, clearance, the flight clearance, the release state) plus the
   NLP's release pitch torque, bottle spin and coast constraints; the first
   that passes is returned, else FastPathFailed names why (the caller falls
   back to the NLP).

A library whose key (scenario robot / gripper / bottle / platforms / floor,
planner.yaml attempts and residual, the sources of the release and swing
planners and of this module) does not match, or whose content checksum is
wrong, is refused (load_library returns None with the reason).
Frames: W world (robot base, z up), G gripper_tcp, B bottle. Units SI.
"""
from __future__ import annotations

import glob
import hashlib
import json
import math
import os
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from bottleflip_core import robot_model as rm
from bottleflip_core.scenario import ARM_JOINT_NAMES
from bottleflip_core.trajectory import JointTrajectoryData, quintic_hermite
from bottleflip_planner.envelope import cache_subdir, files_digest, package_data_dir
from bottleflip_planner.swing.grasp_wrench import grasp_wrench_G
from bottleflip_planner.swing.swing_nlp import (SwingOptions, SwingPlan, ballistic_point_W, swing_problem,
                                                tcp_release_target, verify_swing)

FORMAT = 1
_HERE = os.path.dirname(os.path.abspath(__file__))
# What the library's swings depend on: the release and swing planners, the
# kinematics and this module (a change makes the library stale).
SOURCES = ('release/arm_nlp.py', 'release/flight_nlp.py', 'release/flight.py', 'release/landing.py',
           'release/reach.py', 'release/residual.py', 'release/water_flight.py', 'swing/swing_nlp.py',
           'swing/collision_model.py', 'swing/grasp_wrench.py', 'swing/flight_clearance.py',
           'kinematics/casadi_fk.py', 'kinematics/ik.py')
# The library's swings are solved with tighter margins than plan_swing's (SwingOptions
# fields), so that a deformed swing still keeps the real limits; a longer CPU budget
# per solve (offline). Part of the key.
BUILD_MARGINS = {'acceleration_fraction': 0.93, 'grasp_safety_factor': 1.6, 'torque_fraction': 0.9,
                 'release_pitch_torque_max_nm': 0.02, 'clearance_margin_m': 0.03, 'max_cpu_time_s': 6.0}
DEFAULT_DISTANCES_M = tuple(np.round(np.arange(1.75, 3.2501, 0.125), 4))
DEFAULT_HEIGHTS_M = (0.0, -0.15, -0.3)
# A start offset (q_start against the turned library start) up to this is blended into the
# run-up; a larger one (mostly joint 1 at another azimuth) is a rest-to-rest turn first.
BLEND_MAX_START_OFFSET_RAD = 0.05
# The turn's acceleration, of the joint limits: the pads hold the bottle by friction.
TURN_ACCELERATION_FRACTION = 0.15
# Ranking of library entries: release TCP state distance + this x grid steps away.
GRID_WEIGHT = 0.05


class FastPathFailed(RuntimeError):
    """The library has no deformed swing that passes the checks; str names why."""


# ---------------------------------------------------------------------------
# keys, files
def source_digest() -> str:
    return files_digest(_HERE, SOURCES)


def library_key(scenario, config) -> str:
    """Content key of what the library's throws depend on (module docstring)."""
    sc = scenario
    data = {'format': FORMAT, 'robot': sc.robot.key(), 'gripper': sc.gripper.key(), 'bottle': sc.bottle.key(),
            'start_platform': sc.start_platform.key(), 'target_platform': sc.target_platform.key(),
            'floor': sc.floor.key(), 'gravity': sc.sim.gravity_m_s2,
            'attempts': [repr(a) for a in config.attempts],
            'residual': [float(v) for v in config.release_residual.as_vector()],
            'swing_cpu': config.swing_max_cpu_time_s, 'release_configuration': config.release_configuration,
            'build_margins': BUILD_MARGINS, 'source': source_digest()}
    text = json.dumps(data, sort_keys=True, separators=(',', ':'), default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def packaged_dir() -> str:
    """config/plan_library of the package (source tree, else the install space's share/)."""
    return package_data_dir('plan_library')


def cache_dir() -> str:
    return cache_subdir('plan_library')


def entries_checksum(entries: list) -> str:
    text = json.dumps(entries, sort_keys=True, separators=(',', ':'))
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass
class LibraryEntry:
    """One solved throw at azimuth 0: target (distance_m, height_m), the
    attempt (index into planner.yaml's attempts) that planned it, the swing
    knots, the release knot index and the commanded TCP state there."""

    distance_m: float
    height_m: float
    attempt: int
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    k_release: int
    X_WG: np.ndarray
    v_WG: np.ndarray
    w_WG: np.ndarray

    @staticmethod
    def from_dict(d: dict) -> 'LibraryEntry':
        return LibraryEntry(float(d['distance_m']), float(d['height_m']), int(d['attempt']),
                            np.asarray(d['t'], float), np.asarray(d['q'], float), np.asarray(d['qd'], float),
                            np.asarray(d['qdd'], float), int(d['k_release']), np.asarray(d['X_WG'], float),
                            np.asarray(d['v_WG'], float), np.asarray(d['w_WG'], float))

    def to_dict(self) -> dict:
        return {'distance_m': self.distance_m, 'height_m': self.height_m, 'attempt': self.attempt,
                't': self.t.tolist(), 'q': self.q.tolist(), 'qd': self.qd.tolist(), 'qdd': self.qdd.tolist(),
                'k_release': self.k_release, 'X_WG': self.X_WG.tolist(), 'v_WG': self.v_WG.tolist(),
                'w_WG': self.w_WG.tolist()}


@dataclass
class PlanLibrary:
    key: str
    profile: str
    entries: list          # of LibraryEntry
    meta: dict

    @property
    def distance_range(self):
        d = [e.distance_m for e in self.entries]
        return min(d), max(d)

    @property
    def height_range(self):
        z = [e.height_m for e in self.entries]
        return min(z), max(z)


def parse_library(raw: dict, key: str) -> PlanLibrary:
    """PlanLibrary from a file's dictionary; ValueError when it is not this key's or corrupted."""
    if raw.get('format') != FORMAT:
        raise ValueError(f'format {raw.get("format")!r}, expected {FORMAT}')
    if raw.get('key') != key:
        raise ValueError(f'stale: key {raw.get("key")!r}, expected {key}')
    entries = raw.get('entries')
    if not isinstance(entries, list) or not entries:
        raise ValueError('no entries')
    if entries_checksum(entries) != raw.get('checksum'):
        raise ValueError('corrupted: the entries do not match their checksum')
    out = []
    for d in entries:
        e = LibraryEntry.from_dict(d)
        n = len(e.t)
        if (e.q.shape != (n, 7) or e.qd.shape != (n, 7) or e.qdd.shape != (n, 7) or not 0 < e.k_release < n - 1
                or not np.all(np.diff(e.t) > 0) or not all(np.all(np.isfinite(a)) for a in (e.q, e.qd, e.qdd))):
            raise ValueError(f'corrupted entry at {e.distance_m} m / {e.height_m} m')
        out.append(e)
    return PlanLibrary(key, str(raw.get('profile', '')), out, dict(raw.get('meta', {})))


def library_file_name(scenario, key: str) -> str:
    return f'{scenario.profile_name}-{key}.json'


def load_library(scenario, config, directories=None):
    """(PlanLibrary or None, message): the library whose key matches, searched in
    `directories` (default: the packaged config/plan_library, then cache_dir())."""
    key = library_key(scenario, config)
    dirs = [packaged_dir(), cache_dir()] if directories is None else list(directories)
    refused = []
    for d in dirs:
        path = os.path.join(d, library_file_name(scenario, key))
        if not os.path.isfile(path):
            for other in sorted(glob.glob(os.path.join(d, f'{scenario.profile_name}-*.json'))):
                refused.append(f'{os.path.basename(other)}: stale (key is not {key})')
            continue
        try:
            with open(path) as f:
                lib = parse_library(json.load(f), key)
        except (ValueError, KeyError, TypeError) as e:
            refused.append(f'{path}: {e}')
            continue
        return lib, (f'plan library {os.path.basename(path)}: {len(lib.entries)} throws, '
                     f'{lib.distance_range[0]:.3f}-{lib.distance_range[1]:.3f} m, '
                     f'heights {lib.height_range[0]:.2f}-{lib.height_range[1]:.2f} m')
    why = '; '.join(refused) if refused else 'no file'
    return None, (f'no plan library for {scenario.profile_name} (key {key}; {why}): the fast path is off, '
                  f'/plan_throw solves the swing NLP. Build one: python bench/build_plan_library.py '
                  f'--profile {scenario.profile_name}')


_LIBRARIES: dict = {}


def library_for(scenario, config):
    """(PlanLibrary or None, message), loaded once per key."""
    key = library_key(scenario, config)
    if key not in _LIBRARIES:
        _LIBRARIES[key] = load_library(scenario, config)
    return _LIBRARIES[key]


def save_library(path: str, scenario, key: str, entries: list, meta: dict) -> None:
    raw_entries = [e.to_dict() for e in entries]
    raw = {'format': FORMAT, 'key': key, 'profile': scenario.profile_name, 'meta': meta,
           'checksum': entries_checksum(raw_entries), 'entries': raw_entries}
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, 'w') as f:
        json.dump(raw, f, separators=(',', ':'))


def entry_from_plan(distance_m: float, height_m: float, attempt: int, swing: SwingPlan, X_WG, v_WG, w_WG):
    tr = swing.traj
    k = int(np.argmin(np.abs(tr.t - swing.t_release)))
    return LibraryEntry(float(distance_m), float(height_m), int(attempt), tr.t.copy(), tr.q.copy(),
                        tr.qd.copy(), tr.qdd.copy(), k, np.asarray(X_WG, float), np.asarray(v_WG, float),
                        np.asarray(w_WG, float))


# ---------------------------------------------------------------------------
# geometry
def rot_z4(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    X = np.eye(4)
    X[:2, :2] = [[c, -s], [s, c]]
    return X


def turned_entry(e: LibraryEntry, psi: float):
    """The entry's throw turned by psi (rad) about the base z axis: joint 1 + psi
    at every knot; its release TCP state turned alike. Returns (Q, QD, QDD,
    X_WG, v_WG, w_WG)."""
    Q = e.q.copy()
    Q[:, 0] += psi
    R = rot_z4(psi)
    return Q, e.qd.copy(), e.qdd.copy(), R @ e.X_WG, R[:3, :3] @ e.v_WG, R[:3, :3] @ e.w_WG


def tcp_state_distance(X1, v1, w1, X2, v2, w2) -> float:
    """A scalar distance of two TCP states (m, rad, m/s, rad/s; 0.1 m per rad,
    0.3 s per unit of velocity)."""
    dp = np.linalg.norm(X1[:3, 3] - X2[:3, 3])
    dr = np.linalg.norm(pin.log3(X1[:3, :3].T @ X2[:3, :3]))
    return float(dp + 0.1 * dr + 0.3 * np.linalg.norm(v1 - v2) + 0.03 * np.linalg.norm(w1 - w2))


class _Kin:
    """Pinocchio helpers at the TCP (LOCAL_WORLD_ALIGNED)."""

    def __init__(self, model):
        self.model = model
        self.data = model.createData()
        self.fid = model.getFrameId(rm.TCP_FRAME)

    def state(self, q, qd, qdd):
        m, d = self.model, self.data
        pin.forwardKinematics(m, d, q, qd, qdd)
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        X = d.oMf[self.fid].homogeneous.copy()
        J = pin.getFrameJacobian(m, d, self.fid, pin.LOCAL_WORLD_ALIGNED)
        V = pin.getFrameVelocity(m, d, self.fid, pin.LOCAL_WORLD_ALIGNED)
        A = pin.getFrameClassicalAcceleration(m, d, self.fid, pin.LOCAL_WORLD_ALIGNED)
        return X, J, np.concatenate([V.linear, V.angular]), np.concatenate([A.linear, A.angular])


def _wls(J, b, w):
    """Least weighted-norm x with J x = b (weights w: larger = moves less)."""
    Winv = np.diag(1.0 / w)
    return Winv @ J.T @ np.linalg.solve(J @ Winv @ J.T + 1e-10 * np.eye(J.shape[0]), b)


def release_correction(kin: _Kin, q_r, qd_r, qdd_r, X_WG, v_WG, w_WG, vmax, iters: int = 12):
    """(q, qd, qdd) at the release knot for the TCP pose X_WG and twist
    (v_WG, w_WG), nearest to the library's (q_r, qd_r, qdd_r): Newton steps on
    the pose and the least velocity-weighted change of qd for the twist (both
    weighted by 1 / vmax^2); the library's joint accelerations are kept (keeping
    its pad wrench instead moved qdd by up to 2.7 rad/s^2 and broke the
    acceleration limits; the pad pitch torque is checked afterwards)."""
    q = np.array(q_r, float)
    wgt = 1.0 / np.asarray(vmax, float) ** 2
    for _ in range(iters):
        X, J, _, _ = kin.state(q, qd_r, 0 * q)
        err = np.concatenate([X_WG[:3, 3] - X[:3, 3], pin.log3(X_WG[:3, :3] @ X[:3, :3].T)])
        if np.linalg.norm(err) < 1e-10:
            break
        q = q + _wls(J, err, wgt)
    X, J, V, _ = kin.state(q, qd_r, 0 * q)
    qd = qd_r + _wls(J, np.concatenate([v_WG, w_WG]) - V, wgt)
    return q, qd, np.array(qdd_r, float)


def _quintic_at(p0, v0, a0, p1, v1, a1, T, ts):
    s = np.clip(np.asarray(ts, float) / T, 0.0, 1.0)[:, None]
    return quintic_hermite(p0[None], v0[None], a0[None], p1[None], v1[None], a1[None], T, s)


def _brake_end(dq, dqd, dqdd, T):
    """End position of the braking correction quintic with the least integral of
    squared acceleration (it is linear in the end position)."""
    ts = np.linspace(0, T, 41)
    z = np.zeros_like(dq)
    _, _, a0 = _quintic_at(dq, dqd, dqdd, z, z, z, T, ts)
    _, _, a1 = _quintic_at(dq, dqd, dqdd, z + 1.0, z, z, T, ts)
    da = a1 - a0
    return -np.sum(a0 * da, axis=0) / np.maximum(np.sum(da * da, axis=0), 1e-12)


def deform(t, Q, QD, QDD, k_rel, q_start, q_rel, qd_rel, qdd_rel):
    """Knots (Q, QD, QDD on times t) deformed so that they start at rest at
    q_start and pass (q_rel, qd_rel, qdd_rel) at knot k_rel: one quintic
    correction over the run-up, one over the braking (to rest)."""
    Q, QD, QDD = Q.copy(), QD.copy(), QDD.copy()
    t_rel = t[k_rel]
    e0 = np.asarray(q_start, float) - Q[0]
    dq, dqd, dqdd = q_rel - Q[k_rel], qd_rel - QD[k_rel], qdd_rel - QDD[k_rel]
    z = np.zeros(7)
    c, cd, cdd = _quintic_at(e0, z, z, dq, dqd, dqdd, t_rel, t[:k_rel + 1])
    Q[:k_rel + 1] += c
    QD[:k_rel + 1] += cd
    QDD[:k_rel + 1] += cdd
    T2 = t[-1] - t_rel
    end = _brake_end(dq, dqd, dqdd, T2)
    c, cd, cdd = _quintic_at(dq, dqd, dqdd, end, z, z, T2, t[k_rel:] - t_rel)
    Q[k_rel:] += c
    QD[k_rel:] += cd
    QDD[k_rel:] += cdd
    Q[k_rel], QD[k_rel], QDD[k_rel] = q_rel, qd_rel, qdd_rel
    QD[0], QDD[0], QD[-1], QDD[-1] = 0.0, 0.0, 0.0, 0.0
    Q[0] = q_start
    return Q, QD, QDD


def rest_to_rest(q0, q1, vmax, amax, v_fraction: float = 0.8, a_fraction: float = TURN_ACCELERATION_FRACTION,
                 n: int = 4):
    """Knots (t, Q, QD, QDD) of the quintic rest-to-rest move q0 -> q1 within
    v_fraction of the velocity and a_fraction of the acceleration limits (peak
    quintic velocity 1.875 |dq| / T, acceleration 5.774 |dq| / T^2); the held
    bottle's grasp is what limits the acceleration (checked densely)."""
    dq = np.abs(np.asarray(q1) - np.asarray(q0))
    T = max(0.3, float(np.max(1.875 * dq / (v_fraction * vmax))),
            float(np.sqrt(np.max(5.774 * dq / (a_fraction * amax)))))
    ts = np.linspace(0.0, T, n + 1)
    z = np.zeros(7)
    q, qd, qdd = _quintic_at(np.asarray(q0, float), z, z, np.asarray(q1, float), z, z, T, ts)
    return ts, q, qd, qdd


# ---------------------------------------------------------------------------
def extra_checks(kin: _Kin, problem, traj, k_rel: int, rel_cmd, X_GB, opts: SwingOptions) -> list:
    """The NLP constraints the dense check does not repeat: the pad pitch torque
    at release (|.| <= opts.release_pitch_torque_max_nm), the bottle's spin about
    its axis at the held knots (<= opts.max_spin_rad_s) and the cap between the
    pads during the coast (opts.coast_tolerance_m). [(name, amount)]."""
    bad = []
    t = traj.t
    q, qd, qdd = traj.q[k_rel], traj.qd[k_rel], traj.qdd[k_rel]
    X, _, V, A = kin.state(q, qd, qdd)
    if opts.release_pitch_torque_max_nm is not None:
        _, nG = grasp_wrench_G(X[:3, :3], A[:3], V[3:], A[3:], problem.X_GB, problem.m_b, problem.p_Bcm,
                               problem.I_Bcm)
        tq = abs(float(np.ravel(nG)[1]))
        if tq > opts.release_pitch_torque_max_nm * 1.05:
            bad.append(('release pitch torque (unloaded release)', tq - opts.release_pitch_torque_max_nm))
    spin = 0.0
    for k in range(k_rel + 1):
        Xk, _, Vk, _ = kin.state(traj.q[k], traj.qd[k], traj.qdd[k])
        spin = max(spin, abs(float(Vk[3:] @ Xk[:3, 2])))
    if spin > opts.max_spin_rad_s * 1.02:
        bad.append(('bottle spin about its axis', spin - opts.max_spin_rad_s))
    if opts.coast_s > 0:
        p_cap_B = X_GB[:3, :3].T @ -X_GB[:3, 3]
        worst = 0.0
        for tc in (opts.coast_s / 2, opts.coast_s):
            qc = traj.sample(t[k_rel] + tc)[0]
            Xc, _, _, _ = kin.state(qc, 0 * qc, 0 * qc)
            rel = Xc[:3, :3].T @ (ballistic_point_W(rel_cmd, p_cap_B, tc) - Xc[:3, 3])
            worst = max(worst, float(np.max(np.abs(rel[:2]))) - opts.coast_tolerance_m,
                        -float(rel[2]) - opts.coast_tolerance_m)
        if worst > 5e-4:
            bad.append(('coast: cap leaves the pads', worst))
    return bad


def _yaw_variants(rel_cmd, X_GB, allow_flip: bool):
    out = []
    for yaw in ((0.0, math.pi) if allow_flip else (0.0,)):
        rel = replace(rel_cmd, X_WB=rel_cmd.X_WB @ rot_z4(yaw))
        X_WG, v, w = tcp_release_target(rel, X_GB)
        out.append((yaw, rel, X_WG, v, w))
    return out


def fast_swing(library: PlanLibrary, scenario, q_start, rel_cmd, X_GB, opts: SwingOptions, psi: float,
               attempt: int | None = None, max_entries: int = 3, max_checks: int = 3, target_dz=None):
    """The swing from rest at q_start (7, rad) that holds the bottle (grasp X_GB,
    4x4) in the commanded release state rel_cmd (ReleaseState, W: the flight
    minus the residual) of a throw to a target at azimuth psi (rad), from the
    library (module docstring; its throws are at azimuth 0). attempt: only
    entries planned with that attempt index (None: any); the max_entries
    nearest entries are tried, at most max_checks dense checks. Returns (SwingPlan,
    info dict); raises FastPathFailed with the reasons."""
    import time
    t0 = time.perf_counter()
    q_start = np.asarray(q_start, float).ravel()
    problem = swing_problem(scenario, X_GB, opts)
    kin = _Kin(problem.model)
    X_GB = np.asarray(X_GB, float)
    ranked = []
    variants = _yaw_variants(rel_cmd, X_GB, opts.allow_bottle_yaw_flip)
    R_back = rot_z4(-psi)
    for e in library.entries:
        if attempt is not None and e.attempt != attempt:
            continue
        # compare in the throw frame (the request turned back by its azimuth); of the two
        # bottle yaws (one physical state) the one the library swing holds
        best = min(((tcp_state_distance(R_back @ X_WG, R_back[:3, :3] @ v, R_back[:3, :3] @ w,
                                        e.X_WG, e.v_WG, e.w_WG), yaw, rel, X_WG, v, w)
                    for yaw, rel, X_WG, v, w in variants), key=lambda r: r[0])
        score = best[0]
        if target_dz is not None:
            # and near in the grid: the release states of neighbouring heights are alike, their swings less so
            step_d, step_z = library.meta.get('step_m', (0.125, 0.15))
            score += GRID_WEIGHT * (abs(e.distance_m - target_dz[0]) / step_d + abs(e.height_m - target_dz[1]) / step_z)
        ranked.append((score, e) + best[1:])
    ranked.sort(key=lambda r: r[0])
    reasons = []
    n_checked = 0
    for d, e, yaw, rel, X_WG, v, w in ranked[:max_entries]:
        Q, QD, QDD, _, _, _ = turned_entry(e, psi)
        q_r, qd_r, qdd_r = release_correction(kin, Q[e.k_release], QD[e.k_release], QDD[e.k_release],
                                              X_WG, v, w, problem.vmax)
        lo, hi = problem.qlo + opts.position_margin_rad, problem.qhi - opts.position_margin_rad
        where = f'{e.distance_m:.3f} m / {e.height_m:.2f} m'
        if np.any(q_r < lo) or np.any(q_r > hi):
            reasons.append(f'{where}: release correction outside the joint limits')
            continue
        # blend the start offset into the run-up when it is small, else (or when the blend
        # fails) turn first: a rest-to-rest move to the turned library start, then the throw
        modes = (['blend'] if np.max(np.abs(q_start - Q[0])) <= BLEND_MAX_START_OFFSET_RAD else []) + ['turn first']
        for mode in modes:
            if n_checked >= max_checks:
                break
            t = e.t.copy()
            k_rel = e.k_release
            if mode == 'blend':
                Qd, QDd, QDDd = deform(t, Q, QD, QDD, k_rel, q_start, q_r, qd_r, qdd_r)
            else:
                Qd, QDd, QDDd = deform(t, Q, QD, QDD, k_rel, Q[0], q_r, qd_r, qdd_r)
                tp, qp, qdp, qddp = rest_to_rest(q_start, Q[0], problem.vmax, problem.amax)
                t = np.concatenate([tp, tp[-1] + t[1:]])
                Qd, QDd, QDDd = (np.vstack([a_, b_[1:]]) for a_, b_ in ((qp, Qd), (qdp, QDd), (qddp, QDDd)))
                k_rel = k_rel + len(tp) - 1
            # knots beyond the velocity / acceleration limits: no dense check needed to refuse
            vr, ar = np.max(np.abs(QDd) / problem.vmax), np.max(np.abs(QDDd) / problem.amax)
            if vr > 1.001 or ar > 1.001:
                reasons.append(f'{where} ({mode}): knots at {vr:.3f} x the velocity, {ar:.3f} x the '
                               f'acceleration limits')
                continue
            traj = JointTrajectoryData(list(ARM_JOINT_NAMES), t, Qd, QDd, QDDd,
                                       meta={'source': 'plan_library.fast_swing'})
            t_rel = float(t[k_rel])
            n_checked += 1
            bad = extra_checks(kin, problem, traj, k_rel, rel, X_GB, opts)
            res, bad2 = verify_swing(problem, traj, t_rel, rel, X_WG, v, w, opts)
            bad = bad2 + bad
            if bad:
                reasons.append(f'{where} ({mode}): ' + '; '.join(f'{n} (by {a_:.3g})' for n, a_ in bad))
                continue
            res.update({'fast_path': True, 'library_entry': [e.distance_m, e.height_m], 'library_distance': d,
                        'start_offset': mode, 'bottle_yaw_flipped': bool(yaw), 'swing_duration_s': t_rel,
                        'total_duration_s': float(t[-1]), 'n_solves': 0, 'ipopt_iterations': 0,
                        'ik_time_s': 0.0, 'cost': None, 'dense_checks': n_checked,
                        'unloaded_release': opts.release_pitch_torque_max_nm is not None})
            plan = SwingPlan(traj, t_rel, time.perf_counter() - t0, rel.X_WB.copy(), Qd[k_rel].copy(),
                             QDd[k_rel].copy(), res)
            return plan, {'tries': len(reasons) + 1, 'reasons': reasons, 'dense_checks': n_checked}
    raise FastPathFailed('; '.join(reasons) if reasons else 'no library entry for this attempt')


def fast_plan_throw(library: PlanLibrary, scenario, p_W_target, flips: int, q_start, X_GB, config):
    """Release + swing of /plan_throw's fast path: the release NLP (the
    attempt that planned the library throw nearest in distance and height,
    a platform height new to it warm-started from the nearest solved one), then
    fast_swing. Returns (ReleaseState, SwingPlan, info dict); raises
    FastPathFailed (outside the library, one flip only, or no deformed swing
    passes the checks)."""
    import time
    from bottleflip_planner.release import ReleaseInfeasible, commanded_release, plan_release_arm
    t0 = time.perf_counter()
    p = np.asarray(p_W_target, float).reshape(3)
    if flips != 1:
        raise FastPathFailed(f'the library holds one-flip throws, not {flips}')
    rho, psi = math.hypot(p[0], p[1]), math.atan2(p[1], p[0])
    (d0, d1), (z0, z1) = library.distance_range, library.height_range
    step_d, step_z = library.meta.get('step_m', (0.125, 0.15))
    if not (d0 - step_d / 2 <= rho <= d1 + step_d / 2 and z0 - step_z / 2 <= p[2] <= z1 + step_z / 2):
        raise FastPathFailed(f'{rho:.2f} m / {p[2]:.2f} m is outside the library ({d0:.3f}-{d1:.3f} m, '
                             f'{z0:.2f}-{z1:.2f} m)')
    nearest = min(library.entries, key=lambda e: ((e.distance_m - rho) / step_d) ** 2
                  + ((e.height_m - p[2]) / step_z) ** 2)
    attempt = config.attempts[nearest.attempt]
    try:
        rs = plan_release_arm(scenario, p, flips, options={**config.release_call_options(attempt),
                                                           'warm_start_other_heights': True})
    except ReleaseInfeasible as e:
        raise FastPathFailed(f'release ({attempt.name}): {e}') from None
    t1 = time.perf_counter()
    budget = {} if config.swing_max_cpu_time_s is None else {'max_cpu_time_s': config.swing_max_cpu_time_s}
    opts = SwingOptions(velocity_fraction=attempt.swing_velocity_fraction,
                        release_configuration_search=config.release_configuration == 'search', **budget)
    rel_cmd = commanded_release(rs, config.release_residual)
    n = int(config.plan_library_max_checks)
    sw, info = fast_swing(library, scenario, q_start, rel_cmd, X_GB, opts, psi, target_dz=(rho, p[2]),
                          max_entries=max(3, n), max_checks=n)
    t2 = time.perf_counter()
    info.update({'attempt': attempt.name, 'release_solve_time': t1 - t0, 'swing_solve_time': t2 - t1})
    return rs, sw, info


__all__ = ['PlanLibrary', 'fast_plan_throw', 'LibraryEntry', 'FastPathFailed', 'library_key', 'load_library', 'library_for',
           'save_library', 'entry_from_plan', 'fast_swing', 'deform', 'release_correction', 'turned_entry',
           'rest_to_rest', 'parse_library', 'packaged_dir', 'cache_dir', 'library_file_name',
           'DEFAULT_DISTANCES_M', 'DEFAULT_HEIGHTS_M', 'tcp_state_distance', 'rot_z4']
