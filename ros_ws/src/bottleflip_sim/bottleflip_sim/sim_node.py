"""bottleflip_sim node: a thin ROS adapter around `World` (world.py).

Threads: PyBullet is not thread-safe, so one physics thread owns the World. It
steps continuously (arm holding, at the configured rate; when idle with rate 0
it paces at real time to spare the CPU), publishes /clock, /joint_states, the
camera and the ground-truth bottle pose from a per-step hook, and runs queued
jobs (execute, reset). Service callbacks (reentrant group, multi-threaded
executor) queue a job and wait for its result, so a long execute never stops
/clock and /joint_states.

Topics: /clock, /joint_states (7 arm + 2 finger joints),
/camera/color/image_raw (rgb8), /camera/depth/image_raw (32FC1, m),
/camera/camera_info (frame camera_optical, K/P of the render),
/sim/bottle_pose (ground truth, evaluation only), /sim/throw_outcome.
Services: /sim/execute_trajectory, /sim/reset.
"""
from __future__ import annotations

import math
import queue
import threading
import traceback
from concurrent.futures import Future

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose, PoseStamped
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rcl_interfaces.msg import ParameterDescriptor
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState

from bottleflip_interfaces.msg import GripperEvent, ReleaseState, ThrowOutcome
from bottleflip_interfaces.srv import ExecuteTrajectory, ResetScene

from bottleflip_sim.bodies import quat_from_R
from bottleflip_core.robot_model import CAMERA_FRAME
from bottleflip_core.scenario import load_scenario
from bottleflip_core.trajectory import JointTrajectoryData
from bottleflip_sim.world import GripperEventData, World, WorldError

WORLD_FRAME = 'world'
# How long a service waits for the physics thread before giving up (wall s).
JOB_TIMEOUT_S = 600.0


# ---- message conversions (pure) ------------------------------------------------------
def stamp_from_sim(t: float) -> Time:
    """builtin_interfaces/Time of sim time t (s)."""
    sec = int(math.floor(t))
    return Time(sec=sec, nanosec=min(int(round((t - sec) * 1e9)), 999_999_999))


def duration_to_s(d) -> float:
    """Seconds of a builtin_interfaces/Duration."""
    return float(d.sec) + float(d.nanosec) * 1e-9


def pose_from_X(X: np.ndarray) -> Pose:
    """geometry_msgs/Pose of a 4x4 pose (m)."""
    m = Pose()
    m.position.x, m.position.y, m.position.z = (float(v) for v in X[:3, 3])
    qx, qy, qz, qw = quat_from_R(X[:3, :3])
    m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w = qx, qy, qz, qw
    return m


