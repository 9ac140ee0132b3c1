"""The flip error seen by the scene camera just before the impact (issue 14).

Frames of the scene camera taken shortly before the planned impact (the
in-process backend renders them from a step hook; the sim node on request,
ExecuteTrajectory.scene_camera_times) show the bottle in the air. Perception
(bottleflip_perception.landed_bottle with in-air settings) fits the bottle;
its tilt about the flip axis against what the plan predicts for that instant
(the planned impact angle less the planned spin at impact times the time
left) is the flip error. The spin at impact is the release's for a rigid
bottle; a bottle whose water slides turns slower by then (ReleaseState.
impact_spin: 0.79 of the release's, median, on seed 62's fill 0.3-0.7), and
taken at the release's spin the view read such bottles over-rotated by
+3.4 deg median (+8 deg at fill 0.5-0.7) against the simulator's truth; with
the spin at impact, +0.3 deg (mean |error| 0.8 against 4.2 deg, 148 throws,
bench/impact_view_water.py, docs/ARCHITECTURE.md "Learning from misses").
The learner (throw_learning.py) turns it into a change of the release
residual's flip rate.

Frames: world W (z up); angles rad, + = over-rotated (ReleaseState.impact_angle's
convention). With the top-down cap grasp every throw is a backflip: the
rotation is about -(z x d), d the horizontal throw direction. No ROS import.
"""
from __future__ import annotations

import numpy as np

from bottleflip_perception.landed_bottle import LandedParams, observe_landed_bottle

# Frames before the planned impact (s before it): the bottle still in the air, near the platform.
IMPACT_FRAME_LEADS_S = (0.05, 0.03)
# A frame requested for sim time t is stamped with the first physics step at or after it
# (0.5 ms at 2 kHz, 1 ms at 1 kHz): stamps further than this from every requested time are
# other renders (the settled landing, a /scene_camera/render), not impact frames.
FRAME_STAMP_TOL_S = 0.002
IN_AIR = LandedParams(max_height_m=0.6, min_pixels=15)


def frame_times(t_release_s: float, flight_time_s: float) -> list:
    """Times (s, on the swing trajectory's axis) of the impact frames."""
    t_impact = float(t_release_s) + float(flight_time_s)
    return sorted(t_impact - lead for lead in IMPACT_FRAME_LEADS_S)


def frames_at(stamped, expected_s, tol_s: float = FRAME_STAMP_TOL_S) -> list:
    """[(k, (t_s, item))]: for each expected time expected_s[k] (s) the item of
    `stamped` [(t_s, item)] stamped nearest to it, if within tol_s; the ks
    with none are left out (k ascending). Pairing frames with their requested
    times by order instead would put a frame that arrived in place of a
    lost one (the settled landing's, rendered after the execution) at the
    wrong instant of the flight."""
    out = []
    for k, te in enumerate(expected_s):
        best = min(stamped, key=lambda p: abs(p[0] - te), default=None)
        if best is not None and abs(best[0] - te) <= tol_s:
            out.append((k, best))
    return out


def flip_error(frames, model, X_WS, scene, shape, v_WBcm_release, w_WB_release, impact_angle_plan_rad: float,
               t_impact_s: float, spin_impact_rad_s: float | None = None) -> dict | None:
    """dict(error_rad: median over the frames that show the bottle, n,
    spin_rad_s: the spin the planned tilt is extrapolated back with,
    release_spin_rad_s, frames: per frame) or None when none shows it.
    frames: [(t_s, depth)], t on the same clock as t_impact_s (the planned
    impact); model, X_WS: the scene camera; scene: LandingScene;
    v_WBcm_release, w_WB_release: the planned release (world, m/s, rad/s);
    spin_impact_rad_s: the planned spin at impact (ReleaseState.impact_spin;
    None: the release's)."""
    v = np.asarray(v_WBcm_release, float)
    d = np.array([v[0], v[1], 0.0]) / np.hypot(v[0], v[1])
    axis = -np.cross([0.0, 0.0, 1.0], d)
    w_release = abs(float(np.dot(np.asarray(w_WB_release, float), axis)))
    w = w_release if spin_impact_rad_s is None else abs(float(spin_impact_rad_s))
    errs, seen = [], []
    for t, depth in frames:
        b = observe_landed_bottle(depth, model, X_WS, scene, shape, IN_AIR)
        if not b.found:
            seen.append({'t': float(t), 'status': b.status})
            continue
        zb = b.axis_W
        theta = float(np.arctan2(np.dot(np.cross([0.0, 0.0, 1.0], zb), axis), zb[2]))
        theta_plan = float(impact_angle_plan_rad) - w * (float(t_impact_s) - float(t))
        errs.append(theta - theta_plan)
        seen.append({'t': float(t), 'theta': theta, 'theta_plan': theta_plan, 'rms_m': b.rms_m, 'n': b.n_points})
    if not errs:
        return None
    return {'error_rad': float(np.median(errs)), 'n': len(errs), 'spin_rad_s': w, 'release_spin_rad_s': w_release,
            'frames': seen}


__all__ = ['IMPACT_FRAME_LEADS_S', 'IN_AIR', 'frame_times', 'flip_error']
