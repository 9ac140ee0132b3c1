"""Grasp wrench and capacity model (grasp_wrench.py)."""
import casadi as ca
import numpy as np

from bottleflip_planner.swing.grasp_wrench import (GraspCapacity, grasp_utilisation, grasp_utilisation_squared,
                                             grasp_wrench_G)
from bottleflip_planner.swing.swing_nlp import default_X_GB
from bottleflip_core.scenario import load_scenario

SC = load_scenario()
X_GB = default_X_GB()
M = SC.bottle.mass_kg
P_BCM = np.array([0, 0, SC.bottle.com_z_m])
I_BCM = np.diag(SC.bottle.inertia_com_kg_m2)
R_WG_DOWN = np.diag([1.0, -1.0, -1.0])     # TCP pointing down, bottle upright below it
Z3 = np.zeros(3)


def test_capacity_numbers_from_scenario():
    """80 N per pad, mu 1.0, 20 mm contact, r_cap 10 mm (module docstring)."""
    cap = GraspCapacity.from_scenario(SC, X_GB)
    assert abs(cap.tangential_n - 160.0) < 1e-9
    assert abs(cap.normal_x_n - 160.0) < 1e-9
    assert abs(cap.pitch_y_nm - 80.0 * 0.02) < 1e-9
    assert abs(cap.twist_x_nm - 1.0 * 80.0 * 0.02 / 2) < 1e-9
    assert abs(cap.spin_z_nm - 2 * 80.0 * 0.01) < 1e-9


def test_static_hold_is_weight_along_the_bottle_axis():
    """Hanging still: the pads carry m g upward (along -z_G) and no torque."""
    F, n = grasp_wrench_G(R_WG_DOWN, Z3, Z3, Z3, X_GB, M, P_BCM, I_BCM)
    assert np.allclose(F, [0, 0, -M * 9.81], atol=1e-12)
    assert np.abs(n).max() < 1e-12


def test_horizontal_acceleration_loads_the_flip_axis():
    """a = 10 m/s^2 along x_W (= x_G): M_y = m a d with d = 0.15 m COM below
    the TCP, utilisation of the pitch capacity = m a d / (N L)."""
    a = np.array([10.0, 0, 0])
    F, n = grasp_wrench_G(R_WG_DOWN, a, Z3, Z3, X_GB, M, P_BCM, I_BCM)
    d = 0.18 - 0.03
    assert abs(abs(n[1]) - M * 10.0 * d) < 1e-9
    cap = GraspCapacity.from_scenario(SC, X_GB)
    u = grasp_utilisation(F, n, cap)
    assert abs(u[2] - M * 10.0 * d / cap.pitch_y_nm) < 1e-9
    assert abs(u[1] - M * 10.0 / cap.normal_x_n) < 1e-9


def test_rotation_terms_and_casadi_agree_with_numpy():
    """Spinning at w about y_W with angular acceleration: centripetal force
    m w^2 d along the axis, torque (I_cm + m d^2) alpha; CasADi = numpy."""
    w = np.array([0, 6.0, 0])
    al = np.array([0, 30.0, 0])
    F, n = grasp_wrench_G(R_WG_DOWN, Z3, w, al, X_GB, M, P_BCM, I_BCM)
    d = 0.15
    # Centripetal: COM (below the TCP) pulled toward the TCP -> pads pull along -z_G plus gravity.
    assert abs(F[2] - (-M * 36.0 * d - M * 9.81)) < 1e-9
    assert abs(abs(n[1]) - (I_BCM[1, 1] + M * d * d) * 30.0) < 1e-9
    cap = GraspCapacity.from_scenario(SC, X_GB)
    Rs, as_, ws, als = ca.SX.sym('R', 3, 3), ca.SX.sym('a', 3), ca.SX.sym('w', 3), ca.SX.sym('al', 3)
    Fs, ns = grasp_wrench_G(Rs, as_, ws, als, X_GB, M, P_BCM, I_BCM)
    fn = ca.Function('f', [Rs, as_, ws, als], [Fs, ns, grasp_utilisation_squared(Fs, ns, cap)])
    rng = np.random.default_rng(0)
    for _ in range(5):
        R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        R *= np.sign(np.linalg.det(R))
        args = (R, rng.normal(size=3) * 10, rng.normal(size=3) * 5, rng.normal(size=3) * 20)
        F1, n1 = grasp_wrench_G(*args, X_GB, M, P_BCM, I_BCM)
        F2, n2, u2 = fn(*args)
        assert np.abs(np.asarray(F2).ravel() - F1).max() < 1e-9
        assert np.abs(np.asarray(n2).ravel() - n1).max() < 1e-9
        assert np.abs(np.sqrt(np.asarray(u2).ravel()) - grasp_utilisation(F1, n1, cap)).max() < 1e-9
