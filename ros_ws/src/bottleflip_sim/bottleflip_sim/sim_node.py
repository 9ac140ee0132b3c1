"""bottleflip_sim node: a thin ROS adapter around the simulator's server
(sim_server.py: one physics thread owning the World, periodic streams on sim
time); messages are converted by bottleflip_core.msg_conversions.

Topics: /clock, /joint_states (7 arm + 2 finger joints),
/camera/color/image_raw (rgb8), /camera/depth/image_raw (32FC1, m),
/camera/camera_info (frame camera_optical, K/P of the render),
/sim/bottle_pose (ground truth, evaluation only), /sim/throw_outcome.
The fixed scene camera over the target (scenario `scene_camera`, issue 14):
/scene_camera/color/image_raw, /scene_camera/depth/image_raw,
/scene_camera/camera_info (frame scene_camera_optical) and its pose
/scene_camera/pose (PoseStamped in world: there is no tf here), streamed at
scene_camera_rate_hz while no trajectory runs, once after each throw has
settled, on request (/scene_camera/render, std_srvs/Trigger), and during an
execution at the times its request names (ExecuteTrajectory.scene_camera_times:
the executive asks for frames just before the planned impact).
Services: /sim/execute_trajectory, /sim/reset, /scene_camera/render. Service callbacks run in a
reentrant group on a multi-threaded executor and wait for the physics
thread, so a long execute never stops /clock and /joint_states. Scene
ownership (scene_owner.py): a call with an `owner` claims the free scene; while
it is owned, resets and trajectories of other callers are refused naming the
owner, and a reset with `abort` stops the owner's throw.

Publishing: the streams are published from the physics thread, so a publish
is time the physics does not advance. With Fast DDS's default synchronous
mode a publish writes to every subscriber's shared-memory port before it
returns: 0.25-0.85 ms median per /clock or /joint_states message with four
subscribing processes on a loaded 2-core machine, a third of the physics
thread's CPU during a throw (py-spy). This node therefore publishes in Fast
DDS's asynchronous mode (RMW_FASTRTPS_PUBLICATION_MODE, unless already set):
its writer thread sends, a publish returns in ~0.05 ms. Measured in
docs/ARCHITECTURE.md, "The simulator's physics thread in the node".
"""
from __future__ import annotations

import json
import os
import sys

import numpy as np
import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from bottleflip_core.ros_executor import SteadyMultiThreadedExecutor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from std_msgs.msg import Empty
from std_srvs.srv import Trigger
from geometry_msgs.msg import PoseStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState

from bottleflip_interfaces.msg import ThrowOutcome
from bottleflip_interfaces.srv import ExecuteTrajectory, ResetScene

from bottleflip_core import msg_conversions as mc
from bottleflip_core.liveliness import ALIVE_TOPICS, LEASE_S
from bottleflip_core.robot_model import CAMERA_FRAME
from bottleflip_core.rotations import X_from
from bottleflip_core.scenario import ScenarioError, load_scenario
from bottleflip_core.scene_camera import SCENE_CAMERA_FRAME
from bottleflip_sim.scene_owner import DEFAULT_LEASE_S, JobAborted, SceneBusy
from bottleflip_sim.sim_server import SimServer, check_scene_camera_times, stream_periods
from bottleflip_sim.world import WorldError
from bottleflip_sim.world_randomizer import (DEFAULT_FILL_RANGE, QUANTITIES, RandomizeError, RandomizeSpec,
                                             draw_world)

