"""Stage 2, detect markers: find ArUco/AprilTag markers and locate their corners sub-pixel.

Convention: points are (x, y) in pixels of the loaded image, integer = pixel centre.
Corners come in OpenCV order TL, TR, BR, BL of the marker as printed.

Corner refinement ``"edges"`` (the default) fits a straight line to each side of the
marker's black square from sub-pixel edge samples (the 50 % crossing of intensity
profiles taken across the side) and intersects adjacent lines. It uses every pixel
along the sides instead of a small window around each corner, which is why it stays
accurate on markers only 20-80 px wide, where OpenCV's corner methods lose 1-5 % of
the side. The profiles reach 0.6 module (at least 1.5 px) inside and outside the side
and cover all but 3 % of it at each end. Markers under 16 px wide,
where the profiles of a side overlap the neighbouring cells, go on to ``"model"``.

On sharp photos (edges going from light to dark within one pixel, as in small webcam
JPEGs) the crossings are pulled towards pixel boundaries ("pixel locking", up to 0.3 px).
Along a tilted side this averages out; a side within a few degrees of a pixel axis would
shift and tilt, putting a 24 px marker's corners 0.3 px off. So the locking error, a
periodic function of the sub-pixel phase, is fitted to the sides of all markers of the
photo together and taken off the sides that cross fewer than 3 pixel rows or columns
(see ``_fit_sides``). Photos with less than 0.1 px of it are left as they are, and a
marker with such a side then reports that much as ``locking_px``, the noise its corners
keep.

Corner refinement ``"model"`` starts from the edge fit and fits a rendered model of the
whole marker (its known cells and a strip of quiet zone, mapped through the corners'
homography, Gaussian blur, dark and light levels with a linear gradient) to the pixels by
least squares. On synthetic markers of 10-30 px it is the most accurate method (about
0.015 px); on real prints of 20-90 px it is not better than the edge fit (the print and
the camera do not follow the model exactly), so ``"edges"`` uses it for tiny markers only.

OpenCV's own methods ("apriltag", "subpix", "contour", "none") stay selectable for
comparison (see benchmarks/corners.py and benchmarks/real_photos.py).

A camera blurs light and then encodes it (a tone curve), which puts an edge's 50 % level on
its dark side: dark squares read small, by 0.1-0.3 px at each edge on real photos (0.3-2 %
of a marker's side). ``undo_edge_shrink`` measures that shrink on the markers themselves:
a marker's black border is one module wide, so the border's inner edges (where a white
cell adjoins it) lie one module inside the outer ones, and the border measures
``2 (1 - 1/n) d`` less than a module (n modules across) where dark areas shrink by ``d``.
Where the photo's ``d`` is significant the markers' sides are moved out by it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import Any, NamedTuple

import cv2
import numpy as np

from .geometry import signed_area
from .imaging import Pyramid, as_pyramid
from .layouts import canonical_dictionary_name, dictionary_by_name
from .types import CameraModel, EdgeShrink, FloatArray, MarkerDetection, apply_homography

_REFINE = {
    "apriltag": cv2.aruco.CORNER_REFINE_APRILTAG,
    "subpix": cv2.aruco.CORNER_REFINE_SUBPIX,
    "contour": cv2.aruco.CORNER_REFINE_CONTOUR,
    "none": cv2.aruco.CORNER_REFINE_NONE,
    "edges": cv2.aruco.CORNER_REFINE_NONE,
    "model": cv2.aruco.CORNER_REFINE_NONE,
}

_REACH_IN = 0.6  # profile reach inside the black border, in modules (chosen on the real photos)
_REACH_OUT = 0.6  # and outside, into the quiet zone
_REACH_IN_MAX_PX = 20.0  # ... but at most this far inside
_REACH_OUT_MAX_PX = 30.0  # and outside
_TRIM = 0.03  # fraction of each side left out at both ends (chosen on real and synthetic photos)
_MODEL_BELOW_PX = 16.0  # "edges" hands markers narrower than this to the model fit
_MODEL_MAX_SPAN_PX = 48.0  # the model fit uses every pixel of markers up to this wide
_MODEL_RING = 0.6  # the model fit covers the marker and this many modules of quiet zone
# pixel locking (see _fit_sides); chosen on the real photos' leave-one-out corner check
_LOCK_NODES = 7  # free nodes of the locking error on the half pixel (see _locking_basis)
_LOCK_MAX_DEG = 10.0  # the locking error is fitted on sides this close to a pixel axis
_LOCK_MAX_SWEEP_PX = 3.0  # and taken off sides crossing fewer pixel rows or columns
_LOCK_MIN_GAIN = 0.1  # the modelled measurement keeps this much of a true shift (see _monotone)
_LOCK_MIN_PX = 0.1  # a photo whose locking error stays under this is left uncorrected
_LOCK_ROUNDS = 3  # rounds of the pooled fit (the error, then the lines)
_LOCK_STEPS = 20  # at most this many Newton steps per line
_LOCK_TOL_PX = 1e-3  # a line whose step is smaller than this has converged
# the edge shrink (see undo_edge_shrink)
_SHRINK_MARKERS = 8  # the largest this many markers measure it
_SHRINK_MIN_MODULE_PX = 2.0  # a smaller module's edges blur into each other
# the measurement's own systematic error, the least standard error it is given: the
# synthesizer's photos without a tone curve show none, but measure up to 0.04 px flat-on and
# 0.055 px through a fitted lens (``lens``, seeds 2000-2024)
_SHRINK_SIGMA_FLOOR_PX = 0.03
_SHRINK_SIGNIFICANCE = 2.0  # a shrink within this many standard errors of none is left alone
_SHRINK_REACH = 0.6  # the profiles reach this many modules either side of an edge
_SHRINK_LEVEL = 0.2  # the levels are medians over this many modules at the profile's ends
DETECT_LONG_SIDE_PX = 2000  # markers are searched on an image at most this large
# markers are first looked for one halving further down, and taken from there when every one
# found is at least this wide there (px): 14 px, the least the detector reads, is 3.5x less
COARSE_MIN_SIDE_PX = 48.0
# where the coarse copy's finds do not stand (one of them is narrower than that), the search
# one halving up looks only for what the coarse copy could have missed, markers under 14
# coarse px (28 px there, modules of 4 px at most): OpenCV's thresholding windows of 3 and
# 13 px find those, and its 23 px window, a third of the work, adds nothing for them
_FINE_WINDOWS_PX = (3, 13)
# ... and only around what the coarse copy saw: its markers, and the squares under
# COARSE_MIN_SIDE_PX it could not decode (OpenCV's least perimeter is the same share of
# either copy's width, so a small marker the search one halving up can find is a square the
# coarse copy sees; a wider square it could not decode is no marker). Each is searched in a
# crop reaching a quarter of its side plus this margin (px of that copy) beyond it: the
# thresholding windows (13 px), the marker's border and its quiet zone as in the whole copy
_FINE_MARGIN_PX = 16
_FINE_REACH = 0.25
# more squares than this (a textured table's grain), or crops covering more than this share
# of the copy: the whole copy is searched, as the crops would save nothing
_FINE_MAX_SQUARES = 48
_FINE_MAX_AREA_FRACTION = 0.25
_DETECT_SLACK = 1.02  # ... give or take this factor, so that it is reached by halvings

SURVEY_DICTIONARIES = (
    "DICT_4X4_50",
    "DICT_5X5_50",
    "DICT_6X6_250",
    "DICT_7X7_50",
    "DICT_ARUCO_ORIGINAL",
    "DICT_APRILTAG_36H11",
    "DICT_ARUCO_MIP_36H12",
)


@dataclass(frozen=True, slots=True)
class DetectionReport:
    """What a failed search saw, for the error message."""

    candidates: int  # square candidates that did not decode
    others: tuple[tuple[str, int], ...]  # (dictionary, count) of markers of other dictionaries
    mirrored: int = 0  # markers of the dictionary asked for that decode in the photo flipped


def display_name(dictionary: str) -> str:
    """The name a dictionary is reported under: canonical OpenCV name, or the file's name."""
    name = canonical_dictionary_name(dictionary)
    return Path(name).name if name != name.upper() or "/" in name else name


def to_gray(image: np.ndarray) -> np.ndarray:
    """8-bit single-channel view of a BGR or gray image."""
    if image.ndim == 2:
        return image
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)


def _detector(
    dictionary: str,
    *,
    inverted: bool,
    refinement: str,
    windows_px: tuple[int, int] | None = None,
) -> cv2.aruco.ArucoDetector:
    """OpenCV's detector; ``windows_px``: (smallest, largest) adaptive-threshold window, in
    OpenCV's steps of 10 px (default: its own, 3 to 23)."""
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = _REFINE[refinement]
    params.detectInvertedMarker = bool(inverted)
    if windows_px is not None:
        params.adaptiveThreshWinSizeMin, params.adaptiveThreshWinSizeMax = windows_px
    return cv2.aruco.ArucoDetector(dictionary_by_name(dictionary), params)


def _search_halvings(shape: tuple[int, ...]) -> int:
    """How many halvings bring an image of this shape to the search size (0: none)."""
    h, w = shape[:2]
    f = max(w, h) / DETECT_LONG_SIDE_PX
    if f <= 1.0:
        return 0
    # halvings: OpenCV's 2x2 area averaging is fast, other factors are ~10x slower (a
    # 4032 x 3024 phone photo would need 3); the result may exceed the limit by 2 %
    return max(1, int(np.ceil(np.log2(f / _DETECT_SLACK))))


