"""The executive node: /throw runs a whole throw through the other nodes.

check target (/plan_release, before anything moves) -> reset -> observe ->
perceive -> plan grasp -> grasp + lift -> plan throw -> swing with timed
release -> wait for the outcome -> report. The state machine is
throw_sequence.run_throw (shared with the in-process campaigns); what one
/throw does around it (the request check, recording, learning, the answer;
one throw at a time) is throw_service.py, without ROS, which also holds the
parameters' names, defaults and descriptions; the steps here are
ros_backend.RosBackend: service clients for /sim/reset,
/sim/execute_trajectory, /plan_release, /plan_grasp, /plan_throw, and the /joint_states and
/perception/detection topics. This node declares the parameters, converts
the /throw request and answer, and publishes the current phase on
/executive/phase (latched) and each outcome on /executive/throw_outcome;
for the viewers (bottleflip_viz) also the throw's target platform
(/executive/target) and its plan (/executive/planned_swing,
/executive/planned_release), all latched. A /throw with record_dir is
recorded as a bag by the recorder node (recorder/start, recorder/stop;
ros_backend.Recorder).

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

import sys

import rclpy
from bottleflip_core import msg_conversions as mc
from bottleflip_core.scenario import load_scenario
from bottleflip_interfaces.msg import CapDetection, ReleaseState, ThrowCorrection, ThrowOutcome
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
from rclpy.exceptions import InvalidParameterValueException
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Empty, String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from bottleflip_core.liveliness import ALIVE_TOPICS, LEASE_S
from bottleflip_core.node_startup import exit_code_for
from bottleflip_core.ros_executor import SteadyMultiThreadedExecutor
from bottleflip_executive.dependency_watch import DependencyWatch

from bottleflip_planner.payload_id import IDENTIFY_FILL
from bottleflip_planner.planner_config import default_planner_config
from bottleflip_executive.ros_backend import Recorder, RosBackend, RosInputs
from bottleflip_executive.throw_learning import LearningSession, LearningStateFileError
from bottleflip_executive.throw_sequence import SequenceOptions
from bottleflip_executive.throw_service import PARAMETERS, TIMEOUTS_S, ThrowArgs, ThrowHooks, ThrowService

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# The scene camera's frames: a history as deep as the sim's (bottleflip_sim.sim_publishers
# SCENE_CAMERA_DEPTH), so that the two impact frames, 20 ms of sim time apart, both arrive.
SCENE_FRAMES = QoSProfile(depth=4, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


class ExecutiveNode(Node):
    def __init__(self):
        super().__init__('bottleflip_executive')
        for name, default, text in PARAMETERS:
            self.declare_parameter(name, default, descriptor=ParameterDescriptor(description=text))
        for name, default in TIMEOUTS_S.items():
            self.declare_parameter(f'timeout_{name}_s', default,
                                   descriptor=ParameterDescriptor(description=f'wall-clock timeout of {name}, s'))

        fill_mode = self.get_parameter('identify_fill').value
        if fill_mode not in IDENTIFY_FILL:
            raise InvalidParameterValueException('identify_fill', fill_mode, f"one of {', '.join(IDENTIFY_FILL)}")
        self.scenario = load_scenario(self.get_parameter('scenario').value or None)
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
        self.recorder = Recorder(client(StartRecording, 'recorder/start'), client(Trigger, 'recorder/stop'))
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
            self.create_subscription(typ, topic, lambda m, k=kind: self.inputs.on_scene(k, m), SCENE_FRAMES,
                                     callback_group=cb)
        self.learning = LearningSession(str(self.get_parameter('learning_state_file').value))
        self.pub_correction = self.create_publisher(ThrowCorrection, 'executive/throw_correction', LATCHED)
        self.create_service(Trigger, 'executive/reset_learning', self.on_reset_learning, callback_group=cb)
        self._publish_correction()
        log = self.get_logger()
        hooks = ThrowHooks(publish_phase=self._publish_phase, publish_outcome=self.pub_outcome.publish,
                           recorder_start=self.recorder.start, recorder_stop=self.recorder.stop,
                           publish_correction=self._publish_correction, info=log.info, warn=log.warn)
        self.service = ThrowService(hooks, self.learning, self.get_parameter('learn').value,
                                    self.scenario.p_W_target, default_planner_config().targets)
        # Reentrant: a second /throw is answered "busy" at once instead of waiting in the group.
        self.create_service(Throw, 'throw', self.on_throw, callback_group=ReentrantCallbackGroup())
        self._publish_phase('idle')
        self.get_logger().info('executive ready: call /throw (bottleflip_interfaces/srv/Throw)')

    def _publish_correction(self):
        self.pub_correction.publish(mc.throw_correction_to_msg(self.learning.correction))

    def on_reset_learning(self, req, resp):
        resp.success, resp.message = self.service.reset_learning()
        return resp

    def _on_liveliness(self, dep, info):
        change = self.watch.on_liveliness(dep, info.alive_count, info.not_alive_count, info.not_alive_count_change)
        if change == 'lost':
            self.get_logger().warn(f'{dep} node lost (liveliness of {self.watch.topic(dep)} lapsed)')
        elif change:
            self.get_logger().info(f'{dep} node {change}')

    def _publish_phase(self, phase):
        self.service.gate.phase = phase
        self.pub_phase.publish(String(data=phase))
        if phase != 'idle':
            self.get_logger().info(f'phase: {phase}')

    def on_throw(self, req, resp):
        p = self.get_parameter
        opts = SequenceOptions.for_scenario(self.scenario, float(p('release_lead_s').value),
                                            perceive_attempts=int(p('perceive_attempts').value),
                                            max_cap_std_m=float(p('max_cap_std_m').value),
                                            release_open_width_m=float(p('release_open_width_m').value))
        args = ThrowArgs(target=lambda: mc.throw_target_from_msg(req.target), flips=req.flips,
                         reset_scene=req.reset_scene, randomize_bottle=req.randomize_bottle, seed=req.seed,
                         record_dir=req.record_dir)
        return mc.throw_answer_to_response(self.service.serve(self._backend, args, opts), resp)

    def _backend(self) -> RosBackend:
        p = self.get_parameter
        timeouts = {k: float(p(f'timeout_{k}_s').value) for k in TIMEOUTS_S}
        backend = RosBackend(self.scenario, self.clients_by_step, self.inputs, timeouts,
                             lambda: self.service.gate.phase, owner=self.get_fully_qualified_name(), watch=self.watch,
                             on_target=lambda p_W: self.pub_target.publish(mc.position_to_pose_stamped(p_W)),
                             on_plan=lambda traj, rel: (self.pub_swing.publish(traj), self.pub_release.publish(rel)))
        self.service.configure(backend, p('identify_payload').value, p('plan_water').value,
                               p('calibrate_gripper').value, p('identify_fill').value)
        return backend


def main(args=None):
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = ExecutiveNode()
        ex = SteadyMultiThreadedExecutor(num_threads=4)
        ex.add_node(node)
        ex.spin()
    except KeyboardInterrupt:
        pass
    except Exception as exc:  # noqa: BLE001 - bad input: one line and exit code 2; a bug re-raises
        code = exit_code_for('bottleflip_executive', exc, (LearningStateFileError,))
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if code:
        sys.exit(code)


if __name__ == '__main__':
    main()
