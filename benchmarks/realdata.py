"""Ground truth of the real photos in ../shared/data/real (see its MANIFEST.md), and the
one-marker-as-reference check used by benchmarks/real_photos.py and tests/test_real_photos.py.

Every photo shows printed markers of known relative geometry. One marker (the largest) is the
reference; every other marker's four sides and every centre-to-centre distance (within one
board) are measured through the plane and compared with the layout.
"""

from __future__ import annotations

import itertools
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DEFAULT_ROOT = HERE.parent.parent / "shared" / "data" / "real"


def real_root() -> Path | None:
    """The real-photo folder, or None when ../shared is absent (a user's clone)."""
    env = os.environ.get("PHOTORULER_REAL_DATA")
    root = Path(env) if env else DEFAULT_ROOT
    return root if (root / "MANIFEST.md").exists() else None


@dataclass(frozen=True)
class RealPhoto:
    """One photo and its layout truth: marker side and centres in the layout's units."""

    name: str
    path: str  # relative to the real-data root
    dictionary: str
    side: float
    centres: dict[int, tuple[float, float]]
    groups: dict[int, int] = field(default_factory=dict)  # id -> board (distances within one)
    inverted: bool = False
    note: str = ""
    calibration: str | None = None  # the camera's OpenCV calibration file, where supplied


def _charuco_5x7() -> dict[int, tuple[float, float]]:
    # OpenCV ChArUco 5x7, 40 mm squares: markers in the white squares, ids row-major (MANIFEST)
    pts = [(60, 20), (140, 20), (20, 60), (100, 60), (180, 60), (60, 100), (140, 100), (20, 140),
           (100, 140), (180, 140), (60, 180), (140, 180), (20, 220), (100, 220), (180, 220),
           (60, 260), (140, 260)]  # fmt: skip
    return {i: (float(x), float(y)) for i, (x, y) in enumerate(pts)}


def _halcon() -> tuple[dict[int, tuple[float, float]], dict[int, int]]:
    local = [(37.5, 12.5), (12.5, 37.5), (62.5, 37.5), (37.5, 62.5)]
    centres, groups = {}, {}
    for board, first in ((0, 0), (1, 4)):
        for k, (x, y) in enumerate(local):
            # the boards' offset is unknown: board 1 is placed far away and never compared across
            centres[first + k] = (x + 1000.0 * board, y)
            groups[first + k] = board
    return centres, groups


def _grid(
    cols: int, rows: int, pitch: float, first: int, side: float
) -> dict[int, tuple[float, float]]:
    return {
        first + r * cols + c: (pitch * c + side / 2, pitch * r + side / 2)
        for r in range(rows)
        for c in range(cols)
    }


_HALCON_C, _HALCON_G = _halcon()
# the img_0x webcam's calibration, obtained by OpenCV from img_00-img_03 (MANIFEST: chocclusion
# came in the same commit and is taken as the same camera)
_WEBCAM = "opencv_contrib_aruco_tutorial/tutorial_camera_charuco.yml"

