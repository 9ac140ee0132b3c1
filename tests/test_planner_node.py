"""The planner node across processes: the README's /plan_throw call, bad
requests answered with their reasons, and the node keeps serving."""
import math
import time

import numpy as np
import pytest
import yaml

PLAN_THROW = 'bottleflip_interfaces/srv/PlanThrow'


@pytest.fixture(scope='module')
def planner(ros_module):
    ros_module.start_node('bottleflip_planner', 'planner_node', name='planner')
    ros_module.wait_for_service('/plan_throw', timeout=120)
    ros_module.wait_for_service('/plan_grasp', timeout=30)
    return ros_module


def _throw_request(x, y=0.0, z=0.0, frame='world', qw=1.0, flips=1, grasp_qw=None):
    from bottleflip_interfaces.srv import PlanThrow
    req = PlanThrow.Request()
    req.target.header.frame_id = frame
    req.target.pose.position.x, req.target.pose.position.y, req.target.pose.position.z = x, y, z
    req.target.pose.orientation.w = qw
    req.flips = flips
    if grasp_qw is not None:
        req.use_bottle_in_gripper = True
        req.bottle_in_gripper.orientation.w = grasp_qw
    return req


def test_readme_plan_throw_command(planner):
    r = planner.ros2('service', 'call', '/plan_throw', PLAN_THROW,
                     '{target: {header: {frame_id: world}, pose: {position: {x: 2.0}}}}', timeout=120)
    assert r.returncode == 0, r.stderr
    resp = yaml.safe_load(r.stdout.split('response:', 1)[1])
    assert resp['success'] is True, resp['message']
    pts = resp['trajectory']['points']
    assert len(pts) >= 10
    assert resp['trajectory']['joint_names'] == [f'lbr_iiwa_joint_{i}' for i in range(1, 8)]
    t_rel = resp['release_time']['sec'] + resp['release_time']['nanosec'] * 1e-9
    t_end = pts[-1]['time_from_start']['sec'] + pts[-1]['time_from_start']['nanosec'] * 1e-9
    assert 0.1 < t_rel < t_end
    rel = resp['release']
    assert 0.3 < rel['flight_time'] < 1.5
    assert abs(rel['landing_point']['x'] - 2.0) < 0.05
    assert resp['solve_time'] > 0.0          # reported; its speed is bench/bench_swing.py's business


def test_readme_plan_throw_with_bottle_in_gripper_command(planner):
    """README's /plan_throw with the grasp given explicitly (the nominal X_GB,
    as /plan_grasp returns it): planned, and landing on the target."""
    r = planner.ros2('service', 'call', '/plan_throw', PLAN_THROW,
                     '{target: {header: {frame_id: world}, pose: {position: {x: 2.0}}}, use_bottle_in_gripper: true, '
                     'bottle_in_gripper: {position: {z: 0.18}, orientation: {x: 1.0, w: 0.0}}}', timeout=120)
    assert r.returncode == 0, r.stderr
    resp = yaml.safe_load(r.stdout.split('response:', 1)[1])
    assert resp['success'] is True, resp['message']
    assert abs(resp['release']['landing_point']['x'] - 2.0) < 0.05


@pytest.mark.parametrize('kwargs,reason', [
    (dict(x=float('nan')), 'NaN'),
    (dict(x=2.0, qw=0.5), 'quaternion norm'),
    (dict(x=2.0, frame='map'), "unknown frame 'map'"),
    (dict(x=0.6), 'too close'),
    (dict(x=8.0), 'too far'),
    (dict(x=-2.0, y=0.1), 'behind the robot'),
    (dict(x=2.0, flips=0), 'flips'),
    (dict(x=2.0, grasp_qw=0.5), 'bottle_in_gripper.orientation: quaternion norm'),
])
def test_bad_plan_throw_requests_get_reasons(planner, kwargs, reason):
    from bottleflip_interfaces.srv import PlanThrow
    t0 = time.monotonic()
    resp = planner.call(PlanThrow, '/plan_throw', _throw_request(**kwargs), timeout=60)
    assert resp.success is False
    assert reason in resp.message, resp.message
    assert time.monotonic() - t0 < 30.0     # refused before any long solve (a plan takes seconds)
    assert planner.procs[0].alive()