class _Coarse(NamedTuple):
    """The markers found one halving below the search size (see ``_coarse_search``)."""

    corners: Any  # OpenCV's, in the coarse copy's pixels
    ids: Any
    factor: float  # coarse px -> full-image px
    stands: bool  # every one at least COARSE_MIN_SIDE_PX wide: no smaller one can be missed
    rejected: Any  # the squares it saw and could not decode (OpenCV's), coarse px


def _coarse_search(
    det: cv2.aruco.ArucoDetector, pyr: Pyramid, require_ids: Sequence[int] | None
) -> _Coarse | None:
    """The markers found one halving below the search size; None when none is found there
    or an id of ``require_ids`` is not among them (the search then runs as usual).

    A quarter of the pixels to search; the corners are refined at full resolution either
    way. They stand when every one found is at least ``COARSE_MIN_SIDE_PX`` wide: any
    marker too small to be seen there is 3.5x smaller than the smallest one seen, a distance
    ratio of 3.5 within one photo. Else only what it could have missed is searched for one
    halving up, around what it saw (see ``_fine_search``), and its finds are kept beside those.
    """
    coarse = to_gray(pyr.level(_search_halvings(pyr.base.shape) + 1))
    if min(coarse.shape[:2]) < 2 * COARSE_MIN_SIDE_PX:
        return None
    corners, ids, rejected = det.detectMarkers(coarse)
    if ids is None or len(ids) == 0:
        return None
    if not {int(i) for i in (require_ids or ())} <= {int(i) for i in ids.ravel()}:
        return None  # a marker the caller named is not seen there
    sides = [
        float(np.min(np.linalg.norm(np.roll(c.reshape(4, 2), -1, 0) - c.reshape(4, 2), axis=1)))
        for c in corners
    ]
    factor = pyr.base.shape[1] / coarse.shape[1]
    return _Coarse(corners, ids, factor, min(sides) >= COARSE_MIN_SIDE_PX, rejected)


def _to_full(corners: Any, ids: Any, factor: float) -> list[tuple[int, FloatArray]]:
    """OpenCV's detections as (id, (4, 2) corners in full-image px), from an image ``factor``
    times smaller (a px (x, y) there covers ((x + 0.5) f - 0.5, (y + 0.5) f - 0.5))."""
    if ids is None:
        return []
    out = []
    for c, i in zip(corners, ids.ravel(), strict=True):
        pts: FloatArray = c.reshape(4, 2).astype(np.float64)
        out.append((int(i), pts if factor == 1.0 else (pts + 0.5) * factor - 0.5))
    return out


def _fine_boxes(
    squares: list[FloatArray], shape: tuple[int, ...]
) -> list[tuple[int, int, int, int]]:
    """Crops (x0, y0, x1, y1) of an image of this shape around each square (4 corners, its
    px), reaching ``_FINE_REACH`` of its side plus ``_FINE_MARGIN_PX`` beyond it; crops that
    overlap merged."""
    h, w = shape[:2]
    boxes = []
    for q in squares:
        reach = _FINE_REACH * float(np.ptp(q, axis=0).max()) + _FINE_MARGIN_PX
        lo, hi = q.min(axis=0) - reach, q.max(axis=0) + reach
        boxes.append(
            [max(0, int(lo[0])), max(0, int(lo[1])), min(w, int(hi[0]) + 2), min(h, int(hi[1]) + 2)]
        )
    merged = True
    while merged:  # union of overlapping crops, until none overlap
        merged = False
        for i in range(len(boxes)):
            for j in range(i + 1, len(boxes)):
                a, b = boxes[i], boxes[j]
                if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]:
                    boxes[i] = [min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])]
                    del boxes[j]
                    merged = True
                    break
            if merged:
                break
    return [(x0, y0, x1, y1) for x0, y0, x1, y1 in boxes]


def _fine_squares(coarse: _Coarse, up: float) -> list[FloatArray]:
    """The coarse copy's markers and its undecoded squares under COARSE_MIN_SIDE_PX, as
    (4, 2) corners in the px of a copy ``up`` times larger."""
    squares = [np.asarray(c, np.float64).reshape(4, 2) for c in coarse.corners]
    for c in () if coarse.rejected is None else coarse.rejected:
        q = np.asarray(c, np.float64).reshape(4, 2)
        if float(np.min(np.linalg.norm(np.roll(q, -1, 0) - q, axis=1))) < COARSE_MIN_SIDE_PX:
            squares.append(q)
    return [(q + 0.5) * up - 0.5 for q in squares]


def _fine_search(
    small: np.ndarray, coarse: _Coarse, factor: float, *, dictionary: str, inverted: bool
) -> list[tuple[int, FloatArray]]:
    """The markers the search one halving up the coarse copy finds (``small``: that copy,
    ``factor`` its px -> full-image px), as (id, full-image corners), with OpenCV's two
    smaller thresholding windows (see ``_FINE_WINDOWS_PX``): in crops around the coarse
    copy's markers and undecoded squares, or, where those are many or wide, in all of it."""
    squares = _fine_squares(coarse, coarse.factor / factor)
    boxes = _fine_boxes(squares, small.shape) if len(squares) <= _FINE_MAX_SQUARES else []
    area = sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in boxes)
    det = _detector(dictionary, inverted=inverted, refinement="none", windows_px=_FINE_WINDOWS_PX)
    if not boxes or area > _FINE_MAX_AREA_FRACTION * small.shape[0] * small.shape[1]:
        corners, found_ids, _ = det.detectMarkers(small)
        return _to_full(corners, found_ids, factor)
    # OpenCV's least and largest perimeters are shares of the image's long side: scaled to
    # each crop, so that a crop finds the markers the whole copy would (one detector for
    # all the crops: a custom dictionary is read from its file once)
    side = float(max(small.shape[:2]))
    params = det.getDetectorParameters()
    rates = params.minMarkerPerimeterRate, params.maxMarkerPerimeterRate
    out: list[tuple[int, FloatArray]] = []
    for x0, y0, x1, y1 in boxes:
        crop = np.ascontiguousarray(small[y0:y1, x0:x1])
        scale = side / max(crop.shape[:2])
        params.minMarkerPerimeterRate = rates[0] * scale
        params.maxMarkerPerimeterRate = rates[1] * scale
        det.setDetectorParameters(params)
        corners, found_ids, _ = det.detectMarkers(crop)
        if found_ids is None:
            continue
        at = np.array([x0, y0], np.float32)  # the crop's corner: float32 as OpenCV's corners
        shifted = [np.asarray(c, np.float32).reshape(1, 4, 2) + at for c in corners]
        out += _to_full(shifted, found_ids, factor)
    return out


def _merged(
    fine: list[tuple[int, FloatArray]], coarse: list[tuple[int, FloatArray]]
) -> list[tuple[int, FloatArray]]:
    """The fine search's markers, and the coarse copy's where the fine search has none of
    that id within half a side of it (a marker its windows do not threshold whole)."""
    out = list(fine)
    for i, pts in coarse:
        centre = pts.mean(axis=0)
        half = 0.5 * float(np.min(np.linalg.norm(np.roll(pts, -1, 0) - pts, axis=1)))
        if not any(j == i and np.linalg.norm(q.mean(axis=0) - centre) < half for j, q in fine):
            out.append((i, pts))
    return out


def _scaled(image: np.ndarray | Pyramid) -> tuple[np.ndarray, float]:
    """The gray search image, and the factor from its pixels to the full image's."""
    pyr = as_pyramid(image)
    k = _search_halvings(pyr.base.shape)
    small = to_gray(pyr.level(k))
    return small, pyr.base.shape[1] / small.shape[1]


