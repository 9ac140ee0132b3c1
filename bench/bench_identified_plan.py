#!/usr/bin/env python3
"""/plan_throw for identified bottles: how long a throw takes to plan, and
whether it plans, when the bottle's mass and COM height come from the
joint-torque identification (payload_id.planning_scenario) instead of the
scenario, i.e. every throw of a `--identify-payload` campaign or of the
executive with identify_payload:=true.

One warm process: a nominal plan first (the NLPs built and warm), then
`--n` throws to targets of the default band, each with a bottle drawn around
the nominal one (mass +-10 %, COM height +-20 %: the randomised worlds' range),
as the identification would report it, from the grasp of the bottle at the
start platform's centre (`--start placed`: of a bottle placed as the
simulator's reset places it). Each throw first checks its target
with the nominal bottle's /plan_release, as the executive does before
anything moves. `--warm-start first_bottle own` plans every throw with both
release warm starts of a new bottle (planner.yaml
throw.release_warm_start_from_first_bottle true / false), side by side in the
one process on the same targets and bottles. Prints a table and writes JSON.

    python bench/bench_identified_plan.py --n 30 --seed 5 --start placed \
        --warm-start first_bottle own --out bench/results/identified_release.json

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


def _placed_start(sc, rng):
    """(q_start, X_GB) after the grasp of a bottle placed as the simulator
    places it on a reset (offset and yaw drawn from rng): the lift pose the
    throw starts from."""
    from bottleflip_planner.grasp import plan_grasp
    from bottleflip_sim.placement import random_bottle_pose
    b = sc.bottle
    X_WB = random_bottle_pose(rng, sc.p_W_start, b.random_xy_offset_m, b.random_yaw_rad)
    g = plan_grasp(sc, X_WB[:3, 3] + X_WB[:3, 2] * b.cap_top_z_m, sc.home_q)
    return g.q_post_grasp, g.X_GB


def run(n: int, seed: int, warm_starts=('',), start: str = 'nominal') -> dict:
    """label -> results; warm_starts: '' (planner.yaml as it is), 'first_bottle'
    or 'own' (throw.release_warm_start_from_first_bottle true / false); start:
    'nominal' (the grasp of the bottle at the start platform's centre) or
    'placed' (of a bottle placed as a reset places it, drawn per throw)."""
    import dataclasses
    from bottleflip_core.scenario import load_scenario
    from bottleflip_planner.payload_id import planning_scenario
    from bottleflip_planner.planner_config import default_planner_config
    from bottleflip_planner.planner_services import default_start, release_stage
    from bottleflip_planner.release import ReleaseInfeasible
    from bottleflip_planner.throw_planner import ThrowInfeasible, plan_throw
    sc, cfg0 = load_scenario(), default_planner_config()
    cfgs = {w: cfg0 if not w else dataclasses.replace(cfg0, release_warm_start_from_first_bottle=(w == 'first_bottle'))
            for w in warm_starts}
    st = default_start(sc)
    rng = np.random.default_rng(seed)
    warm = {}
    for w, cfg in cfgs.items():
        t0 = time.perf_counter()
        plan_throw(sc, sc.p_W_target, 1, st.q, st.X_GB, cfg)
        warm[w] = time.perf_counter() - t0
    rows = {w: [] for w in cfgs}
    for i in range(n):
        d, az = rng.uniform(2.0, 2.3), np.radians(rng.uniform(-30, 30))
        target = np.array([d * np.cos(az), d * np.sin(az), 0.0])
        m = sc.bottle.mass_kg * rng.uniform(0.9, 1.1)
        c = sc.bottle.com_z_m * rng.uniform(0.8, 1.2)
        psc = planning_scenario(sc, m, c)
        q0, X_GB = _placed_start(sc, rng) if start == 'placed' else (st.q, st.X_GB)
        for w, cfg in cfgs.items():
            q_nominal = None
            try:      # the executive's target check: the nominal bottle's release, before anything moves
                q_nominal = release_stage(sc, cfg, target, 1).meta['q_release']
            except ReleaseInfeasible:
                pass
            t0 = time.perf_counter()
            try:
                pl = plan_throw(psc, target, 1, q0, X_GB, cfg)
                q_rel = pl.release.meta['q_release']
                row = {'ok': True, 'release_s': pl.info['release_solve_time'],
                       'swing_s': pl.info['swing_solve_time'], 'attempt': pl.info['attempt'],
                       'iterations': pl.swing.diagnostics.get('ipopt_iterations'),
                       'max_torque_ratio': pl.swing.diagnostics['max_torque_ratio'],
                       'max_grasp_ratio': pl.swing.diagnostics['max_grasp_ratio'],
                       # how far the identified bottle's release configuration is from the nominal one's
                       'release_q_from_nominal_rad': None if q_nominal is None else
                       float(np.max(np.abs(np.asarray(q_rel) - np.asarray(q_nominal))))}
            except ThrowInfeasible as e:
                row = {'ok': False, 'reason': str(e)[:300]}
            row.update(time_s=time.perf_counter() - t0, target=target.tolist(), mass_kg=m, com_z_m=c)
            rows[w].append(row)
            dq = row.get('release_q_from_nominal_rad')
            print(f"{i:2d} {w or 'planner.yaml':<12} m {m:.3f} kg c {1e3 * c:.1f} mm: "
                  f"{'ok ' if row['ok'] else 'FAIL'} {row['time_s']:6.2f} s"
                  + (f"  release {row['release_s']:.2f} swing {row['swing_s']:.2f} "
                     f"dq_nominal {float('nan') if dq is None else dq:.2f}" if row['ok'] else ''), flush=True)
    out = {}
    for w in cfgs:
        t = np.array([r['time_s'] for r in rows[w]])
        ok = [r for r in rows[w] if r['ok']]
        dq = [r['release_q_from_nominal_rad'] for r in ok if r['release_q_from_nominal_rad'] is not None]
        out[w] = {'warm_up_s': warm[w], 'rows': rows[w], 'planned': len(ok),
                  'median_s': float(np.median(t)), 'p95_s': float(np.percentile(t, 95)), 'max_s': float(t.max()),
                  'release_median_s': float(np.median([r['release_s'] for r in ok])) if ok else None,
                  'swing_median_s': float(np.median([r['swing_s'] for r in ok])) if ok else None,
                  'far_from_nominal': int(sum(x > 0.5 for x in dq)),
                  'load_average': os.getloadavg()}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--n', type=int, default=8)
    ap.add_argument('--seed', type=int, default=3)
    ap.add_argument('--label', default='this checkout')
    ap.add_argument('--start', choices=['nominal', 'placed'], default='nominal',
                    help="the throw's start: the grasp of the bottle at the platform's centre, or of one placed "
                         'as a reset places it (per throw)')
    ap.add_argument('--warm-start', nargs='+', choices=['first_bottle', 'own'], default=[],
                    help="a new bottle's release warm start, each side by side (default: planner.yaml's)")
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
        runs = run(a.n, a.seed, tuple(a.warm_start) or ('',), a.start)
        res = {'command': 'python bench/bench_identified_plan.py ' + ' '.join(sys.argv[1:]), 'seed': a.seed,
               'runs': {(f'{a.label}, warm start {w}' if w else a.label): r for w, r in runs.items()}}
    print('\n| code | planned | median s | p95 s | max s | release median s | swing median s | '
          'release > 0.5 rad from nominal | warm-up s |\n|---|---|---|---|---|---|---|---|---|')
    for k, r in res['runs'].items():
        print(f"| {k} | {r['planned']}/{len(r['rows'])} | {r['median_s']:.2f} | {r['p95_s']:.2f} | {r['max_s']:.2f} "
              f"| {r.get('release_median_s') or float('nan'):.2f} | {r.get('swing_median_s') or float('nan'):.2f} "
              f"| {r.get('far_from_nominal', '-')} | {r['warm_up_s']:.1f} |")
    if a.out:
        with open(a.out, 'w') as f:
            json.dump(res, f, indent=1)
        print('written:', a.out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
