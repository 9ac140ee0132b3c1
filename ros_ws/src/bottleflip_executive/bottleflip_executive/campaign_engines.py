"""Where a campaign's throws run: in this process, on a local process pool, or
on Dask distributed (no ROS).

Every engine runs the same task function, `run_throw_task(task, setup)`, so
every engine writes the same records (campaign.run_one's record plus the
bottle's initial placement, a digest of the commanded swing, the worker's CPU
time and which worker ran it). A worker keeps one InProcessBackend (a PyBullet
World, the perception and the planner) per thread and scenario/profile/planner
settings, created lazily on its first throw and reused for every later throw
(`worker_backend`): the simulator and planner stay warm.

- `run_serial`: this process, one throw after another (Ctrl-C: StopAfterThrow).
- `run_pool`: a multiprocessing 'spawn' pool on this machine (the default of
  bench/evaluate.py).
- `run_dask`: Dask distributed, on an existing cluster (`--scheduler
  tcp://HOST:PORT`) or on `local_cluster()`, which binds the scheduler, the
  nannies and the workers to 127.0.0.1 with no dashboard. Results stream in
  as they complete (`distributed.wait(..., return_when='FIRST_COMPLETED')`,
  Dask's as_completed plus a look for new worker threads every second): the
  progress bar moves per throw.

A worker that dies (killed, out of memory, a crash of the physics library)
costs only the throw it was running: the campaign keeps no more throws in
flight than the cluster has worker threads, so a worker holds only the throw
it runs; the scheduler marks that throw KilledWorker (the local cluster sets
`distributed.scheduler.allowed-failures` to 0), the campaign resubmits it
once (`max_retries`, default 1) and records `worker_deaths` = the deaths it
saw; a throw whose retries died too is recorded as failed with phase
'worker_died' and failure reason 'worker died'. The nanny restarts the dead
worker and the campaign goes on. On an existing cluster the scheduler's own
allowed-failures (Dask's default 3) applies before the campaign's retry.
"""
from __future__ import annotations

import json
import math
import os
import socket
import threading
import time
import traceback
from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Iterable

import numpy as np

from bottleflip_executive import campaign

ENGINES = ('pool', 'dask')
WORKER_DIED = 'worker died'

REFILL_S = 1.0      # how often (s) a waiting campaign looks for new worker threads
# Scheduler settings of the local Dask cluster (see the module docstring).
LOCAL_DASK_CONFIG = {'distributed.scheduler.allowed-failures': 0}


@dataclass(frozen=True)
class ThrowTask:
    """One throw of a campaign: its index, seed, target (world, m; None = the
    scenario's target) and whether to record a GIF of it."""
    index: int
    seed: int
    target: tuple | None = None
    video: bool = False
    world_seed: int | None = None    # randomised world of this throw (None: the nominal world)


@dataclass(frozen=True)
class WorkerSetup:
    """What a worker needs to build its backend. The scenario travels as data
    (the user's YAML mapping, merged over the default scenario on the worker),
    so workers on other machines need no copy of the file."""
    profile: str = ''
    scenario_overrides: dict = field(default_factory=dict)
    video_dir: str = ''
    nice: int = 0            # niceness increment of a worker process (once per process)
    planner_overrides: dict = field(default_factory=dict)   # merged over bottleflip_planner's planner.yaml
    viewer_port: int = 0     # > 0: the browser view of this process's throws on 127.0.0.1:port (serial runs)
    randomize: dict = field(default_factory=dict)   # world_randomizer.RandomizeSpec.to_dict() of seeded tasks
    identify_payload: bool = False   # identify the held bottle from joint torques, plan with it
    plan_water: bool = False         # ... and plan with its water sliding, at the fill its mass gives
    identify_fill: str = 'mass'      # ... or ('water') at the fill its water's shift gives (cap-down holds)
    calibrate_gripper: bool = False  # measure the gripper's open response, time the release with it
    # Learn from misses (throw_learning.py): one learner per world (reset when the
    # world changes), its state saved under learn_state_dir after every throw.
    learn: bool = False
    learn_state_dir: str = ''
    learn_params: dict = field(default_factory=dict)   # throw_learning.LearningParams fields (unset: defaults)
    # Debugging: each throw's plan pickled to plan_dir/throw_NNNN.pkl ('failed':
    # throws that did not succeed, 'all': every one) so that bench/release_contacts.py
    # can replay exactly the commanded swing (the swing NLP's CPU-time cap makes a
    # re-plan on a loaded machine differ).
    plan_dir: str = ''
    save_plans: str = ''

    def key(self) -> str:
        return json.dumps([self.profile, self.scenario_overrides, self.planner_overrides, self.identify_payload,
                           self.plan_water, self.calibrate_gripper]
                          + ([self.identify_fill] if self.identify_fill != 'mass' else []), sort_keys=True)


