"""Sliding water in a partly filled bottle: the mass split and its free flight.

No ROS import, no simulator: the physics the simulator builds its water body
from (bottleflip_sim/slosh.py, bodies.py) and the planner predicts the flip
with (bottleflip_planner/release/water_flight.py) live here once.

Lumped axial model. The water that can move is a point mass m_w on the bottle
axis z_B, displaced by s (m) from settled low (s = 0: the column stands on the
base; s = travel_m: pressed against the shoulder), between two end stops,
with viscous damping c = m_w / damping_time_s between it and the shell.

Mass split (`split_mass`): the scenario's bottle mass_kg, com_z_m and
inertia_com_kg_m2 are the whole bottle's with the water settled, as in the
rigid model; the water mass is density x body-cylinder volume x fill
fraction, a column of height h = fill x body length from the base. Spin
about the COM pushes water above the COM (z_B > com_z_m) up and water below
it down, against the base: only the part of the column above the COM can
move (the part below stays pressed to the base and counts with the shell).
That part, m_w (h - com_z) / h with its COM at (com_z + h) / 2, is the
sliding mass; the shell gets the rest, so that total mass, rest COM and rest
inertia equal the rigid model's. A column that ends below the COM has
nothing to slide: the bottle is rigid.

Free flight (`planar_flight`): a spin w about an axis across z_B (the flip),
no gravity in the bottle's falling frame. With r = the water's distance from
the shell COM along z_B and mu = m_s m_w / M the reduced mass, the
Lagrangian of the two bodies gives

    d/dt [ I(s) w ] = 0,      I(s) = I_shell + mu r(s)^2,
    mu (s'' - w^2 r) = -c s',

so the water runs out to the end it is nearer to (r > 0: to the shoulder),
the transverse inertia about the whole bottle's COM grows and the spin
falls: the flip the water takes is the integral of w0 - w(t). The end stops
are inelastic (the water stops there, as PyBullet's joint limits do).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Inertia of the water link about its own COM (kg m^2): a point mass, but
# PyBullet needs a positive inertia for every link.
WATER_LINK_INERTIA = 1e-7
# Less sliding water than this (kg): the bottle is rigid.
MIN_SLIDING_KG = 1e-4
# The shell's transverse inertia is kept at least this share of the total's.
MIN_SHELL_INERTIA_SHARE = 0.2


@dataclass(frozen=True)
class SloshSplit:
    """Shell and water of a sloshing bottle (bottle frame B, SI units).

    m_total, com_total_z: the rigid model's totals (water settled);
    m_shell, com_shell_z, I_shell (Ixx, Iyy, Izz about the shell COM; the
    shell includes the water below the COM); m_water: the sliding water,
    water_rest_z (its COM settled low, z_B), travel_m (how far it can slide
    up), damping_n_s_m (viscous coefficient of the slide); water_total_kg:
    all the water."""

    m_total: float
    com_total_z: float
    m_shell: float
    com_shell_z: float
    I_shell: tuple
    m_water: float
    water_rest_z: float
    travel_m: float
    damping_n_s_m: float
    water_total_kg: float

    def com_z(self, s: float) -> float:
        """Total COM height in B (m) with the water displaced by s (m)."""
        return (self.m_shell * self.com_shell_z + self.m_water * (self.water_rest_z + s)) / self.m_total

    def transverse_inertia(self, s: float) -> float:
        """Ixx (= Iyy) of the whole bottle about its COM with the water at s, kg m^2."""
        c = self.com_z(s)
        return (self.I_shell[0] + self.m_shell * (self.com_shell_z - c) ** 2
                + self.m_water * (self.water_rest_z + s - c) ** 2)


def split_mass(bottle) -> SloshSplit:
    """The shell/water split of a BottleSpec (bottleflip_core.scenario; see
    the module docstring). Uses bottle.water.fill_fraction and damping_time_s
    whatever bottle.water.model says."""
    M, zc = float(bottle.mass_kg), float(bottle.com_z_m)
    Ixx, Iyy, Izz = (float(v) for v in bottle.inertia_com_kg_m2)
    m_all = float(bottle.water_mass_kg)
    h = float(bottle.water_column_m)
    share = max(h - zc, 0.0) / h if h > 0 else 0.0     # of the column above the COM: it can slide
    m_w = m_all * share
    z_w = 0.5 * (zc + h)
    m_s = M - m_w
    z_s = (M * zc - m_w * z_w) / m_s
    par = m_s * (z_s - zc) ** 2 + m_w * (z_w - zc) ** 2     # parallel-axis share of the two masses
    I_s = (max(Ixx - par, MIN_SHELL_INERTIA_SHARE * Ixx), max(Iyy - par, MIN_SHELL_INERTIA_SHARE * Iyy),
           max(Izz - WATER_LINK_INERTIA, MIN_SHELL_INERTIA_SHARE * Izz))
    travel = max(float(bottle.body_length_m) - h, 0.0)
    c = m_w / float(bottle.water.damping_time_s)
    return SloshSplit(M, zc, m_s, z_s, I_s, m_w, z_w, travel, c, m_all)


def slides(split: SloshSplit) -> bool:
    """True when some water can slide (the column reaches above the COM)."""
    return split.m_water > MIN_SLIDING_KG


def water_settle_time_s(split: SloshSplit, g: float = 9.81) -> float:
    """Rough time (s) for the water to slide its whole travel under gravity g
    against the damping (terminal speed g tau, plus the tau it takes to get there)."""
    if not slides(split):
        return 0.0
    tau = split.m_water / split.damping_n_s_m
    return split.travel_m / (g * tau) + tau if split.travel_m > 0 else 0.0


def describe(split: SloshSplit) -> str:
    """One line for logs."""
    return (f'slosh: water {split.water_total_kg:.3f} kg, {split.m_water:.3f} kg of it sliding, settled at '
            f'z_B {split.water_rest_z * 1e3:.0f} mm, '
            f'travel {split.travel_m * 1e3:.0f} mm, shell {split.m_shell:.3f} kg at '
            f'{split.com_shell_z * 1e3:.1f} mm, damping {split.damping_n_s_m:.2f} N s/m')


@dataclass(frozen=True)
class WaterFlight:
    """The free flight of a sloshing bottle's spin, t seconds after release.

    rotation_rad: the flip the bottle turned (|integral of w|, >= 0);
    omega_rad_s: |w| at t; s_m, sd_m_s: the water's displacement and rate;
    com_z_m: the whole bottle's COM height on its axis at t (B); and the
    rigid bottle's |w0| t for comparison."""

    t: float
    rotation_rad: float
    omega_rad_s: float
    s_m: float
    sd_m_s: float
    com_z_m: float
    rigid_rotation_rad: float

    @property
    def rotation_scale(self) -> float:
        """rotation / rigid rotation (1 for a rigid bottle)."""
        return self.rotation_rad / self.rigid_rotation_rad if self.rigid_rotation_rad > 0 else 1.0