WORLD_FRAME = 'world'
PARAMETERS = (   # name, default, description
    ('scenario', '', "Scenario YAML path ('' = packaged default)"),
    ('gui', False, 'Open the PyBullet GUI'),
    ('rate', -1.0, 'Real-time factor: 1 real time, k k-times, 0 as fast as possible, <0 scenario sim.rate'),
    ('camera_rate_hz', -1.0, 'Camera frames per sim second (0 off, <0 scenario sim.camera_rate_hz)'),
    ('scene_camera_rate_hz', -1.0, 'Scene camera frames per sim second while no trajectory runs (0: only after '
                                   'throws and on request, <0 scenario scene_camera.rate_hz)'),
    ('joint_state_rate_hz', -1.0, '/joint_states per sim second (<0 scenario sim.joint_state_rate_hz)'),
    ('clock_rate_hz', 50.0, '/clock messages per sim second (every node with use_sim_time wakes for each: '
                            'at 250 Hz the idle stack spent ~0.2 of a core on them)'),
    ('camera_during_motion', False, 'Stream the wrist camera also while a trajectory runs (false: it pauses during '
                                    'motions, as the scene camera does; the physics then runs faster and perception '
                                    'idles: the grasp phase of a /throw 2.7 -> 1.7 s)'),
    ('seed', 0, 'Seed of the first scene reset'),
    ('depth_noise', True, 'Add the scenario depth noise to the depth image'),
    ('scene_lease_s', DEFAULT_LEASE_S, "A throw's hold on the scene lapses this long after its owner's last call, "
                                       'wall s'),
    ('randomize_world_seed', -1, '>= 0: simulate the randomised world of this seed (bottle, water, frictions, '
                                 'gripper, arm, camera mount; bottleflip_sim/world_randomizer.py) while every other '
                                 'node keeps the nominal scenario; -1: the nominal world'),
    ('randomize_only', '', "randomised world: comma-separated quantities to draw ('' = all): "
                           + ', '.join(QUANTITIES)),
    ('fill_range', list(DEFAULT_FILL_RANGE), 'randomised world: water fill fraction range [low, high]'),
    ('water_model', 'slosh', 'randomised world: water model of the drawn fill (slosh | rigid)'),
)


