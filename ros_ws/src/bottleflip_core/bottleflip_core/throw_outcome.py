"""What a throw did, as measured: the bottle's state at one instant and the
outcome of one throw (ThrowOutcome.msg, DESIGN.md "Success").

Plain data: the simulator produces it (bottleflip_sim.outcome judges a throw
step by step), the executive records it, msg_conversions carries it in
ThrowOutcome and ReleaseState messages. Frames: W world (robot base, z up);
B bottle frame (origin at the base-disc centre, z_B towards the cap). SI
units (m, rad, s). No ROS import.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class BottleState:
    """Bottle state at one instant, world frame: X_WB (4x4, m), w_WB (rad/s),
    v_WBcm (COM velocity, m/s), p_WBcm (COM position, m), t (sim time, s)."""

    X_WB: np.ndarray
    w_WB: np.ndarray
    v_WBcm: np.ndarray
    p_WBcm: np.ndarray
    t: float = 0.0


@dataclass
class ThrowOutcomeData:
    """Result of one throw (see ThrowOutcome.msg). Angles rad, lengths m, times s."""

    success: bool = False
    upright: bool = False
    on_target: bool = False
    flip_angle: float = 0.0
    landing_error: float = float('nan')
    tilt: float = float('nan')
    settle_time: float = float('nan')
    failure_reason: str = ''
    final_X_WB: np.ndarray = field(default_factory=lambda: np.eye(4))
    flight_time: float = float('nan')
    release: BottleState | None = None
    flip_axis_W: np.ndarray = field(default_factory=lambda: np.zeros(3))
    first_impact_with: str = ''
    slip_translation: float = float('nan')
    slip_rotation: float = float('nan')
    # Last free-flight state before the first impact, and the bottle axis'
    # signed tilt past upright about the flip axis then (rad, + = over-rotated,
    # leading edge first; the convention of ReleaseState.impact_angle).
    impact_state: BottleState | None = None
    impact_angle: float = float('nan')

    def summary(self) -> str:
        """One line for logs."""
        verdict = 'SUCCESS' if self.success else f'FAIL({self.failure_reason})'
        return (f'{verdict} flip={math.degrees(self.flip_angle):.1f}deg '
                f'tilt={math.degrees(self.tilt):.1f}deg landing_error={self.landing_error:.3f}m '
                f'on_target={self.on_target} upright={self.upright} '
                f'flight={self.flight_time:.3f}s settle={self.settle_time:.3f}s '
                f'impact={self.first_impact_with or "-"}')
