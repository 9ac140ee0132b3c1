"""Service requests and answers of the nodes: the executive's /throw answer."""
from types import SimpleNamespace

import numpy as np

from bottleflip_interfaces.srv import Throw

from bottleflip_core import msg_conversions as mc


def _report(**kw):
    rep = dict(success=True, message='success: landed', phase='done', outcome=None,
               cap=SimpleNamespace(p_W_cap=np.array([0.5, 0.1, 0.19])), release_planned=None,
               phase_durations={'check_target': 0.25, 'reset': 1.5}, total_time=7.5, release_lead_s=0.005)
    rep.update(kw)
    return SimpleNamespace(**rep)


def _answer(**kw):
    ans = dict(success=True, message='success: landed', phase='done', report=_report(), bag_path='',
               gripper_calibration=None, payload_identified=False, payload_mass_kg=0.0, payload_com_z_m=0.0)
    ans.update(kw)
    return SimpleNamespace(**ans)


def test_throw_answer_fills_the_report_and_the_executive_fields():
    resp = mc.throw_answer_to_response(_answer(bag_path='/bags/throw_3', gripper_calibration='dead time 2 ms',
                                               payload_identified=True, payload_mass_kg=0.61,
                                               payload_com_z_m=0.085), Throw.Response())
    assert (resp.success, resp.message, resp.phase) == (True, 'success: landed', 'done')
    assert resp.phase_names == ['check_target', 'reset'] and list(resp.phase_durations) == [0.25, 1.5]
    assert resp.total_time == 7.5 and resp.release_lead_s == 0.005
    assert resp.cap_pose.header.frame_id == 'world' and resp.cap_pose.pose.position.y == 0.1
    assert resp.bag_path == '/bags/throw_3' and resp.gripper_calibration == 'dead time 2 ms'
    assert (resp.payload_identified, resp.payload_mass_kg, resp.payload_com_z_m) == (True, 0.61, 0.085)


def test_a_refused_throw_answers_only_its_verdict():
    resp = mc.throw_answer_to_response(_answer(success=False, message='throw refused: flips: 0', phase='request',
                                               report=None), Throw.Response())
    assert (resp.success, resp.message, resp.phase) == (False, 'throw refused: flips: 0', 'request')
    assert resp.phase_names == [] and resp.total_time == 0.0 and resp.bag_path == ''
    assert resp.gripper_calibration == '' and not resp.payload_identified and resp.payload_mass_kg == 0.0
