#!/usr/bin/env python3
"""Learning-campaign records files (`learning_campaign.py`'s records_<mode>.jsonl)
side by side, for A/B runs of one campaign on the same seed:

    python bench/compare_learning_records.py A/records_learn.jsonl B/records_learn.jsonl \\
        --names new old [--late-from 5] [--out compare.json]

Prints, per file: throws, successes, successes over the throws from position
--late-from of each world (0-based; 5 = throws 6-10), failure reasons, the
plans made by the headroom retry (planner.yaml throw.headroom_velocity_fraction:
attempt names ending in "release at vf ..."), /plan_throw's solve time (median,
p95, max of the planned throws) and the landing error of the successes; then the
throws whose outcome differs (same index = same world, target and placement).
Only the throws present in every file are compared. Writes the table as JSON.
"""
from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

import _paths  # noqa: F401  (workspace packages on sys.path)
from bottleflip_executive import campaign  # noqa: E402

RETRY_MARK = 'release at vf'


def load(path: str) -> list:
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def _stats(x) -> dict:
    x = np.asarray([v for v in x if v is not None], float)
    if not len(x):
        return {'n': 0}
    return {'n': int(len(x)), 'median': float(np.median(x)), 'p95': float(np.percentile(x, 95)),
            'max': float(x.max())}


def summarize(recs: list, late_from: int) -> dict:
    pos = campaign.throw_order(recs)
    reasons = {}
    for r in recs:
        if not r['success']:
            k = r.get('failure_reason') or r.get('phase') or '?'
            reasons[k] = reasons.get(k, 0) + 1
    plans = [r.get('plan') or {} for r in recs]
    retried = [r for r, p in zip(recs, plans) if RETRY_MARK in str(p.get('attempt') or '')]
    late = [r for r in recs if pos[r['index']] >= late_from]
    return {'throws': len(recs), 'successes': sum(bool(r['success']) for r in recs),
            'late_throws': len(late), 'late_successes': sum(bool(r['success']) for r in late),
            'failure_reasons': dict(sorted(reasons.items())),
            'planned_by_retry': len(retried),
            'planned_by_retry_landed': sum(bool(r['success']) for r in retried),
            'plan_solve_time_s': _stats(p.get('solve_time') for p in plans),
            'retry_release_solve_time_s': _stats((r.get('plan') or {}).get('release_solve_time') for r in retried),
            'landing_error_success_mm': _stats(1e3 * (r.get('outcome') or {}).get('landing_error', np.nan)
                                               for r in recs if r['success'])}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('records', nargs='+')
    ap.add_argument('--names', nargs='+')
    ap.add_argument('--late-from', type=int, default=5)
    ap.add_argument('--out', default='')
    a = ap.parse_args(argv)
    names = a.names or [os.path.basename(os.path.dirname(os.path.abspath(p))) for p in a.records]
    if len(names) != len(a.records):
        ap.error('--names: one per records file')
    runs = [load(p) for p in a.records]
    common = set.intersection(*({r['index'] for r in rs} for rs in runs))
    runs = [sorted((r for r in rs if r['index'] in common), key=lambda r: r['index']) for rs in runs]
    out = {'files': a.records, 'names': names, 'late_from_position': a.late_from, 'throws_compared': len(common),
           'runs': {n: summarize(rs, a.late_from) for n, rs in zip(names, runs)}}
    print(f"{'run':<14} {'throws':>6} {'success':>8} {'late':>8} {'not planned':>12} {'fell':>5} "
          f"{'by retry (landed)':>18} {'plan s med/p95/max':>20}")
    for n in names:
        s = out['runs'][n]
        t = s['plan_solve_time_s']
        times = f"{t['median']:.1f}/{t['p95']:.1f}/{t['max']:.1f}" if t['n'] else '-'
        print(f"{n:<14} {s['throws']:>6} {s['successes']:>8} {s['late_successes']:>4}/{s['late_throws']:<3} "
              f"{s['failure_reasons'].get('plan_throw failed', 0):>12} {s['failure_reasons'].get('fell_over', 0):>5} "
              f"{s['planned_by_retry']:>11} ({s['planned_by_retry_landed']}) {times:>20}")
    diff = []
    for rows in zip(*runs):
        outcomes = [('S' if r['success'] else (r.get('failure_reason') or r.get('phase') or '?')) for r in rows]
        if len(set(outcomes)) > 1:
            diff.append({'index': rows[0]['index'], 'world': (rows[0].get('world') or {}).get('seed'),
                         'outcomes': dict(zip(names, outcomes)),
                         'attempts': dict(zip(names, [(r.get('plan') or {}).get('attempt') for r in rows]))})
    out['differing_throws'] = diff
    print(f'{len(diff)} throws differ:')
    for d in diff:
        print(f"  {d['index']:>4} world {d['world']}: " + ', '.join(f'{n} {o}' for n, o in d['outcomes'].items()))
    if a.out:
        with open(a.out, 'w') as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
