"""The robot description shared by the simulator, planner and perception.

One URDF, generated from PyBullet's LBR iiwa 14 R820 geometry
(`pybullet_data/kuka_iiwa/model.urdf`) with

* the joint velocity/torque limits of the scenario's robot profile
  (iiwa7 by default: datasheet limits on iiwa14 geometry, an approximation),
* a WSG 50-like parallel gripper: body box and two prismatic fingers with
  rubber pads,
* fixed frames `gripper_tcp` (G) and `camera_optical` (C).

Frames (all right-handed):
* G = `gripper_tcp`: origin between the finger pads, 10 mm above the finger
  tips; z_G along the approach direction (out of the flange), x_G the finger
  closing direction, y_G = z_G x x_G.
* C = `camera_optical`: ROS optical convention (z forward, x right, y down),
  fixed to the gripper body (pose from the scenario's camera.xyz/rpy).
* Bottle frame B (not part of the robot): origin at the base-disc centre, z_B
  along the axis towards the cap.

The same XML feeds PyBullet (`p.loadURDF` of a written file) and Pinocchio
(`pin.buildModelFromXML`), so kinematics agree by construction. No ROS import.
"""
from __future__ import annotations

import os
import re
import tempfile

import numpy as np

from bottleflip_core.scenario import ARM_JOINT_NAMES, FINGER_JOINT_NAMES, Scenario

ARM_LINK_NAMES = [f'lbr_iiwa_link_{i}' for i in range(0, 8)]
GRIPPER_BODY = 'gripper_body'
TCP_FRAME = 'gripper_tcp'
CAMERA_FRAME = 'camera_optical'
FINGER_LINKS = ['wsg_finger_left', 'wsg_finger_right']

# Gripper geometry (m). WSG 50 body ~146 x 50 x 72 mm; fingers 70 mm long.
FLANGE_Z = 0.045           # link_7 frame to the flange
BODY_SIZE = (0.146, 0.050, 0.072)
FINGER_LEN = 0.070
FINGER_THICK = 0.010       # along x (closing direction)
FINGER_DEPTH = 0.020       # along y
TCP_FROM_TIP = 0.010       # TCP 10 mm above the finger tips
TCP_Z = BODY_SIZE[2] + FINGER_LEN - TCP_FROM_TIP   # in gripper_body frame
FINGER_MAX_TRAVEL = 0.055  # each finger, from the centre line


def pybullet_iiwa_urdf_path() -> str:
    import pybullet_data
    return os.path.join(pybullet_data.getDataPath(), 'kuka_iiwa', 'model.urdf')


def _rpy_str(rpy) -> str:
    return ' '.join(f'{v:.10g}' for v in rpy)


def _box_inertia(m, sx, sy, sz):
    return (m * (sy**2 + sz**2) / 12, m * (sx**2 + sz**2) / 12, m * (sx**2 + sy**2) / 12)


def _link(name, mass, inertia, com=(0, 0, 0), boxes=(), color='0.3 0.3 0.3 1'):
    ixx, iyy, izz = inertia
    geo = ''
    for (xyz, size) in boxes:
        g = (f'<origin xyz="{_rpy_str(xyz)}" rpy="0 0 0"/>'
             f'<geometry><box size="{_rpy_str(size)}"/></geometry>')
        geo += (f'<visual>{g}<material name="{name}_mat"><color rgba="{color}"/></material></visual>'
                f'<collision>{g}</collision>')
    return (f'<link name="{name}"><inertial><origin xyz="{_rpy_str(com)}" rpy="0 0 0"/>'
            f'<mass value="{mass}"/><inertia ixx="{ixx:.6g}" ixy="0" ixz="0" iyy="{iyy:.6g}" '
            f'iyz="0" izz="{izz:.6g}"/></inertial>{geo}</link>\n')


def _fixed(name, parent, child, xyz, rpy=(0, 0, 0)):
    return (f'<joint name="{name}" type="fixed"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{_rpy_str(xyz)}" rpy="{_rpy_str(rpy)}"/></joint>\n')


