#!/usr/bin/env python3
"""What the planner's margins cost of the physical frontier (issue 12, item 2):
per platform height and distance (azimuth 0; both bounds are azimuth-free),
the physical bound's least joint-velocity ratio (release/frontier.py, cap grasp)
beside the same bound under the planner's margins (frontier.Margins via
bound_seeds.planner_margins: flip within 360 +- 54 deg, the landing angle 1.5 deg
inside the exact stable window, the bottle settled within 10 mm of the target
centre), and whether the packaged envelope table (the release stage) reaches the
distance. A cell is possible with margins when that ratio is <= the first
attempt's release velocity fraction (0.97).

Usage: nice -n 10 python bench/bench_reach_margins.py [--profile iiwa7]
Writes bench/results/reach_margins.json.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time

import numpy as np

import _paths  # noqa: F401  (workspace packages on sys.path)
from bottleflip_core.scenario import load_scenario  # noqa: E402
from bottleflip_planner.envelope import load_envelope  # noqa: E402
from bottleflip_planner.planner_config import default_planner_config  # noqa: E402
from bottleflip_planner.release import bound_seeds as BS  # noqa: E402
from bottleflip_planner.release import frontier as F  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--profile', default='iiwa7')
    ap.add_argument('--heights', nargs='+', type=float, default=[-0.3, 0.0, 0.3])
    ap.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'reach_margins.json'))
    a = ap.parse_args()
    sc = load_scenario().with_profile(a.profile)
    cfg = default_planner_config()
    vf = cfg.attempts[0].release_velocity_fraction
    margins = BS.planner_margins(math.radians(54.0), math.radians(1.5))
    table, msg = load_envelope(sc, cfg)
    print(msg)
    distances = [round(float(d), 2) for d in np.arange(1.0, 4.001, 0.25)]
    rows, summary = [], []
    t0 = time.perf_counter()
    for z in a.heights:
        warm_p, warm_m = [], []
        for D in distances:
            rp = F.min_velocity_ratio(sc, D, z, 'cap', n_random=8, warm=warm_p[-2:])
            rm_ = F.min_velocity_ratio(sc, D, z, 'cap', n_random=8, warm=(warm_m[-2:] + warm_p[-1:]),
                                       margins=margins)
            if rp.q is not None:
                warm_p.append(rp.info['x'])
            if rm_.q is not None:
                warm_m.append(rm_.info['x'])
            cell = None if table is None else table.cells.get((z, 0.0))
            reached = None if cell is None else any(abs(D - d) < 1e-6 for d in cell.reached)
            rows.append({'z_m': z, 'distance_m': D, 'physical_ratio': rp.ratio, 'margins_ratio': rm_.ratio,
                         'physical_possible': rp.possible, 'margins_possible': rm_.ratio <= vf + 1e-9,
                         'planner_reached': reached})
            print(f'z {z:+.1f} D {D:.2f}: physical {rp.ratio:.3f}  with margins {rm_.ratio:.3f}  planner '
                  f'{"-" if reached is None else ("ok" if reached else "--")}', flush=True)
        sel = [r for r in rows if r['z_m'] == z]
        n_p = sum(r['physical_possible'] for r in sel)
        n_m = sum(r['margins_possible'] for r in sel)
        n_pl = sum(bool(r['planner_reached']) for r in sel if r['physical_possible'])
        n_plm = sum(bool(r['planner_reached']) for r in sel if r['margins_possible'])
        summary.append({'z_m': z, 'physical_distances': n_p, 'margins_distances': n_m,
                        'planner_distances_of_physical': n_pl, 'planner_distances_of_margins': n_plm,
                        'planner_over_physical': n_pl / n_p if n_p else None,
                        'planner_over_margins': n_plm / n_m if n_m else None,
                        'margins_possible_m': [r['distance_m'] for r in sel if r['margins_possible']],
                        'planner_reached_m': [r['distance_m'] for r in sel if r['planner_reached']]})
    print()
    print(f"{'z m':>5s} {'physical':>9s} {'margins':>8s} {'planner/phys':>13s} {'planner/margins':>16s}  "
          "possible with margins (m)  /  planner (m)")
    for s in summary:
        print(f"{s['z_m']:+5.1f} {s['physical_distances']:9d} {s['margins_distances']:8d} "
              f"{s['planner_distances_of_physical']:6d} ({(s['planner_over_physical'] or 0):.2f}) "
              f"{s['planner_distances_of_margins']:8d} ({(s['planner_over_margins'] or 0):.2f})  "
              f"{s['margins_possible_m']}  /  {s['planner_reached_m']}")
    print(f'(grid distances 1.0-4.0 m at azimuth 0; margins: flip 360 +- 54 deg, landing 1.5 deg inside the '
          f'exact window, settled within 10 mm; possible: ratio <= {vf})')
    with open(a.out, 'w') as f:
        json.dump({'profile': a.profile, 'rows': rows, 'summary': summary, 'velocity_fraction': vf,
                   'margins': {'flip_tolerance_deg': 54.0, 'window_inset_deg': 1.5,
                               'position_half_m': BS.POSITION_HALF_M},
                   'table': msg, 'time_s': time.perf_counter() - t0,
                   'command': f'nice -n 10 python bench/bench_reach_margins.py --profile {a.profile}'}, f, indent=1,
                  default=lambda o: None if isinstance(o, float) and not math.isfinite(o) else float(o))
    print('wrote', a.out)


if __name__ == '__main__':
    main()
