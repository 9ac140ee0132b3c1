"""Throw outcome: phases of a throw, flip angle, and success (DESIGN.md, "Success").

Phases: held -> releasing (open commanded, bottle still touches the robot) ->
flight (no contact with anything) -> impact (first contact with anything) ->
settled (speeds below the scenario's thresholds for SETTLE_HOLD_S).

Flip angle: the rotation about the flip axis a between the release command and
the first impact, integral of w_WB . a dt. Because a is constant over the
flight, it is a . (integral of w_WB dt), so the axis may be chosen after the
release. a = horizontal unit axis perpendicular to the COM velocity at
release (z_W x v_h / |.|), sign then chosen so that the flip angle is >= 0.

Frames: W world (z up); B bottle frame (origin at the base-disc centre). SI
units (m, rad, s). Pure functions plus one small state machine; no PyBullet,
no ROS. The data it produces (BottleState, ThrowOutcomeData) are contracts
in bottleflip_core.throw_outcome, imported here for the sim's callers.
"""
from __future__ import annotations

import math

import numpy as np

from bottleflip_core.throw_outcome import BottleState, ThrowOutcomeData

# The bottle must stay below the settle thresholds this long to count as at rest (s).
SETTLE_HOLD_S = 0.1
# Below this horizontal release speed (m/s) the flip axis comes from w_WB instead.
MIN_HORIZONTAL_SPEED_M_S = 1e-3

FAILURE_REASONS = ('no_release', 'dropped_before_release', 'hit_robot', 'missed_platform',
                   'fell_over', 'wrong_flip_count', 'not_settled')


# ---- pure functions -----------------------------------------------------------
def flip_axis(v_WBcm: np.ndarray, w_WB: np.ndarray | None = None) -> np.ndarray:
    """Unit horizontal flip axis (world) for a release with COM velocity v_WBcm
    (m/s): z_W x v_h normalised, so that a forward flip (top of the bottle
    towards the throw direction) is positive. For an (almost) vertical
    release, the horizontal part of w_WB (rad/s) is used; else x_W."""
    v = np.asarray(v_WBcm, float)
    v_h = np.array([v[0], v[1], 0.0])
    if np.linalg.norm(v_h) >= MIN_HORIZONTAL_SPEED_M_S:
        a = np.cross([0.0, 0.0, 1.0], v_h)
        return a / np.linalg.norm(a)
    if w_WB is not None:
        w_h = np.array([w_WB[0], w_WB[1], 0.0])
        if np.linalg.norm(w_h) > 1e-9:
            return w_h / np.linalg.norm(w_h)
    return np.array([1.0, 0.0, 0.0])


def signed_flip(integral_w_W: np.ndarray, axis_W: np.ndarray) -> tuple[float, np.ndarray]:
    """(flip angle rad >= 0, axis with the sign that makes it so) from the
    time integral of the angular velocity (rad, world) and a unit axis."""
    axis = np.asarray(axis_W, float)
    angle = float(np.dot(integral_w_W, axis))
    if angle < 0:
        return -angle, -axis
    return angle, axis


def signed_impact_angle(X_WB: np.ndarray, axis_W: np.ndarray) -> float:
    """Tilt (rad) of the bottle axis z_B from the vertical z_W, signed about the
    flip axis (+ = rotated past upright in the flip's sense)."""
    z_B = np.asarray(X_WB, float)[:3, 2]
    z_W = np.array([0.0, 0.0, 1.0])
    return float(math.atan2(float(np.dot(np.cross(z_W, z_B), axis_W)), float(np.dot(z_W, z_B))))


def tilt_angle(X_WB: np.ndarray) -> float:
    """Angle (rad) between the bottle axis z_B and the world vertical z_W."""
    return float(math.acos(float(np.clip(X_WB[2, 2], -1.0, 1.0))))


def landing_error(p_WBo: np.ndarray, top_center_W: np.ndarray) -> float:
    """Horizontal distance (m) of the bottle-frame origin from the platform top centre."""
    d = np.asarray(p_WBo, float)[:2] - np.asarray(top_center_W, float)[:2]
    return float(np.hypot(d[0], d[1]))


