"""The sloshing water (bottle.water.model: slosh) against physical expectation:
same totals as the rigid bottle, settles low at rest, moves with the bottle in
free fall, moves to the end under spin with angular momentum conserved, and
looks exactly like the rigid bottle to the camera. Bounds are stated next to
each assertion."""
import numpy as np
import pybullet as p
import pytest

from bottleflip_core.scenario import ScenarioError, load_scenario
from bottleflip_sim import bodies
from bottleflip_sim.slosh import split_mass, water_settle_time_s
from bottleflip_sim.world import World

SLOSH = {'bottle': {'water': {'model': 'slosh'}}}
FAR = np.array([0.0, 3.0, 2.0])      # free-flight spawns away from the robot and platforms


@pytest.fixture(scope='module')
def world():
    w = World(load_scenario(overrides=SLOSH), rate=0.0)
    yield w
    w.close()


def _X(p_W, R=np.eye(3)):
    X = np.eye(4)
    X[:3, :3] = R
    X[:3, 3] = p_W
    return X


@pytest.mark.parametrize('fill', [0.3, 0.5, 0.7])
def test_split_keeps_the_rigid_totals(fill):
    b = load_scenario(overrides={'bottle': {'water': {'model': 'slosh', 'fill_fraction': fill}}}).bottle
    s = split_mass(b)
    # water = density x body cylinder x fill: 0.5 -> 0.198 kg, a column of h = fill x 0.14 m
    h = 0.14 * fill
    assert s.water_total_kg == pytest.approx(1000 * np.pi * 0.03 ** 2 * h, rel=1e-12)
    # only the column above the 0.03 m COM slides; its COM halfway between the COM and the top
    assert s.m_water == pytest.approx(s.water_total_kg * (h - 0.03) / h, rel=1e-12)
    assert s.water_rest_z == pytest.approx(0.5 * (0.03 + h))
    assert s.m_shell + s.m_water == pytest.approx(b.mass_kg, abs=1e-12)
    assert s.com_z(0.0) == pytest.approx(b.com_z_m, abs=1e-12)          # rest COM = rigid COM
    assert s.transverse_inertia(0.0) == pytest.approx(b.inertia_com_kg_m2[0], rel=1e-9)
    assert s.travel_m == pytest.approx(0.14 * (1 - fill))                # up to the shoulder
    # water moved up raises the COM and, past the COM, the inertia
    assert s.com_z(s.travel_m) > s.com_z(0.0) + 0.005
    assert s.transverse_inertia(s.travel_m) > 1.05 * s.transverse_inertia(0.0)


def test_a_column_below_the_com_has_nothing_to_slide_and_the_bottle_is_rigid():
    sc = load_scenario(overrides={'bottle': {'water': {'model': 'slosh', 'fill_fraction': 0.2}}})
    assert 0.14 * 0.2 < sc.bottle.com_z_m
    assert split_mass(sc.bottle).m_water == 0.0
    w = World(sc, rate=0.0)
    try:
        assert not bodies.is_sloshing(w.client, w.bottle) and np.isnan(w.water_state()[0])
    finally:
        w.close()


def test_world_bottle_has_the_rigid_mass_and_rest_com(world):
    rigid = World(load_scenario(), rate=0.0)
    try:
        c = world.client
        m = sum(p.getDynamicsInfo(world.bottle, link, physicsClientId=c)[0] for link in (-1, 0))
        assert m == pytest.approx(0.5, abs=1e-9)
        assert bodies.is_sloshing(c, world.bottle) and not bodies.is_sloshing(rigid.client, rigid.bottle)
        world.reset()
        # same bottle frame, same whole-bottle COM (within 1 um) as the rigid bottle on the same spot
        assert np.allclose(world.bottle_pose(), rigid.bottle_pose(), atol=1e-9)
        assert np.allclose(world.bottle_state().p_WBcm, rigid.bottle_state().p_WBcm, atol=1e-6)
        assert world.water_state()[0] == pytest.approx(0.0, abs=1e-9)
        assert np.isnan(rigid.water_state()[0])
    finally:
        rigid.close()


def test_water_released_at_the_top_settles_low_and_the_bottle_stays_upright(world):
    world.reset()
    travel = split_mass(world.sc.bottle).travel_m
    X0 = world.bottle_pose()
    world.spawn_free_bottle(X0, water_s=travel, ignore_robot=False)
    assert world.water_state()[0] == pytest.approx(travel, abs=1e-9)
    t_settle = water_settle_time_s(split_mass(world.sc.bottle))
    assert 0.05 < t_settle < 0.5          # the damping gives a fraction of a second
    world.step(int(3 * t_settle / world.dt))
    s, sd = world.water_state()
    assert s < 1e-3 and abs(sd) < 1e-3        # settled low: within 1 mm of the base, at rest
    X = world.bottle_pose()
    assert X[2, 2] > np.cos(np.radians(1.0))   # still upright within 1 deg
    assert np.linalg.norm(X[:3, 3] - X0[:3, 3]) < 2e-3   # and where it stood, within 2 mm


def test_in_free_fall_without_spin_the_water_does_not_move(world):
    world.reset()
    s0 = 0.03
    world.spawn_free_bottle(_X(FAR), v_WBcm=[1.0, 0.0, 2.0], water_s=s0)
    world.step(int(round(0.3 / world.dt)))   # 0.3 s of flight: no relative acceleration, gravity acts on both alike
    s, sd = world.water_state()
    assert abs(s - s0) < 1e-5 and abs(sd) < 1e-4


