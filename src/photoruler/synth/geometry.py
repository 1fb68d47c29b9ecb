"""Plane geometry for the synthesizer: footprint outlines, hulls, calipers and clipping.

Convention:
    points are ``(x, y)`` float64 arrays of shape ``(N, 2)``. In the plane (reference) frame they
    are millimetres with x along the reference marker's top edge and y along its left edge, so the
    frame is y-down like an image. A ring is a closed polygon given without repeating its first
    vertex; a *positive* ring has a positive shoelace area in this y-down frame (it runs TL -> TR
    -> BR -> BL), and its interior lies on the side where ``cross(b - a, p - a) > 0``.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError
from ..types import FloatArray

KINDS = ("rect", "rounded_rect", "circle", "pen", "polygon")
CONVEX_KINDS = ("rect", "rounded_rect", "circle", "pen")


def signed_area(ring: FloatArray) -> float:
    """Shoelace area of a ring; positive for TL -> TR -> BR -> BL order (y-down frame).

    Examples:
        >>> signed_area(np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]]))
        2.0
    """
    x, y = ring[:, 0], ring[:, 1]
    return float(0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def perimeter(ring: FloatArray) -> float:
    """Length of the closed ring."""
    return float(np.sum(np.linalg.norm(np.roll(ring, -1, axis=0) - ring, axis=1)))


def orient_positive(ring: FloatArray) -> FloatArray:
    """Return ``ring`` in positive order (see the module's convention), duplicates removed."""
    pts = np.asarray(ring, dtype=np.float64).reshape(-1, 2)
    keep = np.linalg.norm(pts - np.roll(pts, 1, axis=0), axis=1) > 1e-12
    pts = pts[keep] if keep.sum() >= 3 else pts
    if signed_area(pts) < 0:
        pts = pts[::-1]
    return np.ascontiguousarray(pts)


def arc_points(
    center: tuple[float, float], radius: float, a0: float, a1: float, step: float
) -> FloatArray:
    """Points on an arc from angle ``a0`` to ``a1`` (radians, both ends included).

    ``step`` is the largest allowed chord length; angles grow from +x towards +y.
    """
    n = max(2, math.ceil(abs(a1 - a0) * radius / max(step, 1e-9)) + 1)
    a = np.linspace(a0, a1, n)
    return np.column_stack([center[0] + radius * np.cos(a), center[1] + radius * np.sin(a)])


def arc_step_for_sagitta(radius: float, tol: float) -> float:
    """Chord length whose sagitta on a circle of ``radius`` is ``tol``."""
    return math.sqrt(8.0 * max(radius, 1e-9) * tol)


def footprint_local(
    kind: str,
    size_mm: tuple[float, ...],
    step_mm: float,
    vertices_mm: FloatArray | None = None,
) -> FloatArray:
    """Outline of a footprint in the object's own frame (mm, centred on its min-area rectangle).

    Args:
        kind: one of ``KINDS``.
        size_mm: rect ``(length, width)``; rounded_rect ``(length, width, radius)``; circle
            ``(diameter,)``; pen ``(length, width)``; polygon: unused.
        step_mm: the longest chord used on curved parts.
        vertices_mm: ``(N, 2)`` polygon vertices in the object's frame (polygon only).

    Returns:
        A positive ring ``(N, 2)`` in mm; the object's long axis is local +x.

    Examples:
        >>> footprint_local("rect", (4.0, 2.0), 1.0).tolist()
        [[-2.0, -1.0], [2.0, -1.0], [2.0, 1.0], [-2.0, 1.0]]
    """
    if kind == "rect":
        length, width = size_mm[0], size_mm[1]
        pts = np.array(
            [
                [-length / 2, -width / 2],
                [length / 2, -width / 2],
                [length / 2, width / 2],
                [-length / 2, width / 2],
            ]
        )
    elif kind == "rounded_rect":
        length, width, r = size_mm[0], size_mm[1], size_mm[2]
        hx, hy = length / 2 - r, width / 2 - r
        pi = math.pi
        parts = [
            arc_points((hx, hy), r, 0.0, pi / 2, step_mm),
            arc_points((-hx, hy), r, pi / 2, pi, step_mm),
            arc_points((-hx, -hy), r, pi, 1.5 * pi, step_mm),
            arc_points((hx, -hy), r, 1.5 * pi, 2 * pi, step_mm),
        ]
        pts = np.vstack(parts)
    elif kind == "circle":
        r = size_mm[0] / 2
        pts = arc_points((0.0, 0.0), r, 0.0, 2 * math.pi, step_mm)[:-1]
    elif kind == "pen":
        length, width = size_mm[0], size_mm[1]
        r = width / 2
        tip = min(2.5 * width, 0.2 * length)
        x_cone = length / 2 - tip
        half_tip = 0.15 * width
        cap = arc_points((-length / 2 + r, 0.0), r, 0.5 * math.pi, 1.5 * math.pi, step_mm)
        pts = np.vstack(
            [[[x_cone, -r], [length / 2, -half_tip], [length / 2, half_tip], [x_cone, r]], cap]
        )
    elif kind == "polygon":
        if vertices_mm is None:
            raise ConfigError("a polygon object needs vertices_mm")
        pts = np.asarray(vertices_mm, dtype=np.float64).reshape(-1, 2)
    else:
        raise ConfigError(f"unknown object kind {kind!r}; use one of {', '.join(KINDS)}")
    return orient_positive(pts)


def rotation_2d(angle_deg: float) -> FloatArray:
    """2x2 rotation by ``angle_deg`` (from +x towards +y)."""
    a = math.radians(angle_deg)
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


def to_plane(local: FloatArray, center_mm: tuple[float, float], rotation_deg: float) -> FloatArray:
    """Map object-frame points to the plane frame: ``center + R(rotation) @ p``."""
    return np.asarray(local @ rotation_2d(rotation_deg).T + np.asarray(center_mm, dtype=float))


def convex_hull(points: FloatArray) -> FloatArray:
    """Convex hull (Andrew's monotone chain, float64) as a positive ring."""
    pts = np.unique(np.asarray(points, dtype=np.float64).reshape(-1, 2), axis=0)
    if len(pts) < 3:
        return pts
    pl = pts.tolist()

    def half(seq: list[list[float]]) -> list[list[float]]:
        out: list[list[float]] = []
        for p in seq:
            while len(out) >= 2:
                (ax, ay), (bx, by) = out[-2], out[-1]
                if (bx - ax) * (p[1] - ay) - (by - ay) * (p[0] - ax) <= 0:
                    out.pop()
                else:
                    break
            out.append(p)
        return out

    lower = half(pl)
    upper = half(pl[::-1])
    hull = np.array(lower[:-1] + upper[:-1])
    return orient_positive(hull)


def min_area_rect(points: FloatArray) -> tuple[FloatArray, float, float, float, float]:
    """Minimum-area enclosing rectangle by rotating calipers (float64).

    Returns:
        ``(center_mm (2,), length, width, angle_deg, feret_min)``: ``length >= width``,
        ``angle_deg`` in ``[0, 180)`` is the long side's angle to +x, and ``feret_min`` is the
        smallest caliper width (always achieved perpendicular to a hull edge).
    """
    hull = convex_hull(points)
    edges = np.roll(hull, -1, axis=0) - hull
    norms = np.linalg.norm(edges, axis=1)
    u = edges[norms > 1e-12] / norms[norms > 1e-12, None]
    v = np.column_stack([-u[:, 1], u[:, 0]])
    pu = hull @ u.T  # (H, E)
    pv = hull @ v.T
    ext_u = pu.max(axis=0) - pu.min(axis=0)
    ext_v = pv.max(axis=0) - pv.min(axis=0)
    area = ext_u * ext_v
    k = int(np.argmin(area))
    cu = 0.5 * (pu[:, k].max() + pu[:, k].min())
    cv = 0.5 * (pv[:, k].max() + pv[:, k].min())
    center = cu * u[k] + cv * v[k]
    if ext_u[k] >= ext_v[k]:
        length, width, axis = ext_u[k], ext_v[k], u[k]
    else:
        length, width, axis = ext_v[k], ext_u[k], v[k]
    angle = math.degrees(math.atan2(axis[1], axis[0])) % 180.0
    if angle >= 180.0 - 1e-9:
        angle = 0.0
    return center, float(length), float(width), float(angle), float(ext_v.min())


def feret_max(points: FloatArray) -> float:
    """Largest distance between two points of the set (over its convex hull)."""
    hull = convex_hull(points)
    best = 0.0
    for i in range(0, len(hull), 512):
        d = hull[i : i + 512, None, :] - hull[None, :, :]
        best = max(best, float(np.sqrt((d * d).sum(axis=2).max())))
    return best


def clip_polygon(ring: FloatArray, normal: FloatArray, offset: float) -> FloatArray:
    """Sutherland-Hodgman: keep the part of ``ring`` where ``points @ normal >= offset``.

    Works in any dimension (the ring may be ``(N, 3)``).
    """
    if len(ring) == 0:
        return ring
    out: list[FloatArray] = []
    d = ring @ normal - offset
    n = len(ring)
    for i in range(n):
        j = (i + 1) % n
        a, b = ring[i], ring[j]
        da, db = d[i], d[j]
        if da >= 0:
            out.append(a)
        if (da >= 0) != (db >= 0):
            s = da / (da - db)
            out.append(a + s * (b - a))
    if not out:
        return ring[:0]
    return np.array(out)


def clip_to_box(ring: FloatArray, x0: float, y0: float, x1: float, y1: float) -> FloatArray:
    """Clip a 2-D ring to the axis-aligned box ``[x0, x1] x [y0, y1]``."""
    for normal, off in (
        (np.array([1.0, 0.0]), x0),
        (np.array([-1.0, 0.0]), -x1),
        (np.array([0.0, 1.0]), y0),
        (np.array([0.0, -1.0]), -y1),
    ):
        ring = clip_polygon(ring, normal, off)
        if len(ring) < 3:
            return ring[:0]
    return ring


def intersect_convex(a: FloatArray, b: FloatArray) -> FloatArray:
    """Intersection of two convex positive rings (Sutherland-Hodgman), a positive ring."""
    out = orient_positive(a)
    bb = orient_positive(b)
    for i in range(len(bb)):
        p, q = bb[i], bb[(i + 1) % len(bb)]
        d = q - p
        normal = np.array([-d[1], d[0]])  # interior side of a positive ring
        out = clip_polygon(out, normal, float(normal @ p))
        if len(out) < 3:
            return out[:0]
    return out


def offset_convex(ring: FloatArray, margin: float) -> FloatArray:
    """Shrink (``margin > 0``) a convex positive ring by moving each edge inwards."""
    ring = orient_positive(ring)
    out = ring
    for i in range(len(ring)):
        p, q = ring[i], ring[(i + 1) % len(ring)]
        d = q - p
        nrm = np.array([-d[1], d[0]]) / max(np.linalg.norm(d), 1e-12)
        out = clip_polygon(out, nrm, float(nrm @ p) + margin)
        if len(out) < 3:
            return out[:0]
    return out


def point_in_convex(ring: FloatArray, points: FloatArray) -> np.ndarray:
    """Whether each ``(N, 2)`` point lies inside the convex positive ``ring``."""
    a = ring
    d = np.roll(ring, -1, axis=0) - ring
    rel = points[:, None, :] - a[None, :, :]
    cross = d[None, :, 0] * rel[:, :, 1] - d[None, :, 1] * rel[:, :, 0]
    return np.asarray(np.all(cross >= 0, axis=1))
