#!/usr/bin/env python3
"""Run chosen throws of an in-process campaign again, one after another in
this process (a diagnosis of some throws without the whole campaign).

    nice -n 10 python bench/rerun_tasks.py --seed 43 --n 200 --throws-per-world 10 \\
        --randomize-world --water-model rigid --identify-payload --calibrate-gripper \\
        --index 27 51 54 --planner-config bench/configs/planner_flip_skip_off.yaml --out F.jsonl

The tasks are evaluate.py's (the same seeds, targets and worlds for the same
--seed, --n and --throws-per-world), so a throw here is the campaign's throw
with that index; only the process history differs (the warm starts of the
release NLP come from the throws run before in the same process: here only
the chosen ones). Writes one JSON line per throw (index, success, phase,
failure reason, message, plan_throw wall time) and prints a summary.
"""
from __future__ import annotations

import argparse
import json
import os
import time

import _paths  # noqa: F401  (workspace packages on sys.path)

import evaluate  # noqa: E402
from bottleflip_executive import campaign, campaign_engines as engines  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--seed', type=int, required=True)
    ap.add_argument('--n', type=int, required=True, help="the campaign's number of throws")
    ap.add_argument('--throws-per-world', type=int, default=10)
    ap.add_argument('--randomize-world', action='store_true')
    ap.add_argument('--water-model', choices=['slosh', 'rigid'], default='slosh')
    ap.add_argument('--identify-payload', action='store_true')
    ap.add_argument('--calibrate-gripper', action='store_true')
    ap.add_argument('--planner-config', default='')
    ap.add_argument('--index', type=int, nargs='+', required=True)
    ap.add_argument('--out', required=True)
    a = ap.parse_args()
    randomize = None
    if a.randomize_world:
        from bottleflip_sim.world_randomizer import RandomizeSpec
        randomize = RandomizeSpec(water_model=a.water_model).to_dict()
    tasks = evaluate.make_tasks(a.n, a.seed, dict(campaign.DEFAULT_TARGET_REGION), set(),
                                a.throws_per_world if a.randomize_world else 0)
    setup = engines.make_setup(randomize=randomize, identify_payload=a.identify_payload,
                               calibrate_gripper=a.calibrate_gripper, planner_config_path=a.planner_config)
    chosen = [t for t in tasks if t.index in set(a.index)]
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    t0 = time.time()
    rows = []
    with open(a.out, 'w') as f:
        for t in chosen:
            rec = engines.run_throw_task(t, setup)
            row = {'index': t.index, 'success': bool(rec['success']), 'phase': rec['phase'],
                   'failure_reason': rec.get('failure_reason'), 'message': rec['message'],
                   'plan_throw_s': rec['phase_durations_s'].get('plan_throw')}
            rows.append(row)
            f.write(json.dumps(row) + '\n')
            f.flush()
            print(f"[{time.time() - t0:6.0f} s] throw {t.index}: "
                  f"{'SUCCESS' if row['success'] else row['failure_reason'] or row['phase']}", flush=True)
    print(f"{sum(r['success'] for r in rows)}/{len(rows)} succeeded, "
          f"{sum(r['phase'] == 'plan_throw' for r in rows)} failed to plan")


if __name__ == '__main__':
    main()