def test_under_spin_the_water_moves_to_the_end_and_angular_momentum_is_kept(world):
    world.reset()
    sp = split_mass(world.sc.bottle)
    s0 = 0.5 * sp.travel_m                       # water above the COM: spin drives it up
    w0 = 15.0                                    # rad/s about x (a flip's pitch rate)
    # thrown up at 7.4 m/s: 1.5 s of free flight before it comes back to the spawn height
    world.spawn_free_bottle(_X(FAR), w_WB=[w0, 0.0, 0.0], v_WBcm=[0.0, 0.0, 7.4], water_s=s0)
    L0 = sp.transverse_inertia(s0) * w0
    for _ in range(1500):                        # 1.5 s of flight
        world.step()
    s, _ = world.water_state()
    w = world.bottle_state().w_WB
    assert s > sp.travel_m - 1e-3                # pressed against the shoulder end, within 1 mm
    assert abs(w[1]) < 1e-6 and abs(w[2]) < 1e-6
    # L = I(s) w about the whole bottle's COM is conserved (within 1 %) while the spin slows
    assert sp.transverse_inertia(s) * w[0] == pytest.approx(L0, rel=0.01)
    assert w[0] < 0.95 * w0


def test_the_camera_sees_the_same_bottle_as_rigid(world):
    rigid = World(load_scenario(), rate=0.0)
    try:
        world.reset(seed=3)
        rigid.reset(seed=3)
        rgb_s, depth_s, X_s = world.render_camera(noise=False)
        rgb_r, depth_r, X_r = rigid.render_camera(noise=False)
        assert np.array_equal(X_s, X_r)
        assert np.array_equal(rgb_s, rgb_r)                        # pixel for pixel
        # depth: the same valid pixels, equal within 0.1 mm (the shell's COM frame differs in the last bits)
        assert np.array_equal(np.isnan(depth_s), np.isnan(depth_r))
        assert np.nanmax(np.abs(depth_s - depth_r)) < 1e-4
        assert (np.abs(rgb_s.astype(int) - [230, 26, 26]).sum(axis=2) < 60).sum() > 20  # the red cap is there
    finally:
        rigid.close()


@pytest.mark.parametrize('overrides, path', [
    ({'water': {'model': 'foam'}}, 'bottle.water.model'),
    ({'water': {'fill_fraction': 1.2}}, 'bottle.water.fill_fraction'),
    ({'water': {'fill_fraction': 0.0}}, 'bottle.water.fill_fraction'),
    ({'water': {'damping_time_s': 0.0}}, 'bottle.water.damping_time_s'),
    ({'water': {'model': 'slosh', 'fill_fraction': 0.9}, 'mass_kg': 0.3}, 'bottle.water.fill_fraction'),
    ({'water': {'volume': 1}}, 'bottle.water.volume'),
    ({'inertia_com_kg_m2': [0.001, 0.0, 0.001]}, 'bottle.inertia_com_kg_m2[1]'),
])
def test_bad_water_settings_name_the_field(overrides, path):
    with pytest.raises(ScenarioError) as e:
        load_scenario(overrides={'bottle': overrides})
    assert e.value.path == path, str(e.value)


@pytest.mark.parametrize('fill', [0.4, 0.55, 0.7])
def test_the_planners_prediction_matches_the_simulated_flight(fill):
    """bottleflip_core.sloshing_water.planar_flight (what the release planner
    aims with) against the PyBullet multibody (shell + water joint + damping
    applied every step): a campaign-like release, 6.9 rad/s across the axis,
    0.77 s. Bound 2 deg on the flip (the water takes 14-78 deg at these fills:
    bench/results/slosh_rotation_loss.json has 0.05-0.88 deg over fill 0.3-0.7)
    and 3 mm on the water's travel."""
    from bottleflip_core.rotations import rotation_angle
    from bottleflip_core.sloshing_water import planar_flight
    sc = load_scenario(overrides={'bottle': {'water': {'model': 'slosh', 'fill_fraction': fill}}})
    w = World(sc, rate=0.0)
    try:
        tilt = np.radians(31.0)
        R = np.array([[np.cos(tilt), 0.0, -np.sin(tilt)], [0.0, 1.0, 0.0], [np.sin(tilt), 0.0, np.cos(tilt)]])
        w.spawn_free_bottle(_X(FAR, R), w_WB=[0.0, -6.9, 0.0], v_WBcm=[0.0, 0.0, 9.81 * 0.77 / 2])
        angle, R_prev = 0.0, w.bottle_pose()[:3, :3]
        n = int(round(0.77 / w.dt))
        for _ in range(n):
            w.step()
            R_now = w.bottle_pose()[:3, :3]
            angle += rotation_angle(R_prev.T @ R_now)
            R_prev = R_now
        s_sim = w.water_state()[0]
    finally:
        w.close()
    pred = planar_flight(split_mass(sc.bottle), 6.9, n * w.dt)
    assert pred.rigid_rotation_rad - angle > np.radians(10.0)        # the water did take flip here
    assert abs(np.degrees(pred.rotation_rad - angle)) < 2.0
    assert abs(pred.s_m - s_sim) < 0.003
