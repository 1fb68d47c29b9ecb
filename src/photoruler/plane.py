"""Stage 3, fit the plane: a homography from image pixels to millimetres on the marker plane,
and the camera's pose relative to it.

Convention: image points (x, y) in pixels, integer = pixel centre; plane points in mm in the
reference frame (origin at the reference marker's TL corner, x along its top edge, y along
its left edge) or, for a known board/mat, in the board's own frame. ``plane_to_image`` maps
mm to px, ``image_to_plane`` px to mm.

With one marker the homography is exactly determined by its 4 corners. With several
markers of the same printed size but unknown placement, the fit is a small bundle
adjustment: one homography plus a rigid pose per extra marker, minimising the corners'
reprojection error in pixels; the extra markers add points far apart, which pins down the
perspective far better than one marker can. With a known layout (a printed mat) every
visible corner is a point with known plane coordinates.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import cv2
import numpy as np

from .errors import CalibrationError, ConfigError, MarkerNotFoundError
from .geometry import convex_hull, perimeter, rigid_fit
from .types import (
    BoardLayout,
    CameraModel,
    CameraPose,
    ExifInfo,
    FloatArray,
    MarkerDetection,
    Plane,
    PlaneMarker,
    apply_homography,
)

ASSUMED_DIAGONAL_FOV_DEG = 72.0  # a typical phone main camera (about 26 mm equivalent)
_DIAG_35MM = float(np.hypot(36.0, 24.0))


def square_mm(size_mm: float) -> FloatArray:
    """Corners TL, TR, BR, BL of a marker of side ``size_mm`` with TL at the origin."""
    s = float(size_mm)
    return np.array([[0.0, 0.0], [s, 0.0], [s, s], [0.0, s]])


def _homography(src: FloatArray, dst: FloatArray) -> FloatArray:
    """Homography taking ``src`` to ``dst`` (N >= 4 points), normalised DLT in float64."""
    src = np.asarray(src, np.float64)
    dst = np.asarray(dst, np.float64)

    def norm(p: FloatArray) -> FloatArray:
        c = p.mean(axis=0)
        s = np.sqrt(2) / max(float(np.mean(np.linalg.norm(p - c, axis=1))), 1e-12)
        return np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1.0]])

    ts, td = norm(src), norm(dst)
    a = apply_homography(ts, src)
    b = apply_homography(td, dst)
    rows = []
    for (x, y), (u, v) in zip(a, b, strict=True):
        rows.append([-x, -y, -1, 0, 0, 0, u * x, u * y, u])
        rows.append([0, 0, 0, -x, -y, -1, v * x, v * y, v])
    _, sv, vt = np.linalg.svd(np.array(rows))
    if len(sv) >= 8 and sv[7] < 1e-12 * sv[0]:
        raise CalibrationError("the marker corners define no plane (degenerate points)")
    hn = vt[-1].reshape(3, 3)
    h = np.linalg.inv(td) @ hn @ ts
    if abs(h[2, 2]) < 1e-15:
        raise CalibrationError("the marker corners define no plane (degenerate points)")
    return np.asarray(h / h[2, 2], dtype=np.float64)


def _pack(g: FloatArray) -> FloatArray:
    return (g / g[2, 2]).ravel()[:8].copy()


def _unpack(v: FloatArray) -> FloatArray:
    return np.append(v[:8], 1.0).reshape(3, 3)


def _rot(theta: float) -> FloatArray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


# several markers whose joint fit leaves more than this rms (px) are checked for markers of
# another size: markers of one size leave a few tenths at most, a 30 mm marker beside a 50 mm
# one 6-15 px (synthesized 1920 x 1440 photos)
_SIZES_CHECK_RMS_PX = 1.0
# a marker reading more than this fraction off the nominal size, in the plane of the largest
# marker alone, is of another size (a lone marker's plane reads another marker's side to a
# few % over the distances of one photo; printed sizes differ by a fifth or more: 40, 50 mm)
_OTHER_SIZE_FRACTION = 0.12


def _other_sizes(
    refs: Sequence[MarkerDetection], size_mm: float
) -> tuple[list[MarkerDetection], list[str]]:
    """The markers of one size among ``refs`` (largest in the photo first), and the warning
    for those left out; raise CalibrationError where it is not clear which are.

    Each marker's side is read in the plane of the largest marker alone, and the markers
    are grouped by it: within ``_OTHER_SIZE_FRACTION`` of each other, one size. The largest
    group stands where it outnumbers every other (it is taken as the nominal size); else
    nothing tells which size the nominal one is, and the user must name the reference.
    """
    first = refs[0]
    to_plane = np.linalg.inv(_homography(square_mm(size_mm), first.corners_px))
    rel = {}  # each marker's side over the largest one's
    for m in refs:
        c = apply_homography(to_plane, m.corners_px)
        rel[id(m)] = perimeter(c) / 4.0 / size_mm  # its mean side
    groups: list[list[MarkerDetection]] = []
    for m in sorted(refs, key=lambda m: rel[id(m)]):
        if groups and rel[id(m)] <= rel[id(groups[-1][0])] * (1.0 + _OTHER_SIZE_FRACTION):
            groups[-1].append(m)
        else:
            groups.append([m])
    if len(groups) == 1:
        return list(refs), []
    # the most markers first; of as many, the group of the largest in the photo
    groups.sort(key=lambda g: (-len(g), not any(m is first for m in g)))
    order = {id(m): k for k, m in enumerate(refs)}  # the largest in the photo first, as given
    peers = sorted(groups[0], key=lambda m: order[id(m)])
    scale = float(np.median([rel[id(m)] for m in peers]))
    others = sorted((m for g in groups[1:] for m in g), key=lambda m: order[id(m)])
    what = ", ".join(f"marker {m.id} reads {rel[id(m)] / scale:.2f}x" for m in others)
    names = ", ".join(str(m.id) for m in peers)
    if len(groups[0]) == len(groups[1]):
        raise CalibrationError(
            f"the markers differ in size: {what} the size of marker {names}, so they fit no "
            f"one plane as {size_mm:g} mm squares; pass --marker-id with one that is "
            f"{size_mm:g} mm (the others are then measured)"
        )
    return peers, [
        f"{what} the size of marker {names}: of another size, not used for the plane (if "
        f"one left out is the {size_mm:g} mm marker, pass --marker-id with its id)"
    ]


def _joint_fit(
    refs: Sequence[MarkerDetection], size_mm: float
) -> tuple[FloatArray, list[FloatArray], FloatArray]:
    """Bundle-adjust one plane_to_image homography and a rigid pose per extra marker.

    The first marker is the gauge (TL at the origin, unrotated). Returns
    (plane_to_image, corners_mm per marker, residuals_px (M*4, 2)).
    """
    from scipy.optimize import least_squares

    sq = square_mm(size_mm)
    g0 = _homography(sq, refs[0].corners_px)
    to_plane0 = np.linalg.inv(g0)
    poses = []
    for m in refs[1:]:
        guess = apply_homography(to_plane0, m.corners_px)
        theta, t = rigid_fit(sq, guess)
        poses.append([theta, t[0], t[1]])
    x0 = np.concatenate([_pack(g0), np.array(poses, dtype=float).ravel()])
    obs = np.concatenate([m.corners_px for m in refs])

    def model(x: FloatArray) -> tuple[FloatArray, list[FloatArray]]:
        g = _unpack(x[:8])
        pts = [sq]
        for k in range(len(refs) - 1):
            th, tx, ty = x[8 + 3 * k : 11 + 3 * k]
            pts.append(sq @ _rot(th).T + np.array([tx, ty]))
        return g, pts

    def residuals(x: FloatArray) -> FloatArray:
        g, pts = model(x)
        proj = apply_homography(g, np.concatenate(pts))
        return (proj - obs).ravel()

    sol = least_squares(residuals, x0, method="lm", x_scale="jac")
    g, pts = model(sol.x)
    res = residuals(sol.x).reshape(-1, 2)
    return g / g[2, 2], pts, res


def fit_plane(
    detections: Sequence[MarkerDetection],
    *,
    marker_size_mm: float | None,
    image_size_px: tuple[int, int],
    reference_id: int | None = None,
    layout: BoardLayout | None = None,
    camera: CameraModel | None = None,
    exif: ExifInfo | None = None,
    corner_sigma_px: float = 0.1,
) -> Plane:
    """Fit the plane to the detected markers.

    Args:
        detections: markers found in the image.
        marker_size_mm: printed side of the markers (used unless a layout applies).
        image_size_px: (width, height) of the image, for the camera estimate.
        reference_id: use only this marker to define the plane; the others are measured.
        layout: a known board; markers whose ids it holds are fitted to its coordinates.
        camera: known intrinsics (a camera profile); else estimated (see estimate_camera).
        exif: the photo's EXIF data, for the focal length.
        corner_sigma_px: 1-sigma noise of a corner, from the corner refinement.

    Raises:
        MarkerNotFoundError: no usable marker (or not the requested id).
        CalibrationError: the markers define no plane.
    """
    if not detections:
        raise MarkerNotFoundError("no marker found")
    warnings: list[str] = []
    if camera is not None and camera.distortion:
        # fit on ideal (undistorted) corners; reported corners_px stay as detected
        ideal = [replace(d, corners_px=camera.undistort(d.corners_px)) for d in detections]
        plane = fit_plane(
            ideal,
            marker_size_mm=marker_size_mm,
            image_size_px=image_size_px,
            reference_id=reference_id,
            layout=layout,
            camera=replace(camera, distortion=()),
            exif=exif,
            corner_sigma_px=corner_sigma_px,
        )
        markers = tuple(
            replace(pm, corners_px=d.corners_px)
            for pm, d in zip(plane.markers, detections, strict=True)
        )
        return replace(plane, markers=markers, camera=camera)
    if layout is not None and reference_id is None:
        on_board = [m for m in detections if m.id in layout.corners_mm]
        if on_board:
            return _fit_board(
                detections, on_board, layout, image_size_px, camera, exif, corner_sigma_px
            )
    if marker_size_mm is None:
        raise ConfigError("give the marker size (--marker-size), or photograph a printed mat")
    if reference_id is not None:
        refs = [m for m in detections if m.id == reference_id]
        if not refs:
            found = ", ".join(str(m.id) for m in detections)
            raise MarkerNotFoundError(f"no marker with id {reference_id} (found ids {found})")
        if len(refs) > 1:  # printed twice: the larger copy, as without --marker-id
            warnings.append(
                f"marker {reference_id} is seen {len(refs)} times; the largest in the photo "
                "is the reference (the others are measured)"
            )
        refs = sorted(refs, key=lambda m: -m.side_px)[:1]
    else:
        refs = sorted(detections, key=lambda m: -m.side_px)
    ids = [m.id for m in refs]
    if len(set(ids)) != len(ids):
        # the same id twice: keep the larger one as reference, others cannot be told apart
        seen: set[int] = set()
        uniq = []
        for m in refs:
            if m.id not in seen:
                uniq.append(m)
                seen.add(m.id)
        warnings.append("marker id(s) seen twice; only the larger copy is used for the plane")
        refs = uniq
    res = np.zeros((4, 2))
    while True:
        if len(refs) == 1:
            g = _homography(square_mm(marker_size_mm), refs[0].corners_px)
            res = np.zeros((4, 2))
            break
        g, _, res = _joint_fit(refs, marker_size_mm)  # type: ignore[assignment]
        per = np.sqrt(np.mean(res.reshape(len(refs), 4, 2) ** 2, axis=(1, 2)))
        limit = np.maximum(
            np.maximum(1.0, 4.0 * float(np.median(per))), 0.02 * np.array([m.side_px for m in refs])
        )
        worst = int(np.argmax(per / limit))
        if per[worst] <= limit[worst]:
            break
        bad = refs.pop(worst)
        warnings.append(
            f"marker {bad.id} does not fit the others as a {marker_size_mm:g} mm square "
            f"(off by {per[worst]:.1f} px; a different size or not flat?) and is not used for the plane"
        )
    if len(refs) > 1 and float(np.sqrt(np.mean(res**2))) > _SIZES_CHECK_RMS_PX:
        # the markers fit no one plane as squares of one size: two of them, or as many of
        # each size, leave the residuals above no median (see _other_sizes)
        refs, said = _other_sizes(refs, marker_size_mm)
        warnings.extend(said)
        if len(refs) == 1:
            g, res = _homography(square_mm(marker_size_mm), refs[0].corners_px), np.zeros((4, 2))
        else:
            g, _, res = _joint_fit(refs, marker_size_mm)  # type: ignore[assignment]
    if len(refs) > 1 and float(np.sqrt(np.mean(res**2))) > _SIZES_CHECK_RMS_PX:
        # of one size, yet off one plane: one raised on something, tilted or curled
        warnings.append(
            f"the markers {', '.join(str(m.id) for m in refs)} fit one plane only to "
            f"{float(np.sqrt(np.mean(res**2))):.1f} px rms (one raised, tilted or curled?): "
            "the error bars take it in; lay them flat, or pass --marker-id for one"
        )
    to_plane = np.linalg.inv(g)
    to_plane /= to_plane[2, 2]
    ref_ids = {m.id for m in refs}
    placed: list[PlaneMarker] = []
    for m in detections:
        placed.append(
            PlaneMarker(
                id=m.id,
                dictionary=m.dictionary,
                corners_px=m.corners_px,
                corners_mm=apply_homography(to_plane, m.corners_px),
                size_mm=marker_size_mm,
                reference=m.id in ref_ids and any(m is r for r in refs),
                edge_shift_px=m.edge_shift_px,
            )
        )
    pts_mm = np.concatenate([apply_homography(to_plane, r.corners_px) for r in refs])
    area_px = sum(_area(r.corners_px) for r in refs)
    mm_per_px = float(np.sqrt(len(refs) * marker_size_mm**2 / area_px))
    rms = float(np.sqrt(np.mean(res**2))) if len(refs) > 1 else 0.0
    cam, pose, cam_warn = estimate_camera(g, image_size_px=image_size_px, camera=camera, exif=exif)
    warnings.extend(cam_warn)
    scale_xy = None
    if len(refs) == 1 and refs[0].side_px >= PRINT_SCALE_MIN_MARKER_PX:
        scale_xy, scale_warn = _print_scale_check(g, image_size_px, cam, "marker", 0.15)
        warnings.extend(scale_warn)
    cov = _homography_covariance(to_plane, refs, marker_size_mm, corner_sigma_px)
    return Plane(
        image_to_plane=to_plane,
        markers=tuple(placed),
        method="homography",
        reprojection_error_px=rms,
        points_used=4 * len(refs),
        mm_per_px=mm_per_px,
        coverage_mm=convex_hull(pts_mm),
        corner_sigma_px=max(corner_sigma_px, rms),
        camera=cam,
        pose=pose,
        scale_xy=scale_xy,
        covariance=cov,
        warnings=tuple(warnings),
    )


def _fit_board(
    detections: Sequence[MarkerDetection],
    on_board: Sequence[MarkerDetection],
    layout: BoardLayout,
    image_size_px: tuple[int, int],
    camera: CameraModel | None,
    exif: ExifInfo | None,
    corner_sigma_px: float,
) -> Plane:
    warnings: list[str] = []
    src = np.concatenate([m.corners_px for m in on_board])
    dst = np.concatenate([layout.corners_mm[m.id] for m in on_board])
    if len(on_board) == 1:
        to_plane = _homography(src, dst)
        inl = np.ones(4, dtype=bool)
    else:
        h, mask = cv2.findHomography(src, dst, cv2.RANSAC, 3.0 * _mm_per_px_guess(on_board, layout))
        if h is None:
            raise CalibrationError("the mat's markers define no plane")
        inl = mask.ravel().astype(bool)
        h, _ = cv2.findHomography(src[inl], dst[inl], 0)
        to_plane = h / h[2, 2]
    g = np.linalg.inv(to_plane)
    g /= g[2, 2]
    proj = apply_homography(g, dst[inl])
    res = proj - src[inl]
    rms = float(np.sqrt(np.mean(res**2))) if inl.sum() > 4 else 0.0
    if (~inl).any():
        warnings.append(f"{int((~inl).sum())} mat corner(s) did not fit the plane and were ignored")
    sizes = {
        mid: float(np.mean(np.linalg.norm(np.roll(c, -1, 0) - c, axis=1)))
        for mid, c in layout.corners_mm.items()
    }
    markers = [
        PlaneMarker(
            id=m.id,
            dictionary=m.dictionary,
            corners_px=m.corners_px,
            corners_mm=apply_homography(to_plane, m.corners_px),
            size_mm=sizes.get(m.id),
            reference=m.id in layout.corners_mm,
            edge_shift_px=m.edge_shift_px,
        )
        for m in detections
    ]
    area_px = sum(_area(m.corners_px) for m in on_board)
    area_mm = sum(_area(layout.corners_mm[m.id]) for m in on_board)
    cam, pose, cam_warn = estimate_camera(g, image_size_px=image_size_px, camera=camera, exif=exif)
    warnings.extend(cam_warn)
    flags = np.asarray(inl, dtype=bool).reshape(-1, 4)
    inlier_markers = {m.id for k, m in enumerate(on_board) if bool(flags[k].any())}
    scale_xy = None
    if len(inlier_markers) >= 2 or max(m.side_px for m in on_board) >= PRINT_SCALE_MIN_MARKER_PX:
        # many corners pin the focal length even at a slight tilt; a few noisy ones do not
        axis_tilt = 0.005 if len(inlier_markers) >= 4 else 0.15
        scale_xy, scale_warn = _print_scale_check(g, image_size_px, cam, "mat", axis_tilt)
        warnings.extend(scale_warn)
    return Plane(
        image_to_plane=to_plane,
        markers=tuple(markers),
        method="board",
        reprojection_error_px=rms,
        points_used=int(inl.sum()),
        mm_per_px=float(np.sqrt(area_mm / area_px)),
        coverage_mm=convex_hull(dst[inl]),
        corner_sigma_px=max(corner_sigma_px, rms),
        camera=cam,
        pose=pose,
        board=layout.name,
        scale_xy=scale_xy,
        warnings=tuple(warnings),
    )


def _mm_per_px_guess(ms: Sequence[MarkerDetection], layout: BoardLayout) -> float:
    a_px = sum(_area(m.corners_px) for m in ms)
    a_mm = sum(_area(layout.corners_mm[m.id]) for m in ms)
    return float(np.sqrt(a_mm / a_px)) if a_px > 0 else 1.0


def _area(c: FloatArray) -> float:
    x, y = c[:, 0], c[:, 1]
    return float(abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2)


def _homography_covariance(
    to_plane: FloatArray, refs: Sequence[MarkerDetection], size_mm: float, sigma_px: float
) -> FloatArray | None:
    """Covariance of the 8 free entries of image_to_plane from corner noise (first order)."""
    if not refs or sigma_px <= 0:
        return None
    src = np.concatenate([m.corners_px for m in refs])
    n = len(src)
    base = _pack(to_plane)
    eps = 1e-3
    jac = np.zeros((8, 2 * n))
    dst = apply_homography(to_plane, src)
    for k in range(2 * n):
        s2 = src.copy().ravel()
        s2[k] += eps
        s2 = s2.reshape(-1, 2)  # type: ignore[assignment]
        try:
            h2 = _homography(s2, dst)
        except CalibrationError:
            return None
        jac[:, k] = (_pack(h2) - base) / eps
    return np.asarray(jac @ jac.T * sigma_px**2)


#: x/y print-scale mismatch above which a warning is given, and above which the plane is refused.
PRINT_SCALE_WARN = 0.01
PRINT_SCALE_REFUSE = 0.03
#: A single marker's aspect is only checked when it is at least this wide (pixels).
PRINT_SCALE_MIN_MARKER_PX = 100.0
# phone cameras: diagonal field of view between these (for a focal length the view cannot give)
_FOV_RANGE_DEG = (50.0, 90.0)
_RATIO_F_TOLERANCE = 0.006  # spread of the ratio over the focal range; half of it is the error
_KNOWN_F = ("profile", "exif", "exif-35mm")  # focal lengths a stretched print does not bias


def _ratio_at(a: FloatArray, f: float) -> float:
    c1 = np.array([a[0, 0] / f, a[1, 0] / f, a[2, 0]])
    c2 = np.array([a[0, 1] / f, a[1, 1] / f, a[2, 1]])
    return float(np.linalg.norm(c1) / np.linalg.norm(c2))


def print_scale_from_homography(
    plane_to_image: FloatArray,
    principal_px: tuple[float, float],
    *,
    focal_px: float | None = None,
    image_diagonal_px: float | None = None,
    min_axis_tilt: float = 0.005,
) -> float | None:
    """The print's x/y scale ratio ``sx / sy`` implied by a plane_to_image homography.

    With K (square pixels, principal point ``principal_px``) and ``K^-1 G = [c1 c2 c3]``, a
    print scaled by ``(sx, sy)`` gives ``c1 = lam sx r1`` and ``c2 = lam sy r2``: ``c1 . c2 = 0``
    holds whatever the stretch, so it alone gives the focal length, and ``|c1| / |c2|`` is then
    ``sx / sy``. When that focal length is not observable (straight-on views, or a tilt about
    one of the print's axes) the ratio is computed over every plausible phone focal length
    (50-90 degrees diagonal field of view of ``image_diagonal_px``) and returned only if those
    agree within 0.6 % (as they do near straight-on views). A known ``focal_px`` (a camera
    profile or EXIF; not one estimated from the homography's ``|r1| = |r2|``, which a stretch
    biases) is used as it is. ``min_axis_tilt`` is the least perspective (tan of the tilt)
    about each print axis at which ``c1 . c2 = 0`` is trusted: 0.005 suits a mat's 40 corners,
    a single marker's 4 noisy corners need about 0.15.

    Returns:
        ``sx / sy``, or None when the view cannot tell.

    Examples:
        >>> g = np.array([[1.02, 0.0, 10.0], [0.0, 1.0, 20.0], [0.0, 0.0, 1.0]])
        >>> round(print_scale_from_homography(g, (0.0, 0.0), image_diagonal_px=2000.0), 4)
        1.02
    """
    t = np.array([[1, 0, -principal_px[0]], [0, 1, -principal_px[1]], [0, 0, 1.0]])
    a = t @ np.asarray(plane_to_image, dtype=np.float64)
    if focal_px is not None:
        return _ratio_at(a, float(focal_px))
    diag = (
        image_diagonal_px if image_diagonal_px is not None else 2.0 * float(np.hypot(*principal_px))
    )
    f_lo = diag / 2 / np.tan(np.radians(_FOV_RANGE_DEG[1] / 2))
    f_hi = diag / 2 / np.tan(np.radians(_FOV_RANGE_DEG[0] / 2))
    # c1 . c2 = 0  ->  (a1x a2x + a1y a2y) / f^2 + a1z a2z = 0, pinned only when the plane is
    # visibly tilted about both of its axes; a wrong f inside the accepted range moves the ratio
    # at most by the ratio's spread over that range
    f_mid = float(np.sqrt(f_lo * f_hi))
    tilt_x = abs(a[2, 0]) * f_mid / max(float(np.hypot(a[0, 0], a[1, 0])), 1e-300)
    tilt_y = abs(a[2, 1]) * f_mid / max(float(np.hypot(a[0, 1], a[1, 1])), 1e-300)
    f_orth = None
    den = float(a[2, 0] * a[2, 1])
    if den != 0.0:
        f2 = -float(a[0, 0] * a[0, 1] + a[1, 0] * a[1, 1]) / den
        if f2 > 0 and 0.7 * f_lo <= np.sqrt(f2) <= 1.4 * f_hi:
            f_orth = float(np.sqrt(f2))
    r_lo, r_hi = _ratio_at(a, 0.7 * f_lo), _ratio_at(a, 1.4 * f_hi)
    if abs(r_lo / r_hi - 1.0) < _RATIO_F_TOLERANCE:  # (near) straight-on: f hardly matters
        return _ratio_at(a, f_orth if f_orth is not None else f_mid)
    if f_orth is not None and min(tilt_x, tilt_y) >= min_axis_tilt:
        return _ratio_at(a, f_orth)
    return None


def _print_scale_check(
    g: FloatArray,
    image_size_px: tuple[int, int],
    camera: CameraModel | None,
    what: str,
    min_axis_tilt: float,
) -> tuple[tuple[float, float] | None, list[str]]:
    """``(scale_xy, warnings)`` of the print-scale check; raises above PRINT_SCALE_REFUSE."""
    w, h = image_size_px
    principal = camera.principal_px if camera is not None else ((w - 1) / 2.0, (h - 1) / 2.0)
    known_f = camera.focal_px if camera is not None and camera.focal_source in _KNOWN_F else None
    ratio = print_scale_from_homography(
        g,
        principal,
        focal_px=known_f,
        image_diagonal_px=float(np.hypot(w, h)),
        min_axis_tilt=min_axis_tilt,
    )
    if ratio is None or not np.isfinite(ratio):
        return None, []
    off = abs(ratio - 1.0)
    # without a lens profile, a strongly distorting lens bends the marker the same way
    lens = (
        ""
        if camera is not None and camera.distortion
        else " (or the lens distorts it: calibrate the camera and pass --camera)"
    )
    if off > PRINT_SCALE_REFUSE:
        raise CalibrationError(
            f"the {what}'s x and y scales differ by {100 * off:.1f} %: it was printed stretched "
            f"(fit to page?) — print at 100 % / actual size{lens}"
        )
    warnings = []
    if off > PRINT_SCALE_WARN:
        warnings.append(
            f"the {what}'s x and y scales differ by {100 * off:.1f} %: was it printed stretched "
            f"(fit to page?) — print at 100 % / actual size{lens}; lengths may be off by as much"
        )
    return (float(ratio), 1.0), warnings


def focal_from_homography(g: FloatArray, principal_px: tuple[float, float]) -> float | None:
    """Focal length (px) implied by a plane_to_image homography, square pixels, zero skew.

    None when the view is too close to straight-on for the focal length to be observable.
    """
    t = np.array([[1, 0, -principal_px[0]], [0, 1, -principal_px[1]], [0, 0, 1.0]])
    a = t @ g
    a1, a2 = a[:, 0], a[:, 1]
    rows = []
    rhs = []
    # r1 . r2 = 0  ->  (a1x a2x + a1y a2y) w + a1z a2z = 0, with w = 1/f^2
    rows.append(a1[0] * a2[0] + a1[1] * a2[1])
    rhs.append(-a1[2] * a2[2])
    # |r1| = |r2|  ->  (a1x^2 + a1y^2 - a2x^2 - a2y^2) w + a1z^2 - a2z^2 = 0
    rows.append(a1[0] ** 2 + a1[1] ** 2 - a2[0] ** 2 - a2[1] ** 2)
    rhs.append(a2[2] ** 2 - a1[2] ** 2)
    ra = np.array(rows)
    rb = np.array(rhs)
    # normalise each equation so both count equally
    norms = np.abs(ra) + 1e-300
    w_est = float(np.sum((ra / norms) * (rb / norms)) / np.sum((ra / norms) ** 2))
    # observability: the perspective terms must be significant
    persp = float(np.hypot(a1[2], a2[2]) * np.hypot(*principal_px))
    scale = float(np.sqrt(abs(a1[0] * a2[1] - a1[1] * a2[0])))
    if w_est <= 0 or persp / max(scale, 1e-12) < 0.08:
        return None
    return float(1.0 / np.sqrt(w_est))


def estimate_camera(
    g: FloatArray,
    *,
    image_size_px: tuple[int, int],
    camera: CameraModel | None = None,
    exif: ExifInfo | None = None,
) -> tuple[CameraModel, CameraPose | None, list[str]]:
    """Camera intrinsics and pose relative to the plane from a plane_to_image homography.

    Focal length, in order of preference: a camera profile; EXIF FocalLengthIn35mmFilm; the
    homography itself (principal point at the centre; needs a visibly tilted view); an
    assumed phone field of view of 72° diagonal.
    """
    w, h = image_size_px
    warnings: list[str] = []
    principal = ((w - 1) / 2.0, (h - 1) / 2.0)
    if camera is not None:
        cam = camera
    else:
        f_exif = _exif_focal_px(image_size_px, exif)
        if f_exif is not None and not np.isfinite(f_exif) and exif is not None:
            warnings.append(
                f"EXIF focal length {exif.focal_length_35mm:g} mm (35 mm equivalent) is "
                "implausible; ignored"
            )
        if f_exif is not None and np.isfinite(f_exif):
            cam = CameraModel(focal_px=f_exif, principal_px=principal, focal_source="exif-35mm")
        else:
            f_h = focal_from_homography(g, principal)
            if f_h is not None and 0.3 * max(w, h) < f_h < 6 * max(w, h):
                cam = CameraModel(focal_px=f_h, principal_px=principal, focal_source="homography")
            else:
                cam = _assumed_camera(image_size_px)
    pose = pose_from_homography(g, cam)
    return cam, pose, warnings


def _exif_focal_px(image_size_px: tuple[int, int], exif: ExifInfo | None) -> float | None:
    """The focal length in px from EXIF's 35 mm equivalent; None: none given; NaN: implausible."""
    if exif is None or not exif.focal_length_35mm:
        return None
    w, h = image_size_px
    f = exif.focal_length_35mm / _DIAG_35MM * float(np.hypot(w, h))
    return f if 0.3 * max(w, h) < f < 10 * max(w, h) else float("nan")


def _assumed_camera(image_size_px: tuple[int, int]) -> CameraModel:
    w, h = image_size_px
    f = float(np.hypot(w, h)) / 2 / np.tan(np.radians(ASSUMED_DIAGONAL_FOV_DEG / 2))
    return CameraModel(
        focal_px=f, principal_px=((w - 1) / 2.0, (h - 1) / 2.0), focal_source="assumed"
    )


def prior_camera(image_size_px: tuple[int, int], exif: ExifInfo | None) -> CameraModel:
    """The camera as known before any plane is fitted: EXIF's focal length where it is
    plausible, else the assumed phone field of view; principal point at the centre."""
    f = _exif_focal_px(image_size_px, exif)
    if f is None or not np.isfinite(f):
        return _assumed_camera(image_size_px)
    w, h = image_size_px
    return CameraModel(
        focal_px=f, principal_px=((w - 1) / 2.0, (h - 1) / 2.0), focal_source="exif-35mm"
    )


def pose_from_homography(g: FloatArray, cam: CameraModel) -> CameraPose | None:
    """Decompose plane_to_image = K [r1 r2 t] into a rotation and translation."""
    m = np.linalg.inv(cam.matrix) @ g
    lam = (np.linalg.norm(m[:, 0]) + np.linalg.norm(m[:, 1])) / 2
    if lam <= 0:
        return None
    m = m / lam
    if m[2, 2] < 0:  # the plane must be in front of the camera
        m = -m
    r = np.column_stack([m[:, 0], m[:, 1], np.cross(m[:, 0], m[:, 1])])
    u, _, vt = np.linalg.svd(r)
    r = u @ vt
    if np.linalg.det(r) < 0:
        return None
    t = m[:, 2]
    c = -r.T @ t  # camera centre in the right-handed plane frame (z into the table)
    center = np.array([c[0], c[1], -c[2]])
    if center[2] <= 0:
        return None
    tilt = float(np.degrees(np.arccos(np.clip(abs(r[2, 2]), -1, 1))))
    return CameraPose(rotation=r, translation=t, center_mm=center, tilt_deg=tilt)
