"""The planner settings (config/planner.yaml) as typed, validated data.

One file holds each planner limit once: the target limits, the release
residual, and the release attempts of /plan_throw with their options. The
packaged file is loaded once (`default_planner_config()`); a user's file
(`load_planner_config(path)`, the planner node's `planner_config` parameter)
is merged over it, so it only needs the keys it changes. An unknown key, a
missing one or a wrong type is an error (PlannerConfigError) that names it.
No ROS import.
"""
from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass, replace

import yaml

from bottleflip_core import config_files as _config_files
from bottleflip_core.config_files import merge_mappings

from bottleflip_core.targets import TargetLimits
from bottleflip_planner.release.residual import FIELDS as RESIDUAL_FIELDS
from bottleflip_planner.release.residual import ReleaseResidual

CONFIG_NAME = 'planner.yaml'


class PlannerConfigError(ValueError):
    """A planner settings file is malformed; the message names the key."""


@dataclass(frozen=True)
class ThrowAttempt:
    """One release setting /plan_throw tries: the arm-aware release NLP's
    options (velocity fraction of the joint limits at release; flip margin and
    impact bias in rad, None = the NLP's defaults) and the swing's velocity
    fraction."""

    name: str
    release_velocity_fraction: float
    swing_velocity_fraction: float
    flip_margin_rad: float | None = None
    impact_bias_rad: float | None = None
    robust_aim: bool = False       # release/robust_aim.py: the aim with the largest margin under the scatter

    def release_options(self) -> dict:
        """Options for release.arm_nlp.plan_release_arm (only those set)."""
        out = {'velocity_fraction': self.release_velocity_fraction}
        if self.flip_margin_rad is not None:
            out['flip_margin_rad'] = self.flip_margin_rad
        if self.impact_bias_rad is not None:
            out['impact_bias_rad'] = self.impact_bias_rad
        if self.robust_aim:
            out['robust_aim'] = True
        return out


