"""Scene ownership without ROS (scene_owner.py): one owner at a time, others
refused naming it, the lease, release, abort (told to the former owner once),
and the server stopping the owner's running trajectory on an abort reset."""
import threading
import time

import numpy as np
import pytest

from bottleflip_core.scenario import ARM_JOINT_NAMES, load_scenario
from bottleflip_core.trajectory import JointTrajectoryData
from bottleflip_sim.scene_owner import JobAborted, SceneBusy, SceneOwnership
from bottleflip_sim.sim_server import SimServer, stream_periods

EXEC = '/sim/execute_trajectory'


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_owner_holds_the_scene_others_are_refused_naming_it():
    clk = Clock()
    own = SceneOwnership(lease_s=60.0, clock=clk)
    assert own.begin('', '/sim/reset', new_throw=True) is None      # free: anonymous served, owns nothing
    own.end('')
    assert own.owner == ''
    own.begin('/bottleflip_executive', '/sim/reset', new_throw=True)
    own.end('/bottleflip_executive')
    clk.t += 2.5
    for caller in ('', '/other'):
        with pytest.raises(SceneBusy, match=r"belongs to '/bottleflip_executive' .*claimed 2.5 s ago.*abort: true"):
            own.begin(caller, '/sim/reset', new_throw=True)
        with pytest.raises(SceneBusy, match='/sim/execute_trajectory refused'):
            own.begin(caller, EXEC)
    own.begin('/bottleflip_executive', EXEC)       # the owner itself goes on
    own.end('/bottleflip_executive')
    with pytest.raises(SceneBusy):
        own.release('/other')
    assert own.release('/bottleflip_executive') == 'scene released'
    assert own.begin('', EXEC) is None              # free again
    own.end('')


def test_lease_lapses_only_after_the_owner_is_silent():
    clk = Clock()
    own = SceneOwnership(lease_s=10.0, clock=clk)
    own.begin('/exec', '/sim/reset', new_throw=True)
    own.end('/exec')
    own.begin('/exec', EXEC)                        # a long execution: no lapse while it runs
    clk.t += 50.0
    with pytest.raises(SceneBusy):
        own.begin('', '/sim/reset')
    own.end('/exec')
    clk.t += 9.0
    with pytest.raises(SceneBusy):
        own.begin('', '/sim/reset')
    clk.t += 1.5                                    # 10.5 s silent: lapsed
    assert own.begin('', '/sim/reset') is None and own.owner == ''
    own.end('')
    # A restarted executive (same name) always takes its scene back.
    own.begin('/exec', '/sim/reset', new_throw=True)
    own.begin('/exec', '/sim/reset', new_throw=True)
    assert own.owner == '/exec'


def test_abort_takes_the_scene_and_the_former_owner_is_told_once():
    clk = Clock()
    own = SceneOwnership(lease_s=60.0, clock=clk)
    own.begin('/exec', '/sim/reset', new_throw=True)
    own.end('/exec')
    clk.t += 4.0
    assert own.begin('', '/sim/reset', new_throw=True, abort=True) == '/exec'
    own.end('')
    assert own.owner == ''
    assert 'aborted by /sim/reset (abort: true) from an anonymous caller 4.0 s into the throw' \
        in own.abort_reason('/exec')
    with pytest.raises(JobAborted, match='aborted by /sim/reset'):
        own.begin('/exec', EXEC)                    # the throw's next call names the reset
    own.begin('/exec', EXEC)                        # told once: a later call is served
    own.end('/exec')
    assert own.owner == '/exec'
    with pytest.raises(ValueError, match='scene_lease_s'):
        SceneOwnership(lease_s=0.0)


def _move(q0, T):
    return JointTrajectoryData(ARM_JOINT_NAMES, [0.0, T], np.vstack([q0, q0 + 0.05]), np.zeros((2, 7)),
                               np.zeros((2, 7)))


def test_server_refuses_others_and_an_abort_stops_the_running_trajectory():
    sc = load_scenario()
    srv = SimServer(sc, stream_periods(sc.sim, 0.0, 0.0, 0.0), lambda s, w: None, rate=1.0, seed=0)
    try:
        srv.reset(owner='/exec')
        with pytest.raises(SceneBusy, match="belongs to '/exec'"):
            srv.reset(owner='')
        q0, _ = srv.world.arm_state()
        box = {}

        def run():
            try:
                box['res'] = srv.execute(_move(q0, 6.0), [], False, owner='/exec')
            except Exception as e:   # noqa: BLE001 - the test looks at it
                box['exc'] = e
        th = threading.Thread(target=run)
        th.start()
        time.sleep(1.0)
        with pytest.raises(SceneBusy):
            srv.execute(_move(q0, 0.2), [], False, owner='')
        t0 = time.monotonic()
        info = srv.reset(owner='', abort=True)          # waits for the stopped trajectory, then resets
        th.join(10.0)
        assert time.monotonic() - t0 < 2.0              # stopped at once, not after the 6 s motion
        assert info['aborted'] == '/exec'
        assert isinstance(box.get('exc'), JobAborted) and 'aborted by /sim/reset' in str(box['exc'])
        assert np.allclose(srv.world.arm_state()[0], sc.home_q, atol=1e-3)
        res = srv.execute(_move(sc.home_q, 0.2), [], False)   # the world serves again
        assert res.success, res.message
    finally:
        srv.shutdown()
