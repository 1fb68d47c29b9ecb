"""Small frozen dataclasses passed between the stages.

Convention (everywhere in photoruler):
    * points are ``(x, y)``; image points are in pixels of the image *as loaded* (after EXIF
      rotation), integer coordinates are pixel centres, the origin is the top-left pixel's centre;
    * plane points are in millimetres in the reference frame: its origin is the reference marker's
      top-left corner, x runs along the marker's top edge (TL -> TR), y along its left edge
      (TL -> BL); a ``z`` coordinate, where one appears, is the height above the plane, positive
      towards the camera;
    * a homography is named for the direction it maps: ``image_to_plane`` maps pixels to mm;
    * marker corners are in OpenCV order TL, TR, BR, BL of the marker as printed.

Stages only talk to each other through these types; nothing here imports a stage.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    pass

FloatArray = NDArray[np.floating[Any]]
ImageArray = NDArray[np.uint8]


def as_points(name: str, value: Any, n: int | None = None) -> FloatArray:
    """Return ``value`` as a read-only ``(N, 2)`` float64 array, or raise ConfigError.

    Examples:
        >>> as_points("p", [[0, 0], [1, 2]]).shape
        (2, 2)
    """
    arr = np.array(value, dtype=np.float64)
    if arr.size == 0:
        arr = arr.reshape(0, 2)
    if arr.ndim != 2 or arr.shape[1] != 2 or (n is not None and arr.shape[0] != n):
        want = f"({n}, 2)" if n is not None else "(N, 2)"
        raise ConfigError(f"{name} must be a {want} array of (x, y), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} holds non-finite values")
    arr.setflags(write=False)
    return arr


def as_matrix(name: str, value: Any, shape: tuple[int, ...]) -> FloatArray:
    """Return ``value`` as a read-only float64 array of the given shape, or raise ConfigError."""
    arr = np.array(value, dtype=np.float64)
    if arr.shape != shape:
        raise ConfigError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} holds non-finite values")
    arr.setflags(write=False)
    return arr


def apply_homography(h: FloatArray, points: FloatArray) -> FloatArray:
    """Map ``(N, 2)`` points through the 3x3 homography ``h``; ``(0, 2)`` maps to ``(0, 2)``.

    Examples:
        >>> apply_homography(np.diag([2.0, 2.0, 1.0]), np.array([[1.0, 1.5]])).tolist()
        [[2.0, 3.0]]
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if pts.shape[0] == 0:
        return pts.copy()
    hom = pts @ h[:, :2].T
    w = hom[:, 2] + h[2, 2]
    out: FloatArray = np.empty((len(pts), 2))
    # the offset and the division axis by axis: over a last axis of 3 and 2, broadcasting
    # took two thirds of the mapping's time (the same sums, to the bit)
    for c in range(2):
        np.divide(hom[:, c] + h[c, 2], w, out=out[:, c])
    return out


# EXIF orientation -> quarter turns clockwise from the photo as stored to the photo as shown
# (the mirrored orientations 2, 4, 5 and 7 are no turn; no camera writes them)
EXIF_QUARTER_TURNS: dict[int, int] = {1: 0, 6: 1, 3: 2, 8: 3}


@dataclass(frozen=True, slots=True)
class ExifInfo:
    """What the photo's EXIF says about its camera (all optional)."""

    orientation: int = 1
    focal_length_mm: float | None = None
    focal_length_35mm: float | None = None
    make: str | None = None
    model: str | None = None


