"""The release planner's reach beyond the nominal band (issue 12, item 2):
starts from the physical bound's search (release/bound_seeds.py), fallback
impact aims and the lower release TCP bound of those solves (release/arm_nlp.py),
and the bound under the planner's margins (frontier.Margins).

Each case that the planner now solves is checked against the planner as it was
(options bound_seeds False, no fallback aims: it fails there) and with the exact
landing check of the flight it returns (flight_nlp.landing_ok) and the joint
limits of its configuration."""
import math

import numpy as np
import pytest

from bottleflip_core import robot_model as rm
from bottleflip_core.scenario import load_scenario
from bottleflip_planner.planner_config import default_planner_config
from bottleflip_planner.release import ReleaseInfeasible, plan_release_arm
from bottleflip_planner.release import bound_seeds as BS
from bottleflip_planner.release import flight_nlp as REL
from bottleflip_planner.release import frontier as F
from bottleflip_planner.release.flight import BottleParams

SC = load_scenario()
CFG = default_planner_config()
RES = tuple(CFG.release_residual.as_vector())
FIRST = CFG.release_call_options(CFG.attempts[0])
BEFORE = {**FIRST, 'bound_seeds': False, 'fallback_impact_bias_rad': ()}
VF = CFG.attempts[0].release_velocity_fraction


def _check_release(rs, p_t):
    """The returned release lands on the target by the exact flight and the
    calibrated landing model, within the joint limits; returns the flight."""
    params = BottleParams.from_scenario(SC)
    opts = REL.release_options(SC, {})
    rho = math.hypot(p_t[0], p_t[1])
    d = np.cross(rs.X_WB[:3, 1], [0.0, 0.0, 1.0])
    d /= np.linalg.norm(d)
    u = np.array([p_t[0], p_t[1], 0.0]) / rho
    vs = float(rs.v_WBcm @ d)
    vz = float(rs.v_WBcm[2])
    w = float(rs.w_WB @ np.cross([0.0, 0.0, 1.0], d))
    th0 = math.atan2(float(rs.X_WB[:3, 2] @ d), float(rs.X_WB[2, 2]))
    dist = float((np.asarray(p_t[:2]) - rs.p_WBcm[:2]) @ d[:2])
    ok, margin = REL.landing_ok(0.0, float(rs.p_WBcm[2]), th0, w, vs, vz, p_t[2], dist, params, opts,
                                rs.flight_time, 1, 0.5 * min(SC.target_platform.size_xyz[:2]))
    assert ok, f'landing check fails (margin {margin:.3f})'
    assert float(d @ u) > 0.9                      # thrown towards the target
    assert 360.0 - 54.0 - 1e-6 <= math.degrees(abs(w) * rs.flight_time) <= 360.0 + 54.0 + 1e-6
    model = rm.pinocchio_model(SC)
    q = rs.meta['q_release']
    assert np.all(q >= model.lowerPositionLimit) and np.all(q <= model.upperPositionLimit)
    assert rs.meta['joint_velocity_ratio'] <= VF + 1e-6
    return dict(vs=vs, vz=vz, w=w, th0=th0)


@pytest.mark.parametrize('dist, height, az_deg', [(1.25, -0.3, 0.0), (2.0, 0.3, 30.0)])
def test_targets_the_planner_missed_are_planned_and_land(dist, height, az_deg):
    """A short throw (1.25 m, z -0.3) and a raised platform (2.0 m, z +0.3,
    azimuth 30 deg), both inside the physical bound (r 0.85 / 0.85), failed with
    the planner as it was and are now planned; the flight passes the exact
    landing check with the first attempt's flip margin and velocity fraction."""
    az = math.radians(az_deg)
    p = np.array([dist * math.cos(az), dist * math.sin(az), height])
    with pytest.raises(ReleaseInfeasible):
        plan_release_arm(SC, p, 1, options=BEFORE)
    rs = plan_release_arm(SC, p, 1, options=FIRST)
    assert rs.meta['release_starts'] == 'bound'
    _check_release(rs, p)


