#!/usr/bin/env python3
"""The swing at the short-throw cells the release planner now plans but whose
whole throw fails (issue 12, item 2): per cell (distance, platform height,
azimuth 0) the packaged first attempt's release, then the swing
(throw_planner.plan_swing_for_release from the default start) under option
variants: as packaged (2 s CPU per IPOPT solve, global release-configuration
search), the local release configuration (the release NLP's own, refined), a
larger CPU budget, and a slower swing velocity fraction. Result, reason, time.

Usage: nice -n 10 python bench/diagnose_reach_swing.py [--cells D:Z ...]
Writes bench/results/diagnose_reach_swing.json.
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
from bottleflip_planner.planner_config import default_planner_config  # noqa: E402
from bottleflip_planner.planner_services import default_start  # noqa: E402
from bottleflip_planner.release import ReleaseInfeasible, plan_release_arm  # noqa: E402
from bottleflip_planner.swing import SwingInfeasible, SwingOptions  # noqa: E402
from bottleflip_planner.throw_planner import plan_swing_for_release  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VARIANTS = {
    'packaged': {},
    'local configuration': {'release_configuration_search': False},
    'cpu 8 s': {'max_cpu_time_s': 8.0},
    'swing vf 0.9': {'velocity_fraction': 0.9},
}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--cells', nargs='+', default=['1.25:-0.3', '1.5:0.3', '1.25:0'])
    ap.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'diagnose_reach_swing.json'))
    a = ap.parse_args()
    sc = load_scenario()
    cfg = default_planner_config()
    st = default_start(sc)
    rows = []
    for cell in a.cells:
        D, z = (float(v) for v in cell.split(':'))
        row = {'distance_m': D, 'z_m': z, 'swing': {}}
        try:
            rs = plan_release_arm(sc, np.array([D, 0.0, z]), 1, options=cfg.release_call_options(cfg.attempts[0]))
        except ReleaseInfeasible as e:
            row['release'] = {'ok': False, 'reason': e.reason}
            rows.append(row)
            _write(a, rows)
            print(f'D {D:.2f} z {z:+.2f}: release -- {e.reason[:100]}', flush=True)
            continue
        row['release'] = {'ok': True, 'starts': rs.meta.get('release_starts'),
                          'impact_bias_deg': math.degrees(rs.meta.get('impact_bias_rad', 0.0)),
                          'ratio': rs.meta['joint_velocity_ratio'], 'T_s': rs.flight_time,
                          'v_m_s': float(np.linalg.norm(rs.v_WBcm)), 'w_rad_s': float(np.linalg.norm(rs.w_WB))}
        for name, extra in VARIANTS.items():
            o = {'velocity_fraction': cfg.attempts[0].swing_velocity_fraction, **extra}
            t = time.perf_counter()
            try:
                sw = plan_swing_for_release(sc, st.q, rs, st.X_GB, cfg.release_residual, SwingOptions(**o))
                res = {'ok': True, 'n_solves': sw.diagnostics.get('n_solves'),
                       'max_torque_ratio': sw.diagnostics.get('max_torque_ratio'),
                       'max_grasp_ratio': sw.diagnostics.get('max_grasp_ratio')}
            except SwingInfeasible as e:
                res = {'ok': False, 'reason': e.reason}
            res['time_s'] = time.perf_counter() - t
            row['swing'][name] = res
            print(f"D {D:.2f} z {z:+.2f} [{name}]: {'ok' if res['ok'] else '-- ' + res['reason'][:110]} "
                  f"({res['time_s']:.1f} s)", flush=True)
        rows.append(row)
        _write(a, rows)          # after every cell: a partial run keeps what it measured
    print()
    print(f"{'D m':>6s} {'z m':>6s}  " + ''.join(f'{n:>22s}' for n in VARIANTS))
    for r in rows:
        cells = [('ok' if r['swing'][n]['ok'] else 'fail') + f" {r['swing'][n]['time_s']:.0f} s"
                 if n in r['swing'] else 'no release' for n in VARIANTS]
        print(f"{r['distance_m']:6.2f} {r['z_m']:+6.2f}  " + ''.join(f'{c:>22s}' for c in cells))
    _write(a, rows)
    print('wrote', a.out)


def _write(a, rows):
    with open(a.out, 'w') as f:
        json.dump({'rows': rows, 'variants': VARIANTS,
                   'command': 'nice -n 10 python bench/diagnose_reach_swing.py --cells ' + ' '.join(a.cells)},
                  f, indent=1)


if __name__ == '__main__':
    main()
