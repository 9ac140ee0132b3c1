#!/usr/bin/env python3
"""Two or more `evaluate.py --out` runs on the same seed side by side.

    python bench/compare_runs.py RUN_A RUN_B [...] [--names A B ...] [--out compare.json]

Prints, per run: throws, successes, failure reasons, landing error
(median / p95 of the landed throws), release velocity and pitch-rate errors
(median / p95), the held bottle's pitch-rate error at the open command
(|w| at the command minus the plan's, median |.| / p95 |.|) and how many
throws separated from the pads more than 20 ms after the command; then the
throws whose outcome differs between the runs (same index = same target and
bottle placement, since the runs share --seed). Writes the table as JSON.
Plans differ between runs of a loaded machine (the swing NLP's CPU-time cap),
so a per-throw difference is not always the change under test.
"""
from __future__ import annotations

import argparse
import json
import os

import numpy as np

LATE_SEPARATION_S = 0.020


def load(run: str) -> list:
    with open(os.path.join(run, 'records.jsonl')) as f:
        return [json.loads(line) for line in f if line.strip()]


def pct(x, q):
    x = [v for v in x if v is not None and np.isfinite(v)]
    return float(np.percentile(x, q)) if x else float('nan')


def row(recs: list) -> dict:
    landed = [r for r in recs if r.get('outcome') is not None]
    ok = [r for r in recs if r['success']]
    reasons = {}
    for r in recs:
        if not r['success']:
            reasons[r['failure_reason']] = reasons.get(r['failure_reason'], 0) + 1
    dw = [abs(np.linalg.norm(r['release_command_state']['w_WB']) - np.linalg.norm(r['release_planned']['w_WB']))
          for r in landed if r.get('release_command_state') and r.get('release_planned')]
    sep = [r['release_error']['dt_s'] for r in landed if r.get('release_error')]
    return {'throws': len(recs), 'successes': len(ok), 'failure_reasons': reasons,
            'landing_error_success_mm': [1e3 * pct([r['outcome']['landing_error'] for r in ok], q) for q in (50, 95)],
            'release_velocity_error_m_s': [pct([r['release_error']['velocity_m_s'] for r in landed
                                                if r.get('release_error')], q) for q in (50, 95)],
            'release_omega_error_rad_s': [pct([r['release_error']['omega_rad_s'] for r in landed
                                               if r.get('release_error')], q) for q in (50, 95)],
            'command_pitch_rate_error_rad_s': [pct(dw, q) for q in (50, 95)],
            'late_separations': int(sum(1 for s in sep if s > LATE_SEPARATION_S))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('runs', nargs='+')
    ap.add_argument('--names', nargs='*', default=None)
    ap.add_argument('--out', default='')
    a = ap.parse_args()
    names = a.names or [os.path.basename(os.path.normpath(r)) for r in a.runs]
    if len(names) != len(a.runs):
        raise SystemExit('--names: one per run')
    data = [load(r) for r in a.runs]
    rows = {n: row(d) for n, d in zip(names, data)}
    print(f'{"run":28s} {"ok":>7s} {"landing mm p50/p95":>19s} {"v err p50/p95":>14s} {"w err p50/p95":>14s} '
          f'{"cmd dw p50/p95":>15s} {"late":>5s}  failures')
    for n, r in rows.items():
        print(f'{n:28s} {r["successes"]:3d}/{r["throws"]:<3d} {r["landing_error_success_mm"][0]:8.1f} /{r["landing_error_success_mm"][1]:6.1f} '
              f'{r["release_velocity_error_m_s"][0]:6.3f}/{r["release_velocity_error_m_s"][1]:6.3f} '
              f'{r["release_omega_error_rad_s"][0]:6.3f}/{r["release_omega_error_rad_s"][1]:6.3f} '
              f'{r["command_pitch_rate_error_rad_s"][0]:6.3f}/{r["command_pitch_rate_error_rad_s"][1]:6.3f} '
              f'{r["late_separations"]:5d}  {r["failure_reasons"]}')
    by_index = [{r['index']: r for r in d} for d in data]
    diffs = []
    for i in sorted(set().union(*by_index)):
        outs = [(bi[i]['failure_reason'] or 'ok') if i in bi else '-' for bi in by_index]
        if len(set(outs)) > 1:
            diffs.append({'index': i, 'outcomes': dict(zip(names, outs))})
            print(f'  throw {i:3d}: ' + ', '.join(f'{n} {o}' for n, o in zip(names, outs)))
    if a.out:
        with open(a.out, 'w') as f:
            json.dump({'runs': dict(zip(names, a.runs)), 'table': rows, 'differing_throws': diffs}, f, indent=1)
        print('written:', a.out)


if __name__ == '__main__':
    main()
