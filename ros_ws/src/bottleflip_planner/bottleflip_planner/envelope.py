"""The planner's envelope: per platform height and azimuth, the interval of
target distances the release stage reaches, measured once by
`bottleflip_planner.envelope_build` and looked up before any NLP so that a
target outside it is refused in milliseconds, naming the nearest reachable
distance there.

No ROS import. A table holds, for each (height, azimuth) cell measured, the
distances the release stage reached (`lo`..`hi`: the nearest and farthest
successes) and the nearest distances beyond them where it failed
(`lo_out`, `hi_out`; the box limit when none failed). The lookup is
conservative, it never refuses a target the planner reached when the table
was built, nor one between two cells that either reached:

* only one-flip targets, with a height inside the table's heights and an
  azimuth inside its azimuths, are decided; any other target goes to the NLP;
* the cells bracketing the target (two heights x two azimuths, or fewer on a
  grid line) are joined: the target is refused only when it is below every
  reaching corner's `lo_out` or beyond every reaching corner's `hi_out` (or
  no corner reached anything), i.e. outside a failure measured on every side.

A table is valid only for the key it was built for (`envelope_key`: the
scenario's robot section (profile, limits, home configuration), bottle,
target platform size and gravity, the release options of planner.yaml's first
attempt and the release residual, and a digest of the release planner's
source files). A table whose key does not match is ignored (the NLP decides,
as without a table); `load_envelope` says why.
"""
from __future__ import annotations

import functools
import glob
import hashlib
import json
import math
import os
from dataclasses import dataclass, field

import numpy as np

FORMAT = 1
PACKAGE = 'bottleflip_planner'
_HERE = os.path.dirname(os.path.abspath(__file__))


class OutsideEnvelope(ValueError):
    """A target outside the planner's measured envelope; the message names
    the target, the reachable interval there and the nearest reachable distance."""

    def __init__(self, message: str, nearest_m: float | None):
        super().__init__(message)
        self.reason = message
        self.nearest_m = nearest_m


@dataclass
class Cell:
    """One (height, azimuth) cell: reached distances lo..hi (None: none
    reached) and the nearest failures beyond them, lo_out < lo, hi_out > hi (m)."""

    lo: float | None
    hi: float | None
    lo_out: float
    hi_out: float
    reached: list = field(default_factory=list)   # every distance reached (m)