def X_from_pose(m: Pose) -> np.ndarray | None:
    """4x4 pose of a geometry_msgs/Pose; None when the position is all zero
    ("use the default": no bottle or target can be at the robot base, and a
    default Pose has the identity quaternion, not zeros). A zero-length
    quaternion means identity. Raises WorldError for non-finite values."""
    pos = np.array([m.position.x, m.position.y, m.position.z], float)
    q = np.array([m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w], float)
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(q))):
        raise WorldError('pose: not finite')
    if np.all(pos == 0):
        return None
    n = np.linalg.norm(q)
    if n < 1e-9:
        q, n = np.array([0.0, 0.0, 0.0, 1.0]), 1.0   # position only: identity orientation
    x, y, z, w = q / n
    X = np.eye(4)
    X[:3, :3] = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                          [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                          [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    X[:3, 3] = pos
    return X


def trajectory_from_msg(msg) -> JointTrajectoryData:
    """JointTrajectoryData of a trajectory_msgs/JointTrajectory (velocities /
    accelerations used only when every point has them)."""
    pts = msg.points
    t = [duration_to_s(pt.time_from_start) for pt in pts]
    n = len(msg.joint_names)
    q = np.array([list(pt.positions) for pt in pts], float) if pts else np.zeros((0, n))
    qd = (np.array([list(pt.velocities) for pt in pts], float)
          if pts and all(len(pt.velocities) == n for pt in pts) else None)
    qdd = (np.array([list(pt.accelerations) for pt in pts], float)
           if pts and all(len(pt.accelerations) == n for pt in pts) else None)
    if pts and any(len(pt.positions) != n for pt in pts):
        bad = next(i for i, pt in enumerate(pts) if len(pt.positions) != n)
        raise ValueError(f'point {bad}: {len(pts[bad].positions)} positions for {n} joint names')
    return JointTrajectoryData(list(msg.joint_names), np.asarray(t, float), q.reshape(len(pts), n),
                               qd, qdd)


def event_from_msg(e: GripperEvent) -> GripperEventData:
    """GripperEventData of a bottleflip_interfaces/GripperEvent."""
    cmd = {GripperEvent.OPEN: 'open', GripperEvent.CLOSE: 'close'}.get(e.command, f'code {e.command}')
    return GripperEventData(duration_to_s(e.time_from_start), cmd, float(e.width_m), float(e.force_n),
                            bool(e.is_release))


def release_msg(state, stamp: Time, flight_time: float = float('nan'), outcome=None) -> ReleaseState:
    """ReleaseState message of an outcome.BottleState (world frame); with a
    ThrowOutcomeData, also the measured flips, impact angle and velocity
    (last free-flight state) and the settled landing point."""
    m = ReleaseState()
    if state is None:
        return m
    m.pose.header.frame_id = WORLD_FRAME
    m.pose.header.stamp = stamp_from_sim(state.t)
    m.pose.pose = pose_from_X(state.X_WB)
    m.velocity.angular.x, m.velocity.angular.y, m.velocity.angular.z = (float(v) for v in state.w_WB)
    m.velocity.linear.x, m.velocity.linear.y, m.velocity.linear.z = (float(v) for v in state.v_WBcm)
    m.com_position.x, m.com_position.y, m.com_position.z = (float(v) for v in state.p_WBcm)
    m.flight_time = float(flight_time)
    if outcome is not None:
        m.flips = int(round(outcome.flip_angle / (2 * math.pi)))
        m.impact_angle = float(outcome.impact_angle)
        if outcome.impact_state is not None:
            v = outcome.impact_state.v_WBcm
            m.impact_velocity.x, m.impact_velocity.y, m.impact_velocity.z = (float(x) for x in v)
        m.landing_point.x, m.landing_point.y, m.landing_point.z = (float(x) for x in outcome.final_X_WB[:3, 3])
    return m


def outcome_msg(out, stamp: Time, seed: int) -> ThrowOutcome:
    """ThrowOutcome message of an outcome.ThrowOutcomeData."""
    m = ThrowOutcome()
    m.header.stamp = stamp
    m.header.frame_id = WORLD_FRAME
    m.success, m.upright, m.on_target = bool(out.success), bool(out.upright), bool(out.on_target)
    m.flip_angle, m.landing_error, m.tilt = float(out.flip_angle), float(out.landing_error), float(out.tilt)
    m.settle_time, m.failure_reason = float(out.settle_time), str(out.failure_reason)
    m.final_pose = pose_from_X(out.final_X_WB)
    m.release_actual = release_msg(out.release, stamp, out.flight_time, out)
    m.slip_translation, m.slip_rotation = float(out.slip_translation), float(out.slip_rotation)
    m.flight_time = float(out.flight_time)
    m.seed = int(seed) & 0xFFFFFFFF
    return m


class SimNode(Node):
    """ROS adapter of the simulated world (see the module docstring)."""

    def __init__(self):
        super().__init__('bottleflip_sim')
        d = ParameterDescriptor
        self.declare_parameter('scenario', '', d(description="Scenario YAML path ('' = packaged default)"))
        self.declare_parameter('gui', False, d(description='Open the PyBullet GUI'))
        self.declare_parameter('rate', -1.0, d(description='Real-time factor: 1 real time, k k-times, '
                                               '0 as fast as possible, <0 scenario sim.rate'))
        self.declare_parameter('camera_rate_hz', -1.0, d(description='Camera frames per sim second '
                                                         '(0 off, <0 scenario sim.camera_rate_hz)'))
        self.declare_parameter('joint_state_rate_hz', -1.0, d(description='/joint_states per sim second '
                                                              '(<0 scenario sim.joint_state_rate_hz)'))
        self.declare_parameter('clock_rate_hz', 250.0, d(description='/clock messages per sim second'))
        self.declare_parameter('seed', 0, d(description='Seed of the first scene reset'))
        self.declare_parameter('depth_noise', True, d(description='Add the scenario depth noise to the depth image'))

        gp = self.get_parameter
        self.sc = load_scenario(gp('scenario').value or None)
        sim = self.sc.sim
        rate = float(gp('rate').value)
        self.rate = float(sim['rate']) if rate < 0 else rate
        cam = float(gp('camera_rate_hz').value)
        self.camera_period = self._period(float(sim.get('camera_rate_hz', 5.0)) if cam < 0 else cam)
        js = float(gp('joint_state_rate_hz').value)
        self.js_period = self._period(float(sim.get('joint_state_rate_hz', 100.0)) if js < 0 else js)
        self.clock_period = self._period(float(gp('clock_rate_hz').value))
        self.pose_period = self._period(float(sim.get('bottle_pose_rate_hz', 50.0)))
        self.depth_noise = bool(gp('depth_noise').value)
        self.seed = int(gp('seed').value)

        self.world = World(self.sc, gui=bool(gp('gui').value), rate=self.rate, seed=self.seed)
        self._next = {'clock': 0.0, 'js': 0.0, 'cam': 0.0, 'pose': 0.0}
        self.world.step_hooks.append(self._publish_hook)

        self.pub_clock = self.create_publisher(Clock, '/clock', QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        self.pub_js = self.create_publisher(JointState, '/joint_states', qos_profile_sensor_data)
        self.pub_rgb = self.create_publisher(Image, '/camera/color/image_raw', qos_profile_sensor_data)
        self.pub_depth = self.create_publisher(Image, '/camera/depth/image_raw', qos_profile_sensor_data)
        self.pub_info = self.create_publisher(CameraInfo, '/camera/camera_info', qos_profile_sensor_data)
        self.pub_pose = self.create_publisher(PoseStamped, '/sim/bottle_pose', qos_profile_sensor_data)
        self.pub_outcome = self.create_publisher(ThrowOutcome, '/sim/throw_outcome', 10)
        group = ReentrantCallbackGroup()
        self.create_service(ExecuteTrajectory, '/sim/execute_trajectory', self._on_execute,
                            callback_group=group)
        self.create_service(ResetScene, '/sim/reset', self._on_reset, callback_group=group)

        self._jobs: queue.Queue = queue.Queue()
        self._running = True
        self._thread = threading.Thread(target=self._physics_loop, name='physics', daemon=True)
        self._thread.start()
        self.get_logger().info(
            f'bottleflip_sim up: profile {self.sc.profile_name}, rate {self.rate or "max"}, '
            f'camera {1 / self.camera_period if self.camera_period else 0:.1f} Hz, seed {self.seed}')

    @staticmethod
    def _period(hz: float) -> float:
        return 1.0 / hz if hz > 0 else 0.0

    # ---- physics thread ------------------------------------------------------------------------
    def _physics_loop(self) -> None:
        idle_rate = self.rate if self.rate > 0 else 1.0
        self.world.set_rate(idle_rate)
        while self._running:
            try:
                fn, fut = self._jobs.get_nowait()
            except queue.Empty:
                try:
                    self.world.step()
                except Exception as exc:  # noqa: BLE001
                    if self._running and rclpy.ok():
                        self.get_logger().error(f'physics step failed: {exc}')
                    self._running = False   # context gone (Ctrl-C) or world broken
                continue
            if not fut.set_running_or_notify_cancel():
                continue
            self.world.set_rate(self.rate)
            try:
                fut.set_result(fn())
            except WorldError as exc:  # bad request: the service answers with the reason
                fut.set_exception(exc)
            except Exception as exc:  # noqa: BLE001 - unexpected: log it, keep serving
                self.get_logger().error(traceback.format_exc())
                fut.set_exception(exc)
            finally:
                self.world.set_rate(idle_rate)

    def _run_job(self, fn):
        fut: Future = Future()
        self._jobs.put((fn, fut))
        return fut.result(timeout=JOB_TIMEOUT_S)

    def _publish_hook(self, world: World) -> None:
        if not self._running:
            return
        t = world.t
        nxt = self._next
        if self.clock_period and t + 1e-9 >= nxt['clock']:
            nxt['clock'] = t + self.clock_period
            self.pub_clock.publish(Clock(clock=stamp_from_sim(t)))
        if self.js_period and t + 1e-9 >= nxt['js']:
            nxt['js'] = t + self.js_period
            names, q, qd, eff = world.joint_state()
            m = JointState()
            m.header.stamp = stamp_from_sim(t)
            m.name = names
            m.position, m.velocity, m.effort = q.tolist(), qd.tolist(), eff.tolist()
            self.pub_js.publish(m)
        if self.pose_period and t + 1e-9 >= nxt['pose']:
            nxt['pose'] = t + self.pose_period
            m = PoseStamped()
            m.header.stamp, m.header.frame_id = stamp_from_sim(t), WORLD_FRAME
            m.pose = pose_from_X(world.bottle_pose())
            self.pub_pose.publish(m)
        if self.camera_period and t + 1e-9 >= nxt['cam']:
            nxt['cam'] = t + self.camera_period
            # Rendering is the expensive part of a step: skip it when nobody listens.
            if (self.pub_rgb.get_subscription_count() or self.pub_depth.get_subscription_count()
                    or self.pub_info.get_subscription_count()):
                self._publish_camera(world, t)

    def _publish_camera(self, world: World, t: float) -> None:
        rgb, depth, _ = world.render_camera(noise=self.depth_noise)
        model = world.camera_model
        stamp = stamp_from_sim(t)
        H, W = depth.shape
        img = Image()
        img.header.stamp, img.header.frame_id = stamp, CAMERA_FRAME
        img.height, img.width, img.encoding, img.step = H, W, 'rgb8', 3 * W
        img.data = rgb.tobytes()
        dep = Image()
        dep.header.stamp, dep.header.frame_id = stamp, CAMERA_FRAME
        dep.height, dep.width, dep.encoding, dep.step = H, W, '32FC1', 4 * W
        dep.is_bigendian = False
        dep.data = depth.astype('<f4').tobytes()
        info = CameraInfo()
        info.header.stamp, info.header.frame_id = stamp, CAMERA_FRAME
        info.height, info.width = H, W
        info.distortion_model = 'plumb_bob'
        info.d = [0.0] * 5
        K = model.K
        info.k = K.reshape(-1).tolist()
        info.r = np.eye(3).reshape(-1).tolist()
        info.p = [K[0, 0], 0.0, K[0, 2], 0.0, 0.0, K[1, 1], K[1, 2], 0.0, 0.0, 0.0, 1.0, 0.0]
        self.pub_rgb.publish(img)
        self.pub_depth.publish(dep)
        self.pub_info.publish(info)

    # ---- services --------------------------------------------------------------------------------
    def _on_execute(self, req, resp):
        try:
            traj = trajectory_from_msg(req.trajectory)
            events = [event_from_msg(e) for e in req.gripper_events]
        except (ValueError, TypeError) as exc:
            resp.success, resp.message = False, f'trajectory: {exc}'
            self.get_logger().warn(f'execute rejected: {resp.message}')
            return resp
        try:
            res = self._run_job(lambda: self.world.execute(traj, events, bool(req.is_throw)))
        except Exception as exc:  # noqa: BLE001
            resp.success, resp.message = False, f'execution failed: {exc}'
            return resp
        resp.success, resp.message = bool(res.success), res.message
        resp.max_tracking_error = float(res.max_tracking_error)
        resp.release_tracking_error = float(res.release_tracking_error)
        resp.slip_translation = float(res.slip_translation)
        resp.slip_rotation = float(res.slip_rotation)
        resp.duration = float(res.duration)
        stamp = stamp_from_sim(self.world.t)
        flight = res.outcome.flight_time if res.outcome is not None else float('nan')
        resp.release_actual = release_msg(res.release_actual, stamp, flight, res.outcome)
        if not res.success:
            self.get_logger().warn(f'execute rejected: {res.message}')
            return resp
        if res.outcome is not None:
            resp.outcome = outcome_msg(res.outcome, stamp, self.world.seed)
            self.pub_outcome.publish(resp.outcome)
            self.get_logger().info(f'throw: {res.outcome.summary()} slip={res.slip_translation * 1e3:.2f}mm '
                                   f'track={res.max_tracking_error * 1e3:.1f}mrad')
        else:
            self.get_logger().info(f'motion done in {res.duration:.2f} s sim, max tracking error '
                                   f'{res.max_tracking_error * 1e3:.2f} mrad')
        return resp

    def _on_reset(self, req, resp):
        try:
            X_WB = None if req.randomize_bottle else X_from_pose(req.bottle_pose)
            X_T = X_from_pose(req.target_pose)
        except WorldError as exc:
            resp.success, resp.message = False, f'bottle_pose/target_pose: {exc}'
            return resp
        # All-zero = the scenario's target (World.reset(None) would keep the last throw's).
        target = self.sc.p_W_target if X_T is None else X_T[:3, 3]
        try:
            info = self._run_job(lambda: self.world.reset(bottle_pose=X_WB, randomize=bool(req.randomize_bottle),
                                                          target_xyz=target, seed=int(req.seed)))
        except WorldError as exc:
            resp.success, resp.message = False, str(exc)
            self.get_logger().warn(f'reset rejected: {exc}')
            return resp
        resp.success = True
        resp.message = 'scene reset'
        resp.bottle_pose = pose_from_X(info['X_WB'])
        T = np.eye(4)
        T[:3, 3] = info['target_xyz']
        resp.target_pose = pose_from_X(T)
        p_b = info['X_WB'][:3, 3]
        self.get_logger().info(f'reset: bottle at ({p_b[0]:.3f}, {p_b[1]:.3f}) m, target at '
                               f'{np.round(info["target_xyz"], 3).tolist()}, seed {info["seed"]}')
        return resp

    def shutdown(self) -> None:
        """Stop the physics thread and close the world."""
        self._running = False
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
        self.world.close()


def main(args=None):
    rclpy.init(args=args)
    node = None
    try:
        node = SimNode()
        executor = MultiThreadedExecutor(num_threads=4)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node._running = False
            node.shutdown()
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
