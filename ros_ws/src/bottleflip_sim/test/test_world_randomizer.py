"""Randomised worlds (world_randomizer.py) and the simulator imperfections they
switch on (joint friction, actuation delay, gripper dead time, restitution,
the arm's load data from the nominal model). Bounds next to each assertion."""
import math

import numpy as np
import pytest

from bottleflip_core.scenario import load_scenario
from bottleflip_sim.world import World
from bottleflip_sim.world_randomizer import (QUANTITIES, RandomizeError, RandomizeSpec, describe_world, draw_world,
                                             world_from_parameters)


@pytest.fixture(scope='module')
def nominal():
    return load_scenario()


def _flat(d, prefix=''):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f'{prefix}{k}.'))
        else:
            out[f'{prefix}{k}'] = v
    return out


def test_same_seed_same_world_and_every_draw_in_its_range(nominal):
    t1, r1 = draw_world(nominal, 7)
    t2, r2 = draw_world(nominal, 7)
    assert t1 == t2 and r1 == r2
    assert draw_world(nominal, 8)[1]['bottle_mass_kg'] != r1['bottle_mass_kg']
    b = nominal.bottle
    empty = b.mass_kg - b.water_mass_kg                 # 0.302 kg: the nominal bottle without its water
    per_fill = b.water_mass_kg / b.water.fill_fraction  # 0.396 kg of water per unit fill
    for seed in range(60):
        t, r = draw_world(nominal, seed)
        # coupled (default): the empty shell (x the mass draw, +-10 %) plus the drawn fill's water
        shell = r['bottle_mass_kg'] - per_fill * r['fill_fraction']
        assert abs(shell / empty - 1) <= 0.10 and r['water_kg'] == pytest.approx(per_fill * r['fill_fraction'])
        assert t.bottle.water_mass_kg == pytest.approx(r['water_kg'], rel=1e-12)
        ti, ri = draw_world(nominal, seed, RandomizeSpec(fill_mass='independent'))
        assert abs(ri['bottle_mass_kg'] / b.mass_kg - 1) <= 0.10 and 'water_kg' not in ri
        assert abs(r['bottle_com_z_m'] / b.com_z_m - 1) <= 0.20
        assert np.all(np.abs(np.divide(r['bottle_inertia_com_kg_m2'], b.inertia_com_kg_m2) - 1) <= 0.15)
        assert 0.3 <= r['fill_fraction'] <= 0.7 and t.bottle.water.model == 'slosh'
        assert 0.7 <= r['pad_friction'] <= 1.2 and t.gripper.pad_friction == r['pad_friction']
        assert 0.5 <= r['platform_friction'] <= 1.0 and t.target_platform.friction == r['platform_friction']
        assert 0.0 <= r['restitution'] <= 0.2
        assert 0.003 <= r['release_latency_s'] <= 0.008
        assert all(0.0 <= f <= 0.5 for f in r['joint_friction_nm'])
        assert t.sim.actuation_delay_s == 0.001
        assert np.all(np.abs(r['camera_xyz_offset_m']) <= 0.002)
        assert np.all(np.abs(r['camera_rpy_offset_rad']) <= math.radians(0.5))
        assert np.allclose(np.subtract(t.camera.xyz, nominal.camera.xyz), r['camera_xyz_offset_m'])
        # the executive's release lead stays nominal: only the simulated gripper changes
        assert t.gripper.release_latency_s == nominal.gripper.release_latency_s
        # latency L realised as dead time max(0, L - 5 ms) and finger speed x 5 ms / min(L, 5 ms)
        L0 = nominal.gripper.release_latency_s
        assert t.sim.gripper_open_delay_s == pytest.approx(max(0.0, r['release_latency_s'] - L0))
        assert t.gripper.speed_m_s == pytest.approx(nominal.gripper.speed_m_s * L0 / min(r['release_latency_s'], L0))


@pytest.mark.parametrize('quantity, fields', [
    ('mass', {'bottle.mass_kg'}),
    ('fill', {'bottle.water.model', 'bottle.water.fill_fraction', 'bottle.mass_kg'}),
    ('platform_friction', {'start_platform.friction', 'target_platform.friction'}),
    ('release_latency', {'sim.gripper_open_delay_s', 'gripper.speed_m_s'}),
    ('camera_mount', {'camera.xyz', 'camera.rpy'}),
])
def test_one_quantity_alone_changes_only_its_fields_with_the_same_value(nominal, quantity, fields):
    t, r = draw_world(nominal, 11, RandomizeSpec(only=(quantity,)))
    _, r_all = draw_world(nominal, 11)
    a, b = _flat(nominal.to_dict()), _flat(t.to_dict())
    changed = {k for k in a if a[k] != b[k]}
    if quantity == 'release_latency' and r['release_latency_s'] >= nominal.gripper.release_latency_s:
        fields = fields - {'gripper.speed_m_s'}
    if quantity == 'release_latency' and r['release_latency_s'] <= nominal.gripper.release_latency_s:
        fields = fields - {'sim.gripper_open_delay_s'}
    assert changed == fields
    assert r['quantities'] == [quantity]
    for k, v in r.items():          # the same draw as in the all-quantities world of this seed
        if k not in ('quantities', 'overrides', 'bottle_mass_kg'):   # the fill's mass: shell x mass draw in r_all
            assert r_all[k] == v


def test_the_nominal_scenario_is_not_touched(nominal):
    before = nominal.to_dict()
    draw_world(nominal, 3)
    assert nominal.to_dict() == before


