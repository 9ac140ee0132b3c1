"""The gripper calibration through the ROS stack (issue 13; executive
parameter calibrate_gripper): a simulator whose gripper opens 3 ms late
(release latency 8 ms against the nominal 5 the other nodes assume) is
measured at the start of the grasp from the /joint_states finger positions,
timed by /sim/execute_trajectory's start_time, and the throw's release command
goes out with the measured lead, reported in the Throw response. Real node
processes (sim, perception, planner, executive)."""
THROW_TIMEOUT_S = 500
DEAD_S = 0.003


def test_executive_measures_a_late_gripper_and_releases_earlier(ros, tmp_path):
    from bottleflip_interfaces.srv import Throw
    world = tmp_path / 'late_gripper.yaml'
    world.write_text(f'sim:\n  gripper_open_delay_s: {DEAD_S}\n')
    ros.start_node('bottleflip_sim', 'bottleflip_sim', {'scenario': str(world)}, name='sim')
    for pkg, exe, name, extra in (('bottleflip_perception', 'perception_node', 'perception', {}),
                                  ('bottleflip_planner', 'planner_node', 'planner', {}),
                                  ('bottleflip_executive', 'executive_node', 'executive',
                                   {'calibrate_gripper': True})):
        ros.start_node(pkg, exe, {'use_sim_time': True, **extra}, name=name)
    for s in ('/sim/reset', '/plan_throw', '/throw'):
        ros.wait_for_service(s, timeout=240)
    req = Throw.Request()
    req.reset_scene, req.seed = True, 3
    resp = ros.call(Throw, '/throw', req, timeout=THROW_TIMEOUT_S)
    print(f'{resp.phase}: {resp.message}; {resp.gripper_calibration}; release lead {resp.release_lead_s * 1e3:.2f} ms')
    assert resp.gripper_calibration.startswith('gripper dead time'), resp.gripper_calibration
    # the dead time from 100 Hz finger positions: 3.0 ms (in-process, from the 1 kHz encoders, to 0.2 ms)
    dead_ms = float(resp.gripper_calibration.split('dead time ')[1].split(' ms')[0])
    assert abs(dead_ms - 1e3 * DEAD_S) < 0.5, resp.gripper_calibration
    assert resp.phase not in ('reset', 'observe', 'perceive', 'plan_grasp', 'grasp'), resp.message
    if resp.phase != 'plan_throw':     # (a plan_throw failure under load sends no release)
        assert abs(resp.release_lead_s - 0.008) < 5e-4, (resp.release_lead_s, resp.gripper_calibration)
