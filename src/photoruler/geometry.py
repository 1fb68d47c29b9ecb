"""Pure point geometry on the plane (foundation: numpy and cv2 only).

Convention: points are ``(N, 2)`` float arrays of (x, y); in the plane frame they are mm,
y pointing along the reference marker's left edge (down, as in an image).
"""

from __future__ import annotations

import cv2
import numpy as np

from .types import FloatArray

# An outline point within this many pixels of a min-area rectangle's side counts as lying on
# it: several times the refined outline's noise (about 0.05-0.2 px), far below any curvature
# that matters (a circle of radius R px stays within it over only 2 sqrt(2 R) px).
STRAIGHT_BAND_PX = 1.0


def signed_area(points: FloatArray) -> float:
    """Shoelace area of a closed polygon, positive when its points turn from +x towards +y."""
    p = np.asarray(points, dtype=np.float64)
    if len(p) < 3:
        return 0.0
    x, y = p[:, 0], p[:, 1]
    return float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2.0


def outward_normals(points: FloatArray) -> FloatArray:
    """Unit outward normals of a closed, densely sampled outline, whatever its orientation.

    Each point's tangent is taken over its second neighbours on either side (so one noisy
    point does not turn it); a point whose neighbours coincide gets a zero normal.
    """
    p = np.asarray(points, dtype=np.float64)
    tang = np.roll(p, -2, axis=0) - np.roll(p, 2, axis=0)
    tang /= np.maximum(np.linalg.norm(tang, axis=1, keepdims=True), 1e-12)
    normal = np.stack([tang[:, 1], -tang[:, 0]], axis=1)
    return -normal if signed_area(p) < 0 else normal


def polygon_area(points: FloatArray) -> float:
    """Unsigned shoelace area of a closed polygon.

    Examples:
        >>> polygon_area(np.array([[0, 0], [2, 0], [2, 3], [0, 3]], dtype=float))
        6.0
    """
    return abs(signed_area(points))


def perimeter(points: FloatArray) -> float:
    """Length of the closed polyline through ``points``."""
    p = np.asarray(points, dtype=np.float64)
    if len(p) < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1)))


def convex_hull(points: FloatArray) -> FloatArray:
    """Convex hull vertices (counter-clockwise in a y-down frame as cv2 returns them)."""
    p = np.asarray(points, dtype=np.float64)
    if len(p) < 3:
        return p.copy()
    idx = cv2.convexHull(p.astype(np.float32), returnPoints=False).ravel()
    return p[idx]


def min_area_rect(
    points: FloatArray, *, straight_band: float | None = None
) -> tuple[FloatArray, float, float, float]:
    """Minimum-area enclosing rectangle.

    With ``straight_band`` (the outline's noise scale, in the points' units), a side of the
    rectangle that rests on a long straight run of the outline is placed on that run's
    median instead of its outermost point: the maximum of many noisy edge points lies a few
    noise sigmas outside the edge, which would make every straight-sided object read wide
    (see :func:`straight_side`). Sides touching a curve or a vertex keep the extreme.

    Returns:
        (center (2,), length, width, angle_deg): length >= width; ``angle_deg`` is the long
        side's direction against +x, in [0, 180), measured towards +y.

    Examples:
        >>> c, length, width, a = min_area_rect(np.array([[0, 0], [4, 0], [4, 1], [0, 1]], float))
        >>> round(length, 6), round(width, 6), round(a, 6)
        (4.0, 1.0, 0.0)
    """
    hull = convex_hull(points)
    if len(hull) < 3:
        p = np.asarray(points, dtype=np.float64)
        d = p.max(axis=0) - p.min(axis=0)
        return p.mean(axis=0), float(max(d)), float(min(d)), 0.0
    # rotating calipers over hull edges, in float64 (cv2.minAreaRect works in float32)
    edges = np.roll(hull, -1, axis=0) - hull
    norms = np.linalg.norm(edges, axis=1)
    keep = norms > 1e-12
    us = edges[keep] / norms[keep, None]
    vs = np.stack([-us[:, 1], us[:, 0]], axis=1)
    pa = hull @ us.T  # (H, E)
    pb = hull @ vs.T
    amin, amax = pa.min(axis=0), pa.max(axis=0)
    bmin, bmax = pb.min(axis=0), pb.max(axis=0)
    k = int(np.argmin((amax - amin) * (bmax - bmin)))
    return rect_along(points, us[k], straight_band=straight_band)


