"""Learning from misses: a throw correction estimated from what the scene
camera saw after each throw (issue 14).

The planner plans with a model of the bottle and of the release (the release
residual, calibrated once on the nominal bottle). A bottle that is not the
model lands off the aim point and turns too little or too much. After each
throw the scene camera's view of the landed bottle (bottleflip_perception
landed_bottle: its base position, upright / tilted / fallen, the way it fell)
updates a `ThrowCorrection` that the next plan is made with, through two small
inputs the planner already has:

- the **aim**: the target handed to the planner is the real target minus the
  estimated landing bias, in the throw frame (d: horizontal unit vector from
  the robot base to the target, l = z x d): `aim_along_m`, `aim_lateral_m`.
  Each axis is a scalar recursive least-squares estimate (with forgetting
  `forgetting`) of b in  landing - aim = b + noise, so the aim used for a
  throw is accounted for;
- the **spin**: `dw_flip_rad_s` is added to the release residual's
  dw_flip_rad_s (the planner commands the arm `planned - residual` and plans
  the flight with it, release/residual.py; the rate is along z x d, a backflip
  turns about -(z x d)). Where the scene camera saw the
  bottle just before the impact (in-process: InProcessBackend.observe_impact,
  two frames 50 and 30 ms before the planned impact), its tilt about the flip
  axis against the plan's gives the flip error itself: y = error /
  `impact_sensitivity_s` is the pitch rate the bottle had beyond the plan,
  and a scalar RLS (forgetting, gated, clamped steps) estimates the residual
  change that cancels it. Without that view (the ROS executive sees only the
  bottle at rest) the fall direction gives a sign. A fallen bottle says only the
  sign of its flip error: with the top-down cap grasp every throw is a
  backflip that stands when it meets the platform short of upright; one that
  turned too little falls on with its cap along the throw (+d), one that
  turned too much falls back towards the robot (-d) (checked against the
  simulator's impact angle in bench/results/learning/, scoring only). A
  backflip turns about -(z x d) while the residual's flip rate is along
  z x d: an under-rotated throw raises the residual (the arm then spins the
  bottle more), an over-rotated one lowers it, by a step that halves at every change of sign
  (bracketing the right value) and never falls below `min_flip_step_rad_s`.
  How often the fall direction has the right sign is measured on the
  no-learning throws of the campaign (bench/results/learning/); the impact
  frames are used where they exist.

Falls with the impact view: the spin estimate centres the impact angle on the
plan, but the plan's window is the model's, for a bottle that does not bounce.
In randomised worlds the bottle's restitution on the platform (U(0, 0.2)) is
not in the model, and bouncier bottles fall on the window's over-rotated side
with impacts the model calls safe: of the 971 throws of seeds 50 and 53 that
flew, 48 of the 235 at restitution 0.15-0.2 fell (13 of the 54 whose impact
was 0-2 deg over-rotated of the plan), 36 of the 736 below 0.15
(bench/falls_by_world.py). So a
fall seen with the impact view moves the spin's set-point `fall_aim_rad_s`
by `fall_aim_step_rad_s` into the window, away from the side it fell off
(bounded by `max_fall_aim_rad_s`): the over-rotated side, unless the view
saw the impact more than `fall_aim_under_rad` under-rotated of the
set-point's (not the fall direction: a bottle over-rotated by a few degrees
tips forward along the throw as often as back), when its impact was within
`fall_aim_max_error_rad` of the set-point's on that side (a
fall further out is the release scatter, which a set-point cannot remove:
in a synthetic window +-4..6 deg about the plan the set-point then changes
nothing, in one whose edge is 1 deg past the plan it takes the falls of
throws 6-10 from 38 % to 21 %, test_throw_learning.py); the
correction's flip rate is the spin estimate plus that set-point, and the spin
estimate learns from the impact error beyond the set-point's, so it does not
undo it.

Where the bottle rests says where it landed only if it rests on the
platform top, or clearly beyond it: a bottle that hit the platform and fell
off (seen in randomised world 41000: over-rotated ones bounced back towards
the robot and rested 0.23-0.26 m beyond the platform edge) lies within
`fell_off_band_m` of the edge. So: on the platform top, the aim learns from the base
position and the spin from the fall direction; on the floor within the band,
only the spin learns (from the way it fell, as on the platform); on the floor
beyond the band, only the aim learns (with the extra noise
`off_platform_noise_std_m`: it may have rolled).

Bounded so that one bad observation cannot throw it off: an observation
whose landing is not found, or lies more than `gate_m` from the aim, or
whose innovation exceeds `gate_sigmas` standard deviations, changes nothing
(counted as rejected); each update moves the aim by at most
`max_aim_step_m` and the spin by one step; the totals are clamped to
`max_aim_m` and `max_flip_rad_s`. A fall direction across the throw (|cos| <
`fall_axis_min_cos`) gives no flip update.

Ground truth never enters: `update` takes the perception result
(LandedBottle) and the aim point the throw was planned for. State is a plain
dict, persisted as JSON (`save` / `load`), reset on request (`reset`).
No ROS import. Units: m, rad/s; frames: world W (z up).
"""
from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field

