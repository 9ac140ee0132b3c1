"""Learning from misses through the ROS stack (executive parameter learn):
the swing asks the sim for scene-camera frames just before the planned
impact (the flip error), after the /throw the executive has the sim render
the scene camera again and finds the landed bottle in that image, updates
the throw correction from these views alone,
saves it to learning_state_file and publishes it on
/executive/throw_correction; /executive/reset_learning sets it back to zero.
Real node processes (sim, perception, planner, executive)."""
import json
import math

import numpy as np
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

THROW_TIMEOUT_S = 400
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def test_executive_learns_from_the_scene_camera_and_resets(ros, tmp_path):
    from bottleflip_interfaces.msg import ThrowCorrection
    from bottleflip_interfaces.srv import Throw
    state = tmp_path / 'learning.json'
    ros.start_node('bottleflip_sim', 'bottleflip_sim', name='sim')
    for pkg, exe, name, extra in (('bottleflip_perception', 'perception_node', 'perception', {}),
                                  ('bottleflip_planner', 'planner_node', 'planner', {}),
                                  ('bottleflip_executive', 'executive_node', 'executive',
                                   {'learn': True, 'learning_state_file': str(state)})):
        ros.start_node(pkg, exe, {'use_sim_time': True, **extra}, name=name)
    for s in ('/sim/reset', '/plan_throw', '/throw', '/scene_camera/render', '/executive/reset_learning'):
        ros.wait_for_service(s, timeout=240)
    first = ros.collect(ThrowCorrection, '/executive/throw_correction', qos=LATCHED, timeout=30)[-1]
    assert (first.aim_along_m, first.aim_lateral_m, first.dw_flip_rad_s) == (0.0, 0.0, 0.0)

    req = Throw.Request()
    req.reset_scene, req.randomize_bottle, req.seed = True, True, 3
    resp = ros.call(Throw, '/throw', req, timeout=THROW_TIMEOUT_S)
    assert resp.phase in ('done', 'landing'), resp.message       # the bottle was thrown
    data = json.loads(state.read_text())['state']
    assert data['updates'] == 1, data
    seen = data['history'][-1]
    o = resp.outcome
    truth_upright = bool(o.upright)
    assert (seen['status'] == 'upright') == truth_upright, (seen, resp.message)
    if 'landing_error_m' in seen:      # what the camera saw against the truth (scoring only)
        assert abs(seen['landing_error_m'] - o.landing_error) < 0.02, (seen, o.landing_error)
    corr = ros.collect(ThrowCorrection, '/executive/throw_correction', qos=LATCHED, timeout=30)[-1]
    c = seen['correction']
    assert math.isclose(corr.aim_along_m, c['aim_along_m'], abs_tol=1e-9)
    assert math.isclose(corr.dw_flip_rad_s, c['dw_flip_rad_s'], abs_tol=1e-9)
    # the flip error came from the frames before the impact: a nominal throw is within 15 deg of its plan
    assert seen['flip'].startswith('impact '), seen
    assert abs(float(seen['flip'].split()[1])) < 15.0, seen
    # a landing 1-2 cm off moves the aim by at most one clamped step (5 cm)
    assert np.hypot(corr.aim_along_m, corr.aim_lateral_m) <= 0.05 * math.sqrt(2) + 1e-9

    r = ros.call(Trigger, '/executive/reset_learning', Trigger.Request())
    assert r.success and 'reset to zero' in r.message, r.message
    corr = ros.collect(ThrowCorrection, '/executive/throw_correction', qos=LATCHED, timeout=30)[-1]
    assert (corr.aim_along_m, corr.aim_lateral_m, corr.dw_flip_rad_s) == (0.0, 0.0, 0.0)
    assert json.loads(state.read_text())['state']['updates'] == 0


def test_executive_starts_from_a_saved_fall_set_point(ros, tmp_path):
    """A state file whose learner had moved the spin's set-point after falls
    (throw_learning.py, fall_aim_rad_s): the executive loads it, publishes the
    correction with it, and /executive/reset_learning clears it (no throw;
    the executive node alone)."""
    from bottleflip_executive.throw_learning import ThrowLearner
    from bottleflip_interfaces.msg import ThrowCorrection
    state = tmp_path / 'learning.json'
    learner = ThrowLearner()
    learner.state['dw_flip_rad_s'], learner.state['fall_aim_rad_s'] = 0.05, -0.08
    learner.save(str(state))
    ros.start_node('bottleflip_executive', 'executive_node',
                   {'use_sim_time': True, 'learn': True, 'learning_state_file': str(state)}, name='executive')
    ros.wait_for_service('/executive/reset_learning', timeout=120)
    corr = ros.collect(ThrowCorrection, '/executive/throw_correction', qos=LATCHED, timeout=30)[-1]
    assert math.isclose(corr.dw_flip_rad_s, 0.05 - 0.08, abs_tol=1e-9)
    r = ros.call(Trigger, '/executive/reset_learning', Trigger.Request())
    assert r.success, r.message
    corr = ros.collect(ThrowCorrection, '/executive/throw_correction', qos=LATCHED, timeout=30)[-1]
    assert corr.dw_flip_rad_s == 0.0
    assert json.loads(state.read_text())['state']['fall_aim_rad_s'] == 0.0
