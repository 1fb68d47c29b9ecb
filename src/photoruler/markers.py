"""Stage 2, detect markers: find ArUco/AprilTag markers and locate their corners sub-pixel.

Convention: points are (x, y) in pixels of the loaded image, integer = pixel centre.
Corners come in OpenCV order TL, TR, BR, BL of the marker as printed.

Corner refinement ``"edges"`` (the default) fits a straight line to each side of the
marker's black square from sub-pixel edge samples (the 50 % crossing of intensity
profiles taken across the side) and intersects adjacent lines. It uses every pixel
along the sides instead of a small window around each corner, which is why it stays
accurate on markers only 20-80 px wide, where OpenCV's corner methods lose 1-5 % of
the side. OpenCV's own methods ("apriltag", "subpix", "contour", "none") stay
selectable for comparison (see benchmarks/corners.py).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .layouts import canonical_dictionary_name, dictionary_by_name
from .types import FloatArray, MarkerDetection

_REFINE = {
    "apriltag": cv2.aruco.CORNER_REFINE_APRILTAG,
    "subpix": cv2.aruco.CORNER_REFINE_SUBPIX,
    "contour": cv2.aruco.CORNER_REFINE_CONTOUR,
    "none": cv2.aruco.CORNER_REFINE_NONE,
    "edges": cv2.aruco.CORNER_REFINE_NONE,
}

_REACH_IN = 0.6  # profile reach inside the black border, in modules (chosen on the real photos)
_REACH_OUT = 0.6  # and outside, into the quiet zone
DETECT_LONG_SIDE_PX = 2000  # markers are searched on an image at most this large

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


def display_name(dictionary: str) -> str:
    """The name a dictionary is reported under: canonical OpenCV name, or the file's name."""
    name = canonical_dictionary_name(dictionary)
    return Path(name).name if name != name.upper() or "/" in name else name


def to_gray(image: np.ndarray) -> np.ndarray:
    """8-bit single-channel view of a BGR or gray image."""
    if image.ndim == 2:
        return image
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)


def _detector(dictionary: str, *, inverted: bool, refinement: str) -> cv2.aruco.ArucoDetector:
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = _REFINE[refinement]
    params.detectInvertedMarker = bool(inverted)
    return cv2.aruco.ArucoDetector(dictionary_by_name(dictionary), params)


def _scaled(gray: np.ndarray) -> tuple[np.ndarray, float]:
    h, w = gray.shape[:2]
    f = max(w, h) / DETECT_LONG_SIDE_PX
    if f <= 1.0:
        return gray, 1.0
    small = cv2.resize(gray, (round(w / f), round(h / f)), interpolation=cv2.INTER_AREA)
    return small, w / small.shape[1]


def detect_markers(
    image: np.ndarray,
    *,
    dictionary: str,
    inverted: bool = False,
    refinement: str = "edges",
    ids: Sequence[int] | None = None,
) -> list[MarkerDetection]:
    """Find markers of one dictionary; ``[]`` when there are none.

    Args:
        image: (H, W, 3) BGR or (H, W) gray uint8 image.
        dictionary: an OpenCV dictionary name (``"DICT_5X5_50"``) or a YAML file path.
        inverted: also find white-on-black markers.
        refinement: ``"edges"`` (line fit of the sides), ``"apriltag"``, ``"subpix"``,
            ``"contour"`` or ``"none"``.
        ids: keep only these ids.

    Returns:
        Detections sorted by id, corners in full-image pixels.
    """
    gray = to_gray(image)
    small, f = _scaled(gray)
    opencv_method = refinement if refinement != "edges" else "none"
    if f > 1.0 and refinement != "edges":
        # OpenCV's refiners need the full-resolution image to do their job.
        small, f = gray, 1.0
    det = _detector(dictionary, inverted=inverted, refinement=opencv_method)
    corners, found_ids, _ = det.detectMarkers(small)
    if (found_ids is None or len(found_ids) == 0) and f > 1.0:
        small, f = gray, 1.0
        corners, found_ids, _ = det.detectMarkers(gray)
    if found_ids is None:
        return []
    name = display_name(dictionary)
    out: list[MarkerDetection] = []
    for c, i in zip(corners, found_ids.ravel(), strict=True):
        if ids is not None and int(i) not in ids:
            continue
        pts = c.reshape(4, 2).astype(np.float64)
        if f != 1.0:
            pts = (pts + 0.5) * f - 0.5
        method = refinement
        if refinement == "edges":
            refined = _refine_in_roi(gray, pts, bits=_marker_bits(dictionary))
            if refined is None:
                method = "none"
            else:
                pts = refined  # type: ignore[assignment]
        out.append(MarkerDetection(id=int(i), dictionary=name, corners_px=pts, refinement=method))
    out.sort(key=lambda m: m.id)
    return out


