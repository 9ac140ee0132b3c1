"""Release-state planner vs the paper's T=500 baselines, side by side.

For N targets sampled across the reachable region (distance 1.0 m .. the
planner's max range at that height, azimuth -60..60 deg, platform heights
-0.3 / 0.0 / 0.15 m) it measures
  - solve time: this planner (warm, cached NLP) vs paper naive (eq. 1) and
    paper rimless-wheel (eq. 2-5), both T = 500 forward Euler (IPOPT, NLP built once);
  - upright-landing rate in PyBullet with the bottle SPAWNED at the planned
    release state (no arm), success per DESIGN.md (upright within 10 deg,
    footprint on the target top, flip 360 +- 60 deg);
  - for this planner, the success rate when the release is perturbed by
    +-80 % of its claimed release-time and speed tolerances.

Run:  nice -n 10 python bench/bench_release.py [--n 210] [--procs 2] [--profile iiwa7]
Writes bench/results/release.json and prints a table.
"""
import argparse
import json
import math
import multiprocessing as mp
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
import _paths  # noqa: E402,F401  (workspace packages on sys.path)
from bottleflip_core.rotations import rotation_about  # noqa: E402

import paper_baselines as PB  # noqa: E402
from bottleflip_planner.release import flight_nlp as REL  # noqa: E402
from bottleflip_planner.release import arm_nlp as RA  # noqa: E402
from bottleflip_planner.planner_config import default_planner_config  # noqa: E402
from free_flight_check import FreeBottleScene  # noqa: E402
from bottleflip_core.release_state import ReleaseState  # noqa: E402
from bottleflip_core.scenario import load_scenario  # noqa: E402

HEIGHTS_M = (-0.3, 0.0, 0.15)
PLANNERS = ('release', 'release_arm', 'paper_naive', 'paper_rimless')


def sample_targets(sc, n, seed=1):
    rng = np.random.default_rng(seed)
    ranges = {h: REL.max_range(sc, h, 1) for h in HEIGHTS_M}
    out = []
    for i in range(n):
        h = HEIGHTS_M[i % len(HEIGHTS_M)]
        rng_h = ranges[h]
        if rng_h is None:
            continue
        d = rng.uniform(1.0, rng_h[1] - 0.01)
        az = rng.uniform(-math.radians(60), math.radians(60))
        out.append([d * math.cos(az), d * math.sin(az), h])
    return out, ranges


def _perturbed(rs: ReleaseState, dt=0.0, dv=0.0, Lg=0.15, com_z=0.03):
    """Release state shifted by a release-time error dt (s; arm carries the
    bottle on at its release velocity) and a speed error dv (m/s)."""
    X = rs.X_WB.copy()
    w = rs.w_WB.copy()
    v = rs.v_WBcm.copy()
    if dt:
        p_WG, v_WG = rs.meta['p_WG'], rs.meta['v_WG']
        Rd = rotation_about(w, float(np.linalg.norm(w)) * dt)
        R = Rd @ X[:3, :3]
        p_G = p_WG + v_WG * dt
        p_cm = p_G - Lg * R[:, 2]
        X[:3, :3] = R
        X[:3, 3] = p_cm - com_z * R[:, 2]
    if dv:
        v = v * (np.linalg.norm(v) + dv) / np.linalg.norm(v)
    return X, w, v


