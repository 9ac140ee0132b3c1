"""Which parallel-jaw grasps of the bottle exist: the grasp family, its
geometry, and the tilts the gripper can take at each grasp site.

No ROS import. Units SI. Frames: G = gripper_tcp (x_G closing direction,
z_G approach, robot_model), B = bottle (origin at the base-disc centre, z_B
towards the cap).

A two-pad grasp of a cylinder of the bottle (the cap or the body) touches it
along a line of the cylinder's side, so the pad normal x_G is perpendicular to
the bottle axis z_B. What is left free is

* the site: the TCP's height h on the bottle axis (z_B = h), and
* the tilt beta: the turn of the gripper about the pad normal x_G. beta = 0
  is the top-down grasp (z_B = -z_G, the planner's cap grasp, X_GB =
  (R = diag(1, -1, -1), p = (0, 0, h))); beta = +-90 deg approaches from the
  side, the bottle axis along +-y_G.

    R_GB(beta) = R_x(beta) diag(1, -1, -1),   p_GB = h R_x(beta) e_z

The flip a thrown bottle needs is a turn about an axis perpendicular to its
own axis. The pads hold such a turn by their normal pressure only when the
turn is about x_G x z_B (the bottle tilts against the pad faces, whose
pressure shifts along the contact line): that is the bottle's y_B axis for
every (h, beta), in G  y_B = -R_x(beta) e_y. A turn about x_G itself is held
by the pads' torsional friction alone, about mu N L / 4 per pad for a
contact line of length L (0.4 N m at 80 N over 20 mm), less than the
0.74 N m gravity alone puts on a 0.5 kg bottle held 0.15 m from its COM: so
no grasp in this family flips the bottle about the pad normal, and the flip
axis is y_B throughout.

What limits beta is geometry (`clearance`): the closed fingers must not cut
the bottle's other shapes (for the cap: the neck sphere below it), the
gripper body must stay clear of the bottle, the fingers must touch the gripped
cylinder over at least MIN_CONTACT_M, and, since the bottle is picked up
standing on the start platform, no part of the gripper may reach below the
bottle's base plane. `tilt_range` scans beta for the interval around a site's
nominal tilt where all of that holds.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bottleflip_core import robot_model as rm

KINDS = ('cap', 'body')
# the closed fingers may touch a shape they are tangent to by this much (numerical contact)
TOUCH_TOL_M = 2.0e-4
# the gripper body (palm) must stay this far from the bottle
PALM_CLEARANCE_M = 0.005
# no part of the gripper lower than this above the bottle's base plane (the start platform top)
PLATFORM_CLEARANCE_M = 0.005
# the pads must touch the gripped cylinder over at least this length
MIN_CONTACT_M = 0.010
# a grasp tilted less than this about x_G is the top-down grasp (the measured grasp's scatter)
TOP_DOWN_TILT_RAD = math.radians(3.0)


@dataclass(frozen=True)
class GraspSite:
    """A grasp of the `kind` cylinder ('cap' or 'body') with the TCP at height
    tcp_height_m on the bottle axis (bottle frame) and the gripper turned by
    tilt_rad about the pad normal x_G (0: top-down)."""

    kind: str
    tcp_height_m: float
    tilt_rad: float = 0.0

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"grasp kind must be one of {KINDS}, got {self.kind!r}")
        for name in ('tcp_height_m', 'tilt_rad'):
            if not math.isfinite(float(getattr(self, name))):
                raise ValueError(f"grasp {name} must be finite, got {getattr(self, name)!r}")


def R_x(beta: float) -> np.ndarray:
    c, s = math.cos(beta), math.sin(beta)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


R_GB_TOP_DOWN = np.diag([1.0, -1.0, -1.0])


def X_GB(site: GraspSite) -> np.ndarray:
    """The bottle's pose in G (4x4) for a grasp site."""
    R = R_x(site.tilt_rad) @ R_GB_TOP_DOWN
    X = np.eye(4)
    X[:3, :3] = R
    X[:3, 3] = -R @ np.array([0.0, 0.0, site.tcp_height_m])
    return X


def site_of(X_GB_in: np.ndarray) -> tuple:
    """(tcp_height_m, tilt_rad) of a grasp X_GB (4x4, B in G): the TCP's height
    on the bottle axis and the turn of the bottle axis about x_G from -z_G
    (the part of X_GB a two-pad grasp of a cylinder can change; a turn about
    the bottle's own axis is the bottle's yaw)."""
    X = np.asarray(X_GB_in, float)
    z_B = X[:3, 2]
    tilt = math.atan2(float(z_B[1]), float(-z_B[2]))
    p_BG = -X[:3, :3].T @ X[:3, 3]
    return float(p_BG[2]), float(tilt)


