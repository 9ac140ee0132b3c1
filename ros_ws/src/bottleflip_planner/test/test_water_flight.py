"""The release planner aims for the flip the sliding water leaves
(release/water_flight.py inside arm_nlp.plan_release_arm), and says so with
the numbers where the arm cannot give the water's share."""
import math

import numpy as np
import pytest

from bottleflip_core.scenario import load_scenario
from bottleflip_core.sloshing_water import planar_flight, split_mass
from bottleflip_planner.planner_config import default_planner_config
from bottleflip_planner.release import ReleaseInfeasible, plan_release_arm
from bottleflip_planner.release import water_flight as WF
from bottleflip_planner.release.flight import BottleParams

TARGET = np.array([2.1, 0.3, 0.0])


def _opts():
    cfg = default_planner_config()
    return {**cfg.attempts[0].release_options(), 'release_residual': cfg.release_residual,
            'target_limits': cfg.targets}


def _water(fill):
    return load_scenario(overrides={'bottle': {'water': {'model': 'slosh', 'fill_fraction': fill}}})


def test_terms_are_unit_for_a_rigid_bottle():
    sc = load_scenario()
    assert WF.water_split(sc) is None
    t = WF.water_terms(None, -7.0, 0.8)
    assert t.as_vector(0.03) == (1.0, 0.03, 1.0)
    assert WF.predicted_flip_rad(sc, -7.0, 0.8) == pytest.approx(5.6)


def test_fill_04_release_spins_more_so_the_water_leaves_one_flip():
    rigid = plan_release_arm(load_scenario(), TARGET, 1, options=_opts())
    sc = _water(0.4)
    rs = plan_release_arm(sc, TARGET, 1, options=_opts())
    w = float(np.linalg.norm(rs.w_WB))
    wat = rs.meta['water']
    # the planned flip is the water model's at the planned (w, T): recomputed here, 0.3 deg iteration tolerance
    pred = planar_flight(split_mass(sc.bottle), w, rs.flight_time).rotation_rad
    assert wat['predicted_flip_rad'] == pytest.approx(pred, abs=math.radians(0.3))
    # the flip the water leaves clears the 300 deg success bound (the first attempt's margin: >= 306 - 0.5)
    assert math.degrees(pred) > 305.0
    # ... which takes >= 10 deg more rigid spin than the rigid bottle's plan (the water takes ~17 deg here)
    rigid_flip = float(np.linalg.norm(rigid.w_WB)) * rigid.flight_time
    assert math.degrees(w * rs.flight_time - rigid_flip) > 10.0
    assert 'water' not in rigid.meta
    assert rs.meta['joint_velocity_ratio'] <= 0.97 + 1e-6


def test_fill_07_is_beyond_the_iiwa7_and_says_why():
    with pytest.raises(ReleaseInfeasible, match=r'water at fill 0\.70 the last release turned \d+ deg'):
        plan_release_arm(_water(0.7), TARGET, 1, options=_opts())


def test_the_landing_is_judged_with_the_bottle_at_impact():
    """The window of a water plan is the calibrated model's for the COM and
    transverse inertia with the water where the flight has it at impact
    (WaterTerms.window_params): the aim moves towards upright with the fill
    (the simulator's water landings, bench/water_landing_window.py: stood at
    -33..-21 deg at fill 0.3-0.4, -21..-9 deg at fill 0.5-0.6); the planned
    impact angle lies inside that window with the release-time tolerance
    the planner reports (> 0)."""
    sc = _water(0.5)
    split = split_mass(sc.bottle)
    rest = WF.water_terms(None, -7.0, 0.8)
    params = BottleParams.from_scenario(sc)
    assert rest.window_params(params) is params                   # rigid: the settled bottle
    t = WF.water_terms(split, -7.0, 0.8)
    wp = t.window_params(params)
    assert wp.com_z_m == pytest.approx(t.com_z_T_m, abs=1.3e-4)     # rounded to 0.25 mm
    assert wp.com_z_m > params.com_z_m + 0.01                        # the water at the shoulder: COM up > 10 mm
    assert wp.inertia_com_kg_m2[1] == pytest.approx(split.transverse_inertia(t.s_T_m), abs=2.6e-6)
    aims = {}
    for fill in (0.3, 0.5):
        rs = plan_release_arm(_water(fill), TARGET, 1, options=_opts())
        aims[fill] = math.degrees(rs.impact_angle)
        assert rs.release_time_tolerance > 0.0
    assert -27.0 < aims[0.3] < -21.0
    assert -21.0 < aims[0.5] < -12.0
    assert aims[0.5] > aims[0.3] + 3.0
