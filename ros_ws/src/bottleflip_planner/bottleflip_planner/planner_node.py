"""The planner node: /plan_throw, /plan_release, /plan_swing and /plan_grasp.

A thin adapter: it declares the parameters, converts messages
(bottleflip_core.msg_conversions) and calls planner_services.PlannerServices
(the libraries behind it: throw_planner, release, swing, grasp; the lines of
its answers and a request's identified bottle are there too). Every bad
request is answered with success=false and a message naming the reason; the
node keeps serving.
"""
from __future__ import annotations

import os
import sys
import threading
import time
import traceback

import rclpy
from bottleflip_core import msg_conversions as mc
from bottleflip_core.liveliness import ALIVE_TOPICS, LEASE_S
from bottleflip_core.scenario import load_scenario
from bottleflip_core.signals import keyboard_interrupt_on_sigint
from bottleflip_interfaces.srv import PlanGrasp, PlanRelease, PlanSwing, PlanThrow
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.qos import LivelinessPolicy, QoSProfile
from std_msgs.msg import Empty
from rclpy.node import Node

from bottleflip_core.node_startup import EXIT_BAD_INPUT, bad_input_message
from bottleflip_planner.planner_config import PlannerConfigError, load_planner_config
from bottleflip_planner.planner_services import (REFUSALS, PlannerServices, bottle_estimate, describe_grasp,
                                                 describe_release, describe_swing, describe_throw, node_parameters)

# Message conversions that refuse a field (their message names it).
_BAD_FIELDS = (mc.PoseError, mc.JointStateError, mc.ThrowCorrectionError)


class PlannerNode(Node):
    def __init__(self):
        super().__init__('bottleflip_planner')
        self.declare_parameter('scenario', '', descriptor=_desc('scenario YAML ("" = packaged default)'))
        self.declare_parameter('robot_profile', '', descriptor=_desc('override of robot.profile: iiwa7 | iiwa14'))
        self.declare_parameter('planner_config', '',
                               descriptor=_desc('planner settings YAML, merged over the packaged '
                                                'bottleflip_planner/config/planner.yaml ("" = packaged)'))
        config = load_planner_config(self.get_parameter('planner_config').value or None)
        for name, default, text in node_parameters(config):
            self.declare_parameter(name, default, descriptor=_desc(text))
        config = config.with_overrides(self._float('min_target_distance_m'), self._float('max_target_distance_m'),
                                       self._float('max_plan_time_s'))
        scenario = load_scenario(self.get_parameter('scenario').value or None)
        if self.get_parameter('robot_profile').value:
            scenario = scenario.with_profile(self.get_parameter('robot_profile').value)
        self.core = PlannerServices(scenario, config)
        if self.core.envelope is not None:
            self.get_logger().info(f'targets outside the measured envelope are refused before the NLP: '
                                   f'{self.core.envelope_message}')
        else:
            self.get_logger().warn(self.core.envelope_message)
        if self.core.throw_envelope is not None:
            self.get_logger().info('targets outside the whole throw\'s measured envelope are refused by /plan_throw '
                                   f'(and /plan_release with whole_throw) before the NLPs: '
                                   f'{self.core.throw_envelope_message}')
        else:
            self.get_logger().warn(self.core.throw_envelope_message)
        if self.core.library_message:
            (self.get_logger().info if self.core.library is not None else self.get_logger().warn)(
                self.core.library_message)
        if self.core.start.error:
            self.get_logger().error(f'default post-grasp configuration unavailable: {self.core.start.error}')
        if self.get_parameter('warm_up').value:
            try:
                self.get_logger().info(f'warm-up throw planned in {self.core.warm_up():.2f} s')
            except Exception as e:  # noqa: BLE001 - a failed warm-up must not stop the node
                self.get_logger().warn(f'warm-up plan failed: {e}')
        # Advertised only now, so that a visible service is a ready one.
        self.create_service(PlanThrow, 'plan_throw', self.on_plan_throw)
        self.create_service(PlanRelease, 'plan_release', self.on_plan_release)
        self.create_service(PlanSwing, 'plan_swing', self.on_plan_swing)
        self.create_service(PlanGrasp, 'plan_grasp', self.on_plan_grasp)
        # Liveliness only, never published: the executive notices within ~1 s when this node dies
        # (bottleflip_core/liveliness.py). Created last: alive means started and serving.
        self.create_publisher(Empty, ALIVE_TOPICS['planner'], QoSProfile(
            depth=1, liveliness=LivelinessPolicy.AUTOMATIC, liveliness_lease_duration=Duration(seconds=LEASE_S)))
        self.get_logger().info(f'planner ready (profile {scenario.profile_name}, settings {config.source}): '
                               '/plan_throw /plan_release /plan_swing /plan_grasp')

    def _float(self, name) -> float:
        return float(self.get_parameter(name).value)

    # ---- services: each fills `resp` from the core's answer ---------------
    def on_plan_throw(self, req, resp):
        def run():
            plan = self.core.plan_throw(mc.target_from_msg(req.target), req.flips, mc.joint_state_to_q(req.start),
                                        mc.bottle_in_gripper_from_request(req),
                                        mc.msg_to_throw_correction(req.correction),
                                        bottle_estimate(req.use_bottle_estimate, req.bottle_mass_kg,
                                                        req.bottle_com_z_m, req.plan_water,
                                                        req.bottle_fill_fraction))
            resp.release_solve_time = plan.info['release_solve_time']
            resp.swing_solve_time = plan.info['swing_solve_time']
            resp.release = mc.release_to_msg(plan.release)
            resp.trajectory = mc.traj_to_msg(plan.swing.traj)
            resp.release_time = mc.sec_to_duration(plan.t_release)
            return describe_throw(plan)
        return self._serve('plan_throw', run, resp)

    def on_plan_release(self, req, resp):
        def run():
            # The arm-aware planner: the same first stage /plan_throw uses.
            rs = self.core.plan_release(mc.target_from_msg(req.target), req.flips, whole_throw=bool(req.whole_throw))
            resp.release = mc.release_to_msg(rs)
            return describe_release(rs)
        return self._serve('plan_release', run, resp)

    def on_plan_swing(self, req, resp):
        def run():
            # req.release is the free flight wanted; the core commands the arm for it
            plan = self.core.plan_swing(mc.msg_to_release(req.release), mc.joint_state_to_q(req.start),
                                        mc.bottle_in_gripper_from_request(req))
            resp.trajectory = mc.traj_to_msg(plan.traj)
            resp.release_time = mc.sec_to_duration(plan.t_release)
            return describe_swing(plan)
        return self._serve('plan_swing', run, resp)

    def on_plan_grasp(self, req, resp):
        def run():
            target = mc.np3(req.target) if req.use_target else None   # checked by plan_grasp
            g = self.core.plan_grasp(mc.workspace_pose_stamped_to_X(req.cap_pose, 'cap_pose'),
                                    mc.joint_state_to_q(req.start), target)
            resp.trajectory = mc.traj_to_msg(g.traj)
            resp.gripper_events = mc.gripper_events_to_msgs(g.gripper_events)
            resp.post_grasp = mc.q_to_joint_state(g.q_post_grasp)
            resp.bottle_in_gripper = mc.X_to_pose(g.X_GB)
            return describe_grasp(g)
        return self._serve('plan_grasp', run, resp)

    def _serve(self, name, run, resp):
        """Run one request: success with run()'s message, or a refusal / internal error."""
        t0 = time.perf_counter()
        try:
            resp.message = run()
            resp.success = True
        except REFUSALS + _BAD_FIELDS as e:
            resp.success, resp.message = False, f'{name} refused: {e}'
        except Exception as e:  # noqa: BLE001 - never crash the node on a request
            resp.success, resp.message = False, f'{name} internal error: {e!r}'
            self.get_logger().error(traceback.format_exc())
        resp.solve_time = time.perf_counter() - t0
        # rclpy fixes a call site's severity on first use: one call per severity.
        text = f'{resp.message} ({resp.solve_time * 1e3:.0f} ms)'
        if resp.success:
            self.get_logger().info(text)
        else:
            self.get_logger().warn(text)
        return resp


