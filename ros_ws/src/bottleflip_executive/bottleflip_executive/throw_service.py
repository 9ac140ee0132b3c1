"""The executive's /throw on plain data: the executive node's core, without ROS.

`ThrowService.serve` answers a /throw: one throw at a time (`ThrowGate`: a
/throw while one runs is answered phase "busy" at once, no queue; so is a
learning reset, `reset_learning`), each with a new backend (the node's
ros_backend.RosBackend, set up by `configure`) whose scene is released when
the throw ends. `ThrowService.throw` runs the throw around the state machine
(throw_sequence.run_throw): it checks the request before anything moves (a
refused one answers phase "request" and the backend is not called), starts
the recorder for a throw with a record_dir (a recorder that does not start
refuses the throw), publishes the outcome before the recorder stops (so that
the bag holds it), learns from the throw when learning is on
(throw_learning.LearningSession), reports the gripper calibration and the
payload estimate the backend made, and answers a `ThrowAnswer` the node
converts into the Throw response (bottleflip_core.msg_conversions.
throw_answer_to_response). What it does besides the backend's steps goes
through `ThrowHooks`: the node's publishers, its recorder service calls and
its logger. The node's parameters are here too (PARAMETERS, TIMEOUTS_S:
names, defaults and descriptions); the node declares and reads them.
No ROS import.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from bottleflip_core.request_limits import check_throw_request
from bottleflip_executive.throw_sequence import SequenceOptions, ThrowReport, ThrowRequest, run_throw

# Back-stops for a live node not answering (a dead one fails the phase in ~2.5 s, dependency_watch).
TIMEOUTS_S = {'reset': 20.0, 'perceive': 15.0, 'plan': 60.0, 'grasp': 120.0, 'swing': 180.0}
_OPTS = SequenceOptions()   # the defaults of the sequence parameters
PARAMETERS = (   # the executive node's: name, default, description
    ('scenario', '', 'scenario YAML ("" = packaged default)'),
    ('perceive_attempts', _OPTS.perceive_attempts, 'perception tries before giving up'),
    ('release_lead_s', -1.0, 'open command this long before the planned release, s '
                             '(-1 = scenario gripper.release_latency_s)'),
    ('release_open_width_m', _OPTS.release_open_width_m, 'finger opening at release, m'),
    ('max_cap_std_m', _OPTS.max_cap_std_m, 'refuse cap estimates less certain than this, m'),
    ('learn', False, 'learn from misses: after each throw the scene camera sees the landing and the throw '
                     'correction (aim, spin) for the next throw is updated'),
    ('learning_state_file', '', 'JSON file the learned correction is kept in and loaded from at start-up '
                                '("" = not persisted)'),
    ('identify_payload', False, 'after the grasp, hold the bottle still in three wrist orientations, identify its '
                                'mass and COM height from the joint torques (/joint_states effort) and plan the '
                                'throw with them'),
    ('plan_water', False, 'with identify_payload: plan with the water sliding, at the fill the identified mass '
                          'gives'),
    ('identify_fill', 'mass', "with plan_water: the fill from the identified mass and the nominal empty shell "
                              "('mass'), or also from how far the water moves the COM when the bottle is "
                              "held cap-down ('water')"),
    ('calibrate_gripper', False, "at the start of the grasp, close the fingers part way and open them again, "
                                 "time their response from /joint_states and release with the measured lead "
                                 "instead of release_lead_s"),
)


@dataclass
class ThrowArgs:
    """A /throw request's values. target: the request's target, converted when
    called (None = the scenario's; raises ValueError for a bad one)."""
    target: Callable[[], np.ndarray | None]
    flips: int = 1
    reset_scene: bool = True
    randomize_bottle: bool = False
    seed: int = 0
    record_dir: str = ''          # '' = not recorded


@dataclass
class ThrowAnswer:
    """What /throw answers. report: the sequencer's (None when the request was
    refused); gripper_calibration: None when not calibrated; the payload
    fields are set only when payload_identified."""
    success: bool
    message: str
    phase: str
    report: ThrowReport | None = None
    bag_path: str = ''
    gripper_calibration: str | None = None
    payload_identified: bool = False
    payload_mass_kg: float = 0.0
    payload_com_z_m: float = 0.0
    payload_fill_fraction: float = 0.0     # identified from the water's shift; 0 = not


@dataclass
class ThrowHooks:
    """What a throw does besides the backend's steps. recorder_start(directory)
    and recorder_stop() answer (ok, bag path or why not)."""
    publish_phase: Callable[[str], None]
    publish_outcome: Callable[[object], None]
    recorder_start: Callable[[str], tuple[bool, str]]
    recorder_stop: Callable[[], tuple[bool, str]]
    publish_correction: Callable[[], None]
    info: Callable[[str], None]
    warn: Callable[[str], None]


class ThrowGate:
    """One throw at a time (no queue): a throw starts (`try_throw`), or the
    learning is reset (`try_hold`), only while nothing holds the gate; else the
    caller is answered at once (`busy_message`: which throw runs, its phase and
    for how long). `phase`: the running throw's current phase ('idle' between throws)."""

    def __init__(self, clock: Callable[[], float] = time.monotonic):
        self._lock = threading.Lock()
        self._clock = clock
        self.phase = 'idle'
        self.started = 0.0     # clock time the running throw started, s
        self.count = 0         # throws started

    def try_throw(self) -> bool:
        """Hold the gate for a new throw (counted and timed); False when held."""
        if not self._lock.acquire(blocking=False):
            return False
        self.count += 1
        self.started = self._clock()
        return True

    def try_hold(self) -> bool:
        """Hold the gate for something else than a throw; False when held."""
        return self._lock.acquire(blocking=False)

    def release(self) -> None:
        self._lock.release()

    def busy_message(self) -> str:
        return (f'busy: throw {self.count} is running (phase {self.phase}, started '
                f'{self._clock() - self.started:.1f} s ago); one throw at a time, '
                'call again when /executive/phase is idle')


class ThrowService:
    """/throw (see the module docstring). learning: the LearningSession, used
    after each throw when `learn`; p_W_default_target: the scenario's target
    (what a request without one throws at); targets: the planner's target limits."""

    def __init__(self, hooks: ThrowHooks, learning, learn: bool, p_W_default_target, targets):
        self.hooks = hooks
        self.learning = learning
        self.learn = bool(learn)
        self.p_W_default_target = p_W_default_target
        self.targets = targets
        self.gate = ThrowGate()

    def serve(self, make_backend: Callable[[], object], args: ThrowArgs, options: SequenceOptions) -> ThrowAnswer:
        """/throw: answered "busy" at once while a throw runs (make_backend is not
        called then); else one throw with a new backend (make_backend()), whose
        scene is released when it ends, the phase published 'idle' after it."""
        if not self.gate.try_throw():
            message = self.gate.busy_message()
            self.hooks.warn(f'/throw refused: {message}')
            return ThrowAnswer(False, message, 'busy')
        backend = None
        try:
            backend = make_backend()
            return self.throw(backend, args, options)
        finally:
            if backend is not None:
                backend.release_scene()
            self.gate.release()
            self.hooks.publish_phase('idle')

    def configure(self, backend, identify_payload: bool, plan_water: bool, calibrate_gripper: bool,
                  identify_fill: str = 'mass') -> None:
        """Set a new throw's backend up: learning (the correction, and the scene camera
        rendered just before the impact), payload identification, gripper calibration."""
        if self.learn:
            backend.correction = self.learning.correction
            backend.capture_impact = True     # the sim renders the scene camera just before the impact
        backend.identify = bool(identify_payload)
        backend.plan_water = backend.identify and bool(plan_water)
        backend.identify_fill = identify_fill if backend.plan_water else 'mass'
        backend.calibrate_gripper = bool(calibrate_gripper)

    def reset_learning(self) -> tuple[bool, str]:
        """The correction back to zero (saved, published): (True, what was done), or
        (False, why not) while a throw runs."""
        if not self.gate.try_hold():
            return False, 'busy: a throw is running; reset the learning when it has ended'
        try:
            text = self.learning.reset()
            self.hooks.publish_correction()
        finally:
            self.gate.release()
        self.hooks.info(text)
        return True, text

    def throw(self, backend, args: ThrowArgs, options: SequenceOptions) -> ThrowAnswer:
        """One throw with `backend` (the caller holds the gate: serve); the answer says
        how it ended. Raises only what the backend raises beyond a failed phase
        (after stopping the recorder)."""
        h = self.hooks
        try:   # checked before anything moves; a target left at its default = the scenario's
            target = args.target()
            check_throw_request(target, args.flips, args.reset_scene, args.randomize_bottle, self.targets)
        except ValueError as e:
            return self._refused(f'throw refused: {e}')
        request = ThrowRequest(p_W_target=target, flips=int(args.flips), reset_scene=bool(args.reset_scene),
                               randomize_bottle=bool(args.randomize_bottle), seed=int(args.seed))
        h.info(f'throw requested: target {"default" if target is None else target.round(3).tolist()}, '
               f'flips {args.flips}, reset {args.reset_scene}, seed {args.seed}')
        bag_path = ''
        if args.record_dir:
            ok, text = h.recorder_start(args.record_dir)
            if not ok:
                return self._refused(f'throw refused: record_dir: {text}')
            bag_path = text
        rep = None
        try:
            rep = run_throw(backend, request, options, on_phase=h.publish_phase)
        finally:
            if args.record_dir:
                self._publish_outcome_and_stop(rep)
        self.learn_from(backend, target, rep)
        ans = ThrowAnswer(rep.success, rep.message, rep.phase, report=rep, bag_path=bag_path)
        cal = backend.gripper_calibration
        if cal is not None:
            ans.gripper_calibration = cal.message
            # rclpy fixes a call site's severity on first use: one call per severity.
            if cal.ok:
                h.info(f'gripper calibration: {cal.message}')
            else:
                h.warn(f'gripper calibration: {cal.message}')
        est = backend.payload_estimate
        if est is not None:
            ans.payload_identified, ans.payload_mass_kg, ans.payload_com_z_m = True, est.mass_kg, est.com_z_B_m
            fill = backend.fill_estimate
            if fill is not None:
                ans.payload_fill_fraction = float(fill.fill)
            h.info(f'payload identified from the joint torques: {est.describe()}; the throw was '
                   f'planned with it' + (' and its water sliding' if backend.plan_water else '')
                   + (f' ({fill.describe()})' if fill is not None else ''))
            if backend.fill_skipped:
                h.warn(f'fill identification: {backend.fill_skipped}')
        if rep.outcome is not None and not args.record_dir:   # (recorded throws published it before the bag closed)
            h.publish_outcome(rep.outcome)
        text = f'throw {"succeeded" if rep.success else "failed"} in {rep.total_time:.1f} s: {rep.message}'
        if rep.success:
            h.info(text)
        else:
            h.warn(text)
        return ans

    def learn_from(self, backend, target, rep) -> None:
        """After a throw: the scene camera's views update the correction (throw_learning.LearningSession)."""
        if not self.learn:
            return
        p_target = self.p_W_default_target if target is None else target
        text = self.learning.learn_from(backend, p_target, rep, on_no_view=self.hooks.warn)
        if text is not None:
            self.hooks.publish_correction()
            self.hooks.info(text)

    def _refused(self, message: str) -> ThrowAnswer:
        self.hooks.warn(message)
        return ThrowAnswer(False, message, 'request')

    def _publish_outcome_and_stop(self, rep) -> None:
        """A recorded throw: the outcome goes out before the bag closes."""
        if rep is not None and rep.outcome is not None:
            self.hooks.publish_outcome(rep.outcome)
        ok, text = self.hooks.recorder_stop()
        if ok:
            self.hooks.info(f'throw recorded: {text}')
        else:
            self.hooks.warn(f'recorder/stop: {text}')
