"""The simulator as a server, without ROS: the core of the sim node.

PyBullet is not thread-safe, so one `PhysicsThread` owns the `World`. It
steps continuously (arm holding, at the configured real-time factor; when
idle with rate 0 it paces at real time to spare the CPU) and runs queued
jobs (execute, reset) between steps; callers on other threads (the node's
service callbacks) queue a job and wait for its result, so a long execute
never stops the streams. After every physics step `StreamSchedule` says
which periodic streams (clock, joint states, bottle pose, camera, scene
camera) are due, on sim time; the scene camera (over the target, issue 14)
is skipped while a trajectory runs (rendering is CPU and would slow the
throw) and is rendered once when a throw has settled, and on request. `SimServer` puts these together for the node: the node
converts messages and publishes, nothing else. It also keeps the scene's
owner (scene_owner.py: one throw at a time; a reset or trajectory of anyone
else is refused while a throw owns the scene, or, with abort, stops it).
For the node also its parameters (PARAMETERS: names, defaults, descriptions),
their rates resolved (`node_rates`), the horizon of an execute request and
the log lines of an execution, a reset and the start.

Times are sim seconds unless "wall" is said; rates are per sim second.
"""
from __future__ import annotations

import queue
import threading
import traceback
from collections.abc import Callable
from concurrent.futures import Future

import numpy as np

from bottleflip_core.scenario import Scenario
from bottleflip_sim.scene_owner import DEFAULT_LEASE_S, JobAborted, SceneOwnership
from bottleflip_sim.world import ExecutionResult, World, WorldError
from bottleflip_sim.world_randomizer import DEFAULT_FILL_RANGE, QUANTITIES

PARAMETERS = (   # the sim node's: name, default, description
    ('scenario', '', "Scenario YAML path ('' = packaged default)"),
    ('gui', False, 'Open the PyBullet GUI'),
    ('rate', -1.0, 'Real-time factor: 1 real time, k k-times, 0 as fast as possible, <0 scenario sim.rate'),
    ('camera_rate_hz', -1.0, 'Camera frames per sim second (0 off, <0 scenario sim.camera_rate_hz)'),
    ('scene_camera_rate_hz', -1.0, 'Scene camera frames per sim second while no trajectory runs (0: only after '
                                   'throws and on request, <0 scenario scene_camera.rate_hz)'),
    ('joint_state_rate_hz', -1.0, '/joint_states per sim second (<0 scenario sim.joint_state_rate_hz)'),
    ('clock_rate_hz', 50.0, '/clock messages per sim second (every node with use_sim_time wakes for each: '
                            'at 250 Hz the idle stack spent ~0.2 of a core on them)'),
    ('camera_during_motion', False, 'Stream the wrist camera also while a trajectory runs (false: it pauses during '
                                    'motions, as the scene camera does; the physics then runs faster and perception '
                                    'idles: the grasp phase of a /throw 2.7 -> 1.7 s)'),
    ('seed', 0, 'Seed of the first scene reset'),
    ('depth_noise', True, 'Add the scenario depth noise to the depth image'),
    ('scene_lease_s', DEFAULT_LEASE_S, "A throw's hold on the scene lapses this long after its owner's last call, "
                                       'wall s'),
    ('randomize_world_seed', -1, '>= 0: simulate the randomised world of this seed (bottle, water, frictions, '
                                 'gripper, arm, camera mount; bottleflip_sim/world_randomizer.py) while every other '
                                 'node keeps the nominal scenario; -1: the nominal world'),
    ('randomize_only', '', "randomised world: comma-separated quantities to draw ('' = all): "
                           + ', '.join(QUANTITIES)),
    ('fill_range', list(DEFAULT_FILL_RANGE), 'randomised world: water fill fraction range [low, high]'),
    ('water_model', 'slosh', 'randomised world: water model of the drawn fill (slosh | rigid)'),
)

# How long a caller waits for the physics thread before giving up (wall s).
JOB_TIMEOUT_S = 600.0
# The streams, in the order they are published within one step.
STREAMS = ('clock', 'joint_states', 'bottle_pose', 'camera', 'scene_camera')


def period_s(rate_hz: float) -> float:
    """Period (s) of a rate (Hz); 0 (off) for a rate <= 0."""
    return 1.0 / rate_hz if rate_hz > 0 else 0.0


