"""The whole system across real node processes: sim, perception, planner,
executive. A full throw on the default scenario succeeds; the README's
commands work; an unreachable target fails cleanly and the system stays ready;
the perception node can be killed and restarted between throws."""
import math

import pytest
import yaml

THROW_TIMEOUT_S = 400


@pytest.fixture(scope='module')
def stack(ros_module):
    r = ros_module
    r.start_system()
    for s in ('/sim/reset', '/sim/execute_trajectory', '/plan_throw', '/plan_grasp', '/throw'):
        r.wait_for_service(s, timeout=180)
    r.wait_for_topic('/perception/detection', timeout=60)
    return r


def _throw(stack, x=None, y=0.0, seed=0, randomize=False):
    from bottleflip_interfaces.srv import Throw
    req = Throw.Request()
    if x is not None:
        req.target.header.frame_id = 'world'
        req.target.pose.position.x, req.target.pose.position.y = float(x), float(y)
        req.target.pose.orientation.w = 1.0
    req.reset_scene, req.randomize_bottle, req.seed = True, randomize, seed
    return stack.call(Throw, '/throw', req, timeout=THROW_TIMEOUT_S)


def test_readme_joint_states_echo(stack):
    r = stack.ros2('topic', 'echo', '/joint_states', '--once', timeout=60)
    assert r.returncode == 0, r.stderr
    doc = yaml.safe_load(r.stdout.split('---')[0])
    assert doc['name'][:7] == [f'lbr_iiwa_joint_{i}' for i in range(1, 8)]
    assert len(doc['position']) == len(doc['name']) >= 9
    assert all(math.isfinite(v) for v in doc['position'])


def _arm_q(stack):
    r = stack.ros2('topic', 'echo', '/joint_states', '--once', timeout=60)
    assert r.returncode == 0, r.stderr
    return yaml.safe_load(r.stdout.split('---')[0])['position'][:7]


def test_unreachable_target_fails_cleanly(stack):
    """3.9 m is inside /throw's target box but no release reaches it: refused
    by the target check, before the scene is reset or the arm moves."""
    q_before = _arm_q(stack)
    resp = _throw(stack, x=3.9)
    assert resp.success is False
    assert resp.phase == 'check_target', resp.message
    assert 'target refused before anything moved' in resp.message and '3.90 m' in resp.message, resp.message
    # by the planner's envelope tables (the whole throw's, else the release stage's), before any
    # solve, naming the nearest reachable distance
    assert ("beyond the whole throw's reachable" in resp.message or 'beyond the reachable' in resp.message) \
        and 'nearest reachable' in resp.message, resp.message
    assert list(resp.phase_names) == [], list(resp.phase_names)   # no phase finished: nothing moved
    q_after = _arm_q(stack)
    assert max(abs(a - b) for a, b in zip(q_before, q_after)) < 1e-3, (q_before, q_after)
    for p in stack.procs:
        assert p.alive(), f'{p.name} died'


def test_full_throw_default_scenario_succeeds(stack):
    resp = _throw(stack)
    o = resp.outcome
    assert resp.success, f'{resp.phase}: {resp.message} ({o.failure_reason})'
    assert resp.phase == 'done'
    assert abs(math.degrees(o.flip_angle) - 360) <= 60
    assert math.degrees(o.tilt) <= 10
    assert o.on_target and o.upright
    assert o.landing_error < 0.1
    assert o.slip_translation < 0.01
    names = list(resp.phase_names)
    for ph in ('perceive', 'plan_grasp', 'grasp', 'plan_throw', 'swing'):
        assert ph in names


def test_perception_restart_mid_session(stack):
    perc = next(p for p in stack.procs if p.name == 'perception')
    stack.stop(perc)
    assert not perc.alive()
    # without perception the throw fails in the perceive phase, cleanly
    resp = _throw(stack)
    assert resp.success is False and resp.phase == 'perceive', resp.message
    stack.start_node('bottleflip_perception', 'perception_node', {'use_sim_time': True}, name='perception2')
    stack.wait_for_topic('/perception/detection', timeout=60)
    resp = _throw(stack)
    assert resp.success, f'{resp.phase}: {resp.message} ({resp.outcome.failure_reason})'