def test_unreachable_target_is_refused_with_reason(planner):
    from bottleflip_interfaces.srv import PlanThrow
    resp = planner.call(PlanThrow, '/plan_throw', _throw_request(3.9), timeout=60)
    assert resp.success is False
    assert resp.message.startswith('plan_throw refused'), resp.message
    # and the node keeps serving a good request after it
    resp = planner.call(PlanThrow, '/plan_throw', _throw_request(2.1, 0.3), timeout=60)
    assert resp.success is True, resp.message
    assert math.isfinite(resp.release.flight_time)


def test_plan_grasp_bad_and_good(planner):
    from bottleflip_interfaces.srv import PlanGrasp
    req = PlanGrasp.Request()
    req.cap_pose.header.frame_id = 'world'
    req.cap_pose.pose.position.x, req.cap_pose.pose.position.z = 0.55, 0.19
    req.cap_pose.pose.orientation.w = 1.0
    resp = planner.call(PlanGrasp, '/plan_grasp', req, timeout=60)
    assert resp.success is True, resp.message
    assert len(resp.gripper_events) >= 2 and len(resp.post_grasp.position) == 7
    # the bottle as it will be held (X_GB), for /plan_throw: the top-down cap grasp
    from bottleflip_core import msg_conversions as mc
    X_GB = mc.pose_to_X(resp.bottle_in_gripper)
    assert abs(X_GB[2, 3] - 0.18) < 0.005 and np.linalg.norm(X_GB[:2, 3]) < 0.005
    assert abs(X_GB[2, 2] + 1.0) < 1e-6        # bottle axis z_B = -z_G
    req.cap_pose.pose.position.x = float('nan')
    resp = planner.call(PlanGrasp, '/plan_grasp', req, timeout=60)
    assert resp.success is False and 'NaN' in resp.message


PLAN_RELEASE = 'bottleflip_interfaces/srv/PlanRelease'


@pytest.mark.parametrize('target', ['{x: 2.0}', '{x: 2.1, y: 0.3}'])   # the README's, the default scenario's
def test_readme_plan_release_command(planner, target):
    """/plan_release alone plans with /plan_throw's first release options."""
    r = planner.ros2('service', 'call', '/plan_release', PLAN_RELEASE,
                     f'{{target: {{header: {{frame_id: world}}, pose: {{position: {target}}}}}}}', timeout=120)
    assert r.returncode == 0, r.stderr
    resp = yaml.safe_load(r.stdout.split('response:', 1)[1])
    assert resp['success'] is True, resp['message']
    want = yaml.safe_load(target)
    rel = resp['release']
    assert abs(rel['landing_point']['x'] - want['x']) < 0.05 and abs(rel['landing_point']['y'] - want.get('y', 0)) < 0.05
    assert 0.3 < rel['flight_time'] < 1.5 and rel['flips'] == 1
    assert resp['solve_time'] < 10.0


def test_plan_swing_accepts_the_release_plan_throw_and_plan_release_returned(planner):
    from bottleflip_interfaces.srv import PlanRelease, PlanSwing, PlanThrow
    thrown = planner.call(PlanThrow, '/plan_throw', _throw_request(2.1, 0.3), timeout=120)
    assert thrown.success, thrown.message
    req = PlanRelease.Request()
    req.target = _throw_request(2.1, 0.3).target
    alone = planner.call(PlanRelease, '/plan_release', req, timeout=120)
    assert alone.success, alone.message
    # the same first attempt: the same release
    assert abs(alone.release.flight_time - thrown.release.flight_time) < 0.02
    for release in (thrown.release, alone.release):
        resp = planner.call(PlanSwing, '/plan_swing', PlanSwing.Request(release=release), timeout=120)
        assert resp.success is True, resp.message
        t_rel = resp.release_time.sec + resp.release_time.nanosec * 1e-9
        t_end = resp.trajectory.points[-1].time_from_start
        assert 0.1 < t_rel < t_end.sec + t_end.nanosec * 1e-9
    t_thrown = thrown.release_time.sec + thrown.release_time.nanosec * 1e-9
    assert abs(t_rel - t_thrown) < 0.05     # the swing /plan_throw planned for it
