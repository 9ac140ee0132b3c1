"""The executive's /throw on plain data (throw_service.py) with a fake backend
and fake hooks (no ROS, no simulator): a refused request never reaches the
backend, a recorder that does not start refuses the throw, a recorded throw's
outcome goes out before the recorder stops, learning only when it is on, the
gripper calibration and payload estimate in the answer, one throw at a time."""
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
import pytest

from bottleflip_core.throw_outcome import ThrowOutcomeData
from bottleflip_executive.throw_sequence import CapEstimate, SequenceOptions
from bottleflip_executive.throw_service import ThrowArgs, ThrowGate, ThrowHooks, ThrowService
from bottleflip_planner.planner_config import default_planner_config

TARGETS = default_planner_config().targets     # the limits the node checks against
P_DEFAULT = np.array([2.0, 0.0, 0.0])


def Outcome(success=True, failure_reason=''):
    """A landing as the simulator reports it: 12 mm off, upright, one flip."""
    return ThrowOutcomeData(success=success, failure_reason=failure_reason, landing_error=0.012, tilt=0.02,
                            flip_angle=6.0)


@dataclass
class Plan:
    t_release: float = 0.8
    release: object = 'release state'
    info: dict = field(default_factory=dict)


class FakeBackend:
    """Every step succeeds (a landed throw); `calls` names the steps run and
    `events` (shared with the hooks) records the order of everything."""

    def __init__(self, events, outcome=None):
        self.events = events
        self.calls = []
        self.outcome = Outcome() if outcome is None else outcome
        self.gripper_calibration = None
        self.payload_estimate = None
        self.fill_estimate = None
        self.fill_skipped = ''
        self.plan_water = False
        self.identify_fill = 'mass'
        self.released = 0

    def _step(self, name):
        self.calls.append(name)
        self.events.append(('backend', name))

    def check_target(self, p_W_target, flips):
        self._step('check_target')

    def reset(self, request):
        self._step('reset')
        return {}

    def move_to_observe(self):
        self._step('move_to_observe')

    def perceive(self):
        self._step('perceive')
        return CapEstimate(True, 'ok', np.array([0.55, 0.0, 0.19]), np.array([0.0, 0.0, 1.0]), np.eye(3) * 1e-6)

    def current_q(self):
        return np.zeros(7)

    def plan_grasp(self, cap, q_start, p_W_target=None):
        self._step('plan_grasp')
        return SimpleNamespace(X_GB=np.eye(4))

    def execute_grasp(self, grasp):
        self._step('execute_grasp')

    def plan_throw(self, p_W_target, flips, q_start, X_GB):
        self._step('plan_throw')
        return Plan()

    def execute_throw(self, plan, gripper_events):
        self._step('execute_throw')
        return SimpleNamespace(outcome=self.outcome)

    def release_scene(self):
        self.released += 1
        return True


class FakeLearning:
    def __init__(self, events, text='learning: saw it'):
        self.events, self.text, self.calls = events, text, []
        self.correction = 'correction'

    def learn_from(self, backend, p_W_target, report, on_no_view=None):
        self.calls.append((backend, p_W_target, report))
        self.events.append(('learn',))
        return self.text

    def reset(self):
        self.events.append(('reset_learning',))
        return 'throw correction reset to zero'


def make(events, recorder_start=(True, '/bags/throw_0'), recorder_stop=(True, '/bags/throw_0'), learn=False):
    hooks = ThrowHooks(publish_phase=lambda ph: events.append(('phase', ph)),
                       publish_outcome=lambda out: events.append(('outcome', out)),
                       recorder_start=lambda d: (events.append(('recorder_start', d)), recorder_start)[1],
                       recorder_stop=lambda: (events.append(('recorder_stop',)), recorder_stop)[1],
                       publish_correction=lambda: events.append(('correction',)),
                       info=lambda text: events.append(('info', text)),
                       warn=lambda text: events.append(('warn', text)))
    learning = FakeLearning(events)
    return ThrowService(hooks, learning, learn, P_DEFAULT, TARGETS), learning


def args(target=None, **kw):
    return ThrowArgs(target=lambda: target, **kw)


def logged(events, kind):
    return [e[1] for e in events if e[0] == kind]


def test_a_throw_runs_and_answers_the_report():
    events = []
    svc, _ = make(events)
    be = FakeBackend(events)
    ans = svc.throw(be, args(flips=1, seed=3), SequenceOptions())
    assert ans.success and ans.phase == 'done' and ans.message.startswith('success: landed 12.0 mm')
    assert ans.report is not None and ans.report.outcome is be.outcome
    assert ans.bag_path == '' and ans.gripper_calibration is None and not ans.payload_identified
    assert logged(events, 'outcome') == [be.outcome]
    assert 'recorder_start' not in [e[0] for e in events]
    assert logged(events, 'info')[0] == 'throw requested: target default, flips 1, reset True, seed 3'
    assert logged(events, 'info')[-1].startswith('throw succeeded in ')


