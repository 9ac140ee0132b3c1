"""Swing optimisation (swing.py): every limit holds on the returned
trajectory, checked independently (Pinocchio, 1 ms spacing, between the
knots) and the release state is met; infeasible requests raise with a reason."""
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from bottleflip_planner.swing.collision_model import ClearanceFunctions, build_collision_model
from bottleflip_planner.swing.grasp_wrench import GraspCapacity, grasp_utilisation, grasp_wrench_G
from bottleflip_planner.kinematics.ik import solve_ik
from bottleflip_planner.kinematics.casadi_fk import CasadiKinematics
from bottleflip_core.release_state import ReleaseState
from bottleflip_planner.swing.swing_nlp import SwingInfeasible, SwingOptions, default_X_GB, plan_swing
from bottleflip_core import robot_model as rm
from bottleflip_core.scenario import ARM_JOINT_NAMES, load_scenario

SC = load_scenario()
X_GB = default_X_GB()
OPTS = SwingOptions()


def make_release(p_cm=(0.6, 0.0, 0.3), speed=1.5, elevation_deg=45.0, w_y=-4.0, tilt_deg=0.0):
    """Upright (or tilted about y) bottle, COM moving in the x-z plane, flipping about y_W."""
    c, s = np.cos(np.radians(tilt_deg)), np.sin(np.radians(tilt_deg))
    X = np.eye(4)
    X[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    X[:3, 3] = np.asarray(p_cm) - X[:3, :3] @ [0, 0, SC.bottle.com_z_m]
    a = np.radians(elevation_deg)
    return ReleaseState(X_WB=X, w_WB=np.array([0.0, w_y, 0.0]),
                        v_WBcm=speed * np.array([np.cos(a), 0.0, np.sin(a)]),
                        p_WBcm=np.asarray(p_cm, float), flight_time=0.7)


@pytest.fixture(scope='module')
def model():
    return rm.pinocchio_model(SC)


@pytest.fixture(scope='module')
def q_start(model):
    """Post-grasp: TCP 0.33 m above the start platform, pointing down."""
    X = np.eye(4)
    X[:3, :3] = np.diag([-1.0, 1.0, -1.0])
    X[:3, 3] = SC.p_W_start + [0, 0, 0.33]
    r = solve_ik(model, rm.TCP_FRAME, X, SC.home_q)
    assert r.success
    return r.q


@pytest.fixture(scope='module')
def plans(q_start):
    rels = [make_release(), make_release(w_y=-4.0, tilt_deg=-20.0),
            make_release(p_cm=(0.5, 0.2, 0.3))]
    return [(rel, plan_swing(SC, q_start, rel, X_GB, OPTS)) for rel in rels]


def _independent_check(model, plan, dt=0.001):
    """Worst ratios along the trajectory, computed with Pinocchio (not the planner's CasADi code)."""
    m_b = model.copy()
    fr = model.frames[model.getFrameId(rm.TCP_FRAME)]
    b = SC.bottle
    Ib = pin.Inertia(b.mass_kg, np.array([0, 0, b.com_z_m]), np.diag(b.inertia_com_kg_m2))
    m_b.inertias[fr.parentJoint] += (fr.placement * pin.SE3(X_GB[:3, :3], X_GB[:3, 3])).act(Ib)
    d, d_b = model.createData(), m_b.createData()
    fid = model.getFrameId(rm.TCP_FRAME)
    cap = GraspCapacity.from_scenario(SC, X_GB)
    cap = replace(cap, twist_x_nm=cap.twist_x_nm * OPTS.twist_capacity_factor)   # derated weak axis
    cf_b = ClearanceFunctions(CasadiKinematics(model), build_collision_model(SC), X_GB, True)
    cf = ClearanceFunctions(CasadiKinematics(model), build_collision_model(SC), X_GB, False)
    out = dict(pos=np.inf, vel=0.0, acc=0.0, tau=0.0, grasp=0.0, clear=np.inf)
    for t in np.arange(0.0, plan.traj.duration, dt):
        q, qd, qdd = plan.traj.sample(t)
        held = t <= plan.t_release
        out['pos'] = min(out['pos'], np.min(q - model.lowerPositionLimit), np.min(model.upperPositionLimit - q))
        out['vel'] = max(out['vel'], np.max(np.abs(qd) / SC.velocity_limits))
        out['acc'] = max(out['acc'], np.max(np.abs(qdd) / SC.acceleration_limits))
        tau = pin.rnea(m_b, d_b, q, qd, qdd) if held else pin.rnea(model, d, q, qd, qdd)
        out['tau'] = max(out['tau'], np.max(np.abs(tau) / SC.torque_limits))
        out['clear'] = min(out['clear'], (cf_b if held else cf)(q).min())
        if held:
            pin.forwardKinematics(model, d, q, qd, qdd)
            pin.updateFramePlacements(model, d)
            V = pin.getFrameVelocity(model, d, fid, pin.LOCAL_WORLD_ALIGNED)
            A = pin.getFrameClassicalAcceleration(model, d, fid, pin.LOCAL_WORLD_ALIGNED)
            F, n = grasp_wrench_G(d.oMf[fid].rotation, A.linear, V.angular, A.angular, X_GB,
                                  b.mass_kg, np.array([0, 0, b.com_z_m]),
                                  np.diag(b.inertia_com_kg_m2))
            out['grasp'] = max(out['grasp'], grasp_utilisation(F, n, cap).max())
    return out


def test_limits_hold_densely_between_knots(model, plans):
    """Position inside the URDF limits, |qd| <= limit, |qdd| <= limit,
    |tau| <= limit (bottle included until release), grasp utilisation <=
    1/safety factor, clearance >= margin (2 mm tolerance for the sampling)."""
    for rel, plan in plans:
        c = _independent_check(model, plan)
        assert c['pos'] >= 0.0
        assert c['vel'] <= 1.0 + 1e-3
        assert c['acc'] <= 1.0 + 1e-3
        assert c['tau'] <= 1.0 + 1e-3
        assert c['grasp'] <= 1.0 / OPTS.grasp_safety_factor + 2e-3
        assert c['clear'] >= OPTS.clearance_margin_m - 2e-3
        # The planner's own dense check agrees with the independent one.
        assert abs(plan.diagnostics['max_torque_ratio'] - c['tau']) < 0.02
        assert abs(plan.diagnostics['max_grasp_ratio'] - c['grasp']) < 0.02


def test_release_state_is_met(model, plans):
    """At t_release the bottle (TCP pose * X_GB, rigid grasp) has the
    requested pose, COM velocity and angular velocity."""
    d = model.createData()
    fid = model.getFrameId(rm.TCP_FRAME)
    for rel, plan in plans:
        q, qd, _ = plan.traj.sample(plan.t_release)
        pin.forwardKinematics(model, d, q, qd)
        pin.updateFramePlacements(model, d)
        X_WG = d.oMf[fid].homogeneous
        V = pin.getFrameVelocity(model, d, fid, pin.LOCAL_WORLD_ALIGNED)
        X_WB = X_WG @ X_GB
        # Either the requested pose or the same axisymmetric bottle turned by pi about z_B.
        assert np.abs(X_WB[:3, 3] - rel.X_WB[:3, 3]).max() < 1e-4
        assert np.abs(X_WB[:3, 2] - rel.X_WB[:3, 2]).max() < 1e-4
        assert np.abs(np.abs(X_WB[:3, 1] @ rel.X_WB[:3, 1]) - 1) < 1e-6
        p_cm = X_WB[:3, :3] @ [0, 0, SC.bottle.com_z_m] + X_WB[:3, 3]
        v_cm = V.linear + np.cross(V.angular, p_cm - X_WG[:3, 3])
        assert np.abs(v_cm - rel.v_WBcm).max() < 1e-3
        assert np.abs(V.angular - rel.w_WB).max() < 1e-3


def test_trajectory_shape_starts_and_ends_at_rest(q_start, plans):
    for rel, plan in plans:
        tr = plan.traj
        assert tr.joint_names == ARM_JOINT_NAMES
        tr.validate(expected_names=ARM_JOINT_NAMES)
        assert np.abs(tr.q[0] - q_start).max() < 1e-6
        assert np.abs(tr.qd[0]).max() < 1e-6 and np.abs(tr.qd[-1]).max() < 1e-6
        assert np.abs(tr.qdd[-1]).max() < 1e-6
        assert 0.3 < plan.t_release < tr.duration
        assert np.max(np.diff(tr.t)) <= 0.1    # knots dense enough for the quintic interpolation


def test_unreachable_and_too_fast_releases_raise_with_reason(q_start):
    with pytest.raises(SwingInfeasible, match='release pose'):
        plan_swing(SC, q_start, make_release(p_cm=(1.6, 0.0, 0.3)), X_GB, OPTS)
    with pytest.raises(SwingInfeasible, match='joint velocity limit'):
        plan_swing(SC, q_start, make_release(w_y=-12.0, speed=3.0), X_GB, OPTS)


def test_weak_grip_raises_naming_the_grasp(q_start):
    """At 3 N grip force (capacity ~ 0.06 N m about the flip axis) the release
    demands more than the pads can hold: the reason names the grasp."""
    sc = load_scenario(overrides={'gripper': {'grip_force_n': 3.0}})
    with pytest.raises(SwingInfeasible, match='grasp'):
        plan_swing(sc, q_start, make_release(), X_GB, OPTS)


def test_release_pitch_torque_is_bounded_independently(model, plans):
    """The pad torque about the flip axis y_G at the release instant, from
    Pinocchio's TCP acceleration and the bottle's Newton-Euler equations
    (grasp_wrench_G), stays within SwingOptions.release_pitch_torque_max_nm
    when the plan reports an unloaded release."""
    from bottleflip_planner.swing.grasp_wrench import grasp_wrench_G
    d = model.createData()
    fid = model.getFrameId(rm.TCP_FRAME)
    b = SC.bottle
    checked = 0
    for rel, plan in plans:
        if not plan.diagnostics['unloaded_release']:
            continue
        q, qd, qdd = plan.traj.sample(plan.t_release)
        pin.forwardKinematics(model, d, q, qd, qdd)
        pin.updateFramePlacements(model, d)
        V = pin.getFrameVelocity(model, d, fid, pin.LOCAL_WORLD_ALIGNED)
        A = pin.getFrameClassicalAcceleration(model, d, fid, pin.LOCAL_WORLD_ALIGNED)
        _, n_G = grasp_wrench_G(d.oMf[fid].rotation, A.linear, V.angular, A.angular, X_GB,
                                b.mass_kg, np.array([0, 0, b.com_z_m]),
                                np.diag(b.inertia_com_kg_m2))
        assert abs(n_G[1]) <= OPTS.release_pitch_torque_max_nm + 0.01, n_G
        checked += 1
    assert checked >= 1, 'no plan had an unloaded release'