@dataclass(frozen=True, slots=True, eq=False)
class LoadedImage:
    """A decoded photo: ``pixels`` is ``(H, W, 3)`` BGR uint8, EXIF orientation already applied."""

    pixels: ImageArray
    source: str = "<array>"
    exif: ExifInfo = field(default_factory=ExifInfo)

    def __post_init__(self) -> None:
        px = self.pixels
        if not (isinstance(px, np.ndarray) and px.dtype == np.uint8 and px.ndim == 3):
            raise ConfigError("LoadedImage.pixels must be an (H, W, 3) uint8 array")
        if px.shape[2] != 3:
            raise ConfigError(f"LoadedImage.pixels must have 3 channels, got {px.shape[2]}")

    @property
    def size_px(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return (int(self.pixels.shape[1]), int(self.pixels.shape[0]))


@dataclass(frozen=True, slots=True, eq=False)
class MarkerDetection:
    """One detected marker, before any plane is known."""

    id: int
    dictionary: str
    corners_px: FloatArray  # (4, 2): TL, TR, BR, BL of the marker as printed
    refinement: str = "none"
    # rms distance of the sampled edge points from the fitted sides (corner noise), when
    # the sides were fitted
    edge_residual_px: float | None = None
    # the sub-pixel edge points (full-image px, in order along each side) the four sides
    # were fitted to, side k running from corner k to corner k + 1; () where no side fit ran
    side_points_px: tuple[FloatArray, ...] = ()
    # the pixel locking (px) left in the corners: the photo's locking error, fitted to all
    # markers' sides but too weak to take off, where a side of this marker crosses so few
    # pixel rows (or columns) that its line can shift and tilt by about that much; else None
    locking_px: float | None = None
    # how far (px) each side was moved outward to undo the photo's edge shrink (see
    # EdgeShrink; negative: inward, a white-on-black marker, whose border grows); 0: not moved
    edge_shift_px: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "corners_px", as_points("corners_px", self.corners_px, 4))
        if not np.isfinite(self.edge_shift_px):
            raise ConfigError(f"edge_shift_px must be finite, got {self.edge_shift_px}")
        if self.locking_px is not None and not self.locking_px >= 0:
            raise ConfigError(f"locking_px must be >= 0 or None, got {self.locking_px}")
        if self.side_points_px and len(self.side_points_px) != 4:
            raise ConfigError(
                f"side_points_px must hold the four sides' points, got {len(self.side_points_px)}"
            )
        object.__setattr__(
            self,
            "side_points_px",
            tuple(as_points(f"side_points_px[{k}]", p) for k, p in enumerate(self.side_points_px)),
        )

    @property
    def side_px(self) -> float:
        """Mean length of the four sides in pixels."""
        c = self.corners_px
        return float(np.mean(np.linalg.norm(c - np.roll(c, -1, axis=0), axis=1)))


@dataclass(frozen=True, slots=True)
class EdgeShrink:
    """How far a photo's dark areas shrink at every edge, measured on its markers.

    An edge's 50 % level lies on its dark side when the camera blurs light and then encodes
    it (a tone curve: every phone), so dark squares read small, a marker most of all: its
    corners come from its outer edges. A marker's black border is exactly one module wide,
    so where a white cell adjoins it, the border's inner edge lies one module inside the
    outer one; the border's measured width shows the shrink (see
    ``markers.undo_edge_shrink``).
    """

    shrink_px: float  # positive: dark areas read small by this much at each edge (full px)
    sigma_px: float  # its standard error
    markers: int  # how many markers measured it
    applied: bool  # significant, so the markers' corners (and the outlines) were corrected
    # the encoded levels (0-255) of the largest measured marker's black and of the paper
    # beside it (what the outlines' correction scales their own contrast against)
    dark_level: float = 0.0
    light_level: float = 255.0

    def __post_init__(self) -> None:
        if not np.isfinite(self.shrink_px):
            raise ConfigError(f"shrink_px must be finite, got {self.shrink_px}")
        if not self.sigma_px >= 0:
            raise ConfigError(f"sigma_px must be >= 0, got {self.sigma_px}")
        if self.markers < 1:
            raise ConfigError(f"markers must be >= 1, got {self.markers}")


@dataclass(frozen=True, slots=True)
class EdgeResponse:
    """The markers' outer edges measured as an object's outline is (``segment``): what an
    outline of known position reads in this photo."""

    width_px: float  # median edge width (1 sigma, full px)
    # how far that outline lies on the dark side of the markers' (corrected) sides (px);
    # 0 where the photo's edges do not shrink (EdgeShrink not applied)
    shift_px: float = 0.0
    # the encoded levels (0-1) of the marker's black and of the paper beside it
    dark_level: float = 0.0
    light_level: float = 1.0

    def __post_init__(self) -> None:
        if not self.width_px > 0:
            raise ConfigError(f"width_px must be > 0, got {self.width_px}")
        if not np.isfinite(self.shift_px):
            raise ConfigError(f"shift_px must be finite, got {self.shift_px}")
        if not 0.0 <= self.dark_level < self.light_level <= 1.0:
            raise ConfigError(
                f"levels must satisfy 0 <= dark < light <= 1, got {self.dark_level}, "
                f"{self.light_level}"
            )


