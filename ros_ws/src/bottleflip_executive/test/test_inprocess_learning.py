"""The in-process backend's part in learning: the correction enters the plan
as the aim point and the release residual (as the planner node applies a
/plan_throw request's), and observe_landing finds a bottle standing on the
target from the scene camera's image alone."""
import numpy as np
import pytest

from bottleflip_core.rotations import X_from
from bottleflip_core.scenario import load_scenario
from bottleflip_core.throw_correction import ThrowCorrection, throw_frame_W
from bottleflip_executive.inprocess_backend import InProcessBackend
from bottleflip_planner.planner_config import default_planner_config


@pytest.fixture(scope='module')
def backend():
    b = InProcessBackend(load_scenario())
    yield b
    b.world.close()


def test_correction_enters_as_aim_and_residual(backend):
    p = np.array([2.1, 0.3, 0.0])
    aim, cfg = backend.planning_inputs(p)
    assert np.allclose(aim, p) and cfg.release_residual == default_planner_config().release_residual
    backend.correction = ThrowCorrection(aim_along_m=-0.04, aim_lateral_m=0.02, dw_flip_rad_s=-0.1)
    try:
        aim, cfg = backend.planning_inputs(p)
    finally:
        backend.correction = ThrowCorrection()
    d, l = throw_frame_W(p)
    assert np.allclose(aim - p, -0.04 * d + 0.02 * l)
    base = default_planner_config().release_residual
    assert cfg.release_residual.dw_flip_rad_s == pytest.approx(base.dw_flip_rad_s - 0.1)
    assert cfg.release_residual.dv_along_m_s == base.dv_along_m_s
    with pytest.raises(ValueError, match='aim_along_m'):
        ThrowCorrection(aim_along_m=2.0)


def test_observe_landing_sees_a_bottle_standing_on_the_target(backend):
    w = backend.world
    w.reset(target_xyz=[2.2, -0.1, 0.0], seed=4)
    X = X_from(p=[2.23, -0.12, 0.002])
    w.spawn_free_bottle(X)
    w.step(600)
    truth = w.bottle_pose()                 # scoring only
    seen = backend.observe_landing()
    assert seen.status == 'upright' and seen.on_platform, seen.message
    assert np.linalg.norm(seen.p_W_base[:2] - truth[:2, 3]) < 0.006
    w.reset(target_xyz=[2.2, -0.1, 0.0], seed=4)   # the bottle back on the start platform
    assert backend.observe_landing().status == 'not_found'
