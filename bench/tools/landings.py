"""Random landed bottles in the simulator, for testing the scene camera's
landed-bottle perception against ground truth (bench_landed_bottle.py and
the perception tests).

Each landing is made by physics, not posed: the bottle is spawned free just
above the platform top or the floor, in one of the `KINDS`, with a small
random velocity, and stepped until it rests; the ground truth is the
bottle's pose then (World.bottle_pose, evaluation only).

- upright_on: standing on the platform top, anywhere the footprint fits;
- fallen_on: lying on the platform top in a random direction;
- edge: dropped near the platform edge, any orientation (on or off after it settles);
- upright_off / fallen_off: on the floor within 0.45 m of the platform centre.
"""
from __future__ import annotations

import math

import numpy as np

from bottleflip_core.rotations import X_from, rotation_from_rotvec

KINDS = ('upright_on', 'fallen_on', 'edge', 'upright_off', 'fallen_off')


def _lying_R(rng) -> np.ndarray:
    yaw = rng.uniform(-math.pi, math.pi)
    # z_B horizontal along yaw: rotate +90 deg about the horizontal axis perpendicular to it
    axis = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    return rotation_from_rotvec(axis * (math.pi / 2))


def make_landing(world, rng: np.random.Generator, kind: str, settle_s: float = 1.5) -> np.ndarray:
    """Spawn the bottle for a landing of `kind` near the world's target
    platform, step until it rests (at most settle_s) and return its pose X_WB
    (4x4, world; ground truth for scoring)."""
    sc = world.sc
    c = np.asarray(world.target_center, float)
    half = 0.5 * np.asarray(sc.target_platform.size_xyz[:2], float)
    r = sc.bottle.body_radius_m
    if kind == 'upright_on':
        xy = c[:2] + rng.uniform(-1, 1, 2) * (half - r - 0.004)
        R = rotation_from_rotvec(np.r_[rng.normal(0, 0.02, 2), 0.0]) @ rotation_from_rotvec(
            [0, 0, rng.uniform(-math.pi, math.pi)])
        p = np.r_[xy, c[2] + 0.003]
    elif kind == 'fallen_on':
        R = _lying_R(rng)
        xy = c[:2] + rng.uniform(-0.5, 0.5, 2) * half
        p = np.r_[xy, c[2] + r + 0.003] - R[:, 2] * 0.09
    elif kind == 'edge':
        axis = rng.normal(size=3)
        R = rotation_from_rotvec(axis / np.linalg.norm(axis) * rng.uniform(0, math.pi))
        side = rng.integers(4)
        xy = c[:2] + rng.uniform(-1, 1, 2) * half
        k = side % 2
        xy[k] = c[k] + (1 if side < 2 else -1) * (half[k] + rng.uniform(-0.04, 0.02))
        p = np.r_[xy, c[2] + 0.12] - R[:, 2] * 0.09
    elif kind in ('upright_off', 'fallen_off'):
        z = sc.floor.z_m
        while True:
            xy = c[:2] + rng.uniform(-0.45, 0.45, 2)
            if np.any(np.abs(xy - c[:2]) > half + 0.12):
                break
        if kind == 'upright_off':
            R = rotation_from_rotvec([0, 0, rng.uniform(-math.pi, math.pi)])
            p = np.r_[xy, z + 0.003]
        else:
            R = _lying_R(rng)
            p = np.r_[xy, z + r + 0.003] - R[:, 2] * 0.09
    else:
        raise ValueError(f'unknown landing kind {kind!r} (known: {", ".join(KINDS)})')
    v = np.r_[rng.normal(0, 0.05, 2), 0.0]
    world.spawn_free_bottle(X_from(R=R, p=p), v_WBcm=v)
    n = int(settle_s / world.dt)
    for i in range(n):
        world.step()
        if i > 200 and i % 50 == 0:
            st = world.bottle_state()
            if np.linalg.norm(st.v_WBcm) < 0.005 and np.linalg.norm(st.w_WB) < 0.05:
                break
    return world.bottle_pose()


__all__ = ['KINDS', 'make_landing']