@dataclass
class EnvelopeTable:
    """The measured envelope of one scenario/profile/planner settings (`key`)."""

    key: str
    profile: str
    heights_m: list
    azimuths_deg: list
    cells: dict                     # (height_m, azimuth_deg) -> Cell
    meta: dict = field(default_factory=dict)

    # -- lookup ------------------------------------------------------------
    def check(self, p_W_target, flips: int = 1) -> None:
        """Raise OutsideEnvelope when the table proves the target unreachable
        (see the module docstring); return None when it may be reachable or
        the table does not cover it."""
        p = np.asarray(p_W_target, float).reshape(3)
        if flips != 1:
            return
        dist = float(math.hypot(p[0], p[1]))
        az = math.degrees(math.atan2(p[1], p[0]))
        z = float(p[2])
        hs = _bracket(self.heights_m, z)
        azs = _bracket(self.azimuths_deg, az)
        if hs is None or azs is None:
            return
        corners = [self.cells[(h, a)] for h in hs for a in azs]
        reached = [c for c in corners if c.lo is not None]
        where = f'{dist:.2f} m at azimuth {az:.0f} deg, platform height {z:.2f} m'
        if not reached:
            raise OutsideEnvelope(
                f'{where}: no one-flip {"throw (release and swing)" if self.meta.get("stage") == "throw" else "throw"}'
                ' the planner reaches at that azimuth and height '
                f'({self.profile}; {self._nearest_elsewhere(z)})', None)
        # a corner that reached nothing failed at every distance: it widens nothing
        lo_out = min(c.lo_out for c in reached)
        hi_out = max(c.hi_out for c in reached)
        # shown rounded inwards to 1 cm, so the distances named are reached ones
        lo = math.ceil(min(c.lo for c in reached) * 100 - 1e-6) / 100
        hi = math.floor(max(c.hi for c in reached) * 100 + 1e-6) / 100
        reach = "the whole throw's reachable" if self.meta.get('stage') == 'throw' else 'the reachable'
        if dist <= lo_out:
            raise OutsideEnvelope(f'{where} is closer than {reach} {lo:.2f}-{hi:.2f} m there '
                                  f'({self.profile}; nearest reachable: {lo:.2f} m)', lo)
        if dist >= hi_out:
            raise OutsideEnvelope(f'{where} is beyond {reach} {lo:.2f}-{hi:.2f} m there '
                                  f'({self.profile}; nearest reachable: {hi:.2f} m)', hi)

    def check_physical(self, p_W_target, flips: int = 1) -> None:
        """Raise OutsideEnvelope when the physical bound stored with the table
        (meta 'bound_ratio': release/frontier.py's least joint-velocity ratio
        per height and grid distance, cap grasp) rules the target out for
        every release setting: at each bracketing height both grid distances
        around it need more than meta 'bound_skip_above_ratio' of the limits.
        The check for /plan_throw, whose later attempts may reach a little
        beyond the first attempt's envelope (`check`)."""
        br, limit = self.meta.get('bound_ratio'), self.meta.get('bound_skip_above_ratio')
        if flips != 1 or not br or limit is None:
            return
        p = np.asarray(p_W_target, float).reshape(3)
        dist = float(math.hypot(p[0], p[1]))
        az = math.degrees(math.atan2(p[1], p[0]))
        z = float(p[2])
        ratio = {}
        for k, v in br.items():
            h, d = k.split('/')
            ratio[(float(h), float(d))] = float(v)
        heights = sorted({h for h, _ in ratio})
        grid = sorted({d for _, d in ratio})
        hs = _bracket(heights, z)
        if hs is None or not grid[0] <= dist <= grid[-1]:
            return
        ds = _bracket(grid, dist)
        if any(ratio[(h, d)] <= limit for h in hs for d in ds):
            return
        ok = sorted({d for (h, d), v in ratio.items() if h in hs and v <= limit})
        where = f'{dist:.2f} m at azimuth {az:.0f} deg, platform height {z:.2f} m'
        if not ok:
            raise OutsideEnvelope(f'{where}: no one-flip release within {limit:.1%} of the {self.profile} joint '
                                  'velocity limits exists at that height (physical bound, any arm configuration)',
                                  None)
        near = min(ok, key=lambda d: abs(d - dist))
        what = 'beyond' if dist > near else 'closer than'
        raise OutsideEnvelope(f'{where} is {what} what any one-flip release within {limit:.1%} of the '
                              f'{self.profile} joint velocity limits reaches (physical bound: {ok[0]:.2f}-{ok[-1]:.2f} m '
                              f'possible there; nearest possible: {near:.2f} m)', near)

    def certified(self, p_W_target, flips: int = 1) -> bool:
        """True when the table shows the target reached: it lies inside the grid and every
        bracketing (height, azimuth) corner reached its distance (max lo <= distance <= min
        hi over the corners). The inner counterpart of `check`, which refuses only beyond
        measured failures; campaigns draw "targets over the envelope" from this region."""
        if flips != 1:
            return False
        p = np.asarray(p_W_target, float).reshape(3)
        if not np.all(np.isfinite(p)):
            return False
        dist = float(math.hypot(p[0], p[1]))
        az = math.degrees(math.atan2(p[1], p[0]))
        hs = _bracket(self.heights_m, float(p[2]))
        azs = _bracket(self.azimuths_deg, az)
        if hs is None or azs is None:
            return False
        corners = [self.cells[(h, a)] for h in hs for a in azs]
        if any(c.lo is None for c in corners):
            return False
        return max(c.lo for c in corners) - 1e-9 <= dist <= min(c.hi for c in corners) + 1e-9

    def interval(self, height_m: float, azimuth_deg: float):
        """(lo, hi) m reached in the cell (None, None if none), exact grid point only."""
        c = self.cells[(height_m, azimuth_deg)]
        return c.lo, c.hi

    def _nearest_elsewhere(self, z):
        best = None
        for (h, a), c in self.cells.items():
            if c.lo is not None and (best is None or abs(h - z) < abs(best[0] - z)):
                best = (h, a, c)
        if best is None:
            return 'none at any height measured'
        h, a, c = best
        lo, hi = math.ceil(c.lo * 100 - 1e-6) / 100, math.floor(c.hi * 100 + 1e-6) / 100
        return f'nearest: {lo:.2f}-{hi:.2f} m at height {h:.2f} m, azimuth {a:.0f} deg'

    # -- files ---------------------------------------------------------------
    def to_dict(self) -> dict:
        return {'format': FORMAT, 'key': self.key, 'profile': self.profile,
                'heights_m': self.heights_m, 'azimuths_deg': self.azimuths_deg,
                'cells': [{'height_m': h, 'azimuth_deg': a, 'lo': c.lo, 'hi': c.hi,
                           'lo_out': c.lo_out, 'hi_out': c.hi_out, 'reached': c.reached}
                          for (h, a), c in sorted(self.cells.items())],
                'meta': self.meta}

    @staticmethod
    def from_dict(d: dict) -> 'EnvelopeTable':
        if d.get('format') != FORMAT:
            raise ValueError(f"envelope table format {d.get('format')!r}, expected {FORMAT}")
        cells = {(float(c['height_m']), float(c['azimuth_deg'])):
                 Cell(c['lo'], c['hi'], float(c['lo_out']), float(c['hi_out']), list(c.get('reached', [])))
                 for c in d['cells']}
        t = EnvelopeTable(d['key'], d['profile'], [float(h) for h in d['heights_m']],
                          [float(a) for a in d['azimuths_deg']], cells, d.get('meta', {}))
        missing = [(h, a) for h in t.heights_m for a in t.azimuths_deg if (h, a) not in cells]
        if missing:
            raise ValueError(f'envelope table misses cells {missing[:3]}')
        return t

    def save(self, path: str) -> str:
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        with open(path, 'w') as f:
            json.dump(self.to_dict(), f, indent=1)
        return path


