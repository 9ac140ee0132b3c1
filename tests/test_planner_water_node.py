"""The planner node plans for the water its scenario says slides: started with
a scenario whose bottle.water is `slosh` at fill 0.4, /plan_throw answers a
release that spins the bottle more than the rigid bottle's plan, by the flip
the water takes (release/water_flight.py), across real processes."""
import math

import numpy as np
import pytest
import yaml

TARGET = (2.1, 0.3, 0.0)


@pytest.fixture(scope='module')
def water_planner(ros_module, tmp_path_factory):
    path = tmp_path_factory.mktemp('water') / 'water.yaml'
    path.write_text(yaml.safe_dump({'bottle': {'water': {'model': 'slosh', 'fill_fraction': 0.4}}}))
    ros_module.start_node('bottleflip_planner', 'planner_node', params={'scenario': str(path)}, name='planner')
    ros_module.wait_for_service('/plan_throw', timeout=180)
    return ros_module


def test_plan_throw_spins_for_the_water(water_planner):
    from bottleflip_core.scenario import load_scenario
    from bottleflip_core.sloshing_water import planar_flight, split_mass
    from bottleflip_interfaces.srv import PlanThrow
    from bottleflip_planner.planner_config import default_planner_config
    from bottleflip_planner.release import plan_release_arm
    req = PlanThrow.Request()
    req.target.header.frame_id = 'world'
    req.target.pose.position.x, req.target.pose.position.y, req.target.pose.position.z = TARGET
    req.target.pose.orientation.w = 1.0
    req.flips = 1
    # a request sent right after discovery can be lost (seen once in a loaded full-suite run: the
    # planner never logged it); /plan_throw answers within its 20 s budget, so ask again after 60 s
    for attempt in range(3):
        try:
            resp = water_planner.call(PlanThrow, '/plan_throw', req, timeout=60)
            break
        except TimeoutError:
            if attempt == 2:
                raise
    assert resp.success, resp.message
    a = resp.release.velocity.angular
    w = math.sqrt(a.x ** 2 + a.y ** 2 + a.z ** 2)
    T = resp.release.flight_time
    # the rigid bottle's plan for the same target (the planner library, this process): ~306 deg
    cfg = default_planner_config()
    rigid = plan_release_arm(load_scenario(), np.array(TARGET), 1,
                             options={**cfg.attempts[0].release_options(), 'release_residual': cfg.release_residual,
                                      'target_limits': cfg.targets})
    rigid_flip = float(np.linalg.norm(rigid.w_WB)) * rigid.flight_time
    # the node spun >= 10 deg more (the water takes ~17 deg at fill 0.4), and the water leaves >= 300 deg
    assert math.degrees(w * T - rigid_flip) > 10.0
    sc = load_scenario(overrides={'bottle': {'water': {'model': 'slosh', 'fill_fraction': 0.4}}})
    assert math.degrees(planar_flight(split_mass(sc.bottle), w, T).rotation_rad) > 300.0
    # the spin at impact travels with the plan (the executive's impact view uses it): the water's
    # flight ends slower than it started, as the planner's own water model says
    w_T = planar_flight(split_mass(sc.bottle), w, T).omega_rad_s
    assert 0.5 * w < resp.release.impact_spin_rate < 0.95 * w
    assert abs(resp.release.impact_spin_rate - abs(w_T)) < 0.05 * w