import numpy as np

from bottleflip_core.throw_correction import ThrowCorrection, aim_point, throw_frame_W
from bottleflip_executive.throw_sequence import PhaseFailed

STATE_VERSION = 1


@dataclass(frozen=True)
class LearningParams:
    """Settings of the estimator (units in the names)."""

    prior_aim_std_m: float = 0.10        # prior sd of the landing bias per axis
    landing_noise_std_m: float = 0.035   # throw-to-throw scatter of the landing (R)
    off_platform_noise_std_m: float = 0.15   # added to R for a bottle at rest on the floor beyond the band
    fell_off_band_m: float = 0.35        # on the floor this close to the platform edge: it fell off the platform
    forgetting: float = 0.9              # RLS forgetting factor per throw (1: none)
    gate_m: float = 0.5                  # landing farther than this from the aim: ignored
    gate_sigmas: float = 4.0             # innovation gate
    max_aim_step_m: float = 0.05         # largest aim change per throw
    max_aim_m: float = 0.25              # largest total aim shift
    flip_step0_rad_s: float = 0.12       # first spin step (~6 deg of impact angle)
    min_flip_step_rad_s: float = 0.03
    max_flip_rad_s: float = 0.45         # largest total residual change
    # Spin from a frame just before the impact (in-process: InProcessBackend.observe_impact):
    impact_sensitivity_s: float = 0.9    # impact angle error per pitch-rate error (52 deg per rad/s)
    prior_spin_std_rad_s: float = 0.3
    spin_noise_std_rad_s: float = 0.08   # release pitch-rate scatter (0.07-0.08) and the view's error
    max_spin_step_rad_s: float = 0.15    # largest spin change per throw
    max_spin_error_rad_s: float = 1.0    # an implied pitch-rate error beyond this is not believed
    fall_axis_min_cos: float = 0.5       # fall direction within 60 deg of +-d to count
    # A fall seen together with the impact view (module docstring, "Falls with the impact
    # view"): the spin's set-point moves into the window by this much of pitch rate
    # (0.04 rad/s: ~2 deg of impact angle), at most max_fall_aim_rad_s in all. 0: off.
    fall_aim_step_rad_s: float = 0.04
    max_fall_aim_rad_s: float = 0.12
    # ... only for a fall whose impact was at most this far (4 deg: ~1.1 sd of the release
    # scatter) beyond the set-point's on its side: a fall further out needs no narrower window.
    fall_aim_max_error_rad: float = 0.07
    # ... on the under-rotated side only when the view saw it more than this (2 deg) under the
    # set-point's impact: of the 119 falls of seeds 50, 53 and 55 (8 runs), 116 were over-rotated
    # of the plan or within 2 deg of it (the other 3: 11-29 deg under), and "fell on along the
    # throw", the fall direction's under-rotated sign, was over-rotated in 51 of 55
    # (bench/falls_by_world.py).
    fall_aim_under_rad: float = 0.035


def learning_params(overrides: dict | None) -> LearningParams:
    """LearningParams with `overrides` (field name -> value) over the defaults;
    ValueError naming a field that does not exist."""
    try:
        return LearningParams(**(overrides or {}))
    except TypeError as e:
        raise ValueError(f'learning parameters: {e}') from None


def flip_error_sign(landed, d_W: np.ndarray, params: LearningParams) -> int:
    """-1 under-rotated, +1 over-rotated, 0 unknown (upright, across the
    throw, not found, off the platform) from a LandedBottle and the throw direction d_W."""
    if landed is None or not landed.found or landed.status == 'upright' or landed.fall_direction_W is None:
        return 0
    if not _on_top(landed) and not fell_off(landed, params):
        return 0
    c = float(np.dot(landed.fall_direction_W, d_W))
    if abs(c) < params.fall_axis_min_cos:
        return 0
    return -1 if c > 0 else 1


