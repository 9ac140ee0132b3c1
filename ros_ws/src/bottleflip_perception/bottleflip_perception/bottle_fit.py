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
from bottleflip_core.rotations import quat_from_R as quat_xyzw_from_R
from bottleflip_core.rotations import rotation_from_rotvec


@dataclass
class BottleShape:
    """Bottle primitives in the bottle frame B (m); values from the scenario."""

    body_radius: float
    body_length: float
    neck_radius: float
    neck_z: float
    cap_radius: float
    cap_length: float
    cap_z: float

    @classmethod
    def from_scenario(cls, scenario) -> 'BottleShape':
        """Shape from scenario.bottle (the fields the simulator builds the bottle from)."""
        b = scenario.bottle
        return cls(body_radius=b.body_radius_m, body_length=b.body_length_m,
                   neck_radius=b.neck_radius_m, neck_z=b.neck_z_m, cap_radius=b.cap_radius_m,
                   cap_length=b.cap_length_m, cap_z=b.cap_z_m)

    @property
    def cap_top_z(self) -> float:
        """z_B of the cap's top face (m): the grasp target's height in B."""
        return self.cap_z + 0.5 * self.cap_length

    @property
    def height(self) -> float:
        """Overall length of the bottle along z_B (m)."""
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


def _capped_cylinder_sdf_grad(p: np.ndarray, radius: float, z0: float, z1: float):
    """(sdf, unit gradient) of a capped cylinder along z_B (analytic)."""
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    rho = np.hypot(x, y)
    dx = rho - radius
    below = z0 - z
    above = z - z1
    dz = np.maximum(below, above)
    sz = np.where(above >= below, 1.0, -1.0)
    dxp, dzp = np.maximum(dx, 0.0), np.maximum(dz, 0.0)
    out = np.hypot(dxp, dzp)
    d = np.minimum(np.maximum(dx, dz), 0.0) + out
    inside = out <= 0.0
    safe = np.where(inside, 1.0, out)
    wr = np.where(inside, (dx >= dz).astype(float), dxp / safe)
    wz = np.where(inside, (dz > dx).astype(float), dzp / safe)
    rs = np.where(rho > 1e-12, rho, 1.0)
    ux = np.where(rho > 1e-12, x / rs, 1.0)
    uy = np.where(rho > 1e-12, y / rs, 0.0)
    g = np.column_stack([wr * ux, wr * uy, wz * sz])
    return d, g


def _sdf_and_normal(p_B: np.ndarray, s: BottleShape, cap_only: bool):
    """(sdf (N,), unit outward normal (N, 3)) of the shape at p_B (bottle frame)."""
    d, g = _capped_cylinder_sdf_grad(p_B, s.cap_radius, s.cap_z - 0.5 * s.cap_length,
                                     s.cap_z + 0.5 * s.cap_length)
    if cap_only:
        return d, g
    db, gb = _capped_cylinder_sdf_grad(p_B, s.body_radius, 0.0, s.body_length)
    v = p_B - np.array([0.0, 0.0, s.neck_z])
    r = np.linalg.norm(v, axis=1)
    dn = r - s.neck_radius
    gn = v / np.maximum(r, 1e-12)[:, None]
    use_b = db < d
    d = np.where(use_b, db, d)
    g = np.where(use_b[:, None], gb, g)
    use_n = dn < d
    d = np.where(use_n, dn, d)
    g = np.where(use_n[:, None], gn, g)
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


