"""Support planes and the object cluster in a world-frame point cloud.

The platforms and the floor are horizontal planes (scenario: world z up):
they are found as peaks of the height histogram, refined by a least-squares
plane fit (so a slightly tilted plane is still fitted), and removed. What
stands on the highest plane under it, between `min_height_m` and
`max_height_m`, is an object candidate; candidates are grouped into
connected components in the image grid and the largest one wins.

No ROS import. Frames: W = world; points in m.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np


@dataclass
class Plane:
    """Plane n . p = offset (n unit, world, pointing up), with its inlier count."""

    normal: np.ndarray
    offset: float
    inliers: int

    def height(self, p_W: np.ndarray) -> np.ndarray:
        """Signed distance (m) of world points p_W (..., 3) above the plane."""
        return p_W @ self.normal - self.offset

    @property
    def z_m(self) -> float:
        """Plane height (m) at the world origin's x, y."""
        return self.offset / self.normal[2]


@dataclass
class SegmentationParams:
    """Tunables (m unless stated). Loaded from the perception config YAML."""

    plane_bin_m: float = 0.004
    plane_min_points: int = 400            # inliers in the full image
    plane_search_points: int = 8000        # points the plane search looks at
    plane_max_tilt_rad: float = 0.26
    plane_max_count: int = 3
    plane_min_extent_m: float = 0.08       # a support plane is at least this wide
    plane_inlier_base_m: float = 0.002     # + 3 sigma(z) of the depth noise
    min_height_m: float = 0.006            # above the support plane
    max_height_m: float = 0.30
    min_object_points: int = 60
    max_object_extent_m: float = 0.25
    max_candidates: int = 3                # clusters the detector tries, largest first
    max_neighbour_gap_m: float = 0.02      # 3-D gap between neighbour pixels that cuts a cluster


@dataclass
class ObjectCandidate:
    """One object cluster: pixel mask (HxW bool), its support plane, size."""

    mask: np.ndarray
    support: Plane
    n_points: int


@dataclass
class Segmentation:
    """Result: planes found, object candidates (largest first; object_mask and
    support are the largest's) and a reason if there is none."""

    planes: list = field(default_factory=list)
    candidates: list = field(default_factory=list)
    object_mask: np.ndarray | None = None
    support: Plane | None = None
    components: int = 0
    reason: str = ''


def _fit_plane(P: np.ndarray):
    """(normal up, offset, in-plane extent m): least-squares plane of P and the
    smaller of its two in-plane standard deviations times sqrt(12) (the width
    of a uniformly covered strip)."""
    c = P.mean(axis=0)
    Q = P - c
    lam, V = np.linalg.eigh(Q.T @ Q)
    n = V[:, 0]
    if n[2] < 0:
        n = -n
    extent = float(np.sqrt(12.0 * max(lam[1], 0.0) / len(P)))
    return n, float(n @ c), extent


def find_horizontal_planes(p_W: np.ndarray, sigma_m: np.ndarray, prm: SegmentationParams,
                           min_points: int | None = None) -> tuple[list, np.ndarray]:
    """Horizontal planes in points p_W (N, 3, world, m) with per-point depth
    noise sigma_m (N, m); a plane needs min_points inliers (default
    prm.plane_min_points). Returns (planes sorted high to low, plane label per
    point: index into planes or -1)."""
    N = len(p_W)
    labels = np.full(N, -1, int)
    planes: list[Plane] = []
    min_pts = prm.plane_min_points if min_points is None else max(int(min_points), 10)
    if N < min_pts:
        return planes, labels
    z = p_W[:, 2]
    thr = prm.plane_inlier_base_m + 3.0 * sigma_m
    free = np.ones(N, bool)
    for _ in range(prm.plane_max_count):
        zf = z[free]
        if len(zf) < min_pts:
            break
        lo, hi = float(zf.min()), float(zf.max())
        nb = max(1, int(np.ceil((hi - lo) / prm.plane_bin_m)))
        hist, edges = np.histogram(zf, bins=nb, range=(lo, lo + nb * prm.plane_bin_m))
        # Peak of a 3-bin window (noise spreads a plane over neighbouring bins).
        win = np.convolve(hist, np.ones(3), mode='same')
        k = int(np.argmax(win))
        if win[k] < min_pts:
            break
        z_peak = 0.5 * (edges[k] + edges[k + 1])
        band = free & (np.abs(z - z_peak) < 1.5 * prm.plane_bin_m + 2.0 * sigma_m)
        n, off, _ = _fit_plane(p_W[band])
        for _refit in range(2):
            d = p_W @ n - off
            inl = free & (np.abs(d) < thr)
            if inl.sum() < min_pts:
                break
            n, off, extent = _fit_plane(p_W[inl])
        d = p_W @ n - off
        inl = free & (np.abs(d) < thr)
        tilt = float(np.arccos(np.clip(n[2], -1.0, 1.0)))
        extent = _fit_plane(p_W[inl])[2] if inl.sum() >= 3 else 0.0
        # A cap top or a lying bottle's flank is horizontal too, but small.
        if inl.sum() < min_pts or tilt > prm.plane_max_tilt_rad or extent < prm.plane_min_extent_m:
            # Not a horizontal plane: take the band out of the search and go on.
            free &= ~band
            continue
        labels[inl] = len(planes)
        planes.append(Plane(normal=n, offset=off, inliers=int(inl.sum())))
        free &= ~inl
    order = sorted(range(len(planes)), key=lambda i: -planes[i].z_m)
    if planes:
        remap = np.full(len(planes) + 1, -1, int)
        remap[np.asarray(order)] = np.arange(len(planes))
        labels = remap[labels]   # label -1 picks the last entry, which stays -1
    return [planes[i] for i in order], labels


