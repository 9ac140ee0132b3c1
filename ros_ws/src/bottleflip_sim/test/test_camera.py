"""Camera model: the rendered pixels follow the pinhole K exactly (noise off),
and the noise model has the configured statistics."""
import numpy as np
import pybullet as p
import pytest

from bottleflip_core.camera_model import CameraModel, deproject, deproject_image, project
from bottleflip_sim.camera import render
from bottleflip_core.rotations import R_from_rpy
from bottleflip_core.scenario import load_scenario


@pytest.fixture(scope='module')
def client():
    c = p.connect(p.DIRECT)
    yield c
    p.disconnect(c)


@pytest.fixture
def model():
    return CameraModel.from_scenario(load_scenario())


def _box(client, half, pos):
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    return p.createMultiBody(0, col, vis, basePosition=pos, physicsClientId=client)


def _X(rpy, xyz):
    X = np.eye(4)
    X[:3, :3] = R_from_rpy(rpy)
    X[:3, 3] = xyz
    return X


def test_intrinsics_from_scenario(model):
    sc = load_scenario()
    K = model.K
    assert K.shape == (3, 3)
    assert abs(K[0, 0] - sc.camera.fx) < 1e-12 and abs(K[1, 2] - sc.camera.cy) < 1e-12
    assert (model.width, model.height) == (sc.camera.width, sc.camera.height)
    assert abs(model.sigma_quad_per_m - sc.camera.depth_noise.sigma_quad_per_m) < 1e-12


def test_project_deproject_round_trip(model):
    rng = np.random.default_rng(0)
    p_C = rng.uniform([-0.2, -0.2, 0.1], [0.2, 0.2, 1.0], size=(50, 3))
    u, v = project(p_C, model)
    back = deproject(u, v, p_C[:, 2], model)
    assert np.max(np.abs(back - p_C)) < 1e-12


def test_tilted_plane_deprojects_onto_plane(client, model):
    """Every valid pixel of a plane z_W = 0 seen obliquely (off-centre principal
    point too) deprojects to within 0.5 mm of the plane: checks the projection
    matrix, the pixel-centre convention and the depth linearisation together."""
    body = _box(client, [2, 2, 0.05], [0, 0, -0.05])
    try:
        for cx, cy in ((159.5, 119.5), (141.2, 131.7)):
            model.cx, model.cy = cx, cy
            for rpy in ([np.pi + 0.5, 0.3, 0.0], [np.pi - 0.4, -0.5, 1.0]):
                X_WC = _X(rpy, [0.1, -0.1, 0.6])
                _, depth = render(client, X_WC, model, noise=False)
                ok = np.isfinite(depth)
                assert ok.mean() > 0.99
                p_C = deproject_image(depth, model)[ok]
                p_W = p_C @ X_WC[:3, :3].T + X_WC[:3, 3]
                assert np.max(np.abs(p_W[:, 2])) < 5e-4, (cx, cy, rpy)
    finally:
        p.removeBody(body, physicsClientId=client)


def test_known_point_deprojects_within_2mm(client, model):
    """The top-face centre of a box at a known pose: its nearest pixel's depth
    deprojects to within 2 mm of it (noise off); the silhouette matches the
    pinhole prediction to the pixel."""
    half = [0.04, 0.03, 0.05]
    p_W_top = np.array([0.52, 0.03, 0.10])
    body = _box(client, half, (p_W_top - [0, 0, half[2]]).tolist())
    try:
        X_WC = _X([np.pi + 0.2, 0.15, 0.3], [0.45, -0.05, 0.45])
        _, depth = render(client, X_WC, model, noise=False)
        X_CW = np.linalg.inv(X_WC)
        p_C = X_CW[:3, :3] @ p_W_top + X_CW[:3, 3]
        u, v = project(p_C, model)
        ui, vi = int(round(float(u))), int(round(float(v)))
        p_C_meas = deproject(ui, vi, depth[vi, ui], model)
        p_W_meas = X_WC[:3, :3] @ p_C_meas + X_WC[:3, 3]
        assert np.linalg.norm(p_W_meas - p_W_top) < 2e-3
        # Top face corners: every pixel centre strictly inside the projected top
        # quad is covered, with depth on the top face (z_W = 0.10 within 0.5 mm).
        corners = np.array([[sx * half[0], sy * half[1], 0] for sx, sy in
                            ((-1, -1), (1, -1), (1, 1), (-1, 1))]) + p_W_top
        cu, cv = project(corners @ X_CW[:3, :3].T + X_CW[:3, 3], model)
        poly = np.stack([cu, cv], 1)
        import cv2
        mask = np.zeros(depth.shape, np.uint8)
        inner = cv2.convexHull(poly.astype(np.float32))
        H, W = depth.shape
        vv, uu = np.mgrid[0:H, 0:W]
        dist = np.array([cv2.pointPolygonTest(inner, (float(a), float(b)), True)
                         for a, b in zip(uu.ravel(), vv.ravel())]).reshape(H, W)
        mask = dist > 0.3
        pts = deproject_image(depth, model)[mask]
        pts_W = pts @ X_WC[:3, :3].T + X_WC[:3, 3]
        assert mask.sum() > 300
        assert np.max(np.abs(pts_W[:, 2] - 0.10)) < 5e-4
    finally:
        p.removeBody(body, physicsClientId=client)


def test_empty_scene_is_all_nan(client, model):
    _, depth = render(client, _X([np.pi, 0, 0], [0, 0, 1.0]), model, noise=False)
    assert depth.dtype == np.float32 and depth.shape == (model.height, model.width)
    assert np.isnan(depth).all()


def test_noise_statistics(client, model):
    """Depth noise std at z = 0.5 m matches sigma(z) within 10 %, dropouts
    match dropout_fraction within 0.3 percentage points; rgb is uint8 HxWx3."""
    body = _box(client, [2, 2, 0.05], [0, 0, -0.05])
    try:
        X_WC = _X([np.pi, 0, 0], [0, 0, 0.5])
        rgb, clean = render(client, X_WC, model, noise=False)
        assert rgb.dtype == np.uint8 and rgb.shape == (model.height, model.width, 3)
        _, noisy = render(client, X_WC, model, rng=np.random.default_rng(1), noise=True)
        ok = np.isfinite(noisy)
        drop = 1.0 - ok.mean()
        assert abs(drop - model.dropout_fraction) < 0.003
        err = (noisy - clean)[ok]
        sigma = float(model.depth_sigma_m(0.5))
        assert abs(np.std(err) / sigma - 1.0) < 0.10
        assert abs(np.mean(err)) < 0.1 * sigma
    finally:
        p.removeBody(body, physicsClientId=client)
