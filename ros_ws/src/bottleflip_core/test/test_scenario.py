"""Unit tests of the typed scenario (bottleflip_core.scenario): loading,
merging, strict validation with named fields, profiles, round trips, keys."""
import dataclasses
import pickle

import numpy as np
import pytest
import yaml
from bottleflip_core.scenario import (BottleSpec, Scenario, ScenarioError, default_scenario_path,
                                      load_scenario)


@pytest.fixture(scope='module')
def sc():
    return load_scenario()


def _default_yaml() -> dict:
    with open(default_scenario_path()) as f:
        return yaml.safe_load(f)


def _error(overrides) -> ScenarioError:
    with pytest.raises(ScenarioError) as e:
        load_scenario(overrides=overrides)
    return e.value


# ---- the default -------------------------------------------------------------
def test_default_loads_typed_with_the_yaml_values(sc):
    y = _default_yaml()
    assert sc.bottle.mass_kg == 0.5 and isinstance(sc.bottle.mass_kg, float)
    assert sc.bottle.inertia_com_kg_m2 == tuple(y['bottle']['inertia_com_kg_m2'])
    assert sc.camera.width == 320 and isinstance(sc.camera.width, int)
    assert sc.camera.depth_noise.enabled is True
    assert sc.gripper.pad_friction_anchor is True
    assert sc.sim.physics_rate_hz == 2000.0 and sc.sim.physics_steps_per_control() == 2
    assert sc.success.upright_tolerance_deg == 10.0
    assert sc.profile_name == 'iiwa7'
    # Convenience arrays: units converted, fresh each time.
    assert np.allclose(sc.velocity_limits, np.radians(y['robot']['profiles']['iiwa7']['velocity_limits_deg_s']))
    assert np.allclose(sc.torque_limits, y['robot']['profiles']['iiwa7']['torque_limits_nm'])
    assert np.allclose(sc.acceleration_limits, y['robot']['acceleration_limits_rad_s2'])
    assert np.allclose(sc.home_q, y['robot']['home_q']) and sc.home_q.shape == (7,)
    assert np.allclose(sc.p_W_start, y['start_platform']['center_xyz'])
    assert np.allclose(sc.p_W_target, y['target_platform']['center_xyz'])
    q = sc.home_q
    q[0] = 99.0
    assert sc.home_q[0] == y['robot']['home_q'][0]
    # The default file holds every key: its plain form is the file, key for key.
    assert sc.to_dict() == y


def test_cap_top_is_cap_centre_plus_half_length(sc):
    b = sc.bottle
    assert b.cap_top_z_m == pytest.approx(0.19, abs=1e-12)
    assert b.cap_top_z_m == b.cap_z_m + b.cap_length_m / 2


def test_sections_are_frozen(sc):
    with pytest.raises(dataclasses.FrozenInstanceError):
        sc.bottle.mass_kg = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        sc.bottle = None


# ---- user files and overrides --------------------------------------------------
def test_partial_user_file_merges_over_the_default(tmp_path, sc):
    path = tmp_path / 'mine.yaml'
    path.write_text('bottle:\n  mass_kg: 0.6\ncamera:\n  depth_noise:\n    enabled: false\n'
                    'robot:\n  profile: iiwa14\n')
    mine = load_scenario(str(path))
    assert mine.bottle.mass_kg == 0.6
    assert mine.bottle.com_z_m == sc.bottle.com_z_m          # untouched fields keep the default
    assert mine.camera.depth_noise.enabled is False
    assert mine.camera.depth_noise.sigma_base_m == sc.camera.depth_noise.sigma_base_m
    assert mine.profile_name == 'iiwa14' and mine.robot.profiles == sc.robot.profiles
    over = load_scenario(str(path), overrides={'bottle': {'mass_kg': 0.7}})
    assert over.bottle.mass_kg == 0.7                        # overrides win over the file


def test_empty_user_file_is_the_default(tmp_path, sc):
    path = tmp_path / 'empty.yaml'
    path.write_text('')
    assert load_scenario(str(path)) == sc


def test_missing_file_and_non_mapping_file(tmp_path):
    with pytest.raises(ScenarioError, match='not found'):
        load_scenario(str(tmp_path / 'nope.yaml'))
    path = tmp_path / 'list.yaml'
    path.write_text('- 1\n- 2\n')
    with pytest.raises(ScenarioError, match='top level must be a mapping'):
        load_scenario(str(path))


