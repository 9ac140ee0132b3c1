"""The sim node's core without ROS (sim_server.py): stream scheduling on sim
time, the physics thread's job queue (results, errors, idle stepping, rates,
shutdown) and the server around a real World."""
import time
from types import SimpleNamespace

import numpy as np
import pytest

from bottleflip_core.scenario import ARM_JOINT_NAMES, load_scenario
from bottleflip_core.trajectory import JointTrajectoryData
from bottleflip_sim.sim_server import (STREAMS, PhysicsThread, SimServer, StreamSchedule, execution_horizon_s,
                                       execution_summary, node_rates, period_s, reset_message, reset_summary,
                                       stream_periods)
from bottleflip_sim.world import WorldError


def test_stream_periods_use_the_scenario_for_negative_rates():
    sim = load_scenario().sim
    p = stream_periods(sim, 250.0, -1.0, -1.0)
    assert list(p) == list(STREAMS)
    assert p['clock'] == pytest.approx(1 / 250.0)
    assert p['joint_states'] == pytest.approx(1 / sim.joint_state_rate_hz)
    assert p['camera'] == pytest.approx(1 / sim.camera_rate_hz)
    assert p['bottle_pose'] == pytest.approx(1 / sim.bottle_pose_rate_hz)
    p = stream_periods(sim, 0.0, 20.0, 0.0)
    assert p['clock'] == 0.0 and p['camera'] == 0.0 and p['joint_states'] == pytest.approx(0.05)
    assert period_s(-3.0) == 0.0


def test_schedule_fires_each_stream_at_its_rate_on_sim_time():
    sched = StreamSchedule({'clock': 0.004, 'camera': 0.2, 'off': 0.0})
    dt, fired = 0.001, {'clock': 0, 'camera': 0, 'off': 0}
    order = []
    for k in range(1, 1001):            # 1 s of 1 kHz steps
        due = sched.due(k * dt)
        order += [due] if len(due) > 1 else []
        for name in due:
            fired[name] += 1
    assert fired['clock'] == 250 and fired['camera'] == 5 and fired['off'] == 0
    assert all(d == ['clock', 'camera'] for d in order)   # the order of the periods
    # A pause (e.g. a reset) is not caught up: one message, then the rate again.
    assert sched.due(5.0) == ['clock', 'camera'] and sched.due(5.001) == []


class FakeWorld:
    """Counts steps and records the rate it is set to (no PyBullet)."""

    def __init__(self, fail_step_after=None):
        self.steps, self.rates, self.fail_after = 0, [], fail_step_after

    def step(self):
        self.steps += 1
        if self.fail_after is not None and self.steps > self.fail_after:
            raise RuntimeError('publisher context gone')
        time.sleep(0.0005)

    def set_rate(self, r):
        self.rates.append(r)


def test_physics_thread_runs_jobs_in_order_and_steps_while_idle():
    w = FakeWorld()
    job_errors = []
    th = PhysicsThread(w, 0.0, on_job_error=job_errors.append)
    with pytest.raises(RuntimeError, match='not running'):
        th.run(lambda: 1)
    th.start()
    try:
        time.sleep(0.05)
        assert w.steps > 5                                       # idle: keeps stepping
        seen = []
        results = [th.run(lambda i=i: seen.append(i) or i * i) for i in range(5)]
        assert results == [0, 1, 4, 9, 16] and seen == [0, 1, 2, 3, 4]
        # Rates: idle at real time (rate 0 -> 1), jobs at the configured rate.
        assert w.rates[0] == 1.0 and 0.0 in w.rates[1:]
        with pytest.raises(WorldError, match='target_pose'):     # expected: passed on, not reported
            th.run(lambda: (_ for _ in ()).throw(WorldError('target_pose: too near')))
        assert job_errors == []
        with pytest.raises(ZeroDivisionError):                   # unexpected: passed on and reported
            th.run(lambda: 1 / 0)
        assert len(job_errors) == 1 and 'ZeroDivisionError' in job_errors[0]
        assert th.run(lambda: 'still serving') == 'still serving'
    finally:
        th.stop()
    assert not th.running and not th._thread.is_alive()
    n = w.steps
    time.sleep(0.02)
    assert w.steps == n                                          # stopped: no more steps
    with pytest.raises(RuntimeError):
        th.run(lambda: 1)


def test_physics_thread_stops_on_a_failing_idle_step():
    step_errors = []
    th = PhysicsThread(FakeWorld(fail_step_after=3), 2.0, on_step_error=step_errors.append)
    th.start()
    th._thread.join(timeout=2.0)
    assert not th.running and len(step_errors) == 1 and 'context gone' in str(step_errors[0])
    # After stop() a failing step (Ctrl-C tearing down publishers) is not reported.
    quiet = []
    w = FakeWorld()
    th = PhysicsThread(w, 2.0, on_step_error=quiet.append)
    th.start()
    time.sleep(0.01)
    w.fail_after = 0
    th.stop()
    assert quiet == []


def _small_motion(srv, duration_s: float) -> JointTrajectoryData:
    """From the arm's configuration now, 0.05 rad further on every joint in duration_s."""
    q0, _ = srv.world.arm_state()
    return JointTrajectoryData(ARM_JOINT_NAMES, [0.0, duration_s], np.vstack([q0, q0 + 0.05]), np.zeros((2, 7)),
                               np.zeros((2, 7)))


