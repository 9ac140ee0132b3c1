"""How long each node takes to exit on SIGINT (Ctrl-C), idle and in the middle
of its longest job. Prints a table and writes bench/results/sigint_stop_times.json.

  sim        idle; during a 29 s /sim/execute_trajectory (the arm holding at home)
  planner    during its start-up warm-up solve; during a /plan_throw that
             runs for many seconds (x = 2.5 m, infeasible swings until the
             planning budget is used up)
  perception idle
  executive  idle; during a /throw (its other nodes absent: the throw waits
             for /sim/reset)

Each node runs as its own process on a private ROS domain (tests/harness.py)
and is stopped by its PID. Usage: python bench/sigint_stop_times.py [sim planner perception executive]
"""
from __future__ import annotations

import json
import os
import signal
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, 'tests'))

from harness import RosTestEnv  # noqa: E402


def sigint_exit_time(proc, limit_s: float = 60.0) -> float:
    """SIGINT to the process group; wall s until the process has exited
    (SIGKILL after limit_s, reported as inf)."""
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)
    try:
        proc.popen.wait(limit_s)
    except Exception:  # noqa: BLE001 - did not stop: kill it
        os.killpg(proc.pid, signal.SIGKILL)
        proc.popen.wait(5)
        return float('inf')
    finally:
        proc.stopped = True
    return time.monotonic() - t0


def call_async(env, srv_type, name, req):
    cli = env.node.create_client(srv_type, name)
    if not cli.wait_for_service(timeout_sec=30):
        raise RuntimeError(f'{name} not available')
    return cli.call_async(req)


def hold_trajectory(q, duration_s):
    from bottleflip_core import msg_conversions as mc
    from bottleflip_core.scenario import ARM_JOINT_NAMES
    from bottleflip_core.trajectory import JointTrajectoryData
    import numpy as np
    t = np.linspace(0.0, duration_s, 30)
    return mc.traj_to_msg(JointTrajectoryData(list(ARM_JOINT_NAMES), t, np.tile(q, (len(t), 1)),
                                              np.zeros((len(t), 7))))


def main():
    only = sys.argv[1:]    # node names to measure (default: all)
    results = {}
    log_root = tempfile.mkdtemp(prefix='sigint_')

    # -- sim ---------------------------------------------------------------
    if not only or 'sim' in only:
        env = RosTestEnv(os.path.join(log_root, 'sim'))
        try:
            p = env.start_node('bottleflip_sim', 'bottleflip_sim', {'rate': 1.0}, name='sim')
            env.wait_for_service('/sim/execute_trajectory', timeout=120)
            results['sim idle'] = sigint_exit_time(p)
            p = env.start_node('bottleflip_sim', 'bottleflip_sim', {'rate': 1.0}, name='sim2')
            env.wait_for_service('/sim/execute_trajectory', timeout=120)
            from sensor_msgs.msg import JointState
            from bottleflip_core import msg_conversions as mc
            from bottleflip_interfaces.srv import ExecuteTrajectory
            js = env.collect(JointState, '/joint_states', 1, timeout=60)[0]
            q = mc.joint_state_to_q(js)
            req = ExecuteTrajectory.Request(trajectory=hold_trajectory(q, 29.0))
            fut = call_async(env, ExecuteTrajectory, '/sim/execute_trajectory', req)
            env.spin_for(2.0)
            results['sim during a 29 s execute'] = sigint_exit_time(p)
            results['sim execute answered before exit'] = bool(fut.done())
        finally:
            env.close()

    # -- planner -------------------------------------------------------------
    if not only or 'planner' in only:
        env = RosTestEnv(os.path.join(log_root, 'planner'))
        try:
            p = env.start_node('bottleflip_planner', 'planner_node', name='planner')
            end = time.monotonic() + 120   # the node exists (then the default grasp and the warm-up solve run)
            while 'bottleflip_planner' not in env.node.get_node_names() and time.monotonic() < end:
                env.spin_for(0.2)
            env.spin_for(3.0)
            results['planner during warm-up'] = sigint_exit_time(p)
            results['planner warm-up was running'] = 'warm-up throw planned' not in p.log()
            p = env.start_node('bottleflip_planner', 'planner_node', name='planner2')
            env.wait_for_service('/plan_throw', timeout=240)
            from bottleflip_interfaces.srv import PlanThrow
            req = PlanThrow.Request()
            req.target.header.frame_id = 'world'
            req.target.pose.position.x = 2.5
            req.target.pose.orientation.w = 1.0
            call_async(env, PlanThrow, '/plan_throw', req)
            env.spin_for(3.0)
            results['planner during a long /plan_throw'] = sigint_exit_time(p)
        finally:
            env.close()

    # -- perception ------------------------------------------------------------
    if not only or 'perception' in only:
        env = RosTestEnv(os.path.join(log_root, 'perception'))
        try:
            p = env.start_node('bottleflip_perception', 'perception_node', name='perception')
            env.wait_for_topic('/perception/detection', timeout=120)
            results['perception idle'] = sigint_exit_time(p)
        finally:
            env.close()

    # -- executive -------------------------------------------------------------
    if not only or 'executive' in only:
        env = RosTestEnv(os.path.join(log_root, 'executive'))
        try:
            p = env.start_node('bottleflip_executive', 'executive_node', name='executive')
            env.wait_for_service('/throw', timeout=120)
            results['executive idle'] = sigint_exit_time(p)
            p = env.start_node('bottleflip_executive', 'executive_node', name='executive2')
            env.wait_for_service('/throw', timeout=120)
            from bottleflip_interfaces.srv import Throw
            call_async(env, Throw, '/throw', Throw.Request())
            env.spin_for(2.0)
            results['executive during a /throw'] = sigint_exit_time(p)
        finally:
            env.close()

    print(f'{"case":40s} {"exit after SIGINT, s":>22s}')
    for k, v in results.items():
        print(f'{k:40s} {v if isinstance(v, bool) else f"{v:22.2f}"}')
    os.makedirs(os.path.join(ROOT, 'bench', 'results'), exist_ok=True)
    out = os.path.join(ROOT, 'bench', 'results', 'sigint_stop_times.json')
    if only and os.path.isfile(out):   # keep the other nodes' numbers
        with open(out) as f:
            results = {**json.load(f)['stop_time_s'], **results}
    with open(out, 'w') as f:
        json.dump({'stop_time_s': results, 'load_average': os.getloadavg(), 'logs': log_root,
                   'time': time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}, f, indent=1)
    print(f'wrote {out}')


if __name__ == '__main__':
    main()
