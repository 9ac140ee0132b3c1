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


def test_the_planned_tilt_is_taken_back_from_impact_at_the_spin_there(monkeypatch):
    """A water bottle spins slower at the end of its flight than at release
    (7.0 -> 5.9 rad/s here). Frames 50 and 30 ms before the impact see it
    exactly where that flight puts it: with the plan's spin at impact the
    error is 0; with the release's spin the view reads it over-rotated by
    (7.0 - 5.9) x 0.04 s (the frames' mean lead) = 2.5 deg, the bias measured
    on seed 62's water throws (docs/ARCHITECTURE.md)."""
    import numpy as np
    import pytest
    from bottleflip_executive import impact_view as iv
    from bottleflip_perception.landed_bottle import LandedBottle
    d = np.array([1.0, 0.0, 0.0])                 # thrown along +x: backflip about -(z x d) = -y
    axis = -np.cross([0.0, 0.0, 1.0], d)
    a_impact, w_release, w_impact, t_impact = -0.40, 7.0, 5.9, 10.0

    def seen_at(theta):
        # z_B tilted by theta about `axis` from upright
        z = np.cos(theta) * np.array([0.0, 0.0, 1.0]) + np.sin(theta) * np.cross(axis, [0.0, 0.0, 1.0])
        return LandedBottle('upright', 'synthetic', p_W_base=np.zeros(3), axis_W=z, tilt_rad=abs(theta),
                            on_platform=False, fall_direction_W=None, cov_p_W=np.eye(3), extra={})
    frames = [(t_impact - lead, seen_at(a_impact - w_impact * lead)) for lead in iv.IMPACT_FRAME_LEADS_S]
    monkeypatch.setattr(iv, 'observe_landed_bottle', lambda depth, *a: depth)
    args = (frames, None, None, None, None, 2.0 * d, w_release * axis, a_impact, t_impact)
    with_spin = iv.flip_error(*args, spin_impact_rad_s=w_impact)
    assert abs(with_spin['error_rad']) < 1e-9 and with_spin['spin_rad_s'] == w_impact
    assert with_spin['release_spin_rad_s'] == pytest.approx(w_release)
    release_spin = iv.flip_error(*args)
    assert release_spin['error_rad'] == pytest.approx((w_release - w_impact) * 0.04, abs=1e-9)
