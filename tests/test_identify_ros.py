"""Payload identification through the ROS stack (issue 13, item 3; executive
parameter identify_payload): after the grasp the executive holds the bottle
still in three wrist orientations through /sim/execute_trajectory, averages
the /joint_states efforts (the simulator's torque sensors, with noise),
identifies mass and COM height, plans the throw with them (/plan_throw
use_bottle_estimate) and reports them in the Throw response. /plan_throw
refuses an estimate that cannot be a bottle, and estimate fields set without
use_bottle_estimate. Real node processes (sim, perception, planner, executive)."""
THROW_TIMEOUT_S = 500


def test_executive_identifies_the_bottle_and_plans_with_it(ros):
    from bottleflip_interfaces.srv import PlanThrow, Throw
    ros.start_node('bottleflip_sim', 'bottleflip_sim', name='sim')
    for pkg, exe, name, extra in (('bottleflip_perception', 'perception_node', 'perception', {}),
                                  ('bottleflip_planner', 'planner_node', 'planner', {}),
                                  ('bottleflip_executive', 'executive_node', 'executive',
                                   {'identify_payload': True})):
        ros.start_node(pkg, exe, {'use_sim_time': True, **extra}, name=name)
    for s in ('/sim/reset', '/plan_throw', '/throw'):
        ros.wait_for_service(s, timeout=240)

    def plan(**fields):
        req = PlanThrow.Request()
        req.target.header.frame_id = 'world'
        req.target.pose.position.x = 2.2
        for k, v in fields.items():
            setattr(req, k, v)
        return ros.call(PlanThrow, '/plan_throw', req, timeout=120)

    r = plan(use_bottle_estimate=True, bottle_mass_kg=-0.5, bottle_com_z_m=0.03)
    assert not r.success and 'bottle_mass_kg' in r.message, r.message
    r = plan(use_bottle_estimate=True, bottle_mass_kg=0.5, bottle_com_z_m=0.5)
    assert not r.success and 'bottle_com_z_m' in r.message, r.message
    r = plan(bottle_mass_kg=0.5)
    assert not r.success and 'use_bottle_estimate is false' in r.message, r.message

    req = Throw.Request()
    req.reset_scene, req.randomize_bottle, req.seed = True, True, 5
    resp = ros.call(Throw, '/throw', req, timeout=THROW_TIMEOUT_S)
    assert resp.phase in ('done', 'landing'), resp.message          # planned with the estimate and thrown
    assert resp.payload_identified, resp.message
    # the nominal bottle (0.5 kg, COM 30 mm up its axis); in-process the same estimate is within
    # 2 g / 4.3 mm of the truth from 1 kHz samples, here from the 100 Hz /joint_states
    assert abs(resp.payload_mass_kg - 0.5) < 0.010, resp.payload_mass_kg
    assert abs(resp.payload_com_z_m - 0.03) < 0.008, resp.payload_com_z_m
    names = list(resp.phase_names)
    assert names.index('grasp') < names.index('plan_throw'), names


def test_executive_identifies_the_fill_from_the_water_shift(ros):
    """identify_fill:=water: the executive also holds the bottle cap-down, takes
    the fill from how far the water moves the COM and plans the water with it
    (/plan_throw bottle_fill_fraction); the Throw response reports it. World
    102 (the shell 7 % lighter than nominal, fill 0.419: the mass alone reads
    0.368). Bound 0.05: the 100 Hz /joint_states carry a tenth of the
    in-process samples (in-process: within 0.035, test_randomized_world.py)."""
    from bottleflip_interfaces.srv import Throw
    ros.start_node('bottleflip_sim', 'bottleflip_sim', {'randomize_world_seed': 102,
                                                        'randomize_only': 'mass,com,fill,pad_friction',
                                                        'water_model': 'slosh'}, name='sim')
    for pkg, exe, name, extra in (('bottleflip_perception', 'perception_node', 'perception', {}),
                                  ('bottleflip_planner', 'planner_node', 'planner', {}),
                                  ('bottleflip_executive', 'executive_node', 'executive',
                                   {'identify_payload': True, 'plan_water': True, 'identify_fill': 'water'})):
        ros.start_node(pkg, exe, {'use_sim_time': True, **extra}, name=name)
    for s in ('/sim/reset', '/plan_throw', '/throw'):
        ros.wait_for_service(s, timeout=240)
    req = Throw.Request()
    req.reset_scene, req.randomize_bottle, req.seed = True, True, 3
    resp = ros.call(Throw, '/throw', req, timeout=THROW_TIMEOUT_S)
    assert resp.payload_identified, resp.message
    assert abs(resp.payload_fill_fraction - 0.419) < 0.05, resp.payload_fill_fraction
    names = list(resp.phase_names)
    assert names.index('grasp') < names.index('plan_throw'), names