@dataclass(frozen=True, slots=True, eq=False)
class BoardLayout:
    """A known arrangement of markers on one sheet (a printed mat or board).

    ``corners_mm`` maps marker id to its ``(4, 2)`` corners in the board's own frame (mm).
    """

    name: str
    dictionary: str
    corners_mm: Mapping[int, FloatArray]
    paper_size_mm: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        checked = {int(k): as_points(f"corners_mm[{k}]", v, 4) for k, v in self.corners_mm.items()}
        if not checked:
            raise ConfigError("a board layout needs at least one marker")
        object.__setattr__(self, "corners_mm", checked)


@dataclass(frozen=True, slots=True)
class CameraModel:
    """Pinhole intrinsics (pixels of the loaded image) and optional OpenCV distortion."""

    focal_px: float
    principal_px: tuple[float, float]
    focal_source: str  # "profile", "exif", "exif-35mm", "homography" or "assumed"
    distortion: tuple[float, ...] = ()
    name: str | None = None
    aspect: float = 1.0  # fy / fx
    image_size_px: tuple[int, int] | None = None  # the size it was calibrated at
    # where ``distortion`` comes from: "profile" (a calibration), "sheet_edges" or
    # "marker_edges" (fitted to the photo's own straight sheet or marker edges, see
    # photoruler.lens); None: no distortion
    distortion_source: str | None = None
    # the EXIF orientation of the photos it was calibrated on (1: as stored, 6: turned 90°
    # clockwise for display, ...); None: not known (a calibration file from elsewhere)
    exif_orientation: int | None = None
    # the camera its photos' EXIF named ("Make Model"), where they named one; None: not known
    exif_camera: str | None = None

    def __post_init__(self) -> None:
        if not (np.isfinite(self.focal_px) and self.focal_px > 0):
            raise ConfigError(
                f"focal length must be a positive number of pixels, got {self.focal_px}"
            )

    @property
    def matrix(self) -> FloatArray:
        """The 3x3 camera matrix K."""
        cx, cy = self.principal_px
        fy = self.focal_px * self.aspect
        return np.array([[self.focal_px, 0, cx], [0, fy, cy], [0, 0, 1]], dtype=float)

    def undistort(self, points_px: FloatArray) -> FloatArray:
        """Distorted image pixels -> ideal (pinhole) pixels of the same camera matrix."""
        import cv2

        pts = np.asarray(points_px, dtype=np.float64).reshape(-1, 1, 2)
        if len(pts) == 0 or not self.distortion:
            return pts.reshape(-1, 2).copy()
        k = self.matrix
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10)
        out = cv2.undistortPoints(pts, k, np.array(self.distortion), None, k, criteria=crit)
        return np.asarray(out, dtype=np.float64).reshape(-1, 2)

    def distort(self, points_px: FloatArray) -> FloatArray:
        """Ideal (pinhole) pixels -> distorted image pixels."""
        import cv2

        pts = np.asarray(points_px, dtype=np.float64).reshape(-1, 2)
        if len(pts) == 0 or not self.distortion:
            return pts.copy()
        k = self.matrix
        norm = (pts - k[:2, 2]) / np.array([k[0, 0], k[1, 1]])
        obj = np.concatenate([norm, np.ones((len(norm), 1))], axis=1).reshape(-1, 1, 3)
        out, _ = cv2.projectPoints(obj, np.zeros(3), np.zeros(3), k, np.array(self.distortion))
        return np.asarray(out, dtype=np.float64).reshape(-1, 2)