def _bracket(grid, x, tol=1e-9):
    """The grid values bracketing x (one if x is on the grid), None outside."""
    g = sorted(grid)
    if x < g[0] - tol or x > g[-1] + tol:
        return None
    for v in g:
        if abs(v - x) <= tol:
            return [v]
    for a, b in zip(g, g[1:]):
        if a < x < b:
            return [a, b]
    return None


# -- the key ---------------------------------------------------------------------
RELEASE_SOURCES = ('arm_nlp.py', 'flight_nlp.py', 'flight.py', 'landing.py', 'reach.py', 'residual.py',
                   'bound_seeds.py', 'frontier.py')


def files_digest(root: str, names) -> str:
    """Digest of source files `names` (paths relative to `root`, names included):
    the part of a cached table's key that makes it stale when its code changes."""
    h = hashlib.sha256()
    for name in names:
        with open(os.path.join(root, name), 'rb') as f:
            h.update(name.encode() + b'\0' + f.read())
    return h.hexdigest()[:16]


@functools.lru_cache(maxsize=1)
def source_digest() -> str:
    """Digest of the release planner's source files (a change makes tables stale)."""
    return files_digest(os.path.join(_HERE, 'release'), RELEASE_SOURCES)


def _rigid_bottle_key(bottle) -> str:
    """The bottle's content key without its `water` section: the water model is
    the simulator's alone (the planner plans with the bottle's rigid totals),
    so a table holds for any water model and fill (the key of the bottle as it
    was before the water section existed)."""
    return bottle.key_without('water')


def envelope_key(scenario, config) -> str:
    """Content key of what the release stage's reach depends on (module docstring)."""
    a0 = config.attempts[0]
    data = {'format': FORMAT, 'robot': scenario.robot.key(), 'bottle': _rigid_bottle_key(scenario.bottle),
            'platform': list(scenario.target_platform.size_xyz), 'gravity': scenario.sim.gravity_m_s2,
            'release_options': {k: float(v) for k, v in sorted(a0.release_options().items())},
            'residual': [float(v) for v in config.release_residual.as_vector()],
            'source': source_digest()}
    text = json.dumps(data, sort_keys=True, separators=(',', ':'))
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def package_data_dir(name: str) -> str:
    """config/<name> of the package: beside the source tree (as
    config_files.packaged_config_path), else the install space's share/."""
    src = os.path.join(_HERE, '..', 'config', name)
    if os.path.isdir(src):
        return os.path.realpath(src)
    try:
        from ament_index_python.packages import get_package_share_directory
        return os.path.join(get_package_share_directory(PACKAGE), 'config', name)
    except Exception:  # noqa: BLE001 - ament index absent outside a ROS environment
        return os.path.realpath(src)


def cache_subdir(name: str) -> str:
    """$BOTTLEFLIP_CACHE_DIR/<name> (default ~/.cache/bottleflip/<name>)."""
    base = os.environ.get('BOTTLEFLIP_CACHE_DIR') or os.path.join(os.path.expanduser('~'), '.cache',
                                                                   'bottleflip')
    return os.path.join(base, name)


