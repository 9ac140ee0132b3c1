"""Exact free flight vs PyBullet free flight of a spawned bottle (1 kHz)."""
import math

import numpy as np
import pybullet as p

from bottleflip_planner.release import flight as F
from bottleflip_sim import bodies
from bottleflip_core.scenario import load_scenario
from bottleflip_core.rotations import rotation_about

SC = load_scenario()
P = F.BottleParams.from_scenario(SC)


def _sim_flight(X0, w0, v0, duration_s=0.6, rate_hz=1000):
    c = p.connect(p.DIRECT)
    try:
        p.setGravity(0, 0, -P.gravity_m_s2, physicsClientId=c)
        p.setTimeStep(1.0 / rate_hz, physicsClientId=c)
        b = bodies.create_bottle(c, SC, [0, 0, 2.0])
        # PyBullet integrates semi-implicit Euler (v first, then p += h v): its
        # positions equal the exact parabola of v0 - g h/2 e_z. Spawning with the
        # half-step offset removes that known O(h) bias (2.9 mm at 0.6 s).
        v_spawn = np.asarray(v0, float) + np.array([0.0, 0.0, 0.5 * P.gravity_m_s2 / rate_hz])
        bodies.set_bottle_state(c, b, X0, w0, v_spawn)
        out = []
        for k in range(int(round(duration_s * rate_hz))):
            p.stepSimulation(physicsClientId=c)
            out.append(((k + 1) / rate_hz, bodies.bottle_pose(c, b), *bodies.bottle_velocity(c, b)))
        return out
    finally:
        p.disconnect(c)


def _angle(Ra, Rb):
    return math.degrees(math.acos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1, 1)))


def test_flight_matches_pybullet_planar_and_tumbling():
    X0 = np.eye(4)
    X0[:3, :3] = rotation_about(np.array([0.0, 1.0, 0.0]), 0.4)
    X0[:3, 3] = [0.6, 0.1, 0.6]
    cases = [(np.array([0.0, 8.0, 0.0]), np.array([1.5, 0.2, 2.2])),
             (np.array([1.5, 7.0, 3.0]), np.array([1.0, -0.5, 2.5]))]   # precessing
    for w0, v0 in cases:
        worst_pos, worst_ang = 0.0, 0.0
        for t, X_sim, w_sim, v_sim in _sim_flight(X0, w0, v0)[::20]:
            s = F.state_at(X0, w0, v0, t, P)
            worst_pos = max(worst_pos, np.linalg.norm(s.X_WB[:3, 3] - X_sim[:3, 3]))
            worst_ang = max(worst_ang, _angle(s.X_WB[:3, :3], X_sim[:3, :3]))
        assert worst_pos < 1e-3, f'position error {worst_pos*1e3:.3f} mm >= 1 mm (w0={w0})'
        assert worst_ang < 0.5, f'orientation error {worst_ang:.3f} deg >= 0.5 deg (w0={w0})'


def test_axisymmetric_closed_form_matches_rk4():
    R0 = rotation_about(np.array([1.0, 2.0, 3.0]), 0.7)
    w0 = np.array([1.0, 7.0, 3.0])
    Ra, wa = F._rotation_axisymmetric(R0, w0, P.inertia_com_kg_m2, 0.8)
    Rb, wb = F._rotation_rk4(R0, w0, P.inertia_com_kg_m2, 0.8)
    err = np.abs(Ra - Rb).max()
    assert err < 1e-9, f'closed form vs RK4 rotation error {err:.2e} >= 1e-9'
    assert np.abs(wa - wb).max() < 1e-8


def test_first_contact_is_a_root_and_first():
    X0 = np.eye(4)
    X0[:3, 3] = [0.6, 0.0, 0.5]
    w0, v0 = np.array([0.0, 8.0, 0.0]), np.array([1.2, 0.0, 2.3])
    imp = F.impact(X0, w0, v0, 0.0, P)
    assert imp is not None
    assert abs(F.rim_lowest_height(imp.state.X_WB, P.base_radius_m)) < 1e-9
    # the rim stays above the plane before the contact (checked on a fine grid)
    ts = np.linspace(0.0, imp.t - 1e-4, 400)
    low = min(F.rim_lowest_height(F.state_at(X0, w0, v0, t, P).X_WB, P.base_radius_m)
              for t in ts)
    assert low > 0.0, f'rim below plane {low} before first contact'
    # planar flip: cumulative flip = omega * t
    assert abs(imp.flip_angle - 8.0 * imp.t) < 1e-6
