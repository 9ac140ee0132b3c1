"""Robust aiming (release/robust_aim.py in arm_nlp.plan_release_arm): margins
of a release in sigma of the measured release scatter, and the aim that
widens the smallest one."""
import math

import numpy as np
import pytest

from bottleflip_core.scenario import load_scenario
from bottleflip_planner.planner_config import default_planner_config
from bottleflip_planner.release import plan_release_arm
from bottleflip_planner.release import robust_aim as RA

TARGET = np.array([2.1, 0.3, 0.0])


def _opts(**kw):
    cfg = default_planner_config()
    return {**cfg.attempts[0].release_options(), 'release_residual': cfg.release_residual,
            'target_limits': cfg.targets, **kw}


@pytest.fixture(scope='module')
def plans():
    sc = load_scenario()
    return (plan_release_arm(sc, TARGET, 1, options=_opts()),
            plan_release_arm(sc, TARGET, 1, options=_opts(robust_aim=True)))


def test_margins_are_in_sigma_of_the_scatter(plans):
    before, _ = plans
    m = before.meta['margins']
    # the pitch-rate scatter (0.092 rad/s) over ~0.77 s spreads the impact angle and the flip by 4-5.5 deg
    assert 4.0 < m['sigma_a_deg'] < 5.5 and 4.0 < m['sigma_flip_deg'] < 5.5
    # the first attempt plans a 306 deg flip: 6 deg above the 300 deg bound
    assert m['margin_flip_deg'] == pytest.approx(6.0, abs=0.5)
    assert m['z']['flip'] == pytest.approx(m['margin_flip_deg'] / m['sigma_flip_deg'], rel=1e-9)
    # a scatter twice as wide halves every z
    wide = RA.ReleaseScatter(tuple(map(tuple, (4.0 * np.asarray(RA.MEASURED_SCATTER.cov)).tolist())))
    rs = plan_release_arm(load_scenario(), TARGET, 1, options=_opts(release_scatter=wide))
    assert rs.meta['margins']['z_min'] == pytest.approx(0.5 * m['z_min'], rel=1e-3)


def test_robust_aim_widens_the_smallest_margin(plans):
    before, after = plans
    assert before.meta['robust_aim'] is None
    aim = after.meta['robust_aim']
    assert aim['z_min_first'] == pytest.approx(before.meta['margins']['z_min'], rel=1e-6)
    # measured: 1.27 -> 1.42 sigma here (bench/results/robust_aim.json); bound: +0.08 sigma
    assert after.meta['margins']['z_min'] > before.meta['margins']['z_min'] + 0.08
    assert after.meta['margins']['z_min'] == pytest.approx(aim['z_min'], rel=1e-6)
    # the robust plan demands more flip than the bound and stays within the velocity limits
    assert aim['flip_extra_deg'] > 0 and after.meta['joint_velocity_ratio'] <= 0.97 + 1e-6
    assert len(aim['tried']) == len(RA.FLIP_EXTRA_RAD) + len(RA.IMPACT_BIAS_RAD) - 1


@pytest.mark.parametrize('sd, corr', [((0.01, 0.01), np.eye(3)), ((0.01, -0.01, 0.1), np.eye(3)),
                                      ((0.01, 0.01, 0.1), [[1, 2, 0], [2, 1, 0], [0, 0, 1]])])
def test_bad_scatter_is_refused(sd, corr):
    with pytest.raises(ValueError, match='release_scatter'):
        RA.ReleaseScatter.from_sd_corr(sd, corr)


def test_planner_yaml_attempts_take_robust_aim():
    from bottleflip_planner.planner_config import PlannerConfigError, parse_planner_config
    import yaml
    from bottleflip_planner.planner_config import packaged_config_path
    raw = yaml.safe_load(open(packaged_config_path()))
    raw['throw']['attempts'][0]['robust_aim'] = True
    cfg = parse_planner_config(raw, 'test')
    assert cfg.attempts[0].release_options()['robust_aim'] is True
    assert 'robust_aim' not in cfg.attempts[1].release_options()
    raw['throw']['attempts'][0]['robust_aim'] = 'yes'
    with pytest.raises(PlannerConfigError, match='robust_aim'):
        parse_planner_config(raw, 'test')
    assert math.isfinite(RA.FLIP_BOUND_RAD)
