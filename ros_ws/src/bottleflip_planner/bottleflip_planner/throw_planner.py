"""/plan_throw as a library: release state, then the swing, with fallbacks.

Stage 1 is the arm-aware release planner (release.arm_nlp.plan_release_arm:
the release pose and twist must come from a joint configuration and joint
velocity within the limits); stage 2 the swing (swing.plan_swing). One flip
is near the edge of what the iiwa 7 can do, so several release settings are
tried in order of robustness (planner.yaml `throw.attempts`), and the first
that also yields a swing wins. The target is checked once, against
planner.yaml's `targets`, and the release residual is applied here, once
(`plan_swing_for_release`). Used by the planner node and the in-process
backend alike. No ROS import.
"""
from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass, field

import numpy as np

from bottleflip_core.targets import TargetError, check_target
from bottleflip_core.throw_correction import ThrowCorrection, aim_point
from bottleflip_planner.grasp.grasp_family import grasp_release_options
from bottleflip_planner.planner_config import PlannerConfig, default_planner_config
from bottleflip_planner.release import ReleaseInfeasible, ReleaseResidual, commanded_release, plan_release_arm
from bottleflip_planner.swing import SwingInfeasible, SwingOptions, plan_swing


_LOG = logging.getLogger(__name__)


class ThrowInfeasible(ValueError):
    """No release + swing pair within the limits; str(e) gives each attempt's reason."""


@dataclass
class ThrowPlan:
    release: object            # ReleaseState: the bottle's planned free flight (world)
    swing: object              # SwingPlan: the arm's trajectory, releasing at swing.t_release
    info: dict = field(default_factory=dict)

    @property
    def t_release(self) -> float:
        """Release instant on the swing trajectory's time axis, s."""
        return float(self.swing.t_release)


def plan_swing_for_release(scenario, q_start, release, X_GB=None, residual: ReleaseResidual | None = None,
                           options: SwingOptions | None = None):
    """The swing from rest at q_start (7 arm joints, rad) that makes the
    bottle (held with X_GB, bottle in the TCP frame, 4x4, m; None = nominal
    cap grasp) fly as `release` (ReleaseState, world): the arm is commanded
    the held state `release - residual` (residual None = planner.yaml's).
    Raises SwingInfeasible."""
    if residual is None:
        residual = default_planner_config().release_residual
    return plan_swing(scenario, q_start, commanded_release(release, residual), X_GB, options)


def flipped_release(release, p_W_target) -> str | None:
    """Why the swing would not reach `release` (ReleaseState of the release
    NLP, meta['q_release'] rad) from the grasp, or None: its base joint is
    turned away from the target (cos(q1 - target azimuth) <= 0), the
    shoulder-flipped twin (q1 + pi, the arm leaning back over its base). The
    release NLP returns one when it has no start near the arm facing the
    target and that arm has no release within the attempt's limits (an
    identified bottle whose COM sits 2-6 mm below the nominal 30 mm, at 2.0 m,
    planned without the target's nominal release solved first); its wind-up
    folds the wrist onto the forearm, and no swing to one was found, not even
    from rest at the release configuration itself (docs/ARCHITECTURE.md,
    "Plan failures in randomised worlds")."""
    meta = release.meta if isinstance(release.meta, dict) else {}
    q = meta.get('q_release')
    if q is None or np.shape(q) != (7,):
        return None
    psi = float(np.arctan2(p_W_target[1], p_W_target[0]))
    q1 = float(q[0])
    if np.cos(q1 - psi) > 0.0:
        return None
    return (f'release skipped: the release NLP found only the shoulder-flipped arm (base joint '
            f'{np.degrees(q1):.0f} deg, target azimuth {np.degrees(psi):.0f} deg), which the swing does '
            'not reach from the grasp')


