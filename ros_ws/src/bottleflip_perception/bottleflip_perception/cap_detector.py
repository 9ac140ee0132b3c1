"""Cap detection: depth image + camera pose -> cap top centre in world.

Pipeline (goes past the paper's "closest point is the cap" assumption):
1. check the image (shape, valid-pixel fraction) -> BAD_IMAGE with a reason;
2. deproject every valid pixel with K and move it to world with X_WC;
3. find the horizontal support planes (platform, floor), remove them, keep
   what stands on the plane under it, take the largest connected cluster
   (segmentation.py) -> NOT_VISIBLE if there is none;
4. fit the known bottle shape (body cylinder + neck sphere + cap cylinder) by
   robust least squares from an upright and two PCA hypotheses (bottle_fit.py),
   keep the best, check it is bottle-shaped and the cap was seen;
5. cap top centre = p_WB + cap_top_z * axis, covariance from the fit plus a
   model-error floor; tilt = angle between the axis and world z.

No ROS import. Frames: W world (z up), C camera optical, B bottle. Units: m, rad.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, fields

import numpy as np
import yaml

from bottleflip_core.config_files import packaged_config_path

from bottleflip_core.camera_model import CameraModel, project

from bottleflip_perception.bottle_fit import (BottleFit, BottleShape, fit_bottle, fit_cap_along_rays, frame_from_axis,
                         shape_sdf)
from bottleflip_perception.point_cloud import world_points
from bottleflip_perception.segmentation import SegmentationParams, segment_object

# Status codes: the same values as bottleflip_interfaces/msg/CapDetection.
OK = 0
NOT_VISIBLE = 1
BAD_IMAGE = 2
STALE_INPUT = 3
STATUS_NAMES = {OK: 'ok', NOT_VISIBLE: 'not visible', BAD_IMAGE: 'bad image',
                STALE_INPUT: 'stale input'}


@dataclass
class DetectorParams:
    """Detector tunables (m, rad unless stated); see config/perception.yaml."""

    min_valid_fraction: float = 0.2
    max_fit_points: int = 1000
    coarse_fit_points: int = 250
    coarse_iterations: int = 12
    fine_iterations: int = 30
    min_sigma_m: float = 0.0005
    model_error_m: float = 0.0003          # covariance floor for shape/model mismatch
    min_inlier_fraction: float = 0.7
    max_rms_m: float = 0.004
    min_cap_points: int = 8
    min_cap_points_out_of_view: int = 40
    cap_point_band_m: float = 0.003
    early_accept_inlier_fraction: float = 0.97
    early_accept_rms_m: float = 0.0015
    refine_cap: bool = True
    cap_refine_max_shift_m: float = 0.005
    cap_fit_dilation: bool = True
    cap_fit_along_rays: bool = True
    cap_fit_max_points: int = 800
    cap_prior_model_error_m: float = 0.002
    cap_dilation_prior_m: float = 0.002
    seed: int = 0
    segmentation: SegmentationParams = field(default_factory=SegmentationParams)


def default_params_path() -> str | None:
    """The packaged config/perception.yaml (source tree or install space), or
    None (then the DetectorParams defaults, which are the same values)."""
    return packaged_config_path('bottleflip_perception', __file__, 'perception.yaml')


def load_detector_params(path: str | None = None, overrides: dict | None = None) -> DetectorParams:
    """DetectorParams from a YAML file (the package's config/perception.yaml
    when path is None and the file exists; the `detector` and `segmentation`
    sections), with optional overrides of the same layout."""
    raw: dict = {}
    if path is None:
        path = default_params_path()
    if path:
        with open(path) as f:
            raw = yaml.safe_load(f) or {}
    for k, v in (overrides or {}).items():
        raw.setdefault(k, {}).update(v)
    det_keys = {f.name for f in fields(DetectorParams)} - {'segmentation'}
    seg_keys = {f.name for f in fields(SegmentationParams)}
    det = {k: v for k, v in (raw.get('detector') or {}).items() if k in det_keys}
    seg = {k: v for k, v in (raw.get('segmentation') or {}).items() if k in seg_keys}
    unknown = ((set(raw.get('detector') or {}) - det_keys)
               | (set(raw.get('segmentation') or {}) - seg_keys))
    if unknown:
        raise ValueError(f'perception params: unknown fields {sorted(unknown)}')
    return DetectorParams(segmentation=SegmentationParams(**seg), **det)


@dataclass
class CapDetection:
    """Result for one frame (world frame W, m, rad).

    p_W_cap: cap top centre; cov_cap: its 3x3 covariance (m^2); axis_W: unit
    bottle axis base -> cap; tilt_rad: angle of the axis from world z;
    X_WB: fitted bottle pose (yaw a convention); cov_tilt_rad2: 2x2 covariance
    of the axis rotations about x_B, y_B; cap_points / bottle_points: points
    on the cap / on the bottle used by the fit; timing_s: wall time."""

    status: int
    message: str
    p_W_cap: np.ndarray | None = None
    cov_cap: np.ndarray | None = None
    axis_W: np.ndarray | None = None
    tilt_rad: float = float('nan')
    X_WB: np.ndarray | None = None
    cov_tilt_rad2: np.ndarray | None = None
    cap_points: int = 0
    bottle_points: int = 0
    fit_rms_m: float = float('nan')
    timing_s: float = 0.0
    extra: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when the cap was found (status OK)."""
        return self.status == OK