@dataclass(frozen=True)
class PlannerConfig:
    targets: TargetLimits
    release_residual: ReleaseResidual
    attempts: tuple            # of ThrowAttempt, in the order tried
    max_plan_time_s: float     # wall-time budget of one /plan_throw, s
    # CPU-time budget of one IPOPT solve of the swing, s (None = SwingOptions' default)
    swing_max_cpu_time_s: float | None = None
    # Release configuration of the swing: 'search' (global IK search, reach.py) or
    # 'local' (the release NLP's configuration refined locally; swing_nlp.SwingOptions)
    release_configuration: str = 'search'
    # A platform height new to the release NLP: warm-started from the nearest solved
    # height (True) or from canonical targets solved there first (False; arm_nlp.py)
    release_warm_start_other_heights: bool = False
    # A bottle new to the release NLP (an identified one): warm-started from the first
    # bottle's solutions at that height (True) or from its own canonical warm-up (False)
    release_warm_start_from_first_bottle: bool = True
    # The fast path (plan_library.py): a library throw deformed onto the target and
    # verified, the NLP the fallback; off, or no matching library: the NLP alone
    plan_library: bool = False
    # At most this many deformed library throws (the nearest entries first) are verified
    # before the fast path gives up and the NLP plans
    plan_library_max_checks: int = 3
    # A release whose arm is the shoulder-flipped twin (base joint turned away from the
    # target) is skipped without a swing solve: the next attempt is tried
    # (throw_planner.flipped_release)
    skip_flipped_releases: bool = True
    # When every attempt failed, those whose swing failed are planned once more with their
    # release at this fraction of the joint velocity limits (when below their own), so the
    # swing gets the headroom (throw_planner.plan_throw; None: no retry)
    headroom_velocity_fraction: float | None = None
    # Where that retry runs: 'last' (after every attempt has failed) or 'next' (right
    # after the attempt whose swing failed, before the next attempt)
    headroom_retry: str = 'last'
    # The grasp's motion near the bottle (planner.yaml `grasp`: GraspOptions fields as
    # (name, value) pairs; empty = grasp_plan.GraspOptions' defaults)
    grasp_options: tuple = ()
    source: str = ''           # the file(s) it came from

    def grasp_call_options(self, p_W_target=None) -> dict | None:
        """Options of grasp.plan_grasp (None: its defaults); p_W_target: the throw's
        target (world, m), which a tilted grasp leans towards (grasp_family.tilt_for_target;
        None: the configured tilt as it is)."""
        out = dict(self.grasp_options)
        if out.get('tilt_rad') and p_W_target is not None:
            from bottleflip_planner.grasp.grasp_family import tilt_for_target
            out['tilt_rad'] = tilt_for_target(out['tilt_rad'], p_W_target)
        return out or None

    def grasp_site(self, scenario) -> tuple:
        """(TCP height on the bottle axis m, tilt about the pad normal rad) of the
        grasp the `grasp` section plans (grasp_plan.GraspOptions: tcp_below_cap_top_m,
        tilt_rad; unset: the defaults, the top-down grasp at 0.18 m)."""
        from bottleflip_planner.grasp.grasp_plan import GraspOptions
        g = dict(self.grasp_options)
        below = float(g.get('tcp_below_cap_top_m', GraspOptions.tcp_below_cap_top_m))
        return scenario.bottle.cap_top_z_m - below, float(g.get('tilt_rad', 0.0))

    def grasp_release_options(self, scenario, p_W_target=None) -> dict:
        """The release NLP's grasp options for the configured grasp before it is
        made (the target check): grasp_family.grasp_release_options of its X_GB
        ({} for the top-down grasp), the tilt leaning towards p_W_target when given."""
        from bottleflip_planner.grasp import grasp_family as GF
        h, tilt = self.grasp_site(scenario)
        if p_W_target is not None:
            tilt = GF.tilt_for_target(tilt, p_W_target)
        return GF.grasp_release_options(GF.X_GB(GF.GraspSite('cap', h, tilt)))

    def release_call_options(self, attempt) -> dict:
        """Options of release.arm_nlp.plan_release_arm for `attempt` (a ThrowAttempt):
        its release options, the residual, the target limits, the warm-start setting."""
        out = {**attempt.release_options(), 'release_residual': self.release_residual,
               'target_limits': self.targets}
        if self.release_warm_start_other_heights:
            out['warm_start_other_heights'] = True
        if not self.release_warm_start_from_first_bottle:
            out['warm_start_from_first_bottle'] = False
        return out

    def with_overrides(self, min_target_distance_m: float | None = None,
                       max_target_distance_m: float | None = None,
                       max_plan_time_s: float | None = None) -> 'PlannerConfig':
        """A copy with the planner node's parameter overrides (None = keep);
        raises PlannerConfigError on a bad value."""
        t = self.targets
        try:
            t = replace(t, min_distance_m=t.min_distance_m if min_target_distance_m is None
                        else float(min_target_distance_m),
                        max_distance_m=t.max_distance_m if max_target_distance_m is None
                        else float(max_target_distance_m))
        except ValueError as e:
            raise PlannerConfigError(str(e)) from None
        budget = self.max_plan_time_s if max_plan_time_s is None else float(max_plan_time_s)
        if not (math.isfinite(budget) and budget > 0):
            raise PlannerConfigError(f'max_plan_time_s: must be > 0, got {budget}')
        return replace(self, targets=t, max_plan_time_s=budget)


# The schema: key -> (type, required). Angles are degrees in the file.
_TARGET_KEYS = {'min_distance_m': (float, True), 'max_distance_m': (float, True),
                'max_azimuth_deg': (float, True), 'min_height_m': (float, True), 'max_height_m': (float, True)}
_RESIDUAL_KEYS = {k: (float, True) for k in RESIDUAL_FIELDS}
_THROW_KEYS = {'max_plan_time_s': (float, True), 'attempts': (list, True), 'swing_max_cpu_time_s': (float, False),
               'release_configuration': (str, False), 'release_warm_start_other_heights': (bool, False),
               'release_warm_start_from_first_bottle': (bool, False),
               'plan_library': (bool, False), 'plan_library_max_checks': (int, False),
               'skip_flipped_releases': (bool, False),
               'headroom_velocity_fraction': (float, False), 'headroom_retry': (str, False)}