def footprint_inside(p_WBo: np.ndarray, radius_m: float, top_center_W: np.ndarray,
                     top_size_xy: np.ndarray) -> bool:
    """True when the disc of `radius_m` around the bottle-frame origin
    (horizontal projection, m) lies entirely inside the axis-aligned platform
    top of size top_size_xy (m) centred at top_center_W."""
    d = np.abs(np.asarray(p_WBo, float)[:2] - np.asarray(top_center_W, float)[:2])
    half = np.asarray(top_size_xy, float)[:2] / 2.0
    return bool(np.all(d + radius_m <= half + 1e-9))


def flip_count_ok(flip_angle_rad: float, flips: int, tolerance_rad: float) -> bool:
    """True when the flip angle is within tolerance of `flips` full turns."""
    return abs(flip_angle_rad - 2.0 * math.pi * flips) <= tolerance_rad


def is_at_rest(v_WBcm: np.ndarray, w_WB: np.ndarray, speed_m_s: float, omega_rad_s: float,
               z_B: np.ndarray | None = None) -> bool:
    """True when COM speed (m/s) and angular speed (rad/s) are below the thresholds.
    With the bottle axis z_B (world) given, a spin about that axis is ignored:
    it does not change the bottle's posture (a standing bottle may keep turning
    slowly on its base)."""
    w = np.asarray(w_WB, float)
    if z_B is not None:
        z = np.asarray(z_B, float) / np.linalg.norm(z_B)
        w = w - np.dot(w, z) * z
    return bool(np.linalg.norm(v_WBcm) < speed_m_s and np.linalg.norm(w) < omega_rad_s)


def classify(*, released: bool, dropped: bool, hit_robot: bool, settled: bool,
             on_target_platform: bool, footprint_ok: bool, upright: bool,
             flip_ok: bool, on_floor: bool = False) -> tuple[bool, str]:
    """(success, failure_reason) from the measured facts, first failure in
    the order of FAILURE_REASONS. A bottle still moving (e.g. rolling) on the
    floor at the timeout has missed the platform rather than not settled."""
    if not released:
        return False, 'no_release'
    if dropped:
        return False, 'dropped_before_release'
    if hit_robot:
        return False, 'hit_robot'
    if not settled:
        return False, 'missed_platform' if on_floor else 'not_settled'
    if not on_target_platform or (upright and not footprint_ok):
        return False, 'missed_platform'
    if not upright:
        return False, 'fell_over'
    if not flip_ok:
        return False, 'wrong_flip_count'
    return True, ''


