#!/usr/bin/env python3
"""Margins of the release plan before and after robust aiming, on the same
targets: plan_release_arm with planner.yaml's first attempt, once as it aims
(the window centre + 1.5 deg, the flip at the attempt's bound) and once with
robust_aim (release/robust_aim.py), for the rigid bottle and the bottle whose
water slides at a few fills. Per plan the margins to the window's two edges,
to the flip bound and to the platform edge in sigma of the measured release
scatter (bench/results/release_scatter.json), and the smallest. Targets: the
campaign region (2.0-2.3 m, azimuth -30..30 deg, z 0), drawn with --seed.
Prints a table, writes bench/results/robust_aim.json.

    nice -n 10 python bench/bench_robust_aim.py [--n 10] [--seed 5] [--fills 0.4 0.5]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import _paths  # noqa: F401  (workspace packages on sys.path)
import numpy as np

from bottleflip_core.scenario import load_scenario
from bottleflip_executive import campaign
from bottleflip_planner.planner_config import default_planner_config
from bottleflip_planner.release import ReleaseInfeasible, plan_release_arm

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'results', 'robust_aim.json')


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--n', type=int, default=10)
    ap.add_argument('--seed', type=int, default=5)
    ap.add_argument('--fills', type=float, nargs='*', default=[0.4, 0.5])
    ap.add_argument('--out', default=OUT)
    args = ap.parse_args(argv)
    cfg = default_planner_config()
    opts = {**cfg.attempts[0].release_options(), 'release_residual': cfg.release_residual,
            'target_limits': cfg.targets}
    sc0 = load_scenario()
    rng = np.random.default_rng(args.seed)
    targets = [campaign.sample_target(rng) for _ in range(args.n)]
    rows = []
    print(f"{'fill':>5} {'target':>20} {'z_min before':>12} {'z_min after':>11}  {'lo/hi/flip/pos after':>24} {'aim bias, +flip':>16} {'s':>5}")
    for fill in [None] + list(args.fills):
        sc = sc0 if fill is None else sc0.with_overrides({'bottle': {'water': {'model': 'slosh', 'fill_fraction': fill}}})
        for p in targets:
            row = {'fill': fill, 'target': [float(v) for v in p]}
            for name, robust in (('before', False), ('after', True)):
                t0 = time.perf_counter()
                try:
                    rs = plan_release_arm(sc, p, 1, options=dict(opts, robust_aim=robust))
                except ReleaseInfeasible as e:
                    row[name] = {'feasible': False, 'reason': str(e)}
                    continue
                aim = rs.meta['robust_aim']
                row[name] = {'feasible': True, 'margins': rs.meta['margins'], 'solve_s': time.perf_counter() - t0,
                             'aim': aim and {k: v for k, v in aim.items() if k != 'tried'},
                             'joint_velocity_ratio': rs.meta['joint_velocity_ratio']}
            rows.append(row)
            b, a = row['before'], row['after']
            fs = 'rigid' if fill is None else f'{fill:.2f}'
            if b['feasible'] and a['feasible'] and a['margins'] and b['margins']:
                z = a['margins']['z']
                print(f"{fs:>5} {str(np.round(p, 2)):>20} {b['margins']['z_min']:12.2f} {a['margins']['z_min']:11.2f}  "
                      f"{z['window_lo']:5.2f} {z['window_hi']:5.2f} {z['flip']:5.2f} {z['position']:5.2f} "
                      f"{a['aim']['impact_bias_deg']:8.1f} {a['aim']['flip_extra_deg']:6.1f} {a['solve_s']:5.2f}")
            else:
                print(f"{fs:>5} {str(np.round(p, 2)):>20}  infeasible")
            sys.stdout.flush()
    summary = {}
    for fill in [None] + list(args.fills):
        zb = [r['before']['margins']['z_min'] for r in rows if r['fill'] == fill and r['before'].get('feasible')
              and r['after'].get('feasible')]
        za = [r['after']['margins']['z_min'] for r in rows if r['fill'] == fill and r['before'].get('feasible')
              and r['after'].get('feasible')]
        if zb:
            summary['rigid' if fill is None else f'{fill:.2f}'] = {
                'n': len(zb), 'z_min_before_median': float(np.median(zb)), 'z_min_after_median': float(np.median(za)),
                'z_min_before_min': float(np.min(zb)), 'z_min_after_min': float(np.min(za))}
    print(json.dumps(summary, indent=1))
    with open(args.out, 'w') as f:
        json.dump({'command': ' '.join(['python', 'bench/bench_robust_aim.py'] + (argv or sys.argv[1:])),
                   'scatter': 'bench/results/release_scatter.json (robust_aim.MEASURED_SCATTER)',
                   'summary': summary, 'rows': rows}, f, indent=2, default=float)
    print('wrote', args.out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
