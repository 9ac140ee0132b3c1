"""The wrench the gripper pads must apply to the held bottle, and how much of
the grasp's holding capacity it uses. No ROS import.

Newton-Euler for the bottle (a rigid body; the water is treated as frozen):
    F = m (a_cm - g),   tau_cm = I alpha + w x (I w),   n_G = tau_cm + r x F
with r = p_cm - p_G; F and n_G are the force and torque (about the TCP G)
the pads must apply, expressed in the gripper frame G.

Grasp capacity model (two flat rubber pads squeezing the 20 mm cap along x_G
with normal force N = grip_force_n each; the cap contacts each pad along a
line of length L (the cap length inside the fingers) parallel to z_G, the
pads at x_G = -/+ r_cap):
* friction-borne components, combined on an ellipsoidal limit surface:
    F_y, F_z (tangential)   capacity 2 mu N
    M_x (twist about the pad normal, line contact, uniform pressure)
                            capacity 2 * mu N L / 4 = mu N L / 2
    M_z (spin about the cap axis)  capacity 2 mu N r_cap
    u_friction = sqrt((F_t/(2 mu N))^2 + (M_x/(mu N L/2))^2 + (M_z/(2 mu N r_cap))^2)
* normal-force-borne components (the jaws are mechanically coupled, so a
  net x force shifts normal force from one pad to the other):
    F_x                     capacity 2 N (one pad unloads)
    M_y (the flip axis: centre of pressure moving along the contact line)
                            capacity (N1 + N2) L / 2 = N L
The grasp holds while every utilisation <= 1; the planner keeps them below
1 / safety_factor.

A grasp tilted about the pad normal (bottleflip_planner.grasp.grasp_family:
the gripper turned by beta about x_G) has its contact line along the bottle
axis, not z_G: the capacities above then hold in the contact frame C = G
turned by beta about x_G (x_C = x_G, y_C the flip axis y_B, z_C = -z_B), and
the wrench is taken into C before the utilisations (GraspCapacity.R_GC); L is
the contact line's length inside the finger (grasp_family.contact_length).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from bottleflip_core import robot_model as rm
from bottleflip_planner.grasp import grasp_family as GF
from bottleflip_planner.grasp.grasp_family import TOP_DOWN_TILT_RAD

GRAVITY_W_M_S2 = np.array([0.0, 0.0, -9.81])


@dataclass
class GraspCapacity:
    """Holding capacity of the cap grasp (N, N m); see the module docstring."""

    tangential_n: float
    normal_x_n: float
    twist_x_nm: float
    pitch_y_nm: float
    spin_z_nm: float
    R_GC: np.ndarray | None = None     # contact frame in G (None: C = G, the top-down grasp)

    @classmethod
    def from_scenario(cls, scenario, X_GB: np.ndarray) -> 'GraspCapacity':
        """Capacity for the scenario's gripper (grip_force_n, pad_friction)
        and bottle cap, with the grasp X_GB (4x4, B in G)."""
        g, b = scenario.gripper, scenario.bottle
        N = g.grip_force_n
        mu = g.pad_friction
        r_cap = b.cap_radius_m
        cap_top_B = b.cap_z_m + b.cap_length_m / 2
        z_tcp_site, tilt = GF.site_of(X_GB)
        R_GC = None
        if abs(tilt) < TOP_DOWN_TILT_RAD:
            # Grasp depth: the TCP sits at z_B = X_GB's origin offset; fingers end TCP_FROM_TIP beyond.
            z_tcp_B = float(np.asarray(X_GB)[2, 3])
            finger_tip_B = z_tcp_B - rm.TCP_FROM_TIP
            cap_bottom_B = b.cap_z_m - b.cap_length_m / 2
            L = min(cap_top_B, z_tcp_B + rm.FINGER_LEN) - max(cap_bottom_B, finger_tip_B)
        else:
            L = GF.contact_length(b, GF.GraspSite('cap', z_tcp_site, tilt))
            R_GC = GF.R_x(tilt)
        L = max(L, 1e-3)
        return cls(tangential_n=2 * mu * N, normal_x_n=2 * N, twist_x_nm=mu * N * L / 2,
                   pitch_y_nm=N * L, spin_z_nm=2 * mu * N * r_cap, R_GC=R_GC)


def grasp_wrench_G(R_WG, a_WG, w_WG, alpha_WG, X_GB, mass_kg, p_Bcm, I_Bcm,
                   gravity_W=GRAVITY_W_M_S2):
    """Force F_G (3,) N and torque n_G (3,) N m about the TCP that the pads
    apply to the bottle, in gripper coordinates G.

    R_WG: TCP orientation; a_WG: classical acceleration of the TCP origin
    (m/s^2, W); w_WG, alpha_WG: angular velocity/acceleration (rad/s, rad/s^2,
    W); X_GB: grasp (4x4); p_Bcm: COM in B (m); I_Bcm: 3x3 inertia about the
    COM in B axes (kg m^2). Accepts numpy arrays or CasADi expressions.
    The mass and p_Bcm may also be CasADi symbols (the swing NLP's bottle parameters)."""
    sym_bottle = isinstance(p_Bcm, (ca.SX, ca.MX)) or isinstance(mass_kg, (ca.SX, ca.MX))
    sym = sym_bottle or not isinstance(R_WG, np.ndarray) or not isinstance(a_WG, np.ndarray)
    X_GB = np.asarray(X_GB, float)
    R_GB = X_GB[:3, :3]
    if isinstance(p_Bcm, (ca.SX, ca.MX)):
        r_G = ca.mtimes(ca.DM(R_GB), ca.reshape(p_Bcm, 3, 1)) + ca.DM(X_GB[:3, 3])
    else:
        r_G = R_GB @ np.asarray(p_Bcm, float) + X_GB[:3, 3]        # COM from the TCP, in G
    I_G = R_GB @ np.asarray(I_Bcm, float) @ R_GB.T
    RT = R_WG.T
    a = RT @ a_WG
    w = RT @ w_WG
    al = RT @ alpha_WG
    g = RT @ np.asarray(gravity_W, float)
    cross = (lambda x, y: ca.cross(x, y)) if sym else np.cross
    if sym:
        r_G, I_G = (r_G if isinstance(r_G, (ca.SX, ca.MX)) else ca.DM(r_G)), ca.DM(I_G)
        a, w, al, g = (ca.reshape(v, 3, 1) for v in (a, w, al, g))
    a_cm = a + cross(al, r_G) + cross(w, cross(w, r_G))
    F = mass_kg * (a_cm - g)
    tau_cm = I_G @ al + cross(w, I_G @ w)
    n = tau_cm + cross(r_G, F)
    return F, n


def grasp_utilisation_squared(F_G, n_G, cap: GraspCapacity):
    """Squared utilisations (friction, normal_x, pitch_y) of the grasp by the
    wrench (F_G N, n_G N m, G frame): smooth, for optimisation constraints.
    Works on numpy arrays (-> (3,)) and CasADi expressions (-> 3x1)."""
    if cap.R_GC is not None:          # the tilted grasp: the wrench in the contact frame
        if isinstance(F_G, np.ndarray) and isinstance(n_G, np.ndarray):
            F_G, n_G = cap.R_GC.T @ np.ravel(F_G), cap.R_GC.T @ np.ravel(n_G)
        else:
            RT = ca.DM(cap.R_GC.T)
            F_G, n_G = ca.mtimes(RT, ca.reshape(F_G, 3, 1)), ca.mtimes(RT, ca.reshape(n_G, 3, 1))
    fr = ((F_G[1]**2 + F_G[2]**2) / cap.tangential_n**2 + (n_G[0] / cap.twist_x_nm)**2
          + (n_G[2] / cap.spin_z_nm)**2)
    nx = (F_G[0] / cap.normal_x_n)**2
    my = (n_G[1] / cap.pitch_y_nm)**2
    if isinstance(F_G, np.ndarray) and isinstance(n_G, np.ndarray):
        return np.array([float(fr), float(nx), float(my)])
    return ca.vertcat(fr, nx, my)


def grasp_utilisation(F_G, n_G, cap: GraspCapacity) -> np.ndarray:
    """Utilisations (friction, normal_x, pitch_y) of the grasp capacity by the
    wrench (F_G N, n_G N m, G frame, numpy); each must stay <= 1 for the
    grasp to hold (module docstring)."""
    return np.sqrt(grasp_utilisation_squared(np.ravel(F_G), np.ravel(n_G), cap))
