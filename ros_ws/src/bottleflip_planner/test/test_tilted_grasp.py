"""The cap grasp tilted about the pad normal through the planner: the physical
bound over the grasp family, the release NLP, the grasp motion and the
options that carry the grasp from the grasp to the throw (issue 12)."""
import math

import numpy as np
import pinocchio as pin
import pytest

from bottleflip_core import robot_model as rm
from bottleflip_core.scenario import load_scenario
from bottleflip_planner.grasp import GraspInfeasible, plan_grasp
from bottleflip_planner.grasp import grasp_family as GF
from bottleflip_planner.planner_config import default_planner_config, load_planner_config
from bottleflip_planner.release import frontier as F
from bottleflip_planner.release.arm_nlp import plan_release_arm
from bottleflip_planner.release.flight_nlp import ReleaseInfeasible, X_WG_from_X_WB
from bottleflip_planner.swing import default_X_GB
from bottleflip_planner.grasp.grasp_family import grasp_release_options

TILT = math.radians(48.0)
H = 0.185


def test_a_site_held_at_the_top_down_tilt_is_the_cap_bound():
    sc = load_scenario()
    cap = F.min_velocity_ratio(sc, 2.0, 0.0, 'cap', n_random=4)
    site = F.min_velocity_ratio(sc, 2.0, 0.0, F.SiteGrasp('cap', F.P_GB_Z_M, 0.0, 0.0), n_random=4)
    assert site.ratio == pytest.approx(cap.ratio, abs=2e-3)


def test_the_tilted_cap_grasp_makes_the_iiwa14_possible():
    """The iiwa 14 has no one-flip release with the top-down grasp (it needs more than
    its joint velocity limits); held 48 deg tilted it has one below them, and the bound's
    optimum turned to other azimuths stays a point of the relaxation (a mirrored turn
    holds the tilt negated)."""
    sc = load_scenario().with_profile('iiwa14')
    cap = F.min_velocity_ratio(sc, 2.25, -0.3, 'cap', n_random=4)
    site = F.SiteGrasp('cap', H, TILT, TILT)
    tilted = F.min_velocity_ratio(sc, 2.25, -0.3, site, n_random=6)
    assert cap.ratio > 1.0 and not cap.possible
    assert tilted.possible and tilted.ratio < 0.95
    x = tilted.info['x']
    for az in (-60.0, 0.0, 45.0):
        q, qd, phi = F.rotate_solution(tilted.q, tilted.qd, math.radians(az), tilted.info['phi'])
        viol = min(F.evaluate(sc, q, qd, tilted.T, tilted.a, 2.25, math.radians(az), -0.3, site,
                              tilted.info['residual'], th0_free=t, phi=phi)['max_violation']
                   for t in (x[18], -x[18]))
        assert viol < 1e-2          # the window interpolation's optimism (a fraction of a degree)


def test_the_release_nlp_plans_the_tilted_grasp_for_the_iiwa14():
    sc = load_scenario().with_profile('iiwa14')
    p = np.array([2.25 * math.cos(-0.28), 2.25 * math.sin(-0.28), -0.3])
    with pytest.raises(ReleaseInfeasible, match='joint velocity'):
        plan_release_arm(sc, p, 1, options={'velocity_fraction': 0.97})
    X_GB = GF.X_GB(GF.GraspSite('cap', H, TILT))
    rs = plan_release_arm(sc, p, 1, options={'velocity_fraction': 0.97, **grasp_release_options(X_GB)})
    assert rs.meta['joint_velocity_ratio'] <= 0.97 + 1e-6
    # the arm's release configuration holds the bottle with that grasp
    model = rm.pinocchio_model(sc)
    data = model.createData()
    pin.framesForwardKinematics(model, data, rs.meta['q_release'])
    X_WG = data.oMf[model.getFrameId(rm.TCP_FRAME)].homogeneous
    assert np.abs(X_WG - rs.X_WB @ np.linalg.inv(X_GB)).max() < 1e-6
    assert np.abs(X_WG - rs.meta['X_WG']).max() < 1e-9
    # the flip axis y_B is horizontal, the bottle turns about it
    y_B = rs.X_WB[:3, 1]
    assert abs(y_B[2]) < 1e-6
    assert np.linalg.norm(np.cross(rs.w_WB, y_B)) < 1e-6 * max(1.0, np.linalg.norm(rs.w_WB))