def stream_periods(sim, clock_rate_hz: float, joint_state_rate_hz: float = -1.0,
                   camera_rate_hz: float = -1.0, scene_camera_rate_hz: float = 0.0) -> dict:
    """{stream: period s (0 = off)} of STREAMS. sim: the scenario's SimSpec,
    whose rates a rate < 0 stands for (joint states, camera); the bottle pose
    always has the scenario's rate; scene_camera_rate_hz: the scene camera's
    (0 = only after throws and on request)."""
    js = sim.joint_state_rate_hz if joint_state_rate_hz < 0 else joint_state_rate_hz
    cam = sim.camera_rate_hz if camera_rate_hz < 0 else camera_rate_hz
    return {'clock': period_s(float(clock_rate_hz)), 'joint_states': period_s(float(js)),
            'bottle_pose': period_s(float(sim.bottle_pose_rate_hz)), 'camera': period_s(float(cam)),
            'scene_camera': period_s(max(float(scene_camera_rate_hz), 0.0))}


def node_rates(scenario: Scenario, rate: float, clock_rate_hz: float, joint_state_rate_hz: float,
               camera_rate_hz: float, scene_camera_rate_hz: float) -> tuple[float, dict]:
    """(real-time factor, {stream: period s}) of the sim node's parameters: a
    rate < 0 stands for the scenario's (sim.rate, sim.joint_state_rate_hz,
    sim.camera_rate_hz, scene_camera.rate_hz); see stream_periods."""
    rate = float(scenario.sim.rate) if rate < 0 else float(rate)
    scene = float(scenario.scene_camera.rate_hz) if scene_camera_rate_hz < 0 else float(scene_camera_rate_hz)
    return rate, stream_periods(scenario.sim, float(clock_rate_hz), float(joint_state_rate_hz),
                                float(camera_rate_hz), scene)


def execution_horizon_s(sim, traj) -> float:
    """How long after its start an execution of `traj` may still run, s: the
    trajectory, then the longest flight and settling (sim: the scenario's SimSpec)."""
    return float(traj.t[-1]) + float(sim.max_flight_time_s) + float(sim.max_settle_time_s)


def execution_summary(res: ExecutionResult, world_seed: int | None = None) -> str:
    """One log line on an accepted execution: a throw's outcome, slip and
    tracking (and the randomised world's seed), or a motion's duration and tracking."""
    if res.outcome is not None:
        return (f'throw: {res.outcome.summary()} slip={res.slip_translation * 1e3:.2f}mm '
                f'track={res.max_tracking_error * 1e3:.1f}mrad'
                + (f' world {world_seed}' if world_seed is not None else ''))
    return (f'motion done in {res.duration:.2f} s sim, max tracking error '
            f'{res.max_tracking_error * 1e3:.2f} mrad')


def reset_message(info: dict) -> str:
    """What a reset answers (SimServer.reset's answer): 'scene reset', and whose throw it aborted."""
    return f"scene reset; aborted the throw of {info['aborted']!r}" if info['aborted'] else 'scene reset'


def reset_summary(info: dict) -> str:
    """One log line on a reset (SimServer.reset's answer)."""
    p_b = info['X_WB'][:3, 3]
    return (f'reset: bottle at ({p_b[0]:.3f}, {p_b[1]:.3f}) m, target at '
            f'{np.round(info["target_xyz"], 3).tolist()}, seed {info["seed"]}')


class StreamSchedule:
    """Which periodic streams are due at sim time t. A stream is due at its
    first check and then once its period has passed since it was last due
    (no catching up after a pause); a period of 0 is off."""

    def __init__(self, periods: dict):
        self.periods = {k: float(v) for k, v in periods.items()}
        self.next_t = {k: 0.0 for k in self.periods}

    def due(self, t: float) -> list:
        """The streams due at t (s), in the order of `periods`; marks them sent."""
        out = []
        for name, period in self.periods.items():
            if period and t + 1e-9 >= self.next_t[name]:
                self.next_t[name] = t + period
                out.append(name)
        return out


MAX_SCENE_CAMERA_TIMES = 8


def check_scene_camera_times(times, horizon_s: float) -> list:
    """The scene-camera times of an execute request (s on the trajectory's
    axis) as floats; ValueError naming the field unless there are at most
    MAX_SCENE_CAMERA_TIMES, finite, ascending, within [0, horizon_s]."""
    out = [float(t) for t in times]
    if len(out) > MAX_SCENE_CAMERA_TIMES:
        raise ValueError(f'scene_camera_times: {len(out)} times, limit {MAX_SCENE_CAMERA_TIMES}')
    for i, t in enumerate(out):
        if not np.isfinite(t) or t < 0 or t > horizon_s:
            raise ValueError(f'scene_camera_times[{i}]: {t:.4g} s outside [0, {horizon_s:.4g}] s')
        if i and t < out[i - 1]:
            raise ValueError(f'scene_camera_times[{i}]: {t:.4g} s before the one ahead of it (must ascend)')
    return out


