"""The one check of a throw target, before any optimisation runs (no ROS).

The limits are arguments: their one definition is the planner's settings
(bottleflip_planner/config/planner.yaml, `targets:`), loaded by
bottleflip_planner.planner_config. Each refusal gives a reason a user can act
on: which quantity, its value, and the allowed range.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


class TargetError(ValueError):
    """The target is unusable; str(e) names the reason."""


@dataclass(frozen=True)
class TargetLimits:
    """Where a target platform top centre may be (world frame W, base at the
    origin): horizontal distance from the base z-axis (m), azimuth about it
    (rad, 0 = +x), height (m)."""

    min_distance_m: float
    max_distance_m: float
    max_azimuth_rad: float
    min_height_m: float
    max_height_m: float

    def __post_init__(self):
        for k in ('min_distance_m', 'max_distance_m', 'max_azimuth_rad', 'min_height_m', 'max_height_m'):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f'target limits {k}: must be a finite number, got {v!r}')
        if not 0.0 <= self.min_distance_m < self.max_distance_m:
            raise ValueError(f'target limits: need 0 <= min_distance_m < max_distance_m, got '
                             f'{self.min_distance_m} and {self.max_distance_m}')
        if not 0.0 < self.max_azimuth_rad <= math.pi:
            raise ValueError(f'target limits max_azimuth_rad: {self.max_azimuth_rad} not in (0, pi]')
        if not self.min_height_m < self.max_height_m:
            raise ValueError(f'target limits: need min_height_m < max_height_m, got '
                             f'{self.min_height_m} and {self.max_height_m}')


def _m(v: float) -> str:
    """A length for a message: mm resolution, 4 significant digits when huge (no 309-digit floats)."""
    return f'{v:.3f}' if abs(v) < 1e6 else f'{v:.4g}'


def check_target(p_W_target, limits: TargetLimits) -> dict:
    """Validate the target platform's top centre p_W_target (world, m) against
    `limits`.

    Returns {'distance': m, 'azimuth': rad}; raises TargetError with the reason:
    'not finite', 'behind the robot', 'too close', 'too far', 'height'."""
    p = np.asarray(p_W_target, float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        shown = ', '.join(format(float(v), '.4g') for v in p.reshape(-1)[:8])
        raise TargetError(f'target position is not finite: [{shown}]')
    d = float(math.hypot(p[0], p[1]))
    az = math.atan2(p[1], p[0])
    if abs(az) > limits.max_azimuth_rad:
        raise TargetError(f'target is behind the robot: azimuth {math.degrees(az):.1f} deg, allowed '
                          f'[-{math.degrees(limits.max_azimuth_rad):.0f}, '
                          f'{math.degrees(limits.max_azimuth_rad):.0f}] deg')
    if d < limits.min_distance_m:
        raise TargetError(f'target too close: {_m(d)} m from the base, allowed >= {limits.min_distance_m:.2f} m')
    if d > limits.max_distance_m:
        raise TargetError(f'target too far: {_m(d)} m from the base, allowed <= {limits.max_distance_m:.2f} m')
    if not limits.min_height_m <= p[2] <= limits.max_height_m:
        raise TargetError(f'target height {_m(p[2])} m outside [{limits.min_height_m:.2f}, '
                          f'{limits.max_height_m:.2f}] m')
    return {'distance': d, 'azimuth': az}