RELEASE_CONFIGURATIONS = ('search', 'local')
HEADROOM_RETRY_PLACES = ('last', 'next')
_ATTEMPT_KEYS = {'name': (str, True), 'release_velocity_fraction': (float, True),
                 'swing_velocity_fraction': (float, True), 'flip_margin_deg': (float, False),
                 'impact_bias_deg': (float, False), 'robust_aim': (bool, False)}
# grasp: the motion near the bottle (grasp_plan.GraspOptions), peak TCP speeds in m/s
_GRASP_KEYS = {'descent_speed_m_s': (float, False), 'lift_speed_m_s': (float, False),
               # the grasp's tilt about the pad normal (rad) and depth (grasp_family, issue 12)
               'tilt_rad': (float, False), 'tcp_below_cap_top_m': (float, False)}
_GRASP_SPEED_MAX_M_S = 1.0
_SECTIONS = {'targets': _TARGET_KEYS, 'release_residual': _RESIDUAL_KEYS, 'throw': _THROW_KEYS,
             'grasp': _GRASP_KEYS}
_OPTIONAL_SECTIONS = ('grasp',)


def packaged_config_path() -> str:
    """Path of the packaged planner.yaml (source tree or install space)."""
    path = _config_files.packaged_config_path('bottleflip_planner', __file__, CONFIG_NAME)
    if path is None:
        raise FileNotFoundError(f'{CONFIG_NAME} not found next to bottleflip_planner')
    return path


@functools.lru_cache(maxsize=1)
def default_planner_config() -> PlannerConfig:
    """The packaged settings, loaded once per process."""
    return load_planner_config()


def load_planner_config(path: str | None = None) -> PlannerConfig:
    """The packaged planner.yaml, with the file `path` (if given) merged over
    it (mappings merged key by key, the attempts list replaced whole).
    Raises PlannerConfigError naming the bad key."""
    base = packaged_config_path()
    raw = _read(base)
    source = base
    if path:
        if not os.path.isfile(path):
            raise PlannerConfigError(f'planner config file not found: {path}')
        raw = merge_mappings(raw, _read(path))
        source = f'{base} + {path}'
    return parse_planner_config(raw, source)


