"""Raw image buffers <-> numpy (no ROS)."""
import numpy as np
import pytest

from bottleflip_core.image_codec import (ImageFormatError, color_to_bytes, color_to_numpy, depth_to_bytes,
                                         depth_to_numpy)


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
    big = depth_to_numpy('32FC1', 4, 5, 20, d.astype('>f4').tobytes(), is_bigendian=True)
    assert np.max(np.abs(big[ok] - d[ok])) == 0.0
    with pytest.raises(ImageFormatError):
        depth_to_numpy('32FC1', 4, 5, 20, data[:-4])
    with pytest.raises(ImageFormatError):
        depth_to_numpy('rgb8', 4, 5, 15, bytes(60))


def test_colour_decoding_with_padding_and_round_trip():
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    padded = np.zeros((2, 12), np.uint8)
    padded[:, :9] = rgb.reshape(2, 9)
    assert np.array_equal(color_to_numpy('rgb8', 2, 3, 12, padded.tobytes()), rgb)
    bgr = rgb[:, :, ::-1].copy()
    assert np.array_equal(color_to_numpy('bgr8', 2, 3, 9, bgr.tobytes()), rgb)
    assert np.array_equal(color_to_numpy(*color_to_bytes(rgb)), rgb)
    with pytest.raises(ImageFormatError):
        color_to_bytes(np.zeros((2, 3), np.uint8))
    with pytest.raises(ImageFormatError):
        color_to_numpy('mono8', 2, 3, 3, bytes(6))