def test_nominal_band_unchanged():
    """Where the planner's own starts solve (2.2 m, z -0.1), the new passes are
    not reached: the same release as the planner as it was."""
    p = np.array([2.2 * math.cos(0.3), 2.2 * math.sin(0.3), -0.1])
    new = plan_release_arm(SC, p, 1, options=FIRST)
    old = plan_release_arm(SC, p, 1, options=BEFORE)
    assert new.meta['release_starts'] == 'own'
    assert abs(new.flight_time - old.flight_time) < 1e-4
    assert np.max(np.abs(new.v_WBcm - old.v_WBcm)) < 1e-3
    assert np.max(np.abs(new.w_WB - old.w_WB)) < 1e-3
    assert abs(new.meta['impact_bias_rad'] - math.radians(1.5)) < 1e-12


def test_the_bound_with_margins_is_tighter_and_keeps_them():
    """frontier.Margins: the least ratio with the planner's margins is not below
    the physical one, and its optimum keeps them (flip within 360 +- 54 deg, the
    landing angle 1.5 deg inside the exact window, settled within 10 mm)."""
    m = BS.planner_margins(math.radians(54.0), math.radians(1.5))
    phys = F.min_velocity_ratio(SC, 1.5, 0.0, 'cap', n_random=4)
    marg = F.min_velocity_ratio(SC, 1.5, 0.0, 'cap', n_random=4, margins=m, warm=[phys.info['x']])
    assert phys.possible and marg.possible
    assert marg.ratio >= phys.ratio - 1e-6
    flip = math.degrees(-marg.info['w'] * marg.T)
    assert 360.0 - 54.0 - 1e-3 <= flip <= 360.0 + 54.0 + 1e-3
    win = marg.info['exact_window_deg']
    a = math.degrees(marg.a)
    # the table interpolates the window: allow its 0.4 deg error
    assert win[0] + 1.5 - 0.4 <= a <= win[1] - 1.5 + 0.4
    ev = F.evaluate(SC, marg.q, marg.qd, marg.T, marg.a, 1.5, 0.0, 0.0, 'cap', RES, phi=marg.info['phi'])
    params = BottleParams.from_scenario(SC)
    s_e = ev['vs'] * marg.T - params.com_z_m * math.sin(marg.a) + params.base_radius_m * math.cos(marg.a)
    from bottleflip_planner.release import landing
    assert abs(s_e + landing.CALIBRATION['settle_offset_m'] - ev['dist']) <= 0.01 + 1e-6


def test_seeds_for_both_yaws_are_one_release():
    """The bound's optimum turned to azimuth -40 deg, as the NLP's decision
    vector for either bottle yaw: the same TCP position and flight, joint 7
    differing by pi, every joint within its limits."""
    m = BS.planner_margins(math.radians(54.0), math.radians(1.5))
    psi = math.radians(-40.0)
    xs = [BS.seed_guesses(SC, 2.0, 0.3, 1, psi, y, RES, m) for y in (1.0, -1.0)]
    xs = [x[0] for x in xs if x]
    assert len(xs) == 2
    a, b = (np.asarray(x) for x in xs)
    assert np.allclose(a[:8], b[:8], atol=1e-9)                 # T, position, tilt, rates
    assert abs(abs(a[14] - b[14]) - math.pi) < 1e-9            # joint 7 turned by pi
    assert np.allclose(a[8:14], b[8:14]) and np.allclose(a[15:], b[15:])
    import pinocchio as pin
    model = rm.pinocchio_model(SC)
    data = model.createData()
    tcp = []
    for x in (a, b):
        q = x[8:15]
        assert np.all(q >= model.lowerPositionLimit) and np.all(q <= model.upperPositionLimit)
        pin.framesForwardKinematics(model, data, q)
        tcp.append(data.oMf[model.getFrameId(rm.TCP_FRAME)].translation.copy())
    assert np.linalg.norm(tcp[0] - tcp[1]) < 1e-6
    # the release is thrown along the target's azimuth: the COM's lateral offset is small
    # against the distance (a_u = along u, e = lateral)
    assert 0.2 < a[1] < 1.0 and abs(a[2]) < 0.6
    assert BS.seed_guesses(SC, 2.0, 0.3, 2, psi, 1.0, RES, m) == []     # the bound is one-flip only
