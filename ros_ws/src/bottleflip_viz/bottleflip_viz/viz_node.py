"""The visualisation node: the throw scene as visualization_msgs/MarkerArray
on viz/markers (RViz, Foxglove), and with `viewer:=true` in a browser
(viser on 127.0.0.1:`viewer_port`).

In: /joint_states, /sim/bottle_pose, /executive/phase, /executive/target,
/executive/planned_swing, /executive/planned_release, /executive/throw_outcome.
The scene itself is scene_content.SceneContent (no ROS); this node converts
messages in and markers out. Frame: world. The markers are built and sent
only while somebody subscribes to viz/markers (or the browser view is on):
an unwatched stack does not pay for drawing.
"""
from __future__ import annotations

import sys
import threading

import numpy as np
import rclpy
from bottleflip_core import msg_conversions as mc
from bottleflip_core.node_startup import exit_code_for
from bottleflip_core.scenario import ARM_JOINT_NAMES, load_scenario
from bottleflip_interfaces.msg import ReleaseState, ThrowOutcome
from geometry_msgs.msg import Point, PoseStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import Marker, MarkerArray

from bottleflip_viz.scene_content import SceneContent, Shape, outcome_text

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
MARKER_TYPES = {'box': Marker.CUBE, 'cylinder': Marker.CYLINDER, 'sphere': Marker.SPHERE,
                'line_strip': Marker.LINE_STRIP, 'line_list': Marker.LINE_LIST, 'points': Marker.SPHERE_LIST,
                'text': Marker.TEXT_VIEW_FACING}


def shape_to_marker(s: Shape, marker_id: int, stamp, frame_id: str) -> Marker:
    """One scene shape as a Marker (namespace = the shape's group)."""
    m = Marker()
    m.header.stamp, m.header.frame_id = stamp, frame_id
    m.ns, m.id, m.type, m.action = s.group, marker_id, MARKER_TYPES[s.kind], Marker.ADD
    m.pose = mc.X_to_pose(s.X_W)
    m.color.r, m.color.g, m.color.b, m.color.a = (float(c) for c in s.rgba)
    if s.kind in ('line_strip', 'line_list'):
        m.scale.x = float(s.size[0])
    elif s.kind == 'points':
        m.scale.x = m.scale.y = m.scale.z = float(s.size[0])
    elif s.kind == 'text':
        m.scale.z, m.text = float(s.size[2]), s.text
    else:
        m.scale.x, m.scale.y, m.scale.z = (float(v) for v in s.size)
    if s.points is not None:
        m.pose = mc.X_to_pose(np.eye(4))
        m.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in s.points]
    return m


class VizNode(Node):
    def __init__(self):
        super().__init__('bottleflip_viz')
        d = lambda text: ParameterDescriptor(description=text)  # noqa: E731
        self.declare_parameter('scenario', '', descriptor=d('scenario YAML ("" = packaged default)'))
        self.declare_parameter('rate_hz', 10.0, descriptor=d('marker (and viewer) updates per wall-clock second'))
        self.declare_parameter('frame_id', 'world', descriptor=d('frame of the markers'))
        self.declare_parameter('viewer', False, descriptor=d('serve the live 3-D view in a browser (viser)'))
        self.declare_parameter('viewer_port', 8080, descriptor=d('port of the browser view on 127.0.0.1'))
        rate = float(self.get_parameter('rate_hz').value)
        if not rate > 0:
            raise ValueError(f'rate_hz: {rate}, must be > 0')
        self.frame_id = str(self.get_parameter('frame_id').value)
        self.scene = SceneContent(load_scenario(self.get_parameter('scenario').value or None))
        self.lock = threading.Lock()
        self.ids: dict = {}    # shape name -> marker id (stable)
        self.view = None
        if self.get_parameter('viewer').value:
            from bottleflip_viz.browser_view import BrowserView
            self.view = BrowserView(int(self.get_parameter('viewer_port').value), on_connect=lambda cid, n: (
                self.get_logger().info(f'browser view: client {cid} connected ({n} open)')))
            self.get_logger().info(f'browser view: {self.view.url}')
        self.pub = self.create_publisher(MarkerArray, 'viz/markers', QoSProfile(depth=2))
        self.create_subscription(JointState, 'joint_states', self.on_joints, qos_profile_sensor_data)
        self.create_subscription(PoseStamped, 'sim/bottle_pose', self.on_bottle, qos_profile_sensor_data)
        self.create_subscription(String, 'executive/phase', self.on_phase, LATCHED)
        self.create_subscription(PoseStamped, 'executive/target', self.on_target, LATCHED)
        self.create_subscription(JointTrajectory, 'executive/planned_swing', self.on_swing, LATCHED)
        self.create_subscription(ReleaseState, 'executive/planned_release', self.on_release, LATCHED)
        self.create_subscription(ThrowOutcome, 'executive/throw_outcome', self.on_outcome, 10)
        # wall-clock pace: a simulator running k x real time must not multiply the drawing cost
        self.create_timer(1.0 / rate, self.tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'markers on {self.resolve_topic_name("viz/markers")} in frame {self.frame_id}, '
                               f'{rate:g} Hz')

    def on_joints(self, m):
        with self.lock:
            self.scene.set_joint_state(m.name, m.position)

    def on_bottle(self, m):
        try:
            X_WB = mc.pose_to_X(m.pose, 'bottle_pose')
        except ValueError:
            return   # a NaN pose is not drawn
        with self.lock:
            self.scene.set_bottle_pose(X_WB)

    def on_phase(self, m):
        with self.lock:
            self.scene.set_phase(m.data)

    def on_target(self, m):
        with self.lock:
            self.scene.set_target(mc.np3(m.pose.position))

    def on_swing(self, m):
        try:
            traj = mc.msg_to_traj(m, 'planned_swing')
            cols = [traj.joint_names.index(n) for n in ARM_JOINT_NAMES]
        except (ValueError, KeyError) as e:
            self.get_logger().warn(f'planned swing ignored: {e}')
            return
        with self.lock:
            self.scene.set_planned_swing(traj.q[:, cols])

    def on_release(self, m):
        try:
            rel = mc.msg_to_release(m, 'planned_release')
        except ValueError as e:
            self.get_logger().warn(f'planned release ignored: {e}')
            return
        with self.lock:
            self.scene.set_planned_release(rel)

    def on_outcome(self, m):
        with self.lock:
            self.scene.set_outcome(m.success, outcome_text(m.success, m.failure_reason, m.landing_error,
                                                           m.flip_angle, m.tilt))

    def tick(self):
        if self.view is None and self.pub.get_subscription_count() == 0:
            return   # nobody listens (no RViz, no recorder, no browser view): nothing to draw
        with self.lock:
            shapes = self.scene.shapes()
        stamp = self.get_clock().now().to_msg()
        arr = MarkerArray()
        clear = Marker()
        clear.header.stamp, clear.header.frame_id, clear.action = stamp, self.frame_id, Marker.DELETEALL
        arr.markers.append(clear)
        for s in shapes:
            arr.markers.append(shape_to_marker(s, self.ids.setdefault(s.name, len(self.ids)), stamp, self.frame_id))
        self.pub.publish(arr)
        if self.view is not None:
            self.view.update(shapes)

    def destroy_node(self):
        if self.view is not None:
            self.view.close()
        return super().destroy_node()


def main(args=None):
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = VizNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # noqa: BLE001 - bad input: one line and exit code 2; a bug re-raises
        code = exit_code_for('bottleflip_viz', exc)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if code:
        sys.exit(code)


if __name__ == '__main__':
    main()