# ---- state machine ------------------------------------------------------------
class ThrowMonitor:
    """Follows one throw step by step and produces a ThrowOutcomeData.

    Feed it `release(state)` at the release command, then `update(...)` after
    every physics step; `done` turns True once the bottle is settled or a
    timeout is reached; `outcome()` then gives the result."""

    def __init__(self, scenario, target_center_W: np.ndarray, target_size_xyz: np.ndarray,
                 flips: int = 1):
        s = scenario.sim
        self.settle_speed = float(s.settle_speed_m_s)
        self.settle_omega = float(s.settle_omega_rad_s)
        self.max_flight_s = float(s.max_flight_time_s)
        self.max_settle_s = float(s.max_settle_time_s)
        self.upright_tol = math.radians(float(scenario.success.upright_tolerance_deg))
        self.flip_tol = math.radians(float(scenario.success.flip_tolerance_deg))
        self.radius = float(scenario.bottle.body_radius_m)
        self.target_center = np.asarray(target_center_W, float)
        self.target_size = np.asarray(target_size_xyz, float)
        self.flips = int(flips)
        self.phase = 'held'
        self.released = False
        self.dropped = False
        self.hit_robot = False
        self.release_state: BottleState | None = None
        self.separation_state: BottleState | None = None
        self.t_release = float('nan')
        self.t_flight = float('nan')
        self.t_impact = float('nan')
        self.t_rest_start = float('nan')
        self.t_settled = float('nan')
        self.first_impact_with = ''
        self.int_w = np.zeros(3)
        self._w_prev = None
        self._prev_state: BottleState | None = None
        self.impact_state: BottleState | None = None
        self.done = False
        self.timed_out = False
        self.final: BottleState | None = None
        self.on_target_platform = False
        self.on_floor = False

    def release(self, state: BottleState) -> None:
        """The release (open) command was issued with the bottle in `state`."""
        self.released = True
        self.release_state = state
        self.t_release = state.t
        self._w_prev = np.asarray(state.w_WB, float)
        self.phase = 'releasing'

    def mark_dropped(self) -> None:
        """The bottle left the fingers before the release command."""
        self.dropped = True

    def update(self, state: BottleState, dt: float, touching: set) -> None:
        """After one physics step of `dt` s: bottle state and the set of what the
        bottle touches ({'robot', 'target', 'start', 'floor', ...})."""
        if self.done or not self.released:
            return
        prev, self._prev_state = self._prev_state, state
        t = state.t
        if self.phase in ('releasing', 'flight'):
            # Trapezoidal integral of w_WB from the release command to first impact.
            self.int_w += 0.5 * (self._w_prev + state.w_WB) * dt
            self._w_prev = np.asarray(state.w_WB, float)
        if self.phase == 'releasing':
            if 'robot' not in touching:
                self.phase = 'flight'
                self.t_flight = t
                self.separation_state = state
                if touching:  # left the fingers straight into something else
                    self._impact(t, touching, prev or state)
            elif t - self.t_release > self.max_flight_s:
                self.released = False  # never let go: counts as no release
                self._finish(state, timed_out=True)
            return
        if self.phase == 'flight':
            if touching:
                self._impact(t, touching, prev or state)
            elif t - self.t_flight > self.max_flight_s:
                self._finish(state, timed_out=True)
            return
        if self.phase == 'impact':
            if 'robot' in touching and self.first_impact_with != 'robot':
                self.hit_robot = True
            if is_at_rest(state.v_WBcm, state.w_WB, self.settle_speed, self.settle_omega, state.X_WB[:3, 2]):
                if math.isnan(self.t_rest_start):
                    self.t_rest_start = t
                if t - self.t_rest_start >= SETTLE_HOLD_S:
                    self.t_settled = self.t_rest_start
                    self.on_target_platform = ('target' in touching and 'floor' not in touching)
                    self._finish(state, timed_out=False)
            else:
                self.t_rest_start = float('nan')
            if not self.done and t - self.t_impact > self.max_settle_s:
                self.on_target_platform = 'target' in touching and 'floor' not in touching
                self.on_floor = 'floor' in touching
                self._finish(state, timed_out=True)

    def _impact(self, t: float, touching: set, before: BottleState) -> None:
        self.phase = 'impact'
        self.t_impact = t
        self.impact_state = before
        order = ('robot', 'target', 'start', 'floor')
        self.first_impact_with = next((k for k in order if k in touching), sorted(touching)[0])
        if self.first_impact_with == 'robot':
            self.hit_robot = True

    def _finish(self, state: BottleState, timed_out: bool) -> None:
        self.final = state
        self.timed_out = timed_out
        self.done = True

    def outcome(self) -> ThrowOutcomeData:
        """The throw's outcome (call when `done`, or to judge an aborted throw)."""
        out = ThrowOutcomeData()
        out.release = self.separation_state or self.release_state
        if self.final is not None:
            out.final_X_WB = np.asarray(self.final.X_WB, float)
        ref = self.separation_state or self.release_state
        if ref is not None:
            axis = flip_axis(ref.v_WBcm, ref.w_WB)
            out.flip_angle, out.flip_axis_W = signed_flip(self.int_w, axis)
            if self.impact_state is not None:
                out.impact_state = self.impact_state
                out.impact_angle = signed_impact_angle(self.impact_state.X_WB, out.flip_axis_W)
        if not math.isnan(self.t_impact) and not math.isnan(self.t_flight):
            out.flight_time = self.t_impact - self.t_flight
        out.first_impact_with = self.first_impact_with
        out.tilt = tilt_angle(out.final_X_WB)
        out.landing_error = landing_error(out.final_X_WB[:3, 3], self.target_center)
        settled = self.done and not self.timed_out
        if settled:
            out.settle_time = self.t_settled - self.t_impact
        out.upright = settled and out.tilt <= self.upright_tol
        footprint_ok = footprint_inside(out.final_X_WB[:3, 3], self.radius, self.target_center,
                                        self.target_size[:2])
        out.on_target = settled and self.on_target_platform and footprint_ok
        flip_ok = flip_count_ok(out.flip_angle, self.flips, self.flip_tol)
        out.success, out.failure_reason = classify(
            released=self.released, dropped=self.dropped, hit_robot=self.hit_robot,
            settled=settled, on_target_platform=self.on_target_platform,
            footprint_ok=footprint_ok, upright=out.upright, flip_ok=flip_ok, on_floor=self.on_floor)
        return out
