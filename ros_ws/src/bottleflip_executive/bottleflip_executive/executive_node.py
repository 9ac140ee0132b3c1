"""The executive node: /throw runs a whole throw through the other nodes.

check target (/plan_release, before anything moves) -> reset -> observe ->
perceive -> plan grasp -> grasp + lift -> plan throw -> swing with timed
release -> wait for the outcome -> report. The state machine is
throw_sequence.run_throw (shared with the in-process campaigns), its steps
here ros_backend.RosBackend: service clients for /sim/reset,
/sim/execute_trajectory, /plan_release, /plan_grasp, /plan_throw, and the /joint_states and
/perception/detection topics. This node declares the parameters, converts
the /throw request and answer, and publishes the current phase on
/executive/phase (latched) and each outcome on /executive/throw_outcome;
for the viewers (bottleflip_viz) also the throw's target platform
(/executive/target) and its plan (/executive/planned_swing,
/executive/planned_release), all latched. A /throw with record_dir is
recorded as a bag by the recorder node (recorder/start, recorder/stop).

Learning from misses (issue 14; parameter `learn`): the swing asks the sim
for two scene-camera frames just before the planned impact
(ExecuteTrajectory.scene_camera_times; impact_view.py: the flip error), after
the throw the scene camera is rendered again (/scene_camera/render) and the
landed bottle found in its depth image; the throw correction
(throw_learning.py: aim and release-residual flip rate) is updated from these
views alone; the next /plan_throw carries it. The
learner's state is kept in `learning_state_file` (JSON, loaded at start-up),
published on /executive/throw_correction (latched) and reset by
/executive/reset_learning (std_srvs/Trigger). The correction is held for one
bottle: reset it when the bottle changes.

One throw at a time: a /throw while one runs is answered at once with
success=false, phase "busy" and what runs (no queue); the running throw owns
the simulator's scene under this node's name (bottleflip_sim/scene_owner.py)
and gives it back when it ends.
"""
from __future__ import annotations

import threading
import time

