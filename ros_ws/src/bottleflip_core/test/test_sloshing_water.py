"""The sliding water's free flight (bottleflip_core.sloshing_water): the
physics the planner predicts the flip with. Bounds are stated next to each
assertion; the comparison with the simulator is in
bottleflip_sim/test/test_slosh.py."""
import math

import pytest

from bottleflip_core.scenario import load_scenario
from bottleflip_core.sloshing_water import (WATER_LINK_INERTIA, fill_from_mass, fill_from_water_shift, planar_flight,
                                           planar_flight_series, slides, split_mass, water_shift_m)


def _I(sp, s):
    """Transverse inertia about the whole COM, the water link's own (PyBullet) inertia included."""
    return sp.transverse_inertia(s) + WATER_LINK_INERTIA


def _bottle(fill, damping_time_s=0.05):
    return load_scenario(overrides={'bottle': {'water': {'model': 'slosh', 'fill_fraction': fill,
                                                         'damping_time_s': damping_time_s}}}).bottle


@pytest.mark.parametrize('fill', [0.4, 0.55, 0.7])
def test_angular_momentum_is_conserved_and_the_spin_falls(fill):
    sp = split_mass(_bottle(fill))
    f = planar_flight(sp, -6.9, 0.77)
    # I(s) w about the whole bottle's COM is the one conserved quantity (no torque in flight)
    L0 = _I(sp, 0.0) * 6.9
    assert _I(sp, f.s_m) * f.omega_rad_s == pytest.approx(L0, rel=1e-9)
    # the water moved out towards the shoulder (within the travel), the spin fell, the flip is short of |w| T
    assert 0.005 < f.s_m <= sp.travel_m + 1e-12
    assert f.omega_rad_s < 6.9 * 0.95
    assert f.rotation_rad < f.rigid_rotation_rad - math.radians(5.0)
    assert f.com_z_m > sp.com_z(0.0)


def test_more_water_takes_more_flip():
    loss = [planar_flight(split_mass(_bottle(fill)), 6.9, 0.77).rigid_rotation_rad
            - planar_flight(split_mass(_bottle(fill)), 6.9, 0.77).rotation_rad for fill in (0.3, 0.4, 0.5, 0.6, 0.7)]
    assert all(b > a for a, b in zip(loss, loss[1:])), loss
    # fill 0.7 loses over 60 deg of a 304 deg rigid flip (the simulator: 77.5 deg), fill 0.3 under 5
    assert math.degrees(loss[-1]) > 60.0 and math.degrees(loss[0]) < 5.0


def test_stiffer_damping_takes_less_flip():
    fast = planar_flight(split_mass(_bottle(0.5, 0.2)), 6.9, 0.77)
    slow = planar_flight(split_mass(_bottle(0.5, 0.01)), 6.9, 0.77)
    assert fast.rotation_rad < slow.rotation_rad


def test_no_spin_no_slide_and_the_rigid_cases():
    sp = split_mass(_bottle(0.5))
    f = planar_flight(sp, 0.0, 0.8)
    assert f.s_m == 0.0 and f.rotation_rad == 0.0
    # a column that ends below the COM cannot slide: the rigid |w| T exactly
    low = split_mass(_bottle(0.2))
    assert not slides(low)
    r = planar_flight(low, 7.0, 0.8)
    assert r.rotation_rad == pytest.approx(5.6, abs=1e-12) and r.rotation_scale == pytest.approx(1.0)


def test_the_end_stop_holds_the_water():
    sp = split_mass(_bottle(0.7))
    f = planar_flight(sp, 9.0, 1.5)       # long and fast: the water reaches the shoulder and stays
    assert f.s_m == pytest.approx(sp.travel_m, abs=1e-12)
    assert f.omega_rad_s == pytest.approx(9.0 * _I(sp, 0.0) / _I(sp, sp.travel_m),
                                          rel=1e-9)


@pytest.mark.parametrize('fill', [0.5, 0.7])
def test_a_series_is_the_flights_at_its_times(fill):
    """planar_flight_series (one integration, used to tabulate the flight for
    the physical frontier) gives planar_flight at each of its times, to 1e-9."""
    sp = split_mass(_bottle(fill))
    series = planar_flight_series(sp, 7.5, 0.025, 40)
    assert len(series) == 40
    for k in (1, 7, 20, 40):
        one = planar_flight(sp, 7.5, 0.025 * k)
        got = series[k - 1]
        assert got.t == pytest.approx(one.t, abs=1e-12)
        for name in ('rotation_rad', 'omega_rad_s', 's_m', 'com_z_m', 'rigid_rotation_rad'):
            assert getattr(got, name) == pytest.approx(getattr(one, name), abs=1e-9), name


def test_bad_inputs_are_named():
    sp = split_mass(_bottle(0.5))
    with pytest.raises(ValueError, match='t_s'):
        planar_flight(sp, 6.0, -0.1)
    with pytest.raises(ValueError, match='s0_m'):
        planar_flight(sp, 6.0, 0.5, s0_m=1.0)
    with pytest.raises(ValueError, match='n: must be'):
        planar_flight_series(sp, 6.0, 0.1, 0)


