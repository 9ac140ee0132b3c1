"""The simulated bottleflip world in PyBullet: robot, gripper, bottle, platforms.

`World` is the scene (scene.py) set in motion: it steps physics at
scenario.sim.physics_rate_hz (2 kHz), drives the arm with the computed-torque
controller (controller.py, at sim.control_rate_hz, 1 kHz) and the fingers with the force-limited gripper
(gripper.py), executes whole joint trajectories with timed gripper events
(execution.py), judges throws (outcome.py) and renders the wrist camera
(camera.py). No ROS import: the sim node and in-process campaigns both use it.

Frames: W = world (robot base, z up); B = bottle frame (base-disc centre, z_B
to the cap); G = gripper_tcp; C = camera_optical. Poses are 4x4 numpy
matrices, SI units throughout (m, rad, s, N, N m).

Honest physics: the bottle is held by finger contact and friction only; joint
states and bottle states are written only by reset() and spawn_free_bottle(),
never during execute().
"""
from __future__ import annotations

import math
import time

import numpy as np
import pybullet as p

from bottleflip_core.camera_model import CameraModel
from bottleflip_core.robot_model import CAMERA_FRAME
from bottleflip_core.scenario import Scenario
from bottleflip_core.scene_camera import scene_camera_model, scene_camera_pose
from bottleflip_core.trajectory import JointTrajectoryData, TrajectoryError
from bottleflip_sim import bodies
from bottleflip_sim.camera import render
from bottleflip_sim.execution import (ExecutionResult, StopRequest, TrajectoryRun, check_gripper_events,
                                      check_trajectory, sample_dense)
from bottleflip_sim.outcome import ThrowMonitor, ThrowOutcomeData
from bottleflip_sim.placement import WorldError
from bottleflip_sim.scene import Scene

__all__ = ['World', 'WorldError', 'ExecutionResult', 'sample_dense']

# Joint friction is Coulomb, smoothed as f tanh(qd / JOINT_FRICTION_V) (rad/s).
JOINT_FRICTION_V = 0.01



# How long the bottle-finger pairs stay dropped once the fingers start to open
# (World._pad_contacts_on_open), s: the pads open 0.21 mm in that time.
PAD_RESET_S = 0.001

