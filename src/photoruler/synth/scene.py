"""Scene description: every choice needed to render a synthetic photo, already made.

Convention:
    * plane points are ``(x, y)`` mm in the reference frame: origin at the FIRST marker's TL
      corner, x along its top edge (TL -> TR), y along its left edge (TL -> BL); heights are mm
      above the plane, positive towards the camera;
    * the 3-D world frame is right-handed: ``(x, y, -height)`` (x right, y down, so world z points
      into the table); a camera maps it by ``X_cam = R @ [x, y, -h] + t`` (OpenCV camera axes:
      x right, y down, z forward), the same as :class:`photoruler.types.CameraPose`;
    * image points are pixels of the output image, integer = pixel centre, origin at the
      top-left pixel's centre, so the principal point of a W x H image is ``((W-1)/2, (H-1)/2)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..errors import ConfigError
from ..types import ExifInfo, FloatArray
from . import geometry as geo

PAPER_SIZES_MM = {"A4": (297.0, 210.0), "Letter": (279.4, 215.9), "A3": (420.0, 297.0)}
TEXTURES = ("stripes", "noise", "print")
TABLE_KINDS = ("wood", "granite", "plain")

Color = tuple[int, int, int]


def _rx(a: float) -> FloatArray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rz(a: float) -> FloatArray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def phone_exif(camera: CameraSpec) -> ExifInfo:
    """The EXIF a phone would write for this camera: FocalLengthIn35mmFilm, whole millimetres.

    The 35 mm equivalent scales the focal length by the 36 x 24 mm frame's diagonal over the
    image's; phones round it to an integer, which leaves up to ~2 % focal error, as in real
    photos.

    Examples:
        >>> from photoruler.synth import random_scene
        >>> phone_exif(random_scene(1, "flat").camera).focal_length_35mm
        33.0
    """
    w, h = camera.image_size_px
    f35 = camera.focal_px * math.hypot(36.0, 24.0) / math.hypot(w, h)
    return ExifInfo(focal_length_35mm=float(round(f35)), make="photoruler", model="synth")


def focal_from_fov(image_size_px: tuple[int, int], diagonal_fov_deg: float) -> float:
    """Focal length in pixels for a diagonal field of view.

    Examples:
        >>> round(focal_from_fov((1600, 1200), 70.0), 1)
        1428.1
    """
    diag = math.hypot(*image_size_px)
    return float(diag / 2 / math.tan(math.radians(diagonal_fov_deg) / 2))


@dataclass(frozen=True, slots=True)
class CameraSpec:
    """A pinhole camera aimed at ``target_mm`` on the plane.

    The camera-to-world rotation is ``Rz(azimuth) @ Rx(tilt) @ Rz(roll)``: at tilt 0 the camera
    looks straight down with its image x along plane +x (for azimuth = roll = 0). The camera
    centre is ``distance_mm`` from the target along the optical axis. Distortion is OpenCV's
    radial model ``(k1, k2)`` in normalised coordinates of the output image.
    """

    image_size_px: tuple[int, int]  # (width, height)
    focal_px: float
    tilt_deg: float
    azimuth_deg: float
    roll_deg: float
    distance_mm: float
    target_mm: tuple[float, float]
    k1: float = 0.0
    k2: float = 0.0

    def __post_init__(self) -> None:
        w, h = self.image_size_px
        if w < 16 or h < 16:
            raise ConfigError(f"image_size_px must be at least 16 x 16, got {self.image_size_px}")
        if not 0.0 <= self.tilt_deg < 85.0:
            raise ConfigError(f"tilt_deg must be in [0, 85), got {self.tilt_deg}")
        if self.focal_px <= 0 or self.distance_mm <= 0:
            raise ConfigError("focal_px and distance_mm must be positive")

    @property
    def matrix(self) -> FloatArray:
        """3x3 camera matrix K in output pixels (principal point at the image centre)."""
        w, h = self.image_size_px
        f = self.focal_px
        return np.array([[f, 0.0, (w - 1) / 2], [0.0, f, (h - 1) / 2], [0.0, 0.0, 1.0]])

    @property
    def distortion(self) -> tuple[float, float, float, float, float]:
        """OpenCV distortion coefficients ``(k1, k2, p1, p2, k3)``."""
        return (self.k1, self.k2, 0.0, 0.0, 0.0)

    @property
    def distorted(self) -> bool:
        """Whether any distortion coefficient is non-zero."""
        return self.k1 != 0.0 or self.k2 != 0.0

    @property
    def rotation(self) -> FloatArray:
        """World-to-camera rotation R."""
        r_wc = _rz(math.radians(self.azimuth_deg)) @ _rx(math.radians(self.tilt_deg))
        r_wc = r_wc @ _rz(math.radians(self.roll_deg))
        return np.ascontiguousarray(r_wc.T)

    @property
    def center_world(self) -> FloatArray:
        """Camera centre in world coordinates (its z is negative: above the table)."""
        forward = self.rotation.T @ np.array([0.0, 0.0, 1.0])
        target = np.array([self.target_mm[0], self.target_mm[1], 0.0])
        return np.asarray(target - self.distance_mm * forward)

    @property
    def center_mm(self) -> FloatArray:
        """Camera centre in the plane frame with z = height above the plane (positive)."""
        c = self.center_world
        return np.array([c[0], c[1], -c[2]])

    @property
    def height_mm(self) -> float:
        """Camera's height above the plane."""
        return float(-self.center_world[2])

    @property
    def translation(self) -> FloatArray:
        """t in ``X_cam = R @ X_world + t``."""
        return np.asarray(-self.rotation @ self.center_world)

    def plane_to_image_at(self, height_mm: float = 0.0, k: FloatArray | None = None) -> FloatArray:
        """Homography from plane mm at ``height_mm`` to undistorted pixels of camera matrix k."""
        kk = self.matrix if k is None else k
        r, t = self.rotation, self.translation
        col3 = r @ np.array([0.0, 0.0, -height_mm]) + t
        return np.asarray(kk @ np.column_stack([r[:, 0], r[:, 1], col3]))

    def to_camera(self, points_mm: FloatArray, height_mm: float | FloatArray = 0.0) -> FloatArray:
        """Plane points ``(N, 2)`` at a height to camera coordinates ``(N, 3)``."""
        pts = np.asarray(points_mm, dtype=np.float64).reshape(-1, 2)
        z = -np.broadcast_to(np.asarray(height_mm, dtype=np.float64), (len(pts),))
        world = np.column_stack([pts, z])
        return np.asarray(world @ self.rotation.T + self.translation)

    def distort_normalized(self, xy: FloatArray) -> FloatArray:
        """Apply the radial distortion to normalised image coordinates ``(N, 2)``."""
        if not self.distorted:
            return np.asarray(xy)
        r2 = np.sum(xy * xy, axis=1, keepdims=True)
        return np.asarray(xy * (1.0 + self.k1 * r2 + self.k2 * r2 * r2))

    def undistort_normalized(self, xy: FloatArray, iterations: int = 8) -> FloatArray:
        """Invert :meth:`distort_normalized` (Newton's method on the radius)."""
        if not self.distorted:
            return np.asarray(xy)
        xy = np.asarray(xy, dtype=np.float64)
        rd = np.hypot(xy[:, 0], xy[:, 1])
        r = rd.copy()
        for _ in range(iterations):
            r2 = r * r
            f = r * (1.0 + self.k1 * r2 + self.k2 * r2 * r2) - rd
            r = r - f / (1.0 + 3.0 * self.k1 * r2 + 5.0 * self.k2 * r2 * r2)
        scale = np.where(rd > 1e-15, r / np.maximum(rd, 1e-15), 1.0)
        return np.asarray(xy * scale[:, None])

    def project(self, points_mm: FloatArray, height_mm: float | FloatArray = 0.0) -> FloatArray:
        """Project plane points at a height into output pixels, distortion applied."""
        cam = self.to_camera(points_mm, height_mm)
        xy = cam[:, :2] / cam[:, 2:3]
        xy = self.distort_normalized(xy)  # type: ignore[assignment]
        k = self.matrix
        return np.column_stack([k[0, 0] * xy[:, 0] + k[0, 2], k[1, 1] * xy[:, 1] + k[1, 2]])

    def ground_point(self, pixels: FloatArray) -> FloatArray:
        """Where the rays through undistorted output pixels hit the plane (``(N, 2)`` mm).

        Rays that miss the plane (at or above the horizon) give NaN.
        """
        k_inv = np.linalg.inv(self.matrix)
        pix = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        rays_cam = np.column_stack([pix, np.ones(len(pix))]) @ k_inv.T
        rays = rays_cam @ self.rotation  # to world: R^T @ ray
        c = self.center_world
        with np.errstate(divide="ignore", invalid="ignore"):
            s = -c[2] / rays[:, 2]
        out = c[None, :2] + s[:, None] * rays[:, :2]
        out[~(s > 0)] = np.nan
        return np.asarray(out)


