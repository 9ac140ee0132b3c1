"""Both backends plan the same throw from the same input.

The ROS path (/plan_throw on a running planner node, what the executive's
ROS backend calls) and the in-process path
(bottleflip_planner.throw_planner.plan_throw called directly, what the
in-process backend calls, here in a fresh Python process) get the same
scenario, target, start configuration q_start and bottle-in-gripper pose
X_GB. Their release states and swing trajectories agree within TOL.

X_GB is not the nominal grasp: the bottle is turned 1 deg about its own axis
in the grasp (an axisymmetric bottle, so a grasp the arm can still throw
with). The plan for the nominal grasp differs from it by far more than TOL,
so the test fails if /plan_throw ignored the field.

Each process plans the node's warm-up throw first (the release NLP warm-starts
from earlier solutions, so equal plans need equal histories), then the
compared one. Both run with a planner_config that lifts the swing's CPU-time
budget per IPOPT solve: a solve cut by that budget stops wherever the clock
says, so two equal requests could differ by ~1e-5 for that reason alone.
"""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

TOL = 1e-6                       # m, rad, s, m/s, rad/s
TARGET = [2.2, -0.2, 0.0]        # target platform top centre, world, m
YAW_IN_GRASP_DEG = 1.0
PLANNER_CONFIG = 'throw:\n  swing_max_cpu_time_s: 600.0\n'

INPROCESS = r'''
import json, sys
import numpy as np
from bottleflip_core.scenario import load_scenario
from bottleflip_planner.planner_config import load_planner_config
from bottleflip_planner.planner_services import default_start
from bottleflip_planner.throw_planner import plan_throw

inp = json.load(open(sys.argv[1]))
sc, cfg = load_scenario(), load_planner_config(inp['planner_config'])
start = default_start(sc)
plan_throw(sc, sc.p_W_target, 1, start.q, start.X_GB, cfg)          # the node's warm-up
out = {}
for name, X_GB in (('given', np.array(inp['X_GB'])), ('nominal', start.X_GB)):
    p = plan_throw(sc, np.array(inp['target']), 1, np.array(inp['q_start']), X_GB, cfg)
    tr = p.swing.traj
    out[name] = {'t': tr.t.tolist(), 'q': tr.q.tolist(), 'qd': tr.qd.tolist(), 'qdd': tr.qdd.tolist(),
                 't_release': p.t_release, 'X_WB': p.release.X_WB.tolist(), 'v_WBcm': p.release.v_WBcm.tolist(),
                 'w_WB': p.release.w_WB.tolist(), 'flight_time': p.release.flight_time, 'attempt': p.info['attempt']}
json.dump(out, open(sys.argv[2], 'w'))
'''


@pytest.fixture(scope='module')
def config_path(tmp_path_factory):
    p = tmp_path_factory.mktemp('planner') / 'planner_config.yaml'
    p.write_text(PLANNER_CONFIG)
    return str(p)


@pytest.fixture(scope='module')
def planner(ros_module, config_path):
    ros_module.start_node('bottleflip_planner', 'planner_node', {'planner_config': config_path}, name='planner')
    ros_module.wait_for_service('/plan_throw', timeout=180)
    return ros_module


def _inputs():
    """q_start: the default post-grasp configuration; X_GB: that grasp with the
    bottle turned about its axis, as the message carries it (quaternion)."""
    from bottleflip_core import msg_conversions as mc
    from bottleflip_core.rotations import rotation_about
    from bottleflip_core.scenario import load_scenario
    from bottleflip_planner.planner_services import default_start
    start = default_start(load_scenario())
    X_GB = start.X_GB.copy()
    X_GB[:3, :3] = X_GB[:3, :3] @ rotation_about([0.0, 0.0, 1.0], np.radians(YAW_IN_GRASP_DEG))
    X_GB = mc.pose_to_X(mc.X_to_pose(X_GB))
    return start.q, X_GB


def _diff(a: dict, b: dict) -> dict:
    """Largest absolute difference per quantity (inf when the shapes differ)."""
    out = {}
    for k in ('t', 'q', 'qd', 'qdd', 't_release', 'X_WB', 'v_WBcm', 'w_WB', 'flight_time'):
        x, y = np.asarray(a[k], float), np.asarray(b[k], float)
        out[k] = float(np.max(np.abs(x - y))) if x.shape == y.shape else float('inf')
    return out


def test_ros_and_inprocess_paths_plan_the_same_throw(planner, config_path, tmp_path):
    from bottleflip_core import msg_conversions as mc
    from bottleflip_interfaces.srv import PlanThrow
    q_start, X_GB = _inputs()

    # the ROS path: /plan_throw on the running node
    req = PlanThrow.Request(target=mc.position_to_pose_stamped(TARGET), flips=1, start=mc.q_to_joint_state(q_start),
                            bottle_in_gripper=mc.X_to_pose(X_GB), use_bottle_in_gripper=True)
    resp = planner.call(PlanThrow, '/plan_throw', req, timeout=180)
    assert resp.success, resp.message
    tr, rs = mc.msg_to_traj(resp.trajectory), mc.msg_to_release(resp.release)
    ros = {'t': tr.t, 'q': tr.q, 'qd': tr.qd, 'qdd': tr.qdd, 't_release': mc.duration_to_sec(resp.release_time),
           'X_WB': rs.X_WB, 'v_WBcm': rs.v_WBcm, 'w_WB': rs.w_WB, 'flight_time': rs.flight_time}

    # the in-process path, in a fresh process (after the ROS call: never both solving at once)
    inp, out = tmp_path / 'inputs.json', tmp_path / 'plans.json'
    inp.write_text(json.dumps({'target': TARGET, 'q_start': q_start.tolist(), 'X_GB': X_GB.tolist(),
                               'planner_config': config_path}))
    script = tmp_path / 'inprocess.py'
    script.write_text(INPROCESS)
    r = subprocess.run([sys.executable, str(script), str(inp), str(out)], capture_output=True, text=True,
                       timeout=600, env=dict(os.environ, PYTHONUNBUFFERED='1'))
    assert r.returncode == 0, r.stderr[-3000:]
    plans = json.loads(out.read_text())

    same = _diff(ros, plans['given'])
    assert max(same.values()) <= TOL, f'ROS and in-process plans differ: {same}'
    # ... and the field mattered: with the nominal grasp the swing is another one
    other = _diff(ros, plans['nominal'])
    assert max(other[k] for k in ('q', 'qd', 't_release')) > 1000 * TOL, f'X_GB had no effect: {other}'
    # the release state is the bottle's free flight: it does not depend on the grasp
    assert max(other[k] for k in ('X_WB', 'v_WBcm', 'w_WB')) <= TOL
