"""PyBullet checks of a free bottle: landings and spawned release states.

Used by the landing validation, the tests and bench/bench_release.py. No ROS
import (imports pybullet and bottleflip_sim.bodies). The bottle is *spawned*
(set_bottle_state) before the flight only - never touched afterwards.

Frames: W = world (robot base, z up), B = bottle frame. SI units.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pybullet as p

from bottleflip_core.rotations import rotation_about
from bottleflip_planner.release.flight import BottleParams, tilt_about_flip_axis
from bottleflip_sim import bodies


@dataclass
class ThrowResult:
    """Outcome of one spawned throw, per DESIGN.md's success definition."""

    success: bool
    upright: bool
    on_target: bool
    flip_angle_deg: float
    landing_error_m: float       # settled base centre vs target centre, horizontal
    tilt_deg: float
    settle_time_s: float
    reason: str
    first_impact_t: float = float('nan')
    p_W_final: np.ndarray = field(default_factory=lambda: np.zeros(3))
    impact_angle_deg: float = float('nan')


class FreeBottleScene:
    """A PyBullet DIRECT world with a target platform, a floor and one bottle."""

    def __init__(self, scenario, p_W_target=None, target_size_xyz=None):
        """p_W_target: target platform top centre (world, m); default from scenario."""
        self.sc = scenario
        self.params = BottleParams.from_scenario(scenario)
        self.c = p.connect(p.DIRECT)
        self.rate_hz = scenario.sim.physics_rate_hz
        p.setGravity(0, 0, -self.params.gravity_m_s2, physicsClientId=self.c)
        p.setTimeStep(1.0 / self.rate_hz, physicsClientId=self.c)
        tp = scenario.target_platform
        self.p_W_target = np.asarray(p_W_target if p_W_target is not None else tp.center_xyz,
                                     float)
        self.target_size = np.asarray(target_size_xyz or tp.size_xyz, float)
        self.platform = bodies.create_platform(self.c, self.p_W_target, self.target_size,
                                               tp.friction)
        fl = scenario.floor
        self.floor = bodies.create_floor(self.c, fl.z_m, fl.friction)
        self.bottle = bodies.create_bottle(self.c, scenario, [0, 0, 5.0])

    def close(self):
        """Disconnect the PyBullet client."""
        if self.c is not None:
            p.disconnect(self.c)
            self.c = None

    def __enter__(self):
        return self

    def __exit__(self, *a):
        self.close()

    def move_target(self, p_W_target):
        """Move the target platform so its top centre is at p_W_target (m)."""
        self.p_W_target = np.asarray(p_W_target, float)
        c = self.p_W_target - np.array([0, 0, self.target_size[2] / 2])
        p.resetBasePositionAndOrientation(self.platform, c.tolist(), [0, 0, 0, 1],
                                          physicsClientId=self.c)

    def _contact_body(self):
        """Body id the bottle touches (target platform preferred), or None."""
        cps = p.getContactPoints(self.bottle, physicsClientId=self.c)
        if not cps:
            return None
        ids = {cp[2] for cp in cps}
        return self.platform if self.platform in ids else ids.pop()

    def run(self, X_WB0, w_WB0, v_WBcm0, flip_dir_W=None, max_flight_s=3.0,
            max_settle_s=None) -> ThrowResult:
        """Spawn the bottle at (X_WB0, w_WB0 rad/s, v_WBcm0 m/s) and simulate to rest.

        flip_dir_W: horizontal throw direction (unit) used for the flip angle;
        default = horizontal release velocity."""
        sim = self.sc.sim
        max_settle_s = sim.max_settle_time_s if max_settle_s is None else max_settle_s
        v_settle = sim.settle_speed_m_s
        w_settle = sim.settle_omega_rad_s
        up_tol = math.radians(self.sc.success.upright_tolerance_deg)
        flip_tol = math.radians(self.sc.success.flip_tolerance_deg)
        v0 = np.asarray(v_WBcm0, float)
        d = np.array([v0[0], v0[1], 0.0]) if flip_dir_W is None else np.asarray(flip_dir_W, float)
        d = d / max(np.linalg.norm(d), 1e-12)
        bodies.set_bottle_state(self.c, self.bottle, X_WB0, w_WB0, v_WBcm0)
        dt = 1.0 / self.rate_hz
        prev = tilt_about_flip_axis(np.asarray(X_WB0)[:3, :3], d)
        flip = 0.0
        t = 0.0
        t_imp = None
        imp_angle = float('nan')
        t_rest = None
        first_hit = None
        while True:
            p.stepSimulation(physicsClientId=self.c)
            t += dt
            X = bodies.bottle_pose(self.c, self.bottle)
            if t_imp is None:
                a = tilt_about_flip_axis(X[:3, :3], d)
                flip += (a - prev + math.pi) % (2 * math.pi) - math.pi
                prev = a
                hit = self._contact_body()
                if hit is not None:
                    t_imp = t
                    imp_angle = a
                    first_hit = hit
                elif t > max_flight_s:
                    break
                continue
            w, v = bodies.bottle_velocity(self.c, self.bottle)
            if np.linalg.norm(v) < v_settle and np.linalg.norm(w) < w_settle:
                t_rest = t_rest if t_rest is not None else t
                if t - t_rest > 0.05:
                    break
            else:
                t_rest = None
            if t - t_imp > max_settle_s or X[2, 3] < self.sc.floor.z_m - 0.5:
                break
        X = bodies.bottle_pose(self.c, self.bottle)
        tilt = math.acos(float(np.clip(X[2, 2], -1, 1)))
        upright = tilt <= up_tol
        half = self.target_size[:2] / 2
        rad = self.params.base_radius_m
        rel = X[:2, 3] - self.p_W_target[:2]
        on_top = abs(X[2, 3] - self.p_W_target[2]) < 0.01
        on_target = bool(on_top and np.all(np.abs(rel) <= half - rad + 1e-9))
        flip_ok = abs(abs(flip) - 2 * math.pi * round(abs(flip) / (2 * math.pi))) <= flip_tol \
            and round(abs(flip) / (2 * math.pi)) >= 1
        success = bool(upright and on_target and flip_ok)
        if t_imp is None:
            reason = 'no_contact'
        elif success:
            reason = 'success'
        elif first_hit != self.platform:
            reason = 'missed_platform'
        elif not upright:
            reason = 'fell_over'
        elif not on_target:
            reason = 'footprint_off_target'
        else:
            reason = 'wrong_flip'
        return ThrowResult(success, bool(upright), on_target, math.degrees(flip),
                           float(np.linalg.norm(rel)), math.degrees(tilt),
                           (t - t_imp) if t_imp is not None else float('nan'), reason,
                           t_imp if t_imp is not None else float('nan'), X[:3, 3].copy(),
                           math.degrees(imp_angle))


