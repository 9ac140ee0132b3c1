"""The dependency watch and the ROS backend's use of it (fake clients whose
requests are never answered, as when the node behind them was killed): the
waiting step fails as soon as the node is lost beyond the grace, naming the
node and the phase; a loss within the grace is tolerated; a simulator that
came back during the throw fails the throw (its scene is gone); a node never
seen is not monitored (the time-outs apply)."""
import threading
import time

import numpy as np
import pytest

from bottleflip_core.scenario import load_scenario
from bottleflip_executive.dependency_watch import DependencyWatch
from bottleflip_executive.ros_backend import RosBackend, RosInputs
from bottleflip_executive.throw_sequence import PhaseFailed, ThrowRequest
from bottleflip_interfaces.srv import ExecuteTrajectory, PlanGrasp, PlanThrow, ResetScene

SC = load_scenario()


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_states_grace_and_losses():
    clk = Clock()
    w = DependencyWatch(grace_s=1.5, clock=clk)
    assert w.dead_for('planner') is None and w.wait_alive('planner', 0.0)   # never seen: not monitored
    assert w.on_liveliness('planner', 1) == 'up' and w.on_liveliness('planner', 1) is None
    assert w.status('planner').alive and w.losses('planner') == 0
    assert w.on_liveliness('planner', 0) == 'lost'
    clk.t += 1.4
    assert w.dead_for('planner') is None and w.died_message('planner', 'plan_throw') is None
    assert not w.wait_alive('planner', 0.0)
    clk.t += 0.2
    assert w.dead_for('planner') == pytest.approx(1.6)
    msg = w.died_message('planner', 'plan_throw', 'no answer from /plan_throw')
    assert msg.startswith('planner node died during plan_throw: no liveliness on /planner/alive for 2.6 s')
    assert w.deaths('planner') == 1
    assert w.on_liveliness('planner', 1) == 'back'            # restarted
    assert w.dead_for('planner') is None and w.losses('planner') == 1 and w.deaths('planner') == 1


class PendingClient:
    """A client whose requests are never answered; counts what it was asked."""

    def __init__(self, srv_type):
        self.srv_type, self.srv_name = srv_type, f'/fake/{srv_type.__name__}'
        self.sent, self.removed = 0, 0

    def wait_for_service(self, timeout_sec):
        return True

    def call_async(self, req):
        self.sent += 1
        return _Never()

    def remove_pending_request(self, fut):
        self.removed += 1


class _Never:
    def add_done_callback(self, cb):
        pass


def _backend(watch, timeout=20.0, inputs=None):
    clients = {'reset': PendingClient(ResetScene), 'execute': PendingClient(ExecuteTrajectory),
               'plan_grasp': PendingClient(PlanGrasp), 'plan_throw': PendingClient(PlanThrow)}
    t = {'reset': timeout, 'perceive': timeout, 'plan': timeout, 'grasp': timeout, 'swing': timeout}
    return RosBackend(SC, clients, inputs or RosInputs(), t, watch=watch), clients


def _lose_after(watch, name, delay_s):
    threading.Timer(delay_s, watch.on_liveliness, (name, 0)).start()


def test_a_dead_planner_fails_the_waiting_phase_at_once():
    w = DependencyWatch(grace_s=0.3)
    for n in ('sim', 'perception', 'planner'):
        w.on_liveliness(n, 1)
    be, cli = _backend(w)
    _lose_after(w, 'planner', 0.2)
    t0 = time.monotonic()
    with pytest.raises(PhaseFailed) as e:
        be.plan_throw(None, 1, SC.home_q, None)
    dt = time.monotonic() - t0
    assert 0.45 <= dt < 1.5, dt                           # loss at 0.2 s + grace 0.3 s, far from the 20 s time-out
    assert e.value.phase == 'plan_throw'
    assert str(e.value).startswith('planner node died during plan_throw'), str(e.value)
    assert cli['plan_throw'].removed == 1


CAP = type('Cap', (), {'p_W_cap': np.array([0.55, 0, 0.19]), 'axis_W': np.array([0, 0, 1.0])})
GRASP = type('G', (), {'resp': PlanGrasp.Response()})


