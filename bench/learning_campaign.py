#!/usr/bin/env python3
"""Campaign: learning from misses against no learning, on the same
randomised worlds, targets and seeds (issue 14).

For each world (one bottle: randomised world seed 1000 * seed + i, as
bench/evaluate.py --randomize-world numbers them) the same throws run twice
in this one process, on one warm backend: first without learning, then with
a fresh learner (bottleflip_executive/throw_learning.py) that after each
throw updates the aim and the spin from the scene camera's view of the
landing (perception only; the simulator's truth only scores). Records are
appended throw by throw to OUT/records_nolearn.jsonl and
OUT/records_learn.jsonl. Ctrl-C stops after the running throw and keeps it
(a second Ctrl-C stops at once); the same command again runs the throws that
are missing, a learn-mode world going on from the learner state saved after
its last recorded throw (OUT/learning_state/). --report (also
after the run) writes OUT/summary.json, OUT/learning_curve.png and
OUT/report.md.

    nice -n 10 python bench/learning_campaign.py --worlds 6 --throws-per-world 10 --seed 41 \
        --water-model rigid --out bench/results/learning/rigid

or both modes at once, one process each (--modes nolearn / --modes learn on
the same OUT; each mode's worlds and throws are the same either way).
    python bench/learning_campaign.py --report --out bench/results/learning/rigid
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
import _paths  # noqa: E402,F401

import numpy as np  # noqa: E402

from bottleflip_executive import campaign  # noqa: E402
from bottleflip_executive import campaign_engines as engines  # noqa: E402

MODES = ('nolearn', 'learn')


def read(out: str, mode: str) -> list:
    path = os.path.join(out, f'records_{mode}.jsonl')
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def run(args) -> None:
    import evaluate
    from bottleflip_sim.world_randomizer import RandomizeSpec
    spec = RandomizeSpec(water_model=args.water_model,
                         **({'fill_range': tuple(args.fill_range)} if args.fill_range else {}))
    region = dict(campaign.DEFAULT_TARGET_REGION)
    tasks = evaluate.make_tasks(args.worlds * args.throws_per_world, args.seed, region, set(),
                                args.throws_per_world)
    os.makedirs(args.out, exist_ok=True)
    setups = {m: engines.make_setup(scenario_path=args.scenario, randomize=spec.to_dict(), learn=(m == 'learn'),
                                    identify_payload=args.identify_payload, plan_water=args.plan_water,
                                    identify_fill=args.identify_fill,
                                    calibrate_gripper=args.calibrate_gripper,
                                    planner_config_path=args.planner_config,
                                    learn_state_dir=os.path.join(args.out, 'learning_state'),
                                    learn_params=args.learn_params)
              for m in args.modes}
    done = {m: {r['index'] for r in read(args.out, m)} for m in args.modes}
    by_world: dict = {}
    for t in tasks:
        by_world.setdefault(t.world_seed, []).append(t)
    t0 = time.time()
    with engines.StopAfterThrow() as stop:       # Ctrl-C: stop after the running throw
        _run_worlds(args, by_world, done, setups, stop, t0)
    if stop.requested:
        print('interrupted: the finished throws are kept', flush=True)
    with open(os.path.join(args.out, 'command.txt'), 'a') as f:
        f.write(' '.join(['python', 'bench/learning_campaign.py'] + sys.argv[1:]) + '\n')


def _run_worlds(args, by_world, done, setups, stop, t0) -> None:
    for w, wt in by_world.items():
        for m in args.modes:
            todo = [t for t in wt if t.index not in done[m]]
            if not todo:
                continue
            if stop.requested:
                return
            if m == 'learn':
                _world_learner(setups[m], w, resumed=len(todo) < len(wt))
            with open(os.path.join(args.out, f'records_{m}.jsonl'), 'a') as f:
                for t in todo:
                    if stop.requested:
                        return
                    rec = engines.run_throw_task(t, setups[m])
                    f.write(json.dumps(rec, default=campaign_default) + '\n')
                    f.flush()
                    print(f'[{time.time() - t0:6.0f} s] world {w} {m:<7} throw {t.index}: '
                          f"{'SUCCESS' if rec['success'] else rec.get('failure_reason')} "
                          f"seen {rec.get('landed_seen', {}).get('status', '-')} "
                          f"corr {json.dumps(rec.get('correction'))}", flush=True)


def _world_learner(setup, world_seed, resumed: bool) -> None:
    """The learn mode's learner for a world: a fresh one, or, when the world is
    resumed after an interrupted run (some of its throws recorded), the state
    the learner saved after its last recorded throw (OUT/learning_state/)."""
    from bottleflip_executive.throw_learning import ThrowLearner, learning_params
    backend = engines.worker_backend(setup)
    backend.learner = None                       # a fresh learner for this world
    path = engines.learner_state_path(setup, world_seed)
    if resumed and os.path.exists(path):
        backend.learner = (world_seed, ThrowLearner.load(path, learning_params(setup.learn_params)))
        print(f'world {world_seed}: resumed with the learner state in {path}', flush=True)


def campaign_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return str(o)


def report(out: str, late_from: int) -> dict:
    recs = {m: read(out, m) for m in MODES}
    worlds = sorted({(r.get('world') or {}).get('seed') for m in MODES for r in recs[m]}, key=str)
    # only worlds both modes finished compare
    complete = [w for w in worlds if all(
        len([r for r in recs[m] if (r.get('world') or {}).get('seed') == w]) > late_from for m in MODES)]
    sel = {m: [r for r in recs[m] if (r.get('world') or {}).get('seed') in complete] for m in MODES}
    summary = {'worlds': complete, 'late_from_position': late_from}
    for m in MODES:
        s = campaign.learning_summary(sel[m], late_from)
        s['throws'] = len(sel[m])
        s['successes'] = sum(bool(r['success']) for r in sel[m])
        s['failure_reasons'] = {}
        for r in sel[m]:
            if not r['success']:
                k = r.get('failure_reason') or r.get('phase')
                s['failure_reasons'][k] = s['failure_reasons'].get(k, 0) + 1
        s['per_world'] = []
        order = campaign.throw_order(sel[m])
        for w in complete:
            rw = [r for r in sel[m] if (r.get('world') or {}).get('seed') == w]
            s['per_world'].append({'world': w, 'throws': len(rw), 'successes': sum(bool(r['success']) for r in rw),
                                   'late_successes': sum(bool(r['success']) for r in rw if order[r['index']] >= late_from),
                                   'late_throws': sum(order[r['index']] >= late_from for r in rw),
                                   'outcomes': ''.join('S' if r['success'] else (r.get('failure_reason') or '?')[0]
                                                       for r in sorted(rw, key=lambda r: r['index'])),
                                   'final_correction': sorted(rw, key=lambda r: r['index'])[-1].get('correction')})
        summary[m] = s
    # the view just before the impact against the truth (scoring only)
    pairs = [(r['impact_seen']['error_rad'], r['impact_seen']['true_error_rad']) for r in sel['learn']
             if r.get('impact_seen') and r['impact_seen'].get('true_error_rad') is not None]
    if pairs:
        d = np.degrees(np.abs(np.subtract(*zip(*pairs))))
        summary['impact_view'] = {'n': len(pairs), 'abs_diff_deg_median': float(np.median(d)),
                                  'abs_diff_deg_p95': float(np.percentile(d, 95)),
                                  'throws_without_view': sum(1 for r in sel['learn'] if r.get('outcome')
                                                             and not r.get('impact_seen'))}
    # the earlier learner that used the fall direction's sign (records_learn_signrule.jsonl), on its whole worlds
    sr = read(out, 'learn_signrule')
    if sr:
        ws = sorted({(r.get('world') or {}).get('seed') for r in sr}, key=str)
        ws = [w for w in ws if len([r for r in sr if (r.get('world') or {}).get('seed') == w]) ==
              len([r for r in recs['nolearn'] if (r.get('world') or {}).get('seed') == w])]
        both = {}
        for name, rr in (('learn_signrule', sr), ('nolearn', recs['nolearn'])):
            x = [r for r in rr if (r.get('world') or {}).get('seed') in ws]
            ls = campaign.learning_summary(x, late_from)
            both[name] = {'throws': len(x), 'successes': sum(bool(r['success']) for r in x),
                          'late_successes': ls['late_successes'], 'late_throws': ls['late_throws']}
        summary['sign_rule'] = {'worlds': ws, **both}
    with open(os.path.join(out, 'summary.json'), 'w') as f:
        json.dump(summary, f, indent=1)
    plot(out, summary)
    write_md(out, summary)
    return summary


def plot(out: str, summary: dict) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    for m, style in (('nolearn', 'o--'), ('learn', 's-')):
        c = summary[m]['curve']
        k = [e['position'] + 1 for e in c]
        ax[0].plot(k, [e['successes'] / e['throws'] for e in c], style, label=m)
        ax[1].plot(k, [1e3 * (e['landing_error_m_median'] or float('nan')) for e in c], style, label=m)
    ax[0].set_xlabel('throw in its world')
    ax[0].set_ylabel('success rate over worlds')
    ax[0].set_ylim(-0.05, 1.05)
    ax[1].set_xlabel('throw in its world')
    ax[1].set_ylabel('median landing error (mm, truth)')
    for a in ax:
        a.grid(alpha=0.3)
        a.legend()
    fig.suptitle(f"{len(summary['worlds'])} randomised worlds: learning vs no learning (same throws)")
    fig.tight_layout()
    fig.savefig(os.path.join(out, 'learning_curve.png'), dpi=110)
    plt.close(fig)


def write_md(out: str, s: dict) -> None:
    lf = s['late_from_position']
    lines = [f"# Learning from misses: {len(s['worlds'])} randomised worlds", '',
             f"Worlds (seeds): {', '.join(str(w) for w in s['worlds'])}. Command: see command.txt.", '',
             '![learning curve](learning_curve.png)', '',
             f'| | throws | successes | throws {lf + 1}-.. of each world | landing seen | upright verdict = truth |',
             '|---|---|---|---|---|---|']
    for m in MODES:
        x = s[m]
        lines.append(f"| {m} | {x['throws']} | {x['successes']} | {x['late_successes']}/{x['late_throws']} | "
                     f"{x['landings_seen']} | {x['upright_verdict_agrees']} |")
    lines += ['', '| throw in world | ' + ' | '.join(str(e['position'] + 1) for e in s['learn']['curve']) + ' |',
              '|---' * (len(s['learn']['curve']) + 1) + '|']
    for m in MODES:
        lines.append(f'| {m} success | ' + ' | '.join(f"{e['successes']}/{e['throws']}" for e in s[m]['curve']) + ' |')
        lines.append(f'| {m} landing error mm | ' + ' | '.join(
            '-' if e['landing_error_m_median'] is None else f"{1e3 * e['landing_error_m_median']:.0f}"
            for e in s[m]['curve']) + ' |')
    lines += ['', '| world | no learning | learning | final correction (learning) |', '|---|---|---|---|']
    for a, b in zip(s['nolearn']['per_world'], s['learn']['per_world']):
        c = b['final_correction'] or {}
        lines.append(f"| {a['world']} | {a['outcomes']} | {b['outcomes']} | aim {c.get('aim_along_m', 0):+.3f} / "
                     f"{c.get('aim_lateral_m', 0):+.3f} m, spin {c.get('dw_flip_rad_s', 0):+.2f} rad/s |")
    lines += ['', 'Outcome letters: S success, f fell_over, m missed_platform, other: first letter of the reason.',
              '', 'The fall direction as the sign of the flip error (what the ROS executive falls back on without '
              'impact frames): true impact angle minus planned (deg, + over-rotated; scoring only) of the '
              'landings the scene camera called under- / over-rotated from the way they fell, and how often '
              'the sign was right:', '']
    for m in MODES:
        lines.append(f"- {m}: {json.dumps(s[m]['true_impact_angle_by_seen_flip_sign'])}")
    if s.get('impact_view'):
        v = s['impact_view']
        lines += ['', f"Flip error seen just before the impact against the truth (learning run, {v['n']} throws): "
                      f"|difference| median {v['abs_diff_deg_median']:.1f} deg, p95 {v['abs_diff_deg_p95']:.1f} deg; "
                      f"{v['throws_without_view']} thrown bottles not seen in those frames."]
    if s.get('sign_rule'):
        g = s['sign_rule']
        lines += ['', f"Earlier learner, spin from the fall direction's sign only (records_learn_signrule.jsonl), "
                      f"worlds {', '.join(str(w) for w in g['worlds'])}: "
                      f"{g['learn_signrule']['successes']}/{g['learn_signrule']['throws']} "
                      f"(late {g['learn_signrule']['late_successes']}/{g['learn_signrule']['late_throws']}) against "
                      f"no learning {g['nolearn']['successes']}/{g['nolearn']['throws']} "
                      f"(late {g['nolearn']['late_successes']}/{g['nolearn']['late_throws']})."]
    lines += ['', f"Scene camera base position vs truth: median "
              f"{1e3 * (s['learn']['seen_position_error_m_median'] or float('nan')):.1f} mm, p95 "
              f"{1e3 * (s['learn']['seen_position_error_m_p95'] or float('nan')):.1f} mm (learning run)."]
    with open(os.path.join(out, 'report.md'), 'w') as f:
        f.write('\n'.join(lines) + '\n')


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--worlds', type=int, default=6)
    ap.add_argument('--throws-per-world', type=int, default=10)
    ap.add_argument('--seed', type=int, default=41)
    ap.add_argument('--water-model', choices=['rigid', 'slosh'], default='rigid')
    ap.add_argument('--fill-range', type=float, nargs=2, default=None)
    ap.add_argument('--identify-payload', action='store_true',
                    help='identify the bottle mass and COM height after the lift (bench/evaluate.py --identify-payload)')
    ap.add_argument('--identify-fill', choices=('mass', 'water'), default='mass',
                    help="with --plan-water: the fill from the identified mass and the nominal empty shell "
                         "('mass') or also from how far the water moves the COM when the bottle is held "
                         "cap-down ('water', payload_id.identify_fill)")
    ap.add_argument('--plan-water', action='store_true',
                    help='with --identify-payload: plan with the water at the identified fill')
    ap.add_argument('--calibrate-gripper', action='store_true',
                    help="measure the gripper's open response before each throw (bench/evaluate.py "
                         '--calibrate-gripper)')
    ap.add_argument('--planner-config', default='',
                    help='planner settings YAML merged over bottleflip_planner/config/planner.yaml, for both '
                         'modes (for example bench/configs/planner_residual_randomized.yaml: the release '
                         'residual calibrated in randomised worlds as the prior the learner starts from)')
    ap.add_argument('--scenario', default='',
                    help='scenario YAML merged over the packaged default_scenario.yaml (the nominal world '
                         'the randomiser draws around; for example bench/configs/scenario_settle5.yaml: the '
                         'settle window campaigns before session 13 ran with)')
    ap.add_argument('--modes', nargs='+', choices=MODES, default=list(MODES),
                    help='run only these (two processes, one per mode, at the same time on one OUT: '
                         'both write their own records file)')
    ap.add_argument('--learn-param', action='append', default=[], metavar='NAME=VALUE',
                    help='a throw_learning.LearningParams field for the learn mode, repeatable (for example '
                         'fall_aim_step_rad_s=0: the learner without the fall set-point)')
    ap.add_argument('--late-from', type=int, default=5, help='0-based throw position from which "late" counts')
    ap.add_argument('--out', default=os.path.join(ROOT, 'bench', 'results', 'learning', 'rigid'))
    ap.add_argument('--report', action='store_true', help='only rebuild summary, plot and report from the records')
    args = ap.parse_args(argv)
    if args.plan_water and not args.identify_payload:
        ap.error('--plan-water needs --identify-payload (the fill comes from the identified mass)')
    if args.identify_fill != 'mass' and not args.plan_water:
        ap.error('--identify-fill water needs --plan-water')
    args.learn_params = {}
    for item in args.learn_param:
        name, _, value = item.partition('=')
        try:
            args.learn_params[name.strip()] = float(value)      # no '=': float('') fails too
        except ValueError:
            ap.error(f'--learn-param {item!r}: expected NAME=NUMBER')
    from bottleflip_executive.throw_learning import learning_params
    try:
        learning_params(args.learn_params)
    except ValueError as e:
        ap.error(f'--learn-param: {e}')
    if not args.report:
        run(args)
    s = report(args.out, args.late_from)
    for m in MODES:
        x = s[m]
        print(f"{m:<8} throws {x['throws']:>4} success {x['successes']:>4}  late {x['late_successes']}/{x['late_throws']}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