@pytest.mark.parametrize('target, kw, reason', [
    (np.array([0.1, 0.0, 0.0]), {}, 'target: '),
    (None, {'flips': 0}, 'flips'),
    (None, {'reset_scene': False, 'randomize_bottle': True}, 'randomize_bottle: set without reset_scene')])
def test_a_refused_request_answers_phase_request_and_never_calls_the_backend(target, kw, reason):
    events = []
    svc, _ = make(events)
    be = FakeBackend(events)
    ans = svc.throw(be, args(target, record_dir='/bags', **kw), SequenceOptions())
    assert not ans.success and ans.phase == 'request' and ans.report is None
    assert ans.message.startswith('throw refused: ') and reason in ans.message, ans.message
    assert be.calls == []
    assert logged(events, 'warn') == [ans.message]
    assert not [e for e in events if e[0] in ('recorder_start', 'phase', 'outcome')]


def test_a_target_that_does_not_convert_is_refused():
    events = []
    svc, _ = make(events)
    be = FakeBackend(events)

    def bad_target():
        raise ValueError("target.header.frame_id: empty but a target is set")
    ans = svc.throw(be, ThrowArgs(target=bad_target), SequenceOptions())
    assert (ans.success, ans.phase) == (False, 'request')
    assert ans.message == "throw refused: target.header.frame_id: empty but a target is set"
    assert be.calls == []


def test_a_record_dir_whose_recorder_does_not_start_is_refused():
    events = []
    svc, _ = make(events, recorder_start=(False, 'no recorder: /recorder/start is not available'))
    be = FakeBackend(events)
    ans = svc.throw(be, args(record_dir='/tmp/bags'), SequenceOptions())
    assert not ans.success and ans.phase == 'request' and ans.bag_path == ''
    assert ans.message == 'throw refused: record_dir: no recorder: /recorder/start is not available'
    assert be.calls == [] and ('recorder_start', '/tmp/bags') in events
    assert logged(events, 'warn') == [ans.message]


def test_a_recorded_throw_publishes_its_outcome_before_the_recorder_stops():
    events = []
    svc, _ = make(events)
    be = FakeBackend(events)
    ans = svc.throw(be, args(record_dir='/tmp/bags'), SequenceOptions())
    assert ans.success and ans.bag_path == '/bags/throw_0'
    kinds = [e[0] for e in events]
    assert kinds.count('outcome') == 1                      # once, not again after the bag closed
    assert kinds.index('recorder_start') < kinds.index('backend')
    assert kinds.index('outcome') < kinds.index('recorder_stop')
    assert 'throw recorded: /bags/throw_0' in logged(events, 'info')


def test_a_recorder_that_does_not_stop_is_warned_about():
    events = []
    svc, _ = make(events, recorder_stop=(False, 'not recording'))
    ans = svc.throw(FakeBackend(events), args(record_dir='/tmp/bags'), SequenceOptions())
    assert ans.success
    assert 'recorder/stop: not recording' in logged(events, 'warn')


def test_a_recorded_throw_whose_backend_raises_still_stops_the_recorder():
    events = []
    svc, _ = make(events)
    be = FakeBackend(events)
    be.move_to_observe = lambda: (_ for _ in ()).throw(RuntimeError('sim gone'))
    with pytest.raises(RuntimeError, match='sim gone'):
        svc.throw(be, args(record_dir='/tmp/bags'), SequenceOptions())
    assert events[-1] == ('info', 'throw recorded: /bags/throw_0') and not logged(events, 'outcome')


@pytest.mark.parametrize('learn', [False, True])
def test_learning_runs_only_when_enabled(learn):
    events = []
    svc, learning = make(events, learn=learn)
    be = FakeBackend(events)
    target = np.array([2.2, 0.1, 0.0])
    svc.throw(be, args(target), SequenceOptions())
    svc.throw(be, args(None), SequenceOptions())
    if learn:
        assert [c[1] for c in learning.calls] == [target, P_DEFAULT]   # no target: the scenario's
        assert learning.calls[0][0] is be
        assert logged(events, 'info').count('learning: saw it') == 2 and events.count(('correction',)) == 2
    else:
        assert learning.calls == [] and ('correction',) not in events


def test_configure_sets_the_backend_up():
    events = []
    svc, learning = make(events, learn=True)
    be = FakeBackend(events)
    svc.configure(be, identify_payload=False, plan_water=True, calibrate_gripper=True)
    assert be.correction == 'correction' and be.capture_impact
    assert (be.identify, be.plan_water, be.calibrate_gripper) == (False, False, True)   # water only identified
    svc, _ = make(events, learn=False)
    be = FakeBackend(events)
    svc.configure(be, True, True, False)
    assert not hasattr(be, 'correction') and not hasattr(be, 'capture_impact')
    assert (be.identify, be.plan_water, be.calibrate_gripper) == (True, True, False)


