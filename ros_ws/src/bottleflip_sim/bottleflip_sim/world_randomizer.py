"""Randomised worlds: model error in the simulator only.

No ROS import. `draw_world(nominal, seed, spec)` draws, from one seeded
generator per world, how the simulated world differs from the nominal
scenario that planner, perception and executive keep using, and returns the
world's own scenario (the truth, for World(truth, model_scenario=nominal)) and
a record of every drawn value (for each throw's record).

Quantities (QUANTITIES, in draw order; every one is drawn for every world,
so switching some off with `only` leaves the others' values unchanged):

  mass         bottle mass x U(1 - 0.10, 1 + 0.10)
  com          bottle COM height x U(0.8, 1.2)
  inertia      bottle inertia x U(0.85, 1.15) (one factor, all axes)
  fill         water model (spec.water_model, default slosh) at fill U(fill_range);
               with spec.fill_mass 'coupled' (default) the bottle weighs its empty
               shell (nominal mass minus the nominal fill's water, x the mass draw
               when mass is on) plus the drawn fill's water, as a real bottle
               does; 'independent' keeps mass and fill apart (the campaigns of
               report.md before the planner knew the water)
  pad_friction gripper pad friction U(0.7, 1.2)
  platform_friction  both platforms' friction U(0.5, 1.0)
  restitution  bottle on platform U(0, 0.2)
  release_latency    open command -> bottle free U(3, 8) ms (nominal 5 ms): a dead
               time of max(0, L - L0) before the fingers move, and the finger
               speed x L0 / min(L, L0) (faster fingers for L < L0)
  joint_friction     Coulomb friction of each arm joint U(0, 0.5) N m
  actuation_delay    arm torques applied 1 ms late
  camera_mount camera position +-2 mm per axis, orientation +-0.5 deg per axis

The planner's model, the executive's release lead (gripper.release_latency_s)
and perception's camera mount stay nominal: only the simulated world moves.
The sim node draws its world with `world_from_parameters` (its parameters
randomize_world_seed, randomize_only, fill_range, water_model) and logs
`describe_world`.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from bottleflip_core.scenario import Scenario, ScenarioError

QUANTITIES = ('mass', 'com', 'inertia', 'fill', 'pad_friction', 'platform_friction', 'restitution',
              'release_latency', 'joint_friction', 'actuation_delay', 'camera_mount')

# The ranges (see the module docstring).
MASS_REL = 0.10
COM_REL = 0.20
INERTIA_REL = 0.15
PAD_FRICTION = (0.7, 1.2)
PLATFORM_FRICTION = (0.5, 1.0)
RESTITUTION = (0.0, 0.2)
RELEASE_LATENCY_S = (0.003, 0.008)
JOINT_FRICTION_NM = (0.0, 0.5)
ACTUATION_DELAY_S = 0.001
CAMERA_XYZ_M = 0.002
CAMERA_RPY_RAD = math.radians(0.5)
DEFAULT_FILL_RANGE = (0.3, 0.7)
FILL_MASS = ('coupled', 'independent')


class RandomizeError(ValueError):
    """A bad randomised-world request (names the field)."""


@dataclass(frozen=True)
class RandomizeSpec:
    """What to randomise: `only` a subset of QUANTITIES (empty = all), the
    fill range (fractions in (0, 1)) and the water model the fill applies to."""

    only: tuple = ()
    fill_range: tuple = DEFAULT_FILL_RANGE
    water_model: str = 'slosh'
    fill_mass: str = 'coupled'      # 'coupled': mass = empty shell + water(fill); 'independent'
    extra: dict = field(default_factory=dict)   # reserved; must be empty

    def __post_init__(self):
        bad = [q for q in self.only if q not in QUANTITIES]
        if bad:
            raise RandomizeError(f"only: unknown quantity {bad[0]!r} (known: {', '.join(QUANTITIES)})")
        lo, hi = (float(v) for v in self.fill_range)
        if not (0.0 < lo <= hi < 1.0):
            raise RandomizeError(f'fill_range: need 0 < low <= high < 1, got {list(self.fill_range)}')
        if self.water_model not in ('rigid', 'slosh'):
            raise RandomizeError(f"water_model: 'rigid' or 'slosh', got {self.water_model!r}")
        if self.fill_mass not in FILL_MASS:
            raise RandomizeError(f"fill_mass: one of {', '.join(FILL_MASS)}, got {self.fill_mass!r}")
        if self.extra:
            raise RandomizeError(f'unknown settings: {sorted(self.extra)}')

    def active(self, q: str) -> bool:
        return not self.only or q in self.only

    def to_dict(self) -> dict:
        return {'only': list(self.only), 'fill_range': [float(v) for v in self.fill_range],
                'water_model': self.water_model, 'fill_mass': self.fill_mass}

    @classmethod
    def from_dict(cls, d: dict) -> 'RandomizeSpec':
        d = dict(d or {})
        return cls(only=tuple(d.pop('only', ())), fill_range=tuple(d.pop('fill_range', DEFAULT_FILL_RANGE)),
                   water_model=d.pop('water_model', 'slosh'), fill_mass=d.pop('fill_mass', 'coupled'),
                   extra=d)


def _draws(rng: np.random.Generator, spec: RandomizeSpec) -> dict:
    """Every quantity's raw draw, always in the same order (one generator per world)."""
    return {
        'mass': rng.uniform(1 - MASS_REL, 1 + MASS_REL),
        'com': rng.uniform(1 - COM_REL, 1 + COM_REL),
        'inertia': rng.uniform(1 - INERTIA_REL, 1 + INERTIA_REL),
        'fill': rng.uniform(*spec.fill_range),
        'pad_friction': rng.uniform(*PAD_FRICTION),
        'platform_friction': rng.uniform(*PLATFORM_FRICTION),
        'restitution': rng.uniform(*RESTITUTION),
        'release_latency': rng.uniform(*RELEASE_LATENCY_S),
        'joint_friction': rng.uniform(*JOINT_FRICTION_NM, size=7),
        'actuation_delay': ACTUATION_DELAY_S,
        'camera_mount': (rng.uniform(-CAMERA_XYZ_M, CAMERA_XYZ_M, size=3),
                         rng.uniform(-CAMERA_RPY_RAD, CAMERA_RPY_RAD, size=3)),
    }


