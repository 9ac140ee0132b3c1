#!/usr/bin/env python3
"""The dense limit check of a returned plan, before and after compiling its
CasADi functions (issue 15; bottleflip_planner/casadi_compile.py).

Plans a few throws with the NLP (fixed targets), then on each trajectory, in
one process and alternating, times:
  - `sx_before`: the check as it was before session 16 (CasADi's SX virtual
    machine; the clearance of every pair at every sample converted to numpy,
    then its minimum; the flight check sampling the trajectory per point);
  - `compiled`: swing_nlp.dense_check and the flight check as they are now
    (compiled functions, the minimum over the pairs taken in the compiled code,
    vectorised sampling).
and asserts that both give the same numbers (the worst ratios and clearances).

Usage: python bench/bench_dense_check.py [--repeats 7] [--out bench/results/dense_check.json]
Prints a table and writes JSON.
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
from bottleflip_planner import casadi_compile  # noqa: E402
from bottleflip_planner.planner_config import default_planner_config  # noqa: E402
from bottleflip_planner.planner_services import PlannerServices  # noqa: E402
from bottleflip_planner.swing import swing_nlp as S  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TARGETS = [(2.1, 0.0, 0.0), (2.2, 30.0, -0.2), (2.6, -45.0, 0.0)]   # distance m, azimuth deg, height m
KEYS = ('max_velocity_ratio', 'max_acceleration_ratio', 'max_torque_ratio', 'max_grasp_ratio',
        'min_position_margin_rad', 'min_clearance_m', 'min_flight_clearance_m')


def dense_check_before(problem, traj, t_release, dt):
    """swing_nlp.dense_check as of commit c974f55 (SX functions, full clearance matrix)."""
    ts = np.unique(np.concatenate([np.arange(0.0, traj.duration + 1e-12, dt), traj.t]))
    Q, QD, QDD = S.sample_knots(traj, ts)
    held = ts <= t_release + 1e-9
    n = len(ts)
    tau_b, tau_f, u2 = (np.asarray(a) for a in problem.check_fn.map(n)(Q.T, QD.T, QDD.T))
    tau = np.where(held[None, :], tau_b, tau_f)
    u = np.sqrt(np.maximum(u2[:, held], 0.0)) if np.any(held) else np.zeros((3, 1))
    res = {'n_samples': int(n),
           'min_position_margin_rad': float(np.min(np.minimum(Q - problem.qlo, problem.qhi - Q))),
           'max_velocity_ratio': float(np.max(np.abs(QD) / problem.vmax)),
           'max_acceleration_ratio': float(np.max(np.abs(QDD) / problem.amax)),
           'max_torque_ratio': float(np.max(np.abs(tau) / problem.tmax[:, None])),
           'max_grasp_ratio': float(u.max()), 'min_clearance_m': np.inf}
    for flag, cf in ((True, problem.clear_b), (False, problem.clear_nb)):
        sel = held == flag
        if np.any(sel):
            D = np.asarray(cf.fn.map(int(sel.sum()))(Q[sel].T))
            res['min_clearance_m'] = min(res['min_clearance_m'], float(D.min()))
    return res


def flight_before(fc, traj, t_release, release, coast_s, dt, horizon_s):
    """FlightClearance.__call__ with its SX function (as at commit c974f55) and,
    as before, the trajectory sampled point by point (added: the sampling's time)."""
    import copy
    old = copy.copy(fc)
    old._fn, old._maps = fc._fn_sx, {}
    tau = np.arange(0.0, horizon_s + 1e-12, dt)
    np.array([traj.sample(min(t_release + t, traj.duration))[0] for t in tau])
    return old(traj, t_release, release, coast_s, dt, horizon_s)


def best_of(f, repeats):
    best, out = math.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--repeats', type=int, default=7)
    ap.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'dense_check.json'))
    a = ap.parse_args()
    sc = load_scenario()
    cfg = default_planner_config()
    ps = PlannerServices(sc, cfg)
    rows = []
    o = S.SwingOptions()
    for d, az, z in TARGETS:
        psi = math.radians(az)
        plan = ps.plan_throw(np.array([d * math.cos(psi), d * math.sin(psi), z]), 1)
        prob = S._problem(sc, S.default_X_GB(), o)
        traj, tr, rel = plan.swing.traj, plan.t_release, plan.release
        args = (o.coast_s, o.flight_check_dt_s, o.flight_check_horizon_s)
        t_old, r_old = best_of(lambda: dense_check_before(prob, traj, tr, o.check_dt_s), a.repeats)
        t_new, r_new = best_of(lambda: S.dense_check(prob, traj, tr, o.check_dt_s), a.repeats)
        f_old, fo = best_of(lambda: flight_before(prob.flight, traj, tr, rel, *args), a.repeats)
        f_new, fr = best_of(lambda: prob.flight(traj, tr, rel, *args), a.repeats)
        r_new.update(fr)
        r_old.update(fo)
        diff = {k: abs(r_old[k] - r_new[k]) for k in KEYS if k in r_old}
        assert max(diff.values()) < 1e-12, diff
        rows.append({'target': [d, az, z], 'n_samples': r_new['n_samples'], 'duration_s': traj.duration,
                     'dense_sx_before_s': t_old, 'dense_compiled_s': t_new, 'flight_sx_before_s': f_old,
                     'flight_compiled_s': f_new, 'max_abs_difference': max(diff.values()),
                     **{k: r_new[k] for k in KEYS}})
    print(f'{"target":>22} {"samples":>7} {"dense SX ms":>11} {"compiled ms":>11} {"x":>5} '
          f'{"flight SX ms":>12} {"compiled ms":>11} {"max |diff|":>10}')
    for r in rows:
        print(f'{str(r["target"]):>22} {r["n_samples"]:7d} {1e3 * r["dense_sx_before_s"]:11.1f} '
              f'{1e3 * r["dense_compiled_s"]:11.1f} {r["dense_sx_before_s"] / r["dense_compiled_s"]:5.1f} '
              f'{1e3 * r["flight_sx_before_s"]:12.1f} {1e3 * r["flight_compiled_s"]:11.1f} '
              f'{r["max_abs_difference"]:10.1e}')
    print('(flight SX: the flight check with the SX function and per-point sampling, as before; best of '
          f'{a.repeats}; casadi_compile status {casadi_compile.status()})')
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, 'w') as f:
        json.dump({'rows': rows, 'repeats': a.repeats, 'compile_status': casadi_compile.status(),
                   'load_average': os.getloadavg()}, f, indent=1)
    print(f'wrote {a.out}')


if __name__ == '__main__':
    main()
