"""Inverse and forward kinematics of the arm, with Pinocchio.

Damped least squares (Levenberg-Marquardt) on the SE(3) logarithm of the pose
error, joint limits enforced by projection after every step, random restarts
(seeded, so results are deterministic) when a start does not converge.

Frames: W = `world` (robot base, z up). Target poses are 4x4 homogeneous
matrices X_W<frame> in metres; joint angles in rad. No ROS import.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

# Largest joint step of one iteration (rad): keeps the linearisation honest far
# from the solution without slowing the final quadratic convergence.
MAX_STEP_RAD = 0.3
# Damping of the normal equations, scaled by the squared error (LM style) with
# a floor so that singular configurations stay well conditioned.
DAMPING_MIN = 1e-10
DAMPING_GAIN = 1e-3


@dataclass
class IKResult:
    """Outcome of solve_ik. q: (nq,) rad (best found, even on failure);
    pos_err_m: |p_target - p_frame| in W, m; rot_err_rad: angle of
    R_frame^T R_target, rad; iterations: total over all restarts."""

    q: np.ndarray
    success: bool
    pos_err_m: float
    rot_err_rad: float
    iterations: int
    restarts: int = 0
    solve_time_s: float = 0.0


class _Kin:
    """Model, data and frame id, cached per (model, frame) pair."""

    def __init__(self, model, frame_name: str):
        if not model.existFrame(frame_name):
            raise ValueError(f"frame_name: '{frame_name}' is not a frame of the model")
        self.model = model
        self.data = model.createData()
        self.fid = model.getFrameId(frame_name)


# Per-thread cache: pinocchio Data is scratch space, so concurrent service
# callbacks must not share it.
_LOCAL = threading.local()


def _kin(model, frame_name: str) -> _Kin:
    cache = getattr(_LOCAL, 'cache', None)
    if cache is None:
        cache = _LOCAL.cache = {}
    key = (id(model), frame_name)
    k = cache.get(key)
    if k is None or k.model is not model:
        k = _Kin(model, frame_name)
        if len(cache) > 32:
            cache.clear()
        cache[key] = k
    return k


def fk(model, frame_name: str, q: np.ndarray) -> np.ndarray:
    """Pose X_W<frame> (4x4, m) of frame `frame_name` at joint angles q (rad)."""
    k = _kin(model, frame_name)
    pin.framesForwardKinematics(k.model, k.data, np.asarray(q, float))
    return k.data.oMf[k.fid].homogeneous.copy()


def pose_error(X_W_a: np.ndarray, X_W_b: np.ndarray) -> tuple[float, float]:
    """(position error m, rotation error rad) between two 4x4 world poses."""
    dp = float(np.linalg.norm(X_W_a[:3, 3] - X_W_b[:3, 3]))
    R = X_W_a[:3, :3].T @ X_W_b[:3, :3]
    c = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    return dp, float(np.arccos(c))


def _solve_from(k: _Kin, oMdes, q0, lo, hi, position_only, tol_pos, tol_rot, max_iter):
    model, data, fid = k.model, k.data, k.fid
    q = np.clip(q0, lo, hi)
    p_des = oMdes.translation
    R_des = oMdes.rotation
    best = (np.inf, q.copy(), np.inf, np.inf)
    it = 0
    for it in range(1, max_iter + 1):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        oMf = data.oMf[fid]
        dp = p_des - oMf.translation
        e_pos = float(np.linalg.norm(dp))
        e_rot = float(np.linalg.norm(pin.log3(oMf.rotation.T @ R_des)))
        score = e_pos + (0.0 if position_only else 0.1 * e_rot)
        if score < best[0]:
            best = (score, q.copy(), e_pos, e_rot)
        if e_pos <= tol_pos and (position_only or e_rot <= tol_rot):
            return q, True, e_pos, e_rot, it
        if position_only:
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            err = dp
        else:
            # Error twist in the frame's local coordinates; Jlog6 maps the
            # frame's local velocity to the rate of log6(oMf^-1 oMdes) (up to sign).
            fMd = oMf.actInv(oMdes)
            err = pin.log6(fMd).vector
            J = pin.Jlog6(fMd.inverse()) @ pin.getFrameJacobian(model, data, fid, pin.LOCAL)
        lam = max(DAMPING_MIN, DAMPING_GAIN * float(err @ err))
        JJt = J @ J.T
        JJt[np.diag_indices_from(JJt)] += lam
        dq = J.T @ np.linalg.solve(JJt, err)
        n = float(np.max(np.abs(dq)))
        if n > MAX_STEP_RAD:
            dq *= MAX_STEP_RAD / n
        q = np.clip(pin.integrate(model, q, dq), lo, hi)
    # Last iterate not evaluated above: evaluate it once.
    pin.framesForwardKinematics(model, data, q)
    oMf = data.oMf[fid]
    e_pos = float(np.linalg.norm(p_des - oMf.translation))
    e_rot = float(np.linalg.norm(pin.log3(oMf.rotation.T @ R_des)))
    if e_pos <= tol_pos and (position_only or e_rot <= tol_rot):
        return q, True, e_pos, e_rot, it
    score = e_pos + (0.0 if position_only else 0.1 * e_rot)
    if score < best[0]:
        best = (score, q.copy(), e_pos, e_rot)
    return best[1], False, best[2], best[3], it


def solve_ik(model, frame_name: str, X_W_target: np.ndarray, q_init: np.ndarray,
             q_lower=None, q_upper=None, position_only: bool = False,
             tol_pos: float = 1e-5, tol_rot: float = 1e-4, max_iter: int = 200,
             restarts: int = 8, seed: int = 0) -> IKResult:
    """Joint angles q (rad) that put frame `frame_name` at the world pose
    X_W_target (4x4, m; only its translation if position_only).

    Starts from q_init; if that does not converge within max_iter iterations,
    up to `restarts` further starts drawn uniformly inside [q_lower, q_upper]
    (default: the model's joint limits) from a generator seeded with `seed`,
    so the answer is deterministic. Returns the first converged solution, or
    the best one found with success=False and its residual errors."""
    t0 = time.perf_counter()
    X = np.asarray(X_W_target, float)
    q_init = np.asarray(q_init, float)
    if X.shape != (4, 4) or not np.all(np.isfinite(X)):
        raise ValueError('X_W_target: must be a finite 4x4 homogeneous matrix')
    if q_init.shape != (model.nq,) or not np.all(np.isfinite(q_init)):
        raise ValueError(f'q_init: must be {model.nq} finite joint angles (rad)')
    k = _kin(model, frame_name)
    lo = np.asarray(model.lowerPositionLimit if q_lower is None else q_lower, float)
    hi = np.asarray(model.upperPositionLimit if q_upper is None else q_upper, float)
    R = X[:3, :3]
    if np.linalg.norm(R.T @ R - np.eye(3)) > 1e-6 or np.linalg.det(R) < 0:
        raise ValueError('X_W_target: rotation block is not a rotation matrix')
    oMdes = pin.SE3(R.copy(), X[:3, 3].copy())
    rng = np.random.default_rng(seed)
    best = None
    total_it = 0
    for attempt in range(restarts + 1):
        q0 = q_init if attempt == 0 else rng.uniform(lo, hi)
        q, ok, e_pos, e_rot, it = _solve_from(k, oMdes, q0, lo, hi, position_only,
                                              tol_pos, tol_rot, max_iter)
        total_it += it
        score = e_pos + (0.0 if position_only else 0.1 * e_rot)
        if best is None or score < best[0]:
            best = (score, q, e_pos, e_rot)
        if ok:
            return IKResult(q, True, e_pos, e_rot, total_it, attempt,
                            time.perf_counter() - t0)
    return IKResult(best[1], False, best[2], best[3], total_it, restarts,
                    time.perf_counter() - t0)