def rect_along(
    points: FloatArray, u: FloatArray, *, straight_band: float | None = None
) -> tuple[FloatArray, float, float, float]:
    """The enclosing rectangle with one side along the unit vector ``u`` (as
    :func:`min_area_rect` places it, ``straight_band`` included; the same return)."""
    p = np.asarray(points, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)
    v = np.array([-u[1], u[0]])
    pa, pb = p @ u, p @ v
    a0, a1, b0, b1 = pa.min(), pa.max(), pb.min(), pb.max()
    if straight_band:
        a0 = straight_side(pa, pb, a0, inward=1.0, band=straight_band)
        a1 = straight_side(pa, pb, a1, inward=-1.0, band=straight_band)
        b0 = straight_side(pb, pa, b0, inward=1.0, band=straight_band)
        b1 = straight_side(pb, pa, b1, inward=-1.0, band=straight_band)
    la, lb = a1 - a0, b1 - b0
    center = u * (a0 + a1) / 2 + v * (b0 + b1) / 2
    long_dir = u if la >= lb else v
    length, width = (la, lb) if la >= lb else (lb, la)
    angle = float(np.degrees(np.arctan2(long_dir[1], long_dir[0]))) % 180.0
    if angle >= 180.0 - 1e-9:
        angle = 0.0
    return np.asarray(center), float(length), float(width), angle


def rival_rect(
    points: FloatArray,
    *,
    max_area_ratio: float = 1.03,
    valley_area_ratio: float = 1.01,
    min_change: float = 0.05,
    min_bump: float = 0.02,
) -> tuple[FloatArray, float] | None:
    """The enclosing rectangle, nearly as small as the minimum-area one, whose length or
    width differs most from it (by more than ``min_change``).

    A hexagonal outline (a box seen at an angle) or a lopsided one can fit two rectangles
    of nearly the same area in orientations far apart: which one is the minimum then turns
    on a fraction of a pixel, and length and width jump between them. Over the rotating
    calipers' orientations (each hull edge's, modulo 90 degrees: where a minimum-area
    rectangle lies, however the outline's noise falls), a rival is either

    - another local minimum of area at most ``max_area_ratio`` times the minimum's, parted
      from it by orientations whose area is at least ``min_bump`` above the rival's (either
      way round): two rectangles (thick 1003's box, 2.6 % apart in area);
    - or any orientation of area at most ``valley_area_ratio`` times the minimum's: a flat
      valley of area, along which the minimum slides with the outline's noise (thick 40019's
      box: within 1 % of its least area from 10 to 26 degrees, 43.5 x 28.4 mm at one end and
      47.1 x 26.2 at the other; the truth lay at one end, the measurement at the other).

    Returns:
        (unit vector along one of its sides, area / the minimum's area) of the rival
        (:func:`rect_along` gives its sides); None when there is none.
    """
    hull = convex_hull(points)
    if len(hull) < 3:
        return None
    edges = np.roll(hull, -1, axis=0) - hull
    norms = np.linalg.norm(edges, axis=1)
    keep = norms > 1e-12
    # the hull's edge directions (where every local minimum lies) and a 1-degree grid between
    # them (where the bumps between minima show, on a hull of few edges)
    t_edge = np.arctan2(edges[keep, 1], edges[keep, 0]) % (np.pi / 2)
    theta = np.concatenate([t_edge, np.radians(np.arange(0.0, 90.0, 1.0))])
    on_edge = np.arange(len(theta)) < len(t_edge)
    order = np.argsort(theta, kind="stable")
    theta, on_edge = theta[order], on_edge[order]
    us = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    vs = np.stack([-us[:, 1], us[:, 0]], axis=1)
    la = np.ptp(hull @ us.T, axis=0)
    lb = np.ptp(hull @ vs.T, axis=0)
    length, width = np.maximum(la, lb), np.minimum(la, lb)
    area = length * width
    n = len(area)
    k = int(np.flatnonzero(on_edge)[np.argmin(area[on_edge])])
    if area[k] <= 0:
        return None
    change = np.maximum(np.abs(length / length[k] - 1.0), np.abs(width / width[k] - 1.0))
    best, best_change = None, min_change
    for j in np.flatnonzero(on_edge & (change > min_change) & (area <= max_area_ratio * area[k])):
        if area[j] > valley_area_ratio * area[k]:  # only a minimum of its own may rival
            if area[j] > area[(j - 1) % n] or area[j] > area[(j + 1) % n]:
                continue  # not a local minimum
            a, b = (int(j), k) if j < k else (k, int(j))
            one_way = area[a : b + 1].max()
            other_way = max(area[b:].max(), area[: a + 1].max())
            if min(one_way, other_way) < (1.0 + min_bump) * area[j]:
                continue  # no bump between: the minimum's own basin
        if change[j] > best_change:
            best, best_change = int(j), float(change[j])
    if best is None:
        return None
    return us[best], float(area[best] / area[k])


