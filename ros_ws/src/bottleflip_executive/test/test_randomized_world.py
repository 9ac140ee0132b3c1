"""Randomised worlds in the in-process backend and campaign records, and the
payload identification after the lift: the simulated world changes, the
planner's scenario does not; the estimate is compared with the world's truth
(which only the test reads). Bounds next to each assertion."""
import numpy as np
import pytest

from bottleflip_core.scenario import load_scenario
from bottleflip_executive import campaign
from bottleflip_executive import campaign_engines as engines
from bottleflip_executive.inprocess_backend import InProcessBackend
from bottleflip_executive.throw_sequence import ThrowRequest
from bottleflip_sim.world_randomizer import RandomizeError, RandomizeSpec, draw_world


def test_use_world_changes_only_the_simulated_world():
    nominal = load_scenario()
    be = InProcessBackend(nominal)
    try:
        rec = be.use_world(5)
        truth, rec2 = draw_world(nominal, 5)
        assert be.world.sc == truth and be.sc == nominal          # planner side untouched
        assert rec['seed'] == 5 and rec['bottle_mass_kg'] == rec2['bottle_mass_kg']
        assert be.world.model_sc == nominal                       # the arm is told the nominal load
        w = be.world
        assert be.use_world(5) is rec and be.world is w           # same world: not rebuilt
        assert be.use_world(5, RandomizeSpec(only=('mass',)))['quantities'] == ['mass']
        assert be.use_world(None) is None and be.world.sc == nominal
    finally:
        be.world.close()


def test_setup_checks_the_spec_before_any_worker():
    with pytest.raises(RandomizeError, match='colour'):
        engines.make_setup(randomize={'only': ['colour']})
    s = engines.make_setup(randomize={'only': ['com'], 'fill_range': [0.4, 0.6]}, identify_payload=True)
    assert s.randomize == {'only': ['com'], 'fill_range': [0.4, 0.6], 'water_model': 'slosh', 'fill_mass': 'coupled'}
    assert s.identify_payload and s.key() != engines.make_setup().key()
    w = engines.make_setup(identify_payload=True, plan_water=True)
    assert w.plan_water and w.key() != engines.make_setup(identify_payload=True).key()


def test_plan_water_plans_with_the_fill_the_identified_mass_gives():
    from bottleflip_planner.payload_id import PayloadEstimate
    nominal = load_scenario()
    with pytest.raises(ValueError, match='identify_payload'):
        InProcessBackend(nominal, world=_NoWorld(), plan_water=True)
    be = InProcessBackend(nominal, world=_NoWorld(), identify_payload=True, plan_water=True)
    assert be.plan_scenario() is nominal                     # nothing identified yet: the nominal model
    b = nominal.bottle
    m = (b.mass_kg - b.water_mass_kg) + b.water_mass_kg / b.water.fill_fraction * 0.62   # a bottle at fill 0.62
    be.last['payload_estimate'] = PayloadEstimate(m, (0.0, 0.0, -0.15), 0.031, 0.01, 1e-4, 1e-4, 900)
    sc = be.plan_scenario()
    assert sc.bottle.water.model == 'slosh' and sc.bottle.water.fill_fraction == pytest.approx(0.62, abs=1e-4)
    assert sc.bottle.mass_kg == pytest.approx(m, abs=1e-4) and sc.bottle.com_z_m == pytest.approx(0.031)


class _NoWorld:
    """A stand-in World for backend tests that never simulate."""

    def close(self):
        pass


def test_per_world_and_identification_summaries():
    recs = [{'success': True, 'world': {'seed': 2, 'bottle_mass_kg': 0.5, 'overrides': {}},
             'payload_estimate': {'mass_error_kg': 0.001, 'com_z_error_m': -0.002}},
            {'success': False, 'failure_reason': 'fell_over', 'world': {'seed': 2, 'bottle_mass_kg': 0.5},
             'payload_estimate': {'mass_error_kg': -0.003, 'com_z_error_m': 0.001}},
            {'success': True, 'world': {'seed': 1, 'bottle_mass_kg': 0.52}}]
    pw = campaign.per_world_summary(recs)
    assert [w['seed'] for w in pw] == [1, 2]
    assert pw[1]['throws'] == 2 and pw[1]['successes'] == 1 and pw[1]['failure_reasons'] == {'fell_over': 1}
    assert pw[1]['drawn'] == {'bottle_mass_kg': 0.5}
    s = campaign.identification_summary(recs)
    assert s['mass_error_kg']['n'] == 2 and s['mass_error_kg']['max_abs'] == pytest.approx(0.003)
    assert s['com_z_error_m']['median_abs'] == pytest.approx(0.0015)


