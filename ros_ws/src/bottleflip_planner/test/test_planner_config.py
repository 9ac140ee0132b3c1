"""planner.yaml and its loader: the packaged settings are the ones /plan_throw
used before they moved there, every bad key is an error that names it, a
user's file is merged over the packaged one, and the planner's services use
the target limits they are given (no ROS)."""
import copy
import math

import numpy as np
import pytest
import yaml

from bottleflip_core.scenario import load_scenario
from bottleflip_core.targets import TargetError, TargetLimits
from bottleflip_planner.planner_config import (PlannerConfigError, default_planner_config, load_planner_config,
                                               packaged_config_path, parse_planner_config)
from bottleflip_planner.planner_services import PlannerServices, RequestError, check_flips
from bottleflip_planner.release.flight_nlp import ReleaseInfeasible, plan_release
from bottleflip_planner.release.residual import ReleaseResidual
from bottleflip_planner.throw_planner import plan_throw


def _raw():
    with open(packaged_config_path()) as f:
        return yaml.safe_load(f)


def test_packaged_settings_are_the_ones_plan_throw_used():
    cfg = default_planner_config()
    assert cfg is default_planner_config()          # loaded once
    assert cfg.targets == TargetLimits(1.0, 4.0, math.radians(90.0), -0.6, 0.6)
    assert cfg.release_residual == ReleaseResidual(0.061, -0.110, 0.023)   # calibrated at 2 kHz physics
    assert cfg.max_plan_time_s == 20.0
    assert cfg.swing_max_cpu_time_s is None         # the swing's own default
    assert cfg.plan_library is False and cfg.plan_library_max_checks == 3
    # the three release attempts, with exactly the options they had as code
    assert [(a.name, a.release_options(), a.swing_velocity_fraction) for a in cfg.attempts] == [
        ('arm vf 0.97 flip 306', {'velocity_fraction': 0.97, 'flip_margin_rad': math.radians(54.0)}, 0.975),
        ('arm vf 0.97', {'velocity_fraction': 0.97}, 0.975),
        ('arm vf 0.97 centred', {'velocity_fraction': 0.97, 'impact_bias_rad': 0.0}, 0.975)]


@pytest.mark.parametrize('edit, match', [
    (lambda r: r['targets'].update(min_dist_m=1.0), 'unknown key targets.min_dist_m'),
    (lambda r: r.update(swing={}), 'unknown key swing'),
    (lambda r: r['throw']['attempts'][1].update(flip_margin=50), r'unknown key throw.attempts\[1\].flip_margin'),
    (lambda r: r['targets'].pop('max_height_m'), 'missing key targets.max_height_m'),
    (lambda r: r['targets'].update(min_distance_m='far'), 'targets.min_distance_m: must be a finite number'),
    (lambda r: r['throw'].update(attempts=[]), 'at least one attempt'),
    (lambda r: r['throw']['attempts'][0].update(swing_velocity_fraction=1.2), r'not in \(0, 1\]'),
    (lambda r: r['targets'].update(min_distance_m=5.0), 'min_distance_m < max_distance_m'),
    (lambda r: r['release_residual'].update(dv_up_m_s=3.0), 'implausibly large'),
    (lambda r: r['throw']['attempts'][1].update(name='arm vf 0.97 flip 306'), 'unique'),
    (lambda r: r['throw'].update(swing_max_cpu_time_s=-1.0), 'throw.swing_max_cpu_time_s: must be > 0'),
    (lambda r: r['throw'].update(release_configuration='fast'), r"throw.release_configuration: 'fast' not one of"),
    (lambda r: r['throw'].update(release_warm_start_from_first_bottle='yes'),
     'throw.release_warm_start_from_first_bottle'),
    (lambda r: r['grasp'].update(descent_speed_m_s=2.0), r'grasp.descent_speed_m_s: 2.0 not in \(0, 1.0\]'),
    (lambda r: r['throw'].update(plan_library_max_checks=0), 'throw.plan_library_max_checks: 0 not an integer'),
    (lambda r: r['throw'].update(plan_library_max_checks=True), 'throw.plan_library_max_checks: True'),
    (lambda r: r['throw'].update(plan_library_max_checks=2.5), 'throw.plan_library_max_checks'),
    (lambda r: r['grasp'].update(lift_speed=0.3), 'unknown key grasp.lift_speed'),
])
def test_bad_settings_are_refused_naming_the_key(edit, match):
    raw = copy.deepcopy(_raw())
    edit(raw)
    with pytest.raises(PlannerConfigError, match=match):
        parse_planner_config(raw)


def test_user_file_is_merged_over_the_packaged_one(tmp_path):
    p = tmp_path / 'mine.yaml'
    p.write_text('targets:\n  min_distance_m: 1.5\nthrow:\n  swing_max_cpu_time_s: 60\n  attempts:\n'
                 '    - {name: only, release_velocity_fraction: 0.9, swing_velocity_fraction: 0.95}\n')
    cfg = load_planner_config(str(p))
    assert cfg.targets.min_distance_m == 1.5 and cfg.targets.max_distance_m == 4.0
    assert [a.name for a in cfg.attempts] == ['only'] and cfg.swing_max_cpu_time_s == 60.0
    assert cfg.release_residual == default_planner_config().release_residual
    assert str(p) in cfg.source
    with pytest.raises(PlannerConfigError, match='not found'):
        load_planner_config(str(tmp_path / 'missing.yaml'))
    p.write_text('targets:\n  min_distnce_m: 1.5\n')
    with pytest.raises(PlannerConfigError, match='targets.min_distnce_m'):
        load_planner_config(str(p))