def is_tilted(X_GB_in) -> bool:
    """Whether the grasp X_GB is tilted about the pad normal by at least TOP_DOWN_TILT_RAD."""
    return abs(site_of(X_GB_in)[1]) >= TOP_DOWN_TILT_RAD


def grasp_release_options(X_GB_in) -> dict:
    """The release NLP's grasp options (release/arm_nlp.py: grasp_tilt_rad,
    p_GB_z_m, bound_seeds_first) for the held grasp X_GB (4x4; None: the
    nominal cap grasp): {} for a top-down grasp (the release is planned for
    the nominal grasp and the swing holds the measured one), else the grasp's
    TCP height and tilt, with the physical bound's starts first (the NLP's own
    come from the top-down grasp's IK search and find the shoulder-flipped arm)."""
    if X_GB_in is None or not is_tilted(X_GB_in):
        return {}
    h, tilt = site_of(X_GB_in)
    return {'grasp_tilt_rad': tilt, 'p_GB_z_m': h, 'bound_seeds_first': True}


def tilt_for_target(tilt_rad: float, p_W_target) -> float:
    """The tilt's sign for a throw to p_W_target (world, m): |tilt| for a target
    at negative azimuth, -|tilt| at positive azimuth. The scene is mirror
    symmetric about the base-start platform plane (y = 0), and a tilted grasp's
    releases mirror with the target only with the tilt negated (the mirrored arm
    holds -tilt, frontier.rotate_solution); planned as grasp_plan plans it (x_G
    along -x at the start platform), +|tilt| leans the gripper from the -y side.
    Measured (the iiwa 14, bench/results/tilted_grasp/): +|tilt| landed 5 of 10
    throws at azimuth <= 0 (seed 925) and planned none of 6 at positive azimuth
    (seed 920); the mirrored -|tilt| landed none of 10 at positive azimuth (seed
    925), for a reason not yet found."""
    p = np.asarray(p_W_target, float).reshape(-1)
    side = 1.0 if math.atan2(float(p[1]), float(p[0])) <= 0.0 else -1.0
    return side * abs(float(tilt_rad))


def flip_axis_G(tilt_rad: float) -> np.ndarray:
    """The flip axis the pads hold by pressure, y_B, in G (the top-down grasp: -y_G)."""
    return R_x(tilt_rad) @ np.array([0.0, -1.0, 0.0])


def bottle_axis_G(tilt_rad: float) -> np.ndarray:
    """z_B in G."""
    return R_x(tilt_rad) @ np.array([0.0, 0.0, -1.0])


def gripped_radius(bottle, kind: str) -> float:
    """Radius (m) of the gripped cylinder: the pad faces' distance from the axis."""
    return float(bottle.cap_radius_m if kind == 'cap' else bottle.body_radius_m)


def gripped_span(bottle, kind: str) -> tuple:
    """(z_lo, z_hi) of the gripped cylinder's side on the bottle axis (m)."""
    if kind == 'cap':
        return (bottle.cap_z_m - 0.5 * bottle.cap_length_m, bottle.cap_z_m + 0.5 * bottle.cap_length_m)
    return (0.0, float(bottle.body_length_m))


def gripper_boxes_G(pad_m: float) -> list:
    """The gripper's collision boxes in G as (name, centre, half sizes), with
    the pads' inner faces pad_m from the centre line (robot_model geometry)."""
    bx, by, bz = rm.BODY_SIZE
    body_c = np.array([0.0, 0.0, bz / 2 - rm.TCP_Z])
    finger_z = rm.BODY_SIZE[2] + rm.FINGER_LEN / 2 - rm.TCP_Z
    half_f = np.array([rm.FINGER_THICK, rm.FINGER_DEPTH, rm.FINGER_LEN]) / 2
    out = [('palm', body_c, np.array([bx, by, bz]) / 2)]
    for side, name in ((+1, 'finger_left'), (-1, 'finger_right')):
        out.append((name, np.array([side * (pad_m + rm.FINGER_THICK / 2), 0.0, finger_z]), half_f))
    return out


def bottle_shapes(bottle) -> list:
    """The bottle's collision shapes as swept spheres (name, z_lo, z_hi, r) on
    its axis (B): the body and cap cylinders as capsules (each contains its
    cylinder, so a distance to it is never larger than to the cylinder), the
    neck sphere exactly."""
    cap_lo = bottle.cap_z_m - 0.5 * bottle.cap_length_m
    return [('body', 0.0, float(bottle.body_length_m), float(bottle.body_radius_m)),
            ('neck', float(bottle.neck_z_m), float(bottle.neck_z_m), float(bottle.neck_radius_m)),
            ('cap', float(cap_lo), float(bottle.cap_top_z_m), float(bottle.cap_radius_m))]


