"""The /plan_throw fast path (plan_library.py, issue 15): rotation symmetry of
library throws, the deformation onto a new release state, refusal of stale or
corrupted libraries, and the fallback to the NLP when the deformation fails."""
import copy
import json
import math
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from bottleflip_core import robot_model as rm
from bottleflip_core.scenario import load_scenario
from bottleflip_planner import plan_library as PL
from bottleflip_planner import throw_planner as TP
from bottleflip_planner.planner_config import default_planner_config
from bottleflip_planner.planner_services import default_start
from bottleflip_planner.release import commanded_release
from bottleflip_planner.swing import SwingOptions
from bottleflip_planner.swing.swing_nlp import swing_problem, tcp_release_target, verify_swing


@pytest.fixture(scope='module')
def setup():
    sc = load_scenario()
    cfg = default_planner_config()
    lib, msg = PL.load_library(sc, cfg)
    assert lib is not None, msg
    return sc, cfg, lib, default_start(sc)


def test_packaged_library_is_current_and_covers_the_envelope(setup):
    sc, cfg, lib, _ = setup
    assert lib.key == PL.library_key(sc, cfg)
    d0, d1 = lib.distance_range
    assert d0 <= 2.0 and d1 >= 2.25, (d0, d1)
    # the campaign region (2.0-2.3 m, platform height 0) and both other heights have throws
    assert {e.height_m for e in lib.entries} == {0.0, -0.15, -0.3}
    assert len(lib.entries) >= 10


def test_rotated_library_throw_releases_the_rotated_state(setup):
    """Joint 1 turned by psi turns the release TCP pose and twist by Rz(psi)."""
    sc, _, lib, _ = setup
    model = rm.pinocchio_model(sc)
    for e in lib.entries[::7]:
        X, v, w = rm.tcp_state(model, e.q[e.k_release], e.qd[e.k_release])
        # the stored state is the one the knot produces (the NLP's release, 1e-6)
        assert np.abs(X - e.X_WG).max() < 1e-5 and np.abs(v - e.v_WG).max() < 1e-4
        for psi in (-1.4, -0.5, 0.7, 1.5):
            Q, QD, _, X_t, v_t, w_t = PL.turned_entry(e, psi)
            X2, v2, w2 = rm.tcp_state(model, Q[e.k_release], QD[e.k_release])
            R = PL.rot_z4(psi)
            assert np.abs(X2 - R @ X).max() < 1e-9
            assert np.abs(v2 - R[:3, :3] @ v).max() < 1e-9 and np.abs(w2 - R[:3, :3] @ w).max() < 1e-9
            assert np.abs(X2 - X_t).max() < 1e-5


def test_deform_keeps_rest_ends_and_the_release_knot():
    t = np.linspace(0, 1.5, 16)
    rng = np.random.default_rng(0)
    Q, QD, QDD = rng.normal(size=(16, 7)), rng.normal(size=(16, 7)), rng.normal(size=(16, 7))
    QD[0] = QDD[0] = QD[-1] = QDD[-1] = 0
    q0, qr, qdr, qddr = (rng.normal(size=7) for _ in range(4))
    Qd, QDd, QDDd = PL.deform(t, Q, QD, QDD, 10, q0, qr, qdr, qddr)
    assert np.abs(Qd[0] - q0).max() < 1e-12 and np.abs(QDd[0]).max() == 0 and np.abs(QDDd[0]).max() == 0
    assert np.abs(QDd[-1]).max() == 0 and np.abs(QDDd[-1]).max() == 0
    assert np.abs(Qd[10] - qr).max() < 1e-12 and np.abs(QDd[10] - qdr).max() < 1e-12
    # away from the ends the correction is smooth: a knot moves by no more than the
    # largest boundary correction (quintic blends, no overshoot beyond 2x)
    corr = np.abs(Qd[1:10] - Q[1:10]).max()
    assert corr <= 2.0 * max(np.abs(q0 - Q[0]).max(), np.abs(qr - Q[10]).max()) + 0.5 * np.abs(qdr - QD[10]).max()


@pytest.mark.parametrize('target', [(2.3, 65.0, -0.02), (2.2, -20.0, -0.2), (2.22, 30.0, -0.12)])
def test_fast_plan_between_grid_points_matches_the_release_and_passes_every_check(setup, target):
    sc, cfg, lib, st = setup
    D, az, z = target
    psi = math.radians(az)
    p = np.array([D * math.cos(psi), D * math.sin(psi), z])
    rs, sw, info = PL.fast_plan_throw(lib, sc, p, 1, st.q, st.X_GB, cfg)
    d = sw.diagnostics
    assert d['fast_path'] is True
    # the release TCP state the trajectory reaches is the one the release asks for
    rel = replace(commanded_release(rs, cfg.release_residual), X_WB=sw.X_WB_release)
    X_WG, v, w = tcp_release_target(rel, st.X_GB)
    q, qd, _ = sw.traj.sample(sw.t_release)
    X, v2, w2 = rm.tcp_state(rm.pinocchio_model(sc), q, qd)
    o = SwingOptions()
    assert np.linalg.norm(X[:3, 3] - X_WG[:3, 3]) < o.release_pos_tol_m
    assert np.linalg.norm(pin.log3(X[:3, :3].T @ X_WG[:3, :3])) < o.release_rot_tol_rad
    assert np.linalg.norm(v2 - v) < o.release_vel_tol and np.linalg.norm(w2 - w) < o.release_vel_tol
    # the dense check's limits, re-verified here from its diagnostics
    assert d['max_velocity_ratio'] <= 1.001 and d['max_acceleration_ratio'] <= 1.001
    assert d['max_torque_ratio'] <= 1.001 and d['max_grasp_ratio'] <= 1 / 1.5 + 1e-3
    assert d['min_clearance_m'] >= 0.028 and d['min_flight_clearance_m'] >= 0.0
    assert d['min_position_margin_rad'] >= 0.0
    # the trajectory starts at rest at q_start and ends at rest
    assert np.abs(sw.traj.q[0] - st.q).max() < 1e-9 and np.abs(sw.traj.qd[[0, -1]]).max() == 0


