#!/usr/bin/env python3
"""The physical frontier of one-flip throws (bottleflip_planner.release.frontier)
over the issue-12 grid, against what the planner's release stage reaches.

Grid: distance 1.0-4.0 m (0.25 m), azimuth -90..90 deg (15 deg), platform
height -0.3 / 0 / +0.3 m, profiles iiwa7 and iiwa14, grasps 'cap' (the
top-down cap grasp the planner uses) and 'free' (any orientation at the cap).
The bound is computed at azimuth 0 and holds at every azimuth by symmetry
(frontier module docstring); each azimuth's turned/mirrored solution is
re-checked with plain FK (max constraint violation reported).

The planner side is read from the envelope tables (bench/build_envelope.py:
the release stage itself, per height at the table's azimuths); a grid cell
counts as reached when its distance is one the release stage reached in the
nearest measured azimuth's cell (`--planner none` to skip).

Usage: nice -n 10 python bench/bench_frontier_bound.py [--profiles iiwa7 iiwa14] [--quick]
Writes bench/results/frontier_bound.json and frontier_bound.png.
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
from bottleflip_planner.envelope_build import reaches  # noqa: E402
from bottleflip_planner.planner_config import default_planner_config  # noqa: E402
from bottleflip_planner.release import frontier as F  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _best_site(sc, D, z, sites, warm_by_site):
    """The least ratio over the grasp family's sites (frontier.site_grasps, computed
    once per profile: their tilt ranges take ~1 s): (BoundResult, site, {site name: ratio})."""
    best, best_site, by_site = None, None, {}
    for site in sites:
        warm = warm_by_site.setdefault(site.name, [])
        r = F.min_velocity_ratio(sc, D, z, site, n_random=12, warm=warm[-2:])
        if r.q is not None:
            warm.append(r.info['x'])
        by_site[site.name] = r.ratio
        if best is None or r.ratio < best.ratio:
            best, best_site = r, site
    return best, best_site, by_site


def bound_rows(sc, heights, distances, azimuths, grasps, log=print):
    rows = []
    sites = F.site_grasps(sc) if 'sites' in grasps else None
    for grasp in grasps:
        for z in heights:
            warm, warm_by_site = [], {}
            for D in distances:
                t = time.perf_counter()
                site, by_site = None, None
                if grasp == 'sites':
                    r, site, by_site = _best_site(sc, D, z, sites, warm_by_site)
                else:
                    r = F.min_velocity_ratio(sc, D, z, grasp, n_random=12, warm=warm[-2:])
                dt = time.perf_counter() - t
                if r.q is not None:
                    warm.append(r.info['x'])
                # the same solution turned to every azimuth, checked with plain FK
                viol = {}
                if r.q is not None:
                    win = r.info['exact_window_deg']
                    win = F.NO_WINDOW if win is None else tuple(math.radians(v) for v in win)
                    for az in azimuths:
                        q, qd, phi = F.rotate_solution(r.q, r.qd, math.radians(az), r.info['phi'])
                        # a mirrored solution holds the site's tilt negated (the fingers swapped)
                        tilts = [r.info['x'][18]] if site is None else [r.info['x'][18], -r.info['x'][18]]
                        viol[str(az)] = min(
                            F.evaluate(sc, q, qd, r.T, r.a, D, math.radians(az), z, site or grasp,
                                       r.info['residual'], th0_free=t, phi=phi, window=win)['max_violation']
                            for t in tilts)
                row = {'profile': sc.profile_name, 'grasp': grasp, 'z_m': z, 'distance_m': D,
                       'ratio': r.ratio, 'possible': r.possible, 'T_s': r.T,
                       'landing_angle_deg': math.degrees(r.a), 'release_tilt_deg': math.degrees(r.th0),
                       'v_along_m_s': r.info.get('vs'), 'v_up_m_s': r.info.get('vz'),
                       'w_rad_s': r.info.get('w'), 'window_excess_deg': r.info.get('window_excess_deg'),
                       'exact_window_deg': r.info.get('exact_window_deg'),
                       'converged': r.info.get('converged'), 'starts': r.info.get('starts'),
                       'q': None if r.q is None else r.q.tolist(), 'qd': None if r.qd is None else r.qd.tolist(),
                       'max_violation_by_azimuth': viol, 'time_s': dt}
                if site is not None:
                    row.update(site=site.name, tilt_deg=math.degrees(r.info['x'][18]), ratio_by_site=by_site)
                rows.append(row)
                log(f"{sc.profile_name:7s} {grasp:4s} z {z:+.1f} D {D:4.2f}: ratio {r.ratio:6.3f} "
                    f"{'possible' if r.possible else 'impossible'}  T {r.T:.3f} s  a {math.degrees(r.a):5.1f} deg  "
                    f"th0 {math.degrees(r.th0):6.1f} deg  max viol {max(viol.values()) if viol else float('nan'):.1e} "
                    f"({dt:.1f} s)" + (f"  {site.name} tilt {math.degrees(r.info['x'][18]):.1f} deg"
                                       if site is not None else ''), flush=True)
    return rows


def planner_reached(table, z, az, D):
    """Did the release stage reach D at (z, az) when the table was built?
    (nearest measured azimuth; None when the table has no such height)."""
    if table is None or z not in table.heights_m:
        return None
    a = min(table.azimuths_deg, key=lambda x: abs(x - az))
    cell = table.cells[(z, a)]
    return any(abs(D - d) < 1e-6 for d in cell.reached)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--profiles', nargs='+', default=['iiwa7', 'iiwa14'])
    ap.add_argument('--grasps', nargs='+', default=list(F.GRASPS),
                    help="cap, free, and sites: the least ratio over the grasp family's realisable "
                         "sites (frontier.site_grasps: the cap and the body, each with the tilts its "
                         "fingers allow)")
    ap.add_argument('--heights', nargs='+', type=float, default=[-0.3, 0.0, 0.3])
    ap.add_argument('--quick', action='store_true', help='0.5 m steps')
    ap.add_argument('--planner', default='tables', choices=['tables', 'measure', 'none'],
                    help="tables: the envelope tables' measured azimuths (nearest one); measure: the release "
                         "stage solved at every grid azimuth the tables lack (where the cap-grasp bound allows "
                         "it: ratio <= 0.97 x 1.03, else counted as not reached)")
    ap.add_argument('--reuse', action='store_true',
                    help='take the bound rows from the existing --out JSON (only the planner columns are redone)')
    ap.add_argument('--reuse-from', default=None,
                    help='with --reuse: the JSON to take the bound rows from (default --out)')
    ap.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'frontier_bound.json'))
    ap.add_argument('--plot-only', action='store_true', help='re-plot the existing --out JSON')
    a = ap.parse_args()
    if a.plot_only:
        d = json.load(open(a.out))
        return plot(a, d['rows'], d['summary'], d['distances_m'], a.out.replace('.json', '.png'))
    distances = [round(float(d), 2) for d in np.arange(1.0, 4.001, 0.5 if a.quick else 0.25)]
    azimuths = list(range(-90, 91, 15))
    base = load_scenario()
    t0 = time.perf_counter()
    rows, summary = [], []
    old = json.load(open(a.reuse_from or a.out))['rows'] if a.reuse else None
    for prof in a.profiles:
        sc = base.with_profile(prof)
        if old is not None:
            prow = [r for r in old if r['profile'] == prof and r['grasp'] in a.grasps and r['z_m'] in a.heights]
        else:
            prow = bound_rows(sc, a.heights, distances, azimuths, a.grasps)
        table = None
        if a.planner != 'none':
            table, msg = load_envelope(sc, default_planner_config())
            print(msg)
        limit = default_planner_config().attempts[0].release_velocity_fraction * 1.03
        for r in prow:
            if r['grasp'] != 'cap':
                r['planner_reached_by_azimuth'] = None
                continue
            got = {}
            for az in azimuths:
                if a.planner == 'measure' and table is not None and float(az) not in table.azimuths_deg:
                    if r['ratio'] > limit:
                        got[str(az)] = False
                        continue
                    t = time.perf_counter()
                    got[str(az)] = reaches(sc, default_planner_config(), r['distance_m'], r['z_m'], az)
                    print(f"  planner {prof} z {r['z_m']:+.1f} az {az:+4d} D {r['distance_m']:.2f}: "
                          f"{'ok' if got[str(az)] else '--'} ({time.perf_counter() - t:.1f} s)", flush=True)
                else:
                    got[str(az)] = planner_reached(table, r['z_m'], az, r['distance_m'])
            r['planner_reached_by_azimuth'] = got
        rows.extend(prow)
        for grasp in a.grasps:
            for z in a.heights:
                sel = [r for r in prow if r['grasp'] == grasp and r['z_m'] == z]
                poss = [r['distance_m'] for r in sel if r['possible']]
                n_phys = len(poss) * len(azimuths)
                n_plan = None
                if grasp == 'cap' and table is not None and z in table.heights_m:
                    n_plan = sum(1 for r in sel if r['possible'] for az in azimuths
                                 if r['planner_reached_by_azimuth'][str(az)])
                summary.append({'profile': prof, 'grasp': grasp, 'z_m': z,
                                'possible_distances_m': poss,
                                'physical_cells': n_phys, 'planner_cells': n_plan,
                                'planner_over_physical': (None if n_plan is None or n_phys == 0
                                                          else n_plan / n_phys),
                                'min_ratio': min(r['ratio'] for r in sel),
                                'ratio_by_distance': {f"{r['distance_m']:.2f}": r['ratio'] for r in sel}})
    print()
    print(f"{'profile':8s}{'grasp':6s}{'z m':>6s}  {'D m:':5s}" + ''.join(f'{d:6.2f}' for d in distances)
          + '   phys cells  planner cells  ratio')
    for s in summary:
        cells = ''.join(f"{s['ratio_by_distance'][f'{d:.2f}']:6.2f}" for d in distances)
        ratio = '-' if s['planner_over_physical'] is None else f"{s['planner_over_physical']:.2f}"
        print(f"{s['profile']:8s}{s['grasp']:6s}{s['z_m']:6.1f}  {'':5s}{cells}   {s['physical_cells']:10d}  "
              f"{str(s['planner_cells']):>13s}  {ratio}")
    print('cells: least joint-velocity ratio of any one-flip release (<= 1: possible), any azimuth')
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, 'w') as f:
        json.dump({'rows': rows, 'summary': summary, 'distances_m': distances, 'azimuths_deg': azimuths,
                   'heights_m': a.heights, 'window_slack_deg': math.degrees(F.WINDOW_SLACK_RAD),
                   'time_s': time.perf_counter() - t0,
                   'command': 'nice -n 10 python bench/bench_frontier_bound.py'}, f, indent=1,
                  default=lambda o: None if isinstance(o, float) and not math.isfinite(o) else float(o))
    print('wrote', a.out)
    try:
        plot(a, rows, summary, distances, a.out.replace('.json', '.png'))
    except Exception as e:  # noqa: BLE001 - the plot is optional
        print('no plot:', e)


def plot(a, rows, summary, distances, path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(a.profiles), figsize=(6 * len(a.profiles), 4.5), squeeze=False)
    colors = {-0.3: 'tab:blue', 0.0: 'tab:green', 0.3: 'tab:red'}
    for ax, prof in zip(axes[0], a.profiles):
        for s in summary:
            if s['profile'] != prof:
                continue
            ls = '-' if s['grasp'] == 'cap' else '--'
            r = [s['ratio_by_distance'][f'{d:.2f}'] for d in distances]
            ax.plot(distances, r, ls, marker='o', ms=3, color=colors.get(s['z_m'], 'k'),
                    label=f"{s['grasp']} z {s['z_m']:+.1f}")
        for r in rows:
            if r['profile'] == prof and r['grasp'] == 'cap' and r.get('planner_reached_by_azimuth') \
                    and r['planner_reached_by_azimuth'].get('0'):
                ax.plot(r['distance_m'], r['ratio'], 'k^', ms=6, mfc='none')
        ax.axhline(1.0, color='k', lw=0.8)
        ax.set_ylim(0.5, 1.6)
        ax.set_xlabel('target distance (m), any azimuth -90..90 deg')
        ax.set_ylabel('least joint-velocity ratio of a one-flip release')
        ax.set_title(f'{prof}: physical bound (<= 1: possible)\ntriangles: planner release stage reached (az 0)',
                     fontsize=10)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    print('wrote', path)


if __name__ == '__main__':
    main()