# ---- unknown keys name the path, at every level --------------------------------
@pytest.mark.parametrize('overrides, path', [
    ({'botle': {'mass_kg': 1.0}}, 'botle'),
    ({'bottle': {'mas_kg': 1.0}}, 'bottle.mas_kg'),
    ({'robot': {'profiles': {'iiwa7': {'torque_limit_nm': [1] * 7}}}}, 'robot.profiles.iiwa7.torque_limit_nm'),
    ({'camera': {'depth_noise': {'sigma_m': 0.1}}}, 'camera.depth_noise.sigma_m'),
    ({'start_platform': {'centre_xyz': [0, 0, 0]}}, 'start_platform.centre_xyz'),
    ({'sim': {'physics_hz': 240}}, 'sim.physics_hz'),
    ({'success': {'upright_deg': 5}}, 'success.upright_deg'),
])
def test_unknown_key_names_its_path_and_the_known_keys(overrides, path):
    e = _error(overrides)
    assert e.path == path and str(e).startswith(f'{path}: unknown key (known: ')


def test_unknown_bottle_key_lists_the_known_ones():
    e = _error({'bottle': {'mas_kg': 1.0}})
    assert 'mass_kg' in str(e) and 'cap_z_m' in str(e)


# ---- wrong types name the field -------------------------------------------------
@pytest.mark.parametrize('overrides, path, words', [
    ({'gripper': {'grip_force_n': 'strong'}}, 'gripper.grip_force_n', "expected a number, got 'strong'"),
    ({'bottle': {'mass_kg': None}}, 'bottle.mass_kg', 'expected a number, got None'),
    ({'bottle': {'mass_kg': True}}, 'bottle.mass_kg', 'expected a number, got True'),
    ({'bottle': {'mass_kg': float('nan')}}, 'bottle.mass_kg', 'expected a finite number'),
    ({'camera': {'width': 320.5}}, 'camera.width', 'expected an integer, got 320.5'),
    ({'camera': {'depth_noise': {'enabled': 'yes'}}}, 'camera.depth_noise.enabled', 'expected true or false'),
    ({'camera': {'depth_noise': False}}, 'camera.depth_noise', 'expected a mapping, got False'),
    ({'camera': {'parent': 7}}, 'camera.parent', 'expected a string, got 7'),
    ({'robot': {'home_q': [0.0] * 6}}, 'robot.home_q', 'expected 7 numbers, got 6'),
    ({'robot': {'home_q': [0, 0, 0, 'a', 0, 0, 0]}}, 'robot.home_q[3]', "expected a number, got 'a'"),
    ({'robot': {'base_xyz': 0.0}}, 'robot.base_xyz', 'expected a list of 3 numbers, got 0.0'),
    ({'target_platform': {'size_xyz': [0.2, 0.2]}}, 'target_platform.size_xyz', 'expected 3 numbers, got 2'),
    ({'robot': {'profiles': {'iiwa7': {'velocity_limits_deg_s': 'fast'}}}},
     'robot.profiles.iiwa7.velocity_limits_deg_s', "expected a list of 7 numbers, got 'fast'"),
    ({'robot': {'profiles': {'mine': {'torque_limits_nm': [1] * 7}}}},
     'robot.profiles.mine.velocity_limits_deg_s', 'missing'),
    ({'planner': {'release_residual': {}}}, 'planner', 'unknown key'),
])
def test_wrong_type_names_the_field(overrides, path, words):
    e = _error(overrides)
    assert e.path == path, str(e)
    assert str(e) == f'{path}: {e.reason}' and words in e.reason


def test_integers_are_accepted_as_numbers():
    s = load_scenario(overrides={'bottle': {'mass_kg': 1}, 'start_platform': {'center_xyz': np.array([1, 0, 0])}})
    assert s.bottle.mass_kg == 1.0 and isinstance(s.bottle.mass_kg, float)
    assert s.start_platform.center_xyz == (1.0, 0.0, 0.0)


def test_missing_key_in_a_full_dict_is_named(sc):
    d = sc.to_dict()
    del d['bottle']['com_z_m']
    with pytest.raises(ScenarioError, match=r'^bottle\.com_z_m: missing$'):
        Scenario.from_dict(d)
    d = sc.to_dict()
    del d['floor']
    with pytest.raises(ScenarioError, match=r'^floor: missing$'):
        Scenario.from_dict(d)


# ---- range checks (kept from the untyped loader) -----------------------------------
@pytest.mark.parametrize('overrides, path, words', [
    ({'robot': {'profile': 'iiwa9'}}, 'robot.profile', "unknown profile 'iiwa9' (known: iiwa14, iiwa7)"),
    ({'gripper': {'grip_force_n': 100.0}}, 'gripper.grip_force_n', 'must be in (0, 80.0] N'),
    ({'gripper': {'grip_force_n': 0.0}}, 'gripper.grip_force_n', 'must be in (0, 80.0] N'),
    ({'gripper': {'speed_m_s': 0.0}}, 'gripper.speed_m_s', 'must be a positive number'),
    ({'bottle': {'mass_kg': -0.5}}, 'bottle.mass_kg', 'must be a positive number, got -0.5'),
    ({'sim': {'physics_rate_hz': 0}}, 'sim.physics_rate_hz', 'must be a positive number'),
    ({'sim': {'rate': -1.0}}, 'sim.rate', 'must be >= 0'),
])
def test_range_errors_name_the_field(overrides, path, words):
    e = _error(overrides)
    assert e.path == path and words in e.reason, str(e)


