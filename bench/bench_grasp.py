#!/usr/bin/env python3
"""Benchmark of the grasp planner.

0. IK: round trip of 500 random poses per sampling range (see bench_ik).
1. Planning: plan time and success over N random cap positions on the start
   platform (uniform +-5 cm around its centre, start configurations within
   +-0.1 rad of home), for both robot profiles.
2. Simulation (optional, M runs): the plan executed in the PyBullet World
   (contact and friction only) for random bottle poses (+-5 cm, any yaw),
   with the cap position given to the planner perturbed by Gaussian noise
   (sigma 0, 2 and 4 mm per axis, a stand-in for perception error):
   pick-up success (bottle lifted > 0.1 m and touching only the fingers),
   slip during a 0.5 s hold, and the bottle origin in G vs. the plan;
   then a sweep of fixed cap position errors (the grasp's error envelope).

Prints tables, writes bench/results/grasp.json.

Run: cd /work/main && source .venv/bin/activate && \
     PYTHONPATH=ros_ws/src/bottleflip_sim:ros_ws/src/bottleflip_planner \
     nice -n 10 python bench/bench_grasp.py [N=100] [M=10]
"""
import json
import os
import sys
import time

import numpy as np

from bottleflip_planner.grasp.grasp_plan import GraspInfeasible, plan_grasp
from bottleflip_planner.kinematics.ik import fk
from bottleflip_core import robot_model as rm
from bottleflip_core.scenario import load_scenario

OFFSET_M = 0.05
HOME_JITTER_RAD = 0.1
CAP_NOISE_SIGMAS_M = (0.0, 0.002, 0.004)
LIFT_SUCCESS_M = 0.1
HOLD_S = 0.5                     # hold after the lift, s


def bench_ik(n: int = 500, seed: int = 0) -> dict:
    """IK round trip: poses of random configurations (full joint ranges and
    90 % of them) solved from home; success rate, iterations, time, errors."""
    from bottleflip_planner.kinematics.ik import solve_ik
    sc = load_scenario()
    model = rm.pinocchio_model(sc)
    rng = np.random.default_rng(seed + 2)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    out = {}
    print(f'\n{"IK sample range":>16s} {"N":>4s} {"success":>8s} {"iters mean":>11s} '
          f'{"t mean ms":>10s} {"t max ms":>9s} {"pos err max":>12s} {"rot err max":>12s}')
    for frac in (0.9, 1.0):
        res = []
        for _ in range(n):
            X = fk(model, rm.TCP_FRAME, rng.uniform(mid - frac * half, mid + frac * half))
            res.append(solve_ik(model, rm.TCP_FRAME, X, sc.home_q))
        ok = [r for r in res if r.success]
        s = {'n': n, 'success_rate': len(ok) / n,
             'iterations_mean': float(np.mean([r.iterations for r in res])),
             'time_mean_s': float(np.mean([r.solve_time_s for r in res])),
             'time_max_s': float(np.max([r.solve_time_s for r in res])),
             'pos_err_max_m': float(max(r.pos_err_m for r in ok)),
             'rot_err_max_rad': float(max(r.rot_err_rad for r in ok))}
        out[f'{int(frac * 100)}pct_range'] = s
        print(f'{int(frac * 100):15d}% {n:4d} {100 * s["success_rate"]:7.1f}% {s["iterations_mean"]:11.1f} '
              f'{1000 * s["time_mean_s"]:10.2f} {1000 * s["time_max_s"]:9.1f} '
              f'{s["pos_err_max_m"]:12.1e} {s["rot_err_max_rad"]:12.1e}')
    return out


ENVELOPE_ERRORS_M = [(0, 0, -0.012), (0, 0, -0.006), (0, 0, 0.006), (0, 0, 0.012), (0, 0, 0.016),
                     (0, 0.006, 0), (0, 0.012, 0), (0.015, 0, 0), (0.03, 0, 0)]


