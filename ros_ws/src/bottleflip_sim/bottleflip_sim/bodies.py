"""PyBullet bodies of the scene: the bottle, platforms and the floor.

No ROS import. The bottle is one multibody whose *base frame is the bottle
frame B* (origin at the base-disc centre, z_B towards the cap). PyBullet keeps
a base's pose and velocity at its inertial frame (the COM, at z_B = com_z_m),
so read and write the bottle state through `bottle_pose`, `bottle_velocity`
and `set_bottle_state`, never through the raw PyBullet calls.

Frames: W = world (robot base, z up); B = bottle frame; Bcm = bottle COM with
the orientation of B. Units: m, rad, s, kg.
"""
from __future__ import annotations

import numpy as np
import pybullet as p
from bottleflip_core.rotations import quat_from_R
from bottleflip_sim.slosh import WATER_LINK_INERTIA, slides, split_mass

WATER_LINK = 0          # link index of the water in a sloshing bottle (slosh.py)

# Colours (RGBA): translucent blue body, white neck, red cap, so cameras see the cap.
BOTTLE_BODY_RGBA = (0.2, 0.45, 0.95, 0.6)
BOTTLE_NECK_RGBA = (0.85, 0.9, 1.0, 0.7)
BOTTLE_CAP_RGBA = (0.9, 0.1, 0.1, 1.0)
PLATFORM_RGBA = (0.55, 0.45, 0.35, 1.0)
FLOOR_RGBA = (0.8, 0.8, 0.8, 1.0)


def create_bottle(client: int, scenario, pos_W, quat_W_xyzw=(0.0, 0.0, 0.0, 1.0)) -> int:
    """Create the bottle multibody; returns its PyBullet body id.

    pos_W: position of the bottle-frame origin B (base-disc centre) in world, m.
    quat_W_xyzw: orientation of B in world (PyBullet order x, y, z, w).
    Compound shape from scenario.bottle (BottleSpec, m): body cylinder
    (z_B 0..body_length_m), neck sphere centred at neck_z_m, cap cylinder
    centred at cap_z_m. COM at z_B = com_z_m, diagonal inertia about the COM
    (kg m^2), friction/restitution from scenario.bottle, zero damping."""
    b = scenario.bottle
    com_z, mass = float(b.com_z_m), float(b.mass_kg)
    shapes = [p.GEOM_CYLINDER, p.GEOM_SPHERE, p.GEOM_CYLINDER]
    radii = [float(b.body_radius_m), float(b.neck_radius_m), float(b.cap_radius_m)]
    lengths = [float(b.body_length_m), 0.0, float(b.cap_length_m)]
    frames = [[0, 0, float(b.body_length_m) / 2], [0, 0, float(b.neck_z_m)], [0, 0, float(b.cap_z_m)]]
    col = p.createCollisionShapeArray(shapeTypes=shapes, radii=radii, lengths=lengths,
                                      collisionFramePositions=frames,
                                      physicsClientId=client)
    vis = p.createVisualShapeArray(shapeTypes=shapes, radii=radii, lengths=lengths,
                                   visualFramePositions=frames,
                                   physicsClientId=client)
    slosh = b.water.model == 'slosh' and slides(split_mass(b))
    if slosh:
        # Shell = base (every shape), water = a shapeless link on a prismatic
        # joint along z_B, its link frame at the settled water COM (s = 0).
        split = split_mass(b)
        mass, com_z, inertia = split.m_shell, split.com_shell_z, list(split.I_shell)
        links = dict(linkMasses=[split.m_water], linkCollisionShapeIndices=[-1], linkVisualShapeIndices=[-1],
                     linkPositions=[[0.0, 0.0, split.water_rest_z]], linkOrientations=[[0, 0, 0, 1]],
                     linkInertialFramePositions=[[0, 0, 0]], linkInertialFrameOrientations=[[0, 0, 0, 1]],
                     linkParentIndices=[0], linkJointTypes=[p.JOINT_PRISMATIC], linkJointAxis=[[0, 0, 1]])
    else:
        inertia = [float(v) for v in b.inertia_com_kg_m2]
        links = {}
    com_B = [0.0, 0.0, com_z]
    body = p.createMultiBody(baseMass=mass, baseCollisionShapeIndex=col,
                             baseVisualShapeIndex=vis,
                             basePosition=[0, 0, 0], baseOrientation=[0, 0, 0, 1],
                             baseInertialFramePosition=com_B,
                             baseInertialFrameOrientation=[0, 0, 0, 1],
                             physicsClientId=client, **links)
    p.changeDynamics(body, -1, mass=mass, localInertiaDiagonal=inertia,
                     lateralFriction=float(b.friction),
                     restitution=float(b.restitution),
                     rollingFriction=float(b.rolling_friction_m),
                     spinningFriction=float(b.spinning_friction_m),
                     linearDamping=0.0, angularDamping=0.0,
                     physicsClientId=client)
    if slosh:
        w = WATER_LINK_INERTIA
        p.changeDynamics(body, WATER_LINK, mass=split.m_water, localInertiaDiagonal=[w, w, w],
                         linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                         jointLowerLimit=0.0, jointUpperLimit=split.travel_m, physicsClientId=client)
        # No motor on the water: it slides freely (damping: water_forces, every step).
        p.setJointMotorControl2(body, WATER_LINK, p.VELOCITY_CONTROL, force=0.0, physicsClientId=client)
    for i, rgba in enumerate((BOTTLE_BODY_RGBA, BOTTLE_NECK_RGBA, BOTTLE_CAP_RGBA)):
        try:
            p.changeVisualShape(body, -1, shapeIndex=i, rgbaColor=rgba, physicsClientId=client)
        except TypeError:  # older PyBullet without shapeIndex: one colour for all
            p.changeVisualShape(body, -1, rgbaColor=BOTTLE_BODY_RGBA, physicsClientId=client)
            break
    X_WB = np.eye(4)
    X_WB[:3, :3] = np.asarray(p.getMatrixFromQuaternion(quat_W_xyzw)).reshape(3, 3)
    X_WB[:3, 3] = np.asarray(pos_W, float)
    set_bottle_state(client, body, X_WB, np.zeros(3), np.zeros(3), com_z=com_z)
    return body