@dataclass(frozen=True, slots=True)
class SheetSpec:
    """The sheet of paper the marker is printed on and the objects lie on."""

    paper: str = "A4"  # "A4", "Letter", "A3" or "custom"
    size_mm: tuple[float, float] = (297.0, 210.0)  # along its own x, y
    center_mm: tuple[float, float] = (0.0, 0.0)
    rotation_deg: float = 0.0
    color_bgr: Color = (238, 240, 241)
    fills_frame: bool = False  # paper everywhere: no table visible

    def corners_mm(self) -> FloatArray:
        """The sheet's four corners in the plane frame (positive ring)."""
        w, h = self.size_mm
        local = np.array([[-w / 2, -h / 2], [w / 2, -h / 2], [w / 2, h / 2], [-w / 2, h / 2]])
        return geo.to_plane(local, self.center_mm, self.rotation_deg)


@dataclass(frozen=True, slots=True)
class TableSpec:
    """The table surface around the sheet: a procedural texture fixed to the plane."""

    kind: str = "wood"  # "wood", "granite" or "plain"
    color_bgr: Color = (60, 95, 140)
    scale_mm: float = 6.0  # wood: ring spacing; granite: grain size
    contrast: float = 0.25
    seed: int = 0

    def __post_init__(self) -> None:
        if self.kind not in TABLE_KINDS:
            raise ConfigError(f"unknown table kind {self.kind!r}; use {', '.join(TABLE_KINDS)}")


