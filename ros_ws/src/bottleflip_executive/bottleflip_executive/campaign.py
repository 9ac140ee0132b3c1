"""Randomised full-throw campaigns in-process, and their records (no ROS).

One record (a flat-ish dict, JSON-serialisable) per throw: scenario, plan,
actual release, outcome, timings. The ground-truth bottle pose is read here
for *evaluation only* (perception error, slip); perception itself never sees it.
"""
from __future__ import annotations

import json
import math
import os
import time
import traceback

import numpy as np

from bottleflip_planner.grasp.grasp_family import site_of
from bottleflip_planner.release import RESIDUAL_FIELDS

RECORD_VERSION = 1

# Target sampling region of the default campaign (world frame).
DEFAULT_TARGET_REGION = {'distance_m': (2.0, 2.3), 'azimuth_deg': (-30.0, 30.0), 'height_m': (0.0, 0.0)}


def sample_target(rng: np.random.Generator, region: dict = DEFAULT_TARGET_REGION) -> np.ndarray:
    """A target platform top centre (world, m) uniform in distance/azimuth/height."""
    d = rng.uniform(*region['distance_m'])
    az = math.radians(rng.uniform(*region['azimuth_deg']))
    h = rng.uniform(*region['height_m']) if region['height_m'][1] > region['height_m'][0] else region['height_m'][0]
    return np.array([d * math.cos(az), d * math.sin(az), h])


def envelope_region(table) -> dict:
    """The box spanned by an envelope table's grid: its heights and azimuths, and the
    distances from the nearest to the farthest reached in any cell."""
    reached = [c for c in table.cells.values() if c.lo is not None]
    if not reached:
        raise ValueError(f'the {table.profile} envelope table reaches no target')
    return {'distance_m': (min(c.lo for c in reached), max(c.hi for c in reached)),
            'azimuth_deg': (min(table.azimuths_deg), max(table.azimuths_deg)),
            'height_m': (min(table.heights_m), max(table.heights_m))}


def sample_target_in_envelope(rng: np.random.Generator, table, region: dict | None = None,
                              max_draws: int = 100000) -> np.ndarray:
    """A target drawn uniformly (in distance, azimuth, height) over the part of `region`
    (default: envelope_region(table)) that the envelope table shows reached
    (EnvelopeTable.certified), by rejection; ValueError when max_draws draws find none."""
    region = region or envelope_region(table)
    for _ in range(max_draws):
        p = sample_target(rng, region)
        if table.certified(p):
            return p
    raise ValueError(f'no target of {region} lies inside the {table.profile} envelope table '
                     f'after {max_draws} draws')


def _vec(v):
    return None if v is None else [float(x) for x in np.asarray(v, float).ravel()]


def _state(s):
    if s is None:
        return None
    return {'p_WB': _vec(s.X_WB[:3, 3]), 'z_B': _vec(s.X_WB[:3, 2]), 'w_WB': _vec(s.w_WB),
            'v_WBcm': _vec(s.v_WBcm), 'p_WBcm': _vec(s.p_WBcm)}


def _release(rs):
    if rs is None:
        return None
    return {'p_WB': _vec(rs.X_WB[:3, 3]), 'z_B': _vec(rs.X_WB[:3, 2]), 'w_WB': _vec(rs.w_WB),
            'v_WBcm': _vec(rs.v_WBcm), 'p_WBcm': _vec(rs.p_WBcm), 'flight_time': float(rs.flight_time),
            'impact_angle': float(rs.impact_angle), 'flips': int(rs.flips),
            'landing_point': _vec(rs.landing_point),
            'release_time_tolerance': float(rs.release_time_tolerance),
            'velocity_tolerance': float(rs.velocity_tolerance),
            # the residual the arm's commanded state was corrected by (release_residual.py)
            'release_residual': _residual_dict(rs.meta.get('release_residual'))}


def _residual_dict(res):
    if res is None:
        return None
    return {k: float(getattr(res, k)) for k in RESIDUAL_FIELDS}


def _finite(x):
    return x is not None and isinstance(x, (int, float)) and math.isfinite(x)


