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

The water (identify_fill='water'): the mass cannot tell water from plastic
(a shell 1 % heavier reads as 0.0075 more fill). So the arm also holds the
bottle cap-down (`water_hold_poses`: joint 6 turned 1.9 and 2.6 rad, the axis
19 and 59 deg past horizontal, joint 7 turned first so that the pads' normal
is across joint 6's axis: the bottle's weight then turns it against the pads'
normal forces, not their torsional friction), where the water that can slide runs
to the shoulder and the COM moves up the axis by m_w travel / M; `identify`
of those samples with the same X_GB gives the moved COM, and
`identify_fill` turns the shift into the fill
(bottleflip_core.sloshing_water.fill_from_water_shift). An error in X_GB
cancels in the shift. Measured in the simulator (world 6, fill 0.45): shift
15.66 mm against the model's 15.74 mm; the torque noise (0.1 N m per 1 kHz
sample) needs about 1.5 s of samples per pose for a 0.4 mm COM (0.3 s gave
3-4 mm).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bottleflip_core.robot_model import TCP_FRAME
from bottleflip_core.scenario import ARM_JOINT_NAMES, FINGER_JOINT_NAMES

_FINGER = FINGER_JOINT_NAMES[0]     # the left finger: a prismatic joint along its x, the pads' normal

GRAVITY_W = np.array([0.0, 0.0, -9.81])
# Wrist tilts of the hold poses (rad, joint 6 relative to the pose after the
# lift): the bottle stays base-down (water settled), gravity turns in G.
DEFAULT_TILTS_RAD = (0.0, 0.45, -0.45)
# Cap-down holds (water_hold_poses): joint 6 turned this far from the pose
# after the lift (rad; the bottle axis 109 and 149 deg from base-down), in the
# plane of the pads' normal. Rolling joint 7 in a cap-down pose instead turns
# the weight's torque onto the pads' torsional friction: in world 102
# (pad friction 1.04) the bottle slipped 29 mm and 12 deg in the pads; with
# the two tilts in the normal's plane, 0.6 mm and 0.2 deg.
CAP_DOWN_TILTS_RAD = (1.9, 2.6)
# One more base-down hold in that plane, the axis 69 deg from base-down (the
# water still settled: 0.36 g along the axis towards the base): gravity across
# the axis makes the rest COM height as observable as the moved one (with the
# small tilts alone its 1-sigma was 0.5-0.8 mm, the shift's error up to 2 mm).
SIDE_TILT_RAD = 1.2
# A tilt that leaves joint 6's limits is cut to them, down to this (rad): the
# axis 9 deg past horizontal (MIN_CAP_DOWN_SIN).
MIN_CAP_DOWN_TILT_RAD = 1.72
# The base must be at least this far above the cap (sin of the axis angle
# below horizontal) for the water to run to the shoulder.
MIN_CAP_DOWN_SIN = 0.15
# Hold timing (s): after each move, let the arm (and the water) come to rest
# for settle_s, then average the torque sensors over sample_s. Mass-only
# identification keeps the short holds; with the water, the COM shift needs
# the long ones (module docstring).
HOLD_SETTLE_S = 0.3
HOLD_SAMPLE_S = 0.3
WATER_HOLD_SETTLE_S = 1.0
WATER_HOLD_SAMPLE_S = 1.5
IDENTIFY_FILL = ('mass', 'water')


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


@dataclass(frozen=True)
class HoldPose:
    """One identification hold: arm configuration q (rad), its settle and
    sample times (s), and its group: 'down' (base down, the water settled)
    or 'up' (cap down, the water at the shoulder)."""

    q: np.ndarray
    settle_s: float
    sample_s: float
    group: str


def _within(v: float, lo: float, hi: float, margin: float = 0.05) -> bool:
    return lo + margin < v < hi - margin


def pads_across_joint6(torque_model, q_lift: np.ndarray, q_lower: np.ndarray, q_upper: np.ndarray) -> float:
    """Joint 7 (rad) near q_lift's with which the pads' normal (the left
    finger's axis) is at right angles to joint 6's axis: of the two such
    turns, the smaller one inside joint 7's limits."""
    pin = torque_model.pin
    model, data = torque_model.model, torque_model.data
    q = torque_model._q(np.asarray(q_lift, float), np.zeros(2))
    pin.forwardKinematics(model, data, q)
    R6 = np.asarray(data.oMi[model.getJointId(ARM_JOINT_NAMES[5])].rotation)
    R7 = np.asarray(data.oMi[model.getJointId(ARM_JOINT_NAMES[6])].rotation)
    Rf = np.asarray(data.oMi[model.getJointId(_FINGER)].rotation)
    z7, a6, n = R7[:, 2], R6[:, 2], Rf[:, 0]
    # signed angle from joint 6's axis to the pad normal about joint 7's axis (both lie across it)
    phi = float(np.arctan2(z7 @ np.cross(a6, n), a6 @ n))
    turns = sorted(((np.pi / 2 - phi + np.pi) % (2 * np.pi) - np.pi, (-np.pi / 2 - phi + np.pi) % (2 * np.pi) - np.pi),
                   key=abs)
    for d in turns:
        if _within(q_lift[6] + d, q_lower[6], q_upper[6]):
            return float(q_lift[6] + d)
    raise IdentificationError('joint 7 cannot turn the pads across joint 6 inside its limits')