def _read_mapping(path: str, error) -> dict:
    import yaml
    with open(path) as f:
        data = yaml.safe_load(f) or {}
    if not isinstance(data, dict):
        raise error(f'{path}: top level must be a mapping')
    return data


def make_setup(profile: str = '', scenario_path: str = '', video_dir: str = '', nice: int = 0,
               planner_config_path: str = '', viewer_port: int = 0, randomize: dict | None = None,
               identify_payload: bool = False, plan_water: bool = False, learn: bool = False,
               learn_state_dir: str = '', plan_dir: str = '', save_plans: str = '',
               calibrate_gripper: bool = False, learn_params: dict | None = None,
               identify_fill: str = 'mass') -> WorkerSetup:
    """A WorkerSetup from a scenario YAML and a planner-settings YAML on this
    machine (read and checked here: an error names the bad key before any
    worker starts)."""
    from bottleflip_core.scenario import ScenarioError, load_scenario
    from bottleflip_planner.planner_config import PlannerConfigError, load_planner_config
    overrides, planner = {}, {}
    if scenario_path:
        load_scenario(scenario_path)
        overrides = _read_mapping(scenario_path, ScenarioError)
    if planner_config_path:
        load_planner_config(planner_config_path)
        planner = _read_mapping(planner_config_path, PlannerConfigError)
    if save_plans not in ('', 'failed', 'all'):
        raise ValueError(f"save_plans must be '', 'failed' or 'all', got {save_plans!r}")
    if save_plans and not plan_dir:
        raise ValueError('save_plans needs a plan_dir')
    if learn_params:
        from bottleflip_executive.throw_learning import learning_params
        learning_params(learn_params)               # checked here: a bad name fails before any worker starts
    from bottleflip_planner.payload_id import IDENTIFY_FILL
    if identify_fill not in IDENTIFY_FILL:
        raise ValueError(f"identify_fill must be one of {', '.join(IDENTIFY_FILL)}, got {identify_fill!r}")
    if identify_fill != 'mass' and not plan_water:
        raise ValueError("identify_fill 'water' needs plan_water (the fill is for planning the water)")
    if randomize:
        from bottleflip_sim.world_randomizer import RandomizeSpec
        randomize = RandomizeSpec.from_dict(randomize).to_dict()     # checked here, before any worker starts
    setup = WorkerSetup(profile=profile, scenario_overrides=overrides, video_dir=video_dir, nice=nice,
                        planner_overrides=planner, viewer_port=int(viewer_port), randomize=randomize or {},
                        identify_payload=bool(identify_payload), plan_water=bool(plan_water),
                        identify_fill=identify_fill, learn=bool(learn), learn_state_dir=learn_state_dir, learn_params=dict(learn_params or {}),
                        plan_dir=plan_dir,
                        save_plans=save_plans, calibrate_gripper=bool(calibrate_gripper))
    load_setup_scenario(setup)
    return setup


