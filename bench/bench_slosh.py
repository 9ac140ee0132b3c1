#!/usr/bin/env python3
"""How much flip the sloshing water costs: free flights of the water bottle
(bottle.water.model slosh) released like a campaign throw (pitch rate
6.9 rad/s about the horizontal flip axis, axis tilted 31 deg back, 0.77 s of
flight: the planned release of a 2.1 m throw), per fill fraction, against
the rigid bottle's |w| T, and against the planner's prediction
(bottleflip_core.sloshing_water.planar_flight: the same physics, no
simulator). Prints a table, writes bench/results/slosh_rotation_loss.json.

    python bench/bench_slosh.py [--fills 0.3 0.4 0.5 0.6 0.7] [--omega 6.9 | --omegas W ...] [--flight 0.77 ...]
                                [--damping-times 0.01 0.05 0.2]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys

import _paths  # noqa: F401  (workspace packages on sys.path)
import numpy as np

from bottleflip_core.rotations import rotation_angle
from bottleflip_core.scenario import load_scenario
from bottleflip_core.sloshing_water import planar_flight
from bottleflip_sim.slosh import split_mass
from bottleflip_sim.world import World

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'results', 'slosh_rotation_loss.json')


def flight(fill: float, omega: float, t_flight: float, damping_time_s: float = 0.05) -> dict:
    sc = load_scenario(overrides={'bottle': {'water': {'model': 'slosh', 'fill_fraction': fill,
                                                       'damping_time_s': damping_time_s}}})
    w = World(sc)
    try:
        z = np.array([-0.488, -0.16, 0.858])
        z /= np.linalg.norm(z)
        axis = np.cross([0.0, 0.0, 1.0], [0.99, 0.15, 0.0])
        axis /= np.linalg.norm(axis)
        x = np.cross([0.0, 1.0, 0.0], z)
        x /= np.linalg.norm(x)
        X = np.eye(4)
        X[:3, :3] = np.column_stack([x, np.cross(z, x), z])
        X[:3, 3] = [0.0, 3.0, 2.0]                       # away from robot and platforms
        w.spawn_free_bottle(X, w_WB=(omega * axis).tolist(), v_WBcm=[0.0, 0.0, 9.81 * t_flight / 2])
        angle, R_prev = 0.0, w.bottle_pose()[:3, :3]
        s_max = 0.0
        for _ in range(int(round(t_flight / w.dt))):
            w.step()
            R = w.bottle_pose()[:3, :3]
            angle += rotation_angle(R_prev.T @ R)
            R_prev = R
            s_max = max(s_max, w.water_state()[0] if not math.isnan(w.water_state()[0]) else 0.0)
        sp = split_mass(sc.bottle)
        pred = planar_flight(sp, omega, t_flight)
        return {'predicted_rotation_deg': math.degrees(pred.rotation_rad),
                'prediction_error_deg': math.degrees(pred.rotation_rad - angle),
                'predicted_omega_end_rad_s': pred.omega_rad_s, 'predicted_travel_m': pred.s_m,
                'fill': fill, 'damping_time_s': damping_time_s, 'water_kg': sp.water_total_kg, 'sliding_kg': sp.m_water,
                'rotation_deg': math.degrees(angle), 'rigid_deg': math.degrees(omega * t_flight),
                'loss_deg': math.degrees(omega * t_flight - angle),
                'omega_end_rad_s': float(np.linalg.norm(w.bottle_state().w_WB)), 'water_travel_max_m': s_max}
    finally:
        w.close()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--fills', type=float, nargs='+', default=[0.3, 0.4, 0.5, 0.6, 0.7])
    ap.add_argument('--omega', type=float, default=6.9)
    ap.add_argument('--flight', type=float, nargs='+', default=[0.77])
    ap.add_argument('--damping-times', type=float, nargs='+', default=[0.05],
                    help='bottle.water.damping_time_s values (s; the scenario default is 0.05)')
    ap.add_argument('--out', default=OUT)
    ap.add_argument('--omegas', type=float, nargs='+', default=None, help='several pitch rates (rad/s)')
    args = ap.parse_args(argv)
    omegas = args.omegas or [args.omega]
    rows = [flight(f, om, tf, tau) for tau in args.damping_times for om in omegas for tf in args.flight
            for f in args.fills]
    print(f"{'tau s':>5} {'fill':>5} {'water kg':>9} {'sliding kg':>10} {'rotation deg':>12} {'loss deg':>9} {'w end':>6} {'travel mm':>9} {'pred deg':>9} {'err deg':>8}")
    for r in rows:
        print(f"{r['damping_time_s']:5.2f} {r['fill']:5.2f} {r['water_kg']:9.3f} {r['sliding_kg']:10.3f} {r['rotation_deg']:12.1f} "
              f"{r['loss_deg']:9.1f} {r['omega_end_rad_s']:6.2f} {r['water_travel_max_m'] * 1e3:9.1f} "
              f"{r['predicted_rotation_deg']:9.1f} {r['prediction_error_deg']:8.2f}")
    with open(args.out, 'w') as f:
        json.dump({'command': ' '.join(['python', 'bench/bench_slosh.py'] + (argv or sys.argv[1:])),
                   'omega_rad_s': omegas, 'flight_time_s': args.flight, 'rows': rows}, f, indent=2)
    print('wrote', args.out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
