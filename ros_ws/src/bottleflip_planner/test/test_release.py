"""Release planner: constraints met by the exact flight, reasons on failure,
and the spawned bottle lands upright in PyBullet."""
import math

import numpy as np
import pytest

from bottleflip_planner.release import flight as F
from bottleflip_planner.release import landing as L
from free_flight_check import FreeBottleScene
from bottleflip_planner.release.flight_nlp import ReleaseInfeasible, plan_release, release_options
from bottleflip_core.scenario import load_scenario

SC = load_scenario()
P = F.BottleParams.from_scenario(SC)
TARGETS = [np.array(t) for t in ([1.5, 0.0, 0.0], [1.1, 0.6, 0.15], [0.9, -1.3, -0.3],
                                 [0.0, 1.3, 0.0], [1.9, 0.2, 0.0])]


@pytest.mark.parametrize('p_t', TARGETS, ids=lambda t: f'{t[0]:.1f},{t[1]:.1f},{t[2]:.2f}')
def test_plan_meets_constraints_with_exact_flight(p_t):
    rs = plan_release(SC, p_t)
    opts = release_options(SC)
    imp = F.impact(rs.X_WB, rs.w_WB, rs.v_WBcm, p_t[2], P)
    assert imp is not None
    assert abs(imp.t - rs.flight_time) < 1e-6, f'first contact {imp.t} vs planned {rs.flight_time}'
    # impact angle inside the calibrated stable window, near its centre
    v = imp.state.v_WBcm
    vx = float(v @ imp.d_W)
    win = L.stable_window(vx, v[2], float(imp.state.w_WB @ np.cross([0, 0, 1], imp.d_W)), P)
    assert win[0] + math.radians(3) <= imp.impact_angle <= win[1] - math.radians(3), \
        f'impact angle {math.degrees(imp.impact_angle):.1f} deg, window {np.degrees(win)}'
    # settled footprint at the target centre
    settle = imp.contact_point + L.CALIBRATION['settle_offset_m'] * imp.d_W
    assert np.linalg.norm(settle[:2] - p_t[:2]) < 1e-4
    # default backflip: negative flip angle; one flip within +-45 deg
    assert imp.flip_angle < 0, 'default plan must be a backflip'
    assert abs(abs(math.degrees(imp.flip_angle)) - 360.0) <= 45.0 + 1e-6
    p_WG, v_WG = rs.meta['p_WG'], rs.meta['v_WG']
    rho, z = math.hypot(p_WG[0], p_WG[1]), p_WG[2]
    assert opts['tcp_rho_m'][0] - 1e-6 <= rho <= opts['tcp_rho_m'][1] + 1e-6, f'TCP rho {rho}'
    assert opts['tcp_z_m'][0] - 1e-6 <= z <= opts['tcp_z_m'][1] + 1e-6, f'TCP z {z}'
    assert np.linalg.norm(rs.v_WBcm) <= opts['v_cm_max_m_s'] + 1e-6
    assert np.linalg.norm(v_WG) <= opts['v_tcp_max_m_s'] + 1e-6
    assert np.linalg.norm(rs.w_WB) <= opts['w_max_rad_s'] + 1e-6
    lat = opts['lateral_offset_m']
    u = p_t[:2] / np.linalg.norm(p_t[:2])
    off = float(u[0] * rs.p_WBcm[1] - u[1] * rs.p_WBcm[0])
    assert lat[0] - 1e-6 <= off <= lat[1] + 1e-6, f'lateral offset {off:.3f} m outside {lat}'
    # flip axis y_B horizontal, perpendicular to the throw direction; gripper -y_G = y_B
    d = rs.v_WBcm[:2] / np.linalg.norm(rs.v_WBcm[:2])
    y_B = rs.X_WB[:3, 1]
    assert abs(y_B[2]) < 1e-9 and abs(y_B[:2] @ d) < 1e-9
    assert np.allclose(rs.meta['X_WG'][:3, 1], -y_B, atol=1e-9)
    assert rs.release_time_tolerance > 0.004, f'time tolerance {rs.release_time_tolerance}'
    assert rs.velocity_tolerance > 0.03, f'speed tolerance {rs.velocity_tolerance}'


def test_spawned_release_lands_upright_in_pybullet():
    results = []
    with FreeBottleScene(SC, [1.5, 0.0, 0.0]) as scene:
        for p_t in TARGETS[:3]:
            rs = plan_release(SC, p_t)
            scene.move_target(p_t)
            results.append(scene.run(rs.X_WB, rs.w_WB, rs.v_WBcm))
    for r in results:
        assert r.success, f'spawned throw failed: {r.reason}, tilt {r.tilt_deg:.1f} deg'
        assert r.landing_error_m < 0.02, f'landing error {r.landing_error_m:.3f} m'
        assert abs(abs(r.flip_angle_deg) - 360) < 60, f'flip {r.flip_angle_deg:.0f} deg'


