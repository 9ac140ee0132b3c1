#!/usr/bin/env python3
"""Why the planner misses targets the physical bound says are possible
(issue 12, item 2): per cell (distance, platform height, azimuth 0)

* the bound (release/frontier.py, cap grasp): least joint-velocity ratio, its
  release (T, tilt th0, landing angle a and the exact stable window, speeds);
* the bound with the planner's margins (frontier.Margins: flip within 360 +-
  54 deg, landing angle 1.5 deg inside the exact window, settled within 10 mm
  of the target centre): what the margins cost;
* that bound's optimum put into the arm-aware release NLP (release/arm_nlp.py)
  with the first attempt's options: which of its constraints and variable
  bounds the optimum violates (the planner's margins the bound relaxes);
* the release NLP itself under option variants (the first attempt as
  packaged, then with the bound's optimum as a start point, then each margin
  relaxed alone), result and reason;
* the swing (throw_planner.plan_swing_for_release from the default start)
  for the first variant whose release solves.

Usage: nice -n 10 python bench/diagnose_reach.py [--cells D:Z ...] [--variants a,b] [--no-swing]
Writes bench/results/diagnose_reach.json.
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
from bottleflip_planner.release import arm_nlp as ARM  # noqa: E402
from bottleflip_planner.release import flight_nlp as REL  # noqa: E402
from bottleflip_planner.release import frontier as F  # noqa: E402
from bottleflip_planner.release import landing  # noqa: E402
from bottleflip_planner.release.flight import BottleParams  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CELLS = ['1.0:0', '1.125:0', '1.25:0', '1.0:-0.3', '1.125:-0.3', '1.25:-0.3', '1.5:0.3', '2.0:0.3', '2.5:0.3',
         '3.0:0.3', '3.25:0', '3.5:-0.3']
# arm_nlp._build's constraint rows, in order
ROWS = ['rim height', 'settled distance', 'window aim', 'window width', 'COM speed', 'flip count',
        'falling', 'thrown away', 'TCP height'] + [f'FK pos {i}' for i in 'xyz'] + \
       [f'FK rot {i}' for i in 'xyz'] + ['FK trace'] + [f'twist lin {i}' for i in 'xyz'] + \
       [f'twist ang {i}' for i in 'xyz']
XNAMES = ['T', 'a_u', 'e', 'z0', 'th0', 'w', 'vs', 'vz'] + [f'q{i}' for i in range(1, 8)] + \
         [f'qd{i}' for i in range(1, 8)]
PLANNER_MARGINS = F.Margins(flip_tolerance_rad=math.radians(54.0), window_inset_rad=math.radians(1.5),
                            position_half_m=0.01)
# option variants on top of the first attempt's release options
OLD = {'bound_seeds': False, 'fallback_impact_bias_rad': ()}
VARIANTS = {
    'before': OLD,                       # the release NLP as before this change (its own starts, one aim)
    'before, bound seed': OLD,           # ... started from the margined bound's optimum
    'before, bound seed, bias 0': {**OLD, 'impact_bias_rad': 0.0},
    'before, bound seed, bias -3': {**OLD, 'impact_bias_rad': math.radians(-3.0)},
    'now': {},                           # packaged: bound seeds and the fallback aims
    'now, TCP z >= 0': {'arm_tcp_z_m': (0.0, 1.2), 'bound_arm_tcp_z_m': (0.0, 1.2)},
    'now, pitch +-60': {'pitch_rad': (math.radians(-60.0), math.radians(60.0))},
    'now, velocity 1.0': {'velocity_fraction': 1.0},
}


def bound_x(sc, r, D, z, residual):
    """The bound's optimum as the arm NLP's decision vector and bottle yaw sign."""
    phi = r.info['phi']
    ev = F.evaluate(sc, r.q, r.qd, r.T, r.a, D, 0.0, z, 'cap', residual, phi=phi)
    p_cm = ev['p_cm']
    x = np.concatenate([[r.T, p_cm[0], p_cm[1], p_cm[2], ev['th0'], ev['w'], ev['vs'], ev['vz']], r.q, r.qd])
    import pinocchio as pin
    from bottleflip_core import robot_model as rm
    model = rm.pinocchio_model(sc)
    data = model.createData()
    pin.framesForwardKinematics(model, data, r.q)
    R_G = data.oMf[model.getFrameId(rm.TCP_FRAME)].rotation
    d = ev['d']
    xb = math.cos(ev['th0']) * d - math.sin(ev['th0']) * np.array([0.0, 0.0, 1.0])
    yaw = 1.0 if float(R_G[:, 0] @ xb) >= 0 else -1.0
    return x, yaw, ev


def nlp_entry(sc, options, yaw):
    """(arm_nlp solver entry, merged options) for the first attempt's options + `options`."""
    opts_in = {k: v for k, v in options.items() if k not in ('release_residual', 'robust_aim', 'release_scatter')}
    opts = REL.release_options(sc, {**ARM.ARM_DEFAULTS, **opts_in})
    params = BottleParams.from_scenario(sc)
    key = (REL.options_key(opts), repr(params), yaw, sc.profile_name)
    if key not in ARM._SOLVERS:
        fit = REL.window_fit(params, opts['mu'], REL.flip_sense_sign(opts))
        ARM._SOLVERS[key] = ARM._build(sc, params, opts, fit, yaw)
    return ARM._SOLVERS[key], opts


