"""The one target check: each limit refuses with the quantity, its value and
the allowed range; a target inside all limits passes (no ROS)."""
import math

import numpy as np
import pytest

from bottleflip_core.targets import TargetError, TargetLimits, check_target

LIMITS = TargetLimits(min_distance_m=1.0, max_distance_m=4.0, max_azimuth_rad=math.radians(90.0),
                      min_height_m=-0.6, max_height_m=0.6)


def test_target_inside_the_limits_passes():
    r = check_target([2.0, 1.0, 0.1], LIMITS)
    assert r['distance'] == pytest.approx(math.hypot(2.0, 1.0), abs=1e-12)
    assert r['azimuth'] == pytest.approx(math.atan2(1.0, 2.0), abs=1e-12)
    check_target([1.0, 0.0, 0.6], LIMITS)         # the bounds themselves are allowed
    check_target([0.0, 2.0, -0.6], LIMITS)


@pytest.mark.parametrize('p, match', [
    ([float('nan'), 0.0, 0.0], 'not finite'),
    ([2.0, 0.0], 'not finite'),
    ([-2.0, 0.1, 0.0], r'behind the robot: azimuth 177.1 deg, allowed \[-90, 90\] deg'),
    ([0.6, 0.0, 0.0], r'too close: 0.600 m from the base, allowed >= 1.00 m'),
    ([4.5, 0.0, 0.0], r'too far: 4.500 m from the base, allowed <= 4.00 m'),
    ([2.0, 0.0, 0.7], r'height 0.700 m outside \[-0.60, 0.60\] m'),
])
def test_each_limit_refuses_with_its_reason(p, match):
    with pytest.raises(TargetError, match=match):
        check_target(np.array(p), LIMITS)


def test_limits_are_arguments():
    near = TargetLimits(0.5, 4.0, math.radians(90.0), -0.6, 0.6)
    check_target([0.6, 0.0, 0.0], near)
    with pytest.raises(TargetError, match='allowed >= 1.00 m'):
        check_target([0.6, 0.0, 0.0], LIMITS)


@pytest.mark.parametrize('kwargs, match', [
    (dict(min_distance_m=2.0, max_distance_m=1.0), 'min_distance_m < max_distance_m'),
    (dict(max_azimuth_rad=4.0), r'not in \(0, pi\]'),
    (dict(min_height_m=0.5, max_height_m=0.0), 'min_height_m < max_height_m'),
    (dict(min_distance_m=float('nan')), 'finite number'),
])
def test_bad_limits_are_refused(kwargs, match):
    base = dict(min_distance_m=1.0, max_distance_m=4.0, max_azimuth_rad=1.0, min_height_m=-0.6, max_height_m=0.6)
    with pytest.raises(ValueError, match=match):
        TargetLimits(**{**base, **kwargs})
