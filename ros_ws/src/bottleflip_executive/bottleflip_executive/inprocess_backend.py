"""The throw sequencer's in-process backend: the libraries and a PyBullet World
called directly, without ROS. Campaigns and tests use it; the executive node
runs the same sequencer through ROS services.

Perception here sees exactly what the perception node sees: a rendered depth
image and the camera pose from the arm's joint angles by forward kinematics,
never the simulator's bottle pose. The same holds for the scene camera over
the target (`observe_landing`): a rendered depth image and the camera's pose
from the scenario. A `ThrowCorrection` (throw_learning.py) set on
`correction` enters the plan as the aim point and the release residual's
flip rate (`planning_inputs`).
"""
from __future__ import annotations

import numpy as np
from bottleflip_perception.bottle_fit import BottleShape
from bottleflip_perception.camera_pose import CameraPoseFromJoints
from bottleflip_perception.cap_detector import detect_cap, load_detector_params
from bottleflip_perception.landed_bottle import LandedBottle, LandingScene, observe_landed_bottle
from bottleflip_core.scene_camera import scene_camera_model, scene_camera_pose
from bottleflip_core.throw_correction import ThrowCorrection
from bottleflip_core.robot_model import pinocchio_model
from bottleflip_core.scenario import ARM_JOINT_NAMES, FINGER_JOINT_NAMES, Scenario
from bottleflip_sim.world import World

from bottleflip_core.targets import TargetError
from bottleflip_planner.grasp import GraspInfeasible, plan_grasp
from bottleflip_planner.payload_id import (IDENTIFY_FILL, IdentificationError, PayloadEstimate, TorqueModel,
                                           planning_scenario)
from bottleflip_planner.planner_config import PlannerConfig, default_planner_config
from bottleflip_planner.planner_services import OutsideEnvelope, RequestError, release_stage
from bottleflip_planner.release import ReleaseInfeasible
from bottleflip_planner.throw_planner import ThrowInfeasible, corrected_inputs, plan_throw
from bottleflip_executive.throw_sequence import CapEstimate, PhaseFailed, ThrowRequest
from bottleflip_executive.impact_view import flip_error, frame_times
from bottleflip_executive.throw_steps import hold_move, identify_held_bottle, observation_move

# With the fingers closed on nothing the pads meet at the centre line; on the
# 20 mm cap each pad stops ~10 mm out. Below this the grasp missed.
MIN_GRIP_FINGER_M = 0.004


