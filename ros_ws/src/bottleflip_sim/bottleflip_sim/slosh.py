"""Water that moves: the lumped axial slosh model of a partly filled bottle.

The physics (mass split, free-flight dynamics) lives in
bottleflip_core/sloshing_water.py, shared with the planner's flip prediction;
this module names it for the simulator.

No ROS import. With `bottle.water.model: slosh` the bottle is two bodies in
one PyBullet multibody: the shell (the base, carrying every collision and
visual shape, so cameras and contacts see the same bottle) and the water, a
point mass on a prismatic joint along z_B with no shape. The joint coordinate
s (m) is the water's displacement from settled low: s = 0 the water column
stands on the base, s = travel_m (body length - column height) it is pressed
against the shoulder. Between the two end stops the water slides freely
except for viscous damping c = m_w / damping_time_s (the film on the wall, the
water's own internal motion); the end stops are PyBullet joint limits.

What it reproduces: in the bottle's own frame the water feels gravity minus
the bottle's acceleration plus the centrifugal acceleration w^2 r of the
bottle's rotation about its COM. At rest it settles low (s = 0 upright,
s = travel when inverted); in free flight gravity vanishes from the bottle's
frame and the spin drives the water away from the COM, to whichever end it is
nearer to. What it leaves out: the lateral (pendulum) mode, and the water's
own rotational inertia (a point mass: the liquid does not spin with the
bottle).

Mass split: see bottleflip_core/sloshing_water.py (`split_mass`). Here, at
rest inverted, a real bottle's water would all run to the cap; only the
sliding part does (an inverted bottle at rest happens only after a fall).
"""
from __future__ import annotations

from bottleflip_core.sloshing_water import (MIN_SHELL_INERTIA_SHARE, MIN_SLIDING_KG,  # noqa: F401
                                            WATER_LINK_INERTIA, SloshSplit, describe, slides,
                                            split_mass, water_settle_time_s)

__all__ = ['MIN_SHELL_INERTIA_SHARE', 'MIN_SLIDING_KG', 'WATER_LINK_INERTIA', 'SloshSplit', 'describe',
           'slides', 'split_mass', 'water_settle_time_s']