def test_infeasible_reasons():
    with pytest.raises(ReleaseInfeasible, match='behind the robot'):
        plan_release(SC, np.array([-1.5, 0.0, 0.0]))
    with pytest.raises(ReleaseInfeasible, match='too close'):
        plan_release(SC, np.array([0.7, 0.0, 0.0]))
    with pytest.raises(ReleaseInfeasible, match='too far'):
        plan_release(SC, np.array([3.5, 0.0, 0.0]))
    # iiwa14's pitch-rate limit cannot turn one backflip in the available flight time
    with pytest.raises(ReleaseInfeasible, match='infeasible'):
        plan_release(SC.with_profile('iiwa14'), np.array([1.5, 0.0, 0.0]))
    # ... but reaches a platform 0.6 m below the base (longer fall, same spin)
    rs = plan_release(SC.with_profile('iiwa14'), np.array([1.3, 0.0, -0.6]))
    assert np.linalg.norm(rs.w_WB) <= 6.0 + 1e-6


def test_two_flips_with_relaxed_limits():
    opts = {'w_max_rad_s': 14.0, 'v_cm_max_m_s': 4.5, 'v_tcp_max_m_s': 5.0}
    rs = plan_release(SC, np.array([1.5, 0.0, 0.0]), flips=2, options=opts)
    imp = F.impact(rs.X_WB, rs.w_WB, rs.v_WBcm, 0.0, P)
    assert abs(abs(math.degrees(imp.flip_angle)) - 720.0) <= 45.0 + 1e-6
    with FreeBottleScene(SC, [1.5, 0.0, 0.0]) as scene:
        r = scene.run(rs.X_WB, rs.w_WB, rs.v_WBcm)
    assert r.upright and r.on_target, f'two-flip spawn failed: {r.reason}'
    assert abs(abs(r.flip_angle_deg) - 720.0) < 60.0


def test_forward_flip_option():
    opts = {'flip_sense': 'forward', 'tcp_z_m': (0.3, 1.1), 'lateral_offset_m': (0.0, 0.0),
            'w_max_rad_s': 8.0, 'pitch_rad': (-math.pi / 4, math.pi / 4)}
    rs = plan_release(SC, np.array([1.5, 0.0, 0.0]), options=opts)
    assert rs.w_WB @ rs.X_WB[:3, 1] > 0, 'forward flip: w along +y_B'
    assert rs.impact_angle > 0, 'forward flips land over-rotated, leading edge first'
    with FreeBottleScene(SC, [1.5, 0.0, 0.0]) as scene:
        r = scene.run(rs.X_WB, rs.w_WB, rs.v_WBcm)
    assert r.success, f'forward flip spawn failed: {r.reason}'
    assert r.flip_angle_deg > 300.0


def test_arm_aware_release_is_produced_by_the_arm():
    import pinocchio as pin

    from bottleflip_planner.release.arm_nlp import plan_release_arm
    from bottleflip_core import robot_model as rm
    p_t = np.array([2.1, 0.3, 0.0])
    rs = plan_release_arm(SC, p_t, options={'velocity_fraction': 0.97})   # what /plan_throw tries
    q, qd = rs.meta['q_release'], rs.meta['qd_release']
    model = rm.pinocchio_model(SC)
    data = model.createData()
    pin.forwardKinematics(model, data, q, qd)
    pin.updateFramePlacements(model, data)
    fid = model.getFrameId(rm.TCP_FRAME)
    X = data.oMf[fid]
    X_WG = rs.meta['X_WG']
    assert np.linalg.norm(X.translation - X_WG[:3, 3]) < 1e-6
    assert np.linalg.norm(X.rotation - X_WG[:3, :3]) < 1e-6
    V = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    assert np.linalg.norm(V.linear - rs.meta['v_WG']) < 1e-6
    assert np.linalg.norm(V.angular - rs.meta['w_WG']) < 1e-6
    # the arm holds the commanded state; the bottle flies with rs = commanded + residual
    from bottleflip_planner.planner_config import default_planner_config
    from bottleflip_planner.release.residual import throw_frame
    res = default_planner_config().release_residual     # what plan_release_arm uses by default
    _, a = throw_frame(rs.v_WBcm)
    assert np.linalg.norm(rs.w_WB - res.dw_flip_rad_s * a - V.angular) < 1e-6
    ratio = float(np.max(np.abs(qd) / SC.velocity_limits))
    assert ratio <= 0.97 + 1e-6, f'joint velocity ratio {ratio:.3f} > 0.97'
    assert np.all(q >= model.lowerPositionLimit) and np.all(q <= model.upperPositionLimit)
    with FreeBottleScene(SC, p_t) as scene:
        r = scene.run(rs.X_WB, rs.w_WB, rs.v_WBcm)
    assert r.success, f'arm-aware release failed in PyBullet: {r.reason}'