def water_hold_poses(q_lift: np.ndarray, q_lower: np.ndarray, q_upper: np.ndarray, q7: float | None = None,
                     tilts=CAP_DOWN_TILTS_RAD, min_tilt: float = MIN_CAP_DOWN_TILT_RAD) -> list:
    """Cap-down hold configurations: q_lift with joint 7 at q7 (None: as in
    q_lift; pads_across_joint6 gives the one to use) and joint 6 turned by
    each of `tilts` (rad), all the same way (the way with more room inside
    its limits), a tilt past the limit cut to it. IdentificationError when
    joint 6 has not room for min_tilt (rad) either way."""
    lo, hi = q_lower[5] + 0.05, q_upper[5] - 0.05
    room = {-1.0: q_lift[5] - lo, 1.0: hi - q_lift[5]}
    sign = max(room, key=room.get)
    if room[sign] < min_tilt:
        raise IdentificationError(f'joint 6 at {q_lift[5]:.2f} rad cannot turn the bottle cap-down '
                                  f'({room[sign]:.2f} rad of room, {min_tilt:.2f} needed)')
    out = []
    for t in tilts:
        q = np.array(q_lift, float)
        q[5] = q_lift[5] + sign * min(float(t), room[sign])
        if q7 is not None:
            q[6] = float(q7)
        out.append(q)
    return out


def hold_plan(q_lift: np.ndarray, q_lower: np.ndarray, q_upper: np.ndarray, identify_fill: str = 'mass',
              torque_model=None) -> list:
    """The identification holds in order (HoldPose): the base-down tilts of
    hold_poses, and with identify_fill 'water' (needs the torque_model) a
    base-down hold at SIDE_TILT_RAD and the cap-down poses of water_hold_poses
    after them, joint 7 turned by pads_across_joint6, all with the long water
    timing. The caller moves back
    to q_lift afterwards (and, after cap-down, lets the water settle back for
    WATER_HOLD_SETTLE_S)."""
    if identify_fill not in IDENTIFY_FILL:
        raise ValueError(f"identify_fill: one of {', '.join(IDENTIFY_FILL)}, got {identify_fill!r}")
    if identify_fill == 'mass':
        return [HoldPose(q, HOLD_SETTLE_S, HOLD_SAMPLE_S, 'down') for q in hold_poses(q_lift, q_lower, q_upper)]
    q7 = pads_across_joint6(torque_model, q_lift, q_lower, q_upper)
    up = water_hold_poses(q_lift, q_lower, q_upper, q7)
    side = np.array(up[0], float)
    side[5] = q_lift[5] + np.sign(up[0][5] - q_lift[5]) * SIDE_TILT_RAD
    return ([HoldPose(q, HOLD_SETTLE_S, WATER_HOLD_SAMPLE_S, 'down') for q in hold_poses(q_lift, q_lower, q_upper)]
            + [HoldPose(side, HOLD_SETTLE_S, WATER_HOLD_SAMPLE_S, 'down')]
            + [HoldPose(q, WATER_HOLD_SETTLE_S, WATER_HOLD_SAMPLE_S, 'up') for q in up])


class TorqueModel:
    """Gravity torques and TCP Jacobians of the arm without payload
    (a pinocchio model of bottleflip_core.robot_model.pinocchio_model with the
    fingers in: the 9-dof model, arm joints first)."""

    def __init__(self, model):
        import pinocchio as pin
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


def _least_squares(A: np.ndarray, b: np.ndarray):
    """(x, residual variance, covariance of x) of A x = b, x[0] the mass;
    IdentificationError when A is degenerate or the mass is not positive."""
    sv = np.linalg.svd(A, compute_uv=False)
    if sv[-1] < 1e-6 * sv[0]:
        raise IdentificationError('the hold poses do not turn gravity in the gripper frame: '
                                  'the COM is not observable (tilt the wrist)')
    x, *_ = np.linalg.lstsq(A, b, rcond=None)
    if not x[0] > 0:
        raise IdentificationError(f'estimated mass {float(x[0]):.3f} kg is not positive: no bottle held?')
    res = b - A @ x
    s2 = float(res @ res) / max(len(b) - A.shape[1], 1)
    return x, s2, s2 * np.linalg.inv(A.T @ A)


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
    x, s2, cov = _least_squares(np.vstack(rows), np.concatenate(rhs))
    return _estimate(x, s2, cov, 1, np.asarray(X_GB, float), len(rows))