def straight_side(
    across: FloatArray, along: FloatArray, extreme: float, *, inward: float, band: float
) -> float:
    """Robust position of one side of an enclosing rectangle.

    ``across`` is each outline point's coordinate across the side, ``along`` along it, and
    ``extreme`` the side's position (the outermost ``across``); ``inward`` is +1 when the
    inside lies towards larger ``across``. The points within ``band`` of the extreme count
    as the side's run when they cover at least half of the rectangle's side without a gap
    larger than a tenth of it, and its outer thirds sag inwards by less than a quarter of
    ``band`` against its middle third: a straight edge, not a flat curve. The side is then
    placed on their median ``across`` (over the run's middle 80 %, away from the corners'
    rounding); otherwise the extreme stays.
    """
    c = np.asarray(across, dtype=np.float64)
    s = np.asarray(along, dtype=np.float64)
    near = inward * (c - extreme) <= band
    if int(near.sum()) < 8:
        return float(extreme)
    s_run = np.sort(s[near])
    side_len = float(s.max() - s.min())
    span = float(s_run[-1] - s_run[0])
    if side_len <= 0 or span < 0.5 * side_len or np.diff(s_run).max() > 0.1 * side_len:
        return float(extreme)
    lo, hi = s_run[0] + 0.1 * span, s_run[-1] - 0.1 * span
    mid = near & (s >= lo) & (s <= hi)
    if int(mid.sum()) < 6:
        return float(extreme)
    # straight, not a flat curve: the run's outer thirds lie no further inside than its middle
    third = (hi - lo) / 3.0
    ends = mid & ((s < lo + third) | (s > hi - third))
    centre = mid & (s >= lo + third) & (s <= hi - third)
    if not ends.any() or not centre.any():
        return float(extreme)
    sag = inward * (float(np.median(c[ends])) - float(np.median(c[centre])))
    if sag > 0.25 * band:
        return float(extreme)
    return float(np.median(c[mid]))


def rect_corners(center: FloatArray, length: float, width: float, angle_deg: float) -> FloatArray:
    """The 4 corners of a rectangle given as by :func:`min_area_rect`."""
    a = np.radians(angle_deg)
    u = np.array([np.cos(a), np.sin(a)])
    v = np.array([-u[1], u[0]])
    hl, hw = length / 2, width / 2
    c = np.asarray(center, dtype=np.float64)
    return np.array(
        [c - hl * u - hw * v, c + hl * u - hw * v, c + hl * u + hw * v, c - hl * u + hw * v]
    )


