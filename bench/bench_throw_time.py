#!/usr/bin/env python3
"""Where a whole /throw's wall time goes, through ROS, per stack variant.

    python bench/bench_throw_time.py --n 5 --rounds 2 \\
        --variant old=sim:clock_rate_hz:=250.0,env:BOTTLEFLIP_VENV=/path/to/old/venv --variant packaged

Each variant is the stack of scripts/start_all.sh (tests/supervised_stack.py,
a private ROS domain) with its node parameters (`--param NODE:NAME:=VALUE` of
start_all.sh) and environment (`env:VAR=value`, e.g. another venv); a variant
with neither is the packaged stack. Per round
and variant, in turn (the variants alternate, so a change of machine load
falls on all of them): start the stack, measure each node's CPU while the
stack is idle (10 s, /proc/PID/stat: CPU seconds per wall second, 100 % =
one core), then N throws on the default scenario (reset, bottle at its
nominal place, seed = throw index), each answer's phase durations and wall
time; stop the stack. Prints a table (medians per variant) and writes
bench/results/throw_time.json.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, 'tests'))
from supervised_stack import SupervisedStack  # noqa: E402

PHASES = ('check_target', 'reset', 'observe', 'perceive', 'plan_grasp', 'grasp', 'plan_throw', 'swing')


def _cpu_s(pid: int) -> float:
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')   # utime + stime


def idle_cpu(pids: dict, seconds: float) -> dict:
    """name -> CPU fraction (1.0 = one core) over `seconds` of wall time."""
    t0 = {n: _cpu_s(p) for n, p in pids.items()}
    w0 = time.monotonic()
    time.sleep(seconds)
    dt = time.monotonic() - w0
    return {n: (_cpu_s(p) - t0[n]) / dt for n, p in pids.items()}


def parse_variant(text: str):
    """'NAME=node:param:=v,env:VAR=value,...' or 'NAME' -> (NAME, [start_all args], {env})."""
    name, _, params = text.partition('=')
    args, env = [], {}
    for p in filter(None, params.split(',')):
        if p.startswith('env:'):
            var, _, value = p[4:].partition('=')
            env[var] = value
        else:
            args += ['--param', p]
    return name, args, env


def run_variant(name: str, args: list, env: dict, n: int, idle_s: float, log_root: str) -> dict:
    log_dir = tempfile.mkdtemp(prefix=f'{name}_', dir=log_root)
    stack = SupervisedStack(log_dir, extra_args=args, extra_env=env)
    out = {'variant': name, 'args': args, 'env': env, 'throws': []}
    try:
        t0 = time.monotonic()
        stack.wait_ready(timeout=600)
        out['startup_s'] = time.monotonic() - t0
        time.sleep(3.0)                      # start-up chatter settles
        out['idle_cpu'] = idle_cpu(stack.pids(), idle_s)
        for i in range(n):
            res = stack.throw(seed=i, timeout=600)
            r = res.response
            out['throws'].append({'seed': i, 'success': bool(r.success), 'phase': r.phase, 'message': r.message,
                                  'wall_s': res.wall_s, 'total_time_s': r.total_time,
                                  'phases_s': dict(zip(r.phase_names, r.phase_durations))})
            print(f'  [{name}] throw {i}: {"ok  " if r.success else "FAIL"} {res.wall_s:5.1f} s  ' +
                  ' '.join(f'{k} {v:.2f}' for k, v in zip(r.phase_names, r.phase_durations)), flush=True)
    finally:
        stack.close()
    return out


def summarise(runs: list) -> dict:
    by = {}
    for r in runs:
        s = by.setdefault(r['variant'], {'throws': [], 'idle_cpu': [], 'args': r['args'] + [
            f'env:{k}={v}' for k, v in r.get('env', {}).items()]})
        s['throws'] += r['throws']
        s['idle_cpu'].append(r['idle_cpu'])
    table = {}
    for name, s in by.items():
        th = s['throws']
        med = lambda xs: statistics.median(xs) if xs else float('nan')  # noqa: E731
        nodes = sorted(s['idle_cpu'][0])
        table[name] = {
            'args': s['args'], 'throws': len(th), 'successes': sum(t['success'] for t in th),
            'wall_s': {'median': med([t['wall_s'] for t in th]), 'min': min(t['wall_s'] for t in th),
                       'max': max(t['wall_s'] for t in th)},
            'phase_median_s': {p: med([t['phases_s'].get(p, 0.0) for t in th]) for p in PHASES},
            'idle_cpu_median': {nd: med([c[nd] for c in s['idle_cpu']]) for nd in nodes},
            'idle_cpu_total_median': med([sum(c.values()) for c in s['idle_cpu']]),
        }
    return table


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--variant', action='append', default=[],
                    help="NAME or NAME=node:param:=value,...,env:VAR=value (start_all.sh --param; an environment "
                         "variable of the stack, e.g. env:BOTTLEFLIP_VENV=/other/venv); default: 'packaged'")
    ap.add_argument('--n', type=int, default=5, help='throws per variant and round')
    ap.add_argument('--rounds', type=int, default=1, help='rounds (the variants alternate in each)')
    ap.add_argument('--idle-s', type=float, default=10.0, help='idle CPU measurement per stack, s')
    ap.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'throw_time.json'))
    a = ap.parse_args(argv)
    variants = [parse_variant(v) for v in (a.variant or ['packaged'])]
    log_root = tempfile.mkdtemp(prefix='bottleflip_throw_time_')
    runs = []
    for rnd in range(a.rounds):
        order = variants if rnd % 2 == 0 else variants[::-1]
        for name, args, env in order:
            print(f'round {rnd + 1}/{a.rounds}: {name} {" ".join(args)} {env or ""}', flush=True)
            runs.append(run_variant(name, args, env, a.n, a.idle_s, log_root))
    table = summarise(runs)
    print()
    print(f'{"variant":<14}{"ok":>7}{"wall s":>8}' + ''.join(f'{p[:10]:>11}' for p in PHASES) + f'{"idle CPU":>10}')
    for name, t in table.items():
        print(f'{name:<14}{t["successes"]:>3}/{t["throws"]:<3}{t["wall_s"]["median"]:>8.2f}' +
              ''.join(f'{t["phase_median_s"][p]:>11.2f}' for p in PHASES) + f'{t["idle_cpu_total_median"]:>9.2f}')
    print('idle CPU per node (1.0 = one core), median over rounds:')
    for name, t in table.items():
        print(f'  {name:<12}' + '  '.join(f'{nd} {v:.2f}' for nd, v in t['idle_cpu_median'].items()))
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, 'w') as f:
        json.dump({'summary': table, 'runs': runs, 'logs': log_root,
                   'command': 'python bench/bench_throw_time.py ' + ' '.join(argv if argv is not None else sys.argv[1:]),
                   'started_utc': time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}, f, indent=1)
    print('wrote', os.path.relpath(a.out, ROOT))
    return 0


if __name__ == '__main__':
    sys.exit(main())
