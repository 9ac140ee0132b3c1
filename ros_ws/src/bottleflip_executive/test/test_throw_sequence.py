"""The throw state machine with a fake backend (no ROS, no simulator): the
phase order, the inputs each step gets (the grasp's X_GB reaches the throw
planner, the release event is timed by the options), each phase failing
with its phase and message, perception retries and an uncertain cap."""
from dataclasses import dataclass, field

import numpy as np
import pytest

from bottleflip_executive.throw_sequence import (CapEstimate, PhaseFailed, SequenceOptions, ThrowRequest,
                                                 release_event, run_throw)

GOOD_COV = np.eye(3) * 0.001 ** 2          # 1 mm std
X_GB_GRASPED = np.eye(4)
X_GB_GRASPED[:3, 3] = [0.001, -0.002, 0.18]


@dataclass
class Outcome:
    success: bool = True
    failure_reason: str = ''
    landing_error: float = 0.012
    tilt: float = 0.02
    flip_angle: float = 6.0


@dataclass
class Grasp:
    X_GB: np.ndarray


@dataclass
class Plan:
    t_release: float = 0.8
    release: object = 'release state'
    info: dict = field(default_factory=lambda: {'attempt': 'first'})


@dataclass
class Execution:
    outcome: object


class FakeBackend:
    """Records each step's call and arguments; `fail` = {step: reason} raises
    PhaseFailed(fail_phase[step]) there; `caps` = the perceive answers in turn."""

    def __init__(self, fail=None, caps=None, outcome=None, plan=None):
        self.calls = []
        self.fail = fail or {}
        self.caps = list(caps or [CapEstimate(True, 'ok', np.array([0.55, 0.0, 0.19]), np.array([0.0, 0.0, 1.0]),
                                              GOOD_COV)])
        self.outcome = Outcome() if outcome is None else outcome
        self.plan = plan or Plan()
        self.q = np.zeros(7)

    def _step(self, name, *args):
        self.calls.append((name, args))
        if name in self.fail:
            raise PhaseFailed(STEP_PHASE[name], self.fail[name])

    def check_target(self, p_W_target, flips):
        self._step('check_target', p_W_target, flips)

    def reset(self, request):
        self._step('reset', request)
        return {}

    def move_to_observe(self):
        self._step('move_to_observe')

    def perceive(self):
        self._step('perceive')
        return self.caps.pop(0) if len(self.caps) > 1 else self.caps[0]

    def current_q(self):
        return self.q.copy()

    def plan_grasp(self, cap, q_start, p_W_target=None):
        self._step('plan_grasp', cap, q_start)
        return Grasp(X_GB_GRASPED)

    def execute_grasp(self, grasp):
        self._step('execute_grasp', grasp)

    def plan_throw(self, p_W_target, flips, q_start, X_GB):
        self._step('plan_throw', p_W_target, flips, q_start, X_GB)
        return self.plan

    def execute_throw(self, plan, gripper_events):
        self._step('execute_throw', plan, gripper_events)
        return Execution(self.outcome)

    def names(self):
        return [c[0] for c in self.calls]

    def args(self, name):
        return next(a for n, a in self.calls if n == name)


STEP_PHASE = {'check_target': 'check_target', 'reset': 'reset', 'move_to_observe': 'observe', 'plan_grasp': 'plan_grasp',
              'execute_grasp': 'grasp', 'plan_throw': 'plan_throw', 'execute_throw': 'swing'}
STEPS = ['check_target', 'reset', 'move_to_observe', 'perceive', 'plan_grasp', 'execute_grasp', 'plan_throw', 'execute_throw']


def test_a_whole_throw_runs_the_phases_in_order():
    be, seen = FakeBackend(), []
    target = np.array([2.1, 0.3, 0.0])
    rep = run_throw(be, ThrowRequest(p_W_target=target, flips=1, seed=4), SequenceOptions(), on_phase=seen.append)
    assert rep.success and rep.phase == 'done', rep.message
    assert be.names() == STEPS
    assert seen == ['check_target', 'reset', 'observe', 'perceive', 'plan_grasp', 'grasp', 'plan_throw', 'swing',
                    'done']
    assert list(rep.phase_durations) == ['check_target', 'reset', 'observe', 'perceive', 'plan_grasp', 'grasp', 'plan_throw', 'swing']
    assert rep.message.startswith('success: landed 12.0 mm from the target centre')
    assert rep.release_planned == 'release state' and rep.plan_info == {'attempt': 'first'}
    assert rep.perceive_attempts == 1 and rep.outcome is be.outcome


def test_an_unreachable_target_is_refused_before_anything_moves():
    be = FakeBackend(fail={'check_target': 'no release reaches 3.80 m'})
    target = np.array([3.8, 0.0, -0.2])
    rep = run_throw(be, ThrowRequest(p_W_target=target, flips=1), SequenceOptions())
    assert not rep.success and rep.phase == 'check_target'
    assert be.names() == ['check_target']          # no reset, no motion, no grasp
    assert be.args('check_target')[0] is target and be.args('check_target')[1] == 1
    assert rep.message == 'check_target failed: no release reaches 3.80 m'


