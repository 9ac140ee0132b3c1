"""The whole throw's envelope (envelope.py stage 'throw', envelope_build.
measure_throw_cell): the cell walk from the release table's edges, its key,
the refusals of /plan_throw and of the whole-throw target check, and the
packaged table agreeing with the planner on targets it plans (no ROS)."""
import math
import time
from dataclasses import replace

import numpy as np
import pytest

from bottleflip_core.scenario import load_scenario
from bottleflip_planner import envelope as E
from bottleflip_planner.envelope_build import measure_throw_cell
from bottleflip_planner.planner_config import default_planner_config
from bottleflip_planner.planner_services import (PlannerServices, check_throw_envelope, default_start,
                                                 throw_envelope_for)
from bottleflip_planner.throw_planner import plan_throw

SC = load_scenario()
CFG = default_planner_config()
GRID = [round(1.0 + 0.25 * i, 3) for i in range(13)]


def _p(d, az_deg, z):
    a = math.radians(az_deg)
    return np.array([d * math.cos(a), d * math.sin(a), z])


def _walk(release_cell, reach):
    calls = []

    def probe(d):
        calls.append(d)
        return reach(d)
    return measure_throw_cell(release_cell, probe, GRID), calls


def test_cell_walks_inwards_from_the_release_edges_and_bisects():
    # release 1.25-3.25 (fails 1.125 / 3.375); the throw plans 1.9-3.05
    c, calls = _walk(E.Cell(1.25, 3.25, 1.125, 3.375, []), lambda d: 1.9 <= d <= 3.05)
    assert (c.lo, c.lo_out) == (2.0, 1.875) and (c.hi, c.hi_out) == (3.0, 3.125)
    assert calls[:4] == [1.25, 1.5, 1.75, 2.0]      # first success from below ends the walk
    assert calls[4:6] == [3.25, 3.0]                 # then from above
    assert set(calls[6:]) == {1.875, 3.125}          # each edge bisected to 0.125 m
    assert 1.5 not in c.reached and {2.0, 3.0} <= set(c.reached)


def test_cell_reached_at_the_release_edges_keeps_the_release_failures():
    c, calls = _walk(E.Cell(1.5, 3.0, 1.375, 3.125, []), lambda d: True)
    assert (c.lo, c.hi, c.lo_out, c.hi_out) == (1.5, 3.0, 1.375, 3.125)
    assert calls == [1.5, 3.0]                        # two probes: nothing to bisect


def test_cell_the_throw_never_reaches_and_a_release_cell_with_nothing():
    c, calls = _walk(E.Cell(1.5, 2.0, 1.375, 2.125, []), lambda d: False)
    assert c.lo is None and calls == [1.5, 1.75, 2.0]
    c, calls = _walk(E.Cell(None, None, 0.0, 1e3, []), lambda d: True)
    assert c.lo is None and calls == []


def test_key_depends_on_the_swing_and_the_attempts_not_on_the_water():
    k = E.throw_envelope_key(SC, CFG)
    assert E.throw_envelope_key(SC.with_profile('iiwa14'), CFG) != k
    assert E.throw_envelope_key(SC, replace(CFG, swing_max_cpu_time_s=1.0)) != k
    assert E.throw_envelope_key(SC, replace(CFG, attempts=CFG.attempts[:1])) != k
    assert E.throw_envelope_key(SC.replace(gripper=SC.gripper.replace(pad_friction=0.5)), CFG) != k
    water = SC.bottle.water.replace(model='slosh', fill_fraction=0.4)
    assert E.throw_envelope_key(SC.replace(bottle=SC.bottle.replace(water=water)), CFG) == k
    assert E.throw_envelope_key(SC, replace(CFG, plan_library=True)) == k   # the fast path falls back


def test_throw_table_wording():
    t = E.EnvelopeTable('k', 'iiwa7', [0.0], [0.0], {(0.0, 0.0): E.Cell(2.0, 3.0, 1.875, 3.125, [2.0])},
                        meta={'stage': 'throw'})
    with pytest.raises(E.OutsideEnvelope) as e:
        t.check(_p(1.6, 0, 0.0))
    assert "closer than the whole throw's reachable 2.00-3.00 m" in str(e.value) and e.value.nearest_m == 2.0
    t.check(_p(1.9, 0, 0.0))                          # between the failure and the reach: the planner decides


