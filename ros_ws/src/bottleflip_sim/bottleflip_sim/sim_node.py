"""bottleflip_sim node: a thin ROS adapter around the simulator's server
(sim_server.py: one physics thread owning the World, periodic streams on sim
time; also the node's parameters and log lines); messages are converted by
bottleflip_core.msg_conversions. With randomize_world_seed >= 0 it simulates
a randomised world (world_randomizer.world_from_parameters).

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

Publishing (sim_publishers.py) happens on the physics thread, so this node
publishes in Fast DDS's asynchronous mode (RMW_FASTRTPS_PUBLICATION_MODE,
unless already set): a synchronous publish to four subscribers cost 0.25-0.85 ms,
a third of the physics thread's CPU during a throw (docs/ARCHITECTURE.md,
"The simulator's physics thread in the node").
"""
from __future__ import annotations

import os
import sys

import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from bottleflip_core.ros_executor import SteadyMultiThreadedExecutor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import LivelinessPolicy, QoSProfile
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from std_msgs.msg import Empty
from std_srvs.srv import Trigger
from bottleflip_interfaces.srv import ExecuteTrajectory, ResetScene

from bottleflip_core import msg_conversions as mc
from bottleflip_core.liveliness import ALIVE_TOPICS, LEASE_S
from bottleflip_core.node_startup import exit_code_for
from bottleflip_core.scenario import load_scenario
from bottleflip_sim.scene_owner import JobAborted, SceneBusy
from bottleflip_sim.sim_publishers import WORLD_FRAME, SimPublishers
from bottleflip_sim.sim_server import (PARAMETERS, SimServer, check_scene_camera_times, execution_horizon_s,
                                       execution_summary, node_rates, reset_message, reset_summary)
from bottleflip_sim.world import WorldError
from bottleflip_sim.world_randomizer import RandomizeError, describe_world, world_from_parameters


class SimNode(Node):
    """ROS adapter of the simulated world (see the module docstring)."""

    def __init__(self):
        super().__init__('bottleflip_sim')
        for name, default, text in PARAMETERS:
            self.declare_parameter(name, default, ParameterDescriptor(description=text))
        gp = self.get_parameter
        self.sc = load_scenario(gp('scenario').value or None)
        seed_w = int(gp('randomize_world_seed').value)
        world_sc, self.world_record = world_from_parameters(self.sc, seed_w, gp('randomize_only').value,
                                                            gp('fill_range').value, gp('water_model').value)
        if self.world_record is not None:
            self.get_logger().info(describe_world(self.world_record))
        rate, periods = node_rates(self.sc, float(gp('rate').value), float(gp('clock_rate_hz').value),
                                   float(gp('joint_state_rate_hz').value), float(gp('camera_rate_hz').value),
                                   float(gp('scene_camera_rate_hz').value))
        self.pubs = SimPublishers(self, bool(gp('depth_noise').value))
        self.server = SimServer(self.sc, periods, self.pubs.publish, gui=bool(gp('gui').value), rate=rate,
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
        self.get_logger().info(self.server.ready_message(gp('seed').value, seed_w))

    def _on_step_error(self, exc: Exception) -> None:
        if rclpy.ok():   # else: the context is gone (Ctrl-C), nothing to report
            self.get_logger().error(f'physics step failed: {exc}')

    # ---- services --------------------------------------------------------------------------------
    def _on_execute(self, req, resp):
        log = self.get_logger()
        try:
            traj = mc.msg_to_traj(req.trajectory)
            events = mc.msgs_to_gripper_events(req.gripper_events)
            cam_times = check_scene_camera_times(req.scene_camera_times, execution_horizon_s(self.sc.sim, traj))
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
        mc.execution_to_response(res, resp, self.server.t, self.server.seed, WORLD_FRAME)
        if not res.success:
            log.warn(f'execute rejected: {res.message}')
            return resp
        if res.outcome is not None:
            self.pubs.outcome.publish(resp.outcome)
        log.info(execution_summary(res, self.world_record['seed'] if self.world_record else None))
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
        resp.success, resp.message = True, reset_message(info)
        if info['aborted']:
            self.get_logger().warn(resp.message)
        mc.reset_info_to_response(info, resp)
        self.get_logger().info(reset_summary(info))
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
    except Exception as exc:  # noqa: BLE001 - bad input (scenario, randomised world, a parameter's type):
        code = exit_code_for('bottleflip_sim', exc, (RandomizeError,))   # one line, code 2; a bug re-raises
    finally:
        if node is not None:
            node.shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
    if code:
        sys.exit(code)


if __name__ == '__main__':
    main()
