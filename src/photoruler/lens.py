"""Stage 2b, the lens: radial distortion from the sheet's straight edges (plumb lines).

Convention: points are (x, y) in pixels of the loaded image, integer = pixel centre.

A sheet of paper's edges are straight; a lens that bows them (barrel distortion on a wide
or cheap lens) also bows every outline near the frame's edge, and one marker near the
centre cannot see it: objects there read several % wrong. Where the sheet's edges show on a
plain table, this stage finds them, and fits the one radial coefficient ``k1`` (OpenCV's
model, at a focal length the caller gives) that makes them straight again, as the classic
plumb-line calibration does.

1. The sheet: on a copy 500-1000 px wide, the darkest channel (paper is bright in all
   three, a table rarely is), lightly blurred and split by Otsu's threshold; the bright
   piece around the markers' quiet zones, opened to cut it from bright specks of table.
2. Its outer outline split into sides at the corners of a polygon approximating it;
   the corners' rounding and whatever lies along the image border (the frame's edge, not
   the sheet's) are left out. Each point is moved to the gradient's peak across its side
   (sub-pixel), on the blurred copy. The outline's detours round an object that touches
   the sheet's edge are dropped: points where the outline turns more than ``ALONG_MAX_DEG``
   off the side's chord, then those off the side's own smooth curve (a cubic, robustly).
3. ``k1`` by least squares (Gauss-Newton on the one parameter, bounded by ``K1_LIMIT``):
   undistorted, every side must be a straight line (the distances of its points from their
   own best line are the residuals). Points far off the fit (an object lying over the
   sheet's edge, a dent) are dropped and the fit repeated.

4. Where fewer than two of the sheet's sides show (the paper fills the frame), the markers'
   own sides are the plumb lines: the sub-pixel edge points their corners were fitted to
   (``MarkerDetection.side_points_px``), the ends near the corners left out, fitted as in 3.
   A few short lines near the marker say less, and more can bend them, so only clear barrel
   distortion is taken from them: ``k1`` at most ``-MARKER_K1_MIN``, at least
   ``MARKER_K1_MIN_SIGMAS`` standard errors, the sides at most ``MARKER_STRAIGHTER_RATIO``
   of their rms deviation once it is off (the estimate is returned unapplied otherwise,
   and where it still shows barrel distortion the error bars take in its bound: see
   ``unapplied_barrel_k1``). On the `lens`
   scenes with no sheet side in view (seeds 1000+, 30000+ and 40000+: 9 of 12, and both at
   12 MP seeds 10000+) it finds k1 from 11 % low to 4 % high; on the undistorted ones of
   the eight other categories (480 photos, and 80 at 12 MP) it is never applied, and
   evaluated on every one of seeds 1000+ (160), never significant. On the
   real photos the markers' sides fit a pincushion ``k1`` at the bound (+0.3, 11 photos),
   which is why pincushion is never taken from them.

The result says whether the fit is worth applying (``LensEstimate.significant``): at least
two sides, ``k1`` at least ``K1_MIN_SIGMAS`` standard errors from zero and inside the range
where the model does not fold the frame's corners back, and the sides made clearly
straighter (their rms deviation at most ``STRAIGHTER_RATIO`` of what it was). On the
synthesized undistorted photos (seeds 1000+, 30000+ and 40000+ of the eight other
categories, 439 with sides in view) the fit finds |k1| under 0.07 and straightens the sides
by 12 % at most; on the lens ones (k1 -0.1 to -0.25; 48 of 60 with sides in view) it
straightens them from 1.0-4.8 px rms to 0.2-0.6 px (to 0.48 of what they were, or less) and
finds k1 within 11 % (median 4 %; the lens's second radial term, which it leaves out, takes
the rest). On the
real photos of ``../shared/data/real`` (boards filling most of the frame) nothing is applied.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import cv2
import numpy as np

from .imaging import Pyramid, as_pyramid
from .types import FloatArray, LensEstimate, MarkerDetection

COPY_MIN_SIDE_PX = 500  # the sheet is looked for on the largest halving under 2x this
SIDE_MIN_POINTS = 60  # points a side needs (on the copy), after its ends are trimmed
SIDE_MAX_POINTS = 200  # ... and the most it keeps, evenly spread (straightness needs no more)
CORNER_TRIM_FRACTION = 0.06  # of a side's points dropped at each end (the corner's rounding)
CORNER_TRIM_MIN_PX = 8
BORDER_PX = 3  # copy px: outline points this near the image border are the frame's edge
PROFILE_HALF_PX = 4.0  # copy px: the gradient's peak is searched this far either side
OUTLIER_MIN_PX = 1.0  # copy px: a point further than max(this, 4 robust sigmas) is dropped
TANGENT_STEP = 4  # outline points either side that give a point's direction
ALONG_MAX_DEG = 20.0  # a point's outline turning further than this from its side's chord is off it
CURVE_OFF_MIN_PX = 1.0  # copy px: the same, from each side's own smooth curve, beforehand
K1_MIN_SIGMAS = 6.0
# |k1| is fitted within this: beyond it, at a phone's field of view, the radial model folds the
# frame's corners back (no undistortion there), and a fit there straightens nothing real
K1_LIMIT = 0.3
GN_MAX_STEPS = 12
GN_DIFF_STEP = 1e-4
GN_TOLERANCE = 1e-5  # k1 to this: far below its own error (1e-3 or more)
STRAIGHTER_RATIO = 0.6
MIN_SIDES = 2
# the markers' own sides, where fewer than MIN_SIDES of the sheet's show (see the module doc)
MARKER_TRIM_FRACTION = 0.15  # of a side's edge points dropped at each end (the corners' blur)
MARKER_SIDE_MIN_POINTS = 12  # ... and the points a side needs after that
MARKER_K1_MIN = 0.08  # only barrel distortion, k1 <= -this, is taken from them
MARKER_K1_MIN_SIGMAS = 10.0
MARKER_STRAIGHTER_RATIO = 0.9
# an estimate too weak to apply that still shows barrel distortion (see unapplied_barrel_k1)
HINT_K1_MIN = 0.07  # undistorted steep views' markers fake up to -0.05 (see unapplied_barrel_k1)
HINT_MIN_SIGMAS = 3.0
HINT_K1_FRACTION = 0.15  # a marker-side fit's relative error (config.LENS_K1_SIGMA_FRACTION)
HINT_BOUND_SIGMAS = 3.0


def _copy_halvings(shape: tuple[int, ...]) -> int:
    """Halvings that bring the long side under 2 * COPY_MIN_SIDE_PX (not under the minimum)."""
    long_side = max(shape[:2])
    k = 0
    while long_side >> (k + 1) >= COPY_MIN_SIDE_PX:
        k += 1
    return k


def _sheet_outline(gray: FloatArray, seeds: np.ndarray) -> FloatArray | None:
    """(N, 2) outer outline (copy px) of the bright piece that the most seed pixels lie on."""
    level = np.clip(gray, 0, 255).astype(np.uint8)
    thr, _ = cv2.threshold(level, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    bright = cv2.morphologyEx(
        (gray > thr).astype(np.uint8), cv2.MORPH_OPEN, np.ones((5, 5), np.uint8)
    )
    n, lab = cv2.connectedComponents(bright, connectivity=4)
    votes = np.bincount(lab[seeds > 0], minlength=n)
    votes[0] = 0
    if n < 2 or votes.max() == 0:
        return None
    sheet = (lab == int(np.argmax(votes))).astype(np.uint8)
    cnts, _ = cv2.findContours(sheet, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not cnts:
        return None
    return np.asarray(max(cnts, key=cv2.contourArea).reshape(-1, 2), dtype=float)


def _side_points(gray: FloatArray, outline: FloatArray) -> list[FloatArray]:
    """The straight sides of an outline (copy px), each point moved onto the edge's peak."""
    h, w = gray.shape
    n = len(outline)
    perimeter = cv2.arcLength(outline.astype(np.float32), True)
    poly = cv2.approxPolyDP(outline.astype(np.float32), 0.02 * perimeter, True).reshape(-1, 2)
    if len(poly) < 3:
        return []
    corners = sorted({int(np.argmin(np.hypot(*(outline - v).T))) for v in poly})
    x, y = outline[:, 0], outline[:, 1]
    on_border = (
        (x < BORDER_PX) | (y < BORDER_PX) | (x > w - 1 - BORDER_PX) | (y > h - 1 - BORDER_PX)
    )
    offsets = np.arange(-PROFILE_HALF_PX, PROFILE_HALF_PX + 1e-9, 0.5)
    tangent = np.roll(outline, -TANGENT_STEP, axis=0) - np.roll(outline, TANGENT_STEP, axis=0)
    tangent /= np.maximum(np.hypot(tangent[:, 0], tangent[:, 1]), 1e-9)[:, None]
    sides = []
    for a, b in zip(corners, [*corners[1:], corners[0] + n], strict=True):
        idx = np.arange(a, b) % n
        trim = max(CORNER_TRIM_MIN_PX, int(CORNER_TRIM_FRACTION * len(idx)))
        idx = idx[trim : len(idx) - trim]
        chord = outline[b % n] - outline[a]
        chord /= max(float(np.linalg.norm(chord)), 1e-9)
        normal = np.array([-chord[1], chord[0]])
        # along the side, not across it: the outline's detour round an object on the edge
        across = np.abs(tangent[idx] @ normal) > np.sin(np.radians(ALONG_MAX_DEG))
        idx = idx[~on_border[idx] & ~across]
        if len(idx) < SIDE_MIN_POINTS:
            continue
        idx = idx[:: -(-len(idx) // SIDE_MAX_POINTS)]  # evenly thinned to at most the maximum
        p = outline[idx]
        sx = (p[:, 0, None] + offsets[None] * normal[0]).astype(np.float32)
        sy = (p[:, 1, None] + offsets[None] * normal[1]).astype(np.float32)
        profile = cv2.remap(gray, sx, sy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        step = np.abs(np.diff(profile, axis=1))  # between samples k and k + 1
        k = np.argmax(step, axis=1)
        inner = (k > 0) & (k < step.shape[1] - 1)
        k = np.clip(k, 1, step.shape[1] - 2)
        rows = np.arange(len(k))
        s0, s1, s2 = step[rows, k - 1], step[rows, k], step[rows, k + 1]
        curv = s0 - 2 * s1 + s2
        frac = np.where(np.abs(curv) > 1e-9, 0.5 * (s0 - s2) / np.where(curv == 0, 1, curv), 0)
        t = offsets[0] + 0.5 * (k + 0.5 + np.clip(frac, -0.5, 0.5))
        q = _on_a_smooth_curve((p + t[:, None] * normal)[inner], chord)
        if len(q) >= SIDE_MIN_POINTS:
            sides.append(q)
    return sides


def _on_a_smooth_curve(q: FloatArray, along: FloatArray) -> FloatArray:
    """The points of a side that lie on one smooth curve (a cubic across ``along``: a
    straight line bowed by a lens is one); a detour (the outline around an object that
    touches the sheet's edge, a dent) would throw the fit for ``k1`` off before its own
    outliers could be told."""
    u = q @ along
    v = q @ np.array([-along[1], along[0]])
    u = (u - u.mean()) / max(float(np.ptp(u)), 1e-9)  # well-conditioned for the polynomial
    keep = np.ones(len(q), bool)
    for _ in range(6):
        if keep.sum() < SIDE_MIN_POINTS:
            break
        off = np.abs(v - np.polyval(np.polyfit(u[keep], v[keep], 3), u))
        now = off <= max(CURVE_OFF_MIN_PX, 4.0 * 1.4826 * float(np.median(off[keep])))
        if np.array_equal(now, keep):
            break
        keep = now
    return q[keep]


def _line_residuals(pts: FloatArray, group: np.ndarray, n_groups: int) -> FloatArray:
    """Signed distances of points from the total-least-squares line of their group (the
    principal axis of each group's scatter, in closed form, all groups at once)."""
    count = np.bincount(group, minlength=n_groups)
    mean_x = np.bincount(group, pts[:, 0], n_groups) / count
    mean_y = np.bincount(group, pts[:, 1], n_groups) / count
    dx, dy = pts[:, 0] - mean_x[group], pts[:, 1] - mean_y[group]
    sxx = np.bincount(group, dx * dx, n_groups)
    syy = np.bincount(group, dy * dy, n_groups)
    sxy = np.bincount(group, dx * dy, n_groups)
    theta = (0.5 * np.arctan2(2.0 * sxy, sxx - syy))[group]  # each line's direction
    return np.asarray(dy * np.cos(theta) - dx * np.sin(theta))


def _undistort_k1(
    pts: FloatArray, k1: float, focal_px: float, principal_px: tuple[float, float]
) -> FloatArray:
    """Pixels undistorted under OpenCV's model with k1 alone (Newton on r (1 + k1 r^2) = r_d;
    what ``cv2.undistortPoints`` gives, several times faster)."""
    c = np.asarray(principal_px, float)
    d = (pts - c) / focal_px
    r_d = np.hypot(d[:, 0], d[:, 1])
    r = r_d.copy()
    # beyond the model's fold there is no solution: the iteration runs off (inf, NaN there,
    # which the callers read as no fit)
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(8):
            r -= (r * (1.0 + k1 * r * r) - r_d) / np.maximum(1.0 + 3.0 * k1 * r * r, 0.05)
        gain = np.divide(r, r_d, out=np.ones_like(r), where=r_d > 0)
        return np.asarray(c + d * gain[:, None] * focal_px)


def _fit_k1(
    sides: list[FloatArray],
    focal_px: float,
    principal_px: tuple[float, float],
    start: float = 0.0,
) -> tuple[float, float, FloatArray, FloatArray]:
    """(k1, its standard error, residuals at k1 = 0, residuals at k1), full px."""
    pts = np.concatenate(sides)
    group = np.repeat(np.arange(len(sides)), [len(s) for s in sides])

    def residuals(k: float) -> FloatArray:
        return _line_residuals(_undistort_k1(pts, k, focal_px, principal_px), group, len(sides))

    # Gauss-Newton on the one parameter, each step halved until it lowers the sum of squares
    # (the residuals are nearly linear in k1: a few steps; 0.85 ms on a 12 MP photo's sides,
    # where SciPy's least_squares on the same residuals takes 2.2 ms)
    k, res = start, residuals(start)
    straight = res if start == 0.0 else residuals(0.0)
    slope = np.zeros_like(res)
    for _ in range(GN_MAX_STEPS):
        slope = (residuals(k + GN_DIFF_STEP) - res) / GN_DIFF_STEP
        ss = float(slope @ slope)
        if ss <= 0.0:
            break
        step = -float(slope @ res) / ss
        for _ in range(6):
            k_new = float(np.clip(k + step, -K1_LIMIT, K1_LIMIT))
            res_new = residuals(k_new)
            if float(res_new @ res_new) <= float(res @ res):
                break
            step /= 2.0
        else:
            break
        moved = abs(k_new - k)
        k, res = k_new, res_new
        if moved < GN_TOLERANCE:
            break
    dof = max(1, len(res) - 1 - 2 * len(sides))
    ss = float(slope @ slope)
    var = float(res @ res) / dof / ss if ss > 0 else float("inf")
    return k, float(np.sqrt(var)), straight, res


def _unfolded(
    k1: float, focal_px: float, principal_px: tuple[float, float], shape: tuple[int, ...]
) -> bool:
    """Whether r (1 + k1 r^2) still grows out to the frame's farthest corner (normalised
    radii): its undistorted radius is found and lies where the model's slope is positive."""
    h, w = shape[:2]
    corners = np.array([[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1]], float)
    far = corners[np.argmax(np.hypot(*(corners - np.asarray(principal_px)).T))][None]
    r_d = float(np.hypot(*(far[0] - np.asarray(principal_px)))) / focal_px
    ideal = _undistort_k1(far, k1, focal_px, principal_px)[0]
    r = float(np.hypot(*(ideal - np.asarray(principal_px)))) / focal_px
    with np.errstate(over="ignore", invalid="ignore"):
        return bool(1.0 + 3.0 * k1 * r * r > 0.2 and abs(r * (1.0 + k1 * r * r) - r_d) < 1e-6)


def fit_lens(
    image: np.ndarray | Pyramid,
    detections: Sequence[MarkerDetection],
    *,
    focal_px: float,
    principal_px: tuple[float, float],
) -> LensEstimate | None:
    """Radial distortion ``k1`` from the sheet's edges, or where fewer than two of them show,
    from the markers' own sides; None where neither gives a side to fit. The estimate is
    returned whether or not it is worth applying (``significant``).

    Args:
        image: the photo (BGR or gray), or its pyramid.
        detections: the markers found on it (their quiet zones seed the sheet; their
            ``side_points_px`` are the fallback's plumb lines).
        focal_px, principal_px: the camera matrix ``k1`` is relative to (the EXIF focal
            length or an assumed one; the image centre).
    """
    pyr = as_pyramid(image)
    sheet = _fit_sheet(pyr, detections, focal_px=focal_px, principal_px=principal_px)
    if sheet is not None and sheet.sides >= MIN_SIDES:
        return sheet
    markers = _fit_markers(
        detections, focal_px=focal_px, principal_px=principal_px, shape=pyr.base.shape
    )
    # applied or not, the markers' fit is the one that says something about the lens (a
    # single side of the sheet is never applied): see unapplied_barrel_k1
    return markers if markers is not None else sheet


def unapplied_barrel_k1(est: LensEstimate | None, shape: tuple[int, ...]) -> float | None:
    """The strongest barrel ``k1`` an estimate too weak to apply leaves possible; None where
    it shows no barrel distortion (or was applied).

    A marker's short sides bow a few hundredths of a pixel under a barrel lens: the fit then
    finds ``k1`` several standard errors from zero, but not the ``MARKER_K1_MIN_SIGMAS`` and
    the straightening the correction asks for, and the photo is measured as if undistorted.
    Far from the marker the homography then extrapolates the distortion as perspective: on
    the synthesized `lens` scenes with no sheet side in view (seeds 1000+, 30000+, 40000+,
    50000+ and 60000+, 20 each: 24 photos, 8 of them not corrected) objects there read
    4-32 % small, up to 63 standard errors off. Where the estimate shows barrel distortion
    (``k1 <= -HINT_K1_MIN``, ``HINT_MIN_SIGMAS`` standard errors from zero), this is the bound
    the error bars take in: ``k1`` grown by a marker-side fit's relative error
    (``HINT_K1_FRACTION``) and ``HINT_BOUND_SIGMAS`` standard errors, no further than the
    fit's limit and where the model still unfolds the frame. 7 of the 8 photos qualify, and
    each of their 18 objects' true sizes lies inside its 95 % interval (the eighth, lens
    50004, fits -0.075 at 2.7 standard errors; its one object reads 3.4 % narrow, flagged
    soft_outline). On the undistorted scenes of
    the eight other categories (the same seeds, 800 photos) none does: the markers' sides of
    two steep views fit ``k1`` -0.049 and -0.052 at five standard errors (tilt_steep 1003
    and 60006), hence the floor of -0.07 (the strongest fake; the lens scenes' estimates
    were all -0.10 or stronger).
    """
    if est is None or est.significant:
        return None
    if est.k1 > -HINT_K1_MIN or est.k1 > -HINT_MIN_SIGMAS * est.k1_sigma:
        return None
    k1 = max(est.k1 * (1.0 + HINT_K1_FRACTION) - HINT_BOUND_SIGMAS * est.k1_sigma, -0.95 * K1_LIMIT)
    for _ in range(8):  # back off towards the estimate until the model unfolds the frame
        if _unfolded(k1, est.focal_px, est.principal_px, shape):
            return float(k1)
        k1 = 0.5 * (k1 + est.k1)
    return float(est.k1) if _unfolded(est.k1, est.focal_px, est.principal_px, shape) else None


def _fit_sheet(
    pyr: Pyramid,
    detections: Sequence[MarkerDetection],
    *,
    focal_px: float,
    principal_px: tuple[float, float],
) -> LensEstimate | None:
    """``k1`` from the sheet's sides (steps 1-3 of the module doc); None: no side shows."""
    halvings = _copy_halvings(pyr.base.shape)
    copy = pyr.level(halvings)
    scale = float(2**halvings)
    if copy.ndim == 3:  # channel by channel (NumPy's min over the last axis is 20x slower)
        planes = cv2.split(copy)
        darkest = planes[0]
        for p in planes[1:]:
            darkest = cv2.min(darkest, p)
    else:
        darkest = copy
    gray = np.asarray(cv2.GaussianBlur(darkest.astype(np.float32), (0, 0), 1.0), np.float32)
    seeds = np.zeros(gray.shape, np.uint8)
    for d in detections:
        c = (d.corners_px + 0.5) / scale - 0.5
        mid = c.mean(axis=0)
        ring = mid + 1.35 * (c - mid)  # in the quiet zone, on paper
        cv2.polylines(seeds, [np.round(ring).astype(np.int32)], True, 1, 2)
    outline = _sheet_outline(gray, seeds)
    if outline is None:
        return None
    sides = [(s + 0.5) * scale - 0.5 for s in _side_points(gray, outline)]
    if not sides:
        return None
    k1, sigma, before, after = _fit_k1(sides, focal_px, principal_px)
    # drop the points off the fit (an object over the sheet's edge, a dent) and fit again
    robust = 1.4826 * float(np.median(np.abs(after)))
    keep = np.abs(after) <= max(OUTLIER_MIN_PX * scale, 4.0 * robust)
    parts = np.split(keep, np.cumsum([len(s) for s in sides])[:-1])
    kept = [s[m] for s, m in zip(sides, parts, strict=True) if m.sum() >= SIDE_MIN_POINTS]
    if kept and sum(len(s) for s in kept) < sum(len(s) for s in sides):
        sides = kept
        k1, sigma, before, after = _fit_k1(sides, focal_px, principal_px, start=k1)
    est = _estimate(k1, sigma, focal_px, principal_px, sides, before, after, "sheet_edges")
    significant = (
        len(sides) >= MIN_SIDES
        and abs(k1) >= K1_MIN_SIGMAS * sigma
        and abs(k1) < 0.95 * K1_LIMIT
        and _unfolded(k1, focal_px, principal_px, pyr.base.shape)
        and est.rms_fitted_px <= STRAIGHTER_RATIO * est.rms_straight_px
    )
    return replace(est, significant=significant)


def _fit_markers(
    detections: Sequence[MarkerDetection],
    *,
    focal_px: float,
    principal_px: tuple[float, float],
    shape: tuple[int, ...],
) -> LensEstimate | None:
    """``k1`` from the markers' own sides (their edge fit's points, the ends near the
    corners left out); None: no marker side has enough points."""
    sides: list[FloatArray] = []
    for d in detections:
        for pts in d.side_points_px:
            trim = int(MARKER_TRIM_FRACTION * len(pts))
            mid = pts[trim : len(pts) - trim]
            if len(mid) >= MARKER_SIDE_MIN_POINTS:
                sides.append(np.asarray(mid, float))
    if not sides:
        return None
    k1, sigma, before, after = _fit_k1(sides, focal_px, principal_px)
    est = _estimate(k1, sigma, focal_px, principal_px, sides, before, after, "marker_edges")
    # barrel only: on the real photos (../shared/data/real, 11 of them) the markers' sides
    # fit a pincushion k1 at the bound (+0.3), and so do some undistorted synthesized ones
    significant = (
        -0.95 * K1_LIMIT < k1 <= -MARKER_K1_MIN
        and abs(k1) >= MARKER_K1_MIN_SIGMAS * sigma
        and _unfolded(k1, focal_px, principal_px, shape)
        and est.rms_fitted_px <= MARKER_STRAIGHTER_RATIO * est.rms_straight_px
    )
    return replace(est, significant=significant)


def _estimate(
    k1: float,
    sigma: float,
    focal_px: float,
    principal_px: tuple[float, float],
    sides: list[FloatArray],
    before: FloatArray,
    after: FloatArray,
    source: str,
) -> LensEstimate:
    """The estimate (not yet judged worth applying) from a fit's residuals."""
    return LensEstimate(
        k1=k1,
        k1_sigma=sigma,
        focal_px=float(focal_px),
        principal_px=(float(principal_px[0]), float(principal_px[1])),
        sides=len(sides),
        points=int(sum(len(s) for s in sides)),
        bow_px=float(np.max(np.abs(before))),
        rms_straight_px=float(np.sqrt(np.mean(before**2))),
        rms_fitted_px=float(np.sqrt(np.mean(after**2))),
        significant=False,
        source=source,
    )