def test_verify_swing_rejects_a_trajectory_beyond_the_limits(setup):
    sc, cfg, lib, st = setup
    e = lib.entries[len(lib.entries) // 2]
    opts = SwingOptions(velocity_fraction=cfg.attempts[0].swing_velocity_fraction)
    prob = swing_problem(sc, st.X_GB, opts)
    from bottleflip_core.trajectory import JointTrajectoryData
    from bottleflip_core.scenario import ARM_JOINT_NAMES
    from bottleflip_core.release_state import ReleaseState
    # the same knots played 10 % faster: velocities x1.1, accelerations x1.21
    tr = JointTrajectoryData(list(ARM_JOINT_NAMES), e.t / 1.1, e.q, e.qd * 1.1, e.qdd * 1.21)
    X_WB = e.X_WG @ st.X_GB
    p_cm = X_WB[:3, :3] @ np.array([0.0, 0.0, sc.bottle.com_z_m]) + X_WB[:3, 3]
    rel = ReleaseState(X_WB=X_WB, w_WB=e.w_WG, v_WBcm=e.v_WG + np.cross(e.w_WG, p_cm - e.X_WG[:3, 3]),
                       p_WBcm=p_cm, flight_time=0.8)
    res, bad = verify_swing(prob, tr, float(tr.t[e.k_release]), rel, e.X_WG, e.v_WG, e.w_WG, opts)
    names = {n for n, _ in bad}
    assert 'joint velocity limit' in names and res['max_velocity_ratio'] > 1.04
    assert 'release velocity' in names          # the twist at release is 10 % off


def _raw(lib):
    return {'format': PL.FORMAT, 'key': lib.key, 'profile': lib.profile, 'meta': lib.meta,
            'entries': [e.to_dict() for e in lib.entries],
            'checksum': PL.entries_checksum([e.to_dict() for e in lib.entries])}


def test_corrupted_and_stale_libraries_are_refused(setup, tmp_path):
    sc, cfg, lib, _ = setup
    raw = _raw(lib)
    assert len(PL.parse_library(copy.deepcopy(raw), lib.key).entries) == len(lib.entries)
    bad = copy.deepcopy(raw)
    bad['entries'][3]['q'][5][1] += 1e-3
    with pytest.raises(ValueError, match='corrupted'):
        PL.parse_library(bad, lib.key)
    with pytest.raises(ValueError, match='stale'):
        PL.parse_library(copy.deepcopy(raw), 'x' * 20)
    # a file under this profile's name with another key: refused with the reason, no library
    stale = dict(raw, key='0' * 20)
    (tmp_path / f'{sc.profile_name}-{"0" * 20}.json').write_text(json.dumps(stale))
    got, msg = PL.load_library(sc, cfg, [str(tmp_path)])
    assert got is None and 'stale' in msg and 'fast path is off' in msg
    # the right name, corrupted content
    bad['key'] = lib.key
    (tmp_path / PL.library_file_name(sc, lib.key)).write_text(json.dumps(bad))
    got, msg = PL.load_library(sc, cfg, [str(tmp_path)])
    assert got is None and 'corrupted' in msg
    # another planner setting is another key
    assert PL.library_key(sc, replace(cfg, release_residual=replace(cfg.release_residual, dv_up_m_s=0.0))) != lib.key


def test_a_failed_deformation_raises_and_plan_throw_falls_back_to_the_nlp(setup, monkeypatch):
    sc, cfg, lib, st = setup
    # a library whose only throw is played 15 % faster: no deformation of it passes
    e = lib.entries[len(lib.entries) // 2]
    fast = replace(e, t=e.t / 1.15, qd=e.qd * 1.15, qdd=e.qdd * 1.15**2)
    broken = PL.PlanLibrary(lib.key, lib.profile, [fast], dict(lib.meta))
    p = np.array([e.distance_m, 0.0, e.height_m])
    with pytest.raises(PL.FastPathFailed, match='limit'):
        PL.fast_plan_throw(broken, sc, p, 1, st.q, st.X_GB, cfg)
    monkeypatch.setattr(PL, 'library_for', lambda scenario, config: (broken, 'test'))
    plan = TP.plan_throw(sc, p, 1, st.q, st.X_GB, replace(cfg, plan_library=True))
    assert plan.info['path'] == 'nlp'
    assert 'limit' in plan.info['fast_path_failed']
    assert plan.swing.diagnostics['max_velocity_ratio'] <= 1.001
    # the same target with the packaged library: the fast path
    monkeypatch.setattr(PL, 'library_for', lambda scenario, config: (lib, 'test'))
    plan = TP.plan_throw(sc, p, 1, st.q, st.X_GB, replace(cfg, plan_library=True))
    assert plan.info['path'] == 'library' and plan.info['solve_time'] < plan.info['release_solve_time'] + 5.0
