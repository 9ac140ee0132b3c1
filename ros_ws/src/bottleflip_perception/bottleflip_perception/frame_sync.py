"""Time matching of images and joint states by header stamps (no ROS import).

message_filters is not available from the wheels, so the node keeps a short
history of arm joint states and looks up the configuration at an image's
stamp: linear interpolation between the two states around it, or the nearest
one when it is within `max_age_s`; otherwise the lookup fails with a reason.
`FrameScheduler` decides which depth frames are processed and when: at most
process_rate_hz by stamps, and a frame whose joint state is still on its way
waits for it (at most joint_wait_s of wall time).
Stamps are seconds (float) on the clock the stamps come from (sim time with
use_sim_time); `now` arguments are wall-clock seconds (monotonic).
"""
from __future__ import annotations

import math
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


class FrameScheduler:
    """Which depth frames to process, and when.

    A frame is any object (the node passes the image message); every call
    returns the (t, frame) pairs to process now, in order, and counts them as
    processed. Rules: a frame less than 1/process_rate_hz (s, by stamps) after
    the last processed one is dropped (0 Hz = every frame); a stamp before the
    last processed one (a clock reset) starts over; a frame whose joint state
    has not arrived yet (the history does not cover its stamp) is held until
    a covering joint state arrives, the next frame arrives, or joint_wait_s
    (wall s) pass - then it is processed with what there is."""

    def __init__(self, joints: JointStateHistory, process_rate_hz: float, joint_wait_s: float):
        self.joints = joints
        rate = float(process_rate_hz)
        self.min_period_s = 1.0 / rate if rate > 0 else 0.0
        self.joint_wait_s = float(joint_wait_s)
        self.last_processed_t = -math.inf
        self.pending = None            # (t, frame) awaiting its joint state
        self.pending_since = 0.0       # wall time (s) it started waiting

    def on_depth(self, t: float, frame, now: float) -> list:
        """A depth frame stamped t (s) arrived at wall time now (s)."""
        if t < self.last_processed_t:       # clock reset (sim reset): start over
            self.last_processed_t = -math.inf
        if t - self.last_processed_t < self.min_period_s - 1e-9:
            return []
        out = []
        if self.pending is not None:
            # The previous frame never got a joint state after it: use what there is.
            out.append(self._take_pending())
        if self.joints.covers(t):
            out.append(self._take(t, frame))
        else:
            # The joint state for this stamp may still be on its way.
            self.pending = (t, frame)
            self.pending_since = now
        return out

    def on_joint_state(self) -> list:
        """A joint state was added to the history: release a waiting frame it covers."""
        if self.pending is not None and self.joints.covers(self.pending[0]):
            return [self._take_pending()]
        return []

    def on_timer(self, now: float) -> list:
        """Wall time now (s): release a frame that waited joint_wait_s or longer
        (its lookup then uses the nearest state or reports stale)."""
        if self.pending is not None and now - self.pending_since >= self.joint_wait_s:
            return [self._take_pending()]
        return []

    def _take_pending(self):
        t, frame = self.pending
        self.pending = None
        return self._take(t, frame)

    def _take(self, t: float, frame):
        self.last_processed_t = t
        return t, frame
