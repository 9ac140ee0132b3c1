#!/usr/bin/env python3
"""Execute a campaign's saved plans again in other simulated worlds, side by side.

    nice -n 10 python bench/replay_plans.py RUN_DIR [--scenarios A.yaml B.yaml ...]
                                            [--index I ...] [--out replay.json]

RUN_DIR is an `evaluate.py --save-plans failed|all` directory (in-process,
nominal world). Every saved plan (or the --index ones) is executed exactly as
the campaign commanded it (same seed, target and bottle placement, no new
plan: bottleflip_executive.inprocess_backend's planner is bypassed) in each
scenario ('-' = the packaged default), so the only difference between the
columns is the simulated world. Prints per throw and scenario the outcome,
the held bottle's pitch-rate error at the open command (|w| there minus the
planned release |w|, rad/s), the slip since the grasp and the separation
after the command; then successes per scenario. Writes JSON.
"""
from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

import _paths  # noqa: F401  (workspace packages on sys.path)

from bottleflip_executive import campaign_engines as ce  # noqa: E402


def _num(x) -> float:
    """x as a float; NaN for a quantity the throw did not reach (None)."""
    return float('nan') if x is None else float(x)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('run')
    ap.add_argument('--scenarios', nargs='+', default=['-'])
    ap.add_argument('--index', type=int, nargs='*', default=None)
    ap.add_argument('--out', default='')
    a = ap.parse_args()
    with open(os.path.join(a.run, 'records.jsonl')) as f:
        recs = {r['index']: r for r in (json.loads(line) for line in f if line.strip())}
    with open(os.path.join(a.run, 'summary.json')) as f:
        seed0 = int(json.load(f)['seed'])
    plan_dir = os.path.join(a.run, 'plans')
    idx = a.index if a.index else sorted(i for i in recs if os.path.exists(ce.plan_path(plan_dir, i)))
    if not idx:
        raise SystemExit(f'{plan_dir}: no saved plans (run evaluate.py with --save-plans)')
    setups = {s: ce.make_setup(scenario_path='' if s == '-' else s) for s in a.scenarios}
    rows = []
    for i in idx:
        r = recs[i]
        plan = ce.load_plan(ce.plan_path(plan_dir, i))
        row = {'index': i, 'target': r['target'], 'campaign': r['failure_reason'] or 'ok', 'runs': {}}
        for s, setup in setups.items():
            out = ce.run_saved_plan(ce.ThrowTask(i, seed0 * 100003 + i, tuple(r['target'])), setup, plan)
            cmd, pl = out.get('release_command_state'), out.get('release_planned')
            dw = (float(np.linalg.norm(cmd['w_WB']) - np.linalg.norm(pl['w_WB']))
                  if cmd and pl else float('nan'))
            sep = _num((out.get('release_error') or {}).get('dt_s'))
            row['runs'][s] = {'outcome': out['failure_reason'] or 'ok', 'command_pitch_rate_error_rad_s': dw,
                              'slip_mm': 1e3 * _num(out.get('slip_translation_m')),
                              'separation_ms': 1e3 * sep, 'message': out.get('message', '')}
            print(f'throw {i:3d} {os.path.basename(s):24s} {row["runs"][s]["outcome"]:16s} dw {dw:+.2f} rad/s  '
                  f'slip {row["runs"][s]["slip_mm"]:.1f} mm  separation {1e3 * sep:.0f} ms  '
                  f'(campaign: {row["campaign"]})', flush=True)
        rows.append(row)
    totals = {s: sum(1 for row in rows if row['runs'][s]['outcome'] == 'ok') for s in a.scenarios}
    print('successes: ' + ', '.join(f'{os.path.basename(s)} {n}/{len(rows)}' for s, n in totals.items()))
    if a.out:
        with open(a.out, 'w') as f:
            json.dump({'command': ' '.join(sys.argv), 'run': a.run, 'successes': totals, 'throws': rows}, f, indent=1)
        print('written:', a.out)


if __name__ == '__main__':
    main()
