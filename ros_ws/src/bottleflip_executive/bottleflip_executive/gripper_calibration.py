"""The gripper's open response, measured before the throw (no ROS import).

The release lead (the open command goes out this long before the planned
release instant) is the time from the open command until the pads let the
cap go. The scenario states it for the nominal gripper
(gripper.release_latency_s, 5 ms, measured in the simulator); a real
gripper's dead time and finger speed differ from the datasheet's, and a late
release turns the bottle on: in randomised worlds whose latency was 6-8 ms
instead of 5, 40 of 68 executed throws landed against 76 of 88 below 6 ms
(bench/results/randomized/all_rigid_seed43_2khz).

What the robot can measure without throwing: at the start of the grasp
approach, far above the bottle, the gripper is commanded to close part way
and to open again (calibration_events); its finger encoders, read every
control tick, give each command's dead time (the command until the fingers
move) and the opening speed (estimate_open_response: a line through the ramp
between 20 and 80 % of its travel, extrapolated back to where the fingers
were). The release lead is then

    lead = dead time + nominal latency x nominal speed / measured speed

(release_lead): the pads let go after the fingers have travelled the same
distance as on the nominal gripper (the cap's squeeze), at the measured
speed. A gripper whose response cannot be measured (a ramp too short, no
motion) keeps the nominal lead, and the calibration says why.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bottleflip_core.trajectory import GripperEvent

# The part-way width the calibration closes to, below the grasp's opening (m, pad to pad),
# and the time the fingers get to come to rest after each command beyond their travel at the
# nominal speed (s): 20 mm at 0.42 m/s takes 48 ms.
CALIBRATION_STROKE_M = 0.02
CALIBRATION_SETTLE_S = 0.04
# A measured dead time or speed outside these is no gripper response (refused: nominal lead kept).
MAX_DEAD_TIME_S = 0.05
SPEED_RANGE = (0.2, 5.0)      # x the nominal speed


@dataclass(frozen=True)
class OpenResponse:
    """One open command's measured response: dead time (s), finger opening
    speed (m/s, both fingers together), or ok False with the reason."""

    ok: bool
    message: str
    dead_time_s: float = float('nan')
    speed_m_s: float = float('nan')


@dataclass(frozen=True)
class GripperCalibration:
    """The release lead (s) from the measured responses, and what it rests on."""

    ok: bool
    message: str
    release_lead_s: float
    dead_time_s: float = float('nan')
    speed_m_s: float = float('nan')
    responses: tuple = ()

    def to_dict(self) -> dict:
        return {'ok': self.ok, 'message': self.message, 'release_lead_s': self.release_lead_s,
                'dead_time_s': self.dead_time_s, 'speed_m_s': self.speed_m_s,
                'responses': [dict(ok=r.ok, message=r.message, dead_time_s=r.dead_time_s, speed_m_s=r.speed_m_s)
                              for r in self.responses]}


def calibration_events(events: list, width_now_m: float, nominal_speed_m_s: float,
                       stroke_m: float = CALIBRATION_STROKE_M) -> tuple[list, list, float]:
    """The grasp's gripper events with the calibration in front: its first event,
    an open to width w at t = 0, becomes open to w - stroke_m at 0 and open to w
    once the fingers are at rest again (both open commands: an open's dead time
    is what the release has); width_now_m: the fingers' opening now (m).
    Returns (events, indices of the two calibration events, the time the second
    one's fingers are at rest, s). ValueError when the grasp does not start
    that way or closes before the calibration is over."""
    if not events or events[0].command != 'open' or events[0].time_from_start_s > 1e-9:
        raise ValueError('the grasp does not start with an open command at t = 0')
    first = events[0]
    if first.width_m <= stroke_m + 0.01:
        raise ValueError(f'the grasp opens to {first.width_m * 1e3:.0f} mm: too little room for a '
                         f'{stroke_m * 1e3:.0f} mm calibration stroke')
    w1 = first.width_m - stroke_m
    # on a whole millisecond: the controller's tick, where a command takes effect
    t1 = math.ceil((abs(float(width_now_m) - w1) / nominal_speed_m_s + CALIBRATION_SETTLE_S) * 1e3) / 1e3
    t2 = t1 + stroke_m / nominal_speed_m_s + CALIBRATION_SETTLE_S
    rest = list(events[1:])
    if rest and rest[0].time_from_start_s < t2:
        raise ValueError(f'the grasp closes {rest[0].time_from_start_s:.2f} s after its start: no time '
                         f'for the calibration ({t2:.2f} s)')
    cal = [GripperEvent(0.0, 'open', w1, first.force_n), GripperEvent(t1, 'open', first.width_m, first.force_n)]
    return cal + rest, [0, 1], t2


def estimate_open_response(t: np.ndarray, width: np.ndarray, t_command: float, t_end: float,
                           width_at_command: float | None = None) -> OpenResponse:
    """The response to one open command at t_command (s) from the finger
    width samples (t s, width m pad to pad, at the control rate) up to t_end:
    dead time and speed from a line through the ramp's 20-80 % part, back to
    the width the fingers had at the command (width_at_command, default the
    last sample up to t_command)."""
    t, width = np.asarray(t, float), np.asarray(width, float)
    sel = (t > t_command + 1e-9) & (t <= t_end + 1e-9)
    ts, ws = t[sel], width[sel]
    if len(ts) < 5:
        return OpenResponse(False, f'{len(ts)} finger samples between the command and the next')
    before = width[t <= t_command + 1e-9]
    if width_at_command is not None:
        w0 = float(width_at_command)
    elif len(before):
        w0 = float(before[-1])
    else:
        return OpenResponse(False, 'no finger sample at the command')
    w1 = float(ws[-1])
    travel = w1 - w0
    if abs(travel) < 1e-3:
        return OpenResponse(False, f'the fingers moved {abs(travel) * 1e3:.2f} mm: no response to measure')
    frac = (ws - w0) / travel
    ramp = (frac >= 0.2) & (frac <= 0.8)
    if ramp.sum() < 3:
        return OpenResponse(False, f'{int(ramp.sum())} samples on the ramp: too fast to measure at this rate')
    slope, icpt = np.polyfit(ts[ramp], ws[ramp], 1)
    if slope == 0 or np.sign(slope) != np.sign(travel):
        return OpenResponse(False, 'the fingers did not move towards the commanded width')
    t_start = (w0 - icpt) / slope
    return OpenResponse(True, 'measured', dead_time_s=float(t_start - t_command), speed_m_s=float(abs(slope)))


def release_lead(responses: list, nominal_latency_s: float, nominal_speed_m_s: float) -> GripperCalibration:
    """The release lead from the measured open responses (their mean dead
    time and speed; module docstring); the nominal latency with the reason when
    none is usable."""
    good = [r for r in responses if r.ok]
    bad = [r.message for r in responses if not r.ok]
    if not good:
        return GripperCalibration(False, 'gripper response not measured (' + '; '.join(bad) + '): nominal release '
                                  f'lead {nominal_latency_s * 1e3:.1f} ms kept', nominal_latency_s,
                                  responses=tuple(responses))
    dead = float(np.mean([r.dead_time_s for r in good]))
    speed = float(np.mean([r.speed_m_s for r in good]))
    lo, hi = SPEED_RANGE
    if not (-MAX_DEAD_TIME_S < dead < MAX_DEAD_TIME_S) or not (lo * nominal_speed_m_s < speed < hi * nominal_speed_m_s):
        return GripperCalibration(False, f'gripper response implausible (dead time {dead * 1e3:.1f} ms, speed '
                                  f'{speed:.2f} m/s): nominal release lead {nominal_latency_s * 1e3:.1f} ms kept',
                                  nominal_latency_s, dead, speed, tuple(responses))
    lead = max(dead, 0.0) + nominal_latency_s * nominal_speed_m_s / speed
    return GripperCalibration(True, f'gripper dead time {dead * 1e3:.1f} ms, opening speed {speed:.3f} m/s: '
                              f'release lead {lead * 1e3:.1f} ms (nominal {nominal_latency_s * 1e3:.1f} ms)',
                              float(lead), dead, speed, tuple(responses))


def not_measured(reason: str, nominal_latency_s: float, nominal_speed_m_s: float) -> GripperCalibration:
    """The calibration of a grasp that could not carry it (calibration_events'
    ValueError): the nominal lead, with the reason."""
    return release_lead([OpenResponse(False, reason)], nominal_latency_s, nominal_speed_m_s)


def stroke_for_rate(rate_hz: float, nominal_speed_m_s: float, samples: int = 6) -> float:
    """The calibration stroke (m) whose 20-80 % ramp holds `samples` finger
    readings at rate_hz, at least CALIBRATION_STROKE_M: the in-process
    encoders are read at the 1 kHz control rate, the ROS executive has the
    /joint_states finger positions (100 Hz: 42 mm)."""
    need = samples * float(nominal_speed_m_s) / (0.6 * float(rate_hz))
    return max(CALIBRATION_STROKE_M, math.ceil(need * 1e3) / 1e3)


def calibration_from_samples(t, width, events: list, cal: list, t_end: float, nominal_latency_s: float,
                             nominal_speed_m_s: float, width_at_start: float | None = None) -> GripperCalibration:
    """The calibration from the finger widths (t s on the grasp's time axis,
    width m pad to pad) read while the grasp ran `events` (calibration_events'
    output: its calibration events at indices cal, the fingers at rest by
    t_end); width_at_start: the opening at t = 0 (None: the last sample up to
    it)."""
    t, width = np.asarray(t, float), np.asarray(width, float)
    t_ev = [events[i].time_from_start_s for i in cal]
    ends = t_ev[1:] + [t_end]
    responses = [estimate_open_response(t, width, a, b, width_at_start if i == 0 else None)
                 for i, (a, b) in enumerate(zip(t_ev, ends))]
    return release_lead(responses, nominal_latency_s, nominal_speed_m_s)