def test_X_WG_from_X_WB_is_the_inverse_grasp():
    X_WB = np.eye(4)
    X_WB[:3, 3] = (1.0, 0.2, 0.5)
    for tilt in (0.0, TILT):
        X_GB = GF.X_GB(GF.GraspSite('cap', H, tilt))
        assert np.allclose(X_WG_from_X_WB(X_WB, H, tilt), X_WB @ np.linalg.inv(X_GB), atol=1e-12)


def test_the_grasp_options_follow_the_held_grasp():
    assert grasp_release_options(None) == {}
    assert grasp_release_options(default_X_GB()) == {}
    # a measured grasp a little off the top-down one is the top-down grasp
    assert grasp_release_options(GF.X_GB(GF.GraspSite('cap', 0.181, math.radians(2.0)))) == {}
    got = grasp_release_options(GF.X_GB(GF.GraspSite('cap', H, -TILT)))
    assert got['grasp_tilt_rad'] == pytest.approx(-TILT)
    assert got['p_GB_z_m'] == pytest.approx(H)
    assert got['bound_seeds_first'] is True


def test_the_planner_config_grasp_section_sets_the_grasp(tmp_path):
    sc = load_scenario()
    assert default_planner_config().grasp_release_options(sc) == {}
    path = tmp_path / 'tilted.yaml'
    path.write_text(f'grasp:\n  tilt_rad: {TILT!r}\n  tcp_below_cap_top_m: 0.005\n')
    cfg = load_planner_config(str(path))
    h, tilt = cfg.grasp_site(sc)
    assert h == pytest.approx(sc.bottle.cap_top_z_m - 0.005)
    assert tilt == pytest.approx(TILT)
    assert cfg.grasp_release_options(sc)['grasp_tilt_rad'] == pytest.approx(TILT)


def test_the_tilted_grasp_motion_keeps_the_bottle_standing():
    sc = load_scenario()
    p_cap = np.asarray(sc.p_W_start, float) + [0.0, 0.0, sc.bottle.cap_top_z_m]
    g = plan_grasp(sc, p_cap, sc.home_q, options={'tilt_rad': TILT, 'tcp_below_cap_top_m': 0.005})
    h, tilt = GF.site_of(g.X_GB)
    assert h == pytest.approx(H, abs=1e-9)
    assert abs(tilt) == pytest.approx(TILT, abs=1e-9)
    assert np.allclose(g.X_WB[:3, 2], [0.0, 0.0, 1.0], atol=1e-9)      # the bottle as it stands
    # the gripper approaches along its own tilted axis: z_G 48 deg from straight down
    assert math.degrees(math.acos(-g.X_WG_grasp[2, 2])) == pytest.approx(48.0, abs=1e-6)
    assert g.min_clearance_m > 0.0


@pytest.mark.parametrize('bad', [float('nan'), 2.0])
def test_a_bad_tilt_is_refused_by_name(bad):
    sc = load_scenario()
    p_cap = np.asarray(sc.p_W_start, float) + [0.0, 0.0, sc.bottle.cap_top_z_m]
    with pytest.raises(GraspInfeasible, match='tilt_rad'):
        plan_grasp(sc, p_cap, sc.home_q, options={'tilt_rad': bad})


def test_the_configured_grasp_leans_towards_the_target(tmp_path):
    path = tmp_path / 'tilted.yaml'
    path.write_text(f'grasp:\n  tilt_rad: {TILT!r}\n')
    cfg = load_planner_config(str(path))
    assert cfg.grasp_call_options()['tilt_rad'] == pytest.approx(TILT)
    assert cfg.grasp_call_options((2.0, 0.4, 0.0))['tilt_rad'] == pytest.approx(-TILT)
    sc = load_scenario()
    assert cfg.grasp_release_options(sc, (2.0, 0.4, 0.0))['grasp_tilt_rad'] == pytest.approx(-TILT)
    # the top-down grasp stays top-down whatever the target
    assert 'tilt_rad' not in default_planner_config().grasp_call_options((2.0, 0.4, 0.0))