def _on_top(landed) -> bool:
    # resting on the platform top (maybe partly over its edge)
    return bool(landed.extra.get('on_platform_top', landed.on_platform))


def fell_off(landed, params: LearningParams) -> bool:
    """On the floor close to the platform: it reached the platform and fell off."""
    return (not _on_top(landed)) and float(landed.extra.get('outside_edge_m', np.inf)) <= params.fell_off_band_m


@dataclass
class ThrowLearner:
    """The estimator (see the module docstring). `correction` is what the
    next throw is planned with; `update(...)` after each throw."""

    params: LearningParams = field(default_factory=LearningParams)
    state: dict = field(default_factory=dict)

    def __post_init__(self):
        if not self.state:
            self.reset()

    # -- state ---------------------------------------------------------------
    def reset(self) -> None:
        """Back to no correction and the prior uncertainty."""
        p = self.params
        self.state = {'version': STATE_VERSION, 'bias_m': [0.0, 0.0], 'bias_var_m2': [p.prior_aim_std_m ** 2] * 2,
                      'dw_flip_rad_s': 0.0, 'flip_step_rad_s': p.flip_step0_rad_s, 'last_flip_sign': 0,
                      'spin_var': p.prior_spin_std_rad_s ** 2, 'fall_aim_rad_s': 0.0,
                      'updates': 0, 'rejected': 0, 'history': []}

    @property
    def correction(self) -> ThrowCorrection:
        b = self.state['bias_m']
        return ThrowCorrection(aim_along_m=-float(b[0]), aim_lateral_m=-float(b[1]),
                               dw_flip_rad_s=float(self.state['dw_flip_rad_s']) + self._fall_aim())

    def _fall_aim(self) -> float:
        # the set-point from falls seen with the impact view
        return float(self.state['fall_aim_rad_s'])

    def save(self, path: str) -> None:
        """Write the state as JSON (atomically: a temporary file renamed)."""
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        tmp = f'{path}.tmp'
        with open(tmp, 'w') as f:
            json.dump({'params': asdict(self.params), 'state': self.state}, f, indent=1)
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: str, params: LearningParams | None = None) -> 'ThrowLearner':
        """The learner saved at `path`; a fresh one if there is no file.
        Raises ValueError for a file that is not a learner state."""
        if not os.path.exists(path):
            return cls(params or LearningParams())
        try:
            with open(path) as f:
                data = json.load(f)
            state = data['state']
            if state.get('version') != STATE_VERSION:
                raise ValueError(f"state version {state.get('version')!r}, expected {STATE_VERSION}")
            state.setdefault('fall_aim_rad_s', 0.0)        # a state saved before the fall set-point
            for k in ('bias_m', 'bias_var_m2', 'dw_flip_rad_s', 'flip_step_rad_s', 'fall_aim_rad_s'):
                v = np.asarray(state[k], float)
                if not np.all(np.isfinite(v)):
                    raise ValueError(f'{k} is not finite')
        except (OSError, KeyError, TypeError, json.JSONDecodeError) as e:
            raise ValueError(f'{path}: not a throw-learning state file ({type(e).__name__}: {e})') from None
        return cls(params or LearningParams(**data.get('params', {})), state)

    # -- the update ----------------------------------------------------------
    def _update_spin(self, impact_error_rad: float) -> str:
        """Scalar RLS on q = the release residual's true flip rate minus the
        packaged one (rad/s): each throw shows y = impact error / sensitivity
        (the spin the bottle had beyond the plan) with the correction dw it
        was planned with, so q = dw - y; the next correction is q's estimate
        plus the fall set-point u, so with dw = q_hat + u applied the
        innovation is u - y."""
        prm, st = self.params, self.state
        # y: backflip spin beyond the plan. The residual's flip rate is along a = z x d, and a
        # backflip turns about -a: more backflip spin is a more negative w.a, so the residual
        # that cancels it is lower by y (q = r_true - r_packaged = dw - y).
        y = impact_error_rad / prm.impact_sensitivity_s
        dw = float(st['dw_flip_rad_s'])
        if abs(y) > prm.max_spin_error_rad_s:
            st['rejected'] += 1
            return f'rejected: implied pitch-rate error {y:+.2f} rad/s (gate {prm.max_spin_error_rad_s})'
        P, R = float(st.get('spin_var', prm.prior_spin_std_rad_s ** 2)), prm.spin_noise_std_rad_s ** 2
        innov = self._fall_aim() - y    # q_obs - q_hat = (q_hat + u - y) - q_hat
        if abs(innov) > prm.gate_sigmas * np.sqrt(P + R):
            st['rejected'] += 1
            return f'rejected: pitch-rate innovation {innov:+.2f} rad/s beyond {prm.gate_sigmas} sd'
        K = P / (P + R)
        step = float(np.clip(K * innov, -prm.max_spin_step_rad_s, prm.max_spin_step_rad_s))
        st['dw_flip_rad_s'] = float(np.clip(dw + step, -prm.max_flip_rad_s, prm.max_flip_rad_s))
        st['spin_var'] = float(min((1.0 - K) * P / prm.forgetting, prm.prior_spin_std_rad_s ** 2))
        return (f'impact {np.degrees(impact_error_rad):+.1f} deg off the plan: residual change '
                f"{st['dw_flip_rad_s']:+.3f} rad/s (step {step:+.3f})")

    def _step_fall_aim(self, impact_error_rad: float) -> str:
        """A fall seen with the impact view (impact_error_rad: seen minus planned,
        + over-rotated): the side of the window it fell off is the over-rotated
        one unless the view saw it more than fall_aim_under_rad under-rotated of
        the set-point's impact; the set-point moves one step away from that side,
        unless the impact was more than fall_aim_max_error_rad beyond the
        set-point's on it (the scatter; module docstring)."""
        prm = self.params
        if prm.fall_aim_step_rad_s <= 0.0:
            return ''
        off = impact_error_rad - prm.impact_sensitivity_s * self._fall_aim()
        side = -1 if off < -prm.fall_aim_under_rad else 1
        name = 'under' if side < 0 else 'over'
        if side * off > prm.fall_aim_max_error_rad:
            return f'; fell, {np.degrees(off):+.1f} deg off the set-point: kept (the scatter)'
        u = float(np.clip(self._fall_aim() - side * prm.fall_aim_step_rad_s,
                          -prm.max_fall_aim_rad_s, prm.max_fall_aim_rad_s))
        self.state['fall_aim_rad_s'] = u
        return f'; fell, {np.degrees(off):+.1f} deg off the set-point ({name}-rotated side): set-point {u:+.3f} rad/s'

    def update(self, landed, p_W_target, p_W_aim, impact_error_rad: float | None = None) -> dict:
        """Update from one throw: `landed` the scene camera's LandedBottle
        (or None: nothing seen), p_W_target the real target and p_W_aim the
        point the throw was planned for (world, m); impact_error_rad: the
        flip error the scene camera saw just before the impact (seen minus
        planned tilt about the flip axis, rad, + over-rotated; None: not
        seen, the fall direction's sign is used instead). Returns what was
        done (also appended to the state's history)."""
        prm, st = self.params, self.state
        rec_spin = None
        if impact_error_rad is not None and np.isfinite(impact_error_rad):
            rec_spin = self._update_spin(float(impact_error_rad))
        d, l = throw_frame_W(p_W_target)
        rec = {'status': getattr(landed, 'status', 'none'), 'aim': 'no landing seen', 'flip': 'no change'}
        if landed is not None and landed.found:
            e = np.asarray(landed.p_W_base, float)[:2] - np.asarray(p_W_aim, float)[:2]
            y = np.array([e @ d[:2], e @ l[:2]])          # landing - aim, throw frame
            rec['landing_minus_aim_m'] = y.tolist()
            rec['landing_error_m'] = float(np.linalg.norm(np.asarray(landed.p_W_base)[:2]
                                                          - np.asarray(p_W_target, float)[:2]))
            if fell_off(landed, prm):
                rec['aim'] = 'not used: it fell off the platform, its rest is not where it landed'
            elif np.linalg.norm(y) > prm.gate_m:
                rec['aim'] = f'rejected: landed {np.linalg.norm(y):.2f} m from the aim (gate {prm.gate_m} m)'
                st['rejected'] += 1
            else:
                b = np.asarray(st['bias_m'], float)
                P = np.asarray(st['bias_var_m2'], float)
                R = prm.landing_noise_std_m ** 2 + float(landed.position_std_m) ** 2
                if not _on_top(landed):
                    R += prm.off_platform_noise_std_m ** 2
                innov = y - b
                if np.any(np.abs(innov) > prm.gate_sigmas * np.sqrt(P + R)):
                    rec['aim'] = (f'rejected: innovation {np.round(innov, 3).tolist()} m beyond '
                                  f'{prm.gate_sigmas} sd')
                    st['rejected'] += 1
                else:
                    K = P / (P + R)
                    step = np.clip(K * innov, -prm.max_aim_step_m, prm.max_aim_step_m)
                    b = np.clip(b + step, -prm.max_aim_m, prm.max_aim_m)
                    P = (1.0 - K) * P / prm.forgetting
                    P = np.minimum(P, prm.prior_aim_std_m ** 2)
                    st['bias_m'], st['bias_var_m2'] = b.tolist(), P.tolist()
                    rec['aim'] = f'bias {np.round(b, 3).tolist()} m (step {np.round(step, 3).tolist()})'
            sign = flip_error_sign(landed, d, prm)
            rec['flip_sign'] = sign
            if rec_spin is not None:
                fell = (landed.status == 'fallen' and (_on_top(landed) or fell_off(landed, prm))
                        and not rec_spin.startswith('rejected'))
                rec['flip'] = rec_spin + (self._step_fall_aim(float(impact_error_rad)) if fell else '')
            elif sign:
                last = st['last_flip_sign']
                if last and sign != last:
                    st['flip_step_rad_s'] = max(0.5 * st['flip_step_rad_s'], prm.min_flip_step_rad_s)
                # under-rotated (-1): too little backflip spin; a backflip turns about -(z x d), so
                # the residual's flip rate (along z x d) goes up to make the arm spin it more.
                w = st['dw_flip_rad_s'] - sign * st['flip_step_rad_s']
                st['dw_flip_rad_s'] = float(np.clip(w, -prm.max_flip_rad_s, prm.max_flip_rad_s))
                st['last_flip_sign'] = sign
                rec['flip'] = (f"{'under' if sign < 0 else 'over'}-rotated: residual change "
                               f"{st['dw_flip_rad_s']:+.3f} rad/s")
        else:
            st['rejected'] += 1
            if rec_spin is not None:
                rec['flip'] = rec_spin
        st['updates'] += 1
        c = self.correction
        rec['correction'] = asdict(c)
        st['history'] = (st['history'] + [rec])[-50:]
        return rec



