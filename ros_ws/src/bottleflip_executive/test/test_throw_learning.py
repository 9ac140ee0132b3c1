"""The throw-correction estimator (throw_learning.py) on synthetic landings:
it finds a constant landing bias, one wild observation cannot move it far,
the spin steps bracket the right residual, state persists and resets."""
import json
import math

import numpy as np
import pytest

from bottleflip_executive.throw_learning import (LearningParams, LearningSession, LearningStateFileError,
                                                 ThrowCorrection, ThrowLearner, aim_point, flip_error_sign,
                                                 throw_frame_W)
from bottleflip_perception.landed_bottle import LandedBottle

TARGET = np.array([2.0, 0.5, 0.0])


def seen(p_W, status='upright', fall=None, on=True, std=0.004):
    return LandedBottle(status, 'synthetic', p_W_base=np.asarray(p_W, float), axis_W=np.array([0, 0, 1.0]),
                        tilt_rad=0.0 if status == 'upright' else 1.5, on_platform=on,
                        fall_direction_W=None if fall is None else np.asarray(fall, float),
                        cov_p_W=np.eye(3) * std ** 2, extra={'on_platform_top': on})


def test_aim_learns_a_constant_landing_bias_in_the_throw_frame():
    rng = np.random.default_rng(0)
    d, l = throw_frame_W(TARGET)
    bias = 0.09 * d - 0.04 * l           # this bottle flies 9 cm long and 4 cm to the right
    learner = ThrowLearner()
    errs = []
    for _ in range(8):
        aim = aim_point(TARGET, learner.correction)
        landing = aim + bias + np.r_[rng.normal(0, 0.02, 2), 0.0]
        learner.update(seen(landing), TARGET, aim)
        errs.append(np.linalg.norm((aim_point(TARGET, learner.correction) + bias - TARGET)[:2]))
    c = learner.correction
    assert c.aim_along_m == pytest.approx(-0.09, abs=0.025)
    assert c.aim_lateral_m == pytest.approx(0.04, abs=0.025)
    assert errs[-1] < 0.03 < 0.09          # expected landing error after learning, m


def test_one_wild_observation_moves_the_aim_by_at_most_one_clamped_step():
    p = LearningParams()
    learner = ThrowLearner(p)
    for _ in range(6):
        learner.update(seen(TARGET + [0.01, 0, 0]), TARGET, TARGET)
    before = learner.correction
    # a mis-detection 0.4 m away (inside the 0.5 m gate): gated by the innovation test
    learner.update(seen(TARGET + [0.4, 0.0, 0.0]), TARGET, TARGET)
    after = learner.correction
    assert abs(after.aim_along_m - before.aim_along_m) <= p.max_aim_step_m + 1e-12
    assert learner.state['rejected'] >= 1
    # beyond the gate: nothing changes at all
    learner.update(seen(TARGET + [3.0, 0.0, 0.0]), TARGET, TARGET)
    assert learner.correction == after
    # not found: nothing changes either
    learner.update(LandedBottle('not_found', 'nothing'), TARGET, TARGET)
    assert learner.correction == after


def test_flip_sign_from_the_fall_direction():
    p = LearningParams()
    d, l = throw_frame_W(TARGET)
    assert flip_error_sign(seen(TARGET, 'fallen', fall=d), d, p) == -1       # fell on along the throw: under
    assert flip_error_sign(seen(TARGET, 'fallen', fall=-d), d, p) == 1       # fell back: over-rotated
    assert flip_error_sign(seen(TARGET, 'fallen', fall=l), d, p) == 0        # across: no information
    assert flip_error_sign(seen(TARGET, 'upright'), d, p) == 0
    assert flip_error_sign(seen(TARGET + [0, 0, -0.75], 'fallen', fall=d, on=False), d, p) == 0   # on the floor


