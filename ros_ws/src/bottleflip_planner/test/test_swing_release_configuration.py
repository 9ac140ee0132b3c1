"""The swing's release configuration (issue 15): 'local' (the release NLP's
configuration refined locally, SwingOptions.release_configuration_search =
False) finds configurations that hold the commanded release exactly and need
no more joint velocity than the global search's, in a fraction of its time;
the dense check samples the trajectory exactly as JointTrajectoryData.sample."""
import time
from dataclasses import replace

import numpy as np
import pytest

from bottleflip_core import robot_model as rm
from bottleflip_core.scenario import load_scenario
from bottleflip_core.trajectory import JointTrajectoryData
from bottleflip_planner.planner_config import default_planner_config
from bottleflip_planner.planner_services import default_start
from bottleflip_planner.release import commanded_release, plan_release_arm
from bottleflip_planner.swing import swing_nlp as S

SC = load_scenario()
CFG = default_planner_config()
# Targets inside the envelope where whole throws were verified (2.0-3.0 m), three azimuths, two heights.
TARGETS = ([2.1, 0.3, 0.0], [1.7, -1.5, -0.3], [0.9, 2.3, -0.15])


@pytest.fixture(scope='module')
def setup():
    start = default_start(SC)
    opts_local = replace(S.SwingOptions(velocity_fraction=0.975), release_configuration_search=False)
    problem = S._problem(SC, start.X_GB, opts_local)
    rels = [commanded_release(plan_release_arm(SC, np.array(t), 1, options={
        **CFG.attempts[0].release_options(), 'release_residual': CFG.release_residual,
        'target_limits': CFG.targets}), CFG.release_residual) for t in TARGETS]
    return start, opts_local, problem, rels


def test_local_configuration_holds_the_release_with_no_more_velocity_than_the_search(setup):
    start, opts_local, p, rels = setup
    opts_search = replace(opts_local, release_configuration_search=True)
    t_local = t_search = 0.0
    for rel in rels:
        t0 = time.perf_counter()
        local = S._release_candidates(p, start.q, rel, start.X_GB, opts_local, SC.home_q)
        t1 = time.perf_counter()
        search = S._release_candidates(p, start.q, rel, start.X_GB, opts_search, SC.home_q)
        t2 = time.perf_counter()
        t_local += t1 - t0
        t_search += t2 - t1
        assert local and search
        best = local[0]
        X_WG, v, w = rm.tcp_state(rm.pinocchio_model(SC), best[7], best[8])
        # the candidate holds the release it names exactly (pose 1e-6, twist 1e-6)
        assert np.abs(X_WG - best[4]).max() < 1e-6
        assert np.abs(v - best[5]).max() < 1e-6 and np.abs(w - best[6]).max() < 1e-6
        # and needs no more of the joint velocity limits than the global search's best (1 % slack)
        assert best[1] <= min(c[1] for c in search) + 0.01
        # joints inside the URDF limits with the planner's margin
        assert np.all(best[7] > p.qlo + opts_local.position_margin_rad)
        assert np.all(best[7] < p.qhi - opts_local.position_margin_rad)
    # measured here: ~0.1-0.3 s against 0.5-1.3 s per release (not a timed assert: both on the same machine)
    print(f'local {t_local / len(rels):.3f} s, search {t_search / len(rels):.3f} s per release')


def test_vectorised_sampling_equals_trajectory_sample():
    rng = np.random.default_rng(3)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.02, 0.08, 12))])
    n = len(t)
    q, qd, qdd = rng.normal(size=(n, 7)), rng.normal(size=(n, 7)), rng.normal(size=(n, 7))
    qd[0] = qdd[0] = 0.0
    traj = JointTrajectoryData([f'j{i}' for i in range(7)], t, q, qd, qdd)
    ts = np.unique(np.concatenate([np.arange(0.0, traj.duration + 1e-12, 0.002), t]))
    Q, QD, QDD = S.sample_knots(traj, ts)
    for i, tt in enumerate(ts):
        a, b, c = traj.sample(float(tt))
        assert np.abs(Q[i] - a).max() < 1e-12 and np.abs(QD[i] - b).max() < 1e-9 and np.abs(QDD[i] - c).max() < 1e-7


def test_new_height_warm_started_from_the_nearest_one_plans_a_valid_release():
    """throw.release_warm_start_other_heights: a platform height new to the
    release NLP starts from the nearest solved height's solutions; the release
    still reaches the target within the joint velocity fraction, and its free
    flight puts the COM at the platform height after flight_time."""
    cfg = replace(CFG, release_warm_start_other_heights=True)
    opts = cfg.release_call_options(cfg.attempts[0])
    assert opts['warm_start_other_heights'] is True
    assert 'warm_start_other_heights' not in CFG.release_call_options(CFG.attempts[0])
    plan_release_arm(SC, np.array([2.0, 0.0, 0.0]), 1, options=opts)
    for tgt in ([2.2, 0.4, -0.17], [1.6, -1.0, -0.28], [3.0, 0.2, -0.05]):
        rs = plan_release_arm(SC, np.array(tgt), 1, options=opts)
        assert np.linalg.norm(np.asarray(rs.landing_point) - tgt) < 1e-3
        assert rs.meta['joint_velocity_ratio'] <= cfg.attempts[0].release_velocity_fraction + 1e-6
        T = rs.flight_time
        z_cm = rs.p_WBcm[2] + rs.v_WBcm[2] * T - 0.5 * SC.sim.gravity_m_s2 * T * T
        # the COM at impact sits between 0 and the bottle's half diagonal above the platform
        assert tgt[2] < z_cm < tgt[2] + 0.2
