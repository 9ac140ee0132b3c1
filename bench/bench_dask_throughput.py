#!/usr/bin/env python3
"""Campaign throughput of the two engines on this machine, side by side:
the same throws through bench/evaluate.py with --engine pool and with
--engine dask (a local cluster on 127.0.0.1), each run a fresh command
(start-up of the pool / cluster included, as a user runs it). The runs go
pool, dask, dask, pool (--n/2 throws each; the second pair with the next
seed), so a load that drifts over the measurement hits both engines alike.

    python bench/bench_dask_throughput.py --n 16 --workers 2

Prints a table and writes bench/results/dask_throughput.json: wall time of
the commands, throws per minute, median and p95 wall time of one throw, the
worker CPU time of one throw (what a throw costs whatever else the machine
runs), success counts, how many throws agree between the engines on the
fields the seeds and the physics decide (success, failure reason, phase,
target, placement) and how many had the same commanded swing (plan_digest;
the swing NLP's CPU-time cap lets a loaded machine plan a throw differently).
The machine's load average is recorded with each run.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
import _paths  # noqa: E402,F401

from bottleflip_executive import campaign  # noqa: E402

STABLE = ('success', 'failure_reason', 'phase', 'target', 'placement')


def run_engine(engine, n, seed, workers, out):
    cmd = [sys.executable, os.path.join(ROOT, 'bench', 'evaluate.py'), '--engine', engine, '--n', str(n),
           '--workers', str(workers), '--seed', str(seed), '--out', out]
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f'{engine}: evaluate.py failed\n{r.stdout}\n{r.stderr}')
    recs = campaign.read_records(os.path.join(out, 'records.jsonl'))
    return recs, {'engine': engine, 'seed': seed, 'throws': len(recs), 'wall_time_s': wall,
                  'loadavg_1min_start': load0, 'loadavg_1min_end': os.getloadavg()[0],
                  'command': f'python bench/evaluate.py --engine {engine} --n {n} --workers {workers} --seed {seed}'}


def engine_row(engine, runs, recs):
    per = np.array([x['wall_time_s'] for x in recs])
    cpu = [x['cpu_time_s'] for x in recs if x.get('cpu_time_s') is not None]
    plan = [x['plan']['solve_time'] for x in recs if (x.get('plan') or {}).get('solve_time') is not None]
    wall = sum(r['wall_time_s'] for r in runs)
    return {'engine': engine, 'throws': len(recs), 'successes': sum(bool(x['success']) for x in recs),
            'wall_time_s': wall, 'throws_per_min': 60.0 * len(recs) / wall,
            'throw_wall_median_s': float(np.median(per)), 'throw_wall_p95_s': float(np.percentile(per, 95)),
            'throw_cpu_median_s': float(np.median(cpu)) if cpu else None,
            'plan_time_median_s': float(np.median(plan)) if plan else None,
            'loadavg_1min_mean': float(np.mean([r['loadavg_1min_start'] for r in runs] +
                                               [r['loadavg_1min_end'] for r in runs])),
            'runs': runs}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--n', type=int, default=16, help='throws per engine (even: two runs of n/2)')
    ap.add_argument('--workers', type=int, default=2)
    ap.add_argument('--seed', type=int, default=3)
    ap.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'dask_throughput.json'))
    args = ap.parse_args(argv)
    if args.n < 2 or args.n % 2:
        ap.error('--n must be even and >= 2')
    tmp = tempfile.mkdtemp(prefix='bottleflip-throughput-')
    runs = {'pool': [], 'dask': []}
    recs = {'pool': {}, 'dask': {}}
    for k, (engine, seed) in enumerate([('pool', args.seed), ('dask', args.seed), ('dask', args.seed + 1),
                                        ('pool', args.seed + 1)]):
        rr, run = run_engine(engine, args.n // 2, seed, args.workers, os.path.join(tmp, f'{k}-{engine}'))
        runs[engine].append(run)
        recs[engine].update({(seed, x['index']): x for x in rr})
        print(f'{engine} seed {seed}: {run["throws"]} throws in {run["wall_time_s"]:.1f} s '
              f'(load {run["loadavg_1min_start"]:.1f})', file=sys.stderr)
    rows = [engine_row(e, runs[e], list(recs[e].values())) for e in ('pool', 'dask')]
    pairs = [(recs['pool'][k], recs['dask'][k]) for k in recs['pool']]
    agree = sum(all(p.get(f) == d.get(f) for f in STABLE) for p, d in pairs)
    same_plan = sum(p.get('plan_digest') is not None and p.get('plan_digest') == d.get('plan_digest')
                    for p, d in pairs)
    same_plan_agree = sum(p.get('plan_digest') is not None and p.get('plan_digest') == d.get('plan_digest') and
                          p.get('outcome') == d.get('outcome') for p, d in pairs)
    result = {'n_per_engine': args.n, 'workers': args.workers, 'seeds': [args.seed, args.seed + 1],
              'cpu_count': os.cpu_count(), 'date': time.strftime('%Y-%m-%d %H:%M:%S %Z'), 'engines': rows,
              'agreeing_throws': agree, 'agreement_fields': list(STABLE), 'same_plan_throws': same_plan,
              'same_plan_same_outcome_throws': same_plan_agree,
              'dask_over_pool_throughput': rows[1]['throws_per_min'] / rows[0]['throws_per_min'],
              'command': 'python bench/bench_dask_throughput.py ' + ' '.join(argv if argv is not None else sys.argv[1:])}
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, 'w') as f:
        json.dump(result, f, indent=2)
    cols = [('engine', 'engine', '{}'), ('throws', 'throws', '{}'), ('successes', 'ok', '{}'),
            ('wall_time_s', 'wall s', '{:.1f}'), ('throws_per_min', 'throws/min', '{:.2f}'),
            ('throw_wall_median_s', 'throw med s', '{:.1f}'), ('throw_wall_p95_s', 'throw p95 s', '{:.1f}'),
            ('throw_cpu_median_s', 'cpu/throw s', '{:.2f}'), ('plan_time_median_s', 'plan med s', '{:.1f}'),
            ('loadavg_1min_mean', 'load', '{:.1f}')]
    print('  '.join(f'{h:>11}' for _, h, _ in cols))
    for r in rows:
        print('  '.join(f'{fmt.format(r[k]) if r[k] is not None else "-":>11}' for k, _, fmt in cols))
    print(f'dask/pool throughput: {result["dask_over_pool_throughput"]:.2f}; throws agreeing on '
          f'{"/".join(STABLE)}: {agree}/{len(pairs)}; same commanded swing: {same_plan}/{len(pairs)} '
          f'(of which same outcome: {same_plan_agree})')
    print('wrote', args.out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
