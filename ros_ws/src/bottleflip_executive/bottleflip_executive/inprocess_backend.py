"""The throw sequencer's in-process backend: the libraries and a PyBullet World
called directly, without ROS. Campaigns and tests use it; the executive node
runs the same sequencer through ROS services.

Perception here sees exactly what the perception node sees: a rendered depth
image and the camera pose from the arm's joint angles by forward kinematics,
never the simulator's bottle pose.
"""
from __future__ import annotations

import numpy as np
from bottleflip_perception.bottle_fit import BottleShape
from bottleflip_perception.camera_pose import CameraPoseFromJoints
from bottleflip_perception.cap_detector import detect_cap, load_detector_params
from bottleflip_core.scenario import FINGER_JOINT_NAMES, Scenario
from bottleflip_sim.world import World

from bottleflip_core.targets import TargetError
from bottleflip_planner.grasp import GraspInfeasible, plan_grasp
from bottleflip_planner.planner_config import PlannerConfig, default_planner_config
from bottleflip_planner.planner_services import OutsideEnvelope, RequestError, release_stage
from bottleflip_planner.release import ReleaseInfeasible
from bottleflip_planner.throw_planner import ThrowInfeasible, plan_throw
from bottleflip_executive.throw_sequence import CapEstimate, PhaseFailed, ThrowRequest
from bottleflip_executive.throw_steps import observation_move

# With the fingers closed on nothing the pads meet at the centre line; on the
# 20 mm cap each pad stops ~10 mm out. Below this the grasp missed.
MIN_GRIP_FINGER_M = 0.004


class InProcessBackend:
    """Backend of throw_sequence.run_throw on a World in this process."""

    def __init__(self, scenario: Scenario, world: World | None = None, gui: bool = False,
                 planner_config: PlannerConfig | None = None):
        self.sc = scenario
        self.world = world or World(scenario, gui=gui)
        self.cam_fk = CameraPoseFromJoints(scenario)
        self.shape = BottleShape.from_scenario(scenario)
        self.det_params = load_detector_params()
        self.planner_config = planner_config   # None: the packaged planner.yaml
        self.last = {}   # per-throw records for campaigns: grasp plan, executions, detection

    # -- steps -----------------------------------------------------------------
    def check_target(self, p_W_target, flips) -> None:
        p = self.sc.p_W_target if p_W_target is None else np.asarray(p_W_target, float)
        try:
            release_stage(self.sc, self.planner_config or default_planner_config(), p, flips)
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

    def plan_grasp(self, cap: CapEstimate, q_start):
        try:
            g = plan_grasp(self.sc, cap.p_W_cap, q_start, axis_W=cap.axis_W)
        except GraspInfeasible as e:
            raise PhaseFailed('plan_grasp', str(e)) from None
        self.last['grasp_plan'] = g
        return g

    def execute_grasp(self, g) -> None:
        r = self.world.execute(g.traj, g.gripper_events, is_throw=False)
        self.last['grasp_execution'] = r
        if not r.success:
            raise PhaseFailed('grasp', f'grasp execution failed: {r.message}')
        names, q, _, _ = self.world.joint_state()
        fingers = [q[names.index(j)] for j in FINGER_JOINT_NAMES]
        if min(fingers) < MIN_GRIP_FINGER_M:
            raise PhaseFailed('grasp', f'fingers closed to {min(fingers) * 1e3:.1f} mm: the grasp missed the cap')

    def plan_throw(self, p_W_target, flips, q_start, X_GB):
        p = self.world.target_center.copy() if p_W_target is None else np.asarray(p_W_target, float)
        try:
            plan = plan_throw(self.sc, p, flips, q_start, X_GB, self.planner_config)
        except (TargetError, ThrowInfeasible) as e:
            raise PhaseFailed('plan_throw', str(e)) from None
        self.last['throw_plan'] = plan
        return plan

    def execute_throw(self, plan, gripper_events: list):
        self.last['throw_t_start'] = self.world.t     # sim time the swing starts (records)
        r = self.world.execute(plan.swing.traj, list(gripper_events), is_throw=True, flips=plan.release.flips)
        self.last['throw_execution'] = r
        if not r.success and r.outcome is None:
            raise PhaseFailed('swing', f'swing execution failed: {r.message}')
        return r

