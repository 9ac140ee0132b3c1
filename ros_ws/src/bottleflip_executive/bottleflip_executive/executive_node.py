"""The executive node: /throw runs a whole throw through the other nodes.

observe -> perceive -> plan grasp -> grasp + lift -> plan throw -> swing with
timed release -> wait for the outcome -> report. The state machine is
throw_sequence.run_throw (shared with the in-process campaigns); this node is
its ROS backend: service clients for /sim/reset, /sim/execute_trajectory,
/plan_grasp, /plan_throw, and the /perception/detection topic. The current
phase is published on /executive/phase (latched).
"""
from __future__ import annotations

import threading
import time

import numpy as np
import rclpy
from bottleflip_interfaces.msg import CapDetection, GripperEvent, ThrowOutcome
from bottleflip_interfaces.srv import ExecuteTrajectory, PlanGrasp, PlanThrow, ResetScene, Throw
from bottleflip_core import msg_conversions as mc
from bottleflip_core.scenario import ARM_JOINT_NAMES, load_scenario
from geometry_msgs.msg import PoseStamped
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from bottleflip_planner.kinematics.joint_move import joint_move
from bottleflip_executive.throw_sequence import CapEstimate, PhaseFailed, SequenceOptions, ThrowRequest, run_throw

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


class _Plan:
    """A throw plan as the sequencer sees it."""

    def __init__(self, resp):
        self.resp = resp
        self.release = resp.release
        self.info = {'solve_time': resp.solve_time, 'release_solve_time': resp.release_solve_time,
                     'swing_solve_time': resp.swing_solve_time}


class RosBackend:
    """Carries out the sequencer's steps through the other nodes' services."""

    def __init__(self, node: 'ExecutiveNode'):
        self.n = node

    # -- helpers ---------------------------------------------------------
    def _call(self, client, req, timeout, phase, what):
        # Discovery of a service advertised late can take seconds on the SHM transport.
        if not client.wait_for_service(timeout_sec=min(timeout, 30.0)):
            raise PhaseFailed(phase, f'{what}: service {client.srv_name} not available')
        done = threading.Event()
        fut = client.call_async(req)
        fut.add_done_callback(lambda _f: done.set())
        if not done.wait(timeout):
            client.remove_pending_request(fut)
            raise PhaseFailed(phase, f'{what}: no answer from {client.srv_name} within {timeout:.0f} s')
        if fut.exception() is not None:
            raise PhaseFailed(phase, f'{what}: {fut.exception()!r}')
        return fut.result()

    def _timeout(self, name):
        return float(self.n.get_parameter(f'timeout_{name}_s').value)

    def _joint_state(self) -> JointState:
        js = self.n.latest_joint_state
        if js is None:
            raise PhaseFailed(self.n.phase, 'no /joint_states received from the simulator')
        return js

    # -- steps -------------------------------------------------------------
    def reset(self, request: ThrowRequest) -> dict:
        req = ResetScene.Request()
        req.randomize_bottle = bool(request.randomize_bottle)
        req.seed = int(request.seed)
        # Always explicit: an all-zero pose would leave the sim's target where the last throw put it.
        p = self.n.scenario.p_W_target if request.p_W_target is None else request.p_W_target
        req.target_pose.position = mc.point(p)
        req.target_pose.orientation.w = 1.0
        resp = self._call(self.n.cli_reset, req, self._timeout('reset'), 'reset', 'scene reset')
        if not resp.success:
            raise PhaseFailed('reset', f'scene reset refused: {resp.message}')
        self.n.wait_for_fresh_joint_state()
        return {'message': resp.message}

    def current_q(self) -> np.ndarray:
        js = self._joint_state()
        return np.array([js.position[list(js.name).index(j)] for j in ARM_JOINT_NAMES])

    def move_to_observe(self) -> None:
        q = self.current_q()
        home = self.n.scenario.home_q
        if np.max(np.abs(q - home)) > 0.01:
            sc = self.n.scenario
            tr = joint_move(ARM_JOINT_NAMES, q, home, sc.velocity_limits, sc.acceleration_limits, 0.4)
            self._execute(tr, [], False, 'observe', self._timeout('grasp'))
        self.n.observe_since = self.n.sim_now()

    def perceive(self) -> CapEstimate:
        det = self.n.wait_for_detection(self._timeout('perceive'))
        if det is None:
            return CapEstimate(False, f'no /perception/detection newer than the arm\'s stop within '
                                      f'{self._timeout("perceive"):.0f} s (is the perception node running?)')
        if det.status != CapDetection.OK:
            return CapEstimate(False, f'perception: {det.message}')
        p = det.cap.pose.position
        cov = np.array(det.cap.covariance, float).reshape(6, 6)[:3, :3]
        return CapEstimate(True, det.message, np.array([p.x, p.y, p.z]), mc.np3(det.axis), cov)

    def plan_grasp(self, cap: CapEstimate, q_start):
        req = PlanGrasp.Request()
        req.cap_pose.header.frame_id = 'world'
        z = cap.axis_W / np.linalg.norm(cap.axis_W)
        X = np.eye(4)
        # Orientation with z along the bottle axis (the planner reads the axis from it).
        x = np.cross([0.0, 1.0, 0.0], z)
        if np.linalg.norm(x) < 1e-6:
            x = np.array([1.0, 0.0, 0.0])
        x /= np.linalg.norm(x)
        X[:3, :3] = np.column_stack([x, np.cross(z, x), z])
        X[:3, 3] = cap.p_W_cap
        req.cap_pose.pose = mc.X_to_pose(X)
        req.start = JointState(name=list(ARM_JOINT_NAMES), position=[float(v) for v in q_start])
        resp = self._call(self.n.cli_plan_grasp, req, self._timeout('plan'), 'plan_grasp', 'grasp planning')
        if not resp.success:
            raise PhaseFailed('plan_grasp', resp.message)
        return resp

    def execute_grasp(self, grasp_resp) -> None:
        r = self._execute_msg(grasp_resp.trajectory, grasp_resp.gripper_events, False, 'grasp',
                              self._timeout('grasp'))
        if not r.success:
            raise PhaseFailed('grasp', f'grasp execution failed: {r.message}')

    def plan_throw(self, p_W_target, flips, q_start):
        req = PlanThrow.Request()
        req.target.header.frame_id = 'world'
        p = self.n.scenario.p_W_target if p_W_target is None else p_W_target
        req.target.pose.position = mc.point(p)
        req.target.pose.orientation.w = 1.0
        req.flips = int(flips)
        req.start = JointState(name=list(ARM_JOINT_NAMES), position=[float(v) for v in q_start])
        resp = self._call(self.n.cli_plan_throw, req, self._timeout('plan'), 'plan_throw', 'throw planning')
        if not resp.success:
            raise PhaseFailed('plan_throw', resp.message)
        return _Plan(resp)

    def execute_throw(self, plan: _Plan, release_lead_s: float):
        t_rel = mc.duration_to_sec(plan.resp.release_time)
        ev = GripperEvent()
        ev.time_from_start = mc.sec_to_duration(max(0.0, t_rel - release_lead_s))
        ev.command = GripperEvent.OPEN
        ev.width_m = float(self.n.get_parameter('release_open_width_m').value)
        ev.is_release = True
        r = self._execute_msg(plan.resp.trajectory, [ev], True, 'swing', self._timeout('swing'))
        if not r.success and not r.outcome.failure_reason:
            raise PhaseFailed('swing', f'swing execution failed: {r.message}')
        return _Execution(r)

    def _execute(self, traj, events, is_throw, phase, timeout):
        return self._execute_msg(mc.traj_to_msg(traj), mc.gripper_events_to_msgs(events), is_throw, phase, timeout)

    def _execute_msg(self, traj_msg, events, is_throw, phase, timeout):
        req = ExecuteTrajectory.Request()
        req.trajectory = traj_msg
        req.gripper_events = list(events)
        req.is_throw = bool(is_throw)
        return self._call(self.n.cli_execute, req, timeout, phase, 'trajectory execution')


