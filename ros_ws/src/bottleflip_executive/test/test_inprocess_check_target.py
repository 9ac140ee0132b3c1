"""The in-process backend's target check refuses a target outside the
planner's measured envelope with the planner services' own reason (the ROS
path answers /plan_release with it), before the World is reset."""
import numpy as np
import pytest

from bottleflip_core.scenario import load_scenario
from bottleflip_executive.inprocess_backend import InProcessBackend
from bottleflip_executive.throw_sequence import PhaseFailed
from bottleflip_planner.planner_config import default_planner_config
from bottleflip_planner.planner_services import REFUSALS, PlannerServices


def test_both_paths_refuse_an_outside_target_with_the_same_reason():
    sc = load_scenario()
    target = np.array([3.9, 0.0, -0.2])
    services = PlannerServices(sc, default_planner_config())
    assert services.envelope is not None, services.envelope_message
    with pytest.raises(REFUSALS) as e:
        services.plan_release(target, 1, whole_throw=True)     # what the executive's check asks
    reason = str(e.value)
    assert 'beyond the' in reason and 'reachable' in reason and 'nearest reachable' in reason
    be = InProcessBackend(sc)
    try:
        with pytest.raises(PhaseFailed) as f:
            be.check_target(target, 1)
        assert f.value.phase == 'check_target'
        assert str(f.value).endswith(reason), str(f.value)
    finally:
        be.world.close()


def test_a_target_no_whole_throw_reaches_is_refused_before_anything_moves():
    """Inside the release stage's reach but outside the whole throw's measured envelope:
    the in-process check refuses it with the reason /plan_release gives with whole_throw."""
    from bottleflip_planner.planner_services import throw_envelope_for
    sc = load_scenario()
    table, msg = throw_envelope_for(sc, default_planner_config())
    assert table is not None, msg
    cell = table.cells[(0.0, 0.0)]
    target = np.array([cell.lo_out, 0.0, 0.0])
    services = PlannerServices(sc, default_planner_config())
    services.plan_release(target, 1)                  # the release stage alone plans it
    with pytest.raises(REFUSALS) as e:
        services.plan_release(target, 1, whole_throw=True)
    reason = str(e.value)
    assert "whole throw's reachable" in reason
    be = InProcessBackend(sc)
    try:
        with pytest.raises(PhaseFailed) as f:
            be.check_target(target, 1)
        assert f.value.phase == 'check_target' and str(f.value).endswith(reason), str(f.value)
    finally:
        be.world.close()
