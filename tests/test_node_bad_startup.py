"""A node started with bad input (a parameter of the wrong type on the
command line, a scenario file that does not exist, a bad randomised-world
parameter) exits with code 2 and one line naming the input, no traceback
(bottleflip_core/node_startup.py), each node a real process."""
import pytest

CASES = [
    # package, executable, parameters, what stderr must say
    ('bottleflip_planner', 'planner_node', {'max_plan_time_s': 5, 'warm_up': False},
     ["parameter 'max_plan_time_s' to '5' of type 'INTEGER', expecting type 'DOUBLE'", 'write 5.0, not 5']),
    ('bottleflip_planner', 'planner_node', {'planner_config': '/nonexistent/planner.yaml', 'warm_up': False},
     ['bottleflip_planner:', '/nonexistent/planner.yaml']),
    ('bottleflip_executive', 'executive_node', {'scenario': '/nonexistent/scenario.yaml'},
     ['bottleflip_executive: scenario file not found: /nonexistent/scenario.yaml']),
    ('bottleflip_executive', 'executive_node', {'learning_state_file': '/proc/version'},
     ['bottleflip_executive: learning_state_file:']),
    ('bottleflip_executive', 'executive_node', {'identify_fill': 'volume'},
     ["bottleflip_executive: bad parameter:", 'identify_fill', 'volume', 'one of mass, water']),
    ('bottleflip_sim', 'bottleflip_sim', {'rate': 1},
     ["bottleflip_sim: bad parameter: Trying to set parameter 'rate' to '1'", 'write 1.0, not 1']),
    ('bottleflip_sim', 'bottleflip_sim', {'randomize_world_seed': 3, 'water_model': 'honey'},
     ['bottleflip_sim:', 'honey']),
    ('bottleflip_perception', 'perception_node', {'process_rate_hz': 4},
     ["perception_node: bad parameter: Trying to set parameter 'process_rate_hz' to '4'", 'write 4.0, not 4']),
    ('bottleflip_viz', 'viz_node', {'scenario': '/nonexistent/scenario.yaml'},
     ['bottleflip_viz: scenario file not found']),
]


@pytest.mark.parametrize('package, executable, params, expect', CASES,
                         ids=[f'{c[1]}-{next(iter(c[2]))}' for c in CASES])
def test_bad_startup_input_is_one_line_and_exit_code_2(ros, package, executable, params, expect):
    proc = ros.start_node(package, executable, params)
    try:
        rc = proc.popen.wait(timeout=60)
    finally:
        ros.stop(proc)
    log = proc.log(tail_lines=40)
    assert rc == 2, log
    for text in expect:
        assert text in log, log
    assert 'Traceback' not in log, log
