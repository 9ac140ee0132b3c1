#!/usr/bin/env python3
"""The release pitch-rate bias of campaigns in randomised worlds, and what it goes with.

    python bench/release_bias.py RUN [RUN ...] [--nominal RUN] [--out F.json]

RUN: `evaluate.py --out` directories (records.jsonl) of randomised-world
campaigns; --nominal: one of the nominal world to compare with. Over the
executed throws (an outcome and both release states recorded) it prints and
writes:
- the signed pitch-rate error |w| actual - |w| planned at the bottle's
  separation from the pads (rad/s): mean, sd, and its mean over falls and
  over successes;
- the flip angle (deg) of the falls (how many below 300, 300-310, >= 310)
  and of the successes (median, 5th / 95th percentile);
- the correlation of that error with each drawn world quantity, and a
  least-squares fit error ~ 1 + gripper speed + COM height + inertia + pad
  friction + mass (deviations from the nominal values), with its R^2.
"""
from __future__ import annotations

import argparse
import json
import math
import os

import numpy as np

NOMINAL = {'gripper_speed_m_s': 0.42, 'bottle_com_z_m': 0.03, 'inertia': 0.00105, 'pad_friction': 1.0,
           'bottle_mass_kg': 0.5}
QUANTITIES = ('gripper_speed_m_s', 'bottle_com_z_m', 'pad_friction', 'bottle_mass_kg', 'release_latency_s',
              'restitution', 'platform_friction', 'fill_fraction')


def load(runs) -> list:
    out = []
    for run in runs:
        with open(os.path.join(run, 'records.jsonl')) as f:
            out += [json.loads(line) for line in f if line.strip()]
    return out


def pitch_rate_error(r) -> float | None:
    """|w| at separation minus the planned |w|, rad/s (None: not executed)."""
    a, p = r.get('release_actual'), r.get('release_planned')
    if not r.get('outcome') or not a or not p:
        return None
    return float(np.linalg.norm(a['w_WB']) - np.linalg.norm(p['w_WB']))


def flips_deg(recs) -> np.ndarray:
    return np.array([math.degrees(r['outcome']['flip_angle']) for r in recs])


def summary(recs: list) -> dict:
    ex = [r for r in recs if pitch_rate_error(r) is not None]
    dw = np.array([pitch_rate_error(r) for r in ex])
    ok = np.array([bool(r['success']) for r in ex])
    out = {'throws': len(recs), 'executed': len(ex), 'successes': int(sum(bool(r['success']) for r in recs)),
           'pitch_rate_error_rad_s': {'mean': float(dw.mean()), 'sd': float(dw.std()),
                                      'mean_successes': float(dw[ok].mean()) if ok.any() else None,
                                      'mean_falls': None}}
    falls = [r for r in ex if r.get('failure_reason') == 'fell_over']
    if falls:
        f = flips_deg(falls)
        out['pitch_rate_error_rad_s']['mean_falls'] = float(np.mean([pitch_rate_error(r) for r in falls]))
        out['falls_flip_deg'] = {'n': len(falls), 'below_300': int((f < 300).sum()),
                                 '300_310': int(((f >= 300) & (f < 310)).sum()), 'at_least_310': int((f >= 310).sum()),
                                 'median': float(np.median(f))}
    succ = [r for r in ex if r['success']]
    if succ:
        f = flips_deg(succ)
        out['successes_flip_deg'] = {'median': float(np.median(f)), 'p5': float(np.percentile(f, 5)),
                                     'p95': float(np.percentile(f, 95))}
    if ex and ex[0].get('world'):
        w = [r['world'] for r in ex]
        corr = {k: float(np.corrcoef([x[k] for x in w], dw)[0, 1]) for k in QUANTITIES if k in w[0]}
        corr['inertia'] = float(np.corrcoef([x['bottle_inertia_com_kg_m2'][0] for x in w], dw)[0, 1])
        for j in range(7):
            corr[f'joint_friction_{j + 1}'] = float(np.corrcoef([x['joint_friction_nm'][j] for x in w], dw)[0, 1])
        out['correlation_with_pitch_rate_error'] = corr
        cols = [np.ones(len(w)),
                np.array([x['gripper_speed_m_s'] for x in w]) - NOMINAL['gripper_speed_m_s'],
                (np.array([x['bottle_com_z_m'] for x in w]) - NOMINAL['bottle_com_z_m']) * 1e3,
                (np.array([x['bottle_inertia_com_kg_m2'][0] for x in w]) / NOMINAL['inertia'] - 1.0) * 100.0,
                np.array([x['pad_friction'] for x in w]) - NOMINAL['pad_friction'],
                (np.array([x['bottle_mass_kg'] for x in w]) - NOMINAL['bottle_mass_kg']) * 1e3]
        A = np.column_stack(cols)
        c = np.linalg.lstsq(A, dw, rcond=None)[0]
        res = dw - A @ c
        out['linear_fit'] = {'terms': ['1 (rad/s at the nominal values)', 'gripper speed (per m/s)',
                                       'COM height (per mm)', 'inertia (per %)', 'pad friction (per unit)',
                                       'mass (per g)'],
                             'coefficients': [float(v) for v in c],
                             'r2': float(1.0 - (res ** 2).sum() / ((dw - dw.mean()) ** 2).sum())}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('runs', nargs='+')
    ap.add_argument('--nominal', default='')
    ap.add_argument('--out', default='')
    a = ap.parse_args()
    report = {'runs': a.runs, 'randomised': summary(load(a.runs))}
    if a.nominal:
        report['nominal_run'] = a.nominal
        report['nominal'] = summary(load([a.nominal]))
    for name in ('randomised', 'nominal'):
        s = report.get(name)
        if not s:
            continue
        e = s['pitch_rate_error_rad_s']
        print(f"{name:10s} executed {s['executed']:4d}  landed {s['successes']:4d}/{s['throws']}  pitch-rate error "
              f"mean {e['mean']:+.3f} sd {e['sd']:.3f} rad/s (successes {e['mean_successes']:+.3f}"
              + (f", falls {e['mean_falls']:+.3f})" if e['mean_falls'] is not None else ')'))
        if 'falls_flip_deg' in s:
            f = s['falls_flip_deg']
            print(f"{'':10s} falls {f['n']}: flip < 300 deg {f['below_300']}, 300-310 {f['300_310']}, "
                  f">= 310 {f['at_least_310']} (median {f['median']:.1f} deg)")
        if 'successes_flip_deg' in s:
            f = s['successes_flip_deg']
            print(f"{'':10s} successes' flip median {f['median']:.1f} deg (p5 {f['p5']:.1f}, p95 {f['p95']:.1f})")
    r = report['randomised']
    if 'correlation_with_pitch_rate_error' in r:
        print('correlation of the pitch-rate error with the drawn world:')
        for k, v in sorted(r['correlation_with_pitch_rate_error'].items(), key=lambda kv: -abs(kv[1])):
            print(f'  {k:24s} {v:+.2f}')
        fit = r['linear_fit']
        print('linear fit:', ', '.join(f'{t}: {c:+.4f}' for t, c in zip(fit['terms'], fit['coefficients'])),
              f"R^2 {fit['r2']:.2f}")
    if a.out:
        with open(a.out, 'w') as f:
            json.dump(report, f, indent=1)
        print('written:', a.out)


if __name__ == '__main__':
    main()
