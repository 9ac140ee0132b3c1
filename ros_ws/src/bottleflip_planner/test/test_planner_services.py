"""What the planner node's adapter hands to planner_services (no ROS, no NLP):
its parameters after planner_config, the identified bottle of a /plan_throw
request, and the lines its answers carry."""
import math
from types import SimpleNamespace

import pytest

from bottleflip_planner.planner_config import default_planner_config
from bottleflip_planner.planner_services import (RequestError, bottle_estimate, describe_grasp, describe_release,
                                                 describe_swing, node_parameters)


def test_node_parameters_default_to_the_planner_settings():
    cfg = default_planner_config().with_overrides(1.2, 3.5, 9.0)
    params = node_parameters(cfg)
    assert [p[0] for p in params] == ['min_target_distance_m', 'max_target_distance_m', 'warm_up', 'max_plan_time_s']
    assert [p[1] for p in params] == [1.2, 3.5, True, 9.0]
    assert params[0][2] == 'targets closer to the base are refused, m (default: planner_config targets.min_distance_m)'
    assert params[3][2] == ('wall-time budget of one /plan_throw over its attempts, s '
                            '(default: planner_config throw.max_plan_time_s)')


def test_an_identified_bottle_is_used_only_when_asked_for():
    assert bottle_estimate(True, 0.61, 0.085, 1) == (0.61, 0.085, True, None)      # fill from the mass
    assert bottle_estimate(True, 0.61, 0.085, True, 0.42) == (0.61, 0.085, True, 0.42)
    assert bottle_estimate(False, 0.0, 0.0, False) is None
    for fields in ((0.61, 0.0, False), (0.0, 0.085, False), (0.0, 0.0, True), (0.0, 0.0, False, 0.4)):
        with pytest.raises(RequestError, match='^bottle_mass_kg / bottle_com_z_m / plan_water / '
                                               'bottle_fill_fraction: set, but use_bottle_estimate is false'):
            bottle_estimate(False, *fields)
    with pytest.raises(RequestError, match='bottle_fill_fraction: set, but plan_water is false'):
        bottle_estimate(True, 0.61, 0.085, False, 0.42)
    for bad in (1.0, -0.2, math.nan):
        with pytest.raises(RequestError, match='bottle_fill_fraction = .*must be in \\(0, 1\\)'):
            bottle_estimate(True, 0.61, 0.085, True, bad)


def test_the_answers_lines():
    rs = SimpleNamespace(flight_time=0.6123, impact_angle=math.radians(12.34))
    assert describe_release(rs) == 'release planned: flight 0.612 s, impact angle 12.3 deg'
    assert describe_swing(SimpleNamespace(t_release=0.8766)) == 'swing planned: release at 0.877 s'
    g = SimpleNamespace(traj=SimpleNamespace(duration=4.567), t_close=3.21)
    assert describe_grasp(g) == 'grasp planned: 4.57 s, close at 3.21 s'