@dataclass(frozen=True, slots=True)
class LensEstimate:
    """Radial distortion fitted to straight edges in one photo: the sheet's sides, or where
    fewer than two of them show, the markers' own.

    ``k1`` is OpenCV's first radial coefficient for the camera matrix of ``focal_px`` and
    ``principal_px``; the residuals are full-resolution px of the sides' points from their
    best straight lines, as photographed (``rms_straight_px``, largest ``bow_px``) and with
    ``k1`` taken off (``rms_fitted_px``). ``significant``: worth applying (see photoruler.lens).
    """

    k1: float
    k1_sigma: float
    focal_px: float
    principal_px: tuple[float, float]
    sides: int
    points: int
    bow_px: float
    rms_straight_px: float
    rms_fitted_px: float
    significant: bool
    # what was straightened: "sheet_edges" (the sheet's sides) or "marker_edges" (the
    # markers' own sides, where fewer than two of the sheet's show)
    source: str = "sheet_edges"

    def __post_init__(self) -> None:
        if self.source not in ("sheet_edges", "marker_edges"):
            raise ConfigError(f"unknown lens estimate source {self.source!r}")
        if not (np.isfinite(self.k1) and np.isfinite(self.k1_sigma) and self.focal_px > 0):
            raise ConfigError("a lens estimate needs a finite k1 and a positive focal length")
        if self.sides < 1 or self.points < 1:
            raise ConfigError("a lens estimate needs at least one side with points")


@dataclass(frozen=True, slots=True, eq=False)
class CameraPose:
    """Where the camera is relative to the plane.

    ``rotation`` and ``translation`` map plane points (x, y, -z) ... expressed in the plane frame
    with z up to camera coordinates: ``X_cam = R @ [x, y, -z] + t``. ``center_mm`` is the camera
    centre in the plane frame with z = height above the plane (positive).
    """

    rotation: FloatArray  # (3, 3)
    translation: FloatArray  # (3,)
    center_mm: FloatArray  # (3,)
    tilt_deg: float  # angle between the optical axis and the plane's normal

    def __post_init__(self) -> None:
        object.__setattr__(self, "rotation", as_matrix("rotation", self.rotation, (3, 3)))
        object.__setattr__(self, "translation", as_matrix("translation", self.translation, (3,)))
        object.__setattr__(self, "center_mm", as_matrix("center_mm", self.center_mm, (3,)))

    @property
    def height_mm(self) -> float:
        """Camera's distance from the plane, along the plane's normal."""
        return float(self.center_mm[2])


@dataclass(frozen=True, slots=True, eq=False)
class PlaneMarker:
    """A detected marker placed on the fitted plane."""

    id: int
    dictionary: str
    corners_px: FloatArray  # (4, 2)
    corners_mm: FloatArray  # (4, 2), measured through the plane's homography
    size_mm: float | None  # nominal printed side, None when unknown
    reference: bool  # whether its corners defined the plane
    edge_shift_px: float = 0.0  # its sides' edge-shrink correction (MarkerDetection's)

    def __post_init__(self) -> None:
        object.__setattr__(self, "corners_px", as_points("corners_px", self.corners_px, 4))
        object.__setattr__(self, "corners_mm", as_points("corners_mm", self.corners_mm, 4))

    @property
    def sides_mm(self) -> FloatArray:
        """Lengths of the sides TL-TR, TR-BR, BR-BL, BL-TL in mm."""
        c = self.corners_mm
        return np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1)

    @property
    def center_mm(self) -> FloatArray:
        """Intersection of the diagonals, in mm."""
        return np.asarray(self.corners_mm.mean(axis=0))


