#!/usr/bin/env python3
"""The reachable frontier: the farthest target distance, per azimuth and
platform height, for which a one-flip throw is feasible, for both robot
profiles.

Two frontiers are reported:
* release+swing (the system's): targets stepped outwards along each azimuth;
  feasible when release.plan (arm=True: the release
  planner's own arm model) returns a state AND the arm can hold it
  (release_reach.release_velocity_ratio <= 0.95, a quick necessary check) AND
  swing.plan_swing returns a verified swing. The farthest feasible step wins.
* arm-side: release_reach.easiest_backflip_release per target distance
  (arm kinematics, least joint-velocity ratio, ballistic flight, a simple
  landing-angle window; no landing model), then the full swing is planned,
  farthest candidate first; the frontier is the farthest verified target.

Usage: nice -n 10 python bench/bench_frontier.py [--profiles iiwa7 iiwa14] [--quick]
Writes bench/results/frontier.json and frontier.png.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
import _paths  # noqa: E402,F401  (workspace packages on sys.path)

from bottleflip_planner.kinematics.ik import solve_ik  # noqa: E402
from bottleflip_planner.release.reach import easiest_backflip_release, release_velocity_ratio  # noqa: E402
from bottleflip_planner.swing.swing_nlp import SwingInfeasible, default_X_GB, plan_swing  # noqa: E402
from bottleflip_core import robot_model as rm  # noqa: E402
from bottleflip_core.scenario import load_scenario  # noqa: E402


def post_grasp_q(sc):
    model = rm.pinocchio_model(sc)
    X = np.eye(4)
    X[:3, :3] = np.diag([-1.0, 1.0, -1.0])
    X[:3, 3] = sc.p_W_start + [0, 0, 0.33]
    return solve_ik(model, rm.TCP_FRAME, X, sc.home_q).q


def system_frontier(sc, q0, az, z, distances, arm=True):
    """Farthest distance with release + swing feasible (stepping outwards)."""
    from bottleflip_planner import release
    best, log = 0.0, []
    for dist in distances:
        p = np.array([dist * np.cos(az), dist * np.sin(az), z])
        try:
            rs = release.plan(sc, p, 1, arm=arm)
        except release.ReleaseInfeasible as e:
            log.append({'d': dist, 'stage': 'release', 'reason': e.reason[:80]})
            continue
        ratio = release_velocity_ratio(sc, rs, default_X_GB(), n_random=8)[0]
        if ratio > 0.95:
            log.append({'d': dist, 'stage': 'arm velocity', 'ratio': float(ratio)})
            continue
        try:
            plan_swing(sc, q0, rs)
            best = dist
            log.append({'d': dist, 'stage': 'ok'})
        except SwingInfeasible as e:
            log.append({'d': dist, 'stage': 'swing', 'reason': e.reason[:80]})
    return best, log


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--profiles', nargs='+', default=['iiwa7', 'iiwa14'])
    ap.add_argument('--azimuths', nargs='+', type=float, default=[-60, -30, 0, 30, 60])
    ap.add_argument('--heights', nargs='+', type=float, default=[-0.2, 0.0, 0.2])
    ap.add_argument('--max-swings', type=int, default=3, help='swing attempts per cell')
    ap.add_argument('--release-plain', action='store_true',
                    help='release.plan without its arm model (default: arm=True)')
    ap.add_argument('--no-system', action='store_true', help='skip the release+swing frontier')
    ap.add_argument('--no-verify', action='store_true', help='skip the swing check of the arm-side frontier')
    ap.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'frontier.json'))
    a = ap.parse_args()
    rows = []
    distances = np.round(np.arange(1.0, 3.01, 0.25), 2)
    for prof in a.profiles:
        sc = load_scenario().with_profile(prof)
        q0 = post_grasp_q(sc)
        for z in a.heights:
            for az_deg in a.azimuths:
                az = np.radians(az_deg)
                # Easiest (least joint-velocity) release per distance, then swing-verify
                # from the farthest candidate inwards: the frontier is the farthest verified one.
                t = time.perf_counter()
                cands = []
                for dist in distances:
                    p_t = np.array([dist * np.cos(az), dist * np.sin(az), z])
                    ratio, rel, q, qd = easiest_backflip_release(sc, p_t)
                    cands.append((dist, ratio, rel))
                row = {'profile': prof, 'z_m': z, 'azimuth_deg': az_deg, 'arm_side_distance_m': 0.0,
                       'arm_ratio_by_distance': {f'{d:.2f}': r for d, r, _ in cands},
                       'arm_side_time_s': time.perf_counter() - t, 'swing_attempts': []}
                for dist, ratio, rel in sorted(cands, key=lambda c: -c[0]):
                    if rel is None or ratio > 0.95 or len(row['swing_attempts']) >= a.max_swings:
                        continue
                    t = time.perf_counter()
                    try:
                        pl = plan_swing(sc, q0, rel)
                        row['swing_attempts'].append({'d': dist, 'ok': True, 'time_s': time.perf_counter() - t})
                        row.update({'arm_side_distance_m': dist, 'swing_verified': True, 'velocity_ratio': ratio,
                                    'swing_max_torque_ratio': pl.diagnostics['max_torque_ratio'],
                                    'swing_max_grasp_ratio': pl.diagnostics['max_grasp_ratio'],
                                    'release_speed_m_s': float(np.linalg.norm(rel.v_WBcm)),
                                    'release_w_rad_s': float(np.linalg.norm(rel.w_WB)),
                                    'flight_time_s': float(rel.flight_time), 'p_WBcm': rel.p_WBcm.tolist(),
                                    'v_WBcm': rel.v_WBcm.tolist(), 'w_WB': rel.w_WB.tolist()})
                        break
                    except SwingInfeasible as e:
                        row['swing_attempts'].append({'d': dist, 'ok': False, 'time_s': time.perf_counter() - t,
                                                      'reason': e.reason[:100]})
                if not a.no_system:
                    t = time.perf_counter()
                    best, log = system_frontier(sc, q0, az, z, distances,
                                                not a.release_plain)
                    row.update({'system_distance_m': best, 'system_log': log,
                                'system_time_s': time.perf_counter() - t})
                rows.append(row)
                D = row['arm_side_distance_m']
                print(f"{prof:7s} z {z:+.1f} az {az_deg:+5.0f}: arm-side {D:5.2f} m "
                      f"(ratio {row.get('velocity_ratio', float('nan')):.2f}, |v| {row.get('release_speed_m_s', 0):.2f} m/s, "
                      f"|w| {row.get('release_w_rad_s', 0):.2f}, "
                      f"swings tried {len(row['swing_attempts'])}) "
                      f"| release+swing {row.get('system_distance_m', float('nan')):.2f} m", flush=True)
    print()
    print(f'{"profile":8s}{"z m":>6s}' + ''.join(f'{f"az{int(x):+d}":>13s}' for x in a.azimuths))
    for prof in a.profiles:
        for z in a.heights:
            cells = []
            for az in a.azimuths:
                r = next(r for r in rows if r['profile'] == prof and r['z_m'] == z and r['azimuth_deg'] == az)
                arm = r['arm_side_distance_m']
                cells.append(f"{arm:6.2f}/{r.get('system_distance_m', float('nan')):4.2f}")
            print(f'{prof:8s}{z:6.1f}' + ''.join(f'{c:>13s}' for c in cells))
    print('cells: arm-side frontier (farthest target whose easiest release the full swing executes, 0 = none)'
          ' / release.py + swing frontier (0 = none)')
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, 'w') as f:
        json.dump({'rows': rows, 'distances_tried_m': distances.tolist()}, f, indent=1, default=float)
    print('wrote', a.out)
    try:
        import matplotlib
        matplotlib.use('Agg')
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(6, 5))
        for prof, ls in zip(a.profiles, ('-', '--')):
            for z in a.heights:
                sel = [r for r in rows if r['profile'] == prof and r['z_m'] == z]
                th = np.radians([r['azimuth_deg'] for r in sel])
                D = np.array([r['arm_side_distance_m'] for r in sel])
                ax.plot(D * np.cos(th), D * np.sin(th), ls, marker='o', label=f'{prof} z={z:+.1f} (arm-side)')
        ax.plot(0, 0, 'ks')
        ax.set_aspect('equal')
        ax.set_xlabel('x (m)')
        ax.set_ylabel('y (m)')
        ax.legend(fontsize=7)
        ax.set_title('one-backflip frontier (swing-verified, arm-side)')
        fig.savefig(a.out.replace('.json', '.png'), dpi=100)
    except Exception as e:  # noqa: BLE001 - the plot is optional
        print('no plot:', e)


if __name__ == '__main__':
    main()
