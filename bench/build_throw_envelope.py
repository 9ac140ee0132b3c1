#!/usr/bin/env python3
"""Build the whole throw's envelope table (bottleflip_planner.envelope, stage
'throw'): per platform height and azimuth of the release table, /plan_throw's
NLP path (every attempt of planner.yaml, release and swing, from the default
start) probed from each end of the release table's reached interval inwards
until a throw plans, each edge then bisected to `--refine` m
(envelope_build.measure_throw_cell), each probe from an empty release warm-start
library (envelope_build.fresh_release_state: the answer must not depend on the
targets probed before it). /plan_throw and the executive's target
check then refuse in milliseconds a target outside it (a failing target costs
the planner 20-30 s of attempts).

Usage:
  nice -n 5 python bench/build_throw_envelope.py --profile iiwa7 [--workers 2]
      # -> the packaged config/throw_envelope (default settings), else the cache dir
  python bench/build_throw_envelope.py --profile iiwa7 --resume   # keep the cells of <out>.partial.jsonl
Takes ~30 min for the iiwa 7 with 2 workers on the 2 idle cores (a failing probe
costs the planner's whole 20 s budget); the iiwa 14, whose release table
reaches nothing, takes seconds. Prints a table; writes
bench/results/throw_envelope_build.json.
"""
from __future__ import annotations

import argparse
import glob
import json
import multiprocessing as mp
import os
import time

import numpy as np

import _paths  # noqa: F401  (workspace packages on sys.path)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGED = os.path.join(ROOT, 'ros_ws', 'src', 'bottleflip_planner', 'config', 'throw_envelope')
_STATE = {}


def _setup(profile, scenario_path, planner_path):
    from bottleflip_core.scenario import load_scenario
    from bottleflip_planner.planner_config import default_planner_config, load_planner_config
    from bottleflip_planner.planner_services import default_start
    key = (profile, scenario_path, planner_path)
    if key not in _STATE:
        sc = load_scenario(scenario_path or None).with_profile(profile)
        cfg = load_planner_config(planner_path) if planner_path else default_planner_config()
        _STATE[key] = (sc, cfg, default_start(sc))
    return _STATE[key]