def load_setup_scenario(setup: WorkerSetup):
    from bottleflip_core.scenario import load_scenario
    sc = load_scenario(None, overrides=setup.scenario_overrides or None)
    return sc.with_profile(setup.profile) if setup.profile else sc


def load_setup_planner_config(setup: WorkerSetup):
    """The PlannerConfig of `setup`; None (the packaged planner.yaml) without overrides."""
    if not setup.planner_overrides:
        return None
    import yaml
    from bottleflip_core.config_files import merge_mappings
    from bottleflip_planner.planner_config import packaged_config_path, parse_planner_config
    with open(packaged_config_path()) as f:
        raw = yaml.safe_load(f)
    return parse_planner_config(merge_mappings(raw, setup.planner_overrides), 'planner.yaml + campaign overrides')


# -- the worker side ------------------------------------------------------------
_backends: dict = {}          # (thread id, setup key) -> InProcessBackend, per process
_niced = [False]


def worker_backend(setup: WorkerSetup):
    """This worker thread's InProcessBackend for `setup`, built on first use."""
    if setup.nice and not _niced[0]:
        os.nice(setup.nice)
        _niced[0] = True
    key = (threading.get_ident(), setup.key())
    backend = _backends.get(key)
    if backend is None:
        from bottleflip_executive.inprocess_backend import InProcessBackend
        backend = _backends[key] = InProcessBackend(load_setup_scenario(setup),
                                                    planner_config=load_setup_planner_config(setup),
                                                    identify_payload=setup.identify_payload,
                                                    plan_water=setup.plan_water,
                                                    calibrate_gripper=setup.calibrate_gripper,
                                                    identify_fill=setup.identify_fill)
    return backend


_views: dict = {}             # viewer port -> InProcessView, per process


def worker_view(setup: WorkerSetup, backend):
    """This process's browser view (bottleflip_viz.inprocess_view), attached
    to the backend's World on first use; None without setup.viewer_port."""
    if setup.viewer_port <= 0:
        return None
    view = _views.get(setup.viewer_port)
    if view is None:
        import sys
        from bottleflip_viz.inprocess_view import InProcessView
        view = _views[setup.viewer_port] = InProcessView(backend.sc, port=setup.viewer_port)
        view.attach(backend.world)
        sys.stderr.write(f'viewer: open {view.url} in a browser (loopback only)\n')
    return view


def world_learner(backend, world_seed, setup: WorkerSetup):
    """The backend's ThrowLearner for `world_seed`: a fresh one when the
    world changed (a world is one bottle: what was learned on another does
    not carry over), kept on the backend otherwise."""
    from bottleflip_executive.throw_learning import ThrowLearner, learning_params
    held = getattr(backend, 'learner', None)
    if held is None or held[0] != world_seed:
        backend.learner = (world_seed, ThrowLearner(learning_params(setup.learn_params)))
    return backend.learner[1]


def learner_state_path(setup: WorkerSetup, world_seed) -> str:
    name = 'nominal' if world_seed is None else f'world_{world_seed}'
    return os.path.join(setup.learn_state_dir, f'{name}.json')