@pytest.mark.parametrize('kwargs, word', [
    ({'only': ('mass', 'colour')}, 'colour'), ({'fill_range': (0.0, 0.5)}, 'fill_range'),
    ({'fill_range': (0.6, 0.4)}, 'fill_range'), ({'water_model': 'gel'}, 'water_model'),
    ({'fill_mass': 'both'}, 'fill_mass'),
])
def test_bad_specs_are_refused_naming_the_field(kwargs, word):
    with pytest.raises(RandomizeError) as e:
        RandomizeSpec(**kwargs)
    assert word in str(e.value)


def test_spec_round_trips_and_from_dict_refuses_unknown_keys():
    s = RandomizeSpec(only=('com', 'fill'), fill_range=(0.4, 0.6), water_model='rigid')
    assert RandomizeSpec.from_dict(s.to_dict()) == s
    with pytest.raises(RandomizeError, match='colour'):
        RandomizeSpec.from_dict({'colour': 1})
    assert set(QUANTITIES) >= set(s.only)


# ---- the simulator side ---------------------------------------------------------
def test_actuation_delay_and_joint_friction_shape_the_applied_torque(nominal):
    w = World(nominal.with_overrides({'sim': {'physics_rate_hz': 1000, 'actuation_delay_s': 0.002,
                                              'joint_friction_nm': [1.0] * 7}}))   # 1 ms steps
    try:
        assert w.actuation_delay_steps == 2
        qd = np.zeros(7)
        taus = [np.full(7, float(k)) for k in range(5)]
        applied = [w._actuated(t, qd) for t in taus]
        # two steps late (the first steps repeat the oldest command), no friction at rest
        assert [a[0] for a in applied] == [0.0, 0.0, 0.0, 1.0, 2.0]
        fast = w._actuated(np.zeros(7), np.full(7, 1.0))      # 1 rad/s: full Coulomb friction against it
        assert np.allclose(fast, 3.0 - 1.0, atol=1e-6)
    finally:
        w.close()


def test_gripper_dead_time_holds_the_fingers_still(nominal):
    w = World(nominal.with_overrides({'sim': {'gripper_open_delay_s': 0.003}}))
    try:
        w.gripper.close(80.0)
        w.step(int(round(0.4 / w.dt)))     # closed on nothing
        q0 = w.gripper.state()[0].copy()
        w.gripper.open()
        w.step(int(round(0.003 / w.dt)))
        assert np.allclose(w.gripper.state()[0], q0, atol=1e-5)      # 3 ms: not moved (within 10 um)
        w.step(int(round(0.02 / w.dt)))
        assert np.all(w.gripper.state()[0] > q0 + 1e-3)              # then opening
    finally:
        w.close()


def _bounce_height(sc):
    w = World(sc)
    try:
        w.reset()
        X = np.eye(4)
        X[:3, 3] = w.target_center + [0, 0, 0.15]
        w.spawn_free_bottle(X)                   # dropped upright from 15 cm
        z, hit, top = [], False, 0.0
        for _ in range(600):
            w.step()
            zb = w.bottle_pose()[2, 3] - w.target_center[2]
            hit = hit or 'target' in w.bottle_contacts()
            if hit:
                top = max(top, zb)
        return top
    finally:
        w.close()


def test_restitution_is_the_bottle_on_platform_coefficient(nominal):
    assert _bounce_height(nominal) < 1e-3                      # restitution 0: no bounce (under 1 mm)
    h = _bounce_height(nominal.with_overrides({'bottle': {'restitution': 0.2}}))
    # e = 0.2: rebound height ~ e^2 x 15 cm = 6 mm; the compound bottle loses some to rocking
    assert 1e-3 < h < 8e-3


def test_the_arms_load_data_come_from_the_model_not_the_world(nominal):
    heavy = nominal.with_overrides({'bottle': {'mass_kg': 0.6}})
    w = World(heavy, model_scenario=nominal)
    try:
        assert w.sc.bottle.mass_kg == 0.6
        assert w.nominal_payload()[0] == nominal.bottle.mass_kg
    finally:
        w.close()


def test_the_sim_nodes_parameters_draw_the_world_of_their_seed(nominal):
    """world_from_parameters: the node's randomize_only (comma-separated, spaces
    allowed), fill_range and water_model give draw_world's world; a negative
    seed the nominal world; a bad setting is refused naming it."""
    assert world_from_parameters(nominal, -1, 'mass, nonsense') == (None, None)
    truth, rec = world_from_parameters(nominal, 11, ' mass, fill ,', [0.4, 0.5], 'rigid')
    assert (truth, rec) == draw_world(nominal, 11, RandomizeSpec(only=('mass', 'fill'), fill_range=(0.4, 0.5),
                                                                 water_model='rigid'))
    assert rec['quantities'] == ['mass', 'fill'] and 0.4 <= rec['fill_fraction'] <= 0.5
    assert world_from_parameters(nominal, 11) == draw_world(nominal, 11)
    with pytest.raises(RandomizeError, match="only: unknown quantity 'nonsense'"):
        world_from_parameters(nominal, 3, 'mass,nonsense')
    with pytest.raises(RandomizeError, match='water_model'):
        world_from_parameters(nominal, 3, '', (0.3, 0.7), 'soup')


def test_a_drawn_world_is_described_by_its_seed_and_values(nominal):
    _, rec = draw_world(nominal, 5, RandomizeSpec(only=('mass',)))
    text = describe_world(rec)
    assert text.startswith('randomised world 5: {"seed": 5, ')
    assert f'"bottle_mass_kg": {rec["bottle_mass_kg"]}' in text
    assert 'quantities' not in text and 'overrides' not in text
