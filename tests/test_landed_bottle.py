"""Landed-bottle perception from the scene camera against ground truth, on
100 landings made by physics (bench/tools/landings.py: upright and lying on
the platform, dropped at its edge, upright and lying on the floor around
it), rendered with depth noise. No ROS: the simulator and the perception
module in one process; the perception sees the depth image, the camera's
scenario pose and the known scene, never the bottle pose.

Bounds (measured with bench/bench_landed_bottle.py, bench/results/landed_bottle.json):
see the asserts; each is a stated bound on a measured quantity."""
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'bench'))
from bench_landed_bottle import run, summarize  # noqa: E402  (bench/, shares the scoring)


@pytest.fixture(scope='module')
def landings():
    rows = run(100, seed=7)
    return rows, summarize(rows)


def test_on_platform_landings_are_found_and_judged(landings):
    rows, s = landings
    on = [r for r in rows if r['true_on_platform']]      # the truth decides (a lying bottle may roll off)
    assert len(on) >= 25            # 28 with seed 7 (a lying bottle's base is often over the edge)
    # every bottle resting on the platform top is found, its upright / fallen verdict right
    assert all(r['status'] == r['true_status'] for r in on), [r['message'] for r in on
                                                               if r['status'] != r['true_status']]
    assert all(r['on_platform'] for r in on)
    pe = np.array([r['position_error_m'] for r in on])
    te = np.array([r['tilt_error_deg'] for r in on])
    assert np.percentile(pe, 95) < 0.006 and pe.max() < 0.012      # base centre, m
    assert np.percentile(te, 95) < 2.0 and te.max() < 4.0          # tilt, deg
    fe = [r['fall_direction_error_deg'] for r in on if 'fall_direction_error_deg' in r]
    assert len(fe) >= 5 and max(fe) < 10.0                          # the way it fell, deg


def test_all_landings_verdicts_and_uncertainty(landings):
    rows, s = landings
    a = s['all']
    assert a['n'] == 100
    # a bottle on the floor hidden behind the platform (or out of view) is 'not_found', never a wrong pose
    assert a['found'] >= 85
    assert all(not r['true_on_platform'] for r in rows if r['status'] == 'not_found')
    found = [r for r in rows if 'position_error_m' in r]
    assert all(r['status'] == r['true_status'] for r in found)
    assert all(r['on_platform'] == r['true_on_platform'] for r in found)
    # the reported position sd covers the error: >= 90 % within 3 sd (off the platform a lying
    # bottle's ends can be confused: up to 0.15 m, with an sd that does not cover it)
    assert a['within_3sd'] >= 0.9
