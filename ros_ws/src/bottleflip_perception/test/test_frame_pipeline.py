"""The per-frame checks before the detector, in the node's order (no ROS)."""
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from perception_scene import PerceptionScene  # noqa: E402

from bottleflip_core.camera_model import CameraModel  # noqa: E402
from bottleflip_core.image_codec import ImageFormatError  # noqa: E402
from bottleflip_core.scenario import ARM_JOINT_NAMES  # noqa: E402
from bottleflip_perception.cap_detector import (BAD_IMAGE, OK, STALE_INPUT, detect_cap,  # noqa: E402
                                                load_detector_params)
from bottleflip_perception.frame_pipeline import FramePipeline  # noqa: E402


@pytest.fixture(scope='module')
def scene():
    s = PerceptionScene()
    s.place_upright(0.03, -0.02, 0.7)
    s.depth = s.render(noise=False)[1]
    yield s
    s.close()


@pytest.fixture()
def pipe(scene):
    return FramePipeline(scene.sc, load_detector_params(), max_joint_state_age_s=0.05,
                         max_color_depth_dt_s=0.02)


def _raise():
    raise ImageFormatError("depth image: encoding 'rgb8' not supported (32FC1, 16UC1)")


def test_camera_updates_only_when_it_changes(pipe, scene):
    assert pipe.set_camera(scene.model) and not pipe.set_camera(CameraModel(**vars(scene.model)))
    other = CameraModel(**{**vars(scene.model), 'fx': scene.model.fx + 1.0})
    assert pipe.set_camera(other) and pipe.camera is other


def test_checks_in_order_camera_image_joints(pipe, scene):
    calls = []
    det = pipe.detect(1.0, lambda: calls.append(1))
    assert det.status == BAD_IMAGE and 'no camera_info' in det.message and not calls
    pipe.set_camera(scene.model)
    det = pipe.detect(1.0, _raise)
    assert det.status == BAD_IMAGE and det.message.startswith("bad image: depth image: encoding 'rgb8'")
    det = pipe.detect(1.0, lambda: scene.depth)
    assert det.status == STALE_INPUT and det.message == 'no joint states received'
    assert not pipe.add_joint_state(1.0, ['gripper_left'], [0.01])      # no arm joints: ignored
    assert pipe.add_joint_state(0.5, list(ARM_JOINT_NAMES), list(scene.q))
    det = pipe.detect(1.0, lambda: scene.depth)
    assert det.status == STALE_INPUT and '-500 ms' in det.message
    assert pipe.frames == 4


def test_detection_equals_detect_cap_and_colour_by_stamp(pipe, scene):
    pipe.set_camera(scene.model)
    pipe.add_joint_state(2.0, list(ARM_JOINT_NAMES), list(scene.q))
    det = pipe.detect(2.0, lambda: scene.depth)
    ref = detect_cap(scene.depth, scene.model, scene.X_WC, scene.shape, pipe.params)
    assert det.status == OK, det.message
    assert np.linalg.norm(det.p_W_cap - ref.p_W_cap) < 1e-12
    assert np.linalg.norm(det.p_W_cap - scene.p_W_cap_true()) < 0.002
    # A colour image of the wrong size is used (and rejected) only when its
    # stamp is within max_color_depth_dt_s of the depth stamp.
    pipe.add_color(2.0 - 0.05, np.zeros((4, 4, 3), np.uint8))
    assert pipe.detect(2.0, lambda: scene.depth).status == OK
    pipe.add_color(2.0 - 0.01, np.zeros((4, 4, 3), np.uint8))
    det = pipe.detect(2.0, lambda: scene.depth)
    assert det.status == BAD_IMAGE and 'colour' in det.message
