"""Watching and recording a throw, across real node processes: the whole
stack plus the viz node (browser view on) and the recorder. Headless
Chromium (DevTools protocol) opens the browser view; one throw with
record_dir runs; a screenshot is taken once the swing shows in the page,
another after the landing. Then the page's scene tree, the screenshots, the
MarkerArray and the bag (read back with the standard MCAP readers) are
checked."""
import colorsys
import math
import os
import shutil
import subprocess
import time

import numpy as np
import pytest
import yaml

from harness import ROOT
from headless_browser import HeadlessChromium, free_port

from bottleflip_interfaces.msg import ReleaseState
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)

THROW_TIMEOUT_S = 400
SIM_RATE = 0.5
# BOTTLEFLIP_WRITE_DOCS=1 scripts/test.sh tests/test_viz_record.py refreshes the committed screenshots
WRITE_DOCS = os.environ.get('BOTTLEFLIP_WRITE_DOCS') == '1'
DOCS_SHOT = os.path.join(ROOT, 'docs', 'viewer_screenshot.png')          # during the swing / flight
DOCS_SHOT_AFTER = os.path.join(ROOT, 'docs', 'viewer_outcome.png')       # after the landing
BODY_GROUPS = ['robot', 'gripper', 'camera', 'start_platform', 'target_platform', 'bottle', 'swing', 'release',
               'arc', 'trace', 'outcome']
STATIC_GROUPS = ['robot', 'gripper', 'camera', 'start_platform', 'target_platform', 'bottle', 'outcome']