class InProcessBackend:
    """Backend of throw_sequence.run_throw on a World in this process."""

    def __init__(self, scenario: Scenario, world: World | None = None, gui: bool = False,
                 planner_config: PlannerConfig | None = None, identify_payload: bool = False,
                 plan_water: bool = False, calibrate_gripper: bool = False, identify_fill: str = 'mass'):
        self.sc = scenario           # the nominal model: planner, perception, executive
        # calibrate_gripper: at the start of the grasp approach, close the fingers part way and
        # open them again, measure the open response from the finger encoders and send the
        # release's open command that much early (gripper_calibration.py); else the scenario's
        # release latency. measured_release_lead_s: the last calibration's lead (None: none).
        self.calibrate_gripper = bool(calibrate_gripper)
        self.measured_release_lead_s = None
        # identify_payload: after the lift, hold the bottle still in three wrist
        # orientations, identify its mass and COM height from the joint torque
        # sensors (planner payload_id.py) and plan the throw with them.
        self.identify = bool(identify_payload)
        # plan_water (with identify_payload): plan with the bottle's water
        # sliding (bottle.water slosh) at the fill the identified mass gives
        # (sloshing_water.fill_from_mass: the nominal empty bottle + water).
        self.plan_water = bool(plan_water)
        if self.plan_water and not self.identify:
            raise ValueError('plan_water needs identify_payload (the fill comes from the identified mass)')
        # identify_fill (with plan_water): 'mass' (the nominal empty shell + water) or
        # 'water': also hold the bottle cap-down and take the fill from how far the
        # water moves its COM (payload_id.identify_fill).
        if identify_fill not in IDENTIFY_FILL:
            raise ValueError(f"identify_fill: one of {', '.join(IDENTIFY_FILL)}, got {identify_fill!r}")
        if identify_fill == 'water' and not self.plan_water:
            raise ValueError("identify_fill 'water' needs plan_water (the fill is for planning the water)")
        self.identify_fill = identify_fill
        self._torque_model = None
        self.gui = gui
        self.world = world or World(scenario, gui=gui)
        self.world_seed = None       # the randomised world in use (None: the nominal world)
        self.world_record = None
        self.cam_fk = CameraPoseFromJoints(scenario)
        self.shape = BottleShape.from_scenario(scenario)
        self.det_params = load_detector_params()
        self.planner_config = planner_config   # None: the packaged planner.yaml
        self.last = {}   # per-throw records for campaigns: grasp plan, executions, detection
        # The correction learned from earlier landings (throw_learning.py); zero: the model alone.
        self.correction = ThrowCorrection()
        self.scene_camera = scene_camera_model(scenario)
        # capture_impact: the scene camera also takes frames just before the planned impact
        # (impact_view.frame_times; rendered inside the 1 kHz loop; observe_impact).
        self.capture_impact = False
        # A ThrowPlan to execute instead of planning (campaign_engines.run_saved_plan), or None.
        self.saved_plan = None

    def use_world(self, world_seed: int | None, spec=None) -> dict | None:
        """Simulate randomised world `world_seed` (world_randomizer.draw_world
        with RandomizeSpec `spec`) from the next throw on, or the nominal world
        for None; planner, perception and executive keep the nominal scenario.
        A new world is built only when the seed (or spec) changes. Returns the
        world's record (drawn values), None for the nominal world."""
        from bottleflip_sim.world_randomizer import RandomizeSpec, draw_world
        spec = spec or RandomizeSpec()
        key = None if world_seed is None else (int(world_seed), repr(spec.to_dict()))
        if key == self.world_seed:
            return self.world_record
        if world_seed is None:
            truth, rec = self.sc, None
        else:
            truth, rec = draw_world(self.sc, int(world_seed), spec)
            rec['spec'] = spec.to_dict()
        self.world.close()
        self.world = World(truth, gui=self.gui, model_scenario=self.sc)
        self.world_seed, self.world_record = key, rec
        return rec

    # -- steps -----------------------------------------------------------------
    def check_target(self, p_W_target, flips) -> None:
        p = self.sc.p_W_target if p_W_target is None else np.asarray(p_W_target, float)
        try:
            cfg = self.planner_config or default_planner_config()
            # as /plan_release with whole_throw: the release stage's table, the whole throw's, the NLP
            release_stage(self.sc, cfg, p, flips, whole_throw=True)
        except (TargetError, OutsideEnvelope, ReleaseInfeasible, RequestError) as e:
            raise PhaseFailed('check_target', f'target refused before anything moved: {e}') from None

    def reset(self, request: ThrowRequest) -> dict:
        self.last = {}
        try:
            target = self.sc.p_W_target if request.p_W_target is None else request.p_W_target
            res = self.world.reset(randomize=request.randomize_bottle, target_xyz=target, seed=request.seed)
        except ValueError as e:
            raise PhaseFailed('reset', str(e)) from None
        self.last['X_WB_initial'] = res['X_WB']   # evaluation only (campaign records)
        return res

    def current_q(self) -> np.ndarray:
        return self.world.arm_state()[0]

    def move_to_observe(self) -> None:
        tr = observation_move(self.sc, self.current_q())
        if tr is not None:
            r = self.world.execute(tr, [], is_throw=False)
            if not r.success:
                raise PhaseFailed('observe', f'move to the observation pose failed: {r.message}')
        self.world.step(int(0.2 * self.sc.sim.physics_rate_hz))  # let the arm come to rest

    def perceive(self) -> CapEstimate:
        rgb, depth, _X_WC_sim = self.world.render_camera()   # the sim's pose is not used
        X_WC = self.cam_fk.X_WC(self.current_q())
        det = detect_cap(depth, self.world.camera_model, X_WC, self.shape, self.det_params, rgb=rgb)
        self.last['detection'] = det
        if not det.ok:
            return CapEstimate(False, det.message)
        return CapEstimate(True, det.message, det.p_W_cap, det.axis_W, det.cov_cap)

    def plan_grasp(self, cap: CapEstimate, q_start, p_W_target=None):
        try:
            g = plan_grasp(self.sc, cap.p_W_cap, q_start, axis_W=cap.axis_W,
                           options=(self.planner_config or default_planner_config()).grasp_call_options(p_W_target))
        except GraspInfeasible as e:
            raise PhaseFailed('plan_grasp', str(e)) from None
        self.last['grasp_plan'] = g
        return g

    def execute_grasp(self, g) -> None:
        self.measured_release_lead_s = None
        if self.calibrate_gripper:
            r = self._grasp_with_calibration(g)
        else:
            r = self.world.execute(g.traj, g.gripper_events, is_throw=False)
        self.last['grasp_execution'] = r
        if not r.success:
            raise PhaseFailed('grasp', f'grasp execution failed: {r.message}')
        names, q, _, _ = self.world.joint_state()
        fingers = [q[names.index(j)] for j in FINGER_JOINT_NAMES]
        if min(fingers) < MIN_GRIP_FINGER_M:
            raise PhaseFailed('grasp', f'fingers closed to {min(fingers) * 1e3:.1f} mm: the grasp missed the cap')
        if self.identify:
            self.identify_payload(g.X_GB)

    def _grasp_with_calibration(self, g):
        """The grasp with the gripper calibration in front (gripper_calibration.py):
        the finger width read at every control tick (its encoders) during the two
        calibration commands."""
        from bottleflip_executive import gripper_calibration as gc
        try:
            events, cal, t_end = gc.calibration_events(list(g.gripper_events), self.world.gripper.width(),
                                                       self.sc.gripper.speed_m_s)
        except ValueError as e:
            self.last['gripper_calibration'] = gc.not_measured(str(e), self.sc.gripper.release_latency_s,
                                                               self.sc.gripper.speed_m_s).to_dict()
            return self.world.execute(g.traj, g.gripper_events, is_throw=False)
        w = self.world
        t0, ts, widths, k = w.t, [], [], [0]
        width0 = float(w.gripper.width())

        def sample(world):      # the finger encoders, read at the arm controller's rate
            if k[0] % world.control_every == 0:
                ts.append(world.t - t0)
                widths.append(float(world.gripper.width()))
            k[0] += 1
        w.step_hooks.append(sample)
        try:
            r = w.execute(g.traj, events, is_throw=False)
        finally:
            w.step_hooks.remove(sample)
        calib = gc.calibration_from_samples(ts, widths, events, cal, t_end, self.sc.gripper.release_latency_s,
                                            self.sc.gripper.speed_m_s, width_at_start=width0)
        self.last['gripper_calibration'] = calib.to_dict()
        if calib.ok:
            self.measured_release_lead_s = calib.release_lead_s
        return r

    def identify_payload(self, X_GB) -> PayloadEstimate:
        """Hold the bottle still in the wrist orientations of
        payload_id.hold_plan (joint 6 tilted 0, +-0.45 rad from the pose after
        the lift; with identify_fill 'water' also cap-down), average the joint
        torque sensors in each, come back, and identify mass and COM height
        (and the fill from the water's shift) (throw_steps.identify_held_bottle);
        the throw is then planned with them. PhaseFailed('grasp') if a hold
        move fails or the estimate is degenerate."""
        w = self.world
        if self._torque_model is None:
            self._torque_model = TorqueModel(pinocchio_model(self.sc, fingers_m=None))

        def move(q_goal):
            r = w.execute(hold_move(self.sc, w.arm_state()[0], q_goal), [], is_throw=False)
            if not r.success:
                raise PhaseFailed('grasp', f'payload identification: hold move failed: {r.message}')

        def sample(settle_s, sample_s):
            w.step(int(round(settle_s / w.dt)))
            taus, qs, qfs = [], [], []
            for _ in range(int(round(sample_s / w.dt))):
                w.step()
                names, q, _, eff = w.joint_state()
                taus.append(eff[:7])
                qs.append(q[:7])
                qfs.append(q[7:9])
            return (np.mean(qs, axis=0), np.mean(qfs, axis=0), np.mean(taus, axis=0)) if taus else None

        try:
            ident = identify_held_bottle(self.sc, w.arm_state()[0].copy(), w.q_lower, w.q_upper, self.identify_fill,
                                         move, sample, self._torque_model, X_GB)
        except IdentificationError as e:
            raise PhaseFailed('grasp', f'payload identification: {e}') from None
        self.last['payload_estimate'] = ident.estimate
        if ident.fill_skipped:
            self.last['fill_skipped'] = ident.fill_skipped
        if ident.fill is not None:
            self.last['payload_cap_down'] = ident.cap_down
            self.last['fill_estimate'] = ident.fill
        return ident.estimate

    def plan_scenario(self) -> Scenario:
        """The scenario the throw is planned with: the nominal one, with the
        identified bottle mass and COM height when identify_payload is on."""
        est = self.last.get('payload_estimate')
        if est is None:
            return self.sc
        fill = self.last.get('fill_estimate')
        return planning_scenario(self.sc, est.mass_kg, est.com_z_B_m, self.plan_water,
                                 None if fill is None else fill.fill)

    def planning_inputs(self, p_W_target):
        """(aim point (world, m), PlannerConfig) a throw to p_W_target is
        planned with: `correction` applied as the planner node applies a
        /plan_throw request's (throw_planner.corrected_inputs)."""
        return corrected_inputs(p_W_target, self.planner_config, self.correction)

    def plan_throw(self, p_W_target, flips, q_start, X_GB):
        p = self.world.target_center.copy() if p_W_target is None else np.asarray(p_W_target, float)
        p_aim, cfg = self.planning_inputs(p)
        self.last['p_W_aim'] = p_aim
        if self.saved_plan is not None:
            # A saved plan executed again exactly (campaign_engines.run_saved_plan): no planning.
            self.last['throw_plan'] = self.saved_plan
            return self.saved_plan
        try:
            plan = plan_throw(self.plan_scenario(), p_aim, flips, q_start, X_GB, cfg)
        except (TargetError, ThrowInfeasible) as e:
            raise PhaseFailed('plan_throw', str(e)) from None
        self.last['throw_plan'] = plan
        return plan

    def execute_throw(self, plan, gripper_events: list):
        self.last['throw_t_start'] = self.world.t     # sim time the swing starts (records)
        hook = None
        if self.capture_impact:
            hook = self._impact_capture(plan)
            self.world.step_hooks.append(hook)
        try:
            r = self.world.execute(plan.swing.traj, list(gripper_events), is_throw=True, flips=plan.release.flips)
        finally:
            if hook is not None:
                self.world.step_hooks.remove(hook)
        self.last['throw_execution'] = r
        if not r.success and r.outcome is None:
            raise PhaseFailed('swing', f'swing execution failed: {r.message}')
        return r

    def observe_landing(self, p_W_target=None) -> LandedBottle:
        """Render the scene camera over the target platform at p_W_target
        (world, m; None = the scene's current target) and find the landed
        bottle in its depth image (perception landed_bottle; the camera pose
        comes from the scenario, the bottle pose from the image alone)."""
        p = self.world.target_center.copy() if p_W_target is None else np.asarray(p_W_target, float)
        _rgb, depth, _X_WS_sim = self.world.render_scene_camera()   # the sim's pose is not used
        X_WS = scene_camera_pose(self.sc, p)
        landed = observe_landed_bottle(depth, self.scene_camera, X_WS, LandingScene.from_scenario(self.sc, p),
                                       self.shape)
        self.last['landed'] = landed
        return landed

    def _impact_capture(self, plan):
        """A step hook that renders the scene camera at impact_view.frame_times
        of the plan (sim time), into last['impact_frames']."""
        t0 = self.world.t
        times = [t0 + t for t in frame_times(plan.t_release, plan.release.flight_time)]
        frames = self.last['impact_frames'] = []
        self.last['impact_t_planned'] = t0 + plan.t_release + float(plan.release.flight_time)

        def hook(world):
            if len(frames) < len(times) and world.t + 1e-9 >= times[len(frames)]:
                _rgb, depth, _ = world.render_scene_camera()
                frames.append((world.t, depth))
        return hook

    def observe_impact(self, plan, p_W_target=None):
        """The flip error in the frames taken just before the planned impact
        (impact_view.flip_error), or None when they do not show the bottle."""
        frames = self.last.get('impact_frames') or []
        if not frames:
            return None
        p = self.world.target_center.copy() if p_W_target is None else np.asarray(p_W_target, float)
        rs = plan.release
        out = flip_error(frames, self.scene_camera, scene_camera_pose(self.sc, p), LandingScene.from_scenario(self.sc, p),
                         self.shape, rs.v_WBcm, rs.w_WB, rs.impact_angle, self.last['impact_t_planned'],
                         rs.impact_spin())
        if out is not None:
            self.last['impact_seen'] = out
        return out
