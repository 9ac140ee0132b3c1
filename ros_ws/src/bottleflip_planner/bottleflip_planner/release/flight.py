"""Exact torque-free free flight of the bottle (no aerodynamics, no Euler steps).

No ROS import. Frames: W = world (z up); B = bottle frame (origin at the
base-disc centre, z_B to the cap); Bcm = COM, at z_B = com_z. Units: SI.

The COM is ballistic, p(t) = p0 + v0 t - g t^2 / 2 e_z. The rotation of the
axisymmetric bottle (Ixx = Iyy = I, Izz = J) is the closed-form regular
precession R(t) = exp(h^ phi_dot t) R0 exp(z^ psi_dot t), h = L/|L|,
phi_dot = |L| / I, psi_dot = (I - J)/J * phi_dot * (h . z_B). For a
non-axisymmetric inertia a fixed-step RK4 on (q, w_B) with 1e-4 s steps is used
(error << 1e-9 rad over a throw).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bottleflip_core.rotations import R_from_quat, quat_from_R, rotation_about

GRAVITY_M_S2 = 9.81


@dataclass
class BottleParams:
    """Bottle constants used by the flight and landing models (SI units)."""

    mass_kg: float
    inertia_com_kg_m2: tuple          # (Ixx, Iyy, Izz) about the COM, bottle axes
    com_z_m: float                    # COM height on the bottle axis, bottle frame
    base_radius_m: float              # radius of the base disc (bottom rim)
    height_m: float                   # total height (cap top)
    gravity_m_s2: float = GRAVITY_M_S2

    @staticmethod
    def from_scenario(scenario) -> 'BottleParams':
        """Read scenario.bottle (and sim.gravity_m_s2)."""
        b = scenario.bottle
        return BottleParams(b.mass_kg, b.inertia_com_kg_m2, b.com_z_m, b.body_radius_m,
                            b.cap_top_z_m, scenario.sim.gravity_m_s2)


def _rotation_axisymmetric(R0, w0_W, inertia, t):
    I, J = 0.5 * (inertia[0] + inertia[1]), inertia[2]
    z0 = R0[:, 2]
    L = I * w0_W + (J - I) * float(z0 @ w0_W) * z0     # R I_B R^T w
    Ln = np.linalg.norm(L)
    if Ln < 1e-15:
        return R0.copy(), np.zeros(3)
    h = L / Ln
    phid = Ln / I
    psid = (I - J) / J * phid * float(h @ z0)
    R = rotation_about(h, phid * t) @ R0 @ rotation_about(np.array([0.0, 0, 1]), psid * t)
    w = phid * h + psid * R[:, 2]
    return R, w


def _rotation_rk4(R0, w0_W, inertia, t, dt=1e-4):
    """Classical RK4 on (quaternion, body angular velocity): global error
    O(dt^4), far below 1e-9 rad over a throw at dt = 1e-4 s."""
    Ib = np.asarray(inertia, float)
    x, y, z, w = quat_from_R(R0)
    s = np.array([w, x, y, z, *(R0.T @ w0_W)])

    def f(s_):
        q, wb = s_[:4], s_[4:]
        qd = 0.5 * np.array([-q[1] * wb[0] - q[2] * wb[1] - q[3] * wb[2],
                             q[0] * wb[0] + q[2] * wb[2] - q[3] * wb[1],
                             q[0] * wb[1] + q[3] * wb[0] - q[1] * wb[2],
                             q[0] * wb[2] + q[1] * wb[1] - q[2] * wb[0]])
        wd = np.array([(Ib[1] - Ib[2]) * wb[1] * wb[2] / Ib[0],
                       (Ib[2] - Ib[0]) * wb[2] * wb[0] / Ib[1],
                       (Ib[0] - Ib[1]) * wb[0] * wb[1] / Ib[2]])
        return np.concatenate([qd, wd])
    n = max(1, int(math.ceil(abs(t) / dt)))
    h = t / n
    for _ in range(n):
        k1 = f(s)
        k2 = f(s + 0.5 * h * k1)
        k3 = f(s + 0.5 * h * k2)
        k4 = f(s + h * k3)
        s = s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    q = s[:4] / np.linalg.norm(s[:4])
    R = R_from_quat([q[1], q[2], q[3], q[0]])   # state quaternion is (w, x, y, z)
    return R, R @ s[4:]


def rotation_at(R_WB0: np.ndarray, w_WB0: np.ndarray, inertia, t: float):
    """Torque-free rotation: (R_WB(t), w_WB(t)) from R_WB0 (3x3) and w_WB0
    (rad/s, world) after t seconds; inertia (Ixx, Iyy, Izz) about the COM in B."""
    R0 = np.asarray(R_WB0, float)
    w0 = np.asarray(w_WB0, float)
    if abs(inertia[0] - inertia[1]) <= 1e-9 * max(inertia[0], 1e-12):
        return _rotation_axisymmetric(R0, w0, inertia, t)
    return _rotation_rk4(R0, w0, inertia, t)


@dataclass
class FlightState:
    """Bottle state at one instant of free flight (world frame, SI)."""

    t: float
    X_WB: np.ndarray       # 4x4 pose of B
    w_WB: np.ndarray       # rad/s
    p_WBcm: np.ndarray     # m
    v_WBcm: np.ndarray     # m/s


def state_at(X_WB0, w_WB0, v_WBcm0, t: float, params: BottleParams) -> FlightState:
    """Exact free-flight state t seconds after (X_WB0, w_WB0 rad/s, v_WBcm0 m/s)."""
    X0 = np.asarray(X_WB0, float)
    R0 = X0[:3, :3]
    p_cm0 = X0[:3, 3] + R0[:, 2] * params.com_z_m
    g = np.array([0.0, 0.0, -params.gravity_m_s2])
    p_cm = p_cm0 + np.asarray(v_WBcm0, float) * t + 0.5 * g * t * t
    v_cm = np.asarray(v_WBcm0, float) + g * t
    R, w = rotation_at(R0, w_WB0, params.inertia_com_kg_m2, t)
    X = np.eye(4)
    X[:3, :3] = R
    X[:3, 3] = p_cm - R[:, 2] * params.com_z_m
    return FlightState(t, X, w, p_cm, v_cm)


def bottle_state_at(release, t: float, params: BottleParams) -> FlightState:
    """Free-flight state t seconds after the release (a ReleaseState)."""
    return state_at(release.X_WB, release.w_WB, release.v_WBcm, t, params)


def rim_lowest_point(X_WB: np.ndarray, radius_m: float) -> np.ndarray:
    """World position (m) of the lowest point of the bottom rim (radius_m circle
    at the base of B); for an exactly upright bottle, the base centre's rim point
    along -x_B is returned (any rim point is lowest)."""
    R = X_WB[:3, :3]
    zb = R[:, 2]
    d = np.array([0.0, 0.0, -1.0]) - (-zb[2]) * zb
    n = np.linalg.norm(d)
    u = d / n if n > 1e-12 else -R[:, 0]
    return X_WB[:3, 3] + radius_m * u


def rim_lowest_height(X_WB: np.ndarray, radius_m: float) -> float:
    """Height (m, world z) of the lowest bottom-rim point."""
    zb = X_WB[:3, 2]
    return float(X_WB[2, 3] - radius_m * math.sqrt(max(0.0, 1.0 - zb[2] ** 2)))


def first_contact_time(X_WB0, w_WB0, v_WBcm0, plane_z_m: float, params: BottleParams,
                       t_max_s: float = 3.0, dt_scan_s: float = 0.002,
                       tol_s: float = 1e-12) -> float | None:
    """First time (s) at which the bottom rim's lowest point descends to the
    plane z = plane_z_m (world), found by scanning the exact flight and
    bisecting to tol_s. Only crossings while the bottle is upright-ish
    (z_B . e_z > 0, base facing down) and falling count. None if no contact
    before t_max_s."""
    def gap(t):
        s = state_at(X_WB0, w_WB0, v_WBcm0, t, params)
        return rim_lowest_height(s.X_WB, params.base_radius_m) - plane_z_m, s.X_WB[2, 2]

    g_prev, _ = gap(0.0)
    t_prev = 0.0
    t = dt_scan_s
    while t <= t_max_s + 1e-12:
        g_now, zz = gap(t)
        if g_prev > 0.0 >= g_now and zz > 0.0:
            lo, hi = t_prev, t
            while hi - lo > tol_s:
                mid = 0.5 * (lo + hi)
                if gap(mid)[0] > 0.0:
                    lo = mid
                else:
                    hi = mid
            return 0.5 * (lo + hi)
        g_prev, t_prev = g_now, t
        t += dt_scan_s
    return None


def tilt_about_flip_axis(R_WB: np.ndarray, d_W: np.ndarray) -> float:
    """Signed tilt (rad) of z_B from vertical in the vertical plane of the
    horizontal unit direction d_W: + = top tilted along d_W (for a forward flip
    this is over-rotated, leading edge first)."""
    zb = R_WB[:, 2]
    return math.atan2(float(zb @ d_W), float(zb[2]))


@dataclass
class Impact:
    """First contact of the bottom rim with a horizontal plane."""

    t: float                   # s after release
    state: FlightState         # state at contact
    impact_angle: float        # rad, + = over-rotated (leading edge first)
    flip_angle: float          # rad, cumulative rotation about the flip axis
    contact_point: np.ndarray  # world, m
    d_W: np.ndarray            # horizontal throw direction (unit)


def impact(X_WB0, w_WB0, v_WBcm0, plane_z_m: float, params: BottleParams,
           t_max_s: float = 3.0) -> Impact | None:
    """First contact with the plane z = plane_z_m: time, state, signed impact
    angle (rad) about the flip axis, cumulative flip angle (rad) and the
    world contact point. The throw direction is the horizontal release velocity."""
    t = first_contact_time(X_WB0, w_WB0, v_WBcm0, plane_z_m, params, t_max_s)
    if t is None:
        return None
    v0 = np.asarray(v_WBcm0, float)
    d = np.array([v0[0], v0[1], 0.0])
    d = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-9 else np.array([1.0, 0, 0])
    s = state_at(X_WB0, w_WB0, v_WBcm0, t, params)
    # cumulative flip: unwrap the tilt over a fine sampling of the flight
    n = max(8, int(t / 0.005))
    ang = [tilt_about_flip_axis(np.asarray(X_WB0)[:3, :3], d)]
    for k in range(1, n + 1):
        sk = state_at(X_WB0, w_WB0, v_WBcm0, t * k / n, params)
        ang.append(tilt_about_flip_axis(sk.X_WB[:3, :3], d))
    flip = float(np.unwrap(np.array(ang))[-1] - ang[0])
    return Impact(t, s, tilt_about_flip_axis(s.X_WB[:3, :3], d), flip,
                  rim_lowest_point(s.X_WB, params.base_radius_m), d)
