#!/usr/bin/env python3
"""Where sliding-water bottles stand: the simulator's landings against the
landing model's stable window, per fill.

    python bench/water_landing_window.py RECORDS.jsonl [more] [--out F]

For every throw of water campaigns (records with the world's true fill) whose
bottle first touched the target platform, the landing state is rebuilt from
the bottle's actual state when it left the pads (records' release_actual):
the COM velocity at impact from the ballistic flight (the water does not
change it), the pitch rate at impact from the sliding water's free flight
(sloshing_water.planar_flight with the world's true mass split), the impact
angle from the simulator (outcome.impact_angle, scoring data, sign as the
planner's ReleaseState.impact_angle: - = under-rotated for these
backflips). The calibrated landing model's stable window
(release/landing.stable_window) is evaluated for two bottles:

  rest    the rigid totals with the water settled low (what the release
          planner checks a water plan's landing with today: arm_nlp's
          stable_window_near with the rest COM and inertia)
  impact  the COM height and transverse inertia with the water where the
          free flight has it at impact (SloshSplit.com_z, transverse_inertia)

Prints, per fill bin, the stand rate in 3-degree bins of the impact angle and
how often each model's window got the outcome right, and writes JSON.
Scoring data only: nothing here feeds a planner.
"""
from __future__ import annotations

import argparse
import collections
import dataclasses
import json
import math
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
import _paths  # noqa: E402,F401  (workspace packages on sys.path)

import numpy as np  # noqa: E402

from bottleflip_executive.campaign import read_records  # noqa: E402
from bottleflip_core.scenario import load_scenario  # noqa: E402
from bottleflip_core.sloshing_water import planar_flight, slides, split_mass  # noqa: E402
from bottleflip_planner.release import landing  # noqa: E402
from bottleflip_planner.release.flight import BottleParams  # noqa: E402

G = 9.81


def _truth_bottle(nominal, rec):
    """The world's bottle (its scenario overrides, scoring only)."""
    ov = (rec.get('world') or {}).get('overrides') or {}
    return nominal.with_overrides({'bottle': ov.get('bottle', {})}).bottle if ov else None


def landing_row(nominal, rec):
    """One landed water throw: fill, impact angle (deg), stood, and the two
    models' windows (deg) and verdicts; None when it cannot be rebuilt."""
    o = rec.get('outcome') or {}
    ra = rec.get('release_actual')
    if not o or not ra or o.get('impact_angle') is None or o.get('first_impact_with') != 'target':
        return None
    b = _truth_bottle(nominal, rec)
    if b is None or b.water.model != 'slosh':
        return None
    split = split_mass(b)
    v = np.asarray(ra['v_WBcm'], float)
    w = np.asarray(ra['w_WB'], float)
    d = np.array([v[0], v[1], 0.0])
    d /= np.linalg.norm(d)
    axis = np.cross([0.0, 0.0, 1.0], d)          # the flip axis of the replay convention
    T = float(o['flight_time'])
    w0 = float(w @ axis)
    vx, vz = float(v @ d), float(v[2] - G * T)
    if slides(split) and split.travel_m > 0:
        f = planar_flight(split, w0, T)
        w_T, s_T = math.copysign(f.omega_rad_s, w0), f.s_m
    else:
        w_T, s_T = w0, 0.0
    rest = dataclasses.replace(BottleParams.from_scenario(nominal), mass_kg=float(b.mass_kg),
                               com_z_m=float(b.com_z_m), inertia_com_kg_m2=tuple(b.inertia_com_kg_m2))
    I_T = split.transverse_inertia(s_T) if slides(split) else rest.inertia_com_kg_m2[1]
    at_impact = dataclasses.replace(rest, com_z_m=float(split.com_z(s_T)),
                                    inertia_com_kg_m2=(I_T, I_T, rest.inertia_com_kg_m2[2]))
    a = -float(o['impact_angle'])                 # the replay convention (landing_window_arm.py)
    stood = bool(o.get('upright')) and bool(o.get('on_target'))
    row = {'world': (rec.get('world') or {}).get('seed'), 'index': rec.get('index'),
           'fill': float(b.water.fill_fraction), 'impact_deg': -math.degrees(a), 'stood': stood,
           'vx': vx, 'vz': vz, 'w_T': w_T, 's_T_m': s_T}
    for name, params in (('rest', rest), ('impact', at_impact)):
        win = landing.stable_window(vx, vz, w_T, params)
        row[f'{name}_window_deg'] = None if win is None else sorted([-math.degrees(win[0]), -math.degrees(win[1])])
        row[f'{name}_stands'] = bool(landing.calibrated_outcome(a, vx, vz, w_T, params).stands)
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('records', nargs='+')
    ap.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'water_landing_window.json'))
    ap.add_argument('--fill-bin', type=float, default=0.1)
    args = ap.parse_args(argv)
    nominal = load_scenario()
    rows = []
    for path in args.records:
        for rec in read_records(path):
            r = landing_row(nominal, rec)
            if r is not None:
                rows.append(dict(r, records=path))
    if not rows:
        raise SystemExit('water_landing_window: no landed water throws in these records')
    fb = args.fill_bin
    by_fill = collections.defaultdict(list)
    for r in rows:
        by_fill[round(math.floor(r['fill'] / fb) * fb, 3)].append(r)
    summary = []
    print(f'{"fill":>9} {"throws":>6} {"stood":>5}  stand rate by impact angle (deg, 3-deg bins)   '
          f'model right: rest / impact')
    for f0 in sorted(by_fill):
        sel = by_fill[f0]
        bins = collections.Counter()
        stood = collections.Counter()
        for r in sel:
            k = int(math.floor(r['impact_deg'] / 3.0) * 3)
            bins[k] += 1
            stood[k] += r['stood']
        text = ' '.join(f'{k:+d}:{stood[k]}/{bins[k]}' for k in sorted(bins))
        right = {m: sum(r[f'{m}_stands'] == r['stood'] for r in sel) for m in ('rest', 'impact')}
        win = {m: [round(float(np.median([r[f'{m}_window_deg'][i] for r in sel if r[f'{m}_window_deg']])), 1)
                   for i in (0, 1)] if any(r[f'{m}_window_deg'] for r in sel) else None
               for m in ('rest', 'impact')}
        stood_angles = [r['impact_deg'] for r in sel if r['stood']]
        summary.append({'fill': [f0, f0 + fb], 'throws': len(sel), 'stood': sum(r['stood'] for r in sel),
                        'bins': {str(k): [stood[k], bins[k]] for k in sorted(bins)},
                        'model_right': right, 'median_window_deg': win,
                        'stood_impact_deg_range': [min(stood_angles), max(stood_angles)] if stood_angles else None})
        print(f'{f0:.2f}-{f0 + fb:.2f} {len(sel):>6} {sum(r["stood"] for r in sel):>5}  {text}')
        print(f'{"":>24}median window rest {win["rest"]}, impact {win["impact"]}; '
              f'right {right["rest"]}/{len(sel)} rest, {right["impact"]}/{len(sel)} impact')
    out = {'command': ' '.join(['python', 'bench/water_landing_window.py'] + list(argv or sys.argv[1:])),
           'throws': len(rows), 'by_fill': summary, 'rows': rows}
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, 'w') as f:
        json.dump(out, f, indent=1)
    print(f'{len(rows)} landed water throws; written: {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
