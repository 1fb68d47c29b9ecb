"""Stage 5b, uncertainty: 1-sigma error bars of an object's length, width and area.

Independent parts, added in quadrature:
* the plane: the homography's covariance (from the marker-corner noise) is propagated to
  the object's measures along its principal axes (sigma points: the outline is re-mapped
  through the homography moved one standard deviation either way along each eigenvector of
  the covariance; the measures' spread over each pair adds in quadrature);
* the footprint correction, when a height was given: the camera's height above the plane,
  which scales it, is only as good as the focal length it came from, so the correction
  (visible minus footprint size) is taken as good to ``CORRECTION_SIGMA[focal source]``;
* the outline: each side of the min-area rectangle rests on edge points located to
  ``EDGE_SIGMA_FRACTION`` of the outline's measured edge width (at least 0.15 px), scaled
  by the local mm per pixel. The fraction is calibrated: with 0.4, 95 % of the synthesized
  objects' true sizes (seeds 10000+, eight categories, 12 scenes each; not the benchmark's)
  lie inside the 95 % interval;
* the rectangle's own ambiguity: where another orientation's rectangle is nearly as small
  (``ObjectMeasurement.rival_rect_mm``), the outline's noise decides between the two; the
  95 % interval reaches the rival's length and width and the other parts' interval beyond
  (added, not in quadrature);
* the lens, when its distortion was fitted to the photo's own sheet edges or marker sides
  (see photoruler.lens): the object measured again with ``k1`` smaller by its relative
  sigma (at least ``config.LENS_K1_SIGMA_FRACTION`` of its source), on a plane fitted again
  to the markers (the pipeline
  does it and hands the change in length and width in as ``lens_mm``);
* the lens, when none was corrected but the markers' sides show barrel distortion too
  weakly to correct from (``lens.unapplied_barrel_k1``): the change the strongest ``k1``
  they leave possible makes (``lens_bias_mm``, from the pipeline), added whole like the
  rival rectangle, since the lens moves every such object the same way;
* the part over the table, where an object lies across the sheet's edge (flag
  ``sheet_edge``): there it is told from the table by its colour alone, and may be lost, cut
  short or take in some of the table; ``config.SHEET_EDGE_BEYOND_FRACTION`` of that part's
  extent along the length and the width (``ObjectMeasurement.beyond_sheet_mm``), and of its
  bounding box for the area, added whole.
"""

from __future__ import annotations

import numpy as np

from .config import OUTLINE_GAPS_SIGMA_MULT, SHEET_EDGE_BEYOND_FRACTION
from .types import FloatArray, ObjectMeasurement, Plane, Uncertainty

EDGE_SIGMA_FLOOR_PX = 0.15
EDGE_SIGMA_FRACTION = 0.4  # of the edge width (1 sigma of its blur): see the module doc
# relative 1-sigma of the footprint correction by where the focal length came from: a
# calibrated profile; EXIF FocalLengthIn35mmFilm (whole mm, ~2 % on a phone's 24-28 mm, plus
# the pose from the markers); the homography (needs a tilted view); an assumed field of view.
# Measured on thick scenes with EXIF (seeds 20000+): the errors' robust spread is 0.6-1.6 %
# of the correction, and 3 % puts 95 % of them within the 95 % interval.
CORRECTION_SIGMA = {"profile": 0.01, "exif-35mm": 0.03, "homography": 0.06, "assumed": 0.15}
_OUTLINE_POINTS = 96  # the outline is thinned to about this many points for the plane part


def _map_each(hs: FloatArray, pts: FloatArray) -> FloatArray:
    """``(N, 2)`` points mapped by each of ``(M, 3, 3)`` homographies: ``(M, N, 2)``.

    Row by row, each sum as (h0 x + h2) + h1 y: the order in which
    ``np.einsum("kij,nj->kni", hs, [x, y, 1])`` summed it (its bits, a quarter of its time).
    """
    px, py = pts[:, 0], pts[:, 1]
    q = [(hs[:, i, 0, None] * px + hs[:, i, 2, None]) + hs[:, i, 1, None] * py for i in range(3)]
    out: FloatArray = np.empty((len(hs), len(pts), 2))
    for c in range(2):  # axis by axis: dividing by q[..., 2:3] broadcast over 2 is slower
        np.divide(q[c], q[2], out=out[..., c])
    return out


def plane_sigma_points(plane: Plane) -> FloatArray | None:
    """The plane's homography moved one standard deviation either way along each
    eigenvector of its covariance: ``(2K, 3, 3)``, the K moved one way first, then the K
    moved the other way; None without a (finite, non-zero) covariance.

    A measure ``f`` taken through each has the 1-sigma
    ``sqrt(sum(((f[:K] - f[K:]) / 2) ** 2))`` from the plane (map the points undistorted,
    as ``Plane.to_plane`` does, when ``plane.camera`` has distortion).
    """
    cov = plane.covariance
    if cov is None or not np.all(np.isfinite(cov)):
        return None
    lam, vec = np.linalg.eigh(0.5 * (cov + cov.T))
    steps = (np.sqrt(np.clip(lam, 0.0, None))[:, None] * vec.T)[lam > 0]  # (K, 8)
    if len(steps) == 0:
        return None
    base = (plane.image_to_plane / plane.image_to_plane[2, 2]).ravel()[:8]
    hs = np.concatenate([base + steps, base - steps])
    return np.concatenate([hs, np.ones((len(hs), 1))], axis=1).reshape(-1, 3, 3)


