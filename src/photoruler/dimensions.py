"""Stage 5, measure on the plane: each object's outline mapped to mm, and its measures there.

Convention: image points (x, y) in pixels, integer = pixel centre; plane points in mm.
``angle_deg`` is the long side's angle to the plane's x axis (the reference marker's top
edge), in [0, 180), positive towards the plane's +y.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .geometry import feret_diameters, min_area_rect, perimeter, polygon_area, raise_to_plane
from .types import FloatArray, ObjectMeasurement, ObjectRegion, Plane, Uncertainty


def footprint_from_outline(
    outline_mm: FloatArray, camera_xyz_mm: FloatArray, height_mm: float
) -> FloatArray:
    """Recover a prism's footprint (z = 0) from its visible outline and its height.

    Seen from a camera at C, the top face (height h) appears on the plane magnified about
    the camera's foot point by H / (H - h): on the side of the outline facing away from the
    camera the visible edge is the top face's, on the side facing it the bottom edge (the
    wall between them faces the camera). Points of the far side are moved back to z = 0.
    """
    q = np.asarray(outline_mm, float)
    if height_mm <= 0 or len(q) < 3:
        return q.copy()
    n = len(q)
    tang = np.roll(q, -2, axis=0) - np.roll(q, 2, axis=0)
    area2 = float(np.sum(q[:, 0] * np.roll(q[:, 1], -1) - np.roll(q[:, 0], -1) * q[:, 1]))
    normal = np.stack([tang[:, 1], -tang[:, 0]], axis=1)
    if area2 < 0:
        normal = -normal
    foot = np.asarray(camera_xyz_mm, float)[:2]
    away = np.einsum("ij,ij->i", normal, q - foot[None, :]) > 0
    lowered = raise_to_plane(q, camera_xyz_mm, height_mm)
    out = np.where(away[:, None], lowered, q)
    del n
    return np.asarray(out)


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
    shape_mm = contour_mm
    if height_mm and plane.pose is not None:
        shape_mm = footprint_from_outline(contour_mm, plane.pose.center_mm, height_mm)
    center_mm, length, width, angle = min_area_rect(shape_mm)
    area = polygon_area(shape_mm)
    fmax, fmin = feret_diameters(shape_mm)
    center_px = plane.to_image(center_mm[None, :])[0]
    flags = ["touches_border"] if r.touches_border else []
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
    )


def with_uncertainty(
    m: ObjectMeasurement, sigma: Uncertainty, flags: tuple[str, ...] = ()
) -> ObjectMeasurement:
    """A copy of ``m`` carrying its uncertainty and extra flags."""
    from dataclasses import replace

    return replace(m, sigma_mm=sigma, flags=tuple(dict.fromkeys(m.flags + flags)))