class _Execution:
    def __init__(self, resp):
        self.resp = resp
        self.outcome = resp.outcome


class ExecutiveNode(Node):
    def __init__(self):
        super().__init__('bottleflip_executive')
        d = _desc
        self.declare_parameter('scenario', '', descriptor=d('scenario YAML ("" = packaged default)'))
        self.declare_parameter('perceive_attempts', 3, descriptor=d('perception tries before giving up'))
        self.declare_parameter('release_lead_s', -1.0,
                               descriptor=d('open command this long before the planned release, s '
                                            '(-1 = scenario gripper.release_latency_s)'))
        self.declare_parameter('release_open_width_m', 0.06, descriptor=d('finger opening at release, m'))
        self.declare_parameter('max_cap_std_m', 0.005, descriptor=d('refuse cap estimates less certain than this, m'))
        for name, default in (('reset', 20.0), ('perceive', 15.0), ('plan', 30.0), ('grasp', 120.0),
                              ('swing', 180.0)):
            self.declare_parameter(f'timeout_{name}_s', default, descriptor=d(f'wall-clock timeout of {name}, s'))

        self.scenario = load_scenario(self.get_parameter('scenario').value or None)
        self.cb = ReentrantCallbackGroup()
        self.throw_lock = threading.Lock()
        self.phase = 'idle'
        self.latest_joint_state = None
        self._js_event = threading.Event()
        self._det_cond = threading.Condition()
        self.latest_detection = None
        self.observe_since = None

        self.pub_phase = self.create_publisher(String, '/executive/phase', LATCHED)
        self.pub_outcome = self.create_publisher(ThrowOutcome, '/executive/throw_outcome', 10)
        self.create_subscription(JointState, '/joint_states', self._on_js, qos_profile_sensor_data,
                                 callback_group=self.cb)
        self.create_subscription(CapDetection, '/perception/detection', self._on_det, 10, callback_group=self.cb)
        self.cli_reset = self.create_client(ResetScene, '/sim/reset', callback_group=self.cb)
        self.cli_execute = self.create_client(ExecuteTrajectory, '/sim/execute_trajectory', callback_group=self.cb)
        self.cli_plan_grasp = self.create_client(PlanGrasp, '/plan_grasp', callback_group=self.cb)
        self.cli_plan_throw = self.create_client(PlanThrow, '/plan_throw', callback_group=self.cb)
        self.create_service(Throw, '/throw', self.on_throw, callback_group=MutuallyExclusiveCallbackGroup())
        self._publish_phase('idle')
        self.get_logger().info('executive ready: call /throw (bottleflip_interfaces/srv/Throw)')

    # -- inputs ----------------------------------------------------------------
    def _on_js(self, msg):
        self.latest_joint_state = msg
        self._js_event.set()

    def _on_det(self, msg):
        with self._det_cond:
            self.latest_detection = msg
            self._det_cond.notify_all()

    def sim_now(self) -> float:
        js = self.latest_joint_state
        return 0.0 if js is None else js.header.stamp.sec + js.header.stamp.nanosec * 1e-9

    def wait_for_fresh_joint_state(self, timeout=5.0):
        self._js_event.clear()
        self._js_event.wait(timeout)

    def wait_for_detection(self, timeout):
        """A detection whose image was taken after the arm came to rest."""
        since = self.observe_since or 0.0
        end = time.monotonic() + timeout
        with self._det_cond:
            while True:
                d = self.latest_detection
                if d is not None and d.header.stamp.sec + d.header.stamp.nanosec * 1e-9 > since:
                    self.observe_since = d.header.stamp.sec + d.header.stamp.nanosec * 1e-9
                    return d
                left = end - time.monotonic()
                if left <= 0:
                    return None
                self._det_cond.wait(min(left, 0.2))

    def _publish_phase(self, phase):
        self.phase = phase
        self.pub_phase.publish(String(data=phase))
        if phase not in ('idle',):
            self.get_logger().info(f'phase: {phase}')

    # -- the service -------------------------------------------------------------
    def on_throw(self, req, resp):
        if not self.throw_lock.acquire(blocking=False):
            resp.success, resp.message, resp.phase = False, 'a throw is already running', self.phase
            return resp
        try:
            return self._throw(req, resp)
        finally:
            self.throw_lock.release()
            self._publish_phase('idle')

    def _throw(self, req, resp):
        target = None
        if req.target.header.frame_id:
            if req.target.header.frame_id != 'world':
                resp.success = False
                resp.message = f"target.header.frame_id: unknown frame '{req.target.header.frame_id}', expected 'world'"
                resp.phase = 'reset'
                return resp
            p = req.target.pose.position
            target = np.array([p.x, p.y, p.z])
            if not np.all(np.isfinite(target)):
                resp.success, resp.message, resp.phase = False, 'target.pose.position: NaN or infinity', 'reset'
                return resp
        lead = float(self.get_parameter('release_lead_s').value)
        if lead < 0:
            lead = float(self.scenario.gripper.get('release_latency_s', 0.0))
        opts = SequenceOptions(perceive_attempts=int(self.get_parameter('perceive_attempts').value),
                               release_lead_s=lead, max_cap_std_m=float(self.get_parameter('max_cap_std_m').value))
        request = ThrowRequest(p_W_target=target, flips=int(req.flips), reset_scene=bool(req.reset_scene),
                               randomize_bottle=bool(req.randomize_bottle), seed=int(req.seed))
        self.get_logger().info(f'throw requested: target {"default" if target is None else target.round(3).tolist()}, '
                               f'flips {req.flips}, reset {req.reset_scene}, seed {req.seed}')
        rep = run_throw(RosBackend(self), request, opts, on_phase=self._publish_phase)
        resp.success = rep.success
        resp.message = rep.message
        resp.phase = rep.phase
        if rep.outcome is not None:
            resp.outcome = rep.outcome
            self.pub_outcome.publish(rep.outcome)
        if rep.cap is not None and rep.cap.p_W_cap is not None:
            resp.cap_pose = PoseStamped()
            resp.cap_pose.header.frame_id = 'world'
            resp.cap_pose.pose.position = mc.point(rep.cap.p_W_cap)
            resp.cap_pose.pose.orientation.w = 1.0
        if rep.release_planned is not None:
            resp.release_planned = rep.release_planned
        resp.phase_names = list(rep.phase_durations)
        resp.phase_durations = [float(v) for v in rep.phase_durations.values()]
        resp.total_time = rep.total_time
        text = f'throw {"succeeded" if rep.success else "failed"} in {rep.total_time:.1f} s: {rep.message}'
        if rep.success:
            self.get_logger().info(text)
        else:
            self.get_logger().warn(text)
        return resp


def _desc(text):
    from rcl_interfaces.msg import ParameterDescriptor
    return ParameterDescriptor(description=text)


def main(args=None):
    rclpy.init(args=args)
    node = None
    try:
        node = ExecutiveNode()
        ex = MultiThreadedExecutor(num_threads=4)
        ex.add_node(node)
        ex.spin()
    except KeyboardInterrupt:
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
