"""Joint-state time matching and the choice of depth frames to process (no ROS)."""
import numpy as np

from bottleflip_perception.frame_sync import FrameScheduler, JointStateHistory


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


def _scheduler(rate_hz=5.0, wait_s=0.1, joints_until=None):
    h = JointStateHistory()
    if joints_until is not None:
        h.add(joints_until, np.zeros(7))
    return h, FrameScheduler(h, rate_hz, wait_s)


def test_rate_limit_by_stamps_and_clock_reset():
    _, s = _scheduler(rate_hz=5.0, joints_until=100.0)
    assert s.on_depth(1.0, 'a', now=0.0) == [(1.0, 'a')]
    assert s.on_depth(1.1, 'b', now=0.0) == []             # 100 ms < 200 ms period
    assert s.on_depth(1.2, 'c', now=0.0) == [(1.2, 'c')]   # exactly one period later
    assert s.on_depth(0.3, 'd', now=0.0) == [(0.3, 'd')]   # stamp went back: start over
    assert s.last_processed_t == 0.3
    _, every = _scheduler(rate_hz=0.0, joints_until=100.0)
    assert [f for _, f in every.on_depth(1.0, 'a', 0.0) + every.on_depth(1.0, 'b', 0.0)] == ['a', 'b']


def test_frame_waits_for_its_joint_state():
    h, s = _scheduler(rate_hz=0.0, wait_s=0.1, joints_until=0.9)
    assert s.on_depth(1.0, 'a', now=10.0) == []            # joint state at 1.0 not here yet
    assert s.on_joint_state() == []                        # nothing new in the history
    h.add(1.0, np.zeros(7))
    assert s.on_joint_state() == [(1.0, 'a')] and s.pending is None
    # no joint state comes: released after joint_wait_s of wall time
    assert s.on_depth(2.0, 'b', now=20.0) == []
    assert s.on_timer(20.05) == []
    assert s.on_timer(20.1) == [(2.0, 'b')]
    # the next frame arrives first: the waiting one goes, then the new one waits
    assert s.on_depth(3.0, 'c', now=30.0) == []
    assert s.on_depth(3.5, 'd', now=30.01) == [(3.0, 'c')]
    assert s.pending == (3.5, 'd') and s.pending_since == 30.01
    h.add(4.0, np.zeros(7))
    assert s.on_depth(3.9, 'e', now=30.02) == [(3.5, 'd'), (3.9, 'e')]
    assert s.last_processed_t == 3.9
