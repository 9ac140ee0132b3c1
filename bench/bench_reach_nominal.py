#!/usr/bin/env python3
"""The release planner's reach passes (arm_nlp._passes, issue 12 item 2) leave
the nominal band alone: random targets at 2.0-2.3 m, azimuth -90..90 deg,
platform height -0.3..0 m (seed 3), each planned by the first attempt with the
passes off (bound_seeds False, no fallback aims: the planner as it was) and on
(packaged), in one process, in the order given by --order. Prints per target
the largest difference of the release configuration, joint velocity and flight
time, the flight time and release velocity differences, and which pass planned it.

Usage: nice -n 10 python bench/bench_reach_nominal.py [--n 10] [--order old_new|new_old]
Writes bench/results/reach_nominal_<order>.json.
"""
from __future__ import annotations

import argparse
import json
import math
import os

import numpy as np

import _paths  # noqa: F401  (workspace packages on sys.path)
from bottleflip_core.scenario import load_scenario  # noqa: E402
from bottleflip_planner.planner_config import default_planner_config  # noqa: E402
from bottleflip_planner.release import ReleaseInfeasible, plan_release_arm  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--n', type=int, default=10)
    ap.add_argument('--seed', type=int, default=3)
    ap.add_argument('--order', default='old_new', choices=['old_new', 'new_old'])
    ap.add_argument('--out', default=None)
    a = ap.parse_args()
    a.out = a.out or os.path.join(ROOT, 'bench', 'results', f'reach_nominal_{a.order}.json')
    sc = load_scenario()
    cfg = default_planner_config()
    new = cfg.release_call_options(cfg.attempts[0])
    old = {**new, 'bound_seeds': False, 'fallback_impact_bias_rad': ()}
    order = [('old', old), ('new', new)] if a.order == 'old_new' else [('new', new), ('old', old)]
    rng = np.random.default_rng(a.seed)
    rows = []
    for _ in range(a.n):
        D, az, z = rng.uniform(2.0, 2.3), rng.uniform(-90, 90), rng.uniform(-0.3, 0.0)
        p = np.array([D * math.cos(math.radians(az)), D * math.sin(math.radians(az)), z])
        res = {}
        for name, o in order:
            try:
                rs = plan_release_arm(sc, p, 1, options=o)
                res[name] = rs
            except ReleaseInfeasible as e:
                res[name] = e.reason
        row = {'distance_m': D, 'azimuth_deg': az, 'z_m': z}
        if all(not isinstance(v, str) for v in res.values()):
            o_, n_ = res['old'], res['new']
            xo = np.concatenate([o_.meta['q_release'], o_.meta['qd_release']])
            xn = np.concatenate([n_.meta['q_release'], n_.meta['qd_release']])
            row.update(max_q_qd_diff=float(np.max(np.abs(xo - xn))),
                       flight_time_diff_s=abs(o_.flight_time - n_.flight_time),
                       velocity_diff_m_s=float(np.max(np.abs(o_.v_WBcm - n_.v_WBcm))),
                       omega_diff_rad_s=float(np.max(np.abs(o_.w_WB - n_.w_WB))),
                       new_pass=n_.meta.get('release_starts'))
            print(f"D {D:.2f} az {az:+5.0f} z {z:+.2f}: max |dq|,|dqd| {row['max_q_qd_diff']:.1e}, "
                  f"|dT| {row['flight_time_diff_s']:.1e} s, |dv| {row['velocity_diff_m_s']:.1e} m/s, "
                  f"|dw| {row['omega_diff_rad_s']:.1e} rad/s (new: {row['new_pass']} starts)", flush=True)
        else:
            row.update({k: (v if isinstance(v, str) else 'planned') for k, v in res.items()})
            print(row, flush=True)
        rows.append(row)
    with open(a.out, 'w') as f:
        json.dump({'rows': rows, 'order': a.order, 'seed': a.seed,
                   'command': f'nice -n 10 python bench/bench_reach_nominal.py --n {a.n} --order {a.order}'},
                  f, indent=1)
    print('wrote', a.out)


if __name__ == '__main__':
    main()
