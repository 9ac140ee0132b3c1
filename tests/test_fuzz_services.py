"""Fuzzing every service of the running stack with malformed requests.

One shared stack (sim, perception, planner, executive) for the module. From a
seeded generator, at least 100 malformed requests over /throw,
/sim/execute_trajectory, /sim/reset, /plan_throw, /plan_release, /plan_swing
and /plan_grasp (each a valid request with one field broken: NaN, infinity,
1e308, a zero or non-unit quaternion, an unknown or empty frame, nanosec >=
1e9, wrong array lengths, over-limit durations, point and event counts,
flips out of range, fields that would be ignored). For each: an answer
within ANSWER_BOUND_S, success false, a message naming the field, short and
human (no 309-digit number, no numpy text). After them: every node alive,
and a normal request to each service still served (one whole /throw, thrown
and landed).
"""
from __future__ import annotations

import math
import random
import re
import time

import pytest

SEED = 16
# A refusal is a check before any work: answered well within this (wall s,
# on a loaded 2-core machine; the round trip itself is ~10 ms).
ANSWER_BOUND_S = 5.0
MAX_MESSAGE_CHARS = 300
BAD_NUMBERS = (math.nan, math.inf, -math.inf, 1e308, -1e308)
BAD_QUATERNIONS = ((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 5.0), (math.nan, 0.0, 0.0, 1.0),
                   (0.5, 0.5, 0.5, 1.5), (1e308, 0.0, 0.0, 0.0))
BAD_NANOSEC = (1_000_000_000, 4_000_000_000, 2 ** 32 - 1)
BAD_FRAMES = ('map', 'World', ' world', 'x' * 500)
ARM = [f'lbr_iiwa_joint_{i}' for i in range(1, 8)]
COUNTS = {'/throw': 22, '/sim/execute_trajectory': 32, '/sim/reset': 16, '/plan_throw': 20,
          '/plan_release': 12, '/plan_swing': 16, '/plan_grasp': 12}


@pytest.fixture(scope='module')
def stack(ros_module):
    r = ros_module
    r.start_system()
    # Ready = our own processes say so (a service name alone could be another stack's on a colliding domain).
    ready = {'sim': 'bottleflip_sim up', 'planner': 'planner ready', 'executive': 'executive ready'}
    end = time.monotonic() + 300
    while not all(line in p.log(400) for p in r.procs for name, line in ready.items() if p.name == name):
        r._check_alive('the nodes to be ready')
        assert time.monotonic() < end, f'stack not ready within 300 s:\n{r.logs()}'
        time.sleep(0.5)
    for s in ('/sim/reset', '/sim/execute_trajectory', '/plan_throw', '/plan_release', '/plan_swing',
              '/plan_grasp', '/throw'):
        r.wait_for_service(s, timeout=60)
    r.wait_for_topic('/perception/detection', timeout=60)
    return r


class Caller:
    """One client per service, reused (no discovery per call)."""

    def __init__(self, env):
        self.env = env
        self.clients = {}

    def __call__(self, srv_type, name, req, timeout):
        import rclpy
        cli = self.clients.get(name)
        if cli is None:
            cli = self.clients[name] = self.env.node.create_client(srv_type, name)
            assert cli.wait_for_service(timeout_sec=30), f'{name} not available'
        t0 = time.monotonic()
        fut = cli.call_async(req)
        ex = rclpy.executors.SingleThreadedExecutor(context=self.env._context)
        ex.add_node(self.env.node)
        try:
            while not fut.done() and time.monotonic() - t0 < timeout:
                ex.spin_once(timeout_sec=0.02)
        finally:
            ex.remove_node(self.env.node)
        if not fut.done():
            cli.remove_pending_request(fut)
            return None, time.monotonic() - t0
        return fut.result(), time.monotonic() - t0


# ---- valid requests and their malformed variants --------------------------------
def _set_quat(o, q):
    o.x, o.y, o.z, o.w = q


def _target(msg, x=2.0):
    msg.header.frame_id = 'world'
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = x, 0.0, 0.0
    msg.pose.orientation.w = 1.0


