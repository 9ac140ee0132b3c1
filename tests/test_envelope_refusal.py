"""Targets outside the planner's measured envelope, across real planner
processes: /plan_release refuses them before any release solve, naming the
reachable interval and the nearest reachable distance at that azimuth and
height, /plan_throw those the physical bound rules out; a target inside is
still planned. (Speed is
bench/build_envelope.py's and the report's business: no timed asserts.)"""
import math

import numpy as np
import pytest

from bottleflip_core.scenario import load_scenario
from bottleflip_planner.envelope import load_envelope, packaged_dir
from bottleflip_planner.planner_config import default_planner_config


def _target(req, x, y=0.0, z=0.0):
    req.target.header.frame_id = 'world'
    req.target.pose.position.x, req.target.pose.position.y, req.target.pose.position.z = x, y, z
    req.target.pose.orientation.w = 1.0
    req.flips = 1
    return req


@pytest.fixture(scope='module')
def planner(ros_module):
    ros_module.start_node('bottleflip_planner', 'planner_node', {'warm_up': False}, name='planner7')
    ros_module.wait_for_service('/plan_release', timeout=120)
    return ros_module


def test_outside_target_refused_with_the_nearest_distance(planner):
    from bottleflip_interfaces.srv import PlanRelease, PlanThrow
    table, msg = load_envelope(load_scenario(), default_planner_config(), [packaged_dir()])
    assert table is not None, msg
    lo, hi = table.interval(0.0, 0.0)
    # /plan_throw tries more release settings than the table's (its first attempt): it is refused
    # only where the physical bound stored with the table rules a target out for every setting
    resp = planner.call(PlanThrow, '/plan_throw', _target(PlanThrow.Request(), 3.9, 0.0, 0.2), timeout=120)
    assert resp.success is False
    assert '3.90 m at azimuth 0 deg, platform height 0.20 m is beyond what any one-flip release' in resp.message, \
        resp.message
    assert 'nearest possible:' in resp.message, resp.message
    resp = planner.call(PlanRelease, '/plan_release', _target(PlanRelease.Request(), 3.9, 0.0, -0.2), timeout=120)
    assert resp.success is False
    assert '3.90 m at azimuth 0 deg, platform height -0.20 m is beyond the reachable' in resp.message, \
        resp.message
    assert 'nearest reachable:' in resp.message, resp.message
    # the nearest reachable distance named is one the release stage reaches: planned
    # (z -0.2 joins the cells at -0.3 and 0: the farther edge of the two)
    nearest = float(resp.message.split('nearest reachable:')[1].split('m')[0])
    hi = max(table.interval(h, 0.0)[1] for h in (-0.3, 0.0))
    assert hi - 0.01 <= nearest <= hi
    resp = planner.call(PlanRelease, '/plan_release', _target(PlanRelease.Request(), nearest, 0.0, -0.2),
                        timeout=180)
    assert resp.success is True, resp.message
    # too close at z 0: refused, naming the near edge
    if table.cells[(0.0, 0.0)].lo_out >= 1.0:
        resp = planner.call(PlanRelease, '/plan_release', _target(PlanRelease.Request(), 1.0), timeout=120)
        assert resp.success is False and 'closer than the reachable' in resp.message, resp.message
        assert f'nearest reachable: {math.ceil(lo * 100 - 1e-6) / 100:.2f} m' in resp.message, resp.message
    for p in planner.procs:
        assert p.alive(), f'{p.name} died'


def test_whole_throw_refusals_name_the_whole_throws_reach(planner):
    """A target the release stage reaches but no whole throw (release and swing, every
    attempt) does: /plan_throw refuses it, naming the nearest distance the whole throw
    reaches, without running the NLPs; /plan_release refuses it only with whole_throw
    (the executive's target check) and plans its release without."""
    from bottleflip_interfaces.srv import PlanRelease, PlanThrow
    from bottleflip_planner.envelope import THROW_DIR, package_data_dir
    sc, cfg = load_scenario(), default_planner_config()
    table, msg = load_envelope(sc, cfg, [package_data_dir(THROW_DIR)], stage='throw')
    assert table is not None, msg
    release, _ = load_envelope(sc, cfg, [packaged_dir()])
    cell, rcell = table.cells[(0.0, 0.0)], release.cells[(0.0, 0.0)]
    assert cell.lo is not None and rcell.lo < cell.lo_out, (cell, rcell)
    d = round(max(rcell.lo, min(cell.lo_out, 0.5 * (rcell.lo + cell.lo))), 3)
    d = min(d, cell.lo_out)
    resp = planner.call(PlanThrow, '/plan_throw', _target(PlanThrow.Request(), d), timeout=120)
    assert resp.success is False
    assert f"{d:.2f} m at azimuth 0 deg, platform height 0.00 m is closer than the whole throw's reachable" \
        in resp.message, resp.message
    assert f'nearest reachable: {math.ceil(cell.lo * 100 - 1e-6) / 100:.2f} m' in resp.message, resp.message
    req = _target(PlanRelease.Request(), d)
    req.whole_throw = True
    resp = planner.call(PlanRelease, '/plan_release', req, timeout=120)
    assert resp.success is False and "whole throw's reachable" in resp.message, resp.message
    resp = planner.call(PlanRelease, '/plan_release', _target(PlanRelease.Request(), d), timeout=180)
    assert resp.success is True, resp.message
    for p in planner.procs:
        assert p.alive(), f'{p.name} died'


def test_iiwa14_refuses_where_it_reaches_nothing(ros):
    """A planner on the iiwa 14 profile (its own domain): a height where the
    table reached nothing is refused, naming the profile."""
    from bottleflip_interfaces.srv import PlanRelease
    sc = load_scenario().with_profile('iiwa14')
    table, msg = load_envelope(sc, default_planner_config(), [packaged_dir()])
    assert table is not None, msg
    empty = [(h, a) for (h, a), c in table.cells.items() if c.lo is None and a == 0.0]
    assert empty, 'the iiwa 14 table reaches every height at azimuth 0'
    h = empty[-1][0]
    ros.start_node('bottleflip_planner', 'planner_node', {'warm_up': False, 'robot_profile': 'iiwa14'},
                          name='planner14')
    ros.wait_for_service('/plan_release', timeout=120)
    resp = ros.call(PlanRelease, '/plan_release', _target(PlanRelease.Request(), 2.0, 0.0, h), timeout=120)
    assert resp.success is False
    assert 'no one-flip throw the planner reaches' in resp.message and 'iiwa14' in resp.message, resp.message
    assert np.isfinite(h)