def detect_markers(
    image: np.ndarray | Pyramid,
    *,
    dictionary: str,
    inverted: bool = False,
    refinement: str = "edges",
    ids: Sequence[int] | None = None,
    require_ids: Sequence[int] | None = None,
) -> list[MarkerDetection]:
    """Find markers of one dictionary; ``[]`` when there are none.

    Args:
        image: (H, W, 3) BGR or (H, W) gray uint8 image, or a Pyramid over one (its
            halvings are shared with the segmentation).
        dictionary: an OpenCV dictionary name (``"DICT_5X5_50"``) or a YAML file path.
        inverted: also find white-on-black markers.
        refinement: ``"edges"`` (line fit of the sides; model fit below 16 px),
            ``"model"`` (model fit of the whole marker), ``"apriltag"``, ``"subpix"``,
            ``"contour"`` or ``"none"``. A detection's ``refinement`` says which was used
            (``"none"`` where ours could not fit).
        ids: keep only these ids.
        require_ids: the coarser first search (see ``_coarse_search``) stands only when it
            found these too (e.g. the reference the user named); else the usual search runs.

    Returns:
        Detections sorted by id, corners in full-image pixels.
    """
    pyr = as_pyramid(image)
    full = pyr.base  # BGR or gray: ours converts only the crops around the markers
    ours = refinement in ("edges", "model")
    opencv_method = "none" if ours else refinement
    det = _detector(dictionary, inverted=inverted, refinement=opencv_method)
    coarse = None
    if ours and _search_halvings(full.shape) > 0:
        coarse = _coarse_search(det, pyr, require_ids)
    if coarse is not None and coarse.stands:
        detected = _to_full(coarse.corners, coarse.ids, coarse.factor)
    else:
        # the search image is converted only here: the coarse search usually stands
        # (OpenCV's refiners need the full-resolution image to do their job)
        small, f = _scaled(pyr) if ours else (to_gray(full), 1.0)
        if coarse is not None:  # only what the coarse copy could have missed, beside its finds
            detected = _merged(
                _fine_search(small, coarse, f, dictionary=dictionary, inverted=inverted),
                _to_full(coarse.corners, coarse.ids, coarse.factor),
            )
        else:
            corners, found_ids, _ = det.detectMarkers(small)
            detected = _to_full(corners, found_ids, f)
            if not detected and f > 1.0:
                corners, found_ids, _ = det.detectMarkers(to_gray(full))
                detected = _to_full(corners, found_ids, 1.0)
    if not detected:
        return []
    name = display_name(dictionary)
    found = [(i, pts) for i, pts in detected if ids is None or i in ids]
    out: list[MarkerDetection] = []
    if ours:
        for (marker_id, pts), r in zip(
            found, _refine_ours(full, found, dictionary, refinement), strict=True
        ):
            out.append(
                MarkerDetection(
                    id=marker_id,
                    dictionary=name,
                    corners_px=pts if r.corners_px is None else r.corners_px,
                    refinement=r.method,
                    edge_residual_px=r.residual_px,
                    side_points_px=r.side_points_px,
                    locking_px=r.locking_px,
                )
            )
    else:
        out = [
            MarkerDetection(id=marker_id, dictionary=name, corners_px=pts, refinement=refinement)
            for marker_id, pts in found
        ]
    out.sort(key=lambda m: m.id)
    return out


def _roi(
    image: np.ndarray, pts: FloatArray, *, reach_px: float | None = None
) -> tuple[np.ndarray, FloatArray]:
    """Float gray copy of the region around a marker, and its offset (x0, y0).

    ``reach_px``: only the pixels within this distance of the marker's bounding box are
    converted, the rest of the region is left 0 (for the edge fit, whose profiles reach no
    further; the region keeps its extent and offset, which set the float32 sample grid).
    """
    side = float(np.max(np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)))
    pad = int(np.ceil(0.5 * side + 8))
    h, w = image.shape[:2]
    lo = np.floor(pts.min(axis=0)).astype(int)
    hi = np.ceil(pts.max(axis=0)).astype(int)
    x0, y0 = max(0, int(lo[0]) - pad), max(0, int(lo[1]) - pad)
    x1, y1 = min(w, int(hi[0]) + pad + 1), min(h, int(hi[1]) + pad + 1)
    off = np.array([x0, y0], dtype=float)
    # the crop converted, not the photo: only the marker's surroundings are sampled
    if reach_px is None or int(np.ceil(reach_px)) >= pad:
        return to_gray(image[y0:y1, x0:x1]).astype(np.float32), off
    r = int(np.ceil(reach_px))
    wx0, wy0 = max(x0, int(lo[0]) - r), max(y0, int(lo[1]) - r)
    wx1, wy1 = min(x1, int(hi[0]) + r + 1), min(y1, int(hi[1]) + r + 1)
    roi = np.zeros((y1 - y0, x1 - x0), np.float32)  # pages never written stay unmapped
    roi[wy0 - y0 : wy1 - y0, wx0 - x0 : wx1 - x0] = to_gray(image[wy0:wy1, wx0:wx1])
    return roi, off


def _side_residual_px(fits: list[_Inliers]) -> float | None:
    """RMS of the sides' line-fit residuals (the corner-noise measure of edge_residual_px)."""
    res = [f[2] for f in fits]
    return float(np.sqrt(np.mean(np.square(res)))) if res else None


class _Refined(NamedTuple):
    """One marker's corners from ``_refine_ours`` (None: ours could not fit), as
    ``MarkerDetection``'s fields."""

    corners_px: FloatArray | None
    method: str
    residual_px: float | None
    side_points_px: tuple[FloatArray, ...]
    locking_px: float | None


def _refine_ours(
    image: np.ndarray, found: list[tuple[int, FloatArray]], dictionary: str, refinement: str
) -> list[_Refined]:
    """Edge-line fit, then (for "model", or small markers) the model fit; what was used; the
    side points the edge fit last used (full-image px; () where it failed); and the locking
    error left in its corners.

    The pixel-locking error of the edge points (see ``_fit_sides``) is a property of the
    camera and the photo's sharpness, not of one marker: it is fitted to the edge points of
    all markers together, and where it reaches ``_LOCK_MIN_PX`` every marker is refitted
    with it taken off. Weaker locking is left alone: on the real photos with 0.02-0.09 px
    of it (sharp industrial camera, phone photos) taking it off did not make the corners
    better (the iPhone photo's sides went from 2.8 to 4.3 % median error), while the
    640x480 webcam JPEGs have 0.2-0.3 px. It is not gone, though: a marker with a side that
    crosses fewer than ``_LOCK_MAX_SWEEP_PX`` rows keeps up to about that much of it in its
    corners, and its ``locking_px`` says how much (the pipeline takes it as the corners'
    noise where that is larger; see ``MarkerDetection.locking_px``).
    """
    bits = _marker_bits(dictionary)
    rois = [_roi(image, pts, reach_px=_edges_reach_px(pts, refinement)) for _, pts in found]
    first = [
        _edges_fit(roi, pts - off, bits=bits)
        for (_, pts), (roi, off) in zip(found, rois, strict=True)
    ]
    # each fit's plain line fits of its last side points are reused, not refitted
    fitted = [f for f in first if f[0] is not None]
    nodes = _pooled_locking([(f[1], f[2]) for f in fitted], fits=[f[3] for f in fitted])
    amplitude = None if nodes is None else float(np.max(np.abs(nodes)))
    strong = amplitude is not None and amplitude >= _LOCK_MIN_PX
    locking = nodes if strong else None
    out: list[_Refined] = []
    for (marker_id, pts), (roi, off), fit in zip(found, rois, first, strict=True):
        residual = _side_residual_px(fit[3]) if fit[0] is not None else None
        # the weak locking left in: only sides crossing few rows (or columns) keep it
        left = (
            amplitude
            if amplitude is not None
            and not strong
            and any(_locked_side(p, n) for p, n in zip(fit[1], fit[2], strict=True))
            else None
        )
        side_pts = tuple(p + off for p in fit[1]) if fit[0] is not None else ()
        local = pts - off
        edges = fit[0]
        if edges is not None and locking is not None:
            # refit the last sides' points: the corrected corners are a fraction of a pixel
            # from the plain ones, too close to change where the profiles fall
            lines = _fit_sides(fit[1], fit[2], locking, fits=fit[3])
            edges = None if lines is None else _corners_of(lines, local)
        start = local if edges is None else edges
        side = float(np.mean(np.linalg.norm(np.roll(local, -1, axis=0) - local, axis=1)))
        if refinement == "model" or side < _MODEL_BELOW_PX:
            cells = _marker_cells(dictionary, marker_id)
            model = None if cells is None else refine_corners_by_model(roi, start, cells)
            if model is not None and float(np.max(np.linalg.norm(model - local, axis=1))) <= max(
                2.0, 0.15 * side
            ):
                out.append(_Refined(model + off, "model", residual, side_pts, left))
                continue
        out.append(
            _Refined(None, "none", None, side_pts, None)
            if edges is None
            else _Refined(edges + off, "edges", residual, side_pts, left)
        )
    return out


def _locked_side(pts: FloatArray, inward: FloatArray) -> bool:
    """Whether a side's line keeps the locking error: near a pixel axis, crossing fewer
    than ``_LOCK_MAX_SWEEP_PX`` rows (or columns), too few to average it out."""
    return _near_axis(inward) and _phase_sweep(pts) < _LOCK_MAX_SWEEP_PX


def _edges_reach_px(pts: FloatArray, refinement: str) -> float | None:
    """How far from a marker's box ``_refine_ours`` samples the photo (None: all of its
    region, for the model fit): the edge profiles' reach, from corners at most
    ``_max_move_px`` off the detector's, and a pixel for the bilinear samples."""
    side = float(np.mean(np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)))
    if refinement == "model" or side < _MODEL_BELOW_PX + 1.0:  # a pixel to spare
        return None
    return _max_move_px(pts) + max(_REACH_IN_MAX_PX, _REACH_OUT_MAX_PX) + 2.0


def survey(image: np.ndarray, *, dictionary: str, inverted: bool = False) -> DetectionReport:
    """Look for markers of other dictionaries, undecoded squares and mirror images of
    markers of this one (for error messages)."""
    small, _ = _scaled(image)
    det = _detector(dictionary, inverted=inverted, refinement="none")
    _, _ids, rejected = det.detectMarkers(small)
    mirrored = 0
    if rejected is not None and len(rejected):  # a mirror image (a front camera's photo)
        _, flipped, _ = det.detectMarkers(cv2.flip(to_gray(small), 1))
        mirrored = 0 if flipped is None else len(flipped)
    others: list[tuple[str, int]] = []
    want = display_name(dictionary)
    for name in SURVEY_DICTIONARIES:
        if name == want:
            continue
        d = _detector(name, inverted=inverted, refinement="none")
        _, found, _ = d.detectMarkers(small)
        if found is not None and len(found):
            others.append((name, len(found)))
    others.sort(key=lambda t: -t[1])
    return DetectionReport(
        candidates=len(rejected) if rejected is not None else 0,
        others=tuple(others),
        mirrored=mirrored,
    )


