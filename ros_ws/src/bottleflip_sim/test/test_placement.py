"""Reset placement checks (placement.py), without PyBullet: each bad input is
refused with the field named, good ones give an exact upright rest pose."""
import math

import numpy as np
import pytest

from bottleflip_sim.placement import (MIN_PLATFORM_DISTANCE_M, RESET_HEIGHT_TOLERANCE_M, WorldError,
                                      check_bottle_pose, check_target_xyz, default_bottle_pose,
                                      random_bottle_pose)

START_C = np.array([0.55, 0.0, 0.0])       # top centre, m
START_S = np.array([0.3, 0.3, 0.2])        # size, m
TARGET_S = np.array([0.3, 0.3, 0.2])


def _Rz(a):
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1.0]])


def test_target_checks_name_the_field_and_the_limit():
    assert np.allclose(check_target_xyz([1.7, 0.2, 0.1], -0.75, TARGET_S, START_C, START_S), [1.7, 0.2, 0.1])
    bad = {'3 finite numbers': [np.nan, 0, 0], 'must be >= 0.5 m': [0.3, 0.2, 0.0],
           'outside (-0.75, 2.0] m': [1.5, 0.0, 2.5], 'would overlap the start': [0.55, 0.25, 0.0]}
    for expect, xyz in bad.items():
        with pytest.raises(WorldError, match=r'^target_pose: .*' + expect.replace('(', r'\(')):
            check_target_xyz(xyz, -0.75, TARGET_S, START_C, START_S)
    with pytest.raises(WorldError, match='3 finite'):
        check_target_xyz([1.0, 2.0], -0.75, TARGET_S, START_C, START_S)
    assert MIN_PLATFORM_DISTANCE_M == 0.5


def test_bottle_pose_is_cleaned_to_an_exact_rest_pose():
    X = np.eye(4)
    X[:3, :3] = _Rz(0.4) @ np.array([[1, 0, 0], [0, math.cos(0.01), -math.sin(0.01)],
                                     [0, math.sin(0.01), math.cos(0.01)]])       # 0.6 deg tilt
    X[:3, 3] = START_C + [0.02, -0.03, 0.003]
    Xc = check_bottle_pose(X, START_C, START_S, 0.03)
    assert np.allclose(Xc[:3, 2], [0, 0, 1]) and Xc[2, 3] == START_C[2]           # upright, on the top
    assert math.atan2(Xc[1, 0], Xc[0, 0]) == pytest.approx(0.4, abs=1e-4)          # yaw kept
    assert np.allclose(Xc[:2, 3], X[:2, 3])


def test_bad_bottle_poses_are_refused():
    def at(R, p):
        X = np.eye(4)
        X[:3, :3], X[:3, 3] = R, p
        return X
    tilt = np.array([[1, 0, 0], [0, math.cos(0.1), -math.sin(0.1)], [0, math.sin(0.1), math.cos(0.1)]])
    bad = {'finite 4x4': np.full((4, 4), np.nan), 'not a rotation': at(2 * np.eye(3), START_C),
           'upright': at(tilt, START_C), 'not on the start platform top': at(np.eye(3), START_C + [0, 0, 0.01]),
           'footprint': at(np.eye(3), START_C + [0.13, 0, 0])}
    for expect, X in bad.items():
        with pytest.raises(WorldError, match='^bottle_pose: .*' + expect):
            check_bottle_pose(X, START_C, START_S, 0.03)
    assert RESET_HEIGHT_TOLERANCE_M == 0.005


def test_random_and_default_poses():
    a, yaw = 0.05, 0.5
    poses = [random_bottle_pose(np.random.default_rng(s), START_C, a, yaw) for s in range(50)]
    off = np.array([X[:2, 3] - START_C[:2] for X in poses])
    yaws = np.array([math.atan2(X[1, 0], X[0, 0]) for X in poses])
    assert np.all(np.abs(off) <= a) and np.all(np.abs(yaws) <= yaw) and off.std() > 0.01
    same = random_bottle_pose(np.random.default_rng(3), START_C, a, yaw)
    assert np.array_equal(same, poses[3])                                          # seeded
    X = default_bottle_pose(START_C, [0.01, -0.02])
    assert np.allclose(X[:3, 3], START_C + [0.01, -0.02, 0]) and np.allclose(X[:3, :3], np.eye(3))