def _cell(args):
    profile, scenario_path, planner_path, h, a, grid, refine, release_cell = args
    from bottleflip_planner.envelope import Cell
    from bottleflip_planner.envelope_build import measure_throw_cell, throw_reaches
    sc, cfg, start = _setup(profile, scenario_path, planner_path)
    probes = []

    def probe(d):
        t = time.perf_counter()
        why = []
        ok = throw_reaches(sc, cfg, d, h, a, start, fresh=True, why=why)
        probes.append({'distance_m': d, 'ok': ok, 'time_s': time.perf_counter() - t, 'why': why[0] if why else ''})
        print(f'  z {h:+.2f} az {a:+5.0f} d {d:.3f}: {"ok" if ok else "--"} ({probes[-1]["time_s"]:.1f} s)', flush=True)
        return ok
    t0 = time.perf_counter()
    c = measure_throw_cell(Cell(**release_cell), probe, grid, refine)
    return {'height_m': h, 'azimuth_deg': a, 'lo': c.lo, 'hi': c.hi, 'lo_out': c.lo_out, 'hi_out': c.hi_out,
            'reached': c.reached, 'probes': probes, 'time_s': time.perf_counter() - t0,
            'release': release_cell}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--profile', default='iiwa7')
    ap.add_argument('--scenario', default='')
    ap.add_argument('--planner-config', default='')
    ap.add_argument('--step', type=float, default=0.25, help='distance grid step, m (1.0-4.0)')
    ap.add_argument('--refine', type=float, default=0.125, help='edge bisection tolerance, m')
    ap.add_argument('--workers', type=int, default=1)
    ap.add_argument('--resume', action='store_true')
    ap.add_argument('--out-dir', default=None, help='default: packaged dir for default settings, else cache')
    ap.add_argument('--report', default=os.path.join(ROOT, 'bench', 'results', 'throw_envelope_build.json'))
    a = ap.parse_args()
    from bottleflip_planner import envelope as E
    from bottleflip_planner.envelope import Cell, EnvelopeTable
    sc, cfg, _ = _setup(a.profile, a.scenario, a.planner_config)
    rel, msg = E.load_envelope(sc, cfg)
    if rel is None:
        raise SystemExit(f'no current release envelope table: {msg}')
    default = not a.scenario and not a.planner_config
    out_dir = a.out_dir or (PACKAGED if default else E.cache_subdir(E.THROW_DIR))
    key = E.throw_envelope_key(sc, cfg)
    out = os.path.join(out_dir, f'{a.profile}-{key}.json')
    partial = out + '.partial.jsonl'
    done = {}
    if a.resume and os.path.exists(partial):
        for line in open(partial):
            r = json.loads(line)
            done[(r['height_m'], r['azimuth_deg'])] = r
    elif os.path.exists(partial):
        os.remove(partial)
    grid = [round(float(d), 3) for d in np.arange(1.0, 4.0 + 1e-9, a.step)]
    tasks = []
    for h in rel.heights_m:
        for az in rel.azimuths_deg:
            if (h, az) in done:
                continue
            c = rel.cells[(h, az)]
            tasks.append((a.profile, a.scenario, a.planner_config, h, az, grid, a.refine,
                          {'lo': c.lo, 'hi': c.hi, 'lo_out': c.lo_out, 'hi_out': c.hi_out,
                           'reached': list(c.reached)}))
    # the costly cells (a reached release interval) first, spread over the workers
    tasks.sort(key=lambda t: t[7]['lo'] is None)
    os.makedirs(out_dir, exist_ok=True)
    t0 = time.perf_counter()
    rows = list(done.values())
    with open(partial, 'a') as f:
        if a.workers > 1 and tasks:
            with mp.get_context('spawn').Pool(a.workers) as pool:
                for r in pool.imap_unordered(_cell, tasks):
                    f.write(json.dumps(r) + '\n')
                    f.flush()
                    rows.append(r)
                    print(f'z {r["height_m"]:+.2f} az {r["azimuth_deg"]:+5.0f}: throw {r["lo"]}-{r["hi"]} m '
                          f'(release {r["release"]["lo"]}-{r["release"]["hi"]}; {r["time_s"]:.0f} s)', flush=True)
        else:
            for t in tasks:
                r = _cell(t)
                f.write(json.dumps(r) + '\n')
                f.flush()
                rows.append(r)
    cells = {(r['height_m'], r['azimuth_deg']): Cell(r['lo'], r['hi'], r['lo_out'], r['hi_out'], r['reached'])
             for r in rows}
    table = EnvelopeTable(key, a.profile, list(rel.heights_m), list(rel.azimuths_deg), cells,
                          meta={'stage': 'throw', 'release_table_key': rel.key, 'grid_m': grid, 'refine_m': a.refine,
                                'build_time_s': time.perf_counter() - t0,
                                'built': time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime()),
                                'command': f'python bench/build_throw_envelope.py --profile {a.profile} '
                                           f'--workers {a.workers}'})
    if default:
        for old in glob.glob(os.path.join(out_dir, f'{a.profile}-*.json')):
            os.remove(old)           # one packaged table per profile
    table.save(out)
    os.remove(partial)
    print(f'\n{a.profile}: whole throw / release stage reach (m) per height and azimuth')
    for h in rel.heights_m:
        line = []
        for az in rel.azimuths_deg:
            c, rc = cells[(h, az)], rel.cells[(h, az)]
            line.append(f'{az:+.0f}: ' + ('--' if c.lo is None else f'{c.lo:.3f}-{c.hi:.3f}')
                        + ' / ' + ('--' if rc.lo is None else f'{rc.lo:.3f}-{rc.hi:.3f}'))
        print(f'  z {h:+.2f}  ' + '  '.join(line))
    n_probes = sum(len(r.get('probes', [])) for r in rows)
    print(f'{n_probes} probes in {time.perf_counter() - t0:.0f} s; wrote {out}')
    report = {}
    if os.path.exists(a.report):
        with open(a.report) as f:
            report = json.load(f)
    report[a.profile] = {'file': os.path.relpath(out, ROOT), 'key': key, 'rows': rows,
                         'time_s': time.perf_counter() - t0, 'workers': a.workers}
    with open(a.report, 'w') as f:
        json.dump(report, f, indent=1)
    print(f'wrote {a.report}')


if __name__ == '__main__':
    main()
