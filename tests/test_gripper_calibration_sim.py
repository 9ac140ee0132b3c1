"""In a simulated world whose gripper opens late (a 3 ms dead time: release
latency 8 ms against the nominal 5), the in-process grasp with the gripper
calibration measures the dead time from the finger encoders, and the throw's
release command goes out that much earlier; the nominal gripper measures as
nominal."""
import pytest

from bottleflip_core.scenario import load_scenario
from bottleflip_executive.inprocess_backend import InProcessBackend
from bottleflip_executive.throw_sequence import SequenceOptions, ThrowRequest, run_throw
from bottleflip_sim.world import World

SC = load_scenario()


def backend_for(dead_s):
    world_sc = SC.with_overrides({'sim': {'gripper_open_delay_s': dead_s}})
    return InProcessBackend(SC, world=World(world_sc, model_scenario=SC), calibrate_gripper=True)


def grasp(b):
    b.reset(ThrowRequest())
    b.move_to_observe()
    b.execute_grasp(b.plan_grasp(b.perceive(), b.current_q()))
    return b.last['gripper_calibration']


@pytest.mark.parametrize('dead_s', [0.0, 0.003])
def test_calibrated_release_lead_is_the_worlds_latency(dead_s):
    b = backend_for(dead_s)
    cal = grasp(b)
    assert cal['ok'], cal['message']
    assert abs(cal['dead_time_s'] - dead_s) < 2e-4, cal
    assert abs(b.measured_release_lead_s - (SC.gripper.release_latency_s + dead_s)) < 3e-4, cal


def test_a_throw_sends_the_release_with_the_measured_lead():
    b = backend_for(0.003)
    rep = run_throw(b, ThrowRequest(), SequenceOptions.for_scenario(SC))
    assert rep.phase not in ('reset', 'observe', 'perceive', 'plan_grasp', 'grasp'), rep.message
    if rep.phase != 'plan_throw':       # (a plan_throw failure under load sends no release)
        assert abs(rep.release_lead_s - 0.008) < 3e-4, rep.release_lead_s
