"""Where the thrown bottle came to rest, seen by the fixed scene camera.

Input: one depth image of the scene camera (m along optical z, NaN invalid),
its CameraModel and pose X_WS (scene data: where the camera stand is), the
known scene around the target (`LandingScene`: target platform top centre
and size, floor height) and the bottle's shape. Never the simulator's
bottle pose.

Method:
1. Every pixel to world (point_cloud.world_points); the height of each point
   above the surface under it: the platform top inside the footprint, the
   floor outside it. Points on the platform's side walls (outside the
   footprint within `wall_margin_m`, below the top) are not bottle.
2. Pixels more than `min_height_m` above their surface, within
   `roi_radius_m` of the target centre, cleaned by a 3x3 opening; the
   largest connected image region of at least `min_pixels` is the bottle
   (none: `not_found`).
3. The bottle shape (bottle_fit.fit_bottle, robust Levenberg-Marquardt on the
   shape's signed distance) from three starts: standing at the highest point,
   and lying along the region's horizontal principal axis with the cap at
   either end; the lowest robust cost wins.
4. From the fitted pose: tilt (axis against world z), upright (tilt within
   `upright_tolerance_deg`) / fallen (tilt beyond `fallen_tilt_deg`) /
   tilted (leaning between), on the platform (footprint fully inside, the
   DESIGN.md success rule), how far outside the footprint it lies
   (extra['outside_edge_m']), the horizontal direction base -> cap (the way a
   fallen bottle fell), and an uncertainty: the fit's covariance, inflated
   by `model_std_m` / `model_tilt_std_deg` for the shape-model error
   measured in bench/bench_landed_bottle.py.

Frames: W world (z up), S scene camera optical frame, B bottle (origin at the
base-disc centre, z_B towards the cap). Units m, rad. No ROS import.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from bottleflip_core.camera_model import CameraModel
from bottleflip_perception.bottle_fit import BottleShape, fit_bottle, frame_from_axis
from bottleflip_perception.point_cloud import world_points

STATUSES = ('upright', 'tilted', 'fallen', 'not_found', 'invalid_input')


@dataclass(frozen=True)
class LandingScene:
    """What is known about the target area (world, m): the target platform's
    top centre and size (x, y, z), and the floor height."""

    p_W_target: np.ndarray
    target_size_xyz: np.ndarray
    floor_z_m: float

    @classmethod
    def from_scenario(cls, scenario, p_W_target=None) -> 'LandingScene':
        """The scene of `scenario` with the target platform at p_W_target (None: the scenario's)."""
        p = scenario.p_W_target if p_W_target is None else np.asarray(p_W_target, float)
        return cls(np.asarray(p, float), np.asarray(scenario.target_platform.size_xyz, float),
                   float(scenario.floor.z_m))


@dataclass(frozen=True)
class LandedParams:
    """Settings of observe_landed_bottle (units in the names)."""

    roi_radius_m: float = 0.65          # look for the bottle this far (horizontally) from the target centre
    min_height_m: float = 0.012         # a bottle pixel stands this far above its surface
    wall_margin_m: float = 0.015        # side-wall band around the footprint, not bottle
    min_pixels: int = 25                # smallest region taken for a bottle
    upright_tolerance_deg: float = 10.0  # DESIGN.md: axis within 10 deg of vertical
    fallen_tilt_deg: float = 60.0       # beyond: lying (a leaning bottle is 'tilted')
    fall_direction_min_tilt_deg: float = 30.0   # below: no fall direction is reported
    model_std_m: float = 0.004          # shape-model error added to the fit's position sd
    model_tilt_std_deg: float = 2.0     # ... and to its tilt sd
    # Highest point taken as bottle above its surface (m); 0 = the bottle's height + 5 cm
    # (at rest). A frame just before the impact sees the bottle in the air: larger.
    max_height_m: float = 0.0


@dataclass
class LandedBottle:
    """The landed bottle as seen. status: one of STATUSES; the pose fields
    are None unless status is upright, tilted or fallen.

    p_W_base: base-disc centre (world, m); axis_W: unit base -> cap; tilt_rad:
    angle of the axis from world z; on_platform: the footprint (body radius)
    fully inside the target top; fall_direction_W: unit horizontal direction
    base -> cap when tilted at least fall_direction_min_tilt_deg; cov_p_W: 3x3
    (m^2); tilt_std_rad; n_points, rms_m, inlier_fraction: of the fit."""

    status: str
    message: str
    p_W_base: np.ndarray | None = None
    axis_W: np.ndarray | None = None
    tilt_rad: float = float('nan')
    on_platform: bool = False
    fall_direction_W: np.ndarray | None = None
    cov_p_W: np.ndarray | None = None
    tilt_std_rad: float = float('nan')
    n_points: int = 0
    rms_m: float = float('nan')
    inlier_fraction: float = float('nan')
    extra: dict = field(default_factory=dict)

    @property
    def found(self) -> bool:
        return self.status in ('upright', 'tilted', 'fallen')

    @property
    def position_std_m(self) -> float:
        """Largest horizontal position standard deviation (m); nan if not found."""
        if self.cov_p_W is None:
            return float('nan')
        return float(math.sqrt(max(np.linalg.eigvalsh(self.cov_p_W[:2, :2]).max(), 0.0)))


def _support_height(P: np.ndarray, scene: LandingScene, wall_margin_m: float):
    """(height above the surface under each point (m), side-wall mask)."""
    c, half = scene.p_W_target, 0.5 * scene.target_size_xyz[:2]
    dxy = np.abs(P[..., :2] - c[:2])
    inside = np.all(dxy <= half, axis=-1)
    near = np.all(dxy <= half + wall_margin_m, axis=-1) & ~inside
    z_top = c[2]
    h = np.where(inside, P[..., 2] - z_top, P[..., 2] - scene.floor_z_m)
    wall = near & (P[..., 2] < z_top + 0.5 * wall_margin_m)
    return h, wall


def footprint_on_platform(p_W_base: np.ndarray, radius_m: float, scene: LandingScene) -> bool:
    """True when a disc of radius_m around p_W_base (m) lies inside the target top (xy)."""
    d = np.abs(np.asarray(p_W_base, float)[:2] - scene.p_W_target[:2])
    return bool(np.all(d + radius_m <= 0.5 * scene.target_size_xyz[:2]))


def outside_edge_m(p_W: np.ndarray, scene: LandingScene) -> float:
    """How far (m, horizontally) p_W lies outside the target top's footprint; 0 inside."""
    d = np.abs(np.asarray(p_W, float)[:2] - scene.p_W_target[:2]) - 0.5 * scene.target_size_xyz[:2]
    return float(np.linalg.norm(np.maximum(d, 0.0)))


def _pose(p: np.ndarray, axis: np.ndarray) -> np.ndarray:
    X = np.eye(4)
    X[:3, :3] = frame_from_axis(axis)
    X[:3, 3] = p
    return X


def observe_landed_bottle(depth: np.ndarray, model: CameraModel, X_WS: np.ndarray, scene: LandingScene,
                          shape: BottleShape, params: LandedParams | None = None) -> LandedBottle:
    """The landed bottle in one scene-camera depth image (see the module
    docstring). depth: HxW float (m, NaN invalid) of the camera `model` at
    X_WS (4x4, world). Never raises for a bad image: status invalid_input."""
    prm = params or LandedParams()
    depth = np.asarray(depth)
    if depth.ndim != 2 or depth.shape != (model.height, model.width):
        return LandedBottle('invalid_input', f'depth image of shape {depth.shape}, camera is '
                                             f'{model.height}x{model.width}')
    if not np.issubdtype(depth.dtype, np.floating):
        return LandedBottle('invalid_input', f'depth image of type {depth.dtype}, expected float metres')
    X_WS = np.asarray(X_WS, float)
    if X_WS.shape != (4, 4) or not np.all(np.isfinite(X_WS)):
        return LandedBottle('invalid_input', 'camera pose X_WS must be a finite 4x4 matrix')
    P, valid = world_points(depth, model, X_WS)
    if valid.mean() < 0.05:
        return LandedBottle('invalid_input', f'only {valid.mean() * 100:.1f} % of the depth pixels are valid')
    with np.errstate(invalid='ignore'):
        h, wall = _support_height(P, scene, prm.wall_margin_m)
        r = np.linalg.norm(P[..., :2] - scene.p_W_target[:2], axis=-1)
        top = prm.max_height_m if prm.max_height_m > 0 else shape.height + 0.05
        mask = valid & ~wall & (h > prm.min_height_m) & (h < top) & (r < prm.roi_radius_m)
    mask = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return LandedBottle('not_found', 'no bottle in view of the scene camera near the target')
    k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    area = int(stats[k, cv2.CC_STAT_AREA])
    if area < prm.min_pixels:
        return LandedBottle('not_found', f'largest region above the surfaces has {area} pixels '
                                         f'(< {prm.min_pixels}): no bottle near the target')
    sel = labels == k
    Pb = P[sel]
    hb = h[sel]
    sigma = model.depth_sigma_m(np.nan_to_num(depth[sel].astype(float)))
    support_z = float(np.median(Pb[:, 2] - hb))          # the surface under the region
    # Starting hypotheses: standing under the highest point, lying along the principal axis.
    i_top = np.argsort(hb)[-max(3, len(hb) // 50):]
    p_top = Pb[i_top].mean(axis=0)
    starts = [_pose(np.array([p_top[0], p_top[1], support_z]), np.array([0.0, 0.0, 1.0]))]
    xy = Pb[:, :2] - Pb[:, :2].mean(axis=0)
    _, _, Vt = np.linalg.svd(xy, full_matrices=False)
    a = np.array([Vt[0, 0], Vt[0, 1], 0.0])
    c = np.array([*Pb[:, :2].mean(axis=0), support_z + shape.body_radius])
    for sgn in (1.0, -1.0):
        axis = sgn * a
        starts.append(_pose(c - axis * 0.5 * shape.height, axis))
    if prm.max_height_m > 0:      # in the air: also leaning 30 deg along the principal axis, either way
        for sgn in (1.0, -1.0):
            axis = np.array([0.0, 0.0, 1.0]) * math.cos(math.radians(30)) + sgn * a * math.sin(math.radians(30))
            p0 = p_top - axis * shape.height
            starts.append(_pose(p0, axis))
    best = None
    for X0 in starts:
        f = fit_bottle(Pb, sigma, shape, X0, max_iterations=40)
        if best is None or f.cost < best.cost:
            best = f
    X = best.X_WB
    axis = X[:3, 2]
    tilt = float(math.acos(np.clip(axis[2], -1.0, 1.0)))
    tilt_deg = math.degrees(tilt)
    if tilt_deg <= prm.upright_tolerance_deg:
        status = 'upright'
    elif tilt_deg >= prm.fallen_tilt_deg:
        status = 'fallen'
    else:
        status = 'tilted'
    fall = None
    if tilt_deg >= prm.fall_direction_min_tilt_deg:
        fall = np.array([axis[0], axis[1], 0.0])
        fall /= np.linalg.norm(fall)
    cov = np.asarray(best.cov_pose[:3, :3], float) + prm.model_std_m ** 2 * np.eye(3)
    tilt_var = float(max(best.cov_pose[3, 3], best.cov_pose[4, 4]))
    tilt_std = math.sqrt(tilt_var + math.radians(prm.model_tilt_std_deg) ** 2)
    p_base = X[:3, 3].copy()
    on_top = abs(support_z - scene.p_W_target[2]) < 0.03      # resting on the platform top (maybe over its edge)
    on = footprint_on_platform(p_base, shape.body_radius, scene) and on_top
    where = 'on the platform' if on else 'off the platform'
    d = p_base[:2] - scene.p_W_target[:2]
    msg = (f'{status} {where}: base {np.linalg.norm(d) * 1e3:.0f} mm from the target centre, tilt '
           f'{tilt_deg:.1f} deg (+-{math.degrees(tilt_std):.1f}), {best.n_points} points, rms '
           f'{best.rms_m * 1e3:.1f} mm')
    return LandedBottle(status, msg, p_base, axis.copy(), tilt, on, fall, cov, tilt_std, best.n_points,
                        best.rms_m, best.inlier_fraction, extra={'support_z_m': support_z, 'pixels': area,
                                                               'on_platform_top': bool(on_top),
                                                               'outside_edge_m': outside_edge_m(p_base, scene)})


__all__ = ['LandingScene', 'LandedParams', 'LandedBottle', 'observe_landed_bottle', 'footprint_on_platform',
           'outside_edge_m',
           'STATUSES']