def violations(sc, entry, opts, x, D, z, residual):
    """Constraint rows and variable bounds of the NLP the bound's optimum violates."""
    params = BottleParams.from_scenario(sc)
    p = [D, z, 1, opts['impact_bias_rad'], landing.CALIBRATION['settle_offset_m'], 0.0, *residual,
         1.0, params.com_z_m, 1.0]
    g = np.asarray(entry['solver'].get_function('nlp_g')(x, p)).ravel()
    out = {}
    for i, (v, lo, hi) in enumerate(zip(g, entry['lbg'], entry['ubg'])):
        exc = max(lo - v, v - hi, 0.0)
        if exc > 1e-5:
            out[ROWS[i] if i < len(ROWS) else f'g{i}'] = {'value': float(v), 'lo': float(lo), 'hi': float(hi),
                                                          'excess': float(exc)}
    for i, (v, lo, hi) in enumerate(zip(x, entry['lbx'], entry['ubx'])):
        exc = max(lo - v, v - hi, 0.0)
        if exc > 1e-6:
            out[XNAMES[i]] = {'value': float(v), 'lo': float(lo), 'hi': float(hi), 'excess': float(exc)}
    # the window the NLP's fit gives at the bound's landing state, against the exact one
    return out


def release_variant(sc, cfg, D, z, name, extra, seed):
    """plan_release_arm with the first attempt's options + extra; seed: (x, yaw) put into
    the warm library first (the NLP then starts from it), or None."""
    options = {**cfg.release_call_options(cfg.attempts[0]), **extra}
    # a fresh warm library per variant: every variant starts from the same state
    for e in ARM._SOLVERS.values():
        e['warm'].clear()
    if seed is not None:
        x, yaw = seed
        entry, _ = nlp_entry(sc, options, yaw)
        entry['warm'][(1, round(z, 2))] = [(D, 0.0, list(x))]
        entry_o, _ = nlp_entry(sc, options, -yaw)
        entry_o['warm'][(1, round(z, 2))] = [(D, 0.0, list(_yaw_twin(sc, x)))]
    t = time.perf_counter()
    try:
        rs = ARM.plan_release_arm(sc, np.array([D, 0.0, z]), 1, options=options)
        m = rs.meta
        out = {'ok': True, 'ratio': m['joint_velocity_ratio'], 'T_s': rs.flight_time,
               'impact_deg': math.degrees(rs.impact_angle),
               'window_deg': None if m['window'] is None else [math.degrees(v) for v in m['window']],
               'tilt_deg': math.degrees(math.atan2(rs.X_WB[0, 2], rs.X_WB[2, 2])),
               'tcp_z_m': float(m['p_WG'][2]), 'w_rad_s': float(np.linalg.norm(rs.w_WB)),
               'release': rs}
    except REL.ReleaseInfeasible as e:
        out = {'ok': False, 'reason': e.reason}
    out['time_s'] = time.perf_counter() - t
    return out


