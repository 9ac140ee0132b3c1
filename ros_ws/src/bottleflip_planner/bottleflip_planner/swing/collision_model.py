"""Sphere approximation of the robot, the held bottle and the scene, for
clearance constraints in the swing optimisation. No ROS import.

Robot links: spheres fitted to the URDF collision meshes (the iiwa STL files
of `pybullet_data/kuka_iiwa/meshes`): centres evenly spaced along the mesh's
principal axis, each radius the largest distance of the vertices nearest to
that centre, so every mesh vertex lies inside a sphere (conservative).
Gripper body and fingers: spheres covering the boxes of robot_model.py.
Bottle: spheres covering body cylinder + neck (in the bottle frame B).
Scene: the floor plane, the two platform columns (axis-aligned boxes) and a
pedestal column under the robot base (the robot stands on something).

Clearance = signed distance minus the sphere radius; all in metres, world W.
"""
from __future__ import annotations

import os
import struct
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from bottleflip_core import robot_model as rm

# Spheres per iiwa link mesh (link_0 .. link_7).
SPHERES_PER_LINK = (2, 3, 2, 3, 2, 3, 2, 1)
PEDESTAL_HALF_XY_M = 0.15   # a column under the base, top at z = 0
# Wrist pairs that sit ~1 cm apart (sphere surfaces) even with the wrist straight: the
# hand folding onto the forearm (|q6| near its limit) makes PyBullet's meshes touch. Their
# clearance is reported with this allowance added, so the planner's margin (3 cm) means
# "sphere surfaces apart" for them.
CLOSE_GROUPS_A = ('link_7', 'gripper')
CLOSE_GROUPS_B = ('link_5',)
CLOSE_PAIR_ALLOWANCE_M = 0.035


@dataclass
class Sphere:
    """A sphere fixed in robot frame `frame` (a frame name of the Pinocchio
    model, or 'bottle' for the bottle frame B): centre p_F (m), radius (m)."""

    frame: str
    p_F: np.ndarray
    radius_m: float
    group: str          # 'link_<i>', 'gripper', 'fingers', 'bottle'


@dataclass
class Box:
    """Axis-aligned box in W: centre (m), half extents (m), name."""

    name: str
    center_W: np.ndarray
    half_W: np.ndarray


@dataclass
class CollisionModel:
    """Spheres (robot frames and bottle frame B), scene boxes (W), the floor
    height (m) and the checked self-collision sphere pairs."""

    spheres: list
    boxes: list
    floor_z_m: float
    self_pairs: list = field(default_factory=list)   # (i, j) indices into spheres


def _load_stl(path: str) -> np.ndarray:
    with open(path, 'rb') as f:
        b = f.read()
    if b[:5] == b'solid' and b'facet' in b[:400]:
        v = [list(map(float, ln.split()[1:4])) for ln in b.decode(errors='ignore').splitlines()
             if ln.strip().startswith('vertex')]
        return np.asarray(v, float)
    n = struct.unpack('<I', b[80:84])[0]
    a = np.frombuffer(b[84:84 + n * 50], dtype=np.dtype([('n', '<3f4'), ('v', '<9f4'), ('a', '<u2')]))
    return np.unique(a['v'].reshape(-1, 3).astype(float), axis=0)


def fit_spheres(vertices: np.ndarray, n: int) -> list:
    """Cover `vertices` (k x 3, m) with n spheres centred on the principal
    axis. Returns [(centre (3,), radius)] with every vertex inside one."""
    mean = vertices.mean(axis=0)
    _, _, vt = np.linalg.svd(vertices - mean, full_matrices=False)
    ax = vt[0]
    s = (vertices - mean) @ ax
    lo, hi = s.min(), s.max()
    if n == 1:
        cs = [mean]
    else:
        # Ends inset by a quarter of the spacing keeps end spheres small.
        inset = (hi - lo) / (2 * n)
        cs = [mean + ax * t for t in np.linspace(lo + inset, hi - inset, n)]
    cs = np.asarray(cs)
    d = np.linalg.norm(vertices[:, None, :] - cs[None, :, :], axis=2)
    owner = np.argmin(d, axis=1)
    out = []
    for i in range(len(cs)):
        di = d[owner == i, i]
        out.append((cs[i], float(di.max()) if di.size else 0.0))
    return out


@lru_cache(maxsize=4)
def _link_spheres() -> tuple:
    mesh_dir = os.path.join(os.path.dirname(rm.pybullet_iiwa_urdf_path()), 'meshes')
    out = []
    for i, n in enumerate(SPHERES_PER_LINK):
        v = _load_stl(os.path.join(mesh_dir, f'link_{i}.stl'))
        for c, r in fit_spheres(v, n):
            out.append((f'lbr_iiwa_link_{i}', tuple(c), r))
    return tuple(out)


def _box_spheres(frame, center, size, n_long, group):
    """Spheres covering a box (centre/size in `frame`) along its longest axis."""
    center, size = np.asarray(center, float), np.asarray(size, float)
    ax = int(np.argmax(size))
    seg = size[ax] / n_long
    half = size / 2
    half[ax] = seg / 2
    r = float(np.linalg.norm(half))
    out = []
    for k in range(n_long):
        c = center.copy()
        c[ax] = center[ax] - size[ax] / 2 + seg * (k + 0.5)
        out.append(Sphere(frame, c, r, group))
    return out


def bottle_spheres(scenario) -> list:
    """Spheres covering the bottle's body cylinder and neck, in frame B (m)."""
    b = scenario.bottle
    r = b.body_radius_m
    L = b.body_length_m
    n = 3
    seg = L / n
    rad = float(np.hypot(r, seg / 2))
    out = [Sphere('bottle', np.array([0.0, 0.0, seg * (k + 0.5)]), rad, 'bottle') for k in range(n)]
    out.append(Sphere('bottle', np.array([0.0, 0.0, b.neck_z_m]), b.neck_radius_m, 'bottle'))
    return out


