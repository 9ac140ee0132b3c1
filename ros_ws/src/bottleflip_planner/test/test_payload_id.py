"""Payload identification from joint torques (bottleflip_planner.payload_id):
the regressor against pinocchio's gravity with the payload in the model,
recovery of mass and COM from noisy torques, and refusals."""
import numpy as np
import pinocchio as pin
import pytest

from bottleflip_core.robot_model import TCP_FRAME, pinocchio_model
from bottleflip_core.scenario import ARM_JOINT_NAMES, load_scenario
from bottleflip_planner.payload_id import IdentificationError, TorqueModel, hold_poses, identify

Q_LIFT = np.array([0.1, 0.55, 0.0, -1.3, 0.0, 1.2, 0.2])
QF = np.array([0.01, 0.01])
R_GB = np.diag([1.0, -1.0, -1.0])           # the cap grasp: z_B = -z_G
X_GB = np.eye(4)
X_GB[:3, :3] = R_GB
X_GB[:3, 3] = [0.0, 0.0, 0.18]              # bottle frame 0.18 m below the TCP


@pytest.fixture(scope='module')
def tm():
    return TorqueModel(pinocchio_model(load_scenario(), fingers_m=None))


def _torques_with_payload(tm, q, qf, m, c_G):
    """Gravity torques with the payload put into the model (as the controller does)."""
    model = pinocchio_model(load_scenario(), fingers_m=None)
    j7 = model.getJointId(ARM_JOINT_NAMES[-1])
    X_J7_G = model.frames[model.getFrameId(TCP_FRAME)].placement
    model.inertias[j7] = model.inertias[j7] + X_J7_G.act(pin.Inertia(m, np.asarray(c_G), np.eye(3) * 1e-4))
    data = model.createData()
    qq = tm._q(q, qf)
    return np.asarray(pin.computeGeneralizedGravity(model, data, qq))[tm.v_index[:7]]


def test_regressor_is_pinocchios_gravity_of_the_payload(tm):
    m, c = 0.5, np.array([0.004, -0.003, 0.15])
    for q in hold_poses(Q_LIFT, -np.full(7, 3.0), np.full(7, 3.0)):
        d = _torques_with_payload(tm, q, QF, m, c) - tm.gravity(q, QF)
        assert np.allclose(tm.regressor(q, QF) @ np.r_[m, m * c], d, atol=1e-9)
        assert np.abs(d).max() > 1.0            # a 0.5 kg bottle loads the shoulder by N m


def test_mass_and_com_height_recovered_from_noisy_torques(tm):
    rng = np.random.default_rng(4)
    m, com_z = 0.53, 0.036
    c_G = X_GB[:3, 3] + R_GB @ [0.0, 0.0, com_z]          # = (0, 0, 0.144)
    samples = []
    for q in hold_poses(Q_LIFT, -np.full(7, 3.0), np.full(7, 3.0)):
        tau = _torques_with_payload(tm, q, QF, m, c_G) + rng.normal(0, 0.1 / np.sqrt(300), 7)  # 300-sample means
        samples.append((q, QF, tau))
    est = identify(tm, samples, X_GB)
    assert est.mass_kg == pytest.approx(m, abs=2e-3)             # within 2 g
    assert est.com_z_B_m == pytest.approx(com_z, abs=2e-3)       # within 2 mm
    assert 0 < est.sigma_mass_kg < 2e-3 and 0 < est.sigma_com_z_m < 3e-3
    assert est.n_samples == 3


def test_one_orientation_or_no_bottle_is_refused(tm):
    q = Q_LIFT
    tau = _torques_with_payload(tm, q, QF, 0.5, [0, 0, 0.15])
    with pytest.raises(IdentificationError, match='two or more'):
        identify(tm, [(q, QF, tau)], X_GB)
    with pytest.raises(IdentificationError, match='not observable'):
        identify(tm, [(q, QF, tau), (q, QF, tau)], X_GB)
    q2 = hold_poses(Q_LIFT, -np.full(7, 3.0), np.full(7, 3.0))[1]
    with pytest.raises(IdentificationError, match='not positive'):
        identify(tm, [(q, QF, tm.gravity(q, QF) - 1.0), (q2, QF, tm.gravity(q2, QF) - 1.0)], X_GB)


def test_hold_poses_tilt_the_wrist_within_the_limits():
    lo, hi = -np.full(7, 2.0), np.full(7, 2.0)
    poses = hold_poses(np.r_[Q_LIFT[:5], 1.8, Q_LIFT[6]], lo, hi)
    assert [round(p[5], 3) for p in poses] == [1.8, 1.35, 1.35]   # +0.45 passes the limit: mirrored
    assert all(np.array_equal(p[[0, 1, 2, 3, 4, 6]], Q_LIFT[[0, 1, 2, 3, 4, 6]]) for p in poses)


