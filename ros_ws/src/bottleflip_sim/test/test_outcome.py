"""Unit tests of outcome.py: pure functions and the throw state machine (no PyBullet)."""
import math

import numpy as np

from bottleflip_sim.outcome import (BottleState, ThrowMonitor, classify, flip_axis, flip_count_ok,
                                    footprint_inside, landing_error, signed_flip, tilt_angle)
from bottleflip_core.scenario import load_scenario

SC = load_scenario()


def _Ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _X(R=np.eye(3), p=(0, 0, 0)):
    X = np.eye(4)
    X[:3, :3] = R
    X[:3, 3] = p
    return X


def test_flip_axis_is_horizontal_and_perpendicular_to_velocity():
    a = flip_axis(np.array([2.0, 1.0, 3.0]))
    assert abs(np.linalg.norm(a) - 1) < 1e-12
    assert abs(a[2]) < 1e-12
    assert abs(np.dot(a, [2.0, 1.0, 0.0])) < 1e-12
    # throw along +x: forward flip (top towards +x) is a rotation about +y
    assert np.allclose(flip_axis(np.array([1.0, 0, 1.0])), [0, 1, 0])
    # vertical throw falls back to the horizontal spin axis
    assert np.allclose(flip_axis(np.array([0, 0, 3.0]), np.array([0.0, -5.0, 1.0])), [0, -1, 0])


def test_signed_flip_chooses_positive_sign():
    ang, ax = signed_flip(np.array([0.0, -6.0, 0.5]), np.array([0.0, 1.0, 0.0]))
    assert abs(ang - 6.0) < 1e-12 and np.allclose(ax, [0, -1, 0])


def test_tilt_footprint_landing_error():
    assert abs(tilt_angle(_X(_Ry(0.3))) - 0.3) < 1e-12
    assert footprint_inside([1.57, 0.0, 0], 0.03, [1.5, 0, 0], [0.2, 0.2])        # 0.07+0.03 = 0.10
    assert not footprint_inside([1.575, 0.0, 0], 0.03, [1.5, 0, 0], [0.2, 0.2])   # 0.105 > 0.10
    assert abs(landing_error([1.53, 0.04, 0.2], [1.5, 0, 0]) - 0.05) < 1e-12
    assert flip_count_ok(math.radians(400), 1, math.radians(60))
    assert not flip_count_ok(math.radians(290), 1, math.radians(60))


def test_classify_order():
    ok = dict(released=True, dropped=False, hit_robot=False, settled=True, on_target_platform=True,
              footprint_ok=True, upright=True, flip_ok=True)
    assert classify(**ok) == (True, '')
    for key, val, reason in (('released', False, 'no_release'),
                             ('dropped', True, 'dropped_before_release'),
                             ('hit_robot', True, 'hit_robot'), ('settled', False, 'not_settled'),
                             ('on_target_platform', False, 'missed_platform'),
                             ('footprint_ok', False, 'missed_platform'),
                             ('upright', False, 'fell_over'), ('flip_ok', False, 'wrong_flip_count')):
        assert classify(**{**ok, key: val}) == (False, reason)
    assert classify(**{**ok, 'settled': False, 'on_floor': True}) == (False, 'missed_platform')


def _synthetic_throw(omega_y, flight_s, touching_in_flight=set(), land_on='target', final_tilt=0.0):
    """A bottle spinning at omega_y about +y, flying along +x for flight_s, then landing."""
    dt = 0.001
    target = np.array([1.5, 0.0, 0.0])
    mon = ThrowMonitor(SC, target, np.array([0.2, 0.2, 0.75]))
    v = np.array([2.0, 0.0, 1.0])
    w = np.array([0.0, omega_y, 0.0])
    t = 0.0
    mon.release(BottleState(_X(), w, v, np.zeros(3), t))
    for _ in range(5):  # fingers still touching
        t += dt
        mon.update(BottleState(_X(), w, v, np.zeros(3), t), dt, {'robot', 'finger'})
    n = int(round(flight_s / dt))
    for i in range(n):
        t += dt
        mon.update(BottleState(_X(_Ry(omega_y * t)), w, v, np.zeros(3), t), dt,
                   touching_in_flight if i == n // 2 else set())
    X_final = _X(_Ry(final_tilt), target + [0.01, 0, 0])
    for _ in range(400):
        t += dt
        mon.update(BottleState(X_final, np.zeros(3), np.zeros(3), np.zeros(3), t), dt, {land_on})
        if mon.done:
            break
    return mon


def test_monitor_success_flip_and_settle():
    mon = _synthetic_throw(9.0, 0.7)
    assert mon.done
    out = mon.outcome()
    # flip = 9 rad/s over release..impact (0.005 s + 0.7 s)
    assert abs(out.flip_angle - 9.0 * 0.705) < 0.01
    assert out.success and out.failure_reason == ''
    assert abs(out.flight_time - 0.7) < 0.002
    assert out.settle_time < 0.01
    assert abs(out.landing_error - 0.01) < 1e-9
    # impact: last flight pose at t = 0.705 s: 9 * 0.705 rad about +y, 0.062 rad past upright
    assert abs(out.impact_angle - (9.0 * 0.705 - 2 * math.pi)) < 1e-6


def test_monitor_failures():
    assert _synthetic_throw(9.0, 0.7, touching_in_flight={'robot'}).outcome().failure_reason == 'hit_robot'
    assert _synthetic_throw(4.0, 0.7).outcome().failure_reason == 'wrong_flip_count'
    assert _synthetic_throw(9.0, 0.7, final_tilt=1.5).outcome().failure_reason == 'fell_over'
    assert _synthetic_throw(9.0, 0.7, land_on='floor').outcome().failure_reason == 'missed_platform'


def test_monitor_no_release_when_bottle_never_leaves():
    dt = 0.001
    mon = ThrowMonitor(SC, np.array([1.5, 0, 0]), np.array([0.2, 0.2, 0.75]))
    mon.release(BottleState(_X(), np.zeros(3), np.zeros(3), np.zeros(3), 0.0))
    t = 0.0
    while not mon.done and t < 10:
        t += dt
        mon.update(BottleState(_X(), np.zeros(3), np.zeros(3), np.zeros(3), t), dt, {'robot'})
    assert mon.done and t < float(SC.sim.max_flight_time_s) + 0.01
    assert mon.outcome().failure_reason == 'no_release'


def test_axial_spin_does_not_prevent_rest():
    import numpy as np
    from bottleflip_sim.outcome import is_at_rest
    z = np.array([0.0, 0.0, 1.0])
    spin = np.array([0.0, 0.0, 0.5])          # standing bottle turning on its base
    assert is_at_rest(np.zeros(3), spin, 0.01, 0.1, z)
    assert not is_at_rest(np.zeros(3), spin, 0.01, 0.1)          # without the axis: counted
    assert not is_at_rest(np.zeros(3), np.array([0.3, 0.0, 0.0]), 0.01, 0.1, z)   # tipping
