"""The simulated bottleflip world in PyBullet: robot, gripper, bottle, platforms.

`World` steps physics at scenario.sim.physics_rate_hz (1 kHz), drives the arm
with the computed-torque controller (controller.py) and the fingers with the
force-limited gripper (gripper.py), executes whole joint trajectories with
timed gripper events, and judges throws (outcome.py). No ROS import: the sim
node and in-process campaigns both use it.

Frames: W = world (robot base, z up); B = bottle frame (base-disc centre, z_B
to the cap); G = gripper_tcp; C = camera_optical. Poses are 4x4 numpy
matrices, SI units throughout (m, rad, s, N, N m).

Honest physics: the bottle is held by finger contact and friction only; joint
states and bottle states are written only by reset() and spawn_free_bottle(),
never during execute().
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import pybullet as p

from bottleflip_sim import bodies
from bottleflip_sim.controller import JointController
from bottleflip_sim.gripper import Gripper
from bottleflip_sim.outcome import BottleState, ThrowMonitor, ThrowOutcomeData, footprint_inside
from bottleflip_core.robot_model import CAMERA_FRAME, FINGER_LINKS, TCP_FRAME, write_robot_urdf
from bottleflip_core.scenario import ARM_JOINT_NAMES, FINGER_JOINT_NAMES, Scenario, load_scenario
from bottleflip_core.trajectory import JointTrajectoryData, TrajectoryError, cubic_hermite, quintic_hermite
from bottleflip_core.rotations import rotation_angle

# A trajectory must start within this distance (rad) of the arm's current
# position: the controller would otherwise jump.
START_TOLERANCE_RAD = 0.02
# Dense re-check of the interpolated trajectory: sampled velocities may exceed
# the knots' by this fraction before the trajectory is rejected.
SAMPLED_VELOCITY_MARGIN = 0.02
# Bottle pose given to reset(): how far off the platform top (m) and from
# upright (rad) it may be.
RESET_HEIGHT_TOLERANCE_M = 0.005
RESET_TILT_TOLERANCE_RAD = math.radians(2.0)
# Target platform: nearer than this to the robot base (horizontal, m) is refused.
MIN_TARGET_DISTANCE_M = 0.5
# After a non-throw motion, wait at most this long (s) for moving fingers to stop.
GRIPPER_SETTLE_TIMEOUT_S = 0.5
# A held bottle that touches no finger for this long (s) before the release has been dropped.
DROP_DETECT_S = 0.02


class WorldError(ValueError):
    """Bad input to the world (reset or execute); the message names the field."""


@dataclass
class GripperEventData:
    """A timed gripper command on the trajectory's time axis: time_from_start
    (s), command 'open' | 'close', width_m (open target, pad-to-pad, m),
    force_n (N), is_release (the open that releases the bottle in a throw)."""

    time_from_start: float
    command: str
    width_m: float = 0.0
    force_n: float = 0.0
    is_release: bool = False

    @classmethod
    def from_any(cls, e) -> 'GripperEventData':
        """From a GripperEventData, a tuple (t, cmd, width, force, is_release) or a
        dict with keys time_from_start (or t), command, width_m, force_n, is_release."""
        if isinstance(e, cls):
            return e
        if isinstance(e, dict):
            t = e['time_from_start'] if 'time_from_start' in e else e['t']
            return cls(float(t), str(e['command']), float(e.get('width_m', 0.0)),
                       float(e.get('force_n', 0.0)), bool(e.get('is_release', False)))
        e = tuple(e)
        return cls(float(e[0]), str(e[1]), float(e[2]) if len(e) > 2 else 0.0,
                   float(e[3]) if len(e) > 3 else 0.0, bool(e[4]) if len(e) > 4 else False)


@dataclass
class ExecutionResult:
    """Result of World.execute (see ExecuteTrajectory.srv). Tracking errors:
    max |q_ref - q| over the arm joints (rad), over the motion and at the
    bottle's separation from the fingers after the release command. Slip: bottle
    pose in the TCP frame G when the grip closed vs. at the release command
    (m, rad). release_command_state: bottle at the is_release open command;
    release_actual: bottle when it last touched the robot (free flight from
    there). duration: sim time (s)."""

    success: bool
    message: str = ''
    max_tracking_error: float = 0.0
    release_tracking_error: float = float('nan')
    release_actual: BottleState | None = None
    release_command_state: BottleState | None = None
    slip_translation: float = float('nan')
    slip_rotation: float = float('nan')
    outcome: ThrowOutcomeData | None = None
    duration: float = 0.0
    torque_saturated_steps: int = 0
    velocity_limited_steps: int = 0
    # Collisions during the motion: steps with robot self-contact (finger-finger
    # excluded) and the link pairs involved; steps in which the bottle touched
    # a robot link other than the fingers (e.g. the swing hit the arm).
    self_collision_steps: int = 0
    self_collision_pairs: tuple = ()
    bottle_arm_contact_steps: int = 0


def sample_dense(traj: JointTrajectoryData, times: np.ndarray):
    """Vectorised JointTrajectoryData.sample: (q, qd, qdd) arrays of shape
    (len(times), n) at the times (s), with the same interpolation and the same
    hold-at-the-ends rule (zero velocity and acceleration outside [t0, tN])."""
    ts = traj.t
    times = np.asarray(times, float)
    n = traj.q.shape[1]
    Q = np.empty((len(times), n))
    QD = np.zeros((len(times), n))
    QDD = np.zeros((len(times), n))
    before = times <= ts[0]
    after = times >= ts[-1]
    Q[before] = traj.q[0]
    Q[after & ~before] = traj.q[-1]
    inside = ~(before | after)
    if len(ts) > 1 and np.any(inside):
        tt = times[inside]
        k = np.searchsorted(ts, tt, side='right') - 1
        h = (ts[k + 1] - ts[k])[:, None]
        s = ((tt - ts[k])[:, None]) / h
        q0, q1 = traj.q[k], traj.q[k + 1]
        if traj.qd is None:
            v = (q1 - q0) / h
            Q[inside], QD[inside] = q0 + s * (q1 - q0), v
        elif traj.qdd is not None:
            Q[inside], QD[inside], QDD[inside] = quintic_hermite(q0, traj.qd[k], traj.qdd[k], q1, traj.qd[k + 1],
                                                          traj.qdd[k + 1], h, s)
        else:
            Q[inside], QD[inside], QDD[inside] = cubic_hermite(q0, traj.qd[k], q1, traj.qd[k + 1], h, s)
    return Q, QD, QDD


def _pose(pos, quat) -> np.ndarray:
    X = np.eye(4)
    X[:3, :3] = np.asarray(p.getMatrixFromQuaternion(quat)).reshape(3, 3)
    X[:3, 3] = pos
    return X


def _inv(X: np.ndarray) -> np.ndarray:
    Xi = np.eye(4)
    Xi[:3, :3] = X[:3, :3].T
    Xi[:3, 3] = -X[:3, :3].T @ X[:3, 3]
    return Xi


class World:
    """PyBullet world of one scenario. Headless by default (p.DIRECT).

    rate: real-time factor (1 = real time, k = k x real time, 0 = as fast as
    possible); default scenario.sim.rate."""

    def __init__(self, scenario: Scenario | None = None, gui: bool = False,
                 rate: float | None = None, seed: int = 0):
        self.sc = scenario if scenario is not None else load_scenario()
        self.gui = gui
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        if gui:
            p.resetDebugVisualizerCamera(2.2, 50.0, -25.0, [0.8, 0.0, 0.1], physicsClientId=self.client)
        sim = self.sc.sim
        self.dt = 1.0 / float(sim['physics_rate_hz'])
        self.rate = float(sim['rate'] if rate is None else rate)
        p.resetSimulation(physicsClientId=self.client)
        p.setPhysicsEngineParameter(fixedTimeStep=self.dt, deterministicOverlappingPairs=1,
                                    physicsClientId=self.client)
        self.g_W = np.array([0.0, 0.0, -float(sim.get('gravity_m_s2', 9.81))])
        p.setGravity(*self.g_W.tolist(), physicsClientId=self.client)
        self._load_robot()
        self._load_scene()
        self.t = 0.0                       # sim time, s (monotonic over resets)
        self.step_hooks = []               # callables f(world) after every physics step
        self._wall0 = None
        self._sim0 = 0.0
        self._camera_model = None
        self.bottle = None
        self.reset(seed=seed)

    # ---- construction ------------------------------------------------------
    def _load_robot(self) -> None:
        c = self.client
        self.urdf_path = write_robot_urdf(self.sc)
        # Inertias from the URDF (PyBullet would otherwise recompute them from
        # the collision shapes): the sim then has the planner's dynamics.
        flags = (p.URDF_USE_SELF_COLLISION | p.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT
                 | p.URDF_USE_INERTIA_FROM_FILE)
        base = self.sc.raw['robot'].get('base_xyz', [0.0, 0.0, 0.0])
        self.robot = p.loadURDF(self.urdf_path, basePosition=base, useFixedBase=True, flags=flags,
                                physicsClientId=c)
        self.joint_index, self.link_index = {}, {}
        self.q_lower, self.q_upper = np.zeros(7), np.zeros(7)
        for j in range(p.getNumJoints(self.robot, physicsClientId=c)):
            info = p.getJointInfo(self.robot, j, physicsClientId=c)
            self.joint_index[info[1].decode()] = j
            self.link_index[info[12].decode()] = j
            p.changeDynamics(self.robot, j, linearDamping=0.0, angularDamping=0.0,
                             jointDamping=0.0, physicsClientId=c)
        self.arm_idx = [self.joint_index[n] for n in ARM_JOINT_NAMES]
        self.finger_idx = [self.joint_index[n] for n in FINGER_JOINT_NAMES]
        self._arm_finger_idx = self.arm_idx + self.finger_idx
        for i, j in enumerate(self.arm_idx):
            info = p.getJointInfo(self.robot, j, physicsClientId=c)
            self.q_lower[i], self.q_upper[i] = info[8], info[9]
        g = self.sc.gripper
        for name in FINGER_LINKS:
            p.changeDynamics(self.robot, self.link_index[name],
                             lateralFriction=float(g['pad_friction']),
                             spinningFriction=float(g.get('pad_spinning_friction', 0.0)),
                             frictionAnchor=int(bool(g.get('pad_friction_anchor', False))),
                             physicsClientId=c)
        self.finger_link_ids = {self.link_index[n] for n in FINGER_LINKS}
        self.tcp_link = self.link_index[TCP_FRAME]
        self.camera_link = self.link_index[CAMERA_FRAME]
        self.controller = JointController(c, self.robot, self.arm_idx, self.finger_idx, self.sc)
        self.controller.disable_default_motors()
        self.gripper = Gripper(c, self.robot, self.finger_idx, g)

    def _load_scene(self) -> None:
        c, raw = self.client, self.sc.raw
        self.floor = bodies.create_floor(c, float(raw['floor']['z_m']),
                                         float(raw['floor'].get('friction', 0.8)))
        sp, tp = raw['start_platform'], raw['target_platform']
        self.start_size = np.asarray(sp['size_xyz'], float)
        self.target_size = np.asarray(tp['size_xyz'], float)
        self.start_center = np.asarray(sp['center_xyz'], float)
        self.start_platform = bodies.create_platform(c, self.start_center, self.start_size,
                                                     float(sp.get('friction', 0.8)))
        self.target_center = np.asarray(tp['center_xyz'], float)
        self.target_platform = bodies.create_platform(c, self.target_center, self.target_size,
                                                      float(tp.get('friction', 0.8)),
                                                      rgba=(0.35, 0.55, 0.35, 1.0))

    def close(self) -> None:
        """Disconnect from PyBullet."""
        if self.client is not None and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = None

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass

    # ---- reset ---------------------------------------------------------------
    def _check_target(self, xyz) -> np.ndarray:
        xyz = np.asarray(xyz, float).reshape(-1)
        if xyz.shape != (3,) or not np.all(np.isfinite(xyz)):
            raise WorldError(f'target_pose: position must be 3 finite numbers, got {xyz.tolist()}')
        d = float(np.hypot(xyz[0], xyz[1]))
        if d < MIN_TARGET_DISTANCE_M:
            raise WorldError(f'target_pose: platform top centre {d:.3f} m from the robot base; '
                             f'must be >= {MIN_TARGET_DISTANCE_M} m')
        floor_z = float(self.sc.raw['floor']['z_m'])
        if not floor_z < xyz[2] <= 2.0:
            raise WorldError(f'target_pose: top height z={xyz[2]:.3f} m outside ({floor_z}, 2.0] m')
        half = (self.start_size[:2] + self.target_size[:2]) / 2.0
        if np.all(np.abs(xyz[:2] - self.start_center[:2]) < half):
            raise WorldError('target_pose: target platform would overlap the start platform')
        return xyz

    def _check_bottle_pose(self, X_WB) -> np.ndarray:
        X = np.asarray(X_WB, float)
        if X.shape != (4, 4) or not np.all(np.isfinite(X)):
            raise WorldError('bottle_pose: must be a finite 4x4 pose')
        R = X[:3, :3]
        if np.linalg.norm(R.T @ R - np.eye(3)) > 1e-4 or np.linalg.det(R) < 0:
            raise WorldError('bottle_pose: orientation is not a rotation (normalise the quaternion)')
        if math.acos(float(np.clip(R[2, 2], -1, 1))) > RESET_TILT_TOLERANCE_RAD:
            raise WorldError(f'bottle_pose: bottle must stand upright on the start platform '
                             f'(tilt <= {math.degrees(RESET_TILT_TOLERANCE_RAD):.1f} deg)')
        top_z = self.start_center[2]
        if abs(X[2, 3] - top_z) > RESET_HEIGHT_TOLERANCE_M:
            raise WorldError(f'bottle_pose: base z={X[2, 3]:.4f} m is not on the start platform top '
                             f'(z={top_z:.4f} +- {RESET_HEIGHT_TOLERANCE_M} m)')
        r = float(self.sc.bottle['body_radius_m'])
        if not footprint_inside(X[:3, 3], r, self.start_center, self.start_size):
            raise WorldError(f'bottle_pose: footprint at ({X[0, 3]:.3f}, {X[1, 3]:.3f}) m is not '
                             f'entirely on the start platform top centred at '
                             f'({self.start_center[0]:.3f}, {self.start_center[1]:.3f}) m')
        # Stand exactly upright on the top (a rest pose, not a drop).
        yaw = math.atan2(R[1, 0], R[0, 0])
        X_clean = np.eye(4)
        X_clean[:3, :3] = np.array([[math.cos(yaw), -math.sin(yaw), 0],
                                    [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
        X_clean[:3, 3] = [X[0, 3], X[1, 3], top_z]
        return X_clean

    def reset(self, bottle_pose=None, randomize: bool = False, target_xyz=None,
              seed: int | None = None) -> dict:
        """Reset the scene: robot to home_q, gripper open, bottle at rest on the
        start platform, target platform moved to `target_xyz` (top centre, W, m).

        bottle_pose: 4x4 X_WB (base on the start top, upright) or None for the
        scenario default; randomize: draw the bottle offset/yaw from
        scenario.bottle random_* bounds with numpy Generator(seed). Raises
        WorldError naming the field on bad input (the world is unchanged).
        Returns dict(X_WB, target_xyz, seed)."""
        seed = 0 if seed is None else int(seed)
        target = self.target_center if target_xyz is None else self._check_target(target_xyz)
        rng = np.random.default_rng(seed)
        b = self.sc.bottle
        if randomize:
            a = float(b.get('random_xy_offset_m', 0.0))
            yaw_max = float(b.get('random_yaw_rad', 0.0))
            off = rng.uniform(-a, a, 2)
            yaw = float(rng.uniform(-yaw_max, yaw_max))
            X = np.eye(4)
            X[:3, :3] = np.array([[math.cos(yaw), -math.sin(yaw), 0],
                                  [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
            X[:3, 3] = [self.start_center[0] + off[0], self.start_center[1] + off[1],
                        self.start_center[2]]
            X_WB = self._check_bottle_pose(X)
        elif bottle_pose is not None:
            X_WB = self._check_bottle_pose(bottle_pose)
        else:
            off = np.asarray(b.get('default_xy_offset_m', [0.0, 0.0]), float)
            X = np.eye(4)
            X[:3, 3] = [self.start_center[0] + off[0], self.start_center[1] + off[1],
                        self.start_center[2]]
            X_WB = self._check_bottle_pose(X)
        # --- all input valid: change the world ---
        c = self.client
        self.seed = seed
        self.rng = rng                                 # camera noise etc.
        self.target_center = np.asarray(target, float)
        half_z = self.target_size[2] / 2.0
        p.resetBasePositionAndOrientation(self.target_platform,
                                          (self.target_center - [0, 0, half_z]).tolist(),
                                          [0, 0, 0, 1], physicsClientId=c)
        for i, j in enumerate(self.arm_idx):
            p.resetJointState(self.robot, j, float(self.sc.home_q[i]), 0.0, physicsClientId=c)
        self.gripper.reset()
        self.controller.clear_payload()
        self.q_hold = self.sc.home_q.copy()
        if self.bottle is not None:
            p.removeBody(self.bottle, physicsClientId=c)
        self.bottle = bodies.create_bottle(c, self.sc, X_WB[:3, 3],
                                           bodies.quat_from_R(X_WB[:3, :3]))
        self.bottle_com_z = float(p.getDynamicsInfo(self.bottle, -1, physicsClientId=c)[3][2])
        # A new body may reuse an old id: undo any filter left by spawn_free_bottle.
        for link in range(-1, p.getNumJoints(self.robot, physicsClientId=c)):
            p.setCollisionFilterPair(self.bottle, self.robot, -1, link, 1, physicsClientId=c)
        self.X_GB_grasp = None            # bottle in the TCP frame when the grip closed
        self._holding = False
        self._last_outcome = None
        return dict(X_WB=X_WB, target_xyz=self.target_center.copy(), seed=seed)

    # ---- state access ----------------------------------------------------------
    def arm_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q rad, qd rad/s) of the 7 arm joints in ARM_JOINT_NAMES order."""
        st = p.getJointStates(self.robot, self.arm_idx, physicsClientId=self.client)
        return np.array([s[0] for s in st]), np.array([s[1] for s in st])

    def joint_state(self) -> tuple[list, np.ndarray, np.ndarray, np.ndarray]:
        """(names, q, qd, effort) of the 7 arm + 2 finger joints (rad | m, rad/s | m/s, N m | N)."""
        idx = self.arm_idx + self.finger_idx
        st = p.getJointStates(self.robot, idx, physicsClientId=self.client)
        return (ARM_JOINT_NAMES + FINGER_JOINT_NAMES, np.array([s[0] for s in st]),
                np.array([s[1] for s in st]), np.array([s[3] for s in st]))

    def X_W_link(self, link_name: str) -> np.ndarray:
        """4x4 pose (W) of a robot link frame, e.g. TCP_FRAME or CAMERA_FRAME."""
        ls = p.getLinkState(self.robot, self.link_index[link_name], computeForwardKinematics=True,
                            physicsClientId=self.client)
        return _pose(ls[4], ls[5])

    def X_WG(self) -> np.ndarray:
        """Pose of the gripper TCP frame G in world (4x4)."""
        return self.X_W_link(TCP_FRAME)

    def bottle_pose(self) -> np.ndarray:
        """Ground truth X_WB (4x4, m). Evaluation only: perception must not use it."""
        return self._bottle_pose_com()[0]

    def _bottle_pose_com(self) -> tuple[np.ndarray, np.ndarray]:
        # Same convention as bodies.bottle_pose (base frame = COM), with the
        # COM height cached: this runs every physics step of a throw.
        pos_cm, quat = p.getBasePositionAndOrientation(self.bottle, physicsClientId=self.client)
        X_WB = _pose(pos_cm, quat)
        p_cm = np.asarray(pos_cm, float)
        X_WB[:3, 3] = p_cm - X_WB[:3, 2] * self.bottle_com_z
        return X_WB, p_cm

    def bottle_state(self) -> BottleState:
        """Ground truth bottle state now (world frame). Evaluation only.

        PyBullet integrates semi-implicitly (v += a dt, then x += v dt), so its
        stored COM velocity is the mean over the last step, the velocity at
        t - dt/2. Adding gravity's half step gives the velocity at t, the one
        whose ballistic parabola the simulated flight follows exactly."""
        v, w = p.getBaseVelocity(self.bottle, physicsClientId=self.client)
        X_WB, p_cm = self._bottle_pose_com()
        return BottleState(X_WB, np.asarray(w, float), np.asarray(v, float) + self.g_W * (0.5 * self.dt),
                           p_cm, self.t)

    def X_GB(self) -> np.ndarray:
        """Bottle frame B in the gripper TCP frame G (4x4), ground truth."""
        return _inv(self.X_WG()) @ self.bottle_pose()

    def slip_since_grasp(self) -> tuple[float, float]:
        """(translation m, rotation rad) of the bottle in G since the grip closed; NaN if no grasp."""
        if self.X_GB_grasp is None:
            return float('nan'), float('nan')
        D = _inv(self.X_GB_grasp) @ self.X_GB()
        return float(np.linalg.norm(self.X_GB()[:3, 3] - self.X_GB_grasp[:3, 3])), rotation_angle(D[:3, :3])

    def bottle_contacts(self) -> set:
        """What the bottle touches now: subset of {'robot', 'finger', 'arm',
        'target', 'start', 'floor'} ('robot' = any robot link, 'finger' = a
        finger link, 'arm' = any other robot link)."""
        out = set()
        for cp in p.getContactPoints(bodyA=self.bottle, physicsClientId=self.client):
            other, link = cp[2], cp[4]
            if other == self.robot:
                out.add('robot')
                out.add('finger' if link in self.finger_link_ids else 'arm')
            elif other == self.target_platform:
                out.add('target')
            elif other == self.start_platform:
                out.add('start')
            elif other == self.floor:
                out.add('floor')
        return out

    def robot_self_contacts(self) -> list:
        """Pairs of robot link names in contact with each other (finger-finger excluded)."""
        cps = p.getContactPoints(bodyA=self.robot, bodyB=self.robot, physicsClientId=self.client)
        if not cps:
            return []
        names = {v: k for k, v in self.link_index.items()}
        names[-1] = 'lbr_iiwa_link_0'
        pairs = set()
        for cp in cps:
            a, b = cp[3], cp[4]
            if a in self.finger_link_ids and b in self.finger_link_ids:
                continue
            pairs.add(tuple(sorted((names.get(a, str(a)), names.get(b, str(b))))))
        return sorted(pairs)

    def solve_tcp_ik(self, X_WG_target: np.ndarray, q0: np.ndarray | None = None,
                     iterations: int = 200, tol_m: float = 1e-5) -> tuple[np.ndarray, float, float]:
        """Arm angles (rad) putting the TCP frame G at X_WG_target (4x4, W), by
        damped least squares on the Pinocchio model of the robot (fingers at
        their current opening), from q0 (default: current). For tests and
        benchmarks; the planners have their own IK. The simulation is not
        touched. Returns (q, position error m, rotation error rad)."""
        import pinocchio as pin
        ctrl = self.controller
        model = ctrl.model
        data = model.createData()
        fid = model.getFrameId(TCP_FRAME)
        qf, _ = self.gripper.state()
        q = (self.arm_state()[0] if q0 is None else np.asarray(q0, float)).copy()
        qa = np.zeros(model.nq)
        X_t = pin.SE3(np.asarray(X_WG_target[:3, :3], float), np.asarray(X_WG_target[:3, 3], float))
        pos_err = rot_err = float('inf')
        for _ in range(iterations):
            qa[ctrl._iq] = np.concatenate([q, qf])
            pin.framesForwardKinematics(model, data, qa)
            X = data.oMf[fid]
            e_p = X_t.translation - X.translation
            e_r = pin.log3(X_t.rotation @ X.rotation.T)          # world-frame rotation error
            pos_err, rot_err = float(np.linalg.norm(e_p)), float(np.linalg.norm(e_r))
            if pos_err < tol_m and rot_err < 1e-4:
                break
            J = pin.computeFrameJacobian(model, data, qa, fid, pin.LOCAL_WORLD_ALIGNED)[:, ctrl._iv[:7]]
            e = np.concatenate([e_p, e_r])
            dq = J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), e)
            q = np.clip(q + np.clip(dq, -0.2, 0.2), self.q_lower, self.q_upper)
        return q, pos_err, rot_err

    # ---- camera -------------------------------------------------------------------
    @property
    def camera_model(self):
        """CameraModel of the wrist camera (intrinsics of every render)."""
        if self._camera_model is None:
            from bottleflip_core.camera_model import CameraModel
            self._camera_model = CameraModel.from_scenario(self.sc)
        return self._camera_model

    def render_camera(self, noise: bool | None = None):
        """Render the wrist camera at its current pose. Returns (rgb uint8
        HxWx3, depth float32 HxW m along optical z, NaN invalid, X_WC 4x4).
        noise: None = scenario.camera.depth_noise.enabled."""
        from bottleflip_sim.camera import render
        X_WC = self.X_W_link(CAMERA_FRAME)
        model = self.camera_model
        use_noise = model.noise_enabled if noise is None else bool(noise)
        rgb, depth = render(self.client, X_WC, model, rng=self.rng, noise=use_noise)
        return rgb, depth, X_WC

    # ---- stepping --------------------------------------------------------------------
    def set_rate(self, rate: float) -> None:
        """Real-time factor: 1 real time, k k-times, 0 as fast as possible."""
        if not (math.isfinite(rate) and rate >= 0):
            raise WorldError(f'rate: must be a finite number >= 0, got {rate}')
        self.rate = float(rate)
        self._wall0 = None

    def _pace(self) -> None:
        if self.rate <= 0:
            self._wall0 = None
            return
        now = time.monotonic()
        if self._wall0 is None:
            self._wall0, self._sim0 = now, self.t
            return
        ahead = (self.t - self._sim0) / self.rate - (now - self._wall0)
        if ahead > 0.002:
            time.sleep(ahead)
        elif ahead < -0.1:  # fell behind (e.g. rendering): do not try to catch up
            self._wall0, self._sim0 = now, self.t

    def _control_step(self, q_ref, qd_ref, qdd_ref):
        st = p.getJointStates(self.robot, self._arm_finger_idx, physicsClientId=self.client)
        q = np.array([s[0] for s in st[:7]])
        qd = np.array([s[1] for s in st[:7]])
        qf = np.array([st[7][0], st[8][0]])
        qdf = np.array([st[7][1], st[8][1]])
        out = self.controller.compute(q, qd, q_ref, qd_ref, qdd_ref, qf, qdf)
        self.controller.apply(out.tau)
        p.stepSimulation(physicsClientId=self.client)
        self.t += self.dt
        for hook in list(self.step_hooks):
            hook(self)
        self._pace()
        return q, out

    def step(self, n: int = 1) -> None:
        """Advance n physics steps holding the arm at its last commanded position."""
        z = np.zeros(7)
        for _ in range(int(n)):
            self._control_step(self.q_hold, z, z)
            self._update_grip()

    def nominal_payload(self) -> tuple[float, np.ndarray, np.ndarray]:
        """Bottle as a payload at the nominal cap grasp (TCP at z_B = cap top
        - 10 mm, z_B = -z_G): (mass kg, COM in G m, inertia about the COM in G
        axes kg m^2), for the controller's load data."""
        b = self.sc.bottle
        z_tcp_B = float(b['cap_z_m']) + float(b['cap_length_m']) / 2.0 - 0.01
        p_G_com = np.array([0.0, 0.0, z_tcp_B - float(b['com_z_m'])])
        R_GB = np.diag([1.0, -1.0, -1.0])
        I_G = R_GB @ np.diag(b['inertia_com_kg_m2']) @ R_GB.T
        return float(b['mass_kg']), p_G_com, I_G

    def _update_grip(self) -> None:
        if self.gripper.command.mode == 'close' and self.X_GB_grasp is None and self.gripper.is_holding():
            if 'finger' in self.bottle_contacts():
                self.X_GB_grasp = self.X_GB()
                self._holding = True
                self.controller.set_payload(*self.nominal_payload())
        if self.gripper.command.mode == 'open' and (self.X_GB_grasp is not None or self.controller.payload_kg):
            self.X_GB_grasp = None
            self._holding = False
            self.controller.clear_payload()

    # ---- validation ----------------------------------------------------------------------
    def validate_trajectory(self, traj: JointTrajectoryData) -> JointTrajectoryData:
        """Check a trajectory against the URDF position limits, the profile's
        velocity limits (knots and the 1 kHz interpolation), the arm joint
        names and the current arm position. Returns it in ARM_JOINT_NAMES
        order; raises TrajectoryError naming the point and the reason."""
        if not isinstance(traj, JointTrajectoryData):
            raise TrajectoryError('trajectory: expected JointTrajectoryData')
        if len(set(traj.joint_names)) != len(traj.joint_names):
            raise TrajectoryError(f'joint names: duplicates in {traj.joint_names}')
        traj.validate(q_lower=None, q_upper=None, qd_max=None, expected_names=ARM_JOINT_NAMES)
        tr = traj.reordered(ARM_JOINT_NAMES)
        tr.validate(q_lower=self.q_lower, q_upper=self.q_upper, qd_max=self.sc.velocity_limits,
                    expected_names=ARM_JOINT_NAMES)
        q_now, _ = self.arm_state()
        d = np.abs(tr.q[0] - q_now)
        if np.max(d) > START_TOLERANCE_RAD:
            j = int(np.argmax(d))
            raise TrajectoryError(f'point 0: position of {ARM_JOINT_NAMES[j]} = {tr.q[0, j]:.4f} rad is '
                                  f'{d[j]:.4f} rad from the current {q_now[j]:.4f} rad '
                                  f'(tolerance {START_TOLERANCE_RAD} rad)')
        vmax = self.sc.velocity_limits * (1 + SAMPLED_VELOCITY_MARGIN)
        times = np.arange(tr.t[0], tr.t[-1], self.dt)
        Q, QD, _ = sample_dense(tr, times)
        bad_v = np.abs(QD) > vmax
        bad_q = (Q < self.q_lower - 1e-6) | (Q > self.q_upper + 1e-6)
        if np.any(bad_v):
            i, j = (int(v) for v in np.argwhere(bad_v)[0])
            t = times[i]
            k = int(np.searchsorted(tr.t, t, side='right') - 1)
            raise TrajectoryError(f'segment {k}->{k + 1} (t={t:.3f} s): interpolated velocity of '
                                  f'{ARM_JOINT_NAMES[j]} = {QD[i, j]:.3f} rad/s exceeds the limit '
                                  f'{self.sc.velocity_limits[j]:.3f} rad/s')
        if np.any(bad_q):
            i, j = (int(v) for v in np.argwhere(bad_q)[0])
            raise TrajectoryError(f't={times[i]:.3f} s: interpolated position of {ARM_JOINT_NAMES[j]} = '
                                  f'{Q[i, j]:.4f} rad outside [{self.q_lower[j]:.4f}, '
                                  f'{self.q_upper[j]:.4f}]')
        return tr

    def _validate_events(self, events) -> list:
        out = []
        g = self.sc.gripper
        for i, e in enumerate(events or []):
            try:
                ev = GripperEventData.from_any(e)
            except (TypeError, ValueError, KeyError, IndexError) as exc:
                raise TrajectoryError(f'gripper event {i}: malformed ({exc})') from exc
            if not (math.isfinite(ev.time_from_start) and ev.time_from_start >= 0):
                raise TrajectoryError(f'gripper event {i}: time_from_start {ev.time_from_start} '
                                      f'must be finite and >= 0')
            if ev.command not in ('open', 'close'):
                raise TrajectoryError(f"gripper event {i}: command '{ev.command}' is not 'open' or 'close'")
            if not (math.isfinite(ev.width_m) and 0 <= ev.width_m <= float(g['max_width_m']) + 1e-9):
                raise TrajectoryError(f'gripper event {i}: width_m {ev.width_m} outside '
                                      f'[0, {g["max_width_m"]}] m')
            if not (math.isfinite(ev.force_n) and 0 <= ev.force_n <= float(g['max_force_n']) + 1e-9):
                raise TrajectoryError(f'gripper event {i}: force_n {ev.force_n} outside '
                                      f'[0, {g["max_force_n"]}] N')
            if ev.is_release and ev.command != 'open':
                raise TrajectoryError(f'gripper event {i}: is_release needs an open command')
            out.append(ev)
        if sum(e.is_release for e in out) > 1:
            raise TrajectoryError('gripper events: more than one is_release event')
        return sorted(out, key=lambda e: e.time_from_start)

    # ---- execution ---------------------------------------------------------------------------
    def execute(self, traj: JointTrajectoryData, gripper_events=(), is_throw: bool = False,
                flips: int = 1) -> ExecutionResult:
        """Run a joint trajectory with timed gripper events in the 1 kHz loop.

        traj: arm joints (any order of ARM_JOINT_NAMES), t s from start,
        q rad, qd rad/s, qdd rad/s^2. gripper_events: GripperEventData, dicts
        or tuples (time_from_start s, 'open'|'close', width_m, force_n,
        is_release). Invalid input returns success=False with the reason and
        leaves the world unchanged. For is_throw, after the motion the world
        keeps stepping (arm holding the final point) until the bottle settles
        or the scenario's timeouts pass, then judges the throw."""
        try:
            tr = self.validate_trajectory(traj)
            events = self._validate_events(gripper_events)
            if is_throw and not any(e.is_release for e in events):
                raise TrajectoryError('gripper events: a throw needs one is_release open event')
        except TrajectoryError as exc:
            return ExecutionResult(success=False, message=str(exc))
        t_start = self.t
        res = ExecutionResult(success=True)
        monitor = ThrowMonitor(self.sc, self.target_center, self.target_size, flips) if is_throw else None
        pending = list(events)
        t_end = max(tr.duration, max((e.time_from_start for e in pending), default=0.0))
        n_steps = int(round(t_end / self.dt)) + 1
        # References of every control step at once (the loop only indexes them).
        Q_ref, QD_ref, QDD_ref = sample_dense(tr, np.arange(n_steps) * self.dt)
        release_q_err_pending = False
        no_finger_s = 0.0
        self_pairs = set()
        k = 0
        while k < n_steps:
            t_rel = k * self.dt
            while pending and pending[0].time_from_start <= t_rel + 1e-9:
                ev = pending.pop(0)
                if ev.command == 'close':
                    self.gripper.close(ev.force_n)
                else:
                    if ev.is_release:
                        res.release_command_state = self.bottle_state()
                        res.slip_translation, res.slip_rotation = self.slip_since_grasp()
                        if monitor is not None:
                            monitor.release(res.release_command_state)
                            if not self._holding:
                                monitor.mark_dropped()
                        release_q_err_pending = True
                    self.gripper.open(ev.width_m if ev.width_m > 0 else None, ev.force_n or None)
            q_ref = Q_ref[k]
            q, out = self._control_step(q_ref, QD_ref[k], QDD_ref[k])
            err = float(np.max(np.abs(q_ref - q)))
            res.max_tracking_error = max(res.max_tracking_error, err)
            res.torque_saturated_steps += out.torque_saturated
            res.velocity_limited_steps += out.velocity_limited
            self._update_grip()
            touching = self.bottle_contacts()
            pairs = self.robot_self_contacts()
            if pairs:
                res.self_collision_steps += 1
                self_pairs.update(pairs)
            if 'arm' in touching:
                res.bottle_arm_contact_steps += 1
            if self._holding and monitor is not None and not monitor.released:
                no_finger_s = 0.0 if 'finger' in touching else no_finger_s + self.dt
                if no_finger_s >= DROP_DETECT_S:
                    monitor.mark_dropped()
            if monitor is not None and monitor.released:
                monitor.update(self.bottle_state(), self.dt, touching)
            if release_q_err_pending and 'robot' not in touching:
                res.release_tracking_error = err
                res.release_actual = self.bottle_state()
                release_q_err_pending = False
            k += 1
        res.self_collision_pairs = tuple(sorted(self_pairs))
        self.q_hold = tr.q[-1].copy()
        z = np.zeros(7)
        if monitor is not None:
            while not monitor.done:
                self._control_step(self.q_hold, z, z)
                touching = self.bottle_contacts()
                monitor.update(self.bottle_state(), self.dt, touching)
                if release_q_err_pending and 'robot' not in touching:
                    q, _ = self.arm_state()
                    res.release_tracking_error = float(np.max(np.abs(self.q_hold - q)))
                    res.release_actual = self.bottle_state()
                    release_q_err_pending = False
                if not monitor.released:  # nothing was released: stop waiting
                    break
            res.outcome = monitor.outcome()
            res.outcome.slip_translation = res.slip_translation
            res.outcome.slip_rotation = res.slip_rotation
            if res.release_actual is None:
                res.release_actual = res.release_command_state
            self._last_outcome = res.outcome
            res.message = res.outcome.summary()
        else:
            t_wait = 0.0
            while t_wait < GRIPPER_SETTLE_TIMEOUT_S:
                _, qdf = self.gripper.state()
                if np.max(np.abs(qdf)) < 1e-3 and (self.gripper.command.mode == 'open'
                                                   or self.gripper.is_holding() or self.gripper.width() < 1e-3):
                    break
                self._control_step(self.q_hold, z, z)
                self._update_grip()
                t_wait += self.dt
            res.message = 'motion done'
            if res.release_actual is None and res.release_command_state is not None:
                res.release_actual = res.release_command_state
        if res.self_collision_steps:
            res.message += (f'; robot self-collision in {res.self_collision_steps} steps: '
                            f'{[" / ".join(pr) for pr in res.self_collision_pairs]}')
        if res.bottle_arm_contact_steps:
            res.message += f'; bottle touched the arm (not the fingers) in {res.bottle_arm_contact_steps} steps'
        res.duration = self.t - t_start
        return res

    # ---- free bottles ------------------------------------------------------------------------
    def spawn_free_bottle(self, X_WB: np.ndarray, w_WB=(0.0, 0.0, 0.0), v_WBcm=(0.0, 0.0, 0.0),
                          ignore_robot: bool = True) -> BottleState:
        """Teleport the bottle to X_WB (4x4, W) with angular velocity w_WB
        (rad/s, W) and COM velocity v_WBcm (m/s, W), for tests and
        validation without the arm. ignore_robot: no contacts between bottle
        and robot (undone by reset). Returns the spawned state."""
        X_WB = np.asarray(X_WB, float)
        for name, a in (('X_WB', X_WB), ('w_WB', np.asarray(w_WB, float)),
                        ('v_WBcm', np.asarray(v_WBcm, float))):
            if not np.all(np.isfinite(a)):
                raise WorldError(f'{name}: must be finite')
        self.gripper.open()
        self.X_GB_grasp = None
        self._holding = False
        if ignore_robot:
            for link in range(-1, p.getNumJoints(self.robot, physicsClientId=self.client)):
                p.setCollisionFilterPair(self.bottle, self.robot, -1, link, 0, physicsClientId=self.client)
        # Stored velocity lives at t - dt/2 (see bottle_state).
        v_stored = np.asarray(v_WBcm, float) - self.g_W * (0.5 * self.dt)
        bodies.set_bottle_state(self.client, self.bottle, X_WB, w_WB, v_stored)
        return self.bottle_state()

    def run_until_settled(self, max_time_s: float | None = None, flips: int = 1) -> ThrowOutcomeData:
        """Step (arm holding) from now, treating now as the release, until the
        bottle settles or the scenario's timeouts (or max_time_s) pass;
        returns the throw outcome."""
        monitor = ThrowMonitor(self.sc, self.target_center, self.target_size, flips)
        monitor.release(self.bottle_state())
        t0 = self.t
        while not monitor.done:
            self.step()
            monitor.update(self.bottle_state(), self.dt, self.bottle_contacts())
            if not monitor.released or (max_time_s is not None and self.t - t0 > max_time_s):
                break
        self._last_outcome = monitor.outcome()
        return self._last_outcome

    @property
    def last_outcome(self) -> ThrowOutcomeData | None:
        """Outcome of the last throw (execute with is_throw or run_until_settled)."""
        return self._last_outcome