def test_planning_scenario_takes_the_estimate_and_refuses_what_is_no_bottle():
    import pytest as _pytest
    from bottleflip_core.scenario import load_scenario
    from bottleflip_planner.payload_id import planning_scenario
    sc = load_scenario()
    est = planning_scenario(sc, 0.523, 0.0312)
    assert est.bottle.mass_kg == 0.523 and est.bottle.com_z_m == 0.0312
    assert est.bottle.water.model == sc.bottle.water.model            # rigid unless asked
    wet = planning_scenario(sc, 0.523, 0.0312, plan_water=True)
    assert wet.bottle.water.model == 'slosh' and 0.0 < wet.bottle.water.fill_fraction <= 1.0
    for mass, com, field in ((0.0, 0.03, 'bottle_mass_kg'), (float('nan'), 0.03, 'bottle_mass_kg'),
                             (0.5, -0.01, 'bottle_com_z_m'), (0.5, 0.5, 'bottle_com_z_m')):
        with _pytest.raises(ValueError, match=field):
            planning_scenario(sc, mass, com)


# ---- the fill from the water's motion (identify_fill 'water') ---------------------------------
def _q_lift_real():
    """A pose after the lift as the grasp planner gives one (the default scenario's
    bottle at the start platform: grasp, lift 0.15 m), from the in-process test
    run: the bottle hangs base-down under the cap grasp."""
    return np.array([-0.057, 0.356, -0.015, -1.642, 0.042, 1.149, -0.047])


def test_pads_are_turned_across_joint_6_before_the_cap_down_holds(tm):
    """pads_across_joint6: with joint 7 at the value it returns, the pads'
    normal (the left finger's axis) is at right angles to joint 6's axis, so
    that tilting joint 6 loads the pads' normal forces, not their torsional
    friction (the roll of joint 7 in a cap-down pose slipped the bottle 29 mm in
    world 102); within joint 7's limits, the smaller of the two turns."""
    from bottleflip_planner.payload_id import pads_across_joint6
    lo, hi = np.asarray(tm.model.lowerPositionLimit)[:7], np.asarray(tm.model.upperPositionLimit)[:7]
    for q7 in (-0.047, 0.8, -1.6, 2.5):
        q = np.r_[_q_lift_real()[:6], q7]
        v = pads_across_joint6(tm, q, lo, hi)
        assert lo[6] < v < hi[6]
        other = v - np.sign(v - q7) * np.pi                 # the other turn that puts the pads across
        assert abs(v - q7) <= np.pi / 2 + 1e-9 or not (lo[6] + 0.05 < other < hi[6] - 0.05)
        qq = tm._q(np.r_[q[:6], v], QF)
        pin.forwardKinematics(tm.model, tm.data, qq)
        a6 = tm.data.oMi[tm.model.getJointId(ARM_JOINT_NAMES[5])].rotation[:, 2]
        n = tm.data.oMi[tm.model.getJointId('wsg_finger_left_joint')].rotation[:, 0]
        assert abs(float(a6 @ n)) < 1e-9


def test_cap_down_poses_turn_joint_6_past_horizontal_within_its_limits():
    from bottleflip_planner.payload_id import CAP_DOWN_TILTS_RAD, MIN_CAP_DOWN_TILT_RAD, water_hold_poses
    lo, hi = -np.full(7, 2.0944), np.full(7, 2.0944)
    q = _q_lift_real()
    poses = water_hold_poses(q, lo, hi, q7=0.3)
    # joint 6 at 1.149: more room downwards; both tilts fit (1.149 - 2.6 = -1.451)
    assert [round(p[5] - q[5], 6) for p in poses] == [-t for t in CAP_DOWN_TILTS_RAD]
    assert all(p[6] == 0.3 and np.array_equal(p[:5], q[:5]) for p in poses)
    # joint 6 at 0.2: 2.244 rad of room down (to -2.0944 + 0.05), 1.844 up: down; the 2.6 rad tilt is cut
    poses = water_hold_poses(np.r_[q[:5], 0.2, q[6]], lo, hi)
    assert [round(p[5], 4) for p in poses] == [-1.7, -2.0444]
    assert -2.0444 - 0.2 < -MIN_CAP_DOWN_TILT_RAD
    assert all(lo[5] + 0.05 - 1e-9 <= p[5] <= hi[5] - 0.05 + 1e-9 for p in poses)
    with pytest.raises(IdentificationError, match='cannot turn the bottle cap-down'):
        water_hold_poses(np.r_[q[:5], 0.0, q[6]], -np.full(7, 1.5), np.full(7, 1.5))


