"""The browser view for in-process runs (campaigns, scripts, tests): the same
SceneContent and BrowserView as the viz node, fed straight from a World and
the throw sequencer instead of topics. No ROS import.

    view = InProcessView(scenario, port=8080)      # prints nothing; view.url
    view.attach(backend.world)                     # joint states + bottle pose, every `period_s` of sim time
    rep = run_throw(view.observe(backend), request, opts, on_phase=view.set_phase)
    view.set_report(rep)
"""
from __future__ import annotations

import numpy as np

from bottleflip_core.scenario import ARM_JOINT_NAMES, Scenario
from bottleflip_viz.browser_view import BrowserView
from bottleflip_viz.scene_content import SceneContent, outcome_text

DEFAULT_PERIOD_S = 0.02    # sim seconds between view updates (50 Hz of sim time, like /sim/bottle_pose)


class InProcessView:
    """A scene and its browser view driven by a World's step hook."""

    def __init__(self, scenario: Scenario, port: int = 8080, period_s: float = DEFAULT_PERIOD_S,
                 view: BrowserView | None = None):
        self.scene = SceneContent(scenario)
        self.view = view if view is not None else BrowserView(port)
        self.period_s = float(period_s)
        self._next_t = -np.inf

    @property
    def url(self) -> str:
        return self.view.url

    def attach(self, world) -> None:
        """Update from `world` (a bottleflip_sim World) after its physics steps."""
        world.step_hooks.append(self.on_step)

    def on_step(self, world) -> None:
        if world.t < self._next_t:
            return
        self._next_t = world.t + self.period_s
        names, q = world.joint_state()[:2]
        self.scene.set_joint_state(names, q)
        self.scene.set_bottle_pose(world.bottle_pose())
        self.view.update(self.scene.shapes())

    def set_phase(self, phase: str) -> None:
        self.scene.set_phase(phase)
        self.view.update(self.scene.shapes())

    def set_outcome(self, success: bool, text: str) -> None:
        self.scene.set_outcome(success, text)
        self.view.update(self.scene.shapes())

    def set_report(self, rep) -> None:
        """The sequencer's ThrowReport: its outcome (or the failed phase) on the view."""
        o = rep.outcome
        if o is not None:
            text = outcome_text(o.success, o.failure_reason, o.landing_error, o.flip_angle, o.tilt)
        else:
            text = rep.message
        self.scene.set_outcome(rep.success, text)
        self.view.update(self.scene.shapes())

    def observe(self, backend) -> 'ObservedBackend':
        return ObservedBackend(backend, self)


class ObservedBackend:
    """A throw backend whose reset and plan_throw also feed the view (the
    target of the reset, the planned swing and release)."""

    def __init__(self, inner, view: InProcessView):
        self.inner, self.view = inner, view

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def reset(self, request):
        out = self.inner.reset(request)
        sc = self.view.scene.sc
        self.view.scene.set_target(sc.p_W_target if request.p_W_target is None else request.p_W_target)
        return out

    def plan_throw(self, *args):
        plan = self.inner.plan_throw(*args)
        traj = plan.swing.traj
        cols = [list(traj.joint_names).index(n) for n in ARM_JOINT_NAMES]
        self.view.scene.set_planned_swing(traj.q[:, cols])
        self.view.scene.set_planned_release(plan.release)
        return plan
