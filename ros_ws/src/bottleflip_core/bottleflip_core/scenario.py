"""The scenario: the world described as data (one YAML file), loaded once, typed.

`load_scenario()` reads config/default_scenario.yaml, merges a user's partial
file and an overrides mapping over it, and builds a frozen `Scenario` of one
dataclass per section (robot, gripper, bottle, start/target platform, floor,
camera, scene_camera, sim, success). Every value has ONE default: its line in
default_scenario.yaml (which also says why it has that value); the classes
here declare names, types and units but repeat no value. An unknown key, a
missing key or a wrong type is a `ScenarioError` naming the dotted path
(``bottle.mas_kg: unknown key (known: mass_kg, ...)``).

Units are in the field names (SI: m, kg, s, N, rad; `_deg` where degrees).
Exceptions the YAML keeps for brevity: positions `xyz`/`center_xyz`/`size_xyz`
are m, `rpy` and `home_q` are rad, camera intrinsics and sizes are pixels,
friction coefficients and `sim.rate` (real-time factor) are dimensionless.
Frames: world W at the robot base, z up (REP 103); bottle frame B at the base
disc centre, z_B along the bottle axis.

No ROS import: the simulator, planner, perception and campaigns all read it.
"""
from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import math
import numbers
import os
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import yaml

from bottleflip_core.config_files import merge_mappings, packaged_config_path

ARM_JOINT_NAMES = [f'lbr_iiwa_joint_{i}' for i in range(1, 8)]
FINGER_JOINT_NAMES = ['wsg_finger_left_joint', 'wsg_finger_right_joint']


def default_scenario_path() -> str:
    """Path of the packaged default scenario (source tree or install space)."""
    path = packaged_config_path('bottleflip_core', __file__, 'default_scenario.yaml')
    if path is None:
        raise FileNotFoundError('default_scenario.yaml not found next to bottleflip_core')
    return path


class ScenarioError(ValueError):
    """A scenario file or override is malformed; the message names the field.

    `path` is the dotted field path (e.g. 'bottle.mass_kg', '' for the whole
    file) and `reason` what is wrong with it; str(error) is 'path: reason'."""

    def __init__(self, message: str, *, path: str = '', reason: str = ''):
        super().__init__(message)
        self.path = path
        self.reason = reason or message

    @classmethod
    def at(cls, path: str, reason: str) -> 'ScenarioError':
        """The error for field `path` (dotted; '' = the whole scenario)."""
        return cls(f'{path}: {reason}' if path else reason, path=path, reason=reason)

    def under(self, prefix: str) -> 'ScenarioError':
        """The same error seen from the enclosing section `prefix`."""
        if not self.path:
            path = prefix
        elif self.path.startswith('['):
            path = prefix + self.path
        else:
            path = f'{prefix}.{self.path}'
        return ScenarioError.at(path, self.reason)


# ---------------------------------------------------------------------------
# Typed-section machinery: conversion and checking of one field value.
# ---------------------------------------------------------------------------
def _vector(length: int):
    """A field holding exactly `length` numbers (stored as a tuple of floats)."""
    return field(metadata={'length': length})


def _describe(value: Any) -> str:
    return repr(value) if not isinstance(value, Mapping) else 'a mapping'