class LearningStateFileError(ValueError):
    """A learner's state file that cannot be read (bad input to the node)."""


class LearningSession:
    """The executive's learner between throws: a ThrowLearner kept in
    `state_file` (JSON; '' = not persisted, loaded at construction:
    LearningStateFileError, a ValueError, on a bad file), reset on request,
    updated after each ROS throw from the backend's scene-camera views
    (RosBackend.observe_impact / observe_landing)."""

    def __init__(self, state_file: str = ''):
        self.state_file = state_file
        try:
            self.learner = ThrowLearner.load(state_file) if state_file else ThrowLearner()
        except ValueError as e:
            raise LearningStateFileError(f'learning_state_file: {e}') from None

    @property
    def correction(self) -> ThrowCorrection:
        return self.learner.correction

    def _save(self) -> None:
        if self.state_file:
            self.learner.save(self.state_file)

    def reset(self) -> str:
        """Back to zero (saved); returns what to tell the caller."""
        self.learner.reset()
        self._save()
        return 'throw correction reset to zero' + (f' ({self.state_file})' if self.state_file else '')

    def learn_from(self, backend, p_W_target, report, on_no_view=lambda text: None) -> str | None:
        """After a throw that released the bottle (report: ThrowReport with an
        outcome and a planned release): update from the scene camera's views
        of the flight's end and of the landing, never the simulator's truth;
        returns the log line (None when nothing was learned from)."""
        if report is None or report.outcome is None or report.release_planned is None:
            return None
        p_aim = backend.last_aim if backend.last_aim is not None else p_W_target
        impact = backend.observe_impact(p_W_target)
        try:
            landed = backend.observe_landing(p_W_target)
        except PhaseFailed as e:
            on_no_view(f'learning: no view of the landing: {e.reason}')
            landed = None
        upd = self.learner.update(landed, p_W_target, p_aim, None if impact is None else impact['error_rad'])
        self._save()
        seen = 'no landing' if landed is None else landed.message
        return f'learning: saw {seen}; aim {upd["aim"]}; flip {upd["flip"]}'

__all__ = ['LearningSession', 'ThrowCorrection', 'LearningParams', 'learning_params', 'ThrowLearner', 'aim_point', 'flip_error_sign', 'fell_off',
           'throw_frame_W']