def build_collision_model(scenario, include_bottle: bool = True) -> CollisionModel:
    """Spheres of the arm, gripper, fingers (and the bottle), the scene boxes
    and the self-collision pairs that can actually meet (wrist, gripper and
    bottle against base, shoulder and upper arm; bottle against the forearm)."""
    spheres = [Sphere(f, np.array(c), r, f.replace('lbr_iiwa_', '')) for f, c, r in _link_spheres()]
    spheres += _box_spheres(rm.GRIPPER_BODY, (0, 0, rm.BODY_SIZE[2] / 2), rm.BODY_SIZE, 3, 'gripper')
    fz = rm.BODY_SIZE[2] + rm.FINGER_LEN / 2
    # Both fingers closed on the 20 mm cap: one box 2*(10+10) mm wide.
    spheres += _box_spheres(rm.GRIPPER_BODY, (0, 0, fz),
                            (2 * (0.01 + rm.FINGER_THICK), rm.FINGER_DEPTH, rm.FINGER_LEN), 2, 'fingers')
    if include_bottle:
        spheres += bottle_spheres(scenario)
    boxes = []
    for key, platform in (('start_platform', scenario.start_platform),
                          ('target_platform', scenario.target_platform)):
        c = np.asarray(platform.center_xyz, float)
        s = np.asarray(platform.size_xyz, float)
        boxes.append(Box(key, c - np.array([0, 0, s[2] / 2]), s / 2))
    floor_z = scenario.floor.z_m
    ped_h = -floor_z
    boxes.append(Box('pedestal', np.array([0.0, 0.0, -ped_h / 2]),
                     np.array([PEDESTAL_HALF_XY_M, PEDESTAL_HALF_XY_M, ped_h / 2])))
    groups_a = {'gripper', 'fingers', 'bottle', 'link_7', 'link_6'}
    groups_b = {'link_0', 'link_1', 'link_2', 'link_3'}
    pairs = []
    for i, si in enumerate(spheres):
        for j, sj in enumerate(spheres):
            if si.group in groups_a and sj.group in groups_b:
                pairs.append((i, j))
            elif si.group == 'bottle' and sj.group in ('link_4', 'link_5'):
                pairs.append((i, j))
            elif si.group in CLOSE_GROUPS_A and sj.group in CLOSE_GROUPS_B:
                pairs.append((i, j))
    return CollisionModel(spheres, boxes, floor_z, pairs)


# ---- distances ----------------------------------------------------------------
def box_signed_distance(p, box: Box, eps: float = 1e-6):
    """Signed distance (m) from point p (W) to `box`: positive outside,
    negative inside. Works on numpy arrays and CasADi expressions."""
    if isinstance(p, np.ndarray):
        d = np.abs(p - box.center_W) - box.half_W
        out = np.linalg.norm(np.maximum(d, 0.0))
        return out + min(d.max(), 0.0)
    d = ca.fabs(p - ca.DM(box.center_W)) - ca.DM(box.half_W)
    dp = ca.fmax(d, 0)
    out = ca.sqrt(ca.sumsqr(dp) + eps**2) - eps
    return out + ca.fmin(ca.mmax(d), 0)


class ClearanceFunctions:
    """CasADi Function q -> clearances (m) of every checked sphere pair and
    sphere-scene pair, for a held bottle (`with_bottle`) or after release.

    clearance = distance between surfaces; the planner requires >= margin."""

    def __init__(self, kin, cmodel: CollisionModel, X_GB: np.ndarray, with_bottle: bool):
        q = ca.SX.sym('q', kin.nq)
        self.labels = []
        centres = []
        X_GB = np.asarray(X_GB, float)
        R_G, p_G = kin.frame_pose(rm.TCP_FRAME)(q)
        poses = {}
        for s in cmodel.spheres:
            if s.frame == 'bottle':
                if not with_bottle:
                    centres.append(None)
                    continue
                p_Gs = X_GB[:3, :3] @ s.p_F + X_GB[:3, 3]
                centres.append(p_G + R_G @ ca.DM(p_Gs))
            else:
                if s.frame not in poses:
                    poses[s.frame] = kin.frame_pose(s.frame)(q)
                R, p = poses[s.frame]
                centres.append(p + R @ ca.DM(s.p_F))
        out = []
        for (i, j) in cmodel.self_pairs:
            ci, cj = centres[i], centres[j]
            if ci is None or cj is None:
                continue
            si, sj = cmodel.spheres[i], cmodel.spheres[j]
            allowance = CLOSE_PAIR_ALLOWANCE_M if (si.group in CLOSE_GROUPS_A and sj.group in CLOSE_GROUPS_B) else 0.0
            out.append(ca.norm_2(ci - cj) - si.radius_m - sj.radius_m + allowance)
            self.labels.append(f'{si.group}-{sj.group}')
        for i, s in enumerate(cmodel.spheres):
            c = centres[i]
            if c is None or s.group in ('link_0', 'link_1'):
                continue
            out.append(c[2] - cmodel.floor_z_m - s.radius_m)
            self.labels.append(f'{s.group}-floor')
            for box in cmodel.boxes:
                if box.name == 'pedestal' and s.group in ('link_2',):
                    continue
                out.append(box_signed_distance(c, box) - s.radius_m)
                self.labels.append(f'{s.group}-{box.name}')
        self.n = len(out)
        self.fn = ca.Function('clearance', [q], [ca.vertcat(*out)], ['q'], ['d'])

    def __call__(self, q) -> np.ndarray:
        return np.asarray(self.fn(q)).ravel()
