"""plan_throw's wall-time budget (planner.yaml throw.max_plan_time_s, the
planner node's max_plan_time_s) is checked before each attempt and before
each swing solve: a release stage that used the budget up is not followed by
a swing solve (up to 2 x the swing CPU cap), and the refusal says why. The
release and swing solvers are replaced by stand-ins: only the budget logic is
under test. No ROS."""
import time
from types import SimpleNamespace

import numpy as np
import pytest

from bottleflip_core.scenario import load_scenario
from bottleflip_planner import throw_planner as tp
from bottleflip_planner.planner_config import default_planner_config

TARGET = np.array([2.1, 0.2, 0.0])


def _stand_ins(monkeypatch, release_s):
    calls = {'release': 0, 'swing': 0}

    def release(sc, p, flips, options):
        calls['release'] += 1
        time.sleep(release_s)
        return SimpleNamespace(meta={})           # no configuration: not judged flipped

    def swing(sc, q_start, rs, X_GB, residual, options):
        calls['swing'] += 1
        raise tp.SwingInfeasible('optimisation failed (Maximum_CpuTime_Exceeded)')
    monkeypatch.setattr(tp, 'plan_release_arm', release)
    monkeypatch.setattr(tp, 'plan_swing_for_release', swing)
    return calls


def test_a_release_that_uses_the_budget_up_gets_no_swing_solve(monkeypatch):
    calls = _stand_ins(monkeypatch, release_s=0.3)
    with pytest.raises(tp.ThrowInfeasible, match='swing skipped, planning time budget 0 s used up by the release'):
        tp.plan_throw(load_scenario(None), TARGET, 1, np.zeros(7), None, default_planner_config(), max_time_s=0.1)
    assert calls == {'release': 1, 'swing': 0}


def test_within_the_budget_every_attempt_gets_its_swing(monkeypatch):
    cfg = default_planner_config()
    calls = _stand_ins(monkeypatch, release_s=0.0)
    with pytest.raises(tp.ThrowInfeasible) as e:
        tp.plan_throw(load_scenario(None), TARGET, 1, np.zeros(7), None, cfg, max_time_s=60.0)
    # each attempt, and its headroom retry (planner.yaml headroom_velocity_fraction), gets a swing
    n = len(cfg.attempts) * (2 if cfg.headroom_velocity_fraction is not None else 1)
    assert calls == {'release': n, 'swing': n}
    assert 'used up' not in str(e.value)
