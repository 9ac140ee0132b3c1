#!/usr/bin/env python3
"""The planner's water fill against the world's, per randomised world, and what
the throws did (issue 13): with --identify-payload --plan-water the planner
plans with the fill the identified mass gives (sloshing_water.fill_from_mass:
the nominal empty shell plus water), while the randomiser draws the shell's
mass (x U(0.9, 1.1)) apart from the fill, so the fill estimate is off by
(mass draw - 1) x shell mass / water per unit fill. Reads learning-campaign
records (records_<mode>.jsonl), prints per world the true and the planner's
fill and the outcomes, and the flown throws by fill error; writes JSON. With
--identify-fill water the planner's fill is the records' fill_estimate (the
fill from the water's shift, each throw's own; the world's median is shown).

    python bench/water_fill_error.py bench/results/learning/slosh_fill03_07_seed58/records_nolearn.jsonl \\
        [more records] --out bench/results/learning/slosh_fill03_07_seed58/fill_error.json

The world's truth is read for scoring only (the planner never saw it).
"""
from __future__ import annotations

import argparse
import collections
import json

import _paths  # noqa: F401  (workspace packages on sys.path)

from bottleflip_core.scenario import load_scenario  # noqa: E402
from bottleflip_executive.campaign import read_records  # noqa: E402
from bottleflip_core.sloshing_water import fill_from_mass  # noqa: E402
import numpy as np  # noqa: E402

BINS = (-1.0, -0.04, -0.015, 0.015, 0.04, 1.0)


def per_world(records: list, nominal_bottle) -> list:
    by = collections.defaultdict(list)
    for r in records:
        by[(r.get('world') or {}).get('seed')].append(r)
    rows = []
    for w, rs in sorted(by.items(), key=lambda kv: str(kv[0])):
        est = (rs[0].get('payload_estimate') or {}).get('mass_kg')
        if w is None or est is None:
            continue
        true = float(rs[0]['world']['fill_fraction'])
        mass_fill = fill_from_mass(float(est), nominal_bottle)
        # identify_fill 'water': each throw's fill from the water's shift (records' fill_estimate); the world's median
        water = [float(r['fill_estimate']['fill']) for r in rs if (r.get('fill_estimate') or {}).get('fill') is not None]
        planned = float(np.median(water)) if water else mass_fill
        rs = sorted(rs, key=lambda r: r['index'])
        rows.append({'world': w, 'true_fill': true, 'planner_fill': planned, 'fill_error': planned - true,
                     'fill_source': 'water shift (median of the throws)' if water else 'mass',
                     'mass_fill': mass_fill,
                     'throws': len(rs), 'flown': sum(r['phase'] != 'plan_throw' for r in rs),
                     'successes': sum(bool(r['success']) for r in rs),
                     'fell': sum(r.get('failure_reason') == 'fell_over' for r in rs),
                     'outcomes': ''.join('S' if r['success'] else (r.get('failure_reason') or '?')[0] for r in rs)})
    return rows


def by_error(rows: list) -> list:
    out = []
    for lo, hi in zip(BINS, BINS[1:]):
        s = [r for r in rows if lo <= r['fill_error'] < hi and r['flown']]
        out.append({'fill_error_from': lo, 'fill_error_to': hi, 'worlds': len(s),
                    'flown': sum(r['flown'] for r in s), 'successes': sum(r['successes'] for r in s),
                    'fell': sum(r['fell'] for r in s)})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('records', nargs='+')
    ap.add_argument('--out', default='')
    a = ap.parse_args(argv)
    bottle = load_scenario().bottle
    out = {'files': a.records, 'runs': {}}
    for path in a.records:
        rows = per_world(read_records(path), bottle)
        bins = by_error(rows)
        out['runs'][path] = {'worlds': rows, 'by_fill_error': bins}
        print(path)
        print(f"{'world':>7} {'fill':>5} {'planner':>7} {'error':>7} {'flown':>5} {'ok':>3} {'fell':>4}  outcomes")
        for r in rows:
            print(f"{r['world']:>7} {r['true_fill']:5.2f} {r['planner_fill']:7.2f} {r['fill_error']:+7.3f} "
                  f"{r['flown']:5d} {r['successes']:3d} {r['fell']:4d}  {r['outcomes']}")
        for b in bins:
            print(f"  fill error [{b['fill_error_from']:+.3f}, {b['fill_error_to']:+.3f}): {b['worlds']} worlds, "
                  f"{b['flown']} flown, {b['successes']} landed, {b['fell']} fell")
    if a.out:
        with open(a.out, 'w') as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