@pytest.fixture(scope='module')
def watched_throw(ros_module, tmp_path_factory):
    """The stack, one recorded throw watched in headless Chromium: a dict of results."""
    r = ros_module
    port = free_port()
    # half real time: the swing and flight last long enough (~5 s wall) to be caught in the page
    r.start_node('bottleflip_sim', 'bottleflip_sim', {'rate': SIM_RATE}, name='sim')
    r.start_node('bottleflip_perception', 'perception_node', {'use_sim_time': True}, name='perception')
    r.start_node('bottleflip_planner', 'planner_node', {'use_sim_time': True}, name='planner')
    r.start_node('bottleflip_executive', 'executive_node', {'use_sim_time': True}, name='executive')
    r.start_node('bottleflip_viz', 'viz_node', {'use_sim_time': True, 'viewer': True, 'viewer_port': port},
                 name='viz')
    r.start_node('bottleflip_viz', 'recorder_node', {'use_sim_time': True}, name='recorder')
    for s in ('/sim/reset', '/plan_throw', '/plan_grasp', '/throw', '/recorder/start'):
        r.wait_for_service(s, timeout=180)
    r.wait_for_topic('/viz/markers', timeout=60)
    shots = tmp_path_factory.mktemp('shots')
    out = dict(env=r, url=f'http://127.0.0.1:{port}/', bag_dir=str(tmp_path_factory.mktemp('bags')),
               during=str(shots / 'during.png'), after=str(shots / 'after.png'))
    browser = HeadlessChromium(out['url'])
    throw = None
    try:
        out['text_before'] = browser.wait_for_text([f'/{g}' for g in STATIC_GROUPS], timeout_s=120)
        # close the page's "software WebGL" notice (it would cover a corner of the screenshots)
        browser.call('Runtime.evaluate', expression="document.querySelectorAll("
                     "'.mantine-Notification-root button').forEach(b => b.click())")
        throw = subprocess.Popen([os.path.join(ROOT, 'scripts', 'bin', 'ros2'), 'service', 'call', '/throw',
                                  'bottleflip_interfaces/srv/Throw', f"{{record_dir: '{out['bag_dir']}'}}",
                                  '--timeout', str(THROW_TIMEOUT_S)],
                                 env=r.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        # the swing has started once the bottle's actual path is in the scene tree
        end = time.monotonic() + THROW_TIMEOUT_S
        while '/trace' not in browser.text() and throw.poll() is None and time.monotonic() < end:
            time.sleep(0.1)
        out['throw_running_at_shot'] = throw.poll() is None
        out['text_during'] = browser.text()
        browser.screenshot(out['during'])
        stdout, stderr = throw.communicate(timeout=THROW_TIMEOUT_S)
        time.sleep(1.0)    # the outcome label reaches the page
        browser.screenshot(out['after'])
    finally:
        browser.close()
        if throw is not None and throw.poll() is None:
            throw.kill()
            throw.wait()
    out['resp'] = yaml.safe_load(stdout.split('response:', 1)[1]) if 'response:' in stdout else None
    out['throw_out'] = stdout + stderr
    out['release'] = r.collect(ReleaseState, '/executive/planned_release', 1, timeout=30, qos=LATCHED)[0]
    return out


def _hue_pixels(path):
    """{body: pixels of its colour's hue} of a screenshot (scene_content.COLORS;
    shading changes a colour's value, not its hue), and the image (0..1)."""
    import imageio.v3 as iio
    img = iio.imread(path)[..., :3].astype(float) / 255
    hsv = np.array([colorsys.rgb_to_hsv(*p) for p in img.reshape(-1, 3)[::3]])
    sat = (hsv[:, 1] > 0.5) & (hsv[:, 2] > 0.25)
    hue = hsv[:, 0] * 360
    return {name: int(np.sum(sat & (np.abs(((hue - h + 180) % 360) - 180) < 12)))
            for name, h in (('start_platform', 28), ('target_platform', 129), ('bottle', 218),
                            ('arc', 302))}, img


def test_recorded_throw_succeeds_and_names_its_bag(watched_throw):
    resp = watched_throw['resp']
    assert resp is not None, watched_throw['throw_out']
    assert resp['success'], f"{resp['phase']}: {resp['message']}"
    assert resp['bag_path'].startswith(watched_throw['bag_dir']) and resp['bag_path'].endswith('.mcap')
    assert os.path.isfile(resp['bag_path'])


def test_markers_hold_every_body_and_the_throw(watched_throw):
    from visualization_msgs.msg import Marker, MarkerArray
    r, resp = watched_throw['env'], watched_throw['resp']
    arr = r.collect(MarkerArray, '/viz/markers', 1, timeout=30, qos=QoSProfile(depth=2))[0]
    assert arr.markers[0].action == Marker.DELETEALL
    by_ns = {}
    for m in arr.markers[1:]:
        assert m.header.frame_id == 'world'
        by_ns.setdefault(m.ns, []).append(m)
    assert set(BODY_GROUPS) <= set(by_ns), sorted(by_ns)
    assert len(by_ns['robot']) >= 14     # 7 link cylinders + 8 joint spheres (one segment may be too short)
    # the outcome label says what happened
    text = by_ns['outcome'][0].text
    assert text.startswith('success'), text
    # the predicted arc starts at the planned release COM and ends near the planned landing point
    rel = watched_throw['release']
    arc = by_ns['arc'][0].points
    assert math.dist((arc[0].x, arc[0].y, arc[0].z),
                     (rel.com_position.x, rel.com_position.y, rel.com_position.z)) < 1e-6
    assert math.dist((arc[-1].x, arc[-1].y), (rel.landing_point.x, rel.landing_point.y)) < 0.15
    # the actual trace ends where the bottle settled (outcome final pose), within 2 cm
    tr = by_ns['trace'][0].points[-1]
    fp = resp['outcome']['final_pose']['position']
    assert math.dist((tr.x, tr.y, tr.z), (fp['x'], fp['y'], fp['z'])) < 0.02
    # the target platform's top is at the throw's target
    box = by_ns['target_platform'][0]
    assert abs(box.pose.position.z + box.scale.z / 2 - 0.0) < 1e-6


def test_browser_view_during_the_throw_holds_the_bodies(watched_throw):
    """Screenshot taken while /throw was still running: the page's scene tree
    lists every body and the plan, the canvas is not blank, and each coloured
    body covers pixels of its hue (docs/viewer_screenshot.png is one, see WRITE_DOCS)."""
    assert watched_throw['throw_running_at_shot'], 'the throw ended before the swing was seen in the page'
    missing = [g for g in BODY_GROUPS if f'/{g}' not in watched_throw['text_during']]
    assert not missing, f'not in the page scene tree during the throw: {missing}'
    counts, img = _hue_pixels(watched_throw['during'])
    assert img.shape[:2] == (800, 1280)
    assert img.std() > 0.05
    assert len(np.unique((img * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 500
    for name, n in counts.items():
        assert n >= 20, f'{name}: {n} pixels of its hue in the screenshot ({counts})'
    if WRITE_DOCS:
        shutil.copyfile(watched_throw['during'], DOCS_SHOT)


def test_browser_view_after_the_landing(watched_throw):
    counts, img = _hue_pixels(watched_throw['after'])
    assert img.std() > 0.05
    assert counts['target_platform'] >= 20 and counts['bottle'] >= 20, counts
    if WRITE_DOCS:
        shutil.copyfile(watched_throw['after'], DOCS_SHOT_AFTER)


def test_browser_connected_to_the_live_view(watched_throw):
    log = open(next(p for p in watched_throw['env'].procs if p.name == 'viz').log_path).read()
    assert 'browser view: http://127.0.0.1:' in log
    assert 'browser view: client' in log and 'connected' in log, log[-2000:]


def test_bag_read_back_with_standard_readers(watched_throw):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from bottleflip_viz.bag_file import summarize
    from bottleflip_viz.recorder_node import TOPICS
    path = watched_throw['resp']['bag_path']
    summ = summarize(path)
    for rel, (type_name, _kind) in TOPICS.items():
        t = summ.topics.get('/' + rel)
        assert t is not None and t.type_name == type_name, rel
        assert t.count > 0, f'/{rel}: no messages'
    clock, js, phases, outcome = [], [], [], None
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _s, ch, msg, ros in reader.iter_decoded_messages(
                topics=['/clock', '/joint_states', '/executive/phase', '/executive/throw_outcome']):
            if ch.topic == '/clock':
                clock.append((msg.log_time, ros.clock.sec * 10 ** 9 + ros.clock.nanosec))
            elif ch.topic == '/joint_states':
                js.append((msg.log_time, ros.header.stamp.sec * 10 ** 9 + ros.header.stamp.nanosec))
            elif ch.topic == '/executive/phase':
                phases.append(ros.data)
            else:
                outcome = ros
    # log times are sim time: each /clock message logged at (about) the time it carries
    lag = np.array([lt - c for lt, c in clock]) * 1e-9
    assert np.all(np.diff([c for _, c in clock]) >= 0)
    assert np.median(np.abs(lag)) < 0.05 and np.abs(lag).max() < 0.5, (np.median(lag), np.abs(lag).max())
    # joint states: stamps within the logged span, 100 Hz of sim time (best effort: at least 70 % arrive)
    t_first, t_last = clock[0][1], clock[-1][1]
    stamps = np.array([s for _, s in js])
    assert np.all(stamps >= t_first - 5e8) and np.all(stamps <= t_last + 5e8)
    assert np.all(np.abs(np.array([lt - s for lt, s in js])) * 1e-9 < 0.5)
    span_s = (t_last - t_first) * 1e-9
    assert span_s > 3.0
    assert len(js) >= 0.7 * 100 * span_s, (len(js), span_s)
    assert phases[0] in ('reset', 'idle') and 'swing' in phases and phases[-1] == 'done', phases
    assert outcome is not None and outcome.success
    assert summ.topics['/executive/planned_release'].count == 1


def test_bag_info_command(watched_throw):
    r = watched_throw['env'].ros2('run', 'bottleflip_viz', 'bag', 'info', watched_throw['resp']['bag_path'])
    assert r.returncode == 0, r.stderr
    assert 'Topic: /joint_states | Type: sensor_msgs/msg/JointState | Count:' in r.stdout
    assert 'Storage id:        mcap' in r.stdout


def test_throw_record_dir_without_recorder_is_refused(watched_throw):
    from bottleflip_interfaces.srv import Throw
    r = watched_throw['env']
    rec = next(p for p in r.procs if p.name == 'recorder')
    r.stop(rec)
    resp = r.call(Throw, '/throw', Throw.Request(record_dir='/tmp/nowhere'), timeout=60)
    assert not resp.success and resp.phase == 'request'
    # 'no recorder: /recorder/start is not available ...' (or, while the graph still lists the
    # stopped node's service, that it did not answer)
    assert resp.message.startswith('throw refused: record_dir: ') and 'recorder/start' in resp.message, resp.message


def test_bag_play_republishes_the_recording(watched_throw):
    """`bag play --loop` publishes the recorded outcome again, the same message
    (looped: a reliable message sent before this test's subscription matched is lost)."""
    import signal
    from bottleflip_interfaces.msg import ThrowOutcome
    r, resp = watched_throw['env'], watched_throw['resp']
    play = subprocess.Popen([os.path.join(ROOT, 'scripts', 'bin', 'ros2'), 'run', 'bottleflip_viz', 'bag', 'play',
                             resp['bag_path'], '--topics', '/executive/throw_outcome', '/executive/phase',
                             '--rate', '4', '--loop'],
                            env=r.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                            start_new_session=True)
    try:
        got = r.collect(ThrowOutcome, '/executive/throw_outcome', 1, timeout=120, qos=QoSProfile(depth=10))
    finally:
        if play.poll() is None:
            os.killpg(play.pid, signal.SIGINT)
        try:
            out, err = play.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(play.pid, signal.SIGKILL)
            out, err = play.communicate()
    assert play.returncode == 0, err
    assert 'played' in out and 'on 2 topics' in out, out
    assert got[0].success and abs(got[0].landing_error - resp['outcome']['landing_error']) < 1e-12
