"""Round trips of the camera and perception message conversions (needs the
ROS environment for the message types: source scripts/env.sh)."""
import math
from types import SimpleNamespace

import numpy as np
import pytest
from builtin_interfaces.msg import Time

from bottleflip_core import msg_conversions as mc
from bottleflip_core.camera_model import CameraModel
from bottleflip_core.image_codec import ImageFormatError
from bottleflip_core.rotations import rotation_about


def test_stamp_to_sec():
    assert abs(mc.stamp_to_sec(Time(sec=12, nanosec=250_000_000)) - 12.25) < 1e-12


def test_depth_and_rgb_image_round_trip():
    d = np.random.default_rng(1).uniform(0.2, 2.0, (3, 4)).astype(np.float32)
    d[1, 2] = np.nan
    m = mc.depth_to_image(d, stamp=Time(sec=3), frame_id='camera_optical')
    assert (m.encoding, m.height, m.width, m.step, m.header.frame_id) == ('32FC1', 3, 4, 16, 'camera_optical')
    out = mc.image_to_depth(m)
    ok = np.isfinite(d)
    assert np.isnan(out[1, 2]) and np.max(np.abs(out[ok] - d[ok])) == 0.0
    rgb = np.random.default_rng(2).integers(0, 256, (3, 4, 3), dtype=np.uint8)
    assert np.array_equal(mc.image_to_rgb(mc.rgb_to_image(rgb)), rgb)
    m.encoding = 'mono8'
    with pytest.raises(ImageFormatError):
        mc.image_to_depth(m)


def test_camera_info_round_trip_keeps_range_and_noise_of_like():
    like = CameraModel(width=640, height=480, fx=600.0, fy=601.0, cx=319.5, cy=239.5, near_m=0.07,
                       far_m=2.5, noise_enabled=False, sigma_base_m=0.001, sigma_quad_per_m=0.002,
                       dropout_fraction=0.0)
    info = mc.camera_model_to_info(like)
    assert info.p[0] == 600.0 and info.p[6] == 239.5 and info.distortion_model == 'plumb_bob'
    assert mc.camera_info_to_model(info, like=like) == like
    plain = mc.camera_info_to_model(info)
    assert np.array_equal(plain.K, like.K) and plain.near_m == CameraModel.from_K(like.K, 640, 480).near_m
    info.width = 0
    with pytest.raises(ValueError, match='size 0x480'):
        mc.camera_info_to_model(info)
    info.width, info.k[0] = 640, 0.0
    with pytest.raises(ValueError, match='fx 0'):
        mc.camera_info_to_model(info)


def test_pose_with_covariance_and_cap_detection():
    X = np.eye(4)
    X[:3, :3] = rotation_about([0.3, -1.0, 0.2], 0.7)
    X[:3, 3] = [0.5, -0.1, 0.3]
    A = np.random.default_rng(3).normal(size=(6, 6))
    cov = A @ A.T
    X2, cov2 = mc.msg_to_pose_cov(mc.pose_cov_to_msg(X, cov))
    assert np.max(np.abs(X2 - X)) < 1e-12 and np.array_equal(cov2, cov)
    det = SimpleNamespace(status=0, message='ok', cap_points=42, bottle_points=900, tilt_rad=0.01,
                          axis_W=X[:3, 2])
    m = mc.cap_detection_to_msg(det, X, cov, stamp=Time(sec=7, nanosec=5), frame_id='world')
    assert (m.status, m.message, m.cap_points, m.bottle_points) == (0, 'ok', 42, 900)
    assert m.header.stamp.nanosec == 5 and m.header.frame_id == 'world' and m.tilt == 0.01
    assert np.max(np.abs(mc.np3(m.axis) - X[:3, 2])) < 1e-15
    X3, cov3 = mc.msg_to_pose_cov(m.cap, 'cap')
    assert np.max(np.abs(X3 - X)) < 1e-12 and np.array_equal(cov3, cov)
    bad = SimpleNamespace(status=1, message='not visible: nothing', cap_points=0, bottle_points=0,
                          tilt_rad=math.inf, axis_W=None)
    m = mc.cap_detection_to_msg(bad)
    assert math.isnan(m.tilt) and m.cap.pose.orientation.w == 1.0 and not any(m.cap.covariance)