def test_a_dead_sim_fails_any_phase_and_a_restarted_one_too():
    w = DependencyWatch(grace_s=0.3)
    for n in ('sim', 'perception', 'planner'):
        w.on_liveliness(n, 1)
    be, cli = _backend(w)
    _lose_after(w, 'sim', 0.1)
    with pytest.raises(PhaseFailed, match='sim node died during grasp'):
        be.execute_grasp(GRASP)
    be2, _ = _backend(w)                      # a sim dead while the throw waits on the planner
    with pytest.raises(PhaseFailed, match='sim node died during plan_grasp'):
        be2.plan_grasp(CAP, SC.home_q)
    w.on_liveliness('sim', 1)                 # back, but with a new scene
    with pytest.raises(PhaseFailed, match='sim node restarted during the throw'):
        be.plan_grasp(CAP, SC.home_q)
    assert cli['plan_grasp'].sent == 0


def test_a_liveliness_flap_of_the_sim_is_no_restart():
    w = DependencyWatch(grace_s=0.5)
    for n in ('sim', 'perception', 'planner'):
        w.on_liveliness(n, 1)
    be, cli = _backend(w, timeout=0.6)
    _lose_after(w, 'sim', 0.1)
    threading.Timer(0.3, w.on_liveliness, ('sim', 1)).start()
    with pytest.raises(PhaseFailed, match='no answer from /fake/ExecuteTrajectory within 1 s'):
        be.execute_grasp(GRASP)               # the 0.2 s lapse is tolerated, the time-out applies
    assert w.losses('sim') == 1 and w.deaths('sim') == 0
    with pytest.raises(PhaseFailed, match='no answer from /fake/PlanGrasp'):
        be.plan_grasp(CAP, SC.home_q)         # and it does not count as a restart


def test_a_short_loss_is_tolerated_and_a_never_seen_node_is_not_watched():
    w = DependencyWatch(grace_s=0.5)
    w.on_liveliness('planner', 1)
    be, _ = _backend(w, timeout=1.0)
    _lose_after(w, 'planner', 0.1)
    threading.Timer(0.3, w.on_liveliness, ('planner', 1)).start()
    with pytest.raises(PhaseFailed, match='no answer from /fake/PlanThrow within 1 s'):
        be.plan_throw(None, 1, SC.home_q, None)
    w2 = DependencyWatch(grace_s=0.1)          # the simulator was never seen alive
    be2, _ = _backend(w2, timeout=1.0)
    with pytest.raises(PhaseFailed, match='no answer from /fake/ResetScene within 1 s'):
        be2.reset(ThrowRequest())


def test_a_fast_restart_is_a_death_and_fails_the_request_in_flight():
    w = DependencyWatch(grace_s=1.0)
    for n in ('sim', 'perception', 'planner'):
        w.on_liveliness(n, 1)
    be, _ = _backend(w, timeout=5.0)
    threading.Timer(0.1, w.on_liveliness, ('sim', 0, 1)).start()
    threading.Timer(0.3, w.on_liveliness, ('sim', 1, 1)).start()    # a new writer, the old one lapsed
    t0 = time.monotonic()
    with pytest.raises(PhaseFailed, match='sim node died during grasp and was restarted'):
        be.execute_grasp(GRASP)
    assert time.monotonic() - t0 < 1.0 and w.deaths('sim') == 1 and w.restarts('sim') == 1


def test_one_event_for_a_lapse_and_a_new_writer_is_a_restart():
    w = DependencyWatch(grace_s=1.0)
    w.on_liveliness('perception', 1)
    assert w.on_liveliness('perception', 1, 1, 1) == 'restarted'
    assert w.restarts('perception') == 1 and w.losses('perception') == 1


def test_a_flap_of_a_restarted_node_is_no_death():
    """After a restart the old writer stays known as not alive (not_alive_count
    1); a short lapse of the new writer then returns with not_alive_count 1 but
    not_alive_count_change -1 (the lapsed writer itself is back): no death."""
    w = DependencyWatch(grace_s=1.0)
    w.on_liveliness('sim', 1)
    assert w.on_liveliness('sim', 0, 1, 1) == 'lost'          # killed: its writer lapses
    assert w.on_liveliness('sim', 1, 1, 0) == 'back'          # the restarted process: a new writer
    assert w.deaths('sim') == 1
    assert w.on_liveliness('sim', 0, 2, 1) == 'lost'          # the new writer lapses for a moment ...
    assert w.on_liveliness('sim', 1, 1, -1) == 'back'         # ... and is back itself
    assert w.deaths('sim') == 1 and w.losses('sim') == 2


def _fresh_detection(inputs):
    """An OK detection stamped after the arm's stop (sets inputs.observe_since)."""
    from bottleflip_interfaces.msg import CapDetection
    d = CapDetection(status=CapDetection.OK)
    d.header.stamp.sec = 10
    d.cap.covariance = [0.0] * 36
    d.axis.z = 1.0
    inputs.observe_since = 5.0
    return d