def forget_release(release) -> int:
    """Remove a skipped release (its meta['q_release']) from the release NLP's
    warm-start libraries (arm_nlp.forget_warm_start), so that later targets do
    not start from it. A release NLP solution is kept as a start for the next
    targets (the two nearest in distance, turned to the new azimuth); a
    shoulder-flipped one so kept was found again from itself: after one at
    3.25 m, azimuth -90 deg, z 0, every target at 2.25-3.0 m there was skipped as
    flipped within milliseconds, where a fresh planner plans them (found building
    the whole-throw envelope, session 16). Returns the number removed."""
    from bottleflip_planner.release.arm_nlp import forget_warm_start
    meta = release.meta if isinstance(release.meta, dict) else {}
    q = meta.get('q_release')
    if q is None or np.shape(q) != (7,):
        return 0
    removed = forget_warm_start(q)
    if removed:
        _LOG.info('forgot %d warm start(s) of a skipped release (base joint %.0f deg)', removed,
                  np.degrees(float(q[0])))
    return removed


def corrected_inputs(p_W_target, config: PlannerConfig | None, correction: ThrowCorrection | None):
    """(aim point (world, m), PlannerConfig) of a throw to p_W_target planned
    with a learned `correction` (bottleflip_core/throw_correction.py; None or
    zero = the target and the settings as they are): the aim shifted in the
    throw frame, the release residual's flip rate changed. The release and
    swing optimisations are untouched: they get another target and residual."""
    cfg = config or default_planner_config()
    p = np.asarray(p_W_target, float)
    if correction is None or correction.is_zero():
        return p.copy(), cfg
    if correction.dw_flip_rad_s:
        res = cfg.release_residual
        cfg = dataclasses.replace(cfg, release_residual=dataclasses.replace(
            res, dw_flip_rad_s=res.dw_flip_rad_s + correction.dw_flip_rad_s))
    return aim_point(p, correction), cfg


def plan_throw(scenario, p_W_target, flips: int, q_start, X_GB=None, config: PlannerConfig | None = None,
               max_time_s: float | None = None) -> ThrowPlan:
    """Plan a throw to the target platform's top centre p_W_target (world, m)
    from rest at q_start (7 arm joints, rad) holding the bottle with X_GB
    (bottle in the TCP frame, 4x4; None = nominal cap grasp). config: the
    planner settings (None = the packaged planner.yaml); max_time_s: wall-time
    budget over the attempts (None = config.max_plan_time_s). The attempts
    (config.attempts) run in order; one whose swing failed runs again with the
    release at config.headroom_velocity_fraction, right after it
    (config.headroom_retry 'next') or when all attempts have failed ('last').

    Raises TargetError (bad target), ThrowInfeasible (no plan, with reasons)."""
    t0 = time.perf_counter()
    cfg = config or default_planner_config()
    budget = cfg.max_plan_time_s if max_time_s is None else float(max_time_s)
    check_target(p_W_target, cfg.targets)
    p = np.asarray(p_W_target, float)
    reasons = []
    fast_reason = None
    if cfg.plan_library:      # the fast path (plan_library.py); the NLP below is its fallback
        fast, fast_reason = _fast_path(scenario, p, flips, q_start, X_GB, cfg, t0)
        if fast is not None:
            return fast
    swing_budget = {} if cfg.swing_max_cpu_time_s is None else {'max_cpu_time_s': cfg.swing_max_cpu_time_s}
    swing_budget['release_configuration_search'] = cfg.release_configuration == 'search'
    times = {'release': 0.0, 'swing': 0.0}
    queue = list(cfg.attempts)          # a headroom retry goes next or after every attempt (cfg.headroom_retry)
    i = 0
    while i < len(queue):
        attempt = queue[i]
        i += 1
        if time.perf_counter() - t0 > budget:
            reasons.append(f'{attempt.name}: skipped, planning time budget {budget:.0f} s used up')
            break
        plan, outcome = _try_attempt(scenario, p, flips, q_start, X_GB, cfg, attempt, swing_budget, t0, budget,
                                     times, reasons)
        if plan is not None:
            plan.info['fast_path_failed'] = fast_reason
            return plan
        if outcome == 'budget':
            break
        retry = _headroom_retry(attempt, cfg.headroom_velocity_fraction) if outcome == 'swing' else None
        if retry is not None:
            queue.insert(i if cfg.headroom_retry == 'next' else len(queue), retry)
    raise ThrowInfeasible('no feasible throw: ' + '; '.join(reasons))


