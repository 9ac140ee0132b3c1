"""The flip the water takes: what the release planner needs to know about a
bottle whose water slides.

No ROS import. The physics is bottleflip_core.sloshing_water (the same the
simulator builds its water body from): in free flight the spin drives the
sliding water to the shoulder, the bottle's inertia about its COM grows and
the spin falls, so a release with pitch rate w and flight time T turns
Phi(|w|, T) < |w| T, and the bottle's COM sits higher on its axis at impact.

The release NLP (arm_nlp.py) stays a constant-pitch-rate flight and takes
three numbers from here, evaluated at its last solution (`WaterTerms`):

  rotation_scale  Phi / (|w| T): the flip the bottle turns is rotation_scale w T
  com_z_T_m       the COM height on the axis at impact (rim geometry at impact)
  omega_scale_T   |w(T)| / |w0|: the spin the landing window sees

and the landing is judged with the bottle as it is at impact
(`WaterTerms.window_params`): the COM height and transverse inertia with the
water where the flight has it. Judged with the settled bottle instead, the
calibrated model got 233 of 341 simulated water landings right (seeds 52
and 58, fills 0.3-0.7); with the bottle at impact, 321
(bench/water_landing_window.py, bench/results/water_landing_window.json):
the water that has run to the shoulder raises the COM, the stable window
moves towards upright and narrows (median -31..-17 deg settled, -23..-12 deg
at impact at fill 0.4-0.5), as the simulator's landings do.

and plan_release_arm iterates (solve, re-evaluate at the new T and w) until
the predicted flip moves less than WATER_ITERATION_TOL_RAD. The fill comes
from the planner's scenario: bottle.water with model `slosh` (the nominal
file, or the fill identified from the measured payload mass:
sloshing_water.fill_from_mass); a `rigid` bottle gives the unit terms and the
rigid plan, unchanged. The water starts settled low and at rest at release
(the swing spins the bottle about the grasp at the cap, which presses the
water to the base: measured at release in campaign throws, `release_water`
in the records).
"""
from __future__ import annotations

import math
import dataclasses
from dataclasses import dataclass

from bottleflip_core.sloshing_water import SloshSplit, planar_flight, slides, split_mass

# plan_release_arm re-solves until the predicted flip changes less than this.
WATER_ITERATION_TOL_RAD = math.radians(0.3)
WATER_MAX_ITERATIONS = 6
# The bottle at impact is rounded to these steps for its landing window (the
# window's edges move ~1 deg per mm of COM height): 0.25 mm, 5e-6 kg m^2
# (0.4 % of the nominal transverse inertia).
WINDOW_COM_STEP_M = 2.5e-4
WINDOW_INERTIA_STEP = 5e-6


@dataclass(frozen=True)
class WaterTerms:
    """See the module docstring. rotation_rad: the predicted flip (rad, >= 0);
    rigid_rotation_rad: |w| T."""

    rotation_scale: float = 1.0
    com_z_T_m: float = float('nan')
    omega_scale_T: float = 1.0
    rotation_rad: float = float('nan')
    rigid_rotation_rad: float = float('nan')
    s_T_m: float = 0.0
    inertia_T_kg_m2: float = float('nan')    # transverse inertia about the COM at impact

    def window_params(self, params):
        """The BottleParams the landing is judged with: `params` for a rigid
        bottle; with the water, its COM height (rounded to WINDOW_COM_STEP_M)
        and transverse inertia (to WINDOW_INERTIA_STEP) at impact, so that the
        window fits of nearby releases are shared (flight_nlp.window_fit caches
        them per bottle)."""
        if math.isnan(self.com_z_T_m) or math.isnan(self.inertia_T_kg_m2):
            return params
        hc = round(self.com_z_T_m / WINDOW_COM_STEP_M) * WINDOW_COM_STEP_M
        I = round(self.inertia_T_kg_m2 / WINDOW_INERTIA_STEP) * WINDOW_INERTIA_STEP
        return dataclasses.replace(params, com_z_m=float(hc),
                                   inertia_com_kg_m2=(float(I), float(I), float(params.inertia_com_kg_m2[2])))

    def as_vector(self, com_z_m: float) -> tuple:
        """(rotation_scale, com_z_T_m, omega_scale_T) for the NLP; com_z_m: the
        rest COM height, used when com_z_T_m is unset (rigid)."""
        hc = com_z_m if math.isnan(self.com_z_T_m) else self.com_z_T_m
        return (self.rotation_scale, hc, self.omega_scale_T)


RIGID = WaterTerms()


def water_split(scenario) -> SloshSplit | None:
    """The sliding water of the planner's bottle (scenario.bottle.water with
    model 'slosh'), None for a rigid bottle or one whose water cannot slide."""
    b = scenario.bottle
    if b.water.model != 'slosh':
        return None
    split = split_mass(b)
    return split if slides(split) and split.travel_m > 0 else None


def water_terms(split: SloshSplit | None, omega_rad_s: float, flight_time_s: float) -> WaterTerms:
    """WaterTerms of a release with pitch rate omega_rad_s (rad/s, either
    sign) flying flight_time_s (s); RIGID for split None."""
    if split is None:
        return RIGID
    f = planar_flight(split, omega_rad_s, flight_time_s)
    w0 = abs(float(omega_rad_s))
    return WaterTerms(f.rotation_scale, f.com_z_m, f.omega_rad_s / w0 if w0 > 0 else 1.0,
                      f.rotation_rad, f.rigid_rotation_rad, f.s_m, split.transverse_inertia(f.s_m))


def predicted_flip_rad(scenario, omega_rad_s: float, flight_time_s: float) -> float:
    """The flip (rad, >= 0) the planner's bottle turns in flight_time_s (s)
    after a release at pitch rate omega_rad_s (rad/s)."""
    split = water_split(scenario)
    if split is None:
        return abs(float(omega_rad_s)) * float(flight_time_s)
    return planar_flight(split, omega_rad_s, flight_time_s).rotation_rad