@dataclass(frozen=True, slots=True)
class SceneMarker:
    """A printed ArUco marker: ``size_mm`` is the side of its outer black square."""

    dictionary: str = "DICT_5X5_50"
    id: int = 0
    size_mm: float = 50.0
    tl_mm: tuple[float, float] = (0.0, 0.0)
    rotation_deg: float = 0.0  # its top edge's angle to plane +x
    ink_bgr: Color = (28, 28, 30)

    def __post_init__(self) -> None:
        if not hasattr(cv2.aruco, self.dictionary):
            raise ConfigError(f"unknown ArUco dictionary {self.dictionary!r}")
        if self.size_mm <= 0:
            raise ConfigError(f"marker size_mm must be positive, got {self.size_mm}")

    def aruco_dictionary(self) -> cv2.aruco.Dictionary:
        """The OpenCV dictionary object."""
        return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))

    def bits(self) -> np.ndarray:
        """``(n+2, n+2)`` bool grid, True = black, including the black border (row = y)."""
        d = self.aruco_dictionary()
        n = int(d.markerSize) + 2
        img = cv2.aruco.generateImageMarker(d, self.id, n, borderBits=1)
        return np.asarray(img < 128)

    @property
    def modules(self) -> int:
        """Modules across the black square (data bits + 2 border)."""
        return int(self.aruco_dictionary().markerSize) + 2

    def local_to_plane(self, uv_mm: FloatArray) -> FloatArray:
        """Marker-frame mm (x right, y down as printed, TL at 0) to the plane frame."""
        return geo.to_plane(np.asarray(uv_mm, dtype=float), self.tl_mm, self.rotation_deg)

    def corners_mm(self) -> FloatArray:
        """TL, TR, BR, BL in the plane frame."""
        s = self.size_mm
        return self.local_to_plane(np.array([[0.0, 0.0], [s, 0.0], [s, s], [0.0, s]]))

    def quiet_zone_mm(self, modules: float = 1.0) -> FloatArray:
        """The marker square grown by ``modules`` module widths on every side."""
        s = self.size_mm
        m = modules * s / self.modules
        return self.local_to_plane(np.array([[-m, -m], [s + m, -m], [s + m, s + m], [-m, s + m]]))


