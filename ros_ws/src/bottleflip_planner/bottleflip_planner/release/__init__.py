"""Release-state planning: the bottle's free flight and landing (`flight`,
`landing`), the release NLP of the flight alone (`flight_nlp`), the arm-aware
release NLP (`arm_nlp`: the release state must come from a joint configuration
and velocity within the limits), the release residual (`residual`) and the
reach search (`reach`).

Public entry: `plan(scenario, p_W_target, flips, options, arm=True)` (or the
two NLPs by name); the residual and the reach search for the other stages.
"""
from __future__ import annotations

from bottleflip_planner.release.arm_nlp import plan_release_arm
from bottleflip_planner.release.flight_nlp import ReleaseInfeasible, plan_release
from bottleflip_planner.release.reach import release_configuration_search
from bottleflip_planner.release.residual import FIELDS as RESIDUAL_FIELDS
from bottleflip_planner.release.residual import ReleaseResidual, commanded_release


def plan(scenario, p_W_target, flips: int = 1, options: dict | None = None, arm: bool = True):
    """Release state (bottleflip_core.release_state.ReleaseState, world frame)
    for a throw to the target platform top centre p_W_target (world, m).

    arm=True: the arm-aware NLP (release pose and twist from joint positions
    and velocities inside the profile's limits); arm=False: the bottle's free
    flight alone (~5 ms). Raises ReleaseInfeasible with the reason."""
    if arm:
        return plan_release_arm(scenario, p_W_target, flips, options)
    return plan_release(scenario, p_W_target, flips, options)


__all__ = ['plan', 'plan_release', 'plan_release_arm', 'ReleaseInfeasible', 'ReleaseResidual', 'RESIDUAL_FIELDS',
           'commanded_release', 'release_configuration_search']
