"""The throw state machine, independent of how its steps are carried out.

check target -> reset -> observe -> perceive -> plan grasp -> grasp + lift ->
plan throw -> swing + timed release -> wait for the landing -> report.

The target is checked first, before anything moves: the backend plans the
release alone (the planner's first stage, with the nominal grasp) and a
target no release reaches is refused there, without resetting, grasping and
lifting the bottle first. The throw plan after the grasp plans the release
again for the grasp actually made.

A backend performs each step: `InProcessBackend` (inprocess_backend.py) calls
the libraries and a PyBullet World directly (campaigns, tests); `RosBackend`
(ros_backend.py, the executive node's) calls the ROS services of the other
nodes. Both share this sequencer, and it hands both the same inputs: the
grasp's bottle-in-gripper pose X_GB goes to the throw planner, and the
release event (open command `release_lead_s` before the planned release) is
timed here. So the logic a campaign measures is the logic the ROS stack runs.
No ROS import.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from bottleflip_core.trajectory import GripperEvent

PHASES = ['check_target', 'reset', 'observe', 'perceive', 'plan_grasp', 'grasp', 'plan_throw', 'swing', 'landing', 'done']


class PhaseFailed(RuntimeError):
    """A phase failed; `phase` names it and str(e) gives the reason."""

    def __init__(self, phase: str, reason: str):
        super().__init__(reason)
        self.phase = phase
        self.reason = reason


@dataclass
class CapEstimate:
    ok: bool
    message: str
    p_W_cap: np.ndarray | None = None      # cap top centre, world, m
    axis_W: np.ndarray | None = None       # bottle axis (base -> cap), world
    covariance: np.ndarray | None = None   # 3x3, m^2


@dataclass
class ThrowRequest:
    p_W_target: np.ndarray | None = None   # None = the scenario's target
    flips: int = 1
    reset_scene: bool = True
    randomize_bottle: bool = False
    seed: int = 0


@dataclass
class ThrowReport:
    success: bool = False
    message: str = ''
    phase: str = 'reset'                    # the phase the throw ended in ('done' on success)
    cap: CapEstimate | None = None
    release_planned: object = None          # ReleaseState
    execution: object = None                # backend's execution result of the swing
    outcome: object = None                  # ThrowOutcome data
    phase_durations: dict = field(default_factory=dict)  # phase -> wall s
    perceive_attempts: int = 0
    plan_info: dict = field(default_factory=dict)
    total_time: float = 0.0
    release_lead_s: float = float('nan')    # the release's open command went out this long before it


class ThrowBackend(Protocol):
    """The steps; each raises PhaseFailed(phase, reason) when it fails.
    Frames: world W; joints in ARM_JOINT_NAMES order, rad."""

    # a release reaching p_W_target (None = the scenario's) exists, or PhaseFailed('check_target', why)
    def check_target(self, p_W_target: np.ndarray | None, flips: int) -> None: ...

    def reset(self, request: ThrowRequest) -> dict: ...
    def move_to_observe(self) -> None: ...
    def perceive(self) -> CapEstimate: ...
    def current_q(self) -> np.ndarray: ...
    # -> a grasp plan with .X_GB: bottle in the TCP frame once grasped (4x4, m)
    def plan_grasp(self, cap: CapEstimate, q_start: np.ndarray, p_W_target=None): ...
    # (a backend that measured the gripper's open response during the grasp sets
    # measured_release_lead_s, s; the release then uses it instead of the options')
    def execute_grasp(self, grasp_plan) -> None: ...
    # -> a throw plan with .release (ReleaseState), .info (dict), .t_release (s on its trajectory)
    def plan_throw(self, p_W_target: np.ndarray | None, flips: int, q_start: np.ndarray,
                   X_GB: np.ndarray | None): ...
    # -> an execution with .outcome (None if no landing was reported)
    def execute_throw(self, throw_plan, gripper_events: list): ...


@dataclass
class SequenceOptions:
    perceive_attempts: int = 3
    # The gripper-open command goes out this much before the planned release:
    # the time the fingers need to let go (measured in the simulator, see
    # bench/bench_sim.py and the scenario's gripper.release_latency_s).
    release_lead_s: float = 0.0
    max_cap_std_m: float = 0.005            # refuse to grasp on a worse estimate
    release_open_width_m: float = 0.06      # finger opening commanded at release, m

    @classmethod
    def for_scenario(cls, scenario, release_lead_s: float | None = None, **kw) -> 'SequenceOptions':
        """Options whose release lead is the scenario's gripper.release_latency_s
        (s) unless release_lead_s >= 0 is given; other fields from `kw`."""
        if release_lead_s is None or release_lead_s < 0:
            release_lead_s = scenario.gripper.release_latency_s
        return cls(release_lead_s=float(release_lead_s), **kw)


def release_event(t_release_s: float, release_lead_s: float, open_width_m: float) -> GripperEvent:
    """The gripper event that lets the bottle go: open to open_width_m (m),
    commanded release_lead_s before the planned release instant t_release_s
    (s on the swing trajectory's time axis; never before its start)."""
    t_open = max(0.0, float(t_release_s) - float(release_lead_s))
    return GripperEvent(t_open, 'open', float(open_width_m), 0.0, is_release=True)


def run_throw(backend: ThrowBackend, request: ThrowRequest, options: SequenceOptions | None = None,
              on_phase: Callable[[str], None] | None = None) -> ThrowReport:
    """Run one whole throw with `backend`. Never raises for a failed phase: the
    report says which phase failed and why."""
    opt = options or SequenceOptions()
    rep = ThrowReport()
    t_start = time.perf_counter()

    def phase(name):
        rep.phase = name
        if on_phase:
            on_phase(name)
        return time.perf_counter()

    def done(name, t0):
        rep.phase_durations[name] = rep.phase_durations.get(name, 0.0) + time.perf_counter() - t0

    try:
        t0 = phase('check_target')
        backend.check_target(request.p_W_target, request.flips)
        done('check_target', t0)

        if request.reset_scene:
            t0 = phase('reset')
            backend.reset(request)
            done('reset', t0)

        t0 = phase('observe')
        backend.move_to_observe()
        done('observe', t0)

        t0 = phase('perceive')
        cap = None
        for attempt in range(1, opt.perceive_attempts + 1):
            rep.perceive_attempts = attempt
            cap = backend.perceive()
            if cap.ok and cap.covariance is not None:
                std = math.sqrt(max(np.linalg.eigvalsh(np.asarray(cap.covariance)).max(), 0.0))
                if std > opt.max_cap_std_m:
                    cap = CapEstimate(False, f'cap estimate too uncertain: std {std * 1e3:.1f} mm > '
                                             f'{opt.max_cap_std_m * 1e3:.1f} mm', cap.p_W_cap, cap.axis_W,
                                      cap.covariance)
            if cap.ok:
                break
        rep.cap = cap
        done('perceive', t0)
        if cap is None or not cap.ok:
            raise PhaseFailed('perceive', f'no usable cap estimate after {rep.perceive_attempts} attempts: '
                                          f'{cap.message if cap else "no answer"}')

        t0 = phase('plan_grasp')
        grasp = backend.plan_grasp(cap, backend.current_q(), request.p_W_target)
        done('plan_grasp', t0)

        t0 = phase('grasp')
        backend.execute_grasp(grasp)
        done('grasp', t0)

        t0 = phase('plan_throw')
        # the bottle as this grasp holds it, planned from the perceived cap
        throw_plan = backend.plan_throw(request.p_W_target, request.flips, backend.current_q(),
                                        getattr(grasp, 'X_GB', None))
        rep.release_planned = getattr(throw_plan, 'release', None)
        rep.plan_info = dict(getattr(throw_plan, 'info', {}) or {})
        done('plan_throw', t0)

        t0 = phase('swing')
        lead = getattr(backend, 'measured_release_lead_s', None)
        rep.release_lead_s = opt.release_lead_s if lead is None else float(lead)
        events = [release_event(throw_plan.t_release, rep.release_lead_s, opt.release_open_width_m)]
        execution = backend.execute_throw(throw_plan, events)
        rep.execution = execution
        rep.outcome = getattr(execution, 'outcome', None)
        done('swing', t0)

        rep.phase = 'landing'
        out = rep.outcome
        if out is None:
            raise PhaseFailed('landing', 'no throw outcome reported')
        if not out.success:
            raise PhaseFailed('landing', f'throw failed: {out.failure_reason}')
        rep.phase = 'done'
        rep.success = True
        rep.message = (f'success: landed {out.landing_error * 1e3:.1f} mm from the target centre, '
                       f'tilt {math.degrees(out.tilt):.1f} deg, flip {math.degrees(out.flip_angle):.0f} deg')
    except PhaseFailed as e:
        rep.phase = e.phase
        rep.success = False
        rep.message = f'{e.phase} failed: {e.reason}'
    rep.total_time = time.perf_counter() - t_start
    if on_phase:
        on_phase(rep.phase)
    return rep
