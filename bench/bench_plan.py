#!/usr/bin/env python3
"""/plan_throw time and plan quality, planner variants side by side (issue 15).

On the same targets, in one process, with warm planners (each variant's
PlannerServices built and warmed up once, as the planner node does before it
is ready), it times:
  - each planner variant's whole /plan_throw (PlannerServices.plan_throw:
    release NLP + swing NLP + the dense limit check, with the attempts of
    planner.yaml); variants are planner.yaml settings, e.g.
    `search` = throw.release_configuration: search (the global release
    configuration search before the swing NLP, the planner before issue 15),
    `local` = the release configuration refined locally from a few seeds,
    `fast` = the plan-library fast path in front of the NLP (throw.plan_library; `fastN`: with
    throw.plan_library_max_checks N,
    bottleflip_planner/plan_library.py; the rows say which path planned and why
    the library did not: `path`, `fast_path_failed`),
    `local_heights` = local, and a platform height new to the release NLP
    warm-started from the nearest solved height (throw.release_warm_start_other_heights;
    the release NLP's warm-start library is per option set, so it is not shared
    with the other variants);
  - the paper's T=500 forward-Euler release formulation (rimless wheel,
    bench/tools/paper_baselines.py): release state only, no arm, no swing.
Targets are drawn from the planner's envelope (iiwa 7, cap grasp:
1.375-3.125 m, platform height -0.3..0 m, azimuth -90..90 deg;
docs/ARCHITECTURE.md "Physical frontier and the planner's envelope") with a
fixed seed: `--tune-seed` (the targets looked at while changing the planner)
and `--seed` (held out: the reported figures). The variants run in turn on
each target (alternating which goes first), so machine load hits both alike.

Per plan: wall time, the release and swing parts, IPOPT iterations, the
attempt that succeeded, the dense check's verified ratios (joint velocity,
acceleration, torque, grasp wrench; min clearance) and the release's landing
prediction (impact angle, flight time, tolerances).

Usage: nice -n 10 python bench/bench_plan.py [--n 12] [--seed 2] [--tune-seed 1] [--n-tune 0]
       [--variants search,local] [--no-paper]
Writes bench/results/plan.json and prints a table.
Cold start (a fresh process): python bench/bench_plan.py --startup search --out bench/results/plan_startup.json
Fast path against the planner (issue 15): nice -n 10 python bench/bench_plan.py --n 20 --seed 2
       --variants search,fast --out bench/results/plan_fast.json
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time
from dataclasses import replace

import numpy as np

import _paths  # noqa: F401  (workspace packages on sys.path)
from bottleflip_core.scenario import load_scenario  # noqa: E402
from bottleflip_planner.planner_config import default_planner_config  # noqa: E402
from bottleflip_planner.planner_services import REFUSALS, PlannerServices  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ENVELOPE = {'distance_m': (1.375, 3.125), 'height_m': (-0.3, 0.0), 'azimuth_deg': (-90.0, 90.0)}


def draw_targets(n: int, seed: int) -> list:
    """n platform-top centres (world, m) uniform over the envelope's box."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        d = rng.uniform(*ENVELOPE['distance_m'])
        z = rng.uniform(*ENVELOPE['height_m'])
        az = math.radians(rng.uniform(*ENVELOPE['azimuth_deg']))
        out.append([d * math.cos(az), d * math.sin(az), z])
    return out


def variant_config(name: str):
    """planner.yaml settings of a variant (the packaged file with one key changed)."""
    cfg = default_planner_config()
    if name in ('search', 'local'):
        return replace(cfg, release_configuration=name)
    if name == 'local_heights':
        return replace(cfg, release_configuration='local', release_warm_start_other_heights=True)
    if name == 'fast':
        return replace(cfg, plan_library=True)
    if name.startswith('fast') and name[4:].isdigit():       # fastN: up to N deformed throws verified
        return replace(cfg, plan_library=True, plan_library_max_checks=int(name[4:]))
    raise SystemExit(f'unknown variant {name!r} (known: search, local, local_heights, fast, fastN)')


