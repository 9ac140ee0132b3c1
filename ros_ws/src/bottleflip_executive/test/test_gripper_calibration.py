"""The gripper's open response measured from finger encoder samples
(gripper_calibration.py): synthetic ramps with known dead time and speed, the
calibration commands in front of a grasp, the release lead and its refusals;
and in a simulated world whose gripper opens 3 ms late, the measured lead and
the release command that uses it."""
import math

import numpy as np
import pytest

from bottleflip_core.trajectory import GripperEvent
from bottleflip_executive import gripper_calibration as gc

NOMINAL_L, NOMINAL_V = 0.005, 0.42


def ramp(dead_s, speed, w0=0.06, w1=0.08, t_cmd=0.1, rate=1000.0, phase=0.0005, t_end=0.2):
    """Finger widths sampled at `rate` (offset `phase`) for an open at t_cmd."""
    t = np.arange(phase, t_end, 1.0 / rate)
    w = np.clip(w0 + np.sign(w1 - w0) * speed * (t - t_cmd - dead_s), min(w0, w1), max(w0, w1))
    w[t < t_cmd + dead_s] = w0
    return t, w


@pytest.mark.parametrize('dead,speed', [(0.0, 0.42), (0.003, 0.42), (0.0015, 0.3), (0.0, 0.7)])
def test_ramp_gives_its_dead_time_and_speed(dead, speed):
    t, w = ramp(dead, speed)
    r = gc.estimate_open_response(t, w, 0.1, 0.2)
    assert r.ok, r.message
    assert abs(r.dead_time_s - dead) < 5e-5, r
    assert abs(r.speed_m_s - speed) < 1e-3, r


def test_no_motion_and_too_few_samples_are_refused_and_keep_the_nominal_lead():
    t = np.arange(0.0005, 0.2, 0.001)
    still = gc.estimate_open_response(t, np.full_like(t, 0.08), 0.1, 0.2)
    assert not still.ok and 'moved' in still.message
    short = gc.estimate_open_response(t, np.full_like(t, 0.08), 0.1, 0.102)
    assert not short.ok and 'samples' in short.message
    cal = gc.release_lead([still, short], NOMINAL_L, NOMINAL_V)
    assert not cal.ok and cal.release_lead_s == NOMINAL_L and 'nominal release lead 5.0 ms kept' in cal.message


def test_release_lead_adds_the_dead_time_and_scales_the_travel_with_the_speed():
    ok = gc.OpenResponse(True, 'measured', dead_time_s=0.003, speed_m_s=0.42)
    assert gc.release_lead([ok, ok], NOMINAL_L, NOMINAL_V).release_lead_s == pytest.approx(0.008)
    fast = gc.OpenResponse(True, 'measured', dead_time_s=0.0, speed_m_s=0.7)
    assert gc.release_lead([fast], NOMINAL_L, NOMINAL_V).release_lead_s == pytest.approx(0.003)
    absurd = gc.OpenResponse(True, 'measured', dead_time_s=0.2, speed_m_s=0.42)
    cal = gc.release_lead([absurd], NOMINAL_L, NOMINAL_V)
    assert not cal.ok and cal.release_lead_s == NOMINAL_L and 'implausible' in cal.message


def test_calibration_commands_go_in_front_of_the_grasp_on_whole_milliseconds():
    grasp = [GripperEvent(0.0, 'open', 0.08, 80.0), GripperEvent(3.0, 'close', 0.02, 80.0)]
    events, idx, t_end = gc.calibration_events(grasp, 0.11, NOMINAL_V)
    assert idx == [0, 1] and [e.command for e in events] == ['open', 'open', 'close']
    assert events[0].width_m == pytest.approx(0.06) and events[1].width_m == pytest.approx(0.08)
    assert events[0].time_from_start_s == 0.0
    t1 = events[1].time_from_start_s
    assert abs(t1 * 1e3 - round(t1 * 1e3)) < 1e-9 and t1 >= 0.05 / NOMINAL_V   # after the 50 mm travel
    assert t1 < t_end < events[2].time_from_start_s
    with pytest.raises(ValueError, match='no time'):
        gc.calibration_events([grasp[0], GripperEvent(0.2, 'close', 0.02, 80.0)], 0.11, NOMINAL_V)
    with pytest.raises(ValueError, match='open command at t = 0'):
        gc.calibration_events(grasp[1:], 0.11, NOMINAL_V)
    assert math.isfinite(t_end)
