"""Stage 5, measure on the plane: each object's outline mapped to mm, and its measures there.

Convention: image points (x, y) in pixels, integer = pixel centre; plane points in mm.
``angle_deg`` is the long side's angle to the plane's x axis (the reference marker's top
edge), in [0, 180), positive towards the plane's +y.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .config import RIVAL_RECT_AREA_FRACTION, RIVAL_RECT_VALLEY_FRACTION, SHEET_EDGE_MIN_MM
from .errors import ConfigError
from .geometry import (
    STRAIGHT_BAND_PX,
    convex_hull,
    feret_diameters,
    min_area_rect,
    outward_normals,
    perimeter,
    polygon_area,
    rect_along,
    rival_rect,
    signed_area,
)
from .types import FloatArray, ObjectMeasurement, ObjectRegion, Plane, Uncertainty


def footprint_from_outline(
    outline_mm: FloatArray, camera_xyz_mm: FloatArray, height_mm: float, *, directions: int = 720
) -> FloatArray:
    """Recover a prism's footprint (z = 0) from its visible outline and its height.

    Seen from a camera centre C at height H, the top face (height h) appears on the plane
    as the footprint F magnified about the camera's foot point c by k = H / (H - h), and the
    visible outline S is the convex hull of F and that image. In support functions,
    ``h_S(u) = max(h_F(u), k h_F(u) + (1 - k) c.u)``, which inverts direction by direction:
    ``h_F(u) = (h_S(u) + (k - 1) c.u) / k`` where ``h_S(u) >= c.u`` (the top face's edge is
    the outline there), else ``h_F(u) = h_S(u)`` (the bottom edge is). The footprint is the
    polygon of those support lines: exact for convex objects, the convex hull otherwise.
    """
    q = np.asarray(outline_mm, float)
    if height_mm <= 0 or len(q) < 3:
        return q.copy()
    cam = np.asarray(camera_xyz_mm, float)
    big_h = float(cam[2])
    if not big_h > height_mm:
        raise ConfigError(
            f"object height {height_mm:g} mm is not below the camera (about {big_h:.0f} mm above the plane)"
        )
    k = big_h / (big_h - height_mm)
    hull = convex_hull(q)
    theta = np.linspace(0.0, 2.0 * np.pi, directions, endpoint=False)
    u = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    h_s = (hull @ u.T).max(axis=0)
    cu = u @ cam[:2]
    h_f = np.where(h_s >= cu, (h_s + (k - 1.0) * cu) / k, h_s)
    u2 = np.roll(u, -1, axis=0)
    h2 = np.roll(h_f, -1)
    det = u[:, 0] * u2[:, 1] - u[:, 1] * u2[:, 0]
    x = (h_f * u2[:, 1] - h2 * u[:, 1]) / det
    y = (u[:, 0] * h2 - u2[:, 0] * h_f) / det
    pts = np.stack([x, y], axis=1)
    # keep the vertices inside every half-plane: where the recovered support function is not
    # exactly convex, neighbouring lines would otherwise cross outside the footprint
    inside = (pts @ u.T <= h_f[None, :] + 1e-6 * (1.0 + np.abs(h_f[None, :]))).all(axis=1)
    pts = pts[inside & np.isfinite(pts).all(axis=1)]
    if len(pts) < 3:
        return hull
    return convex_hull(pts)


def footprint_outline(
    outline_mm: FloatArray, camera_xyz_mm: FloatArray, height_mm: float, *, tolerance_mm: float
) -> FloatArray:
    """A prism's footprint outline (z = 0) from its ordered visible outline and its height.

    Point by point: where the outline's outward normal ``n`` points away from the camera's
    foot point c (``n . (q - c) > 0``), the outline is the top face's edge, seen magnified
    about c by k = H / (H - h), and is moved back by 1 / k; where it points towards c, it is
    the bottom edge on the plane and stays. The silhouettes of vertical edges (seen along
    the ray from c) fit neither and land outside the footprint: every point further than
    ``tolerance_mm`` outside the support-line footprint (:func:`footprint_from_outline`,
    exact for convex objects) is dropped. What remains keeps the outline's order and
    density, so its straight sides are still found
    (:func:`photoruler.geometry.straight_side`) where the hull alone has only corners.
    """
    q = np.asarray(outline_mm, float)
    if height_mm <= 0 or len(q) < 8:
        return footprint_from_outline(q, camera_xyz_mm, height_mm)
    hull = footprint_from_outline(q, camera_xyz_mm, height_mm)  # checks the height
    cam = np.asarray(camera_xyz_mm, float)
    k = float(cam[2]) / (float(cam[2]) - height_mm)
    top = (outward_normals(q) * (q - cam[None, :2])).sum(axis=1) > 0
    out = np.where(top[:, None], cam[None, :2] + (q - cam[None, :2]) / k, q)
    # distance outside the convex footprint: the largest excess over its edges' lines
    e = np.roll(hull, -1, axis=0) - hull
    ln = np.linalg.norm(e, axis=1)
    ok = ln > 1e-12
    nrm = np.stack([e[ok, 1], -e[ok, 0]], axis=1) / ln[ok, None]
    if signed_area(hull) < 0:
        nrm = -nrm
    excess = (out @ nrm.T - (hull[ok] * nrm).sum(axis=1)[None, :]).max(axis=1)
    inside = excess <= tolerance_mm
    return out[inside] if int(inside.sum()) >= 8 else hull


def measure_objects(
    regions: list[ObjectRegion],
    plane: Plane,
    *,
    heights_mm: float | Mapping[int, float] | None = None,
) -> list[ObjectMeasurement]:
    """Measure every segmented object on the plane.

    Args:
        regions: segmented outlines in image pixels.
        plane: the fitted plane.
        heights_mm: object height for the footprint correction: one value for all objects,
            or a mapping from object id to height; None measures the visible outline.
    """
    out = []
    for r in regions:
        h = heights_mm.get(r.id) if isinstance(heights_mm, Mapping) else heights_mm
        out.append(measure_region(r, plane, height_mm=h))
    return out


def measure_region(
    r: ObjectRegion, plane: Plane, *, height_mm: float | None = None
) -> ObjectMeasurement:
    """Measures of one outline on the plane (see module doc)."""
    contour_mm = plane.to_plane(r.contour_px)
    band_mm = STRAIGHT_BAND_PX * plane.mm_per_px_near(r.contour_px)
    shape_mm = contour_mm
    if height_mm and plane.pose is not None:
        shape_mm = footprint_outline(
            contour_mm, plane.pose.center_mm, height_mm, tolerance_mm=0.05 * band_mm
        )
    center_mm, length, width, angle = min_area_rect(shape_mm, straight_band=band_mm)
    correction = None
    if shape_mm is not contour_mm:
        _, seen_l, seen_w, _ = min_area_rect(contour_mm, straight_band=band_mm)
        correction = (seen_l - length, seen_w - width)
    area = polygon_area(shape_mm)
    fmax, fmin = feret_diameters(shape_mm, straight_band=band_mm)
    # both take their sides from straight runs, in slightly different directions: the caliper
    # minimum can exceed the rectangle's width by that noise, never in truth
    fmin = min(fmin, width)
    center_px = plane.to_image(center_mm[None, :])[0]
    flags = ["touches_border"] if r.touches_border else []
    beyond_mm = None
    if r.at_sheet_edge_mm >= SHEET_EDGE_MIN_MM:
        flags.append("sheet_edge")
        if r.beyond_sheet is not None:
            beyond_mm = _extent_along(contour_mm[r.beyond_sheet], angle)
    # a rectangle nearly as small in another orientation: which one is the minimum turns on
    # the outline's noise (a box seen at an angle: a hexagon)
    rival = rival_rect(
        shape_mm,
        max_area_ratio=1.0 + RIVAL_RECT_AREA_FRACTION,
        valley_area_ratio=1.0 + RIVAL_RECT_VALLEY_FRACTION,
    )
    rival_mm = None
    if rival is not None:
        _, rival_l, rival_w, _ = rect_along(shape_mm, rival[0], straight_band=band_mm)
        rival_mm = (rival_l, rival_w)
        flags.append("ambiguous_rectangle")
    return ObjectMeasurement(
        id=r.id,
        center_px=(float(center_px[0]), float(center_px[1])),
        length_mm=length,
        width_mm=width,
        angle_deg=angle,
        area_mm2=area,
        perimeter_mm=perimeter(shape_mm),
        feret_max_mm=fmax,
        feret_min_mm=fmin,
        equivalent_diameter_mm=float(np.sqrt(4.0 * area / np.pi)),
        touches_border=r.touches_border,
        contour_px=r.contour_px,
        contour_mm=shape_mm,
        height_mm=float(height_mm) if height_mm else None,
        sigma_mm=None,
        flags=tuple(flags),
        edge_sharpness_px=r.edge_sharpness_px,
        softest_edge_px=r.softest_edge_px,
        rival_rect_mm=rival_mm,
        height_correction_mm=correction,
        beyond_sheet_mm=beyond_mm,
        edge_found_fraction=r.edge_found_fraction,
    )


def _extent_along(pts_mm: FloatArray, angle_deg: float) -> tuple[float, float]:
    """(along the length, along the width) extent in mm of points on the plane, for a
    rectangle whose long side makes ``angle_deg`` with the plane's x axis."""
    a = np.radians(angle_deg)
    u = np.array([np.cos(a), np.sin(a)])
    v = np.array([-np.sin(a), np.cos(a)])
    return float(np.ptp(pts_mm @ u)), float(np.ptp(pts_mm @ v))


def with_uncertainty(
    m: ObjectMeasurement, sigma: Uncertainty, flags: tuple[str, ...] = ()
) -> ObjectMeasurement:
    """A copy of ``m`` carrying its uncertainty and extra flags."""
    from dataclasses import replace

    return replace(m, sigma_mm=sigma, flags=tuple(dict.fromkeys(m.flags + flags)))
