"""plan_throw's headroom retry (planner.yaml throw.headroom_velocity_fraction):
when every attempt has failed, those whose swing failed are planned once more,
in order, with their release at the lower velocity fraction; a release that
failed is not retried (a lower fraction only shrinks the release NLP's
feasible set); a throw the attempts plan is planned as without the retry; null
turns it off. The release and swing solvers are stand-ins: only plan_throw's
attempt logic is under test (what it changes in whole throws is measured in
bench/results/learning/rigid_headroom_seed53/). No ROS."""
import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from bottleflip_core.scenario import load_scenario
from bottleflip_planner import throw_planner as tp
from bottleflip_planner.planner_config import default_planner_config, load_planner_config

TARGET = np.array([2.1, 0.2, 0.0])


def _stand_ins(monkeypatch, swing_ok_at=None, release_fails=False):
    """Records the release velocity fraction of every release and swing call;
    the swing succeeds only for a release planned at `swing_ok_at`."""
    calls = {'release': [], 'swing': []}

    def release(sc, p, flips, options):
        calls['release'].append(options['velocity_fraction'])
        if release_fails:
            raise tp.ReleaseInfeasible('infeasible: stand-in')
        return SimpleNamespace(meta={'vf': options['velocity_fraction']})

    def swing(sc, q_start, rs, X_GB, residual, options):
        calls['swing'].append(rs.meta['vf'])
        if rs.meta['vf'] != swing_ok_at:
            raise tp.SwingInfeasible('optimisation failed (Maximum_CpuTime_Exceeded)')
        return SimpleNamespace(diagnostics={}, t_release=1.0)
    monkeypatch.setattr(tp, 'plan_release_arm', release)
    monkeypatch.setattr(tp, 'plan_swing_for_release', swing)
    return calls


def test_the_packaged_planner_retries_at_090():
    cfg = default_planner_config()
    assert cfg.headroom_velocity_fraction == pytest.approx(0.90)
    assert all(a.release_velocity_fraction > 0.90 for a in cfg.attempts)


def test_failed_swings_are_retried_with_headroom_after_every_attempt(monkeypatch):
    cfg = default_planner_config()
    calls = _stand_ins(monkeypatch, swing_ok_at=0.90)
    plan = tp.plan_throw(load_scenario(None), TARGET, 1, np.zeros(7), None, cfg, max_time_s=60.0)
    first = cfg.attempts[0]
    own = [a.release_velocity_fraction for a in cfg.attempts]
    assert calls['release'] == own + [0.90]
    assert calls['swing'] == own + [0.90]
    assert plan.info['attempt'] == f'{first.name}, release at vf 0.9'
    assert plan.info['release_velocity_fraction'] == pytest.approx(0.90)
    assert plan.info['attempts_failed'] == [f'{a.name}: swing optimisation failed (Maximum_CpuTime_Exceeded)'
                                            for a in cfg.attempts]


def test_a_later_attempt_that_plans_comes_before_any_retry(monkeypatch):
    cfg = default_planner_config()
    second = cfg.attempts[1]
    calls = _stand_ins(monkeypatch, swing_ok_at=None)
    swing = tp.plan_swing_for_release
    n = []

    def second_solves(sc, q_start, rs, X_GB, residual, options):
        n.append(1)
        if len(n) == 2:
            return SimpleNamespace(diagnostics={}, t_release=1.0)
        return swing(sc, q_start, rs, X_GB, residual, options)
    monkeypatch.setattr(tp, 'plan_swing_for_release', second_solves)
    plan = tp.plan_throw(load_scenario(None), TARGET, 1, np.zeros(7), None, cfg, max_time_s=60.0)
    assert plan.info['attempt'] == second.name
    assert 0.90 not in calls['release']


def test_a_swing_that_solves_is_not_retried(monkeypatch):
    cfg = default_planner_config()
    calls = _stand_ins(monkeypatch, swing_ok_at=cfg.attempts[0].release_velocity_fraction)
    plan = tp.plan_throw(load_scenario(None), TARGET, 1, np.zeros(7), None, cfg, max_time_s=60.0)
    assert len(calls['release']) == len(calls['swing']) == 1
    assert plan.info['attempt'] == cfg.attempts[0].name


def test_a_failed_release_is_not_retried(monkeypatch):
    cfg = default_planner_config()
    calls = _stand_ins(monkeypatch, release_fails=True)
    with pytest.raises(tp.ThrowInfeasible) as e:
        tp.plan_throw(load_scenario(None), TARGET, 1, np.zeros(7), None, cfg, max_time_s=60.0)
    assert calls['release'] == [a.release_velocity_fraction for a in cfg.attempts]
    assert calls['swing'] == []
    assert 'release at vf' not in str(e.value)


