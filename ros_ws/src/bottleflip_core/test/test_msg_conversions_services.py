"""Service requests and answers of the nodes: the executive's /throw answer,
the simulator's execute and reset answers, the planner's bottle in the gripper."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from bottleflip_interfaces.srv import ExecuteTrajectory, PlanSwing, PlanThrow, ResetScene, Throw

from bottleflip_core import msg_conversions as mc
from bottleflip_core.throw_outcome import BottleState, ThrowOutcomeData


def _report(**kw):
    rep = dict(success=True, message='success: landed', phase='done', outcome=None,
               cap=SimpleNamespace(p_W_cap=np.array([0.5, 0.1, 0.19])), release_planned=None,
               phase_durations={'check_target': 0.25, 'reset': 1.5}, total_time=7.5, release_lead_s=0.005)
    rep.update(kw)
    return SimpleNamespace(**rep)


def _answer(**kw):
    ans = dict(success=True, message='success: landed', phase='done', report=_report(), bag_path='',
               gripper_calibration=None, payload_identified=False, payload_mass_kg=0.0, payload_com_z_m=0.0,
               payload_fill_fraction=0.0)
    ans.update(kw)
    return SimpleNamespace(**ans)


def test_throw_answer_fills_the_report_and_the_executive_fields():
    resp = mc.throw_answer_to_response(_answer(bag_path='/bags/throw_3', gripper_calibration='dead time 2 ms',
                                               payload_identified=True, payload_mass_kg=0.61,
                                               payload_com_z_m=0.085), Throw.Response())
    assert (resp.success, resp.message, resp.phase) == (True, 'success: landed', 'done')
    assert resp.phase_names == ['check_target', 'reset'] and list(resp.phase_durations) == [0.25, 1.5]
    assert resp.total_time == 7.5 and resp.release_lead_s == 0.005
    assert resp.cap_pose.header.frame_id == 'world' and resp.cap_pose.pose.position.y == 0.1
    assert resp.bag_path == '/bags/throw_3' and resp.gripper_calibration == 'dead time 2 ms'
    assert (resp.payload_identified, resp.payload_mass_kg, resp.payload_com_z_m) == (True, 0.61, 0.085)


def test_a_refused_throw_answers_only_its_verdict():
    resp = mc.throw_answer_to_response(_answer(success=False, message='throw refused: flips: 0', phase='request',
                                               report=None), Throw.Response())
    assert (resp.success, resp.message, resp.phase) == (False, 'throw refused: flips: 0', 'request')
    assert resp.phase_names == [] and resp.total_time == 0.0 and resp.bag_path == ''
    assert resp.gripper_calibration == '' and not resp.payload_identified and resp.payload_mass_kg == 0.0


def _execution(success=True, outcome=None):
    X_WB = np.eye(4)
    X_WB[:3, 3] = [0.9, 0.1, 1.2]
    release = BottleState(X_WB, np.array([0.0, -9.0, 0.0]), np.array([3.0, 0.0, 2.0]), np.array([0.9, 0.1, 1.25]),
                          2.5)
    return SimpleNamespace(success=success, message='' if success else 'torque limit', max_tracking_error=0.0123,
                           duration=1.75, start_time=1.0, release_tracking_error=0.004, slip_translation=0.0011,
                           slip_rotation=0.002, release_actual=release, outcome=outcome)


def test_an_executed_throw_answers_its_tracking_release_and_outcome():
    out = ThrowOutcomeData(success=True, upright=True, on_target=True, flip_angle=6.3, landing_error=0.01,
                           tilt=0.02, settle_time=0.4, flight_time=0.61)
    res = _execution(outcome=out)
    resp = mc.execution_to_response(res, ExecuteTrajectory.Response(), 4.25, seed=2 ** 32 + 5)
    assert (resp.success, resp.message) == (True, '')
    assert (resp.max_tracking_error, resp.duration, resp.start_time) == (0.0123, 1.75, 1.0)
    assert (resp.release_tracking_error, resp.slip_translation, resp.slip_rotation) == (0.004, 0.0011, 0.002)
    assert resp.release_actual.flight_time == 0.61 and resp.release_actual.pose.pose.position.z == 1.2
    assert resp.outcome.success and resp.outcome.seed == 5 and resp.outcome.header.frame_id == 'world'
    assert (resp.outcome.header.stamp.sec, resp.outcome.header.stamp.nanosec) == (4, 250_000_000)


def test_a_motion_or_a_rejected_execution_answers_no_outcome():
    resp = mc.execution_to_response(_execution(), ExecuteTrajectory.Response(), 3.0)
    assert resp.success and math.isnan(resp.release_actual.flight_time)
    assert resp.outcome == ExecuteTrajectory.Response().outcome
    rejected = _execution(success=False, outcome=ThrowOutcomeData(flight_time=0.5))
    resp = mc.execution_to_response(rejected, ExecuteTrajectory.Response(), 3.0)
    assert (resp.success, resp.message) == (False, 'torque limit') and resp.release_actual.flight_time == 0.5
    assert resp.outcome == ExecuteTrajectory.Response().outcome


def test_a_reset_answers_the_bottle_and_the_target_platform():
    X_WB = np.eye(4)
    X_WB[:3, 3] = [0.55, 0.02, 0.1]
    resp = mc.reset_info_to_response({'X_WB': X_WB, 'target_xyz': np.array([2.0, 0.3, 0.0])}, ResetScene.Response())
    assert np.array_equal(mc.pose_to_X(resp.bottle_pose), X_WB)
    p, o = resp.target_pose.position, resp.target_pose.orientation
    assert (p.x, p.y, p.z, o.x, o.y, o.z, o.w) == (2.0, 0.3, 0.0, 0.0, 0.0, 0.0, 1.0)


@pytest.mark.parametrize('srv', [PlanThrow, PlanSwing])
def test_the_bottle_in_the_gripper_of_a_plan_request(srv):
    req = srv.Request()
    assert mc.bottle_in_gripper_from_request(req) is None              # the nominal grasp
    req.bottle_in_gripper.position.z = 0.18
    with pytest.raises(mc.PoseError, match='^bottle_in_gripper: set, but use_bottle_in_gripper is false'):
        mc.bottle_in_gripper_from_request(req)
    req.use_bottle_in_gripper = True
    X_GB = mc.bottle_in_gripper_from_request(req)
    assert np.array_equal(X_GB[:3, 3], [0.0, 0.0, 0.18]) and np.array_equal(X_GB[:3, :3], np.eye(3))
    req.bottle_in_gripper.orientation.w = 0.5
    with pytest.raises(mc.PoseError, match='^bottle_in_gripper'):
        mc.bottle_in_gripper_from_request(req)
