#!/usr/bin/env python3
"""The impact view's flip error on water bottles, taken back from the impact
at the release's spin (as before session 15) and at the plan's spin at impact
(ReleaseState.impact_spin), against the simulator's truth (scoring only).

Re-evaluates recorded learn-mode throws (records with `impact_seen`, which keep
per frame the tilt seen and the tilt planned). Records made before session 15
planned the tilt at the release's spin; for them the plan's spin at impact is
recomputed as the planner had it, from the planning
scenario of the identified bottle (payload_id.planning_scenario with the
record's payload estimate and fill estimate) and the planned release spin and
flight time (water_flight.water_terms). Prints a table per fill band and
writes JSON.

    python bench/impact_view_water.py RECORDS.jsonl [...] [--out bench/results/impact_view_water.json]
"""
from __future__ import annotations

import argparse
import json
import sys

import _paths  # noqa: F401  (workspace packages on sys.path)
import numpy as np

from bottleflip_core.scenario import load_scenario
from bottleflip_planner.payload_id import planning_scenario
from bottleflip_planner.release.water_flight import water_split, water_terms

BANDS = ((0.3, 0.4), (0.4, 0.5), (0.5, 0.6), (0.6, 0.7))


def rows_of(paths) -> list:
    sc = load_scenario()
    rows = []
    for path in paths:
        with open(path) as f:
            for line in f:
                r = json.loads(line)
                im = r.get('impact_seen')
                pe = r.get('payload_estimate')
                if not im or im.get('true_error_rad') is None or not pe or not r.get('release_planned'):
                    continue
                fill = (r.get('fill_estimate') or {}).get('fill')
                psc = planning_scenario(sc, pe['mass_kg'], pe['com_z_B_m'], True, fill)
                rp = r['release_planned']
                a_imp = float(rp['impact_angle'])
                if 'release_spin_rad_s' in im:      # recorded at the spin at impact (session 15 on)
                    w0, w_imp = float(im['release_spin_rad_s']), float(im['spin_rad_s'])
                    w_frames = w_imp
                else:                               # recorded at the release's spin
                    w0 = w_frames = float(im['spin_rad_s'])
                    w_imp = water_terms(water_split(psc), w0, float(rp['flight_time'])).omega_scale_T * w0
                old, new = [], []
                for fr in im['frames']:
                    if 'theta' not in fr:
                        continue
                    lead = (a_imp - fr['theta_plan']) / w_frames     # s before the impact
                    old.append(fr['theta'] - (a_imp - w0 * lead))
                    new.append(fr['theta'] - (a_imp - w_imp * lead))
                rows.append({'world': r['world']['seed'], 'index': r['index'],
                             'fill': r['world'].get('fill_fraction'), 'spin_ratio': w_imp / w0,
                             'error_release_spin_rad': float(np.median(old)),
                             'error_impact_spin_rad': float(np.median(new)),
                             'true_error_rad': im['true_error_rad']})
    return rows


def stats(rows, key) -> dict:
    d = np.degrees([r[key] - r['true_error_rad'] for r in rows])
    return {'n': len(d), 'median_deg': float(np.median(d)), 'mean_abs_deg': float(np.mean(np.abs(d))),
            'p90_abs_deg': float(np.percentile(np.abs(d), 90))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('records', nargs='+')
    ap.add_argument('--out', default='')
    a = ap.parse_args(argv)
    rows = rows_of(a.records)
    if not rows:
        print('no learn-mode water throws with an impact view in these records')
        return 1
    out = {'command': ' '.join(['python', 'bench/impact_view_water.py'] + (argv or sys.argv[1:])),
           'spin_ratio_median': float(np.median([r['spin_ratio'] for r in rows])), 'bands': []}
    print(f"{len(rows)} throws; spin at impact / at release: median {out['spin_ratio_median']:.3f}")
    print(f"{'fill':>9s} {'n':>4s} | seen - true, release spin: median  mean|.|  p90|.| | at the spin at impact: median  mean|.|  p90|.|")
    for lo, hi in ((0.0, 1.0),) + BANDS:
        sel = [r for r in rows if r['fill'] is not None and lo <= r['fill'] < hi]
        if not sel:
            continue
        old, new = stats(sel, 'error_release_spin_rad'), stats(sel, 'error_impact_spin_rad')
        out['bands'].append({'fill': [lo, hi], 'release_spin': old, 'impact_spin': new})
        name = 'all' if (lo, hi) == (0.0, 1.0) else f'{lo:.1f}-{hi:.1f}'
        print(f"{name:>9s} {len(sel):4d} | {old['median_deg']:+8.2f} {old['mean_abs_deg']:8.2f} {old['p90_abs_deg']:7.2f} deg"
              f" | {new['median_deg']:+8.2f} {new['mean_abs_deg']:8.2f} {new['p90_abs_deg']:7.2f} deg")
    out['rows'] = rows
    if a.out:
        with open(a.out, 'w') as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