def _desc(text):
    return ParameterDescriptor(description=text)


def main(args=None):
    """Serve on a daemon thread; the main thread only waits for Ctrl-C. An
    IPOPT solve cannot be interrupted from Python (CasADi swallows a SIGINT
    inside a solve and the plan goes on: 57 s measured), so on SIGINT the
    process exits at once and a running solve is abandoned. It always exits
    without the interpreter's teardown: that takes ~1.4 s inside a solve
    (bench/sigint_stop_times.py), and after the node was destroyed it aborted
    the process ("terminate called without an active exception", exit code
    134 instead of 0: a supervisor took the stop for a crash)."""
    keyboard_interrupt_on_sigint()     # else only rclpy's handler ran: exit after the solve
    rclpy.init(args=args)
    failed = []      # (exit code, what to write on stderr)

    def serve():
        node = None
        try:
            node = PlannerNode()
            rclpy.spin(node)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except Exception as exc:  # noqa: BLE001 - reported, and the process exits with an error
            msg = bad_input_message(exc, (PlannerConfigError,))
            failed.append((1, traceback.format_exc()) if msg is None
                          else (EXIT_BAD_INPUT, f'bottleflip_planner: {msg}\n'))
        finally:
            if node is not None and rclpy.ok():
                node.destroy_node()

    worker = threading.Thread(target=serve, name='planner', daemon=True)
    worker.start()
    try:
        while worker.is_alive():
            worker.join(0.2)
    except KeyboardInterrupt:
        sys.stderr.write(f'[planner_node] Ctrl-C at {time.time():.3f}: exiting, a running solve is abandoned\n')
    finally:
        rclpy.try_shutdown()
    worker.join(0.2)
    if failed:
        sys.stderr.write(failed[0][1])
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(failed[0][0] if failed else 0)


if __name__ == '__main__':
    main()