def observe_and_learn(backend, rec: dict, learner, target, setup: WorkerSetup, world_seed) -> None:
    """After a throw that released the bottle: the scene camera's view of the
    landing (perception only) into the record, compared with the simulator's
    final pose (scoring only), and the learner's update from the view."""
    if backend.last.get('throw_execution') is None or rec.get('outcome') is None:
        return
    p_target = backend.world.target_center.copy() if target is None else np.asarray(target, float)
    landed = backend.observe_landing(p_target)
    obs = {'status': landed.status, 'message': landed.message}
    if landed.found:
        obs.update(p_W_base=[float(x) for x in landed.p_W_base], tilt_rad=float(landed.tilt_rad),
                   on_platform=bool(landed.on_platform), position_std_m=landed.position_std_m,
                   on_platform_top=bool(landed.extra.get('on_platform_top')),
                   outside_edge_m=float(landed.extra.get('outside_edge_m', float('nan'))),
                   fall_direction_W=None if landed.fall_direction_W is None else
                   [float(x) for x in landed.fall_direction_W])
        true_p = rec['outcome'].get('final_p_WB')
        if true_p is not None:      # scoring only: the learner never sees it
            obs['position_error_vs_truth_m'] = float(np.linalg.norm(np.asarray(true_p[:2]) - landed.p_W_base[:2]))
    from bottleflip_executive.throw_learning import LearningParams, flip_error_sign, throw_frame_W
    obs['flip_sign'] = flip_error_sign(landed, throw_frame_W(p_target)[0],
                                       learner.params if learner is not None else LearningParams())
    rec['landed_seen'] = obs
    impact = None
    plan = backend.last.get('throw_plan')
    if backend.capture_impact and plan is not None:
        impact = backend.observe_impact(plan, p_target)
        if impact is not None:
            rec['impact_seen'] = impact
            true_a = rec['outcome'].get('impact_angle')
            if true_a is not None:      # scoring only
                rec['impact_seen']['true_error_rad'] = true_a - float(plan.release.impact_angle)
    if learner is not None:
        upd = learner.update(landed, p_target, backend.last.get('p_W_aim', p_target),
                             None if impact is None else impact['error_rad'])
        rec['learning'] = upd
        if setup.learn_state_dir:
            learner.save(learner_state_path(setup, world_seed))


def run_throw_task(task: ThrowTask, setup: WorkerSetup) -> dict:
    """Run one throw on this worker's warm backend; returns its record."""
    from bottleflip_core.throw_correction import ThrowCorrection
    backend = worker_backend(setup)
    view = worker_view(setup, backend)
    world_rec = None
    if task.world_seed is not None or backend.world_seed is not None:
        from bottleflip_sim.world_randomizer import RandomizeSpec
        world_rec = backend.use_world(task.world_seed, RandomizeSpec.from_dict(setup.randomize))
    learner = world_learner(backend, task.world_seed, setup) if setup.learn else None
    backend.capture_impact = bool(setup.learn)     # scene-camera frames just before the impact
    backend.correction = learner.correction if learner is not None else ThrowCorrection()
    recorder = None
    if task.video:
        from bottleflip_sim.spectator import SpectatorRecorder
        recorder = SpectatorRecorder(backend.world)
        recorder.attach()
    target = None if task.target is None else np.asarray(task.target, float)
    cpu0 = time.process_time()
    try:
        if view is None:
            rec = campaign.run_one(backend, task.index, task.seed, target, randomize=True)
        else:
            rec = campaign.run_one(view.observe(backend), task.index, task.seed, target, randomize=True,
                                   on_phase=view.set_phase)
            view.set_outcome(rec['success'], rec['message'])
        rec['correction'] = backend.correction.as_dict()
        aim = backend.last.get('p_W_aim')
        if aim is not None:
            rec['aim_point'] = [float(x) for x in aim]
        out = backend.world.last_outcome
        if out is not None and rec.get('outcome') is not None:   # scoring only
            rec['outcome']['impact_angle'] = float(out.impact_angle) if math.isfinite(out.impact_angle) else None
        observe_and_learn(backend, rec, learner, target, setup, task.world_seed)
        rec['cpu_time_s'] = time.process_time() - cpu0    # this worker process's CPU time for the throw
        if world_rec is not None:
            rec['world'] = world_rec       # the randomised world's truth (evaluation only)
        est = backend.last.get('payload_estimate')
        if est is not None:
            truth = backend.world.sc.bottle      # evaluation only: the estimate never saw it
            rec['payload_estimate'] = dict(est.to_dict(), true_mass_kg=float(truth.mass_kg),
                                           true_com_z_m=float(truth.com_z_m),
                                           mass_error_kg=est.mass_kg - float(truth.mass_kg),
                                           com_z_error_m=est.com_z_B_m - float(truth.com_z_m))
            if truth.water.model == 'slosh':
                rec['payload_estimate']['true_fill'] = float(truth.water.fill_fraction)
            if backend.last.get('fill_skipped'):
                rec['fill_skipped'] = backend.last['fill_skipped']
            fill = backend.last.get('fill_estimate')
            if fill is not None:          # the fill from the water's shift (identify_fill 'water')
                rec['fill_estimate'] = dict(fill.to_dict(), cap_down=backend.last['payload_cap_down'].to_dict())
                if truth.water.model == 'slosh':
                    rec['fill_estimate']['fill_error'] = fill.fill - float(truth.water.fill_fraction)
        plan = backend.last.get('throw_plan')
        water = plan.release.meta.get('water') if plan is not None else None
        if water is not None:      # the planner's sliding water: fill used, predicted flip
            rec['planned_water'] = {k: (list(map(float, v)) if isinstance(v, (list, tuple)) else float(v))
                                    for k, v in water.items()}
    finally:
        if recorder is not None:
            recorder.detach()
    if recorder is not None:
        os.makedirs(setup.video_dir, exist_ok=True)
        path = os.path.join(setup.video_dir, f'throw_{task.index:04d}.gif')
        recorder.save(path)
        rec['video'] = path
    X_WB0 = backend.last.get('X_WB_initial')
    if X_WB0 is not None:
        rec['placement'] = {'p_WB': [float(x) for x in X_WB0[:3, 3]],
                            'z_B': [float(x) for x in X_WB0[:3, 2]]}
    plan = backend.last.get('throw_plan')
    if plan is not None:
        rec['plan_digest'] = plan_digest(plan)
        if setup.save_plans == 'all' or (setup.save_plans == 'failed' and not rec.get('success')):
            rec['plan_file'] = save_plan(plan, plan_path(setup.plan_dir, task.index))
    rec['worker'] = {'host': socket.gethostname(), 'pid': os.getpid()}
    return rec


