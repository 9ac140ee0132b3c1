#!/usr/bin/env python3
"""Build the plan library of the /plan_throw fast path (issue 15;
bottleflip_planner/plan_library.py): the NLP path's whole throw (release NLP
+ swing NLP + dense check, planner.yaml's attempts) from the default start
at every grid cell (distance, platform height) at azimuth 0, stored with its
key in config/plan_library/<profile>-<key>.json (the packaged settings) or
in the cache dir (other scenario / planner settings). A cell whose throw
fails is left out (the fast path then deforms a neighbour or falls back).

Usage: nice -n 10 python bench/build_plan_library.py [--profile iiwa7]
       [--distances 1.375 ... ] [--heights -0.3 -0.2 -0.1 0.0] [--workers 1]
       [--scenario S.yaml] [--planner-config C.yaml] [--out PATH]
Prints a table and writes bench/results/plan_library_build.json.
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import time

import numpy as np

import _paths  # noqa: F401  (workspace packages on sys.path)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _setup(profile, scenario_path, planner_path):
    from bottleflip_core.scenario import load_scenario
    from bottleflip_planner.planner_config import default_planner_config, load_planner_config
    sc = load_scenario(scenario_path or None)
    if profile:
        sc = sc.with_profile(profile) if hasattr(sc, 'with_profile') else sc
    cfg = load_planner_config(planner_path) if planner_path else default_planner_config()
    return sc, cfg


def _cell(args):
    """Plan one cell as throw_planner.plan_throw does (its attempts in order, the
    release NLP then the swing NLP with its dense check), the swing with the
    library's tighter margins (plan_library.BUILD_MARGINS, so that a deformed swing keeps
    the real limits); returns (row dict, entry dict or None)."""
    profile, scenario_path, planner_path, d, z, margins, max_attempts = args
    from dataclasses import replace
    from bottleflip_planner import plan_library as PL
    from bottleflip_planner.planner_services import default_start
    from bottleflip_planner.release import ReleaseInfeasible, commanded_release, plan_release_arm
    from bottleflip_planner.swing import SwingInfeasible, SwingOptions
    from bottleflip_planner.swing.swing_nlp import tcp_release_target
    from bottleflip_planner.throw_planner import plan_swing_for_release
    sc, cfg = _setup(profile, scenario_path, planner_path)
    key = (profile, scenario_path)
    if key not in _START:
        _START[key] = default_start(sc)
    start = _START[key]
    t0 = time.perf_counter()
    reasons = []
    for att, attempt in enumerate(cfg.attempts[:max_attempts]):
        try:
            rs = plan_release_arm(sc, np.array([d, 0.0, z]), 1, options=cfg.release_call_options(attempt))
        except ReleaseInfeasible as e:
            reasons.append(f'{attempt.name}: release {e}')
            continue
        try:
            sw = plan_swing_for_release(sc, start.q, rs, start.X_GB, cfg.release_residual,
                                        SwingOptions(velocity_fraction=attempt.swing_velocity_fraction,
                                                     release_configuration_search=cfg.release_configuration == 'search',
                                                     **margins))
        except SwingInfeasible as e:
            reasons.append(f'{attempt.name}: swing {e}')
            continue
        rel = replace(commanded_release(rs, cfg.release_residual), X_WB=sw.X_WB_release)
        X_WG, v, w = tcp_release_target(rel, start.X_GB)
        e = PL.entry_from_plan(d, z, att, sw, X_WG, v, w)
        dg = sw.diagnostics
        row = {'distance_m': d, 'height_m': z, 'ok': True, 'time_s': time.perf_counter() - t0, 'attempt': att,
               'max_velocity_ratio': dg['max_velocity_ratio'], 'max_torque_ratio': dg['max_torque_ratio'],
               'max_acceleration_ratio': dg['max_acceleration_ratio'],
               'max_grasp_ratio': dg['max_grasp_ratio'], 'min_clearance_m': dg['min_clearance_m'],
               'swing_duration_s': sw.t_release, 'n_solves': dg.get('n_solves')}
        return row, e.to_dict()
    return {'distance_m': d, 'height_m': z, 'ok': False, 'time_s': time.perf_counter() - t0,
            'reason': '; '.join(reasons)[:400]}, None


_START: dict = {}


def main():
    from bottleflip_planner import plan_library as PL
    ap = argparse.ArgumentParser()
    ap.add_argument('--profile', default='')
    ap.add_argument('--scenario', default='')
    ap.add_argument('--planner-config', default='')
    ap.add_argument('--distances', type=float, nargs='+', default=list(PL.DEFAULT_DISTANCES_M))
    ap.add_argument('--heights', type=float, nargs='+', default=list(PL.DEFAULT_HEIGHTS_M))
    ap.add_argument('--workers', type=int, default=1)
    ap.add_argument('--max-attempts', type=int, default=3,
                    help="planner.yaml attempts tried per cell (fewer: a failing cell costs less)")
    ap.add_argument('--resume', action='store_true', help='keep the cells of <out>.partial.jsonl')
    ap.add_argument('--finish', action='store_true',
                    help='with --resume: write the library from the cells done, plan no more')
    ap.add_argument('--out', default='', help='library file (default: packaged dir or cache dir by key)')
    ap.add_argument('--report', default=os.path.join(ROOT, 'bench', 'results', 'plan_library_build.json'))
    a = ap.parse_args()
    sc, cfg = _setup(a.profile, a.scenario, a.planner_config)
    key = PL.library_key(sc, cfg)
    if a.out:
        out = a.out
    else:
        d = PL.packaged_dir() if not (a.scenario or a.planner_config) else PL.cache_dir()
        out = os.path.join(d, PL.library_file_name(sc, key))
    margins = dict(PL.BUILD_MARGINS)
    cells = [(a.profile, a.scenario, a.planner_config, float(dd), float(z), margins, a.max_attempts)
             for z in a.heights for dd in a.distances]
    t0 = time.perf_counter()
    rows, entries = [], []
    # every cell is appended to <out>.partial.jsonl as it finishes; --resume skips those done
    partial = out + '.partial.jsonl'
    done = {}
    if a.resume and os.path.isfile(partial):
        with open(partial) as f:
            for line in f:
                r = json.loads(line)
                if r.get('key') == key:
                    done[(r['row']['distance_m'], r['row']['height_m'])] = r
    elif os.path.isfile(partial):
        os.remove(partial)
    for r in done.values():
        rows.append(r['row'])
        if r['entry']:
            entries.append(r['entry'])
    todo = [] if a.finish else [c for c in cells if (c[3], c[4]) not in done]

    def record(row, e):
        rows.append(row)
        if e:
            entries.append(e)
        with open(partial, 'a') as f:
            f.write(json.dumps({'key': key, 'row': row, 'entry': e}, default=float) + '\n')
        print(f"{row['distance_m']:.3f} m z {row['height_m']:+.2f}: {'ok' if row['ok'] else 'FAIL'} "
              f"{row['time_s']:.1f} s", flush=True)
    if a.workers > 1:
        with mp.get_context('spawn').Pool(a.workers) as pool:
            for row, e in pool.imap_unordered(_cell, todo):
                record(row, e)
    else:
        for c in todo:
            record(*_cell(c))
    wall = time.perf_counter() - t0 + sum(r['row']['time_s'] for r in done.values()) / max(a.workers, 1)
    if not entries:
        raise SystemExit('no cell planned: no library written')
    entries.sort(key=lambda e: (e['height_m'], e['distance_m']))
    objs = [PL.LibraryEntry.from_dict(e) for e in entries]
    steps = [float(np.min(np.diff(sorted(v)))) if len(v) > 1 else dflt
             for v, dflt in ((a.distances, 0.125), (a.heights, 0.1))]
    meta = {'margins': margins, 'max_attempts': a.max_attempts, 'step_m': steps, 'distances_m': a.distances, 'heights_m': a.heights, 'build_wall_s': wall, 'workers': a.workers,
            'n_cells': len(cells), 'n_entries': len(objs), 'built': time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}
    PL.save_library(out, sc, key, objs, meta)
    print(f'\n{"height":>7} ' + ' '.join(f'{d:6.3f}' for d in a.distances))
    for z in a.heights:
        line = []
        for dd in a.distances:
            r = next((r for r in rows if r['distance_m'] == dd and r['height_m'] == z), None)
            line.append(f'{"  ?" if r is None else "  ok" if r["ok"] else "  --":>6}')
        print(f'{z:+7.2f} ' + ' '.join(line))
    print(f'{len(objs)}/{len(cells)} cells planned in {wall:.0f} s; wrote {out}')
    os.makedirs(os.path.dirname(a.report), exist_ok=True)
    with open(a.report, 'w') as f:
        json.dump({'key': key, 'library': os.path.relpath(out, ROOT), 'meta': meta, 'rows': rows,
                   'load_average_end': os.getloadavg()}, f, indent=1, default=float)
    print(f'wrote {a.report}')


if __name__ == '__main__':
    main()