PHOTOS: tuple[RealPhoto, ...] = (
    RealPhoto("singlemarkersoriginal", "opencv_contrib_aruco_tutorial/singlemarkersoriginal.jpg",
              "DICT_6X6_250", 200.0,
              {23: (1076, 545), 40: (1364, 1337), 62: (591, 948), 98: (1708, 1019), 124: (1594, 343), 203: (491, 306)},
              note="units: source px of singlemarkerssource.png"),
    RealPhoto("gboriginal", "opencv_contrib_aruco_tutorial/gboriginal.png",
              "opencv_contrib_aruco_tutorial/tutorial_dict.yml", 40.0, _grid(5, 7, 50.0, 0, 40.0),
              note="custom dictionary; side 40 mm nominal (fits 41.5): judge centre distances"),
    RealPhoto("img_00", "opencv_contrib_aruco_tutorial/img_00.jpg", "DICT_6X6_250", 20.0, _charuco_5x7(),
              calibration=_WEBCAM),
    RealPhoto("img_01", "opencv_contrib_aruco_tutorial/img_01.jpg", "DICT_6X6_250", 20.0, _charuco_5x7(),
              calibration=_WEBCAM),
    RealPhoto("img_02", "opencv_contrib_aruco_tutorial/img_02.jpg", "DICT_6X6_250", 20.0, _charuco_5x7(),
              calibration=_WEBCAM),
    RealPhoto("img_03", "opencv_contrib_aruco_tutorial/img_03.jpg", "DICT_6X6_250", 20.0, _charuco_5x7(),
              calibration=_WEBCAM),
    RealPhoto("chocclusion", "opencv_contrib_aruco_tutorial/chocclusion_original.jpg", "DICT_6X6_250", 20.0,
              _charuco_5x7(), calibration=_WEBCAM),
    RealPhoto("charuco2", "rmsalinas_charuco2/board_image.jpg", "DICT_ARUCO_MIP_36H12", 26.0,
              _grid(9, 5, 26.0, 1, 26.0), inverted=True, note="unsupported paper, not flat"),
    RealPhoto("deepcharuco", "junkybyte_deepcharuco/IMG_7412.png", "DICT_4X4_50", 7.5,
              {i: (float(x), float(y)) for i, (x, y) in {
                  0: (15, 5), 1: (35, 5), 2: (5, 15), 3: (25, 15), 4: (45, 15), 5: (15, 25), 6: (35, 25),
                  7: (5, 35), 8: (25, 35), 9: (45, 35), 10: (15, 45), 11: (35, 45)}.items()},
              note="tablet screen, dark; units: square/10"),
    RealPhoto("halcon_0000", "banksacc_halcon_charuco/dataset_3_0000.png", "DICT_5X5_100", 18.75,
              _HALCON_C, _HALCON_G),
    RealPhoto("halcon_0011", "banksacc_halcon_charuco/dataset_3_0011.png", "DICT_5X5_100", 18.75,
              _HALCON_C, _HALCON_G),
)  # fmt: skip


@dataclass(frozen=True)
class RealResult:
    """Errors of one photo measured with one method."""

    photo: str
    method: str
    found: int
    expected: int
    marker_px: float  # median marker side in the image
    side_errors: np.ndarray  # relative |error| of the other markers' sides
    distance_errors: np.ndarray  # relative |error| of centre-to-centre distances

    @property
    def all_errors(self) -> np.ndarray:
        """Sides and distances together."""
        return np.concatenate([self.side_errors, self.distance_errors])


def _detected(photo: RealPhoto, root: Path, method: str = "edges"):  # type: ignore[no-untyped-def]
    """(the loaded photo, its dictionary as photoruler takes it, the layout's markers found
    with one corner method, each id once)."""
    from photoruler.io import load_image
    from photoruler.markers import detect_markers, undo_edge_shrink

    img = load_image(root / photo.path)
    dictionary = photo.dictionary
    if dictionary.endswith(".yml"):
        dictionary = str(root / dictionary)
    dets = detect_markers(
        img.pixels, dictionary=dictionary, inverted=photo.inverted, refinement=method
    )
    # photoruler's own corners as the pipeline takes them: with the edge shrink undone (the
    # markers measure it over all of them; OpenCV's corners are left as they are)
    dets, _ = undo_edge_shrink(img.pixels, dets, dictionary=dictionary)
    dets = [d for d in dets if d.id in photo.centres]
    # a repeated id (a false detection) cannot be told apart: drop all copies
    ids = [d.id for d in dets]
    return img, dictionary, [d for d in dets if ids.count(d.id) == 1]


def evaluate(photo: RealPhoto, root: Path, method: str) -> RealResult:
    """Measure one photo with one corner method, the largest marker as the reference."""
    from photoruler.plane import fit_plane

    img, _, dets = _detected(photo, root, method)
    if len(dets) < 2:
        return RealResult(
            photo.name, method, len(dets), len(photo.centres), 0.0, np.zeros(0), np.zeros(0)
        )
    ref = max(dets, key=lambda d: d.side_px)
    plane = fit_plane(
        dets, marker_size_mm=photo.side, image_size_px=img.size_px, reference_id=ref.id
    )
    sides, dists = _layout_errors(photo, plane.markers, ref.id)
    return RealResult(
        photo.name,
        method,
        len(dets),
        len(photo.centres),
        float(np.median([d.side_px for d in dets])),
        sides,
        dists,
    )


