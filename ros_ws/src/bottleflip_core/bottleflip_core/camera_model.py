"""Wrist RGB-D camera model: pinhole intrinsics, clipping, depth-noise parameters
and the OpenGL matrices that render exactly that K (rendering itself lives in
`bottleflip_sim.camera`).

Frames: C = `camera_optical` (ROS optical convention: z forward, x right,
y down). Pixels: u = column, v = row (row 0 at the top of the image), pixel
centres at integer coordinates, so the pinhole model is

    u = fx * x_C / z_C + cx,   v = fy * y_C / z_C + cy.

PyBullet renders with OpenGL conventions (camera looks along -z, y up, pixel
i covering [i, i+1) in window coordinates, non-linear depth buffer). The view
and projection matrices built here absorb all of that, so the K of
`CameraModel` describes the rendered pixels exactly (checked by
test_camera.py against known geometry).

Depth images are float32 metres along the optical z axis (not the ray
length), NaN where there is no valid return (nothing hit within
[near_m, far_m], or a noise dropout). No ROS import.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bottleflip_core.scenario import Scenario

# OpenGL camera frame (x right, y up, looking along -z) expressed in the optical
# frame C: a rotation of pi about x_C.
X_C_GL = np.diag([1.0, -1.0, -1.0, 1.0])

# Depth-buffer values this close to 1 are the far clear value (no surface).
_DEPTH_BUFFER_EMPTY = 1.0 - 1e-7


@dataclass
class CameraModel:
    """Pinhole intrinsics (pixels), clipping range (m) and depth-noise parameters.

    Noise: depth z gets gaussian noise of sigma(z) = sigma_base_m +
    sigma_quad_per_m * z**2 (m), and a fraction `dropout_fraction` of the
    pixels is set to NaN (invalid)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    near_m: float
    far_m: float
    noise_enabled: bool = True
    sigma_base_m: float = 0.0005
    sigma_quad_per_m: float = 0.0015
    dropout_fraction: float = 0.01

    @property
    def K(self) -> np.ndarray:
        """3x3 intrinsic matrix (pixels)."""
        return np.array([[self.fx, 0.0, self.cx],
                         [0.0, self.fy, self.cy],
                         [0.0, 0.0, 1.0]])

    @classmethod
    def from_spec(cls, c) -> 'CameraModel':
        """Camera model from a scenario camera section (`camera` or
        `scene_camera`: intrinsics, clipping, depth_noise)."""
        n = c.depth_noise
        return cls(width=c.width, height=c.height, fx=c.fx, fy=c.fy, cx=c.cx, cy=c.cy,
                   near_m=c.near_m, far_m=c.far_m, noise_enabled=n.enabled,
                   sigma_base_m=n.sigma_base_m, sigma_quad_per_m=n.sigma_quad_per_m,
                   dropout_fraction=n.dropout_fraction)

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> 'CameraModel':
        """Camera model from the scenario's wrist `camera` section."""
        return cls.from_spec(scenario.camera)

    @classmethod
    def from_K(cls, K: np.ndarray, width: int, height: int, near_m: float = 0.05,
               far_m: float = 3.0, **noise) -> 'CameraModel':
        """Camera model from a 3x3 K (pixels), e.g. a ROS CameraInfo.k."""
        K = np.asarray(K, float).reshape(3, 3)
        return cls(width=int(width), height=int(height), fx=float(K[0, 0]), fy=float(K[1, 1]),
                   cx=float(K[0, 2]), cy=float(K[1, 2]), near_m=near_m, far_m=far_m, **noise)

    def depth_sigma_m(self, z_m) -> np.ndarray:
        """Standard deviation (m) of the depth noise at depth z_m (m)."""
        z = np.asarray(z_m, float)
        return self.sigma_base_m + self.sigma_quad_per_m * z * z

    # ---- OpenGL matrices (column-major lists of 16, as PyBullet expects) --------
    def projection_matrix_gl(self) -> list:
        """OpenGL projection matrix reproducing K exactly (pixel centres at integers).

        The TinyRenderer samples pixel (column i, row r) at the window
        coordinates x_w = i, y_w = H - 1 - r (integers, y_w up), so the
        principal-point terms are chosen such that window x_w = u and
        y_w = H - 1 - v (measured: a tilted plane deprojects to < 1 um rms)."""
        W, H, n, f = self.width, self.height, self.near_m, self.far_m
        P = np.zeros((4, 4))
        P[0, 0] = 2.0 * self.fx / W
        P[0, 2] = 1.0 - 2.0 * self.cx / W
        P[1, 1] = 2.0 * self.fy / H
        P[1, 2] = 2.0 * (self.cy + 1.0) / H - 1.0
        P[2, 2] = -(f + n) / (f - n)
        P[2, 3] = -2.0 * f * n / (f - n)
        P[3, 2] = -1.0
        return P.T.reshape(-1).tolist()

    def depth_from_buffer(self, d: np.ndarray) -> np.ndarray:
        """Metric depth (m, along optical z) from the OpenGL depth buffer [0, 1];
        NaN where the buffer is empty (nothing rendered)."""
        d = np.asarray(d, np.float64)
        n, f = self.near_m, self.far_m
        z = (f * n) / (f - (f - n) * d)
        z[(d >= _DEPTH_BUFFER_EMPTY) | (z < n) | (z > f)] = np.nan
        return z.astype(np.float32)


def project(p_C: np.ndarray, model: CameraModel) -> tuple:
    """Pixel coordinates (u, v) of point(s) p_C (m, optical frame; shape (3,) or
    (N, 3)); z_C must be > 0."""
    p_C = np.asarray(p_C, float)
    x, y, z = p_C[..., 0], p_C[..., 1], p_C[..., 2]
    return model.fx * x / z + model.cx, model.fy * y / z + model.cy


def deproject(u, v, z, model: CameraModel) -> np.ndarray:
    """Point(s) in the optical frame (m) of pixel (u, v) (column, row; scalars or
    arrays) at depth z (m along optical z). Returns shape (..., 3)."""
    u, v, z = np.asarray(u, float), np.asarray(v, float), np.asarray(z, float)
    x = (u - model.cx) / model.fx * z
    y = (v - model.cy) / model.fy * z
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def deproject_image(depth: np.ndarray, model: CameraModel) -> np.ndarray:
    """HxWx3 optical-frame points (m) of a depth image (NaN stays NaN)."""
    H, W = depth.shape
    u = np.arange(W, dtype=np.float64)[None, :]
    v = np.arange(H, dtype=np.float64)[:, None]
    return deproject(u, v, depth.astype(np.float64), model)