def test_the_throw_planner_gets_the_grasp_and_the_request():
    be = FakeBackend()
    be.q = np.arange(7.0)
    target = np.array([2.2, -0.4, 0.0])
    run_throw(be, ThrowRequest(p_W_target=target, flips=2), SequenceOptions())
    p, flips, q, X_GB = be.args('plan_throw')
    assert p is target and flips == 2
    assert np.array_equal(q, np.arange(7.0))
    assert X_GB is X_GB_GRASPED          # the bottle as this grasp holds it, not a nominal one
    cap, q_grasp = be.args('plan_grasp')
    assert np.array_equal(cap.p_W_cap, [0.55, 0.0, 0.19]) and np.array_equal(q_grasp, np.arange(7.0))


@pytest.mark.parametrize('t_release, lead, t_open', [(0.8, 0.006, 0.794), (0.004, 0.006, 0.0), (0.8, 0.0, 0.8)])
def test_release_event_is_timed_by_the_options(t_release, lead, t_open):
    be = FakeBackend(plan=Plan(t_release=t_release))
    run_throw(be, ThrowRequest(), SequenceOptions(release_lead_s=lead, release_open_width_m=0.05))
    _, events = be.args('execute_throw')
    assert len(events) == 1
    ev = events[0]
    assert ev.time_from_start_s == pytest.approx(t_open, abs=1e-12)
    assert ev.command == 'open' and ev.is_release and ev.width_m == 0.05 and ev.force_n == 0.0
    assert release_event(t_release, lead, 0.05) == ev


@pytest.mark.parametrize('step', [s for s in STEPS if s != 'perceive'])
def test_each_failing_phase_is_reported_and_stops_the_throw(step):
    be, seen = FakeBackend(fail={step: 'it broke'}), []
    rep = run_throw(be, ThrowRequest(), SequenceOptions(), on_phase=seen.append)
    assert not rep.success
    assert rep.phase == STEP_PHASE[step]
    assert rep.message == f'{STEP_PHASE[step]} failed: it broke'
    assert be.names() == STEPS[:STEPS.index(step) + 1]      # nothing after the failed step
    assert seen[-1] == STEP_PHASE[step]


def test_perceive_retries_then_succeeds():
    bad = CapEstimate(False, 'not visible')
    good = CapEstimate(True, 'ok', np.array([0.5, 0.1, 0.19]), np.array([0.0, 0.0, 1.0]), GOOD_COV)
    be = FakeBackend(caps=[bad, bad, good])
    rep = run_throw(be, ThrowRequest(), SequenceOptions(perceive_attempts=3))
    assert rep.success, rep.message
    assert rep.perceive_attempts == 3 and be.names().count('perceive') == 3
    assert rep.cap is good


def test_perceive_gives_up_after_its_attempts():
    be = FakeBackend(caps=[CapEstimate(False, 'not visible')])
    rep = run_throw(be, ThrowRequest(), SequenceOptions(perceive_attempts=2))
    assert not rep.success and rep.phase == 'perceive'
    assert rep.message == 'perceive failed: no usable cap estimate after 2 attempts: not visible'
    assert be.names() == ['check_target', 'reset', 'move_to_observe', 'perceive', 'perceive']


def test_uncertain_cap_is_refused():
    vague = CapEstimate(True, 'ok', np.array([0.5, 0.1, 0.19]), np.array([0.0, 0.0, 1.0]), np.eye(3) * 0.01 ** 2)
    be = FakeBackend(caps=[vague])
    rep = run_throw(be, ThrowRequest(), SequenceOptions(perceive_attempts=2, max_cap_std_m=0.005))
    assert not rep.success and rep.phase == 'perceive'
    assert 'cap estimate too uncertain: std 10.0 mm > 5.0 mm' in rep.message
    assert 'plan_grasp' not in be.names()


@pytest.mark.parametrize('outcome, message', [
    (Outcome(success=False, failure_reason='fell_over'), 'landing failed: throw failed: fell_over'),
    (False, 'landing failed: no throw outcome reported')])
def test_landing_failures(outcome, message):
    be = FakeBackend(outcome=outcome)
    if outcome is False:
        be.outcome = None
    rep = run_throw(be, ThrowRequest(), SequenceOptions())
    assert not rep.success and rep.phase == 'landing' and rep.message == message


def test_no_reset_when_not_asked():
    be = FakeBackend()
    rep = run_throw(be, ThrowRequest(reset_scene=False), SequenceOptions())
    assert rep.success and be.names()[:2] == ['check_target', 'move_to_observe']
    assert 'reset' not in rep.phase_durations


def test_options_for_a_scenario_take_its_release_latency():
    class Scenario:
        class gripper:
            release_latency_s = 0.0061
    assert SequenceOptions.for_scenario(Scenario).release_lead_s == 0.0061
    assert SequenceOptions.for_scenario(Scenario, -1.0).release_lead_s == 0.0061
    o = SequenceOptions.for_scenario(Scenario, 0.002, perceive_attempts=5)
    assert (o.release_lead_s, o.perceive_attempts, o.release_open_width_m) == (0.002, 5, 0.06)
