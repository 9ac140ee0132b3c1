#!/usr/bin/env python3
"""Evaluation campaigns of whole throws, headless.

    python bench/evaluate.py --n 50 --workers 2                  # in-process, parallel workers
    python bench/evaluate.py --n 50 --engine dask --workers 2    # on a local Dask cluster (127.0.0.1)
    python bench/evaluate.py --n 500 --engine dask --scheduler tcp://HOST:8786   # an existing cluster
    python bench/evaluate.py --n 10 --mode ros                   # through the ROS stack (/throw)
    python bench/evaluate.py --n 200 --out results/campaign200 --report
    python bench/evaluate.py --n 200 --randomize-world --throws-per-world 10       # 20 randomised worlds
    python bench/evaluate.py --n 200 --randomize-world --randomize-only fill --fill-range 0.3 0.7
    python bench/evaluate.py --n 100 --randomize-world --throws-per-world 10 --learn   # learn from misses

Every throw's record (scenario, plan, actual release, outcome, timings) is
written as JSON lines and CSV under --out, with summary.json; --report builds
the PNG plots and report.md (bench/report.py). Bottle placement and target are
random (seeded per throw: same seed, same throw). Every engine runs the same
task function on warm per-worker backends and writes the same records
(bottleflip_executive/campaign_engines.py).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PARTIAL_RECORDS = 'records.partial.jsonl'   # records streamed while a campaign runs
import _paths  # noqa: E402,F401  (workspace packages on sys.path)

import numpy as np  # noqa: E402

from bottleflip_executive import campaign  # noqa: E402
from bottleflip_executive import campaign_engines as engines  # noqa: E402


def progress(done, total, ok, t0, width=30):
    frac = done / total if total else 1.0
    bar = '#' * int(width * frac) + '.' * (width - int(width * frac))
    el = time.time() - t0
    eta = el / done * (total - done) if done else float('nan')
    sys.stderr.write(f'\r[{bar}] {done}/{total}  success {ok}/{done}  {el:6.0f} s elapsed, ETA {eta:5.0f} s ')
    sys.stderr.flush()
    if done == total:
        sys.stderr.write('\n')


def world_seed(seed0, world_index):
    """The seed of randomised world `world_index` of a campaign seeded seed0."""
    return seed0 * 1000 + world_index


def make_tasks(n, seed0, region, videos, throws_per_world=0, envelope=None):
    """The campaign's throws: seeded per throw (same seed, same throw), the
    targets drawn from one generator seeded by seed0 (with `envelope`, an
    EnvelopeTable, only where it shows the target reached). throws_per_world > 0:
    throw i runs in randomised world i // throws_per_world (seeded by
    world_seed)."""
    rng = np.random.default_rng(seed0)

    def draw():
        if envelope is None:
            return campaign.sample_target(rng, region)
        return campaign.sample_target_in_envelope(rng, envelope, region)
    return [engines.ThrowTask(i, seed0 * 100003 + i, tuple(draw().tolist()),
                              i in videos,
                              world_seed(seed0, i // throws_per_world) if throws_per_world > 0 else None)
            for i in range(n)]


def throw_envelope_table(args):
    """The whole-throw envelope table of the campaign's scenario, profile and planner
    settings (the planner's own lookup); ValueError naming why when none matches."""
    from bottleflip_planner.envelope import load_envelope
    from bottleflip_planner.planner_config import default_planner_config
    setup = engines.make_setup(args.profile, args.scenario, planner_config_path=args.planner_config)
    scenario = engines.load_setup_scenario(setup)
    config = engines.load_setup_planner_config(setup) or default_planner_config()
    table, why = load_envelope(scenario, config, stage='throw')
    if table is None:
        raise ValueError(why)
    return table


def run_inprocess(args, tasks):
    """The throws on the chosen engine (--engine pool|dask), streamed into the progress bar."""
    setup = engines.make_setup(args.profile, args.scenario, args.video_dir,
                               nice=0 if args.scheduler else 5,   # never renice a user's cluster
                               planner_config_path=args.planner_config, viewer_port=args.viewer,
                               randomize=args.randomize_spec, identify_payload=args.identify_payload,
                               learn=args.learn, learn_state_dir=os.path.join(args.out, 'learning_state'),
                               plan_water=args.plan_water, save_plans=args.save_plans or '', identify_fill=args.identify_fill,
                               calibrate_gripper=args.calibrate_gripper,
                               plan_dir=os.path.join(args.out, 'plans') if args.save_plans else '')
    records = []
    t0 = time.time()
    progress(0, len(tasks), 0, t0)
    # Each throw's record as it finishes (an interrupted or crashed campaign keeps them; the
    # final records.jsonl replaces this file).
    os.makedirs(args.out, exist_ok=True)
    partial = os.path.join(args.out, PARTIAL_RECORDS)
    open(partial, 'w').close()

    def on_record(rec):
        records.append(rec)
        with open(partial, 'a') as f:
            f.write(json.dumps(rec) + '\n')
        progress(len(records), len(tasks), sum(r['success'] for r in records), t0)

    if args.learn:
        return engines.run_pool_by_world(tasks, setup, args.workers, on_record)
    if args.engine == 'dask':
        return engines.run_dask(tasks, setup, on_record, scheduler=args.scheduler, workers=args.workers,
                                max_retries=args.retries)
    return engines.run_pool(tasks, setup, args.workers, on_record)


def run_ros(args, tasks):
    """Start the stack with start_all.sh, call /throw per task, stop the stack."""
    env = dict(os.environ, FASTDDS_BUILTIN_TRANSPORTS='SHM')
    env.setdefault('ROS_DOMAIN_ID', str(150 + os.getpid() % 50))
    log_dir = os.path.join(args.out, 'ros_logs')
    cmd = ['bash', os.path.join(ROOT, 'scripts', 'start_all.sh'), '--log-dir', log_dir]
    if args.scenario:
        cmd += ['--scenario', args.scenario]
    stack = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                             start_new_session=True)
    records = []
    try:
        for line in stack.stdout:
            sys.stderr.write('  ' + line)
            if 'all nodes ready' in line:
                break
            if stack.poll() is not None:
                raise RuntimeError('the ROS stack did not start')
        import rclpy
        from bottleflip_interfaces.srv import Throw
        rclpy.init()
        node = rclpy.create_node('bottleflip_evaluate')
        cli = node.create_client(Throw, '/throw')
        if not cli.wait_for_service(timeout_sec=30):
            raise RuntimeError('/throw not available')
        t0 = time.time()
        for task in tasks:
            index, seed, target = task.index, task.seed, list(task.target)
            req = Throw.Request()
            req.target.header.frame_id = 'world'
            req.target.pose.position.x, req.target.pose.position.y, req.target.pose.position.z = target
            req.target.pose.orientation.w = 1.0
            req.reset_scene, req.randomize_bottle, req.seed = True, True, seed
            w0 = time.perf_counter()
            fut = cli.call_async(req)
            rclpy.spin_until_future_complete(node, fut, timeout_sec=args.throw_timeout)
            resp = fut.result()
            rec = {'version': campaign.RECORD_VERSION, 'mode': 'ros', 'index': index, 'seed': seed,
                   'target': target, 'target_distance_m': math.hypot(target[0], target[1]),
                   'target_azimuth_deg': math.degrees(math.atan2(target[1], target[0])),
                   'wall_time_s': time.perf_counter() - w0}
            if resp is None:
                rec.update(success=False, phase='timeout', failure_reason='timeout', message='no answer')
            else:
                o = resp.outcome
                rec.update(success=resp.success, phase=resp.phase, message=resp.message,
                           failure_reason='' if resp.success else (o.failure_reason or resp.phase),
                           phase_durations_s=dict(zip(resp.phase_names, resp.phase_durations)),
                           slip_translation_m=o.slip_translation, slip_rotation_rad=o.slip_rotation,
                           outcome={'flip_angle': o.flip_angle, 'landing_error': o.landing_error, 'tilt': o.tilt,
                                    'settle_time': o.settle_time, 'flight_time': o.flight_time,
                                    'upright': o.upright, 'on_target': o.on_target, 'success': o.success,
                                    'final_p_WB': [o.final_pose.position.x, o.final_pose.position.y,
                                                   o.final_pose.position.z]})
            records.append(rec)
            progress(len(records), len(tasks), sum(r['success'] for r in records), t0)
        node.destroy_node()
        rclpy.try_shutdown()
    finally:
        os.killpg(stack.pid, signal.SIGINT)
        try:
            stack.wait(30)
        except subprocess.TimeoutExpired:
            os.killpg(stack.pid, signal.SIGKILL)
    return records


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--n', type=int, default=50)
    ap.add_argument('--workers', type=int, default=2)
    ap.add_argument('--mode', choices=['inprocess', 'ros'], default='inprocess')
    ap.add_argument('--engine', choices=engines.ENGINES, default='pool',
                    help='where in-process throws run: a process pool here (default) or Dask distributed')
    ap.add_argument('--scheduler', default='',
                    help='tcp://HOST:PORT of an existing Dask scheduler (--engine dask); '
                         'default: a local cluster of --workers processes on 127.0.0.1')
    ap.add_argument('--retries', type=int, default=1,
                    help='--engine dask: resubmit a throw whose worker died this many times, '
                         'then record it as "worker died"')
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--profile', default='', help='robot profile override (iiwa7 | iiwa14)')
    ap.add_argument('--scenario', default='', help='scenario YAML (merged over the default)')
    ap.add_argument('--planner-config', default='',
                    help='planner settings YAML merged over bottleflip_planner/config/planner.yaml '
                         '(in-process throws; the planner node takes it as its planner_config parameter)')
    ap.add_argument('--distance', type=float, nargs=2, default=None,
                    help=f"target distance range, m (default {campaign.DEFAULT_TARGET_REGION['distance_m']}; "
                         'with --in-envelope the envelope table\'s)')
    ap.add_argument('--azimuth', type=float, nargs=2, default=None,
                    help=f"target azimuth range, deg (default {campaign.DEFAULT_TARGET_REGION['azimuth_deg']}; "
                         'with --in-envelope the table\'s)')
    ap.add_argument('--height', type=float, nargs=2, default=None,
                    help=f"target platform height range, m (default {campaign.DEFAULT_TARGET_REGION['height_m']}; "
                         'with --in-envelope the table\'s)')
    ap.add_argument('--in-envelope', action='store_true',
                    help="draw targets only where the profile's whole-throw envelope table "
                         '(config/throw_envelope, bench/build_throw_envelope.py) shows them reached, '
                         'uniformly in distance, azimuth and height over the region')
    ap.add_argument('--video', type=int, nargs='*', default=[], help='throw indices to record as GIF')
    ap.add_argument('--viewer', type=int, default=0, metavar='PORT',
                    help='watch the throws in a browser on 127.0.0.1:PORT (in-process, --workers 1)')
    ap.add_argument('--throw-timeout', type=float, default=300.0)
    ap.add_argument('--randomize-world', action='store_true',
                    help='simulate randomised worlds (bottle, water, friction, gripper, arm, camera mount: '
                         'bottleflip_sim/world_randomizer.py) while planner and perception keep the nominal '
                         'scenario; the drawn values go into each throw record')
    ap.add_argument('--throws-per-world', type=int, default=10, help='--randomize-world: throws per world')
    ap.add_argument('--fill-range', type=float, nargs=2, default=None, metavar=('LOW', 'HIGH'),
                    help='--randomize-world: water fill fraction range (default 0.3 0.7)')
    ap.add_argument('--water-model', choices=['slosh', 'rigid'], default='slosh',
                    help='--randomize-world: the water model the drawn fill applies to')
    ap.add_argument('--fill-mass', choices=['coupled', 'independent'], default='coupled',
                    help='--randomize-world: the bottle weighs empty shell + the drawn water (coupled, default) '
                         'or mass and fill are drawn apart (independent: the campaigns before issue 13 part 2)')
    ap.add_argument('--calibrate-gripper', action='store_true',
                    help='in-process: at the start of the grasp approach, close the fingers part way and open '
                         'them again, measure the open response (dead time, speed) from the finger encoders and '
                         'send the release open command that much early (gripper_calibration.py)')
    ap.add_argument('--identify-payload', action='store_true',
                    help='in-process: after the lift, identify the bottle mass and COM height from the joint '
                         'torque sensors in three wrist orientations and plan the throw with them')
    ap.add_argument('--learn', action='store_true',
                    help='learn from misses: after each throw the scene camera sees the landing and the '
                         'throw correction (aim, spin) of that world is updated (a fresh learner per world; '
                         'the throws of a world run in order on one worker; state in OUT/learning_state/)')
    ap.add_argument('--identify-fill', choices=('mass', 'water'), default='mass',
                    help="with --plan-water: the fill from the identified mass and the nominal empty shell "
                         "('mass') or also from how far the water moves the COM when the bottle is held "
                         "cap-down ('water', payload_id.identify_fill)")
    ap.add_argument('--plan-water', action='store_true',
                    help='with --identify-payload: plan with the water sliding, at the fill the identified mass '
                         'gives (empty nominal bottle + water; the planner predicts the flip the water takes)')
    ap.add_argument('--randomize-only', nargs='+', default=[], metavar='QUANTITY',
                    help='--randomize-world: draw only these quantities (the rest nominal): '
                         'mass com inertia fill pad_friction platform_friction restitution '
                         'release_latency joint_friction actuation_delay camera_mount')
    ap.add_argument('--out', default=os.path.join(ROOT, 'results', time.strftime('campaign-%Y%m%d-%H%M%S')))
    ap.add_argument('--save-plans', choices=['failed', 'all'], default=None,
                    help='pickle each failed (or every) throw plan to OUT/plans/throw_NNNN.pkl, so that '
                         'bench/release_contacts.py replays exactly that swing')
    ap.add_argument('--report', action='store_true', help='build report.md and plots from the records')
    args = ap.parse_args(argv)
    if args.n < 1:
        ap.error('--n must be >= 1')
    if args.viewer and (args.mode != 'inprocess' or args.engine != 'pool' or args.workers != 1):
        ap.error('--viewer watches in-process throws in this process: needs --mode inprocess --engine pool '
                 '--workers 1 (for the ROS stack use scripts/start_all.sh --viewer)')
    if args.viewer and not 0 < args.viewer < 65536:
        ap.error(f'--viewer: port {args.viewer} out of range')
    if args.scheduler and args.engine != 'dask':
        ap.error('--scheduler needs --engine dask')
    if args.engine == 'dask' and args.mode != 'inprocess':
        ap.error('--engine dask runs in-process throws (--mode inprocess)')
    if args.plan_water and not args.identify_payload:
        ap.error('--plan-water needs --identify-payload (the fill comes from the identified mass)')
    if args.identify_fill != 'mass' and not args.plan_water:
        ap.error('--identify-fill water needs --plan-water')
    if args.identify_payload and args.mode != 'inprocess':
        ap.error('--identify-payload runs in-process throws')
    if args.planner_config and args.mode != 'inprocess':
        ap.error('--planner-config applies to in-process throws (start the planner node with planner_config)')
    if args.learn and (args.mode != 'inprocess' or args.engine != 'pool'):
        ap.error('--learn runs in-process throws on the pool engine (--mode inprocess --engine pool)')
    if args.retries < 0:
        ap.error('--retries must be >= 0')
    args.randomize_spec = None
    if args.randomize_world:
        from bottleflip_sim.world_randomizer import RandomizeError, RandomizeSpec
        if args.mode != 'inprocess':
            ap.error('--randomize-world runs in-process throws (the sim node takes randomize_world_seed)')
        if args.throws_per_world < 1:
            ap.error('--throws-per-world must be >= 1')
        try:
            spec = RandomizeSpec(only=tuple(args.randomize_only), water_model=args.water_model,
                                 fill_mass=args.fill_mass,
                                 **({'fill_range': tuple(args.fill_range)} if args.fill_range else {}))
        except RandomizeError as e:
            ap.error(f'--randomize-world: {e}')
        args.randomize_spec = spec.to_dict()
    elif args.fill_range or args.randomize_only:
        ap.error('--fill-range and --randomize-only need --randomize-world')
    os.makedirs(args.out, exist_ok=True)
    args.video_dir = os.path.join(args.out, 'videos')
    if args.video:
        os.makedirs(args.video_dir, exist_ok=True)
    envelope = None
    base = campaign.DEFAULT_TARGET_REGION
    if args.in_envelope:
        try:
            envelope = throw_envelope_table(args)
        except ValueError as e:
            ap.error(f'--in-envelope: {e}')
        base = campaign.envelope_region(envelope)
    region = {'distance_m': tuple(args.distance or base['distance_m']),
              'azimuth_deg': tuple(args.azimuth or base['azimuth_deg']),
              'height_m': tuple(args.height or base['height_m'])}
    try:
        tasks = make_tasks(args.n, args.seed, region, set(args.video),
                           args.throws_per_world if args.randomize_world else 0, envelope)
    except ValueError as e:
        ap.error(f'--in-envelope: {e}')
    if envelope is not None:
        region['in_envelope'] = envelope.key
    t0 = time.time()
    try:
        records = run_inprocess(args, tasks) if args.mode == 'inprocess' else run_ros(args, tasks)
    except engines.PoolWorkerDied as e:
        print(f'error: {e}; the finished throws are in {os.path.join(args.out, PARTIAL_RECORDS)}', file=sys.stderr)
        return 1
    paths = campaign.write_records(records, args.out)
    if os.path.exists(os.path.join(args.out, PARTIAL_RECORDS)):
        os.remove(os.path.join(args.out, PARTIAL_RECORDS))
    summary = campaign.summarize(records)
    if args.randomize_world:
        summary['randomize_world'] = dict(args.randomize_spec, throws_per_world=args.throws_per_world,
                                          worlds=sorted({t.world_seed for t in tasks}))
        summary['per_world'] = campaign.per_world_summary(records)
    summary['learning'] = dict(campaign.learning_summary(records), enabled=bool(args.learn))
    if args.identify_payload:
        summary['payload_identification'] = campaign.identification_summary(records)
    summary.update(mode=args.mode, engine=args.engine, scheduler=args.scheduler or None,
                   planner_config=args.planner_config or None, workers=args.workers, seed=args.seed, region=region,
                   wall_time_total_s=time.time() - t0, command=' '.join(['python', 'bench/evaluate.py'] + (argv or sys.argv[1:])))
    with open(os.path.join(args.out, 'summary.json'), 'w') as f:
        json.dump(summary, f, indent=2)
    print_summary(summary)
    print(f'records: {paths["jsonl"]}  {paths["csv"]}')
    if args.report:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        import report
        print('report:', report.build_report(args.out))
    return 0