class SimNode(Node):
    """ROS adapter of the simulated world (see the module docstring)."""

    def __init__(self):
        super().__init__('bottleflip_sim')
        for name, default, text in PARAMETERS:
            self.declare_parameter(name, default, ParameterDescriptor(description=text))
        gp = self.get_parameter
        self.sc = load_scenario(gp('scenario').value or None)
        self.world_record = None
        world_sc = None
        seed_w = int(gp('randomize_world_seed').value)
        if seed_w >= 0:
            only = tuple(q.strip() for q in str(gp('randomize_only').value).split(',') if q.strip())
            spec = RandomizeSpec(only=only, fill_range=tuple(gp('fill_range').value),
                                 water_model=str(gp('water_model').value))
            world_sc, self.world_record = draw_world(self.sc, seed_w, spec)
            drawn = {k: v for k, v in self.world_record.items() if k not in ('overrides', 'quantities')}
            self.get_logger().info(f'randomised world {seed_w}: {json.dumps(drawn)}')
        rate = float(gp('rate').value)
        rate = float(self.sc.sim.rate) if rate < 0 else rate
        periods = stream_periods(self.sc.sim, float(gp('clock_rate_hz').value),
                                 float(gp('joint_state_rate_hz').value), float(gp('camera_rate_hz').value),
                                 self._scene_rate(float(gp('scene_camera_rate_hz').value)))
        self.depth_noise = bool(gp('depth_noise').value)

        reliable = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
        self.pub_clock = self.create_publisher(Clock, '/clock', reliable)
        self.pub_js = self.create_publisher(JointState, 'joint_states', qos_profile_sensor_data)
        self.pub_rgb = self.create_publisher(Image, 'camera/color/image_raw', qos_profile_sensor_data)
        self.pub_depth = self.create_publisher(Image, 'camera/depth/image_raw', qos_profile_sensor_data)
        self.pub_info = self.create_publisher(CameraInfo, 'camera/camera_info', qos_profile_sensor_data)
        self.pub_pose = self.create_publisher(PoseStamped, 'sim/bottle_pose', qos_profile_sensor_data)
        # The scene camera: rare frames, kept for a late subscriber (reliable, transient local).
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_scene_rgb = self.create_publisher(Image, 'scene_camera/color/image_raw', latched)
        self.pub_scene_depth = self.create_publisher(Image, 'scene_camera/depth/image_raw', latched)
        self.pub_scene_info = self.create_publisher(CameraInfo, 'scene_camera/camera_info', latched)
        self.pub_scene_pose = self.create_publisher(PoseStamped, 'scene_camera/pose', latched)
        self.pub_outcome = self.create_publisher(ThrowOutcome, 'sim/throw_outcome', 10)
        self.server = SimServer(self.sc, periods, self._publish, gui=bool(gp('gui').value), rate=rate,
                                seed=int(gp('seed').value), on_job_error=self.get_logger().error,
                                on_step_error=self._on_step_error, lease_s=float(gp('scene_lease_s').value),
                                world_scenario=world_sc,
                                camera_during_motion=bool(gp('camera_during_motion').value))
        group = ReentrantCallbackGroup()
        self.create_service(ExecuteTrajectory, 'sim/execute_trajectory', self._on_execute, callback_group=group)
        self.create_service(ResetScene, 'sim/reset', self._on_reset, callback_group=group)
        self.create_service(Trigger, 'scene_camera/render', self._on_render_scene, callback_group=group)
        # Liveliness only, never published: the executive notices within ~1 s when this node dies
        # (bottleflip_core/liveliness.py). Created last: alive means started and serving.
        self.create_publisher(Empty, ALIVE_TOPICS['sim'], QoSProfile(
            depth=1, liveliness=LivelinessPolicy.AUTOMATIC, liveliness_lease_duration=Duration(seconds=LEASE_S)))
        cam = periods['camera']
        water = self.server.world.sc.bottle.water
        world = 'nominal' if seed_w < 0 else f'randomised {seed_w}'
        self.get_logger().info(f'bottleflip_sim up: profile {self.sc.profile_name}, rate {rate or "max"}, '
                               f'camera {1 / cam if cam else 0:.1f} Hz, seed {int(gp("seed").value)}, '
                               f'world {world}, water {water.model} (fill {water.fill_fraction:.2f})')

    def _scene_rate(self, rate_hz: float) -> float:
        return float(self.sc.scene_camera.rate_hz) if rate_hz < 0 else rate_hz

    def _on_step_error(self, exc: Exception) -> None:
        if rclpy.ok():   # else: the context is gone (Ctrl-C), nothing to report
            self.get_logger().error(f'physics step failed: {exc}')

    # ---- streams (on the physics thread) ---------------------------------------------------
    def _publish(self, stream: str, world) -> None:
        stamp = mc.sec_to_stamp(world.t)
        if stream == 'clock':
            self.pub_clock.publish(Clock(clock=stamp))
        elif stream == 'joint_states':
            self.pub_js.publish(mc.joint_state_to_msg(*world.joint_state(), stamp=stamp))
        elif stream == 'bottle_pose':
            self.pub_pose.publish(mc.X_to_pose_stamped(world.bottle_pose(), stamp, WORLD_FRAME))
        elif stream == 'camera' and (self.pub_rgb.get_subscription_count() or self.pub_depth.get_subscription_count()
                                     or self.pub_info.get_subscription_count()):
            # Rendering is the expensive part of a step: only when somebody listens.
            rgb, depth, _ = world.render_camera(noise=self.depth_noise)
            self.pub_rgb.publish(mc.rgb_to_image(rgb, stamp, CAMERA_FRAME))
            self.pub_depth.publish(mc.depth_to_image(depth, stamp, CAMERA_FRAME))
            self.pub_info.publish(mc.camera_model_to_info(world.camera_model, stamp, CAMERA_FRAME))
        elif stream == 'scene_camera_now' or (stream == 'scene_camera' and any(
                pub.get_subscription_count() for pub in (self.pub_scene_rgb, self.pub_scene_depth))):
            rgb, depth, X_WS = world.render_scene_camera(noise=self.depth_noise)
            self.pub_scene_pose.publish(mc.X_to_pose_stamped(X_WS, stamp, WORLD_FRAME))
            self.pub_scene_info.publish(mc.camera_model_to_info(world.scene_camera_model, stamp, SCENE_CAMERA_FRAME))
            self.pub_scene_rgb.publish(mc.rgb_to_image(rgb, stamp, SCENE_CAMERA_FRAME))
            self.pub_scene_depth.publish(mc.depth_to_image(depth, stamp, SCENE_CAMERA_FRAME))

    # ---- services --------------------------------------------------------------------------------
    def _on_execute(self, req, resp):
        log = self.get_logger()
        try:
            traj = mc.msg_to_traj(req.trajectory)
            events = mc.msgs_to_gripper_events(req.gripper_events)
            horizon = float(traj.t[-1]) + float(self.sc.sim.max_flight_time_s) + float(self.sc.sim.max_settle_time_s)
            cam_times = check_scene_camera_times(req.scene_camera_times, horizon)
        except (ValueError, TypeError) as exc:
            resp.success, resp.message = False, f'execute refused: {exc}'
            log.warn(resp.message)
            return resp
        try:
            res = self.server.execute(traj, events, bool(req.is_throw), owner=req.owner,
                                      scene_camera_times=cam_times)
        except (SceneBusy, JobAborted) as exc:
            resp.success, resp.message = False, str(exc)
            log.warn(f'execute: {exc}')
            return resp
        except Exception as exc:  # noqa: BLE001 - the service answers, the node keeps serving
            resp.success, resp.message = False, f'execution failed: {exc}'
            return resp
        resp.success, resp.message = bool(res.success), res.message
        resp.max_tracking_error, resp.duration = float(res.max_tracking_error), float(res.duration)
        resp.start_time = float(res.start_time)
        resp.release_tracking_error = float(res.release_tracking_error)
        resp.slip_translation, resp.slip_rotation = float(res.slip_translation), float(res.slip_rotation)
        flight = res.outcome.flight_time if res.outcome is not None else float('nan')
        resp.release_actual = mc.bottle_state_to_release_msg(res.release_actual, flight, res.outcome, WORLD_FRAME)
        if not res.success:
            log.warn(f'execute rejected: {res.message}')
        elif res.outcome is not None:
            resp.outcome = mc.throw_outcome_to_msg(res.outcome, mc.sec_to_stamp(self.server.t), self.server.seed,
                                                   WORLD_FRAME)
            self.pub_outcome.publish(resp.outcome)
            log.info(f'throw: {res.outcome.summary()} slip={res.slip_translation * 1e3:.2f}mm '
                     f'track={res.max_tracking_error * 1e3:.1f}mrad'
                     + (f" world {self.world_record['seed']}" if self.world_record else ''))
        else:
            log.info(f'motion done in {res.duration:.2f} s sim, max tracking error '
                     f'{res.max_tracking_error * 1e3:.2f} mrad')
        return resp

    def _on_render_scene(self, req, resp):
        try:
            t = self.server.render_scene_camera()
        except Exception as exc:  # noqa: BLE001 - the service answers, the node keeps serving
            resp.success, resp.message = False, f'scene camera render failed: {exc}'
            return resp
        resp.success, resp.message = True, f'scene camera frame published at sim time {t:.3f} s'
        return resp

    def _on_reset(self, req, resp):
        try:
            if req.release:
                resp.success, resp.message = True, self.server.release(req.owner)
                return resp
            a = mc.reset_request_to_args(req)   # strict: nothing ignored or repaired
            info = self.server.reset(a['X_WB'], a['randomize'], a['p_W_target'], a['seed'],
                                     owner=req.owner, abort=bool(req.abort))
        except (WorldError, mc.PoseError, SceneBusy, JobAborted) as exc:
            resp.success, resp.message = False, str(exc)
            self.get_logger().warn(f'reset rejected: {exc}')
            return resp
        resp.success, resp.message = True, 'scene reset'
        if info['aborted']:
            resp.message = f"scene reset; aborted the throw of {info['aborted']!r}"
            self.get_logger().warn(resp.message)
        resp.bottle_pose = mc.X_to_pose(info['X_WB'])
        resp.target_pose = mc.X_to_pose(X_from(p=info['target_xyz']))
        p_b = info['X_WB'][:3, 3]
        self.get_logger().info(f'reset: bottle at ({p_b[0]:.3f}, {p_b[1]:.3f}) m, target at '
                               f'{np.round(info["target_xyz"], 3).tolist()}, seed {info["seed"]}')
        return resp

    def shutdown(self) -> None:
        """Stop the physics thread and close the world."""
        self.server.shutdown()


def main(args=None):
    # before rclpy.init: the RMW reads it when the context starts (see the module docstring)
    os.environ.setdefault('RMW_FASTRTPS_PUBLICATION_MODE', 'ASYNCHRONOUS')
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = SimNode()
        executor = SteadyMultiThreadedExecutor(num_threads=4)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ScenarioError, RandomizeError) as exc:   # a bad scenario or randomised-world parameter
        sys.stderr.write(f'bottleflip_sim: {exc}\n')
        code = 2
    finally:
        if node is not None:
            node.shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
    if code:
        sys.exit(code)


if __name__ == '__main__':
    main()
