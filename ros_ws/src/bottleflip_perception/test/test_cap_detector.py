"""Cap detector on PyBullet-rendered images with known ground truth.

The scene: robot at home_q (its fingers in the image), both platforms, the
floor and the bottle placed at a known pose (perception_scene.py)."""
import os
import sys

import numpy as np
import pybullet as p
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from perception_scene import PerceptionScene, R_axis_angle, X_from  # noqa: E402

from bottleflip_perception.cap_detector import (BAD_IMAGE, NOT_VISIBLE, OK, detect_cap,  # noqa: E402
                                                load_detector_params)
from bottleflip_perception.paper_baseline import detect_cap_paper  # noqa: E402

CAP_ERR_NOISE_OFF_M = 0.002
CAP_ERR_NOISE_ON_M = 0.003


@pytest.fixture(scope='module')
def scene():
    s = PerceptionScene()
    yield s
    s.close()


@pytest.fixture(scope='module')
def params():
    return load_detector_params()


def _err(det, scene):
    return float(np.linalg.norm(det.p_W_cap - scene.p_W_cap_true()))


def test_camera_pose_matches_simulator_link(scene):
    """Pinocchio FK of camera_optical equals PyBullet's link pose (1e-6 m)."""
    c = scene.client
    jid = [i for i in range(p.getNumJoints(scene.robot, physicsClientId=c))
           if p.getJointInfo(scene.robot, i, physicsClientId=c)[12].decode() == 'camera_optical'][0]
    pos, quat = p.getLinkState(scene.robot, jid, computeForwardKinematics=True, physicsClientId=c)[4:6]
    R = np.asarray(p.getMatrixFromQuaternion(quat)).reshape(3, 3)
    assert np.linalg.norm(np.asarray(pos) - scene.X_WC[:3, 3]) < 1e-6
    assert np.linalg.norm(R - scene.X_WC[:3, :3]) < 1e-6


@pytest.mark.parametrize('dx,dy,yaw', [(0.0, 0.0, 0.0), (0.04, -0.045, 1.0), (-0.045, 0.04, 2.5)])
def test_upright_noise_off(scene, params, dx, dy, yaw):
    scene.place_upright(dx, dy, yaw)
    _, depth = scene.render(noise=False)
    det = detect_cap(depth, scene.model, scene.X_WC, scene.shape, params)
    assert det.status == OK, det.message
    assert _err(det, scene) < CAP_ERR_NOISE_OFF_M
    assert np.degrees(det.tilt_rad) < 2.0
    assert det.cap_points > 50 and det.bottle_points > 500
    assert np.all(np.linalg.eigvalsh(det.cov_cap) > 0)


def test_upright_noise_on(scene, params):
    """Five random placements with depth noise: every cap within 3 mm; the
    reported covariance covers the error (Mahalanobis distance < 4) without
    being uselessly wide (total sd < 1.5 mm)."""
    rng = np.random.default_rng(3)
    errs, sds, mahal = [], [], []
    for _ in range(5):
        dx, dy = rng.uniform(-0.05, 0.05, 2)
        scene.place_upright(dx, dy, rng.uniform(-np.pi, np.pi))
        _, depth = scene.render(rng=rng, noise=True)
        det = detect_cap(depth, scene.model, scene.X_WC, scene.shape, params)
        assert det.status == OK, det.message
        errs.append(_err(det, scene))
        sds.append(float(np.sqrt(np.trace(det.cov_cap))))
        e = det.p_W_cap - scene.p_W_cap_true()
        mahal.append(float(np.sqrt(e @ np.linalg.solve(det.cov_cap, e))))
        assert np.degrees(det.tilt_rad) < 3.0
    assert max(errs) < CAP_ERR_NOISE_ON_M, errs
    assert max(mahal) < 4.0, (mahal, errs)
    assert max(sds) < 0.0015, sds


def test_tipped_bottle_is_tipped(scene, params):
    """A bottle leaning 25 deg on its base rim and one lying on its side."""
    sh = scene.shape
    # Leaning about world x: base rim on the platform.
    tilt = np.radians(25.0)
    R = R_axis_angle([1, 0, 0], tilt)
    o = scene.sc.p_W_start + [0.0, 0.0, sh.body_radius * np.sin(tilt)]
    scene.place_bottle(X_from(R, o))
    _, depth = scene.render(rng=np.random.default_rng(5), noise=True)
    det = detect_cap(depth, scene.model, scene.X_WC, scene.shape, params)
    assert det.status == OK, det.message
    assert abs(np.degrees(det.tilt_rad) - 25.0) < 3.0
    assert _err(det, scene) < 0.005
    # Lying along world y, cap towards +y.
    R = R_axis_angle([1, 0, 0], -np.pi / 2)
    scene.place_bottle(X_from(R, scene.sc.p_W_start + [0.0, -0.08, sh.body_radius]))
    _, depth = scene.render(rng=np.random.default_rng(6), noise=True)
    det = detect_cap(depth, scene.model, scene.X_WC, scene.shape, params)
    assert det.status == OK, det.message
    assert abs(np.degrees(det.tilt_rad) - 90.0) < 5.0
    assert det.axis_W[1] > 0.95          # base -> cap points along +y
    assert _err(det, scene) < 0.005


