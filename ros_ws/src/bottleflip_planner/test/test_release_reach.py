"""Release reachability (release_reach.py): the arm's velocity budget for a
release state, and the arm-side one-backflip throw."""
import numpy as np
import pinocchio as pin

from bottleflip_planner.release.reach import max_backflip_distance, release_velocity_ratio
from bottleflip_core.release_state import ReleaseState
from bottleflip_planner.swing.swing_nlp import default_X_GB
from bottleflip_core import robot_model as rm
from bottleflip_core.scenario import load_scenario

SC = load_scenario()
X_GB = default_X_GB()


def _release_from_joints(model, q, qd):
    d = model.createData()
    fid = model.getFrameId(rm.TCP_FRAME)
    pin.forwardKinematics(model, d, q, qd)
    pin.updateFramePlacements(model, d)
    X_WG = d.oMf[fid].homogeneous
    V = pin.getFrameVelocity(model, d, fid, pin.LOCAL_WORLD_ALIGNED)
    X_WB = X_WG @ X_GB
    p_cm = X_WB[:3, :3] @ [0, 0, SC.bottle.com_z_m] + X_WB[:3, 3]
    return ReleaseState(X_WB=X_WB, w_WB=V.angular.copy(), v_WBcm=V.linear + np.cross(V.angular, p_cm - X_WG[:3, 3]),
                        p_WBcm=p_cm, flight_time=0.0)


def test_velocity_ratio_finds_a_configuration_at_least_as_good_as_a_known_one():
    """A release produced by a known (q, qd) with max |qd_i|/qd_max_i = 0.5:
    the search returns a ratio <= 0.5 (+1 %) and a (q, qd) reproducing the twist."""
    model = rm.pinocchio_model(SC)
    q = np.array([0.3, 0.6, 0.1, -1.4, 0.2, 1.0, 0.4])
    qd = 0.5 * SC.velocity_limits * np.array([0.3, -1.0, 0.2, 1.0, -0.4, -1.0, 0.1])
    rel = _release_from_joints(model, q, qd)
    ratio, q_f, qd_f, flipped = release_velocity_ratio(SC, rel, X_GB)
    assert ratio <= 0.5 * 1.01
    rel_f = _release_from_joints(model, q_f, qd_f)
    assert np.abs(rel_f.v_WBcm - rel.v_WBcm).max() < 1e-5
    assert np.abs(rel_f.w_WB - rel.w_WB).max() < 1e-5
    assert np.abs(rel_f.p_WBcm - rel.p_WBcm).max() < 1e-5


def test_arm_side_backflip_throw_lands_at_the_platform_height():
    """The arm-side optimum: backflip, within 85 % of the velocity limits, its
    ballistic COM reaches the platform height on the requested ray, > 1 m out."""
    D, rel, q, qd = max_backflip_distance(SC, 0.0, 0.0, n_random=2)
    assert D > 1.0
    assert np.max(np.abs(qd) / SC.velocity_limits) <= 0.85 + 1e-6
    T = rel.flight_time
    p = rel.p_WBcm + rel.v_WBcm * T + 0.5 * np.array([0, 0, -9.81]) * T * T
    assert abs(p[2] - SC.bottle.com_z_m) < 1e-4 and abs(p[1]) < 1e-4 and abs(p[0] - D) < 1e-4
    # Backflip: w . (e_z x v) < 0 (the top rotates back towards the robot).
    assert np.dot(rel.w_WB, np.cross([0, 0, 1.0], rel.v_WBcm)) < 0
