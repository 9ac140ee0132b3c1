"""The bottle's mass and COM height are parameters of the release and swing
NLPs: an identified bottle (another mass and COM height) reuses the nominal
bottle's NLPs, the swing's torques are the rigid-payload inverse dynamics of
that bottle, and the release holds that bottle's COM where it flies from."""
import numpy as np

from bottleflip_core.scenario import load_scenario
from bottleflip_planner.kinematics import CasadiKinematics, bottle_payload
from bottleflip_planner.payload_id import planning_scenario
from bottleflip_planner.planner_config import default_planner_config
from bottleflip_planner.release import arm_nlp
from bottleflip_planner.swing import swing_nlp as S

SC = load_scenario()


def _random_states(model, n, seed):
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    return [(rng.uniform(lo, hi), rng.uniform(-2, 2, 7), rng.uniform(-10, 10, 7)) for _ in range(n)]


def test_held_torques_are_the_payload_inverse_dynamics_of_each_bottle():
    X_GB = S.default_X_GB()
    opts = S.SwingOptions()
    base = S._problem(SC, X_GB, opts)
    other = planning_scenario(SC, SC.bottle.mass_kg * 1.1, SC.bottle.com_z_m + 0.006)
    view = S._problem(other, X_GB, opts)
    assert isinstance(view, S._BottleProblem) and view.solver is base.solver   # no second NLP
    for sc, prob in ((SC, base), (other, view)):
        rnea_b = CasadiKinematics(prob.model, bottle_payload(sc, X_GB)).inverse_dynamics()
        for q, qd, qdd in _random_states(prob.model, 5, 3):
            tau_b, tau_f, _ = (np.asarray(v).ravel() for v in prob.check_fn(q, qd, qdd))
            ref = np.asarray(rnea_b(q, qd, qdd)).ravel()
            assert np.abs(tau_b - ref).max() < 1e-8 * max(1.0, np.abs(ref).max()), (tau_b, ref)
    # the two bottles load the arm differently (a 10 % heavier bottle, COM 6 mm higher)
    q, qd, qdd = _random_states(base.model, 1, 4)[0]
    assert np.abs(np.asarray(base.check_fn(q, qd, qdd)[0]) - np.asarray(view.check_fn(q, qd, qdd)[0])).max() > 0.01


def test_an_identified_bottle_plans_with_its_own_mass_in_the_nlp_parameters():
    X_GB = S.default_X_GB()
    other = planning_scenario(SC, 0.52, 0.034)
    view = S._problem(other, X_GB, S.SwingOptions())
    par = view.params(np.zeros(7), np.eye(4), np.zeros(3), np.zeros(3), np.zeros((2, 3)), np.zeros(4))
    assert par.shape == (view.np_,) and np.allclose(par[-2:], [0.52, 0.034])
    assert abs(view.m_b - 0.52) < 1e-12 and abs(view.p_Bcm[2] - 0.034) < 1e-12


def test_an_identified_bottle_shares_the_release_nlp_and_flies_from_its_own_com():
    cfg = default_planner_config()
    opts = cfg.release_call_options(cfg.attempts[0])
    target = np.array([2.1, 0.2, 0.0])
    nominal = arm_nlp.plan_release_arm(SC, target, 1, options=opts)
    n_nlps = len(arm_nlp._SOLVERS)
    c = SC.bottle.com_z_m + 0.005
    other = planning_scenario(SC, SC.bottle.mass_kg * 0.92, c)
    rs = arm_nlp.plan_release_arm(other, target, 1, options=opts)
    assert len(arm_nlp._SOLVERS) == n_nlps            # no NLP built for the other bottle
    tcp_B = []
    for r, com in ((nominal, SC.bottle.com_z_m), (rs, c)):
        X_WB = r.X_WB
        assert np.allclose(X_WB[:3, :3] @ [0.0, 0.0, com] + X_WB[:3, 3], r.p_WBcm, atol=1e-6)
        tcp_B.append(X_WB[:3, :3].T @ (r.meta['p_WG'] - X_WB[:3, 3]))
    # the TCP the arm is planned to hold is on the cap, where the grasp puts it, for either
    # COM (the NLP's TCP-to-COM lever is the bottle's own)
    X_GB = S.default_X_GB()
    p_B_tcp = X_GB[:3, :3].T @ -X_GB[:3, 3]          # the TCP in B (on the cap, 0.18 m up the axis)
    for t in tcp_B:
        assert np.allclose(t, p_B_tcp, atol=1e-5), (t, p_B_tcp)
    # a 5 mm higher COM moves the release's COM by millimetres, not more
    assert 1e-4 < np.linalg.norm(rs.p_WBcm - nominal.p_WBcm) < 0.05


def test_a_new_bottle_starts_from_the_first_bottles_releases():
    """An identified bottle's release to a target the nominal bottle has solved
    starts from the nominal's solutions (release.arm_nlp warm_start_from_first_bottle):
    its release configuration stays the nominal's, a few hundredths of a rad
    away. Its own canonical warm-up found optima ~3 rad away in joint space,
    releases the swing then often could not reach (bench/results/identified_release.json).
    The nominal bottle's library is read, not written."""
    cfg = default_planner_config()
    opts = cfg.release_call_options(cfg.attempts[0])
    target = np.array([2.05, -0.45, 0.0])
    nominal = arm_nlp.plan_release_arm(SC, target, 1, options=opts)
    libs = {k: len(v) for e in arm_nlp._SOLVERS.values() for k, v in e['warm'].items()}
    for m, c in ((0.45, 0.024), (0.55, 0.036)):
        rs = arm_nlp.plan_release_arm(planning_scenario(SC, m, c), target, 1, options=opts)
        dq = np.abs(np.asarray(rs.meta['q_release']) - np.asarray(nominal.meta['q_release'])).max()
        assert dq < 0.3, (m, c, dq)
    after = {k: len(v) for e in arm_nlp._SOLVERS.values() for k, v in e['warm'].items() if k in libs}
    assert after == libs