def _number(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ScenarioError.at('', f'expected a number, got {_describe(value)}')
    v = float(value)
    if not math.isfinite(v):
        raise ScenarioError.at('', f'expected a finite number, got {value!r}')
    return v


def _coerce(hint: Any, value: Any, meta: Mapping) -> Any:
    """`value` converted to the field type `hint`; ScenarioError (path relative
    to the field) if it does not fit."""
    origin = typing.get_origin(hint)
    if hint is float:
        return _number(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise ScenarioError.at('', f'expected an integer, got {_describe(value)}')
        return int(value)
    if hint is bool:
        if not isinstance(value, (bool, np.bool_)):
            raise ScenarioError.at('', f'expected true or false, got {_describe(value)}')
        return bool(value)
    if hint is str:
        if not isinstance(value, str):
            raise ScenarioError.at('', f'expected a string, got {_describe(value)}')
        return value
    if origin is tuple:                                   # tuple[float, ...]
        n = meta.get('length')
        if isinstance(value, (str, bytes, Mapping)) or not isinstance(
                value, (list, tuple, np.ndarray)):
            raise ScenarioError.at('', f'expected a list of {n} numbers, got {_describe(value)}')
        items = list(value)
        if n is not None and len(items) != n:
            raise ScenarioError.at('', f'expected {n} numbers, got {len(items)}')
        out = []
        for i, v in enumerate(items):
            try:
                out.append(_number(v))
            except ScenarioError as e:
                raise e.under(f'[{i}]') from None
        return tuple(out)
    if isinstance(hint, type) and issubclass(hint, _Section):
        if isinstance(value, hint):
            return value
        return hint.from_dict(value)
    if origin is dict:                                    # dict[str, Section] or dict[str, Any]
        if not isinstance(value, Mapping):
            raise ScenarioError.at('', f'expected a mapping, got {_describe(value)}')
        item_hint = typing.get_args(hint)[1]
        if item_hint is Any:                              # pass-through, untyped
            return copy.deepcopy(dict(value))
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise ScenarioError.at('', f'expected names as keys, got {k!r}')
            try:
                out[k] = _coerce(item_hint, v, {})
            except ScenarioError as e:
                raise e.under(k) from None
        return out
    raise TypeError(f'scenario.py: unsupported field type {hint!r}')  # programming error


def _plain(value: Any) -> Any:
    """YAML/JSON form of a field value: sections -> dicts, tuples -> lists."""
    if isinstance(value, _Section):
        return value.to_dict()
    if isinstance(value, tuple):
        return list(value)
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


_HINTS: dict = {}   # section class -> resolved field type hints


class _Section:
    """Base of the scenario sections: frozen dataclasses built strictly from a
    mapping (unknown, missing or mistyped keys raise ScenarioError naming the
    field), with `to_dict()` and a content `key()`."""

    @classmethod
    def _hints(cls) -> dict:
        if cls not in _HINTS:
            _HINTS[cls] = typing.get_type_hints(cls)
        return _HINTS[cls]

    @classmethod
    def field_names(cls) -> list[str]:
        """The section's keys, in declaration order."""
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def from_dict(cls, data: Any):
        """The section from a mapping holding exactly its keys (optional ones may be absent)."""
        if not isinstance(data, Mapping):
            raise ScenarioError.at('', f'expected a mapping, got {_describe(data)}')
        known = cls.field_names()
        for k in data:
            if k not in known:
                raise ScenarioError.at(str(k), f"unknown key (known: {', '.join(known)})")
        for f in dataclasses.fields(cls):
            required = (f.default is dataclasses.MISSING
                        and f.default_factory is dataclasses.MISSING)
            if required and f.name not in data:
                raise ScenarioError.at(f.name, 'missing')
        return cls(**data)

    def __post_init__(self) -> None:
        hints = self._hints()
        for f in dataclasses.fields(self):
            try:
                v = _coerce(hints[f.name], getattr(self, f.name), f.metadata)
            except ScenarioError as e:
                raise e.under(f.name) from None
            object.__setattr__(self, f.name, v)
        self._check()

    def _check(self) -> None:
        """Range checks across fields (override); raise ScenarioError.at(field, ...)."""

    def _positive(self, name: str) -> None:
        v = getattr(self, name)
        if not v > 0:
            raise ScenarioError.at(name, f'must be a positive number, got {v!r}')

    def to_dict(self) -> dict:
        """Plain nested dict/list form (YAML/JSON ready); from_dict(to_dict()) == self."""
        return {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self)}

    def key(self) -> str:
        """Stable content key (hex digest of the canonical JSON form): equal for
        equal contents, across processes; for caches and records."""
        k = self.__dict__.get('_key')
        if k is None:
            k = self.key_without()
            object.__setattr__(self, '_key', k)
        return k

    def key_without(self, *fields: str) -> str:
        """key() of the contents without the top-level `fields`: for a cache
        that does not depend on them."""
        d = self.to_dict()
        for f in fields:
            d.pop(f, None)
        text = json.dumps(d, sort_keys=True, separators=(',', ':'))
        return hashlib.sha256(text.encode()).hexdigest()[:20]

    def __hash__(self) -> int:
        return hash(self.key())

    def replace(self, **changes):
        """A copy with fields changed (validated like a loaded one)."""
        known = self.field_names()
        for k in changes:
            if k not in known:
                raise ScenarioError.at(k, f"unknown key (known: {', '.join(known)})")
        return dataclasses.replace(self, **changes)


def _section(cls):
    """Decorator: a frozen dataclass section hashed by its content key."""
    cls = dataclass(frozen=True, eq=True, kw_only=True)(cls)
    cls.__hash__ = _Section.__hash__  # dataclass(frozen) would hash the (unhashable) dict fields
    return cls


# ---------------------------------------------------------------------------
# The sections (values: config/default_scenario.yaml)
# ---------------------------------------------------------------------------
@_section
class RobotProfile(_Section):
    """Datasheet limits of one arm variant, applied to PyBullet's iiwa geometry."""

    velocity_limits_deg_s: tuple[float, ...] = _vector(7)   # per joint, deg/s
    torque_limits_nm: tuple[float, ...] = _vector(7)        # per joint, N m


@_section
class RobotSpec(_Section):
    """The arm: base position (world, m), start configuration, limits."""

    profile: str                                            # key of `profiles`
    base_xyz: tuple[float, ...] = _vector(3)                # robot base in world, m
    home_q: tuple[float, ...] = _vector(7)                  # start configuration, rad
    profiles: dict[str, RobotProfile]                       # name -> limits
    acceleration_limits_rad_s2: tuple[float, ...] = _vector(7)

    def _check(self) -> None:
        if not self.profiles:
            raise ScenarioError.at('profiles', 'needs at least one profile')
        if self.profile not in self.profiles:
            raise ScenarioError.at('profile', f"unknown profile '{self.profile}' "
                                              f"(known: {', '.join(sorted(self.profiles))})")

    @property
    def active_profile(self) -> RobotProfile:
        """Limits of the profile in use."""
        return self.profiles[self.profile]


@_section
class GripperSpec(_Section):
    """WSG 50 parallel gripper with rubber pads."""

    max_force_n: float
    max_width_m: float                 # finger opening, m
    speed_m_s: float                   # opening speed, both fingers together, m/s
    grip_force_n: float                # force used for a throw grasp, N
    pad_friction: float                # Coulomb coefficient, pad on cap
    pad_spinning_friction: float       # PyBullet torsional coefficient, m
    pad_friction_anchor: bool          # PyBullet friction anchors on the pads
    pad_contact_reset: bool            # drop the pads' cached contacts when they open and before a held motion (sim/world.py)
    mass_kg: float                     # gripper with camera
    release_latency_s: float           # open command -> bottle free of the pads, s

    def _check(self) -> None:
        if not 0 < self.grip_force_n <= self.max_force_n:
            raise ScenarioError.at('grip_force_n', f'must be in (0, {self.max_force_n}] N')
        self._positive('speed_m_s')


WATER_MODELS = ('rigid', 'slosh')


@_section
class WaterSpec(_Section):
    """The water in the bottle (simulator only: planner and perception use the
    bottle's rigid totals). `rigid`: the water is part of the one rigid body.
    `slosh`: the water is a second body, a point mass on a damped prismatic
    joint along z_B inside the body cylinder (bottleflip_sim/slosh.py); the
    bottle's mass_kg, com_z_m (water settled low) and inertia_com_kg_m2 stay
    the totals, so only how much of the mass can move depends on the fill."""

    model: str                         # rigid | slosh
    fill_fraction: float               # share of the body cylinder's volume filled with water
    density_kg_m3: float
    damping_time_s: float              # slosh: water mass / viscous damping coefficient, s

    def _check(self) -> None:
        if self.model not in WATER_MODELS:
            raise ScenarioError.at('model', f"unknown water model '{self.model}' (known: {', '.join(WATER_MODELS)})")
        if not 0.0 < self.fill_fraction < 1.0:
            raise ScenarioError.at('fill_fraction', f'must be in (0, 1), got {self.fill_fraction!r}')
        self._positive('density_kg_m3')
        self._positive('damping_time_s')


@_section
class BottleSpec(_Section):
    """The bottle, in its frame B: base disc centre at z_B = 0, z_B along the axis."""

    mass_kg: float
    body_radius_m: float               # cylinder z_B 0..body_length_m
    body_length_m: float
    neck_radius_m: float               # sphere centred at z_B = neck_z_m
    neck_z_m: float
    cap_radius_m: float                # cylinder centred at z_B = cap_z_m
    cap_length_m: float
    cap_z_m: float
    com_z_m: float                     # centre of mass on the axis, z_B
    inertia_com_kg_m2: tuple[float, ...] = _vector(3)   # Ixx, Iyy, Izz about the COM
    friction: float                    # Coulomb, plastic on platform
    restitution: float
    rolling_friction_m: float          # PyBullet rolling coefficient, m
    spinning_friction_m: float         # PyBullet torsional coefficient, m
    default_xy_offset_m: tuple[float, ...] = _vector(2)  # placement from the start centre
    random_xy_offset_m: float          # randomised placement: +-a, m
    random_yaw_rad: float              # randomised yaw: +-a, rad
    water: WaterSpec                   # the water: rigid or sloshing (simulator only)

    def _check(self) -> None:
        self._positive('mass_kg')
        for i, v in enumerate(self.inertia_com_kg_m2):
            if not v > 0:
                raise ScenarioError.at(f'inertia_com_kg_m2[{i}]', f'must be a positive number, got {v!r}')
        if self.water.model == 'slosh':
            m_w = self.water_mass_kg
            if not m_w < 0.9 * self.mass_kg:
                raise ScenarioError.at('water.fill_fraction',
                                       f'water of {m_w:.3f} kg at this fill leaves under 10 % of '
                                       f'mass_kg {self.mass_kg} kg for the bottle itself')

    @property
    def water_column_m(self) -> float:
        """Height of the settled water column in the body cylinder, m."""
        return float(self.water.fill_fraction) * float(self.body_length_m)

    @property
    def water_mass_kg(self) -> float:
        """Mass of the water at the fill fraction (body cylinder volume), kg."""
        return (float(self.water.density_kg_m3) * math.pi * float(self.body_radius_m) ** 2
                * self.water_column_m)

    @property
    def cap_top_z_m(self) -> float:
        """z_B of the cap's top face, m (the bottle's overall height)."""
        return self.cap_z_m + 0.5 * self.cap_length_m


@_section
class PlatformSpec(_Section):
    """A box platform given by its top-face centre (world, m) and size (m)."""

    center_xyz: tuple[float, ...] = _vector(3)
    size_xyz: tuple[float, ...] = _vector(3)
    friction: float


@_section
class FloorSpec(_Section):
    """The floor plane z = z_m (world, m)."""

    z_m: float
    friction: float


@_section
class DepthNoiseSpec(_Section):
    """Depth noise: sigma(z) = sigma_base_m + sigma_quad_per_m * z^2, plus dropout."""

    enabled: bool
    sigma_base_m: float
    sigma_quad_per_m: float
    dropout_fraction: float            # share of pixels set invalid (NaN)


@_section
class CameraSpec(_Section):
    """Wrist RGB-D camera: optical frame C (z forward, x right, y down) posed in
    the `parent` link frame by xyz (m) and rpy (rad); pinhole intrinsics in pixels."""

    parent: str
    xyz: tuple[float, ...] = _vector(3)
    rpy: tuple[float, ...] = _vector(3)
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    near_m: float
    far_m: float
    depth_noise: DepthNoiseSpec


SCENE_CAMERA_PARENTS = ('target_platform', 'world')


@_section
class SceneCameraSpec(_Section):
    """The fixed scene RGB-D camera over the target area: optical frame S (z
    forward, x right, y down) at xyz looking at look_at_xyz (m), both in the
    `parent` frame (target_platform: world-aligned, at the target platform's
    top centre; world: the world frame); pinhole intrinsics in pixels; frames
    streamed at rate_hz (per sim second) while no trajectory runs."""

    parent: str                        # target_platform | world
    xyz: tuple[float, ...] = _vector(3)
    look_at_xyz: tuple[float, ...] = _vector(3)
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    near_m: float
    far_m: float
    depth_noise: DepthNoiseSpec
    rate_hz: float

    def _check(self) -> None:
        if self.parent not in SCENE_CAMERA_PARENTS:
            raise ScenarioError.at('parent', f"unknown parent '{self.parent}' "
                                             f"(known: {', '.join(SCENE_CAMERA_PARENTS)})")
        for name in ('width', 'height', 'fx', 'fy', 'near_m'):
            self._positive(name)
        if not self.far_m > self.near_m:
            raise ScenarioError.at('far_m', f'must be > near_m ({self.near_m}), got {self.far_m!r}')
        if np.linalg.norm(np.subtract(self.look_at_xyz, self.xyz)) < 1e-3:
            raise ScenarioError.at('look_at_xyz', 'must differ from xyz')
        d = np.subtract(self.look_at_xyz, self.xyz)
        if np.linalg.norm(d[:2]) < 1e-6 * np.linalg.norm(d):
            raise ScenarioError.at('look_at_xyz', 'straight down from xyz: the image rows have no direction '
                                                  '(offset look_at_xyz horizontally by a millimetre or more)')
        if self.rate_hz < 0:
            raise ScenarioError.at('rate_hz', f'must be >= 0 (0 = off), got {self.rate_hz!r}')


@_section
class SimSpec(_Section):
    """Simulation rates (per simulated second), real-time factor, rest detection."""

    physics_rate_hz: float
    control_rate_hz: float
    joint_state_rate_hz: float
    camera_rate_hz: float
    bottle_pose_rate_hz: float
    rate: float                        # real-time factor: 1 real time, 0 as fast as possible
    gravity_m_s2: float
    solver_iterations: int             # PyBullet's constraint solver iterations per step
    settle_speed_m_s: float            # bottle at rest below this speed ...
    settle_omega_rad_s: float          # ... and this angular speed
    max_flight_time_s: float
    max_settle_time_s: float
    # The simulated world's own imperfections (planner and perception do not know them):
    joint_friction_nm: tuple[float, ...] = _vector(7)   # Coulomb friction of each arm joint, N m
    actuation_delay_s: float           # arm torque applied this long after it is computed, s
    gripper_open_delay_s: float        # open command -> fingers start to open, s
    torque_sensor_noise_nm: float      # sigma of each measured arm joint torque sample, N m

    def physics_steps_per_control(self) -> int:
        """Physics steps per arm-controller tick (physics_rate_hz / control_rate_hz)."""
        return int(round(self.physics_rate_hz / self.control_rate_hz))

    def _check(self) -> None:
        self._positive('physics_rate_hz')
        self._positive('control_rate_hz')
        ratio = self.physics_rate_hz / self.control_rate_hz
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            raise ScenarioError.at('physics_rate_hz', f'must be a whole multiple of control_rate_hz '
                                   f'({self.control_rate_hz}), got {self.physics_rate_hz}')
        if not (isinstance(self.solver_iterations, int) and 1 <= self.solver_iterations <= 10000):
            raise ScenarioError.at('solver_iterations', f'must be an integer in [1, 10000], got {self.solver_iterations!r}')
        for name in ('actuation_delay_s', 'gripper_open_delay_s', 'torque_sensor_noise_nm'):
            if getattr(self, name) < 0:
                raise ScenarioError.at(name, f'must be >= 0, got {getattr(self, name)!r}')
        for i, v in enumerate(self.joint_friction_nm):
            if v < 0:
                raise ScenarioError.at(f'joint_friction_nm[{i}]', f'must be >= 0, got {v!r}')
        if self.rate < 0:
            raise ScenarioError.at('rate', 'must be >= 0 (0 = as fast as possible)')


@_section
class SuccessSpec(_Section):
    """Landing success: upright within a tolerance, after about one flip."""

    upright_tolerance_deg: float
    flip_tolerance_deg: float


@_section
class Scenario(_Section):
    """The whole world as typed, frozen data (build it with `load_scenario`)."""

    robot: RobotSpec
    gripper: GripperSpec
    bottle: BottleSpec
    start_platform: PlatformSpec
    target_platform: PlatformSpec
    floor: FloorSpec
    camera: CameraSpec
    scene_camera: SceneCameraSpec
    sim: SimSpec
    success: SuccessSpec

    # ---- convenience -------------------------------------------------------
    @property
    def profile_name(self) -> str:
        """Name of the robot profile in use (iiwa7 | iiwa14)."""
        return self.robot.profile

    @property
    def velocity_limits(self) -> np.ndarray:
        """Arm joint velocity limits of the active profile, rad/s."""
        return np.radians(np.asarray(self.robot.active_profile.velocity_limits_deg_s, float))

    @property
    def torque_limits(self) -> np.ndarray:
        """Arm joint torque limits of the active profile, N m."""
        return np.asarray(self.robot.active_profile.torque_limits_nm, float)

    @property
    def acceleration_limits(self) -> np.ndarray:
        """Arm joint acceleration limits used by the planners, rad/s^2."""
        return np.asarray(self.robot.acceleration_limits_rad_s2, float)

    @property
    def home_q(self) -> np.ndarray:
        """Arm start configuration, rad (a fresh array)."""
        return np.asarray(self.robot.home_q, float)

    @property
    def p_W_start(self) -> np.ndarray:
        """Start platform top centre, world, m."""
        return np.asarray(self.start_platform.center_xyz, float)

    @property
    def p_W_target(self) -> np.ndarray:
        """Target platform top centre, world, m."""
        return np.asarray(self.target_platform.center_xyz, float)

    def with_profile(self, name: str) -> 'Scenario':
        """A copy using robot profile `name` (iiwa7 | iiwa14)."""
        if name not in self.robot.profiles:
            raise ScenarioError.at('robot.profile', f"unknown profile '{name}', "
                                                    f"known: {sorted(self.robot.profiles)}")
        return self.replace(robot=self.robot.replace(profile=name))

    def with_overrides(self, overrides: Mapping) -> 'Scenario':
        """A copy with a nested mapping merged over it (same layout as the YAML)."""
        return _build(merge_mappings(self.to_dict(), overrides))

    def copy(self) -> 'Scenario':
        """An equal, independent copy."""
        return _build(self.to_dict())


def _build(data: Any) -> Scenario:
    if not isinstance(data, Mapping):
        raise ScenarioError.at('scenario', 'top level must be a mapping')
    return Scenario.from_dict(data)


def load_scenario(path: str | None = None, overrides: Mapping | None = None) -> Scenario:
    """Load a scenario YAML. A partial file is merged over the default scenario,
    so a user's file only needs the fields it changes; `overrides` (same nested
    layout) is merged last. Raises ScenarioError naming the first bad field."""
    with open(default_scenario_path()) as f:
        raw = yaml.safe_load(f)
    if path:
        if not os.path.isfile(path):
            raise ScenarioError(f'scenario file not found: {path}')
        with open(path) as f:
            user = yaml.safe_load(f) or {}
        if not isinstance(user, Mapping):
            raise ScenarioError(f'{path}: top level must be a mapping')
        raw = merge_mappings(raw, user)
    if overrides:
        raw = merge_mappings(raw, overrides)
    return _build(raw)