def landing_spawn(p_W_contact, d_W, impact_angle, vx, vz, w, params: BottleParams,
                  clearance_m=0.001):
    """Spawn state (X_WB, w_WB, v_WBcm) for a landing test: the bottle tilted by
    impact_angle (rad, + = top along d_W) about the flip axis y = z x d, its
    lowest rim point clearance_m above p_W_contact, COM velocity vx along d_W and
    vz up (m/s), pitch rate w (rad/s, + = forward flip)."""
    d = np.asarray(d_W, float) / np.linalg.norm(d_W)
    y = np.cross([0.0, 0.0, 1.0], d)
    R = rotation_about(y, impact_angle) @ np.column_stack([d, y, [0.0, 0.0, 1.0]])
    X = np.eye(4)
    X[:3, :3] = R
    # lowest rim point = base centre + R_b * (horizontal-ish unit in base plane)
    zb = R[:, 2]
    u = np.array([0.0, 0.0, -1.0]) + zb[2] * zb
    u = u / np.linalg.norm(u) if np.linalg.norm(u) > 1e-12 else -d
    low = params.base_radius_m * u
    X[:3, 3] = np.asarray(p_W_contact, float) - low + np.array([0, 0, clearance_m])
    # the clearance fall is tiny; correct vz for it so the contact velocity is vz
    g = params.gravity_m_s2
    vz0 = -math.sqrt(max(0.0, vz * vz - 2 * g * clearance_m)) if vz < 0 else vz
    return X, w * y, vx * d + np.array([0.0, 0.0, vz0])
