#!/usr/bin/env python3
"""Where one flip is possible with water that slides: the arm-aware release
planner (arm_nlp.plan_release_arm, which predicts the flip the water takes:
release/water_flight.py) over target distance x platform height x fill, with
planner.yaml's release attempts in order (the first that solves counts, as
in /plan_throw's release stage). Per cell: feasible or not, the attempt,
flight time, pitch rate, the rigid |w| T and the predicted flip, the joint
velocity ratio. Prints a table, writes bench/results/water_reach.json.

    nice -n 10 python bench/bench_water_reach.py [--distances 1.6 2.1 2.6] [--heights 0 -0.3]
                                                 [--fills 0.3 0.5 0.7] [--azimuth-deg 8]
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
from bottleflip_planner.planner_config import default_planner_config
from bottleflip_planner.release import ReleaseInfeasible, plan_release_arm

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'results', 'water_reach.json')


def cell(sc0, cfg, dist, height, fill, az):
    sc = sc0 if fill is None else sc0.with_overrides({'bottle': {'water': {'model': 'slosh', 'fill_fraction': fill}}})
    p = np.array([dist * math.cos(az), dist * math.sin(az), height])
    reasons = []
    t0 = time.perf_counter()
    for att in cfg.attempts:
        try:
            rs = plan_release_arm(sc, p, 1, options={**att.release_options(), 'release_residual': cfg.release_residual,
                                                     'target_limits': cfg.targets})
        except ReleaseInfeasible as e:
            reasons.append(f'{att.name}: {e}')
            continue
        w = float(np.linalg.norm(rs.w_WB))
        wat = rs.meta.get('water', {})
        return {'distance_m': dist, 'height_m': height, 'fill': fill, 'feasible': True, 'attempt': att.name,
                'flight_time_s': rs.flight_time, 'omega_rad_s': w, 'rigid_flip_deg': math.degrees(w * rs.flight_time),
                'predicted_flip_deg': math.degrees(wat.get('predicted_flip_rad', w * rs.flight_time)),
                'joint_velocity_ratio': rs.meta['joint_velocity_ratio'],
                'impact_angle_deg': math.degrees(rs.impact_angle), 'solve_s': time.perf_counter() - t0}
    return {'distance_m': dist, 'height_m': height, 'fill': fill, 'feasible': False, 'reasons': reasons,
            'solve_s': time.perf_counter() - t0}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--distances', type=float, nargs='+', default=[1.6, 1.9, 2.1, 2.4, 2.8])
    ap.add_argument('--heights', type=float, nargs='+', default=[0.0, -0.3])
    ap.add_argument('--fills', type=float, nargs='+', default=[0.3, 0.4, 0.5, 0.6, 0.7],
                    help='fill fractions (the rigid bottle is always added as fill None)')
    ap.add_argument('--azimuth-deg', type=float, default=8.0, help='target azimuth (the default target: 8 deg)')
    ap.add_argument('--out', default=OUT)
    args = ap.parse_args(argv)
    sc0, cfg = load_scenario(), default_planner_config()
    az = math.radians(args.azimuth_deg)
    rows = []
    print(f"{'dist':>5} {'z':>5} {'fill':>5} {'ok':>3} {'T s':>6} {'|w|':>5} {'rigid deg':>9} {'flip deg':>8} {'qd ratio':>8}  attempt")
    for h in args.heights:
        for d in args.distances:
            for f in [None] + list(args.fills):
                r = cell(sc0, cfg, d, h, f, az)
                rows.append(r)
                fs = 'rigid' if f is None else f'{f:.2f}'
                if r['feasible']:
                    print(f"{d:5.2f} {h:5.2f} {fs:>5} {'yes':>3} {r['flight_time_s']:6.3f} {r['omega_rad_s']:5.2f} "
                          f"{r['rigid_flip_deg']:9.1f} {r['predicted_flip_deg']:8.1f} {r['joint_velocity_ratio']:8.3f}  {r['attempt']}")
                else:
                    print(f"{d:5.2f} {h:5.2f} {fs:>5} {'no':>3}")
                sys.stdout.flush()
    with open(args.out, 'w') as fh:
        json.dump({'command': ' '.join(['python', 'bench/bench_water_reach.py'] + (argv or sys.argv[1:])),
                   'azimuth_deg': args.azimuth_deg, 'rows': rows}, fh, indent=2)
    print('wrote', args.out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