def test_hold_plan_orders_base_down_then_cap_down(tm):
    from bottleflip_planner.payload_id import (HOLD_SAMPLE_S, WATER_HOLD_SAMPLE_S, WATER_HOLD_SETTLE_S,
                                               hold_plan)
    lo, hi = np.asarray(tm.model.lowerPositionLimit)[:7], np.asarray(tm.model.upperPositionLimit)[:7]
    q = _q_lift_real()
    mass = hold_plan(q, lo, hi, 'mass')
    assert [h.group for h in mass] == ['down'] * 3 and all(h.sample_s == HOLD_SAMPLE_S for h in mass)
    water = hold_plan(q, lo, hi, 'water', tm)
    assert [h.group for h in water] == ['down'] * 4 + ['up'] * 2
    assert all(h.sample_s == WATER_HOLD_SAMPLE_S for h in water)
    assert all(h.settle_s == WATER_HOLD_SETTLE_S for h in water if h.group == 'up')
    with pytest.raises(ValueError, match='identify_fill'):
        hold_plan(q, lo, hi, 'volume')


def test_identify_fill_from_the_shift_of_synthetic_torques(tm):
    """Torques of a bottle whose water moves: base down the COM at the rest
    height, cap down m_w travel / M higher (the mass split the simulator
    builds); a shell 8 % heavier than the nominal one. The mass alone misreads
    the fill by 0.06; identify_fill gets it within 0.015 (noise of 1.5 s of
    1 kHz samples at 0.1 N m); with the cap-down holds not cap-down, refused."""
    from bottleflip_core.sloshing_water import split_mass, water_shift_m
    from bottleflip_planner.payload_id import hold_plan, identify_fill
    nominal = load_scenario()
    fill, shell = 0.38, 1.08
    per_fill = nominal.bottle.water_mass_kg / nominal.bottle.water.fill_fraction
    empty = nominal.bottle.mass_kg - nominal.bottle.water_mass_kg
    truth = nominal.with_overrides({'bottle': {'mass_kg': empty * shell + per_fill * fill, 'com_z_m': 0.032,
                                               'water': {'model': 'slosh', 'fill_fraction': fill}}}).bottle
    sp = split_mass(truth)
    shift = sp.m_water * sp.travel_m / sp.m_total
    assert shift == pytest.approx(water_shift_m(nominal.bottle, truth.mass_kg, truth.com_z_m, fill), abs=1e-12)
    lo, hi = np.asarray(tm.model.lowerPositionLimit)[:7], np.asarray(tm.model.upperPositionLimit)[:7]
    X = np.eye(4)
    X[:3, :3] = R_GB
    X[:3, 3] = [0.0, 0.0, 0.18]
    rng = np.random.default_rng(7)
    noise = 0.1 / np.sqrt(1500)
    down, up = [], []
    for h in hold_plan(_q_lift_real(), lo, hi, 'water', tm):
        com = truth.com_z_m + (shift if h.group == 'up' else 0.0)
        c_G = X[:3, 3] + R_GB @ [0.0, 0.0, com]
        tau = _torques_with_payload(tm, h.q, QF, truth.mass_kg, c_G) + rng.normal(0, noise, 7)
        (up if h.group == 'up' else down).append((h.q, QF, tau))
    d, u, f = identify_fill(tm, down, up, X, nominal.bottle)
    assert abs(f.fill_from_mass - fill) > 0.05
    assert f.fill == pytest.approx(fill, abs=0.015)
    assert f.shift_m == pytest.approx(shift, abs=5e-4)
    assert d.mass_kg == pytest.approx(truth.mass_kg, abs=2e-3)
    with pytest.raises(IdentificationError, match='below horizontal'):
        identify_fill(tm, down, down[:2], X, nominal.bottle)


def test_planning_scenario_takes_an_identified_fill():
    from bottleflip_planner.payload_id import planning_scenario
    sc = load_scenario()
    wet = planning_scenario(sc, 0.47, 0.031, plan_water=True, fill_fraction=0.41)
    assert wet.bottle.water.model == 'slosh' and wet.bottle.water.fill_fraction == 0.41
    for bad in (0.0, 1.0, float('nan')):
        with pytest.raises(ValueError, match='bottle_fill_fraction'):
            planning_scenario(sc, 0.47, 0.031, plan_water=True, fill_fraction=bad)