@dataclass
class BottleFit:
    """Fitted bottle pose and its quality.

    X_WB: 4x4 pose of the bottle frame in world (yaw a convention).
    cov_pose: 5x5 covariance of (p_WB (3, m^2), rotations about x_B, y_B (rad^2)).
    rms_m: weighted rms residual; inlier_fraction: |r| < 3 scale; cost: mean
    robust cost (m^2); n_points: points used; dilation_m: estimated uniform
    surface offset (fit_dilation), else 0."""

    X_WB: np.ndarray
    cov_pose: np.ndarray
    rms_m: float
    inlier_fraction: float
    cost: float
    n_points: int
    iterations: int
    converged: bool
    dilation_m: float = 0.0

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
               fit_dilation: bool = False, dilation_prior_m: float = 0.002,
               robust_scale_min_m: float = 0.0015) -> BottleFit:
    """Robust Levenberg-Marquardt fit of the bottle shape to points p_W (N, 3,
    world, m) with per-point noise sigma_m (N, m), from the initial pose X_WB0
    (4x4).

    cap_only uses the cap cylinder alone as the shape; fit_rotation=False keeps
    the axis of X_WB0 and fits the translation only (the pose covariance then
    has zero rotation entries); fit_dilation also estimates a uniform surface
    offset (the shape grown by `dilation_m`, weak zero-mean prior of sd
    dilation_prior_m): a sensor or renderer that shows surfaces a little
    outside (or inside) the true ones then does not shift the centre."""
    n_pose = 5 if fit_rotation else 3
    npar = n_pose + (1 if fit_dilation else 0)
    P = np.asarray(p_W, float)
    sig = np.asarray(sigma_m, float)
    c = np.maximum(2.5 * sig, robust_scale_min_m)
    prior_w = (float(np.median(sig)) / dilation_prior_m) if fit_dilation else 0.0
    o = X_WB0[:3, 3].astype(float).copy()
    R = X_WB0[:3, :3].astype(float).copy()
    delta = 0.0
    lam = 1e-3
    converged = False

    def evaluate(o, R, delta):
        q = P - o
        d, n_B = _sdf_and_normal(q @ R, shape, cap_only)
        return q, d - delta, n_B @ R.T

    def robust_cost(d, delta):
        return float(np.mean(0.5 * c * c * np.log1p((d / c) ** 2))
                     + 0.5 * (prior_w * delta) ** 2 / len(d))

    def jacobian(q, n_W, R):
        qxn = np.cross(q, n_W)
        cols = [-n_W]
        if fit_rotation:
            cols += [-(qxn @ R[:, 0])[:, None], -(qxn @ R[:, 1])[:, None]]
        if fit_dilation:
            cols.append(-np.ones((len(q), 1)))
        return np.hstack(cols)

    q, d, n_W = evaluate(o, R, delta)
    cost = robust_cost(d, delta)
    it = 0
    for it in range(1, max_iterations + 1):
        w = 1.0 / (1.0 + (d / c) ** 2)
        J = jacobian(q, n_W, R)
        JtW = J.T * w
        A = JtW @ J
        b = -JtW @ d
        if fit_dilation:
            A[-1, -1] += prior_w ** 2
            b[-1] -= prior_w ** 2 * delta
        improved = False
        for _ in range(8):
            step = np.linalg.solve(A + lam * np.diag(np.diag(A) + 1e-9), b)
            o_new = o + step[:3]
            R_new = rotation_from_rotvec(step[3] * R[:, 0] + step[4] * R[:, 1]) @ R if fit_rotation else R
            delta_new = delta + (step[-1] if fit_dilation else 0.0)
            q_n, d_n, n_n = evaluate(o_new, R_new, delta_new)
            cost_n = robust_cost(d_n, delta_new)
            if cost_n <= cost:
                o, R, delta, q, d, n_W, cost = o_new, R_new, delta_new, q_n, d_n, n_n, cost_n
                lam = max(lam * 0.3, 1e-7)
                improved = True
                break
            lam *= 10.0
        if not improved or np.linalg.norm(step[:3]) < 2e-6 and np.linalg.norm(step[3:]) <= 2e-5:
            converged = True
            break
    # Re-orthonormalise, keep the yaw convention of the axis.
    R = frame_from_axis(R[:, 2])
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R, o
    q, d, n_W = evaluate(o, R, delta)
    w = 1.0 / (1.0 + (d / c) ** 2)
    J = jacobian(q, n_W, R)
    A = (J.T * w) @ J
    if fit_dilation:
        A[-1, -1] += prior_w ** 2
    dof = max(len(d) - npar, 1)
    s2 = float(np.sum(w * d * d) / dof)
    cov = np.zeros((5, 5))
    try:
        full = s2 * np.linalg.inv(A + 1e-12 * np.eye(npar))
        cov[:n_pose, :n_pose] = full[:n_pose, :n_pose]
    except np.linalg.LinAlgError:
        cov[:n_pose, :n_pose] = np.eye(n_pose)
    return BottleFit(X_WB=X, cov_pose=cov, rms_m=float(np.sqrt(np.sum(w * d * d) / np.sum(w))),
                     inlier_fraction=float(np.mean(np.abs(d) < 3 * c)),
                     cost=robust_cost(d, delta), n_points=len(d), iterations=it, converged=converged,
                     dilation_m=float(delta))


