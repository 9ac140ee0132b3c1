"""What the planner node's four services compute, without ROS.

`PlannerServices` holds the scenario, the planner settings (planner.yaml,
with the node's parameter overrides) and the default start: the post-grasp
configuration and grasp for the bottle at its default placement, used when a
request gives no start state or no grasp. Each method takes plain data
(world frame W, m, rad) and returns the plan or raises one of `REFUSALS`
with the reason. The planner node only converts messages around it; its
parameters after `planner_config` (node_parameters), the identified bottle of
a /plan_throw (bottle_estimate) and the lines its answers carry (describe_*)
are here too.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from bottleflip_core import request_limits
from bottleflip_core.targets import TargetError, check_target
from bottleflip_planner import envelope as envelope_mod
from bottleflip_planner.envelope import OutsideEnvelope
from bottleflip_planner.grasp import GraspInfeasible, GraspPlan, plan_grasp
from bottleflip_planner.grasp.grasp_family import is_tilted
from bottleflip_planner.payload_id import planning_scenario
from bottleflip_planner.planner_config import PlannerConfig
from bottleflip_planner.release import ReleaseInfeasible, plan_release_arm
from bottleflip_planner.swing import SwingInfeasible, SwingOptions, default_X_GB
from bottleflip_planner.throw_planner import (ThrowInfeasible, ThrowPlan, corrected_inputs, plan_swing_for_release,
                                              plan_throw)

MAX_FLIPS = request_limits.MAX_FLIPS


class RequestError(ValueError):
    """A request field that cannot be used; the message names it."""


# A request refused with a reason (answered success=false, the node keeps serving).
REFUSALS = (RequestError, TargetError, ReleaseInfeasible, SwingInfeasible, GraspInfeasible, ThrowInfeasible,
            OutsideEnvelope)

_ENVELOPES: dict = {}     # envelope key -> (EnvelopeTable or None, message)


def envelope_for(scenario, config):
    """(EnvelopeTable or None, message) for this scenario/profile/planner
    settings (envelope.load_envelope, loaded once per key)."""
    key = envelope_mod.envelope_key(scenario, config)
    if key not in _ENVELOPES:
        _ENVELOPES[key] = envelope_mod.load_envelope(scenario, config)
    return _ENVELOPES[key]


def check_envelope(scenario, config: PlannerConfig, p_W_target, flips: int, physical_only: bool = False) -> None:
    """Refuse at once a target outside planner.yaml's `targets` box
    (TargetError) or outside the measured envelope of the release stage
    (OutsideEnvelope, naming the nearest reachable distance); no-op when no
    table matches. physical_only: only what the physical bound stored with
    the table rules out (for /plan_throw: its later attempts reach a little
    beyond the first attempt's envelope, e.g. 1.25 m at z 0)."""
    p = np.asarray(p_W_target, float).reshape(3)
    check_target(p, config.targets)
    table, _ = envelope_for(scenario, config)
    if table is not None:
        if physical_only:
            table.check_physical(p, flips)
        else:
            table.check(p, flips)


_THROW_ENVELOPES: dict = {}


def throw_envelope_for(scenario, config):
    """(EnvelopeTable or None, message): the whole throw's envelope table for this
    scenario/profile/planner settings (envelope.load_envelope stage 'throw', loaded once
    per key)."""
    key = envelope_mod.throw_envelope_key(scenario, config)
    if key not in _THROW_ENVELOPES:
        _THROW_ENVELOPES[key] = envelope_mod.load_envelope(scenario, config, stage='throw')
    return _THROW_ENVELOPES[key]


def check_throw_envelope(scenario, config: PlannerConfig, p_W_target, flips: int) -> None:
    """Refuse at once (OutsideEnvelope, naming the nearest distance the whole throw
    reaches there) a target outside the measured envelope of /plan_throw's NLP path
    (every attempt, release and swing); no-op when no table matches or it does not
    cover the target (envelope.EnvelopeTable.check)."""
    table, _ = throw_envelope_for(scenario, config)
    if table is not None:
        table.check(np.asarray(p_W_target, float).reshape(3), flips)


def check_flips(n) -> int:
    """Number of flips of a request, 1..MAX_FLIPS (request_limits); raises RequestError."""
    try:
        return request_limits.check_flips(n)
    except ValueError as e:
        raise RequestError(str(e)) from None


@dataclass
class DefaultStart:
    """Post-grasp arm configuration q (7, rad) and grasp X_GB (bottle in the
    TCP frame, 4x4, m) for the bottle at its default placement; `error` says
    why the home configuration and the nominal grasp stand in (None: planned)."""

    q: np.ndarray
    X_GB: np.ndarray
    error: str | None = None


def default_start(scenario) -> DefaultStart:
    """Plan the grasp of the upright bottle at the start platform's centre
    from home_q; on GraspInfeasible fall back to home_q and the nominal grasp."""
    p_W_cap = scenario.p_W_start + np.array([0.0, 0.0, scenario.bottle.cap_top_z_m])
    try:
        g = plan_grasp(scenario, p_W_cap, scenario.home_q)
    except GraspInfeasible as e:
        return DefaultStart(scenario.home_q.copy(), default_X_GB(), str(e))
    return DefaultStart(g.q_post_grasp, g.X_GB)


def node_parameters(config: PlannerConfig) -> tuple:
    """The planner node's parameters whose defaults are planner_config's
    (declared after it), and warm_up: (name, default, description) each."""
    return (
        ('min_target_distance_m', config.targets.min_distance_m,
         'targets closer to the base are refused, m (default: planner_config targets.min_distance_m)'),
        ('max_target_distance_m', config.targets.max_distance_m,
         'targets farther from the base are refused, m (default: planner_config targets.max_distance_m)'),
        ('warm_up', True, 'solve one throw at start-up (builds the NLPs)'),
        ('max_plan_time_s', config.max_plan_time_s,
         'wall-time budget of one /plan_throw over its attempts, s '
         '(default: planner_config throw.max_plan_time_s)'),
    )


def bottle_estimate(use_bottle_estimate: bool, mass_kg: float, com_z_m: float, plan_water: bool,
                    fill_fraction: float = 0.0):
    """(mass kg, COM height m, plan_water, fill fraction or None) of an
    identified bottle for PlannerServices.plan_throw, or None for the
    scenario's when use_bottle_estimate is false; fill_fraction 0 = the fill
    the mass gives (None), else it must be in (0, 1) and needs plan_water;
    estimate fields set without use_bottle_estimate are refused
    (RequestError: they would be ignored)."""
    fill_fraction = float(fill_fraction)
    if use_bottle_estimate:
        if fill_fraction == 0.0:
            return float(mass_kg), float(com_z_m), bool(plan_water), None
        if not plan_water:
            raise RequestError('bottle_fill_fraction: set, but plan_water is false (it would be ignored)')
        if not (math.isfinite(fill_fraction) and 0.0 < fill_fraction < 1.0):
            raise RequestError(f'bottle_fill_fraction = {fill_fraction!r}: must be in (0, 1), or 0 for the fill '
                               'the mass gives')
        return float(mass_kg), float(com_z_m), True, fill_fraction
    if mass_kg != 0.0 or com_z_m != 0.0 or plan_water or fill_fraction != 0.0:
        raise RequestError('bottle_mass_kg / bottle_com_z_m / plan_water / bottle_fill_fraction: set, but '
                           'use_bottle_estimate is false (they would be ignored)')
    return None


def describe_release(rs) -> str:
    """One line on a planned release (ReleaseState) for the service answer."""
    return f'release planned: flight {rs.flight_time:.3f} s, impact angle {math.degrees(rs.impact_angle):.1f} deg'


def describe_swing(plan) -> str:
    """One line on a planned swing (SwingPlan) for the service answer."""
    return f'swing planned: release at {plan.t_release:.3f} s'


def describe_grasp(g: GraspPlan) -> str:
    """One line on a planned grasp for the service answer."""
    return f'grasp planned: {g.traj.duration:.2f} s, close at {g.t_close:.2f} s'


def describe_throw(plan: ThrowPlan) -> str:
    """One line on a planned throw for the service answer."""
    rs, sw = plan.release, plan.swing
    return (f'throw planned ({plan.info["attempt"]}): release at {sw.t_release:.3f} s, flight '
            f'{rs.flight_time:.3f} s, impact angle {math.degrees(rs.impact_angle):.1f} deg, '
            f'tolerates +-{rs.release_time_tolerance * 1e3:.1f} ms / +-{rs.velocity_tolerance:.3f} m/s')


def release_stage(scenario, config: PlannerConfig, p_W_target, flips: int, use_envelope: bool = True,
                  whole_throw: bool = False):
    """The release plan_throw's first attempt plans (ReleaseState, W), alone:
    the stage service /plan_release, and the executive's target check before
    anything moves. A target outside the measured envelope is refused before
    the NLP (check_envelope; use_envelope=False: the NLP alone, to measure it);
    whole_throw: then also one outside the whole throw's envelope
    (check_throw_envelope; the executive's target check).
    Raises RequestError, TargetError, OutsideEnvelope or ReleaseInfeasible."""
    flips = check_flips(flips)
    grasp = config.grasp_release_options(scenario, p_W_target)
    if grasp:
        # a tilted grasp (planner.yaml `grasp.tilt_rad`): the envelope tables hold the top-down
        # grasp's reach, so only the NLP answers (and the physical bound inside it)
        use_envelope = whole_throw = False
    if use_envelope:
        try:
            check_envelope(scenario, config, p_W_target, flips)
        except TargetError as e:      # the release NLP's own answer to a target outside the box
            raise ReleaseInfeasible(str(e)) from None
    if whole_throw:
        check_throw_envelope(scenario, config, p_W_target, flips)
    return plan_release_arm(scenario, p_W_target, flips,
                            options={**config.release_call_options(config.attempts[0]), **grasp})


class PlannerServices:
    """The planner's services on plain data (see the module docstring)."""

    def __init__(self, scenario, config: PlannerConfig):
        self.scenario = scenario
        self.config = config
        self.start = default_start(scenario)
        self.envelope, self.envelope_message = envelope_for(scenario, config)
        self.throw_envelope, self.throw_envelope_message = throw_envelope_for(scenario, config)
        # the /plan_throw fast path (throw.plan_library): None and why when off or no library matches
        self.library, self.library_message = None, ''
        if config.plan_library:
            from bottleflip_planner import plan_library
            self.library, self.library_message = plan_library.library_for(scenario, config)

    def warm_up(self) -> float:
        """Plan one throw to the scenario's target from the default start (builds
        the NLPs); returns its wall time, s. Raises like plan_throw."""
        t0 = time.perf_counter()
        self.plan_throw(self.scenario.p_W_target, 1)
        return time.perf_counter() - t0

    def plan_throw(self, p_W_target, flips: int, q_start=None, X_GB=None, correction=None,
                   bottle=None) -> ThrowPlan:
        """Release + swing to p_W_target (world, m) from q_start (7, rad; None =
        default start) holding the bottle with X_GB (4x4; None = the default grasp);
        correction: a learned ThrowCorrection (aim and release residual), None = none;
        bottle: (mass kg, COM height m, plan_water[, fill fraction or None]) of an
        identified bottle (payload_id.planning_scenario), None = the scenario's."""
        flips = check_flips(flips)
        scenario = self.scenario
        if bottle is not None:
            try:
                scenario = planning_scenario(self.scenario, *bottle)
            except ValueError as e:
                raise RequestError(f'identified bottle: {e}') from None
        p_aim, cfg = corrected_inputs(p_W_target, self.config, correction)
        X = self._X_GB(X_GB)
        if not is_tilted(X):
            # the cap grasp's physical bound and the whole throw's table hold the top-down grasp;
            # a tilted one (grasp_family) is answered by its own release NLP (and its bound seeds)
            check_envelope(self.scenario, self.config, p_aim, flips, physical_only=True)
            check_throw_envelope(self.scenario, self.config, p_aim, flips)
        return plan_throw(scenario, p_aim, flips, self._q(q_start), X, cfg)

    def plan_release(self, p_W_target, flips: int, whole_throw: bool = False):
        """Stage 1 of plan_throw alone: the arm-aware release state (ReleaseState,
        W) with the release options of plan_throw's first attempt (planner.yaml
        `throw.attempts[0]`), so that it plans the release plan_throw plans
        first (the NLP checks the target against planner.yaml's `targets`).
        whole_throw: also refuse a target outside the whole throw's envelope
        (check_throw_envelope, after the release stage's own table; the
        executive's target check)."""
        return release_stage(self.scenario, self.config, p_W_target, flips, whole_throw=whole_throw)

    def plan_swing(self, release, q_start=None, X_GB=None):
        """Stage 2 of plan_throw alone: the swing (SwingPlan) that makes the
        bottle fly as `release` (ReleaseState, W), with the swing options of
        plan_throw's attempts (their velocity fraction, the swing time budget),
        so that it accepts the release plan_throw or plan_release returned."""
        return plan_swing_for_release(self.scenario, self._q(q_start), release, self._X_GB(X_GB),
                                      self.config.release_residual, self.swing_options())

    def swing_options(self, attempt=None) -> SwingOptions:
        """The swing options plan_throw uses for `attempt` (a ThrowAttempt;
        None = the first of planner.yaml `throw.attempts`)."""
        a = self.config.attempts[0] if attempt is None else attempt
        budget = {} if self.config.swing_max_cpu_time_s is None else {'max_cpu_time_s': self.config.swing_max_cpu_time_s}
        return SwingOptions(velocity_fraction=a.swing_velocity_fraction,
                            release_configuration_search=self.config.release_configuration == 'search', **budget)

    def plan_grasp(self, X_W_cap: np.ndarray, q_start=None, p_W_target=None) -> GraspPlan:
        """Approach, grasp and lift for the cap pose X_W_cap (4x4, W; position =
        cap top centre, z axis = bottle axis) from q_start (None = home_q);
        p_W_target: the throw target the grasp is for (a tilted grasp leans
        towards it, PlannerConfig.grasp_call_options; None: as configured)."""
        if p_W_target is not None:
            p_W_target = np.asarray(p_W_target, float).reshape(-1)
            if p_W_target.shape != (3,) or not np.all(np.isfinite(p_W_target)):
                raise RequestError(f'target: must be a finite point (m), got {p_W_target.tolist()}')
        return plan_grasp(self.scenario, X_W_cap[:3, 3], self.scenario.home_q if q_start is None else q_start,
                          axis_W=X_W_cap[:3, 2], options=self.config.grasp_call_options(p_W_target))

    def _q(self, q_start):
        return self.start.q if q_start is None else q_start

    def _X_GB(self, X_GB):
        return self.start.X_GB if X_GB is None else X_GB


__all__ = ['PlannerServices', 'DefaultStart', 'default_start', 'check_flips', 'describe_throw', 'describe_release',
           'describe_swing', 'describe_grasp', 'bottle_estimate', 'node_parameters',
           'RequestError', 'REFUSALS', 'release_stage', 'check_envelope', 'envelope_for', 'OutsideEnvelope',
           'check_throw_envelope', 'throw_envelope_for']
