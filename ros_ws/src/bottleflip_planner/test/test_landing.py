"""Landing model: impact mechanics and agreement with PyBullet landings."""
import math

import numpy as np

from bottleflip_planner.release import landing as L
from bottleflip_planner.release.flight import BottleParams
from free_flight_check import FreeBottleScene, landing_spawn
from bottleflip_core.scenario import load_scenario

SC = load_scenario()
P = BottleParams.from_scenario(SC)


def test_impact_conserves_angular_momentum_about_edge():
    R, hc, I, m = P.base_radius_m, P.com_z_m, P.inertia_com_kg_m2[1], P.mass_kg
    for a, vx, vz, w in [(0.2, 1.0, -3.0, 8.0), (0.35, 0.5, -2.5, 6.0), (-0.1, 1.5, -3.5, 8.0)]:
        s = 1 if a >= 0 else -1
        wp, slid, vp = L.impact_about_edge(a, s, vx, vz, w, P, mu=5.0)   # no slip
        r = L._r_edge_to_com(a, s, R, hc)
        L_before = I * w + m * (r[1] * vx - r[0] * vz)
        L_after = I * wp + m * (r[1] * vp[0] - r[0] * vp[1])
        assert not slid
        assert abs(L_after - L_before) < 1e-12, f'angular momentum error {L_after - L_before}'
        # contact point at rest after the plastic impact
        v_edge = vp + wp * np.array([-r[1], r[0]])
        assert np.linalg.norm(v_edge) < 1e-12


def test_trailing_edge_falls_leading_window_stands():
    # DESIGN.md: under-rotated (trailing edge first) landings fall; slightly
    # over-rotated leading-edge landings stand inside a window 4..25 deg.
    for vx, vz, w in [(1.0, -3.5, 8.0), (1.5, -4.0, 8.0), (0.8, -3.0, 7.0)]:
        for a_deg in (-15, -10, -6):
            o = L.calibrated_outcome(math.radians(a_deg), vx, vz, w, P)
            assert not o.stands, f'trailing-edge landing {a_deg} deg predicted to stand'
        win = L.stable_window(vx, vz, w, P)
        assert win is not None
        width = math.degrees(win[1] - win[0])
        assert 10.0 <= width <= 35.0, f'window width {width:.1f} deg outside 10..35'
        assert 15.0 <= math.degrees(win[1]) <= 35.0, f'upper edge {math.degrees(win[1]):.1f}'


def test_backflip_window_is_under_rotated_leading_edge():
    # backflip (w < 0): over-rotated = top tilted back = trailing edge first: falls;
    # the stable window is under-rotated (tilt towards the target), leading edge first
    for vx, vz, w in [(1.0, -4.5, -7.5), (1.5, -5.0, -6.0)]:
        for a_deg in (-20, -10, -3):
            assert not L.calibrated_outcome(math.radians(a_deg), vx, vz, w, P).stands
        lo, hi, _ = L.stable_window(vx, vz, w, P)
        assert math.radians(10) < lo < hi < math.radians(45), f'window {np.degrees([lo, hi])}'


def test_window_moves_with_landing_velocity():
    hi = [L.stable_window(vx, -3.0, 8.0, P)[1] for vx in (0.5, 1.0, 1.5, 2.0)]
    assert all(np.diff(hi) < 0), f'upper edge should fall with vx: {np.degrees(hi)}'
    lo = [L.stable_window(0.5, vz, 8.0, P)[0] for vz in (-2.5, -3.5, -4.5)]
    assert all(np.diff(lo) > 0), f'lower edge should rise with |vz|: {np.degrees(lo)}'


def test_model_agrees_with_pybullet_on_grid():
    rows = []
    with FreeBottleScene(SC, [1.5, 0.0, 0.0]) as scene:
        for vx, vz, w in [(0.7, -3.0, 8.0), (1.5, -4.0, 8.0), (1.0, -4.5, 7.0),
                          (1.0, -4.5, -7.5), (1.5, -5.0, -6.0)]:      # forward and backflips
            for a_deg in np.arange(-6.0, 46.0, 3.0):
                X, wv, v = landing_spawn([1.5, 0, 0], [1, 0, 0], math.radians(a_deg), vx, vz, w, P)
                r = scene.run(X, wv, v, max_settle_s=1.5)
                sim = r.upright and r.on_target
                model = L.calibrated_outcome(math.radians(a_deg), vx, vz, w, P).stands
                rows.append(sim == model)
    agree = float(np.mean(rows))
    assert agree >= 0.85, f'model vs PyBullet agreement {agree:.3f} < 0.85 on {len(rows)} landings'
