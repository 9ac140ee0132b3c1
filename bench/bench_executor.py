"""CPU cost of the nodes' executor: rclpy's MultiThreadedExecutor against
bottleflip_core.ros_executor.SteadyMultiThreadedExecutor, side by side in one
run (alternating, same load), on tests/nodes/executor_probe.py: one node
publishing and receiving --rate messages/s (350 = /clock 250 Hz + /joint_states
100 Hz, what the executive receives) with one callback blocking 1.5 s.
Prints a table and writes bench/results/executor.json.

    python bench/bench_executor.py [--rate 350] [--seconds 8] [--trials 3]
"""
import argparse
import json
import os
import statistics
import subprocess
import sys

import _paths  # noqa: F401

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PROBE = os.path.join(ROOT, 'tests', 'nodes', 'executor_probe.py')


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--rate', type=float, default=350.0)
    ap.add_argument('--seconds', type=float, default=8.0)
    ap.add_argument('--trials', type=int, default=3)
    ap.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'executor.json'))
    a = ap.parse_args()
    env = dict(os.environ, FASTDDS_BUILTIN_TRANSPORTS='SHM', ROS_DOMAIN_ID=str(200 + os.getpid() % 30))
    runs = []
    for t in range(a.trials):
        for kind in ('stock', 'steady'):
            r = subprocess.run([sys.executable, PROBE, kind, '--rate', str(a.rate), '--seconds', str(a.seconds),
                                '--block', '1.5'], env=env, capture_output=True, text=True, timeout=120)
            out = json.loads(r.stdout.strip().splitlines()[-1])
            out['trial'] = t
            runs.append(out)
            print(f'  trial {t} {kind:6s}: cpu {100 * out["cpu_fraction"]:5.1f} %  delivered '
                  f'{out["received"]}/{int(a.rate * a.seconds)}', flush=True)
    summary = {}
    for kind in ('stock', 'steady'):
        rs = [r for r in runs if r['kind'] == kind]
        summary[kind] = {'cpu_percent_median': round(100 * statistics.median(r['cpu_fraction'] for r in rs), 1),
                         'delivered_fraction_median': round(statistics.median(
                             r['received'] / (a.rate * a.seconds) for r in rs), 3)}
    print(f'\n{"executor":10s} {"CPU % (median)":>15s} {"delivered (median)":>19s}')
    for kind, s in summary.items():
        print(f'{kind:10s} {s["cpu_percent_median"]:15.1f} {s["delivered_fraction_median"]:19.3f}')
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, 'w') as f:
        json.dump({'rate_hz': a.rate, 'seconds': a.seconds, 'trials': a.trials, 'summary': summary, 'runs': runs},
                  f, indent=1)
    print(f'wrote {a.out}')


if __name__ == '__main__':
    main()