def feret_diameters(
    points: FloatArray, *, straight_band: float | None = None
) -> tuple[float, float]:
    """(max, min) caliper diameters of a point set.

    ``straight_band`` places the minimum caliper's jaws on straight runs of the outline as
    :func:`min_area_rect` does (so that ``feret_min <= width`` holds for both estimates).

    Examples:
        >>> mx, mn = feret_diameters(np.array([[0, 0], [3, 0], [3, 3], [0, 3]], float))
        >>> round(mx, 6), round(mn, 6)
        (4.242641, 3.0)
    """
    hull = convex_hull(points)
    if len(hull) < 2:
        return 0.0, 0.0
    diff = hull[:, None, :] - hull[None, :, :]
    fmax = float(np.sqrt((diff**2).sum(axis=2).max()))
    if len(hull) < 3:
        return fmax, 0.0
    edges = np.roll(hull, -1, axis=0) - hull
    norms = np.linalg.norm(edges, axis=1)
    ok = norms > 1e-12
    normals = np.stack([-edges[ok, 1], edges[ok, 0]], axis=1) / norms[ok, None]
    proj = hull @ normals.T  # (H, E)
    widths = proj.max(axis=0) - proj.min(axis=0)
    k = int(np.argmin(widths))
    if not straight_band:
        return fmax, float(widths[k])
    p = np.asarray(points, dtype=np.float64)
    n = normals[k]
    across, along = p @ n, p @ np.array([-n[1], n[0]])
    lo = straight_side(across, along, float(proj[:, k].min()), inward=1.0, band=straight_band)
    hi = straight_side(across, along, float(proj[:, k].max()), inward=-1.0, band=straight_band)
    return fmax, float(hi - lo)


def rigid_fit(src: FloatArray, dst: FloatArray) -> tuple[float, FloatArray]:
    """Least-squares rotation + translation taking ``src`` onto ``dst`` (no scale).

    Returns (theta_rad, translation (2,)) with ``dst ≈ R(theta) @ src + t``.
    """
    s = np.asarray(src, float)
    d = np.asarray(dst, float)
    cs, cd = s.mean(axis=0), d.mean(axis=0)
    a, b = s - cs, d - cd
    num = float(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]))
    den = float(np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]))
    theta = float(np.arctan2(num, den))
    r = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    return theta, cd - r @ cs


def raise_to_plane(
    points_mm: FloatArray, camera_xyz_mm: FloatArray, height_mm: float
) -> FloatArray:
    """Where points seen on z=0 lie if they really sit at ``height_mm`` (central projection).

    A point at height h above plane point p is seen where the ray from the camera
    centre C through it meets z=0. Inverting: the visible point q on z=0 belongs to
    the point at plane position ``C + (q - C) * (H - h) / H`` with H the camera height.
    """
    c = np.asarray(camera_xyz_mm, float)
    big_h = float(c[2])
    k = (big_h - height_mm) / big_h
    q = np.asarray(points_mm, float)
    return c[None, :2] + (q - c[None, :2]) * k


def project_from_height(
    points_mm: FloatArray, camera_xyz_mm: FloatArray, height_mm: float
) -> FloatArray:
    """Where points at ``height_mm`` above plane points appear on z=0 (inverse of the above)."""
    c = np.asarray(camera_xyz_mm, float)
    big_h = float(c[2])
    k = big_h / (big_h - height_mm)
    q = np.asarray(points_mm, float)
    return c[None, :2] + (q - c[None, :2]) * k


def parallax_growth(points_mm: FloatArray, camera_xyz_mm: FloatArray, height_mm: float) -> float:
    """Fraction by which an object of this footprint and height reads too large.

    The visible outline of a prism is the hull of its footprint and its top face as
    projected onto the plane; the growth is taken on the min-area rectangle's sides
    (the larger of the length and width growth).
    """
    return parallax_excess(points_mm, camera_xyz_mm, height_mm)[0]


def parallax_excess(
    points_mm: FloatArray, camera_xyz_mm: FloatArray, height_mm: float
) -> tuple[float, float]:
    """(fraction, mm) by which an object of this footprint and height reads too large: the
    larger relative growth of its min-area rectangle's length and width (as
    ``parallax_growth``), and the larger growth in millimetres."""
    p = np.asarray(points_mm, float)
    top = project_from_height(p, camera_xyz_mm, height_mm)
    _, l0, w0, _ = min_area_rect(p)
    _, l1, w1, _ = min_area_rect(np.vstack([p, top]))
    if w0 <= 0 or l0 <= 0:
        return 0.0, 0.0
    return float(max(l1 / l0, w1 / w0) - 1.0), float(max(l1 - l0, w1 - w0))
