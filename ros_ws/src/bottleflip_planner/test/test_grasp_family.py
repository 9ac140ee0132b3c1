"""The grasp family (grasp/grasp_family.py): the pose of a tilted grasp, its
geometry, and the tilts the fingers allow, against answers computed here
another way."""
import math

import numpy as np
import pytest

from bottleflip_core.scenario import load_scenario
from bottleflip_planner.grasp import grasp_family as GF
from bottleflip_planner.swing import default_X_GB
from bottleflip_planner.swing.grasp_wrench import GraspCapacity, grasp_utilisation


@pytest.fixture(scope='module')
def bottle():
    return load_scenario().bottle


def test_the_untilted_cap_site_is_the_planners_top_down_grasp():
    assert np.allclose(GF.X_GB(GF.GraspSite('cap', 0.18, 0.0)), default_X_GB(), atol=1e-12)


@pytest.mark.parametrize('h, tilt_deg', [(0.18, 0.0), (0.185, 48.0), (0.185, -75.0), (0.09, 90.0)])
def test_site_of_inverts_X_GB(h, tilt_deg):
    X = GF.X_GB(GF.GraspSite('cap', h, math.radians(tilt_deg)))
    got_h, got_tilt = GF.site_of(X)
    assert got_h == pytest.approx(h, abs=1e-12)
    assert got_tilt == pytest.approx(math.radians(tilt_deg), abs=1e-12)
    # the TCP lies on the bottle axis at height h: X_GB^-1 origin = (0, 0, h) in B
    p_BG = np.linalg.inv(X)[:3, 3]
    assert np.allclose(p_BG, [0.0, 0.0, h], atol=1e-12)
    # the pad normal x_G is perpendicular to the bottle axis, the flip axis is y_B
    R = X[:3, :3]
    assert abs(R[0, 2]) < 1e-12
    assert np.allclose(R[:, 1], GF.flip_axis_G(math.radians(tilt_deg)), atol=1e-12)
    assert np.allclose(R[:, 2], GF.bottle_axis_G(math.radians(tilt_deg)), atol=1e-12)


def _finger_neck_distance(bottle, h, tilt):
    """Exact distance from the closed left finger box to the neck sphere
    (the sphere centre clamped into the box), for the cap site (h, tilt)."""
    X = GF.X_GB(GF.GraspSite('cap', h, tilt))
    c_G = X[:3, :3] @ np.array([0.0, 0.0, bottle.neck_z_m]) + X[:3, 3]
    best = math.inf
    for name, c, half in GF.gripper_boxes_G(bottle.cap_radius_m):
        if name == 'palm':
            continue
        nearest = np.clip(c_G, c - half, c + half)
        best = min(best, float(np.linalg.norm(c_G - nearest)) - bottle.neck_radius_m)
    return best


def test_the_cap_tilt_range_is_where_the_fingers_meet_the_neck(bottle):
    lo, hi = GF.tilt_range(bottle, 'cap', 0.18)
    assert lo == pytest.approx(-hi, abs=1e-9)             # the fingers are symmetric
    # the exact box-sphere distance crosses the touch tolerance between hi and one scan step past it
    step = math.radians(0.5)
    assert _finger_neck_distance(bottle, 0.18, hi) >= -GF.TOUCH_TOL_M - 1e-4
    assert _finger_neck_distance(bottle, 0.18, hi + 2 * step) < -GF.TOUCH_TOL_M
    assert math.radians(10.0) < hi < math.radians(30.0)


def test_a_grasp_too_low_on_the_cap_cuts_the_neck(bottle):
    # TCP 5 mm lower: the finger tips at z_B 0.165 m, inside the neck sphere (its surface at the
    # pad face x = r_cap is at 0.14 + sqrt(0.03^2 - 0.01^2) = 0.168 m)
    c = GF.clearance(bottle, GF.GraspSite('cap', 0.175, 0.0))
    assert not c['ok']
    assert c['fingers_m'] < -1e-3
    assert _finger_neck_distance(bottle, 0.175, 0.0) < -1e-3


def test_contact_length_of_the_top_down_cap_grasp(bottle):
    # fingers end 10 mm beyond the TCP (z_B 0.17 m), the cap top is at 0.19 m: 20 mm of contact
    assert GF.contact_length(bottle, GF.GraspSite('cap', 0.18, 0.0)) == pytest.approx(0.020, abs=2e-4)
    # a side grasp of the cap: the finger's 20 mm depth across the cap's axis, clipped by the top
    side = GF.contact_length(bottle, GF.GraspSite('cap', 0.185, math.pi / 2))
    assert side == pytest.approx(0.015, abs=2e-4)


def test_a_body_grasp_that_reaches_below_the_base_is_refused(bottle):
    # TCP 20 mm above the base, approaching from the side: the palm's 50 mm height reaches below
    c = GF.clearance(bottle, GF.GraspSite('body', 0.02, math.pi / 2))
    assert c['platform_m'] < GF.PLATFORM_CLEARANCE_M
    assert not c['ok']
    assert GF.clearance(bottle, GF.GraspSite('body', 0.07, math.pi / 2))['ok']


def test_bad_sites_are_errors():
    with pytest.raises(ValueError, match='kind'):
        GF.GraspSite('neck', 0.1)
    with pytest.raises(ValueError, match='tilt_rad'):
        GF.GraspSite('cap', 0.18, float('nan'))


def test_the_tilted_capacity_holds_the_flip_by_pressure():
    sc = load_scenario()
    tilt = math.radians(48.0)
    X = GF.X_GB(GF.GraspSite('cap', 0.185, tilt))
    cap = GraspCapacity.from_scenario(sc, X)
    L = GF.contact_length(sc.bottle, GF.GraspSite('cap', 0.185, tilt))
    assert cap.pitch_y_nm == pytest.approx(sc.gripper.grip_force_n * L)
    # a torque about the flip axis y_B uses the pressure-borne capacity only
    u = grasp_utilisation(np.zeros(3), 0.5 * GF.flip_axis_G(tilt), cap)
    assert u[0] == pytest.approx(0.0, abs=1e-12)
    assert u[2] == pytest.approx(0.5 / cap.pitch_y_nm)
    # a torque about the pad normal x_G is the friction-borne twist
    u = grasp_utilisation(np.zeros(3), np.array([0.2, 0.0, 0.0]), cap)
    assert u[0] == pytest.approx(0.2 / cap.twist_x_nm)
    assert u[2] == pytest.approx(0.0, abs=1e-12)
    # the top-down grasp is the model as it was: C = G
    assert GraspCapacity.from_scenario(sc, default_X_GB()).R_GC is None


def test_the_tilt_leans_to_the_targets_side():
    t = math.radians(48.0)
    assert GF.tilt_for_target(t, (2.0, -0.5, 0.0)) == pytest.approx(t)
    assert GF.tilt_for_target(-t, (2.0, -0.5, 0.0)) == pytest.approx(t)
    assert GF.tilt_for_target(t, (2.0, 0.5, 0.0)) == pytest.approx(-t)
    assert GF.tilt_for_target(t, (2.0, 0.0, 0.0)) == pytest.approx(t)      # azimuth 0: as at negative
