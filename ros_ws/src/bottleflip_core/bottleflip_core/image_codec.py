"""Raw image buffers (the fields of a sensor_msgs/Image) <-> numpy, no ROS import.

Depth: 32FC1 (m) or 16UC1 (mm, 0 = invalid) -> float32 HxW metres, NaN
invalid. Colour: rgb8 / bgr8 / rgba8 / bgra8 -> uint8 HxWx3 RGB.
Errors raise ImageFormatError with a message naming the bad field.
`msg_conversions` wraps these for sensor_msgs/Image; they are separate so the
buffer layout can be tested without ROS.
"""
from __future__ import annotations

import numpy as np


class ImageFormatError(ValueError):
    """The buffer does not match its declared encoding/size."""


def _rows(data, height: int, step: int) -> np.ndarray:
    buf = np.frombuffer(bytes(data) if not isinstance(data, (bytes, bytearray, memoryview)) else data,
                        np.uint8)
    if height <= 0 or step <= 0:
        raise ImageFormatError(f'image: empty ({height} rows, step {step})')
    if buf.size < height * step:
        raise ImageFormatError(f'image: data has {buf.size} bytes, needs height*step = {height * step}')
    return buf[:height * step].reshape(height, step)


def depth_to_numpy(encoding: str, height: int, width: int, step: int, data,
                   is_bigendian: bool = False) -> np.ndarray:
    """Depth image in metres (float32 HxW, NaN where invalid)."""
    rows = _rows(data, height, step)
    if encoding == '32FC1':
        bpp, dt = 4, np.dtype('>f4' if is_bigendian else '<f4')
    elif encoding in ('16UC1', 'mono16'):
        bpp, dt = 2, np.dtype('>u2' if is_bigendian else '<u2')
    else:
        raise ImageFormatError(f"depth image: encoding '{encoding}' not supported (32FC1, 16UC1)")
    if step < width * bpp:
        raise ImageFormatError(f'depth image: step {step} < width*{bpp} = {width * bpp}')
    img = rows[:, :width * bpp].copy().view(dt).reshape(height, width)
    if encoding == '32FC1':
        out = img.astype(np.float32)
        out[~np.isfinite(out) | (out <= 0)] = np.nan
    else:
        out = img.astype(np.float32) / 1000.0
        out[img == 0] = np.nan
    return out


def color_to_numpy(encoding: str, height: int, width: int, step: int, data) -> np.ndarray:
    """Colour image as uint8 HxWx3 RGB."""
    ch = {'rgb8': 3, 'bgr8': 3, 'rgba8': 4, 'bgra8': 4}.get(encoding)
    if ch is None:
        raise ImageFormatError(f"colour image: encoding '{encoding}' not supported")
    rows = _rows(data, height, step)
    if step < width * ch:
        raise ImageFormatError(f'colour image: step {step} < width*{ch} = {width * ch}')
    img = rows[:, :width * ch].reshape(height, width, ch)[:, :, :3]
    return img[:, :, ::-1].copy() if encoding.startswith('bgr') else img.copy()


def depth_to_bytes(depth: np.ndarray) -> tuple[str, int, int, int, bytes]:
    """(encoding, height, width, step, data) of a float32 metre depth image as
    32FC1 little-endian (for publishers and tests)."""
    d = np.ascontiguousarray(depth, dtype='<f4')
    return '32FC1', d.shape[0], d.shape[1], 4 * d.shape[1], d.tobytes()


def color_to_bytes(rgb: np.ndarray) -> tuple[str, int, int, int, bytes]:
    """(encoding, height, width, step, data) of a uint8 HxWx3 RGB image as rgb8."""
    c = np.ascontiguousarray(rgb, dtype=np.uint8)
    if c.ndim != 3 or c.shape[2] != 3:
        raise ImageFormatError(f'colour image: shape {c.shape} is not HxWx3')
    return 'rgb8', c.shape[0], c.shape[1], 3 * c.shape[1], c.tobytes()