def segment_object(p_W_img: np.ndarray, valid: np.ndarray, sigma_img: np.ndarray,
                   prm: SegmentationParams) -> Segmentation:
    """Object cluster of a world point image p_W_img (HxWx3, m) with validity
    mask `valid` (HxW) and per-pixel depth noise sigma_img (HxW, m)."""
    H, W = valid.shape
    idx = np.flatnonzero(valid.ravel())
    P = p_W_img.reshape(-1, 3)[idx]
    sig = sigma_img.ravel()[idx]
    # Planes from every k-th point (speed), labels for all points afterwards.
    k = max(1, len(P) // prm.plane_search_points)
    planes, _ = find_horizontal_planes(P[::k], sig[::k], prm, min_points=prm.plane_min_points // k)
    seg = Segmentation(planes=planes)
    if not planes:
        seg.reason = 'no support plane (platform) found'
        return seg
    thr = prm.plane_inlier_base_m + 3.0 * sig
    # Per plane (at most a few), not axis-1 reductions: those are slow in numpy.
    on_plane = np.zeros(len(P), bool)
    h = np.full(len(P), np.inf)          # height above the highest plane below the point
    for pl in planes:
        hp = pl.height(P)
        on_plane |= np.abs(hp) < thr
        h = np.where(hp > -thr, np.minimum(h, hp), h)
    cand = ~on_plane & (h > prm.min_height_m) & (h < prm.max_height_m)
    mask = np.zeros(H * W, np.uint8)
    mask[idx[cand]] = 1
    mask = mask.reshape(H, W)
    # Cut the image grid where neighbouring points are far apart in 3-D (an
    # occluding edge: a bottle in front of a platform wall is not one object).
    jump = np.zeros((H, W), bool)
    rows, cols = np.nonzero(mask.any(axis=1))[0], np.nonzero(mask.any(axis=0))[0]
    if len(rows):
        r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1   # bounding box
        Pb, mb, jb = p_W_img[r0:r1, c0:c1], mask[r0:r1, c0:c1] > 0, jump[r0:r1, c0:c1]
        h, w = mb.shape
        gap2 = prm.max_neighbour_gap_m ** 2
        for dv, du in ((0, 1), (1, 0)):
            diff = Pb[:h - dv, :w - du] - Pb[dv:, du:]
            with np.errstate(invalid='ignore'):
                far = mb[:h - dv, :w - du] & mb[dv:, du:] & (np.einsum('ijk,ijk->ij', diff, diff) > gap2)
            jb[:h - dv, :w - du] |= far
            jb[dv:, du:] |= far
    mask[jump] = 0
    # Close 1-pixel holes (dropouts) so a bottle stays one component; the
    # closing must not bridge the cuts just made.
    closed = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    closed[jump] = 0
    ncomp, lab, stats, _ = cv2.connectedComponentsWithStats(closed, connectivity=8)
    seg.components = ncomp - 1
    found = []
    for c in range(1, ncomp):
        if stats[c, cv2.CC_STAT_AREA] < prm.min_object_points:
            continue
        m = (lab == c) & (mask > 0)
        n = int(m.sum())
        if n < prm.min_object_points:
            continue
        pts = p_W_img[m]
        med = np.median(pts, axis=0)
        if np.percentile(np.linalg.norm(pts - med, axis=1), 95) > prm.max_object_extent_m:
            continue
        found.append((n, c, m, pts))
    if not found:
        seg.reason = (f'no object above the support plane (z = {planes[0].z_m:.3f} m): '
                      f'{seg.components} candidate regions, none with >= '
                      f'{prm.min_object_points} points and extent <= {prm.max_object_extent_m} m')
        return seg
    found.sort(key=lambda t: -t[0])
    for n, c, m, pts in found[:prm.max_candidates]:
        # The support plane: the highest plane under most of the object's points.
        hs = np.stack([pl.height(pts) for pl in planes], axis=1)
        under = np.median(hs, axis=0) > -prm.min_height_m
        support = planes[int(np.argmax(under))] if under.any() else planes[-1]
        seg.candidates.append(ObjectCandidate(mask=m, support=support, n_points=n))
    seg.object_mask = seg.candidates[0].mask
    seg.support = seg.candidates[0].support
    return seg