def plan_digest(plan) -> str:
    """A short hash of a throw plan's swing (knot times and joint values) and
    release instant: equal digests, the same commanded throw. (The swing NLP
    stops at a CPU-time cap, so a loaded machine can plan the same throw
    differently.)"""
    import hashlib
    h = hashlib.sha1()
    for a in (plan.swing.traj.t, plan.swing.traj.q, [plan.swing.t_release]):
        h.update(np.ascontiguousarray(np.asarray(a, float)).tobytes())
    return h.hexdigest()[:16]


def plan_path(plan_dir: str, index: int) -> str:
    return os.path.join(plan_dir, f'throw_{index:04d}.pkl')


def save_plan(plan, path: str) -> str:
    """Pickle a ThrowPlan (release state, swing trajectory, release instant,
    diagnostics) to path, for an exact replay (load_plan); returns path."""
    import pickle
    os.makedirs(os.path.dirname(path) or '.', exist_ok=True)
    with open(path, 'wb') as f:
        pickle.dump(plan, f, protocol=pickle.HIGHEST_PROTOCOL)
    return path


def load_plan(path: str):
    """The ThrowPlan save_plan wrote (a local debugging file: pickle, so
    only files this project wrote)."""
    import pickle
    with open(path, 'rb') as f:
        return pickle.load(f)


def run_saved_plan(task: ThrowTask, setup: WorkerSetup, plan) -> dict:
    """run_throw_task, executing the saved ThrowPlan `plan` (load_plan) instead of
    planning: the same swing replayed exactly, in this setup's world (the tools
    that study a failed throw, and the tests that pin one)."""
    backend = worker_backend(setup)
    backend.saved_plan = plan
    try:
        return run_throw_task(task, setup)
    finally:
        backend.saved_plan = None