def _break_pose_stamped(rng, m, field):
    """Break one part of a PoseStamped `m` named `field`: (label, words one of which the answer must name)."""
    kind = rng.choice(['number', 'quaternion', 'frame', 'nanosec'])
    if kind == 'number':
        axis, v = rng.choice('xyz'), rng.choice(BAD_NUMBERS)
        setattr(m.pose.position, axis, v)
        return f'{field}.pose.position.{axis} = {v}', [f'{field}.pose.position', 'target too far', 'target height',
                                                       'target is behind']
    if kind == 'quaternion':
        q = rng.choice(BAD_QUATERNIONS)
        _set_quat(m.pose.orientation, q)
        return f'{field}.pose.orientation = {q}', [f'{field}.pose.orientation']
    if kind == 'frame':
        f = rng.choice(BAD_FRAMES)
        m.header.frame_id = f
        return f'{field}.header.frame_id = {f[:10]!r}', ['frame_id']
    ns = rng.choice(BAD_NANOSEC)
    m.header.stamp.nanosec = ns
    return f'{field}.header.stamp.nanosec = {ns}', ['nanosec']


def _break_start(rng, js, field='start'):
    kind = rng.choice(['names only', 'missing joint', 'nan', 'lengths'])
    js.name = list(ARM)
    js.position = [0.0] * 7
    if kind == 'names only':
        js.position = []
    elif kind == 'missing joint':
        js.name = ARM[:6]
        js.position = [0.0] * 6
    elif kind == 'nan':
        js.position[rng.randrange(7)] = rng.choice(BAD_NUMBERS[:3])
    else:
        js.position = [0.0] * 8
    return f'{field}: {kind}', [field]


THROW_KINDS = ['target', 'target', 'empty frame with pose', 'flips', 'randomize without reset',
               'too close', 'too far', 'behind']


def gen_throw(rng, kind=None):
    from bottleflip_interfaces.srv import Throw
    req = Throw.Request()
    _target(req.target)
    kind = kind or rng.choice(THROW_KINDS)
    if kind == 'target':
        label, words = _break_pose_stamped(rng, req.target, 'target')
        return label, req, words
    if kind == 'empty frame with pose':
        req.target.header.frame_id = ''
        return 'target.header.frame_id empty, x = 2', req, ['frame_id']
    if kind == 'flips':
        req.flips = rng.choice([0, -1, 4, 2 ** 31 - 1, -2 ** 31])
        return f'flips = {req.flips}', req, ['flips']
    if kind == 'randomize without reset':
        req.reset_scene, req.randomize_bottle = False, True
        return kind, req, ['randomize_bottle']
    req.target.pose.position.x = {'too close': 0.4, 'too far': 1e6, 'behind': -2.0}[kind]
    return f'target {kind}', req, ['target']


def _trajectory(q, n=5, duration=1.0):
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    m = JointTrajectory()
    m.joint_names = list(ARM)
    for i in range(n):
        p = JointTrajectoryPoint(positions=list(q), velocities=[0.0] * 7)
        t = duration * i / (n - 1)
        p.time_from_start.sec, p.time_from_start.nanosec = int(t), int(round((t - int(t)) * 1e9))
        m.points.append(p)
    return m


EXECUTE_KINDS = ['no names', 'unknown name', 'duplicate name', 'no points', 'too many points', 'one hour',
                 'velocity length', 'mixed velocities', 'acceleration length', 'effort', 'nanosec',
                 'nan position', 'time backwards', 'position limit', 'start far', 'velocity limit',
                 'stamp', 'frame', 'event command', 'event width nan', 'event force negative',
                 'event force huge', 'event width over max', 'too many events', 'event after end',
                 'event nanosec', 'release on close', 'two releases', 'throw without release']


