"""Symbolic kinematics and dynamics for CasADi, built from a Pinocchio model.

The `pin` wheel has no `pinocchio.casadi`, so the recursions are written here
from the model's data (joint placements, joint axes, frame placements, body
inertias) and checked against `pin.forwardKinematics`, `pin.getFrameJacobian`
and `pin.rnea` in the tests. No ROS import.

Conventions (Pinocchio's):
* Spatial motion vectors are [linear; angular] (6,), forces [force; torque].
* Joint/body quantities in the recursion are in the body (joint) frame.
* The public frame quantities are LOCAL_WORLD_ALIGNED: the frame origin's
  linear velocity/acceleration and the angular velocity/acceleration, all
  expressed in the world frame W.
* Units: q rad, qd rad/s, qdd rad/s^2, tau N m, positions m.

Only revolute joints (RX, RY, RZ, unaligned) are supported: the iiwa arm.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

GRAVITY_W_M_S2 = np.array([0.0, 0.0, -9.81])


def _skew(v):
    return ca.vertcat(ca.horzcat(0, -v[2], v[1]),
                      ca.horzcat(v[2], 0, -v[0]),
                      ca.horzcat(-v[1], v[0], 0))


def _axis_rotation(axis: np.ndarray, angle):
    """Rodrigues rotation (3x3 SX) about the unit `axis` by symbolic `angle`."""
    c, s = ca.cos(angle), ca.sin(angle)
    a = axis / np.linalg.norm(axis)
    if np.allclose(a, [0, 0, 1]):
        return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
    if np.allclose(a, [1, 0, 0]):
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))
    if np.allclose(a, [0, 1, 0]):
        return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))
    K = ca.DM(np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]]))
    return ca.DM.eye(3) + s * K + (1 - c) * (K @ K)


def _joint_axis(joint_model) -> np.ndarray:
    name = joint_model.shortname()
    if name == 'JointModelRZ':
        return np.array([0.0, 0.0, 1.0])
    if name == 'JointModelRX':
        return np.array([1.0, 0.0, 0.0])
    if name == 'JointModelRY':
        return np.array([0.0, 1.0, 0.0])
    if name == 'JointModelRevoluteUnaligned':
        return np.asarray(joint_model.extract().axis, float).ravel()
    raise NotImplementedError(f'joint type {name} is not supported (revolute only)')


def spatial_inertia_matrix(mass_kg: float, p_com: np.ndarray, I_com: np.ndarray) -> np.ndarray:
    """6x6 spatial inertia (Pinocchio's [linear; angular] ordering) of a body
    with mass (kg), COM `p_com` (m, in the body frame) and rotational inertia
    `I_com` (kg m^2, about the COM, body-frame axes)."""
    c = np.asarray(p_com, float)
    C = np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
    M = np.zeros((6, 6))
    M[:3, :3] = mass_kg * np.eye(3)
    M[:3, 3:] = -mass_kg * C
    M[3:, :3] = mass_kg * C
    M[3:, 3:] = np.asarray(I_com, float) - mass_kg * C @ C
    return M


@dataclass
class Payload:
    """A rigid body held at a robot frame (the bottle at the TCP).

    X_FP: 4x4 pose of the payload frame P in the robot frame F; mass_kg;
    p_Pcm: COM in P (m); I_Pcm: 3x3 inertia about the COM in P axes (kg m^2)."""

    frame_name: str
    X_FP: np.ndarray
    mass_kg: float
    p_Pcm: np.ndarray
    I_Pcm: np.ndarray


class CasadiKinematics:
    """CasADi Functions of the kinematics and dynamics of a Pinocchio model.

    Build once per model (the symbolic graphs are cached); every Function takes
    numeric or MX arguments, so it can be used inside `casadi.Opti`.
    """

    def __init__(self, model, payload: Payload | None = None):
        self.model = model
        self.nq = model.nq
        self.payload = payload
        self._axes = [None] + [_joint_axis(model.joints[j]) for j in range(1, model.njoints)]
        self._parents = list(model.parents)
        self._placements = [(np.asarray(m.rotation), np.asarray(m.translation))
                            for m in model.jointPlacements]
        self._inertias = [np.asarray(I.matrix()) for I in model.inertias]
        if payload is not None:
            fid = model.getFrameId(payload.frame_name)
            fr = model.frames[fid]
            X_JF = np.eye(4)
            X_JF[:3, :3] = fr.placement.rotation
            X_JF[:3, 3] = fr.placement.translation
            X_JP = X_JF @ payload.X_FP
            R, p = X_JP[:3, :3], X_JP[:3, 3]
            I_J = spatial_inertia_matrix(payload.mass_kg, p + R @ payload.p_Pcm,
                                         R @ payload.I_Pcm @ R.T)
            self._inertias[fr.parentJoint] = self._inertias[fr.parentJoint] + I_J
        self._cache: dict = {}
        self._q = ca.SX.sym('q', self.nq)
        self._qd = ca.SX.sym('qd', self.nq)
        self._qdd = ca.SX.sym('qdd', self.nq)
        self._oMi = self._forward_poses(self._q)

    # ---- recursion helpers -------------------------------------------------
    def _joint_local(self, j, q):
        """(R, p) of joint j in its parent joint frame (SX)."""
        Rp, pp = self._placements[j]
        Rq = _axis_rotation(self._axes[j], q[self.model.joints[j].idx_q])
        return ca.DM(Rp) @ Rq, ca.DM(pp)

    def _forward_poses(self, q):
        oMi = [(ca.DM.eye(3), ca.DM.zeros(3))]
        for j in range(1, self.model.njoints):
            R, p = self._joint_local(j, q)
            Ro, po = oMi[self._parents[j]]
            oMi.append((Ro @ R, po + Ro @ p))
        return oMi

    def _velocities_accelerations(self, q, qd, qdd, a0_lin):
        """Body-frame spatial velocities and accelerations of every joint."""
        nj = self.model.njoints
        v = [ca.SX.zeros(6)]
        a = [ca.vertcat(ca.DM(a0_lin), ca.DM.zeros(3))]
        local = [None]
        for j in range(1, nj):
            R, p = self._joint_local(j, q)
            local.append((R, p))
            lam = self._parents[j]
            iq = self.model.joints[j].idx_v
            S = ca.DM(np.concatenate([np.zeros(3), self._axes[j]]))
            v_par, a_par = v[lam], a[lam]
            # X^{-1} action of (R,p) on a motion: (R^T (v - p x w), R^T w)
            vl = R.T @ (v_par[:3] - ca.cross(p, v_par[3:]))
            vw = R.T @ v_par[3:]
            al = R.T @ (a_par[:3] - ca.cross(p, a_par[3:]))
            aw = R.T @ a_par[3:]
            vj = ca.vertcat(vl, vw) + S * qd[iq]
            cj = S * qd[iq]
            # motion cross product v x (S qd)
            vxc = ca.vertcat(ca.cross(vj[3:], cj[:3]) + ca.cross(vj[:3], cj[3:]),
                             ca.cross(vj[3:], cj[3:]))
            aj = ca.vertcat(al, aw) + S * qdd[iq] + vxc
            v.append(vj)
            a.append(aj)
        return v, a, local

    # ---- public Functions ---------------------------------------------------
    def frame_id(self, frame_name: str) -> int:
        """Pinocchio frame index of `frame_name` (KeyError if unknown)."""
        fid = self.model.getFrameId(frame_name)
        if fid >= len(self.model.frames):
            raise KeyError(f'unknown frame {frame_name!r}')
        return fid

    def _frame_local(self, frame_name):
        fr = self.model.frames[self.frame_id(frame_name)]
        return fr.parentJoint, np.asarray(fr.placement.rotation), np.asarray(fr.placement.translation)

    def frame_pose(self, frame_name: str) -> ca.Function:
        """Function q (rad) -> (R_WF 3x3, p_WF (3,) m): pose of frame F in W."""
        key = ('pose', frame_name)
        if key not in self._cache:
            j, R_JF, p_JF = self._frame_local(frame_name)
            Ro, po = self._oMi[j]
            self._cache[key] = ca.Function(f'X_W_{frame_name}', [self._q],
                                           [Ro @ ca.DM(R_JF), po + Ro @ ca.DM(p_JF)],
                                           ['q'], ['R_WF', 'p_WF'])
        return self._cache[key]

    def point_position(self, frame_name: str, p_FQ: np.ndarray) -> ca.Function:
        """Function q -> p_WQ (3,) m: world position of the point Q fixed in
        frame F at p_FQ (m, F coordinates)."""
        j, R_JF, p_JF = self._frame_local(frame_name)
        Ro, po = self._oMi[j]
        p_JQ = R_JF @ np.asarray(p_FQ, float) + p_JF
        return ca.Function(f'p_W_{frame_name}_pt', [self._q], [po + Ro @ ca.DM(p_JQ)], ['q'], ['p_WQ'])

    def joint_poses(self) -> ca.Function:
        """Function q -> [R_WJ1, p_WJ1, ..., R_WJn, p_WJn]: poses of all joint
        frames (the bodies' frames) in W; rotations 3x3, positions m."""
        key = ('joint_poses',)
        if key not in self._cache:
            outs = []
            for j in range(1, self.model.njoints):
                outs += [self._oMi[j][0], self._oMi[j][1]]
            self._cache[key] = ca.Function('joint_poses', [self._q], outs)
        return self._cache[key]

    def frame_velocity(self, frame_name: str) -> ca.Function:
        """Function (q, qd) -> (v_WF (3,) m/s, w_WF (3,) rad/s): velocity of
        the frame origin and angular velocity, both in world coordinates."""
        key = ('vel', frame_name)
        if key not in self._cache:
            v, _, _ = self._velocities_accelerations(self._q, self._qd, ca.SX.zeros(self.nq),
                                                     np.zeros(3))
            j, R_JF, p_JF = self._frame_local(frame_name)
            Ro, _ = self._oMi[j]
            vj = v[j]
            lin = Ro @ (vj[:3] + ca.cross(vj[3:], ca.DM(p_JF)))
            ang = Ro @ vj[3:]
            self._cache[key] = ca.Function(f'V_W_{frame_name}', [self._q, self._qd], [lin, ang],
                                           ['q', 'qd'], ['v_WF', 'w_WF'])
        return self._cache[key]

    def frame_jacobian(self, frame_name: str) -> ca.Function:
        """Function q -> J (6 x nv): LOCAL_WORLD_ALIGNED frame Jacobian, rows
        [linear velocity of the origin (m/s); angular velocity (rad/s)], W."""
        key = ('jac', frame_name)
        if key not in self._cache:
            lin, ang = self.frame_velocity(frame_name)(self._q, self._qd)
            J = ca.jacobian(ca.vertcat(lin, ang), self._qd)
            self._cache[key] = ca.Function(f'J_W_{frame_name}', [self._q], [J], ['q'], ['J'])
        return self._cache[key]

    def frame_acceleration(self, frame_name: str) -> ca.Function:
        """Function (q, qd, qdd) -> (a_WF (3,) m/s^2, alpha_WF (3,) rad/s^2):
        classical acceleration of the frame origin and angular acceleration,
        world coordinates (= J qdd + Jdot qd; gravity not included)."""
        key = ('acc', frame_name)
        if key not in self._cache:
            v, a, _ = self._velocities_accelerations(self._q, self._qd, self._qdd, np.zeros(3))
            j, R_JF, p_JF = self._frame_local(frame_name)
            Ro, _ = self._oMi[j]
            vj, aj = v[j], a[j]
            pf = ca.DM(p_JF)
            v_lin = vj[:3] + ca.cross(vj[3:], pf)
            a_lin = aj[:3] + ca.cross(aj[3:], pf)     # spatial acc. at the frame origin
            a_cls = a_lin + ca.cross(vj[3:], v_lin)   # classical = spatial + w x v
            self._cache[key] = ca.Function(
                f'A_W_{frame_name}', [self._q, self._qd, self._qdd],
                [Ro @ a_cls, Ro @ aj[3:]], ['q', 'qd', 'qdd'], ['a_WF', 'alpha_WF'])
        return self._cache[key]

    def inverse_dynamics(self, gravity_W: np.ndarray = GRAVITY_W_M_S2) -> ca.Function:
        """Function (q, qd, qdd) -> tau (nv,) N m by RNEA:
        tau = M(q) qdd + C(q, qd) qd + g(q), including the payload if one was
        given (e.g. the bottle at the TCP). gravity_W in m/s^2, world."""
        key = ('rnea', tuple(np.asarray(gravity_W, float)))
        if key not in self._cache:
            nj = self.model.njoints
            # Base acceleration -g (in the base frame = W) folds gravity into the pass.
            v, a, local = self._velocities_accelerations(self._q, self._qd, self._qdd,
                                                         -np.asarray(gravity_W, float))
            f = [None] * nj
            for j in range(1, nj):
                Ii = ca.DM(self._inertias[j])
                h = Ii @ v[j]
                fj = Ii @ a[j]
                w, vl = v[j][3:], v[j][:3]
                # force cross product v x* h
                fj = fj + ca.vertcat(ca.cross(w, h[:3]), ca.cross(w, h[3:]) + ca.cross(vl, h[:3]))
                f[j] = fj
            tau = [None] * self.nq
            for j in range(nj - 1, 0, -1):
                S = ca.DM(np.concatenate([np.zeros(3), self._axes[j]]))
                tau[self.model.joints[j].idx_v] = ca.dot(S, f[j])
                lam = self._parents[j]
                if lam > 0:
                    R, p = local[j]
                    fl = R @ f[j][:3]
                    fa = ca.cross(p, fl) + R @ f[j][3:]
                    f[lam] = f[lam] + ca.vertcat(fl, fa)
            self._cache[key] = ca.Function('rnea', [self._q, self._qd, self._qdd],
                                           [ca.vertcat(*tau)], ['q', 'qd', 'qdd'], ['tau'])
        return self._cache[key]


def bottle_payload(scenario, X_GB: np.ndarray, tcp_frame: str = 'gripper_tcp') -> Payload:
    """The scenario's bottle as a Payload held at the TCP frame G with the
    grasp X_GB (4x4, bottle frame B in G; COM at z_B = bottle.com_z_m)."""
    b = scenario.bottle
    return Payload(frame_name=tcp_frame, X_FP=np.asarray(X_GB, float),
                   mass_kg=b.mass_kg,
                   p_Pcm=np.array([0.0, 0.0, b.com_z_m]),
                   I_Pcm=np.diag(np.asarray(b.inertia_com_kg_m2, float)))