def test_fill_from_mass_inverts_the_water_mass():
    nominal = load_scenario().bottle         # 0.5 kg at fill 0.5: empty 0.302 kg, 0.396 kg per unit fill
    assert fill_from_mass(nominal.mass_kg, nominal) == pytest.approx(nominal.water.fill_fraction, abs=1e-12)
    per_fill = nominal.water_mass_kg / nominal.water.fill_fraction
    empty = nominal.mass_kg - nominal.water_mass_kg
    for fill in (0.3, 0.7):
        assert fill_from_mass(empty + per_fill * fill, nominal) == pytest.approx(fill, abs=1e-12)
    assert fill_from_mass(0.0, nominal) == 0.01          # clipped: no negative water


def _drawn_bottle(nominal, fill, shell_scale=1.0, com_scale=1.0):
    """A BottleSpec as the randomiser draws one (coupled mass): the nominal
    shell x shell_scale plus the water at `fill`, rest COM x com_scale."""
    per_fill = nominal.water_mass_kg / nominal.water.fill_fraction
    empty = nominal.mass_kg - nominal.water_mass_kg
    sc = load_scenario().with_overrides({'bottle': {
        'mass_kg': empty * shell_scale + per_fill * fill, 'com_z_m': nominal.com_z_m * com_scale,
        'water': {'model': 'slosh', 'fill_fraction': fill}}})
    return sc.bottle


def test_water_shift_is_the_split_of_the_simulated_water():
    """water_shift_m is m_w travel / M of split_mass (the simulator's water
    body), to 1e-12 m, over fills 0.2-0.9 and shells +-10 %, COM +-20 %; zero
    when the column ends below the COM."""
    nominal = load_scenario().bottle
    for fill in (0.2, 0.3, 0.45, 0.6, 0.75, 0.9):
        for shell, com in ((0.9, 1.2), (1.0, 1.0), (1.1, 0.8)):
            b = _drawn_bottle(nominal, fill, shell, com)
            sp = split_mass(b)
            want = sp.m_water * sp.travel_m / sp.m_total if slides(sp) else 0.0
            assert water_shift_m(nominal, b.mass_kg, b.com_z_m, fill) == pytest.approx(want, abs=1e-12)
    assert water_shift_m(nominal, 0.4, 0.03, 0.2) == 0.0          # column 28 mm < COM 30 mm


@pytest.mark.parametrize('fill', [0.3, 0.4, 0.5, 0.6, 0.7])
@pytest.mark.parametrize('shell', [0.9, 1.1])
def test_fill_from_water_shift_sees_through_the_shell_mass(fill, shell):
    """A shell 10 % off the nominal: the mass alone misreads the fill by
    0.075; the exact shift (sigma 0.5 mm) brings it within 0.02 at fills
    0.3-0.5 and within the mass's own error elsewhere (near the shift's
    maximum, fill ~0.6, the shift cannot tell fills apart); the estimate's
    sigma covers its error (2.5 sigma)."""
    nominal = load_scenario().bottle
    b = _drawn_bottle(nominal, fill, shell, 1.0)
    shift = water_shift_m(nominal, b.mass_kg, b.com_z_m, fill)
    est = fill_from_water_shift(nominal, b.mass_kg, b.com_z_m, shift, 5e-4)
    assert abs(est.fill_from_mass - fill) == pytest.approx(0.0763, abs=0.002)
    err = abs(est.fill - fill)
    assert err < (0.02 if fill <= 0.5 else abs(est.fill_from_mass - fill))
    assert err < 2.5 * est.sigma
    assert est.sigma < est.sigma_from_mass
    assert est.predicted_shift_m == pytest.approx(shift, abs=2e-3)


def test_fill_from_water_shift_without_sliding_water_keeps_the_mass():
    """No shift (column below the COM): the mass prior decides, within the
    fills that slide nothing."""
    nominal = load_scenario().bottle
    est = fill_from_water_shift(nominal, 0.38, 0.03, 0.0, 5e-4)
    assert est.fill == pytest.approx(est.fill_from_mass, abs=0.01)
    assert water_shift_m(nominal, 0.38, 0.03, est.fill) < 1e-3


def test_fill_from_water_shift_refuses_bad_numbers():
    nominal = load_scenario().bottle
    with pytest.raises(ValueError, match='shift_m'):
        fill_from_water_shift(nominal, 0.5, 0.03, math.nan, 5e-4)
    with pytest.raises(ValueError, match='mass_kg'):
        fill_from_water_shift(nominal, -0.1, 0.03, 0.01, 5e-4)
    with pytest.raises(ValueError, match='shell_tolerance'):
        fill_from_water_shift(nominal, 0.5, 0.03, 0.01, 5e-4, shell_tolerance=0.0)