@pytest.mark.parametrize('profile', ['iiwa7', 'iiwa14'])
def test_packaged_throw_tables_are_current(profile):
    """The packaged whole-throw tables match the packaged settings and the planner's code
    (else rebuild: python bench/build_throw_envelope.py --profile P --workers 2; a stale
    table is ignored and /plan_throw spends 20-30 s on targets it cannot plan)."""
    table, msg = E.load_envelope(SC.with_profile(profile), CFG, [E.package_data_dir(E.THROW_DIR)], stage='throw')
    assert table is not None, msg
    assert table.meta.get('stage') == 'throw'


def test_plan_throw_and_the_whole_throw_check_refuse_what_no_throw_reaches():
    table, msg = throw_envelope_for(SC, CFG)
    assert table is not None, msg
    cell = table.cells[(0.0, 0.0)]
    assert cell.lo is not None and cell.lo_out >= 1.5, cell
    near = _p(0.5 * (1.25 + cell.lo_out) if cell.lo_out > 1.3 else cell.lo_out, 0.0, 0.0)
    ps = PlannerServices(SC, CFG)
    t0 = time.perf_counter()
    with pytest.raises(E.OutsideEnvelope) as e:
        ps.plan_throw(near, 1)
    assert time.perf_counter() - t0 < 5.0            # no NLP ran (a failing plan costs 20-30 s)
    assert "the whole throw's reachable" in str(e.value) and 'nearest reachable' in str(e.value)
    assert e.value.nearest_m is not None and e.value.nearest_m >= cell.lo_out
    with pytest.raises(E.OutsideEnvelope, match="whole throw"):
        ps.plan_release(near, 1, whole_throw=True)
    with pytest.raises(E.OutsideEnvelope, match="whole throw"):
        check_throw_envelope(SC, CFG, near, 1)
    check_throw_envelope(SC, CFG, near, 2)           # only one-flip throws are tabled


def test_packaged_throw_table_lets_through_targets_the_planner_plans():
    """Targets at the measured edges and between azimuths and heights: whenever the
    NLP path plans one from the default start, the table does not refuse it."""
    table, msg = throw_envelope_for(SC, CFG)
    assert table is not None, msg
    c = table.cells[(0.0, 0.0)]
    start = default_start(SC)
    planned = 0
    for p in (_p(c.lo, 0.0, 0.0), _p(0.5 * (c.lo + c.hi), 45.0, -0.15)):
        try:
            plan_throw(SC, p, 1, start.q, start.X_GB, CFG)
        except Exception:  # noqa: BLE001 - not planned: nothing to check for this target
            continue
        planned += 1
        check_throw_envelope(SC, CFG, p, 1)           # must not raise
    assert planned >= 1


def test_a_skipped_flipped_release_is_no_warm_start_for_later_targets():
    """3.25 m at azimuth -90 deg (z 0): the release NLP finds only the shoulder-flipped arm,
    which plan_throw skips. Kept as a warm start it was found again for every nearer target
    there (2.25-3.0 m skipped in milliseconds); forgotten, 2.75 m plans."""
    from bottleflip_planner.release import arm_nlp
    from bottleflip_planner.throw_planner import ThrowInfeasible
    start = default_start(SC)
    try:
        plan_throw(SC, _p(3.25, -90.0, 0.0), 1, start.q, start.X_GB, CFG)
    except ThrowInfeasible as e:
        assert 'shoulder-flipped' in str(e)
    for entry in arm_nlp._SOLVERS.values():
        for lib in entry.get('warm', {}).values():
            assert all(math.cos(e[2][8] + math.pi / 2) > 0.0 for e in lib if abs(e[0] - 3.25) < 1e-9
                       and abs(e[1] + math.pi / 2) < 1e-9), 'a flipped release stayed a warm start'
    plan = plan_throw(SC, _p(2.75, -90.0, 0.0), 1, start.q, start.X_GB, CFG)
    assert math.cos(plan.release.meta['q_release'][0] + math.pi / 2) > 0.0