def print_summary(s):
    def fmt(st, scale=1.0, unit=''):
        return '-' if not st else f'{st["median"] * scale:.3g} / {st["p95"] * scale:.3g} {unit}'
    rows = [('throws', s['throws']), ('success rate', f'{(s["success_rate"] or 0) * 100:.1f} %'),
            ('landing error median/p95', fmt(s['landing_error_m'], 1e3, 'mm')),
            ('tilt median/p95', fmt(s['tilt_rad'], 180 / math.pi, 'deg')),
            ('flip angle median/p95', fmt(s['flip_angle_rad'], 180 / math.pi, 'deg')),
            ('cap error median/p95', fmt(s['cap_error_m'], 1e3, 'mm')),
            ('slip at release median/p95', fmt(s['slip_translation_m'], 1e3, 'mm')),
            ('release position error', fmt(s['release_position_error_m'], 1e3, 'mm')),
            ('release velocity error', fmt(s['release_velocity_error_m_s'], 1, 'm/s')),
            ('release omega error', fmt(s['release_omega_error_rad_s'], 1, 'rad/s')),
            ('plan time', fmt(s['plan_time_s'], 1, 's')),
            ('wall time per throw', fmt(s['wall_time_s'], 1, 's')),
            ('sim time per throw', fmt(s['sim_time_s'], 1, 's')),
            ('failure reasons', json.dumps(s['failure_reasons']))]
    w = max(len(r[0]) for r in rows)
    print('\n'.join(f'{k:<{w}}  {v}' for k, v in rows))


if __name__ == '__main__':
    sys.exit(main())
