"""The published cap pose of a detection: frame and 6x6 covariance.

No ROS import. Frames: W world (z up), B bottle (z_B along the bottle axis,
base to cap), Cap = the cap frame: origin at the cap's top centre, axes those
of B. Units: m, rad; covariance order (x, y, z, rot_x, rot_y, rot_z) about the
world axes, as in geometry_msgs/PoseWithCovariance.
"""
from __future__ import annotations

import math

import numpy as np

from bottleflip_perception.cap_detector import CapDetection

# Rotation about the bottle axis is unobservable (the bottle is round): its
# variance in the published covariance (rad^2).
YAW_VARIANCE_RAD2 = math.pi ** 2
# Tilt covariance (rad^2, about x_B and y_B) when the fit did not give one.
DEFAULT_TILT_VARIANCE_RAD2 = 1e-2


def X_W_cap(det: CapDetection) -> np.ndarray | None:
    """Cap frame in world (4x4): orientation of the fitted bottle X_WB,
    position the cap top centre p_W_cap. None when the detection has no fit
    (or a diverged, non-finite one: a message cannot carry it)."""
    if det.p_W_cap is None or det.X_WB is None:
        return None
    X = np.eye(4)
    X[:3, :3] = np.asarray(det.X_WB, float)[:3, :3]
    X[:3, 3] = np.asarray(det.p_W_cap, float)
    return X if np.all(np.isfinite(X)) else None


def cap_pose_covariance(det: CapDetection) -> np.ndarray | None:
    """6x6 covariance (m^2, rad^2) of the cap pose X_W_cap(det), about the
    world axes: position block from the fit (cov_cap); rotation block from the
    axis tilts about x_B, y_B (cov_tilt_rad2, or DEFAULT_TILT_VARIANCE_RAD2)
    plus the unobservable yaw about z_B (YAW_VARIANCE_RAD2). None without a fit."""
    if det.p_W_cap is None or det.X_WB is None:
        return None
    R = np.asarray(det.X_WB, float)[:3, :3]
    C = np.zeros((6, 6))
    C[:3, :3] = det.cov_cap
    tilt = det.cov_tilt_rad2 if det.cov_tilt_rad2 is not None else np.eye(2) * DEFAULT_TILT_VARIANCE_RAD2
    C[3:, 3:] = R[:, :2] @ tilt @ R[:, :2].T + YAW_VARIANCE_RAD2 * np.outer(R[:, 2], R[:, 2])
    return C
