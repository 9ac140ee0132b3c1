"""Water that moves: the lumped axial slosh model of a partly filled bottle.

No ROS import. With `bottle.water.model: slosh` the bottle is two bodies in
one PyBullet multibody: the shell (the base, carrying every collision and
visual shape, so cameras and contacts see the same bottle) and the water, a
point mass on a prismatic joint along z_B with no shape. The joint coordinate
s (m) is the water's displacement from settled low: s = 0 the water column
stands on the base, s = travel_m (body length - column height) it is pressed
against the shoulder. Between the two end stops the water slides freely
except for viscous damping c = m_w / damping_time_s (the film on the wall, the
water's own internal motion); the end stops are PyBullet joint limits.

What it reproduces: in the bottle's own frame the water feels gravity minus
the bottle's acceleration plus the centrifugal acceleration w^2 r of the
bottle's rotation about its COM. At rest it settles low (s = 0 upright,
s = travel when inverted); in free flight gravity vanishes from the bottle's
frame and the spin drives the water away from the COM, to whichever end it is
nearer to. What it leaves out: the lateral (pendulum) mode, and the water's
own rotational inertia (a point mass: the liquid does not spin with the
bottle).

Mass split (`split_mass`): the scenario's bottle mass_kg, com_z_m and
inertia_com_kg_m2 are the whole bottle's with the water settled, as in the
rigid model; the water mass is density x body-cylinder volume x fill
fraction, a column of height h = fill x body length from the base. Spin
about the COM pushes water above the COM (z_B > com_z_m) up and water below
it down, against the base: only the part of the column above the COM can
move (the part below stays pressed to the base and counts with the shell).
That part, m_w (h - com_z) / h with its COM at (com_z + h) / 2, is the
sliding mass; the shell gets the rest, so that total mass, rest COM and rest
inertia equal the rigid model's. (At rest inverted, a real bottle's water
would all run to the cap; here only the sliding part does: an inverted bottle
at rest happens only after a fall.) A column that ends below the COM has
nothing to slide: the bottle is rigid.
"""
from __future__ import annotations

from dataclasses import dataclass

# Inertia of the water link about its COM (kg m^2): a point mass, but PyBullet
# needs a positive inertia for every link.
WATER_LINK_INERTIA = 1e-7
# Less sliding water than this (kg): the bottle is built rigid.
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
    """The shell/water split of a BottleSpec (see the module docstring)."""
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
