"""CasADi kinematics/dynamics (kinematics_casadi.py) against Pinocchio at
random configurations: poses, Jacobians, accelerations and RNEA to 1e-9."""
import numpy as np
import pinocchio as pin
import pytest

from bottleflip_planner.kinematics.casadi_fk import CasadiKinematics, bottle_payload
from bottleflip_planner.swing.swing_nlp import default_X_GB
from bottleflip_core import robot_model as rm
from bottleflip_core.scenario import load_scenario

TOL = 1e-9
FRAMES = [rm.TCP_FRAME, rm.CAMERA_FRAME, 'lbr_iiwa_link_3', 'lbr_iiwa_link_7', rm.GRIPPER_BODY]


@pytest.fixture(scope='module')
def setup():
    sc = load_scenario()
    model = rm.pinocchio_model(sc)
    rng = np.random.default_rng(3)
    samples = [(rng.uniform(model.lowerPositionLimit, model.upperPositionLimit),
                rng.uniform(-3, 3, 7), rng.uniform(-20, 20, 7)) for _ in range(10)]
    return sc, model, CasadiKinematics(model), samples


def test_frame_poses_match_pinocchio(setup):
    _, model, kin, samples = setup
    data = model.createData()
    worst = 0.0
    for q, _, _ in samples:
        pin.framesForwardKinematics(model, data, q)
        for name in FRAMES:
            R, p = kin.frame_pose(name)(q)
            X = data.oMf[model.getFrameId(name)]
            worst = max(worst, np.abs(np.asarray(R) - X.rotation).max(),
                        np.abs(np.asarray(p).ravel() - X.translation).max())
    assert worst < TOL


def test_jacobian_velocity_acceleration_match_pinocchio(setup):
    _, model, kin, samples = setup
    data = model.createData()
    worst = 0.0
    for q, qd, qdd in samples:
        pin.forwardKinematics(model, data, q, qd, qdd)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for name in FRAMES:
            fid = model.getFrameId(name)
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            V = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            A = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            v, w = kin.frame_velocity(name)(q, qd)
            a, al = kin.frame_acceleration(name)(q, qd, qdd)
            scale = 1.0 + np.abs(A.vector).max()
            worst = max(worst, np.abs(np.asarray(kin.frame_jacobian(name)(q)) - J).max(),
                        np.abs(np.asarray(v).ravel() - V.linear).max(),
                        np.abs(np.asarray(w).ravel() - V.angular).max(),
                        np.abs(np.asarray(a).ravel() - A.linear).max() / scale,
                        np.abs(np.asarray(al).ravel() - A.angular).max() / scale)
    assert worst < TOL


def test_rnea_matches_pinocchio(setup):
    _, model, kin, samples = setup
    data = model.createData()
    f = kin.inverse_dynamics()
    worst = max(np.abs(np.asarray(f(q, qd, qdd)).ravel() - pin.rnea(model, data, q, qd, qdd)).max()
                / (1 + np.abs(pin.rnea(model, data, q, qd, qdd)).max()) for q, qd, qdd in samples)
    assert worst < TOL


def test_rnea_with_bottle_matches_pinocchio_with_appended_inertia(setup):
    """The bottle at the TCP (X_GB) must equal Pinocchio's model with the
    bottle's spatial inertia added to link 7, and change gravity torques by
    a measurable amount (0.5 kg at ~0.2 m gives > 0.1 N m on joint 2)."""
    sc, model, _, samples = setup
    X_GB = default_X_GB()
    kin_b = CasadiKinematics(model, bottle_payload(sc, X_GB))
    m2 = model.copy()
    fr = model.frames[model.getFrameId(rm.TCP_FRAME)]
    b = sc.bottle
    Ib = pin.Inertia(b.mass_kg, np.array([0, 0, b.com_z_m]), np.diag(b.inertia_com_kg_m2))
    m2.inertias[fr.parentJoint] += (fr.placement * pin.SE3(X_GB[:3, :3], X_GB[:3, 3])).act(Ib)
    d2, d = m2.createData(), model.createData()
    f = kin_b.inverse_dynamics()
    worst = 0.0
    for q, qd, qdd in samples:
        ref = pin.rnea(m2, d2, q, qd, qdd)
        worst = max(worst, np.abs(np.asarray(f(q, qd, qdd)).ravel() - ref).max() / (1 + np.abs(ref).max()))
    assert worst < TOL
    q = sc.home_q
    dg = pin.rnea(m2, d2, q, np.zeros(7), np.zeros(7)) - pin.rnea(model, d, q, np.zeros(7), np.zeros(7))
    assert abs(dg[1]) > 0.1
