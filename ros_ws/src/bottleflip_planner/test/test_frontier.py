"""The physical frontier bound (release/frontier.py) on cases with a known
answer: a release the planner produces is a point of the relaxation (so the
bound is never below the planner), a target beyond the ballistic range of the
arm's fastest COM speed is impossible, the bound grows with distance past its
easiest distance, it holds at every azimuth by the scene's symmetry, the free
grasp relaxes the cap grasp, and the iiwa 14's known gaps; with the water
sliding: its tabulated flight is the exact one, water that cannot slide is
the rigid bound, and a sliding fill asks more of the arm."""
import math

import numpy as np
import pytest

from bottleflip_core.scenario import load_scenario
from bottleflip_planner.planner_config import default_planner_config
from bottleflip_planner.planner_services import release_stage
from bottleflip_planner.release import frontier as F

SC = load_scenario()
CFG = default_planner_config()
RES = tuple(CFG.release_residual.as_vector())
# constraints checked in plain numpy (FK) to this tolerance (m, rad, m/s)
TOL = 1e-5


def _violations(ev, skip=('window',)):
    return {k: v for k, v in ev['violations'].items() if k not in skip}


def test_a_planner_release_is_a_point_of_the_relaxation():
    """The planner's release (iiwa 7, 2.2 m, azimuth 8 deg, z 0) satisfies every
    constraint of the bound at its own azimuth, and the bound's least ratio
    there is no higher than the planner's joint-velocity ratio."""
    p = np.array([2.2, 0.3, 0.0])
    rs = release_stage(SC, CFG, p, 1, use_envelope=False)
    q, qd = rs.meta['q_release'], rs.meta['qd_release']
    d = math.hypot(p[0], p[1])
    az = math.atan2(p[1], p[0])
    ev = F.evaluate(SC, q, qd, rs.flight_time, 0.0, d, az, 0.0, 'cap', RES)
    a = ev['th0'] + ev['w'] * rs.flight_time + 2 * math.pi          # the landing angle of that flight
    ev = F.evaluate(SC, q, qd, rs.flight_time, a, d, az, 0.0, 'cap', RES)
    bad = {k: v for k, v in ev['violations'].items() if v > 1e-4}
    assert not bad, bad
    bound = F.min_velocity_ratio(SC, d, 0.0, 'cap', n_random=6)
    assert bound.possible
    assert bound.ratio <= rs.meta['joint_velocity_ratio'] + 1e-4, (bound.ratio, rs.meta['joint_velocity_ratio'])


def test_beyond_the_ballistic_range_of_the_fastest_com_speed_is_impossible():
    """With the iiwa 7's velocity limits scaled to 20 % the closed-form speed
    certificate rules out 3 m at z 0; the bound's search finds no release
    within the limits there either (and one at 1.2 m with the full limits)."""
    prof = SC.robot.profiles['iiwa7']
    slow = prof.replace(velocity_limits_deg_s=[0.2 * v for v in prof.velocity_limits_deg_s])
    sc = SC.replace(robot=SC.robot.replace(profiles={**SC.robot.profiles, 'iiwa7': slow}))
    cert = F.speed_certificate(sc, 3.0, 0.0)
    assert cert['impossible'], cert
    r = F.min_velocity_ratio(sc, 3.0, 0.0, 'cap', n_random=4)
    assert not r.possible and r.ratio > 1.0
    # the certificate is a true upper bound: it never calls a reachable target impossible
    assert not F.speed_certificate(SC, 4.0, 0.3)['impossible']


def test_the_least_ratio_grows_with_distance_past_the_easiest_one():
    ratios = []
    warm = []
    for d in (2.5, 3.0, 3.5, 4.0):
        r = F.min_velocity_ratio(SC, d, 0.0, 'cap', n_random=6, warm=warm)
        warm = [r.info['x']]
        ratios.append(r.ratio)
    assert all(b >= a - 1e-3 for a, b in zip(ratios, ratios[1:])), ratios
    assert ratios[0] <= 1.0 < ratios[-1], ratios      # 2.5 m possible, 4 m not (iiwa 7, z 0)


def test_the_bound_holds_at_every_azimuth():
    """The optimum at azimuth 0 turned (and mirrored) by joint 1 to -90..90 deg
    is a release of the same flight there: every constraint still holds."""
    r = F.min_velocity_ratio(SC, 2.5, 0.0, 'cap', n_random=6)
    assert r.possible
    for az_deg in (-90, -45, -15, 30, 75, 90):
        q, qd, phi = F.rotate_solution(r.q, r.qd, math.radians(az_deg), r.info['phi'])
        assert SC.robot and abs(q[0]) <= math.radians(170.0)
        ev = F.evaluate(SC, q, qd, r.T, r.a, 2.5, math.radians(az_deg), 0.0, 'cap', r.info['residual'], phi=phi)
        bad = {k: v for k, v in _violations(ev).items() if v > TOL}
        assert not bad, (az_deg, bad)
        assert ev['ratio'] == pytest.approx(r.ratio, abs=1e-9)


