"""The throw scene as plain shapes, for any viewer (RViz markers, the browser).

Robot links from joint angles (forward kinematics on the shared robot model,
the same URDF as the simulator), gripper and fingers, the bottle at its pose,
both platforms, the wrist camera's frustum, the planned swing (TCP path), the
release point, the predicted flight arc of the centre of mass, the bottle's
actual path since the swing began, and the outcome. No ROS import.

Frames: everything in world W (robot base, z up), metres; poses are 4x4.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bottleflip_core import robot_model
from bottleflip_core.release_state import ReleaseState
from bottleflip_core.scenario import ARM_JOINT_NAMES, FINGER_JOINT_NAMES, Scenario

ARC_SAMPLES = 40                           # points of the predicted flight arc
SWING_SAMPLES = 60                         # TCP points of the planned swing
FRUSTUM_DEPTH_M = 0.35                     # drawn depth of the camera frustum (the far plane is metres away)
LINK_RADIUS_M = 0.055
MAX_TRACE_POINTS = 2000

# One colour per kind of body (RGBA 0..1); distinct hues so a screenshot can tell them apart.
COLORS = {
    'robot': (0.55, 0.55, 0.60, 1.0), 'gripper': (0.35, 0.35, 0.40, 1.0), 'finger': (0.12, 0.12, 0.12, 1.0),
    'bottle': (0.10, 0.45, 0.95, 1.0), 'cap': (0.95, 0.95, 0.95, 1.0),
    'start_platform': (0.95, 0.55, 0.10, 1.0), 'target_platform': (0.15, 0.80, 0.25, 1.0),
    'frustum': (0.95, 0.85, 0.10, 1.0), 'swing': (0.10, 0.85, 0.90, 1.0), 'release': (0.95, 0.10, 0.10, 1.0),
    'arc': (0.90, 0.15, 0.85, 1.0), 'trace': (0.10, 0.20, 0.90, 1.0),
    'success': (0.10, 0.75, 0.20, 1.0), 'failure': (0.90, 0.15, 0.10, 1.0), 'phase': (0.90, 0.90, 0.90, 1.0),
}


@dataclass
class Shape:
    """One drawable. kind: 'box' (size = edge lengths), 'cylinder' (size =
    diameter, diameter, length along z of X_W), 'sphere' (size = diameter),
    'line_strip' / 'line_list' / 'points' (points (N,3) in W; size[0] = line
    width or point diameter), 'text' (at X_W's origin; size[2] = text height).
    name: a stable id ('group/item'); the group is the marker namespace."""
    name: str
    kind: str
    X_W: np.ndarray = field(default_factory=lambda: np.eye(4))
    size: tuple = (0.0, 0.0, 0.0)
    rgba: tuple = (1.0, 1.0, 1.0, 1.0)
    points: np.ndarray | None = None
    text: str = ''

    @property
    def group(self) -> str:
        return self.name.split('/')[0]


def translation(p) -> np.ndarray:
    X = np.eye(4)
    X[:3, 3] = p
    return X


def segment_pose(p_a, p_b) -> tuple[np.ndarray, float]:
    """Pose (z along a->b, origin at the midpoint) and length (m) of a segment."""
    p_a, p_b = np.asarray(p_a, float), np.asarray(p_b, float)
    d = p_b - p_a
    length = float(np.linalg.norm(d))
    X = translation((p_a + p_b) / 2)
    if length > 1e-9:
        z = d / length
        helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
        x = np.cross(helper, z)
        x /= np.linalg.norm(x)
        X[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    return X, length


def flight_arc(p_WBcm, v_WBcm, flight_time_s: float, gravity_m_s2: float, n: int = ARC_SAMPLES) -> np.ndarray:
    """(n,3) ballistic path of the centre of mass from release (m, m/s, world)
    over flight_time_s under gravity -z (m/s^2): the free flight the release
    planner predicts (no drag)."""
    t = np.linspace(0.0, max(float(flight_time_s), 0.0), n)[:, None]
    g_W = np.array([0.0, 0.0, -float(gravity_m_s2)])
    return np.asarray(p_WBcm, float) + np.asarray(v_WBcm, float) * t + 0.5 * g_W * t ** 2


def frustum_lines(X_WC: np.ndarray, width: int, height: int, fx: float, fy: float, cx: float, cy: float,
                  depth_m: float = FRUSTUM_DEPTH_M) -> np.ndarray:
    """(16,3) line-list points (8 segments: 4 edges from the optical centre, 4
    of the image rectangle at depth_m) of a pinhole camera at X_WC (optical
    frame: z forward, x right, y down; intrinsics in pixels)."""
    corners_px = [(0, 0), (width, 0), (width, height), (0, height)]
    corners_C = [np.array([(u - cx) / fx * depth_m, (v - cy) / fy * depth_m, depth_m]) for u, v in corners_px]
    corners_W = [X_WC[:3, :3] @ c + X_WC[:3, 3] for c in corners_C]
    o = X_WC[:3, 3]
    pts = []
    for i in range(4):
        pts += [o, corners_W[i], corners_W[i], corners_W[(i + 1) % 4]]
    return np.array(pts)


class RobotGeometry:
    """Link frames of the arm and gripper from joint angles: Pinocchio forward
    kinematics on the 9-dof model (arm + both fingers)."""

    def __init__(self, scenario: Scenario):
        import pinocchio as pin
        self._pin = pin
        self.model = robot_model.pinocchio_model(scenario, fingers_m=None)
        self.data = self.model.createData()
        names = list(ARM_JOINT_NAMES) + list(FINGER_JOINT_NAMES)
        self._idx_q = {n: self.model.joints[self.model.getJointId(n)].idx_q for n in names}
        self._frames = {f: self.model.getFrameId(f) for f in
                        robot_model.ARM_LINK_NAMES + [robot_model.GRIPPER_BODY, robot_model.TCP_FRAME,
                                                      robot_model.CAMERA_FRAME] + robot_model.FINGER_LINKS}

    def frames(self, positions: dict) -> dict:
        """{frame name: X_W (4x4)} for joint positions {joint name: rad or m};
        missing joints stay at zero."""
        q = self._pin.neutral(self.model)
        for n, i in self._idx_q.items():
            if n in positions and math.isfinite(positions[n]):
                q[i] = positions[n]
        self._pin.framesForwardKinematics(self.model, self.data, q)
        return {f: self.data.oMf[i].homogeneous.copy() for f, i in self._frames.items()}

    def tcp_path(self, q_arm_samples: np.ndarray) -> np.ndarray:
        """(N,3) TCP positions in W along arm joint samples (N,7, rad)."""
        out = []
        for q in np.atleast_2d(q_arm_samples):
            out.append(self.frames(dict(zip(ARM_JOINT_NAMES, q)))[robot_model.TCP_FRAME][:3, 3])
        return np.array(out)


def outcome_text(success: bool, failure_reason: str, landing_error_m: float, flip_angle_rad: float,
                 tilt_rad: float) -> str:
    """One line for a throw outcome (SI units in, mm and deg out)."""
    head = 'success' if success else f'failed: {failure_reason or "unknown"}'
    return (f'{head}, landed {landing_error_m * 1e3:.0f} mm from the target centre, '
            f'flip {math.degrees(flip_angle_rad):.0f} deg, tilt {math.degrees(tilt_rad):.1f} deg')


class SceneContent:
    """What the viewers draw, kept up to date from the throw's data. Feed it
    with the set_* methods (joint states, bottle pose, target, plan, phase,
    outcome); shapes() gives the current scene."""

    def __init__(self, scenario: Scenario):
        self.sc = scenario
        self.robot = RobotGeometry(scenario)
        self.positions = dict(zip(ARM_JOINT_NAMES, scenario.robot.home_q))
        self.X_WB: np.ndarray | None = None
        self.p_W_target = np.asarray(scenario.p_W_target, float)
        self.swing_tcp: np.ndarray | None = None
        self.release: ReleaseState | None = None
        self.trace: list = []
        self.tracing = False
        self.phase = 'idle'
        self.outcome_text = ''
        self.outcome_success: bool | None = None

    # -- inputs ----------------------------------------------------------------
    def set_joint_state(self, names, positions) -> None:
        """Joint positions (rad; finger joints m) by name, e.g. a JointState's."""
        self.positions.update({n: float(p) for n, p in zip(names, positions)})

    def set_bottle_pose(self, X_WB: np.ndarray) -> None:
        """Bottle frame pose in W (4x4); its path is traced from the swing on."""
        self.X_WB = np.asarray(X_WB, float)
        if self.tracing and len(self.trace) < MAX_TRACE_POINTS:
            self.trace.append(self.X_WB[:3, 3].copy())

    def set_target(self, p_W_target) -> None:
        """Target platform top centre (W, m) of the running throw."""
        self.p_W_target = np.asarray(p_W_target, float)

    def set_planned_swing(self, q_swing: np.ndarray) -> None:
        """The planned swing: arm joint samples (N,7, rad, ARM_JOINT_NAMES order)."""
        q = np.atleast_2d(np.asarray(q_swing, float))
        if len(q) > SWING_SAMPLES:
            q = q[np.linspace(0, len(q) - 1, SWING_SAMPLES).round().astype(int)]
        self.swing_tcp = self.robot.tcp_path(q)

    def set_planned_release(self, release: ReleaseState) -> None:
        """The planned release state (release point, predicted flight)."""
        self.release = release

    def set_phase(self, phase: str) -> None:
        """Executive phase; 'reset' clears the last throw, 'swing' starts the trace."""
        self.phase = phase
        if phase == 'reset':
            self.swing_tcp, self.release, self.trace = None, None, []
            self.outcome_text, self.outcome_success, self.tracing = '', None, False
        elif phase == 'swing':
            self.trace, self.tracing = [], True

    def set_outcome(self, success: bool, text: str) -> None:
        """The throw's outcome: success and a one-line description."""
        self.outcome_success, self.outcome_text = bool(success), str(text)
        self.tracing = False

    # -- output ----------------------------------------------------------------
    def shapes(self) -> list[Shape]:
        """Every body and annotation of the current scene."""
        out = self._robot_shapes() + self._platform_shapes()
        if self.X_WB is not None:
            out += self._bottle_shapes(self.X_WB)
        if self.swing_tcp is not None and len(self.swing_tcp) > 1:
            out.append(Shape('swing/tcp_path', 'line_strip', size=(0.012, 0, 0), rgba=COLORS['swing'],
                             points=self.swing_tcp))
        if self.release is not None:
            r = self.release
            out.append(Shape('release/point', 'sphere', translation(r.p_WBcm), (0.05, 0.05, 0.05),
                             COLORS['release']))
            out.append(Shape('arc/predicted', 'line_strip', size=(0.012, 0, 0), rgba=COLORS['arc'],
                             points=flight_arc(r.p_WBcm, r.v_WBcm, r.flight_time, self.sc.sim.gravity_m_s2)))
        if len(self.trace) > 1:
            out.append(Shape('trace/actual', 'line_strip', size=(0.008, 0, 0), rgba=COLORS['trace'],
                             points=np.array(self.trace)))
        label = self.outcome_text or f'phase: {self.phase}'
        color = COLORS['phase'] if self.outcome_success is None else \
            COLORS['success' if self.outcome_success else 'failure']
        out.append(Shape('outcome/text', 'text', translation(self.p_W_target + [0, 0, 0.6]), (0, 0, 0.08),
                         color, text=label))
        return out

    def _robot_shapes(self) -> list[Shape]:
        F = self.robot.frames(self.positions)
        out = []
        links = robot_model.ARM_LINK_NAMES + [robot_model.GRIPPER_BODY]
        for a, b in zip(links[:-1], links[1:]):
            X, length = segment_pose(F[a][:3, 3], F[b][:3, 3])
            if length > 1e-3:
                out.append(Shape(f'robot/{a}', 'cylinder', X, (2 * LINK_RADIUS_M, 2 * LINK_RADIUS_M, length),
                                 COLORS['robot']))
            out.append(Shape(f'robot/{a}_joint', 'sphere', translation(F[a][:3, 3]),
                             (2.1 * LINK_RADIUS_M,) * 3, COLORS['robot']))
        bx, by, bz = robot_model.BODY_SIZE
        out.append(Shape('gripper/body', 'box', F[robot_model.GRIPPER_BODY] @ translation((0, 0, bz / 2)),
                         robot_model.BODY_SIZE, COLORS['gripper']))
        finger_z = bz + robot_model.FINGER_LEN / 2
        for side, link in zip((+1, -1), robot_model.FINGER_LINKS):
            X = F[link] @ translation((side * robot_model.FINGER_THICK / 2, 0, finger_z))
            out.append(Shape(f'gripper/{link}', 'box', X, (robot_model.FINGER_THICK, robot_model.FINGER_DEPTH,
                                                           robot_model.FINGER_LEN), COLORS['finger']))
        cam = self.sc.camera
        out.append(Shape('camera/frustum', 'line_list', size=(0.004, 0, 0), rgba=COLORS['frustum'],
                         points=frustum_lines(F[robot_model.CAMERA_FRAME], cam.width, cam.height, cam.fx, cam.fy,
                                              cam.cx, cam.cy)))
        return out

    def _platform_shapes(self) -> list[Shape]:
        out = []
        for name, top, size in (('start_platform', self.sc.p_W_start, self.sc.start_platform.size_xyz),
                                ('target_platform', self.p_W_target, self.sc.target_platform.size_xyz)):
            size = np.asarray(size, float)
            out.append(Shape(f'{name}/box', 'box', translation(np.asarray(top) - [0, 0, size[2] / 2]),
                             tuple(size), COLORS[name]))
        return out

    def _bottle_shapes(self, X_WB: np.ndarray) -> list[Shape]:
        b = self.sc.bottle
        body = X_WB @ translation((0, 0, b.body_length_m / 2))
        neck = X_WB @ translation((0, 0, b.neck_z_m))
        cap = X_WB @ translation((0, 0, b.cap_z_m))
        return [Shape('bottle/body', 'cylinder', body, (2 * b.body_radius_m, 2 * b.body_radius_m, b.body_length_m),
                      COLORS['bottle']),
                Shape('bottle/neck', 'sphere', neck, (2 * b.neck_radius_m,) * 3, COLORS['bottle']),
                Shape('bottle/cap', 'cylinder', cap, (2 * b.cap_radius_m, 2 * b.cap_radius_m, b.cap_length_m),
                      COLORS['cap'])]