def plan_row(ps: PlannerServices, target) -> dict:
    t0 = time.perf_counter()
    try:
        plan = ps.plan_throw(np.asarray(target), 1)
    except REFUSALS as e:
        return {'ok': False, 'time_s': time.perf_counter() - t0, 'reason': str(e)[:300]}
    wall = time.perf_counter() - t0
    d, rs = plan.swing.diagnostics, plan.release
    return {'ok': True, 'time_s': wall, 'release_time_s': plan.info['release_solve_time'],
            'path': plan.info.get('path', 'nlp'), 'fast_path_failed': (plan.info.get('fast_path_failed') or '')[:300],
            'library_entry': d.get('library_entry'), 'start_offset': d.get('start_offset'),
            'swing_time_s': plan.info['swing_solve_time'], 'attempt': plan.info['attempt'],
            'attempts_failed': len(plan.info['attempts_failed']),
            'ipopt_iterations': d.get('ipopt_iterations'), 'n_solves': d.get('n_solves'),
            'release_configuration_time_s': d.get('ik_time_s'),
            'max_velocity_ratio': d['max_velocity_ratio'], 'max_acceleration_ratio': d['max_acceleration_ratio'],
            'max_torque_ratio': d['max_torque_ratio'], 'max_grasp_ratio': d['max_grasp_ratio'],
            'min_clearance_m': d['min_clearance_m'], 'dense_samples': d['n_samples'],
            'swing_duration_s': plan.swing.traj.duration, 't_release_s': plan.t_release,
            'impact_angle_deg': math.degrees(rs.impact_angle), 'flight_time_s': rs.flight_time,
            'release_time_tolerance_ms': rs.release_time_tolerance * 1e3,
            'velocity_tolerance_m_s': rs.velocity_tolerance,
            'joint_velocity_ratio_at_release': rs.meta.get('joint_velocity_ratio'),
            'swing_cost': d.get('cost')}


def paper_row(sc, target) -> dict:
    from paper_baselines import plan_release_rimless
    from bottleflip_planner.release import ReleaseInfeasible
    t0 = time.perf_counter()
    try:
        rs = plan_release_rimless(sc, np.asarray(target))
    except ReleaseInfeasible as e:
        return {'ok': False, 'time_s': time.perf_counter() - t0, 'reason': str(e)[:200]}
    return {'ok': True, 'time_s': time.perf_counter() - t0, 'impact_angle_deg': math.degrees(rs.impact_angle),
            'flight_time_s': rs.flight_time}


def stats(rows: list, key='time_s') -> dict:
    t = np.array([r[key] for r in rows], float)
    ok = [r for r in rows if r['ok']]
    out = {'n': len(rows), 'n_ok': len(ok)}
    if len(t):
        out.update(median_s=float(np.median(t)), p95_s=float(np.percentile(t, 95)), max_s=float(t.max()),
                   mean_s=float(t.mean()))
    if ok and 'path' in ok[0]:
        out['n_library'] = sum(r['path'] == 'library' for r in ok)
        out['n_fallback'] = sum(r['path'] != 'library' and bool(r.get('fast_path_failed')) for r in ok)
    if ok:
        to = np.array([r[key] for r in ok])
        out.update(median_ok_s=float(np.median(to)), p95_ok_s=float(np.percentile(to, 95)))
        for k, f in (('max_velocity_ratio', max), ('max_acceleration_ratio', max), ('max_torque_ratio', max),
                     ('max_grasp_ratio', max), ('min_clearance_m', min)):
            if k in ok[0]:
                out[k] = float(f(r[k] for r in ok))
        if 'ipopt_iterations' in ok[0]:
            out['median_ipopt_iterations'] = float(np.median([r['ipopt_iterations'] or 0 for r in ok]))
            out['median_release_configuration_time_s'] = float(np.median([r['release_configuration_time_s'] or 0
                                                                          for r in ok]))
            out['median_release_time_s'] = float(np.median([r['release_time_s'] for r in ok]))
    return out


def run_set(targets, services, sc, paper: bool, label: str) -> dict:
    names = list(services)
    rows = {n: [] for n in names}
    if paper:
        rows['paper_T500_release'] = []
    for i, tgt in enumerate(targets):
        order = names if i % 2 == 0 else names[::-1]
        line = []
        for n in order:
            r = plan_row(services[n], tgt)
            r['target'] = tgt
            rows[n].append(r)
            tag = '' if not r.get('path') else ('/lib' if r['path'] == 'library' else '/nlp')
            line.append(f'{n} {"ok" if r["ok"] else "FAIL"}{tag} {r["time_s"]:.2f}s')
        if paper:
            r = paper_row(sc, tgt)
            r['target'] = tgt
            rows['paper_T500_release'].append(r)
            line.append(f'paper {r["time_s"]:.2f}s')
        d = math.hypot(tgt[0], tgt[1])
        print(f'[{label} {i + 1}/{len(targets)}] {d:.2f} m az {math.degrees(math.atan2(tgt[1], tgt[0])):+.0f} '
              f'z {tgt[2]:+.2f}: ' + ', '.join(line), flush=True)
    return {'targets': targets, 'rows': rows, 'summary': {n: stats(r) for n, r in rows.items()}}


