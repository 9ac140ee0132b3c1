#!/usr/bin/env python3
"""Experiment: are the release kicks after the cap-down identification holds
(identify_fill 'water') PyBullet's stale friction-anchored pad contacts?

    python bench/pad_contact_refresh.py --arm control --out A.jsonl   # and, at the same time:
    python bench/pad_contact_refresh.py --arm refresh --out B.jsonl
    python bench/pad_contact_refresh.py --summary A.jsonl B.jsonl

Replays seed 60's throws in the worlds where the water-identified side was
kicked (bench/results/learning/slosh_seed60_new/README.md: 60008, 60009,
60010, 60015, 60017, 60018; 5 throws each, the campaign's settings, in-process,
serial). `refresh` drops the bottle-finger contact pairs for one physics step
right after the identification (InProcessBackend.identify_payload, patched
here only), so that the closed fingers make fresh contacts, then waits 0.2 s.
That is a simulator-side experiment, not a robot action: a real pad has no
contact cache. A kick is a release pitch rate off the plan by more than
0.5 rad/s (records' release_error.omega_rad_s).

Since commit 8e3c6b0 the simulator refreshes the pads' contacts itself, for
one physics step before every commanded motion of a holding gripper
(World._refresh_pad_contacts, gripper.pad_contact_reset), so on today's code
`--arm control` runs with that rule (results: records_rule.jsonl, 0 of 28
kicked); records_control.jsonl was made before it (9 of 28).
"""
from __future__ import annotations

import argparse
import collections
import json
import os
import sys

import _paths  # noqa: F401  (workspace packages on sys.path)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
WORLDS = (60008, 60009, 60010, 60015, 60017, 60018)
KICK_RAD_S = 0.5


def _patch_refresh():
    import pybullet as pb
    from bottleflip_executive import inprocess_backend as ipb
    orig = ipb.InProcessBackend.identify_payload

    def identify_then_refresh(self, X_GB):
        est = orig(self, X_GB)
        w = self.world
        for link in sorted(w.finger_link_ids):
            pb.setCollisionFilterPair(w.bottle, w.robot, -1, link, 0, physicsClientId=w.client)
        w.step(1)
        for link in sorted(w.finger_link_ids):
            pb.setCollisionFilterPair(w.bottle, w.robot, -1, link, 1, physicsClientId=w.client)
        w.step(200)
        return est
    ipb.InProcessBackend.identify_payload = identify_then_refresh


def run(arm: str, out: str) -> None:
    import evaluate
    from bottleflip_executive import campaign
    from bottleflip_executive import campaign_engines as engines
    from bottleflip_sim.world_randomizer import RandomizeSpec
    if arm == 'refresh':
        _patch_refresh()
    spec = RandomizeSpec(fill_range=(0.3, 0.7), water_model='slosh')
    setup = engines.make_setup(randomize=spec.to_dict(), identify_payload=True, plan_water=True,
                               calibrate_gripper=True, identify_fill='water',
                               planner_config_path=os.path.join(ROOT, 'bench', 'configs',
                                                                'planner_residual_randomized.yaml'))
    tasks = [t for t in evaluate.make_tasks(100, 60, dict(campaign.DEFAULT_TARGET_REGION), set(), 5)
             if t.world_seed in WORLDS]
    with open(out, 'w') as f:
        def on_record(rec):
            f.write(json.dumps(rec, default=float) + '\n')
            f.flush()
            dw = (rec.get('release_error') or {}).get('omega_rad_s', float('nan'))
            print(f"{rec['world']['seed']} {rec.get('failure_reason') or 'ok'} release pitch-rate error {dw:.2f} rad/s",
                  flush=True)
        engines.run_serial(tasks, setup, on_record=on_record)


def summary(paths) -> dict:
    out = {}
    for p in paths:
        recs = [json.loads(line) for line in open(p)]
        flown = [r for r in recs if r.get('release_error')]
        kicks = [r['release_error']['omega_rad_s'] for r in flown if r['release_error']['omega_rad_s'] > KICK_RAD_S]
        out[p] = {'throws': len(recs), 'flown': len(flown), 'kicks': len(kicks),
                  'max_pitch_rate_error_rad_s': max((r['release_error']['omega_rad_s'] for r in flown), default=None),
                  'outcomes': dict(collections.Counter(r.get('failure_reason') or 'ok' for r in recs))}
        print(f"{p}: {len(recs)} throws, {len(flown)} flown, {len(kicks)} kicked (> {KICK_RAD_S} rad/s), "
              f"max {out[p]['max_pitch_rate_error_rad_s']:.2f} rad/s, {out[p]['outcomes']}")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--arm', choices=('control', 'refresh'))
    ap.add_argument('--out')
    ap.add_argument('--summary', nargs='+', metavar='RECORDS')
    ap.add_argument('--summary-out', default='')
    a = ap.parse_args(argv)
    if a.summary:
        s = summary(a.summary)
        if a.summary_out:
            with open(a.summary_out, 'w') as f:
                json.dump({'command': ' '.join(['python', 'bench/pad_contact_refresh.py'] + (argv or sys.argv[1:])),
                           'runs': s}, f, indent=1)
        return 0
    if not (a.arm and a.out):
        ap.error('--arm and --out (or --summary)')
    run(a.arm, a.out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