def planar_flight(split: SloshSplit, omega0_rad_s: float, t_s: float, s0_m: float = 0.0,
                  sd0_m_s: float = 0.0, dt_s: float = 5e-4) -> WaterFlight:
    """Integrate the free-flight spin of the sloshing bottle (module
    docstring) for t_s seconds from |w| = omega0_rad_s (about an axis across
    z_B), the water at s0_m (m) moving at sd0_m_s (m/s). RK4 with steps of
    at most dt_s; the end stops clamp s to [0, travel] and stop the water there.
    Raises ValueError for a negative time or a water state outside the travel."""
    t_s = float(t_s)
    if not t_s >= 0.0:
        raise ValueError(f't_s: must be >= 0 s, got {t_s!r}')
    return planar_flight_series(split, omega0_rad_s, t_s, 1, s0_m, sd0_m_s, dt_s)[0]


def planar_flight_series(split: SloshSplit, omega0_rad_s: float, t_step_s: float, n: int, s0_m: float = 0.0,
                         sd0_m_s: float = 0.0, dt_s: float = 5e-4) -> list:
    """planar_flight at t_step_s, 2 t_step_s, ..., n t_step_s in one
    integration (RK4 steps of t_step_s / ceil(t_step_s / dt_s)): a list of n
    WaterFlight. planar_flight is its first entry for n = 1."""
    w0 = abs(float(omega0_rad_s))
    t_step_s = float(t_step_s)
    if not t_step_s >= 0.0:
        raise ValueError(f't_step_s: must be >= 0 s, got {t_step_s!r}')
    if int(n) < 1:
        raise ValueError(f'n: must be >= 1, got {n!r}')
    if not -1e-9 <= s0_m <= split.travel_m + 1e-9:
        raise ValueError(f's0_m: must be within the travel 0..{split.travel_m:.4f} m, got {s0_m!r}')
    if not slides(split) or split.travel_m <= 0.0:
        return [WaterFlight(k * t_step_s, w0 * k * t_step_s, w0, float(s0_m), 0.0, split.com_z(float(s0_m)),
                            w0 * k * t_step_s) for k in range(1, int(n) + 1)]
    m_s, m_w = split.m_shell, split.m_water
    mu = m_s * m_w / (m_s + m_w)
    r0 = split.water_rest_z - split.com_shell_z
    I_s = split.I_shell[0] + WATER_LINK_INERTIA
    c_mu = split.damping_n_s_m / mu
    travel = split.travel_m
    s, sd = min(max(float(s0_m), 0.0), travel), float(sd0_m_s)
    L = (I_s + mu * (r0 + s) ** 2) * w0

    def f(s_, sd_):
        r = r0 + s_
        w = L / (I_s + mu * r * r)
        return sd_, w * w * r - c_mu * sd_, w

    m = max(1, int(math.ceil(t_step_s / dt_s)))
    h = t_step_s / m
    phi = 0.0
    out = []
    for k in range(1, int(n) + 1):
        for _ in range(m):
            k1 = f(s, sd)
            k2 = f(s + 0.5 * h * k1[0], sd + 0.5 * h * k1[1])
            k3 = f(s + 0.5 * h * k2[0], sd + 0.5 * h * k2[1])
            k4 = f(s + h * k3[0], sd + h * k3[1])
            phi += h / 6.0 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
            s += h / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            sd += h / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            if s >= travel:
                s, sd = travel, min(sd, 0.0)
            elif s <= 0.0:
                s, sd = 0.0, max(sd, 0.0)
        w_end = L / (I_s + mu * (r0 + s) ** 2)
        t = k * t_step_s
        out.append(WaterFlight(t, phi, w_end, s, sd, split.com_z(s), w0 * t))
    return out