def test_server_streams_executes_and_resets_a_world():
    sc = load_scenario()
    got = []
    periods = stream_periods(sc.sim, 250.0, 100.0, 0.0)
    srv = SimServer(sc, periods, lambda stream, world: got.append((stream, world.t)), rate=0.0, seed=0)
    try:
        tr = _small_motion(srv, 0.5)
        t0 = srv.t
        res = srv.execute(tr, [], False)
        assert res.success and abs(res.duration - 0.5) < 0.1
        during = [(s, t) for s, t in got if t0 < t <= t0 + 0.5]
        clock = [t for s, t in during if s == 'clock']
        js = [t for s, t in during if s == 'joint_states']
        assert abs(len(clock) - 125) <= 2 and abs(len(js) - 50) <= 2   # 250 Hz, 100 Hz of sim time
        assert not any(s == 'camera' for s, _ in got)                   # rate 0: off
        # Reset: no target means the scenario's, not the last one.
        info = srv.reset(None, True, [1.7, 0.2, 0.0], seed=4)
        assert np.allclose(info['target_xyz'], [1.7, 0.2, 0.0]) and srv.seed == 4
        info = srv.reset(None, False, None, seed=5)
        assert np.allclose(info['target_xyz'], sc.p_W_target)
        with pytest.raises(WorldError, match='target_pose'):
            srv.reset(None, False, [0.3, 0.0, 0.0])
    finally:
        srv.shutdown()
    assert not srv.physics.running and srv.world.client is None


@pytest.mark.parametrize('during_motion', [True, False])
def test_the_wrist_camera_pauses_during_motions_only_when_asked(during_motion):
    """camera_during_motion=False: no wrist-camera frame is due while a
    trajectory runs (the default), the stream goes on before and after it;
    True: frames at its rate throughout. The publish callback records
    only (no rendering here)."""
    sc = load_scenario()
    got = []
    srv = SimServer(sc, stream_periods(sc.sim, 0.0, 0.0, 20.0), lambda stream, world: got.append((stream, world.t)),
                    rate=0.0, seed=0, camera_during_motion=during_motion)
    try:
        tr = _small_motion(srv, 1.0)
        t0 = srv.t
        res = srv.execute(tr, [], False)
        t1 = srv.t
        deadline = time.monotonic() + 10.0
        while srv.t < t1 + 0.5 and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        srv.shutdown()
    assert res.success
    cam = [t for s, t in got if s == 'camera']
    during = [t for t in cam if t0 + 0.06 < t < t1 - 0.06]
    after = [t for t in cam if t > t1 + 1e-6]
    if during_motion:
        assert len(during) >= 15, during            # 20 Hz of sim time over the ~1 s motion
    else:
        assert during == [], during
    assert after, 'the stream did not resume after the motion'


def test_node_rates_use_the_scenario_for_negative_rates():
    sc = load_scenario()
    rate, periods = node_rates(sc, -1.0, 50.0, -1.0, -1.0, -1.0)
    assert rate == sc.sim.rate
    assert periods == stream_periods(sc.sim, 50.0, -1.0, -1.0, sc.scene_camera.rate_hz)
    rate, periods = node_rates(sc, 0.0, 25.0, 100.0, 0.0, 2.0)
    assert rate == 0.0
    assert periods == {'clock': 0.04, 'joint_states': 0.01, 'bottle_pose': period_s(sc.sim.bottle_pose_rate_hz),
                       'camera': 0.0, 'scene_camera': 0.5}


def test_execution_horizon_and_log_lines():
    sim = SimpleNamespace(max_flight_time_s=1.5, max_settle_time_s=2.0)
    assert execution_horizon_s(sim, SimpleNamespace(t=np.array([0.0, 0.5, 1.25]))) == 4.75
    motion = SimpleNamespace(outcome=None, duration=1.234, max_tracking_error=0.00123)
    assert execution_summary(motion, 7) == 'motion done in 1.23 s sim, max tracking error 1.23 mrad'
    throw = SimpleNamespace(outcome=SimpleNamespace(summary=lambda: 'SUCCESS flip=360.0deg'), slip_translation=0.0012,
                            max_tracking_error=0.0456)
    assert execution_summary(throw) == 'throw: SUCCESS flip=360.0deg slip=1.20mm track=45.6mrad'
    assert execution_summary(throw, 12) == 'throw: SUCCESS flip=360.0deg slip=1.20mm track=45.6mrad world 12'
    X_WB = np.eye(4)
    X_WB[:3, 3] = [0.55, -0.0123, 0.1]
    info = {'X_WB': X_WB, 'target_xyz': np.array([2.01234, 0.1, 0.0]), 'seed': 9, 'aborted': None}
    assert reset_summary(info) == 'reset: bottle at (0.550, -0.012) m, target at [2.012, 0.1, 0.0], seed 9'
    assert reset_message(info) == 'scene reset'
    assert reset_message({**info, 'aborted': '/bottleflip_executive'}) == \
        "scene reset; aborted the throw of '/bottleflip_executive'"


def test_the_ready_message_names_rate_camera_seed_and_world():
    sc = load_scenario()
    srv = SimServer(sc, stream_periods(sc.sim, 0.0, 0.0, 5.0), lambda stream, world: None, rate=0.0, seed=3)
    try:
        water = sc.bottle.water
        assert srv.ready_message(3, -1) == (f'bottleflip_sim up: profile {sc.profile_name}, rate max, camera 5.0 Hz, '
                                            f'seed 3, world nominal, water {water.model} '
                                            f'(fill {water.fill_fraction:.2f})')
        assert ', world randomised 8, ' in srv.ready_message(3, 8)
    finally:
        srv.shutdown()
