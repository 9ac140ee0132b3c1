"""The flip error seen by the scene camera just before the impact (issue 14).

Frames of the scene camera taken shortly before the planned impact (the
in-process backend renders them from a step hook; the sim node on request,
ExecuteTrajectory.scene_camera_times) show the bottle in the air. Perception
(bottleflip_perception.landed_bottle with in-air settings) fits the bottle;
its tilt about the flip axis against what the plan predicts for that instant
(the planned impact angle less the planned spin times the time left) is the
flip error. The learner (throw_learning.py) turns it into a change of the
release residual's flip rate.

Frames: world W (z up); angles rad, + = over-rotated (ReleaseState.impact_angle's
convention). With the top-down cap grasp every throw is a backflip: the
rotation is about -(z x d), d the horizontal throw direction. No ROS import.
"""
from __future__ import annotations

import numpy as np

from bottleflip_perception.landed_bottle import LandedParams, observe_landed_bottle

# Frames before the planned impact (s before it): the bottle still in the air, near the platform.
IMPACT_FRAME_LEADS_S = (0.05, 0.03)
IN_AIR = LandedParams(max_height_m=0.6, min_pixels=15)


def frame_times(t_release_s: float, flight_time_s: float) -> list:
    """Times (s, on the swing trajectory's axis) of the impact frames."""
    t_impact = float(t_release_s) + float(flight_time_s)
    return sorted(t_impact - lead for lead in IMPACT_FRAME_LEADS_S)


def flip_error(frames, model, X_WS, scene, shape, v_WBcm_release, w_WB_release, impact_angle_plan_rad: float,
               t_impact_s: float) -> dict | None:
    """dict(error_rad: median over the frames that show the bottle, n,
    spin_rad_s, frames: per frame) or None when none shows it. frames:
    [(t_s, depth)], t on the same clock as t_impact_s (the planned impact);
    model, X_WS: the scene camera; scene: LandingScene; v_WBcm_release,
    w_WB_release: the planned release (world, m/s, rad/s)."""
    v = np.asarray(v_WBcm_release, float)
    d = np.array([v[0], v[1], 0.0]) / np.hypot(v[0], v[1])
    axis = -np.cross([0.0, 0.0, 1.0], d)
    w = abs(float(np.dot(np.asarray(w_WB_release, float), axis)))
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
    return {'error_rad': float(np.median(errs)), 'n': len(errs), 'spin_rad_s': w, 'frames': seen}


__all__ = ['IMPACT_FRAME_LEADS_S', 'IN_AIR', 'frame_times', 'flip_error']