def fill_from_mass(mass_kg: float, nominal_bottle) -> float:
    """Fill fraction of a bottle weighing mass_kg (kg, e.g. identified from
    the joint torques) whose empty shell weighs what the nominal bottle's
    does without its water (nominal mass_kg minus the water at its
    fill_fraction); clipped to (0.01, 0.99)."""
    b = nominal_bottle
    empty = float(b.mass_kg) - float(b.water_mass_kg)
    per_fill = float(b.water_mass_kg) / float(b.water.fill_fraction)    # kg of water per unit fill
    return float(np.clip((float(mass_kg) - empty) / per_fill, 0.01, 0.99))


# The empty shell's weight is known to this share (+-, uniform): a bottle's
# plastic, cap and label differ from the nominal one's (issue 13's +-10 %).
SHELL_MASS_TOLERANCE = 0.10
# The shift is read to no better than this (m): a floor for its 1-sigma.
MIN_SHIFT_SIGMA_M = 3e-4


def water_shift_m(bottle, mass_kg: float, com_z_m: float, fill: float) -> float:
    """How far (m, along z_B towards the cap) the whole bottle's COM moves
    when all its sliding water runs from settled low to the shoulder (the
    bottle held cap-down), for a bottle of the nominal geometry and water
    density weighing mass_kg with its rest COM at com_z_m and filled to
    `fill`: the mass split of split_mass, m_w travel / M."""
    L = float(bottle.body_length_m)
    per_len = float(bottle.water.density_kg_m3) * math.pi * float(bottle.body_radius_m) ** 2
    h = float(fill) * L
    m_w = per_len * max(h - float(com_z_m), 0.0)
    if m_w <= MIN_SLIDING_KG:
        return 0.0
    return m_w * max(L - h, 0.0) / float(mass_kg)