def bench_envelope() -> list:
    """Cap position error (W; the fingers close along x_G = -x_W here) vs.
    the grasp the simulator makes: lift, bottle origin and tilt in G."""
    import math
    from bottleflip_sim.world import World
    sc = load_scenario()
    world = World(sc)
    cap_top = sc.bottle.cap_top_z_m
    rows = []
    print(f'\n{"cap error W mm":>20s} {"held":>5s} {"lift m":>7s} {"p_GB mm (x, y, z)":>22s} '
          f'{"tilt in G deg":>14s}')
    try:
        for err in ENVELOPE_ERRORS_M:
            world.reset()
            X0 = world.bottle_pose()
            q, _ = world.arm_state()
            plan = plan_grasp(sc, X0[:3, 3] + cap_top * X0[:3, 2] + np.asarray(err, float), q)
            res = world.execute(plan.traj, plan.gripper_events)
            world.step(int(round(HOLD_S / world.dt)))
            lift = float(world.bottle_pose()[2, 3] - X0[2, 3])
            X_GB = world.X_GB()
            held = bool(res.success and lift > LIFT_SUCCESS_M and 'finger' in world.bottle_contacts()
                        and 'start' not in world.bottle_contacts())
            tilt = float(math.degrees(math.acos(float(np.clip(-X_GB[2, 2], -1, 1)))))
            rows.append({'cap_error_W_m': list(err), 'held': held, 'lift_m': lift,
                         'p_GB_m': X_GB[:3, 3].tolist(), 'tilt_in_G_deg': tilt})
            e = ', '.join(f'{1000 * v:+.0f}' for v in err)
            pg = ', '.join(f'{1000 * v:.1f}' for v in X_GB[:3, 3])
            print(f'{e:>20s} {str(held):>5s} {lift:7.3f} {pg:>22s} {tilt:14.2f}')
    finally:
        world.close()
    return rows


