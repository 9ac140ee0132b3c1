#!/usr/bin/env python3
"""Sensitivity of whole-throw success to each randomised-world quantity alone.

    python bench/sensitivity.py --worlds 4 --throws-per-world 5 --seed 21 --out bench/results/randomized/sensitivity

For every quantity of bottleflip_sim/world_randomizer.py (or --quantities),
runs `bench/evaluate.py --randomize-world --randomize-only QUANTITY` on the
same worlds (seeds) and throws, so each row differs from the nominal only in
that one quantity (the other draws stay nominal), plus a row with every
quantity at once and, with --nominal, the nominal world on the same throws.
Prints a table and writes sensitivity.json and sensitivity.md under --out
(each campaign's records in a subdirectory).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import _paths  # noqa: F401  (workspace packages on sys.path)

import evaluate
from bottleflip_sim.world_randomizer import QUANTITIES


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--worlds', type=int, default=4)
    ap.add_argument('--throws-per-world', type=int, default=5)
    ap.add_argument('--seed', type=int, default=21)
    ap.add_argument('--quantities', nargs='+', default=list(QUANTITIES), choices=QUANTITIES)
    ap.add_argument('--fill-range', type=float, nargs=2, default=[0.3, 0.7])
    ap.add_argument('--all', action='store_true', help='also a row with every quantity at once')
    ap.add_argument('--nominal', action='store_true', help='also the nominal world on the same throws')
    ap.add_argument('--workers', type=int, default=1)
    ap.add_argument('--out', required=True)
    args = ap.parse_args(argv)
    n = args.worlds * args.throws_per_world
    common = ['--n', str(n), '--workers', str(args.workers), '--seed', str(args.seed)]
    rand = ['--randomize-world', '--throws-per-world', str(args.throws_per_world),
            '--fill-range', *(str(v) for v in args.fill_range)]
    rows = []
    runs = [(q, rand + ['--randomize-only', q]) for q in args.quantities]
    if args.all:
        runs.append(('all at once', rand))
    if args.nominal:
        runs.insert(0, ('nominal', []))
    t0 = time.time()
    for name, extra in runs:
        out = os.path.join(args.out, name.replace(' ', '_'))
        sys.stderr.write(f'--- {name}\n')
        evaluate.main(common + extra + ['--out', out])
        with open(os.path.join(out, 'summary.json')) as f:
            s = json.load(f)
        rows.append({'quantity': name, 'throws': s['throws'], 'successes': s['successes'],
                     'success_rate': s['success_rate'], 'failure_reasons': s['failure_reasons'],
                     'worlds': s.get('per_world', []), 'out': os.path.relpath(out, args.out)})
    result = {'command': ' '.join(['python', 'bench/sensitivity.py'] + (argv or sys.argv[1:])),
              'seed': args.seed, 'worlds': args.worlds, 'throws_per_world': args.throws_per_world,
              'wall_time_s': time.time() - t0, 'rows': rows}
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, 'sensitivity.json'), 'w') as f:
        json.dump(result, f, indent=2)
    lines = ['| quantity alone | success | failure reasons |', '|---|---|---|']
    for r in rows:
        lines.append(f"| {r['quantity']} | {r['successes']}/{r['throws']} ({100 * r['success_rate']:.0f} %) | "
                     f"{json.dumps(r['failure_reasons'])} |")
    table = '\n'.join(lines)
    with open(os.path.join(args.out, 'sensitivity.md'), 'w') as f:
        f.write(f"# Sensitivity to each randomised quantity alone\n\n`{result['command']}`\n\n"
                f"{args.worlds} worlds x {args.throws_per_world} throws per row, same seeds in every row.\n\n"
                f"{table}\n")
    print(table)
    return 0


if __name__ == '__main__':
    sys.exit(main())