def test_spin_steps_bracket_the_residual_that_stands():
    """A 1-D world: the bottle's true residual flip rate (along z x d) is
    0.27 rad/s below the packaged one, so with the learned change dw the
    backflip turns y = -(-0.27 - dw) rad/s faster than planned; it stands when
    |y| < 0.06. The learner sees only the fall direction."""
    p = LearningParams()
    d, _ = throw_frame_W(TARGET)
    learner = ThrowLearner(p)
    q_true = -0.27
    stood = []
    for _ in range(10):
        y = -(q_true - learner.correction.dw_flip_rad_s)       # > 0: over-rotated
        if abs(y) < 0.06:
            obs = seen(TARGET, 'upright')
            stood.append(True)
        else:
            obs = seen(TARGET, 'fallen', fall=-d if y > 0 else d)
            stood.append(False)
        learner.update(obs, TARGET, TARGET)
    assert learner.correction.dw_flip_rad_s == pytest.approx(q_true, abs=0.07)
    assert all(stood[-3:])
    assert abs(learner.correction.dw_flip_rad_s) <= p.max_flip_rad_s


def test_spin_change_is_clamped():
    p = LearningParams()
    d, _ = throw_frame_W(TARGET)
    learner = ThrowLearner(p)
    for _ in range(20):    # always under-rotated: the residual walks up to its bound, not beyond
        learner.update(seen(TARGET, 'fallen', fall=d), TARGET, TARGET)
    assert learner.correction.dw_flip_rad_s == pytest.approx(p.max_flip_rad_s)


def test_state_persists_and_resets(tmp_path):
    learner = ThrowLearner()
    learner.update(seen(TARGET + [0.05, 0, 0]), TARGET, TARGET)
    path = str(tmp_path / 'state' / 'learner.json')
    learner.save(path)
    back = ThrowLearner.load(path)
    assert back.correction == learner.correction and back.state['updates'] == 1
    back.reset()
    assert back.correction == ThrowCorrection() and back.state['updates'] == 0
    assert ThrowLearner.load(str(tmp_path / 'none.json')).correction.is_zero()
    bad = tmp_path / 'bad.json'
    bad.write_text(json.dumps({'state': {'version': 1, 'bias_m': [math.inf, 0]}}))
    with pytest.raises(ValueError, match='not a throw-learning state file|not finite'):
        ThrowLearner.load(str(bad))
    bad.write_text('{')
    with pytest.raises(ValueError, match='not a throw-learning state file'):
        ThrowLearner.load(str(bad))
    # the executive's session names the parameter (its node exits with code 2 on it)
    with pytest.raises(LearningStateFileError, match='^learning_state_file: .*not a throw-learning state file'):
        LearningSession(str(bad))
    assert LearningSession(path).correction == learner.correction


def test_aim_point_shifts_in_the_throw_frame():
    d, l = throw_frame_W(TARGET)
    p = aim_point(TARGET, ThrowCorrection(aim_along_m=-0.1, aim_lateral_m=0.05))
    assert np.allclose(p - TARGET, -0.1 * d + 0.05 * l)
    assert np.allclose(aim_point(TARGET, ThrowCorrection()), TARGET)


def test_a_bottle_that_fell_off_the_platform_teaches_the_spin_not_the_aim():
    p = LearningParams()
    d, _ = throw_frame_W(TARGET)
    learner = ThrowLearner(p)
    # over-rotated: hit the platform, fell back towards the robot, rests on the floor 0.25 m before the edge
    obs = seen(TARGET - 0.35 * d + [0, 0, -0.75], 'fallen', fall=-d, on=False)
    obs.extra['outside_edge_m'] = 0.25
    rec = learner.update(obs, TARGET, TARGET)
    c = learner.correction
    assert (c.aim_along_m, c.aim_lateral_m) == (0.0, 0.0), rec
    assert c.dw_flip_rad_s == pytest.approx(-p.flip_step0_rad_s)      # over-rotated: residual down
    # far beyond the platform (a miss in flight): the aim learns, the spin does not
    far = seen(TARGET + 0.45 * d + [0, 0, -0.75], 'fallen', fall=d, on=False)
    far.extra['outside_edge_m'] = 0.4
    learner.update(far, TARGET, TARGET)
    assert learner.correction.aim_along_m < 0 and learner.correction.dw_flip_rad_s == c.dw_flip_rad_s