def bench_sim(m: int, seed: int = 0) -> dict:
    """Execute m grasps per noise level in the World; returns summary and runs."""
    import math
    from bottleflip_sim.world import World
    sc = load_scenario()
    world = World(sc)
    rng = np.random.default_rng(seed + 1)
    cap_top = sc.bottle.cap_top_z_m
    runs, summary = [], {}
    try:
        for sigma in CAP_NOISE_SIGMAS_M:
            for i in range(m):
                off = rng.uniform(-OFFSET_M, OFFSET_M, 2)
                yaw = float(rng.uniform(-math.pi, math.pi))
                X = np.eye(4)
                X[:3, :3] = np.array([[math.cos(yaw), -math.sin(yaw), 0],
                                      [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
                X[:3, 3] = sc.p_W_start + [off[0], off[1], 0.0]
                try:
                    world.reset(bottle_pose=X)
                except Exception as e:  # noqa: BLE001 - footprint off the platform edge
                    runs.append({'sigma_m': sigma, 'i': i, 'success': False, 'reason': f'reset: {e}'})
                    continue
                X0 = world.bottle_pose()
                noise = rng.normal(0.0, sigma, 3) if sigma > 0 else np.zeros(3)
                p_cap = X0[:3, 3] + cap_top * X0[:3, 2] + noise
                q, _ = world.arm_state()
                row = {'sigma_m': sigma, 'i': i, 'offset_xy_m': off.tolist(), 'yaw_rad': yaw,
                       'cap_error_m': noise.tolist()}
                try:
                    plan = plan_grasp(sc, p_cap, q)
                except GraspInfeasible as e:
                    row.update(success=False, reason=f'plan: {e.reason}')
                    runs.append(row)
                    continue
                res = world.execute(plan.traj, plan.gripper_events)
                world.step(int(round(HOLD_S / world.dt)))
                lift = float(world.bottle_pose()[2, 3] - X0[2, 3])
                slip_m, slip_rad = world.slip_since_grasp()
                contacts = world.bottle_contacts()
                ok = bool(res.success and lift > LIFT_SUCCESS_M and contacts <= {'robot', 'finger'}
                          and 'finger' in contacts)
                X_GB = world.X_GB()
                row.update(success=ok, reason='' if ok else f'{res.message}; lift {lift:.3f} m; '
                           f'contacts {sorted(contacts)}', lift_m=lift, slip_m=slip_m,
                           slip_rad=slip_rad, tracking_error_rad=res.max_tracking_error,
                           p_GB_error_m=float(np.linalg.norm(X_GB[:3, 3] - plan.X_GB[:3, 3])),
                           tilt_in_G_deg=float(np.degrees(np.arccos(np.clip(-X_GB[2, 2], -1, 1)))))
                runs.append(row)
    finally:
        world.close()
    print(f'\n{"cap noise mm":>12s} {"N":>3s} {"pick-up":>8s} {"slip max mm":>12s} '
          f'{"p_GB err max mm":>16s} {"tilt max deg":>13s} {"track err max mrad":>19s}')
    for sigma in CAP_NOISE_SIGMAS_M:
        rs = [r for r in runs if r['sigma_m'] == sigma]
        ok = [r for r in rs if r['success']]
        mx = (lambda k: float(max(r[k] for r in ok)) if ok else float('nan'))
        s = {'n': len(rs), 'pickup_rate': len(ok) / max(1, len(rs)), 'slip_max_m': mx('slip_m'),
             'p_GB_error_max_m': mx('p_GB_error_m'), 'tilt_in_G_max_deg': mx('tilt_in_G_deg'),
             'tracking_error_max_rad': mx('tracking_error_rad'),
             'failures': [r['reason'] for r in rs if not r['success']][:10]}
        summary[f'{sigma * 1000:.0f}mm'] = s
        print(f'{sigma * 1000:12.0f} {s["n"]:3d} {100 * s["pickup_rate"]:7.0f}% '
              f'{1000 * s["slip_max_m"]:12.2f} {1000 * s["p_GB_error_max_m"]:16.2f} '
              f'{s["tilt_in_G_max_deg"]:13.2f} {1000 * s["tracking_error_max_rad"]:19.2f}')
        for f in s['failures']:
            print('   failure:', f)
    return {'summary': summary, 'runs': runs}


def main(n: int = 100, m: int = 10, seed: int = 0) -> dict:
    sc = load_scenario()
    model = rm.pinocchio_model(sc)
    rng = np.random.default_rng(seed)
    cap_top = sc.bottle.cap_top_z_m
    rows = []
    for profile in ('iiwa7', 'iiwa14'):
        scp = sc.with_profile(profile)
        for i in range(n):
            p = scp.p_W_start + np.array([*rng.uniform(-OFFSET_M, OFFSET_M, 2), cap_top])
            q0 = scp.home_q + rng.uniform(-HOME_JITTER_RAD, HOME_JITTER_RAD, 7)
            t0 = time.perf_counter()
            try:
                plan = plan_grasp(scp, p, q0)
                ok, reason = True, ''
            except GraspInfeasible as e:
                plan, ok, reason = None, False, e.reason
            dt = time.perf_counter() - t0
            row = {'profile': profile, 'i': i, 'p_W_cap': p.tolist(), 'success': ok,
                   'plan_time_s': dt, 'reason': reason}
            if ok:
                X = fk(model, rm.TCP_FRAME, plan.traj.sample(plan.t_close)[0])
                row.update(duration_s=plan.traj.duration, t_close_s=plan.t_close,
                           grasp_pos_err_m=float(np.linalg.norm(X[:3, 3] - (p - [0, 0, 0.01]))),
                           min_clearance_m=plan.min_clearance_m)
            rows.append(row)
    summary = {}
    print(f'{"profile":8s} {"N":>4s} {"success":>8s} {"t_plan mean":>12s} {"t_plan max":>11s} '
          f'{"duration mean":>14s} {"clear min mm":>13s} {"grasp err max mm":>17s}')
    for profile in ('iiwa7', 'iiwa14'):
        rs = [r for r in rows if r['profile'] == profile]
        ok = [r for r in rs if r['success']]
        tp = np.array([r['plan_time_s'] for r in rs])
        s = {'n': len(rs), 'success_rate': len(ok) / len(rs),
             'plan_time_mean_s': float(tp.mean()), 'plan_time_max_s': float(tp.max()),
             'plan_time_p95_s': float(np.percentile(tp, 95)),
             'duration_mean_s': float(np.mean([r['duration_s'] for r in ok])) if ok else None,
             'min_clearance_m': float(min(r['min_clearance_m'] for r in ok)) if ok else None,
             'grasp_pos_err_max_m': float(max(r['grasp_pos_err_m'] for r in ok)) if ok else None,
             'failures': [r['reason'] for r in rs if not r['success']][:10]}
        summary[profile] = s
        print(f'{profile:8s} {s["n"]:4d} {100 * s["success_rate"]:7.1f}% {s["plan_time_mean_s"]:11.3f}s '
              f'{s["plan_time_max_s"]:10.3f}s {s["duration_mean_s"] or 0:13.2f}s '
              f'{1000 * (s["min_clearance_m"] or 0):12.1f} {1000 * (s["grasp_pos_err_max_m"] or 0):16.4f}')
        for f in s['failures']:
            print('   failure:', f)
    out = {'benchmark': 'grasp', 'offset_m': OFFSET_M, 'home_jitter_rad': HOME_JITTER_RAD,
           'seed': seed, 'summary': summary, 'runs': rows}
    out['ik'] = bench_ik(500, seed)
    if m > 0:
        out['sim'] = bench_sim(m, seed)
        out['sim_error_envelope'] = bench_envelope()
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'results', 'grasp.json')
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, 'w') as f:
        json.dump(out, f, indent=1)
    print('wrote', path)
    return out


if __name__ == '__main__':
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100,
         int(sys.argv[2]) if len(sys.argv) > 2 else 10)
