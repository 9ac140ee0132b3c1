"""Ctrl-C (SIGINT) stops a node within STOP_BOUND_S, also in the middle of its
longest job: the simulator in a 29 s trajectory (its 1 kHz loop checks the
stop request), the planner in a /plan_throw solve (IPOPT cannot be
interrupted: the node serves on a daemon thread and exits without it).
bench/sigint_stop_times.py measures every node, idle and busy."""
from __future__ import annotations

import os
import signal
import subprocess
import time

import numpy as np

STOP_BOUND_S = 2.0


def _sigint_exit_time(proc, limit_s: float = 30.0) -> float:
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)
    proc.stopped = True
    try:
        proc.popen.wait(limit_s)
    except subprocess.TimeoutExpired:
        return float('inf')    # the fixture kills it
    return time.monotonic() - t0


def _call_async(ros, srv_type, name, req):
    cli = ros.node.create_client(srv_type, name)
    assert cli.wait_for_service(timeout_sec=60), f'{name} not available'
    return cli.call_async(req)


def test_sim_stops_within_bound_in_a_long_execute(ros):
    from bottleflip_core import msg_conversions as mc
    from bottleflip_core.scenario import ARM_JOINT_NAMES
    from bottleflip_core.trajectory import JointTrajectoryData
    from bottleflip_interfaces.srv import ExecuteTrajectory
    from sensor_msgs.msg import JointState
    sim = ros.start_node('bottleflip_sim', 'bottleflip_sim', {'rate': 1.0}, name='sim')
    ros.wait_for_service('/sim/execute_trajectory', timeout=120)
    q = mc.joint_state_to_q(ros.collect(JointState, '/joint_states', 1, timeout=60)[0])
    t = np.linspace(0.0, 29.0, 30)
    traj = JointTrajectoryData(list(ARM_JOINT_NAMES), t, np.tile(q, (len(t), 1)), np.zeros((len(t), 7)))
    fut = _call_async(ros, ExecuteTrajectory, '/sim/execute_trajectory',
                      ExecuteTrajectory.Request(trajectory=mc.traj_to_msg(traj)))
    ros.spin_for(2.0)
    assert not fut.done()                       # 29 s of sim time at real time: still running
    dt = _sigint_exit_time(sim)
    assert dt < STOP_BOUND_S, f'sim took {dt:.2f} s to stop:\n{sim.log()}'
    assert sim.popen.returncode == 0, f'exit code {sim.popen.returncode}:\n{sim.log()}'


def test_planner_stops_within_bound_in_a_solve(ros):
    from bottleflip_interfaces.srv import PlanThrow
    planner = ros.start_node('bottleflip_planner', 'planner_node', {'warm_up': False}, name='planner')
    ros.wait_for_service('/plan_throw', timeout=120)
    req = PlanThrow.Request()
    req.target.header.frame_id = 'world'
    req.target.pose.position.x, req.target.pose.orientation.w = 2.0, 1.0
    fut = _call_async(ros, PlanThrow, '/plan_throw', req)   # cold: builds the NLPs, then solves (> 5 s)
    ros.spin_for(3.0)
    assert not fut.done()
    dt = _sigint_exit_time(planner)
    assert dt < STOP_BOUND_S, f'planner took {dt:.2f} s to stop:\n{planner.log()}'
    assert planner.popen.returncode == 0, f'exit code {planner.popen.returncode}:\n{planner.log()}'


def test_idle_planner_exits_with_code_zero(ros):
    """Stopped on purpose is exit code 0 (start_all.sh restarts a node that
    exits otherwise); the idle planner's interpreter teardown once aborted (134)."""
    planner = ros.start_node('bottleflip_planner', 'planner_node', {'warm_up': False}, name='planner')
    ros.wait_for_service('/plan_throw', timeout=120)
    dt = _sigint_exit_time(planner)
    assert dt < STOP_BOUND_S, f'planner took {dt:.2f} s to stop:\n{planner.log()}'
    assert planner.popen.returncode == 0, f'exit code {planner.popen.returncode}:\n{planner.log()}'