def release_error(planned: dict | None, actual: dict | None, dt_s: float = 0.0, g_m_s2: float = 9.81) -> dict:
    """Planned vs actual release: COM position (m), COM velocity (m/s) and
    angular velocity (rad/s) error norms. dt_s: how much later (s) than the
    planned release instant the actual state was taken (the bottle leaves the
    pads a few ms after the open command); the planned state is carried
    along its ballistic flight by dt_s first, so only real errors count."""
    if not planned or not actual:
        return {'position_m': None, 'velocity_m_s': None, 'omega_rad_s': None, 'dt_s': None}
    g = np.array([0.0, 0.0, -g_m_s2])
    p = np.asarray(planned['p_WBcm']) + np.asarray(planned['v_WBcm']) * dt_s + 0.5 * g * dt_s ** 2
    v = np.asarray(planned['v_WBcm']) + g * dt_s
    return {'position_m': float(np.linalg.norm(p - actual['p_WBcm'])),
            'velocity_m_s': float(np.linalg.norm(v - actual['v_WBcm'])),
            'omega_rad_s': float(np.linalg.norm(np.subtract(planned['w_WB'], actual['w_WB']))),
            'dt_s': float(dt_s)}


def run_one(backend, index: int, seed: int, target: np.ndarray | None, randomize: bool = True,
            flips: int = 1, options=None, on_phase=None) -> dict:
    """Run one throw through `backend` (InProcessBackend) and build its record;
    on_phase(name) is called as the sequencer enters each phase."""
    from bottleflip_executive.throw_sequence import SequenceOptions, ThrowRequest, run_throw
    world = backend.world
    sc = backend.sc
    opts = options or SequenceOptions.for_scenario(sc)
    req = ThrowRequest(p_W_target=target, flips=flips, reset_scene=True, randomize_bottle=randomize, seed=seed)
    sim_t0 = world.t
    wall0 = time.perf_counter()
    try:
        rep = run_throw(backend, req, opts, on_phase=on_phase)
        error = None
    except Exception:  # noqa: BLE001 - a campaign records crashes instead of stopping
        rep, error = None, traceback.format_exc()
    rec = {'version': RECORD_VERSION, 'index': index, 'seed': seed, 'flips': flips,
           'profile': sc.profile_name, 'target': _vec(world.target_center),
           'wall_time_s': time.perf_counter() - wall0, 'sim_time_s': world.t - sim_t0}
    d = float(np.hypot(*world.target_center[:2]))
    rec['target_distance_m'] = d
    rec['target_azimuth_deg'] = math.degrees(math.atan2(world.target_center[1], world.target_center[0]))
    if rep is None:
        rec.update(success=False, phase='crash', message=error.strip().splitlines()[-1], failure_reason='crash',
                   traceback=error)
        return rec
    rec.update(success=bool(rep.success), phase=rep.phase, message=rep.message,
               phase_durations_s={k: float(v) for k, v in rep.phase_durations.items()},
               perceive_attempts=rep.perceive_attempts, plan=dict(rep.plan_info))
    if math.isfinite(rep.release_lead_s):
        rec['release_lead_s'] = float(rep.release_lead_s)
    last = backend.last
    if last.get('gripper_calibration') is not None:
        rec['gripper_calibration'] = last.pop('gripper_calibration')
    # Perception error, against the ground truth (evaluation only).
    det = last.get('detection')
    X_WB0 = last.get('X_WB_initial')
    if det is not None and det.ok and X_WB0 is not None:
        p_cap_true = X_WB0[:3, 3] + X_WB0[:3, 2] * sc.bottle.cap_top_z_m
        rec['cap_error_m'] = float(np.linalg.norm(det.p_W_cap - p_cap_true))
    g = last.get('grasp_plan')
    if g is not None and getattr(g, 'X_GB', None) is not None:
        # the grasp as planned (grasp_family: the TCP height on the bottle axis, the tilt about x_G)
        h, tilt = site_of(g.X_GB)
        rec['grasp'] = {'tcp_height_m': h, 'tilt_deg': math.degrees(tilt)}
    rec['release_planned'] = _release(rep.release_planned)
    ex = last.get('throw_execution')
    if ex is not None:
        rec['release_actual'] = _state(ex.release_actual)
        rec['release_command_state'] = _state(getattr(ex, 'release_command_state', None))
        rec['release_water'] = getattr(ex, 'release_water', None)    # (s m, sd m/s) of sloshing water
        dt = 0.0
        plan = last.get('throw_plan')
        if ex.release_actual is not None and plan is not None and 'throw_t_start' in last:
            dt = ex.release_actual.t - last['throw_t_start'] - plan.swing.t_release
        rec['release_error'] = release_error(rec['release_planned'], rec['release_actual'], dt,
                                             sc.sim.gravity_m_s2)
        rec['slip_translation_m'] = float(ex.slip_translation) if _finite(ex.slip_translation) else None
        rec['slip_rotation_rad'] = float(ex.slip_rotation) if _finite(ex.slip_rotation) else None
        rec['max_tracking_error_rad'] = float(ex.max_tracking_error)
        rec['release_tracking_error_rad'] = (float(ex.release_tracking_error)
                                             if _finite(ex.release_tracking_error) else None)
        rec['torque_saturated_steps'] = int(getattr(ex, 'torque_saturated_steps', 0))
    out = rep.outcome
    if out is not None:
        rec['outcome'] = {k: (float(getattr(out, k)) if _finite(getattr(out, k, None)) else None)
                          for k in ('flip_angle', 'landing_error', 'tilt', 'settle_time', 'flight_time')}
        rec['outcome'].update(upright=bool(out.upright), on_target=bool(out.on_target),
                              success=bool(out.success), first_impact_with=getattr(out, 'first_impact_with', ''),
                              final_p_WB=_vec(out.final_X_WB[:3, 3]))
        rec['failure_reason'] = out.failure_reason or ('' if rep.success else rep.phase)
    else:
        # Grouped by phase (the message keeps the details).
        rec['failure_reason'] = '' if rep.success else f'{rep.phase} failed'
    return rec