@dataclass(frozen=True, slots=True, eq=False)
class SceneObject:
    """An extruded solid standing on the plane (``height_mm = 0``: paper-thin).

    Objects under 0.5 mm are drawn as their footprint alone (no walls, top at z = 0), so their
    visible outline is exactly the footprint; thicker ones get side walls and a top face at
    ``height_mm`` and must be convex.

    ``size_mm``: rect ``(length, width)``; rounded_rect ``(length, width, radius)``; circle
    ``(diameter,)``; pen ``(length, width)`` (rounded back, conical tip); polygon: ignored, the
    outline is ``vertices_mm`` in the object's own frame. ``center_mm`` and ``rotation_deg`` place
    the object's frame on the plane.
    """

    kind: str
    size_mm: tuple[float, ...] = ()
    center_mm: tuple[float, float] = (0.0, 0.0)
    rotation_deg: float = 0.0
    height_mm: float = 0.0
    color_bgr: Color = (40, 40, 40)
    wall_color_bgr: Color | None = None
    texture: str | None = None
    texture_seed: int = 0
    vertices_mm: FloatArray | None = None
    name: str = ""

    def __post_init__(self) -> None:
        if self.kind not in geo.KINDS:
            raise ConfigError(f"unknown object kind {self.kind!r}; use {', '.join(geo.KINDS)}")
        need = {"rect": 2, "rounded_rect": 3, "circle": 1, "pen": 2, "polygon": 0}[self.kind]
        if len(self.size_mm) < need or any(v <= 0 for v in self.size_mm[:need]):
            raise ConfigError(
                f"{self.kind} needs {need} positive size_mm values, got {self.size_mm}"
            )
        if self.kind == "rounded_rect" and self.size_mm[2] > min(self.size_mm[:2]) / 2 + 1e-9:
            raise ConfigError("rounded_rect radius must not exceed half its width")
        if self.kind in ("rect", "rounded_rect", "pen") and self.size_mm[1] > self.size_mm[0]:
            raise ConfigError(f"{self.kind} size_mm must be (length, width) with length >= width")
        if self.kind == "polygon":
            if self.vertices_mm is None:
                raise ConfigError("a polygon object needs vertices_mm")
            v = np.array(self.vertices_mm, dtype=np.float64).reshape(-1, 2)
            if len(v) < 3:
                raise ConfigError("a polygon needs at least 3 vertices")
            v.setflags(write=False)
            object.__setattr__(self, "vertices_mm", v)
        if self.texture is not None and self.texture not in TEXTURES:
            raise ConfigError(f"unknown texture {self.texture!r}; use {', '.join(TEXTURES)}")
        if self.height_mm < 0:
            raise ConfigError(f"height_mm must be >= 0, got {self.height_mm}")

    @property
    def thin(self) -> bool:
        """Rendered as its footprint alone (no walls)."""
        return self.height_mm < 0.5

    @property
    def convex(self) -> bool:
        """Whether the footprint is convex (polygons are checked)."""
        if self.kind in geo.CONVEX_KINDS:
            return True
        local = self.local_outline(1.0)
        return bool(
            abs(abs(geo.signed_area(geo.convex_hull(local))) - geo.signed_area(local))
            < 1e-9 * max(1.0, geo.signed_area(local))
        )

    def local_outline(self, step_mm: float) -> FloatArray:
        """Footprint in the object's frame, curves sampled with chords <= ``step_mm``."""
        return geo.footprint_local(self.kind, self.size_mm, step_mm, self.vertices_mm)

    def outline_mm(self, step_mm: float) -> FloatArray:
        """Footprint in the plane frame (positive ring)."""
        return geo.to_plane(self.local_outline(step_mm), self.center_mm, self.rotation_deg)

    def wall_color(self) -> Color:
        """The side walls' base colour (given, or the top colour darkened)."""
        if self.wall_color_bgr is not None:
            return self.wall_color_bgr
        b, g, r = self.color_bgr
        return (int(b * 0.62), int(g * 0.62), int(r * 0.62))


@dataclass(frozen=True, slots=True)
class Lighting:
    """Uneven light and soft shadows.

    ``field_min`` is the darkest value of the smooth multiplicative light field (1 = even);
    ``vignetting`` darkens the corners by that fraction. A shadow is the footprint moved by
    ``shadow_offset_mm + shadow_per_height * height`` towards ``shadow_azimuth_deg`` (plane frame),
    blurred with a sigma of ``penumbra_mm`` and darkening by ``shadow_darkness``.
    """

    field_min: float = 0.9
    field_seed: int = 0
    vignetting: float = 0.1
    shadow_azimuth_deg: float = 45.0
    shadow_offset_mm: float = 2.0
    shadow_per_height: float = 0.6
    penumbra_mm: float = 5.0
    shadow_darkness: float = 0.15

    def __post_init__(self) -> None:
        if not 0.0 < self.field_min <= 1.0:
            raise ConfigError(f"field_min must be in (0, 1], got {self.field_min}")
        if not 0.0 <= self.shadow_darkness < 1.0:
            raise ConfigError(f"shadow_darkness must be in [0, 1), got {self.shadow_darkness}")