def _roi(gray: np.ndarray, pts: FloatArray) -> tuple[np.ndarray, FloatArray]:
    """Float copy of the region around a marker, and its offset (x0, y0)."""
    side = float(np.max(np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)))
    pad = int(np.ceil(0.5 * side + 8))
    h, w = gray.shape[:2]
    x0 = max(0, int(np.floor(pts[:, 0].min())) - pad)
    y0 = max(0, int(np.floor(pts[:, 1].min())) - pad)
    x1 = min(w, int(np.ceil(pts[:, 0].max())) + pad + 1)
    y1 = min(h, int(np.ceil(pts[:, 1].max())) + pad + 1)
    return gray[y0:y1, x0:x1].astype(np.float32), np.array([x0, y0], dtype=float)


def _refine_in_roi(gray: np.ndarray, pts: FloatArray, *, bits: int) -> FloatArray | None:
    roi, off = _roi(gray, pts)
    refined = refine_corners_by_edges(roi, pts - off, bits=bits)
    return None if refined is None else refined + off


def survey(image: np.ndarray, *, dictionary: str, inverted: bool = False) -> DetectionReport:
    """Look for markers of other dictionaries and undecoded squares (for error messages)."""
    gray = to_gray(image)
    small, _ = _scaled(gray)
    det = _detector(dictionary, inverted=inverted, refinement="none")
    _, _ids, rejected = det.detectMarkers(small)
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
        candidates=len(rejected) if rejected is not None else 0, others=tuple(others)
    )


def _marker_bits(dictionary: str) -> int:
    try:
        return int(dictionary_by_name(dictionary).markerSize)
    except Exception:
        return 5