def test_identification_after_the_lift_finds_the_worlds_bottle():
    """A randomised world (mass, COM height, water): grasp, lift, hold in three
    wrist orientations; the estimate from the joint torque sensors (noise
    0.1 N m per sample) against the world's truth."""
    nominal = load_scenario()
    be = InProcessBackend(nominal, identify_payload=True)
    try:
        rec = be.use_world(6, RandomizeSpec(only=('mass', 'com', 'fill')))
        be.reset(ThrowRequest(p_W_target=None, flips=1, reset_scene=True, randomize_bottle=True, seed=3))
        be.move_to_observe()
        cap = be.perceive()
        assert cap.ok
        be.execute_grasp(be.plan_grasp(cap, be.current_q()))
        est = be.last['payload_estimate']
        assert est.mass_kg == pytest.approx(rec['bottle_mass_kg'], abs=3e-3)      # within 3 g
        # COM height on the axis through the planned grasp: within 4 mm (the
        # real grasp sits ~2 mm off the planned one)
        assert est.com_z_B_m == pytest.approx(rec['bottle_com_z_m'], abs=4e-3)
        sc = be.plan_scenario()
        assert sc.bottle.mass_kg == pytest.approx(est.mass_kg, abs=1e-4) and sc != nominal
        assert np.allclose(be.current_q(), be.last['grasp_plan'].q_post_grasp, atol=2e-3)   # back at the lift pose
    finally:
        be.world.close()


def test_the_fill_from_the_water_shift_sees_through_the_shell_mass():
    """identify_fill 'water' in a randomised world whose shell weighs 7 % less
    than the nominal one (world 102: fill 0.419, the mass alone reads 0.368):
    grasp, lift, hold base down and cap down; the fill from the water's shift
    within 0.035 of the truth (measured +0.019; the grasp sits ~1 mm off the
    planned one along the axis, which moves the rest COM the split starts
    from) and better than the mass's; the bottle stayed in the pads (slip
    under 3 mm, 1.5 deg: the cap-down tilts are in the plane of the pads'
    normal); the water back at the base and the arm back at the lift pose;
    the throw is planned with that fill."""
    from bottleflip_sim import bodies
    nominal = load_scenario()
    be = InProcessBackend(nominal, identify_payload=True, plan_water=True, identify_fill='water')
    try:
        rec = be.use_world(102, RandomizeSpec(only=('mass', 'com', 'fill', 'pad_friction')))
        be.reset(ThrowRequest(p_W_target=None, flips=1, reset_scene=True, randomize_bottle=True, seed=3))
        be.move_to_observe()
        cap = be.perceive()
        assert cap.ok
        be.execute_grasp(be.plan_grasp(cap, be.current_q()))
        fill = be.last['fill_estimate']
        truth = rec['fill_fraction']
        assert abs(fill.fill - truth) < 0.035, fill.describe()
        assert abs(fill.fill - truth) < abs(fill.fill_from_mass - truth) - 0.02, fill.describe()
        assert 0.0 < fill.sigma < 0.03
        slip_m, slip_rad = be.world.slip_since_grasp()
        assert slip_m < 3e-3 and slip_rad < np.radians(1.5)
        assert bodies.water_state(be.world.client, be.world.bottle)[0] < 1e-3          # settled at the base
        assert np.allclose(be.current_q(), be.last['grasp_plan'].q_post_grasp, atol=2e-3)
        assert be.plan_scenario().bottle.water.fill_fraction == pytest.approx(fill.fill, abs=1e-4)
        with pytest.raises(ValueError, match='identify_fill'):
            InProcessBackend(nominal, world=be.world, identify_payload=True, plan_water=True, identify_fill='cup')
        with pytest.raises(ValueError, match='needs plan_water'):
            InProcessBackend(nominal, world=be.world, identify_payload=True, identify_fill='water')
    finally:
        be.world.close()