def gen_execute(rng, q, kind=None):
    from bottleflip_interfaces.msg import GripperEvent
    from bottleflip_interfaces.srv import ExecuteTrajectory
    req = ExecuteTrajectory.Request()
    req.trajectory = _trajectory(q)
    pts = req.trajectory.points
    i = rng.randrange(1, len(pts))
    kind = kind or rng.choice(EXECUTE_KINDS)
    ev = GripperEvent()
    if kind == 'no names':
        req.trajectory.joint_names = []
        words = ['joint_names']
    elif kind == 'unknown name':
        req.trajectory.joint_names[rng.randrange(7)] = 'elbow'
        words = ['joint_names']
    elif kind == 'duplicate name':
        req.trajectory.joint_names[1] = req.trajectory.joint_names[0]
        words = ['joint_names']
    elif kind == 'no points':
        req.trajectory.points = []
        words = ['points']
    elif kind == 'too many points':
        req.trajectory = _trajectory(q, 10_001, 20.0)
        words = ['points']
    elif kind == 'one hour':
        pts[-1].time_from_start.sec = 3600
        words = ['trajectory: 3600.0 s long, limit 30.0 s']
    elif kind == 'velocity length':
        pts[i].velocities = [0.0] * rng.choice([3, 6, 8])
        words = ['velocities']
    elif kind == 'mixed velocities':
        pts[i].velocities = []
        words = ['velocities']
    elif kind == 'acceleration length':
        for p in pts:
            p.accelerations = [0.0] * 7
        pts[i].accelerations = [0.0] * 2
        words = ['accelerations']
    elif kind == 'effort':
        pts[i].effort = [1.0] * 7
        words = ['effort']
    elif kind == 'nanosec':
        pts[i].time_from_start.nanosec = rng.choice(BAD_NANOSEC)
        words = ['nanosec']
    elif kind == 'nan position':
        pts[i].positions[rng.randrange(7)] = rng.choice(BAD_NUMBERS[:3])
        words = ['position']
    elif kind == 'time backwards':
        pts[i].time_from_start = pts[i - 1].time_from_start
        words = ['time_from_start']
    elif kind == 'position limit':
        pts[i].positions[rng.randrange(7)] = rng.choice([1e308, 9.0, -50.0])
        words = ['position']
    elif kind == 'start far':
        for p in pts:
            p.positions[3] += 0.5
        words = ['position']
    elif kind == 'velocity limit':
        pts[i].velocities[rng.randrange(7)] = rng.choice([30.0, 1e308])
        words = ['velocity']
    elif kind == 'stamp':
        req.trajectory.header.stamp.sec = rng.choice([1, 1_000_000])
        words = ['stamp']
    elif kind == 'frame':
        req.trajectory.header.frame_id = rng.choice(BAD_FRAMES)
        words = ['frame_id']
    else:
        words = {'event command': ['command'], 'event width nan': ['width_m'], 'event force negative': ['force_n'],
                 'event force huge': ['force_n'], 'event width over max': ['width_m'],
                 'too many events': ['gripper_events'], 'event after end': ['time_from_start'],
                 'event nanosec': ['nanosec'], 'release on close': ['is_release'], 'two releases': ['is_release'],
                 'throw without release': ['is_release']}[kind]
        ev.command, ev.width_m, ev.force_n = GripperEvent.OPEN, 0.05, 40.0
        ev.time_from_start.nanosec = 500_000_000
        events = [ev]
        if kind == 'event command':
            ev.command = rng.choice([2, 7, 255])
        elif kind == 'event width nan':
            ev.width_m = math.nan
        elif kind == 'event force negative':
            ev.force_n = -1.0
        elif kind == 'event force huge':
            ev.force_n = 1e308
        elif kind == 'event width over max':
            ev.width_m = 5.0
        elif kind == 'too many events':
            events = [GripperEvent(command=GripperEvent.OPEN) for _ in range(rng.choice([17, 100, 1000]))]
        elif kind == 'event after end':
            ev.time_from_start.sec = rng.choice([2, 3600])
        elif kind == 'event nanosec':
            ev.time_from_start.nanosec = rng.choice(BAD_NANOSEC)
        elif kind == 'release on close':
            ev.command, ev.is_release = GripperEvent.CLOSE, True
        elif kind == 'two releases':
            ev.is_release = True
            events = [ev, GripperEvent(command=GripperEvent.OPEN, is_release=True)]
        elif kind == 'throw without release':
            req.is_throw = True
        req.gripper_events = events
    return kind, req, words


RESET_KINDS = ['bottle quaternion', 'bottle nan', 'randomize with pose', 'zero position turned',
               'bottle off platform', 'bottle tilted', 'target turned', 'target too close',
               'target height', 'target nan', 'target on start platform']


