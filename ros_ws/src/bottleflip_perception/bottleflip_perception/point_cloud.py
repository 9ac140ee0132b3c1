"""Depth image to a world-frame point cloud, keeping the pixel grid.

No ROS import. Frames: C = camera optical frame, W = world. Units: m.
"""
from __future__ import annotations

import numpy as np

from bottleflip_core.camera_model import CameraModel, deproject_image


def valid_depth_mask(depth: np.ndarray, model: CameraModel) -> np.ndarray:
    """HxW bool: finite depth (m) inside the camera's [near_m, far_m] range.
    Zeros (the usual 'no return' of real sensors) count as invalid."""
    with np.errstate(invalid='ignore'):
        return np.isfinite(depth) & (depth >= model.near_m) & (depth <= model.far_m)


def world_points(depth: np.ndarray, model: CameraModel, X_WC: np.ndarray):
    """(p_W HxWx3 float64 m, valid HxW bool): every pixel deprojected with K
    and moved to world with X_WC (4x4, camera optical frame in world).
    Invalid pixels hold NaN."""
    valid = valid_depth_mask(depth, model)
    d = np.where(valid, depth, np.nan)
    p_C = deproject_image(d, model)
    X_WC = np.asarray(X_WC, float)
    p_W = p_C @ X_WC[:3, :3].T + X_WC[:3, 3]
    return p_W, valid