@dataclass(frozen=True, slots=True, eq=False)
class Plane:
    """The fitted marker plane: maps image pixels to millimetres on it."""

    image_to_plane: FloatArray  # (3, 3): px -> mm
    markers: tuple[PlaneMarker, ...]
    method: str  # "homography" (markers of known size) or "board" (a known layout)
    reprojection_error_px: float  # RMS over all fitted corner points
    points_used: int
    mm_per_px: float  # local scale at the reference marker(s)
    coverage_mm: FloatArray  # (N, 2) convex hull of the points that defined the plane
    corner_sigma_px: float = 0.1  # estimated 1-sigma noise of one corner, pixels
    camera: CameraModel | None = None
    pose: CameraPose | None = None
    board: str | None = None
    scale_xy: tuple[float, float] | None = None  # fitted x/y scale of the print (1.0 = exact)
    covariance: FloatArray | None = None  # (8, 8) covariance of image_to_plane's entries
    warnings: tuple[str, ...] = ()
    edge_shrink: EdgeShrink | None = None  # the markers' edge shrink (None: not measured)

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "image_to_plane", as_matrix("image_to_plane", self.image_to_plane, (3, 3))
        )
        object.__setattr__(self, "coverage_mm", as_points("coverage_mm", self.coverage_mm))

    @property
    def plane_to_image(self) -> FloatArray:
        """Inverse homography: mm -> px."""
        return np.linalg.inv(self.image_to_plane)

    def to_plane(self, points_px: FloatArray) -> FloatArray:
        """Map ``(N, 2)`` image pixels to plane millimetres (lens distortion removed first)."""
        pts = np.asarray(points_px, dtype=np.float64).reshape(-1, 2)
        if self.camera is not None and self.camera.distortion:
            pts = self.camera.undistort(pts)  # type: ignore[assignment]
        return apply_homography(self.image_to_plane, pts)

    def to_image(self, points_mm: FloatArray) -> FloatArray:
        """Map ``(N, 2)`` plane millimetres to image pixels (lens distortion applied)."""
        pts = apply_homography(self.plane_to_image, points_mm)
        if self.camera is not None and self.camera.distortion:
            pts = self.camera.distort(pts)
        return pts

    def mm_per_px_near(self, points_px: FloatArray) -> float:
        """Local scale (mm per pixel, the root of the area ratio) at the points' centroid."""
        c = np.asarray(points_px, dtype=np.float64).reshape(-1, 2).mean(axis=0)
        mm = self.to_plane(np.array([c, c + np.array([1.0, 0.0]), c + np.array([0.0, 1.0])]))
        a, b = mm[1] - mm[0], mm[2] - mm[0]
        return float(np.sqrt(abs(a[0] * b[1] - a[1] * b[0])))


@dataclass(frozen=True, slots=True, eq=False)
class ObjectRegion:
    """One segmented object: its visible outline in image pixels."""

    id: int
    contour_px: FloatArray  # (N, 2), closed, counter-clockwise or clockwise
    touches_border: bool = False
    edge_sharpness_px: float = 1.0  # mean width (1 sigma) of the outline's edge, pixels
    wall_px: float = 0.0  # estimated width of a visible side wall along the outline, pixels
    softest_edge_px: float = 0.0  # the edge width of its softest eighth, pixels (0: unknown)
    # how much of its outline (mm on the plane) lies at the sheet's edge, where the paper
    # meets the table: the object may go on beyond it, unseen (0: none, or no table in view)
    at_sheet_edge_mm: float = 0.0
    # per outline point: whether it lies over the table, beyond the sheet's edge (None: none)
    beyond_sheet: np.ndarray | None = None
    # the share of its outline's profiles on which the refinement found an edge (the rest
    # were filled in from their neighbours; see config.OUTLINE_GAPS_MAX_FOUND)
    edge_found_fraction: float = 1.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.edge_found_fraction <= 1.0:
            raise ConfigError(
                f"edge_found_fraction must lie in [0, 1], got {self.edge_found_fraction}"
            )
        pts = as_points("contour_px", self.contour_px)
        if pts.shape[0] < 3:
            raise ConfigError(f"an object outline needs at least 3 points, got {pts.shape[0]}")
        object.__setattr__(self, "contour_px", pts)
        if self.beyond_sheet is not None:
            beyond = np.asarray(self.beyond_sheet, dtype=bool)
            if beyond.shape != (pts.shape[0],):
                raise ConfigError(
                    f"beyond_sheet must hold one value per outline point ({pts.shape[0]}), "
                    f"got shape {beyond.shape}"
                )
            object.__setattr__(self, "beyond_sheet", beyond)


@dataclass(frozen=True, slots=True)
class Uncertainty:
    """1-sigma and 95 % uncertainties (mm) of an object's main measures."""

    length_mm: float
    width_mm: float
    area_mm2: float
    level: str = "1-sigma"