def lost_throw_record(task: ThrowTask, profile: str, phase: str, reason: str, message: str,
                      wall_time_s: float = 0.0, **extra) -> dict:
    """The record of a throw whose worker never returned one (it died, or the
    task could not run there)."""
    rec = {'version': campaign.RECORD_VERSION, 'index': task.index, 'seed': task.seed, 'flips': 1,
           'profile': profile, 'target': None if task.target is None else [float(x) for x in task.target],
           'wall_time_s': wall_time_s, 'sim_time_s': None, 'success': False, 'phase': phase,
           'failure_reason': reason, 'message': message}
    if task.target is not None:
        rec['target_distance_m'] = float(math.hypot(task.target[0], task.target[1]))
        rec['target_azimuth_deg'] = math.degrees(math.atan2(task.target[1], task.target[0]))
    rec.update(extra)
    return rec


# -- the engines ----------------------------------------------------------------
OnRecord = Callable[[dict], None]


class StopAfterThrow:
    """Ctrl-C in a campaign that runs its throws in this process.

    CasADi checks for signals inside a solve and turns a SIGINT that arrives
    there into a failed solve (IPOPT's "KeyboardInterruptException"), which
    the planner's fallbacks take as one more infeasible attempt: with Python's
    default handler a Ctrl-C during a solve became a 'not planned' record
    and the campaign went on, and anywhere else it ended the campaign with a
    traceback from inside the throw. While this context manager is active (in the
    main thread; elsewhere it does nothing), the first SIGINT only asks to stop:
    the running throw finishes undisturbed (a Python handler that returns
    leaves the solve alone) and `requested` turns true, so the loop stops
    before the next throw and keeps every finished record. A second SIGINT
    exits at once with status 130; records are written as they come, so only
    the running throw is lost."""

    def __init__(self, stream=None):
        self.requests = 0
        self._stream = stream
        self._previous = None

    @property
    def requested(self) -> bool:
        return self.requests > 0

    def _handle(self, signum, frame) -> None:
        import sys
        self.requests += 1
        out = self._stream or sys.stderr
        if self.requests == 1:
            out.write('\nCtrl-C: stopping after the running throw (Ctrl-C again: stop now and lose it)\n')
            out.flush()
        else:
            out.write('\nCtrl-C again: stopping now\n')
            out.flush()
            os._exit(130)

    def __enter__(self) -> 'StopAfterThrow':
        import signal
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        import signal
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None

    def report(self, records: list) -> None:
        """After the loop: say that it stopped early, and with how many throws."""
        import sys
        if self.requested:
            (self._stream or sys.stderr).write(f'interrupted: keeping the {len(records)} finished throws\n')


def run_serial(tasks: Iterable[ThrowTask], setup: WorkerSetup, on_record: OnRecord | None = None) -> list:
    """The throws one after another in this process; Ctrl-C stops after the
    running throw and keeps the finished ones (StopAfterThrow)."""
    records = []
    with StopAfterThrow() as stop:
        for t in tasks:
            if stop.requested:
                break
            records.append(run_throw_task(t, setup))
            if on_record:
                on_record(records[-1])
    stop.report(records)
    return sorted(records, key=lambda r: r['index'])


def _pool_task(args):
    return run_throw_task(*args)


def _world_task(args):
    tasks, setup = args
    return [run_throw_task(t, setup) for t in tasks]


def run_pool_by_world(tasks: Iterable[ThrowTask], setup: WorkerSetup, workers: int,
                      on_record: OnRecord | None = None) -> list:
    """Like run_pool, but the throws of one world run in order on one worker
    (learning: each throw is planned with what the earlier ones taught)."""
    groups: dict = {}
    for t in tasks:
        groups.setdefault(t.world_seed, []).append(t)
    jobs = [(sorted(g, key=lambda t: t.index), setup) for g in groups.values()]
    if workers <= 1:
        return run_serial([t for world_tasks, _ in jobs for t in world_tasks], setup, on_record)
    return _in_pool(workers, _world_task, jobs, on_record, [])


