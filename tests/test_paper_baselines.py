"""Paper baselines (T=500 forward Euler): constraints hold, and the exact
flight of their release lands where their Euler model says (within the
discretisation error)."""
import math

import numpy as np

from bottleflip_planner.release import flight as F
import paper_baselines as PB
from free_flight_check import FreeBottleScene
from bottleflip_core.scenario import load_scenario

SC = load_scenario()
P = F.BottleParams.from_scenario(SC)
TARGET = np.array([1.5, 0.3, 0.0])


def _com_at(rs, t):
    s = F.state_at(rs.X_WB, rs.w_WB, rs.v_WBcm, t, P)
    return s.p_WBcm, s.X_WB


def test_naive_reaches_target_pose():
    rs = PB.plan_release_naive(SC, TARGET)
    p_cm, X = _com_at(rs, rs.flight_time)
    want = TARGET + np.array([0.0, 0.0, P.com_z_m])
    h = rs.meta['h']
    # forward Euler's position error is g h T / 2 (about 4 mm here)
    bound = P.gravity_m_s2 * h * rs.flight_time / 2 + 1e-3
    err = np.linalg.norm(p_cm - want)
    assert err < bound, f'exact-flight COM error {err*1e3:.1f} mm >= {bound*1e3:.1f} mm'
    tilt = math.degrees(math.acos(np.clip(X[2, 2], -1, 1)))
    assert tilt < 0.5, f'naive lands with tilt {tilt:.2f} deg, should be upright'
    assert abs(np.linalg.norm(rs.w_WB) * rs.flight_time - 2 * math.pi) < 1e-6
    assert 0.4 - 1e-9 <= rs.flight_time <= 1.2 + 1e-9


def test_rimless_constraints():
    rs = PB.plan_release_rimless(SC, TARGET)
    th_imp = -rs.impact_angle
    assert -1e-6 <= th_imp <= math.pi / 6 + 1e-6, f'impact angle {math.degrees(th_imp):.1f} deg'
    # theta_dot_A >= 0 (equation 2) at the impact velocity
    v = rs.impact_velocity
    d = TARGET[:2] / np.linalg.norm(TARGET[:2])
    vx, vz_down = float(v[:2] @ d), -float(v[2])
    alpha = math.atan2(P.base_radius_m, P.com_z_m)
    thA = alpha - th_imp
    assert vx * math.cos(thA) + vz_down * math.sin(thA) >= -1e-6
    p_cm, _ = _com_at(rs, rs.flight_time)
    err = np.linalg.norm(p_cm - (TARGET + np.array([0, 0, P.com_z_m])))
    bound = P.gravity_m_s2 * rs.meta['h'] * rs.flight_time / 2 + 1e-3
    assert err < bound, f'rimless exact-flight COM error {err*1e3:.1f} mm >= {bound*1e3:.1f} mm'


def test_baseline_trailing_edge_landing_falls_in_pybullet():
    # DESIGN.md's measured warning: trailing-edge (under-rotated) landings fall.
    rs = PB.plan_release_rimless(SC, TARGET)
    with FreeBottleScene(SC, TARGET) as scene:
        r = scene.run(rs.X_WB, rs.w_WB, rs.v_WBcm)
    assert not r.success and r.tilt_deg > 10.0, f'tilt {r.tilt_deg:.1f} deg, reason {r.reason}'