def is_sloshing(client: int, body: int) -> bool:
    """True for a bottle with a water link (water.model slosh)."""
    return p.getNumJoints(body, physicsClientId=client) > 0


def water_state(client: int, body: int) -> tuple[float, float]:
    """(s m, sd m/s): the water's displacement from settled low along z_B, and its rate."""
    st = p.getJointState(body, WATER_LINK, physicsClientId=client)
    return float(st[0]), float(st[1])


def apply_water_damping(client: int, body: int, damping_n_s_m: float) -> None:
    """The slide's viscous force -c sd on the water joint, for the next step
    (PyBullet clears applied joint forces after every step)."""
    sd = water_state(client, body)[1]
    p.setJointMotorControl2(body, WATER_LINK, p.TORQUE_CONTROL, force=-damping_n_s_m * sd,
                            physicsClientId=client)


def total_com_state(client: int, body: int) -> tuple[np.ndarray, np.ndarray]:
    """(p_WBcm m, v_WBcm m/s): COM position and velocity of the whole bottle
    (shell and water), world frame, as PyBullet stores them (velocity at t - dt/2)."""
    pos_s, _ = p.getBasePositionAndOrientation(body, physicsClientId=client)
    v_s, _ = p.getBaseVelocity(body, physicsClientId=client)
    if not is_sloshing(client, body):
        return np.asarray(pos_s, float), np.asarray(v_s, float)
    m_s = p.getDynamicsInfo(body, -1, physicsClientId=client)[0]
    m_w = p.getDynamicsInfo(body, WATER_LINK, physicsClientId=client)[0]
    ls = p.getLinkState(body, WATER_LINK, computeLinkVelocity=1, computeForwardKinematics=1,
                        physicsClientId=client)
    M = m_s + m_w
    pos = (m_s * np.asarray(pos_s, float) + m_w * np.asarray(ls[0], float)) / M
    vel = (m_s * np.asarray(v_s, float) + m_w * np.asarray(ls[6], float)) / M
    return pos, vel


def _com_z(client: int, body: int) -> float:
    """COM height in B (m): PyBullet's local inertial frame position of the base."""
    return float(p.getDynamicsInfo(body, -1, physicsClientId=client)[3][2])