@dataclass(frozen=True, slots=True, eq=False)
class ObjectMeasurement:
    """One object's measures on the plane (mm), plus its outline in both frames."""

    id: int
    center_px: tuple[float, float]  # min-area rectangle's centre (plane), mapped to the image
    length_mm: float  # longer side of the min-area rectangle on the plane
    width_mm: float  # shorter side; width_mm <= length_mm
    angle_deg: float  # long side's angle to the plane's x axis, in [0, 180)
    area_mm2: float
    perimeter_mm: float
    feret_max_mm: float
    feret_min_mm: float
    equivalent_diameter_mm: float
    touches_border: bool
    contour_px: FloatArray  # (N, 2)
    contour_mm: FloatArray  # (N, 2)
    height_mm: float | None = None  # the height given for the footprint correction, if any
    sigma_mm: Uncertainty | None = None
    # "touches_border", "ambiguous_rectangle", "outside_markers", "likely_thick", "soft_outline",
    # "lens_uncorrected", "sheet_edge", "outline_gaps"
    flags: tuple[str, ...] = ()
    estimated_height_mm: float | None = None  # from visible side walls, when they show
    edge_sharpness_px: float = 1.0  # the outline's edge width (1 sigma), pixels: its precision
    softest_edge_px: float = 0.0  # the edge width of its softest eighth, pixels (0: unknown)
    # (length, width) of a rectangle in another orientation whose area is within
    # config.RIVAL_RECT_AREA_FRACTION of the min-area one's (flag "ambiguous_rectangle")
    rival_rect_mm: tuple[float, float] | None = None
    # (length, width) the footprint correction took off the visible outline's, when a height
    # was given: the uncertainty stage scales its share of the error from it
    height_correction_mm: tuple[float, float] | None = None
    # (along its length, along its width) extent of the outline's part over the table beyond
    # the sheet's edge (flag "sheet_edge"): its measures are good only to a fraction of that
    # (config.SHEET_EDGE_BEYOND_FRACTION; None: no such part)
    beyond_sheet_mm: tuple[float, float] | None = None
    # the share of its outline on which an edge was found (see ObjectRegion)
    edge_found_fraction: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "contour_px", as_points("contour_px", self.contour_px))
        object.__setattr__(self, "contour_mm", as_points("contour_mm", self.contour_mm))
        if self.width_mm > self.length_mm + 1e-9:
            raise ConfigError("width_mm must not exceed length_mm")


@dataclass(frozen=True, slots=True, eq=False)
class Measurement:
    """Everything measured in one photo. ``to_dict()`` gives the documented JSON document."""

    image: str
    image_size_px: tuple[int, int]  # (width, height) as loaded, after EXIF rotation
    plane: Plane
    objects: tuple[ObjectMeasurement, ...]
    warnings: tuple[str, ...] = ()
    units: str = "mm"
    seconds: float | None = None
    # wall seconds of each stage, in order: ("markers", s), ("lens", s), ("plane", s),
    # ("segment", s), ("measure", s), ("judge", s) (thickness, uncertainty, warnings)
    stage_seconds: tuple[tuple[str, float], ...] = ()
    lens: LensEstimate | None = None  # the lens fit (sheet edges, or applied marker sides)

    @property
    def markers(self) -> tuple[PlaneMarker, ...]:
        """All detected markers, placed on the plane."""
        return self.plane.markers

    def to_dict(self) -> dict[str, Any]:
        """The JSON document (schema version 1); values in mm whatever the display units."""
        from .report.json_report import to_dict

        return to_dict(self)

    def annotate(self, image: ImageArray | None = None) -> ImageArray:
        """Return a new BGR image with outlines, rectangles, labels and markers drawn.

        ``image`` defaults to the photo this measurement was made from (re-read from disk);
        a measurement of an array or of bytes needs it given.
        """
        from .report.annotate import annotate

        if image is None:
            made_from = {"<array>": "an array", "<bytes>": "bytes"}.get(self.image)
            if made_from is not None:
                from .errors import ConfigError

                raise ConfigError(
                    f"this measurement was made from {made_from}, not a file: pass the image "
                    "to draw on, m.annotate(image)"
                )
            from .io import load_image

            image = load_image(self.image).pixels
        return annotate(image, self)
