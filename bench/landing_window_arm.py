#!/usr/bin/env python3
"""Landing window of arm-thrown bottles against the landing model's window.

    python bench/landing_window_arm.py bench/results/campaign200 [more campaign dirs]

For every throw of the campaigns that reached the platform, the bottle's
actual state when it left the pads (records' release_actual) is flown with the
exact free-flight model to the platform plane: impact angle (deg, + = under-
rotated for these backflips, the replay convention below) and the landing
state, and the calibrated model's stable window for that landing state. The
outcome (stood / fell over / wrong flip count) is the simulator's. Prints,
per 2-degree bin of the impact angle measured from the model window's edges,
how many stood, and writes JSON (default bench/results/landing_window_arm.json).

Angles here use flight.tilt_about_flip_axis with the throw direction: the
model's planned impact angles (ReleaseState.impact_angle) have the opposite
sign for backflips.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
import _paths  # noqa: E402,F401  (workspace packages on sys.path)

import numpy as np  # noqa: E402

from bottleflip_planner.release import landing  # noqa: E402
from bottleflip_planner.release.flight import BottleParams, impact  # noqa: E402
from bottleflip_core.scenario import load_scenario  # noqa: E402


def _X(state) -> np.ndarray:
    z = np.asarray(state['z_B'], float)
    z /= np.linalg.norm(z)
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    X = np.eye(4)
    X[:3, :3] = np.c_[x, np.cross(z, x), z]     # the bottle is axisymmetric: any x_B will do
    X[:3, 3] = state['p_WB']
    return X


def replay(state, z_t, params):
    """Impact angle (deg), flip (deg) and model window (deg, same convention) of
    the free flight from `state` to the plane z = z_t, or None."""
    im = impact(_X(state), np.asarray(state['w_WB'], float), np.asarray(state['v_WBcm'], float), z_t, params)
    if im is None:
        return None
    d = im.d_W
    a = np.cross([0.0, 0.0, 1.0], d)
    s = im.state
    win = landing.stable_window(float(s.v_WBcm @ d), float(s.v_WBcm[2]), float(s.w_WB @ a), params)
    return {'impact_deg': math.degrees(im.impact_angle), 'flip_deg': abs(math.degrees(im.flip_angle)),
            'window_deg': None if win is None else [math.degrees(win[0]), math.degrees(win[1])]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('campaigns', nargs='+')
    ap.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'landing_window_arm.json'))
    args = ap.parse_args(argv)
    params = BottleParams.from_scenario(load_scenario())
    rows = []
    for d in args.campaigns:
        with open(os.path.join(d, 'records.jsonl')) as f:
            for line in f:
                r = json.loads(line)
                reason = r.get('failure_reason') or 'ok'
                if reason not in ('ok', 'fell_over', 'wrong_flip_count') or not r.get('release_actual'):
                    continue
                rp = replay(r['release_actual'], r['target'][2], params)
                if rp is None or rp['window_deg'] is None:
                    continue
                lo, hi = rp['window_deg']
                rows.append({'campaign': d, 'index': r['index'], 'outcome': reason,
                             'stood': reason in ('ok', 'wrong_flip_count'), **rp,
                             'above_model_lo_deg': rp['impact_deg'] - lo,
                             'below_model_hi_deg': hi - rp['impact_deg']})
    if not rows:
        raise SystemExit('landing_window_arm: no landed throws with an actual release in these records')

    def table(key, title):
        print(f'\n{title}')
        print(f'{"bin (deg)":>12} {"throws":>7} {"stood":>6} {"rate":>6}')
        xs = np.array([r[key] for r in rows])
        out = []
        for b0 in np.arange(math.floor(xs.min() / 2) * 2, xs.max() + 2, 2.0):
            sel = [r for r in rows if b0 <= r[key] < b0 + 2]
            if not sel:
                continue
            k = sum(r['stood'] for r in sel)
            out.append({'bin_deg': [float(b0), float(b0 + 2)], 'throws': len(sel), 'stood': k})
            print(f'{b0:>5.0f}..{b0 + 2:<5.0f} {len(sel):>7} {k:>6} {k / len(sel):>6.0%}')
        return out
    over = table('above_model_lo_deg', 'impact angle above the model window\'s over-rotated edge (lo)')
    under = table('below_model_hi_deg', 'impact angle below the model window\'s under-rotated edge (hi)')
    flip_fail = [r for r in rows if r['outcome'] == 'wrong_flip_count']
    result = {'command': ' '.join(['python', 'bench/landing_window_arm.py'] + (argv or sys.argv[1:])),
              'throws': len(rows), 'stood': sum(r['stood'] for r in rows),
              'wrong_flip_count': len(flip_fail), 'by_distance_from_lo': over, 'by_distance_from_hi': under,
              'rows': rows}
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, 'w') as f:
        json.dump(result, f, indent=1)
    print(f'\n{len(rows)} landed throws, {result["stood"]} stood; written: {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