def _yaw_twin(sc, x):
    """The same bottle held the other way round is a different arm state: no twin; the
    other yaw starts from its own seeds (the x here is only a placeholder guess)."""
    return x


def swing(sc, cfg, rs):
    from bottleflip_planner.planner_services import default_start
    from bottleflip_planner.swing import SwingInfeasible, SwingOptions
    from bottleflip_planner.throw_planner import plan_swing_for_release
    st = default_start(sc)
    t = time.perf_counter()
    try:
        sw = plan_swing_for_release(sc, st.q, rs, st.X_GB, cfg.release_residual,
                                    SwingOptions(velocity_fraction=cfg.attempts[0].swing_velocity_fraction))
        out = {'ok': True, 'max_velocity_ratio': sw.diagnostics.get('max_velocity_ratio'),
               'max_torque_ratio': sw.diagnostics.get('max_torque_ratio'),
               'duration_s': float(sw.trajectory.t[-1]) if hasattr(sw, 'trajectory') else None}
    except SwingInfeasible as e:
        out = {'ok': False, 'reason': e.reason}
    out['time_s'] = time.perf_counter() - t
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--profile', default='iiwa7')
    ap.add_argument('--cells', nargs='+', default=CELLS, help='D:Z pairs (m), azimuth 0')
    ap.add_argument('--variants', default=';'.join(VARIANTS), help='names separated by ;')
    ap.add_argument('--no-swing', action='store_true')
    ap.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'diagnose_reach.json'))
    a = ap.parse_args()
    sc = load_scenario().with_profile(a.profile)
    cfg = default_planner_config()
    residual = tuple(cfg.release_residual.as_vector())
    names = [v for v in a.variants.split(';') if v]
    rows = []
    t0 = time.perf_counter()
    for cell in a.cells:
        D, z = (float(v) for v in cell.split(':'))
        t = time.perf_counter()
        rp = F.min_velocity_ratio(sc, D, z, 'cap', n_random=12)
        r = F.min_velocity_ratio(sc, D, z, 'cap', n_random=12, margins=PLANNER_MARGINS)
        row = {'distance_m': D, 'z_m': z, 'physical_bound': {'ratio': rp.ratio, 'possible': rp.possible,
                                                            'T_s': rp.T, 'tilt_deg': math.degrees(rp.th0),
                                                            'landing_deg': math.degrees(rp.a),
                                                            'exact_window_deg': rp.info.get('exact_window_deg')},
               'bound': {'ratio': r.ratio, 'possible': r.possible, 'time_s': time.perf_counter() - t}}
        print(f'--- D {D:.3f} m  z {z:+.2f} m: physical bound ratio {rp.ratio:.3f}, with the planner\'s '
              f'margins {r.ratio:.3f}', flush=True)
        seed = None
        if r.q is not None:
            x, yaw, ev = bound_x(sc, r, D, z, residual)
            seed = (x, yaw)
            row['bound'].update({'T_s': r.T, 'tilt_deg': math.degrees(r.th0), 'landing_deg': math.degrees(r.a),
                                 'exact_window_deg': r.info['exact_window_deg'], 'vs': ev['vs'], 'vz': ev['vz'],
                                 'w': ev['w'], 'flip_deg': math.degrees(-ev['w'] * r.T), 'yaw': yaw,
                                 'com_z_m': float(ev['p_cm'][2]), 'lateral_m': float(ev['p_cm'][1]),
                                 'com_x_m': float(ev['p_cm'][0]),
                                 'vzT': ev['vz'] - sc.sim.gravity_m_s2 * r.T})
            entry, opts = nlp_entry(sc, cfg.release_call_options(cfg.attempts[0]), yaw)
            row['bound_violates'] = violations(sc, entry, opts, x, D, z, residual)
            b = row['bound']
            print(f"  bound: T {b['T_s']:.3f} s, tilt {b['tilt_deg']:.1f} deg, a {b['landing_deg']:.1f} deg "
                  f"(exact window {b['exact_window_deg']}), flip {b['flip_deg']:.1f} deg, vs {b['vs']:.2f} "
                  f"vz {b['vz']:.2f} w {b['w']:.2f}, COM z {b['com_z_m']:.2f} m", flush=True)
            for k, v in row['bound_violates'].items():
                print(f"    violates {k}: {v['value']:.4f} not in [{v['lo']:.4f}, {v['hi']:.4f}]")
        row['release'] = {}
        first_ok = None
        releases = {}
        for name in names:
            extra = VARIANTS[name]
            use_seed = seed if 'bound seed' in name else None
            if 'bound seed' in name and seed is None:
                continue
            res = release_variant(sc, cfg, D, z, name, extra, use_seed)
            rel = res.pop('release', None)
            if rel is not None:
                releases[name] = rel
            if rel is not None and first_ok is None:
                first_ok = (name, rel)
            row['release'][name] = res
            if res['ok']:
                print(f"  release [{name}]: ok ratio {res['ratio']:.3f} T {res['T_s']:.3f} impact "
                      f"{res['impact_deg']:.1f} window {res['window_deg']} tilt {res['tilt_deg']:.1f} "
                      f"TCP z {res['tcp_z_m']:.2f} ({res['time_s']:.1f} s)", flush=True)
            else:
                print(f"  release [{name}]: -- {res['reason'][:110]} ({res['time_s']:.1f} s)", flush=True)
        now = [n for n in names if n.startswith('now') and row['release'][n]['ok']]
        if now:      # the swing of the packaged planner's release where it has one
            first_ok = (now[0], releases[now[0]])
        if first_ok is not None and not a.no_swing:
            row['swing'] = {'release_variant': first_ok[0], **swing(sc, cfg, first_ok[1])}
            s = row['swing']
            print(f"  swing [{first_ok[0]}]: {'ok' if s['ok'] else '-- ' + s['reason'][:120]} "
                  f"({s['time_s']:.1f} s)", flush=True)
        rows.append(row)
    print()
    print(f"{'D m':>6s} {'z m':>5s} {'phys r':>7s} {'marg r':>7s}  " + '  '.join(f'{n[:14]:>14s}' for n in names) + '   swing')
    for row in rows:
        cells = []
        for n in names:
            res = row['release'].get(n)
            cells.append('-' if res is None else (f"ok {res['ratio']:.3f}" if res['ok'] else 'fail'))
        sw = row.get('swing')
        sws = '-' if sw is None else ('ok' if sw['ok'] else 'fail: ' + sw['reason'][:50])
        print(f"{row['distance_m']:6.3f} {row['z_m']:+5.2f} {row['physical_bound']['ratio']:7.3f} "
              f"{row['bound']['ratio']:7.3f}  "
              + '  '.join(f'{c:>14s}' for c in cells) + f'   {sws}')
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, 'w') as f:
        json.dump({'profile': a.profile, 'rows': rows, 'variants': {n: {k: (list(v) if isinstance(v, tuple) else v)
                                                                        for k, v in VARIANTS[n].items()}
                                                                    for n in names},
                   'time_s': time.perf_counter() - t0,
                   'command': 'nice -n 10 python bench/diagnose_reach.py ' + ' '.join(
                       f'--cells {" ".join(a.cells)}'.split())}, f, indent=1,
                  default=lambda o: None if isinstance(o, float) and not math.isfinite(o) else float(o))
    print('wrote', a.out)


if __name__ == '__main__':
    main()
