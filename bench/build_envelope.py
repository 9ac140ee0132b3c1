#!/usr/bin/env python3
"""Build the planner's envelope table (bottleflip_planner.envelope) for a
scenario/profile/planner settings: the release stage over distances per
height and azimuth, edges bisected; distances the physical bound
(release/frontier.py, cap grasp) rules out by more than `--bound-margin`
above the release's velocity fraction are counted as failures without a solve.

Usage:
  nice -n 10 python bench/build_envelope.py --profile iiwa7            # packaged table (default settings)
  nice -n 10 python bench/build_envelope.py --profile iiwa7 --scenario my.yaml --planner-config my.yaml
      # -> the cache dir (bottleflip_planner.envelope.cache_dir()), found by the planner by key
Takes 10-40 min per profile on a loaded 2-core machine (an infeasible target: 4-7 s).
"""
from __future__ import annotations

import argparse
import glob
import os
import time

import numpy as np

import _paths  # noqa: F401  (workspace packages on sys.path)
from bottleflip_core.scenario import load_scenario  # noqa: E402
from bottleflip_planner import envelope as E  # noqa: E402
from bottleflip_planner.envelope_build import build_envelope  # noqa: E402
from bottleflip_planner.planner_config import default_planner_config, load_planner_config  # noqa: E402
from bottleflip_planner.release import frontier as F  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGED = os.path.join(ROOT, 'ros_ws', 'src', 'bottleflip_planner', 'config', 'envelope')


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--profile', default='iiwa7')
    ap.add_argument('--scenario', default=None)
    ap.add_argument('--planner-config', default=None)
    ap.add_argument('--heights', nargs='+', type=float, default=[-0.3, 0.0, 0.3])
    ap.add_argument('--azimuths', nargs='+', type=float, default=[-90, -60, -30, 0, 30, 60, 90])
    ap.add_argument('--step', type=float, default=0.25, help='distance grid step, m (1.0-4.0)')
    ap.add_argument('--refine', type=float, default=0.125, help='edge bisection tolerance, m')
    ap.add_argument('--bound-margin', type=float, default=0.03,
                    help='skip a distance whose bound ratio exceeds velocity_fraction * (1 + margin)')
    ap.add_argument('--out-dir', default=None, help='default: packaged dir for default settings, else cache')
    a = ap.parse_args()
    sc = load_scenario(a.scenario).with_profile(a.profile)
    cfg = load_planner_config(a.planner_config) if a.planner_config else default_planner_config()
    default = a.scenario is None and a.planner_config is None
    out_dir = a.out_dir or (PACKAGED if default else E.cache_dir())
    distances = [round(float(d), 3) for d in np.arange(1.0, 4.0 + 1e-9, a.step)]
    vf = cfg.attempts[0].release_velocity_fraction
    limit = vf * (1.0 + a.bound_margin)
    t0 = time.perf_counter()
    bound = {}
    for z in a.heights:
        warm = []
        for d in distances:
            r = F.min_velocity_ratio(sc, d, z, 'cap', n_random=8, warm=warm[-2:])
            if r.q is not None:
                warm.append(r.info['x'])
            bound[(z, d)] = r.ratio
        print(f'bound z {z:+.2f}: ' + ' '.join(f'{d:.2f}:{bound[(z, d)]:.2f}' for d in distances), flush=True)
    t_bound = time.perf_counter() - t0

    def skip(z, d):
        # a distance off the grid (bisection) is skipped when both grid neighbours are
        lo = max([g for g in distances if g <= d + 1e-9], default=distances[0])
        hi = min([g for g in distances if g >= d - 1e-9], default=distances[-1])
        return bound[(z, lo)] > limit and bound[(z, hi)] > limit

    table = build_envelope(sc, cfg, a.heights, a.azimuths, distances, a.refine, skip=skip,
                           log=lambda s: print(s, flush=True))
    table.meta.update({'bound_ratio': {f'{z:+.2f}/{d:.2f}': v for (z, d), v in bound.items()},
                       'bound_skip_above_ratio': limit, 'bound_time_s': t_bound,
                       'command': 'nice -n 10 python bench/build_envelope.py --profile ' + a.profile})
    os.makedirs(out_dir, exist_ok=True)
    for old in glob.glob(os.path.join(out_dir, f'{a.profile}-*.json')):
        if default:
            os.remove(old)        # one packaged table per profile
    path = table.save(E.table_path(out_dir, sc, table.key))
    print(f'wrote {path} in {time.perf_counter() - t0:.0f} s')
    print(f"{'z m':>6s}" + ''.join(f'{f"az{int(x):+d}":>14s}' for x in a.azimuths))
    for z in a.heights:
        cells = []
        for az in a.azimuths:
            c = table.cells[(float(z), float(az))]
            cells.append('-' if c.lo is None else f'{c.lo:.2f}-{c.hi:.2f}')
        print(f'{z:6.2f}' + ''.join(f'{c:>14s}' for c in cells))


if __name__ == '__main__':
    main()
