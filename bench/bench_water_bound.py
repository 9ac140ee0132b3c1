#!/usr/bin/env python3
"""How full a bottle can still turn one flip: the physical frontier
(bottleflip_planner.release.frontier.min_velocity_ratio with fill, independent of
the planner's release NLPs) with the water sliding, over fill x distance,
against the planner's release stage on the same cells (issue 13: the water
campaign's goal).

Per cell (fill, distance, platform height, azimuth 0: the bound is azimuth
free) and variant it reports the least joint-velocity ratio r of any one-flip
release (r <= 1: possible; 'planner margins' counts r <= 0.97, the planner's
velocity fraction), the flight time, the rigid |w| T the arm must give and
the flip the water leaves. Variants:

  physical         DESIGN.md's success bound (flip >= 300 deg), the landing
                   model's stable window for the spin at impact, widened 1.5 deg
  flip only        the flip bound alone: any impact angle (the landing of a
                   bottle with its water at the shoulder is not modelled, so
                   this is the most optimistic)
  planner margins  the planner's first attempt: flip >= 306 deg, the window
                   1.5 deg inside, settled within 1 cm, r <= 0.97

Per variant and distance: the fill ceiling (r crossing its limit, linear
between grid fills) and what it means for a campaign whose fill is drawn
U(0.3, 0.7): the share of fills that can land at all, an upper bound on its
success.

    nice -n 10 python bench/bench_water_bound.py [--fills 0.3 0.35 ...] [--distances 2.0 2.15 2.3]
        [--heights 0] [--grasps cap free tilted] [--free-variants physical] [--planner]
        [--out bench/results/water_bound.json]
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
from bottleflip_planner.release import frontier as F

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'results', 'water_bound.json')
PLANNER_MARGINS = F.Margins(flip_tolerance_rad=math.radians(54.0), window_inset_rad=math.radians(1.5),
                            position_half_m=0.01)
VARIANTS = {'physical': (None, 1.0), 'flip only': (F.Margins(window_inset_rad=F.NO_WINDOW_INSET_RAD), 1.0),
            'planner margins': (PLANNER_MARGINS, 0.97)}


def ceiling(fills, ratios, limit):
    """The fill at which r crosses limit (linear between grid fills): the
    first fill from below whose r exceeds it; fills[-1] if none does, nan if
    the first does."""
    prev = None
    for f, r in zip(fills, ratios):
        if not (r <= limit):
            if prev is None:
                return float('nan')
            f0, r0 = prev
            if not math.isfinite(r):
                return f0
            return f0 + (f - f0) * (limit - r0) / (r - r0)
        prev = (f, r)
    return float(fills[-1])


def _tilted_site(sc):
    """The cap site 5 mm above the planner's grasp (frontier.site_grasps; its tilt range
    takes ~1 s to find, so main finds it once)."""
    return next(s for s in F.site_grasps(sc) if s.kind == 'cap' and s.tcp_height_m > F.P_GB_Z_M + 1e-6)


def planner_cell(sc, cfg, D, z, fill):
    import bench_water_reach
    return bench_water_reach.cell(sc, cfg, D, z, fill, 0.0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--fills', type=float, nargs='+', default=[round(0.3 + 0.05 * i, 2) for i in range(9)])
    ap.add_argument('--distances', type=float, nargs='+', default=[2.0, 2.15, 2.3])
    ap.add_argument('--heights', type=float, nargs='+', default=[0.0])
    ap.add_argument('--grasps', nargs='+', default=['cap', 'free'], choices=F.GRASPS + ('tilted',),
                    help="'free' runs the --free-variants only; 'tilted': the cap held 5 mm higher, "
                         "tilted within the range its fingers allow (frontier.site_grasps)")
    ap.add_argument('--variants', nargs='+', default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument('--free-variants', nargs='+', default=['physical'], choices=list(VARIANTS),
                    help="the variants the 'free' grasp runs (of --variants)")
    ap.add_argument('--planner', action='store_true', help="also the planner's release stage (bench_water_reach.cell)")
    ap.add_argument('--n-random', type=int, default=6)
    ap.add_argument('--out', default=OUT)
    args = ap.parse_args(argv)
    fills = sorted(args.fills)
    sc = load_scenario()
    rows, t_all = [], time.perf_counter()
    tilted = _tilted_site(sc) if 'tilted' in args.grasps else None
    print(f"{'variant':16s} {'grasp':5s} {'z':>5s} {'D':>5s} {'fill':>5s} {'ratio':>6s} {'ok':>3s} "
          f"{'T s':>6s} {'|w|T':>6s} {'flip':>6s} {'s':>5s}")
    for grasp in args.grasps:
        for vname in args.variants:
            if grasp == 'free' and vname not in args.free_variants:
                continue
            margins, limit = VARIANTS[vname]
            for z in args.heights:
                for D in args.distances:
                    warm = []
                    for fill in fills:
                        t = time.perf_counter()
                        r = F.min_velocity_ratio(sc, D, z, tilted if grasp == 'tilted' else grasp,
                                                 n_random=args.n_random,
                                                 margins=margins, warm=warm[-1:], fill=fill)
                        dt = time.perf_counter() - t
                        if r.q is not None:
                            warm.append(r.info['x'])
                        w = r.info.get('water') or {}
                        row = {'variant': vname, 'grasp': grasp, 'z_m': z, 'distance_m': D, 'fill': fill,
                               'ratio': r.ratio, 'limit': limit,
                               'possible': bool(r.possible and r.ratio <= limit + 1e-6),
                               'T_s': r.T, 'omega_rad_s': r.info.get('w'),
                               'rigid_flip_deg': w.get('rigid_flip_deg'), 'flip_deg': w.get('flip_deg'),
                               'omega_end_rad_s': w.get('omega_end_rad_s'), 'com_z_T_m': w.get('com_z_T_m'),
                               'flip_ok': w.get('flip_ok'), 'landing_angle_deg': math.degrees(r.a),
                               'window_excess_deg': r.info.get('window_excess_deg'),
                               'max_violation': r.info.get('max_violation'), 'time_s': dt}
                        rows.append(row)
                        print(f"{vname:16s} {grasp:5s} {z:+5.1f} {D:5.2f} {fill:5.2f} {r.ratio:6.3f} "
                              f"{'yes' if row['possible'] else 'no':>3s} {r.T:6.3f} "
                              f"{row['rigid_flip_deg'] or float('nan'):6.1f} {row['flip_deg'] or float('nan'):6.1f} "
                              f"{dt:5.1f}", flush=True)
    planner = []
    if args.planner:
        from bottleflip_planner.planner_config import default_planner_config
        cfg = default_planner_config()
        for z in args.heights:
            for D in args.distances:
                for fill in fills:
                    c = planner_cell(sc, cfg, D, z, fill)
                    planner.append(c)
                    print(f"{'planner':16s} {'cap':5s} {z:+5.1f} {D:5.2f} {fill:5.2f} "
                          f"{c.get('joint_velocity_ratio', float('nan')):6.3f} {'yes' if c['feasible'] else 'no':>3s} "
                          f"{c.get('flight_time_s', float('nan')):6.3f} {c.get('rigid_flip_deg', float('nan')):6.1f} "
                          f"{c.get('predicted_flip_deg', float('nan')):6.1f} {c['solve_s']:5.1f}", flush=True)
    lo, hi = 0.3, 0.7
    summary = []
    groups = sorted({(r['variant'], r['grasp'], r['z_m'], r['distance_m']) for r in rows})
    for key in groups:
        rs = sorted((r for r in rows if (r['variant'], r['grasp'], r['z_m'], r['distance_m']) == key),
                    key=lambda r: r['fill'])
        fs = [r['fill'] for r in rs]
        # an optimum whose exact water flight misses the flip bound counts as impossible
        rat = [r['ratio'] if r['flip_ok'] else math.inf for r in rs]
        c = ceiling(fs, rat, rs[0]['limit'])
        share = float(np.clip((c - lo) / (hi - lo), 0.0, 1.0)) if math.isfinite(c) else 0.0
        summary.append({'variant': key[0], 'grasp': key[1], 'z_m': key[2], 'distance_m': key[3],
                        'fill_ceiling': c, 'share_of_fill_0.3_0.7': share})
    for z in args.heights:
        for D in args.distances:
            ps = sorted((p for p in planner if p['height_m'] == z and p['distance_m'] == D), key=lambda p: p['fill'])
            if ps:
                ok = [p['fill'] for p in ps if p['feasible']]
                c = max(ok) if ok else float('nan')
                summary.append({'variant': 'planner (release stage)', 'grasp': 'cap', 'z_m': z, 'distance_m': D,
                                'fill_ceiling': c, 'ceiling_is_grid_fill': True,
                                'share_of_fill_0.3_0.7': float(np.clip((c - lo) / (hi - lo), 0, 1))
                                if math.isfinite(c) else 0.0})
    print('\nfill ceiling (share of U(0.3, 0.7) that can land: an upper bound on a water campaign\'s success)')
    print(f"{'variant':24s} {'grasp':5s} {'z':>5s} {'D':>5s} {'ceiling':>8s} {'share':>6s}")
    for s in summary:
        print(f"{s['variant']:24s} {s['grasp']:5s} {s['z_m']:+5.1f} {s['distance_m']:5.2f} "
              f"{s['fill_ceiling']:8.3f} {100 * s['share_of_fill_0.3_0.7']:5.0f}%")
    out = {'command': 'python bench/bench_water_bound.py ' + ' '.join(argv if argv is not None else sys.argv[1:]),
           'profile': sc.profile_name, 'damping_time_s': sc.bottle.water.damping_time_s,
           'bottle': {'mass_kg': sc.bottle.mass_kg, 'com_z_m': sc.bottle.com_z_m},
           'rows': rows, 'planner': planner, 'summary': summary, 'time_s': time.perf_counter() - t_all}
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, 'w') as f:
        json.dump(out, f, indent=1, default=float)
    print(f'wrote {args.out} ({out["time_s"]:.0f} s)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
