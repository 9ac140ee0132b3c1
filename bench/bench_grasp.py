#!/usr/bin/env python3
"""Benchmark of the grasp planner: plan time and success over random cap
positions on the start platform (uniform +-5 cm around its centre, random
start configurations near home). Prints a table, writes bench/results/grasp.json.

Run: cd /work/main && source .venv/bin/activate && \
     PYTHONPATH=ros_ws/src/bottleflip_sim:ros_ws/src/bottleflip_planner python bench/bench_grasp.py [N]
"""
import json
import os
import sys
import time

import numpy as np

from bottleflip_planner.grasp import GraspInfeasible, plan_grasp
from bottleflip_planner.ik import fk
from bottleflip_sim import robot_model as rm
from bottleflip_sim.scenario import load_scenario

OFFSET_M = 0.05
HOME_JITTER_RAD = 0.1


def main(n: int = 100, seed: int = 0) -> dict:
    sc = load_scenario()
    model = rm.pinocchio_model(sc)
    rng = np.random.default_rng(seed)
    cap_top = sc.bottle['cap_z_m'] + sc.bottle['cap_length_m'] / 2
    rows = []
    for profile in ('iiwa7', 'iiwa14'):
        scp = sc.with_profile(profile)
        for i in range(n):
            p = scp.p_W_start + np.array([*rng.uniform(-OFFSET_M, OFFSET_M, 2), cap_top])
            q0 = scp.home_q + rng.uniform(-HOME_JITTER_RAD, HOME_JITTER_RAD, 7)
            t0 = time.perf_counter()
            try:
                plan = plan_grasp(scp, p, q0)
                ok, reason = True, ''
            except GraspInfeasible as e:
                plan, ok, reason = None, False, e.reason
            dt = time.perf_counter() - t0
            row = {'profile': profile, 'i': i, 'p_W_cap': p.tolist(), 'success': ok,
                   'plan_time_s': dt, 'reason': reason}
            if ok:
                X = fk(model, rm.TCP_FRAME, plan.traj.sample(plan.t_close)[0])
                row.update(duration_s=plan.traj.duration, t_close_s=plan.t_close,
                           grasp_pos_err_m=float(np.linalg.norm(X[:3, 3] - (p - [0, 0, 0.01]))),
                           min_clearance_m=plan.min_clearance_m)
            rows.append(row)
    summary = {}
    print(f'{"profile":8s} {"N":>4s} {"success":>8s} {"t_plan mean":>12s} {"t_plan max":>11s} '
          f'{"duration mean":>14s} {"clear min mm":>13s} {"grasp err max mm":>17s}')
    for profile in ('iiwa7', 'iiwa14'):
        rs = [r for r in rows if r['profile'] == profile]
        ok = [r for r in rs if r['success']]
        tp = np.array([r['plan_time_s'] for r in rs])
        s = {'n': len(rs), 'success_rate': len(ok) / len(rs),
             'plan_time_mean_s': float(tp.mean()), 'plan_time_max_s': float(tp.max()),
             'plan_time_p95_s': float(np.percentile(tp, 95)),
             'duration_mean_s': float(np.mean([r['duration_s'] for r in ok])) if ok else None,
             'min_clearance_m': float(min(r['min_clearance_m'] for r in ok)) if ok else None,
             'grasp_pos_err_max_m': float(max(r['grasp_pos_err_m'] for r in ok)) if ok else None,
             'failures': [r['reason'] for r in rs if not r['success']][:10]}
        summary[profile] = s
        print(f'{profile:8s} {s["n"]:4d} {100 * s["success_rate"]:7.1f}% {s["plan_time_mean_s"]:11.3f}s '
              f'{s["plan_time_max_s"]:10.3f}s {s["duration_mean_s"] or 0:13.2f}s '
              f'{1000 * (s["min_clearance_m"] or 0):12.1f} {1000 * (s["grasp_pos_err_max_m"] or 0):16.4f}')
        for f in s['failures']:
            print('   failure:', f)
    out = {'benchmark': 'grasp', 'offset_m': OFFSET_M, 'home_jitter_rad': HOME_JITTER_RAD,
           'seed': seed, 'summary': summary, 'runs': rows}
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'results', 'grasp.json')
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, 'w') as f:
        json.dump(out, f, indent=1)
    print('wrote', path)
    return out


if __name__ == '__main__':
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100)
