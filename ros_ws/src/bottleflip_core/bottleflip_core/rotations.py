"""Rotations, one of each: quaternions in (x, y, z, w) order (ROS, PyBullet),
Rodrigues' formula, URDF roll-pitch-yaw, the rotation angle, homogeneous
poses. Plain numpy; every package uses these instead of its own copy."""
from __future__ import annotations

import math

import numpy as np


def hat(w) -> np.ndarray:
    """Skew-symmetric matrix of a 3-vector: hat(w) @ v = w x v."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def R_from_quat(q_xyzw) -> np.ndarray:
    """3x3 rotation matrix of a quaternion (x, y, z, w); normalised first.
    Raises ValueError for a zero or non-finite quaternion."""
    x, y, z, w = (float(v) for v in q_xyzw)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(n) or n < 1e-12:
        raise ValueError(f'quaternion {list(q_xyzw)} has no rotation (norm {n})')
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def quat_from_R(R) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a 3x3 rotation matrix (Shepperd's
    branch choice: accurate for every rotation)."""
    R = np.asarray(R, float)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s, (R[1, 0] - R[0, 1]) / s]
    q = np.asarray(q)
    return q / np.linalg.norm(q)


def rotation_about(axis, angle: float) -> np.ndarray:
    """Rotation matrix of `angle` (rad) about `axis` (any length > 0; a zero
    axis gives the identity). Rodrigues' formula."""
    a = np.asarray(axis, float)
    n = np.linalg.norm(a)
    if n < 1e-15:
        return np.eye(3)
    K = hat(a / n)
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def rotation_from_rotvec(w) -> np.ndarray:
    """Rotation matrix of the rotation vector w (axis * angle, rad)."""
    w = np.asarray(w, float)
    return rotation_about(w, float(np.linalg.norm(w)))


def R_from_rpy(rpy) -> np.ndarray:
    """Rotation matrix of URDF roll-pitch-yaw (rad, fixed axes x, y, z)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def rotation_angle(R) -> float:
    """Angle (rad, in [0, pi]) of the rotation R."""
    return float(math.acos(float(np.clip((np.trace(np.asarray(R, float)) - 1.0) / 2.0, -1.0, 1.0))))


def X_from(R=None, p=(0.0, 0.0, 0.0)) -> np.ndarray:
    """4x4 homogeneous pose of rotation R (3x3, default identity) and position p (m)."""
    X = np.eye(4)
    if R is not None:
        X[:3, :3] = R
    X[:3, 3] = p
    return X