def _box_signed_distance(p, c, h):
    """Signed distance of points p (N x 3) to an axis-aligned box (centre c, half sizes h)."""
    d = np.abs(p - c) - h
    out = np.linalg.norm(np.maximum(d, 0.0), axis=1)
    inside = np.minimum(np.max(d, axis=1), 0.0)
    return out + inside


def contact_length(bottle, site: GraspSite) -> float:
    """Length (m) of the gripped cylinder's contact line x_G = +pad inside
    the finger's pad face (both pads are symmetric)."""
    r = gripped_radius(bottle, site.kind)
    lo, hi = gripped_span(bottle, site.kind)
    X = X_GB(site)
    zs = np.linspace(lo, hi, 401)
    # the line on the cylinder side facing +x_G: in B it is along z_B at the B-direction of x_G
    x_B = X[:3, :3].T @ np.array([1.0, 0.0, 0.0])
    pts_B = np.outer(np.ones_like(zs), r * x_B) + np.outer(zs, [0.0, 0.0, 1.0])
    pts_G = pts_B @ X[:3, :3].T + X[:3, 3]
    face = next(b for b in gripper_boxes_G(r) if b[0] == 'finger_left')
    c, h = face[1], face[2]
    inside = (np.abs(pts_G[:, 1] - c[1]) <= h[1]) & (np.abs(pts_G[:, 2] - c[2]) <= h[2])
    return float(np.count_nonzero(inside) * (zs[1] - zs[0]))


def _capsule_box_distance(X, z_lo, z_hi, r, c, h, step_m=1e-4) -> float:
    """Signed distance (m) of a box (centre c, half sizes h, G) to the capsule of
    radius r around the bottle axis segment z_B in [z_lo, z_hi] (X = X_GB): the
    least signed box distance along the segment (convex in the segment
    parameter, sampled every step_m) less r."""
    n = max(2, int(math.ceil((z_hi - z_lo) / step_m)) + 1)
    zs = np.linspace(z_lo, z_hi, n)
    pts_G = np.outer(zs, X[:3, 2]) + X[:3, 3]
    return float(np.min(_box_signed_distance(pts_G, c, h))) - r


def clearance(bottle, site: GraspSite) -> dict:
    """The geometric checks of a grasp site: dict(fingers_m (least signed
    distance of the bottle's shapes to the closed fingers; tangent contact
    is 0), palm_m, platform_m (the gripper's lowest point above the base
    plane), contact_m (contact line length), ok). The body and cap count as
    capsules (bottle_shapes), so the distances never exceed the true ones."""
    r = gripped_radius(bottle, site.kind)
    lo, hi = gripped_span(bottle, site.kind)
    X = X_GB(site)
    fingers, palm = math.inf, math.inf
    lowest = math.inf
    R_BG = X[:3, :3].T
    p_BG = -R_BG @ X[:3, 3]
    for name, c, h in gripper_boxes_G(r):
        dist = min(_capsule_box_distance(X, z0, z1, rr, c, h) for _, z0, z1, rr in bottle_shapes(bottle))
        if name == 'palm':
            palm = min(palm, dist)
        else:
            fingers = min(fingers, dist)
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h + c
        lowest = min(lowest, float(np.min((corners @ R_BG.T + p_BG)[:, 2])))
    contact = contact_length(bottle, site)
    ok = (fingers >= -TOUCH_TOL_M and palm >= PALM_CLEARANCE_M and lowest >= PLATFORM_CLEARANCE_M
          and contact >= MIN_CONTACT_M and lo <= site.tcp_height_m <= hi + 0.02)
    return {'fingers_m': fingers, 'palm_m': palm, 'platform_m': lowest, 'contact_m': contact, 'ok': bool(ok)}


def tilt_range(bottle, kind: str, tcp_height_m: float, nominal_rad: float = 0.0,
               step_rad: float = math.radians(0.5)) -> tuple | None:
    """(lo, hi) rad: the interval of tilts around nominal_rad at which the site
    passes `clearance` (scanned at step_rad; None when the nominal tilt itself
    fails)."""
    def ok(b):
        return clearance(bottle, GraspSite(kind, tcp_height_m, b))['ok']
    if not ok(nominal_rad):
        return None
    lo = hi = nominal_rad
    while hi + step_rad <= math.pi and ok(hi + step_rad):
        hi += step_rad
    while lo - step_rad >= -math.pi and ok(lo - step_rad):
        lo -= step_rad
    return (lo, hi)
