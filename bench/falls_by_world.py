#!/usr/bin/env python3
"""Where randomised-world throws fall: learning-campaign records
(`learning_campaign.py`'s records_<mode>.jsonl) binned by the world's
randomised quantities and by the impact-angle error (the simulator's impact
angle minus the plan's, deg, + over-rotated; scoring data, never the
learner's).

    python bench/falls_by_world.py bench/results/learning/rigid_*_seed5[03]/records_*.jsonl \\
        --out bench/results/learning/falls_by_world.json

Prints, for the throws that flew (planned and released, with an impact angle):
the fall rate per bin of restitution, COM height and platform friction, per
restitution bin the falls per impact-error bin, and how the scene camera's
fall direction (`landed_seen.flip_sign`: -1 "fell on along the throw",
under-rotated; +1 "fell back", over-rotated) compares with the impact error's
sign. Writes the tables as JSON.
"""
from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from compare_learning_records import load

QUANTITIES = {   # world record key, scale to the printed unit, bin edges in that unit
    'restitution': ('restitution', 1.0, (0.0, 0.05, 0.10, 0.15, 0.20001)),
    'com_mm': ('bottle_com_z_m', 1e3, (0.0, 28.0, 32.0, 34.0, 40.0)),
    'platform_friction': ('platform_friction', 1.0, (0.0, 0.7, 0.9, 2.0)),
}
IMPACT_ERROR_EDGES_DEG = (-90.0, -2.0, 0.0, 2.0, 4.0, 6.0, 90.0)


def flown(recs: list) -> list:
    """(world, impact error deg, fell) of the throws with a planned and a simulated impact angle."""
    out = []
    for r in recs:
        o, p = r.get('outcome') or {}, r.get('release_planned') or {}
        if o.get('impact_angle') is None or p.get('impact_angle') is None:
            continue
        out.append((r.get('world') or {}, math.degrees(o['impact_angle'] - p['impact_angle']),
                    r.get('failure_reason') == 'fell_over'))
    return out


def fall_signs(recs: list) -> dict:
    """'<seen sign> seen / <true side>' -> count over the falls with a seen fall direction."""
    out = {}
    for r in recs:
        o, p = r.get('outcome') or {}, r.get('release_planned') or {}
        sign = (r.get('landed_seen') or {}).get('flip_sign')
        if r.get('failure_reason') != 'fell_over' or not sign or None in (o.get('impact_angle'), p.get('impact_angle')):
            continue
        key = f"{'under' if sign < 0 else 'over'} seen / {'over' if o['impact_angle'] > p['impact_angle'] else 'under'}"
        out[key] = out.get(key, 0) + 1
    return dict(sorted(out.items()))


def _bins(edges) -> list:
    return list(zip(edges[:-1], edges[1:]))


def tables(rows: list) -> dict:
    out = {'throws': len(rows), 'fell': int(sum(f for _, _, f in rows)), 'by': {}}
    for name, (key, scale, edges) in QUANTITIES.items():
        cells = []
        for lo, hi in _bins(edges):
            sel = [(e, f) for w, e, f in rows if w.get(key) is not None and lo <= scale * w[key] < hi]
            cell = {'lo': lo, 'hi': hi, 'throws': len(sel), 'fell': int(sum(f for _, f in sel))}
            if name == 'restitution':
                cell['by_impact_error_deg'] = [
                    {'lo': a, 'hi': b, 'throws': sum(a <= e < b for e, _ in sel),
                     'fell': int(sum(f for e, f in sel if a <= e < b))} for a, b in _bins(IMPACT_ERROR_EDGES_DEG)]
            cells.append(cell)
        out['by'][name] = cells
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('records', nargs='+')
    ap.add_argument('--out', default='')
    a = ap.parse_args(argv)
    recs = [load(p) for p in a.records]
    rows = [row for rs in recs for row in flown(rs)]
    t = tables(rows)
    t['files'] = a.records
    signs = {}
    for rs in recs:
        for k, n in fall_signs(rs).items():
            signs[k] = signs.get(k, 0) + n
    t['fall_direction_vs_impact_error'] = signs
    print(f"{t['throws']} throws flew, {t['fell']} fell")
    for name, cells in t['by'].items():
        print(f'{name}:')
        for c in cells:
            rate = f"{100.0 * c['fell'] / c['throws']:5.1f} %" if c['throws'] else '    -  '
            print(f"  {c['lo']:>6g} - {c['hi']:<7g} throws {c['throws']:>4} fell {c['fell']:>3} {rate}")
            for b in c.get('by_impact_error_deg', []):
                print(f"      impact error {b['lo']:>+5g} .. {b['hi']:<+5g} deg: throws {b['throws']:>4} fell {b['fell']:>3}")
    print('fall direction seen / true side (impact error sign): '
          + ', '.join(f'{k} {n}' for k, n in signs.items()))
    if a.out:
        with open(a.out, 'w') as f:
            json.dump(t, f, indent=1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
