"""Landing model vs PyBullet: spawn the bottle just above the target platform
over a grid of (impact angle, vx, vz, pitch rate) and compare stands/falls.

Run:  nice -n 10 python bench/bench_landing_validation.py [--quick]
Writes bench/results/release_landing_validation.json (the sim grid is reused by
the calibration) and prints agreement per velocity.
"""
import argparse
import json
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
import _paths  # noqa: E402,F401  (workspace packages on sys.path)

from bottleflip_planner.release.flight import BottleParams  # noqa: E402
from free_flight_check import FreeBottleScene, landing_spawn  # noqa: E402
from bottleflip_planner.release.landing import calibrated_outcome  # noqa: E402
from bottleflip_core.scenario import load_scenario  # noqa: E402


def sim_grid(sc, angles_deg, vxs, vzs, ws):
    """List of dicts (a_deg, vx, vz, w, sim_stands, offset_m) from PyBullet."""
    P = BottleParams.from_scenario(sc)
    out = []
    with FreeBottleScene(sc, [1.5, 0.0, 0.0]) as scene:
        for vx in vxs:
            for vz in vzs:
                for w in ws:
                    for a in angles_deg:
                        X, wv, v = landing_spawn([1.5, 0, 0], [1, 0, 0], math.radians(a),
                                                 vx, vz, w, P)
                        r = scene.run(X, wv, v, max_settle_s=2.0)
                        out.append(dict(a_deg=float(a), vx=vx, vz=vz, w=w,
                                        sim_stands=bool(r.upright and r.on_target),
                                        offset_m=float(r.p_W_final[0] - 1.5),
                                        reason=r.reason))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--quick', action='store_true')
    ap.add_argument('--sense', choices=('forward', 'back', 'both'), default='both',
                    help='flip sense of the spawned landings (back = backflip, w < 0)')
    args = ap.parse_args()
    sc = load_scenario()
    P = BottleParams.from_scenario(sc)
    mu = sc.bottle.friction
    t0 = time.time()
    rows = []
    if args.sense in ('forward', 'both'):
        if args.quick:
            angles, vxs, vzs, ws = np.arange(-4, 36, 2.0), [0.5, 1.5], [-2.5, -3.5], [8.0]
        else:
            angles, vxs, vzs, ws = np.arange(-4, 36, 1.0), [0.5, 1.0, 1.5, 2.0], \
                [-2.5, -3.0, -3.5, -4.0], [6.0, 8.0, 9.0]
        rows += sim_grid(sc, angles, vxs, vzs, ws)
    if args.sense in ('back', 'both'):
        # backflips (w < 0): the stable landings are under-rotated, leading edge first (a > 0)
        if args.quick:
            angles, vxs, vzs, ws = np.arange(-10, 50, 3.0), [0.8, 1.5], [-3.5, -4.5], [-6.0]
        else:
            angles, vxs, vzs, ws = np.arange(-10, 50, 1.0), [0.5, 1.0, 1.5, 2.0], \
                [-3.0, -4.0, -5.0], [-4.0, -6.0, -8.0]
        rows += sim_grid(sc, angles, vxs, vzs, ws)
    vxs = sorted({r['vx'] for r in rows})
    vzs = sorted({r['vz'] for r in rows})
    ws = sorted({r['w'] for r in rows})
    for r in rows:
        r['model_stands'] = bool(calibrated_outcome(math.radians(r['a_deg']), r['vx'], r['vz'],
                                                    r['w'], P, mu).stands)
    agree = np.mean([r['sim_stands'] == r['model_stands'] for r in rows])
    print(f'{"vx":>5} {"vz":>5} {"w":>4} {"agree":>6}  sim window (deg)   model window (deg)')
    for vx in vxs:
        for vz in vzs:
            for w in ws:
                sub = [r for r in rows if (r['vx'], r['vz'], r['w']) == (vx, vz, w)]
                if not sub:
                    continue
                ag = np.mean([r['sim_stands'] == r['model_stands'] for r in sub])
                sw = [r['a_deg'] for r in sub if r['sim_stands']]
                mw = [r['a_deg'] for r in sub if r['model_stands']]
                fmt = (lambda x: f'{min(x):5.1f}..{max(x):5.1f}' if x else '   none   ')
                print(f'{vx:5.2f} {vz:5.2f} {w:4.1f} {ag:6.2f}  {fmt(sw)}       {fmt(mw)}')
    print(f'overall agreement {agree:.3f} over {len(rows)} landings, {time.time()-t0:.1f} s')
    os.makedirs(os.path.join(HERE, 'results'), exist_ok=True)
    with open(os.path.join(HERE, 'results', 'release_landing_validation.json'), 'w') as f:
        json.dump(dict(agreement=float(agree), n=len(rows), rows=rows), f, indent=1)


if __name__ == '__main__':
    main()
