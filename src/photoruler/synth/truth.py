"""Ground truth of a rendered scene, and saving it next to the image.

Convention:
    ``*_mm`` values are in the reference frame (the first marker's TL corner is the origin, x
    along its top edge, y along its left edge); ``*_px`` values are pixels of the output image
    (integer = pixel centre, origin at the top-left pixel's centre), distortion applied.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ..errors import ConfigError
from ..types import FloatArray, ImageArray


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, tuple | list):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if hasattr(value, "to_dict"):
        return value.to_dict()
    return value


class _ToDict:
    __slots__ = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict (arrays become nested lists)."""
        return {f.name: _jsonable(getattr(self, f.name)) for f in fields(self)}  # type: ignore[arg-type]


@dataclass(frozen=True, slots=True)
class VisibleTruth(_ToDict):
    """The silhouette as seen from the camera, projected centrally onto the plane (z = 0).

    It is the union of footprint, side walls and top face; for thin objects it equals the
    footprint.
    """

    length_mm: float
    width_mm: float
    angle_deg: float
    area_mm2: float
    center_mm: tuple[float, float]
    outline_mm: FloatArray  # (N, 2) convex for thick objects


@dataclass(frozen=True, slots=True, eq=False)
class ObjectTruth(_ToDict):
    """Exact measures of one object's footprint (its outline on the plane at z = 0)."""

    id: int
    kind: str
    name: str
    height_mm: float
    footprint_mm: FloatArray  # (N, 2), positive ring, curves sampled to 1e-4 mm sagitta
    length_mm: float  # min-area rectangle, length >= width
    width_mm: float
    angle_deg: float  # long side vs +x, [0, 180)
    area_mm2: float
    perimeter_mm: float
    feret_max_mm: float
    feret_min_mm: float
    equivalent_diameter_mm: float  # of the circle with the same area
    center_mm: tuple[float, float]  # min-area rectangle's centre
    center_px: tuple[float, float]  # its projection (distortion applied)
    px_per_mm: float  # image scale at the centre: mean of the x and y axes' px per mm
    visible: VisibleTruth
    touches_border: bool
    contour_px: FloatArray  # (N, 2) the silhouette's outline in the image (distortion applied)
    color_bgr: tuple[int, int, int]
    texture: str | None


@dataclass(frozen=True, slots=True, eq=False)
class MarkerTruth(_ToDict):
    """One marker: its printed corners on the plane and their true image positions."""

    id: int
    dictionary: str
    size_mm: float
    corners_mm: FloatArray  # (4, 2) TL, TR, BR, BL as printed
    corners_px: FloatArray  # (4, 2) true projection, distortion applied
    reference: bool


@dataclass(frozen=True, slots=True, eq=False)
class CameraTruth(_ToDict):
    """The camera: ``X_cam = R @ [x, y, -z] + t`` for plane point (x, y) at height z."""

    K: FloatArray  # (3, 3) output-pixel convention
    distortion: tuple[float, float, float, float, float]  # OpenCV (k1, k2, p1, p2, k3)
    R: FloatArray  # (3, 3)
    t: FloatArray  # (3,)
    center_mm: FloatArray  # (3,) plane frame, z = height above the plane
    tilt_deg: float
    azimuth_deg: float
    roll_deg: float
    distance_mm: float  # camera centre to the aimed point, along the optical axis
    height_mm: float
    focal_px: float
    plane_to_image: FloatArray | None  # (3, 3) mm -> px; None when distorted
    plane_to_image_undistorted: FloatArray  # (3, 3) mm -> undistorted px


@dataclass(frozen=True, slots=True, eq=False)
class Truth(_ToDict):
    """Everything true about a rendered scene."""

    seed: int
    category: str
    image_size_px: tuple[int, int]  # (width, height)
    camera: CameraTruth
    markers: tuple[MarkerTruth, ...]
    objects: tuple[ObjectTruth, ...]
    sheet_corners_mm: FloatArray | None  # (4, 2), None when the paper fills the frame
    mm_per_px: float  # at the reference marker's centre (geometric mean of both axes)
    marker_side_px: float  # reference marker's mean side in the image
    specks: int
    jpeg_quality: int | None
    supersample: int
    noise_sigma: float
    blur_sigma_px: float
    tone_curve: str | None = None  # see Scene.tone_curve

    @property
    def reference(self) -> MarkerTruth:
        """The reference marker (the first one)."""
        return self.markers[0]

    def across_sheet_edge(self, obj: ObjectTruth) -> bool:
        """Whether part of ``obj``'s visible outline lies beyond the sheet, on the table
        (never where the paper fills the frame)."""
        if self.sheet_corners_mm is None:
            return False
        sheet = np.asarray(self.sheet_corners_mm, np.float32).reshape(-1, 1, 2)
        return any(
            cv2.pointPolygonTest(sheet, (float(x), float(y)), False) < 0
            for x, y in np.asarray(obj.visible.outline_mm, float)
        )


def save_scene(path_stem: str | Path, image: ImageArray, truth: Truth) -> tuple[Path, Path]:
    """Write ``<stem>.png`` (``.jpg`` when the scene was JPEG-encoded) and ``<stem>.json``.

    ``image`` already went through the scene's JPEG quality inside :func:`render`; the ``.jpg``
    stores it again at quality 100 (its pixels may differ from ``image`` by a level or two).
    The JSON is ``truth.to_dict()`` plus ``"image"``, the image's file name.

    Returns:
        ``(image_path, json_path)``.
    """
    stem = Path(path_stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    if truth.jpeg_quality is not None:
        img_path = stem.with_name(stem.name + ".jpg")
        ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 100])
    else:
        img_path = stem.with_name(stem.name + ".png")
        ok, buf = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 3])
    if not ok:
        raise ConfigError(f"cannot encode the image for {img_path}")
    img_path.write_bytes(buf.tobytes())
    json_path = stem.with_name(stem.name + ".json")
    doc = truth.to_dict()
    doc["image"] = img_path.name
    json_path.write_text(json.dumps(doc, indent=1) + "\n")
    return img_path, json_path
