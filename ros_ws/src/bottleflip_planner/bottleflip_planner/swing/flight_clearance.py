"""The arm after release against the bottle's predicted flight. No ROS import.

The swing NLP keeps the arm clear of the scene and of itself, and during the
coast keeps the cap between the opening pads; nothing in it looks at where the
bottle *is* while the arm brakes. A wrist that decelerates along the throw
direction, or an arm that swings back through the flight path, can strike the
bottle within the first tenth of a second (issue 12: 2 of 6 hit_robot throws at
wide azimuths were the gripper striking the bottle within 0.06 s of release).

`FlightClearance` samples the planned trajectory after the release instant
and measures, at every sample, the distance between the robot's spheres of
`collision_model.build_collision_model` (links and gripper body) and the
bottle on its predicted ballistic flight (`ballistic_point_W`: COM ballistic,
constant angular velocity): the body and neck spheres of
`collision_model.bottle_spheres` plus two spheres covering the cap cylinder.
The two fingers are their own boxes (robot_model's finger geometry, exact
point-to-box distance in the gripper frame), opening from the cap at the
gripper's speed (`gripper.speed_m_s` for both together, from the open command
`gripper.release_latency_s` before the release instant, up to the maximum
travel): the swing NLP's closed-finger covering spheres would sit 4 mm from
the held bottle and call every release a collision. The fingers are not
counted during the coast interval, in which the cap is *meant* to be between
the pads (the NLP constrains that).

Clearance = distance between surfaces, m. Sphere centres for all samples come
from one mapped CasADi function, so a check costs a few milliseconds.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from bottleflip_core import robot_model as rm
from bottleflip_core.release_state import ReleaseState
from bottleflip_core.trajectory import sample_knots

from bottleflip_planner.casadi_compile import compiled
from bottleflip_planner.swing.collision_model import CollisionModel, Sphere, bottle_spheres

GRAVITY_W_M_S2 = np.array([0.0, 0.0, -9.81])


def bottle_sphere_centres_W(release: ReleaseState, centres_B: np.ndarray, tau: np.ndarray,
                            gravity_W=GRAVITY_W_M_S2) -> np.ndarray:
    """Centres (len(tau), n, 3) in W of points fixed at centres_B (n, 3) in the
    bottle frame, tau (s) after release, for a free bottle: COM ballistic,
    constant angular velocity."""
    X = release.X_WB
    tau = np.asarray(tau, float)
    r0 = (X[:3, :3] @ np.asarray(centres_B, float).T).T + X[:3, 3] - release.p_WBcm   # (n, 3)
    p_cm = (release.p_WBcm[None, :] + tau[:, None] * release.v_WBcm[None, :]
            + 0.5 * tau[:, None] ** 2 * np.asarray(gravity_W)[None, :])          # (k, 3)
    w = np.asarray(release.w_WB, float)
    wn = float(np.linalg.norm(w))
    if wn == 0.0:
        return p_cm[:, None, :] + r0[None, :, :]
    k = w / wn
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    th = wn * tau
    R = (np.eye(3)[None] + np.sin(th)[:, None, None] * K[None]
         + (1.0 - np.cos(th))[:, None, None] * (K @ K)[None])                    # Rodrigues, (k, 3, 3)
    return p_cm[:, None, :] + np.einsum('kij,nj->kni', R, r0)


def flight_bottle_spheres(scenario) -> list:
    """The bottle's spheres for the flight check (frame B): body and neck as
    the NLP has them, plus two covering the cap cylinder."""
    b = scenario.bottle
    out = list(bottle_spheres(scenario))
    top = b.cap_z_m + b.cap_length_m / 2
    quarter = b.cap_length_m / 4
    for z in (top - quarter, top - 3 * quarter):
        out.append(Sphere('bottle', np.array([0.0, 0.0, z]), float(np.hypot(b.cap_radius_m, quarter)),
                          'bottle_cap'))
    return out


class FlightClearance:
    """The flight check for one scenario and kinematics (built once, reused)."""

    def __init__(self, kin, cmodel: CollisionModel, scenario):
        self.robot = [s for s in cmodel.spheres if s.group not in ('bottle', 'fingers')]
        q = ca.SX.sym('q', kin.nq)
        poses, cols = {}, []
        for s in self.robot:
            if s.frame not in poses:
                poses[s.frame] = kin.frame_pose(s.frame)(q)
            R, p = poses[s.frame]
            cols.append(p + R @ ca.DM(s.p_F))
        R_b, p_b = kin.frame_pose(rm.GRIPPER_BODY)(q)
        self._fn_sx = ca.Function('bf_flight_spheres', [q], [ca.horzcat(*cols), R_b, p_b])
        self._fn = None     # compiled on first use (casadi_compile)
        self._maps = {}
        self.r_robot = np.array([s.radius_m for s in self.robot])
        self.names = [s.group for s in self.robot] + ['fingers', 'fingers']
        bs = flight_bottle_spheres(scenario)
        self.c_bottle = np.array([s.p_F for s in bs])
        self.r_bottle = np.array([s.radius_m for s in bs])
        self.bottle_names = [s.group for s in bs]
        g = scenario.gripper
        self.finger_half = np.array([rm.FINGER_THICK, rm.FINGER_DEPTH, rm.FINGER_LEN]) / 2
        self.finger_z = rm.BODY_SIZE[2] + rm.FINGER_LEN / 2
        self.cap_r = float(scenario.bottle.cap_radius_m)
        self.finger_speed = 0.5 * float(g.speed_m_s)
        self.open_lead_s = float(g.release_latency_s)

    def _mapped(self, n: int):
        if self._fn is None:
            self._fn = compiled(self._fn_sx)
        if n not in self._maps:
            self._maps[n] = self._fn.map(n)
        return self._maps[n]

    def __call__(self, traj, t_release: float, release: ReleaseState, coast_s: float,
                 dt: float = 0.005, horizon_s: float = 0.5) -> dict:
        """Least surface distance (m) between the robot along `traj`
        (JointTrajectoryData, s) after `t_release` (s) and the bottle on its
        predicted flight from `release`, every dt s for horizon_s s (after the
        trajectory's end the arm holds still). Returns {'min_flight_clearance_m',
        'min_flight_clearance_t_s' (after release), 'min_flight_clearance_pair'}."""
        tau = np.arange(0.0, horizon_s + 1e-12, dt)
        n = len(tau)
        Q = sample_knots(traj, np.minimum(t_release + tau, traj.duration))[0]
        C, Rb, pb = (np.asarray(a) for a in self._mapped(n)(Q.T))
        C = C.reshape(3, n, len(self.robot)).transpose(1, 2, 0)   # (n, spheres, 3)
        Rb = Rb.reshape(3, n, 3).transpose(1, 0, 2)               # (n, 3, 3)
        pb = pb.T                                                              # (n, 3)
        B = bottle_sphere_centres_W(release, self.c_bottle, tau)              # (n, m, 3)
        D = (np.linalg.norm(C[:, :, None, :] - B[:, None, :, :], axis=3)
             - self.r_robot[None, :, None] - self.r_bottle[None, None, :])    # (n, spheres, m)
        # Fingers: exact boxes in the gripper body frame, opening from the cap.
        p_F = np.einsum('nij,nmi->nmj', Rb, B - pb[:, None, :])               # bottle centres in the body
        opened = np.minimum(self.finger_speed * (tau + self.open_lead_s), rm.FINGER_MAX_TRAVEL - self.cap_r)
        fd = []
        for side in (+1.0, -1.0):
            c = np.stack([side * (self.cap_r + opened + self.finger_half[0]), np.zeros(n),
                          np.full(n, self.finger_z)], axis=1)                  # (n, 3)
            e = np.abs(p_F - c[:, None, :]) - self.finger_half
            dist = np.linalg.norm(np.maximum(e, 0.0), axis=2) + np.minimum(e.max(axis=2), 0.0)
            dist = dist - self.r_bottle[None, :]
            dist[tau <= coast_s + 1e-9, :] = np.inf
            fd.append(dist)
        D = np.concatenate([D, np.stack(fd, axis=1)], axis=1)                 # (n, spheres + 2, m)
        k, i, j = np.unravel_index(np.argmin(D), D.shape)
        return {'min_flight_clearance_m': float(D[k, i, j]), 'min_flight_clearance_t_s': float(tau[k]),
                'min_flight_clearance_pair': f'{self.names[i]}-{self.bottle_names[j]}'}


def flight_clearance(model, cmodel: CollisionModel, scenario, traj, t_release: float,
                     release: ReleaseState, coast_s: float, dt: float = 0.005,
                     horizon_s: float = 0.5) -> dict:
    """One-off FlightClearance(...)(traj, ...) for a Pinocchio model (builds the
    CasADi kinematics; keep a FlightClearance to check many plans)."""
    from bottleflip_planner.kinematics import CasadiKinematics
    return FlightClearance(CasadiKinematics(model), cmodel, scenario)(traj, t_release, release, coast_s,
                                                                      dt, horizon_s)
