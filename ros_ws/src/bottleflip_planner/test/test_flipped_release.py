"""A release whose arm is the shoulder-flipped twin (base joint turned away
from the target) is skipped by plan_throw without a swing solve, and the next
attempt is tried (throw_planner.flipped_release; planner.yaml
throw.skip_flipped_releases). No ROS."""
import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from bottleflip_core.scenario import load_scenario
from bottleflip_planner import throw_planner as tp
from bottleflip_planner.planner_config import PlannerConfigError, default_planner_config, load_planner_config

TARGET = np.array([1.87, 0.70, 0.0])          # azimuth 20.5 deg
PSI = math.atan2(TARGET[1], TARGET[0])


def _release(q1):
    q = np.array([q1, 0.9, -0.1, -0.2, 0.0, 1.5, 0.2]) if q1 is not None else None
    return SimpleNamespace(meta={} if q is None else {'q_release': q})


@pytest.mark.parametrize('q1, flipped', [(PSI, False), (PSI + 1.4, False), (PSI - 1.4, False),
                                         (PSI + math.pi, True), (PSI - 2.9, True), (PSI + 1.65, True)])
def test_a_release_is_flipped_when_its_base_joint_points_away_from_the_target(q1, flipped):
    why = tp.flipped_release(_release(q1), TARGET)
    assert bool(why) is flipped
    if flipped:
        assert 'shoulder-flipped' in why and f'{math.degrees(q1):.0f} deg' in why


def test_a_release_without_its_configuration_is_not_judged():
    assert tp.flipped_release(_release(None), TARGET) is None
    assert tp.flipped_release(SimpleNamespace(meta=None), TARGET) is None


@pytest.mark.parametrize('skip', [True, False])
def test_plan_throw_skips_flipped_releases_and_tries_the_next_attempt(monkeypatch, skip):
    """The first two attempts' releases are flipped, the third's faces the target:
    with the setting on the swing is solved once (for the third), off three times."""
    cfg = dataclasses.replace(default_planner_config(), skip_flipped_releases=skip,
                              headroom_velocity_fraction=None)
    q1s = iter([PSI - 2.8, PSI - 2.7, PSI + 0.1])
    swings = []
    monkeypatch.setattr(tp, 'plan_release_arm', lambda sc, p, flips, options: _release(next(q1s)))

    def fake_swing(sc, q_start, rs, X_GB, residual, options):
        swings.append(float(rs.meta['q_release'][0]))
        if len(swings) < 3 and not skip:
            raise tp.SwingInfeasible('optimisation failed (Maximum_CpuTime_Exceeded)')
        return SimpleNamespace(diagnostics={}, t_release=1.0)
    monkeypatch.setattr(tp, 'plan_swing_for_release', fake_swing)
    plan = tp.plan_throw(load_scenario(None), TARGET, 1, np.zeros(7), None, cfg)
    assert plan.info['attempt'] == cfg.attempts[2].name
    assert swings[-1] == pytest.approx(PSI + 0.1)
    assert len(swings) == (1 if skip else 3)
    if skip:
        assert all('release skipped' in r and 'shoulder-flipped' in r for r in plan.info['attempts_failed'])


def test_skipping_flipped_releases_is_a_setting(tmp_path):
    assert default_planner_config().skip_flipped_releases
    p = tmp_path / 'own.yaml'
    p.write_text('throw:\n  skip_flipped_releases: false\n')
    assert load_planner_config(str(p)).skip_flipped_releases is False
    p.write_text('throw:\n  skip_flipped_releases: maybe\n')
    with pytest.raises(PlannerConfigError, match='skip_flipped_releases'):
        load_planner_config(str(p))
