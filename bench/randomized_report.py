#!/usr/bin/env python3
"""Report of the randomised-world campaigns under bench/results/randomized/:
success per campaign, success against the drawn fill fraction, payload
identification errors, and the sensitivity table. Writes report.md there.

    python bench/randomized_report.py [--dir bench/results/randomized]
"""
from __future__ import annotations

import argparse
import json
import os
import sys

import _paths  # noqa: F401

from bottleflip_executive import campaign

DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'results', 'randomized')


def _pct(k, n):
    return f'{k}/{n} ({100 * k / n:.0f} %)' if n else '-'


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--dir', default=DIR)
    args = ap.parse_args(argv)
    out = ['# Randomised worlds, moving water, identification (issue 13)', '',
           'Every campaign: planner, perception and executive on the nominal scenario; only the simulated '
           'world drawn per world (bottleflip_sim/world_randomizer.py). Commands are in each summary.json.', '',
           '| campaign | worlds x throws | success | failure reasons | command |', '|---|---|---|---|---|']
    fill_rows = []
    ident = []
    water = []
    for name in sorted(os.listdir(args.dir)):
        d = os.path.join(args.dir, name)
        sp = os.path.join(d, 'summary.json')
        if not os.path.isfile(sp):
            continue
        s = json.load(open(sp))
        recs = campaign.read_records(os.path.join(d, 'records.jsonl'))
        rw = s.get('randomize_world') or {}
        shape = f"{len(rw.get('worlds', []))} x {rw.get('throws_per_world')}" if rw else f"nominal x {s['throws']}"
        out.append(f"| {name} | {shape} | {_pct(s['successes'], s['throws'])} | "
                   f"{json.dumps(s['failure_reasons'])} | `{s.get('command', '')}` |")
        bins = {}
        for r in recs:
            f = (r.get('world') or {}).get('fill_fraction')
            if f is None or (r.get('world') or {}).get('water_model') != 'slosh':
                continue
            b = min(int((f - 0.3) / 0.1), 3) if f >= 0.3 else 0
            k = bins.setdefault(b, [0, 0])
            k[0] += bool(r.get('success'))
            k[1] += 1
        if bins:
            fill_rows.append((name, bins))
        if s.get('payload_identification'):
            ident.append((name, s['payload_identification']))
        pw = [r for r in recs if r.get('planned_water')]
        if pw:
            water.append((name, pw, len(recs)))
    if fill_rows:
        out += ['', '## Success against the drawn fill fraction (water model slosh)', '',
                '| campaign | fill 0.3-0.4 | 0.4-0.5 | 0.5-0.6 | 0.6-0.7 |', '|---|---|---|---|---|']
        for name, bins in fill_rows:
            out.append(f'| {name} | ' + ' | '.join(_pct(*bins.get(b, [0, 0])) for b in range(4)) + ' |')
    if ident:
        out += ['', '## Payload identification error (estimate - world truth)', '',
                '| campaign | n | mass median / p95 / max abs | COM height median / p95 / max abs | mean mass / COM error |',
                '|---|---|---|---|---|']
        for name, e in ident:
            m, z = e['mass_error_kg'], e['com_z_error_m']
            out.append(f"| {name} | {m['n']} | {m['median_abs'] * 1e3:.2f} / {m['p95_abs'] * 1e3:.2f} / "
                       f"{m['max_abs'] * 1e3:.2f} g | {z['median_abs'] * 1e3:.2f} / {z['p95_abs'] * 1e3:.2f} / "
                       f"{z['max_abs'] * 1e3:.2f} mm | {m['mean'] * 1e3:+.2f} g / {z['mean'] * 1e3:+.2f} mm |")
    if water:
        import math

        import numpy as np
        out += ['', '## The planner that knows the water: predicted vs simulated flip, fill from the mass', '',
                'Throws planned with the sliding water (`--plan-water`): the flip the planner predicted at its '
                'release against the one the simulator counted (from the open command, ~2.4 deg earlier than the '
                'separation the plan starts at; throws that hit the robot or never let go left out), and the fill identified '
                'from the measured mass against the drawn one.', '',
                '| campaign | planned with water / throws | flip sim - predicted median / p95 abs | fill error median / p95 abs | '
                'refused (no release within the limits) |', '|---|---|---|---|---|']
        for name, pw, n in water:
            d = [math.degrees((r.get('outcome') or {}).get('flip_angle') - r['planned_water']['predicted_flip_rad'])
                 for r in pw if (r.get('outcome') or {}).get('flip_angle') is not None
                 and r.get('failure_reason') not in ('hit_robot', 'no_release', 'dropped_before_release')]
            fe = [r['planned_water']['fill_fraction'] - r['payload_estimate']['true_fill'] for r in pw
                  if 'true_fill' in (r.get('payload_estimate') or {})]
            refused = sum('with the water at fill' in (r.get('message') or '') for r in
                          campaign.read_records(os.path.join(args.dir, name, 'records.jsonl')))
            da, fa = np.abs(d), np.abs(fe)
            out.append(f"| {name} | {len(pw)}/{n} | {np.median(d):+.1f} / {np.percentile(da, 95):.1f} deg | "
                       f"{np.median(fa) if len(fa) else float('nan'):.3f} / "
                       f"{np.percentile(fa, 95) if len(fa) else float('nan'):.3f} | {refused} |")
    sens = os.path.join(args.dir, 'sensitivity', 'sensitivity.md')
    if os.path.isfile(sens):
        out += ['', open(sens).read().replace('# Sensitivity', '## Sensitivity')]
    path = os.path.join(args.dir, 'report.md')
    with open(path, 'w') as f:
        f.write('\n'.join(out) + '\n')
    print('\n'.join(out))
    print('wrote', path)
    return 0


if __name__ == '__main__':
    sys.exit(main())
