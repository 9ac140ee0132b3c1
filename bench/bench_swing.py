#!/usr/bin/env python3
"""Swing planner benchmark: plan time (median / p95) over release states and
the verified-limit summary of every returned plan (dense check, 2 ms).

Release states: (a) plan_release() for targets at 1.0..2.0 m, azimuth
-60..60 deg (whatever the release planner returns; counted separately),
(b) hand-made backflip release states sampled inside the region the arm can
reach (docs/status/swing.md), rotated to random azimuths.

--sim K additionally executes K planned swings in the PyBullet World after a
real grasp (perceive -> plan_grasp -> grasp by friction) and reports the
release-state error (the bottle when it last touches the fingers vs. the
planned release propagated ballistically to that instant) and the slip.

Usage: nice -n 10 python bench/bench_swing.py [--profile iiwa7] [--n 30] [--sim 3]
Writes bench/results/swing.json.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import replace

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
import _paths  # noqa: E402,F401  (workspace packages on sys.path)

from bottleflip_planner.kinematics.ik import solve_ik  # noqa: E402
from bottleflip_core.release_state import ReleaseState  # noqa: E402
from bottleflip_planner.swing.swing_nlp import (SwingInfeasible, SwingOptions, ballistic_point_W,  # noqa: E402
                                      default_X_GB, plan_swing)
from bottleflip_core import robot_model as rm  # noqa: E402
from bottleflip_core.scenario import load_scenario  # noqa: E402
from bottleflip_core.trajectory import GripperEvent  # noqa: E402

GRAVITY_W = np.array([0.0, 0.0, -9.81])


def Rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def handmade_release(rng, sc) -> ReleaseState:
    """A backflip release inside the reachable region, at a random azimuth."""
    az = rng.uniform(-np.radians(30), np.radians(30))
    rho, lat, z = rng.uniform(0.5, 0.65), rng.uniform(-0.1, 0.1), rng.uniform(0.25, 0.35)
    speed, el = rng.uniform(1.5, 2.0), np.radians(rng.uniform(45, 55))
    w, tilt = rng.uniform(3.5, 4.5), np.radians(rng.uniform(-20, 0))
    R = Rz(az)
    c, s = np.cos(tilt), np.sin(tilt)
    R_WB = R @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    p_cm = R @ np.array([rho, lat, z])
    X = np.eye(4)
    X[:3, :3] = R_WB
    X[:3, 3] = p_cm - R_WB @ [0, 0, sc.bottle.com_z_m]
    return ReleaseState(X_WB=X, w_WB=R @ np.array([0, -w, 0]),
                        v_WBcm=R @ (speed * np.array([np.cos(el), 0, np.sin(el)])),
                        p_WBcm=p_cm, flight_time=0.0, meta={'source': 'handmade'})


def post_grasp_q(sc, model):
    X = np.eye(4)
    X[:3, :3] = np.diag([-1.0, 1.0, -1.0])
    X[:3, 3] = sc.p_W_start + [0, 0, 0.33]
    return solve_ik(model, rm.TCP_FRAME, X, sc.home_q).q


def run_plans(sc, releases, q0, opts):
    rows = []
    for label, rel in releases:
        t = time.perf_counter()
        try:
            pl = plan_swing(sc, q0, rel, default_X_GB(), opts)
            d = pl.diagnostics
            rows.append({'label': label, 'ok': True, 'time_s': time.perf_counter() - t,
                         't_release_s': pl.t_release, 'duration_s': pl.traj.duration,
                         **{k: d[k] for k in ('max_velocity_ratio', 'max_acceleration_ratio', 'max_torque_ratio',
                                              'max_grasp_ratio', 'min_clearance_m', 'min_position_margin_rad',
                                              'release_position_error_m', 'release_velocity_error_m_s',
                                              'ipopt_iterations', 'repairs')}})
        except SwingInfeasible as e:
            rows.append({'label': label, 'ok': False, 'time_s': time.perf_counter() - t, 'reason': e.reason})
    return rows


def sim_check(sc, rels, opts, lead_s=0.005):
    """Grasp for real in the World, plan the swing from there and throw."""
    from bottleflip_executive.inprocess_backend import InProcessBackend
    from bottleflip_executive.throw_sequence import ThrowRequest
    out = []
    be = InProcessBackend(sc)
    for i, rel in enumerate(rels):
        be.reset(ThrowRequest(seed=i))
        be.move_to_observe()
        cap = be.perceive()
        if not cap.ok:
            out.append({'ok': False, 'reason': 'perception: ' + cap.message})
            continue
        g = be.plan_grasp(cap, be.current_q())
        be.execute_grasp(g)
        q0 = be.current_q()
        try:
            pl = plan_swing(sc, q0, rel, default_X_GB(), opts)
        except SwingInfeasible as e:
            out.append({'ok': False, 'reason': 'swing: ' + e.reason})
            continue
        t_open = max(0.0, pl.t_release - lead_s)
        ev = [GripperEvent(t_open, 'open', 0.06, 0.0, is_release=True)]
        r = be.world.execute(pl.traj, ev, is_throw=True, flips=1)
        ra, rc = r.release_actual, r.release_command_state
        if ra is None or rc is None:
            out.append({'ok': False, 'reason': 'no release recorded: ' + r.message})
            continue
        dt = ra.t - (rc.t + lead_s)   # actual separation vs. the planned release instant
        p_plan = rel.p_WBcm + rel.v_WBcm * dt + 0.5 * GRAVITY_W * dt * dt
        v_plan = rel.v_WBcm + GRAVITY_W * dt
        cap_plan = ballistic_point_W(replace(rel, X_WB=pl.X_WB_release), [0, 0, 0.18], dt)
        cap_act = ra.X_WB[:3, :3] @ [0, 0, 0.18] + ra.X_WB[:3, 3]
        out.append({'ok': True, 'separation_after_plan_s': float(dt),
                    'com_position_error_m': float(np.linalg.norm(ra.p_WBcm - p_plan)),
                    'com_velocity_error_m_s': float(np.linalg.norm(ra.v_WBcm - v_plan)),
                    'angular_velocity_error_rad_s': float(np.linalg.norm(ra.w_WB - rel.w_WB)),
                    'cap_position_error_m': float(np.linalg.norm(cap_act - cap_plan)),
                    'slip_translation_m': float(r.slip_translation), 'slip_rotation_rad': float(r.slip_rotation),
                    'max_tracking_error_rad': float(r.max_tracking_error),
                    'torque_saturated_steps': int(r.torque_saturated_steps),
                    'v_planned': rel.v_WBcm.tolist(), 'v_actual': ra.v_WBcm.tolist(),
                    'w_planned': rel.w_WB.tolist(), 'w_actual': ra.w_WB.tolist()})
    be.world.close()
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--profile', default='iiwa7')
    ap.add_argument('--n', type=int, default=30, help='hand-made release states')
    ap.add_argument('--targets', type=int, default=12, help='plan_release targets')
    ap.add_argument('--sim', type=int, default=0, help='swings executed in PyBullet')
    ap.add_argument('--twist-factor', type=float, default=SwingOptions().twist_capacity_factor)
    ap.add_argument('--vel-frac', type=float, default=SwingOptions().velocity_fraction)
    ap.add_argument('--release-weight', type=float, default=SwingOptions().weight_release_force)
    ap.add_argument('--grasp-sf', type=float, default=SwingOptions().grasp_safety_factor)
    ap.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'swing.json'))
    a = ap.parse_args()
    sc = load_scenario().with_profile(a.profile)
    model = rm.pinocchio_model(sc)
    q0 = post_grasp_q(sc, model)
    opts = SwingOptions(grasp_safety_factor=a.grasp_sf, twist_capacity_factor=a.twist_factor,
                        velocity_fraction=a.vel_frac, weight_release_force=a.release_weight)
    rng = np.random.default_rng(0)
    t = time.perf_counter()
    try:
        plan_swing(sc, q0, handmade_release(np.random.default_rng(99), sc), default_X_GB(), opts)
    except SwingInfeasible:
        pass
    build_s = time.perf_counter() - t
    releases = [('handmade', handmade_release(rng, sc)) for _ in range(a.n)]
    release_rows = []
    try:
        from bottleflip_planner.release.flight_nlp import ReleaseInfeasible, plan_release
        for k in range(a.targets):
            d = 2.0 + (k % 4) * 0.25   # the band where release_arm + swing are feasible (bench_frontier)
            az = np.radians(-60 + 120 * (k // 4) / max(1, (a.targets - 1) // 4))
            p = np.array([d * np.cos(az), d * np.sin(az), 0.0])
            t = time.perf_counter()
            try:
                rs = plan_release(sc, p, 1, options={'arm': True})
                release_rows.append({'target': p.tolist(), 'ok': True, 'time_s': time.perf_counter() - t})
                releases.append((f'release d={d:.2f} az={np.degrees(az):.0f}', rs))
            except ReleaseInfeasible as e:
                release_rows.append({'target': p.tolist(), 'ok': False, 'reason': e.reason})
    except ImportError as e:
        release_rows.append({'ok': False, 'reason': f'release.py not importable: {e}'})
    rows = run_plans(sc, releases, q0, opts)
    ok = [r for r in rows if r['ok']]
    times = np.array([r['time_s'] for r in rows])
    print(f'profile {a.profile}: NLP build + first plan {build_s:.2f} s')
    print(f'{"source":<28}{"n":>4}{"ok":>5}{"median s":>10}{"p95 s":>8}')
    for src in ('handmade', 'release'):
        sel = [r for r in rows if r['label'].startswith(src)]
        if sel:
            ts = np.array([r['time_s'] for r in sel])
            print(f'{src:<28}{len(sel):>4}{sum(r["ok"] for r in sel):>5}{np.median(ts):>10.3f}'
                  f'{np.percentile(ts, 95):>8.3f}')
    summary = {}
    if ok:
        summary = {'max_velocity_ratio': max(r['max_velocity_ratio'] for r in ok),
                   'max_acceleration_ratio': max(r['max_acceleration_ratio'] for r in ok),
                   'max_torque_ratio': max(r['max_torque_ratio'] for r in ok),
                   'max_grasp_ratio': max(r['max_grasp_ratio'] for r in ok),
                   'min_clearance_m': min(r['min_clearance_m'] for r in ok),
                   'min_position_margin_rad': min(r['min_position_margin_rad'] for r in ok),
                   'max_release_position_error_m': max(r['release_position_error_m'] for r in ok),
                   'max_release_velocity_error_m_s': max(r['release_velocity_error_m_s'] for r in ok),
                   'median_time_ok_s': float(np.median([r['time_s'] for r in ok])),
                   'p95_time_ok_s': float(np.percentile([r['time_s'] for r in ok], 95))}
        print('verified limits over all returned plans (dense check every 2 ms):')
        for k, v in summary.items():
            print(f'  {k:<34}{v:.4g}')
    reasons = {}
    for r in rows:
        if not r['ok']:
            key = r['reason'].split(':')[0][:60]
            reasons[key] = reasons.get(key, 0) + 1
    if reasons:
        print('infeasible reasons:', reasons)
    sim = sim_check(sc, [handmade_release(np.random.default_rng(1000 + i), sc) for i in range(a.sim)], opts) \
        if a.sim else []
    if sim:
        print(f'{"sim":<5}{"ok":>4}{"dt_sep ms":>10}{"dp_cm mm":>10}{"dv m/s":>8}{"dw rad/s":>9}'
              f'{"slip mm":>8}{"slip deg":>9}')
        for i, s in enumerate(sim):
            if s['ok']:
                print(f'{i:<5}{"yes":>4}{s["separation_after_plan_s"] * 1e3:>10.1f}'
                      f'{s["com_position_error_m"] * 1e3:>10.1f}{s["com_velocity_error_m_s"]:>8.3f}'
                      f'{s["angular_velocity_error_rad_s"]:>9.3f}{s["slip_translation_m"] * 1e3:>8.2f}'
                      f'{np.degrees(s["slip_rotation_rad"]):>9.2f}')
            else:
                print(f'{i:<5}{"no":>4}  {s["reason"]}')
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, 'w') as f:
        json.dump({'profile': a.profile, 'build_and_first_plan_s': build_s, 'n_plans': len(rows),
                   'n_ok': len(ok), 'median_time_s': float(np.median(times)) if len(times) else None,
                   'p95_time_s': float(np.percentile(times, 95)) if len(times) else None, 'summary': summary,
                   'infeasible_reasons': reasons, 'release_planner': release_rows,
                   'rows': rows, 'sim': sim}, f, indent=1, default=float)
    print('wrote', a.out)


if __name__ == '__main__':
    main()
