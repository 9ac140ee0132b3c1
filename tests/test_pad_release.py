"""The bottle leaves the opening pads when they open (issue 12, item 4).

A whole in-process throw executes a saved plan (tests/data/late_separation_plan.*:
throw 1 of `bench/evaluate.py --seed 601 --distance 1.5 3.0 --azimuth -90 90
--height -0.3 0`, azimuth 68 deg), whose bottle separated 278 ms late and hit the
robot: PyBullet's friction-anchored pad contacts keep a world-frame normal that
the turning gripper left tilted by up to 60 deg, and the cap leaving the pads
along z_G was pushed back by such a stale point (bottleflip_sim/world.py,
World._pad_contacts_on_open). With the pads' cached contacts dropped when they
open (scenario gripper.pad_contact_reset, the default) the same swing releases
cleanly, at the campaign's 1 kHz physics and at today's 2 kHz. Without it, at
1 kHz, the hook is still there: that run pins the cause.
"""
import json
import os

import pytest

from bottleflip_executive import campaign_engines as ce

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, 'data', 'late_separation_plan')


def run_saved_throw(tmp_path, pad_contact_reset: bool, physics_rate_hz: int) -> dict:
    with open(DATA + '.json') as f:
        rec = json.load(f)
    plan = ce.load_plan(DATA + '.pkl')
    assert ce.plan_digest(plan) == rec['plan_digest']
    scen = tmp_path / f'reset_{pad_contact_reset}_{physics_rate_hz}.yaml'
    scen.write_text(f'gripper:\n  pad_contact_reset: {str(pad_contact_reset).lower()}\n'
                    f'sim:\n  physics_rate_hz: {physics_rate_hz}\n')
    setup = ce.make_setup(scenario_path=str(scen))
    return ce.run_saved_plan(ce.ThrowTask(rec['index'], rec['seed'], tuple(rec['target'])), setup, plan)


@pytest.mark.parametrize('reset,rate', [(True, 1000), (False, 1000), (True, 2000)])
def test_saved_wide_azimuth_throw_separates_when_the_pads_open(tmp_path, reset, rate):
    # The campaign ran at 1 kHz physics (the default then); 2 kHz is the default now.
    out = run_saved_throw(tmp_path, reset, rate)
    dt_ms = out['release_error']['dt_s'] * 1e3
    if reset:
        # Separation = the last bottle-robot touch (surfaces meeting, or force) after the
        # open command; the open command leads the planned release by the gripper's
        # latency, so a clean release is a few ms either side of 0.
        assert dt_ms < 5.0, out['message']
        assert out['outcome']['first_impact_with'] != 'robot', out['message']
    else:
        assert dt_ms > 50.0, out['message']      # the stale anchored contact hooks the cap


FIRST_STEP = os.path.join(HERE, 'data', 'first_open_step_plan')


def test_the_first_opening_step_does_not_drag_the_cap(tmp_path):
    """Throw 120 of `bench/evaluate.py --n 200 --seed 65 --in-envelope` (azimuth 86 deg,
    2.39 m, z +0.14): with the pad contacts dropped only after the first physics step
    of the opening, that step ran with the stale anchored points while the fingers
    moved, and their friction carried the cap along with the right finger at its
    0.21 m/s and turned it 1.0 rad/s off the plan in 0.5 ms; the bottle struck the
    finger (hit_robot; 29 of 200 throws of that campaign). Dropped before that step
    (World._drop_pad_contacts_if_opening), the same saved swing releases on the plan."""
    with open(FIRST_STEP + '.json') as f:
        rec = json.load(f)
    plan = ce.load_plan(FIRST_STEP + '.pkl')
    assert ce.plan_digest(plan) == rec['plan_digest']
    out = ce.run_saved_plan(ce.ThrowTask(rec['index'], rec['seed'], tuple(rec['target'])), ce.make_setup(), plan)
    # the campaign's release was 1.17 rad/s off; the release scatter of clean throws is ~0.05-0.15
    assert out['release_error']['omega_rad_s'] < 0.35, out['message']
    assert out['outcome']['first_impact_with'] != 'robot', out['message']
    assert out['success'], out['message']
