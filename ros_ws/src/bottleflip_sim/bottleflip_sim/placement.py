"""Where a scene reset may put the bottle and the target platform.

Checks of the reset inputs (ResetScene.srv) against the scene's geometry, and
the bottle's default and randomised rest poses on the start platform. Plain
numpy: no PyBullet, no ROS.

Frames: W = world (robot base, z up); B = bottle frame (base-disc centre,
z_B to the cap). Poses are 4x4 matrices; platforms are given by their top
face centre and full size (m).
"""
from __future__ import annotations

import math

import numpy as np

from bottleflip_core.request_limits import fmt
from bottleflip_sim.outcome import footprint_inside

# Bottle pose given to reset(): how far off the platform top (m) and from
# upright (rad) it may be.
RESET_HEIGHT_TOLERANCE_M = 0.005
RESET_TILT_TOLERANCE_RAD = math.radians(2.0)
# Target platform: nearer than this to the robot base (horizontal, m) is refused.
# A limit of the scene (the platform must stand clear of the robot base), not
# of throwing: which targets a throw may aim at is the planner's `targets:`
# limits (bottleflip_planner/config/planner.yaml); the sim places any target
# a test or campaign asks for, within the scene.
MIN_PLATFORM_DISTANCE_M = 0.5
# Highest allowed target top (m, world z).
MAX_TARGET_HEIGHT_M = 2.0


class WorldError(ValueError):
    """Bad input to the world (reset or execute); the message names the field."""


def _m(v: float) -> str:
    """A length (m) for a message: mm resolution, 4 significant digits when huge."""
    return f'{v:.3f}' if abs(v) < 1e6 else fmt(v)


def _upright(yaw: float, p_W) -> np.ndarray:
    """X_WB standing upright with yaw (rad) about z_W at position p_W (m)."""
    X = np.eye(4)
    X[:3, :3] = np.array([[math.cos(yaw), -math.sin(yaw), 0],
                          [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
    X[:3, 3] = p_W
    return X


def check_target_xyz(xyz, floor_z_m: float, target_size, start_center, start_size) -> np.ndarray:
    """The target platform's top centre `xyz` (W, m) as a checked (3,) array.
    Raises WorldError (field target_pose) when it is not 3 finite numbers,
    nearer than MIN_PLATFORM_DISTANCE_M to the robot base, outside
    (floor_z_m, MAX_TARGET_HEIGHT_M] in height, or when a platform of
    target_size (m) there would overlap the start platform (top centre
    start_center, size start_size, m)."""
    xyz = np.asarray(xyz, float).reshape(-1)
    if xyz.shape != (3,) or not np.all(np.isfinite(xyz)):
        raise WorldError(f'target_pose: position must be 3 finite numbers, got {fmt(xyz)}')
    d = float(np.hypot(xyz[0], xyz[1]))
    if d < MIN_PLATFORM_DISTANCE_M:
        raise WorldError(f'target_pose: platform top centre {_m(d)} m from the robot base; '
                         f'must be >= {MIN_PLATFORM_DISTANCE_M} m')
    if not floor_z_m < xyz[2] <= MAX_TARGET_HEIGHT_M:
        raise WorldError(f'target_pose: top height z={_m(xyz[2])} m outside '
                         f'({floor_z_m}, {MAX_TARGET_HEIGHT_M}] m')
    half = (np.asarray(start_size, float)[:2] + np.asarray(target_size, float)[:2]) / 2.0
    if np.all(np.abs(xyz[:2] - np.asarray(start_center, float)[:2]) < half):
        raise WorldError('target_pose: target platform would overlap the start platform')
    return xyz


def check_bottle_pose(X_WB, start_center, start_size, body_radius_m: float) -> np.ndarray:
    """The bottle's rest pose for a requested X_WB (4x4, W): the same
    position and yaw, exactly upright, base exactly on the start platform top
    (top centre start_center, size start_size, m). Raises WorldError (field
    bottle_pose) when X_WB is not a finite rigid pose, tilted more than
    RESET_TILT_TOLERANCE_RAD, more than RESET_HEIGHT_TOLERANCE_M off the top,
    or its footprint (radius body_radius_m) is not entirely on the top."""
    X = np.asarray(X_WB, float)
    if X.shape != (4, 4) or not np.all(np.isfinite(X)):
        raise WorldError('bottle_pose: must be a finite 4x4 pose')
    R = X[:3, :3]
    if np.linalg.norm(R.T @ R - np.eye(3)) > 1e-4 or np.linalg.det(R) < 0:
        raise WorldError('bottle_pose: orientation is not a rotation (normalise the quaternion)')
    if math.acos(float(np.clip(R[2, 2], -1, 1))) > RESET_TILT_TOLERANCE_RAD:
        raise WorldError(f'bottle_pose: bottle must stand upright on the start platform '
                         f'(tilt <= {math.degrees(RESET_TILT_TOLERANCE_RAD):.1f} deg)')
    top_z = start_center[2]
    if abs(X[2, 3] - top_z) > RESET_HEIGHT_TOLERANCE_M:
        raise WorldError(f'bottle_pose: base z={_m(X[2, 3])} m is not on the start platform top '
                         f'(z={top_z:.4f} +- {RESET_HEIGHT_TOLERANCE_M} m)')
    if not footprint_inside(X[:3, 3], body_radius_m, start_center, start_size):
        raise WorldError(f'bottle_pose: footprint at ({_m(X[0, 3])}, {_m(X[1, 3])}) m is not '
                         f'entirely on the start platform top centred at '
                         f'({start_center[0]:.3f}, {start_center[1]:.3f}) m')
    # Stand exactly upright on the top (a rest pose, not a drop).
    yaw = math.atan2(R[1, 0], R[0, 0])
    return _upright(yaw, [X[0, 3], X[1, 3], top_z])


def random_bottle_pose(rng: np.random.Generator, start_center, xy_offset_max_m: float,
                       yaw_max_rad: float) -> np.ndarray:
    """X_WB (4x4) upright on the start top, offset from its centre
    start_center (m) by uniform draws in +-xy_offset_max_m (m, x then y) and
    turned by a uniform yaw in +-yaw_max_rad, drawn in that order from rng."""
    a = float(xy_offset_max_m)
    off = rng.uniform(-a, a, 2)
    yaw = float(rng.uniform(-float(yaw_max_rad), float(yaw_max_rad)))
    return _upright(yaw, [start_center[0] + off[0], start_center[1] + off[1], start_center[2]])


def default_bottle_pose(start_center, xy_offset_m) -> np.ndarray:
    """X_WB (4x4) upright, unturned, on the start top centred at start_center
    (m), offset by xy_offset_m (m)."""
    off = np.asarray(xy_offset_m, float)
    X = np.eye(4)
    X[:3, 3] = [start_center[0] + off[0], start_center[1] + off[1], start_center[2]]
    return X