def bottle_pose(client: int, body: int) -> np.ndarray:
    """X_WB: 4x4 pose of the bottle frame B (base-disc centre) in world, m."""
    pos_cm, quat = p.getBasePositionAndOrientation(body, physicsClientId=client)
    R_WB = np.asarray(p.getMatrixFromQuaternion(quat)).reshape(3, 3)
    X_WB = np.eye(4)
    X_WB[:3, :3] = R_WB
    X_WB[:3, 3] = np.asarray(pos_cm) - R_WB[:, 2] * _com_z(client, body)
    return X_WB


def bottle_com(client: int, body: int) -> np.ndarray:
    """p_WBcm: COM position of the bottle in world, m."""
    return np.asarray(p.getBasePositionAndOrientation(body, physicsClientId=client)[0], float)


def bottle_velocity(client: int, body: int) -> tuple[np.ndarray, np.ndarray]:
    """(w_WB rad/s, v_WBcm m/s): angular velocity and COM velocity, world frame."""
    v, w = p.getBaseVelocity(body, physicsClientId=client)
    return np.asarray(w, float), np.asarray(v, float)


def set_bottle_state(client: int, body: int, X_WB: np.ndarray, w_WB, v_WBcm,
                     com_z: float | None = None, water_s: float = 0.0) -> None:
    """Teleport the bottle: pose X_WB (4x4, B in world, m), angular velocity
    w_WB (rad/s, world) and COM velocity v_WBcm (m/s, world; of the whole
    bottle). A sloshing bottle's water is put at displacement water_s (m from
    settled low), moving with the shell.

    Only for spawning free bottles (tests, benchmarks, scene resets): never
    during a throw (DESIGN.md, honest physics)."""
    X_WB = np.asarray(X_WB, float)
    cz = _com_z(client, body) if com_z is None else com_z
    p_WBcm = X_WB[:3, 3] + X_WB[:3, 2] * cz
    quat = quat_from_R(X_WB[:3, :3])
    w = np.asarray(w_WB, float)
    v_base = np.asarray(v_WBcm, float)
    if is_sloshing(client, body):
        p.resetJointState(body, WATER_LINK, float(water_s), 0.0, physicsClientId=client)
        m_s = p.getDynamicsInfo(body, -1, physicsClientId=client)[0]
        m_w = p.getDynamicsInfo(body, WATER_LINK, physicsClientId=client)[0]
        # the joint frame (water settled) is stored relative to the shell COM
        z_w = cz + p.getJointInfo(body, WATER_LINK, physicsClientId=client)[14][2] + float(water_s)
        # The whole bottle's COM moves at v_WBcm; the shell's COM at v + w x (p_shell - p_total).
        r_shell_total = X_WB[:3, 2] * (cz - (m_s * cz + m_w * z_w) / (m_s + m_w))
        v_base = v_base + np.cross(w, r_shell_total)
    p.resetBasePositionAndOrientation(body, p_WBcm.tolist(), quat, physicsClientId=client)
    p.resetBaseVelocity(body, v_base.tolist(), w.tolist(), physicsClientId=client)


def create_platform(client: int, center_xyz_top, size_xyz, friction: float = 0.8,
                    rgba=None, restitution: float = 0.0) -> int:
    """Static box platform whose TOP face centre is at center_xyz_top (world, m);
    size_xyz: full box extents (m). Returns the body id."""
    half = np.asarray(size_xyz, float) / 2.0
    c = np.asarray(center_xyz_top, float) - np.array([0.0, 0.0, half[2]])
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half.tolist(), physicsClientId=client)
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half.tolist(),
                              rgbaColor=list(rgba or PLATFORM_RGBA), physicsClientId=client)
    body = p.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=col,
                             baseVisualShapeIndex=vis, basePosition=c.tolist(),
                             physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=float(friction), restitution=restitution,
                     physicsClientId=client)
    return body


def create_floor(client: int, z: float, friction: float = 0.8, rgba=None) -> int:
    """Static infinite floor plane whose surface is at height z (world, m)."""
    col = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
    # Visual: a plain 20 x 20 m slab with its top at z. TinyRenderer draws the
    # textured GEOM_PLANE visual ~8 ms slower per wrist-camera frame; the
    # geometry the camera sees is the same.
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=[10.0, 10.0, 0.005],
                              visualFramePosition=[0.0, 0.0, -0.005],
                              rgbaColor=list(rgba or FLOOR_RGBA), physicsClientId=client)
    body = p.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=col,
                             baseVisualShapeIndex=vis, basePosition=[0.0, 0.0, float(z)],
                             physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=float(friction), restitution=0.0,
                     physicsClientId=client)
    return body