def _detection_after(be, delay_s):
    """A fresh OK detection (stamped after the arm's stop) arriving after delay_s."""
    threading.Timer(delay_s, be.inputs.on_detection, (_fresh_detection(be.inputs),)).start()


def test_a_detection_from_a_restarted_perception_is_not_taken():
    """CI: perception killed in reset was back 0.3 s later; its new process sent a
    detection before its alive topic was up, within the grace of the old one's
    loss, and the throw went on. Now the detection waits for the verdict: the
    new writer's return is a death, and perceive fails naming perception."""
    w = DependencyWatch(grace_s=1.0)
    for n in ('sim', 'perception', 'planner'):
        w.on_liveliness(n, 1)
    be, _ = _backend(w, timeout=5.0)
    w.on_liveliness('perception', 0, 1, 1)                                # killed: lapsed
    _detection_after(be, 0.1)                                           # the new process's first detection
    threading.Timer(0.5, w.on_liveliness, ('perception', 1, 1, 0)).start()   # its alive topic: a new writer
    t0 = time.monotonic()
    with pytest.raises(PhaseFailed, match='perception node died during perceive') as e:
        be.perceive()
    assert 0.4 <= time.monotonic() - t0 < 1.5 and e.value.phase == 'perceive'


def test_a_detection_after_a_flap_of_perception_is_taken():
    w = DependencyWatch(grace_s=1.0)
    for n in ('sim', 'perception', 'planner'):
        w.on_liveliness(n, 1)
    be, _ = _backend(w, timeout=5.0)
    w.on_liveliness('perception', 0, 1, 1)                                # a lapse ...
    _detection_after(be, 0.1)
    threading.Timer(0.4, w.on_liveliness, ('perception', 1, 0, -1)).start()  # ... of the same writer
    cap = be.perceive()
    assert cap.ok, cap.message
    assert w.deaths('perception') == 0


def test_a_detection_from_a_new_publisher_before_any_lapse_fails_perceive():
    """CI (session 7): perception killed in reset was restarted and its new
    process published a detection before the old one's liveliness had lapsed
    (nothing seen by the watch yet). The detection's publication sequence number
    starting again names the new process: perceive fails, naming perception."""
    from bottleflip_interfaces.msg import CapDetection
    w = DependencyWatch(grace_s=1.0)
    for n in ('sim', 'perception', 'planner'):
        w.on_liveliness(n, 1)
    inputs = RosInputs()
    inputs.on_detection(CapDetection(status=CapDetection.OK), {'publication_sequence_number': 120})  # before
    be, _ = _backend(w, timeout=5.0, inputs=inputs)                  # the throw starts
    d = _fresh_detection(inputs)
    threading.Timer(0.1, inputs.on_detection, (d, {'publication_sequence_number': 1})).start()
    with pytest.raises(PhaseFailed, match='perception node died during the throw and was restarted') as e:
        be.perceive()
    assert e.value.phase == 'perceive'
    # the same publisher going on (sequence numbers rising) is no restart
    n = inputs.detection_writers
    inputs.on_detection(d, {'publication_sequence_number': 2})
    inputs.on_detection(d, {'publication_sequence_number': 3})
    inputs.on_detection(d, None)                                      # no info (a unit caller): ignored
    assert inputs.detection_writers == n


def test_a_perception_restarted_before_the_throw_may_send_its_first_detection_in_it():
    """test_end_to_end's restart between throws: perception stopped (its liveliness
    lost) after its last detection and started again before the throw; the new
    process's first detection reaches the executive only during the throw. That
    one new publisher is expected: perceive takes it. A second is a death."""
    from bottleflip_interfaces.msg import CapDetection
    w = DependencyWatch(grace_s=1.0)
    for n in ('sim', 'perception', 'planner'):
        w.on_liveliness(n, 1)
    inputs = RosInputs()
    inputs.losses_fn = lambda: w.losses('perception')
    inputs.on_detection(CapDetection(status=CapDetection.OK), {'publication_sequence_number': 300})
    w.on_liveliness('perception', 0, 1, 1)            # stopped
    w.on_liveliness('perception', 1, 1, 0)            # the new process is alive
    be, _ = _backend(w, timeout=5.0, inputs=inputs)   # the throw starts
    d = _fresh_detection(inputs)
    threading.Timer(0.1, inputs.on_detection, (d, {'publication_sequence_number': 1})).start()
    assert be.perceive().ok
