"""Identify the held bottle from joint torques while the arm holds it still.

No ROS import. The iiwa measures the torque in every joint. Held still, the
arm's joints carry gravity only: tau = g_arm(q) + tau_payload(q), with
g_arm from the nominal robot model (the gripper empty) and the payload's
share linear in its mass m and first moment h = m c_G (c_G: COM in the TCP
frame G):

    tau_payload = -J_v(q)^T g_W m + J_w(q)^T [g_W]x R_WG(q) h

(J: the TCP frame's world-aligned Jacobian, g_W gravity). One pose sees h
only across gravity; two or more wrist orientations make [m, h] observable,
and the samples of all poses are solved together by least squares. With the
grasp's X_GB (the bottle in G as planned: its axis z_B and the grasp height),
the COM height on the bottle axis is z_B of c_G.

`identify(model, samples, X_GB)` returns a PayloadEstimate; `hold_poses`
proposes the wrist orientations from the pose after the lift.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bottleflip_core.robot_model import TCP_FRAME

GRAVITY_W = np.array([0.0, 0.0, -9.81])
# Wrist tilts of the hold poses (rad, joint 6 relative to the pose after the
# lift): the bottle stays base-down (water settled), gravity turns in G.
DEFAULT_TILTS_RAD = (0.0, 0.45, -0.45)


class IdentificationError(ValueError):
    """Too few or degenerate samples for an estimate (says why)."""


@dataclass(frozen=True)
class PayloadEstimate:
    """The identified bottle: mass_kg, p_G_com (COM in G, m), com_z_B_m (COM
    height on the bottle axis, m), residual_nm (rms torque fit residual),
    sigma_mass_kg / sigma_com_z_m (1-sigma from the fit residual), n_samples."""

    mass_kg: float
    p_G_com: tuple
    com_z_B_m: float
    residual_nm: float
    sigma_mass_kg: float
    sigma_com_z_m: float
    n_samples: int

    def describe(self) -> str:
        """One line for logs: the estimate and its 1-sigma."""
        return (f'mass {self.mass_kg:.4f} kg (+-{self.sigma_mass_kg * 1e3:.1f} g), COM height '
                f'{self.com_z_B_m * 1e3:.1f} mm (+-{self.sigma_com_z_m * 1e3:.1f} mm), {self.n_samples} poses')

    def to_dict(self) -> dict:
        return {'mass_kg': self.mass_kg, 'p_G_com': list(self.p_G_com), 'com_z_B_m': self.com_z_B_m,
                'residual_nm': self.residual_nm, 'sigma_mass_kg': self.sigma_mass_kg,
                'sigma_com_z_m': self.sigma_com_z_m, 'n_samples': self.n_samples}


def hold_poses(q_lift: np.ndarray, q_lower: np.ndarray, q_upper: np.ndarray,
               tilts=DEFAULT_TILTS_RAD) -> list:
    """Hold configurations: q_lift with joint 6 (the wrist pitch) tilted by
    each of `tilts` (rad), kept inside the joint limits (a tilt past a limit
    is mirrored)."""
    out = []
    for t in tilts:
        q = np.array(q_lift, float)
        v = q[5] + t
        if not (q_lower[5] + 0.05 < v < q_upper[5] - 0.05):
            v = q[5] - t
        q[5] = v
        out.append(q)
    return out


class TorqueModel:
    """Gravity torques and TCP Jacobians of the arm without payload
    (a pinocchio model of bottleflip_core.robot_model.pinocchio_model with the
    fingers in: the 9-dof model, arm joints first)."""

    def __init__(self, model):
        import pinocchio as pin
        from bottleflip_core.scenario import ARM_JOINT_NAMES, FINGER_JOINT_NAMES
        self.pin = pin
        self.model = model
        self.data = model.createData()
        self.frame = model.getFrameId(TCP_FRAME)
        names = ARM_JOINT_NAMES + FINGER_JOINT_NAMES
        self.q_index = np.array([model.joints[model.getJointId(n)].idx_q for n in names])
        self.v_index = np.array([model.joints[model.getJointId(n)].idx_v for n in names])

    def _q(self, q_arm, q_fingers):
        q = np.zeros(self.model.nq)
        q[self.q_index[:7]] = q_arm
        q[self.q_index[7:]] = q_fingers
        return q

    def gravity(self, q_arm, q_fingers) -> np.ndarray:
        """Arm joint torques (N m) holding the empty arm still at q."""
        g = self.pin.computeGeneralizedGravity(self.model, self.data, self._q(q_arm, q_fingers))
        return np.asarray(g)[self.v_index[:7]]

    def regressor(self, q_arm, q_fingers) -> np.ndarray:
        """A (7 x 4): tau_payload = A [m, h_x, h_y, h_z] (h in G, kg m)."""
        pin = self.pin
        q = self._q(q_arm, q_fingers)
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        J = pin.computeFrameJacobian(self.model, self.data, q, self.frame, pin.LOCAL_WORLD_ALIGNED)
        J = np.asarray(J)[:, self.v_index[:7]]
        R = np.asarray(self.data.oMf[self.frame].rotation)
        g = GRAVITY_W
        gx = np.array([[0.0, -g[2], g[1]], [g[2], 0.0, -g[0]], [-g[1], g[0], 0.0]])
        return np.column_stack([-J[:3].T @ g, J[3:].T @ gx @ R])


def identify(torque_model: TorqueModel, samples, X_GB: np.ndarray) -> PayloadEstimate:
    """The payload from `samples`: (q_arm (7,), q_fingers (2,), tau (7,)
    measured N m) tuples taken while held still in two or more wrist
    orientations. X_GB: the bottle frame in G (4x4). Raises
    IdentificationError when they do not determine mass and COM."""
    rows, rhs = [], []
    for q, qf, tau in samples:
        rows.append(torque_model.regressor(q, qf))
        rhs.append(np.asarray(tau, float) - torque_model.gravity(q, qf))
    if len(rows) < 2:
        raise IdentificationError(f'need samples in two or more wrist orientations, got {len(rows)} samples')
    A, b = np.vstack(rows), np.concatenate(rhs)
    sv = np.linalg.svd(A, compute_uv=False)
    if sv[-1] < 1e-6 * sv[0]:
        raise IdentificationError('the hold poses do not turn gravity in the gripper frame: '
                                  'the COM is not observable (tilt the wrist)')
    x, *_ = np.linalg.lstsq(A, b, rcond=None)
    m = float(x[0])
    if not m > 0:
        raise IdentificationError(f'estimated mass {m:.3f} kg is not positive: no bottle held?')
    c_G = x[1:] / m
    res = b - A @ x
    dof = max(len(b) - 4, 1)
    s2 = float(res @ res) / dof
    cov = s2 * np.linalg.inv(A.T @ A)
    X_GB = np.asarray(X_GB, float)
    R_GB, p_GB = X_GB[:3, :3], X_GB[:3, 3]
    com_B = R_GB.T @ (c_G - p_GB)
    # sigma of z_B of h/m: linearised, z = e_z^T R_GB^T (h / m - p_GB)
    e = R_GB[:, 2]
    grad = np.concatenate([[-float(e @ c_G) / m], e / m])
    sig_z = float(np.sqrt(max(grad @ cov @ grad, 0.0)))
    return PayloadEstimate(m, tuple(float(v) for v in c_G), float(com_B[2]), float(np.sqrt(s2)),
                           float(np.sqrt(cov[0, 0])), sig_z, len(rows))


def planning_scenario(scenario, mass_kg: float, com_z_m: float, plan_water: bool = False):
    """The scenario a throw is planned with for an identified bottle: the
    nominal one with its mass (kg) and COM height on the bottle axis (m), and,
    with plan_water, its water sliding at the fill the mass gives (empty
    nominal bottle + water, bottleflip_core.sloshing_water.fill_from_mass).
    ValueError naming the value when it cannot be a bottle."""
    import math
    b = scenario.bottle
    top = b.cap_z_m + b.cap_length_m / 2
    if not (math.isfinite(mass_kg) and 0.0 < mass_kg <= 5.0):
        raise ValueError(f'bottle_mass_kg = {mass_kg:.4g}: must be in (0, 5] kg')
    if not (math.isfinite(com_z_m) and 0.0 < com_z_m < top):
        raise ValueError(f'bottle_com_z_m = {com_z_m:.4g}: must be inside the bottle, (0, {top:.3f}) m')
    bottle = {'mass_kg': round(float(mass_kg), 4), 'com_z_m': round(float(com_z_m), 5)}
    if plan_water:
        from bottleflip_core.sloshing_water import fill_from_mass
        bottle['water'] = {'model': 'slosh', 'fill_fraction': round(fill_from_mass(float(mass_kg), b), 4)}
    return scenario.with_overrides({'bottle': bottle})
