"""`ros2 param list|get|set|describe` of the ros2 subset against a running node
(the perception node: its parameters carry descriptions), through the node's
standard rcl_interfaces parameter services."""
import pytest

NODE = '/perception_node'


@pytest.fixture(scope='module')
def perception(ros_module):
    ros_module.start_node('bottleflip_perception', 'perception_node',
                          {'max_joint_state_age_s': 0.25, 'process_rate_hz': 4.0, 'use_sim_time': True})
    ros_module.wait_for_service(f'{NODE}/get_parameters', timeout=60)
    return ros_module


def test_param_list_names_sorted_and_indented(perception):
    r = perception.ros2('param', 'list', NODE)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    names = [ln[2:] for ln in lines]
    assert all(ln.startswith('  ') and not ln.startswith('   ') for ln in lines), r.stdout
    assert names == sorted(names)
    assert {'max_joint_state_age_s', 'process_rate_hz', 'scenario', 'use_sim_time'} <= set(names)


def test_param_list_all_nodes_and_types(perception):
    r = perception.ros2('param', 'list', '--param-type')
    assert r.returncode == 0, r.stderr
    assert f'{NODE}:' in r.stdout.splitlines()
    assert '  max_joint_state_age_s (type: double)' in r.stdout
    assert '  use_sim_time (type: boolean)' in r.stdout


def test_param_get_returns_the_launch_value(perception):
    r = perception.ros2('param', 'get', NODE, 'max_joint_state_age_s')
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == 'Double value is: 0.25'
    r = perception.ros2('param', 'get', NODE, 'process_rate_hz', '--hide-type')
    assert float(r.stdout.strip()) == pytest.approx(4.0)
    r = perception.ros2('param', 'get', NODE, 'use_sim_time')
    assert r.stdout.strip() == 'Boolean value is: True'


def test_param_set_then_get(perception):
    r = perception.ros2('param', 'set', NODE, 'max_joint_state_age_s', '0.75')
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == 'Set parameter successful'
    r = perception.ros2('param', 'get', NODE, 'max_joint_state_age_s')
    assert r.stdout.strip() == 'Double value is: 0.75'


def test_param_set_wrong_type_fails_with_reason(perception):
    r = perception.ros2('param', 'set', NODE, 'max_joint_state_age_s', 'abc')
    assert r.returncode != 0
    assert r.stderr.startswith('Setting parameter failed'), r.stderr
    r = perception.ros2('param', 'get', NODE, 'max_joint_state_age_s')
    assert r.stdout.strip() != 'String value is: abc'


def test_param_describe_shows_type_and_description(perception):
    r = perception.ros2('param', 'describe', NODE, 'process_rate_hz', 'scenario')
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == 'Parameter name: process_rate_hz'
    assert lines[1] == '  Type: double'
    assert lines[2].startswith('  Description: at most this many depth frames')
    assert '  Constraints:' in lines
    assert 'Parameter name: scenario' in lines
    assert '  Type: string' in lines


@pytest.mark.parametrize('args,expect', [
    (['param', 'get', '/no_such_node', 'x'], 'Node not found'),
    (['param', 'set', NODE, 'max_joint_state_age_s'], 'name/value pairs'),
])
def test_param_bad_input_clear_error(perception, args, expect):
    r = perception.ros2(*args, '--spin-time', '3')
    assert r.returncode != 0
    assert expect in r.stderr, r.stderr
    assert 'Traceback' not in r.stderr


def test_param_get_undeclared_says_not_set(perception):
    r = perception.ros2('param', 'get', NODE, 'no_such_parameter')
    # rclpy answers an undeclared name with no value: the real CLI's 'Parameter not set'
    assert 'Parameter not set' in r.stdout + r.stderr, r.stdout + r.stderr
    assert 'Traceback' not in r.stderr