def gripper_xml(scenario: Scenario) -> str:
    """URDF fragment of the gripper, camera and TCP frames (attached to link 7)."""
    g = scenario.gripper
    m_body = g.mass_kg - 0.1
    bx, by, bz = BODY_SIZE
    finger_m = 0.05
    finger_box_z = BODY_SIZE[2] + FINGER_LEN / 2
    v_finger = g.speed_m_s / 2
    f_max = g.max_force_n
    cam = scenario.camera
    xml = _fixed('flange_joint', 'lbr_iiwa_link_7', GRIPPER_BODY, (0, 0, FLANGE_Z))
    xml += _link(GRIPPER_BODY, m_body, _box_inertia(m_body, bx, by, bz), com=(0, 0, bz / 2),
                 boxes=[((0, 0, bz / 2), BODY_SIZE)], color='0.6 0.6 0.65 1')
    for side, name, jname in ((+1, FINGER_LINKS[0], FINGER_JOINT_NAMES[0]),
                              (-1, FINGER_LINKS[1], FINGER_JOINT_NAMES[1])):
        # Joint value = distance of the pad's inner face from the centre line.
        xml += (f'<joint name="{jname}" type="prismatic"><parent link="{GRIPPER_BODY}"/>'
                f'<child link="{name}"/><origin xyz="0 0 0" rpy="0 0 0"/>'
                f'<axis xyz="{side} 0 0"/><limit lower="0" upper="{FINGER_MAX_TRAVEL}" '
                f'effort="{f_max}" velocity="{v_finger}"/></joint>\n')
        xml += _link(name, finger_m, _box_inertia(finger_m, FINGER_THICK, FINGER_DEPTH, FINGER_LEN),
                     com=(side * FINGER_THICK / 2, 0, finger_box_z),
                     boxes=[((side * FINGER_THICK / 2, 0, finger_box_z),
                             (FINGER_THICK, FINGER_DEPTH, FINGER_LEN))], color='0.15 0.15 0.15 1')
    xml += _fixed('tcp_joint', GRIPPER_BODY, TCP_FRAME, (0, 0, TCP_Z))
    xml += _link(TCP_FRAME, 0.001, (1e-8, 1e-8, 1e-8))
    xml += _fixed('camera_joint', GRIPPER_BODY, CAMERA_FRAME, cam.xyz, cam.rpy)
    xml += _link(CAMERA_FRAME, 0.001, (1e-8, 1e-8, 1e-8))
    return xml


def robot_urdf_xml(scenario: Scenario) -> str:
    """Full URDF text of arm + gripper with the scenario profile's limits and
    absolute mesh paths (so the text can be written anywhere)."""
    src = pybullet_iiwa_urdf_path()
    with open(src) as f:
        xml = f.read()
    mesh_dir = os.path.join(os.path.dirname(src), 'meshes')
    xml = xml.replace('filename="meshes/', f'filename="{mesh_dir}/')
    vel = scenario.velocity_limits
    tau = scenario.torque_limits

    def set_limits(match):
        block = match.group(0)
        name = re.search(r'name="([^"]+)"', block).group(1)
        if name in ARM_JOINT_NAMES:
            i = ARM_JOINT_NAMES.index(name)
            block = re.sub(r'effort="[^"]*"', f'effort="{tau[i]:.6g}"', block)
            block = re.sub(r'velocity="[^"]*"', f'velocity="{vel[i]:.6g}"', block)
            # The controller models friction/damping explicitly; keep the URDF ideal.
            block = re.sub(r'<dynamics[^>]*/>', '', block)
        return block

    xml = re.sub(r'<joint name="[^"]+" type="revolute">.*?</joint>', set_limits, xml, flags=re.S)
    xml = xml.replace('</robot>', gripper_xml(scenario) + '</robot>')
    return xml


def write_robot_urdf(scenario: Scenario, directory: str | None = None) -> str:
    """Write the URDF to a file (PyBullet loads files) and return its path."""
    directory = directory or tempfile.mkdtemp(prefix='bottleflip_urdf_')
    path = os.path.join(directory, f'iiwa_wsg_{scenario.profile_name}.urdf')
    with open(path, 'w') as f:
        f.write(robot_urdf_xml(scenario))
    return path


def pinocchio_model(scenario: Scenario, fingers_m: float | None = 0.01):
    """Pinocchio model of the arm (7 dof) with the fingers locked at `fingers_m`
    (pad distance from the centre line; default: closed on a 20 mm cap).
    `fingers_m=None` keeps the 9-dof model."""
    import pinocchio as pin
    full = pin.buildModelFromXML(robot_urdf_xml(scenario))
    if fingers_m is None:
        return full
    q = pin.neutral(full)
    lock = []
    for jn in FINGER_JOINT_NAMES:
        jid = full.getJointId(jn)
        q[full.joints[jid].idx_q] = fingers_m
        lock.append(jid)
    return pin.buildReducedModel(full, lock, q)



def tcp_state(model, q, qd, data=None):
    """(X_WG 4x4, v_WG m/s, w_WG rad/s) of the TCP frame of a pinocchio_model
    at joint positions q (rad) and velocities qd (rad/s), the twist in the
    world frame at the TCP origin."""
    import pinocchio as pin
    d = model.createData() if data is None else data
    fid = model.getFrameId(TCP_FRAME)
    pin.forwardKinematics(model, d, np.asarray(q, float), np.asarray(qd, float))
    pin.updateFramePlacements(model, d)
    V = pin.getFrameVelocity(model, d, fid, pin.LOCAL_WORLD_ALIGNED)
    return d.oMf[fid].homogeneous.copy(), V.linear.copy(), V.angular.copy()
