#!/usr/bin/env python3
"""/plan_throw for identified bottles: how long a throw takes to plan when the
bottle's mass and COM height come from the joint-torque identification
(payload_id.planning_scenario) instead of the scenario, i.e. every throw of a
`--identify-payload` campaign or of the executive with identify_payload:=true.

One warm process: a nominal plan first (the NLPs built and warm), then
`--n` throws to targets of the default band, each with a bottle drawn around
the nominal one (mass +-10 %, COM height +-20 %: the randomised worlds' range),
as the identification would report it. Prints a table and writes JSON.

    python bench/bench_identified_plan.py --n 8 --seed 3 --out bench/results/identified_plan.json

To compare code versions side by side, run it from each checkout on the same
--seed (`--label` names the row) and merge the files with --merge.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import _paths  # noqa: F401  (workspace packages on sys.path)

import numpy as np


def run(n: int, seed: int) -> dict:
    from bottleflip_core.scenario import load_scenario
    from bottleflip_planner.payload_id import planning_scenario
    from bottleflip_planner.planner_config import default_planner_config
    from bottleflip_planner.planner_services import default_start
    from bottleflip_planner.throw_planner import ThrowInfeasible, plan_throw
    sc, cfg = load_scenario(), default_planner_config()
    st = default_start(sc)
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    plan_throw(sc, sc.p_W_target, 1, st.q, st.X_GB, cfg)
    warm = time.perf_counter() - t0
    rows = []
    for i in range(n):
        d, az = rng.uniform(2.0, 2.3), np.radians(rng.uniform(-30, 30))
        target = np.array([d * np.cos(az), d * np.sin(az), 0.0])
        m = sc.bottle.mass_kg * rng.uniform(0.9, 1.1)
        c = sc.bottle.com_z_m * rng.uniform(0.8, 1.2)
        psc = planning_scenario(sc, m, c)
        t0 = time.perf_counter()
        try:
            pl = plan_throw(psc, target, 1, st.q, st.X_GB, cfg)
            row = {'ok': True, 'release_s': pl.info['release_solve_time'], 'swing_s': pl.info['swing_solve_time'],
                   'iterations': pl.swing.diagnostics.get('ipopt_iterations'),
                   'max_torque_ratio': pl.swing.diagnostics['max_torque_ratio'],
                   'max_grasp_ratio': pl.swing.diagnostics['max_grasp_ratio']}
        except ThrowInfeasible as e:
            row = {'ok': False, 'reason': str(e)[:200]}
        row.update(time_s=time.perf_counter() - t0, target=target.tolist(), mass_kg=m, com_z_m=c)
        rows.append(row)
        print(f"{i:2d} m {m:.3f} kg c {1e3 * c:.1f} mm: {'ok ' if row['ok'] else 'FAIL'} {row['time_s']:6.2f} s"
              + (f"  release {row['release_s']:.2f} swing {row['swing_s']:.2f}" if row['ok'] else ''), flush=True)
    t = np.array([r['time_s'] for r in rows])
    return {'warm_up_s': warm, 'rows': rows, 'planned': int(sum(r['ok'] for r in rows)),
            'median_s': float(np.median(t)), 'p95_s': float(np.percentile(t, 95)), 'max_s': float(t.max()),
            'load_average': os.getloadavg()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--n', type=int, default=8)
    ap.add_argument('--seed', type=int, default=3)
    ap.add_argument('--label', default='this checkout')
    ap.add_argument('--out', default='')
    ap.add_argument('--merge', nargs='+', default=None, metavar='JSON', help='only merge these result files')
    a = ap.parse_args(argv)
    if a.merge:
        runs = {}
        for fn in a.merge:
            with open(fn) as f:
                runs.update(json.load(f)['runs'])
        res = {'command': 'python bench/bench_identified_plan.py ' + ' '.join(sys.argv[1:]), 'runs': runs}
    else:
        res = {'command': 'python bench/bench_identified_plan.py ' + ' '.join(sys.argv[1:]),
               'seed': a.seed, 'runs': {a.label: run(a.n, a.seed)}}
    print(f"\n| code | planned | median s | p95 s | max s | warm-up s |\n|---|---|---|---|---|---|")
    for k, r in res['runs'].items():
        print(f"| {k} | {r['planned']}/{len(r['rows'])} | {r['median_s']:.2f} | {r['p95_s']:.2f} | {r['max_s']:.2f} "
              f"| {r['warm_up_s']:.1f} |")
    if a.out:
        with open(a.out, 'w') as f:
            json.dump(res, f, indent=1)
        print('written:', a.out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