def _estimate(x, s2, cov, col: int, X_GB: np.ndarray, n: int) -> PayloadEstimate:
    """The PayloadEstimate of a fit x (x[0] the mass, x[col:col+3] the first
    moment h in G) with residual variance s2 and covariance cov; the COM
    height's sigma linearised: z = e_z^T R_GB^T (h / m - p_GB)."""
    m = float(x[0])
    c_G = np.asarray(x[col:col + 3], float) / m
    R_GB, p_GB = X_GB[:3, :3], X_GB[:3, 3]
    e = R_GB[:, 2]
    grad = np.zeros(len(x))
    grad[0] = -float(e @ c_G) / m
    grad[col:col + 3] = e / m
    sig_z = float(np.sqrt(max(grad @ cov @ grad, 0.0)))
    return PayloadEstimate(m, tuple(float(v) for v in c_G), float((R_GB.T @ (c_G - p_GB))[2]),
                           float(np.sqrt(s2)), float(np.sqrt(cov[0, 0])), sig_z, n)


def identify_fill(torque_model: TorqueModel, samples_down, samples_up, X_GB: np.ndarray, nominal_bottle,
                  shell_tolerance: float | None = None):
    """(base-down PayloadEstimate, cap-down PayloadEstimate, FillEstimate)
    from the samples of the two groups of hold_plan(..., 'water'): one least
    squares fit of the mass (shared: the same bottle) and the first moment in
    each group, so that the shift of the COM along the axis,
    e_z . (h_up - h_down) / m, is not scaled by a mass error of the two
    cap-down poses alone (the COM sits 0.15 m from the TCP: 1 % of mass error
    would be 1.5 mm); a check that the cap-down holds had the base above the
    cap (IdentificationError otherwise); and the fill from the shift
    (sloshing_water.fill_from_water_shift with the mass and rest COM)."""
    from bottleflip_core.sloshing_water import SHELL_MASS_TOLERANCE, fill_from_water_shift
    X_GB = np.asarray(X_GB, float)
    e = X_GB[:3, 2]                                     # the bottle axis (base -> cap) in G
    for q, qf, _tau in samples_up:
        torque_model.pin.framesForwardKinematics(torque_model.model, torque_model.data, torque_model._q(q, qf))
        z_W = np.asarray(torque_model.data.oMf[torque_model.frame].rotation) @ e
        if not z_W[2] < -MIN_CAP_DOWN_SIN:
            raise IdentificationError(f'a cap-down hold had the bottle axis at {np.degrees(np.arcsin(-z_W[2])):.0f} '
                                      'deg below horizontal: the water does not run to the shoulder')
    if len(samples_down) < 2 or len(samples_up) < 2:
        raise IdentificationError(f'need two or more holds base down and cap down, got {len(samples_down)} and '
                                  f'{len(samples_up)}')
    rows, rhs = [], []
    for group, samples in ((0, samples_down), (1, samples_up)):
        for q, qf, tau in samples:
            A = torque_model.regressor(q, qf)
            row = np.zeros((7, 7))
            row[:, 0] = A[:, 0]
            row[:, 1 + 3 * group:4 + 3 * group] = A[:, 1:]
            rows.append(row)
            rhs.append(np.asarray(tau, float) - torque_model.gravity(q, qf))
    x, s2, cov = _least_squares(np.vstack(rows), np.concatenate(rhs))
    m = float(x[0])
    h_d, h_u = x[1:4], x[4:7]
    ests = [_estimate(x, s2, cov, 1, X_GB, len(samples_down)), _estimate(x, s2, cov, 4, X_GB, len(samples_up))]
    shift = float(e @ (h_u - h_d)) / m
    g = np.zeros(7)
    g[0], g[1:4], g[4:7] = -shift / m, -e / m, e / m
    sig_shift = float(np.sqrt(max(g @ cov @ g, 0.0)))
    fill = fill_from_water_shift(nominal_bottle, m, ests[0].com_z_B_m, shift, sig_shift,
                                 SHELL_MASS_TOLERANCE if shell_tolerance is None else float(shell_tolerance))
    return ests[0], ests[1], fill


def planning_scenario(scenario, mass_kg: float, com_z_m: float, plan_water: bool = False,
                      fill_fraction: float | None = None):
    """The scenario a throw is planned with for an identified bottle: the
    nominal one with its mass (kg) and COM height on the bottle axis (m), and,
    with plan_water, its water sliding at fill_fraction (identified from the
    water's motion, identify_fill) or, when that is None, at the fill the
    mass gives (empty nominal bottle + water,
    bottleflip_core.sloshing_water.fill_from_mass).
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
        if fill_fraction is None:
            fill_fraction = fill_from_mass(float(mass_kg), b)
        elif not (math.isfinite(fill_fraction) and 0.0 < fill_fraction < 1.0):
            raise ValueError(f'bottle_fill_fraction = {fill_fraction:.4g}: must be in (0, 1)')
        bottle['water'] = {'model': 'slosh', 'fill_fraction': round(float(fill_fraction), 4)}
    return scenario.with_overrides({'bottle': bottle})