def test_null_turns_the_retry_off(monkeypatch, tmp_path):
    f = tmp_path / 'planner.yaml'
    f.write_text('throw:\n  headroom_velocity_fraction: null\n')
    cfg = load_planner_config(str(f))
    assert cfg.headroom_velocity_fraction is None
    calls = _stand_ins(monkeypatch, swing_ok_at=0.90)
    with pytest.raises(tp.ThrowInfeasible):
        tp.plan_throw(load_scenario(None), TARGET, 1, np.zeros(7), None, cfg, max_time_s=60.0)
    assert 0.90 not in calls['release'] and len(calls['swing']) == len(cfg.attempts)


@pytest.mark.parametrize('value', [0.0, 1.5, -0.2])
def test_a_bad_fraction_is_refused_with_its_key(tmp_path, value):
    from bottleflip_planner.planner_config import PlannerConfigError
    f = tmp_path / 'planner.yaml'
    f.write_text(f'throw:\n  headroom_velocity_fraction: {value}\n')
    with pytest.raises(PlannerConfigError, match='throw.headroom_velocity_fraction'):
        load_planner_config(str(f))


def test_a_fraction_above_the_attempts_never_retries(monkeypatch):
    cfg = dataclasses.replace(default_planner_config(), headroom_velocity_fraction=0.99)
    calls = _stand_ins(monkeypatch, swing_ok_at=0.99)
    with pytest.raises(tp.ThrowInfeasible):
        tp.plan_throw(load_scenario(None), TARGET, 1, np.zeros(7), None, cfg, max_time_s=60.0)
    assert calls['release'] == [a.release_velocity_fraction for a in cfg.attempts]


def test_no_retry_once_the_budget_is_used_up(monkeypatch):
    """Every attempt's swing fails, the last one's after the planning budget is
    spent: no retry runs (a failing release at the lower fraction can cost
    minutes at targets where nothing solves)."""
    cfg = default_planner_config()
    calls = _stand_ins(monkeypatch, swing_ok_at=0.90)
    now = [0.0]
    monkeypatch.setattr(tp.time, 'perf_counter', lambda: now[0])
    swing = tp.plan_swing_for_release

    def slow_swing(*a, **k):          # each swing solve takes 10 s of the 25 s budget
        now[0] += 10.0
        return swing(*a, **k)
    monkeypatch.setattr(tp, 'plan_swing_for_release', slow_swing)
    with pytest.raises(tp.ThrowInfeasible) as e:
        tp.plan_throw(load_scenario(None), TARGET, 1, np.zeros(7), None, cfg, max_time_s=25.0)
    assert calls['release'] == [a.release_velocity_fraction for a in cfg.attempts]
    assert f'{cfg.attempts[0].name}, release at vf 0.9: skipped, planning time budget 25 s used up' in str(e.value)


def test_next_puts_the_retry_right_after_the_failing_attempt(monkeypatch, tmp_path):
    """headroom_retry: next: the first attempt's swing fails, its 0.90 retry
    runs before the second attempt (and plans)."""
    f = tmp_path / 'planner.yaml'
    f.write_text('throw:\n  headroom_retry: next\n')
    cfg = load_planner_config(str(f))
    assert cfg.headroom_retry == 'next'
    calls = _stand_ins(monkeypatch, swing_ok_at=0.90)
    plan = tp.plan_throw(load_scenario(None), TARGET, 1, np.zeros(7), None, cfg, max_time_s=60.0)
    first = cfg.attempts[0]
    assert calls['release'] == [first.release_velocity_fraction, 0.90]
    assert plan.info['attempt'] == f'{first.name}, release at vf 0.9'


def test_next_goes_on_with_the_attempts_when_the_retry_fails(monkeypatch, tmp_path):
    f = tmp_path / 'planner.yaml'
    f.write_text('throw:\n  headroom_retry: next\n')
    cfg = load_planner_config(str(f))
    calls = _stand_ins(monkeypatch, swing_ok_at=None)
    with pytest.raises(tp.ThrowInfeasible) as e:
        tp.plan_throw(load_scenario(None), TARGET, 1, np.zeros(7), None, cfg, max_time_s=60.0)
    own = [a.release_velocity_fraction for a in cfg.attempts]
    assert calls['release'] == [x for v in own for x in (v, 0.90)]      # each attempt, then its retry
    assert str(e.value).count('release at vf 0.9') == len(cfg.attempts)


def test_a_bad_retry_place_is_refused_with_its_key(tmp_path):
    from bottleflip_planner.planner_config import PlannerConfigError
    f = tmp_path / 'planner.yaml'
    f.write_text('throw:\n  headroom_retry: first\n')
    with pytest.raises(PlannerConfigError, match="throw.headroom_retry: 'first'"):
        load_planner_config(str(f))
