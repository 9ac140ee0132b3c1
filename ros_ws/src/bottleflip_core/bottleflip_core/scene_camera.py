"""The fixed scene RGB-D camera over the target area: its pose and its model.

The camera (scenario `scene_camera`) stands over the target platform and
looks at it, so that the robot can see where its throw landed (issue 14:
learning from misses). Its optical frame S follows the ROS optical
convention (z forward, x right, y down). With `parent: target_platform` the
scenario's xyz / look_at_xyz are in a world-aligned frame at the target
platform's top centre, so the camera stands over whichever target is set;
with `parent: world` they are world coordinates.

Its pose is scene data (where the stand is), known to the simulator, to
perception and to the executive alike; it is not ground truth about the
bottle. No ROS import.
"""
from __future__ import annotations

import numpy as np

from bottleflip_core.camera_model import CameraModel
from bottleflip_core.scenario import Scenario

SCENE_CAMERA_FRAME = 'scene_camera_optical'


def look_at(p_W_eye: np.ndarray, p_W_at: np.ndarray) -> np.ndarray:
    """X_WS (4x4): the optical frame at p_W_eye (m) with z towards p_W_at and
    the image rows (y) pointing as close to world -z as z allows (no roll).
    Raises ValueError when p_W_at is (almost) straight below or above."""
    eye, at = np.asarray(p_W_eye, float), np.asarray(p_W_at, float)
    z = at - eye
    n = np.linalg.norm(z)
    if n < 1e-9:
        raise ValueError('scene camera: look-at point equals the camera position')
    z /= n
    x = np.cross([0.0, 0.0, -1.0], z)
    nx = np.linalg.norm(x)
    if nx < 1e-6:
        raise ValueError('scene camera: looking straight up or down, the image rows have no direction')
    x /= nx
    y = np.cross(z, x)
    X = np.eye(4)
    X[:3, 0], X[:3, 1], X[:3, 2], X[:3, 3] = x, y, z, eye
    return X


def scene_camera_pose(scenario: Scenario, p_W_target: np.ndarray | None = None) -> np.ndarray:
    """X_WS (4x4, world, m) of the scene camera's optical frame for the target
    platform whose top centre is p_W_target (world, m; None = the scenario's)."""
    sc = scenario.scene_camera
    origin = np.zeros(3)
    if sc.parent == 'target_platform':
        origin = scenario.p_W_target if p_W_target is None else np.asarray(p_W_target, float)
    return look_at(origin + np.asarray(sc.xyz, float), origin + np.asarray(sc.look_at_xyz, float))


def scene_camera_model(scenario: Scenario) -> CameraModel:
    """CameraModel (intrinsics, clipping, depth noise) of the scene camera."""
    return CameraModel.from_spec(scenario.scene_camera)


__all__ = ['SCENE_CAMERA_FRAME', 'look_at', 'scene_camera_pose', 'scene_camera_model']