class World(Scene):
    """PyBullet world of one scenario. Headless by default (p.DIRECT).

    rate: real-time factor (1 = real time, k = k x real time, 0 = as fast as
    possible); default scenario.sim.rate. step_hooks: callables f(world) run
    after every physics step (publishers, recorders)."""

    def __init__(self, scenario: Scenario | None = None, gui: bool = False,
                 rate: float | None = None, seed: int = 0, model_scenario: Scenario | None = None):
        super().__init__(scenario, gui)
        # What the arm's own controller is told about its load (the user's
        # bottle data, as on a real robot): the nominal model when the world
        # itself differs from it (world_randomizer), else the world's bottle.
        self.model_sc = model_scenario if model_scenario is not None else self.sc
        self._pad_filter_step = 0         # _pad_contacts_on_open: physics steps left
        # The arm controller runs at sim.control_rate_hz (the KUKA's 1 kHz), the
        # physics at sim.physics_rate_hz, a whole multiple: the torque is held
        # between control ticks.
        self.control_every = self.sc.sim.physics_steps_per_control()
        self._ctrl_k, self._ctrl_out = 0, None
        self._pad_anchors = bool(self.sc.gripper.pad_friction_anchor)
        sim = self.sc.sim
        self.joint_friction = np.asarray(sim.joint_friction_nm, float)
        self.actuation_delay_steps = int(round(float(sim.actuation_delay_s) / self.dt))
        self._tau_queue = []
        self.gripper.open_delay_steps = int(round(float(sim.gripper_open_delay_s) / self.dt))
        self.rate = float(self.sc.sim.rate if rate is None else rate)
        self.step_hooks = []
        # Set from any thread to end the running execute at its next step (execution.StopRequest).
        self.stop_request = StopRequest()
        self._wall0 = None
        self._sim0 = 0.0
        self._camera_model = None
        self._scene_camera_model = None
        self.reset(seed=seed)

    def reset(self, bottle_pose=None, randomize: bool = False, target_xyz=None,
              seed: int | None = None) -> dict:
        """Scene.reset (robot home, gripper open, bottle on the start
        platform, target moved; WorldError on bad input), and forget the last
        throw's outcome."""
        self._pad_filter_step = 0         # a new bottle body: no filtered pair left
        info = super().reset(bottle_pose=bottle_pose, randomize=randomize, target_xyz=target_xyz, seed=seed)
        self._last_outcome = None
        # The scene camera's noise has its own generator, so rendering it
        # leaves the wrist camera's noise sequence (the scene's rng) as it was.
        self._scene_camera_rng = np.random.default_rng([int(info['seed']), 14])
        self._tau_queue = []
        self._ctrl_k, self._ctrl_out = 0, None
        self.tau_applied = np.zeros(7)
        # Torque sensor noise: its own generator (the scene's rng keeps the camera noise's sequence).
        self._torque_rng = np.random.default_rng([info['seed'], 1])
        return info

    # ---- stepping --------------------------------------------------------------------
    def set_rate(self, rate: float) -> None:
        """Real-time factor: 1 real time, k k-times, 0 as fast as possible."""
        if not (math.isfinite(rate) and rate >= 0):
            raise WorldError(f'rate: must be a finite number >= 0, got {rate}')
        self.rate = float(rate)
        self._wall0 = None

    def _pace(self) -> None:
        if self.rate <= 0:
            self._wall0 = None
            return
        now = time.monotonic()
        if self._wall0 is None:
            self._wall0, self._sim0 = now, self.t
            return
        ahead = (self.t - self._sim0) / self.rate - (now - self._wall0)
        if ahead > 0.002:
            time.sleep(ahead)
        elif ahead < -0.1:  # fell behind (e.g. rendering): do not try to catch up
            self._wall0, self._sim0 = now, self.t

    def control_step(self, q_ref, qd_ref, qdd_ref):
        """One physics step with the arm controlled towards the reference
        (q_ref rad, qd_ref rad/s, qdd_ref rad/s^2); runs the step hooks and
        paces to the rate. Returns (q measured before the step, ControlOutput)."""
        st = p.getJointStates(self.robot, self.arm_finger_idx, physicsClientId=self.client)
        q = np.array([s[0] for s in st[:7]])
        qd = np.array([s[1] for s in st[:7]])
        qf = np.array([st[7][0], st[8][0]])
        qdf = np.array([st[7][1], st[8][1]])
        if self._ctrl_out is None or self._ctrl_k % self.control_every == 0:
            self._ctrl_out = self.controller.compute(q, qd, q_ref, qd_ref, qdd_ref, qf, qdf)
        self._ctrl_k += 1
        out = self._ctrl_out         # held between control ticks (sim.control_rate_hz)
        self.tau_applied = self._actuated(out.tau, qd)
        self.controller.apply(self.tau_applied)
        if self.water_damping is not None:
            bodies.apply_water_damping(self.client, self.bottle, self.water_damping)
        self.gripper.tick()
        self._drop_pad_contacts_if_opening()
        p.stepSimulation(physicsClientId=self.client)
        self.t += self.dt
        for hook in list(self.step_hooks):
            hook(self)
        self._pace()
        return q, out

    def _actuated(self, tau: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The torque that reaches the joints this step: the commanded one
        `actuation_delay_steps` steps late (the first steps after a reset get
        the oldest command), minus the joints' Coulomb friction
        (scenario.sim.joint_friction_nm, smoothed over +-JOINT_FRICTION_V
        rad/s). Both zero in the default scenario: tau unchanged."""
        if self.actuation_delay_steps > 0:
            self._tau_queue.append(np.asarray(tau, float).copy())
            tau = self._tau_queue[0]
            if len(self._tau_queue) > self.actuation_delay_steps:
                tau = self._tau_queue.pop(0)
        if np.any(self.joint_friction):
            tau = tau - self.joint_friction * np.tanh(qd / JOINT_FRICTION_V)
        return tau

    def measured_joint_torques(self) -> np.ndarray:
        """The arm's joint torque sensors now (N m, ARM_JOINT_NAMES order):
        the torque each joint applied in the last step (after actuation delay
        and joint friction) plus Gaussian noise of scenario.sim.torque_sensor_noise_nm."""
        sigma = float(self.sc.sim.torque_sensor_noise_nm)
        return self.tau_applied + (self._torque_rng.normal(0.0, sigma, 7) if sigma > 0 else 0.0)

    def joint_state(self):
        """(names, q, qd, effort) of the 7 arm + 2 finger joints (rad | m, rad/s
        | m/s, N m | N); the arm's effort is its torque sensors'
        (measured_joint_torques)."""
        names, q, qd, effort = super().joint_state()
        effort = effort.copy()
        effort[:7] = self.measured_joint_torques()
        return names, q, qd, effort

    def step(self, n: int = 1) -> None:
        """Advance n physics steps holding the arm at its last commanded position."""
        z = np.zeros(7)
        for _ in range(int(n)):
            self.control_step(self.q_hold, z, z)
            self.update_grip()

    def nominal_payload(self) -> tuple[float, np.ndarray, np.ndarray]:
        """Bottle as a payload at the nominal cap grasp (TCP at z_B = cap top
        - 10 mm, z_B = -z_G): (mass kg, COM in G m, inertia about the COM in G
        axes kg m^2), for the controller's load data (of the model scenario:
        what the robot's user told it, not the world's truth)."""
        b = self.model_sc.bottle
        z_tcp_B = float(b.cap_z_m) + float(b.cap_length_m) / 2.0 - 0.01
        p_G_com = np.array([0.0, 0.0, z_tcp_B - float(b.com_z_m)])
        R_GB = np.diag([1.0, -1.0, -1.0])
        I_G = R_GB @ np.diag(b.inertia_com_kg_m2) @ R_GB.T
        return float(b.mass_kg), p_G_com, I_G

    def update_grip(self) -> None:
        """After a step: note a grip that has closed on the bottle (grasp pose
        for the slip, payload for the controller) or that has opened."""
        if self.gripper.command.mode == 'close' and self.X_GB_grasp is None and self.gripper.is_holding():
            if 'finger' in self.bottle_contacts():
                self.X_GB_grasp = self.X_GB()
                self.holding = True
                self.controller.set_payload(*self.nominal_payload())
        if self.gripper.command.mode == 'open' and (self.X_GB_grasp is not None or self.controller.payload_kg):
            self.X_GB_grasp = None
            self.holding = False
            self.controller.clear_payload()
        self._pad_contacts_on_open()

    def _pad_contacts_on_open(self) -> None:
        """The pads' contact cache when the fingers start to open.

        PyBullet keeps a friction-anchored contact point (gripper.pad_friction_anchor)
        for as long as its friction stays inside the Coulomb cone, and never
        refreshes its normal, which is stored in the world frame: in a swing the
        gripper turns while the point sticks, so when the pads open, points
        with a normal tilted up to 60 deg from the pad normal (measured in
        throw 1 of `evaluate.py --seed 601 --distance 1.5 3.0 --azimuth -90 90
        --height -0.3 0`) remain at zero force, and the bottle leaving the
        fingers along z_G moves *into* such a normal: the solver pushes back
        (44 N), the cap sticks to a pad and is carried for 70-500 ms (late
        separation, docs/ARCHITECTURE.md). Real pads that open have no contact
        left: so the bottle-finger pairs are dropped for PAD_RESET_S from the
        first physics step in which the fingers move
        (_drop_pad_contacts_if_opening, before that step; this empties Bullet's
        cached points; the pads are then 0.2 mm off the cap), and the fingers
        make new, unanchored contacts until the next close command."""
        if self._pad_filter_step:
            self._pad_filter_step -= 1
            if self._pad_filter_step:
                return
            self._pad_pairs_collide(True)
        if self.gripper.command.mode == 'close' and not self._pad_anchors:
            self._set_pad_anchors(bool(self.sc.gripper.pad_friction_anchor))

    def _drop_pad_contacts_if_opening(self) -> None:
        """Before the physics step in which an open command first reaches the fingers
        (control_step, the only place the world steps): drop the bottle-finger pairs for PAD_RESET_S and turn the pad anchors off
        (_pad_contacts_on_open). Until session 17 they were dropped only after
        that step, which then ran with the stale anchored points while the fingers
        moved: in 29 of 200 throws over the whole envelope (seed 65; azimuths
        38-89 deg) their friction carried the cap along with the right finger at its
        0.21 m/s and turned it 1.0-1.2 rad/s in that 0.5 ms, and it struck the
        opening finger (hit_robot)."""
        if not self.gripper.open_started:
            return
        self.gripper.open_started = False
        if self.sc.gripper.pad_contact_reset:
            if self.bottle is not None:
                self._pad_pairs_collide(False)
                self._pad_filter_step = max(1, int(round(PAD_RESET_S / self.dt)))
            self._set_pad_anchors(False)

    def _refresh_pad_contacts(self) -> None:
        """The pads' contact cache before a motion of the closed gripper.

        The stale anchored normals of _pad_contacts_on_open also build up while
        the arm holds the bottle still in several wrist orientations (the
        payload identification's holds, bottleflip_planner/payload_id.py): after
        the cap-down holds of identify_fill 'water' the anchored points' normals
        were 27-48 deg off the pads' normal (one carrying 67 N), after the
        mass-only tilts 16 deg, and the swing that followed kicked the bottle
        at release (pitch rate off by 1.0-1.7 rad/s in 15 of 71 water throws
        of seed 60, bench/pad_contact_refresh.py). A real pad has no contact
        cache: so before each commanded motion of a holding gripper the
        bottle-finger pairs are dropped for one physics step (the arm at rest
        holding its position; the bottle falls 5 um) and the closed fingers
        make fresh contacts whose normals are the pads' own."""
        if self.bottle is None or self._pad_filter_step:
            return
        self._pad_pairs_collide(False)
        self.step(1)
        self._pad_pairs_collide(True)

    def _pad_pairs_collide(self, on: bool) -> None:
        """Let the bottle-finger pairs collide (on) or not (off: Bullet drops their cached points)."""
        for link in sorted(self.finger_link_ids):
            p.setCollisionFilterPair(self.bottle, self.robot, -1, link, int(on), physicsClientId=self.client)

    def _set_pad_anchors(self, on: bool) -> None:
        self._pad_anchors = on
        for link in self.finger_link_ids:
            p.changeDynamics(self.robot, link, frictionAnchor=int(on), physicsClientId=self.client)

    # ---- execution ---------------------------------------------------------------------------
    def validate_trajectory(self, traj: JointTrajectoryData) -> JointTrajectoryData:
        """Check a trajectory against the URDF position limits, the profile's
        velocity limits (knots and the 1 kHz interpolation), the arm joint
        names and the current arm position (execution.check_trajectory).
        Returns it in ARM_JOINT_NAMES order; raises TrajectoryError."""
        return check_trajectory(traj, self.arm_state()[0], self.q_lower, self.q_upper, self.sc.velocity_limits,
                                self.dt)

    def execute(self, traj: JointTrajectoryData, gripper_events=(), is_throw: bool = False,
                flips: int = 1) -> ExecutionResult:
        """Run a joint trajectory with timed gripper events in the 1 kHz loop.

        traj: arm joints (any order of ARM_JOINT_NAMES), t s from start,
        q rad, qd rad/s, qdd rad/s^2. gripper_events: GripperEvents
        (bottleflip_core.trajectory) on the same time axis. Invalid input
        returns success=False with the reason and leaves the world unchanged.
        For is_throw, after the motion the world keeps stepping (arm holding
        the final point) until the bottle settles or the scenario's timeouts
        pass, then judges the throw (flips: full turns wanted)."""
        try:
            tr = self.validate_trajectory(traj)
            g = self.sc.gripper
            events = check_gripper_events(gripper_events, g.max_width_m, g.max_force_n, tr.duration)
            if is_throw and not any(e.is_release for e in events):
                raise TrajectoryError('gripper events: a throw needs one is_release open event')
        except TrajectoryError as exc:
            return ExecutionResult(success=False, message=str(exc))
        if self.holding and self.sc.gripper.pad_contact_reset:
            self._refresh_pad_contacts()
        t_start = self.t
        monitor = ThrowMonitor(self.sc, self.target_center, self.target_size, flips) if is_throw else None
        res = TrajectoryRun(self, tr, events, monitor).run()
        if res.outcome is not None:
            self._last_outcome = res.outcome
        res.duration, res.start_time = self.t - t_start, t_start
        return res

    def run_until_settled(self, max_time_s: float | None = None, flips: int = 1) -> ThrowOutcomeData:
        """Step (arm holding) from now, treating now as the release, until the
        bottle settles or the scenario's timeouts (or max_time_s) pass;
        returns the throw outcome."""
        monitor = ThrowMonitor(self.sc, self.target_center, self.target_size, flips)
        monitor.release(self.bottle_state())
        t0 = self.t
        while not monitor.done:
            self.step()
            monitor.update(self.bottle_state(), self.dt, self.bottle_contacts())
            if not monitor.released or (max_time_s is not None and self.t - t0 > max_time_s):
                break
        self._last_outcome = monitor.outcome()
        return self._last_outcome

    @property
    def last_outcome(self) -> ThrowOutcomeData | None:
        """Outcome of the last throw (execute with is_throw or run_until_settled)."""
        return self._last_outcome

    # ---- camera -------------------------------------------------------------------
    @property
    def camera_model(self) -> CameraModel:
        """CameraModel of the wrist camera (intrinsics of every render)."""
        if self._camera_model is None:
            self._camera_model = CameraModel.from_scenario(self.sc)
        return self._camera_model

    def render_camera(self, noise: bool | None = None):
        """Render the wrist camera at its current pose. Returns (rgb uint8
        HxWx3, depth float32 HxW m along optical z, NaN invalid, X_WC 4x4).
        noise: None = scenario.camera.depth_noise.enabled."""
        X_WC = self.X_W_link(CAMERA_FRAME)
        model = self.camera_model
        use_noise = model.noise_enabled if noise is None else bool(noise)
        rgb, depth = render(self.client, X_WC, model, rng=self.rng, noise=use_noise)
        return rgb, depth, X_WC

    # ---- scene camera (fixed over the target area) ------------------------------------
    @property
    def scene_camera_model(self) -> CameraModel:
        """CameraModel of the fixed scene camera (scenario `scene_camera`)."""
        if self._scene_camera_model is None:
            self._scene_camera_model = scene_camera_model(self.sc)
        return self._scene_camera_model

    @property
    def X_W_scene_camera(self) -> np.ndarray:
        """Pose of the scene camera's optical frame (4x4, world) over the current target."""
        return scene_camera_pose(self.sc, self.target_center)

    def render_scene_camera(self, noise: bool | None = None):
        """Render the scene camera (~50 ms of CPU at 480x360; no physics step).
        Returns (rgb uint8 HxWx3, depth float32 HxW m along optical z, NaN
        invalid, X_WS 4x4). noise: None = scene_camera.depth_noise.enabled."""
        X_WS = self.X_W_scene_camera
        model = self.scene_camera_model
        use_noise = model.noise_enabled if noise is None else bool(noise)
        rgb, depth = render(self.client, X_WS, model, rng=self._scene_camera_rng, noise=use_noise)
        return rgb, depth, X_WS