def _hypotheses(P: np.ndarray, n_up: np.ndarray, h: np.ndarray, shape: BottleShape) -> list:
    """Initial poses X_WB (4x4) for the fit: upright on the plane, and the PCA
    axis of the cluster in both directions."""
    hyps = []
    # Upright: the cap top is the highest part; the base sits on the plane.
    h_top = np.percentile(h, 99.5)
    top = h > h_top - 0.01
    c_top = P[top].mean(axis=0)
    X = np.eye(4)
    X[:3, :3] = frame_from_axis(n_up)
    X[:3, 3] = c_top - n_up * float(h[top].mean())
    hyps.append(X)
    # PCA axis (a lying or leaning bottle): centre on the visible-surface
    # centroid, lowered towards the axis by about half a body radius.
    m = P.mean(axis=0)
    _, S, Vt = np.linalg.svd(P - m, full_matrices=False)
    if S[0] > 1.5 * S[1]:
        v = Vt[0]
        for sgn in (1.0, -1.0):
            a = sgn * v
            X = np.eye(4)
            X[:3, :3] = frame_from_axis(a)
            X[:3, 3] = m - a * (0.5 * shape.height) - n_up * (0.5 * shape.body_radius)
            hyps.append(X)
    return hyps


def detect_cap(depth: np.ndarray, model: CameraModel, X_WC: np.ndarray, shape: BottleShape,
               params: DetectorParams | None = None, rgb: np.ndarray | None = None) -> CapDetection:
    """Detect the bottle and its cap in one depth image.

    depth: HxW float (m along optical z; NaN or 0 = invalid), the camera's
    model (K, size, range, noise), X_WC: 4x4 camera optical frame in world
    (from joint states by forward kinematics), shape: the bottle's geometry.
    rgb (optional HxWx3) is only checked for a size that matches the depth.
    Never raises on bad input: the status and message say what was wrong."""
    t0 = time.perf_counter()
    prm = params or DetectorParams()

    def done(det: CapDetection) -> CapDetection:
        det.timing_s = time.perf_counter() - t0
        return det

    # 1. the image itself
    if depth is None or not hasattr(depth, 'shape') or depth.ndim != 2:
        return done(CapDetection(BAD_IMAGE, 'bad image: depth is not a 2-D array'))
    if depth.shape != (model.height, model.width):
        return done(CapDetection(BAD_IMAGE, f'bad image: depth is {depth.shape[1]}x{depth.shape[0]}, '
                                 f'camera_info says {model.width}x{model.height}'))
    if rgb is not None and tuple(rgb.shape[:2]) != depth.shape:
        return done(CapDetection(BAD_IMAGE, f'bad image: colour {rgb.shape[1]}x{rgb.shape[0]} '
                                 f'does not match depth {depth.shape[1]}x{depth.shape[0]}'))
    X_WC = np.asarray(X_WC, float)
    if X_WC.shape != (4, 4) or not np.all(np.isfinite(X_WC)):
        return done(CapDetection(BAD_IMAGE, 'bad input: camera pose X_WC is not a finite 4x4'))
    depth = np.asarray(depth, np.float32)
    p_W_img, valid = world_points(depth, model, X_WC)
    frac = float(valid.mean())
    if frac < prm.min_valid_fraction:
        return done(CapDetection(BAD_IMAGE, f'bad image: only {100 * frac:.1f} % valid depth pixels '
                                 f'(need {100 * prm.min_valid_fraction:.0f} %)'))
    with np.errstate(invalid='ignore'):
        sigma_img = np.maximum(model.depth_sigma_m(np.where(valid, depth, 0.0)), prm.min_sigma_m)

    # 2-3. planes out, the object cluster in
    seg = segment_object(p_W_img, valid, sigma_img, prm.segmentation)
    if seg.object_mask is None:
        return done(CapDetection(NOT_VISIBLE, f'not visible: {seg.reason}'))
    rng = np.random.default_rng(prm.seed)

    def coarse_candidate(cand):
        P_all = p_W_img[cand.mask]
        sig_all = sigma_img[cand.mask]
        if len(P_all) > prm.max_fit_points:
            sel = rng.choice(len(P_all), prm.max_fit_points, replace=False)
            P, sig = P_all[sel], sig_all[sel]
        else:
            P, sig = P_all, sig_all
        hyps = _hypotheses(P, cand.support.normal, cand.support.height(P), shape)
        nc = min(prm.coarse_fit_points, len(P))
        sub = rng.choice(len(P), nc, replace=False) if len(P) > nc else np.arange(len(P))
        coarse = []
        for X0 in hyps:
            coarse.append(fit_bottle(P[sub], sig[sub], shape, X0, max_iterations=prm.coarse_iterations))
            c0 = coarse[-1]
            # The first (upright) hypothesis fitting this well settles it.
            if (c0.inlier_fraction >= prm.early_accept_inlier_fraction
                    and c0.rms_m <= prm.early_accept_rms_m):
                break
        best = min(coarse, key=lambda f: f.cost)
        plausible = best.inlier_fraction >= prm.min_inlier_fraction and best.rms_m <= prm.max_rms_m
        return dict(cand=cand, P_all=P_all, sig_all=sig_all, P=P, sig=sig, coarse=best,
                    plausible=plausible, hyps=len(coarse))

    # 4. shape fit per candidate cluster (largest first) from several
    # hypotheses, coarse; the largest bottle-shaped one is refined.
    tried = [coarse_candidate(c) for c in seg.candidates]
    good = [t for t in tried if t['plausible']]
    pick = good[0] if good else tried[0]
    P_all, sig_all, P, sig = pick['P_all'], pick['sig_all'], pick['P'], pick['sig']
    mask = pick['cand'].mask
    n_obj = len(P_all)
    touches_border = bool(mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())
    fit: BottleFit = fit_bottle(P, sig, shape, pick['coarse'].X_WB, max_iterations=prm.fine_iterations)

    # Which points are on the cap (full cluster, not only the fit subset).
    X_BW = np.linalg.inv(fit.X_WB)
    p_B_all = P_all @ X_BW[:3, :3].T + X_BW[:3, 3]
    d_cap = shape_sdf(p_B_all, shape, cap_only=True)
    d_all = shape_sdf(p_B_all, shape)
    on_cap = (np.abs(d_cap) < np.maximum(prm.cap_point_band_m, 3 * sig_all)) & \
             (np.abs(d_all - d_cap) < 1e-9)
    cap_points = int(on_cap.sum())
    bottle_points = int(np.sum(np.abs(d_all) < np.maximum(prm.cap_point_band_m, 3 * sig_all)))

    axis = fit.axis_W
    tilt = float(np.arccos(np.clip(axis[2], -1.0, 1.0)))
    p_cap = fit.point_W(shape.cap_top_z)
    cov = fit.point_cov(shape.cap_top_z)
    cap_fit = None
    if prm.refine_cap and cap_points >= prm.min_cap_points:
        # The cap alone, axis kept from the whole-bottle fit: the grasp target
        # should not inherit the body's and neck's shape errors (a rendered or
        # real bottle is never exactly the nominal primitives). Residuals along
        # the pixel rays (the direction of the depth noise) and a uniform
        # surface offset: unbiased at the cap's rims and against a sensor that
        # shows surfaces slightly outside the true ones.
        sel = np.flatnonzero(on_cap)
        if len(sel) > prm.cap_fit_max_points:
            sel = rng.choice(sel, prm.cap_fit_max_points, replace=False)
        if prm.cap_fit_along_rays:
            prior = fit.point_cov(shape.cap_z) + prm.cap_prior_model_error_m ** 2 * np.eye(3)
            cap_fit = fit_cap_along_rays(P_all[sel], sig_all[sel], shape, fit.X_WB, X_WC[:3, 3],
                                         fit_dilation=prm.cap_fit_dilation,
                                         dilation_prior_m=prm.cap_dilation_prior_m,
                                         max_iterations=prm.fine_iterations, prior_cov_m2=prior)
        else:
            cap_fit = fit_bottle(P_all[sel], sig_all[sel], shape, fit.X_WB,
                                 max_iterations=prm.fine_iterations, cap_only=True, fit_rotation=False,
                                 fit_dilation=prm.cap_fit_dilation,
                                 dilation_prior_m=prm.cap_dilation_prior_m)
        shift = float(np.linalg.norm(cap_fit.X_WB[:3, 3] - fit.X_WB[:3, 3]))
        # (LM only accepts cost decreases: an unconverged result is still the best seen.)
        if shift < prm.cap_refine_max_shift_m:
            p_cap = cap_fit.point_W(shape.cap_top_z)
            # Position from the cap fit; the axis uncertainty of the bottle fit
            # acts through the lever from the cap's centre to its top.
            R = fit.X_WB[:3, :3]
            lever = (shape.cap_top_z - shape.cap_z) * R[:, 2]
            G_rot = np.column_stack([np.cross(R[:, 0], lever), np.cross(R[:, 1], lever)])
            cov = cap_fit.cov_pose[:3, :3] + G_rot @ fit.cov_pose[3:, 3:] @ G_rot.T
        else:
            cap_fit = None
    cov = cov + prm.model_error_m ** 2 * np.eye(3)
    det = CapDetection(OK, '', p_W_cap=p_cap, cov_cap=cov, axis_W=axis, tilt_rad=tilt,
                       X_WB=fit.X_WB, cov_tilt_rad2=fit.cov_pose[3:, 3:], cap_points=cap_points,
                       bottle_points=bottle_points, fit_rms_m=fit.rms_m,
                       extra=dict(object_points=n_obj, valid_fraction=frac,
                                  inlier_fraction=fit.inlier_fraction, iterations=fit.iterations,
                                  support_z_m=pick['cand'].support.z_m, candidates=len(tried),
                                  touches_border=touches_border,
                                  hypotheses=pick['hyps'], cap_refined=cap_fit is not None,
                                  cap_dilation_m=cap_fit.dilation_m if cap_fit is not None else None,
                                  p_W_cap_bottle_fit=fit.point_W(shape.cap_top_z)))
    # 5. is it a bottle, and was its cap seen?
    if fit.inlier_fraction < prm.min_inlier_fraction or fit.rms_m > prm.max_rms_m:
        det.status = NOT_VISIBLE
        det.message = (f'not visible: the object ({n_obj} points) is not bottle-shaped '
                       f'(inliers {100 * fit.inlier_fraction:.0f} %, rms {1000 * fit.rms_m:.1f} mm)')
        return done(det)
    X_CW = np.linalg.inv(X_WC)
    p_C_cap = X_CW[:3, :3] @ p_cap + X_CW[:3, 3]
    in_view = False
    if p_C_cap[2] > model.near_m:
        # In view if any part of the cap top can be: allow its projected radius.
        u, v = project(p_C_cap, model)
        r_px = model.fx * shape.cap_radius / p_C_cap[2]
        in_view = bool(-r_px <= u <= model.width - 1 + r_px and -r_px <= v <= model.height - 1 + r_px)
    # The cap's top centre may be just outside the image while much of the cap
    # is seen: trust the fit then (the message says so).
    partly = not in_view and cap_points >= prm.min_cap_points_out_of_view
    if cap_points < prm.min_cap_points or (not in_view and not partly):
        det.status = NOT_VISIBLE
        det.message = (f'not visible: bottle found ({bottle_points} points) but its cap is '
                       f'{"out of view" if not in_view else "hidden"} ({cap_points} cap points, '
                       f'need {prm.min_cap_points})')
        return done(det)
    sd = 1000 * np.sqrt(np.diag(cov))
    det.message = (f'ok: cap at ({p_cap[0]:.4f}, {p_cap[1]:.4f}, {p_cap[2]:.4f}) m, '
                   f'tilt {np.degrees(tilt):.1f} deg, sd ({sd[0]:.1f}, {sd[1]:.1f}, {sd[2]:.1f}) mm, '
                   f'{cap_points} cap / {bottle_points} bottle points'
                   + (', partial view (object at the image border)' if touches_border else '')
                   + (', cap top centre outside the image' if partly else ''))
    return done(det)