def _sample(gray_f: np.ndarray, pts: FloatArray) -> np.ndarray:
    """Bilinear samples of ``gray_f`` at (..., 2) points (pixel-centre convention)."""
    shape = pts.shape[:-1]
    flat = pts.reshape(-1, 2).astype(np.float32)
    n = len(flat)
    cols = min(max(n, 1), 4096)
    rows = -(-n // cols)
    pad = np.zeros((rows * cols, 2), np.float32)
    pad[:n] = flat
    mx = np.ascontiguousarray(pad[:, 0].reshape(rows, cols))
    my = np.ascontiguousarray(pad[:, 1].reshape(rows, cols))
    vals = cv2.remap(gray_f, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return np.asarray(vals, dtype=np.float64).ravel()[:n].reshape(shape)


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
    n_along = max(4, int(length * (1 - 2 * trim) / step_px))
    t = np.linspace(trim, 1 - trim, n_along)
    base = p0[None, :] + t[:, None] * (p1 - p0)[None, :]
    ds = 0.2
    s = np.arange(-reach_out, reach_px + 1e-9, ds)
    grid = base[:, None, :] + s[None, :, None] * normal[None, None, :]
    prof = _sample(gray_f, grid)  # (n_along, n_s)
    q_in = max(2, int(0.3 * reach_px / ds))
    q_out = max(2, int(0.3 * reach_out / ds))
    outside = np.median(prof[:, :q_out], axis=1)
    inside = np.median(prof[:, -q_in:], axis=1)
    contrast = inside - outside
    if abs(float(np.median(contrast))) < 12.0:
        return np.zeros((0, 2))
    mid = 0.5 * (inside + outside)
    d = (prof - mid[:, None]) * np.sign(np.median(contrast))  # < 0 outside-like, > 0 inside-like
    cross = (d[:, :-1] < 0) & (d[:, 1:] >= 0)
    # the crossing nearest the expected edge (s = 0)
    dist = np.where(cross, np.abs(s[:-1])[None, :], np.inf)
    j = np.argmin(dist, axis=1)
    has = np.isfinite(dist[np.arange(len(t)), j])
    rows = np.arange(len(t))
    a, b = d[rows, j], d[rows, j + 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        pos = s[j] + ds * (-a / (b - a))
    good = has & np.isfinite(pos)
    return np.asarray(base[good] + pos[good, None] * normal[None, :])


def fit_line(points: FloatArray) -> tuple[FloatArray, FloatArray, float] | None:
    """Total-least-squares line through points, robust to outliers.

    Returns (point_on_line, unit_direction, rms_residual_px) or None.
    """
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
        mad = np.median(np.abs(r[keep])) * 1.4826 + 1e-3
        new_keep = np.abs(r) < max(3.0 * mad, 0.05)
        if np.array_equal(new_keep, keep):
            break
        keep = new_keep
    if keep.sum() < 4:
        return None
    rms = float(np.sqrt(np.mean(r[keep] ** 2)))
    return c, direction, rms


def _intersect(c1: FloatArray, d1: FloatArray, c2: FloatArray, d2: FloatArray) -> FloatArray | None:
    a = np.array([d1, -d2]).T
    if abs(np.linalg.det(a)) < 1e-6:
        return None
    ts = np.linalg.solve(a, c2 - c1)
    return np.asarray(c1 + ts[0] * d1)


def refine_corners_by_edges(
    gray_f: np.ndarray, corners_px: FloatArray, *, bits: int = 5, iterations: int = 2
) -> FloatArray | None:
    """Refine a marker's 4 corners by fitting lines to its 4 sides (see module doc).

    Returns the refined (4, 2) corners, or None when the sides cannot be fitted
    (too little contrast, or the result moved implausibly far).
    """
    corners = np.asarray(corners_px, dtype=np.float64).copy()
    start = corners.copy()
    # orientation: inward normal of side TL->TR is +90° from the side's direction if clockwise
    area2 = float(
        np.sum(
            corners[:, 0] * np.roll(corners[:, 1], -1) - np.roll(corners[:, 0], -1) * corners[:, 1]
        )
    )
    sign = 1.0 if area2 > 0 else -1.0
    for _ in range(iterations):
        sides = np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1)
        module = float(np.min(sides)) / (bits + 2)
        reach = float(np.clip(_REACH_IN * module, 1.5, 20.0))
        reach_out = float(np.clip(_REACH_OUT * module, 1.5, 30.0))
        lines = []
        for k in range(4):
            p0, p1 = corners[k], corners[(k + 1) % 4]
            u = (p1 - p0) / np.linalg.norm(p1 - p0)
            inward = sign * np.array([-u[1], u[0]])
            pts = edge_points(
                gray_f, p0, p1, inward, reach_px=reach, reach_out_px=reach_out, step_px=0.5
            )
            fit = fit_line(pts) if len(pts) >= 4 else None
            if fit is None:
                return None
            lines.append(fit)
        new = []
        for k in range(4):
            c1, d1, _ = lines[(k - 1) % 4]
            c2, d2, _ = lines[k]
            p = _intersect(c1, d1, c2, d2)
            if p is None:
                return None
            new.append(p)
        corners = np.array(new)
    side = float(np.mean(np.linalg.norm(np.roll(start, -1, axis=0) - start, axis=1)))
    if np.max(np.linalg.norm(corners - start, axis=1)) > max(2.0, 0.15 * side):
        return None
    return corners


def edge_residual_px(
    gray: np.ndarray, corners_px: FloatArray, *, bits: int = 5
) -> tuple[float, int]:
    """RMS distance of a marker's edge samples from its straight sides, and the sample count.

    A measure of corner noise used for the uncertainty estimate.
    """
    roi, off = _roi(to_gray(gray), np.asarray(corners_px, dtype=np.float64))
    gray_f = roi
    corners = np.asarray(corners_px, dtype=np.float64) - off
    area2 = float(
        np.sum(
            corners[:, 0] * np.roll(corners[:, 1], -1) - np.roll(corners[:, 0], -1) * corners[:, 1]
        )
    )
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