def _ray_capped_cylinder(o: np.ndarray, d: np.ndarray, radius: float, z0: float, z1: float):
    """Entry distance along rays o + t d (bottle frame, d unit, (N, 3)) into a
    capped cylinder about z_B; NaN where the ray misses it."""
    with np.errstate(divide='ignore', invalid='ignore'):
        # Slab z0 <= z <= z1.
        ta = (z0 - o[:, 2]) / d[:, 2]
        tb = (z1 - o[:, 2]) / d[:, 2]
        t_slab_in, t_slab_out = np.minimum(ta, tb), np.maximum(ta, tb)
        # Infinite cylinder x^2 + y^2 <= r^2.
        a = d[:, 0] ** 2 + d[:, 1] ** 2
        b = 2 * (o[:, 0] * d[:, 0] + o[:, 1] * d[:, 1])
        c = o[:, 0] ** 2 + o[:, 1] ** 2 - radius ** 2
        disc = b * b - 4 * a * c
        sq = np.sqrt(np.maximum(disc, 0.0))
        t_cyl_in = np.where(a > 1e-12, (-b - sq) / (2 * a), -np.inf)
        t_cyl_out = np.where(a > 1e-12, (-b + sq) / (2 * a), np.inf)
        inside_axial = c <= 0
        t_cyl_in = np.where((a <= 1e-12) & ~inside_axial, np.nan, t_cyl_in)
        t_in = np.maximum(t_slab_in, t_cyl_in)
        t_out = np.minimum(t_slab_out, t_cyl_out)
        hit = (disc >= 0) & (t_in <= t_out) & (t_in > 0)
    return np.where(hit, t_in, np.nan)


