"""The planner node: /plan_throw, /plan_release, /plan_swing and /plan_grasp.

A thin adapter: it converts messages, checks the request, and calls the
libraries (release.py, swing.py, grasp.py). Every bad request is answered with
success=false and a message naming the reason; the node keeps serving.
"""
from __future__ import annotations

import math
import time
import traceback

import numpy as np
import rclpy
from bottleflip_interfaces.srv import PlanGrasp, PlanRelease, PlanSwing, PlanThrow
from bottleflip_core import msg_conversions as mc
from bottleflip_core.scenario import ARM_JOINT_NAMES, load_scenario
from rclpy.node import Node
from sensor_msgs.msg import JointState

from bottleflip_core import targets
from bottleflip_planner.grasp.grasp_plan import GraspInfeasible, plan_grasp
from bottleflip_planner.release.flight_nlp import ReleaseInfeasible
from bottleflip_planner.release.arm_nlp import plan_release_arm
from bottleflip_planner.release.residual import ReleaseResidual, commanded_release
from bottleflip_planner.swing.swing_nlp import SwingInfeasible, default_X_GB, plan_swing
from bottleflip_planner.throw_planner import ThrowInfeasible, plan_throw

WORLD_FRAME = 'world'


class RequestError(ValueError):
    """A request field that cannot be used."""


def joint_state_to_q(js: JointState, field: str = 'start') -> np.ndarray | None:
    """Arm joint positions from a JointState (extra joints, e.g. fingers, ignored).
    Empty message -> None. Raises RequestError on missing joints or NaN."""
    if not js.name and not js.position:
        return None
    if len(js.name) != len(js.position):
        raise RequestError(f'{field}: {len(js.name)} names but {len(js.position)} positions')
    missing = [j for j in ARM_JOINT_NAMES if j not in js.name]
    if missing:
        raise RequestError(f'{field}: missing arm joints {missing}')
    q = np.array([js.position[js.name.index(j)] for j in ARM_JOINT_NAMES], float)
    if not np.all(np.isfinite(q)):
        raise RequestError(f'{field}: joint positions contain NaN or infinity')
    return q


