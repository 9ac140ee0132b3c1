"""Joint-state time matching and raw image decoding (no ROS)."""
import numpy as np
import pytest

from bottleflip_perception.frame_sync import JointStateHistory
from bottleflip_perception.image_codec import (ImageFormatError, color_to_numpy, depth_to_bytes,
                                               depth_to_numpy)


def test_joint_lookup_interpolates_and_rejects_stale():
    h = JointStateHistory()
    for k in range(11):
        t = 1.0 + 0.01 * k
        h.add(t, np.full(7, t))
    q, why = h.lookup(1.055, max_age_s=0.05)
    assert why == '' and np.max(np.abs(q - 1.055)) < 1e-12
    q, why = h.lookup(1.13, max_age_s=0.05)        # 30 ms after the newest
    assert why == '' and np.max(np.abs(q - 1.10)) < 1e-12
    q, why = h.lookup(1.30, max_age_s=0.05)        # 200 ms after the newest
    assert q is None and 'stale' in why and '-200 ms' in why
    assert h.covers(1.1) and not h.covers(1.11)
    h.add(0.5, np.zeros(7))                         # clock went back: history restarts
    assert len(h) == 1 and h.newest_t == 0.5
    assert JointStateHistory().lookup(1.0, 0.05)[0] is None


def test_depth_round_trip_and_invalid_values():
    d = np.random.default_rng(0).uniform(0.2, 2.0, (4, 5)).astype(np.float32)
    d[0, 0], d[1, 1] = np.nan, 0.0
    enc, hgt, wid, step, data = depth_to_bytes(d)
    out = depth_to_numpy(enc, hgt, wid, step, data)
    assert out.shape == (4, 5) and np.isnan(out[0, 0]) and np.isnan(out[1, 1])
    ok = np.isfinite(d) & (d > 0)
    assert np.max(np.abs(out[ok] - d[ok])) == 0.0
    mm = (np.nan_to_num(d) * 1000).astype('<u2')
    mm[1, 1] = 0
    out16 = depth_to_numpy('16UC1', 4, 5, 10, mm.tobytes())
    assert np.isnan(out16[1, 1]) and abs(out16[2, 2] - mm[2, 2] / 1000.0) < 1e-6
    with pytest.raises(ImageFormatError):
        depth_to_numpy('32FC1', 4, 5, 20, data[:-4])
    with pytest.raises(ImageFormatError):
        depth_to_numpy('rgb8', 4, 5, 15, bytes(60))


def test_colour_decoding_with_padding():
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    padded = np.zeros((2, 12), np.uint8)
    padded[:, :9] = rgb.reshape(2, 9)
    assert np.array_equal(color_to_numpy('rgb8', 2, 3, 12, padded.tobytes()), rgb)
    bgr = rgb[:, :, ::-1].copy()
    assert np.array_equal(color_to_numpy('bgr8', 2, 3, 9, bgr.tobytes()), rgb)