def worker(args):
    targets, profile, do_perturb, n_arm = args
    sc = load_scenario().with_profile(profile)
    rows = []
    # warm the caches (NLP builds, window fit) outside the timing
    REL.plan_release(sc, np.array([1.5, 0.0, 0.0]))
    for fn in (PB.plan_release_naive, PB.plan_release_rimless):
        try:
            fn(sc, np.array([1.5, 0.0, 0.0]))
        except REL.ReleaseInfeasible:
            pass
    Lg = 0.18 - sc.bottle.com_z_m
    with FreeBottleScene(sc) as scene:
        for i_t, tgt in enumerate(targets):
            p_t = np.array(tgt)
            scene.move_target(p_t)
            row = {'target': tgt}
            for name in PLANNERS:
                if name == 'release_arm' and i_t >= n_arm:
                    continue
                t0 = time.perf_counter()
                try:
                    if name == 'release':
                        rs = REL.plan_release(sc, p_t)
                    elif name == 'release_arm':
                        # the release options /plan_throw tries first (planner.yaml throw.attempts)
                        rs = RA.plan_release_arm(sc, p_t, options=default_planner_config().attempts[0].release_options())
                    elif name == 'paper_naive':
                        rs = PB.plan_release_naive(sc, p_t)
                    else:
                        rs = PB.plan_release_rimless(sc, p_t)
                except REL.ReleaseInfeasible as e:
                    row[name] = {'solved': False, 'reason': str(e),
                                 'solve_time_s': time.perf_counter() - t0, 'success': False}
                    continue
                dt_solve = time.perf_counter() - t0
                r = scene.run(rs.X_WB, rs.w_WB, rs.v_WBcm)
                entry = {'solved': True, 'solve_time_s': dt_solve,
                         'ipopt_time_s': float(rs.meta.get('ipopt_time_s', dt_solve)),
                         'success': r.success,
                         'reason': r.reason, 'flip_deg': r.flip_angle_deg,
                         'tilt_deg': r.tilt_deg, 'landing_error_m': r.landing_error_m,
                         'impact_angle_deg': r.impact_angle_deg,
                         'planned_impact_angle_deg': math.degrees(rs.impact_angle),
                         'flight_time_s': rs.flight_time,
                         'speed_m_s': float(np.linalg.norm(rs.v_WBcm)),
                         'pitch_rate_rad_s': float(np.linalg.norm(rs.w_WB))}
                if name == 'release_arm':
                    entry['joint_velocity_ratio'] = rs.meta['joint_velocity_ratio']
                if name == 'release':
                    entry['release_time_tolerance_s'] = rs.release_time_tolerance
                    entry['velocity_tolerance_m_s'] = rs.velocity_tolerance
                    entry['tcp_speed_m_s'] = float(np.linalg.norm(rs.meta['v_WG']))
                    if do_perturb:
                        pert = []
                        for dt, dv in ((0.8 * rs.release_time_tolerance, 0.0),
                                       (-0.8 * rs.release_time_tolerance, 0.0),
                                       (0.0, 0.8 * rs.velocity_tolerance),
                                       (0.0, -0.8 * rs.velocity_tolerance)):
                            X, w, v = _perturbed(rs, dt, dv, Lg, sc.bottle.com_z_m)
                            pert.append(bool(scene.run(X, w, v).success))
                        entry['perturbed_success'] = pert
                row[name] = entry
            rows.append(row)
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--n', type=int, default=210)
    ap.add_argument('--procs', type=int, default=2)
    ap.add_argument('--profile', default='iiwa7')
    ap.add_argument('--no-perturb', action='store_true')
    ap.add_argument('--arm', type=int, default=40,
                    help='evaluate the arm-aware planner (release_arm.py) on this many targets '
                         'per process')
    args = ap.parse_args()
    sc = load_scenario().with_profile(args.profile)
    t0 = time.time()
    targets, ranges = sample_targets(sc, args.n)
    procs = max(1, min(2, args.procs))
    chunks = [targets[i::procs] for i in range(procs)]
    if procs == 1:
        parts = [worker((chunks[0], args.profile, not args.no_perturb, args.arm))]
    else:
        with mp.get_context('spawn').Pool(procs) as pool:
            parts = pool.map(worker, [(c, args.profile, not args.no_perturb, args.arm)
                                      for c in chunks])
    rows = [r for part in parts for r in part]
    summary = {}
    for name in PLANNERS:
        ent = [r[name] for r in rows if name in r]
        times = np.array([e['solve_time_s'] for e in ent if e['solved']])
        succ = np.array([e['success'] for e in ent])
        reasons = {}
        for e in ent:
            reasons[e['reason'] if not e['success'] else 'success'] = \
                reasons.get(e['reason'] if not e['success'] else 'success', 0) + 1
        t_ip = np.array([e['ipopt_time_s'] for e in ent if e['solved']])
        summary[name] = {
            'n': len(ent), 'solved': int(sum(e['solved'] for e in ent)),
            'ipopt_time_median_ms': float(np.median(t_ip) * 1e3) if len(t_ip) else None,
            'solve_time_median_ms': float(np.median(times) * 1e3) if len(times) else None,
            'solve_time_p95_ms': float(np.percentile(times, 95) * 1e3) if len(times) else None,
            'success_rate': float(succ.mean()) if len(succ) else 0.0,
            'reasons': {k[:60]: v for k, v in reasons.items()},
        }
    rel = [r['release'] for r in rows if r['release']['solved']]
    if rel and 'perturbed_success' in rel[0]:
        summary['release']['perturbed_success_rate'] = float(np.mean(
            [s for e in rel for s in e['perturbed_success']]))
    summary['release']['release_time_tolerance_ms_median'] = float(
        np.median([e['release_time_tolerance_s'] for e in rel]) * 1e3) if rel else None
    summary['release']['velocity_tolerance_m_s_median'] = float(
        np.median([e['velocity_tolerance_m_s'] for e in rel])) if rel else None
    for name in ('paper_naive', 'paper_rimless'):
        a, b = summary['release']['solve_time_median_ms'], summary[name]['solve_time_median_ms']
        summary[name]['speedup_of_release_median'] = (b / a) if a and b else None
        a, b = summary['release']['ipopt_time_median_ms'], summary[name]['ipopt_time_median_ms']
        summary[name]['speedup_ipopt_only_median'] = (b / a) if a and b else None
    arm = [r['release_arm'] for r in rows if 'release_arm' in r and r['release_arm']['solved']]
    if arm:
        summary['release_arm']['joint_velocity_ratio_max'] = float(
            max(e['joint_velocity_ratio'] for e in arm))
    print(f'\nrelease bench: {len(rows)} targets, profile {args.profile}, '
          f'max range {ranges}, {time.time() - t0:.0f} s wall\n')
    print(f'{"planner":<15}{"solved":>8}{"median ms":>11}{"p95 ms":>9}{"ipopt ms":>10}'
          f'{"success":>9}{"speedup":>9}{"(ipopt)":>9}  failure reasons')
    for name in PLANNERS:
        s = summary[name]
        sp = s.get('speedup_of_release_median')
        spi = s.get('speedup_ipopt_only_median')
        print(f'{name:<15}{s["solved"]:>5}/{s["n"]:<3}'
              f'{(s["solve_time_median_ms"] or float("nan")):>10.1f}'
              f'{(s["solve_time_p95_ms"] or float("nan")):>9.1f}'
              f'{(s["ipopt_time_median_ms"] or float("nan")):>10.1f}{s["success_rate"]*100:>8.1f}%'
              f'{(f"{sp:.0f}x" if sp else "-"):>9}{(f"{spi:.0f}x" if spi else "-"):>9}  '
              f'{ {k: v for k, v in s["reasons"].items() if k != "success"} }')
    if 'perturbed_success_rate' in summary['release']:
        print(f'release, perturbed by 80 % of its claimed tolerances: '
              f'{summary["release"]["perturbed_success_rate"]*100:.1f}% success '
              f'(median tolerances {summary["release"]["release_time_tolerance_ms_median"]:.1f} ms, '
              f'{summary["release"]["velocity_tolerance_m_s_median"]:.3f} m/s)')
    os.makedirs(os.path.join(HERE, 'results'), exist_ok=True)
    out = os.path.join(HERE, 'results', 'release.json')
    with open(out, 'w') as f:
        json.dump({'profile': args.profile, 'n_targets': len(rows),
                   'max_range_m': {str(k): v for k, v in ranges.items()},
                   'summary': summary, 'rows': rows}, f, indent=1, default=float)
    print(f'wrote {out}')


if __name__ == '__main__':
    main()