def test_spin_from_the_impact_frames_converges_and_ignores_a_wild_view():
    """A 1-D world: the bottle's true residual flip rate (along z x d) is 0.2
    rad/s below the packaged one, so with the learned change dw the backflip
    turns y = -(q_true - dw) rad/s faster than planned; the impact angle error is
    0.9 s x y plus 0.07 rad/s of release scatter; one view is wild (+90 deg)."""
    p = LearningParams()
    rng = np.random.default_rng(1)
    learner = ThrowLearner(p)
    q_true = -0.2
    errs = []
    for k in range(10):
        dw = learner.correction.dw_flip_rad_s
        e = p.impact_sensitivity_s * (-(q_true - dw) + rng.normal(0, 0.07))
        if k == 6:
            e = math.radians(90)          # a wrong view: gated (implied 1.7 rad/s > 1 rad/s)
        learner.update(seen(TARGET), TARGET, TARGET, impact_error_rad=e)
        errs.append(abs(q_true - learner.correction.dw_flip_rad_s))
    assert learner.correction.dw_flip_rad_s == pytest.approx(q_true, abs=0.06)
    assert errs[-1] < 0.06 and learner.state['rejected'] >= 1
    # over-rotated by 40 deg: the residual goes down, by at most one clamped step
    lr = ThrowLearner(p)
    lr.update(seen(TARGET), TARGET, TARGET, impact_error_rad=math.radians(40))
    assert -p.max_spin_step_rad_s - 1e-12 <= lr.correction.dw_flip_rad_s < 0


def _bouncy_world(params, rng, throws=10, q_true=0.0, edge_deg=1.0):
    """A 1-D world whose window's over-rotated edge is `edge_deg` past the
    planned impact (a bottle that bounces: the model's window is wider than
    the real one); release scatter 0.07 rad/s. Returns the falls per throw
    and the learner."""
    learner = ThrowLearner(params)
    d, _ = throw_frame_W(TARGET)
    falls = []
    for _ in range(throws):
        dw = learner.correction.dw_flip_rad_s
        e = params.impact_sensitivity_s * (-(q_true - dw) + rng.normal(0, 0.07))
        fell = e > math.radians(edge_deg)
        falls.append(fell)
        learner.update(seen(TARGET, 'fallen', fall=-d) if fell else seen(TARGET), TARGET, TARGET, impact_error_rad=e)
    return falls, learner


def _late_falls(params, **world):
    rng = np.random.default_rng(7)
    return np.mean([f for _ in range(300) for f in _bouncy_world(params, rng, **world)[0][5:]])


def test_falls_seen_with_the_impact_view_move_the_set_point_into_the_window():
    """Over 300 such worlds the set-point takes the falls of throws 6-10 from
    38 % to 21 % (measured); without it the spin estimate keeps the impact on
    the plan and more than a third of the late throws fall."""
    on, off = _late_falls(LearningParams()), _late_falls(LearningParams(fall_aim_step_rad_s=0.0))
    assert off > 0.3
    assert on < 0.65 * off


def test_falls_of_the_scatter_leave_the_set_point():
    """A window +-5 deg about the plan: the falls are the release scatter's
    (>= 5 deg off), beyond fall_aim_max_error_rad, so nothing changes."""
    p = LearningParams()
    rng = np.random.default_rng(5)
    learner = ThrowLearner(p)
    d, _ = throw_frame_W(TARGET)
    edge = math.radians(5.0)
    for _ in range(60):
        e = p.impact_sensitivity_s * (learner.correction.dw_flip_rad_s + rng.normal(0, 0.07))
        side = 1 if e > edge else -1 if e < -edge else 0
        obs = seen(TARGET, 'fallen', fall=-side * d) if side else seen(TARGET)
        learner.update(obs, TARGET, TARGET, impact_error_rad=e)
    assert learner.state['fall_aim_rad_s'] == 0.0
    assert any('kept (the scatter)' in h['flip'] for h in learner.state['history'])


