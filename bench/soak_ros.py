#!/usr/bin/env python3
"""Soak: N whole throws through the ROS stack under scripts/start_all.sh.

    python bench/soak_ros.py --n 100                  # fixed bottle placement (seed i)
    python bench/soak_ros.py --n 100 --randomize      # random placement per throw (seed i)

One stack on a private ROS domain (tests/supervised_stack.py), /throw called N
times in sequence. Reports the success rate, the failures by phase, the wall
time per throw, each node's resident memory (RSS of its PID) after start-up,
after the first throw and at the end, with the growth over the soak (goal
< 10 %), and whether a node died (its PID changed: start_all.sh restarted
it). Prints a table and writes bench/results/soak_ros.json.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, 'tests'))
from supervised_stack import NODES, SupervisedStack  # noqa: E402


def _growth(a: float, b: float) -> float:
    return 100.0 * (b - a) / a if a and math.isfinite(a) and math.isfinite(b) else float('nan')


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--n', type=int, default=100, help='throws (default 100)')
    ap.add_argument('--randomize', action='store_true', help='random bottle placement per throw (seed = index)')
    ap.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'soak_ros.json'))
    ap.add_argument('--log-dir', default='', help='start_all.sh and node logs (default: a temporary directory)')
    a = ap.parse_args(argv)
    log_dir = a.log_dir or tempfile.mkdtemp(prefix='bottleflip_soak_')
    stack = SupervisedStack(log_dir)
    t_start = time.time()
    records = []
    try:
        t0 = time.monotonic()
        stack.wait_ready(timeout=600)
        startup_s = time.monotonic() - t0
        pids0 = stack.pids()
        rss = {'start': stack.rss_mb()}
        print(f'stack ready in {startup_s:.0f} s (logs {log_dir}); RSS MB ' +
              ', '.join(f'{n} {rss["start"][n]:.0f}' for n in NODES), flush=True)
        for i in range(a.n):
            try:
                res = stack.throw(seed=i, randomize=a.randomize, timeout=600)
            except (TimeoutError, RuntimeError) as e:   # not answered: the soak stops here, reported
                print(f'throw {i} not answered: {str(e)[:300]}', flush=True)
                break
            r = res.response
            mem = stack.rss_mb()
            if i == 0:
                rss['after_first'] = mem
            o = r.outcome
            records.append({'i': i, 'seed': i, 'success': bool(r.success), 'phase': r.phase,
                            'message': r.message, 'wall_s': res.wall_s, 'total_time_s': r.total_time,
                            'failure_reason': o.failure_reason, 'landing_error_m': o.landing_error,
                            'phase_durations_s': dict(zip(r.phase_names, r.phase_durations)),
                            'rss_mb': mem})
            ok = sum(x['success'] for x in records)
            print(f'{i + 1:4d}/{a.n}  {"ok  " if r.success else "FAIL"} {res.wall_s:6.1f} s  '
                  f'{ok}/{i + 1} ok  {r.phase}: {r.message[:90]}', flush=True)
        rss['end'] = stack.rss_mb()
        pids1 = stack.pids()
        rss.setdefault('after_first', rss['end'])
    finally:
        restarts = stack.output().count(') died (') if stack.proc else 0
        stack.close()

    n = len(records)
    walls = [x['wall_s'] for x in records]
    ok_walls = [x['wall_s'] for x in records if x['success']]
    fails = {}
    for x in records:
        if not x['success']:
            key = f"{x['phase']}: {x['failure_reason'] or x['message'][:60]}"
            fails[key] = fails.get(key, 0) + 1
    mem = {name: {'start_mb': rss['start'].get(name), 'after_first_mb': rss.get('after_first', {}).get(name),
                  'end_mb': rss['end'].get(name),
                  'growth_pct': _growth(rss['start'].get(name), rss['end'].get(name)),
                  'growth_after_first_pct': _growth(rss.get('after_first', {}).get(name), rss['end'].get(name))}
           for name in NODES}
    summary = {
        'n': n, 'randomize': a.randomize, 'successes': sum(x['success'] for x in records),
        'success_rate': sum(x['success'] for x in records) / n if n else float('nan'),
        'startup_s': startup_s,
        'wall_s': {'mean': statistics.mean(walls), 'median': statistics.median(walls), 'min': min(walls),
                   'max': max(walls), 'mean_successful': statistics.mean(ok_walls) if ok_walls else None},
        'failures': fails, 'memory': mem,
        'node_restarts': restarts, 'pids_unchanged': pids0 == pids1,
        'started_utc': time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime(t_start)),
        'duration_s': time.time() - t_start,
        'command': 'python bench/soak_ros.py ' + ' '.join(argv if argv is not None else sys.argv[1:]),
    }
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, 'w') as f:
        json.dump({'summary': summary, 'throws': records}, f, indent=1, default=float)

    print(f'\nsoak: {summary["successes"]}/{n} throws succeeded ({100 * summary["success_rate"]:.1f} %), '
          f'wall time per throw mean {summary["wall_s"]["mean"]:.1f} s (median {summary["wall_s"]["median"]:.1f}, '
          f'min {summary["wall_s"]["min"]:.1f}, max {summary["wall_s"]["max"]:.1f}); '
          f'node restarts {restarts}, PIDs unchanged {summary["pids_unchanged"]}')
    print(f'{"node":<11}{"RSS start MB":>14}{"after 1st MB":>14}{"end MB":>10}{"growth %":>10}{"since 1st %":>13}')
    for name, m in mem.items():
        print(f'{name:<11}{m["start_mb"]:>14.1f}{m["after_first_mb"] or float("nan"):>14.1f}{m["end_mb"]:>10.1f}'
              f'{m["growth_pct"]:>10.1f}{m["growth_after_first_pct"]:>13.1f}')
    for k, v in sorted(fails.items(), key=lambda kv: -kv[1]):
        print(f'  failed x{v}: {k}')
    print(f'written {os.path.relpath(a.out, ROOT)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