def write_records(records: list, out_dir: str, name: str = 'records') -> dict:
    """Write records as JSON lines and a flat CSV; returns the paths."""
    os.makedirs(out_dir, exist_ok=True)
    jl = os.path.join(out_dir, f'{name}.jsonl')
    with open(jl, 'w') as f:
        for r in records:
            f.write(json.dumps(r) + '\n')
    csv_path = os.path.join(out_dir, f'{name}.csv')
    cols = ['index', 'seed', 'profile', 'target_distance_m', 'target_azimuth_deg', 'success', 'phase',
            'failure_reason', 'outcome.flip_angle', 'outcome.landing_error', 'outcome.tilt',
            'outcome.settle_time', 'cap_error_m', 'slip_translation_m', 'slip_rotation_rad',
            'release_error.position_m', 'release_error.velocity_m_s', 'release_error.omega_rad_s',
            'plan.solve_time', 'wall_time_s', 'sim_time_s']
    with open(csv_path, 'w') as f:
        f.write(','.join(cols) + '\n')
        for r in records:
            row = []
            for c in cols:
                v = r
                for part in c.split('.'):
                    v = v.get(part) if isinstance(v, dict) else None
                row.append('' if v is None else (f'{v:.6g}' if isinstance(v, float) else str(v).replace(',', ';')))
            f.write(','.join(row) + '\n')
    return {'jsonl': jl, 'csv': csv_path}


def read_records(path: str) -> list:
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def summarize(records: list) -> dict:
    """Campaign summary: success rate, failure reasons, error statistics."""
    n = len(records)
    ok = [r for r in records if r.get('success')]

    def stat(key_fn):
        vals = [v for v in (key_fn(r) for r in records) if v is not None and math.isfinite(v)]
        if not vals:
            return None
        a = np.asarray(vals)
        return {'n': len(a), 'median': float(np.median(a)), 'p95': float(np.percentile(a, 95)),
                'mean': float(a.mean()), 'max': float(a.max())}

    reasons = {}
    for r in records:
        if not r.get('success'):
            k = r.get('failure_reason') or r.get('phase') or 'unknown'
            reasons[k] = reasons.get(k, 0) + 1
    get = lambda *ks: (lambda r: _dig(r, ks))  # noqa: E731
    return {
        'throws': n, 'successes': len(ok), 'success_rate': (len(ok) / n) if n else None,
        'failure_reasons': reasons,
        'landing_error_m': stat(get('outcome', 'landing_error')),
        'landing_error_success_m': stat(lambda r: _dig(r, ('outcome', 'landing_error')) if r.get('success') else None),
        'tilt_rad': stat(get('outcome', 'tilt')),
        'flip_angle_rad': stat(get('outcome', 'flip_angle')),
        'cap_error_m': stat(get('cap_error_m')),
        'slip_translation_m': stat(get('slip_translation_m')),
        'slip_rotation_rad': stat(get('slip_rotation_rad')),
        'release_position_error_m': stat(get('release_error', 'position_m')),
        'release_velocity_error_m_s': stat(get('release_error', 'velocity_m_s')),
        'release_omega_error_rad_s': stat(get('release_error', 'omega_rad_s')),
        'plan_time_s': stat(get('plan', 'solve_time')),
        'wall_time_s': stat(get('wall_time_s')),
        'sim_time_s': stat(get('sim_time_s')),
    }


