"""Scene ownership across real processes (sim, planner and executive, no
perception, so the throw passes its target check, owns the scene, waits in
`perceive` and then fails there): one
/throw at a time with an immediate "busy" answer to a second one; while the
throw owns the scene, /sim/reset and /sim/execute_trajectory of anyone else
are refused naming the owner; an abort reset stops an owner's running
trajectory, which answers "aborted by /sim/reset ..."; after the throw the
scene is free again."""
import threading
import time

import pytest
import yaml

from bottleflip_core import msg_conversions as mc
from bottleflip_core.scenario import load_scenario
from bottleflip_core.trajectory import JointTrajectoryData

EXECUTIVE = '/bottleflip_executive'
PERCEIVE_S = 12.0
THROW = 'bottleflip_interfaces/srv/Throw'


@pytest.fixture(scope='module')
def stack(ros_module):
    r = ros_module
    r.start_node('bottleflip_sim', 'bottleflip_sim', {'camera_rate_hz': 0.0, 'rate': 1.0}, name='sim')
    # the throw's check_target asks the planner's /plan_release before the reset (issue 16)
    r.start_node('bottleflip_planner', 'planner_node', {'use_sim_time': True, 'warm_up': False}, name='planner')
    r.start_node('bottleflip_executive', 'executive_node',
                 {'use_sim_time': True, 'perceive_attempts': 1, 'timeout_perceive_s': PERCEIVE_S}, name='executive')
    for s in ('/sim/reset', '/sim/execute_trajectory', '/plan_release', '/throw'):
        r.wait_for_service(s, timeout=120)
    return r


def _hold_trajectory(q, T):
    import numpy as np
    from bottleflip_core.scenario import ARM_JOINT_NAMES
    q = np.asarray(q, float)
    return mc.traj_to_msg(JointTrajectoryData(ARM_JOINT_NAMES, [0.0, T], np.vstack([q, q]), np.zeros((2, 7)),
                                              np.zeros((2, 7))))


def _traj_dict(msg):
    return {'joint_names': list(msg.joint_names),
            'points': [{'positions': [float(v) for v in p.positions], 'velocities': [float(v) for v in p.velocities],
                        'accelerations': [float(v) for v in p.accelerations],
                        'time_from_start': {'sec': p.time_from_start.sec, 'nanosec': p.time_from_start.nanosec}}
                       for p in msg.points]}


def _reset(stack, **kw):
    from bottleflip_interfaces.srv import ResetScene
    return stack.call(ResetScene, '/sim/reset', ResetScene.Request(**kw), timeout=60)


def _execute(stack, T, owner=''):
    from bottleflip_interfaces.srv import ExecuteTrajectory
    req = ExecuteTrajectory.Request(trajectory=_hold_trajectory(load_scenario().home_q, T), owner=owner)
    return stack.call(ExecuteTrajectory, '/sim/execute_trajectory', req, timeout=120)


def _phase(stack):
    from std_msgs.msg import String
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return stack.collect(String, '/executive/phase', 1, timeout=10, qos=qos)[-1].data


def test_one_throw_owns_the_scene_others_are_refused(stack):
    from bottleflip_interfaces.srv import Throw
    first = {}   # the first throw from another process: the README's command
    th = threading.Thread(target=lambda: first.update(r=stack.ros2('service', 'call', '/throw', THROW, '{}',
                                                                   timeout=200)))
    th.start()
    try:
        end = time.monotonic() + 90
        while _phase(stack) != 'perceive':       # reset and observe done: the throw owns the scene
            assert time.monotonic() < end and th.is_alive(), first
            time.sleep(0.3)
        t0 = time.monotonic()
        second = stack.call(Throw, '/throw', Throw.Request(), timeout=30)
        assert time.monotonic() - t0 < 3.0                      # answered at once, not queued
        assert second.success is False and second.phase == 'busy'
        assert 'busy: throw 1 is running (phase perceive' in second.message, second.message
        r = _reset(stack)
        assert r.success is False
        assert f"the scene belongs to '{EXECUTIVE}'" in r.message and 'abort: true' in r.message, r.message
        r = _execute(stack, 0.2)
        assert r.success is False and f"'{EXECUTIVE}'" in r.message, r.message
        assert r.message.startswith('/sim/execute_trajectory refused'), r.message
    finally:
        th.join(200)
    # The throw itself ends in perceive (no perception node) and gives the scene back.
    assert first['r'].returncode == 0, first['r'].stderr
    resp = yaml.safe_load(first['r'].stdout.split('response:', 1)[1])
    assert resp['success'] is False and resp['phase'] == 'perceive', resp['message']
    r = _reset(stack)
    assert r.success is True, r.message


def test_abort_reset_stops_the_owners_trajectory_and_names_itself(stack):
    r = _reset(stack, owner='/test_owner')
    assert r.success, r.message
    box = {}
    traj = _hold_trajectory(load_scenario().home_q, 20.0)
    th = threading.Thread(target=lambda: box.update(r=stack.ros2(
        'service', 'call', '/sim/execute_trajectory', 'bottleflip_interfaces/srv/ExecuteTrajectory',
        yaml.safe_dump({'trajectory': _traj_dict(traj), 'owner': '/test_owner'}, default_flow_style=True),
        timeout=120)))
    th.start()
    time.sleep(4.0)
    t0 = time.monotonic()
    r = _reset(stack, abort=True)
    th.join(120)
    assert r.success is True and "aborted the throw of '/test_owner'" in r.message, r.message
    assert time.monotonic() - t0 < 10.0                          # not after the 20 s motion
    assert box['r'].returncode == 0, box['r'].stderr
    res = yaml.safe_load(box['r'].stdout.split('response:', 1)[1])
    assert res['success'] is False
    assert res['message'].startswith('aborted by /sim/reset (abort: true) from an anonymous caller'), res['message']
    # The scene is free: an anonymous trajectory runs again.
    r = _execute(stack, 0.2)
    assert r.success is True, r.message