def packaged_dir() -> str:
    """config/envelope of the package."""
    return package_data_dir('envelope')


def cache_dir() -> str:
    """Where tables built for other settings go: $BOTTLEFLIP_CACHE_DIR/envelope
    (default ~/.cache/bottleflip/envelope)."""
    return cache_subdir('envelope')


def load_envelope(scenario, config, directories=None, stage: str = 'release'):
    """(EnvelopeTable or None, message): the table whose key matches this
    scenario/profile/planner settings, searched in `directories` (default:
    the packaged config/envelope, then cache_dir(); for stage 'throw' the
    throw tables' config/throw_envelope and cache dir). None with the reason
    when there is none or every candidate is stale."""
    if stage == 'throw':
        key = throw_envelope_key(scenario, config)
        default_dirs = [package_data_dir(THROW_DIR), cache_subdir(THROW_DIR)]
        build = f'python bench/build_throw_envelope.py --profile {scenario.profile_name}'
        what = 'whole-throw envelope table'
    else:
        key = envelope_key(scenario, config)
        default_dirs = [packaged_dir(), cache_dir()]
        build = f'python bench/build_envelope.py --profile {scenario.profile_name}'
        what = 'envelope table'
    dirs = default_dirs if directories is None else list(directories)
    stale = []
    for d in dirs:
        for path in sorted(glob.glob(os.path.join(d, '*.json'))):
            try:
                with open(path) as f:
                    raw = json.load(f)
                if raw.get('profile') != scenario.profile_name:
                    continue
                if raw.get('key') != key:
                    stale.append(os.path.basename(path))
                    continue
                return EnvelopeTable.from_dict(raw), f'{what} {path} (key {key})'
            except (OSError, ValueError, KeyError, TypeError) as e:
                stale.append(f'{os.path.basename(path)} ({e})')
    why = f'no {what} for key {key} (profile {scenario.profile_name})'
    if stale:
        why += f'; stale or unreadable: {", ".join(stale)}'
    nlp = 'the release NLP' if stage != 'throw' else 'the NLPs'
    return None, why + f': targets are checked by {nlp} alone (build one: {build})'


# -- the whole throw's envelope ------------------------------------------------------
# The distances /plan_throw reaches (release and swing, every attempt of planner.yaml,
# from the default start), measured by envelope_build.build_throw_envelope: narrower
# than the release stage's (the swing fails near 1.5-1.9 m), so that /plan_throw and
# the executive's target check refuse in milliseconds what the planner would spend
# 20-30 s failing to plan.
THROW_DIR = 'throw_envelope'
THROW_SOURCES = ('release/arm_nlp.py', 'release/flight_nlp.py', 'release/flight.py', 'release/landing.py',
                 'release/reach.py', 'release/residual.py', 'release/water_flight.py', 'swing/swing_nlp.py',
                 'swing/collision_model.py', 'swing/grasp_wrench.py', 'swing/flight_clearance.py',
                 'kinematics/casadi_fk.py', 'kinematics/ik.py', 'throw_planner.py')


def throw_envelope_key(scenario, config) -> str:
    """Content key of what /plan_throw's reach depends on: the release table's key, the
    gripper, both platforms, the floor, every planner.yaml throw setting the NLP path uses
    and a digest of the release, swing, kinematics and throw planner sources."""
    sc = scenario
    data = {'format': FORMAT, 'release_key': envelope_key(scenario, config), 'gripper': sc.gripper.key(),
            'start_platform': sc.start_platform.key(), 'target_platform': sc.target_platform.key(),
            'floor': sc.floor.key(), 'attempts': [repr(a) for a in config.attempts],
            'swing_cpu': config.swing_max_cpu_time_s, 'budget_s': config.max_plan_time_s,
            'release_configuration': config.release_configuration,
            'warm_start_other_heights': config.release_warm_start_other_heights,
            'skip_flipped': config.skip_flipped_releases, 'headroom': [config.headroom_velocity_fraction,
                                                                       config.headroom_retry],
            'source': files_digest(_HERE, THROW_SOURCES)}
    text = json.dumps(data, sort_keys=True, separators=(',', ':'), default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def table_path(directory: str, scenario, key: str) -> str:
    return os.path.join(directory, f'{scenario.profile_name}-{key}.json')


__all__ = ['EnvelopeTable', 'Cell', 'OutsideEnvelope', 'envelope_key', 'load_envelope', 'packaged_dir',
           'cache_dir', 'source_digest', 'table_path', 'throw_envelope_key', 'THROW_DIR']