@dataclass(frozen=True, slots=True)
class Speck:
    """A tiny dust speck on the paper (not an object; never in the truth's objects)."""

    center_mm: tuple[float, float]
    diameter_mm: float
    darkness: float = 0.5


@dataclass(frozen=True, slots=True, eq=False)
class Ink:
    """A flat mark on the paper that is not an object: printed text or ruler ink, or a finger.

    ``ring_mm`` is a simple polygon in the plane frame. ``printed`` ink is part of the print, so
    it is scaled by the scene's ``print_scale`` like the markers; a finger resting on the sheet
    (``printed=False``) is not. Ink is drawn over the markers and never appears in the truth.
    """

    ring_mm: FloatArray
    color_bgr: Color = (30, 30, 32)
    printed: bool = True

    def __post_init__(self) -> None:
        ring = np.array(self.ring_mm, dtype=np.float64).reshape(-1, 2)
        if len(ring) < 3:
            raise ConfigError("an ink ring needs at least 3 vertices")
        ring.setflags(write=False)
        object.__setattr__(self, "ring_mm", ring)


@dataclass(frozen=True, slots=True, eq=False)
class Scene:
    """Everything :func:`photoruler.synth.render` needs; the first marker is the reference."""

    camera: CameraSpec
    markers: tuple[SceneMarker, ...]
    objects: tuple[SceneObject, ...] = ()
    sheet: SheetSpec = field(default_factory=SheetSpec)
    table: TableSpec = field(default_factory=TableSpec)
    lighting: Lighting = field(default_factory=Lighting)
    specks: tuple[Speck, ...] = ()
    noise_sigma: float = 2.0  # grey levels, per channel
    blur_sigma_px: float = 0.7  # optical blur, output pixels
    jpeg_quality: int | None = None
    supersample: int = 3
    # None: the drawn levels are integrated and blurred as they are; "srgb": they are a
    # camera's sRGB-encoded output, so pixel integration and optical blur act on the light
    # they encode and the sensor's tone curve is applied after (an edge's 50 % level then
    # lies on its dark side of the true edge, as in real photos); flat areas keep their levels
    tone_curve: str | None = None
    seed: int = 0  # seeds the sensor noise
    category: str = "custom"
    inks: tuple[Ink, ...] = ()
    print_scale: tuple[float, float] = (1.0, 1.0)  # the print's (sx, sy), about the origin

    def print_matrix(self) -> FloatArray:
        """3x3 affine taking printed (nominal) plane mm to where the print really put them."""
        sx, sy = self.print_scale
        return np.diag([float(sx), float(sy), 1.0])

    def __post_init__(self) -> None:
        if not self.markers:
            raise ConfigError("a scene needs at least one marker (the first is the reference)")
        ref = self.markers[0]
        if abs(ref.tl_mm[0]) > 1e-9 or abs(ref.tl_mm[1]) > 1e-9 or abs(ref.rotation_deg) > 1e-9:
            raise ConfigError("the first marker defines the frame: tl_mm=(0, 0), rotation_deg=0")
        if not 1 <= self.supersample <= 8:
            raise ConfigError(f"supersample must be in 1..8, got {self.supersample}")
        if self.tone_curve not in (None, "srgb"):
            raise ConfigError(f"tone_curve must be None or 'srgb', got {self.tone_curve!r}")
        if self.jpeg_quality is not None and not 1 <= self.jpeg_quality <= 100:
            raise ConfigError(f"jpeg_quality must be in 1..100, got {self.jpeg_quality}")
        object.__setattr__(self, "markers", tuple(self.markers))
        object.__setattr__(self, "objects", tuple(self.objects))
        object.__setattr__(self, "specks", tuple(self.specks))
        object.__setattr__(self, "inks", tuple(self.inks))
        if not all(0.5 < float(v) < 2.0 for v in self.print_scale):
            raise ConfigError(f"print_scale must be in (0.5, 2), got {self.print_scale}")
