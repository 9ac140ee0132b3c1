"""The PyBullet scene of one scenario: robot, gripper, bottle, platforms, floor.

`Scene` builds the scene (robot from the generated URDF with its controller
and gripper, floor, start and target platforms), resets it (robot home,
gripper open, bottle at rest on the start platform, target platform moved),
and answers what the scene looks like now: joint states, link poses, the
bottle's ground-truth state, contacts. It never advances time: stepping,
trajectory execution and throw judging are `World`'s (world.py,
execution.py). No ROS import.

Frames: W = world (robot base, z up); B = bottle frame (base-disc centre, z_B
to the cap); G = gripper_tcp. Poses are 4x4 numpy matrices, SI units (m,
rad, s, N, N m). Joint and bottle states are written only by reset() and
spawn_free_bottle(), never during a motion (honest physics).
"""
from __future__ import annotations

import numpy as np
import pybullet as p

from bottleflip_core.robot_model import FINGER_LINKS, TCP_FRAME, write_robot_urdf
from bottleflip_core.rotations import quat_from_R, rotation_angle
from bottleflip_core.scenario import ARM_JOINT_NAMES, FINGER_JOINT_NAMES, Scenario, load_scenario
from bottleflip_sim import bodies, slosh
from bottleflip_sim.controller import JointController
from bottleflip_sim.gripper import Gripper
from bottleflip_sim.outcome import BottleState
from bottleflip_sim.placement import (WorldError, check_bottle_pose, check_target_xyz, default_bottle_pose,
                                      random_bottle_pose)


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



# A bottle-robot contact point whose surfaces are farther apart than this (m)
# and that carries no normal force is not a touch (bottle_contacts). 0: only
# surfaces that meet; at 2 kHz a cap leaving an opening pad passed within
# 0.1 mm of it at 0 N and was scored as hitting the robot.
ROBOT_TOUCH_DISTANCE_M = 0.0