def draw_world(nominal: Scenario, seed: int, spec: RandomizeSpec | None = None) -> tuple[Scenario, dict]:
    """(truth scenario, record) of world `seed` (see the module docstring).
    The record holds the seed, the active quantities and each active value in
    SI units (the world's truth, for evaluation only)."""
    spec = spec or RandomizeSpec()
    d = _draws(np.random.default_rng(int(seed)), spec)
    b, g, sim = nominal.bottle, nominal.gripper, nominal.sim
    ov: dict = {}
    rec: dict = {'seed': int(seed), 'quantities': [q for q in QUANTITIES if spec.active(q)]}
    bottle: dict = {}
    if spec.active('mass'):
        bottle['mass_kg'] = rec['bottle_mass_kg'] = float(b.mass_kg * d['mass'])
    if spec.active('com'):
        bottle['com_z_m'] = rec['bottle_com_z_m'] = float(b.com_z_m * d['com'])
    if spec.active('inertia'):
        bottle['inertia_com_kg_m2'] = rec['bottle_inertia_com_kg_m2'] = [float(v * d['inertia'])
                                                                          for v in b.inertia_com_kg_m2]
    if spec.active('fill'):
        bottle['water'] = {'model': spec.water_model, 'fill_fraction': float(d['fill'])}
        rec['water_model'], rec['fill_fraction'] = spec.water_model, float(d['fill'])
        if spec.fill_mass == 'coupled':
            per_fill = float(b.water_mass_kg) / float(b.water.fill_fraction)     # kg of water per unit fill
            empty = (float(b.mass_kg) - float(b.water_mass_kg)) * (d['mass'] if spec.active('mass') else 1.0)
            bottle['mass_kg'] = rec['bottle_mass_kg'] = float(empty + per_fill * d['fill'])
            rec['water_kg'] = float(per_fill * d['fill'])
    if spec.active('restitution'):
        bottle['restitution'] = rec['restitution'] = float(d['restitution'])
    if bottle:
        ov['bottle'] = bottle
    gripper: dict = {}
    if spec.active('pad_friction'):
        gripper['pad_friction'] = rec['pad_friction'] = float(d['pad_friction'])
    sim_ov: dict = {}
    if spec.active('release_latency'):
        L, L0 = float(d['release_latency']), float(g.release_latency_s)
        sim_ov['gripper_open_delay_s'] = max(0.0, L - L0)
        gripper['speed_m_s'] = float(g.speed_m_s) * L0 / min(L, L0)
        rec['release_latency_s'] = L
        rec['gripper_open_delay_s'] = sim_ov['gripper_open_delay_s']
        rec['gripper_speed_m_s'] = gripper['speed_m_s']
    if gripper:
        ov['gripper'] = gripper
    if spec.active('platform_friction'):
        mu = rec['platform_friction'] = float(d['platform_friction'])
        ov['start_platform'] = {'friction': mu}
        ov['target_platform'] = {'friction': mu}
    if spec.active('joint_friction'):
        sim_ov['joint_friction_nm'] = rec['joint_friction_nm'] = [float(v) for v in d['joint_friction']]
    if spec.active('actuation_delay'):
        sim_ov['actuation_delay_s'] = rec['actuation_delay_s'] = float(d['actuation_delay'])
    if sim_ov:
        ov['sim'] = sim_ov
    if spec.active('camera_mount'):
        dx, dr = d['camera_mount']
        ov['camera'] = {'xyz': [float(a + e) for a, e in zip(nominal.camera.xyz, dx)],
                        'rpy': [float(a + e) for a, e in zip(nominal.camera.rpy, dr)]}
        rec['camera_xyz_offset_m'] = [float(v) for v in dx]
        rec['camera_rpy_offset_rad'] = [float(v) for v in dr]
    try:
        truth = nominal.with_overrides(ov)
    except ScenarioError as e:      # e.g. a fill whose water outweighs the drawn bottle
        raise RandomizeError(f'world {seed}: the drawn world is not a valid scenario: {e}') from None
    rec['overrides'] = ov
    return truth, rec


def world_from_parameters(nominal: Scenario, seed: int, only: str = '', fill_range=DEFAULT_FILL_RANGE,
                          water_model: str = 'slosh') -> tuple[Scenario | None, dict | None]:
    """The sim node's world from its parameters: (truth scenario, record) of
    world `seed` (draw_world) for seed >= 0, drawing the quantities `only`
    names (comma-separated, '' = all) with the fill range [low, high] and the
    water model given; (None, None) for seed < 0, the nominal world.
    Raises RandomizeError naming the bad setting."""
    if int(seed) < 0:
        return None, None
    names = tuple(q.strip() for q in str(only).split(',') if q.strip())
    spec = RandomizeSpec(only=names, fill_range=tuple(fill_range), water_model=str(water_model))
    return draw_world(nominal, int(seed), spec)


def describe_world(record: dict) -> str:
    """One log line on a drawn world: its seed and the values drawn (JSON;
    without the scenario overrides and the list of quantities)."""
    drawn = {k: v for k, v in record.items() if k not in ('overrides', 'quantities')}
    return f'randomised world {record["seed"]}: {json.dumps(drawn)}'
