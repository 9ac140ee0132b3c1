"""The tilted cap grasp across processes (issue 12): a planner node whose
planner_config asks for the cap grasped 48 deg tilted about the pad normal
plans that grasp on /plan_grasp, and /plan_throw plans the throw for the
grasp it is given (the release NLP with the tilt, the swing holding it)."""
import math

import numpy as np
import pytest

from bottleflip_core import msg_conversions as mc

TILT = math.radians(48.0)


@pytest.fixture(scope='module')
def tilted_planner(ros_module, tmp_path_factory):
    cfg = tmp_path_factory.mktemp('cfg') / 'planner_tilted.yaml'
    # the grasp section as bench/configs/planner_tilted_cap.yaml; a longer budget (the machine
    # runs other tests beside this one)
    cfg.write_text(f'grasp:\n  tilt_rad: {TILT!r}\n  tcp_below_cap_top_m: 0.005\n'
                   'throw:\n  max_plan_time_s: 60.0\n  swing_max_cpu_time_s: 6.0\n')
    ros_module.start_node('bottleflip_planner', 'planner_node', {'planner_config': str(cfg)}, name='planner')
    ros_module.wait_for_service('/plan_throw', timeout=120)
    ros_module.wait_for_service('/plan_grasp', timeout=30)
    return ros_module


def _grasp(node):
    from bottleflip_interfaces.srv import PlanGrasp
    req = PlanGrasp.Request()
    req.cap_pose.header.frame_id = 'world'
    req.cap_pose.pose.position.x, req.cap_pose.pose.position.z = 0.55, 0.19
    req.cap_pose.pose.orientation.w = 1.0
    return node.call(PlanGrasp, '/plan_grasp', req, timeout=60)


def test_plan_grasp_plans_the_configured_tilt(tilted_planner):
    from bottleflip_planner.grasp.grasp_family import site_of
    resp = _grasp(tilted_planner)
    assert resp.success is True, resp.message
    h, tilt = site_of(mc.pose_to_X(resp.bottle_in_gripper))
    assert h == pytest.approx(0.185, abs=1e-3)
    assert abs(tilt) == pytest.approx(TILT, abs=math.radians(0.5))


def test_plan_throw_plans_for_the_tilted_grasp_it_is_given(tilted_planner):
    from bottleflip_interfaces.srv import PlanThrow
    g = _grasp(tilted_planner)
    assert g.success is True, g.message
    req = PlanThrow.Request()
    req.target.header.frame_id = 'world'
    req.target.pose.position.x, req.target.pose.position.y = 2.1, 0.3
    req.target.pose.orientation.w = 1.0
    req.flips = 1
    req.start = g.post_grasp
    req.use_bottle_in_gripper = True
    req.bottle_in_gripper = g.bottle_in_gripper
    resp = tilted_planner.call(PlanThrow, '/plan_throw', req, timeout=180)
    assert resp.success is True, resp.message
    lp = resp.release.landing_point
    assert math.hypot(lp.x - 2.1, lp.y - 0.3) < 0.05
    # the release holds the bottle tilted in the gripper: its axis 48 deg off the TCP's -z
    from bottleflip_core import robot_model as rm
    from bottleflip_core.scenario import load_scenario
    import pinocchio as pin
    sc = load_scenario()
    model = rm.pinocchio_model(sc)
    data = model.createData()
    t_rel = resp.release_time.sec + resp.release_time.nanosec * 1e-9
    times = [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in resp.trajectory.points]
    k = int(np.argmin(np.abs(np.asarray(times) - t_rel)))
    assert abs(times[k] - t_rel) < 1e-3             # the release is a knot of the swing
    pin.framesForwardKinematics(model, data, np.asarray(resp.trajectory.points[k].positions, float))
    R_WG = data.oMf[model.getFrameId(rm.TCP_FRAME)].rotation
    z_B_in_G = R_WG.T @ mc.pose_to_X(resp.release.pose.pose)[:3, 2]
    assert math.degrees(math.acos(float(np.clip(-z_B_in_G[2], -1, 1)))) == pytest.approx(48.0, abs=1.0)


def test_plan_grasp_leans_to_the_targets_side(tilted_planner):
    """With a target given the tilt follows its side (grasp_family.tilt_for_target): the
    gripper leans the other way for a target at positive azimuth than at negative."""
    from bottleflip_interfaces.srv import PlanGrasp
    leans = {}
    for y in (-0.5, 0.5):
        req = PlanGrasp.Request()
        req.cap_pose.header.frame_id = 'world'
        req.cap_pose.pose.position.x, req.cap_pose.pose.position.z = 0.55, 0.19
        req.cap_pose.pose.orientation.w = 1.0
        req.use_target = True
        req.target.x, req.target.y = 2.1, y
        resp = tilted_planner.call(PlanGrasp, '/plan_grasp', req, timeout=60)
        assert resp.success is True, resp.message
        from bottleflip_planner.grasp.grasp_family import site_of
        leans[y] = site_of(mc.pose_to_X(resp.bottle_in_gripper))[1]
    assert leans[-0.5] == pytest.approx(TILT, abs=math.radians(0.5))
    assert leans[0.5] == pytest.approx(-TILT, abs=math.radians(0.5))
    req.target.y = float('nan')
    resp = tilted_planner.call(PlanGrasp, '/plan_grasp', req, timeout=60)
    assert resp.success is False and 'target' in resp.message
