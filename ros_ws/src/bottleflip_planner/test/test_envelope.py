"""The envelope lookup (envelope.py): conservative refusals from a table,
keys that change with what the reach depends on, stale tables ignored, and
the packaged tables agreeing with the release stage on targets it reaches."""
import json
import math
from dataclasses import replace

import numpy as np
import pytest

from bottleflip_core.scenario import load_scenario
from bottleflip_planner import envelope as E
from bottleflip_planner.planner_config import default_planner_config
from bottleflip_planner.planner_services import check_envelope, release_stage

SC = load_scenario()
CFG = default_planner_config()


def _table(cells=None):
    """A two-height, three-azimuth table: z -0.3 reaches 1.5-3.0 (fails at 1.25
    and 3.25) at every azimuth; z 0 reaches 2.0-2.75 at azimuths 0 and 45
    (fails at 1.75 / 3.0) and nothing at -45."""
    c = {(-0.3, a): E.Cell(1.5, 3.0, 1.25, 3.25, [1.5, 2.0, 3.0]) for a in (-45.0, 0.0, 45.0)}
    c[(0.0, 0.0)] = E.Cell(2.0, 2.75, 1.75, 3.0, [2.0, 2.75])
    c[(0.0, 45.0)] = E.Cell(2.0, 2.75, 1.75, 3.0, [2.0, 2.75])
    c[(0.0, -45.0)] = E.Cell(None, None, 0.0, 1e3, [])
    c.update(cells or {})
    return E.EnvelopeTable('k', 'iiwa7', [-0.3, 0.0], [-45.0, 0.0, 45.0], c)


def _p(d, az_deg, z):
    a = math.radians(az_deg)
    return np.array([d * math.cos(a), d * math.sin(a), z])


def test_on_grid_refusals_name_the_interval_and_the_nearest_distance():
    t = _table()
    with pytest.raises(E.OutsideEnvelope) as e:
        t.check(_p(3.9, 0, 0.0))
    assert 'beyond the reachable 2.00-2.75 m there' in str(e.value)
    assert '3.90 m at azimuth 0 deg, platform height 0.00 m' in str(e.value)
    assert e.value.nearest_m == 2.75
    with pytest.raises(E.OutsideEnvelope) as e:
        t.check(_p(1.2, 45, -0.3))
    assert 'closer than the reachable 1.50-3.00 m' in str(e.value) and e.value.nearest_m == 1.5
    # between the last success and the first failure: left to the NLP
    for d in (1.8, 2.0, 2.5, 2.75, 2.9):
        t.check(_p(d, 0, 0.0))


def test_between_cells_only_a_failure_on_every_side_refuses():
    t = _table()
    # z -0.15 joins -0.3 (1.25 / 3.25) and 0 (1.75 / 3.0): refused below 1.25, beyond 3.25
    for d in (1.3, 1.6, 3.1, 3.2):
        t.check(_p(d, 20, -0.15))
    with pytest.raises(E.OutsideEnvelope):
        t.check(_p(3.3, 20, -0.15))
    with pytest.raises(E.OutsideEnvelope):
        t.check(_p(1.2, 20, -0.15))
    # azimuth -20 at z 0 joins the empty cell (-45) and the reaching one (0)
    t.check(_p(2.5, -20, 0.0))
    with pytest.raises(E.OutsideEnvelope):
        t.check(_p(3.5, -20, 0.0))


def test_a_cell_that_reached_nothing_refuses_with_the_nearest_height():
    t = _table()
    with pytest.raises(E.OutsideEnvelope) as e:
        t.check(_p(2.2, -45, 0.0))
    assert e.value.nearest_m is None
    assert 'no one-flip throw' in str(e.value) and 'height' in str(e.value)


def test_targets_the_table_does_not_cover_go_to_the_nlp():
    t = _table()
    t.check(_p(3.9, 0, 0.2))           # above the table's heights
    t.check(_p(3.9, 60, 0.0))          # beyond its azimuths
    t.check(_p(3.9, 0, 0.0), flips=2)  # tables are for one flip


def test_round_trip_and_stale_tables_are_ignored(tmp_path):
    key = E.envelope_key(SC, CFG)
    t = _table()
    t.key = key
    path = t.save(str(tmp_path / 'a.json'))
    loaded, msg = E.load_envelope(SC, CFG, [str(tmp_path)])
    assert loaded is not None and loaded.cells == t.cells and path in msg
    raw = json.load(open(path))
    raw['key'] = 'stale'
    json.dump(raw, open(path, 'w'))
    loaded, msg = E.load_envelope(SC, CFG, [str(tmp_path)])
    assert loaded is None and 'stale' in msg and 'a.json' in msg
    # another profile's table is not used either
    t.profile = 'iiwa14'
    t.save(path)
    assert E.load_envelope(SC, CFG, [str(tmp_path)])[0] is None