class PoolWorkerDied(RuntimeError):
    """A worker process of the local pool died (killed by the OS, for example
    for memory): the pool is broken. `records` holds the throws that finished
    (on_record already had each), `not_run` the indices of the others."""

    def __init__(self, records: list, not_run: list):
        self.records, self.not_run = records, not_run
        super().__init__(f'a pool worker process died (killed by the OS?): {len(records)} throws finished, '
                         f'{len(not_run)} not run (indices {not_run[:10]}{" ..." if len(not_run) > 10 else ""}); '
                         "the Dask engine (--engine dask) retries a dead worker's throw")


def _job_indices(job, single: bool) -> list:
    tasks = [job[0]] if single else job[0]
    return [t.index for t in tasks]


def _in_pool(workers: int, fn, jobs: list, on_record, records: list, single: bool = False) -> list:
    """Run fn over jobs in a 'spawn' process pool of `workers`; each answer is
    a list of records (one record when `single`), appended to `records` and
    passed to on_record as it comes; Ctrl-C keeps the finished throws. Sorted
    by index. A worker that dies breaks the pool: raises PoolWorkerDied (with
    the finished records) instead of waiting for it forever, as
    multiprocessing.Pool did."""
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool
    pool = ProcessPoolExecutor(workers, mp_context=mp.get_context('spawn'))
    broken = False
    try:
        waiting = {pool.submit(fn, job) for job in jobs}
        while waiting:
            done, waiting = wait(waiting, timeout=REFILL_S, return_when=FIRST_COMPLETED)
            for fut in done:
                try:
                    out = fut.result()
                except BrokenProcessPool:
                    broken = True
                    continue
                for rec in ([out] if single else out):
                    records.append(rec)
                    if on_record:
                        on_record(rec)
    except KeyboardInterrupt:
        import sys
        sys.stderr.write(f'\ninterrupted: keeping the {len(records)} finished throws\n')
        pool.shutdown(wait=False, cancel_futures=True)
        _stop_workers(pool)
        return sorted(records, key=lambda r: r['index'])
    pool.shutdown(wait=True, cancel_futures=True)
    records.sort(key=lambda r: r['index'])
    if broken:
        finished = {r['index'] for r in records}
        not_run = sorted(i for job in jobs for i in _job_indices(job, single) if i not in finished)
        raise PoolWorkerDied(records, not_run)
    return records


def _stop_workers(pool) -> None:
    """Terminate this pool's worker processes (ours, by their PIDs) after Ctrl-C."""
    for proc in list((getattr(pool, '_processes', None) or {}).values()):
        if proc.is_alive():
            proc.terminate()
    for proc in list((getattr(pool, '_processes', None) or {}).values()):
        proc.join(timeout=5.0)


def run_pool(tasks: Iterable[ThrowTask], setup: WorkerSetup, workers: int,
             on_record: OnRecord | None = None) -> list:
    """A 'spawn' process pool of `workers` on this machine; Ctrl-C keeps the
    finished throws. A pool worker that dies breaks the pool: PoolWorkerDied
    (with the finished throws); the Dask engine retries a dead worker's throw."""
    tasks = list(tasks)
    if workers <= 1:
        return run_serial(tasks, setup, on_record)
    return _in_pool(workers, _pool_task, [(t, setup) for t in tasks], on_record, [], single=True)


def local_cluster(workers: int, **kwargs):
    """A LocalCluster of `workers` one-thread worker processes, everything on
    127.0.0.1 and no dashboard (the workplace allows no other listener), with
    the scheduler settings of LOCAL_DASK_CONFIG. The scheduler still serves
    Dask's small HTTP endpoints (/health, /metrics; every Dask server does):
    on a free port of 127.0.0.1 (not the fixed 8787, which a second cluster
    on the machine would find taken)."""
    import dask
    import distributed
    opts = dict(n_workers=workers, threads_per_worker=1, processes=True, host='127.0.0.1',
                dashboard_address=None, worker_dashboard_address=None,
                scheduler_kwargs={'dashboard': False, 'dashboard_address': '127.0.0.1:0'})
    opts.update(kwargs)
    with dask.config.set(LOCAL_DASK_CONFIG):
        return distributed.LocalCluster(**opts)


