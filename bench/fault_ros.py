#!/usr/bin/env python3
"""Fault runs: each node killed mid-throw under scripts/start_all.sh.

    python bench/fault_ros.py                 # sim, perception, planner; writes bench/results/fault_ros.json

One stack on a private ROS domain (tests/supervised_stack.py). For each node:
a /throw, the node SIGKILLed by PID when /executive/phase reaches the phase
that waits on it (sim: grasp, perception: reset (the throw then waits in
perceive), planner: plan_throw); the answer's time after the kill (bound 5 s),
its phase and message; start_all.sh's restart line and the time until the
node is ready again; then a normal throw, which must succeed. Exit 0 when
every kill was answered within 5 s naming the node, every node came back and
every following throw succeeded. (tests/test_fault_tolerance.py does the sim
and perception part in the suite.)
"""
from __future__ import annotations

import json
import os
import re
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, 'tests'))
from supervised_stack import SupervisedStack  # noqa: E402

BOUND_S = 5.0
KILLS = (('sim', 'grasp', 'grasp'), ('perception', 'reset', 'perceive'), ('planner', 'plan_throw', 'plan_throw'))


def main():
    log_dir = tempfile.mkdtemp(prefix='bottleflip_fault_')
    stack = SupervisedStack(log_dir, max_restarts=3)
    rows, ok_all = [], True
    try:
        t0 = time.monotonic()
        stack.wait_ready(timeout=600)
        print(f'stack ready in {time.monotonic() - t0:.0f} s (logs {log_dir})', flush=True)
        for i, (node, kill_phase, phase) in enumerate(KILLS):
            res = stack.throw(seed=2 * i, kill=node, at_phase=kill_phase, timeout=600)
            r = res.response
            t_kill = time.monotonic() - res.kill_to_answer_s
            out = stack.wait_output(rf'\[start_all\] {node} ready again', timeout=600, count=1)
            ready_s = time.monotonic() - t_kill
            died = re.search(rf'\[start_all\] {node} \(pid {res.killed_pid}\) died \(([^)]*)\)', out)
            nxt = stack.throw(seed=2 * i + 1, timeout=600).response
            row = {'node': node, 'killed_in': kill_phase, 'answer_after_kill_s': res.kill_to_answer_s,
                   'answer_success': bool(r.success), 'answer_phase': r.phase, 'answer_message': r.message,
                   'named': f'{node} node died during {phase}' in r.message,
                   'restart_logged': died.group(0) if died else '', 'ready_again_after_kill_s': ready_s,
                   'next_throw_success': bool(nxt.success), 'next_throw_message': nxt.message}
            row['ok'] = (not r.success and row['named'] and res.kill_to_answer_s <= BOUND_S and bool(died)
                         and nxt.success)
            ok_all &= row['ok']
            rows.append(row)
            print(f'{node:<11} killed in {kill_phase:<10} answered after {res.kill_to_answer_s:4.2f} s '
                  f'({r.phase}: {r.message[:80]}); ready again {ready_s:5.1f} s after the kill; '
                  f'next throw {"succeeded" if nxt.success else "FAILED: " + nxt.message[:80]}', flush=True)
    finally:
        stack.close()
    out = os.path.join(ROOT, 'bench', 'results', 'fault_ros.json')
    with open(out, 'w') as f:
        json.dump({'bound_s': BOUND_S, 'all_ok': ok_all, 'kills': rows,
                   'date_utc': time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}, f, indent=1)
    print(f'{"all ok" if ok_all else "NOT all ok"}; written {os.path.relpath(out, ROOT)}')
    return 0 if ok_all else 1


if __name__ == '__main__':
    sys.exit(main())
