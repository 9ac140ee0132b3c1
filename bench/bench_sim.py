#!/usr/bin/env python3
"""Simulator benchmark: real-time factor (as fast as possible) with the wrist
camera at 0 Hz and 5 Hz, wall time per rendered frame, tracking error of a
fast swing (empty gripper and holding the bottle), and one grasp + throw.

Usage: python bench/bench_sim.py [--repeats N]
Prints a table and writes bench/results/sim.json. Timings are wall-clock on
whatever else the machine is doing; run it with `nice` on a shared machine.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
import _paths  # noqa: E402,F401  (workspace packages on sys.path)
from arm_ik import tcp_ik  # noqa: E402

from bottleflip_core.scenario import ARM_JOINT_NAMES, load_scenario  # noqa: E402
from bottleflip_core.trajectory import GripperEvent, JointTrajectoryData  # noqa: E402
from bottleflip_sim.world import World  # noqa: E402

R_WG_DOWN = np.array([[-1.0, 0, 0], [0, 1.0, 0], [0, 0, -1.0]])


def min_jerk(q_a, q_b, T, n=9, t0=0.0):
    """Knots (t, q, qd, qdd) of a min-jerk move q_a -> q_b (rad) in T s."""
    t = np.linspace(0, T, n)
    s = t / T
    dq = np.asarray(q_b) - np.asarray(q_a)
    sh = 10 * s**3 - 15 * s**4 + 6 * s**5
    d = (30 * s**2 - 60 * s**3 + 30 * s**4) / T
    dd = (60 * s - 180 * s**2 + 120 * s**3) / T**2
    return t + t0, q_a + np.outer(sh, dq), np.outer(d, dq), np.outer(dd, dq)


def chain(moves):
    """One trajectory from consecutive min-jerk moves [(q_a, q_b, T), ...]."""
    ts, qs, qds, qdds, t0 = [], [], [], [], 0.0
    for i, (qa, qb, T) in enumerate(moves):
        t, q, qd, qdd = min_jerk(qa, qb, T, t0=t0)
        sl = slice(0 if i == 0 else 1, None)
        ts.append(t[sl]); qs.append(q[sl]); qds.append(qd[sl]); qdds.append(qdd[sl])
        t0 = t[-1]
    return JointTrajectoryData(ARM_JOINT_NAMES, np.concatenate(ts), np.vstack(qs), np.vstack(qds),
                               np.vstack(qdds))


def fast_swing_traj(q0, vel_limits, amp, fraction=0.9):
    """Out-and-back swing with peak joint speeds at `fraction` of the limits."""
    amp = np.asarray(amp, float)
    T = float(np.max(1.875 * np.abs(amp) / (fraction * vel_limits)))
    return chain([(q0, q0 + amp, T), (q0 + amp, q0 + amp, 0.05), (q0 + amp, q0, T)])


def grasp_traj(w, hold_s=0.1, lift_z=0.40):
    X_WB = w.bottle_pose()

    def X_WG(dz):
        X = np.eye(4)
        X[:3, :3] = R_WG_DOWN
        X[:3, 3] = X_WB[:3, 3] + [0, 0, dz]
        return X
    q0, _ = w.arm_state()
    q_pre = tcp_ik(w.sc, X_WG(0.28), q0)[0]
    q_g = tcp_ik(w.sc, X_WG(0.18), q_pre)[0]
    q_up = tcp_ik(w.sc, X_WG(lift_z), q_g)[0]
    tr = chain([(q0, q_pre, 1.0), (q_pre, q_g, 0.8), (q_g, q_g, 0.5), (q_g, q_up, 0.8),
                (q_up, q_up, hold_s)])
    return tr, [GripperEvent(0.0, 'open', 0.08, 80.0), GripperEvent(1.85, 'close', 0.0, 80.0)], q_up


def rtf(w, camera_hz, sim_s=5.0):
    """(real-time factor, frames rendered) of executing a slow 5 s motion."""
    w.reset()
    q0, _ = w.arm_state()
    amp = np.array([0.4, -0.3, 0.3, 0.3, 0.3, -0.3, 0.5])
    tr = chain([(q0, q0 + amp, sim_s / 2), (q0 + amp, q0, sim_s / 2)])
    frames = [0]
    nxt = [w.t]

    def cam(world):
        if camera_hz > 0 and world.t + 1e-9 >= nxt[0]:
            nxt[0] = world.t + 1.0 / camera_hz
            world.render_camera()
            frames[0] += 1
    w.step_hooks.append(cam)
    try:
        t = time.perf_counter()
        res = w.execute(tr, [])
        wall = time.perf_counter() - t
    finally:
        w.step_hooks.remove(cam)
    assert res.success, res.message
    return res.duration / wall, frames[0]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--repeats', type=int, default=3)
    args = ap.parse_args()
    sc = load_scenario()
    w = World(sc, rate=0.0)
    out = {'machine': platform.node(), 'cpus': os.cpu_count(), 'repeats': args.repeats,
           'physics_rate_hz': sc.sim.physics_rate_hz, 'camera': f"{sc.camera.width}x{sc.camera.height}"}

    for hz in (0.0, 5.0):
        vals = [rtf(w, hz)[0] for _ in range(args.repeats)]
        out[f'rtf_camera_{int(hz)}hz'] = {'median': statistics.median(vals), 'min': min(vals), 'max': max(vals)}

    w.reset()
    for noise in (False, True):
        ts = []
        for _ in range(20):
            t = time.perf_counter()
            w.render_camera(noise=noise)
            ts.append(time.perf_counter() - t)
        out[f'render_ms_noise_{"on" if noise else "off"}'] = {
            'median': 1e3 * statistics.median(ts), 'min': 1e3 * min(ts), 'max': 1e3 * max(ts)}

    # Fast swing, empty gripper (peak speeds 90 % of the iiwa7 limits).
    w.reset()
    q0, _ = w.arm_state()
    amp = np.array([1.0, -0.5, 0.8, 0.5, 0.8, -0.8, 0.8])
    res = w.execute(fast_swing_traj(q0, sc.velocity_limits, amp), [])
    out['fast_swing_empty'] = {'max_tracking_error_rad': res.max_tracking_error,
                               'duration_s': res.duration,
                               'torque_saturated_steps': res.torque_saturated_steps}

    # Grasp, then fast swings holding the bottle: in the vertical x-z plane
    # (joints 2, 4, 6: the throw's plane, loads rotation about y_G, resisted
    # by the pads' normal forces) and in 3-D (also loads rotation about x_G,
    # resisted only by friction: the weak axis, ARCHITECTURE.md).
    for name, amp_h in (('fast_swing_holding_in_plane', [0.0, -0.5, 0.0, 0.6, 0.0, -0.6, 0.0]),
                        ('fast_swing_holding_3d', [0.8, -0.4, 0.6, 0.5, 0.6, -0.6, 0.8])):
        w.reset()
        tr, ev, q_up = grasp_traj(w)
        res_g = w.execute(tr, ev)
        res = w.execute(fast_swing_traj(q_up, sc.velocity_limits, np.array(amp_h)), [])
        st, sr = w.slip_since_grasp()
        out['grasp'] = {'max_tracking_error_rad': res_g.max_tracking_error}
        out[name] = {'max_tracking_error_rad': res.max_tracking_error, 'duration_s': res.duration,
                     'slip_translation_m': st, 'slip_rotation_rad': sr,
                     'still_held': 'finger' in w.bottle_contacts()}

    # A simple (untargeted) throw: shoulder/elbow forward, release mid-swing.
    w.reset()
    tr, ev, q_up = grasp_traj(w)
    w.execute(tr, ev)
    q_b = q_up + np.array([0, 0.7, 0, 0.6, 0, 0, 0])
    t = time.perf_counter()
    res = w.execute(chain([(q_up, q_b, 0.8)]), [GripperEvent(0.38, 'open', 0.06, 80.0, is_release=True)],
                    is_throw=True)
    wall = time.perf_counter() - t
    o = res.outcome
    out['simple_throw'] = {
        'max_tracking_error_rad': res.max_tracking_error,
        'release_tracking_error_rad': res.release_tracking_error,
        'slip_translation_m': res.slip_translation, 'slip_rotation_rad': res.slip_rotation,
        'release_delay_s': (res.release_actual.t - res.release_command_state.t
                            if res.release_actual is not None else float('nan')),
        'flight_time_s': o.flight_time, 'flip_angle_deg': math.degrees(o.flip_angle),
        'failure_reason': o.failure_reason, 'sim_s': res.duration, 'wall_s': wall}
    w.close()

    rows = [
        ('real-time factor, camera 0 Hz (median)', f"{out['rtf_camera_0hz']['median']:.1f}x"),
        ('real-time factor, camera 5 Hz (median)', f"{out['rtf_camera_5hz']['median']:.1f}x  (goal >= 5x)"),
        ('render, noise off (median)', f"{out['render_ms_noise_off']['median']:.1f} ms"),
        ('render, noise on (median)', f"{out['render_ms_noise_on']['median']:.1f} ms"),
        ('fast swing, empty: max tracking error', f"{out['fast_swing_empty']['max_tracking_error_rad'] * 1e3:.2f} mrad"),
        *[(f'{label}: max tracking error / slip',
           f"{out[key]['max_tracking_error_rad'] * 1e3:.2f} mrad / {out[key]['slip_translation_m'] * 1e3:.2f} mm, "
           f"{math.degrees(out[key]['slip_rotation_rad']):.2f} deg")
          for key, label in (('fast_swing_holding_in_plane', 'fast swing holding, in plane'),
                             ('fast_swing_holding_3d', 'fast swing holding, 3-D'))],
        ('simple throw: tracking max / at release',
         f"{out['simple_throw']['max_tracking_error_rad'] * 1e3:.2f} / "
         f"{out['simple_throw']['release_tracking_error_rad'] * 1e3:.2f} mrad"),
        ('simple throw: slip grasp->release',
         f"{out['simple_throw']['slip_translation_m'] * 1e3:.2f} mm / "
         f"{math.degrees(out['simple_throw']['slip_rotation_rad']):.2f} deg"),
        ('simple throw: open command -> separation', f"{out['simple_throw']['release_delay_s'] * 1e3:.0f} ms"),
        ('simple throw: wall for sim', f"{out['simple_throw']['wall_s']:.2f} s for {out['simple_throw']['sim_s']:.2f} s"),
    ]
    width = max(len(r[0]) for r in rows)
    print(f"{'quantity':<{width}}  value")
    print('-' * (width + 30))
    for k, v in rows:
        print(f'{k:<{width}}  {v}')
    os.makedirs(os.path.join(ROOT, 'bench', 'results'), exist_ok=True)
    path = os.path.join(ROOT, 'bench', 'results', 'sim.json')
    with open(path, 'w') as f:
        json.dump(out, f, indent=2, default=float)
    print(f'wrote {path}')


if __name__ == '__main__':
    main()