def gen_reset(rng, kind=None):
    from bottleflip_interfaces.srv import ResetScene
    req = ResetScene.Request()
    kind = kind or rng.choice(RESET_KINDS)
    b, t = req.bottle_pose, req.target_pose
    b.position.x, b.orientation.w = 0.55, 1.0
    field = 'bottle_pose' if kind.startswith(('bottle', 'randomize', 'zero')) else 'target_pose'
    if kind == 'bottle quaternion':
        _set_quat(b.orientation, rng.choice(BAD_QUATERNIONS))
    elif kind == 'bottle nan':
        setattr(b.position, rng.choice('xyz'), rng.choice(BAD_NUMBERS))
    elif kind == 'randomize with pose':
        req.randomize_bottle = True
    elif kind == 'zero position turned':
        b.position.x = 0.0
        _set_quat(b.orientation, (0.0, 0.0, 1.0, 0.0))
    elif kind == 'bottle off platform':
        b.position.x = rng.choice([5.0, -3.0, 1e308])
    elif kind == 'bottle tilted':
        _set_quat(b.orientation, (0.3826834, 0.0, 0.0, 0.9238795))
    else:
        t.position.x, t.orientation.w = 2.0, 1.0
        if kind == 'target turned':
            _set_quat(t.orientation, (0.0, 0.0, 0.7071068, 0.7071068))
        elif kind == 'target too close':
            t.position.x = 0.2
        elif kind == 'target height':
            t.position.z = rng.choice([1e308, 5.0, -1e308])
        elif kind == 'target nan':
            t.position.y = rng.choice(BAD_NUMBERS[:3])
        else:
            t.position.x = 0.55
    return kind, req, [field]


PLAN_THROW_KINDS = ['target', 'target', 'flips', 'start', 'grasp quaternion', 'grasp ignored', 'too close',
                    'too far', 'behind']


def gen_plan_throw(rng, kind=None):
    from bottleflip_interfaces.srv import PlanThrow
    req = PlanThrow.Request()
    _target(req.target)
    kind = kind or rng.choice(PLAN_THROW_KINDS)
    if kind == 'target':
        label, words = _break_pose_stamped(rng, req.target, 'target')
        return label, req, words
    if kind == 'flips':
        req.flips = rng.choice([0, -1, 4, 2 ** 31 - 1, -2 ** 31])
        return f'flips = {req.flips}', req, ['flips']
    if kind == 'start':
        label, words = _break_start(rng, req.start)
        return label, req, words
    if kind == 'grasp quaternion':
        req.use_bottle_in_gripper = True
        req.bottle_in_gripper.position.z = 0.18
        _set_quat(req.bottle_in_gripper.orientation, rng.choice(BAD_QUATERNIONS))
        return kind, req, ['bottle_in_gripper']
    if kind == 'grasp ignored':
        req.bottle_in_gripper.position.z = 0.18
        return kind, req, ['bottle_in_gripper']
    req.target.pose.position.x = {'too close': 0.4, 'too far': 1e308, 'behind': -2.0}[kind]
    return kind, req, ['target']


PLAN_RELEASE_KINDS = ['target', 'target', 'flips', 'too far']


def gen_plan_release(rng, kind=None):
    from bottleflip_interfaces.srv import PlanRelease
    req = PlanRelease.Request()
    _target(req.target)
    kind = kind or rng.choice(PLAN_RELEASE_KINDS)
    if kind == 'target':
        label, words = _break_pose_stamped(rng, req.target, 'target')
        return label, req, words
    if kind == 'flips':
        req.flips = rng.choice([0, -3, 4, 2 ** 31 - 1])
        return f'flips = {req.flips}', req, ['flips']
    req.target.pose.position.x = rng.choice([50.0, 1e308])
    return kind, req, ['target']


def _release(m):
    m.pose.header.frame_id = 'world'
    m.pose.pose.position.x, m.pose.pose.position.z = 0.5, 0.8
    m.pose.pose.orientation.w = 1.0
    m.velocity.angular.y, m.velocity.linear.x, m.velocity.linear.z = -7.0, 3.0, 2.0
    m.com_position.x, m.com_position.z = 0.5, 0.83
    m.flight_time, m.flips = 0.6, 1