def test_the_gripper_calibration_and_the_payload_estimate_are_answered():
    events = []
    svc, _ = make(events)
    be = FakeBackend(events)
    be.gripper_calibration = SimpleNamespace(ok=False, message='no response measured; nominal lead kept')
    be.payload_estimate = SimpleNamespace(mass_kg=0.61, com_z_B_m=0.085, describe=lambda: 'mass 0.6100 kg')
    be.plan_water = True
    ans = svc.throw(be, args(), SequenceOptions())
    assert ans.gripper_calibration == 'no response measured; nominal lead kept'
    assert (ans.payload_identified, ans.payload_mass_kg, ans.payload_com_z_m) == (True, 0.61, 0.085)
    assert 'gripper calibration: no response measured; nominal lead kept' in logged(events, 'warn')
    assert ('payload identified from the joint torques: mass 0.6100 kg; the throw was planned with it and '
            'its water sliding') in logged(events, 'info')
    be.gripper_calibration = SimpleNamespace(ok=True, message='dead time 2.0 ms')
    svc.throw(be, args(), SequenceOptions())
    assert 'gripper calibration: dead time 2.0 ms' in logged(events, 'info')
    be.fill_estimate = SimpleNamespace(fill=0.412, describe=lambda: 'fill 0.412 (+-0.010) from the water shift')
    ans = svc.throw(be, args(), SequenceOptions())
    assert ans.payload_fill_fraction == 0.412
    assert any(t.endswith('its water sliding (fill 0.412 (+-0.010) from the water shift)')
               for t in logged(events, 'info'))


def test_configure_sets_the_fill_identification_with_the_water_only():
    events = []
    svc, _ = make(events)
    be = FakeBackend(events)
    svc.configure(be, True, True, False, 'water')
    assert (be.identify, be.plan_water, be.identify_fill) == (True, True, 'water')
    svc.configure(be, True, False, False, 'water')       # no water planned: the mass is enough
    assert (be.plan_water, be.identify_fill) == (False, 'mass')


def test_a_failed_throw_is_warned_and_answered_with_its_phase():
    events = []
    svc, _ = make(events)
    be = FakeBackend(events, outcome=Outcome(success=False, failure_reason='fell_over'))
    ans = svc.throw(be, args(), SequenceOptions())
    assert (ans.success, ans.phase) == (False, 'landing')
    assert ans.message == 'landing failed: throw failed: fell_over'
    assert logged(events, 'outcome') == [be.outcome]
    assert logged(events, 'warn')[-1].startswith('throw failed in ')


def test_serve_answers_busy_while_a_throw_runs_and_releases_the_scene():
    events = []
    svc, _ = make(events)
    inner = []

    def make_backend():
        be = FakeBackend(events)
        inner.append(svc.serve(lambda: pytest.fail('a busy /throw made a backend'), args(), SequenceOptions()))
        inner.append(svc.reset_learning())
        return be
    ans = svc.serve(make_backend, args(), SequenceOptions())
    assert ans.success
    busy = inner[0]
    assert (busy.success, busy.phase) == (False, 'busy')
    assert busy.message.startswith('busy: throw 1 is running (phase idle, started ')
    assert busy.message.endswith('s ago); one throw at a time, call again when /executive/phase is idle')
    assert f'/throw refused: {busy.message}' in logged(events, 'warn')
    assert inner[1] == (False, 'busy: a throw is running; reset the learning when it has ended')
    assert events[-1] == ('phase', 'idle')
    assert svc.serve(lambda: FakeBackend(events), args(), SequenceOptions()).success     # the gate was let go
    assert svc.gate.count == 2


def test_serve_releases_the_scene_and_the_gate_when_the_throw_raises():
    events = []
    svc, _ = make(events)
    be = FakeBackend(events)
    be.reset = lambda request: (_ for _ in ()).throw(RuntimeError('boom'))
    with pytest.raises(RuntimeError):
        svc.serve(lambda: be, args(), SequenceOptions())
    assert be.released == 1 and events[-1] == ('phase', 'idle')
    assert svc.reset_learning() == (True, 'throw correction reset to zero')
    assert ('correction',) in events and logged(events, 'info')[-1] == 'throw correction reset to zero'


def test_the_gate_counts_and_times_throws():
    t = [10.0]
    gate = ThrowGate(clock=lambda: t[0])
    assert gate.try_throw() and not gate.try_throw() and not gate.try_hold()
    gate.phase = 'swing'
    t[0] = 12.34
    assert gate.busy_message().startswith('busy: throw 1 is running (phase swing, started 2.3 s ago)')
    gate.release()
    assert gate.try_hold() and gate.count == 1
    gate.release()


def test_calibrations_that_succeed_and_fail_are_both_logged_by_an_rclpy_logger():
    """rclpy raises when one call site logs with two severities: an ok calibration
    and a failed one on later throws of the same node must both be reported."""
    from rclpy.logging import get_logger
    log = get_logger('test_throw_service')
    events = []
    svc, _ = make(events)
    svc.hooks.info, svc.hooks.warn = log.info, log.warn
    be = FakeBackend(events)
    for ok in (True, False, True):
        be.gripper_calibration = SimpleNamespace(ok=ok, message=f'ok {ok}')
        assert svc.throw(be, args(), SequenceOptions()).gripper_calibration == f'ok {ok}'