def test_key_changes_with_what_the_reach_depends_on():
    k = E.envelope_key(SC, CFG)
    assert E.envelope_key(SC.with_profile('iiwa14'), CFG) != k
    a0 = replace(CFG.attempts[0], release_velocity_fraction=0.9)
    assert E.envelope_key(SC, replace(CFG, attempts=(a0,) + CFG.attempts[1:])) != k
    res = replace(CFG.release_residual, dv_up_m_s=0.0)
    assert E.envelope_key(SC, replace(CFG, release_residual=res)) != k
    assert E.envelope_key(SC.replace(bottle=SC.bottle.replace(mass_kg=0.6)), CFG) != k
    # the water model is the simulator's alone: the planner plans with the rigid totals
    water = SC.bottle.water.replace(model='slosh', fill_fraction=0.6)
    assert E.envelope_key(SC.replace(bottle=SC.bottle.replace(water=water)), CFG) == k
    # the box limits and the plan-time budget do not change the reach inside the box
    assert E.envelope_key(SC, CFG.with_overrides(max_target_distance_m=3.5, max_plan_time_s=5.0)) == k


@pytest.mark.parametrize('profile', ['iiwa7', 'iiwa14'])
def test_packaged_tables_are_current(profile):
    """The packaged envelope tables match the packaged scenario and planner
    settings and the release planner's code (else: rebuild them with
    bench/build_envelope.py; a stale table is ignored, refusals get slow)."""
    table, msg = E.load_envelope(SC.with_profile(profile), CFG, [E.packaged_dir()])
    assert table is not None, msg


def test_packaged_table_does_not_refuse_targets_the_release_stage_reaches():
    """Targets at the measured edges, between measured azimuths and heights:
    whenever the release stage (NLP alone) plans one, the lookup lets it through."""
    table, msg = E.load_envelope(SC, CFG, [E.packaged_dir()])
    assert table is not None, msg
    z0 = table.heights_m[len(table.heights_m) // 2]
    cell = table.cells[(z0, 0.0)]
    targets = [_p(cell.hi, 20.0, z0 - 0.1), _p(cell.lo, -30.0, z0), _p(0.5 * (cell.lo + cell.hi), 80.0, z0 + 0.15)]
    planned = 0
    for p in targets:
        try:
            release_stage(SC, CFG, p, 1, use_envelope=False)
        except Exception:  # noqa: BLE001 - not reached: nothing to check for this target
            continue
        planned += 1
        check_envelope(SC, CFG, p, 1)       # must not raise
    assert planned >= 2


def test_physical_check_refuses_only_what_the_stored_bound_rules_out():
    t = _table()
    t.meta = {'bound_skip_above_ratio': 0.999,
              'bound_ratio': {'-0.30/3.50': 0.95, '-0.30/3.75': 1.02, '-0.30/4.00': 1.10,
                              '+0.00/3.50': 0.99, '+0.00/3.75': 1.05, '+0.00/4.00': 1.12}}
    t.check_physical(_p(3.6, 30, -0.1))                 # 3.5 m is possible at both heights
    with pytest.raises(E.OutsideEnvelope) as e:
        t.check_physical(_p(3.8, 30, -0.1))             # 3.75 and 4.0 need > 99.9 % at both
    assert 'nearest possible: 3.50 m' in str(e.value) and e.value.nearest_m == 3.5
    t.check_physical(_p(3.8, 30, 0.2))                  # above the bound's heights: not decided
    t.check_physical(_p(3.8, 30, -0.1), flips=2)


def test_plan_throw_is_refused_only_by_the_physical_bound():
    """/plan_throw's later attempts reach beyond the first's envelope: it is
    refused by the bound only (iiwa 7 at 1.0 m, z 0: outside the first attempt's
    envelope, inside the physical bound, is left to the planner)."""
    check_envelope(SC, CFG, _p(1.0, 0, 0.0), 1, physical_only=True)
    with pytest.raises(E.OutsideEnvelope):
        check_envelope(SC, CFG, _p(1.0, 0, 0.0), 1)
    with pytest.raises(E.OutsideEnvelope, match='physical bound'):
        check_envelope(SC, CFG, _p(3.9, 0, 0.2), 1, physical_only=True)


def test_certified_is_the_region_every_bracketing_corner_reached():
    t = _table()
    # on grid: inside the cell's reached interval only
    assert t.certified(_p(2.0, 0, 0.0)) and t.certified(_p(2.75, 45, 0.0))
    assert not t.certified(_p(1.9, 0, 0.0)) and not t.certified(_p(2.8, 0, 0.0))
    # z -0.15 between z -0.3 (1.5-3.0) and z 0 (2.0-2.75): the intersection 2.0-2.75
    assert t.certified(_p(2.1, 20, -0.15)) and not t.certified(_p(1.7, 20, -0.15))
    assert not t.certified(_p(2.9, 20, -0.15))
    # a corner that reached nothing (z 0, -45 deg) certifies nothing next to it
    assert not t.certified(_p(2.3, -20, 0.0)) and not t.certified(_p(2.3, -20, -0.1))
    assert t.certified(_p(2.3, -20, -0.3))
    # outside the grid, another flip count, a NaN: not certified
    assert not t.certified(_p(2.3, 60, -0.3)) and not t.certified(_p(2.3, 0, 0.1))
    assert not t.certified(_p(2.3, 0, 0.0), flips=2)
    assert not t.certified([np.nan, 0.0, 0.0])
    # whatever `certified` accepts, `check` lets through
    rng = np.random.default_rng(3)
    for _ in range(300):
        p = _p(rng.uniform(1.0, 3.5), rng.uniform(-45, 45), rng.uniform(-0.3, 0.0))
        if t.certified(p):
            t.check(p)