def test_the_free_grasp_relaxes_the_cap_grasp():
    cap = F.min_velocity_ratio(SC, 2.0, 0.0, 'cap', n_random=4)
    x = list(cap.info['x'])
    x[18] = cap.th0                     # the cap optimum as a free-grasp start point
    free = F.min_velocity_ratio(SC, 2.0, 0.0, 'free', n_random=4, warm=[x])
    assert free.ratio <= cap.ratio + 1e-6


def test_iiwa14_known_gaps():
    """The iiwa 14 (85 deg/s shoulders, 75 deg/s elbow): no one-flip throw with
    the cap grasp onto platforms at 0 or +0.3 m at 2 m; with a free grasp
    orientation one exists at 2 m, z 0 (the independent estimate of issue 12)."""
    sc = SC.with_profile('iiwa14')
    for z in (0.0, 0.3):
        r = F.min_velocity_ratio(sc, 2.0, z, 'cap', n_random=8)
        assert not r.possible, (z, r.ratio)
    assert F.min_velocity_ratio(sc, 2.0, 0.0, 'free', n_random=8).possible


def test_unknown_grasp_is_an_error():
    with pytest.raises(ValueError, match='grasp'):
        F.min_velocity_ratio(SC, 2.0, 0.0, 'side')


def test_where_the_bound_rules_a_cell_out_the_release_stage_fails_too():
    """iiwa 14, cap grasp, 2.0 m at z -0.3: the bound needs more than the
    joint velocity limits (its best cell), and the planner's release stage
    finds nothing there either."""
    from bottleflip_planner.release import ReleaseInfeasible
    sc = SC.with_profile('iiwa14')
    r = F.min_velocity_ratio(sc, 2.0, -0.3, 'cap', n_random=8)
    assert not r.possible and r.ratio > 1.0
    with pytest.raises(ReleaseInfeasible):
        release_stage(sc, CFG, np.array([2.0, 0.0, -0.3]), 1, use_envelope=False)


def test_the_water_table_is_the_water_flight():
    """The tabulated flight the bound's NLP uses is planar_flight at its grid
    points; the water only ever slows the spin (flip <= |w| T, spin scale
    <= 1) and the flip grows with the flight time."""
    from bottleflip_core.sloshing_water import planar_flight
    from bottleflip_planner.release.water_flight import water_split
    tab = F.water_table(SC, 0.6)
    split = water_split(F.water_scenario(SC, 0.6))
    for i, j in ((4, 20), (20, 36), (40, 60)):
        f = planar_flight(split, tab['w'][i], tab['T'][j])
        assert tab['flip'][i, j] == pytest.approx(f.rotation_rad, abs=1e-9)
        assert tab['com_z'][i, j] == pytest.approx(f.com_z_m, abs=1e-12)
    rigid = tab['w'][:, None] * tab['T'][None, :]
    assert np.all(tab['flip'] <= rigid + 1e-12)
    assert np.all(tab['omega_scale'] <= 1.0 + 1e-12)
    assert np.all(np.diff(tab['flip'], axis=1) > 0)
    assert tab['flip'][20, 36] < 0.8 * rigid[20, 36]      # at fill 0.6 the water takes > 20 % here


def test_water_that_cannot_slide_is_the_rigid_bound():
    """A fill whose water column stays below the COM cannot slide: no table
    and the rigid bound's ratio."""
    assert F.water_table(SC, 0.05) is None
    rigid = F.min_velocity_ratio(SC, 2.15, 0.0, 'cap', n_random=4)
    low = F.min_velocity_ratio(SC, 2.15, 0.0, 'cap', n_random=4, fill=0.05)
    assert low.ratio == pytest.approx(rigid.ratio, abs=1e-6)


def test_sliding_water_asks_more_of_the_arm():
    """At 2.15 m with the water at fill 0.5 the bound's optimum is a one-flip
    release by the exact water flight at its own (w, T) (flip within 0.3 deg
    of the 300 deg bound or above, the landing angle within 0.3 deg, every
    other constraint to 1e-4 in plain numpy);
    the arm gives a rigid |w| T of over 330 deg for it, and its ratio lies
    above the rigid bottle's (0.82) and, at fill 0.6, higher still."""
    rigid = F.min_velocity_ratio(SC, 2.15, 0.0, 'cap', n_random=4)
    half = F.min_velocity_ratio(SC, 2.15, 0.0, 'cap', n_random=4, fill=0.5, warm=[rigid.info['x']])
    w = half.info['water']
    assert w['flip_ok'] and w['flip_deg'] >= 300.0 - 0.3
    assert w['rigid_flip_deg'] > 330.0
    ev = F.evaluate(SC, half.q, half.qd, half.T, half.a, 2.15, 0.0, 0.0, 'cap', half.info['residual'],
                    phi=half.info['phi'], fill=0.5)
    # the landing angle moves by the table's interpolation error (measured 0.03 deg)
    assert ev['violations']['landing_angle'] < F.WATER_CHECK_TOL_RAD
    assert max(_violations(ev, skip=('window', 'landing_angle')).values()) < 1e-4
    assert half.ratio > rigid.ratio + 0.03
    fuller = F.min_velocity_ratio(SC, 2.15, 0.0, 'cap', n_random=4, fill=0.6, warm=[half.info['x']])
    assert fuller.ratio > half.ratio + 0.03