class PlannerNode(Node):
    def __init__(self):
        super().__init__('bottleflip_planner')
        self.declare_parameter('scenario', '', descriptor=_desc('scenario YAML ("" = packaged default)'))
        self.declare_parameter('robot_profile', '', descriptor=_desc('override of robot.profile: iiwa7 | iiwa14'))
        self.declare_parameter('min_target_distance_m', targets.MIN_TARGET_DISTANCE_M,
                               descriptor=_desc('targets closer to the base are refused, m'))
        self.declare_parameter('max_target_distance_m', targets.MAX_TARGET_DISTANCE_M,
                               descriptor=_desc('targets farther from the base are refused, m'))
        self.declare_parameter('warm_up', True, descriptor=_desc('solve one throw at start-up (builds the NLPs)'))
        self.declare_parameter('max_plan_time_s', 20.0,
                               descriptor=_desc('wall-time budget of one /plan_throw over its attempts, s'))

        path = self.get_parameter('scenario').value or None
        self.scenario = load_scenario(path)
        prof = self.get_parameter('robot_profile').value
        if prof:
            self.scenario = self.scenario.with_profile(prof)
        self.default_start = None  # post-grasp configuration for the default bottle placement

        self._init_default_start()
        if self.get_parameter('warm_up').value:
            self._warm_up()
        # Advertised only now, so that a visible service is a ready one.
        self.create_service(PlanThrow, '/plan_throw', self.on_plan_throw)
        self.create_service(PlanRelease, '/plan_release', self.on_plan_release)
        self.create_service(PlanSwing, '/plan_swing', self.on_plan_swing)
        self.create_service(PlanGrasp, '/plan_grasp', self.on_plan_grasp)
        self.get_logger().info(
            f'planner ready (profile {self.scenario.profile_name}): /plan_throw /plan_release /plan_swing /plan_grasp')

    # ------------------------------------------------------------------
    def _init_default_start(self):
        b = self.scenario.bottle
        p_cap = self.scenario.p_W_start + np.array([0, 0, b['cap_z_m'] + b['cap_length_m'] / 2])
        try:
            g = plan_grasp(self.scenario, p_cap, self.scenario.home_q)
            self.default_start = g.q_post_grasp
            self.default_X_GB = g.X_GB
        except GraspInfeasible as e:
            self.get_logger().error(f'default post-grasp configuration unavailable: {e}')
            self.default_start = self.scenario.home_q.copy()
            self.default_X_GB = default_X_GB()

    def _warm_up(self):
        t0 = time.perf_counter()
        try:
            plan_throw(self.scenario, self.scenario.p_W_target, 1, self.default_start, self.default_X_GB)
            self.get_logger().info(f'warm-up throw planned in {time.perf_counter() - t0:.2f} s')
        except Exception as e:  # noqa: BLE001 - a failed warm-up must not stop the node
            self.get_logger().warn(f'warm-up plan failed: {e}')

    def _target(self, req_target, field='target') -> np.ndarray:
        fid = req_target.header.frame_id
        if fid != WORLD_FRAME:
            raise RequestError(f"{field}.header.frame_id: unknown frame '{fid}', expected '{WORLD_FRAME}'")
        try:
            X = mc.pose_to_X(req_target.pose, f'{field}.pose')
        except mc.PoseError as e:
            raise RequestError(str(e)) from None
        p = X[:3, 3]
        try:
            targets.check_target(p, self.get_parameter('min_target_distance_m').value,
                                 self.get_parameter('max_target_distance_m').value)
        except targets.TargetError as e:
            raise RequestError(str(e)) from None
        return p

    @staticmethod
    def _flips(n) -> int:
        if not 1 <= n <= 3:
            raise RequestError(f'flips: {n} not in [1, 3]')
        return int(n)

    # ------------------------------------------------------------------
    def on_plan_release(self, req, resp):
        t0 = time.perf_counter()
        try:
            p = self._target(req.target)
            # The arm-aware planner: the same first stage /plan_throw uses.
            rs = plan_release_arm(self.scenario, p, self._flips(req.flips))
            resp.release = mc.release_to_msg(rs)
            resp.success = True
            resp.message = (f'release planned: flight {rs.flight_time:.3f} s, impact angle '
                            f'{math.degrees(rs.impact_angle):.1f} deg')
        except (RequestError, ReleaseInfeasible) as e:
            resp.success, resp.message = False, f'plan_release refused: {e}'
        except Exception as e:  # noqa: BLE001 - never crash the node on a request
            resp.success, resp.message = False, f'plan_release internal error: {e!r}'
            self.get_logger().error(traceback.format_exc())
        resp.solve_time = time.perf_counter() - t0
        self._log(resp.success, resp.message, resp.solve_time)
        return resp

    def on_plan_swing(self, req, resp):
        t0 = time.perf_counter()
        try:
            rs = mc.msg_to_release(req.release)
            q0 = joint_state_to_q(req.start)
            # rs is the free flight wanted; the arm holds the bottle at the commanded state
            rs_cmd = commanded_release(rs, ReleaseResidual.from_scenario(self.scenario))
            plan = plan_swing(self.scenario, self.default_start if q0 is None else q0, rs_cmd,
                              self.default_X_GB)
            resp.trajectory = mc.traj_to_msg(plan.traj)
            resp.release_time = mc.sec_to_duration(plan.t_release)
            resp.success, resp.message = True, f'swing planned: release at {plan.t_release:.3f} s'
        except (RequestError, mc.PoseError, SwingInfeasible) as e:
            resp.success, resp.message = False, f'plan_swing refused: {e}'
        except Exception as e:  # noqa: BLE001
            resp.success, resp.message = False, f'plan_swing internal error: {e!r}'
            self.get_logger().error(traceback.format_exc())
        resp.solve_time = time.perf_counter() - t0
        self._log(resp.success, resp.message, resp.solve_time)
        return resp

    def on_plan_throw(self, req, resp):
        t0 = time.perf_counter()
        try:
            p = self._target(req.target)
            flips = self._flips(req.flips)
            q0 = joint_state_to_q(req.start)
            plan = plan_throw(self.scenario, p, flips, self.default_start if q0 is None else q0,
                              self.default_X_GB, max_time_s=float(self.get_parameter('max_plan_time_s').value))
            rs, sw = plan.release, plan.swing
            resp.release_solve_time = plan.info['release_solve_time']
            resp.swing_solve_time = plan.info['swing_solve_time']
            resp.release = mc.release_to_msg(rs)
            resp.trajectory = mc.traj_to_msg(sw.traj)
            resp.release_time = mc.sec_to_duration(sw.t_release)
            resp.success = True
            resp.message = (f'throw planned ({plan.info["attempt"]}): release at {sw.t_release:.3f} s, flight '
                            f'{rs.flight_time:.3f} s, impact angle {math.degrees(rs.impact_angle):.1f} deg, '
                            f'tolerates +-{rs.release_time_tolerance * 1e3:.1f} ms / +-{rs.velocity_tolerance:.3f} m/s')
        except (RequestError, ThrowInfeasible, targets.TargetError) as e:
            resp.success, resp.message = False, f'plan_throw refused: {e}'
        except Exception as e:  # noqa: BLE001
            resp.success, resp.message = False, f'plan_throw internal error: {e!r}'
            self.get_logger().error(traceback.format_exc())
        resp.solve_time = time.perf_counter() - t0
        self._log(resp.success, resp.message, resp.solve_time)
        return resp

    def on_plan_grasp(self, req, resp):
        t0 = time.perf_counter()
        try:
            fid = req.cap_pose.header.frame_id
            if fid != WORLD_FRAME:
                raise RequestError(f"cap_pose.header.frame_id: unknown frame '{fid}', expected '{WORLD_FRAME}'")
            try:
                X = mc.pose_to_X(req.cap_pose.pose, 'cap_pose.pose')
            except mc.PoseError as e:
                raise RequestError(str(e)) from None
            q0 = joint_state_to_q(req.start)
            g = plan_grasp(self.scenario, X[:3, 3], self.scenario.home_q if q0 is None else q0,
                           axis_W=X[:3, 2])
            resp.trajectory = mc.traj_to_msg(g.traj)
            resp.gripper_events = mc.gripper_events_to_msgs(g.gripper_events)
            resp.post_grasp = JointState(name=list(ARM_JOINT_NAMES), position=[float(v) for v in g.q_post_grasp])
            resp.success = True
            resp.message = f'grasp planned: {g.traj.duration:.2f} s, close at {g.t_close:.2f} s'
        except (RequestError, GraspInfeasible) as e:
            resp.success, resp.message = False, f'plan_grasp refused: {e}'
        except Exception as e:  # noqa: BLE001
            resp.success, resp.message = False, f'plan_grasp internal error: {e!r}'
            self.get_logger().error(traceback.format_exc())
        resp.solve_time = time.perf_counter() - t0
        self._log(resp.success, resp.message, resp.solve_time)
        return resp

    def _log(self, ok, message, dt):
        # rclpy fixes a call site's severity on first use: one call per severity.
        text = f'{message} ({dt * 1e3:.0f} ms)'
        if ok:
            self.get_logger().info(text)
        else:
            self.get_logger().warn(text)


def _desc(text):
    from rcl_interfaces.msg import ParameterDescriptor
    return ParameterDescriptor(description=text)


def main(args=None):
    rclpy.init(args=args)
    node = None
    try:
        node = PlannerNode()
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
