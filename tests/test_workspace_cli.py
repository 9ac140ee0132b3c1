"""Workspace, interfaces and the ros2 command subset, across real processes."""
import os
import sys

import pytest
import yaml

from harness import ROOT, udp_sockets_of

NODES = os.path.join(ROOT, 'tests', 'nodes')
SERVICES = ['PlanThrow', 'PlanRelease', 'PlanSwing', 'PlanGrasp', 'ExecuteTrajectory', 'ResetScene', 'Throw']
MESSAGES = ['GripperEvent', 'ReleaseState', 'ThrowOutcome', 'CapDetection', 'ThrowCorrection']


def test_interfaces_import_with_defaults():
    from bottleflip_interfaces.msg import GripperEvent, ThrowOutcome
    from bottleflip_interfaces.srv import PlanThrow, Throw
    assert PlanThrow.Request().flips == 1
    assert Throw.Request().reset_scene is True
    assert GripperEvent.OPEN == 0 and GripperEvent.CLOSE == 1
    assert 'failure_reason' in ThrowOutcome.get_fields_and_field_types()


@pytest.mark.parametrize('name', SERVICES)
def test_interface_show_service(ros, name):
    r = ros.ros2('interface', 'show', f'bottleflip_interfaces/srv/{name}')
    assert r.returncode == 0, r.stderr
    assert '---' in r.stdout
    assert 'bool success' in r.stdout and 'string message' in r.stdout


@pytest.mark.parametrize('name', MESSAGES)
def test_interface_show_message(ros, name):
    r = ros.ros2('interface', 'show', f'bottleflip_interfaces/msg/{name}')
    assert r.returncode == 0, r.stderr
    assert len(r.stdout.splitlines()) >= 3


def test_topic_echo_prints_published_message(ros):
    ros.start('talker', [sys.executable, os.path.join(NODES, 'talker.py'), '--ros-args', '-p', 'x:=1.75'])
    ros.wait_for_topic('/test/pose')
    r = ros.ros2('topic', 'echo', '/test/pose', '--once', timeout=60)
    assert r.returncode == 0, r.stderr
    doc = yaml.safe_load(r.stdout.split('---')[0])
    assert doc['header']['frame_id'] == 'world'
    assert abs(doc['pose']['position']['x'] - 1.75) < 1e-12
    assert abs(doc['pose']['position']['z'] + 0.5) < 1e-12
    r = ros.ros2('topic', 'list')
    assert '/test/pose' in r.stdout.split()
    r = ros.ros2('topic', 'info', '/test/pose')
    assert 'geometry_msgs/msg/PoseStamped' in r.stdout and 'Publisher count: 1' in r.stdout
    r = ros.ros2('topic', 'hz', '/test/pose', '--duration', '3.5')
    assert r.returncode == 0, r.stderr
    rates = [float(line.split(':')[1]) for line in r.stdout.splitlines() if line.startswith('average rate')]
    assert rates and all(15.0 < x < 25.0 for x in rates[-1:]), r.stdout
    r = ros.ros2('node', 'list')
    assert '/test_talker' in r.stdout.split()


def test_topic_pub_reaches_subscriber(ros):
    from std_msgs.msg import String
    import threading
    got = []

    def pub():
        ros.ros2('topic', 'pub', '-t', '5', '-r', '5', '/test/chatter', 'std_msgs/msg/String', '{data: hello}')

    th = threading.Thread(target=pub)
    th.start()
    from rclpy.qos import QoSProfile
    try:
        got = ros.collect(String, '/test/chatter', count=1, timeout=30, qos=QoSProfile(depth=10))
    finally:
        th.join()
    assert got[0].data == 'hello'


def test_service_call_round_trip(ros):
    ros.start('echo_service', [sys.executable, os.path.join(NODES, 'echo_service.py')])
    ros.wait_for_service('/test/plan_release')
    r = ros.ros2('service', 'call', '/test/plan_release', 'bottleflip_interfaces/srv/PlanRelease',
                 '{target: {header: {frame_id: world}, pose: {position: {x: 2.0}}}}')
    assert r.returncode == 0, r.stderr
    resp = yaml.safe_load(r.stdout.split('response:', 1)[1])
    assert resp['success'] is True
    assert resp['message'] == 'target x=2.0 frame=world'
    assert resp['release']['landing_point']['x'] == 2.0
    # Without a ros2 daemon a list is one discovery pass; on a loaded machine a
    # node's endpoints can arrive after the graph looked stable: allow 3 passes.
    for _ in range(3):
        r = ros.ros2('service', 'list', '-t')
        if '/test/plan_release [bottleflip_interfaces/srv/PlanRelease]' in r.stdout:
            break
    assert '/test/plan_release [bottleflip_interfaces/srv/PlanRelease]' in r.stdout, r.stdout
    r = ros.ros2('service', 'type', '/test/plan_release')
    assert r.stdout.strip() == 'bottleflip_interfaces/srv/PlanRelease'


@pytest.mark.parametrize('args,expect', [
    (['service', 'call', '/x', 'bottleflip_interfaces/srv/NoSuch', '{}'], "has no 'NoSuch'"),
    (['service', 'call', '/x', 'nopkg/srv/PlanThrow', '{}'], "package 'nopkg'"),
    (['service', 'call', '/x', 'bottleflip_interfaces/srv/PlanThrow', '{target: [}'], 'not valid YAML'),
    (['service', 'call', '/x', 'bottleflip_interfaces/srv/PlanThrow', '{target: {pose: {positon: {x: 1}}}}'],
     "no field 'target.pose.positon'"),
    (['service', 'call', '/x', 'bottleflip_interfaces/srv/PlanThrow', '{flips: one}'], 'not an integer'),
    (['topic', 'pub', '/x', 'std_msgs/msg/String', '{dta: 1}'], "no field 'dta'"),
    (['interface', 'show', 'bottleflip_interfaces/srv/Nope'], "has no 'Nope'"),
])
def test_cli_bad_input_clear_error(ros, args, expect):
    r = ros.ros2(*args, timeout=60)
    assert r.returncode != 0
    assert expect in r.stderr, r.stderr
    assert 'Traceback' not in r.stderr


def test_nodes_open_no_udp_socket(ros):
    talker = ros.start('talker', [sys.executable, os.path.join(NODES, 'talker.py')])
    echo = ros.start('echo_service', [sys.executable, os.path.join(NODES, 'echo_service.py')])
    ros.wait_for_topic('/test/pose')
    ros.wait_for_service('/test/plan_release')
    for p in (talker, echo):
        assert udp_sockets_of(p.pid) == [], f'{p.name} opened UDP sockets'
    assert udp_sockets_of(os.getpid()) == [], 'the test process itself opened UDP sockets'


@pytest.mark.parametrize('arg, expect', [
    ('sim:clock_rate_hz', 'NODE:NAME:=VALUE'),
    ('nonode:x:=1', 'NODE one of sim perception planner executive viz recorder'),
    ('', 'NODE:NAME:=VALUE'),
])
def test_start_all_refuses_a_bad_param(arg, expect):
    import subprocess
    r = subprocess.run(['bash', os.path.join(ROOT, 'scripts', 'start_all.sh'), '--param', arg],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert expect in r.stderr, r.stderr
