"""Stage 5b, uncertainty: 1-sigma error bars of an object's length, width and area.

Two independent parts, added in quadrature:
* the plane: the homography's covariance (from the marker-corner noise) is sampled, and the
  object's outline is re-measured through every sample;
* the outline: each side of the min-area rectangle rests on a few extreme edge points,
  each located to about a quarter of the edge's blur width (at least 0.15 px), scaled by
  the local mm per pixel.
"""

from __future__ import annotations

import numpy as np

from .geometry import min_area_rect, polygon_area
from .types import ObjectMeasurement, Plane, Uncertainty, apply_homography

EDGE_SIGMA_FLOOR_PX = 0.15
_SAMPLES = 32


def object_uncertainty(o: ObjectMeasurement, plane: Plane, *, seed: int = 0) -> Uncertainty:
    """1-sigma uncertainty of ``o``'s length, width and area (see module doc)."""
    pts = o.contour_px
    if len(pts) > 96:
        pts = pts[:: len(pts) // 96]
    # part 1: the plane
    sl = sw = sa = 0.0
    cov = plane.covariance
    if cov is not None and np.all(np.isfinite(cov)):
        rng = np.random.default_rng(seed)
        base = (plane.image_to_plane / plane.image_to_plane[2, 2]).ravel()[:8]
        try:
            draws = rng.multivariate_normal(base, cov, size=_SAMPLES, method="eigh")
        except (np.linalg.LinAlgError, ValueError):
            draws = np.zeros((0, 8))
        lengths, widths, areas = [], [], []
        for d in draws:
            h = np.append(d, 1.0).reshape(3, 3)
            mm = apply_homography(h, pts)
            _, length, width, _ = min_area_rect(mm)
            lengths.append(length)
            widths.append(width)
            areas.append(polygon_area(mm))
        if len(lengths) > 2:
            sl, sw, sa = float(np.std(lengths)), float(np.std(widths)), float(np.std(areas))
    # part 2: the outline's own edge location
    mmpp = plane.mm_per_px_near(o.contour_px)
    edge_px = max(EDGE_SIGMA_FLOOR_PX, 0.25 * float(getattr(o, "edge_sharpness_px", 1.0) or 1.0))
    side = edge_px * mmpp
    el = float(np.sqrt(2.0) * side)
    ew = el
    ea = float(side * 2.0 * (o.length_mm + o.width_mm) / np.sqrt(max(len(o.contour_px), 1) / 8.0))
    return Uncertainty(
        length_mm=float(np.hypot(sl, el)),
        width_mm=float(np.hypot(sw, ew)),
        area_mm2=float(np.hypot(sa, ea)),
    )
