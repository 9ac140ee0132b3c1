#!/usr/bin/env python3
"""The measured release scatter: the actual release state (the bottle when it
last touched the fingers) against the planned one (carried along its
ballistic flight by the few ms between them, campaign.release_error's
convention), in the throw frame of each record: COM velocity along the throw
(horizontal, m/s), up (m/s), across (m/s), and the pitch rate about the
planned flip axis (rad/s; + = more flip). Mean, standard deviation and the
covariance of (along, up, pitch rate), the input of robust aiming
(release/robust_aim.py, planner.yaml `release_scatter`). Prints a table,
writes bench/results/release_scatter.json.

    python bench/release_scatter.py [--records bench/results/campaign200/records.jsonl]
"""
from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(ROOT, 'results', 'release_scatter.json')


def components(rec, g=9.81):
    pl, ac = rec.get('release_planned'), rec.get('release_actual')
    dt = (rec.get('release_error') or {}).get('dt_s')
    if not pl or not ac or dt is None:
        return None
    v_pl = np.asarray(pl['v_WBcm']) + np.array([0.0, 0.0, -g]) * dt
    dv = np.asarray(ac['v_WBcm']) - v_pl
    d = np.array([v_pl[0], v_pl[1], 0.0])
    d /= np.linalg.norm(d)
    n = np.cross([0.0, 0.0, 1.0], d)
    w_pl = np.asarray(pl['w_WB'])
    e_w = w_pl / np.linalg.norm(w_pl)
    dw = float((np.asarray(ac['w_WB']) - w_pl) @ e_w)      # + = faster in the planned sense: more flip
    return [float(dv @ d), float(dv[2]), float(dv @ n), dw, float(dt)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--records', default=os.path.join(ROOT, 'results', 'campaign200', 'records.jsonl'))
    ap.add_argument('--out', default=OUT)
    args = ap.parse_args(argv)
    rows = []
    with open(args.records) as f:
        for line in f:
            c = components(json.loads(line))
            if c is not None:
                rows.append(c)
    A_all = np.asarray(rows)
    # a few releases went wrong as a whole (the bottle slipped or hit the arm: errors of metres per
    # second); the scatter the aim has to live with is that of the others: drop rows beyond 6 robust
    # sigma (1.4826 x median absolute deviation) in any component
    med = np.median(A_all, axis=0)
    rsd = 1.4826 * np.median(np.abs(A_all - med), axis=0)
    keep = np.all(np.abs(A_all - med) <= 6.0 * np.maximum(rsd, 1e-9), axis=1)
    A = A_all[keep]
    names = ['v_along_m_s', 'v_up_m_s', 'v_across_m_s', 'pitch_rate_rad_s', 'separation_dt_s']
    mean, sd = A.mean(axis=0), A.std(axis=0, ddof=1)
    cov = np.cov(A[:, [0, 1, 3]].T)
    print(f'{len(A)} of {len(A_all)} releases from {args.records} ({int((~keep).sum())} outliers beyond 6 robust sigma)')
    print(f"{'component':>18} {'mean':>9} {'sd':>9} {'p5':>9} {'p95':>9}")
    for i, nme in enumerate(names):
        print(f'{nme:>18} {mean[i]:9.4f} {sd[i]:9.4f} {np.percentile(A[:, i], 5):9.4f} {np.percentile(A[:, i], 95):9.4f}')
    out = {'command': ' '.join(['python', 'bench/release_scatter.py'] + (argv or sys.argv[1:])),
           'records': os.path.relpath(args.records, os.path.dirname(ROOT)), 'n': len(A),
           'n_outliers': int((~keep).sum()), 'outlier_rule': 'beyond 6 x 1.4826 MAD in any component',
           'mean': dict(zip(names, mean.tolist())), 'sd': dict(zip(names, sd.tolist())),
           'cov_along_up_pitch': cov.tolist(),
           'corr_along_up_pitch': np.corrcoef(A[:, [0, 1, 3]].T).tolist()}
    with open(args.out, 'w') as f:
        json.dump(out, f, indent=2)
    print('corr (along, up, pitch rate):\n', np.round(np.corrcoef(A[:, [0, 1, 3]].T), 2))
    print('wrote', args.out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
