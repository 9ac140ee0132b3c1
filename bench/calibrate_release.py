#!/usr/bin/env python3
"""Calibrate the release residual (bottleflip_planner/release/residual.py).

    python bench/calibrate_release.py --n 40 --seed 7            # run throws, fit, print
    python bench/calibrate_release.py --records DIR [DIR ...]    # fit existing campaign records

Runs whole in-process throws (bench/evaluate.py) with the scenario's current
residual, measures what still differs between the planned free flight and
the bottle's actual flight after it left the pads (COM velocity along the
throw and up, pitch rate about the flip axis, at the planned release
instant), and proposes residual = current + mean remaining. Prints a table,
the YAML lines for `release_residual` in
ros_ws/src/bottleflip_planner/config/planner.yaml, and writes JSON
(default bench/results/release_residual.json). Run it again with the new
values until the remaining mean is within its standard error.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
import _paths  # noqa: E402,F401  (workspace packages on sys.path)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from bottleflip_planner.planner_config import default_planner_config, packaged_config_path  # noqa: E402
from bottleflip_planner.release import residual as RR  # noqa: E402
from bottleflip_core.scenario import load_scenario  # noqa: E402

# Throws whose tracking went wrong (not the release) are left out of the fit.
MAX_TRACKING_ERROR_RAD = 0.02


def load_records(dirs) -> list:
    """The records of campaign directories (their records.jsonl) or of .jsonl files."""
    out = []
    for d in dirs:
        path = d if d.endswith('.jsonl') else os.path.join(d, 'records.jsonl')
        if not os.path.exists(path):
            raise SystemExit(f'calibrate_release: no records.jsonl in {d}')
        with open(path) as f:
            out.extend(json.loads(line) for line in f if line.strip())
    return out


def samples(records, g_m_s2=9.81, max_tracking_error_rad=MAX_TRACKING_ERROR_RAD) -> list:
    rows = []
    for r in records:
        if not r.get('release_planned') or not r.get('release_actual'):
            continue
        if (r.get('max_tracking_error_rad') or 0.0) > max_tracking_error_rad:
            continue
        dt = (r.get('release_error') or {}).get('dt_s') or 0.0
        rows.append(RR.measure(r['release_planned'], r['release_actual'], dt, g_m_s2))
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--records', nargs='+',
                    help='fit these campaign directories (or records .jsonl files) instead of running throws')
    ap.add_argument('--max-tracking-error-rad', type=float, default=MAX_TRACKING_ERROR_RAD,
                    help='leave out throws whose arm tracked worse than this (rad; randomised worlds, whose joint '
                         'friction and actuation delay track worse, need more: 0.2 keeps 186 of 200 at seed 43)')
    ap.add_argument('--n', type=int, default=40)
    ap.add_argument('--seed', type=int, default=7)
    ap.add_argument('--workers', type=int, default=2)
    ap.add_argument('--scenario', default='', help='scenario YAML (merged over the default)')
    ap.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'release_residual.json'))
    args = ap.parse_args(argv)
    sc = load_scenario(args.scenario or None)
    current = default_planner_config().release_residual
    if args.records:
        dirs = args.records
    else:
        if args.n < 3:
            ap.error('--n must be >= 3')
        import evaluate
        d = os.path.join('/tmp', time.strftime('bottleflip-calibrate-%Y%m%d-%H%M%S'))
        ev = ['--n', str(args.n), '--seed', str(args.seed), '--workers', str(args.workers), '--out', d]
        if args.scenario:
            ev += ['--scenario', args.scenario]
        evaluate.main(ev)
        dirs = [d]
    records = load_records(dirs)
    used = {json.dumps(r['release_planned'].get('release_residual'), sort_keys=True)
            for r in records if r.get('release_planned') and r['release_planned'].get('release_residual')}
    if len(used) > 1:
        raise SystemExit(f'calibrate_release: the records used {len(used)} different residuals; fit one set at a time')
    if used:
        current = RR.ReleaseResidual(**json.loads(used.pop()))
    elif args.records:
        current = RR.ReleaseResidual()   # records from before the residual existed: planned with none
        print('calibrate_release: the records carry no release_residual: taken as planned with zero')
    fit = RR.fit(samples(records, sc.sim.gravity_m_s2, args.max_tracking_error_rad))
    proposed = {k: getattr(current, k) + fit[k]['mean'] for k in RR.FIELDS}
    print(f'\nrelease residual over {fit["n"]} throws (remaining = actual flight - planned flight)')
    print(f'{"component":<16} {"current":>9} {"remaining":>10} {"sd":>8} {"sem":>8} {"proposed":>9}')
    for k in RR.FIELDS:
        print(f'{k:<16} {getattr(current, k):>9.4f} {fit[k]["mean"]:>10.4f} {fit[k]["sd"]:>8.4f} '
              f'{fit[k]["sem"]:>8.4f} {proposed[k]:>9.4f}')
    success = [bool(r.get('success')) for r in records]
    print(f'success in these throws: {sum(success)}/{len(success)}')
    print(f'\n{packaged_config_path()}:\nrelease_residual:')
    for k in RR.FIELDS:
        print(f'  {k}: {proposed[k]:.3f}')
    result = {'command': ' '.join(['python', 'bench/calibrate_release.py'] + (argv or sys.argv[1:])),
              'records': dirs, 'current': {k: getattr(current, k) for k in RR.FIELDS},
              'remaining': fit, 'proposed': proposed,
              'success_rate': sum(success) / max(1, len(success)), 'throws': len(success)}
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, 'w') as f:
        json.dump(result, f, indent=2)
    print(f'\nwritten: {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