PLAN_SWING_KINDS = ['pose', 'pose', 'velocity', 'com', 'flips', 'flight time', 'start', 'grasp ignored']


def gen_plan_swing(rng, kind=None):
    from bottleflip_interfaces.srv import PlanSwing
    req = PlanSwing.Request()
    _release(req.release)
    kind = kind or rng.choice(PLAN_SWING_KINDS)
    if kind == 'pose':
        label, words = _break_pose_stamped(rng, req.release.pose, 'release.pose')
        return label, req, words
    if kind == 'velocity':
        part = rng.choice(['angular', 'linear'])
        setattr(getattr(req.release.velocity, part), rng.choice('xyz'), rng.choice(BAD_NUMBERS[:3]))
        return f'release.velocity.{part}', req, [f'release.velocity.{part}']
    if kind == 'com':
        req.release.com_position.z = rng.choice(BAD_NUMBERS[:3])
        return kind, req, ['release.com_position']
    if kind == 'flips':
        req.release.flips = rng.choice([0, 4, -1, 2 ** 31 - 1])
        return f'release.flips = {req.release.flips}', req, ['release.flips']
    if kind == 'flight time':
        req.release.flight_time = rng.choice([0.0, -1.0, math.nan, math.inf])
        return f'release.flight_time = {req.release.flight_time}', req, ['release.flight_time']
    if kind == 'start':
        label, words = _break_start(rng, req.start)
        return label, req, words
    req.bottle_in_gripper.position.z = 0.18
    return kind, req, ['bottle_in_gripper']


PLAN_GRASP_KINDS = ['cap_pose', 'start']


def gen_plan_grasp(rng, kind=None):
    from bottleflip_interfaces.srv import PlanGrasp
    req = PlanGrasp.Request()
    req.cap_pose.header.frame_id = 'world'
    req.cap_pose.pose.position.x, req.cap_pose.pose.position.z = 0.55, 0.19
    req.cap_pose.pose.orientation.w = 1.0
    if (kind or rng.choice(PLAN_GRASP_KINDS * 2 + ['cap_pose'])) == 'cap_pose':
        label, words = _break_pose_stamped(rng, req.cap_pose, 'cap_pose')
        return label, req, words
    label, words = _break_start(rng, req.start)
    return label, req, words


def _message_is_human(msg: str) -> str | None:
    if not msg:
        return 'empty message'
    if len(msg) > MAX_MESSAGE_CHARS:
        return f'{len(msg)} characters'
    if re.search(r'\d{20,}', msg):
        return 'a number of 20+ digits'
    if 'array(' in msg or '\n' in msg or 'Traceback' in msg:
        return 'raw text (numpy repr, newline or traceback)'
    if 'internal error' in msg:
        return 'labelled internal error'
    return None


