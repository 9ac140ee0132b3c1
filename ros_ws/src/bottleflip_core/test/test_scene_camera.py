"""The scene camera's pose (look-at, over the target) and its scenario section."""
import numpy as np
import pytest

from bottleflip_core.scenario import ScenarioError, load_scenario
from bottleflip_core.scene_camera import look_at, scene_camera_model, scene_camera_pose


def test_look_at_points_z_at_the_target_with_rows_downwards():
    X = look_at([1.0, -0.5, 1.0], [1.0, 0.0, 0.0])
    R = X[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.linalg.det(R) == pytest.approx(1.0)
    z = np.array([0.0, 0.5, -1.0]) / np.linalg.norm([0.0, 0.5, -1.0])
    assert np.allclose(R[:, 2], z, atol=1e-12)
    assert R[2, 1] < -0.4              # image rows (y) point down the world
    assert abs(R[2, 0]) < 1e-12        # no roll: image x stays horizontal
    with pytest.raises(ValueError, match='straight up or down'):
        look_at([0, 0, 1], [0, 0, 0])


def test_scene_camera_follows_the_target_platform():
    sc = load_scenario()
    X0 = scene_camera_pose(sc)
    X1 = scene_camera_pose(sc, sc.p_W_target + [0.4, -0.2, 0.1])
    assert np.allclose(X1[:3, 3] - X0[:3, 3], [0.4, -0.2, 0.1])
    assert np.allclose(X1[:3, :3], X0[:3, :3])
    assert np.allclose(X0[:3, 3], sc.p_W_target + np.asarray(sc.scene_camera.xyz))
    # the target centre projects into the image
    m = scene_camera_model(sc)
    p_S = X0[:3, :3].T @ (sc.p_W_target - X0[:3, 3])
    u, v = m.fx * p_S[0] / p_S[2] + m.cx, m.fy * p_S[1] / p_S[2] + m.cy
    assert p_S[2] > 0 and abs(u - m.cx) < 1 and abs(v - m.cy) < 1
    w = load_scenario(overrides={'scene_camera': {'parent': 'world', 'xyz': [2.0, -0.5, 1.0],
                                                  'look_at_xyz': [2.0, 0.0, 0.0]}})
    assert np.allclose(scene_camera_pose(w, [3.0, 0.0, 0.0])[:3, 3], [2.0, -0.5, 1.0])


@pytest.mark.parametrize('override, field', [
    ({'parent': 'ceiling'}, 'scene_camera.parent'),
    ({'look_at_xyz': [0.0, -0.55, 0.0]}, 'scene_camera.look_at_xyz'),
    ({'far_m': 0.05}, 'scene_camera.far_m'),
    ({'rate_hz': -1.0}, 'scene_camera.rate_hz'),
    ({'width': 0}, 'scene_camera.width'),
])
def test_bad_scene_camera_section_names_the_field(override, field):
    with pytest.raises(ScenarioError) as e:
        load_scenario(overrides={'scene_camera': override})
    assert e.value.path == field, str(e.value)
