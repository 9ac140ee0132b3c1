"""/plan_throw as a library: release state, then the swing, with fallbacks.

Stage 1 is the arm-aware release planner (release_arm.plan_release_arm:
the release pose and twist must come from a joint configuration and joint
velocity within the limits); stage 2 the swing (swing.plan_swing). One flip
is near the edge of what the iiwa 7 can do, so several release settings are
tried in order of robustness, and the first that also yields a swing wins.
Used by the planner node and the in-process backend alike. No ROS import.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from bottleflip_planner.release.flight_nlp import ReleaseInfeasible, plan_release
from bottleflip_planner.release.arm_nlp import plan_release_arm
from bottleflip_planner.release.residual import ReleaseResidual, commanded_release
from bottleflip_planner.swing.swing_nlp import SwingInfeasible, SwingOptions, plan_swing
from bottleflip_core.targets import TargetError, check_target

# Attempts: (name, arm-aware?, release options, swing options). With the
# release residual compensated (release_residual.py) one flip needs 95-97 % of
# the joint velocity limits at release; the swing may run at 97.5 % (the
# simulated controller only brakes above 100 %). The first attempt plans a
# 306 deg flip (2 deg more than ARM_DEFAULTS' margin): over 200 throws it
# removed the flips ending just under the 300 deg bound (6 of 200 with 304
# deg first) at the same success rate. The last aims at the window centre.
_SWING = {'velocity_fraction': 0.975}
RELEASE_ATTEMPTS = (
    ('arm vf 0.97 flip 306', True, {'velocity_fraction': 0.97, 'flip_margin_rad': math.radians(54.0)},
     _SWING),
    ('arm vf 0.97', True, {'velocity_fraction': 0.97}, _SWING),
    ('arm vf 0.97 centred', True, {'velocity_fraction': 0.97, 'impact_bias_rad': 0.0}, _SWING),
)


class ThrowInfeasible(ValueError):
    """No release + swing pair within the limits; str(e) gives each attempt's reason."""


@dataclass
class ThrowPlan:
    release: object            # ReleaseState
    swing: object              # SwingPlan
    info: dict = field(default_factory=dict)


def plan_throw(scenario, p_W_target, flips: int, q_start, X_GB=None, attempts=RELEASE_ATTEMPTS,
               max_time_s: float = 20.0) -> ThrowPlan:
    """Plan a throw to the target platform's top centre p_W_target (world, m)
    from rest at q_start (7 arm joints, rad) holding the bottle with X_GB
    (bottle in the TCP frame, 4x4; None = nominal cap grasp).

    Raises TargetError (bad target), ThrowInfeasible (no plan, with reasons)."""
    t0 = time.perf_counter()
    check_target(p_W_target)
    p = np.asarray(p_W_target, float)
    reasons = []
    release_time = swing_time = 0.0
    residual = ReleaseResidual.from_scenario(scenario)
    for name, arm, opts, swing_opts in attempts:
        if time.perf_counter() - t0 > max_time_s:
            reasons.append(f'{name}: skipped, planning time budget {max_time_s:.0f} s used up')
            break
        t1 = time.perf_counter()
        try:
            if arm:
                rs = plan_release_arm(scenario, p, flips, options={**opts, 'release_residual': residual})
            else:
                rs = plan_release(scenario, p, flips, opts)
        except ReleaseInfeasible as e:
            release_time += time.perf_counter() - t1
            reasons.append(f'{name}: release {e}')
            continue
        t2 = time.perf_counter()
        release_time += t2 - t1
        try:
            # the arm is commanded the held state that makes the bottle fly as rs
            sw = plan_swing(scenario, q_start, commanded_release(rs, residual), X_GB,
                            SwingOptions(**swing_opts) if swing_opts else None)
        except SwingInfeasible as e:
            swing_time += time.perf_counter() - t2
            reasons.append(f'{name}: swing {e}')
            continue
        swing_time += time.perf_counter() - t2
        info = {'attempt': name, 'release_solve_time': release_time, 'swing_solve_time': swing_time,
                'release_pad_force_n': sw.diagnostics.get('release_pad_force_n'),
                'release_pad_torque_G_nm': sw.diagnostics.get('release_pad_torque_G_nm'),
                'solve_time': time.perf_counter() - t0, 'attempts_failed': list(reasons)}
        return ThrowPlan(rs, sw, info)
    raise ThrowInfeasible('no feasible throw: ' + '; '.join(reasons))


__all__ = ['plan_throw', 'ThrowPlan', 'ThrowInfeasible', 'TargetError', 'RELEASE_ATTEMPTS']