def test_bad_images(scene, params):
    m = scene.model
    for depth, why in ((np.full((m.height, m.width), np.nan, np.float32), 'valid'),
                       (np.zeros((m.height, m.width), np.float32), 'valid'),
                       (np.ones((m.height // 2, m.width), np.float32), 'camera_info'),
                       (np.ones((m.height, m.width, 3), np.float32), '2-D')):
        det = detect_cap(depth, m, scene.X_WC, scene.shape, params)
        assert det.status == BAD_IMAGE and why in det.message, det.message
    # Mostly dropouts: 90 % of the pixels NaN.
    scene.place_upright()
    _, depth = scene.render(noise=False)
    depth[np.random.default_rng(0).random(depth.shape) < 0.9] = np.nan
    det = detect_cap(depth, m, scene.X_WC, scene.shape, params)
    assert det.status == BAD_IMAGE


def test_bottle_out_of_view_is_not_visible(scene, params):
    scene.place_upright()
    X = scene.X_WB.copy()
    X[:3, 3] = scene.sc.p_W_target            # on the target platform, 1 m away
    scene.place_bottle(X)
    _, depth = scene.render(rng=np.random.default_rng(1), noise=True)
    det = detect_cap(depth, scene.model, scene.X_WC, scene.shape, params)
    assert det.status == NOT_VISIBLE and 'no object' in det.message, det.message


def test_closest_point_is_not_the_cap(scene, params):
    """The finger tips are the closest points in the home view: the paper's
    method is centimetres off, the model fit is not."""
    scene.place_upright(0.02, 0.03, 0.5)
    _, depth = scene.render(rng=np.random.default_rng(2), noise=True)
    ours = detect_cap(depth, scene.model, scene.X_WC, scene.shape, params)
    paper = detect_cap_paper(depth, scene.model, scene.X_WC)
    assert ours.status == OK and _err(ours, scene) < CAP_ERR_NOISE_ON_M
    assert _err(paper, scene) > 0.05


def test_partial_view(scene, params):
    """Camera moved so the bottle is cut by the image border: still ok with
    the cap in view (error < 5 mm), not visible once the cap leaves the image."""
    scene.place_upright()
    q = scene.sc.home_q.copy()
    results = []
    for joint, dq in ((5, -0.4), (0, 0.25)):
        q2 = q.copy()
        q2[joint] += dq
        X_WC = scene.fk.X_WC(q2)
        scene.set_q(q2)
        _, depth = scene.render(rng=np.random.default_rng(4), noise=True)
        det = detect_cap(depth, scene.model, X_WC, scene.shape, params)
        results.append(det)
    scene.set_q(q)
    near, far = results
    assert near.status == OK and near.extra['touches_border'], near.message
    assert _err(near, scene) < 0.005
    assert far.status == NOT_VISIBLE and 'out of view' in far.message, far.message


def test_tall_distractor_next_to_the_bottle(scene, params):
    """A 26 cm tall box on the platform beside the bottle: its top is the
    closest point and its cluster the largest; the detector still takes the
    bottle-shaped cluster."""
    half = [0.04, 0.04, 0.13]
    pos = (scene.sc.p_W_start + [0.0, -0.09, half[2]]).tolist()
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=scene.client)
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, physicsClientId=scene.client)
    box = p.createMultiBody(0, col, vis, basePosition=pos, physicsClientId=scene.client)
    try:
        scene.place_upright(0.02, 0.04, 0.0)
        _, depth = scene.render(rng=np.random.default_rng(7), noise=True)
        det = detect_cap(depth, scene.model, scene.X_WC, scene.shape, params)
        paper = detect_cap_paper(depth, scene.model, scene.X_WC)
    finally:
        p.removeBody(box, physicsClientId=scene.client)
    assert det.status == OK, det.message
    assert det.extra['candidates'] >= 2
    assert _err(det, scene) < CAP_ERR_NOISE_ON_M
    assert _err(paper, scene) > 0.05


def test_home_view_sees_the_whole_bottle(scene, params):
    """The scenario's camera mount: from home_q the bottle at each corner of
    the +-random_xy_offset_m square is fully inside the image (not at the
    border) and its cap is seen."""
    a = scene.sc.bottle.random_xy_offset_m
    for dx, dy in ((-a, -a), (-a, a), (a, -a), (a, a)):
        scene.place_upright(dx, dy, 0.0)
        _, depth = scene.render(noise=False)
        det = detect_cap(depth, scene.model, scene.X_WC, scene.shape, params)
        assert det.status == OK, (dx, dy, det.message)
        assert not det.extra['touches_border'], (dx, dy)
        assert det.cap_points > 50 and det.bottle_points > 1500, (dx, dy, det.cap_points, det.bottle_points)
