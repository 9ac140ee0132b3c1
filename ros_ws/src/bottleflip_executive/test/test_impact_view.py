"""impact_view.frames_at: the scene-camera frames are paired with the times
they were requested for by their stamps, so a lost impact frame is not
replaced by the next render (the settled landing's)."""
from bottleflip_executive.impact_view import FRAME_STAMP_TOL_S, IMPACT_FRAME_LEADS_S, frame_times, frames_at

START = 812.4315          # sim time of the swing's t = 0, s


def expected():
    return [START + t for t in frame_times(1.07, 0.77)]


def test_both_impact_frames_found_by_stamp_within_one_physics_step():
    exp = expected()
    stamped = [(exp[1] + 0.0004, 'b'), (START - 3.0, 'before'), (exp[0] + 0.0005, 'a'), (exp[1] + 1.2, 'settled')]
    got = frames_at(stamped, exp)
    assert [(k, item) for k, (_, item) in got] == [(0, 'a'), (1, 'b')]
    assert len(got) == len(IMPACT_FRAME_LEADS_S)


def test_a_lost_frame_is_left_out_not_replaced_by_a_later_render():
    exp = expected()
    # the first impact frame never came; the settled landing's frame is 1.2 s later
    got = frames_at([(exp[1] + 0.0005, 'b'), (exp[1] + 1.2, 'settled')], exp)
    assert [(k, item) for k, (_, item) in got] == [(1, 'b')]
    # a frame 20 ms off (the other impact frame's time) is not taken for the missing one
    assert frames_at([(exp[0] - 0.02, 'x')], exp[:1]) == []
    assert frames_at([], exp) == []


def test_the_tolerance_is_within_the_frame_spacing():
    leads = sorted(IMPACT_FRAME_LEADS_S)
    assert FRAME_STAMP_TOL_S < 0.5 * min(b - a for a, b in zip(leads, leads[1:]))
    exp = expected()
    assert frames_at([(exp[0] + FRAME_STAMP_TOL_S * 1.01, 'late')], exp) == []
