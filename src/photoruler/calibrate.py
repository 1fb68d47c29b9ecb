"""Camera calibration from photos of a printed ChArUco board (``photoruler board``).

Convention: image points (x, y) in pixels, integer = pixel centre; board points in mm.
The distortion model is OpenCV's (k1, k2, p1, p2, k3).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import cv2
import numpy as np

from .errors import CalibrationError, ConfigError
from .io import stored_pixels
from .layouts import dictionary_by_name
from .profiles import exif_camera
from .types import CameraModel, LoadedImage

MIN_VIEWS = 4
MIN_CORNERS = 8


@dataclass(frozen=True, slots=True)
class ViewReport:
    """One calibration photo: how many corners were used, and their RMS reprojection error."""

    name: str
    corners: int
    rms_px: float | None  # None: the view was not used
    note: str = ""


@dataclass(frozen=True, slots=True)
class CalibrationResult:
    """The fitted camera and how well it fits."""

    camera: CameraModel
    rms_px: float
    views: tuple[ViewReport, ...]


def charuco_board(
    squares: tuple[int, int], square_mm: float, marker_mm: float, dictionary: str
) -> cv2.aruco.CharucoBoard:
    """OpenCV's ChArUco board: ``squares`` is (columns, rows)."""
    if not (square_mm > 0 and 0 < marker_mm < square_mm):
        raise ConfigError(
            f"marker size ({marker_mm:g} mm) must be positive and smaller than the square ({square_mm:g} mm)"
        )
    return cv2.aruco.CharucoBoard(
        squares, float(square_mm), float(marker_mm), dictionary_by_name(dictionary)
    )


def calibrate_photos(photos: Sequence[LoadedImage], **options: Any) -> CalibrationResult:
    """:func:`calibrate_charuco` on loaded photos, each as its camera stored it (its EXIF
    turn undone), so that they may have been held either way: the profile is then of photos
    as stored (``exif_orientation`` 1; with a mirrored orientation among them, of the photos
    as shown, their orientation where all share one), with the camera their EXIF names where
    all name the same (``exif_camera``). A photo measured with it gets it fitted to its own
    holding (see ``profiles.fit_to_image``)."""
    stored = [stored_pixels(p) for p in photos]
    if all(px is not None for px in stored):
        images, held = [px for px in stored if px is not None], {1}
    else:
        images, held = [p.pixels for p in photos], {p.exif.orientation for p in photos}
    named = {exif_camera(p.exif) for p in photos}
    res = calibrate_charuco(images, **options)
    cam = replace(
        res.camera,
        exif_orientation=held.pop() if len(held) == 1 else None,
        exif_camera=named.pop() if len(named) == 1 else None,
    )
    return replace(res, camera=cam)


def calibrate_charuco(
    images: Sequence[np.ndarray],
    *,
    names: Sequence[str] | None = None,
    squares: tuple[int, int] = (7, 5),
    square_mm: float = 30.0,
    marker_mm: float = 22.0,
    dictionary: str = "DICT_5X5_50",
    name: str | None = None,
) -> CalibrationResult:
    """Fit the camera matrix and distortion to ChArUco board views.

    Raises:
        CalibrationError: fewer than 4 views with at least 8 board corners each, or
            views of different sizes.
    """
    board = charuco_board(squares, square_mm, marker_mm, dictionary)
    det = cv2.aruco.CharucoDetector(board)
    names = list(names) if names is not None else [f"view {i}" for i in range(len(images))]
    obj_pts, img_pts, used, reports = [], [], [], []
    size: tuple[int, int] | None = None
    for img, nm in zip(images, names, strict=True):
        gray = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        hw = (gray.shape[1], gray.shape[0])
        if size is None:
            size = hw
        elif hw != size:
            raise CalibrationError(
                f"{nm} is {hw[0]}x{hw[1]} px but the first view is {size[0]}x{size[1]}; use photos of one camera and size"
            )
        corners, ids, _, _ = det.detectBoard(gray)
        n = 0 if ids is None else len(ids)
        if n < MIN_CORNERS:
            reports.append(ViewReport(nm, n, None, f"only {n} board corners (need {MIN_CORNERS})"))
            continue
        op, ip = board.matchImagePoints(corners, ids)  # type: ignore[call-overload]
        obj_pts.append(op.astype(np.float32))
        img_pts.append(ip.astype(np.float32))
        used.append(len(reports))
        reports.append(ViewReport(nm, n, 0.0))
    if len(obj_pts) < MIN_VIEWS or size is None:
        raise CalibrationError(
            f"only {len(obj_pts)} of {len(images)} photo(s) show the board well enough "
            f"(need {MIN_VIEWS}, each with {MIN_CORNERS}+ corners): photograph the whole board "
            "from 10-20 different angles, filling much of the frame"
        )
    flags = cv2.CALIB_FIX_K3 if len(obj_pts) < 8 else 0
    rms, k, dist, rvecs, tvecs = cv2.calibrateCamera(
        obj_pts, img_pts, size, None, None, flags=flags
    )
    out_reports = list(reports)
    for slot, op, ip, rv, tv in zip(used, obj_pts, img_pts, rvecs, tvecs, strict=True):
        proj, _ = cv2.projectPoints(op, rv, tv, k, dist)
        e = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - ip.reshape(-1, 2)) ** 2, axis=1))))
        r = out_reports[slot]
        out_reports[slot] = ViewReport(r.name, r.corners, e)
    d = tuple(float(v) for v in np.asarray(dist).ravel()[:5])
    cam = CameraModel(
        focal_px=float(k[0, 0]),
        principal_px=(float(k[0, 2]), float(k[1, 2])),
        focal_source="profile",
        distortion_source="profile",
        distortion=d,
        name=name,
        aspect=float(k[1, 1] / k[0, 0]),
        image_size_px=size,
    )
    return CalibrationResult(camera=cam, rms_px=float(rms), views=tuple(out_reports))