def test_the_spin_estimate_does_not_undo_the_fall_set_point():
    p = LearningParams()
    rng = np.random.default_rng(3)
    falls, learner = _bouncy_world(p, rng, throws=40, q_true=0.1)
    st = learner.state
    assert st['fall_aim_rad_s'] < 0 and sum(falls) >= 1
    assert st['dw_flip_rad_s'] == pytest.approx(0.1, abs=0.06)          # the estimate is of q_true ...
    assert learner.correction.dw_flip_rad_s == pytest.approx(st['dw_flip_rad_s'] + st['fall_aim_rad_s'])


def test_fall_set_point_is_bounded_steps_back_and_needs_the_impact_view():
    p = LearningParams()
    d, _ = throw_frame_W(TARGET)
    lr = ThrowLearner(p)
    for _ in range(10):                      # ten over-rotated falls where the set-point put the impact
        at = p.impact_sensitivity_s * lr.state['fall_aim_rad_s']
        lr.update(seen(TARGET, 'fallen', fall=-d), TARGET, TARGET, impact_error_rad=at)
    assert lr.state['fall_aim_rad_s'] == pytest.approx(-p.max_fall_aim_rad_s)
    at = p.impact_sensitivity_s * lr.state['fall_aim_rad_s']
    lr.update(seen(TARGET, 'fallen', fall=-d), TARGET, TARGET, impact_error_rad=at + 0.08)   # 4.6 deg further
    assert lr.state['fall_aim_rad_s'] == pytest.approx(-p.max_fall_aim_rad_s)             # ... over: kept
    # the fall direction does not give the side: on the set-point's impact it is the over-rotated one
    lr.update(seen(TARGET, 'fallen', fall=d), TARGET, TARGET, impact_error_rad=at)
    assert lr.state['fall_aim_rad_s'] == pytest.approx(-p.max_fall_aim_rad_s)
    # seen 2.9 deg under-rotated of the set-point's impact: the under-rotated side
    lr.update(seen(TARGET, 'fallen', fall=d), TARGET, TARGET, impact_error_rad=at - 0.05)
    assert lr.state['fall_aim_rad_s'] == pytest.approx(-p.max_fall_aim_rad_s + p.fall_aim_step_rad_s)
    lr.update(seen(TARGET), TARGET, TARGET, impact_error_rad=0.0)                         # upright: no change
    assert lr.state['fall_aim_rad_s'] == pytest.approx(-p.max_fall_aim_rad_s + p.fall_aim_step_rad_s)
    blind = ThrowLearner(p)                  # no view before the impact: the sign steps, no set-point
    blind.update(seen(TARGET, 'fallen', fall=-d), TARGET, TARGET)
    assert blind.state['fall_aim_rad_s'] == 0.0
    assert blind.correction.dw_flip_rad_s == pytest.approx(-p.flip_step0_rad_s)


def test_a_state_file_saved_before_the_fall_set_point_loads(tmp_path):
    lr = ThrowLearner()
    lr.update(seen(TARGET + [0.03, 0, 0]), TARGET, TARGET, impact_error_rad=0.02)
    path = tmp_path / 'old.json'
    lr.save(str(path))
    data = json.loads(path.read_text())
    del data['state']['fall_aim_rad_s']
    del data['params']['fall_aim_step_rad_s'], data['params']['max_fall_aim_rad_s']
    path.write_text(json.dumps(data))
    back = ThrowLearner.load(str(path))
    assert back.correction == lr.correction and back.params.fall_aim_step_rad_s == LearningParams().fall_aim_step_rad_s
    data['state']['fall_aim_rad_s'] = float('nan')
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match='fall_aim_rad_s'):
        ThrowLearner.load(str(path))