def test_replace_validates_like_a_load(sc):
    with pytest.raises(ScenarioError, match='grip_force_n: must be in'):
        sc.gripper.replace(grip_force_n=200.0)
    with pytest.raises(ScenarioError, match="mass_kg: expected a number, got 'x'"):
        sc.bottle.replace(mass_kg='x')
    with pytest.raises(ScenarioError, match='^mas_kg: unknown key'):
        sc.bottle.replace(mas_kg=1.0)
    assert sc.bottle.replace(mass_kg=0.6).mass_kg == 0.6 and sc.bottle.mass_kg == 0.5


# ---- profiles ------------------------------------------------------------------------
def test_with_profile(sc):
    s14 = sc.with_profile('iiwa14')
    assert s14.profile_name == 'iiwa14' and sc.profile_name == 'iiwa7'
    assert np.allclose(s14.torque_limits, [320, 320, 176, 176, 110, 40, 40])
    assert not np.allclose(s14.velocity_limits, sc.velocity_limits)
    assert s14.bottle == sc.bottle and s14.robot.home_q == sc.robot.home_q
    assert s14.with_profile('iiwa7') == sc
    with pytest.raises(ScenarioError, match="robot.profile: unknown profile 'iiwa9'"):
        sc.with_profile('iiwa9')


# ---- round trips and keys ---------------------------------------------------------------
def test_to_dict_round_trip(sc):
    d = sc.to_dict()
    assert Scenario.from_dict(d) == sc
    assert isinstance(d['robot']['home_q'], list) and isinstance(d['camera']['depth_noise'], dict)
    d['bottle']['mass_kg'] = 9.0                      # a plain copy: the scenario is untouched
    assert sc.bottle.mass_kg == 0.5
    # Through YAML text and as overrides (a record's scenario re-loaded).
    assert Scenario.from_dict(yaml.safe_load(yaml.safe_dump(sc.to_dict()))) == sc
    assert load_scenario(overrides=sc.with_profile('iiwa14').to_dict()) == sc.with_profile('iiwa14')
    assert BottleSpec.from_dict(sc.bottle.to_dict()) == sc.bottle


def test_copy_pickle_and_with_overrides(sc):
    assert sc.copy() == sc and sc.copy() is not sc
    assert pickle.loads(pickle.dumps(sc)) == sc
    far = sc.with_overrides({'start_platform': {'center_xyz': [1.6, 0.0, 0.0]}})
    assert np.allclose(far.p_W_start, [1.6, 0, 0]) and np.allclose(sc.p_W_start, [0.55, 0, 0])
    with pytest.raises(ScenarioError, match='start_platform.centre_xyz: unknown key'):
        sc.with_overrides({'start_platform': {'centre_xyz': [1.6, 0.0, 0.0]}})


def test_key_is_stable_and_changes_with_any_field(sc):
    k = sc.key()
    assert isinstance(k, str) and len(k) >= 16
    assert load_scenario().key() == k                           # equal content, equal key
    assert Scenario.from_dict(sc.to_dict()).key() == k
    assert hash(load_scenario()) == hash(sc)
    assert {sc: 1}[load_scenario()] == 1                        # usable as a cache key
    changed = [sc.with_overrides({'bottle': {'mass_kg': 0.5 + 1e-9}}),
               sc.with_overrides({'camera': {'depth_noise': {'enabled': False}}}),
               sc.with_overrides({'robot': {'profiles': {'iiwa14': {'torque_limits_nm': [1] * 7}}}}),
               sc.with_overrides({'gripper': {'pad_friction': 0.9}}),
               sc.with_profile('iiwa14')]
    keys = {c.key() for c in changed}
    assert k not in keys and len(keys) == len(changed)
    # Section keys: the robot key ignores the bottle, follows the profile.
    assert changed[0].robot.key() == sc.robot.key()
    assert changed[4].robot.key() != sc.robot.key()


def test_key_is_the_same_across_processes(sc):
    import subprocess
    import sys
    out = subprocess.run([sys.executable, '-c',
                          'from bottleflip_core.scenario import load_scenario; print(load_scenario().key())'],
                         capture_output=True, text=True, check=True)
    assert out.stdout.strip() == sc.key()
