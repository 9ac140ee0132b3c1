"""The release state: what the bottle must be doing when the gripper lets go.

Plain data shared by the release planner, the swing planner, the simulator's
validation and the ROS adapters. No ROS import.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class ReleaseState:
    """Bottle state at release, world frame W (robot base, z up), SI units.

    X_WB: 4x4 pose of the bottle frame B (origin at the base-disc centre, z_B
    towards the cap). w_WB: angular velocity (rad/s, world). v_WBcm: velocity of
    the centre of mass (m/s, world). p_WBcm: COM position (m)."""

    X_WB: np.ndarray
    w_WB: np.ndarray
    v_WBcm: np.ndarray
    p_WBcm: np.ndarray
    flight_time: float
    flips: int = 1
    impact_angle: float = 0.0           # rad, + = over-rotated, leading edge first
    landing_point: np.ndarray = field(default_factory=lambda: np.zeros(3))
    impact_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    release_time_tolerance: float = 0.0  # s
    velocity_tolerance: float = 0.0      # m/s
    meta: dict = field(default_factory=dict)

    def impact_spin(self) -> float | None:
        """The planned spin about the flip axis at first contact (rad/s, >= 0)
        when the plan predicts one other than the release's: a bottle whose
        water slides (the water running to the shoulder in flight slows the
        spin, bottleflip_planner/release/water_flight.py; meta['water']), or
        one received in a message (meta['impact_spin_rad_s']). None for a
        rigid bottle: its spin stays the release's."""
        v = self.meta.get('impact_spin_rad_s')
        if v is None:
            v = (self.meta.get('water') or {}).get('omega_impact_rad_s')
        return None if v is None else float(v)

    def v_WBo(self) -> np.ndarray:
        """Velocity of the bottle-frame origin (m/s, world)."""
        return self.v_WBcm + np.cross(self.w_WB, self.X_WB[:3, 3] - self.p_WBcm)