import rclpy
from bottleflip_core import msg_conversions as mc
from bottleflip_core.request_limits import check_throw_request
from bottleflip_core.scenario import load_scenario
from bottleflip_interfaces.msg import CapDetection, ThrowCorrection, ThrowOutcome
from bottleflip_interfaces.msg import ReleaseState
from bottleflip_interfaces.srv import (ExecuteTrajectory, PlanGrasp, PlanRelease, PlanThrow, ResetScene,
                                       StartRecording, Throw)
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.duration import Duration
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import (DurabilityPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Empty, String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from bottleflip_core.liveliness import ALIVE_TOPICS, LEASE_S
from bottleflip_core.ros_executor import SteadyMultiThreadedExecutor
from bottleflip_executive.dependency_watch import DependencyWatch

from bottleflip_planner.planner_config import default_planner_config
from bottleflip_executive.ros_backend import RosBackend, RosInputs, call_and_wait
from bottleflip_executive.throw_learning import LearningSession
from bottleflip_executive.throw_sequence import PhaseFailed, SequenceOptions, ThrowRequest, run_throw

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Back-stops for a live node not answering (a dead one fails the phase in ~2.5 s, dependency_watch).
TIMEOUTS_S = {'reset': 20.0, 'perceive': 15.0, 'plan': 60.0, 'grasp': 120.0, 'swing': 180.0}
_OPTS = SequenceOptions()   # the defaults of the sequence parameters
PARAMETERS = (   # name, default, description
    ('scenario', '', 'scenario YAML ("" = packaged default)'),
    ('perceive_attempts', _OPTS.perceive_attempts, 'perception tries before giving up'),
    ('release_lead_s', -1.0, 'open command this long before the planned release, s '
                             '(-1 = scenario gripper.release_latency_s)'),
    ('release_open_width_m', _OPTS.release_open_width_m, 'finger opening at release, m'),
    ('max_cap_std_m', _OPTS.max_cap_std_m, 'refuse cap estimates less certain than this, m'),
    ('learn', False, 'learn from misses: after each throw the scene camera sees the landing and the throw '
                     'correction (aim, spin) for the next throw is updated'),
    ('learning_state_file', '', 'JSON file the learned correction is kept in and loaded from at start-up '
                                '("" = not persisted)'),
    ('identify_payload', False, 'after the grasp, hold the bottle still in three wrist orientations, identify its '
                                'mass and COM height from the joint torques (/joint_states effort) and plan the '
                                'throw with them'),
    ('plan_water', False, 'with identify_payload: plan with the water sliding, at the fill the identified mass '
                          'gives'),
    ('calibrate_gripper', False, "at the start of the grasp, close the fingers part way and open them again, "
                                 "time their response from /joint_states and release with the measured lead "
                                 "instead of release_lead_s"),
)


class ExecutiveNode(Node):
    def __init__(self):
        super().__init__('bottleflip_executive')
        for name, default, text in PARAMETERS:
            self.declare_parameter(name, default, descriptor=_desc(text))
        for name, default in TIMEOUTS_S.items():
            self.declare_parameter(f'timeout_{name}_s', default, descriptor=_desc(f'wall-clock timeout of {name}, s'))

        self.scenario = load_scenario(self.get_parameter('scenario').value or None)
        self.throw_lock = threading.Lock()
        self.phase = 'idle'
        self.throw_started = 0.0     # wall time the running throw started
        self.throw_count = 0
        self.inputs = RosInputs()
        cb = ReentrantCallbackGroup()
        self.pub_phase = self.create_publisher(String, 'executive/phase', LATCHED)
        self.pub_outcome = self.create_publisher(ThrowOutcome, 'executive/throw_outcome', 10)
        self.pub_target = self.create_publisher(PoseStamped, 'executive/target', LATCHED)
        self.pub_swing = self.create_publisher(JointTrajectory, 'executive/planned_swing', LATCHED)
        self.pub_release = self.create_publisher(ReleaseState, 'executive/planned_release', LATCHED)
        self.create_subscription(JointState, 'joint_states', self.inputs.on_joint_state, qos_profile_sensor_data,
                                 callback_group=cb)
        self.create_subscription(CapDetection, 'perception/detection', self.inputs.on_detection_with_info, 10,
                                 callback_group=cb)
        # Relative names (namespaceable); resolved so that messages name the full service.
        def client(srv, name):
            return self.create_client(srv, self.resolve_service_name(name), callback_group=cb)
        self.clients_by_step = {'reset': client(ResetScene, 'sim/reset'),
                                'execute': client(ExecuteTrajectory, 'sim/execute_trajectory'),
                                'plan_release': client(PlanRelease, 'plan_release'),
                                'plan_grasp': client(PlanGrasp, 'plan_grasp'),
                                'plan_throw': client(PlanThrow, 'plan_throw')}
        self.recorder = {'start': client(StartRecording, 'recorder/start'), 'stop': client(Trigger, 'recorder/stop')}
        # The other nodes' liveliness (bottleflip_core/liveliness.py): a dead node fails the phase at once.
        self.watch = DependencyWatch()
        self.inputs.losses_fn = lambda: self.watch.losses('perception')
        alive_qos = QoSProfile(depth=1, liveliness=LivelinessPolicy.AUTOMATIC,
                               liveliness_lease_duration=Duration(seconds=LEASE_S))
        for dep, topic in ALIVE_TOPICS.items():
            events = SubscriptionEventCallbacks(liveliness=lambda info, d=dep: self._on_liveliness(d, info))
            self.create_subscription(Empty, topic, lambda _m: None, alive_qos, event_callbacks=events,
                                     callback_group=cb)
        # Learning from misses: the scene camera's frames, the learner, its topic and reset.
        self.clients_by_step['scene_render'] = client(Trigger, 'scene_camera/render')
        for kind, typ, topic in (('depth', Image, 'scene_camera/depth/image_raw'),
                                 ('info', CameraInfo, 'scene_camera/camera_info'),
                                 ('pose', PoseStamped, 'scene_camera/pose')):
            self.create_subscription(typ, topic, lambda m, k=kind: self.inputs.on_scene(k, m), LATCHED,
                                     callback_group=cb)
        self.learn = bool(self.get_parameter('learn').value)
        try:
            self.learning = LearningSession(str(self.get_parameter('learning_state_file').value))
        except ValueError as e:
            raise SystemExit(f'bottleflip_executive: learning_state_file: {e}') from None
        self.pub_correction = self.create_publisher(ThrowCorrection, 'executive/throw_correction', LATCHED)
        self.create_service(Trigger, 'executive/reset_learning', self.on_reset_learning, callback_group=cb)
        self._publish_correction()
        # Reentrant: a second /throw is answered "busy" at once instead of waiting in the group.
        self.create_service(Throw, 'throw', self.on_throw, callback_group=ReentrantCallbackGroup())
        self._publish_phase('idle')
        self.get_logger().info('executive ready: call /throw (bottleflip_interfaces/srv/Throw)')

    def _publish_correction(self):
        self.pub_correction.publish(mc.throw_correction_to_msg(self.learning.correction))

    def on_reset_learning(self, req, resp):
        if not self.throw_lock.acquire(blocking=False):
            resp.success, resp.message = False, 'busy: a throw is running; reset the learning when it has ended'
            return resp
        try:
            resp.message = self.learning.reset()
            self._publish_correction()
        finally:
            self.throw_lock.release()
        resp.success = True
        self.get_logger().info(resp.message)
        return resp

    def _learn_from(self, backend, target, rep):
        """After a throw: the scene camera's views update the correction (throw_learning.LearningSession)."""
        if not self.learn:
            return
        p_target = self.scenario.p_W_target if target is None else target
        text = self.learning.learn_from(backend, p_target, rep, on_no_view=self.get_logger().warn)
        if text is not None:
            self._publish_correction()
            self.get_logger().info(text)

    def _on_liveliness(self, dep, info):
        change = self.watch.on_liveliness(dep, info.alive_count, info.not_alive_count, info.not_alive_count_change)
        if change == 'lost':
            self.get_logger().warn(f'{dep} node lost (liveliness of {self.watch.topic(dep)} lapsed)')
        elif change:
            self.get_logger().info(f'{dep} node {change}')

    def _publish_phase(self, phase):
        self.phase = phase
        self.pub_phase.publish(String(data=phase))
        if phase != 'idle':
            self.get_logger().info(f'phase: {phase}')

    def on_throw(self, req, resp):
        if not self.throw_lock.acquire(blocking=False):
            resp.success, resp.phase = False, 'busy'
            resp.message = (f'busy: throw {self.throw_count} is running (phase {self.phase}, started '
                            f'{time.monotonic() - self.throw_started:.1f} s ago); one throw at a time, '
                            'call again when /executive/phase is idle')
            self.get_logger().warn(f'/throw refused: {resp.message}')
            return resp
        self.throw_count += 1
        self.throw_started = time.monotonic()
        backend = None
        try:
            backend = self._backend()
            return self._throw(req, resp, backend)
        finally:
            if backend is not None:
                backend.release_scene()
            self.throw_lock.release()
            self._publish_phase('idle')

    def _backend(self) -> RosBackend:
        p = self.get_parameter
        timeouts = {k: float(p(f'timeout_{k}_s').value) for k in TIMEOUTS_S}
        backend = RosBackend(self.scenario, self.clients_by_step, self.inputs, timeouts, lambda: self.phase,
                             owner=self.get_fully_qualified_name(), watch=self.watch,
                             on_target=lambda p_W: self.pub_target.publish(mc.position_to_pose_stamped(p_W)),
                             on_plan=lambda traj, rel: (self.pub_swing.publish(traj), self.pub_release.publish(rel)))
        if self.learn:
            backend.correction = self.learning.correction
            backend.capture_impact = True     # the sim renders the scene camera just before the impact
        backend.identify = bool(p('identify_payload').value)
        backend.plan_water = backend.identify and bool(p('plan_water').value)
        backend.calibrate_gripper = bool(p('calibrate_gripper').value)
        return backend

    def _throw(self, req, resp, backend):
        try:   # checked before anything moves; a target left at its default = the scenario's
            target = mc.throw_target_from_msg(req.target)
            check_throw_request(target, req.flips, req.reset_scene, req.randomize_bottle,
                                default_planner_config().targets)
        except ValueError as e:
            resp.success, resp.message, resp.phase = False, f'throw refused: {e}', 'request'
            self.get_logger().warn(resp.message)
            return resp
        p = self.get_parameter
        opts = SequenceOptions.for_scenario(self.scenario, float(p('release_lead_s').value),
                                            perceive_attempts=int(p('perceive_attempts').value),
                                            max_cap_std_m=float(p('max_cap_std_m').value),
                                            release_open_width_m=float(p('release_open_width_m').value))
        request = ThrowRequest(p_W_target=target, flips=int(req.flips), reset_scene=bool(req.reset_scene),
                               randomize_bottle=bool(req.randomize_bottle), seed=int(req.seed))
        self.get_logger().info(f'throw requested: target {"default" if target is None else target.round(3).tolist()}, '
                               f'flips {req.flips}, reset {req.reset_scene}, seed {req.seed}')
        if req.record_dir:
            ok, text = self._recorder_call('start', StartRecording.Request(directory=req.record_dir))
            if not ok:
                resp.success, resp.message, resp.phase = False, f'throw refused: record_dir: {text}', 'request'
                self.get_logger().warn(resp.message)
                return resp
            resp.bag_path = text
        rep = None
        try:
            rep = run_throw(backend, request, opts, on_phase=self._publish_phase)
        finally:
            if req.record_dir:
                self._publish_outcome_and_stop(rep)
        self._learn_from(backend, target, rep)
        mc.throw_report_to_response(rep, resp)
        cal = backend.gripper_calibration
        if cal is not None:
            resp.gripper_calibration = cal.message
            (self.get_logger().info if cal.ok else self.get_logger().warn)(f'gripper calibration: {cal.message}')
        est = backend.payload_estimate
        if est is not None:
            resp.payload_identified, resp.payload_mass_kg, resp.payload_com_z_m = True, est.mass_kg, est.com_z_B_m
            self.get_logger().info(f'payload identified from the joint torques: {est.describe()}; the throw was '
                                   f'planned with it' + (' and its water sliding' if backend.plan_water else ''))
        if rep.outcome is not None and not req.record_dir:   # (recorded throws published it before the bag closed)
            self.pub_outcome.publish(rep.outcome)
        text = f'throw {"succeeded" if rep.success else "failed"} in {rep.total_time:.1f} s: {rep.message}'
        if rep.success:
            self.get_logger().info(text)
        else:
            self.get_logger().warn(text)
        return resp

    def _publish_outcome_and_stop(self, rep):
        """A recorded throw: the outcome goes out before the bag closes."""
        if rep is not None and rep.outcome is not None:
            self.pub_outcome.publish(rep.outcome)
        ok, text = self._recorder_call('stop', Trigger.Request())
        if ok:
            self.get_logger().info(f'throw recorded: {text}')
        else:
            self.get_logger().warn(f'recorder/stop: {text}')

    def _recorder_call(self, which, request):
        """(ok, path or message) of recorder/start or recorder/stop."""
        cli = self.recorder[which]
        return call_and_wait(cli, request, 10.0, f'no recorder: {cli.srv_name} is not available (start one with '
                                                 'scripts/start_all.sh --record DIR or ros2 run bottleflip_viz '
                                                 'recorder_node)')


def _desc(text):
    return ParameterDescriptor(description=text)


def main(args=None):
    rclpy.init(args=args)
    node = None
    try:
        node = ExecutiveNode()
        ex = SteadyMultiThreadedExecutor(num_threads=4)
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
