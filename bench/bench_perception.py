#!/usr/bin/env python3
"""Benchmark: cap detection from the home view, model fit vs the paper's method.

Scenes rendered with PyBullet (TinyRenderer, depth noise on): robot at
home_q (camera pose by forward kinematics, finger tips in view), both
platforms, the floor and the bottle

* `upright`: >= 100 random placements on the start platform (xy offset
  uniform in +-random_xy_offset_m, random yaw);
* `upright_no_robot`: the same placements with the robot removed from the
  scene (the closest point is then the cap: the paper's assumption holds);
* `tipped`: leaning 10-35 deg on the base rim in a random direction, or lying;
* `perturbed_view`: upright, arm joints perturbed +-0.1 rad from home_q (the
  cap can leave the image: 'not visible' is then the right answer);
* `noise_x3`: upright, three times the depth noise, 5 % dropouts.

Both detectors run on the same images. Prints a table, writes
bench/results/perception.json.

Usage: python bench/bench_perception.py [--n 100] [--seed 0]
(PYTHONPATH: ros_ws/src/bottleflip_sim, ros_ws/src/bottleflip_perception)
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
sys.path.insert(0, os.path.join(ROOT, 'ros_ws/src/bottleflip_perception/test'))

from perception_scene import PerceptionScene, R_axis_angle, X_from  # noqa: E402

from bottleflip_perception.cap_detector import OK, detect_cap, load_detector_params  # noqa: E402
from bottleflip_perception.paper_baseline import detect_cap_paper  # noqa: E402


def placements(sc, n, rng, kind):
    """List of X_WB (4x4) ground-truth bottle poses."""
    a = sc.bottle.random_xy_offset_m
    out = []
    for _ in range(n):
        dx, dy = rng.uniform(-a, a, 2)
        yaw = rng.uniform(-np.pi, np.pi)
        Rz = R_axis_angle([0, 0, 1], yaw)
        base = sc.p_W_start + [dx, dy, 0.0]
        if kind == 'upright':
            out.append(X_from(Rz, base))
        else:
            r = sc.bottle.body_radius_m
            if rng.random() < 0.3:   # lying on its side, cap in a random horizontal direction
                R = Rz @ R_axis_angle([1, 0, 0], np.pi / 2)
                c = base + [0, 0, r] - R[:, 2] * 0.09   # centre the bottle on the offset
                out.append(X_from(R, c))
            else:                    # leaning on the base rim
                tilt = rng.uniform(np.radians(10), np.radians(35))
                R = Rz @ R_axis_angle([1, 0, 0], tilt)
                out.append(X_from(R, base + [0, 0, r * np.sin(tilt)]))
    return out


def stats(x):
    x = np.asarray([v for v in x if np.isfinite(v)], float)
    if len(x) == 0:
        return dict(n=0, median=None, p95=None, max=None, mean=None)
    return dict(n=int(len(x)), median=float(np.median(x)), p95=float(np.percentile(x, 95)),
                max=float(np.max(x)), mean=float(np.mean(x)))


def run_set(scene, poses, params, rng, label, qs=None):
    rows = []
    for i, X_WB in enumerate(poses):
        if qs is not None:
            scene.set_q(qs[i])
        scene.place_bottle(X_WB)
        _, depth = scene.render(rng=rng, noise=True)
        truth = scene.p_W_cap_true()
        axis_true = X_WB[:3, 2]
        c0 = time.process_time()
        ours = detect_cap(depth, scene.model, scene.X_WC, scene.shape, params)
        c1 = time.process_time()
        paper = detect_cap_paper(depth, scene.model, scene.X_WC)
        c2 = time.process_time()
        row = dict(set=label, p_W_cap_true=truth.tolist(),
                   tilt_true_deg=float(np.degrees(np.arccos(np.clip(axis_true[2], -1, 1)))),
                   ours_status=int(ours.status), ours_message=ours.message,
                   touches_border=bool(ours.extra.get('touches_border', False)),
                   cap_points=int(ours.cap_points), bottle_points=int(ours.bottle_points),
                   ours_time_ms=1000 * ours.timing_s, paper_time_ms=1000 * paper.timing_s,
                   ours_cpu_ms=1000 * (c1 - c0), paper_cpu_ms=1000 * (c2 - c1))
        if ours.p_W_cap is not None and ours.status == OK:
            e = ours.p_W_cap - truth
            row.update(ours_err_mm=1000 * float(np.linalg.norm(e)), ours_err_xy_mm=1000 * float(np.hypot(e[0], e[1])),
                       ours_err_z_mm=1000 * float(e[2]),
                       ours_tilt_err_deg=float(np.degrees(np.arccos(np.clip(ours.axis_W @ axis_true, -1, 1)))),
                       ours_sd_mm=1000 * float(np.sqrt(np.trace(ours.cov_cap))),
                       ours_mahalanobis=float(np.sqrt(e @ np.linalg.solve(ours.cov_cap, e))))
        else:
            row.update(ours_err_mm=float('nan'))
        if paper.p_W_cap is not None:
            e = paper.p_W_cap - truth
            row.update(paper_err_mm=1000 * float(np.linalg.norm(e)),
                       paper_err_xy_mm=1000 * float(np.hypot(e[0], e[1])), paper_err_z_mm=1000 * float(e[2]))
        else:
            row.update(paper_err_mm=float('nan'))
        rows.append(row)
    return rows


def summarise(rows):
    n = len(rows)
    ok = [r for r in rows if r['ours_status'] == OK]
    return dict(
        frames=n,
        ours_ok_fraction=len(ok) / n if n else 0.0,
        not_visible_fraction=float(np.mean([r['ours_status'] == 1 for r in rows])) if n else 0.0,
        bottle_at_image_border_fraction=float(np.mean([r['touches_border'] for r in rows])) if n else 0.0,
        ours_err_mm=stats([r['ours_err_mm'] for r in rows]),
        ours_err_xy_mm=stats([r.get('ours_err_xy_mm', np.nan) for r in rows]),
        ours_err_z_mm=stats([abs(r.get('ours_err_z_mm', np.nan)) for r in rows]),
        ours_tilt_err_deg=stats([r.get('ours_tilt_err_deg', np.nan) for r in rows]),
        ours_time_ms=stats([r['ours_time_ms'] for r in rows]),
        ours_cpu_ms=stats([r['ours_cpu_ms'] for r in rows]),
        paper_cpu_ms=stats([r['paper_cpu_ms'] for r in rows]),
        ours_within_3sigma=float(np.mean([r.get('ours_mahalanobis', np.inf) < 3.0 for r in ok])) if ok else 0.0,
        paper_err_mm=stats([r['paper_err_mm'] for r in rows]),
        paper_err_xy_mm=stats([r.get('paper_err_xy_mm', np.nan) for r in rows]),
        paper_within_5mm=float(np.mean([r['paper_err_mm'] < 5.0 for r in rows])) if n else 0.0,
        ours_within_5mm=float(np.mean([r['ours_err_mm'] < 5.0 for r in rows])) if n else 0.0,
        paper_time_ms=stats([r['paper_time_ms'] for r in rows]),
    )


def fmt(s, key='median'):
    v = s.get(key)
    return '   -  ' if v is None else f'{v:7.2f}'


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--n', type=int, default=100, help='upright placements (>= 100 for the report)')
    ap.add_argument('--n-tipped', type=int, default=30)
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'perception.json'))
    args = ap.parse_args(argv)

    params = load_detector_params()
    t0 = time.time()
    scene = PerceptionScene()
    sc = scene.sc
    rng = np.random.default_rng(args.seed)
    upright = placements(sc, args.n, rng, 'upright')
    tipped = placements(sc, args.n_tipped, rng, 'tipped')
    rows = run_set(scene, upright, params, np.random.default_rng(args.seed + 1), 'upright')
    rows += run_set(scene, tipped, params, np.random.default_rng(args.seed + 2), 'tipped')
    # Off-home views: every arm joint perturbed by up to +-0.1 rad (the cap
    # may leave the image: then 'not visible' is the right answer).
    n_v = args.n // 2
    qs = [sc.home_q + rng.uniform(-0.1, 0.1, 7) for _ in range(n_v)]
    rows += run_set(scene, upright[:n_v], params, np.random.default_rng(args.seed + 3), 'perturbed_view', qs)
    scene.set_q(sc.home_q)
    # Three times the depth noise and 5 % dropouts.
    m0 = scene.model
    saved = (m0.sigma_base_m, m0.sigma_quad_per_m, m0.dropout_fraction)
    m0.sigma_base_m, m0.sigma_quad_per_m, m0.dropout_fraction = 3 * saved[0], 3 * saved[1], 0.05
    rows += run_set(scene, upright[:n_v], params, np.random.default_rng(args.seed + 4), 'noise_x3')
    m0.sigma_base_m, m0.sigma_quad_per_m, m0.dropout_fraction = saved
    scene.close()
    scene = PerceptionScene(with_robot=False)
    rows += run_set(scene, upright, params, np.random.default_rng(args.seed + 1), 'upright_no_robot')
    scene.close()

    sets = ('upright', 'upright_no_robot', 'tipped', 'perturbed_view', 'noise_x3')
    summary = {s: summarise([r for r in rows if r['set'] == s]) for s in sets}
    m = scene.model
    print(f'\nbench_perception: {args.n} upright + {args.n_tipped} tipped placements, '
          f'{m.width}x{m.height}, depth noise on, home_q camera ({time.time() - t0:.0f} s)\n')
    hdr = (f'{"set":18s} {"method":7s} {"ok %":>6s} {"err med":>8s} {"err p95":>8s} {"err max":>8s} '
           f'{"xy med":>8s} {"<5mm %":>7s} {"tilt med":>8s} {"ms med":>7s} {"ms p95":>7s} {"cpu med":>7s}')
    print(hdr)
    print('-' * len(hdr))
    for s in sets:
        S = summary[s]
        print(f'{s:18s} {"model":7s} {100 * S["ours_ok_fraction"]:6.1f} {fmt(S["ours_err_mm"])}  '
              f'{fmt(S["ours_err_mm"], "p95")}  {fmt(S["ours_err_mm"], "max")}  {fmt(S["ours_err_xy_mm"])}  '
              f'{100 * S["ours_within_5mm"]:6.1f}  {fmt(S["ours_tilt_err_deg"])}  {fmt(S["ours_time_ms"])} '
              f'{fmt(S["ours_time_ms"], "p95")} {fmt(S["ours_cpu_ms"])}')
        print(f'{"":18s} {"paper":7s} {"":>6s} {fmt(S["paper_err_mm"])}  {fmt(S["paper_err_mm"], "p95")}  '
              f'{fmt(S["paper_err_mm"], "max")}  {fmt(S["paper_err_xy_mm"])}  {100 * S["paper_within_5mm"]:6.1f}  '
              f'{"   -  ":>7s}  {fmt(S["paper_time_ms"])} {fmt(S["paper_time_ms"], "p95")} {fmt(S["paper_cpu_ms"])}')
    u = summary['upright']
    print(f'\nupright: model-fit cap error median {u["ours_err_mm"]["median"]:.2f} mm (bound 2), '
          f'p95 {u["ours_err_mm"]["p95"]:.2f} mm (bound 5), time median {u["ours_time_ms"]["median"]:.1f} ms wall, '
          f'{u["ours_cpu_ms"]["median"]:.1f} ms CPU (bound 30; wall time grows with the load of the shared '
          f'machine, load average {os.getloadavg()[0]:.1f}); errors within 3 sigma of the reported covariance: '
          f'{100 * u["ours_within_3sigma"]:.0f} %')
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, 'w') as f:
        json.dump(dict(bench='perception', n_upright=args.n, n_tipped=args.n_tipped, seed=args.seed,
                       resolution=[m.width, m.height], camera=sc.camera.to_dict(), home_q=sc.home_q.tolist(),
                       bounds=dict(err_median_mm=2.0, err_p95_mm=5.0, time_ms=30.0),
                       load_average=list(os.getloadavg()),
                       summary=summary, frames=rows), f, indent=1)
    print(f'wrote {args.out}')


if __name__ == '__main__':
    main()