def throw_key(task: ThrowTask, attempt: int) -> str:
    return f'throw-{task.index}-{task.seed}-try{attempt}'


def run_dask(tasks: Iterable[ThrowTask], setup: WorkerSetup, on_record: OnRecord | None = None,
             scheduler: str = '', workers: int = 2, client=None, max_retries: int = 1) -> list:
    """Run the throws on Dask: on `client` if given, else on the cluster at
    `scheduler` (tcp://HOST:PORT), else on a local_cluster(workers) that is
    closed at the end. Results stream in as they finish (on_record per throw).

    At most as many throws are in flight as the cluster has worker threads
    (read again after every result and every REFILL_S, so workers that
    come up or join get throws within a second): a
    worker holds only the throw it runs, so a worker that dies takes only
    that throw with it. (Dask's scheduler would hand a small campaign's
    tasks out all at once, several per worker.) A throw whose worker died is
    resubmitted `max_retries` times, first in line, then recorded as
    'worker died'. Ctrl-C cancels what is in flight and keeps the finished
    throws."""
    import distributed
    pending = deque((t, 0) for t in tasks)
    own_cluster = own_client = None
    if client is None:
        if scheduler:
            client = own_client = distributed.Client(scheduler)
        else:
            own_cluster = local_cluster(workers)
            client = own_client = distributed.Client(own_cluster)
    profile = load_setup_scenario(setup).profile_name
    records, deaths, started, futures = [], {}, {}, {}

    def fill():
        slots = max(1, sum(client.nthreads().values()))
        while pending and len(futures) < slots:
            task, attempt = pending.popleft()
            started[task.index] = time.perf_counter()
            fut = client.submit(run_throw_task, task, setup, key=throw_key(task, attempt), pure=False)
            futures[fut] = task

    def handle(fut):
        """The record of a finished future, or None when it is resubmitted."""
        task = futures.pop(fut)
        if fut.status == 'finished':
            exc = None
        elif fut.status == 'error':
            exc = fut.exception()
        else:   # cancelled: the scheduler forgot it (e.g. it restarted)
            exc = RuntimeError(f'the Dask future of this throw was {fut.status}')
        rec = None
        if exc is None:
            rec = fut.result()
            if deaths.get(task.index):
                rec['worker_deaths'] = deaths[task.index]
        elif isinstance(exc, distributed.scheduler.KilledWorker):
            n = deaths[task.index] = deaths.get(task.index, 0) + 1
            if n <= max_retries:
                pending.appendleft((task, n))
            else:
                rec = lost_throw_record(task, profile, 'worker_died', WORKER_DIED,
                                        f'the worker running this throw died {n} time(s): {exc}',
                                        time.perf_counter() - started[task.index], worker_deaths=n)
        else:
            rec = lost_throw_record(task, profile, 'crash', 'crash', f'{type(exc).__name__}: {exc}',
                                    time.perf_counter() - started[task.index],
                                    traceback=''.join(traceback.format_exception(exc)))
        fut.release()
        return rec

    try:
        while pending or futures:
            fill()
            try:
                done = distributed.wait(list(futures), timeout=REFILL_S, return_when='FIRST_COMPLETED').done
            except TimeoutError:
                continue      # nothing finished: look again for workers that came up
            for fut in done:
                rec = handle(fut)
                if rec is not None:
                    records.append(rec)
                    if on_record:
                        on_record(rec)
    except KeyboardInterrupt:
        import sys
        sys.stderr.write(f'\ninterrupted: keeping the {len(records)} finished throws\n')
        client.cancel(list(futures))
    finally:
        if own_client is not None:
            own_client.close()
        if own_cluster is not None:
            own_cluster.close()
    return sorted(records, key=lambda r: r['index'])
