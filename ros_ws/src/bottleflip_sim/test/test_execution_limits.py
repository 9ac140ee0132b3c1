"""Limits and the stop request of the simulator's execution (execution.py):
over-long, over-dense trajectories and too many or late gripper events are
refused before anything moves, naming the limit; a StopRequest set from
another thread ends a running execute within a few physics steps."""
import threading
import time

import numpy as np
import pytest

from bottleflip_core import request_limits as lim
from bottleflip_core.scenario import ARM_JOINT_NAMES, load_scenario
from bottleflip_core.trajectory import GripperEvent, JointTrajectoryData, TrajectoryError
from bottleflip_sim.execution import StopRequest, check_gripper_events, check_trajectory
from bottleflip_sim.world import World


def _hold(q, duration_s, n=20):
    t = np.linspace(0.0, duration_s, n)
    return JointTrajectoryData(list(ARM_JOINT_NAMES), t, np.tile(q, (n, 1)), np.zeros((n, 7)))


@pytest.fixture(scope='module')
def world():
    w = World(load_scenario(), rate=0.0)
    yield w
    w.close()


def _check(w, tr):
    return check_trajectory(tr, w.arm_state()[0], w.q_lower, w.q_upper, w.sc.velocity_limits, w.dt)


def test_trajectory_duration_and_points_limits(world):
    q = world.arm_state()[0]
    with pytest.raises(TrajectoryError, match=r'^trajectory: 3600.0 s long, limit 30.0 s$'):
        _check(world, _hold(q, 3600.0))
    n = lim.MAX_TRAJECTORY_POINTS
    with pytest.raises(TrajectoryError, match=rf'^trajectory: {n + 1} points, limit {n}$'):
        _check(world, _hold(q, 20.0, n + 1))
    assert _check(world, _hold(q, lim.MAX_TRAJECTORY_DURATION_S)).duration == lim.MAX_TRAJECTORY_DURATION_S
    # and World.execute answers (not raises) with the same reason, having moved nothing
    t0 = world.t
    res = world.execute(_hold(q, 3600.0))
    assert not res.success and res.message == 'trajectory: 3600.0 s long, limit 30.0 s'
    assert world.t == t0


def test_gripper_event_count_and_time_limits():
    many = [GripperEvent(0.01 * i, 'open') for i in range(lim.MAX_GRIPPER_EVENTS + 1)]
    with pytest.raises(TrajectoryError, match=rf'^gripper_events: {lim.MAX_GRIPPER_EVENTS + 1} events, limit '
                                              rf"{lim.MAX_GRIPPER_EVENTS}$"):
        check_gripper_events(many, 0.1, 80.0, 1.0)
    with pytest.raises(TrajectoryError, match=r"gripper event 1: time_from_start 1000000.0 s is after the "
                                              r"trajectory's last point \(2.0 s\)"):
        check_gripper_events([GripperEvent(0.0, 'open'), GripperEvent(1e6, 'close')], 0.1, 80.0, 2.0)
    assert len(check_gripper_events([GripperEvent(2.0, 'close')], 0.1, 80.0, 2.0)) == 1


def test_stop_request_ends_a_running_execute(world):
    """A 20 s hold (20 000 steps, ~10 s of wall time or more) stopped after 0.3 s
    wall ends within 0.5 s of the request, success False with the reason."""
    q = world.arm_state()[0]
    stop = StopRequest()
    world.stop_request = stop
    timer = threading.Timer(0.3, stop.set, args=('test stop',))
    t0 = time.monotonic()
    timer.start()
    try:
        res = world.execute(_hold(q, 20.0))
    finally:
        timer.cancel()
        stop.clear()
    wall = time.monotonic() - t0
    assert not res.success and res.message.startswith('stopped at t=') and res.message.endswith('test stop')
    assert wall < 0.3 + 0.5, wall
    assert res.duration < 20.0
    # a set request refuses the next execute at once; cleared, it runs
    stop.set('shutting down')
    res = world.execute(_hold(q, 0.2))
    assert not res.success and 'stopped at t=0.000 s' in res.message
    stop.clear()
    assert world.execute(_hold(world.arm_state()[0], 0.2)).success
