"""The published cap frame and its 6x6 covariance (no ROS)."""
import numpy as np

from bottleflip_core.rotations import rotation_about
from bottleflip_perception.cap_detector import NOT_VISIBLE, OK, CapDetection
from bottleflip_perception.cap_pose import (DEFAULT_TILT_VARIANCE_RAD2, YAW_VARIANCE_RAD2, X_W_cap,
                                            cap_pose_covariance)


def _det(R, cov_tilt=None):
    X_WB = np.eye(4)
    X_WB[:3, :3] = R
    X_WB[:3, 3] = [0.5, 0.1, 0.0]
    cov_cap = np.diag([1e-6, 2e-6, 3e-6])
    return CapDetection(OK, 'ok', p_W_cap=np.array([0.5, 0.1, 0.25]), cov_cap=cov_cap, X_WB=X_WB,
                        cov_tilt_rad2=cov_tilt)


def test_cap_frame_is_bottle_orientation_at_cap_top():
    R = rotation_about([1.0, 0.0, 0.0], 0.3)
    X = X_W_cap(_det(R))
    assert np.allclose(X[:3, :3], R, atol=1e-15) and np.allclose(X[:3, 3], [0.5, 0.1, 0.25])
    assert X_W_cap(CapDetection(NOT_VISIBLE, 'no')) is None
    diverged = _det(R)
    diverged.p_W_cap = np.array([np.nan, 0.0, 0.0])
    assert X_W_cap(diverged) is None
    assert cap_pose_covariance(CapDetection(NOT_VISIBLE, 'no')) is None


def test_covariance_blocks_in_world_axes():
    R = rotation_about([1.0, 1.0, 0.0], 0.4)
    tilt = np.array([[4e-4, 1e-5], [1e-5, 9e-4]])
    C = cap_pose_covariance(_det(R, tilt))
    assert C.shape == (6, 6) and np.allclose(C, C.T, atol=1e-15)
    assert np.array_equal(C[:3, :3], np.diag([1e-6, 2e-6, 3e-6])) and not C[:3, 3:].any()
    Cr = C[3:, 3:]
    a = R[:, 2]                                     # bottle axis in world
    assert abs(a @ Cr @ a - YAW_VARIANCE_RAD2) < 1e-12  # yaw about the axis unobservable
    assert np.allclose(R[:, :2].T @ Cr @ R[:, :2], tilt, atol=1e-15)  # tilts about x_B, y_B
    # no tilt covariance from the fit: the default on both tilt axes
    Cd = cap_pose_covariance(_det(R))[3:, 3:]
    assert np.allclose(R[:, :2].T @ Cd @ R[:, :2], DEFAULT_TILT_VARIANCE_RAD2 * np.eye(2), atol=1e-15)
