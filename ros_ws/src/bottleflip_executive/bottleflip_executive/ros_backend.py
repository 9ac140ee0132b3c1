"""The throw state machine's ROS backend: each step through the other nodes.

Service clients for /sim/reset, /sim/execute_trajectory, /plan_grasp,
/plan_throw and /scene_camera/render (created by the executive node), and
the latest /joint_states, /perception/detection and scene-camera frame
(`RosInputs`, fed by the node's subscriptions). A learned `correction`
(bottleflip_core/throw_correction.py) goes with each /plan_throw;
`observe_landing` renders the scene camera and finds the landed bottle in
its depth image (bottleflip_perception.landed_bottle).
The logic of the steps is shared with the in-process backend
(throw_sequence, throw_steps); this module only turns it into requests and
answers. It imports no ROS package: requests are built from the clients'
service types, messages converted by bottleflip_core.msg_conversions.
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from bottleflip_core import msg_conversions as mc
from bottleflip_core.liveliness import LEASE_S
from bottleflip_core.scene_camera import scene_camera_model
from bottleflip_core.throw_correction import ThrowCorrection, aim_point
from bottleflip_core.robot_model import pinocchio_model
from bottleflip_core.scenario import ARM_JOINT_NAMES, FINGER_JOINT_NAMES
from bottleflip_perception.bottle_fit import BottleShape
from bottleflip_planner.payload_id import IdentificationError, TorqueModel
from bottleflip_perception.landed_bottle import LandedBottle, LandingScene, observe_landed_bottle

from bottleflip_executive.dependency_watch import DependencyWatch
from bottleflip_executive.impact_view import flip_error, frame_times, frames_at
from bottleflip_executive.throw_sequence import CapEstimate, PhaseFailed, ThrowRequest
from bottleflip_executive.throw_steps import cap_frame_W, hold_move, identify_held_bottle, observation_move


def call_and_wait(client, request, timeout_s: float, missing: str) -> tuple[bool, str]:
    """(ok, answer's `path` or message) of one call of a service that may be
    absent (`missing` is the text then); waits at most timeout_s for the answer."""
    if not client.wait_for_service(timeout_sec=2.0):
        return False, missing
    done = threading.Event()
    fut = client.call_async(request)
    fut.add_done_callback(lambda _f: done.set())
    if not done.wait(timeout_s):
        return False, f'{client.srv_name} did not answer within {timeout_s:g} s'
    r = fut.result()
    if not r.success:
        return False, r.message
    return True, getattr(r, 'path', r.message)


class Recorder:
    """The recorder node's recorder/start and recorder/stop (bottleflip_viz),
    through their clients: each call answers (ok, bag path or message)."""

    def __init__(self, start_client, stop_client):
        self.start_client, self.stop_client = start_client, stop_client

    def start(self, directory: str) -> tuple[bool, str]:
        return self._call(self.start_client, self.start_client.srv_type.Request(directory=directory))

    def stop(self) -> tuple[bool, str]:
        return self._call(self.stop_client, self.stop_client.srv_type.Request())

    @staticmethod
    def _call(cli, request) -> tuple[bool, str]:
        return call_and_wait(cli, request, 10.0, f'no recorder: {cli.srv_name} is not available (start one with '
                                                 'scripts/start_all.sh --record DIR or ros2 run bottleflip_viz '
                                                 'recorder_node)')


class RosInputs:
    """The latest /joint_states and /perception/detection, and waits on them
    (callbacks from the subscriptions, reads from the throw's thread)."""

    def __init__(self):
        self.joint_state = None
        self._js_event = threading.Event()
        self._js_cond = threading.Condition()
        self._js_history = None      # /joint_states kept while identifying the payload
        self._det_cond = threading.Condition()
        self.detection = None
        # Times /perception/detection came from a new publisher: its publication sequence
        # numbers started again (a restarted perception, which may publish before its alive
        # topic is up and before the old one's liveliness lapsed).
        self.detection_writers = 0
        self._det_seq = None
        # perception's liveliness losses (DependencyWatch.losses) when the latest detection
        # came: a loss after it and before a throw is a restart that throw may meet
        self.losses_fn = lambda: 0
        self.losses_at_detection = 0
        self.observe_since = None    # sim time (s) the arm came to rest at the observation pose
        self._scene_cond = threading.Condition()
        self.scene = {}              # the latest scene camera 'depth', 'info', 'pose' messages
        self.scene_frames = {}       # sim time (s) -> {'depth', 'info', 'pose'}: the last 8 frames

    def on_scene(self, kind: str, msg):
        """A scene camera message: kind 'depth', 'info' or 'pose'."""
        with self._scene_cond:
            self.scene[kind] = msg
            frame = self.scene_frames.setdefault(mc.stamp_to_sec(msg.header.stamp), {})
            frame[kind] = msg
            while len(self.scene_frames) > 8:
                self.scene_frames.pop(min(self.scene_frames))
            self._scene_cond.notify_all()

    def scene_frames_at(self, stamps_s, timeout_s: float) -> list:
        """[(k, depth, info, pose)]: the whole scene-camera frames stamped at the
        sim times stamps_s[k] (s, impact_view.frames_at), waiting at most
        timeout_s (wall) for all of them; the ks that have none are left out."""
        end = time.monotonic() + timeout_s
        with self._scene_cond:
            while True:
                whole = [(t, f) for t, f in self.scene_frames.items() if all(k in f for k in ('depth', 'info', 'pose'))]
                got = frames_at(whole, stamps_s)
                left = end - time.monotonic()
                if len(got) == len(stamps_s) or left <= 0:
                    return [(k, f['depth'], f['info'], f['pose']) for k, (_, f) in got]
                self._scene_cond.wait(min(left, 0.2))

    def wait_for_scene_frame(self, since_s: float, timeout_s: float):
        """(depth, info, pose) messages of one scene-camera frame (equal
        stamps) taken at sim time >= since_s, or None after timeout_s (wall)."""
        end = time.monotonic() + timeout_s
        with self._scene_cond:
            while True:
                got = [self.scene.get(k) for k in ('depth', 'info', 'pose')]
                if all(m is not None for m in got):
                    stamps = {mc.stamp_to_sec(m.header.stamp) for m in got}
                    if len(stamps) == 1 and stamps.pop() >= since_s - 1e-9:
                        return tuple(got)
                left = end - time.monotonic()
                if left <= 0:
                    return None
                self._scene_cond.wait(min(left, 0.2))

    def on_joint_state(self, msg):
        self.joint_state = msg
        if self._js_history is not None:
            with self._js_cond:
                self._js_history.append(msg)
                self._js_cond.notify_all()
        self._js_event.set()

    def joint_states_between(self, t0_s: float, t1_s: float, timeout_s: float) -> list:
        """The /joint_states messages stamped in [t0_s, t1_s] (sim time, s),
        waiting (wall clock, at most timeout_s) until one stamped after t1_s
        has come; recorded only while `record_joint_states` is on."""
        end = time.monotonic() + timeout_s
        with self._js_cond:
            while True:
                hist = list(self._js_history or [])
                if hist and mc.stamp_to_sec(hist[-1].header.stamp) > t1_s:
                    break
                left = end - time.monotonic()
                if left <= 0:
                    break
                self._js_cond.wait(min(left, 0.2))
        return [m for m in hist if t0_s - 1e-9 <= mc.stamp_to_sec(m.header.stamp) <= t1_s + 1e-9]

    def record_joint_states(self, on: bool) -> None:
        """Keep every /joint_states message from now (on) or stop and drop them."""
        with self._js_cond:
            self._js_history = [] if on else None

    def on_detection(self, msg, info=None):
        """A detection; info: rclpy's message info (its publication_sequence_number)."""
        seq = info.get('publication_sequence_number') if isinstance(info, dict) else None
        with self._det_cond:
            if seq is not None:
                if self._det_seq is not None and seq <= self._det_seq:
                    self.detection_writers += 1
                self._det_seq = seq
            self.losses_at_detection = self.losses_fn()
            self.detection = msg
            self._det_cond.notify_all()

    def on_detection_with_info(self, msg, info):
        """The subscription's callback (two arguments: rclpy passes the message info)."""
        self.on_detection(msg, info)

    def sim_now(self) -> float:
        """Sim time of the latest joint state, s (0 before the first)."""
        js = self.joint_state
        return 0.0 if js is None else mc.stamp_to_sec(js.header.stamp)

    def wait_for_fresh_joint_state(self, timeout_s: float = 5.0):
        self._js_event.clear()
        self._js_event.wait(timeout_s)

    def wait_for_detection(self, timeout_s: float, check: Callable[[], None] = lambda: None):
        """A detection whose image was taken after observe_since (the arm at
        rest), or None after timeout_s (wall clock); check() is called every
        0.2 s meanwhile (it raises to stop the wait)."""
        since = self.observe_since or 0.0
        end = time.monotonic() + timeout_s
        with self._det_cond:
            while True:
                d = self.detection
                if d is not None and mc.stamp_to_sec(d.header.stamp) > since:
                    self.observe_since = mc.stamp_to_sec(d.header.stamp)
                    return d
                left = end - time.monotonic()
                if left <= 0:
                    return None
                check()
                self._det_cond.wait(min(left, 0.2))


@dataclass
class RosGrasp:
    """/plan_grasp's answer and the grasp it plans: X_GB (bottle in the TCP frame, 4x4, m)."""
    resp: object
    X_GB: np.ndarray


class RosPlan:
    """/plan_throw's answer as the sequencer sees it."""

    def __init__(self, resp):
        self.resp = resp
        self.release = resp.release
        self.t_release = mc.duration_to_sec(resp.release_time)
        self.info = {'solve_time': resp.solve_time, 'release_solve_time': resp.release_solve_time,
                     'swing_solve_time': resp.swing_solve_time}


@dataclass
class RosExecution:
    resp: object
    outcome: object


class RosBackend:
    """Carries out the sequencer's steps through the other nodes' services.
    clients: {'reset', 'execute', 'plan_release', 'plan_grasp', 'plan_throw'} -> rclpy
    clients of ResetScene, ExecuteTrajectory, PlanRelease, PlanGrasp, PlanThrow;
    timeouts_s: {'reset', 'perceive', 'plan', 'grasp', 'swing'} -> wall s;
    current_phase: () -> the phase running (for failures outside a phase's own step);
    owner: the name the throw claims the simulator's scene with (its reset and
    trajectories carry it; '' = anonymous, bottleflip_sim/scene_owner.py);
    watch: the dependencies' liveliness (dependency_watch.py): while a step
    waits, the node it waits on dying fails the phase at once, naming the node,
    and so does the simulator dying (the scene is lost) in any phase."""

    # the node behind each client
    DEPENDS = {'reset': 'sim', 'execute': 'sim', 'plan_release': 'planner', 'plan_grasp': 'planner',
               'plan_throw': 'planner', 'scene_render': 'sim'}
    POLL_S = 0.1    # how often a waiting step looks at the dependencies, s

    def __init__(self, scenario, clients: dict, inputs: RosInputs, timeouts_s: dict,
                 current_phase: Callable[[], str] = lambda: 'observe', owner: str = '',
                 watch: DependencyWatch | None = None, on_target: Callable | None = None,
                 on_plan: Callable | None = None):
        self.sc = scenario
        self.cli = clients
        self.inputs = inputs
        self.timeout = timeouts_s
        self.current_phase = current_phase
        self.owner = owner
        self.watch = watch
        # what the viewers draw: on_target(p_W, m) after the reset, on_plan(trajectory msg, release msg)
        self.on_target, self.on_plan = on_target, on_plan
        # each dependency's loss count when this throw started: a node lost during the throw fails
        # the phase at once; one already down before is waited for (restarting), as a service is
        self._losses = {d: watch.losses(d) for d in ('sim', 'perception', 'planner')} if watch else {}
        self._deaths = {d: watch.deaths(d) for d in ('sim', 'perception', 'planner')} if watch else {}
        # new detection publishers this throw may meet: one if perception was lost after its
        # latest detection and before the throw (restarted meanwhile, its detections to come)
        self._detection_writers = inputs.detection_writers + (
            1 if watch is not None and watch.losses('perception') > inputs.losses_at_detection else 0)
        self._sim_deaths = None      # the simulator's deaths when this throw first used it (its scene)
        self.correction = ThrowCorrection()   # learned correction sent with /plan_throw
        self.last_aim = None                  # the aim point the last /plan_throw planned for (world, m)
        self.capture_impact = False           # ask the sim for scene-camera frames before the impact
        # (sim time of the swing's t = 0, impact frame times on its axis, planned impact on it), s
        self.impact_times = None
        self.last_plan = None
        self.shape = BottleShape.from_scenario(scenario)
        # identify: after the grasp, identify the held bottle from the joint torques
        # (payload_id; /joint_states effort) and plan with it; plan_water: also with its
        # water sliding at the fill its mass gives (issue 13)
        self.identify = False
        self.plan_water = False
        self.identify_fill = 'mass'        # with plan_water: 'water' also holds it cap-down (payload_id)
        self.payload_estimate = None
        self.fill_estimate = None          # sloshing_water.FillEstimate of the last identification
        self.fill_skipped = ''            # why the water holds were not made ('' = they were, or not asked)
        # calibrate_gripper: the grasp starts with the gripper calibration (gripper_calibration.py),
        # timed with /sim/execute_trajectory's start_time and read from the /joint_states finger
        # positions; the throw's release then uses the measured lead
        self.calibrate_gripper = False
        self.gripper_calibration = None
        self.measured_release_lead_s = None

    def _lost_in_throw(self, dep: str) -> bool:
        return self.watch.losses(dep) > self._losses.get(dep, 0)

    def _check(self, phase: str, dep: str, what: str = '') -> None:
        """Raise PhaseFailed naming the node if `dep` or the simulator died
        (or the simulator was restarted since this throw started)."""
        if self.watch is None:
            return
        for d in dict.fromkeys((dep, 'sim')):
            if d == 'sim' and self._sim_deaths is not None and self.watch.deaths('sim') > self._sim_deaths \
                    and self.watch.status('sim').alive:
                raise PhaseFailed(phase, f'sim node restarted during the throw (in {phase}): the scene it held '
                                         'is gone')
            msg = self.watch.died_message(d, phase, what)
            if msg:
                raise PhaseFailed(phase, msg)

    def _await(self, dep: str, timeout: float, phase: str, what: str) -> None:
        """Before a step: `dep` alive (a node already down when the throw
        started is waited for up to timeout: it may be restarting), not lost
        during this throw, and the simulator neither."""
        if self.watch is None:
            return
        if not self._lost_in_throw(dep) and not self.watch.wait_alive(dep, timeout):
            lost = time.monotonic() - self.watch.status(dep).since
            raise PhaseFailed(phase, f'{what}: {dep} node is not running (no liveliness on '
                                     f'{self.watch.topic(dep)} for {lost:.0f} s)')
        self._check(phase, dep, what)
        if dep == 'sim' and self._sim_deaths is None:
            self._sim_deaths = self.watch.deaths('sim')

    def _call(self, name, req, timeout, phase, what):
        client = self.cli[name]
        dep = self.DEPENDS.get(name, 'sim')
        self._await(dep, min(timeout, 30.0), phase, what)
        # Discovery of a service advertised late can take seconds on the SHM transport.
        if not client.wait_for_service(timeout_sec=min(timeout, 30.0)):
            raise PhaseFailed(phase, f'{what}: service {client.srv_name} not available')
        done = threading.Event()
        fut = client.call_async(req)
        fut.add_done_callback(lambda _f: done.set())
        end = time.monotonic() + timeout
        restarts = self.watch.restarts(dep) if self.watch is not None else 0
        while not done.wait(min(self.POLL_S, max(end - time.monotonic(), 0.0))):
            try:
                if self.watch is not None and self.watch.restarts(dep) > restarts:   # died, already back
                    raise PhaseFailed(phase, f'{dep} node died during {phase} and was restarted: the request '
                                             f'to {client.srv_name} was lost')
                self._check(phase, dep, f'no answer from {client.srv_name}')
                if time.monotonic() >= end:
                    raise PhaseFailed(phase, f'{what}: no answer from {client.srv_name} within {timeout:.0f} s')
            except PhaseFailed:
                client.remove_pending_request(fut)
                raise
        if fut.exception() is not None:
            raise PhaseFailed(phase, f'{what}: {fut.exception()!r}')
        return fut.result()

    def _request(self, name, **fields):
        return self.cli[name].srv_type.Request(**fields)

    def _execute(self, traj_msg, event_msgs, is_throw, phase, timeout):
        req = self._request('execute', trajectory=traj_msg, gripper_events=list(event_msgs), is_throw=bool(is_throw),
                            owner=self.owner)
        return self._call('execute', req, timeout, phase, 'trajectory execution')

    # -- steps -------------------------------------------------------------
    def check_target(self, p_W_target, flips) -> None:
        """/plan_release on the target before anything moves, with whole_throw (the planner also
        refuses a target outside the whole throw's measured envelope); its refusal ends the throw."""
        p = self.sc.p_W_target if p_W_target is None else p_W_target
        req = self._request('plan_release', target=mc.position_to_pose_stamped(p), flips=int(flips),
                            whole_throw=True)
        resp = self._call('plan_release', req, self.timeout['plan'], 'check_target', 'target check')
        if not resp.success:
            raise PhaseFailed('check_target', f'target refused before anything moved: {resp.message}')

    def reset(self, request: ThrowRequest) -> dict:
        req = self._request('reset', randomize_bottle=bool(request.randomize_bottle), seed=int(request.seed),
                            owner=self.owner)
        # Always explicit: an all-zero pose would leave the sim's target where the last throw put it.
        p = self.sc.p_W_target if request.p_W_target is None else request.p_W_target
        req.target_pose = mc.position_to_pose_stamped(p).pose
        resp = self._call('reset', req, self.timeout['reset'], 'reset', 'scene reset')
        if not resp.success:
            raise PhaseFailed('reset', f'scene reset refused: {resp.message}')
        self.inputs.wait_for_fresh_joint_state()
        if self.on_target is not None:
            self.on_target(p)
        return {'message': resp.message}

    def release_scene(self) -> bool:
        """Give the simulator's scene back at the throw's end, without waiting
        for the answer (a dead simulator must not delay the /throw answer; a
        lost release lapses with the sim's scene_lease_s). False when the
        simulator's reset service is not there."""
        client = self.cli['reset']
        if not self.owner or not client.service_is_ready():
            return False
        client.call_async(self._request('reset', owner=self.owner, release=True))
        return True

    def current_q(self) -> np.ndarray:
        js = self.inputs.joint_state
        if js is None:
            raise PhaseFailed(self.current_phase(), 'no /joint_states received from the simulator')
        try:
            q = mc.joint_state_to_q(js, '/joint_states')
        except mc.JointStateError as e:
            raise PhaseFailed(self.current_phase(), str(e)) from None
        if q is None:
            raise PhaseFailed(self.current_phase(), '/joint_states: empty message from the simulator')
        return q

    def move_to_observe(self) -> None:
        tr = observation_move(self.sc, self.current_q())
        if tr is not None:
            self._execute(mc.traj_to_msg(tr), [], False, 'observe', self.timeout['grasp'])
        self.inputs.observe_since = self.inputs.sim_now()

    def perceive(self) -> CapEstimate:
        self._await('perception', self.timeout['perceive'], 'perceive', 'perception')
        if self.watch is not None and self.watch.deaths('perception') > self._deaths['perception']:
            # died after the throw started and is back already: a node lost during the throw fails it
            raise PhaseFailed('perceive', 'perception node died during the throw and was restarted before '
                                          'perceive (its frames of this throw are lost)')
        restarts = self.watch.restarts('perception') if self.watch is not None else 0

        def check():
            if self.watch is not None and self.watch.restarts('perception') > restarts:
                raise PhaseFailed('perceive', 'perception node died during perceive and was restarted')
            self._check('perceive', 'perception', 'no /perception/detection')
        det = self.inputs.wait_for_detection(self.timeout['perceive'], check)
        if det is not None and self.inputs.detection_writers > self._detection_writers:
            raise PhaseFailed('perceive', 'perception node died during the throw and was restarted before '
                                          'perceive had a detection (its detections come from a new '
                                          'process: their sequence numbers started again)')
        if det is not None and self.watch is not None and self._lost_in_throw('perception'):
            # Its liveliness lapsed during this throw and the verdict (died, or a flap of the same
            # process) is still open: a detection now may come from a restarted process that
            # has not announced itself yet (its alive topic comes last in its start-up; CI: a
            # perception killed in reset was back 0.3 s later and its detection made the throw
            # 'succeed'). Wait for the verdict: back or dead, at most the grace and a lease.
            self.watch.wait_alive('perception', self.watch.grace_s + LEASE_S)
            check()
            if self.watch.deaths('perception') > self._deaths['perception']:
                raise PhaseFailed('perceive', 'perception node died during perceive and was restarted (the '
                                              'detection came from its new process before it was ready)')
        if det is None:
            return CapEstimate(False, f'no /perception/detection newer than the arm\'s stop within '
                                      f'{self.timeout["perceive"]:.0f} s (is the perception node running?)')
        if det.status != det.OK:
            return CapEstimate(False, f'perception: {det.message}')
        cov = np.array(det.cap.covariance, float).reshape(6, 6)[:3, :3]
        return CapEstimate(True, det.message, mc.np3(det.cap.pose.position), mc.np3(det.axis), cov)

    def plan_grasp(self, cap: CapEstimate, q_start, p_W_target=None) -> RosGrasp:
        req = self._request('plan_grasp', start=mc.q_to_joint_state(q_start))
        req.cap_pose.header.frame_id = 'world'
        req.cap_pose.pose = mc.X_to_pose(cap_frame_W(cap.p_W_cap, cap.axis_W))
        if p_W_target is not None:
            # the grasp for this throw (a tilted grasp leans towards the target)
            req.use_target = True
            req.target.x, req.target.y, req.target.z = (float(v) for v in p_W_target)
        resp = self._call('plan_grasp', req, self.timeout['plan'], 'plan_grasp', 'grasp planning')
        if not resp.success:
            raise PhaseFailed('plan_grasp', resp.message)
        try:
            X_GB = mc.pose_to_X(resp.bottle_in_gripper, 'bottle_in_gripper')
        except mc.PoseError as e:
            raise PhaseFailed('plan_grasp', f'/plan_grasp answer: {e}') from None
        return RosGrasp(resp, X_GB)

    def execute_grasp(self, grasp: RosGrasp) -> None:
        if self.calibrate_gripper:
            r = self._grasp_with_calibration(grasp)
        else:
            r = self._execute(grasp.resp.trajectory, grasp.resp.gripper_events, False, 'grasp',
                              self.timeout['grasp'])
        if not r.success:
            raise PhaseFailed('grasp', f'grasp execution failed: {r.message}')
        self.payload_estimate = self.fill_estimate = None
        if self.identify:
            self.identify_payload(grasp.X_GB)

    def _grasp_with_calibration(self, grasp: RosGrasp):
        """The grasp with the gripper calibration in front, as
        InProcessBackend._grasp_with_calibration: the two calibration commands
        timed from the execution's start_time (sim), the fingers read from the
        /joint_states positions (pad to pad = the two finger joints), with a
        stroke long enough for the joint-state rate (gripper_calibration.stroke_for_rate)."""
        from bottleflip_executive import gripper_calibration as gc
        g = self.sc.gripper
        events = mc.msgs_to_gripper_events(grasp.resp.gripper_events)
        stroke = gc.stroke_for_rate(self.sc.sim.joint_state_rate_hz, g.speed_m_s)
        try:
            events2, cal, t_end = gc.calibration_events(events, self._finger_width(self.inputs.joint_state),
                                                        g.speed_m_s, stroke)
        except ValueError as e:
            self.gripper_calibration = gc.not_measured(str(e), g.release_latency_s, g.speed_m_s)
            return self._execute(grasp.resp.trajectory, grasp.resp.gripper_events, False, 'grasp',
                                 self.timeout['grasp'])
        self.inputs.record_joint_states(True)
        try:
            r = self._execute(grasp.resp.trajectory, mc.gripper_events_to_msgs(events2), False, 'grasp',
                              self.timeout['grasp'])
            msgs = []
            if r.success and math.isfinite(r.start_time):
                msgs = self.inputs.joint_states_between(r.start_time - 0.05, r.start_time + t_end, 2.0)
        finally:
            self.inputs.record_joint_states(False)
        if not r.success:
            return r
        ts = [mc.stamp_to_sec(m.header.stamp) - r.start_time for m in msgs]
        widths = [self._finger_width(m) for m in msgs]
        self.gripper_calibration = gc.calibration_from_samples(ts, widths, events2, cal, t_end,
                                                               g.release_latency_s, g.speed_m_s)
        if self.gripper_calibration.ok:
            self.measured_release_lead_s = self.gripper_calibration.release_lead_s
        return r

    @staticmethod
    def _finger_width(js) -> float:
        """Pad-to-pad opening (m) of a /joint_states message: the two finger joints' sum."""
        if js is None:
            raise PhaseFailed('grasp', 'gripper calibration: no /joint_states received from the simulator')
        names = list(js.name)
        try:
            return float(sum(js.position[names.index(j)] for j in FINGER_JOINT_NAMES))
        except (ValueError, IndexError):
            raise PhaseFailed('grasp', f'gripper calibration: /joint_states lacks the finger joints '
                                       f'{list(FINGER_JOINT_NAMES)}') from None

    def identify_payload(self, X_GB):
        """Hold the bottle still in the wrist orientations of
        payload_id.hold_plan (joint 6 at 0, +-0.45 rad from the pose after the
        lift; with identify_fill 'water' also cap-down) through
        /sim/execute_trajectory, average the /joint_states efforts (the
        simulated torque sensors) over each hold's sample time after its
        settle time of sim time, come back, and identify the mass and COM
        height (and the fill from the water's shift) as
        InProcessBackend.identify_payload does (throw_steps.identify_held_bottle).
        PhaseFailed('grasp') when a move fails, the samples do not come or the
        estimate is degenerate."""
        model = pinocchio_model(self.sc, fingers_m=None)
        lo, hi = np.asarray(model.lowerPositionLimit)[:7], np.asarray(model.upperPositionLimit)[:7]
        self.fill_estimate = None

        def move(q_goal):
            r = self._execute(mc.traj_to_msg(hold_move(self.sc, self.current_q(), q_goal)), [], False, 'grasp',
                              self.timeout['grasp'])
            if not r.success:
                raise PhaseFailed('grasp', f'payload identification: hold move failed: {r.message}')

        def sample(settle_s, sample_s):
            t0 = self.inputs.sim_now() + settle_s
            msgs = self.inputs.joint_states_between(t0, t0 + sample_s, self.timeout['grasp'])
            return _held_sample(msgs) if sample_s > 0 else None

        self.inputs.record_joint_states(True)
        try:
            ident = identify_held_bottle(self.sc, self.current_q(), lo, hi, self.identify_fill, move, sample,
                                         TorqueModel(model), X_GB)
        except IdentificationError as e:
            raise PhaseFailed('grasp', f'payload identification: {e}') from None
        finally:
            self.inputs.record_joint_states(False)
        self.payload_estimate = ident.estimate
        self.fill_estimate = ident.fill
        self.fill_skipped = ident.fill_skipped
        return ident.estimate

    def plan_throw(self, p_W_target, flips, q_start, X_GB) -> RosPlan:
        p = self.sc.p_W_target if p_W_target is None else p_W_target
        req = self._request('plan_throw', target=mc.position_to_pose_stamped(p), flips=int(flips),
                            start=mc.q_to_joint_state(q_start))
        if X_GB is not None:
            req.bottle_in_gripper, req.use_bottle_in_gripper = mc.X_to_pose(X_GB), True
        req.correction = mc.throw_correction_to_msg(self.correction)
        est = self.payload_estimate
        if est is not None:
            req.use_bottle_estimate, req.bottle_mass_kg, req.bottle_com_z_m = True, est.mass_kg, est.com_z_B_m
            req.plan_water = bool(self.plan_water)
            if self.plan_water and self.fill_estimate is not None:
                req.bottle_fill_fraction = float(self.fill_estimate.fill)
        self.last_aim = aim_point(p, self.correction)
        resp = self._call('plan_throw', req, self.timeout['plan'], 'plan_throw', 'throw planning')
        if not resp.success:
            raise PhaseFailed('plan_throw', resp.message)
        if self.on_plan is not None:
            self.on_plan(resp.trajectory, resp.release)
        self.last_plan = RosPlan(resp)
        return self.last_plan

    def execute_throw(self, plan: RosPlan, gripper_events: list) -> RosExecution:
        cam_times = []
        self.impact_times = None
        if self.capture_impact:   # scene-camera frames just before the planned impact (impact_view)
            cam_times = frame_times(plan.t_release, plan.release.flight_time)
        req = self._request('execute', trajectory=plan.resp.trajectory,
                            gripper_events=list(mc.gripper_events_to_msgs(gripper_events)), is_throw=True,
                            owner=self.owner, scene_camera_times=cam_times)
        r = self._call('execute', req, self.timeout['swing'], 'swing', 'trajectory execution')
        if cam_times and math.isfinite(r.start_time):
            # the sim stamps frame k at its sim time start_time + cam_times[k] (to one physics step)
            self.impact_times = (float(r.start_time), cam_times,
                                 plan.t_release + float(plan.release.flight_time))
        if not r.success and not r.outcome.failure_reason:
            raise PhaseFailed('swing', f'swing execution failed: {r.message}')
        return RosExecution(r, r.outcome)

    def observe_landing(self, p_W_target=None) -> LandedBottle:
        """After a throw: ask the simulator for a scene-camera frame
        (/scene_camera/render), take the depth image, camera info and camera
        pose of that frame and find the landed bottle in the image. Raises
        PhaseFailed('observe_landing') when no frame comes."""
        p = self.sc.p_W_target if p_W_target is None else np.asarray(p_W_target, float)
        since = self.inputs.sim_now()
        r = self._call('scene_render', self._request('scene_render'), self.timeout['reset'], 'observe_landing',
                       'scene camera render')
        if not r.success:
            raise PhaseFailed('observe_landing', f'scene camera: {r.message}')
        frame = self.inputs.wait_for_scene_frame(since, self.timeout['perceive'])
        if frame is None:
            raise PhaseFailed('observe_landing', f'no scene camera frame within {self.timeout["perceive"]:.0f} s')
        depth_msg, info, pose = frame
        try:
            model = mc.camera_info_to_model(info, like=scene_camera_model(self.sc))
            X_WS = mc.pose_stamped_to_X(pose, '/scene_camera/pose')
            depth = mc.image_to_depth(depth_msg)
        except ValueError as e:
            raise PhaseFailed('observe_landing', f'scene camera frame: {e}') from None
        return observe_landed_bottle(depth, model, X_WS, LandingScene.from_scenario(self.sc, p), self.shape)

    def observe_impact(self, p_W_target=None):
        """The flip error in the scene-camera frames the sim took just before
        the planned impact (impact_view.flip_error), or None (not asked for,
        no frame came, or none showed the bottle)."""
        if self.impact_times is None or self.last_plan is None:
            return None
        start, cam_times, t_impact = self.impact_times
        frames = self.inputs.scene_frames_at([start + t for t in cam_times], 2.0)
        if not frames:
            return None
        p = self.sc.p_W_target if p_W_target is None else np.asarray(p_W_target, float)
        try:
            model = mc.camera_info_to_model(frames[0][2], like=scene_camera_model(self.sc))
            X_WS = mc.pose_stamped_to_X(frames[0][3], '/scene_camera/pose')
            # frame k was rendered at cam_times[k] on the trajectory's axis (to one physics step):
            # the time left to the planned impact is known exactly, whatever the clocks' offsets
            depths = [(cam_times[k], mc.image_to_depth(dm)) for k, dm, _, _ in frames]
            rel = mc.msg_to_release(self.last_plan.release)
        except ValueError:
            return None
        return flip_error(depths, model, X_WS, LandingScene.from_scenario(self.sc, p), self.shape,
                          rel.v_WBcm, rel.w_WB, rel.impact_angle, t_impact, rel.impact_spin())


def _held_sample(msgs) -> tuple:
    """(arm q (7, rad), finger q (2, m), arm joint torques (7, N m)) averaged
    over /joint_states messages of the arm held still; PhaseFailed('grasp')
    when there are none or they carry no efforts."""
    if not msgs:
        raise PhaseFailed('grasp', 'payload identification: no /joint_states while the arm held still')
    qs, qfs, taus = [], [], []
    for m in msgs:
        try:
            names, q, _, eff = mc.msg_to_joint_state(m, '/joint_states')
        except mc.JointStateError as e:
            raise PhaseFailed('grasp', f'payload identification: {e}') from None
        if eff is None or not all(j in names for j in ARM_JOINT_NAMES + FINGER_JOINT_NAMES):
            raise PhaseFailed('grasp', 'payload identification: /joint_states without the arm and finger '
                                       'joints\' efforts (torque sensors)')
        idx = [names.index(j) for j in ARM_JOINT_NAMES]
        qs.append(np.asarray(q)[idx])
        taus.append(np.asarray(eff)[idx])
        qfs.append(np.asarray(q)[[names.index(j) for j in FINGER_JOINT_NAMES]])
    return np.mean(qs, axis=0), np.mean(qfs, axis=0), np.mean(taus, axis=0)