def parse_planner_config(raw, source: str = '<dict>') -> PlannerConfig:
    """Typed PlannerConfig from the YAML's dictionary; raises PlannerConfigError."""
    _check_mapping(raw, {k: (dict, k not in _OPTIONAL_SECTIONS) for k in _SECTIONS}, '', source)
    for section, keys in _SECTIONS.items():
        if section in raw and raw[section] is not None:
            _check_mapping(raw[section], keys, f'{section}.', source)
    grasp = {k: float(v) for k, v in (raw.get('grasp') or {}).items() if v is not None}
    for k, v in grasp.items():
        if not 0.0 < v <= _GRASP_SPEED_MAX_M_S:
            raise PlannerConfigError(f'{source}: grasp.{k}: {v} not in (0, {_GRASP_SPEED_MAX_M_S}] m/s')
    t = raw['targets']
    try:
        limits = TargetLimits(min_distance_m=float(t['min_distance_m']), max_distance_m=float(t['max_distance_m']),
                              max_azimuth_rad=math.radians(float(t['max_azimuth_deg'])),
                              min_height_m=float(t['min_height_m']), max_height_m=float(t['max_height_m']))
        residual = ReleaseResidual(**{k: float(raw['release_residual'][k]) for k in RESIDUAL_FIELDS})
    except ValueError as e:
        raise PlannerConfigError(f'{source}: {e}') from None
    throw = raw['throw']
    if not throw['attempts']:
        raise PlannerConfigError(f'{source}: throw.attempts: needs at least one attempt')
    attempts = []
    for i, a in enumerate(throw['attempts']):
        where = f'throw.attempts[{i}].'
        _check_mapping(a, _ATTEMPT_KEYS, where, source)
        for k in ('release_velocity_fraction', 'swing_velocity_fraction'):
            if not 0.0 < a[k] <= 1.0:
                raise PlannerConfigError(f'{source}: {where}{k}: {a[k]} not in (0, 1]')
        deg = {k: (None if a.get(k) is None else math.radians(float(a[k])))
               for k in ('flip_margin_deg', 'impact_bias_deg')}
        attempts.append(ThrowAttempt(name=a['name'], release_velocity_fraction=float(a['release_velocity_fraction']),
                                     swing_velocity_fraction=float(a['swing_velocity_fraction']),
                                     flip_margin_rad=deg['flip_margin_deg'], impact_bias_rad=deg['impact_bias_deg'],
                                     robust_aim=bool(a.get('robust_aim', False))))
    names = [a.name for a in attempts]
    if len(set(names)) != len(names):
        raise PlannerConfigError(f'{source}: throw.attempts: names must be unique, got {names}')
    budget = float(throw['max_plan_time_s'])
    cpu = throw.get('swing_max_cpu_time_s')
    for k, v in (('max_plan_time_s', budget), ('swing_max_cpu_time_s', cpu)):
        if v is not None and not v > 0:
            raise PlannerConfigError(f'{source}: throw.{k}: must be > 0, got {v}')
    headroom = throw.get('headroom_velocity_fraction')
    if headroom is not None and not 0.0 < headroom <= 1.0:
        raise PlannerConfigError(f'{source}: throw.headroom_velocity_fraction: {headroom} not in (0, 1]')
    retry_place = throw.get('headroom_retry') or 'last'
    if retry_place not in HEADROOM_RETRY_PLACES:
        raise PlannerConfigError(f'{source}: throw.headroom_retry: {retry_place!r} not one of '
                                 f'{list(HEADROOM_RETRY_PLACES)}')
    max_checks = throw.get('plan_library_max_checks', 3)
    if isinstance(max_checks, bool) or not 1 <= max_checks <= 50:
        raise PlannerConfigError(f'{source}: throw.plan_library_max_checks: {max_checks!r} not an integer in 1..50')
    conf = throw.get('release_configuration') or 'search'
    if conf not in RELEASE_CONFIGURATIONS:
        raise PlannerConfigError(f'{source}: throw.release_configuration: {conf!r} not one of '
                                 f'{list(RELEASE_CONFIGURATIONS)}')
    return PlannerConfig(targets=limits, release_residual=residual, attempts=tuple(attempts),
                         max_plan_time_s=budget, swing_max_cpu_time_s=None if cpu is None else float(cpu),
                         release_configuration=conf,
                         release_warm_start_other_heights=bool(throw.get('release_warm_start_other_heights') or False),
                         release_warm_start_from_first_bottle=bool(throw.get('release_warm_start_from_first_bottle',
                                                                            True)),
                         plan_library=bool(throw.get('plan_library') or False),
                         plan_library_max_checks=max_checks,
                         skip_flipped_releases=bool(throw.get('skip_flipped_releases', True)),
                         headroom_velocity_fraction=None if headroom is None else float(headroom),
                         headroom_retry=retry_place,
                         grasp_options=tuple(sorted(grasp.items())), source=source)


def _check_mapping(d, keys: dict, prefix: str, source: str) -> None:
    """Unknown, missing and wrongly typed keys of one mapping, named with their path."""
    what = prefix[:-1] or 'top level'
    if not isinstance(d, dict):
        raise PlannerConfigError(f'{source}: {what}: must be a mapping, got {type(d).__name__}')
    unknown = sorted(set(d) - set(keys))
    if unknown:
        raise PlannerConfigError(f'{source}: unknown key {prefix}{unknown[0]} (known: {sorted(keys)})')
    for k, (typ, required) in keys.items():
        if k not in d or d[k] is None:
            if required:
                raise PlannerConfigError(f'{source}: missing key {prefix}{k}')
            continue
        v = d[k]
        ok = (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)) if typ is float \
            else isinstance(v, typ)
        if not ok:
            raise PlannerConfigError(f'{source}: {prefix}{k}: must be a {"finite number" if typ is float else typ.__name__}, '
                                     f'got {v!r}')


def _read(path: str) -> dict:
    try:
        with open(path) as f:
            raw = yaml.safe_load(f)
    except yaml.YAMLError as e:
        raise PlannerConfigError(f'{path}: not valid YAML: {e}') from None
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise PlannerConfigError(f'{path}: top level must be a mapping')
    return raw


__all__ = ['PlannerConfig', 'PlannerConfigError', 'ThrowAttempt', 'default_planner_config',
           'load_planner_config', 'parse_planner_config', 'packaged_config_path']
