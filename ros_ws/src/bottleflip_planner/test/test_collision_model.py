"""Sphere model of robot, bottle and scene (collision_model.py)."""
import os

import casadi as ca
import numpy as np
import pytest

from bottleflip_planner.swing.collision_model import (Box, ClearanceFunctions, SPHERES_PER_LINK, _load_stl,
                                                box_signed_distance, build_collision_model)
from bottleflip_planner.kinematics.casadi_fk import CasadiKinematics
from bottleflip_planner.swing.swing_nlp import default_X_GB
from bottleflip_core import robot_model as rm
from bottleflip_core.scenario import load_scenario


@pytest.fixture(scope='module')
def setup():
    sc = load_scenario()
    model = rm.pinocchio_model(sc)
    kin = CasadiKinematics(model)
    cm = build_collision_model(sc)
    return sc, model, kin, cm


def test_spheres_cover_every_mesh_vertex(setup):
    """Every vertex of each iiwa link's collision mesh lies inside one of its spheres."""
    _, _, _, cm = setup
    mesh_dir = os.path.join(os.path.dirname(rm.pybullet_iiwa_urdf_path()), 'meshes')
    for i in range(len(SPHERES_PER_LINK)):
        v = _load_stl(os.path.join(mesh_dir, f'link_{i}.stl'))
        sph = [s for s in cm.spheres if s.frame == f'lbr_iiwa_link_{i}']
        d = np.min([np.linalg.norm(v - s.p_F, axis=1) - s.radius_m for s in sph], axis=0)
        assert d.max() < 1e-9, f'link {i}: vertex {d.max():.4f} m outside'


def test_bottle_spheres_cover_the_body_cylinder(setup):
    sc, _, _, cm = setup
    r, L = sc.bottle.body_radius_m, sc.bottle.body_length_m
    sph = [s for s in cm.spheres if s.group == 'bottle']
    pts = [np.array([r * np.cos(a), r * np.sin(a), z]) for a in np.linspace(0, 2 * np.pi, 12)
           for z in np.linspace(0, L, 15)]
    worst = max(min(np.linalg.norm(p - s.p_F) - s.radius_m for s in sph) for p in pts)
    assert worst < 1e-9


def test_box_signed_distance_numpy_and_casadi():
    box = Box('b', np.array([1.0, 0, -0.5]), np.array([0.1, 0.1, 0.5]))
    pts = {(1.0, 0, 0.3): 0.3, (1.3, 0, -0.5): 0.2, (1.0, 0, -0.45): -0.1,
           (1.2, 0.2, 0.1): np.sqrt(3) * 0.1}
    p = ca.SX.sym('p', 3)
    f = ca.Function('d', [p], [box_signed_distance(p, box)])
    for pt, ref in pts.items():
        assert abs(box_signed_distance(np.array(pt), box) - ref) < 1e-9
        assert abs(float(f(pt)) - ref) < 1e-5


def test_clearance_positive_at_home_and_negative_in_the_platform(setup):
    """Home (bottle above the start platform): all clearances > 3 cm. The TCP
    lowered to 0.10 m above the platform top puts the bottle base inside it."""
    from bottleflip_planner.kinematics.ik import solve_ik
    sc, model, kin, cm = setup
    cf = ClearanceFunctions(kin, cm, default_X_GB(), with_bottle=True)
    assert cf(sc.home_q).min() > 0.03
    X = np.eye(4)
    X[:3, :3] = np.diag([-1.0, 1.0, -1.0])
    X[:3, 3] = [0.55, 0.0, 0.10]
    r = solve_ik(model, rm.TCP_FRAME, X, sc.home_q)
    assert r.success
    d = cf(r.q)
    i = int(np.argmin(d))
    assert d[i] < -0.05 and cf.labels[i] == 'bottle-start_platform'


def test_spheres_are_conservative_against_pybullet_mesh_contacts(setup):
    """Random folded configurations: for every checked link pair (wrist and
    gripper vs shoulder and upper arm) closer than 0.2 m in PyBullet (mesh
    convex hulls), the sphere clearance is no larger than the mesh distance
    (+1 cm): the spheres never see free space where the meshes touch."""
    import pybullet as p
    sc, model, kin, cm = setup
    cf = ClearanceFunctions(kin, cm, default_X_GB(), with_bottle=False)
    cid = p.connect(p.DIRECT)
    try:
        rob = p.loadURDF(rm.write_robot_urdf(sc), useFixedBase=True, physicsClientId=cid)
        names = {p.getJointInfo(rob, j, physicsClientId=cid)[12].decode(): j
                 for j in range(p.getNumJoints(rob, physicsClientId=cid))}
        arm = [next(j for j in range(p.getNumJoints(rob, physicsClientId=cid))
                    if p.getJointInfo(rob, j, physicsClientId=cid)[1].decode() == n)
               for n in [f'lbr_iiwa_joint_{k}' for k in range(1, 8)]]
        link_a = {'link_6': names['lbr_iiwa_link_6'], 'link_7': names['lbr_iiwa_link_7'],
                  'gripper': names[rm.GRIPPER_BODY]}
        link_b = {'link_1': names['lbr_iiwa_link_1'], 'link_2': names['lbr_iiwa_link_2'],
                  'link_3': names['lbr_iiwa_link_3']}
        rng = np.random.default_rng(5)
        n_contacts = 0
        for _ in range(300):
            # Folded elbow and wrist: where the hand meets the upper arm.
            q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
            q[3] = rng.choice([-1, 1]) * rng.uniform(1.7, 2.09)
            q[5] = rng.choice([-1, 1]) * rng.uniform(1.0, 2.09)
            for j, qi in zip(arm, q):
                p.resetJointState(rob, j, qi, physicsClientId=cid)
            d = cf(q)
            for ga, la in link_a.items():
                for gb, lb in link_b.items():
                    pts = p.getClosestPoints(rob, rob, 0.2, la, lb, physicsClientId=cid)
                    if pts:
                        n_contacts += 1
                        mesh = min(c[8] for c in pts)
                        mine = min(d[k] for k, lab in enumerate(cf.labels) if lab == f'{ga}-{gb}')
                        # PyBullet uses the meshes' convex hulls: allow 1 cm.
                        assert mine <= mesh + 0.01, f'{ga}-{gb}: mesh {mesh:.3f} m, spheres {mine:.3f} m'
        assert n_contacts >= 20   # the sample did exercise near pairs
    finally:
        p.disconnect(cid)
