#!/usr/bin/env python3
"""What the release loses at a lower joint-velocity fraction (planner.yaml
throw.headroom_velocity_fraction): the packaged first attempt's release
(release.plan_release_arm) at 0.97 and at the headroom fraction, same targets,
for the nominal bottle and a low-COM one (where randomised worlds' swings
fail). Per row: the highest joint velocity ratio and which joints are at it,
the pitch rate |w| and flight time, and the landing margins under the measured
release scatter (meta['margins']: z_min = the smallest margin in standard
deviations; window and flip margins in degrees).

    nice -n 10 python bench/bench_headroom_release.py [--distances 2.0 2.15 2.3] [--com 0.030 0.025]

Writes bench/results/headroom_release.json.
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
from bottleflip_planner.planner_config import default_planner_config  # noqa: E402
from bottleflip_planner.release import ReleaseInfeasible, plan_release_arm  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--distances', type=float, nargs='+', default=[2.0, 2.15, 2.3])
    ap.add_argument('--azimuth-deg', type=float, default=10.0)
    ap.add_argument('--com', type=float, nargs='+', default=[0.030, 0.025],
                    help='bottle COM heights, m (0.030: the nominal bottle)')
    ap.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'headroom_release.json'))
    a = ap.parse_args()
    base = load_scenario()
    cfg = default_planner_config()
    first = cfg.attempts[0]
    fractions = [first.release_velocity_fraction, cfg.headroom_velocity_fraction or 0.90]
    vmax = np.asarray(base.velocity_limits, float)
    rows = []
    print(f"{'D m':>5} {'COM mm':>6} {'vf':>5} {'max ratio':>9} {'joints at it':>12} {'|w| rad/s':>9} "
          f"{'T s':>6} {'z_min':>6} {'lo/hi/flip deg':>16} {'s':>5}")
    for com in a.com:
        sc = base.replace(bottle=base.bottle.replace(com_z_m=com))
        for D in a.distances:
            az = math.radians(a.azimuth_deg)
            p = np.array([D * math.cos(az), D * math.sin(az), 0.0])
            for vf in fractions:
                opts = cfg.release_call_options(first)
                opts['velocity_fraction'] = vf
                t = time.perf_counter()
                row = {'distance_m': D, 'azimuth_deg': a.azimuth_deg, 'com_z_m': com, 'velocity_fraction': vf}
                try:
                    rs = plan_release_arm(sc, p, 1, options=opts)
                except ReleaseInfeasible as e:
                    row.update(ok=False, reason=str(e), solve_time_s=time.perf_counter() - t)
                    rows.append(row)
                    print(f'{D:>5.2f} {1e3 * com:>6.1f} {vf:>5.2f}  infeasible: {e}')
                    continue
                ratio = np.abs(rs.meta['qd_release']) / vmax
                m = rs.meta['margins'] or {}
                row.update(ok=True, solve_time_s=time.perf_counter() - t, joint_velocity_ratio=ratio.tolist(),
                           joints_at_max=[int(i) + 1 for i in np.flatnonzero(ratio > ratio.max() - 1e-3)],
                           w_rad_s=float(np.linalg.norm(rs.w_WB)), flight_time_s=float(rs.flight_time),
                           z_min=m.get('z_min'), margin_lo_deg=m.get('margin_lo_deg'),
                           margin_hi_deg=m.get('margin_hi_deg'), margin_flip_deg=m.get('margin_flip_deg'))
                rows.append(row)
                print(f"{D:>5.2f} {1e3 * com:>6.1f} {vf:>5.2f} {ratio.max():>9.3f} "
                      f"{','.join(map(str, row['joints_at_max'])):>12} {row['w_rad_s']:>9.2f} "
                      f"{row['flight_time_s']:>6.3f} {row['z_min']:>6.3f} "
                      f"{row['margin_lo_deg']:>5.1f}/{row['margin_hi_deg']:>4.1f}/{row['margin_flip_deg']:>4.1f} "
                      f"{row['solve_time_s']:>5.1f}")
    with open(a.out, 'w') as f:
        json.dump({'attempt': first.name, 'fractions': fractions, 'rows': rows}, f, indent=1,
                  default=float)
    print(f'wrote {a.out}')


if __name__ == '__main__':
    main()
