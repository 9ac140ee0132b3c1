"""Checks of a throw target before any optimisation runs (no ROS).

Each check returns a reason a user can act on: which quantity, its value, and
the allowed range.
"""
from __future__ import annotations

import math

import numpy as np

# Defaults; the planner node exposes them as parameters.
MIN_TARGET_DISTANCE_M = 1.0     # DESIGN.md: the target platform is 1.0 m or more away
MAX_TARGET_DISTANCE_M = 4.0     # beyond any arm's reach here; the release planner finds the real edge
MAX_AZIMUTH_RAD = math.radians(90.0)
MIN_TARGET_HEIGHT_M = -0.6
MAX_TARGET_HEIGHT_M = 0.6


class TargetError(ValueError):
    """The target is unusable; str(e) names the reason."""


def check_target(p_W_target, min_distance_m=MIN_TARGET_DISTANCE_M, max_distance_m=MAX_TARGET_DISTANCE_M,
                 max_azimuth_rad=MAX_AZIMUTH_RAD, min_height_m=MIN_TARGET_HEIGHT_M,
                 max_height_m=MAX_TARGET_HEIGHT_M) -> dict:
    """Validate the target platform's top centre p_W_target (world, m).

    Returns {'distance': m, 'azimuth': rad}; raises TargetError with the reason:
    'not finite', 'too close', 'too far', 'behind the robot', 'too low/high'."""
    p = np.asarray(p_W_target, float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise TargetError(f'target position is not finite: {p.tolist()}')
    d = float(math.hypot(p[0], p[1]))
    az = math.atan2(p[1], p[0])
    if abs(az) > max_azimuth_rad:
        raise TargetError(f'target is behind the robot: azimuth {math.degrees(az):.1f} deg, allowed '
                          f'[-{math.degrees(max_azimuth_rad):.0f}, {math.degrees(max_azimuth_rad):.0f}] deg')
    if d < min_distance_m:
        raise TargetError(f'target too close: {d:.3f} m from the base, allowed >= {min_distance_m:.2f} m')
    if d > max_distance_m:
        raise TargetError(f'target too far: {d:.3f} m from the base, allowed <= {max_distance_m:.2f} m')
    if not min_height_m <= p[2] <= max_height_m:
        raise TargetError(f'target height {p[2]:.3f} m outside [{min_height_m:.2f}, {max_height_m:.2f}] m')
    return {'distance': d, 'azimuth': az}