def _plane_part(o: ObjectMeasurement, plane: Plane) -> tuple[float, float, float]:
    """1-sigma of (length, width, area) from the homography's covariance alone (mm, mm²)."""
    hs = plane_sigma_points(plane)
    if hs is None:
        return 0.0, 0.0, 0.0
    pts = o.contour_px
    if len(pts) > _OUTLINE_POINTS:
        pts = pts[:: len(pts) // _OUTLINE_POINTS]
    if plane.camera is not None and plane.camera.distortion:
        pts = plane.camera.undistort(pts)
    mm = _map_each(hs, pts)  # (2K, N, 2)
    # the rectangle keeps its orientation: its sides' extents along the long and short axes
    a = np.radians(o.angle_deg)
    u = np.array([np.cos(a), np.sin(a)])
    v = np.array([-u[1], u[0]])
    pa, pb = mm @ u, mm @ v
    length = pa.max(axis=1) - pa.min(axis=1)
    width = pb.max(axis=1) - pb.min(axis=1)
    x, y = mm[..., 0], mm[..., 1]
    x_next = np.concatenate([x[:, 1:], x[:, :1]], axis=1)  # np.roll(x, -1, axis=1), faster
    y_next = np.concatenate([y[:, 1:], y[:, :1]], axis=1)
    area = 0.5 * np.abs(np.sum(x * y_next - y * x_next, axis=1))
    k = len(hs) // 2
    return tuple(  # type: ignore[return-value]
        float(np.sqrt(np.sum(((f[:k] - f[k:]) / 2.0) ** 2))) for f in (length, width, area)
    )


def object_uncertainty(
    o: ObjectMeasurement,
    plane: Plane,
    *,
    soft_outline: bool = False,
    soft_edge_px: float | None = None,
    gaps: bool = False,
    lens_mm: tuple[float, float] | None = None,
    lens_bias_mm: tuple[float, float, float] | None = None,
) -> Uncertainty:
    """1-sigma uncertainty of ``o``'s length, width and area (see module doc).

    A ``soft_outline`` (an edge far wider than the photo's own, see the pipeline's flag) lies
    somewhere on a ramp, not on a step: each side is then located only to the ramp's own
    width (1 sigma), not to a fraction of it; ``soft_edge_px`` is that width where only a
    stretch of the outline is soft (its softest eighth), else the outline's median edge.
    An outline with ``gaps`` (no edge found along part of it, see the pipeline's flag
    "outline_gaps") is located only to ``OUTLINE_GAPS_SIGMA_MULT`` times that.
    ``lens_mm``: the 1-sigma (length, width) from a lens distortion fitted to the photo
    itself (the pipeline measures the object again with k1 one sigma off), in quadrature.
    ``lens_bias_mm``: where no distortion was corrected, the change in (length, width, area) the
    strongest barrel distortion the photo leaves possible would make (see
    ``lens.unapplied_barrel_k1``); added whole, as the rival rectangle is.
    """
    # part 1: the plane
    sl, sw, sa = _plane_part(o, plane)
    # part 2: the outline's own edge location
    mmpp = plane.mm_per_px_near(o.contour_px)
    fraction = 1.0 if soft_outline else EDGE_SIGMA_FRACTION
    width_px = soft_edge_px if soft_outline and soft_edge_px else o.edge_sharpness_px
    edge_px = max(EDGE_SIGMA_FLOOR_PX, fraction * width_px)
    if gaps:
        edge_px *= OUTLINE_GAPS_SIGMA_MULT
    side = edge_px * mmpp
    el = float(np.sqrt(2.0) * side)
    ew = el
    ea = float(side * 2.0 * (o.length_mm + o.width_mm) / np.sqrt(max(len(o.contour_px), 1) / 8.0))
    cl = cw = 0.0
    if o.height_correction_mm is not None:
        source = plane.camera.focal_source if plane.camera is not None else "assumed"
        q = CORRECTION_SIGMA.get(source, CORRECTION_SIGMA["assumed"])
        cl, cw = q * abs(o.height_correction_mm[0]), q * abs(o.height_correction_mm[1])
    ll, lw = lens_mm if lens_mm is not None else (0.0, 0.0)
    rl = rw = 0.0
    if o.rival_rect_mm is not None:
        rl = abs(o.rival_rect_mm[0] - o.length_mm) / 1.96
        rw = abs(o.rival_rect_mm[1] - o.width_mm) / 1.96
    ra = 0.0
    if lens_bias_mm is not None:
        rl += abs(lens_bias_mm[0]) / 1.96
        rw += abs(lens_bias_mm[1]) / 1.96
        ra = abs(lens_bias_mm[2]) / 1.96
    if o.beyond_sheet_mm is not None:
        # the part over the table beyond the sheet's edge may be lost or cut short, or take in
        # some of the table: the interval reaches a fraction of that part's own extent further
        # (its area by that fraction of the part's bounding box)
        bl, bw = o.beyond_sheet_mm
        rl += SHEET_EDGE_BEYOND_FRACTION * bl / 1.96
        rw += SHEET_EDGE_BEYOND_FRACTION * bw / 1.96
        ra += SHEET_EDGE_BEYOND_FRACTION * bl * bw / 1.96
    return Uncertainty(
        # the rival and the lens bias added whole, not in quadrature: the interval reaches
        # their values and then those values' own interval beyond
        length_mm=float(np.sqrt(sl**2 + el**2 + cl**2 + ll**2)) + rl,
        width_mm=float(np.sqrt(sw**2 + ew**2 + cw**2 + lw**2)) + rw,
        area_mm2=float(np.hypot(sa, ea)) + ra,
    )
