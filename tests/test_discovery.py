"""Discovery on the shared-memory transport with the project's Fast DDS
profile (scripts/fastdds_profile.xml, set by scripts/env.sh): a new client
sees a live service within about a second, a killed node's service leaves
the graph within the 5 s lease (Fast DDS default: 20 s), and `ros2 service
call` waits for a service that is not there yet, like the real command, or
gives up after --wait with a clear message. bench/bench_discovery.py
measures the same over more trials, idle and loaded."""
import json
import os
import signal
import statistics
import subprocess
import sys
import threading
import time

import yaml

from harness import ROOT

NODES = os.path.join(ROOT, 'tests', 'nodes')
BENCH = os.path.join(ROOT, 'bench', 'bench_discovery.py')
SERVICE = '/test/plan_release'
PLAN_RELEASE = 'bottleflip_interfaces/srv/PlanRelease'


def test_env_sets_the_profile():
    prof = os.environ.get('FASTRTPS_DEFAULT_PROFILES_FILE', '')
    assert prof == os.path.join(ROOT, 'scripts', 'fastdds_profile.xml'), prof
    assert os.environ.get('FASTDDS_BUILTIN_TRANSPORTS') == 'SHM'


def test_new_client_sees_a_live_service_within_a_second(ros):
    ros.start('echo_service', [sys.executable, os.path.join(NODES, 'echo_service.py')])
    ros.wait_for_service(SERVICE)
    times = []
    for _ in range(5):   # each a new process: a new participant, as the ros2 command
        r = subprocess.run([sys.executable, BENCH, '--client', '15'], env=ros.env, capture_output=True,
                           text=True, timeout=60)
        times.append(json.loads(r.stdout.strip().splitlines()[-1])['seconds'])
    assert min(times) > 0, f'a client missed the service: {times}'
    assert statistics.median(times) < 1.5, times     # from rclpy.init to wait_for_service returning
    assert max(times) < 4.0, times                     # the Fast DDS defaults gave up to ~10 s loaded


def test_killed_node_leaves_the_graph_within_the_lease(ros):
    p = ros.start('echo_service', [sys.executable, os.path.join(NODES, 'echo_service.py')])
    ros.wait_for_service(SERVICE)
    os.killpg(p.pid, signal.SIGKILL)      # no goodbye message: only the lease can tell
    p.popen.wait(5)
    p.stopped = True
    t0 = time.monotonic()
    while any(n == SERVICE for n, _ in ros.node.get_service_names_and_types()):
        assert time.monotonic() - t0 < 9.0, 'the dead node\'s service is still listed after 9 s'
        ros.spin_for(0.2)
    assert time.monotonic() - t0 < 9.0     # lease 5 s (+ check period); the default is 20 s


def test_service_call_waits_for_a_service_that_starts_later(ros):
    out = {}

    def call():
        out['r'] = ros.ros2('service', 'call', SERVICE, PLAN_RELEASE,
                            '{target: {header: {frame_id: world}, pose: {position: {x: 2.0}}}}', timeout=90)
    th = threading.Thread(target=call)
    th.start()
    time.sleep(3.0)                        # the command is waiting before the node exists
    ros.start('echo_service', [sys.executable, os.path.join(NODES, 'echo_service.py')])
    th.join(90)
    r = out['r']
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith('waiting for service to become available...'), r.stdout
    resp = yaml.safe_load(r.stdout.split('response:', 1)[1])
    assert resp['success'] is True and resp['release']['landing_point']['x'] == 2.0


def test_service_call_gives_up_after_wait_with_a_clear_message(ros):
    t0 = time.monotonic()
    r = ros.ros2('service', 'call', '/no/such/service', PLAN_RELEASE, '{}', '--wait', '2', timeout=60)
    assert r.returncode == 1
    assert "Service '/no/such/service' not available after 2 s" in r.stderr, r.stderr
    assert 'Traceback' not in r.stderr
    assert time.monotonic() - t0 < 15.0


def _shm_files() -> set:
    return {f for f in os.listdir('/dev/shm') if f.startswith('fastrtps_')}


def test_stale_shared_memory_of_a_killed_node_is_removed_and_a_live_ones_kept(ros):
    """clean_stale_shm (run before a test's first process and by start_all.sh)
    removes the files a SIGKILLed participant leaves and keeps a live one's:
    the live service still answers a new client afterwards."""
    from harness import clean_stale_shm
    live = ros.start('live_service', [sys.executable, os.path.join(NODES, 'echo_service.py')])
    ros.wait_for_service(SERVICE)
    with_live = _shm_files()
    doomed = ros.start('doomed', [sys.executable, os.path.join(NODES, 'talker.py')])
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and not (_shm_files() - with_live):
        time.sleep(0.2)
    theirs = _shm_files() - with_live
    assert theirs, 'the second node made no shared-memory files'
    os.killpg(doomed.pid, signal.SIGKILL)      # no chance to remove its files
    doomed.popen.wait(timeout=10)
    doomed.stopped = True
    assert theirs <= _shm_files(), 'a SIGKILLed participant is expected to leave its files'
    summary = clean_stale_shm()
    assert 'zombie' in summary, summary
    left = _shm_files()
    assert not (theirs & left), f'stale files kept: {sorted(theirs & left)}'
    # What the live participants had may lose files that no process held a lock on (CI once
    # removed a 'fastrtps_port7002' present before either node): what counts is that the live
    # service goes on answering, a new client process and this test's node alike.
    assert live.alive()
    r = subprocess.run([sys.executable, BENCH, '--client', '15'], env=ros.env, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr + f'\nremoved: {sorted(with_live - left)}'
    from bottleflip_interfaces.srv import PlanRelease
    req = PlanRelease.Request(flips=1)
    req.target.pose.position.x = 1.5
    resp = ros.call(PlanRelease, SERVICE, req, timeout=30)
    assert resp.success and 'target x=1.5' in resp.message, resp.message
