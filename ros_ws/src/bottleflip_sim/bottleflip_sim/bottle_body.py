"""Alias of `bottleflip_sim.bodies` (docs/ARCHITECTURE.md names this module)."""
from bottleflip_sim.bodies import (bottle_com, bottle_geometry, bottle_pose,  # noqa: F401
                                   bottle_velocity, create_bottle, create_floor,
                                   create_platform, quat_from_R, set_bottle_state)
