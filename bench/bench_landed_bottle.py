#!/usr/bin/env python3
"""Benchmark: the landed bottle seen by the scene camera, against ground truth.

Landings made by physics (bench/tools/landings.py: spawned just above the
platform top or the floor, upright or lying or dropped at the edge, settled)
around targets drawn in the campaign region; the scene camera (scenario
`scene_camera`, depth noise on) renders each, and
bottleflip_perception.landed_bottle finds the bottle in the depth image
alone. Scored against the simulator's bottle pose: status (upright / fallen
/ tilted / not found against the true tilt), base position error, tilt
error, on-platform agreement, fall direction, and how often the error lies
within 2 and 3 of the reported standard deviations.

Usage: python bench/bench_landed_bottle.py [--n 120] [--seed 0]
Prints a table, writes bench/results/landed_bottle.json.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
import _paths  # noqa: E402,F401

from landings import KINDS, make_landing  # noqa: E402

from bottleflip_core.scenario import load_scenario  # noqa: E402
from bottleflip_core.scene_camera import scene_camera_pose  # noqa: E402
from bottleflip_perception.bottle_fit import BottleShape  # noqa: E402
from bottleflip_perception.landed_bottle import (LandedParams, LandingScene, footprint_on_platform,  # noqa: E402
                                                 observe_landed_bottle)
from bottleflip_sim.world import World  # noqa: E402


def true_status(X_WB, prm: LandedParams) -> str:
    tilt = math.degrees(math.acos(np.clip(X_WB[2, 2], -1, 1)))
    if tilt <= prm.upright_tolerance_deg:
        return 'upright'
    return 'fallen' if tilt >= prm.fallen_tilt_deg else 'tilted'


def run(n: int, seed: int, targets=None) -> list:
    """n landings (kinds in turn), each scored; returns the rows."""
    sc = load_scenario()
    world = World(sc)
    shape = BottleShape.from_scenario(sc)
    prm = LandedParams()
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n):
        kind = KINDS[i % len(KINDS)]
        d, az = rng.uniform(1.4, 3.0), math.radians(rng.uniform(-45, 45))
        target = np.array([d * math.cos(az), d * math.sin(az), rng.choice([-0.3, 0.0, 0.0, 0.3])])
        if targets is not None:
            target = np.asarray(targets[i % len(targets)], float)
        world.reset(target_xyz=target, seed=seed * 1000 + i)
        X_true = make_landing(world, rng, kind)
        t0 = time.perf_counter()
        _rgb, depth, _ = world.render_scene_camera()
        t_render = time.perf_counter() - t0
        scene = LandingScene.from_scenario(sc, target)
        t0 = time.perf_counter()
        obs = observe_landed_bottle(depth, world.scene_camera_model, scene_camera_pose(sc, target), scene, shape, prm)
        t_fit = time.perf_counter() - t0
        truth_on = footprint_on_platform(X_true[:3, 3], shape.body_radius, scene) and \
            abs(X_true[2, 3] - target[2]) < 0.03
        row = {'i': i, 'kind': kind, 'target': target.tolist(), 'true_status': true_status(X_true, prm),
               'true_tilt_deg': math.degrees(math.acos(np.clip(X_true[2, 2], -1, 1))),
               'true_p_WB': X_true[:3, 3].tolist(), 'true_on_platform': bool(truth_on),
               'status': obs.status, 'message': obs.message, 'render_s': t_render, 'perceive_s': t_fit}
        if obs.found:
            e = np.asarray(obs.p_W_base) - X_true[:3, 3]
            row.update(position_error_m=float(np.linalg.norm(e[:2])), position_std_m=obs.position_std_m,
                       tilt_deg=math.degrees(obs.tilt_rad), tilt_std_deg=math.degrees(obs.tilt_std_rad),
                       tilt_error_deg=abs(math.degrees(obs.tilt_rad) - row['true_tilt_deg']),
                       on_platform=bool(obs.on_platform), n_points=obs.n_points)
            if obs.fall_direction_W is not None and row['true_tilt_deg'] >= 30:
                a = X_true[:3, 2].copy()
                a[2] = 0
                a /= np.linalg.norm(a)
                row['fall_direction_error_deg'] = math.degrees(math.acos(np.clip(a @ obs.fall_direction_W, -1, 1)))
        rows.append(row)
    world.close()
    return rows


def summarize(rows: list) -> dict:
    def q(xs, p):
        return float(np.percentile(xs, p)) if xs else None
    out = {'n': len(rows)}
    groups = {'all': rows}
    for k in KINDS:
        groups[k] = [r for r in rows if r['kind'] == k]
    for name, rs in groups.items():
        found = [r for r in rs if 'position_error_m' in r]
        pe = [r['position_error_m'] for r in found]
        te = [r['tilt_error_deg'] for r in found]
        fe = [r['fall_direction_error_deg'] for r in found if 'fall_direction_error_deg' in r]
        z = [r['position_error_m'] / max(r['position_std_m'] * math.sqrt(2), 1e-9) for r in found]
        out[name] = {
            'n': len(rs), 'found': len(found),
            'status_correct': sum(r['status'] == r['true_status'] for r in rs),
            'upright_agree': sum((r['status'] == 'upright') == (r['true_status'] == 'upright') for r in rs),
            'on_platform_agree': sum(r.get('on_platform', False) == r['true_on_platform'] for r in rs),
            'position_error_mm_median': None if not pe else 1e3 * q(pe, 50),
            'position_error_mm_p95': None if not pe else 1e3 * q(pe, 95),
            'position_error_mm_max': None if not pe else 1e3 * max(pe),
            'tilt_error_deg_median': q(te, 50), 'tilt_error_deg_p95': q(te, 95),
            'tilt_error_deg_max': None if not te else max(te),
            'fall_direction_error_deg_p95': q(fe, 95),
            'within_2sd': None if not z else float(np.mean(np.array(z) <= 2)),
            'within_3sd': None if not z else float(np.mean(np.array(z) <= 3)),
        }
    out['render_s_median'] = q([r['render_s'] for r in rows], 50)
    out['perceive_s_median'] = q([r['perceive_s'] for r in rows], 50)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--n', type=int, default=120)
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'landed_bottle.json'))
    args = ap.parse_args(argv)
    rows = run(args.n, args.seed)
    s = summarize(rows)
    hdr = (f"{'group':<12} {'n':>4} {'found':>5} {'status':>6} {'upright':>7} {'on-plat':>7} "
           f"{'pos med/p95/max mm':>20} {'tilt med/p95/max deg':>22} {'fall p95':>8} {'<=2sd':>6} {'<=3sd':>6}")
    print(hdr)
    for name in ('all',) + KINDS:
        g = s[name]

        def f(v, fmt='.1f'):
            return '-' if v is None else format(v, fmt)
        print(f"{name:<12} {g['n']:>4} {g['found']:>5} {g['status_correct']:>6} {g['upright_agree']:>7} "
              f"{g['on_platform_agree']:>7} {f(g['position_error_mm_median']):>6}/{f(g['position_error_mm_p95'])}/"
              f"{f(g['position_error_mm_max'])} {f(g['tilt_error_deg_median']):>8}/{f(g['tilt_error_deg_p95'])}/"
              f"{f(g['tilt_error_deg_max'])} {f(g['fall_direction_error_deg_p95']):>8} "
              f"{f(g['within_2sd'], '.2f'):>6} {f(g['within_3sd'], '.2f'):>6}")
    print(f"render {s['render_s_median'] * 1e3:.0f} ms, perception {s['perceive_s_median'] * 1e3:.0f} ms (median)")
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, 'w') as fh:
        json.dump({'command': ' '.join(['python', 'bench/bench_landed_bottle.py'] + (argv or sys.argv[1:])),
                   'summary': s, 'rows': rows}, fh, indent=1)
    print('wrote', args.out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