def print_table(res: dict, title: str, base: str):
    print(f'\n{title}')
    s = res['summary']
    print(f'{"planner":>20} {"ok":>6} {"median s":>9} {"p95 s":>7} {"max s":>7} {"x med":>6} {"x p95":>6} '
          f'{"iters":>6} {"vel":>6} {"torque":>6} {"grasp":>6} {"clear mm":>8} {"library":>7} {"fallbk":>6}')
    b = s.get(base, {})
    for n, v in s.items():
        rm = b.get('median_s', float('nan')) / v['median_s'] if v.get('median_s') else float('nan')
        rp = b.get('p95_s', float('nan')) / v['p95_s'] if v.get('p95_s') else float('nan')
        print(f'{n:>20} {v["n_ok"]:>3}/{v["n"]:<2} {v.get("median_s", float("nan")):9.3f} {v.get("p95_s", float("nan")):7.3f} '
              f'{v.get("max_s", float("nan")):7.3f} {rm:6.2f} {rp:6.2f} {v.get("median_ipopt_iterations", float("nan")):6.0f} '
              f'{v.get("max_velocity_ratio", float("nan")):6.3f} {v.get("max_torque_ratio", float("nan")):6.3f} '
              f'{v.get("max_grasp_ratio", float("nan")):6.3f} {1e3 * v.get("min_clearance_m", float("nan")):8.1f} '
              f'{v.get("n_library", "-"):>7} {v.get("n_fallback", "-"):>6}')
    print(f'(x med, x p95: {base} time / this time)')


def startup_run(variant: str, out_path: str):
    """Cold start in this fresh process: the planner node's core built
    (PlannerServices: its default start plans one grasp), the first and later
    plan_grasp, the warm-up plan_throw (what the node does before it is ready)
    and the same plan_throw again, warm."""
    sc = load_scenario()
    X_W_cap = np.eye(4)
    X_W_cap[:3, 3] = sc.p_W_start + np.array([0.0, 0.0, sc.bottle.cap_top_z_m])
    t0 = time.perf_counter()
    ps = PlannerServices(sc, variant_config(variant))
    res = {'variant': variant, 'init_s': time.perf_counter() - t0}
    grasp = []
    for _ in range(4):
        t0 = time.perf_counter()
        ps.plan_grasp(X_W_cap)
        grasp.append(time.perf_counter() - t0)
    res['plan_grasp_s'] = grasp
    throws = []
    for _ in range(3):
        t0 = time.perf_counter()
        ps.plan_throw(sc.p_W_target, 1)
        throws.append(time.perf_counter() - t0)
    res['plan_throw_default_target_s'] = throws
    res['first_over_warm'] = {'plan_grasp': grasp[0] / float(np.median(grasp[1:])),
                              'plan_throw': throws[0] / float(np.median(throws[1:]))}
    print(json.dumps(res, indent=1))
    with open(out_path, 'w') as f:
        json.dump(res, f, indent=1)
    print(f'wrote {out_path}')


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--n', type=int, default=12, help='held-out targets (reported)')
    ap.add_argument('--seed', type=int, default=2, help='seed of the held-out targets')
    ap.add_argument('--n-tune', type=int, default=0, help='targets of the tuning seed (0: none)')
    ap.add_argument('--tune-seed', type=int, default=1)
    ap.add_argument('--variants', default='search,local')
    ap.add_argument('--no-paper', action='store_true')
    ap.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'plan.json'))
    ap.add_argument('--startup', metavar='VARIANT', default='',
                    help='only the cold start of one variant in this fresh process (writes --out)')
    a = ap.parse_args()
    if a.startup:
        return startup_run(a.startup, a.out)
    sc = load_scenario()
    services, startup = {}, {}
    for n in a.variants.split(','):
        t0 = time.perf_counter()
        ps = PlannerServices(sc, variant_config(n))
        t1 = time.perf_counter()
        warm = ps.warm_up()
        startup[n] = {'init_s': t1 - t0, 'warm_up_plan_s': warm}
        services[n] = ps
        print(f'{n}: init {t1 - t0:.2f} s, warm-up plan {warm:.2f} s', flush=True)
    if not a.no_paper:
        from paper_baselines import plan_release_rimless
        t0 = time.perf_counter()
        plan_release_rimless(sc, np.array([2.0, 0.0, 0.0]))
        startup['paper_T500_release'] = {'warm_up_plan_s': time.perf_counter() - t0}
    base = a.variants.split(',')[0]
    out = {'envelope': ENVELOPE, 'variants': a.variants.split(','), 'startup': startup,
           'load_average_start': os.getloadavg(), 'cpu_count': os.cpu_count()}
    if a.n_tune:
        out['tuning'] = {'seed': a.tune_seed, **run_set(draw_targets(a.n_tune, a.tune_seed), services, sc,
                                                        not a.no_paper, 'tune')}
    out['held_out'] = {'seed': a.seed, **run_set(draw_targets(a.n, a.seed), services, sc, not a.no_paper,
                                                 'held-out')}
    out['load_average_end'] = os.getloadavg()
    if a.n_tune:
        print_table(out['tuning'], f'tuning targets (seed {a.tune_seed})', base)
    print_table(out['held_out'], f'held-out targets (seed {a.seed}), reported', base)
    print(f'load average start {out["load_average_start"]}, end {out["load_average_end"]}')
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, 'w') as f:
        json.dump(out, f, indent=1, default=float)
    print(f'wrote {a.out}')


if __name__ == '__main__':
    main()