def _layout_errors(photo: RealPhoto, markers, ref_id: int) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    """Relative |error| of the layout's markers other than the reference: their sides, and
    every centre-to-centre distance within one board (``markers``: a plane's)."""
    placed = {m.id: m for m in markers if m.id in photo.centres}
    sides = [
        abs(s - photo.side) / photo.side
        for m in placed.values()
        if m.id != ref_id
        for s in m.sides_mm
    ]
    dists = []
    for a, b in itertools.combinations(sorted(placed), 2):
        if photo.groups.get(a, 0) != photo.groups.get(b, 0):
            continue
        true = float(np.hypot(*np.subtract(photo.centres[a], photo.centres[b])))
        got = float(np.linalg.norm(placed[a].center_mm - placed[b].center_mm))
        dists.append(abs(got - true) / true)
    return np.asarray(sides, dtype=float), np.asarray(dists, dtype=float)


def _measured(photo: RealPhoto, root: Path, camera=None):  # type: ignore[no-untyped-def]
    """(photoruler.measure's result as a user gets it, the reference's id), the largest
    marker as ``marker_id``; None when fewer than two of the layout's markers are found."""
    import photoruler

    img, dictionary, dets = _detected(photo, root)
    if len(dets) < 2:
        return None
    ref = max(dets, key=lambda d: d.side_px)
    m = photoruler.measure(
        img,
        marker_size_mm=photo.side,
        dictionary=dictionary,
        marker_id=ref.id,
        inverted=photo.inverted,
        camera=camera,
    )
    return m, ref.id


def measured_errors(photo: RealPhoto, root: Path, *, calibrated: bool = False) -> np.ndarray:
    """Relative |error| of the other markers' sides and centre distances as a user measures
    the photo (see ``_measured``: the lens fit, the edge shrink and the rest of the pipeline
    as its defaults are), with the photo's OpenCV calibration file as ``--calibration``
    gives it where ``calibrated``."""
    from photoruler.profiles import load_camera

    camera = None
    if calibrated:
        if photo.calibration is None:
            raise ValueError(f"{photo.name} has no calibration")
        camera = load_camera(path=root / photo.calibration)
    got = _measured(photo, root, camera)
    if got is None:
        return np.zeros(0)
    m, ref_id = got
    return np.concatenate(_layout_errors(photo, m.plane.markers, ref_id))


@dataclass(frozen=True)
class IntervalCheck:
    """The pipeline's own error bars against the layout, for one photo: each centre distance
    from the reference marker to another (same board), in standard errors."""

    photo: str
    z: np.ndarray  # (measured - true) / sigma per distance

    @property
    def inside(self) -> int:
        """How many truths lie within the 95 % interval."""
        return int(np.sum(np.abs(self.z) <= 1.96))


def interval_check(photo: RealPhoto, root: Path) -> IntervalCheck:
    """Measure the photo as a user would (``photoruler.measure``, the largest marker as the
    reference by ``marker_id``) and judge the plane's error bars on the other markers.

    A distance's sigma is the plane's (the homography's covariance, from the reference
    marker's corner noise, through ``plane_sigma_points``) and the other marker's own centre
    noise (a corner's sigma over 2, at that marker's mm per px), in quadrature: the same
    parts an object's size has from its plane.
    """
    from photoruler.types import apply_homography
    from photoruler.uncertainty import plane_sigma_points

    got = _measured(photo, root)
    if got is None:
        return IntervalCheck(photo.name, np.zeros(0))
    m, ref_id = got
    plane = m.plane
    hs = plane_sigma_points(plane)
    placed = {q.id: q for q in plane.markers}
    home = placed[ref_id].corners_px.mean(axis=0)
    z = []
    for q in plane.markers:
        if q.id == ref_id or q.id not in photo.centres:
            continue
        if photo.groups.get(q.id, 0) != photo.groups.get(ref_id, 0):
            continue
        true = float(np.hypot(*np.subtract(photo.centres[q.id], photo.centres[ref_id])))
        dist = float(np.linalg.norm(q.center_mm - placed[ref_id].center_mm))
        pts = np.array([home, q.corners_px.mean(axis=0)])
        if plane.camera is not None and plane.camera.distortion:
            pts = plane.camera.undistort(pts)
        var = 0.0
        if hs is not None:
            d = np.array([np.linalg.norm(np.diff(apply_homography(h, pts), axis=0)) for h in hs])
            k = len(hs) // 2
            var = float(np.sum(((d[:k] - d[k:]) / 2.0) ** 2))
        side_px = float(
            np.mean(np.linalg.norm(np.roll(q.corners_px, -1, 0) - q.corners_px, axis=1))
        )
        own = plane.corner_sigma_px / 2.0 * float(np.mean(q.sides_mm)) / side_px
        z.append((dist - true) / np.sqrt(var + own**2))
    return IntervalCheck(photo.name, np.asarray(z))
