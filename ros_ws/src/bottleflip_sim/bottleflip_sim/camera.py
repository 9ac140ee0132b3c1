"""Rendering the wrist RGB-D camera in PyBullet, and its depth-noise model.

The pinhole model (`CameraModel`, project/deproject) is a contract in
`bottleflip_core.camera_model`. No ROS import.
"""
from __future__ import annotations

import numpy as np

from bottleflip_core.camera_model import X_C_GL, CameraModel


def view_matrix_gl(X_WC: np.ndarray) -> list:
    """OpenGL view matrix (world -> GL camera, column-major list of 16) of the
    optical frame C whose pose in world is X_WC (4x4)."""
    X_W_GL = np.asarray(X_WC, float) @ X_C_GL
    R, p = X_W_GL[:3, :3], X_W_GL[:3, 3]
    V = np.eye(4)
    V[:3, :3] = R.T
    V[:3, 3] = -R.T @ p
    return V.T.reshape(-1).tolist()


def add_depth_noise(depth: np.ndarray, model: CameraModel,
                    rng: np.random.Generator | None = None) -> np.ndarray:
    """Depth image (m, float32, NaN invalid) with the model's gaussian noise
    sigma(z) and random NaN dropouts applied; the input is not modified."""
    rng = rng if rng is not None else np.random.default_rng()
    z = depth.astype(np.float64)
    z = z + rng.standard_normal(z.shape) * model.depth_sigma_m(np.nan_to_num(z))
    if model.dropout_fraction > 0:
        z[rng.random(z.shape) < model.dropout_fraction] = np.nan
    return z.astype(np.float32)


def render(client: int, X_WC: np.ndarray, model: CameraModel,
           rng: np.random.Generator | None = None, noise: bool = True):
    """Render the PyBullet scene of `client` from the optical frame at X_WC (4x4,
    world) with the TinyRenderer (CPU).

    Returns (rgb uint8 HxWx3, depth float32 HxW in metres along optical z, NaN
    invalid). Noise is applied when `noise` and `model.noise_enabled`."""
    import pybullet as p
    W, H = model.width, model.height
    _, _, rgba, dbuf, _ = p.getCameraImage(
        W, H, viewMatrix=view_matrix_gl(X_WC), projectionMatrix=model.projection_matrix_gl(),
        renderer=p.ER_TINY_RENDERER, flags=p.ER_NO_SEGMENTATION_MASK,
        physicsClientId=client)
    rgb = np.asarray(rgba, dtype=np.uint8).reshape(H, W, 4)[:, :, :3].copy()
    depth = model.depth_from_buffer(np.asarray(dbuf, dtype=np.float64).reshape(H, W))
    if noise and model.noise_enabled:
        depth = add_depth_noise(depth, model, rng)
    return rgb, depth
