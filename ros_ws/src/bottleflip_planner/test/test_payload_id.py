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
