"""The ROS backend's requests and answers with fake service clients (real
message types, no node processes): /plan_throw gets the X_GB /plan_grasp
planned, the target and start explicitly; refusals and missing services
become PhaseFailed with the phase and the reason."""
import numpy as np
import pytest

from bottleflip_core import msg_conversions as mc
from bottleflip_core.rotations import rotation_about
from bottleflip_core.scenario import ARM_JOINT_NAMES, load_scenario
from bottleflip_executive.ros_backend import RosBackend, RosInputs
from bottleflip_executive.throw_sequence import CapEstimate, PhaseFailed, ThrowRequest
from bottleflip_interfaces.srv import ExecuteTrajectory, PlanGrasp, PlanThrow, ResetScene

SC = load_scenario()
TIMEOUTS = {'reset': 1.0, 'perceive': 0.2, 'plan': 1.0, 'grasp': 1.0, 'swing': 1.0}


class Future:
    def __init__(self, result):
        self._result = result

    def add_done_callback(self, cb):
        cb(self)

    def exception(self):
        return None

    def result(self):
        return self._result


class FakeClient:
    """Answers each request with answer(request) and keeps the requests."""

    def __init__(self, srv_type, answer, available=True):
        self.srv_type, self.answer, self.available = srv_type, answer, available
        self.srv_name = f'/fake/{srv_type.__name__}'
        self.requests = []

    def wait_for_service(self, timeout_sec):
        return self.available

    def call_async(self, req):
        self.requests.append(req)
        return Future(self.answer(req))


def _grasp_answer(X_GB):
    def answer(req):
        r = PlanGrasp.Response(success=True, message='grasp planned')
        r.bottle_in_gripper = mc.X_to_pose(X_GB)
        return r
    return answer


def _throw_answer(req):
    r = PlanThrow.Response(success=True, message='ok')
    r.release_time = mc.sec_to_duration(0.812)
    return r


def _backend(**answers):
    X_GB = np.eye(4)
    X_GB[:3, :3] = np.diag([1.0, -1.0, -1.0]) @ rotation_about([0.0, 0.0, 1.0], 0.02)
    X_GB[:3, 3] = [0.0, 0.0, 0.18]
    clients = {'reset': FakeClient(ResetScene, answers.get('reset', lambda r: ResetScene.Response(success=True))),
               'execute': FakeClient(ExecuteTrajectory, lambda r: ExecuteTrajectory.Response(success=True)),
               'plan_grasp': FakeClient(PlanGrasp, answers.get('plan_grasp', _grasp_answer(X_GB))),
               'plan_throw': FakeClient(PlanThrow, answers.get('plan_throw', _throw_answer))}
    inputs = RosInputs()
    inputs.on_joint_state(mc.q_to_joint_state(np.r_[0.01, 0.01, SC.home_q],
                                              ['wsg_finger_left_joint', 'wsg_finger_right_joint'] + ARM_JOINT_NAMES))
    return RosBackend(SC, clients, inputs, TIMEOUTS, lambda: 'plan_throw'), clients, X_GB


def test_plan_throw_carries_the_grasped_bottle_pose():
    be, cli, X_GB = _backend()
    cap = CapEstimate(True, 'ok', np.array([0.55, 0.0, 0.19]), np.array([0.0, 0.0, 1.0]), np.eye(3) * 1e-6)
    grasp = be.plan_grasp(cap, be.current_q())
    assert np.max(np.abs(grasp.X_GB - X_GB)) < 1e-12
    greq = cli['plan_grasp'].requests[0]
    assert greq.cap_pose.header.frame_id == 'world'
    assert np.allclose(mc.pose_to_X(greq.cap_pose.pose)[:3, 2], [0.0, 0.0, 1.0], atol=1e-12)
    plan = be.plan_throw(np.array([2.2, -0.3, 0.0]), 1, be.current_q(), grasp.X_GB)
    req = cli['plan_throw'].requests[0]
    assert req.use_bottle_in_gripper
    assert np.max(np.abs(mc.pose_to_X(req.bottle_in_gripper) - X_GB)) < 1e-12
    assert np.array_equal(mc.target_from_msg(req.target), [2.2, -0.3, 0.0])
    assert np.array_equal(mc.joint_state_to_q(req.start), SC.home_q)
    assert plan.t_release == pytest.approx(0.812, abs=1e-9)


def test_default_target_and_nominal_grasp_are_sent_as_such():
    be, cli, _ = _backend()
    be.plan_throw(None, 1, SC.home_q, None)
    req = cli['plan_throw'].requests[0]
    assert not req.use_bottle_in_gripper
    assert np.array_equal(mc.target_from_msg(req.target), SC.p_W_target)
    be.reset(ThrowRequest(p_W_target=None, seed=3))
    assert np.array_equal(mc.np3(cli['reset'].requests[0].target_pose.position), SC.p_W_target)


def test_refusals_and_missing_services_are_phase_failures():
    be, cli, _ = _backend(plan_throw=lambda r: PlanThrow.Response(success=False, message='plan_throw refused: far'))
    with pytest.raises(PhaseFailed) as e:
        be.plan_throw(None, 1, SC.home_q, None)
    assert e.value.phase == 'plan_throw' and str(e.value) == 'plan_throw refused: far'
    cli['plan_grasp'].available = False
    with pytest.raises(PhaseFailed, match='grasp planning: service /fake/PlanGrasp not available') as e:
        be.plan_grasp(CapEstimate(True, 'ok', np.zeros(3), np.array([0.0, 0.0, 1.0])), SC.home_q)
    assert e.value.phase == 'plan_grasp'


def test_no_joint_state_fails_in_the_running_phase():
    be, _, _ = _backend()
    be.inputs.joint_state = None
    with pytest.raises(PhaseFailed, match='no /joint_states') as e:
        be.current_q()
    assert e.value.phase == 'plan_throw'


def test_perceive_waits_for_a_detection_after_the_stop():
    be, _, _ = _backend()
    cap = be.perceive()            # none arrives within the 0.2 s timeout
    assert not cap.ok and 'no /perception/detection newer' in cap.message


def test_learned_correction_travels_with_plan_throw_and_bad_ones_are_refused():
    from bottleflip_core.throw_correction import ThrowCorrection, aim_point
    be, cli, _ = _backend()
    req0 = None
    be.plan_throw(np.array([2.2, -0.3, 0.0]), 1, SC.home_q, None)
    req0 = cli['plan_throw'].requests[0]
    assert mc.msg_to_throw_correction(req0.correction).is_zero()     # nothing learned: zeros
    be.correction = ThrowCorrection(aim_along_m=0.03, aim_lateral_m=-0.01, dw_flip_rad_s=-0.12)
    be.plan_throw(np.array([2.2, -0.3, 0.0]), 1, SC.home_q, None)
    req = cli['plan_throw'].requests[1]
    assert mc.msg_to_throw_correction(req.correction) == be.correction
    # the real target goes out; the planner applies the correction (throw_planner.corrected_inputs)
    assert np.array_equal(mc.target_from_msg(req.target), [2.2, -0.3, 0.0])
    assert np.allclose(be.last_aim, aim_point([2.2, -0.3, 0.0], be.correction))
    req.correction.dw_flip_rad_s = float('nan')
    with pytest.raises(mc.ThrowCorrectionError, match='correction: throw correction dw_flip_rad_s'):
        mc.msg_to_throw_correction(req.correction)
