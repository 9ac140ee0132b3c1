"""The paper's cap detector (Brand and Bradley), kept as the baseline.

"We first identify the closest point on the bottle, then mask all parts of
the image that are further than a small offset away from this point. We
assume this masked image corresponds to the cap of the bottle. From there, we
determine which pixels correspond to the centroid of the cap, and find the
depth at that point", then deproject with the intrinsics and move to world by
forward kinematics. It assumes the bottle is in view and that the closest
point is on the cap; it has no notion of the bottle axis.

No ROS import. Frames: C camera optical, W world. Units: m.
"""
from __future__ import annotations

import time

import numpy as np

from bottleflip_core.camera_model import CameraModel, deproject

from bottleflip_perception.cap_detector import BAD_IMAGE, OK, CapDetection
from bottleflip_perception.point_cloud import valid_depth_mask

PAPER_MASK_OFFSET_M = 0.01   # "a small offset" behind the closest point


def detect_cap_paper(depth: np.ndarray, model: CameraModel, X_WC: np.ndarray,
                     mask_offset_m: float = PAPER_MASK_OFFSET_M) -> CapDetection:
    """Closest-point cap estimate: depth HxW (m along optical z, NaN/0 invalid),
    camera model (K), X_WC 4x4 camera pose in world. Returns a CapDetection
    with p_W_cap (world, m); no axis, tilt or covariance (the method has none)."""
    t0 = time.perf_counter()
    if depth is None or getattr(depth, 'ndim', 0) != 2 or depth.shape != (model.height, model.width):
        return CapDetection(BAD_IMAGE, 'bad image: depth size does not match the camera',
                            timing_s=time.perf_counter() - t0)
    valid = valid_depth_mask(depth, model)
    if not valid.any():
        return CapDetection(BAD_IMAGE, 'bad image: no valid depth', timing_s=time.perf_counter() - t0)
    z = np.where(valid, depth, np.inf)
    z_min = float(z.min())
    mask = z < z_min + mask_offset_m
    vv, uu = np.nonzero(mask)
    u_c, v_c = float(uu.mean()), float(vv.mean())
    ui, vi = int(round(u_c)), int(round(v_c))
    z_c = float(depth[vi, ui]) if valid[vi, ui] else float(np.mean(z[mask]))
    p_C = deproject(u_c, v_c, z_c, model)
    p_W = X_WC[:3, :3] @ p_C + X_WC[:3, 3]
    return CapDetection(OK, f'paper baseline: {int(mask.sum())} pixels within '
                        f'{1000 * mask_offset_m:.0f} mm of the closest point',
                        p_W_cap=p_W, cap_points=int(mask.sum()),
                        timing_s=time.perf_counter() - t0)