@dataclass(frozen=True)
class FillEstimate:
    """The fill identified from the water's motion (fill_from_water_shift):
    fill and its 1-sigma; the prior from the mass alone (fill_from_mass, the
    nominal empty shell) and its 1-sigma; the measured COM shift and the
    shift the estimate predicts (m)."""

    fill: float
    sigma: float
    fill_from_mass: float
    sigma_from_mass: float
    shift_m: float
    sigma_shift_m: float
    predicted_shift_m: float

    def describe(self) -> str:
        return (f'fill {self.fill:.3f} (+-{self.sigma:.3f}) from the water shift '
                f'{self.shift_m * 1e3:.1f} mm (+-{self.sigma_shift_m * 1e3:.1f} mm; the estimate predicts '
                f'{self.predicted_shift_m * 1e3:.1f} mm); the mass alone gives {self.fill_from_mass:.3f} '
                f'(+-{self.sigma_from_mass:.3f})')

    def to_dict(self) -> dict:
        return {k: float(getattr(self, k)) for k in ('fill', 'sigma', 'fill_from_mass', 'sigma_from_mass',
                                                     'shift_m', 'sigma_shift_m', 'predicted_shift_m')}


def fill_from_water_shift(nominal_bottle, mass_kg: float, com_z_m: float, shift_m: float,
                          sigma_shift_m: float, shell_tolerance: float = SHELL_MASS_TOLERANCE) -> FillEstimate:
    """The fill of a held bottle from how far its COM moved along its axis
    between a base-down and a cap-down hold (shift_m, m, 1-sigma
    sigma_shift_m), with its identified mass (kg) and rest COM height (m).

    Mass alone cannot tell water from plastic: a shell 1 % heavier than the
    nominal reads as 0.0075 more fill. The water's shift (water_shift_m)
    tells them apart: it grows with the sliding water and shrinks with the
    travel left above the column, so it has one maximum, at a column
    (L + com) / 2 high; the mass prior (fill_from_mass, 1-sigma from
    shell_tolerance: the empty shell's weight known to +-that share,
    uniform) picks the side of it. Maximum a posteriori over a fill grid
    (0.01-0.99, 5e-4 steps) of the two Gaussian terms; the sigma is the
    linearised one. ValueError for a non-finite or non-positive input."""
    vals = {'mass_kg': mass_kg, 'com_z_m': com_z_m, 'shift_m': shift_m, 'sigma_shift_m': sigma_shift_m,
            'shell_tolerance': shell_tolerance}
    for k, v in vals.items():
        if not math.isfinite(float(v)):
            raise ValueError(f'{k}: must be a finite number, got {v!r}')
    if not float(mass_kg) > 0.0:
        raise ValueError(f'mass_kg: must be > 0 kg, got {mass_kg!r}')
    if not float(shell_tolerance) > 0.0:
        raise ValueError(f'shell_tolerance: must be > 0, got {shell_tolerance!r}')
    b = nominal_bottle
    f_mass = fill_from_mass(mass_kg, b)
    per_fill = float(b.water_mass_kg) / float(b.water.fill_fraction)
    empty = float(b.mass_kg) - float(b.water_mass_kg)
    sig_prior = float(shell_tolerance) / math.sqrt(3.0) * empty / per_fill
    sig_d = max(float(sigma_shift_m), MIN_SHIFT_SIGMA_M)
    grid = np.arange(0.01, 0.99 + 1e-12, 5e-4)
    pred = np.array([water_shift_m(b, mass_kg, com_z_m, f) for f in grid])
    cost = ((pred - float(shift_m)) / sig_d) ** 2 + ((grid - f_mass) / sig_prior) ** 2
    k = int(np.argmin(cost))
    f = float(grid[k])
    df = 1e-3
    slope = (water_shift_m(b, mass_kg, com_z_m, min(f + df, 0.99))
             - water_shift_m(b, mass_kg, com_z_m, max(f - df, 0.01))) / (min(f + df, 0.99) - max(f - df, 0.01))
    sigma = 1.0 / math.sqrt((slope / sig_d) ** 2 + 1.0 / sig_prior ** 2)
    return FillEstimate(f, sigma, f_mass, sig_prior, float(shift_m), sig_d, float(pred[k]))