def fit_cap_along_rays(p_W: np.ndarray, sigma_m: np.ndarray, shape: BottleShape,
                       X_WB0: np.ndarray, p_W_camera: np.ndarray, fit_dilation: bool = True,
                       dilation_prior_m: float = 0.002, max_iterations: int = 20,
                       prior_cov_m2: np.ndarray | None = None,
                       robust_scale_min_m: float = 0.0015) -> BottleFit:
    """Translation (and optionally a uniform surface offset) of the cap cylinder
    with the axis of X_WB0 kept, from depth residuals measured *along each
    pixel's ray* (camera centre p_W_camera, world, m): the depth noise acts
    along the ray, so unlike closest-point residuals this is not biased near
    the cap's rims (where a noisy point is otherwise matched to the nearer
    face). Rays that miss the predicted cap use the signed distance instead.
    prior_cov_m2 (3x3, m^2): gaussian prior on the translation around X_WB0
    (the whole-bottle fit): it fixes what the cap alone cannot see (e.g. the
    position along the axis of a lying bottle whose cap end is hidden).
    p_W (N, 3) world m, sigma_m (N,) m. Returns a BottleFit (rotation
    covariance zero)."""
    P = np.asarray(p_W, float)
    cam = np.asarray(p_W_camera, float)
    ray = P - cam
    t_meas = np.linalg.norm(ray, axis=1)
    dirs = ray / t_meas[:, None]
    sig = np.asarray(sigma_m, float)
    c = np.maximum(2.5 * sig, robust_scale_min_m)
    R = X_WB0[:3, :3].astype(float).copy()
    npar = 4 if fit_dilation else 3
    s_ref = float(np.median(sig))
    prior_w = s_ref / dilation_prior_m if fit_dilation else 0.0
    Lam = np.zeros((3, 3)) if prior_cov_m2 is None else s_ref ** 2 * np.linalg.inv(prior_cov_m2)
    x0 = X_WB0[:3, 3].astype(float).copy()
    d_B = dirs @ R
    z0c = shape.cap_z - 0.5 * shape.cap_length

    def residual(x):
        o = x[:3]
        delta = x[3] if fit_dilation else 0.0
        o_B = (cam - o) @ R
        o_B = np.broadcast_to(o_B, d_B.shape)
        t_mod = _ray_capped_cylinder(o_B, d_B, shape.cap_radius + delta, z0c - delta,
                                     shape.cap_top_z + delta)
        r = t_meas - t_mod
        miss = ~np.isfinite(r)
        if miss.any():
            p_B = (P[miss] - o) @ R
            r[miss] = _capped_cylinder_sdf(p_B, shape.cap_radius, z0c, shape.cap_top_z) - delta
        return r

    def cost_of(r, x):
        pr = (prior_w * x[3]) ** 2 if fit_dilation else 0.0
        dx = x[:3] - x0
        pr += float(dx @ Lam @ dx)
        return float(np.mean(0.5 * c * c * np.log1p((r / c) ** 2)) + 0.5 * pr / len(r))

    def jacobian(x, r, h=1e-6):
        """Forward-difference Jacobian of the residuals at x (r = residual(x))."""
        J = np.empty((len(r), npar))
        for k in range(npar):
            xk = x.copy()
            xk[k] += h
            J[:, k] = (residual(xk) - r) / h
        return J

    x = np.zeros(npar)
    x[:3] = X_WB0[:3, 3]
    r = residual(x)
    cost = cost_of(r, x)
    lam, converged, it = 1e-3, False, 0
    for it in range(1, max_iterations + 1):
        w = 1.0 / (1.0 + (r / c) ** 2)
        J = jacobian(x, r)
        JtW = J.T * w
        A = JtW @ J
        b = -JtW @ r
        if fit_dilation:
            A[3, 3] += prior_w ** 2
            b[3] -= prior_w ** 2 * x[3]
        A[:3, :3] += Lam
        b[:3] -= Lam @ (x[:3] - x0)
        improved = False
        for _ in range(8):
            step = np.linalg.solve(A + lam * np.diag(np.diag(A) + 1e-12), b)
            x_new = x + step
            r_new = residual(x_new)
            cost_new = cost_of(r_new, x_new)
            if cost_new <= cost:
                x, r, cost = x_new, r_new, cost_new
                lam = max(lam * 0.3, 1e-7)
                improved = True
                break
            lam *= 10.0
        if not improved or np.linalg.norm(step) < 2e-6:
            converged = True
            break
    w = 1.0 / (1.0 + (r / c) ** 2)
    J = jacobian(x, r)
    A = (J.T * w) @ J
    if fit_dilation:
        A[3, 3] += prior_w ** 2
    A[:3, :3] += Lam
    s2 = float(np.sum(w * r * r) / max(len(r) - npar, 1))
    cov = np.zeros((5, 5))
    try:
        cov[:3, :3] = (s2 * np.linalg.inv(A + 1e-15 * np.eye(npar)))[:3, :3]
    except np.linalg.LinAlgError:
        cov[:3, :3] = np.eye(3)
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R, x[:3]
    return BottleFit(X_WB=X, cov_pose=cov, rms_m=float(np.sqrt(np.sum(w * r * r) / np.sum(w))),
                     inlier_fraction=float(np.mean(np.abs(r) < 3 * c)), cost=cost, n_points=len(r),
                     iterations=it, converged=converged,
                     dilation_m=float(x[3]) if fit_dilation else 0.0)