class Scene:
    """PyBullet scene of one scenario (headless p.DIRECT unless gui).

    Attributes for callers: sc (Scenario), client, robot, bottle,
    floor/start_platform/target_platform (body ids), arm_idx/finger_idx
    (joint indices in ARM_JOINT_NAMES / FINGER_JOINT_NAMES order),
    q_lower/q_upper (rad), controller, gripper, dt (physics step, s), t (sim
    time, s), g_W (gravity, m/s^2), start/target center (top centre, W, m)
    and size (m), q_hold (rad, the arm's held position), X_GB_grasp (bottle in
    G when the grip closed, None without a grasp), holding (the grip holds
    the bottle)."""

    def __init__(self, scenario: Scenario | None = None, gui: bool = False):
        self.sc = scenario if scenario is not None else load_scenario()
        self.gui = gui
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        if gui:
            p.resetDebugVisualizerCamera(2.2, 50.0, -25.0, [0.8, 0.0, 0.1], physicsClientId=self.client)
        sim = self.sc.sim
        self.dt = 1.0 / float(sim.physics_rate_hz)
        p.resetSimulation(physicsClientId=self.client)
        p.setPhysicsEngineParameter(fixedTimeStep=self.dt, deterministicOverlappingPairs=1,
                                    numSolverIterations=int(sim.solver_iterations),
                                    physicsClientId=self.client)
        self.g_W = np.array([0.0, 0.0, -float(sim.gravity_m_s2)])
        p.setGravity(*self.g_W.tolist(), physicsClientId=self.client)
        self._load_robot()
        self._load_platforms()
        self.t = 0.0                       # sim time, s (monotonic over resets)
        self.bottle = None

    # ---- construction ------------------------------------------------------
    def _load_robot(self) -> None:
        c = self.client
        self.urdf_path = write_robot_urdf(self.sc)
        # Inertias from the URDF (PyBullet would otherwise recompute them from
        # the collision shapes): the sim then has the planner's dynamics.
        flags = (p.URDF_USE_SELF_COLLISION | p.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT
                 | p.URDF_USE_INERTIA_FROM_FILE)
        self.robot = p.loadURDF(self.urdf_path, basePosition=list(self.sc.robot.base_xyz), useFixedBase=True,
                                flags=flags, physicsClientId=c)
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
        self.arm_finger_idx = self.arm_idx + self.finger_idx
        for i, j in enumerate(self.arm_idx):
            info = p.getJointInfo(self.robot, j, physicsClientId=c)
            self.q_lower[i], self.q_upper[i] = info[8], info[9]
        g = self.sc.gripper
        for name in FINGER_LINKS:
            p.changeDynamics(self.robot, self.link_index[name],
                             lateralFriction=float(g.pad_friction),
                             spinningFriction=float(g.pad_spinning_friction),
                             frictionAnchor=int(bool(g.pad_friction_anchor)),
                             physicsClientId=c)
        self.finger_link_ids = {self.link_index[n] for n in FINGER_LINKS}
        self.tcp_link = self.link_index[TCP_FRAME]
        self.controller = JointController(c, self.robot, self.arm_idx, self.finger_idx, self.sc)
        self.controller.disable_default_motors()
        self.gripper = Gripper(c, self.robot, self.finger_idx, g)

    def _load_platforms(self) -> None:
        c, sc = self.client, self.sc
        self.floor = bodies.create_floor(c, float(sc.floor.z_m), float(sc.floor.friction))
        sp, tp = sc.start_platform, sc.target_platform
        self.start_size = np.asarray(sp.size_xyz, float)
        self.target_size = np.asarray(tp.size_xyz, float)
        self.start_center = np.asarray(sp.center_xyz, float)
        # Bullet multiplies the two bodies' restitutions: platforms at 1.0 make
        # scenario.bottle.restitution the bottle-on-platform coefficient (the
        # floor, fingers and arm stay at 0: the bottle does not bounce off them).
        self.start_platform = bodies.create_platform(c, self.start_center, self.start_size, float(sp.friction),
                                                     restitution=1.0)
        self.target_center = np.asarray(tp.center_xyz, float)
        self.target_platform = bodies.create_platform(c, self.target_center, self.target_size,
                                                      float(tp.friction), rgba=(0.35, 0.55, 0.35, 1.0),
                                                      restitution=1.0)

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
    def reset(self, bottle_pose=None, randomize: bool = False, target_xyz=None,
              seed: int | None = None) -> dict:
        """Reset the scene: robot to home_q, gripper open, bottle at rest on the
        start platform, target platform moved to `target_xyz` (top centre, W, m;
        None keeps the current one).

        bottle_pose: 4x4 X_WB (base on the start top, upright) or None for the
        scenario default; randomize: draw the bottle offset/yaw from
        scenario.bottle random_* bounds with numpy Generator(seed), which then
        stays the scene's `rng` (camera noise). Raises WorldError naming the
        field on bad input (the scene is unchanged). Returns dict(X_WB,
        target_xyz, seed)."""
        seed = 0 if seed is None else int(seed)
        target = self.target_center if target_xyz is None else check_target_xyz(
            target_xyz, float(self.sc.floor.z_m), self.target_size, self.start_center, self.start_size)
        rng = np.random.default_rng(seed)
        b = self.sc.bottle
        if randomize:
            X = random_bottle_pose(rng, self.start_center, b.random_xy_offset_m, b.random_yaw_rad)
        elif bottle_pose is not None:
            X = bottle_pose
        else:
            X = default_bottle_pose(self.start_center, b.default_xy_offset_m)
        X_WB = check_bottle_pose(X, self.start_center, self.start_size, float(b.body_radius_m))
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
        self.bottle = bodies.create_bottle(c, self.sc, X_WB[:3, 3], quat_from_R(X_WB[:3, :3]))
        self.bottle_com_z = float(p.getDynamicsInfo(self.bottle, -1, physicsClientId=c)[3][2])
        # A sloshing bottle: the water's damping coefficient (N s/m), applied every step; None = rigid.
        self.water_damping = (slosh.split_mass(b).damping_n_s_m if bodies.is_sloshing(c, self.bottle)
                              else None)
        # A new body may reuse an old id: undo any filter left by spawn_free_bottle.
        for link in range(-1, p.getNumJoints(self.robot, physicsClientId=c)):
            p.setCollisionFilterPair(self.bottle, self.robot, -1, link, 1, physicsClientId=c)
        self.X_GB_grasp = None            # bottle in the TCP frame when the grip closed
        self.holding = False
        return dict(X_WB=X_WB, target_xyz=self.target_center.copy(), seed=seed)

    def spawn_free_bottle(self, X_WB: np.ndarray, w_WB=(0.0, 0.0, 0.0), v_WBcm=(0.0, 0.0, 0.0),
                          ignore_robot: bool = True, water_s: float = 0.0) -> BottleState:
        """Teleport the bottle to X_WB (4x4, W) with angular velocity w_WB
        (rad/s, W) and COM velocity v_WBcm (m/s, W), for tests and
        validation without the arm. ignore_robot: no contacts between bottle
        and robot (undone by reset). water_s: a sloshing bottle's water
        displacement (m from settled low). Returns the spawned state."""
        X_WB = np.asarray(X_WB, float)
        for name, a in (('X_WB', X_WB), ('w_WB', np.asarray(w_WB, float)),
                        ('v_WBcm', np.asarray(v_WBcm, float))):
            if not np.all(np.isfinite(a)):
                raise WorldError(f'{name}: must be finite')
        self.gripper.open()
        self.X_GB_grasp = None
        self.holding = False
        if ignore_robot:
            for link in range(-1, p.getNumJoints(self.robot, physicsClientId=self.client)):
                p.setCollisionFilterPair(self.bottle, self.robot, -1, link, 0, physicsClientId=self.client)
        # Stored velocity lives at t - dt/2 (see bottle_state).
        v_stored = np.asarray(v_WBcm, float) - self.g_W * (0.5 * self.dt)
        bodies.set_bottle_state(self.client, self.bottle, X_WB, w_WB, v_stored, water_s=water_s)
        return self.bottle_state()

    # ---- state access ----------------------------------------------------------
    def arm_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q rad, qd rad/s) of the 7 arm joints in ARM_JOINT_NAMES order."""
        st = p.getJointStates(self.robot, self.arm_idx, physicsClientId=self.client)
        return np.array([s[0] for s in st]), np.array([s[1] for s in st])

    def joint_state(self) -> tuple[list, np.ndarray, np.ndarray, np.ndarray]:
        """(names, q, qd, effort) of the 7 arm + 2 finger joints (rad | m, rad/s | m/s, N m | N)."""
        st = p.getJointStates(self.robot, self.arm_finger_idx, physicsClientId=self.client)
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
        return X_WB, p_cm       # p_cm: the base's COM (the shell's, for a sloshing bottle)

    def bottle_state(self) -> BottleState:
        """Ground truth bottle state now (world frame). Evaluation only.

        PyBullet integrates semi-implicitly (v += a dt, then x += v dt), so its
        stored COM velocity is the mean over the last step, the velocity at
        t - dt/2. Adding gravity's half step gives the velocity at t, the one
        whose ballistic parabola the simulated flight follows exactly."""
        v, w = p.getBaseVelocity(self.bottle, physicsClientId=self.client)
        X_WB, p_cm = self._bottle_pose_com()
        if self.water_damping is not None:     # the whole bottle's COM: shell and water
            p_cm, v = bodies.total_com_state(self.client, self.bottle)
        return BottleState(X_WB, np.asarray(w, float), np.asarray(v, float) + self.g_W * (0.5 * self.dt),
                           p_cm, self.t)

    def water_state(self) -> tuple[float, float]:
        """(s m, sd m/s) of a sloshing bottle's water (displacement from settled
        low along z_B); (nan, nan) for a rigid bottle."""
        if self.water_damping is None:
            return float('nan'), float('nan')
        return bodies.water_state(self.client, self.bottle)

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
        finger link, 'arm' = any other robot link). A robot contact point counts
        when its surfaces are within ROBOT_TOUCH_DISTANCE_M or it carries force
        (PyBullet also lists points up to its contact threshold apart, such as
        the pads 0.2 mm off the cap 1 ms after they start to open)."""
        out = set()
        for cp in p.getContactPoints(bodyA=self.bottle, physicsClientId=self.client):
            other, link = cp[2], cp[4]
            if other == self.robot:
                if cp[8] > ROBOT_TOUCH_DISTANCE_M and cp[9] <= 0.0:
                    continue        # a point apart and carrying no force: not a touch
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