def _headroom_retry(attempt, fraction):
    """The attempt again with its release at `fraction` of the joint velocity
    limits (the swing's headroom: the release NLP spends whatever fraction it is
    given), or None (no fraction, or not below the attempt's own, so a retry is
    never retried). Why, and why after every attempt: planner.yaml and
    docs/ARCHITECTURE.md, "Plan failures in randomised worlds"."""
    if fraction is None or not fraction < attempt.release_velocity_fraction:
        return None
    return dataclasses.replace(attempt, name=f'{attempt.name}, release at vf {fraction:g}',
                               release_velocity_fraction=fraction)


def _try_attempt(scenario, p, flips, q_start, X_GB, cfg, attempt, swing_budget, t0, budget, times, reasons):
    """One attempt of plan_throw: its release, then the swing. Returns
    (ThrowPlan, 'ok') or (None, why): 'release' (no release, or a flipped one),
    'swing' (the swing failed), 'budget' (the release used up the budget).
    Appends the reason of a failure to `reasons`; adds the solve times to `times`."""
    name = attempt.name
    t1 = time.perf_counter()
    try:
        rs = plan_release_arm(scenario, p, flips, options={**cfg.release_call_options(attempt),
                                                           **grasp_release_options(X_GB)})
    except ReleaseInfeasible as e:
        times['release'] += time.perf_counter() - t1
        reasons.append(f'{name}: release {e}')
        return None, 'release'
    t2 = time.perf_counter()
    times['release'] += t2 - t1
    flipped = flipped_release(rs, p) if cfg.skip_flipped_releases else None
    if flipped:
        reasons.append(f'{name}: {flipped}')
        forget_release(rs)
        return None, 'release'
    if t2 - t0 > budget:      # the release used up the budget: no swing solve (seconds of CPU each)
        reasons.append(f'{name}: swing skipped, planning time budget {budget:.0f} s used up by the release')
        return None, 'budget'
    try:
        sw = plan_swing_for_release(scenario, q_start, rs, X_GB, cfg.release_residual,
                                    SwingOptions(velocity_fraction=attempt.swing_velocity_fraction,
                                                 **swing_budget))
    except SwingInfeasible as e:
        times['swing'] += time.perf_counter() - t2
        reasons.append(f'{name}: swing {e}')
        return None, 'swing'
    times['swing'] += time.perf_counter() - t2
    info = {'attempt': name, 'release_velocity_fraction': attempt.release_velocity_fraction,
            'release_solve_time': times['release'], 'swing_solve_time': times['swing'],
            'release_pad_force_n': sw.diagnostics.get('release_pad_force_n'),
            'release_pad_torque_G_nm': sw.diagnostics.get('release_pad_torque_G_nm'),
            'solve_time': time.perf_counter() - t0, 'attempts_failed': list(reasons), 'path': 'nlp'}
    return ThrowPlan(rs, sw, info), 'ok'


def _fast_path(scenario, p, flips, q_start, X_GB, cfg, t0):
    """(ThrowPlan or None, why not): the library throw deformed onto this one
    and verified (plan_library.fast_plan_throw); None when there is no
    matching library or no deformed swing passes (logged)."""
    from bottleflip_planner import plan_library
    from bottleflip_planner.swing import default_X_GB
    library, message = plan_library.library_for(scenario, cfg)
    if library is None:
        return None, message
    try:
        rs, sw, info = plan_library.fast_plan_throw(library, scenario, p, flips, q_start,
                                                    default_X_GB() if X_GB is None else X_GB, cfg)
    except plan_library.FastPathFailed as e:
        _LOG.info('plan library fast path: %s; solving the NLP', e)
        return None, str(e)
    info.update({'path': 'library', 'solve_time': time.perf_counter() - t0, 'attempts_failed': [],
                 'release_pad_force_n': sw.diagnostics.get('release_pad_force_n'),
                 'release_pad_torque_G_nm': sw.diagnostics.get('release_pad_torque_G_nm')})
    return ThrowPlan(rs, sw, info), None


__all__ = ['plan_throw', 'plan_swing_for_release', 'corrected_inputs', 'ThrowPlan', 'ThrowInfeasible', 'TargetError']