class PhysicsThread:
    """The one thread that owns `world`: steps it while idle, runs queued jobs.

    rate: real-time factor while a job runs (0 = as fast as possible); idle
    steps run at `rate`, or at real time when rate is 0. A job that raises one
    of `expected` (bad input) passes the exception to its caller; any other
    exception is also reported to on_job_error(traceback text). An idle step
    that raises (e.g. a publisher whose context is gone at Ctrl-C) stops the
    thread and, unless stop() was called, is reported to on_step_error(exc)."""

    def __init__(self, world: World, rate: float, expected: tuple = (WorldError,),
                 on_job_error: Callable[[str], None] | None = None,
                 on_step_error: Callable[[Exception], None] | None = None):
        self.world = world
        self.rate = float(rate)
        self.expected = expected
        self.on_job_error = on_job_error
        self.on_step_error = on_step_error
        self._jobs: queue.Queue = queue.Queue()
        self._running = False
        self._thread = threading.Thread(target=self._loop, name='physics', daemon=True)

    @property
    def running(self) -> bool:
        """True from start() until stop() or a failed idle step."""
        return self._running

    def start(self) -> None:
        """Start stepping (call once)."""
        self._running = True
        self._thread.start()

    def run(self, fn: Callable[[], object], timeout_s: float = JOB_TIMEOUT_S):
        """Run fn() on the physics thread and return its result (or raise its
        exception); raises TimeoutError after timeout_s wall seconds and
        RuntimeError when the thread has stopped."""
        if not self._running:
            raise RuntimeError('physics thread is not running')
        fut: Future = Future()
        self._jobs.put((fn, fut))
        return fut.result(timeout=timeout_s)

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop after the current step or job (a running execute ends at its
        next step: World.stop_request); wait at most timeout_s (wall)."""
        self._running = False
        if getattr(self.world, 'stop_request', None) is not None:
            self.world.stop_request.set('the simulator is shutting down')
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=timeout_s)
        while True:   # jobs nobody will run
            try:
                _, fut = self._jobs.get_nowait()
            except queue.Empty:
                break
            if fut.set_running_or_notify_cancel():
                fut.set_exception(RuntimeError('physics thread stopped'))

    def _loop(self) -> None:
        idle_rate = self.rate if self.rate > 0 else 1.0
        self.world.set_rate(idle_rate)
        while self._running:
            try:
                fn, fut = self._jobs.get_nowait()
            except queue.Empty:
                try:
                    self.world.step()
                except Exception as exc:  # noqa: BLE001 - context gone (Ctrl-C) or world broken
                    if self._running and self.on_step_error is not None:
                        self.on_step_error(exc)
                    self._running = False
                continue
            if not fut.set_running_or_notify_cancel():
                continue
            self.world.set_rate(self.rate)
            try:
                fut.set_result(fn())
            except self.expected as exc:  # bad request: the caller answers with the reason
                fut.set_exception(exc)
            except Exception as exc:  # noqa: BLE001 - unexpected: report it, keep serving
                if self.on_job_error is not None:
                    self.on_job_error(traceback.format_exc())
                fut.set_exception(exc)
            finally:
                self.world.set_rate(idle_rate)


class SimServer:
    """A World served to concurrent callers, streaming its state.

    scenario, gui, rate (real-time factor), seed: as for World. periods:
    {stream: period s} (stream_periods). publish(stream, world) is called on
    the physics thread after each step for each due stream of STREAMS.
    on_job_error / on_step_error: see PhysicsThread. lease_s: the scene
    owner's lease (scene_owner.SceneOwnership). camera_during_motion: False
    (the default) pauses the wrist camera stream while a trajectory runs, as
    the scene camera's: its frames are the most expensive part of a step,
    and nothing perceives the moving arm's view (perception runs before the
    grasp)."""

    def __init__(self, scenario: Scenario, periods: dict, publish: Callable[[str, World], None],
                 gui: bool = False, rate: float = 0.0, seed: int = 0,
                 on_job_error: Callable[[str], None] | None = None,
                 on_step_error: Callable[[Exception], None] | None = None,
                 lease_s: float = DEFAULT_LEASE_S, world_scenario: Scenario | None = None,
                 camera_during_motion: bool = False):
        self.sc = scenario           # the nominal model (what the arm's controller is told)
        # world_scenario: the simulated world's own truth when it differs from
        # the nominal model (world_randomizer.draw_world); None = the nominal.
        self.rate = float(rate)
        self.owners = SceneOwnership(lease_s)
        self._job_owner = None       # owner of the execution running on the physics thread
        self._stop_reason = None     # set: the running execution stops at its next step
        self._executing = False      # a trajectory runs: the streams in _paused wait
        self._paused = {'scene_camera'} | (set() if camera_during_motion else {'camera'})
        self.world = World(world_scenario or scenario, gui=gui, rate=self.rate, seed=seed,
                           model_scenario=scenario)
        self.schedule = StreamSchedule(periods)
        self.publish = publish
        self.physics = PhysicsThread(self.world, self.rate, expected=(WorldError, JobAborted),
                                     on_job_error=on_job_error, on_step_error=on_step_error)
        self.world.step_hooks.append(self._on_step)
        self.physics.start()

    def _on_step(self, world: World) -> None:
        if not self.physics.running:
            return
        for stream in self.schedule.due(world.t):
            if self._executing and stream in self._paused:
                continue
            self.publish(stream, world)
        reason = self._stop_reason
        if reason is not None and self._job_owner is not None:
            self._stop_reason = None
            raise JobAborted(reason)    # out of World.execute: the job answers with it

    def execute(self, traj, events, is_throw: bool, flips: int = 1, owner: str = '',
                scene_camera_times=()) -> ExecutionResult:
        """World.execute on the physics thread (see there). owner: the caller
        (scene_owner); raises SceneBusy when another caller owns the scene
        and JobAborted when an abort reset stopped it or took the scene.
        scene_camera_times: s on the trajectory's time axis at which a
        scene-camera frame is rendered and published ('scene_camera_now')
        during the execution (check_scene_camera_times first)."""
        self.owners.begin(owner, '/sim/execute_trajectory')
        times = [float(t) for t in scene_camera_times]

        def job():
            self._job_owner, self._stop_reason = owner, None
            self._executing = True
            t0, sent = self.world.t, [0]

            def capture(world):
                if sent[0] < len(times) and world.t + 1e-9 >= t0 + times[sent[0]]:
                    sent[0] += 1
                    self.publish('scene_camera_now', world)
            if times:
                self.world.step_hooks.append(capture)
            try:
                res = self.world.execute(traj, events, bool(is_throw), flips)
            finally:
                if times:
                    self.world.step_hooks.remove(capture)
                self._job_owner = None
                self._executing = False
            if res.outcome is not None:
                self.publish('scene_camera', self.world)    # the settled landing, once
            return res
        try:
            return self.physics.run(job)
        finally:
            self.owners.end(owner)

    def reset(self, X_WB=None, randomize: bool = False, p_W_target=None, seed: int = 0,
              owner: str = '', abort: bool = False) -> dict:
        """World.reset on the physics thread. p_W_target None means the
        scenario's target (World.reset would keep the last one). owner: the
        caller; a non-empty owner claims the scene and starts a new throw (scene_owner). abort: reset
        even if another caller owns the scene, stopping its running execution.
        Raises WorldError naming the bad field, SceneBusy; returns
        dict(X_WB, target_xyz, seed, aborted: the owner it took the scene from or None)."""
        target = self.sc.p_W_target if p_W_target is None else np.asarray(p_W_target, float)
        taken_from = self.owners.begin(owner, '/sim/reset', new_throw=True, abort=bool(abort))
        if taken_from is not None and self._job_owner == taken_from:
            self._stop_reason = self.owners.abort_reason(taken_from)
        try:
            info = self.physics.run(lambda: self.world.reset(bottle_pose=X_WB, randomize=bool(randomize),
                                                             target_xyz=target, seed=int(seed)))
        finally:
            self.owners.end(owner)
        return {**info, 'aborted': taken_from}

    def render_scene_camera(self) -> float:
        """Render and publish one scene-camera frame now (on the physics
        thread, between steps; publish() gets the stream 'scene_camera_now',
        to render whether or not anybody listens); returns its sim time, s."""
        def job():
            self.publish('scene_camera_now', self.world)
            return self.world.t
        return self.physics.run(job)

    def ready_message(self, seed: int, world_seed: int) -> str:
        """The node's start-up line: profile, rate, camera rate, first seed, the
        world (nominal, or randomised world_seed >= 0) and its water."""
        cam = self.schedule.periods['camera']
        water = self.world.sc.bottle.water
        world = 'nominal' if world_seed < 0 else f'randomised {world_seed}'
        return (f'bottleflip_sim up: profile {self.sc.profile_name}, rate {self.rate or "max"}, '
                f'camera {1 / cam if cam else 0:.1f} Hz, seed {int(seed)}, '
                f'world {world}, water {water.model} (fill {water.fill_fraction:.2f})')

    def release(self, owner: str) -> str:
        """The owner gives the scene back (scene_owner); raises SceneBusy."""
        return self.owners.release(owner)

    @property
    def t(self) -> float:
        """Sim time now, s."""
        return self.world.t

    @property
    def seed(self) -> int:
        """Seed of the last reset."""
        return self.world.seed

    def shutdown(self) -> None:
        """Stop the physics thread and close the world."""
        self.physics.stop()
        self.world.close()