def test_fuzz_every_service(stack):
    """At least 100 malformed requests: each refused within ANSWER_BOUND_S, naming the field."""
    from bottleflip_core import msg_conversions as mc
    from bottleflip_interfaces.srv import (ExecuteTrajectory, PlanGrasp, PlanRelease, PlanSwing, PlanThrow,
                                           ResetScene, Throw)
    from sensor_msgs.msg import JointState
    js = stack.collect(JointState, '/joint_states', 1, timeout=60)[0]
    q = mc.joint_state_to_q(js)
    rng = random.Random(SEED)
    call = Caller(stack)
    types = {'/throw': (Throw, gen_throw, THROW_KINDS),
             '/sim/execute_trajectory': (ExecuteTrajectory, lambda r, k=None: gen_execute(r, q, k), EXECUTE_KINDS),
             '/sim/reset': (ResetScene, gen_reset, RESET_KINDS),
             '/plan_throw': (PlanThrow, gen_plan_throw, PLAN_THROW_KINDS),
             '/plan_release': (PlanRelease, gen_plan_release, PLAN_RELEASE_KINDS),
             '/plan_swing': (PlanSwing, gen_plan_swing, PLAN_SWING_KINDS),
             '/plan_grasp': (PlanGrasp, gen_plan_grasp, PLAN_GRASP_KINDS)}
    cases = []
    for name, n in COUNTS.items():     # every kind of breakage once, then random ones
        gen, kinds = types[name][1:]
        mine = [(name, *gen(rng, k)) for k in dict.fromkeys(kinds)]
        mine += [(name, *gen(rng)) for _ in range(n - len(mine))]
        cases += mine
    rng.shuffle(cases)
    assert len(cases) >= 100
    problems, slowest = [], 0.0
    for name, label, req, words in cases:
        resp, dt = call(types[name][0], name, req, ANSWER_BOUND_S)
        slowest = max(slowest, dt)
        where = f'{name} [{label}]'
        print(f'{dt * 1e3:6.0f} ms  {where}: {resp.message if resp is not None else "NO ANSWER"}')
        if resp is None:
            problems.append(f'{where}: no answer within {ANSWER_BOUND_S} s')
            continue
        if resp.success:
            problems.append(f'{where}: accepted ({resp.message})')
            continue
        if not any(w in resp.message for w in words):
            problems.append(f'{where}: message does not name {words}: {resp.message!r}')
        bad = _message_is_human(resp.message)
        if bad:
            problems.append(f'{where}: message not short and human ({bad}): {resp.message[:200]!r}')
        if name == '/throw' and resp.phase != 'request':
            problems.append(f'{where}: refused in phase {resp.phase!r}, not before anything moved')
    assert not problems, f'{len(problems)} of {len(cases)} malformed requests:\n' + '\n'.join(problems)
    assert slowest < ANSWER_BOUND_S
    for p in stack.procs:
        assert p.alive(), f'{p.name} died during the fuzzing:\n{p.log()}'


def test_normal_requests_still_served_after_the_fuzzing(stack):
    """Every service still answers a normal request; one whole /throw succeeds."""
    from bottleflip_core import msg_conversions as mc
    from bottleflip_interfaces.srv import (ExecuteTrajectory, PlanGrasp, PlanRelease, PlanSwing, PlanThrow,
                                           ResetScene, Throw)
    from sensor_msgs.msg import JointState
    call = Caller(stack)
    resp, _ = call(ResetScene, '/sim/reset', ResetScene.Request(), 30)
    assert resp is not None and resp.success, resp and resp.message
    stack.spin_for(0.5)
    q = mc.joint_state_to_q(stack.collect(JointState, '/joint_states', 1, timeout=30)[0])
    resp, _ = call(ExecuteTrajectory, '/sim/execute_trajectory',
                   ExecuteTrajectory.Request(trajectory=_trajectory(q, 5, 0.3)), 60)
    assert resp is not None and resp.success, resp and resp.message
    req = PlanGrasp.Request()
    req.cap_pose.header.frame_id = 'world'
    req.cap_pose.pose.position.x, req.cap_pose.pose.position.z = 0.55, 0.19
    req.cap_pose.pose.orientation.w = 1.0
    resp, _ = call(PlanGrasp, '/plan_grasp', req, 60)
    assert resp is not None and resp.success, resp and resp.message
    req = PlanRelease.Request()
    _target(req.target)
    rel, _ = call(PlanRelease, '/plan_release', req, 120)
    assert rel is not None and 'internal error' not in rel.message, rel and rel.message
    req = PlanThrow.Request()
    _target(req.target)
    resp, _ = call(PlanThrow, '/plan_throw', req, 120)
    assert resp is not None and resp.success, resp and resp.message
    req = PlanSwing.Request(release=resp.release)
    resp, _ = call(PlanSwing, '/plan_swing', req, 120)
    assert resp is not None and 'internal error' not in resp.message, resp and resp.message
    resp, _ = call(Throw, '/throw', Throw.Request(), 400)
    assert resp is not None, 'no answer to a normal /throw'
    # Served = thrown: every phase ran and the bottle landed (a throw stands ~90 % of the
    # time, docs/ARCHITECTURE.md; a fallen bottle is the physics' verdict, not a refusal).
    assert resp.success or (resp.phase == 'landing' and resp.outcome.failure_reason in
                            ('fell_over', 'missed_platform', 'wrong_flip_count', 'not_settled')), \
        f'{resp.phase}: {resp.message}'
    assert math.isfinite(resp.outcome.flip_angle) and resp.outcome.flight_time > 0.2
    for p in stack.procs:
        assert p.alive(), f'{p.name} died'