def test_node_overrides_are_checked():
    cfg = default_planner_config().with_overrides(1.2, 3.0, 5.0)
    assert (cfg.targets.min_distance_m, cfg.targets.max_distance_m, cfg.max_plan_time_s) == (1.2, 3.0, 5.0)
    assert default_planner_config().with_overrides() == default_planner_config()
    with pytest.raises(PlannerConfigError, match='min_distance_m < max_distance_m'):
        default_planner_config().with_overrides(3.0, 2.0)
    with pytest.raises(PlannerConfigError, match='max_plan_time_s'):
        default_planner_config().with_overrides(max_plan_time_s=0.0)


def test_one_target_limit_for_throw_and_release_planners():
    """The same limits refuse the same target in plan_throw and in the release
    NLP (once they had 1.0 and 0.9 m), and a config's limits reach both."""
    sc = load_scenario()
    near = np.array([0.95, 0.0, 0.0])
    with pytest.raises(TargetError, match='too close: 0.950 m'):
        plan_throw(sc, near, 1, sc.home_q)
    with pytest.raises(ReleaseInfeasible, match='too close: 0.950 m'):
        plan_release(sc, near)
    far_limits = default_planner_config().with_overrides(max_target_distance_m=2.5).targets
    with pytest.raises(ReleaseInfeasible, match=r'too far: 2.600 m from the base, allowed <= 2.50 m'):
        plan_release(sc, np.array([2.6, 0.0, 0.0]), options={'target_limits': far_limits})
    with pytest.raises(TargetError, match='height'):
        plan_throw(sc, np.array([2.0, 0.0, 0.8]), 1, sc.home_q)


def test_service_core_refuses_flips_and_uses_its_limits():
    assert check_flips(2) == 2
    with pytest.raises(RequestError, match=r'flips: 0 not in \[1, 3\]'):
        check_flips(0)
    core = PlannerServices.__new__(PlannerServices)      # no default-start grasp needed here
    core.scenario = load_scenario()
    core.config = default_planner_config().with_overrides(min_target_distance_m=2.5)
    with pytest.raises(TargetError, match='allowed >= 2.50 m'):
        core.plan_throw(np.array([2.0, 0.0, 0.0]), 1, q_start=core.scenario.home_q, X_GB=np.eye(4))
    with pytest.raises(ReleaseInfeasible, match='allowed >= 2.50 m'):
        core.plan_release(np.array([2.0, 0.0, 0.0]), 1)


def test_a_new_bottles_release_warm_start_is_a_setting(tmp_path):
    """throw.release_warm_start_from_first_bottle: on by default (the release
    options leave the NLP's default), false reaches the release NLP."""
    cfg = default_planner_config()
    assert cfg.release_warm_start_from_first_bottle
    assert 'warm_start_from_first_bottle' not in cfg.release_call_options(cfg.attempts[0])
    p = tmp_path / 'own.yaml'
    p.write_text('throw:\n  release_warm_start_from_first_bottle: false\n')
    off = load_planner_config(str(p))
    assert off.release_call_options(off.attempts[1])['warm_start_from_first_bottle'] is False


def test_the_grasp_speeds_are_settings_that_reach_the_grasp(tmp_path):
    """planner.yaml grasp: the packaged descent and lift speeds (GraspOptions'
    defaults) reach plan_grasp; a user file with faster ones gives a shorter
    grasp with the same end configuration; without the section the defaults hold."""
    from bottleflip_planner.grasp import plan_grasp
    cfg = default_planner_config()
    assert cfg.grasp_call_options() == {'descent_speed_m_s': 0.08, 'lift_speed_m_s': 0.15}
    sc = load_scenario()
    X_W_cap = np.eye(4)
    X_W_cap[:3, 3] = sc.p_W_start + np.array([0.0, 0.0, sc.bottle.cap_top_z_m])
    packaged = PlannerServices(sc, cfg).plan_grasp(X_W_cap)
    default = plan_grasp(sc, X_W_cap[:3, 3], sc.home_q, axis_W=X_W_cap[:3, 2])
    assert abs(packaged.traj.duration - default.traj.duration) < 1e-9
    p = tmp_path / 'fast.yaml'
    p.write_text('grasp:\n  descent_speed_m_s: 0.2\n  lift_speed_m_s: 0.3\n')
    fast_cfg = load_planner_config(str(p))
    assert fast_cfg.grasp_call_options() == {'descent_speed_m_s': 0.2, 'lift_speed_m_s': 0.3}
    core = PlannerServices(sc, fast_cfg)
    fast = core.plan_grasp(X_W_cap)
    seg = lambda g, name: g.traj.meta['segments'][name][1] - g.traj.meta['segments'][name][0]  # noqa: E731
    assert seg(fast, 'descent') < 0.6 * seg(default, 'descent')
    assert seg(fast, 'lift') < 0.8 * seg(default, 'lift')
    assert fast.traj.duration < default.traj.duration - 1.5
    assert np.allclose(fast.q_post_grasp, default.q_post_grasp, atol=1e-9)
    assert np.allclose(fast.q_post_grasp, core.start.q, atol=1e-9)   # the swing's default start stands
    raw = copy.deepcopy(_raw())
    raw.pop('grasp')
    assert parse_planner_config(raw).grasp_call_options() is None
