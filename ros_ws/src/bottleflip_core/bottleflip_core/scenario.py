"""The scenario: the world described as data (one YAML file), loaded once.

No ROS import: the simulator, planner, perception and campaigns all read it.
"""
from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np
import yaml

ARM_JOINT_NAMES = [f'lbr_iiwa_joint_{i}' for i in range(1, 8)]
FINGER_JOINT_NAMES = ['wsg_finger_left_joint', 'wsg_finger_right_joint']


def default_scenario_path() -> str:
    """Path of the packaged default scenario (source tree or install space)."""
    here = os.path.dirname(os.path.abspath(__file__))
    candidates = [os.path.join(here, '..', 'config', 'default_scenario.yaml')]
    try:  # installed: share/bottleflip_core/config
        from ament_index_python.packages import get_package_share_directory
        candidates.append(os.path.join(get_package_share_directory('bottleflip_core'),
                                       'config', 'default_scenario.yaml'))
    except Exception:  # noqa: BLE001 - ament index absent outside a ROS env
        pass
    for c in candidates:
        if os.path.isfile(c):
            return os.path.abspath(c)
    raise FileNotFoundError('default_scenario.yaml not found next to bottleflip_core')


class ScenarioError(ValueError):
    """A scenario file or override is malformed; the message names the field."""


@dataclass
class Scenario:
    """Thin typed access to the scenario dictionary (`raw` keeps all of it)."""

    raw: dict

    # ---- robot -----------------------------------------------------------
    @property
    def profile_name(self) -> str:
        return self.raw['robot']['profile']

    @property
    def velocity_limits(self) -> np.ndarray:
        """Arm joint velocity limits of the active profile, rad/s."""
        p = self.raw['robot']['profiles'][self.profile_name]
        return np.radians(np.asarray(p['velocity_limits_deg_s'], float))

    @property
    def torque_limits(self) -> np.ndarray:
        """Arm joint torque limits of the active profile, N m."""
        p = self.raw['robot']['profiles'][self.profile_name]
        return np.asarray(p['torque_limits_nm'], float)

    @property
    def acceleration_limits(self) -> np.ndarray:
        return np.asarray(self.raw['robot']['acceleration_limits_rad_s2'], float)

    @property
    def home_q(self) -> np.ndarray:
        return np.asarray(self.raw['robot']['home_q'], float)

    # ---- objects ---------------------------------------------------------
    @property
    def bottle(self) -> dict:
        return self.raw['bottle']

    @property
    def gripper(self) -> dict:
        return self.raw['gripper']

    @property
    def camera(self) -> dict:
        return self.raw['camera']

    @property
    def sim(self) -> dict:
        return self.raw['sim']

    @property
    def p_W_start(self) -> np.ndarray:
        """Start platform top centre, world, m."""
        return np.asarray(self.raw['start_platform']['center_xyz'], float)

    @property
    def p_W_target(self) -> np.ndarray:
        """Target platform top centre, world, m."""
        return np.asarray(self.raw['target_platform']['center_xyz'], float)

    def with_profile(self, name: str) -> 'Scenario':
        """A copy using robot profile `name` (iiwa7 | iiwa14)."""
        if name not in self.raw['robot']['profiles']:
            raise ScenarioError(f"robot.profile: unknown profile '{name}', "
                                f"known: {sorted(self.raw['robot']['profiles'])}")
        raw = copy.deepcopy(self.raw)
        raw['robot']['profile'] = name
        return Scenario(raw)

    def copy(self) -> 'Scenario':
        return Scenario(copy.deepcopy(self.raw))


_REQUIRED = {
    'robot': ['profile', 'profiles', 'home_q'],
    'gripper': ['max_force_n', 'max_width_m', 'speed_m_s', 'grip_force_n', 'pad_friction'],
    'bottle': ['mass_kg', 'body_radius_m', 'body_length_m', 'com_z_m', 'inertia_com_kg_m2'],
    'start_platform': ['center_xyz', 'size_xyz'],
    'target_platform': ['center_xyz', 'size_xyz'],
    'floor': ['z_m'],
    'camera': ['width', 'height', 'fx', 'fy', 'cx', 'cy', 'near_m', 'far_m'],
    'sim': ['physics_rate_hz', 'rate'],
}


def _validate(raw: Any) -> None:
    if not isinstance(raw, dict):
        raise ScenarioError('scenario: top level must be a mapping')
    for section, keys in _REQUIRED.items():
        if section not in raw or not isinstance(raw[section], dict):
            raise ScenarioError(f"scenario: missing section '{section}'")
        for k in keys:
            if k not in raw[section]:
                raise ScenarioError(f"scenario: missing field '{section}.{k}'")
    prof = raw['robot']['profile']
    if prof not in raw['robot']['profiles']:
        raise ScenarioError(f"robot.profile: unknown profile '{prof}'")
    if len(raw['robot']['home_q']) != 7:
        raise ScenarioError('robot.home_q: needs 7 joint angles')
    g = raw['gripper']
    if not 0 < g['grip_force_n'] <= g['max_force_n']:
        raise ScenarioError(f"gripper.grip_force_n: must be in (0, {g['max_force_n']}] N")
    for path in (('bottle', 'mass_kg'), ('gripper', 'speed_m_s'), ('sim', 'physics_rate_hz')):
        v = raw[path[0]][path[1]]
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ScenarioError(f"{'.'.join(path)}: must be a positive number, got {v!r}")
    if raw['sim']['rate'] < 0:
        raise ScenarioError('sim.rate: must be >= 0 (0 = as fast as possible)')


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def load_scenario(path: str | None = None, overrides: dict | None = None) -> Scenario:
    """Load a scenario YAML. A partial file is merged over the default scenario,
    so a user's file only needs the fields it changes."""
    with open(default_scenario_path()) as f:
        raw = yaml.safe_load(f)
    if path:
        if not os.path.isfile(path):
            raise ScenarioError(f'scenario file not found: {path}')
        with open(path) as f:
            user = yaml.safe_load(f) or {}
        if not isinstance(user, dict):
            raise ScenarioError(f'{path}: top level must be a mapping')
        raw = _merge(raw, user)
    if overrides:
        raw = _merge(raw, overrides)
    _validate(raw)
    return Scenario(raw)
