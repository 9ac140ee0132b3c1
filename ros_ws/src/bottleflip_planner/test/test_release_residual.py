"""Release residual: calibration arithmetic and its use by the arm-aware
release planner (the arm is commanded free flight minus the residual)."""
import math

import numpy as np
import pytest
import yaml

from bottleflip_planner.planner_config import (PlannerConfigError, default_planner_config,
                                               packaged_config_path, parse_planner_config)
from bottleflip_planner.release import residual as RR
from bottleflip_core.release_state import ReleaseState
from bottleflip_core.scenario import load_scenario

SC = load_scenario()


def _state(v=(1.5, 0.6, 3.4), w=(2.5, -6.3, 0.0)):
    X = np.eye(4)
    X[:3, 3] = [0.8, 0.5, 0.3]
    return ReleaseState(X_WB=X, w_WB=np.array(w, float), v_WBcm=np.array(v, float),
                        p_WBcm=np.array([0.8, 0.5, 0.33]), flight_time=0.78)


def test_commanded_plus_residual_is_the_planned_flight():
    res = RR.ReleaseResidual(0.06, -0.09, -0.03)
    rs = _state()
    cmd = RR.commanded_release(rs, res)
    d, a = RR.throw_frame(rs.v_WBcm)
    assert np.allclose(cmd.v_WBcm + 0.06 * d + np.array([0, 0, -0.09]), rs.v_WBcm, atol=1e-12)
    assert np.allclose(cmd.w_WB - 0.03 * a, rs.w_WB, atol=1e-12)
    assert np.array_equal(cmd.X_WB, rs.X_WB)
    # measuring a flight that came out exactly as planned from the commanded state
    # gives back the residual
    m = RR.measure({'v_WBcm': rs.v_WBcm, 'w_WB': rs.w_WB}, {'v_WBcm': rs.v_WBcm, 'w_WB': rs.w_WB},
                   commanded={'v_WBcm': cmd.v_WBcm, 'w_WB': cmd.w_WB})
    assert m['dv_along_m_s'] == pytest.approx(0.06, abs=1e-12)
    assert m['dv_up_m_s'] == pytest.approx(-0.09, abs=1e-12)
    assert m['dw_flip_rad_s'] == pytest.approx(-0.03, abs=1e-12)


def test_zero_residual_changes_nothing():
    rs = _state()
    assert RR.commanded_release(rs, RR.ReleaseResidual()) is rs


def test_measure_accounts_for_the_late_separation():
    """A bottle that left the pads 2 ms after the planned instant, in exact
    ballistic flight, has no residual."""
    rs = _state()
    g, dt = 9.81, 0.002
    actual = {'v_WBcm': rs.v_WBcm + np.array([0, 0, -g * dt]), 'w_WB': rs.w_WB}
    m = RR.measure({'v_WBcm': rs.v_WBcm, 'w_WB': rs.w_WB}, actual, dt, g)
    assert max(abs(v) for v in m.values()) < 1e-12


def test_fit_mean_sd_and_too_few():
    rng = np.random.default_rng(0)
    s = [{'dv_along_m_s': 0.05 + 0.01 * rng.standard_normal(), 'dv_up_m_s': -0.1, 'dw_flip_rad_s': 0.0}
         for _ in range(400)]
    f = RR.fit(s)
    assert f['n'] == 400
    assert f['dv_along_m_s']['mean'] == pytest.approx(0.05, abs=0.002)
    assert f['dv_along_m_s']['sd'] == pytest.approx(0.01, rel=0.15)
    assert f['dv_up_m_s']['sd'] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match='at least 3'):
        RR.fit(s[:2])


@pytest.mark.parametrize('kwargs, match', [({'dv_up_m_s': math.nan}, 'finite'),
                                           ({'dw_flip_rad_s': 3.0}, 'implausibly')])
def test_bad_residuals_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RR.ReleaseResidual(**kwargs)


def test_planner_config_residual_and_unknown_field():
    res = default_planner_config().release_residual
    assert not res.is_zero()        # planner.yaml carries the calibration
    with open(packaged_config_path()) as f:
        raw = yaml.safe_load(f)
    raw['release_residual']['dv_sideways'] = 0.1
    with pytest.raises(PlannerConfigError, match='release_residual.dv_sideways'):
        parse_planner_config(raw)


def test_no_horizontal_velocity_is_refused():
    with pytest.raises(ValueError, match='horizontal'):
        RR.throw_frame([0.0, 0.0, 3.0])


def test_release_planner_commands_the_arm_with_the_residual_removed():
    """plan_release_arm with a residual: the arm's TCP twist (q, qd of the
    plan, by Pinocchio) is the commanded state, and the flight the planner
    predicts is commanded + residual; with no residual they coincide."""
    import pinocchio as pin

    from bottleflip_planner.release.arm_nlp import plan_release_arm
    from bottleflip_core import robot_model as rm
    p_t = np.array([2.1, 0.3, 0.0])
    model = rm.pinocchio_model(SC)
    fid = model.getFrameId(rm.TCP_FRAME)
    for res in (RR.ReleaseResidual(), RR.ReleaseResidual(0.06, -0.08, -0.03)):
        rs = plan_release_arm(SC, p_t, options={'velocity_fraction': 0.97, 'release_residual': res})
        data = model.createData()
        pin.forwardKinematics(model, data, rs.meta['q_release'], rs.meta['qd_release'])
        pin.updateFramePlacements(model, data)
        V = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        cmd = RR.commanded_release(rs, res)
        X_WG = rs.meta['X_WG']
        v_WG_cmd = cmd.v_WBcm + np.cross(cmd.w_WB, X_WG[:3, 3] - cmd.p_WBcm)
        assert np.linalg.norm(V.linear - v_WG_cmd) < 1e-6
        assert np.linalg.norm(V.angular - cmd.w_WB) < 1e-6
        assert rs.meta['release_residual'] == res
