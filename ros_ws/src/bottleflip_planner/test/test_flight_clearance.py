"""The arm after release against the bottle's predicted flight
(swing/flight_clearance.py): an arm that holds still while the bottle flies
away is clear; a bottle thrown back into the arm is caught; a planned throw
is clear of its own bottle."""
import numpy as np
import pinocchio as pin
import pytest

from bottleflip_core import robot_model as rm
from bottleflip_core.release_state import ReleaseState
from bottleflip_core.scenario import ARM_JOINT_NAMES, load_scenario
from bottleflip_core.trajectory import JointTrajectoryData

from bottleflip_planner.swing.collision_model import build_collision_model
from bottleflip_planner.swing.flight_clearance import bottle_sphere_centres_W, flight_clearance
from bottleflip_planner.swing.swing_nlp import ballistic_point_W, default_X_GB


@pytest.fixture(scope='module')
def setup():
    sc = load_scenario()
    model = rm.pinocchio_model(sc)
    return sc, model, build_collision_model(sc)


def _held_release(sc, model, q, v_W, w_W):
    """The release state of the bottle held with the cap grasp at q, moving
    with COM velocity v_W (m/s) and angular velocity w_W (rad/s)."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    X_WG = data.oMf[model.getFrameId(rm.TCP_FRAME)].homogeneous
    X_WB = X_WG @ default_X_GB()
    p_cm = X_WB[:3, :3] @ [0, 0, sc.bottle.com_z_m] + X_WB[:3, 3]
    return ReleaseState(X_WB=X_WB, w_WB=np.asarray(w_W, float), v_WBcm=np.asarray(v_W, float),
                        p_WBcm=p_cm, flight_time=0.5, meta={})


def _still(q, duration=1.0):
    return JointTrajectoryData(list(ARM_JOINT_NAMES), np.array([0.0, duration]), np.array([q, q]),
                               np.zeros((2, 7)), np.zeros((2, 7)))


Q_REACH = np.array([0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0])   # arm reaching forward, gripper down


def test_sphere_centres_follow_the_ballistic_point(setup):
    sc, model, _ = setup
    rel = _held_release(sc, model, Q_REACH, [1.5, 0.2, 2.5], [0.3, -6.0, 0.1])
    pts = np.array([[0, 0, 0.05], [0, 0, 0.2]])
    tau = np.array([0.0, 0.1, 0.37])
    c = bottle_sphere_centres_W(rel, pts, tau)
    for k, t in enumerate(tau):
        for i, p in enumerate(pts):
            assert np.allclose(c[k, i], ballistic_point_W(rel, p, t), atol=1e-9)


def test_bottle_flying_away_from_a_still_arm_is_clear(setup):
    sc, model, cm = setup
    # Released along its own axis away from the gripper (base first), plus forwards:
    # nothing of the arm is near its path.
    rel = _held_release(sc, model, Q_REACH, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    rel = _held_release(sc, model, Q_REACH, -2.0 * rel.X_WB[:3, 2] + [1.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    res = flight_clearance(model, cm, sc, _still(Q_REACH), 0.0, rel, coast_s=0.03)
    assert res['min_flight_clearance_m'] > 0.02, res


def test_bottle_thrown_back_into_the_arm_is_caught(setup):
    sc, model, cm = setup
    # Released towards the elbow: it flies into the forearm.
    data = model.createData()
    pin.framesForwardKinematics(model, data, Q_REACH)
    rel = _held_release(sc, model, Q_REACH, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    p_elbow = data.oMf[model.getFrameId('lbr_iiwa_link_4')].translation
    d = p_elbow - rel.p_WBcm
    rel = _held_release(sc, model, Q_REACH, 5.0 * d / np.linalg.norm(d), [0.0, 0.0, 0.0])
    res = flight_clearance(model, cm, sc, _still(Q_REACH), 0.0, rel, coast_s=0.03)
    assert res['min_flight_clearance_m'] < 0.0, res
    assert res['min_flight_clearance_t_s'] > 0.03
    assert res['min_flight_clearance_pair'].startswith(('link_', 'gripper'))


def test_fingers_open_from_the_cap(setup):
    sc, model, cm = setup
    # A bottle released at rest falls out of the opening fingers: 5 ms after release
    # (no coast) the fingers, opened by 0.21 m/s x 10 ms, are the nearest and almost
    # touch the neck; 0.1 s later the bottle has fallen 49 mm and they are far apart.
    rel = _held_release(sc, model, Q_REACH, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    at_once = flight_clearance(model, cm, sc, _still(Q_REACH), 0.0, rel, coast_s=0.0, horizon_s=0.005)
    later = flight_clearance(model, cm, sc, _still(Q_REACH), 0.0, rel, coast_s=0.095, horizon_s=0.1)
    assert at_once['min_flight_clearance_pair'].startswith('fingers-bottle')
    assert -0.005 < at_once['min_flight_clearance_m'] < 0.01
    assert later["min_flight_clearance_m"] > at_once["min_flight_clearance_m"] + 0.02
