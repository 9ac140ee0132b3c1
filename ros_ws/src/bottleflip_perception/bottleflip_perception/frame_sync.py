"""Time matching of images and joint states by header stamps (no ROS import).

message_filters is not available from the wheels, so the node keeps a short
history of arm joint states and looks up the configuration at an image's
stamp: linear interpolation between the two states around it, or the nearest
one when it is within `max_age_s`; otherwise the lookup fails with a reason.
Times are seconds (float) on the clock the stamps come from (sim time with
use_sim_time).
"""
from __future__ import annotations

from collections import deque

import numpy as np


class JointStateHistory:
    """Recent (t, q) samples, t in s, q arm joint angles (rad), time-ordered."""

    def __init__(self, horizon_s: float = 2.0, max_samples: int = 1000):
        self.horizon_s = float(horizon_s)
        self._buf: deque = deque(maxlen=max_samples)

    def __len__(self) -> int:
        return len(self._buf)

    @property
    def newest_t(self) -> float | None:
        """Stamp (s) of the newest sample, None when empty."""
        return self._buf[-1][0] if self._buf else None

    def add(self, t: float, q: np.ndarray) -> None:
        """Append a sample; an out-of-order (older) sample resets the history
        (the clock jumped back, e.g. a simulator reset)."""
        t = float(t)
        if self._buf and t < self._buf[-1][0]:
            self._buf.clear()
        self._buf.append((t, np.asarray(q, float).copy()))
        while self._buf and self._buf[-1][0] - self._buf[0][0] > self.horizon_s:
            self._buf.popleft()

    def lookup(self, t: float, max_age_s: float):
        """(q, reason): arm configuration at time t (s). q is None when no
        sample lies within max_age_s (s) of t; reason says why."""
        if not self._buf:
            return None, 'no joint states received'
        ts = np.fromiter((s[0] for s in self._buf), float, len(self._buf))
        k = int(np.searchsorted(ts, t))
        if 0 < k < len(ts):
            t0, q0 = self._buf[k - 1]
            t1, q1 = self._buf[k]
            if t1 - t0 <= 2.0 * max_age_s:
                a = (t - t0) / (t1 - t0) if t1 > t0 else 0.0
                return q0 + a * (q1 - q0), ''
        near = int(np.argmin(np.abs(ts - t)))
        dt = float(ts[near] - t)
        if abs(dt) <= max_age_s:
            return self._buf[near][1].copy(), ''
        return None, (f'stale joint states: nearest is {dt * 1000:+.0f} ms from the image '
                      f'(max {max_age_s * 1000:.0f} ms)')

    def covers(self, t: float) -> bool:
        """True when a sample at or after t has arrived (interpolation possible)."""
        return bool(self._buf) and self._buf[-1][0] >= t