def _marker_bits(dictionary: str) -> int:
    try:
        return int(dictionary_by_name(dictionary).markerSize)
    except Exception:
        return 5


def edge_points(
    gray_f: np.ndarray,
    p0: FloatArray,
    p1: FloatArray,
    normal: FloatArray,
    *,
    reach_px: float,
    reach_out_px: float | None = None,
    step_px: float = 1.0,
    trim: float = 0.12,
) -> FloatArray:
    """Sub-pixel points of the intensity edge running from ``p0`` to ``p1``.

    Profiles are taken along ``normal`` (unit, pointing to the *inside*) over
    ``[-reach_out_px, +reach_px]``; the inside and outside levels are the medians over the
    whole side (stable even when the marker is small and blurred), and each profile gives
    the position of its 50 % crossing. Returns ``(K, 2)`` points (K may be 0).
    """
    reach_out = reach_px if reach_out_px is None else reach_out_px
    length = float(np.linalg.norm(p1 - p0))
    # at most 240 profiles of at most ~100 samples: a large marker gains nothing from more
    n_along = min(240, max(4, int(length * (1 - 2 * trim) / step_px)))
    t = np.linspace(trim, 1 - trim, n_along)
    base = p0[None, :] + t[:, None] * (p1 - p0)[None, :]
    ds = max(0.2, (reach_px + reach_out) / 100.0)
    s = np.arange(-reach_out, reach_px + 1e-9, ds)
    # the sample grid straight into remap's two float32 maps, (n_along, n_s) each: summed in
    # float64 and rounded once on the way out (as .astype(np.float32) of the sum)
    mx = np.add(
        base[:, 0, None], s[None, :] * normal[0], out=np.empty((n_along, len(s)), np.float32)
    )
    my = np.add(
        base[:, 1, None], s[None, :] * normal[1], out=np.empty((n_along, len(s)), np.float32)
    )
    prof = np.asarray(
        cv2.remap(gray_f, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE),
        dtype=np.float64,
    )
    q_in = max(2, int(0.3 * reach_px / ds))
    q_out = max(2, int(0.3 * reach_out / ds))
    outside = _row_medians(prof[:, :q_out])
    inside = _row_medians(prof[:, -q_in:])
    contrast = float(_row_medians((inside - outside)[None, :])[0])  # np.median's, 20x faster
    if abs(contrast) < 12.0:
        return np.zeros((0, 2))
    mid = 0.5 * (inside + outside)[:, None]
    # < 0 outside-like, > 0 inside-like (the sign of a zero does not matter below)
    d = prof - mid if contrast > 0 else mid - prof
    cross = (d[:, :-1] < 0) & (d[:, 1:] >= 0)
    # the crossing nearest the expected edge (s = 0): the first one in the order of |s|
    # (ties to the lower index, as argmin's)
    nearest = np.argsort(np.abs(s[:-1]), kind="stable")
    ranked = cross[:, nearest]
    rows = np.arange(len(t))
    k = np.argmax(ranked, axis=1)
    has = ranked[rows, k]
    j = nearest[k]
    a, b = d[rows, j], d[rows, j + 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        pos = s[j] + ds * (-a / (b - a))
    good = has & np.isfinite(pos)
    return np.asarray(base[good] + pos[good, None] * normal[None, :])


def _row_medians(a: np.ndarray) -> np.ndarray:
    """``np.median(a, axis=1)`` of a finite 2-D array with at least one column, to the bit
    (the middle value, or the mean of the middle two), by a sort: several times faster on the
    short rows of profiles."""
    n = a.shape[1]
    s = np.sort(a, axis=1)
    if n % 2:
        return s[:, n // 2]
    return np.asarray((s[:, n // 2 - 1] + s[:, n // 2]) / 2.0)


def fit_line(points: FloatArray) -> tuple[FloatArray, FloatArray, float] | None:
    """Total-least-squares line through points, robust to outliers.

    Returns (point_on_line, unit_direction, rms_residual_px) or None.
    """
    fit = _fit_line_inliers(points)
    return None if fit is None else fit[:3]


_Inliers = tuple[FloatArray, FloatArray, float, np.ndarray]  # fit_line's, and its inlier mask


def _fit_line_inliers(points: FloatArray) -> _Inliers | None:
    """``fit_line`` and the mask of the points it kept."""
    pts = np.asarray(points, dtype=np.float64)
    keep = np.ones(len(pts), dtype=bool)
    for _ in range(3):
        if keep.sum() < 4:
            return None
        c = pts[keep].mean(axis=0)
        _, _, vt = np.linalg.svd(pts[keep] - c, full_matrices=False)
        direction = vt[0]
        normal = np.array([-direction[1], direction[0]])
        r = (pts - c) @ normal
        mad = float(_row_medians(np.abs(r[keep])[None, :])[0]) * 1.4826 + 1e-3
        new_keep = np.abs(r) < max(3.0 * mad, 0.05)
        if np.array_equal(new_keep, keep):
            break
        keep = new_keep
    if keep.sum() < 4:
        return None
    rms = float(np.sqrt(np.mean(r[keep] ** 2)))
    return c, direction, rms, keep


def _near_axis(inward: FloatArray) -> bool:
    """Whether a side whose inward normal is ``inward`` lies within ``_LOCK_MAX_DEG`` of a
    pixel axis: only such sides have a locking error (see ``_locking_basis``)."""
    ax = int(abs(inward[1]) > abs(inward[0]))
    return not abs(inward[1 - ax]) > np.sin(np.radians(_LOCK_MAX_DEG))


def _locking_basis(foot: FloatArray, inward: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Basis of the locking error at edge points whose true position is ``foot``.

    The error of a measured coordinate is an odd, periodic function ``E`` of its true
    sub-pixel phase (the coordinate along the pixel axis nearest the normal, 0 at pixel
    boundaries, i.e. coordinate = j + 0.5), piecewise linear between ``_LOCK_NODES`` nodes
    evenly inside the half period (0, 0.5) and zero at both ends (odd: a mirrored sensor
    sees the mirrored error). Returns (K, nodes) arrays: the shift along ``inward`` per unit
    of each node's value, and its derivative with respect to moving the foot along
    ``inward``. Sides further than ``_LOCK_MAX_DEG`` from a pixel axis get zeros: their
    crossings sample every phase, and the one-axis model does not describe them.
    """
    m = _LOCK_NODES
    basis, slope = np.zeros((len(foot), m)), np.zeros((len(foot), m))
    if not _near_axis(inward):
        return basis, slope
    ax = int(abs(inward[1]) > abs(inward[0]))
    phase = np.mod(foot[:, ax] + 0.5, 1.0)
    odd = np.where(phase < 0.5, 1.0, -1.0)
    per_phase = 2 * (m + 1)  # node spacings per unit of phase
    u = np.minimum(phase, 1.0 - phase) * per_phase
    j = np.minimum(np.floor(u).astype(int), m)
    f = u - j
    rows = np.arange(len(foot))
    for node, weight, rise in ((j - 1, 1.0 - f, -1.0), (j, f, 1.0)):
        ok = (node >= 0) & (node < m)
        basis[rows[ok], node[ok]] = inward[ax] * odd[ok] * weight[ok]
        slope[rows[ok], node[ok]] = inward[ax] ** 2 * rise * per_phase
    return basis, slope


def _odd_period(nodes: FloatArray) -> FloatArray:
    """The locking error at the 2 (nodes + 1) + 1 grid points of one period [0, 1]."""
    return np.concatenate([[0.0], nodes, [0.0], -nodes[::-1], [0.0]])


def _locking_integral(foot: FloatArray, inward: FloatArray, values: FloatArray) -> FloatArray:
    """The integral of the locking shift along ``inward`` from a pixel boundary to ``foot``.

    ``values``: the error over one period (``_odd_period``). Its derivative along
    ``inward`` is the shift of ``_locking_basis`` times the nodes.
    """
    if not _near_axis(inward):
        return np.zeros(len(foot))
    ax = int(abs(inward[1]) > abs(inward[0]))
    h = 1.0 / (len(values) - 1)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * h * (values[:-1] + values[1:]))])
    phase = np.mod(foot[:, ax] + 0.5, 1.0)
    k = np.minimum((phase / h).astype(int), len(values) - 2)
    delta = phase - k * h
    rise = (values[k + 1] - values[k]) / h
    return np.asarray(cum[k] + values[k] * delta + 0.5 * rise * delta**2)


def _monotone(nodes: FloatArray) -> FloatArray:
    """Node values clipped so that the modelled measurement, true + E, keeps rising.

    Its slope is held at ``_LOCK_MIN_GAIN`` or more: where the locking is complete the
    measurement tells nothing about the true position, and the inversion of such a model
    would be ill-posed (the Hessian of ``_Side.solve`` would vanish).
    """
    out = nodes.copy()
    drop = (1.0 - _LOCK_MIN_GAIN) / (2 * (len(nodes) + 1))  # most E may fall per spacing
    prev = 0.0
    for k in range(len(out)):
        out[k] = max(out[k], prev - drop)
        prev = out[k]
    return out


@dataclass(slots=True)
class _Side:
    """One side's inlier edge points in the frame of their plain line fit.

    A line is ``offset + slope * t`` along ``n`` (the fit's normal, turned inwards) from
    ``c + t d``; ``t`` and ``r`` are the points' coordinates in that frame.
    """

    c: FloatArray
    d: FloatArray
    n: FloatArray
    inward: FloatArray
    t: FloatArray
    r: FloatArray
    offset: float = 0.0
    slope: float = 0.0

    @classmethod
    def of(cls, pts: FloatArray, inward: FloatArray, fit: _Inliers | None = None) -> _Side | None:
        """The side of ``pts``; ``fit``: their ``_fit_line_inliers``, when already made."""
        fit = _fit_line_inliers(pts) if fit is None else fit
        if fit is None:
            return None
        c, d, _, keep = fit
        n = np.array([-d[1], d[0]])
        n = n if n @ inward >= 0 else -n
        q = pts[keep] - c
        return cls(c, d, n, inward, q @ d, q @ n)

    def basis(self) -> tuple[FloatArray, FloatArray]:
        """``_locking_basis`` at the feet of the points on the current line."""
        along = self.offset + self.slope * self.t
        foot = self.c + self.t[:, None] * self.d + along[:, None] * self.n
        return _locking_basis(foot, self.inward)

    def solve(self, locking: FloatArray) -> None:
        """The line that, shifted by the locking error at its own feet, fits the points.

        Solves the normal equations ``X^T (r - line - E(line)) = 0``. They are the gradient
        of a convex function (``_monotone`` keeps its Hessian ``X^T (1 + E') X`` positive;
        the integral of ``E`` is ``_locking_integral``), so Newton's method with a
        backtracking line search on that function converges.
        """
        if not self.basis()[0].any():  # not modelled (too far from a pixel axis)
            return
        x = np.stack([np.ones_like(self.t), self.t], axis=1)
        span = float(np.ptp(self.t)) + 1e-9
        values = _odd_period(locking)
        ax = int(abs(self.inward[1]) > abs(self.inward[0]))
        scale = self.inward[ax] / self.n[ax]  # the basis is along ``inward``, the line along n

        def cost(p: FloatArray) -> float:
            along = x @ p
            foot = self.c + self.t[:, None] * self.d + along[:, None] * self.n
            return float(
                np.sum(
                    0.5 * along**2
                    - self.r * along
                    + scale * _locking_integral(foot, self.inward, values)
                )
            )

        p = np.array([self.offset, self.slope])
        for _ in range(_LOCK_STEPS):
            self.offset, self.slope = float(p[0]), float(p[1])
            b, db = self.basis()
            res = self.r - x @ p - b @ locking
            grad = -x.T @ res
            step = np.linalg.solve((x * (1.0 + db @ locking)[:, None]).T @ x, -grad)
            f0, alpha = cost(p), 1.0
            while alpha > 1e-3 and cost(p + alpha * step) > f0 + 1e-4 * alpha * (grad @ step):
                alpha *= 0.5
            p = p + alpha * step
            if alpha * (abs(step[0]) + abs(step[1]) * span) < _LOCK_TOL_PX:
                break
        self.offset, self.slope = float(p[0]), float(p[1])

    def line(self) -> tuple[FloatArray, FloatArray, float]:
        """As ``fit_line``: a point, the direction and the rms residual."""
        d = self.d + self.slope * self.n
        res = self.r - self.offset - self.slope * self.t
        return self.c + self.offset * self.n, d / np.linalg.norm(d), float(np.sqrt(np.mean(res**2)))


def _fit_sides(
    side_pts: list[FloatArray],
    normals: list[FloatArray],
    locking: FloatArray | None,
    *,
    fits: list[_Inliers] | None = None,
) -> list[tuple[FloatArray, FloatArray, float]] | None:
    """Lines of the 4 sides (as ``fit_line``), corrected for pixel locking.

    Sharp edges pull the 50 % crossings towards pixel boundaries (pixel locking, as the
    "peak locking" of particle-image velocimetry): a measured coordinate is off by a
    periodic function of the true sub-pixel phase, by up to 0.3 px on the sharp 640x480
    JPEGs, whose edges go from light to dark within one pixel. Along a side at an angle to
    the pixel grid the crossings sample every phase and the error averages out, but a side
    within a few degrees of a pixel axis crosses too few pixel rows (or columns) and its
    line shifts and tilts: the corners of such a marker go wrong by 0.3 px. The error is
    modelled as a function of the phase (``_locking_basis``, node values ``locking`` from
    ``_pooled_locking``; None: no correction) and taken off the sides that cross fewer
    than ``_LOCK_MAX_SWEEP_PX`` rows; each is the line that, shifted by the error at its
    own feet, fits its points. ``fits``: the points' ``_fit_line_inliers``, when already made.
    """
    out = []
    plain: Sequence[_Inliers | None] = fits if fits is not None else [None] * len(side_pts)
    for pts, inward, made in zip(side_pts, normals, plain, strict=True):
        if locking is None or _phase_sweep(pts) >= _LOCK_MAX_SWEEP_PX:
            fit = fit_line(pts) if made is None else made[:3]
        else:
            side = _Side.of(pts, inward, made)
            if side is not None:
                side.solve(locking)
            fit = None if side is None else side.line()
        if fit is None:
            return None
        out.append(fit)
    return out


def _phase_sweep(pts: FloatArray) -> float:
    """How many pixel rows (or columns) a side's points cross, along its normal's axis."""
    return float(np.min(np.ptp(pts, axis=0)))


def _pooled_locking(
    samples: list[tuple[list[FloatArray], list[FloatArray]]],
    *,
    fits: list[list[_Inliers]] | None = None,
) -> FloatArray | None:
    """The locking error's node values, fitted to the sides of several markers together.

    ``samples``: each marker's side points and inward normals. Least squares for the
    nodes jointly with a line per side (eliminated side by side), the error taken at the
    points' feet on the current lines; the nodes are then made monotone (``_monotone``) and
    the lines refitted with them (``_Side.solve``), for ``_LOCK_ROUNDS`` rounds. None when
    no side is near a pixel axis (or the fit is ill-posed); where a round's error stays
    under ``_LOCK_MIN_PX`` (too weak to take off, see ``_refine_ours``), that round's nodes.
    ``fits``: each marker's sides' ``_fit_line_inliers``, when already made.
    """
    if not any(_near_axis(inward) for _, normals in samples for inward in normals):
        return None  # every basis is zero (the usual case): nothing to fit
    made: Sequence[Sequence[_Inliers | None]] = (
        fits if fits is not None else [[None] * len(p) for p, _ in samples]
    )
    sides = [
        side
        for (pts_list, normals), marker_fits in zip(samples, made, strict=True)
        for pts, inward, fit in zip(pts_list, normals, marker_fits, strict=True)
        if (side := _Side.of(pts, inward, fit)) is not None
    ]
    m = _LOCK_NODES
    nodes = None
    for _ in range(_LOCK_ROUNDS):
        ata, atb = np.zeros((m, m)), np.zeros(m)
        for side in sides:
            x = np.stack([np.ones_like(side.t), side.t], axis=1)
            y = np.column_stack([side.basis()[0], side.r])
            rest = y - x @ np.linalg.lstsq(x, y, rcond=None)[0]  # what the line cannot take
            ata += rest[:, :m].T @ rest[:, :m]
            atb += rest[:, :m].T @ rest[:, m]
        if not sides or np.linalg.cond(ata) > 1e8:
            return None
        nodes = _monotone(np.linalg.solve(ata, atb))
        if float(np.max(np.abs(nodes))) < _LOCK_MIN_PX:
            return nodes  # too weak to take off (see _refine_ours): not refitted
        for side in sides:
            side.solve(nodes)
    return nodes


def refine_corners_by_edges(
    gray_f: np.ndarray,
    corners_px: FloatArray,
    *,
    bits: int = 5,
    iterations: int = 2,
    locking: FloatArray | None = None,
) -> FloatArray | None:
    """Refine a marker's 4 corners by fitting lines to its 4 sides (see module doc).

    ``locking``: node values of the pixel-locking error (see ``_fit_sides``), e.g. from
    ``_pooled_locking``; None: no correction.

    Returns the refined (4, 2) corners, or None when the sides cannot be fitted
    (too little contrast, or the result moved implausibly far).
    """
    return _edges_fit(gray_f, corners_px, bits=bits, iterations=iterations, locking=locking)[0]


def _edges_fit(
    gray_f: np.ndarray,
    corners_px: FloatArray,
    *,
    bits: int,
    iterations: int = 2,
    locking: FloatArray | None = None,
) -> tuple[FloatArray | None, list[FloatArray], list[FloatArray], list[_Inliers]]:
    """``refine_corners_by_edges``, and the last side points and inward normals it used, with
    their plain ``_fit_line_inliers`` (one per side; none of them None)."""
    none: tuple[FloatArray | None, list[FloatArray], list[FloatArray], list[_Inliers]] = (
        None,
        [],
        [],
        [],
    )
    corners = np.asarray(corners_px, dtype=np.float64).copy()
    start = corners.copy()
    # orientation: inward normal of side TL->TR is +90° from the side's direction if clockwise
    area2 = signed_area(corners)
    sign = 1.0 if area2 > 0 else -1.0
    for _ in range(iterations):
        sides = np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1)
        module = float(np.min(sides)) / (bits + 2)
        reach = float(np.clip(_REACH_IN * module, 1.5, _REACH_IN_MAX_PX))
        reach_out = float(np.clip(_REACH_OUT * module, 1.5, _REACH_OUT_MAX_PX))
        side_pts: list[FloatArray] = []
        normals: list[FloatArray] = []
        for k in range(4):
            p0, p1 = corners[k], corners[(k + 1) % 4]
            u = (p1 - p0) / np.linalg.norm(p1 - p0)
            inward = sign * np.array([-u[1], u[0]])
            pts = edge_points(
                gray_f,
                p0,
                p1,
                inward,
                reach_px=reach,
                reach_out_px=reach_out,
                step_px=0.5,
                trim=_TRIM,
            )
            if len(pts) < 4:
                return none
            side_pts.append(pts)
            normals.append(inward)
        fits = [_fit_line_inliers(p) for p in side_pts]
        if any(f is None for f in fits):
            return none  # as _fit_sides would: a side without a line
        plain = [f for f in fits if f is not None]
        lines = _fit_sides(side_pts, normals, locking, fits=plain)
        if lines is None:
            return none
        new = _corners_of(lines, start)
        if new is None:
            return none
        corners = np.asarray(new, dtype=np.float64)
    return corners, side_pts, normals, plain


def _corners_of(
    lines: list[tuple[FloatArray, FloatArray, float]], start: FloatArray
) -> FloatArray | None:
    """The corners where adjacent sides meet; None if two are parallel or one moved
    implausibly far from ``start`` (the detector's corners)."""
    c2, d2 = np.array([ln[0] for ln in lines]), np.array([ln[1] for ln in lines])
    c1, d1 = np.roll(c2, 1, axis=0), np.roll(d2, 1, axis=0)  # corner k: sides k - 1 and k
    # the four 2x2 systems stacked: LAPACK solves each as it would alone, in a quarter of
    # the calls
    a = np.stack([d1, -d2], axis=2)
    if np.any(np.abs(np.linalg.det(a)) < 1e-6):
        return None
    ts = np.linalg.solve(a, (c2 - c1)[:, :, None])[:, 0]
    corners = c1 + ts * d1
    if np.max(np.linalg.norm(corners - start, axis=1)) > _max_move_px(start):
        return None
    return corners


def _max_move_px(start: FloatArray) -> float:
    """How far the edge fit may move a corner from the detector's ``start`` corners."""
    side = float(np.mean(np.linalg.norm(np.roll(start, -1, axis=0) - start, axis=1)))
    return max(2.0, 0.15 * side)


def edge_residual_px(
    gray: np.ndarray, corners_px: FloatArray, *, bits: int = 5
) -> tuple[float, int]:
    """RMS distance of a marker's edge samples from its straight sides, and the sample count.

    A measure of corner noise used for the uncertainty estimate.
    """
    gray_f, off = _roi(gray, np.asarray(corners_px, dtype=np.float64))
    corners = np.asarray(corners_px, dtype=np.float64) - off
    area2 = signed_area(corners)
    sign = 1.0 if area2 > 0 else -1.0
    sides = np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1)
    module = float(np.min(sides)) / (bits + 2)
    reach = float(np.clip(0.6 * module, 1.5, 20.0))
    res: list[float] = []
    n = 0
    for k in range(4):
        p0, p1 = corners[k], corners[(k + 1) % 4]
        u = (p1 - p0) / np.linalg.norm(p1 - p0)
        inward = sign * np.array([-u[1], u[0]])
        pts = edge_points(gray_f, p0, p1, inward, reach_px=reach, step_px=0.7)
        fit = fit_line(pts) if len(pts) >= 4 else None
        if fit is None:
            continue
        res.append(fit[2])
        n += len(pts)
    if not res:
        return 0.5, 0
    return float(np.sqrt(np.mean(np.square(res)))), n


@lru_cache(maxsize=1024)
def _marker_cells_cached(dictionary: str, marker_id: int) -> np.ndarray | None:
    try:
        d = dictionary_by_name(dictionary)
        n = int(d.markerSize) + 2
        k = 8
        img = cv2.aruco.generateImageMarker(d, int(marker_id), n * k, borderBits=1)
    except Exception:
        return None
    cells = (img[k // 2 :: k, k // 2 :: k] > 127).astype(np.float64)
    cells.setflags(write=False)
    return cells


def _marker_cells(dictionary: str, marker_id: int) -> np.ndarray | None:
    """(n, n) cells of the printed marker with its black border, 1 = white, row-major."""
    return _marker_cells_cached(dictionary, marker_id)


def _homography4(src: FloatArray, dst: FloatArray) -> FloatArray:
    """The homography taking 4 points ``src`` to ``dst``."""
    a = np.zeros((8, 8))
    x, y = src[:, 0], src[:, 1]
    u, v = dst[:, 0], dst[:, 1]
    a[0::2, 0], a[0::2, 1], a[0::2, 2] = x, y, 1.0
    a[1::2, 3], a[1::2, 4], a[1::2, 5] = x, y, 1.0
    a[0::2, 6], a[0::2, 7] = -u * x, -u * y
    a[1::2, 6], a[1::2, 7] = -v * x, -v * y
    b = np.empty(8)
    b[0::2], b[1::2] = u, v
    return np.append(np.linalg.solve(a, b), 1.0).reshape(3, 3)


def refine_corners_by_model(
    gray_f: np.ndarray,
    corners_px: FloatArray,
    cells: np.ndarray,
    *,
    ring: float = _MODEL_RING,
    sigma_px: float = 0.8,
    band: float | None = None,
    gradient: bool = True,
) -> FloatArray | None:
    """Refine a marker's corners by fitting a rendered model of the whole marker.

    The model is the marker's known cells (``cells``, 1 = white, with its black border)
    plus a white quiet zone ``ring`` modules wide, mapped into the image through the
    homography of the 4 corners, blurred by a Gaussian (``sigma_px`` to start; the blur is
    taken as isotropic in the image and converted to the marker's frame pixel by pixel) and
    scaled between a dark and a light level, each with a linear gradient across the marker
    (``gradient=False``: constant levels). The 8 corner coordinates, the blur and the 6
    level parameters are fitted by Levenberg-Marquardt (analytic Jacobian) to the pixels of
    the marker and its quiet zone, leaving out the zone's corner squares, which on boards
    belong to neighbours. ``band``: fit only the pixels within this many modules of the
    outer edge (the border and the zone). An inverted marker fits with its levels swapped.
    Markers wider than about 48 px are fitted on a regular subset of their pixels.

    Args:
        gray_f: gray image (any float or uint8 array).
        corners_px: (4, 2) starting corners, a fraction of a module off at most.
        cells: (n, n) cells of the marker as printed, e.g. from the dictionary.

    Returns the refined (4, 2) corners or None (too few pixels, no contrast, no fit).
    """
    # SciPy's optimizer takes ~0.3 s to import: only when a marker needs the model fit
    from scipy.optimize import least_squares
    from scipy.special import ndtr

    corners = np.asarray(corners_px, dtype=np.float64)
    n = int(cells.shape[0])
    canon = np.array([[0.0, 0.0], [n, 0.0], [n, n], [0.0, n]])
    vals = np.ones((n + 2, n + 2))
    vals[1:-1, 1:-1] = cells
    bounds = np.concatenate([[-ring - 4.0], np.arange(n + 1, dtype=float), [n + ring + 4.0]])
    try:
        to_canon = np.linalg.inv(_homography4(canon, corners))
    except np.linalg.LinAlgError:
        return None
    h, w = gray_f.shape[:2]
    span = float(np.ptp(corners, axis=0).max())
    x0, y0 = np.maximum(np.floor(corners.min(axis=0) - 0.25 * span).astype(int), 0)
    x1 = min(int(np.ceil(corners[:, 0].max() + 0.25 * span)), w - 1)
    y1 = min(int(np.ceil(corners[:, 1].max() + 0.25 * span)), h - 1)
    step = max(1, round(span / _MODEL_MAX_SPAN_PX))  # big markers: a regular subset of pixels
    ys, xs = np.mgrid[y0 : y1 + 1 : step, x0 : x1 + 1 : step]
    pix = np.stack([xs.ravel(), ys.ravel()], axis=1).astype(np.float64)
    q = apply_homography(to_canon, pix)
    keep = ((q >= -ring) & (q <= n + ring)).all(axis=1) & ~((q < 0) | (q > n)).all(axis=1)
    if band is not None:  # only the border band (and the quiet zone)
        keep &= ~((q > band) & (q < n - band)).all(axis=1)
    pix = pix[keep]
    if len(pix) < 8 * n:
        return None
    obs = np.asarray(gray_f, dtype=np.float64)[pix[:, 1].astype(int), pix[:, 0].astype(int)]
    dx, dy = pix + [1.0, 0.0], pix + [0.0, 1.0]
    centre = corners.mean(axis=0)
    gx, gy = (pix[:, 0] - centre[0]) / span, (pix[:, 1] - centre[1]) / span
    eps = 1e-3

    def to_canon_of(c: FloatArray) -> FloatArray:
        return np.linalg.inv(_homography4(canon, c.reshape(4, 2)))

    def model(params: FloatArray, jac: bool) -> tuple[FloatArray, FloatArray | None]:
        """Model intensities at ``pix`` and (optionally) their Jacobian."""
        hh = to_canon_of(params[:8])
        qq = apply_homography(hh, pix)
        qx = apply_homography(hh, dx) - qq
        qy = apply_homography(hh, dy) - qq
        sig = abs(float(params[8])) + 0.05
        ju = np.hypot(qx[:, 0], qy[:, 0]) + 1e-9  # canonical units per px, along u and v
        jv = np.hypot(qx[:, 1], qy[:, 1]) + 1e-9
        zu = (qq[:, 0:1] - bounds[None, :]) / (sig * ju[:, None])
        zv = (qq[:, 1:2] - bounds[None, :]) / (sig * jv[:, None])
        cu, cv = ndtr(zu), ndtr(zv)
        a = cu[:, :-1] - cu[:, 1:]  # weight of each cell column
        b = cv[:, :-1] - cv[:, 1:]  # and row
        bv = b @ vals
        m = (bv * a).sum(axis=1)
        lo = params[9] + params[10] * gx + params[11] * gy  # levels with a linear gradient
        hi = params[12] + params[13] * gx + params[14] * gy
        out = lo + (hi - lo) * m
        if not jac:
            return out, None
        pu = np.exp(-0.5 * zu**2) * (1 / np.sqrt(2 * np.pi))
        pv = np.exp(-0.5 * zv**2) * (1 / np.sqrt(2 * np.pi))
        va = vals @ a.T  # (rows, P)
        dm_du = (bv * (pu[:, :-1] - pu[:, 1:])).sum(axis=1) / (sig * ju)
        dm_dv = ((pv[:, :-1] - pv[:, 1:]) * va.T).sum(axis=1) / (sig * jv)
        da_ds = (-pu[:, :-1] * zu[:, :-1] + pu[:, 1:] * zu[:, 1:]) / sig
        db_ds = (-pv[:, :-1] * zv[:, :-1] + pv[:, 1:] * zv[:, 1:]) / sig
        dm_ds = (bv * da_ds).sum(axis=1) + (db_ds * va.T).sum(axis=1)
        j = np.empty((len(pix), 15))
        for k in range(8):
            pk = params[:8].copy()
            pk[k] += eps
            dq = (apply_homography(to_canon_of(pk), pix) - qq) / eps
            j[:, k] = (hi - lo) * (dm_du * dq[:, 0] + dm_dv * dq[:, 1])
        j[:, 8] = (hi - lo) * dm_ds * np.sign(params[8])
        j[:, 9], j[:, 10], j[:, 11] = 1.0 - m, (1.0 - m) * gx, (1.0 - m) * gy
        j[:, 12], j[:, 13], j[:, 14] = m, m * gx, m * gy
        return out, j

    p0 = np.concatenate([corners.ravel(), [sigma_px, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]])
    try:
        m0, _ = model(p0, jac=False)
    except np.linalg.LinAlgError:
        return None
    design = np.stack([np.ones_like(m0), m0], axis=1)
    lo0, gain = np.linalg.lstsq(design, obs, rcond=None)[0]
    p0[9], p0[12] = lo0, lo0 + gain  # m0 is in [0, 1]: the levels of cells 0 and 1
    if not np.isfinite(p0[9:]).all() or abs(gain) < 10.0:
        return None
    free = np.ones(15, dtype=bool)
    if not gradient:
        free[[10, 11, 13, 14]] = False

    def full(x: FloatArray) -> FloatArray:
        params = p0.copy()
        params[free] = x
        return params

    def fun(x: FloatArray) -> FloatArray:
        return model(full(x), jac=False)[0] - obs

    def jac(x: FloatArray) -> FloatArray:
        j = model(full(x), jac=True)[1]
        assert j is not None
        return j[:, free]

    try:
        fit = least_squares(fun, p0[free], jac=jac, method="lm", x_scale="jac", max_nfev=50)
    except (ValueError, np.linalg.LinAlgError):
        return None
    if fit.status <= 0 or not np.all(np.isfinite(fit.x)):
        return None
    return np.asarray(fit.x[:8].reshape(4, 2))


def _crossings(profiles: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where each profile (a row, sampled at ``v`` in modules) crosses halfway between its
    levels at either end (medians over ``_SHRINK_LEVEL`` module), nearest ``v = 0``, and the
    two levels per row; NaN position where a row has no crossing."""
    first = np.median(profiles[:, v <= v[0] + _SHRINK_LEVEL + 1e-9], axis=1)
    last = np.median(profiles[:, v >= v[-1] - _SHRINK_LEVEL - 1e-9], axis=1)
    span = np.where(first == last, np.nan, last - first)
    d = (profiles - first[:, None]) / span[:, None] - 0.5
    a, b = d[:, :-1], d[:, 1:]
    change = ((a < 0) & (b >= 0)) | ((a > 0) & (b <= 0))
    k = np.argmin(np.where(change, np.abs(v[:-1])[None, :], np.inf), axis=1)
    rows = np.arange(len(profiles))
    da, db = a[rows, k], b[rows, k]
    with np.errstate(invalid="ignore", divide="ignore"):
        pos = v[k] + (v[k + 1] - v[k]) * (-da / (db - da))
    return np.where(change.any(axis=1), pos, np.nan), first, last


class _Border(NamedTuple):
    """One marker's border measured against its module (see ``border_shrink_px``)."""

    shrink_px: float  # how far the border shrinks at each edge (px; negative: grows)
    sigma_px: float  # its standard error (inf from fewer than 3 cells)
    border_level: float  # encoded level (0-255) of the border
    outside_level: float  # and of the quiet zone beyond it
    outer_px: float  # how far inside its corners' sides the outer edges' crossings lie


def border_shrink_px(
    image: np.ndarray,
    corners_px: FloatArray,
    cells: np.ndarray,
    *,
    camera: CameraModel | None = None,
    on_crossings: bool = True,
) -> _Border | None:
    """How far a marker's border shrinks at each edge (see the module doc); None where no
    white cell adjoins it or its module is under ``_SHRINK_MIN_MODULE_PX``.

    ``image``: the photo, BGR or gray; ``corners_px``: the marker's corners in its pixels; ``cells``: its
    (n, n) cells with the border, 1 = white, as printed (row 0 along the side TL -> TR);
    ``camera``: where it has lens distortion, the module frame is mapped through it (a
    homography of distorted corners misplaces the border by a few % of a module, as much
    as the shrink, on a marker near a barrel lens's rim); ``on_crossings``: the corners lie on
    the outer edges' 50 % crossings, as the edge fit puts them (False: the model fit's, whose
    offset from the crossings is measured too). Each edge is the 50 % crossing of a profile across it, averaged over
    the middle half of the cell, in the marker's module frame (through the homography of
    its corners); the border's inner edge is measured next to each white cell, the outer edge
    beside it. The crossing does not depend on which side is dark, so a white-on-black
    marker measures the same way (its white border then grows by what dark areas shrink).
    """
    n = cells.shape[0]
    lens = camera if camera is not None and camera.distortion else None
    c = np.asarray(corners_px, np.float64)
    if lens is not None:
        c = np.asarray(lens.undistort(c), np.float64)
    side_px = float(np.mean(np.linalg.norm(np.roll(c, -1, 0) - c, axis=1)))
    module_px = side_px / n
    if module_px < _SHRINK_MIN_MODULE_PX:
        return None
    v = np.arange(-_SHRINK_REACH, _SHRINK_REACH + 1e-9, 0.02)
    u = np.linspace(0.25, 0.75, 11)
    # the white cells next to the border, as (side, cell): side q's cells are those of the
    # top side with the marker turned q quarters
    cells_at = [
        (q, j) for q in range(4) for j in range(1, n - 1) if np.rot90(cells, -q)[1, j] >= 0.5
    ]
    if not cells_at:
        return None
    q = np.array([c[0] for c in cells_at])[:, None, None, None]
    jj = np.array([c[1] for c in cells_at], float)[:, None, None, None]
    # (cell, depth: the outer edge then the inner one, v, u) in the top side's frame
    uu = np.broadcast_to(jj + u[None, None, None, :], (len(cells_at), 2, len(v), len(u)))
    vv = np.broadcast_to(
        np.array([0.0, 1.0])[None, :, None, None] + v[None, None, :, None], uu.shape
    )
    # back into the marker's frame: np.rot90(cells, -q) turns the marker clockwise, so its
    # top side is the marker's left (q = 1), bottom (2) or right (3) side, and a point (u, v)
    # of it is the marker's (v, n - u), (n - u, n - v) or (n - v, u)
    x = np.select([q == 0, q == 1, q == 2], [uu, vv, n - uu], n - vv)
    y = np.select([q == 0, q == 1, q == 2], [vv, n - uu, n - vv], uu)
    square = np.array([[0, 0], [n, 0], [n, n], [0, n]], np.float32)
    h = cv2.getPerspectiveTransform(square, c.astype(np.float32))
    allpts = np.stack([x, y], axis=-1).astype(np.float32)
    img = np.asarray(cv2.perspectiveTransform(allpts.reshape(-1, 1, 2), h), np.float64)
    img = img.reshape(-1, 2)
    if lens is not None:
        img = np.asarray(lens.distort(img), np.float64)
    # only the samples' bounding box is converted to gray (floats: remap interpolates an
    # 8-bit image to whole levels, at 1/32 px)
    hgt, wid = image.shape[:2]
    x0, y0 = np.clip(np.floor(img.min(axis=0)).astype(int) - 2, 0, [wid - 1, hgt - 1])
    x1, y1 = np.clip(np.ceil(img.max(axis=0)).astype(int) + 3, 1, [wid, hgt])
    crop = to_gray(image[y0:y1, x0:x1]).astype(np.float32)
    flat = (img - [x0, y0]).astype(np.float32).reshape(-1, len(u), 2)
    samples = cv2.remap(
        crop,
        np.ascontiguousarray(flat[..., 0]),
        np.ascontiguousarray(flat[..., 1]),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    ).astype(np.float64)
    profiles = samples.reshape(len(cells_at), 2, len(v), len(u)).mean(axis=3)
    outer, out_level, border_level = _crossings(profiles[:, 0], v)
    inner, inner_border, cell_level = _crossings(profiles[:, 1], v)
    # a profile with less than half the marker's usual contrast crosses no printed edge (a
    # cell covered, a glare): left out
    step = np.abs(border_level - out_level)
    least = 0.5 * float(np.median(step))
    inner[np.abs(cell_level - inner_border) < least] = np.nan
    outer[step < least] = np.nan
    widths = (1.0 + inner - outer) * module_px
    outers = outer * module_px
    borders, outsides = border_level, out_level
    w = np.asarray(widths)
    fin = np.isfinite(w)
    w = w[fin]
    if len(w) == 0:
        return None
    scale = 2.0 - 2.0 / n
    # the median's standard error, from a robust spread (a cell whose neighbours blur into
    # its profile reads off by a px or two, and stays out of the median)
    mad = 1.4826 * float(np.median(np.abs(w - np.median(w))))
    sigma = 1.2533 * mad / np.sqrt(len(w)) / scale if len(w) >= 3 else np.inf
    # corners on the outer edges' 50 % crossings (the edge fit's) make the module 2 d / n
    # small; corners elsewhere (the model fit's, ``o`` px inside the crossings' line) 2 (d - o)
    # / n: d = (module - border - 2 o / n) / (2 - 2 / n), and the sides belong d - o further out
    o = 0.0 if on_crossings else float(np.median(np.asarray(outers)[fin]))
    return _Border(
        (module_px - float(np.median(w)) - 2.0 * o / n) / scale,
        sigma,
        float(np.median(borders)),
        float(np.median(outsides)),
        o,
    )


def _moved_out(
    corners_px: FloatArray, n: int, shift_px: float, camera: CameraModel | None = None
) -> FloatArray:
    """The corners with every side moved ``shift_px`` outward (in the marker's module
    frame, through the homography of its corners, and the lens where it distorts: a side's
    shift is the same along it)."""
    lens = camera if camera is not None and camera.distortion else None
    c = np.asarray(corners_px, np.float64)
    if lens is not None:
        c = np.asarray(lens.undistort(c), np.float64)
    side_px = float(np.mean(np.linalg.norm(np.roll(c, -1, 0) - c, axis=1)))
    e = shift_px / (side_px / n)
    square = np.array([[0, 0], [n, 0], [n, n], [0, n]], np.float32)
    grown = np.array([[-e, -e], [n + e, -e], [n + e, n + e], [-e, n + e]], np.float32)
    h = cv2.getPerspectiveTransform(square, c.astype(np.float32))
    out = cv2.perspectiveTransform(grown.reshape(-1, 1, 2), h).reshape(4, 2).astype(np.float64)
    return np.asarray(lens.distort(out), np.float64) if lens is not None else out


def undo_edge_shrink(
    image: np.ndarray | Pyramid,
    detections: Sequence[MarkerDetection],
    *,
    dictionary: str | None = None,
    camera: CameraModel | None = None,
) -> tuple[list[MarkerDetection], EdgeShrink | None]:
    """Measure how far the photo's dark areas shrink at every edge, on its markers, and
    where that is significant move each marker's sides out by it.

    The shrink is the median over the largest ``_SHRINK_MARKERS`` markers whose cells are
    known (see ``border_shrink_px``); a white-on-black marker's border grows by it, so its
    sides move in. It stands when it is at least ``_SHRINK_SIGNIFICANCE`` standard errors
    (each at least ``_SHRINK_SIGMA_FLOOR_PX``); else the detections come back unchanged,
    with the measurement (``applied`` False). Only markers refined by photoruler's own
    methods ("edges", "model") are measured and moved: OpenCV's corners keep their own
    bias, for comparison. ``dictionary``: the one they were detected with, as given to
    ``detect_markers`` (a YAML file's path; default: each detection's own name); ``camera``:
    the lens, where known (see ``border_shrink_px``). Returns the
    detections and the shrink (None: nothing measured, or too few cells to tell).
    """
    full = as_pyramid(image).base
    ours = [d for d in detections if d.refinement in ("edges", "model")]
    ours.sort(key=lambda d: -d.side_px)
    found: dict[int, tuple[_Border, int]] = {}  # id() of a detection -> its border, n
    for det in ours:
        cells = _marker_cells(dictionary or det.dictionary, det.id)
        if cells is None:
            continue
        b = border_shrink_px(
            full, det.corners_px, cells, camera=camera, on_crossings=det.refinement == "edges"
        )
        if b is not None:
            found[id(det)] = (b, cells.shape[0])
        if len(found) >= _SHRINK_MARKERS:
            break
    if not found:
        return list(detections), None
    # a dark border shrinks; a white one (its quiet zone darker) grows by as much
    sign = {k: (1.0 if b.border_level < b.outside_level else -1.0) for k, (b, _) in found.items()}
    ds = np.array([sign[k] * b.shrink_px for k, (b, _) in found.items()])
    sigmas = np.array([b.sigma_px for b, _ in found.values()])
    shrink = float(np.median(ds))
    own = float(np.median(sigmas)) / np.sqrt(len(ds))
    mad = 1.4826 * float(np.median(np.abs(ds - shrink)))
    spread = 1.2533 * mad / np.sqrt(len(ds)) if len(ds) >= 3 else 0.0
    sigma = float(max(own, spread, _SHRINK_SIGMA_FLOOR_PX))
    if not np.isfinite(sigma):  # too few cells beside the borders to tell
        return list(detections), None
    applied = bool(abs(shrink) >= _SHRINK_SIGNIFICANCE * sigma)
    largest = next(iter(found.values()))[0]  # dicts keep order: the largest marker first
    result = EdgeShrink(
        shrink_px=shrink,
        sigma_px=sigma,
        markers=len(ds),
        applied=applied,
        dark_level=min(largest.border_level, largest.outside_level),
        light_level=max(largest.border_level, largest.outside_level),
    )
    if not applied:
        return list(detections), result
    out = []
    for det in detections:
        if det.refinement not in ("edges", "model"):
            out.append(det)
            continue
        cells = _marker_cells(dictionary or det.dictionary, det.id)
        if cells is None:
            out.append(det)
            continue
        k = id(det)
        if k in sign:  # the border shrinks by the photo's d; its sides lie o inside that
            shift = sign[k] * shrink - found[k][0].outer_px
        else:  # not measured: its border against the quiet zone, sampled at mid-border
            shift = _polarity(full, det.corners_px, cells.shape[0]) * shrink
        out.append(
            replace(
                det,
                corners_px=_moved_out(det.corners_px, cells.shape[0], shift, camera),
                edge_shift_px=shift,
            )
        )
    return out, result


def _polarity(image: np.ndarray, corners_px: FloatArray, n: int) -> float:
    """1.0 where the marker's border is darker than the quiet zone beyond it, else -1.0."""
    square = np.array([[0, 0], [n, 0], [n, n], [0, n]], np.float32)
    h = cv2.getPerspectiveTransform(square, np.asarray(corners_px, np.float32))
    t = np.linspace(1.0, n - 1.0, 8)
    levels = []
    for depth in (0.5, -0.5):  # mid-border, then half a module beyond it
        lo, hi = np.full_like(t, depth), np.full_like(t, n - depth)
        ring = np.concatenate(
            [np.stack(p, axis=1) for p in ((t, lo), (t, hi), (lo, t), (hi, t))]
        ).astype(np.float32)
        px = cv2.perspectiveTransform(ring.reshape(-1, 1, 2), h).reshape(-1, 2)
        picked = image[
            np.clip(np.round(px[:, 1]).astype(int), 0, image.shape[0] - 1),
            np.clip(np.round(px[:, 0]).astype(int), 0, image.shape[1] - 1),
        ]
        if picked.ndim == 2:  # BGR samples: converted as the photo would be
            picked = to_gray(picked.reshape(len(px), 1, 3))
        levels.append(float(np.median(picked)))
    return 1.0 if levels[0] < levels[1] else -1.0
