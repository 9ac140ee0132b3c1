"""Least-squares fit of the known bottle shape to a world-frame point cloud.

The bottle (scenario `bottle` section, frame B: origin at the base-disc
centre, z_B towards the cap) is the union of a body cylinder (radius
body_radius_m, z_B 0..body_length_m), a neck sphere (neck_radius_m at
neck_z_m) and a cap cylinder (cap_radius_m, cap_length_m centred at cap_z_m).
Each observed surface point should lie on the surface: the residual is the
signed distance function (SDF) of the shape at the point. The pose (origin
p_WB and axis z_B; the yaw about the axis is unobservable and kept fixed) is
found by Levenberg-Marquardt with Cauchy (robust) weights, from several
starting hypotheses; the covariance comes from the weighted normal matrix.

No ROS import. Units: m, rad.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class BottleShape:
    """Bottle primitives in the bottle frame B (m)."""

    body_radius: float = 0.03
    body_length: float = 0.14
    neck_radius: float = 0.03
    neck_z: float = 0.14
    cap_radius: float = 0.01
    cap_length: float = 0.04
    cap_z: float = 0.17

    @classmethod
    def from_scenario(cls, scenario) -> 'BottleShape':
        """Shape from scenario.bottle (same fields and defaults as the simulator)."""
        b = scenario.bottle
        return cls(body_radius=float(b['body_radius_m']), body_length=float(b['body_length_m']),
                   neck_radius=float(b.get('neck_radius_m', b['body_radius_m'])),
                   neck_z=float(b.get('neck_z_m', b['body_length_m'])),
                   cap_radius=float(b.get('cap_radius_m', 0.01)),
                   cap_length=float(b.get('cap_length_m', 0.04)),
                   cap_z=float(b.get('cap_z_m', 0.17)))

    @property
    def cap_top_z(self) -> float:
        """z_B of the cap's top face (m): the grasp target's height in B."""
        return self.cap_z + 0.5 * self.cap_length

    @property
    def height(self) -> float:
        return max(self.cap_top_z, self.neck_z + self.neck_radius, self.body_length)


def _capped_cylinder_sdf(p: np.ndarray, radius: float, z0: float, z1: float) -> np.ndarray:
    rho = np.hypot(p[:, 0], p[:, 1])
    dx = rho - radius
    dz = np.maximum(z0 - p[:, 2], p[:, 2] - z1)
    inside = np.minimum(np.maximum(dx, dz), 0.0)
    return inside + np.hypot(np.maximum(dx, 0.0), np.maximum(dz, 0.0))


def shape_sdf(p_B: np.ndarray, s: BottleShape, cap_only: bool = False) -> np.ndarray:
    """Signed distance (m, > 0 outside) of points p_B (N, 3, bottle frame, m)
    to the bottle surface (or to the cap cylinder alone)."""
    cap = _capped_cylinder_sdf(p_B, s.cap_radius, s.cap_z - 0.5 * s.cap_length,
                               s.cap_z + 0.5 * s.cap_length)
    if cap_only:
        return cap
    body = _capped_cylinder_sdf(p_B, s.body_radius, 0.0, s.body_length)
    neck = np.linalg.norm(p_B - np.array([0.0, 0.0, s.neck_z]), axis=1) - s.neck_radius
    return np.minimum(np.minimum(body, neck), cap)


def _sdf_and_normal(p_B: np.ndarray, s: BottleShape, cap_only: bool):
    h = 1e-6
    d = shape_sdf(p_B, s, cap_only)
    g = np.empty_like(p_B)
    for k in range(3):
        q = p_B.copy()
        q[:, k] += h
        g[:, k] = (shape_sdf(q, s, cap_only) - d) / h
    g /= np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-12)
    return d, g


def frame_from_axis(axis_W: np.ndarray) -> np.ndarray:
    """Rotation R_WB (3x3) with z_B = axis_W (unit) and x_B the world x (or y,
    if the axis is near x) made orthogonal to it: the yaw is a convention."""
    a = np.asarray(axis_W, float)
    a = a / np.linalg.norm(a)
    ref = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = ref - a * (ref @ a)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(a, x), a])


def _rodrigues(w: np.ndarray) -> np.ndarray:
    th = float(np.linalg.norm(w))
    if th < 1e-12:
        return np.eye(3)
    k = w / th
    Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * Kx + (1 - np.cos(th)) * Kx @ Kx


@dataclass
class BottleFit:
    """Fitted bottle pose and its quality.

    X_WB: 4x4 pose of the bottle frame in world (yaw a convention).
    cov_pose: 5x5 covariance of (p_WB (3, m^2), rotations about x_B, y_B (rad^2)).
    rms_m: weighted rms residual; inlier_fraction: |r| < 3 scale; cost: mean
    robust cost (m^2); n_points: points used."""

    X_WB: np.ndarray
    cov_pose: np.ndarray
    rms_m: float
    inlier_fraction: float
    cost: float
    n_points: int
    iterations: int
    converged: bool

    @property
    def axis_W(self) -> np.ndarray:
        """Unit bottle axis (base to cap) in world."""
        return self.X_WB[:3, 2].copy()

    def point_W(self, z_B: float) -> np.ndarray:
        """World position (m) of the axis point at height z_B (m) in B."""
        return self.X_WB[:3, 3] + z_B * self.X_WB[:3, 2]

    def point_cov(self, z_B: float) -> np.ndarray:
        """3x3 covariance (m^2) of point_W(z_B), propagated from cov_pose."""
        R = self.X_WB[:3, :3]
        a = R[:, 2] * z_B
        # d p / d omega_k = omega_k-axis x a, omega about x_B and y_B (world vectors).
        G = np.column_stack([np.eye(3), np.cross(R[:, 0], a), np.cross(R[:, 1], a)])
        return G @ self.cov_pose @ G.T


def fit_bottle(p_W: np.ndarray, sigma_m: np.ndarray, shape: BottleShape, X_WB0: np.ndarray,
               max_iterations: int = 30, cap_only: bool = False, fit_rotation: bool = True,
               robust_scale_min_m: float = 0.0015) -> BottleFit:
    """Robust Levenberg-Marquardt fit of the bottle shape to points p_W (N, 3,
    world, m) with per-point noise sigma_m (N, m), from the initial pose X_WB0
    (4x4). cap_only uses the cap cylinder alone as the shape; fit_rotation=False
    keeps the axis of X_WB0 and fits the translation only (the pose covariance
    then has zero rotation entries)."""
    npar = 5 if fit_rotation else 3
    P = np.asarray(p_W, float)
    c = np.maximum(2.5 * np.asarray(sigma_m, float), robust_scale_min_m)
    o = X_WB0[:3, 3].astype(float).copy()
    R = X_WB0[:3, :3].astype(float).copy()
    lam = 1e-3
    converged = False

    def evaluate(o, R):
        q = P - o
        d, n_B = _sdf_and_normal(q @ R, shape, cap_only)
        return q, d, n_B @ R.T

    def robust_cost(d):
        return float(np.mean(0.5 * c * c * np.log1p((d / c) ** 2)))

    q, d, n_W = evaluate(o, R)
    cost = robust_cost(d)
    it = 0
    for it in range(1, max_iterations + 1):
        w = 1.0 / (1.0 + (d / c) ** 2)
        qxn = np.cross(q, n_W)
        J = np.column_stack([-n_W, -(qxn @ R[:, 0]), -(qxn @ R[:, 1])])[:, :npar]
        JtW = J.T * w
        A = JtW @ J
        b = -JtW @ d
        improved = False
        for _ in range(8):
            step = np.linalg.solve(A + lam * np.diag(np.diag(A) + 1e-9), b)
            o_new = o + step[:3]
            R_new = _rodrigues(step[3] * R[:, 0] + step[4] * R[:, 1]) @ R if fit_rotation else R
            q_n, d_n, n_n = evaluate(o_new, R_new)
            cost_n = robust_cost(d_n)
            if cost_n <= cost:
                o, R, q, d, n_W, cost = o_new, R_new, q_n, d_n, n_n, cost_n
                lam = max(lam * 0.3, 1e-7)
                improved = True
                break
            lam *= 10.0
        if not improved or (np.linalg.norm(step[:3]) < 2e-6 and np.linalg.norm(step[3:]) <= 2e-5):
            converged = True
            break
    # Re-orthonormalise, keep the yaw convention of the axis.
    R = frame_from_axis(R[:, 2])
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R, o
    q, d, n_W = evaluate(o, R)
    w = 1.0 / (1.0 + (d / c) ** 2)
    qxn = np.cross(q, n_W)
    J = np.column_stack([-n_W, -(qxn @ R[:, 0]), -(qxn @ R[:, 1])])[:, :npar]
    A = (J.T * w) @ J
    dof = max(len(d) - npar, 1)
    s2 = float(np.sum(w * d * d) / dof)
    cov = np.zeros((5, 5))
    try:
        cov[:npar, :npar] = s2 * np.linalg.inv(A + 1e-12 * np.eye(npar))
    except np.linalg.LinAlgError:
        cov[:npar, :npar] = np.eye(npar)
    return BottleFit(X_WB=X, cov_pose=cov, rms_m=float(np.sqrt(np.sum(w * d * d) / np.sum(w))),
                     inlier_fraction=float(np.mean(np.abs(d) < 3 * c)),
                     cost=robust_cost(d), n_points=len(d), iterations=it, converged=converged)