def per_world_summary(records: list) -> list:
    """Per randomised world (records with a 'world'): its seed, throws,
    successes, failure reasons and drawn values, in world-seed order."""
    worlds: dict = {}
    for r in records:
        w = r.get('world')
        if not w:
            continue
        e = worlds.setdefault(w['seed'], {'seed': w['seed'], 'throws': 0, 'successes': 0, 'failure_reasons': {},
                                          'drawn': {k: v for k, v in w.items()
                                                    if k not in ('seed', 'overrides', 'quantities', 'spec')}})
        e['throws'] += 1
        e['successes'] += bool(r.get('success'))
        if not r.get('success'):
            k = r.get('failure_reason') or r.get('phase') or 'unknown'
            e['failure_reasons'][k] = e['failure_reasons'].get(k, 0) + 1
    return [worlds[k] for k in sorted(worlds)]


def throw_order(records: list) -> dict:
    """{record index: 0-based position of the throw within its world} (the
    nominal world counts as one world)."""
    by_world: dict = {}
    for r in records:
        by_world.setdefault((r.get('world') or {}).get('seed'), []).append(r['index'])
    return {i: k for idx in by_world.values() for k, i in enumerate(sorted(idx))}


def learning_summary(records: list, late_from: int = 5) -> dict:
    """The learning curve: per throw position within its world (0-based),
    throws, successes and the median true landing error (scoring); success
    over positions >= late_from (throws 6-10 of 10 for late_from 5); how the
    scene camera's verdicts agree with the truth; the true impact angle error
    (deg, impact - planned, + over-rotated) of the throws the camera called
    under- / over-rotated from the fall direction, and how often that sign was right."""
    order = throw_order(records)
    curve: dict = {}
    for r in records:
        k = order[r['index']]
        e = curve.setdefault(k, {'position': k, 'throws': 0, 'successes': 0, 'landing_errors_m': []})
        e['throws'] += 1
        e['successes'] += bool(r.get('success'))
        le = (r.get('outcome') or {}).get('landing_error')
        if le is not None:
            e['landing_errors_m'].append(le)
    rows = []
    for k in sorted(curve):
        e = curve[k]
        le = e.pop('landing_errors_m')
        e['landing_error_m_median'] = float(np.median(le)) if le else None
        rows.append(e)
    late = [r for r in records if order[r['index']] >= late_from]
    seen = [r for r in records if r.get('landed_seen')]
    agree = sum(r['landed_seen']['status'] == 'upright' and bool(r['outcome'].get('upright'))
                or r['landed_seen']['status'] != 'upright' and not r['outcome'].get('upright') for r in seen)
    impact = {}
    for sign, name in ((-1, 'under'), (1, 'over')):
        a = [math.degrees(r['outcome']['impact_angle'] - r['release_planned']['impact_angle']) for r in seen
             if r['landed_seen'].get('flip_sign') == sign and r['outcome'].get('impact_angle') is not None
             and (r.get('release_planned') or {}).get('impact_angle') is not None]
        right = sum((x > 0) == (sign > 0) for x in a)
        impact[name] = {'n': len(a), 'sign_right': right,
                        'true_error_deg_median': float(np.median(a)) if a else None,
                        'true_error_deg_range': [float(min(a)), float(max(a))] if a else None}
    pe = [r['landed_seen']['position_error_vs_truth_m'] for r in seen
          if r['landed_seen'].get('position_error_vs_truth_m') is not None]
    return {'curve': rows, 'late_from_position': late_from, 'late_throws': len(late),
            'late_successes': sum(bool(r.get('success')) for r in late),
            'late_success_rate': (sum(bool(r.get('success')) for r in late) / len(late)) if late else None,
            'landings_seen': len(seen), 'upright_verdict_agrees': agree,
            'seen_position_error_m_median': float(np.median(pe)) if pe else None,
            'seen_position_error_m_p95': float(np.percentile(pe, 95)) if pe else None,
            'true_impact_angle_by_seen_flip_sign': impact}


def identification_summary(records: list) -> dict:
    """Payload identification errors (estimate - world truth) over the records
    that have one: mass (kg) and COM height (m), median |error|, p95 |error|, mean."""
    out = {}
    for k in ('mass_error_kg', 'com_z_error_m'):
        v = np.array([r['payload_estimate'][k] for r in records if r.get('payload_estimate')], float)
        out[k] = None if not len(v) else {'n': int(len(v)), 'mean': float(v.mean()),
                                          'median_abs': float(np.median(np.abs(v))),
                                          'p95_abs': float(np.percentile(np.abs(v), 95)),
                                          'max_abs': float(np.abs(v).max())}
    return out


def _dig(r, keys):
    for k in keys:
        if not isinstance(r, dict):
            return None
        r = r.get(k)
    return r if isinstance(r, (int, float)) and not isinstance(r, bool) else None
