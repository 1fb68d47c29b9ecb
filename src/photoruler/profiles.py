"""Camera profiles: named calibrations saved as JSON in the user's config directory.

A profile holds the camera matrix and distortion at the image size it was calibrated at, how
its photos were held (their EXIF orientation) and the camera their EXIF named. Each photo
measured with it gets it fitted (:func:`fit_to_image`): turned for a photo held otherwise,
scaled for a resized one, refused for any other. A calibration file may also be one written by OpenCV's
``cv::FileStorage`` (YAML or XML: ``camera_matrix`` and ``distortion_coefficients``, as
OpenCV's calibration samples write them) or a ROS ``camera_info`` YAML; its distortion is
OpenCV's, with 4, 5, 8, 12 or 14 coefficients.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from .errors import CalibrationError, ConfigError
from .files import write_atomic
from .types import EXIF_QUARTER_TURNS, CameraModel, ExifInfo

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
# the lengths of OpenCV's distortion vectors: (k1, k2, p1, p2[, k3[, k4, k5, k6[, s1..s4[, tx, ty]]]])
_DISTORTION_LENGTHS = (0, 4, 5, 8, 12, 14)
# where an OpenCV calibration file keeps each part (its samples' names, then common others)
_MATRIX_KEYS = ("camera_matrix", "cameraMatrix", "Camera_Matrix", "K", "intrinsic_matrix")
_DISTORTION_KEYS = (
    "distortion_coefficients",
    "dist_coeffs",
    "distCoeffs",
    "Distortion_Coefficients",
    "D",
)
_OPENCV_SUFFIXES = (".yml", ".yaml", ".xml")


def _orientation(value: Any, source: str) -> int | None:
    if value is None:
        return None
    if not isinstance(value, int) or not 1 <= value <= 8:
        raise CalibrationError(f"{source}: exif_orientation must be 1-8 or null, got {value!r}")
    return value


def _distortion(values: Any, source: str) -> tuple[float, ...]:
    """OpenCV's distortion vector, checked: a length OpenCV knows, finite numbers."""
    d = tuple(float(v) for v in values)
    if len(d) not in _DISTORTION_LENGTHS or not all(np.isfinite(d)):
        raise CalibrationError(
            f"{source}: the distortion must be 4, 5, 8, 12 or 14 finite OpenCV coefficients "
            f"(k1, k2, p1, p2, k3, ...), got {len(d)}"
        )
    return d


def profile_dir() -> Path:
    """Where named profiles live (``PHOTORULER_CONFIG_DIR`` overrides the platform default)."""
    env = os.environ.get("PHOTORULER_CONFIG_DIR")
    if env:
        return Path(env) / "cameras"
    from platformdirs import user_config_dir

    return Path(user_config_dir("photoruler")) / "cameras"


def camera_to_dict(cam: CameraModel, *, rms_px: float | None = None) -> dict[str, Any]:
    """JSON form of a camera profile."""
    return {
        "kind": "photoruler-camera",
        "version": 1,
        "name": cam.name,
        "image_size_px": list(cam.image_size_px) if cam.image_size_px else None,
        "focal_px": cam.focal_px,
        "aspect": cam.aspect,
        "principal_px": list(cam.principal_px),
        "distortion": list(cam.distortion),
        "exif_orientation": cam.exif_orientation,
        "exif_camera": cam.exif_camera,
        "rms_px": rms_px,
    }


def write_opencv_file(
    cam: CameraModel,
    path: str | os.PathLike[str],
    *,
    rms_px: float | None = None,
    force: bool = False,
) -> None:
    """Write a camera as OpenCV's calibration samples do (``cv::FileStorage``, YAML or XML by
    the suffix): ``image_width``, ``image_height``, ``camera_matrix``,
    ``distortion_coefficients`` and ``avg_reprojection_error``; OpenCV (``cv::FileStorage``) and
    :func:`load_camera` read it back. Written whole or not at all, over an existing file
    only with ``force`` (see :func:`photoruler.files.write_atomic`)."""
    import cv2

    suffix = Path(path).suffix.lower()
    if suffix not in (".yml", ".yaml", ".xml"):
        raise ConfigError(f"an OpenCV calibration file is .yml, .yaml or .xml, not {str(path)!r}")
    # composed in memory (the format from the suffix), then written as every output is
    fs = cv2.FileStorage(f"camera{suffix}", cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY)
    try:
        if cam.image_size_px is not None:
            fs.write("image_width", int(cam.image_size_px[0]))
            fs.write("image_height", int(cam.image_size_px[1]))
        fs.write("camera_matrix", cam.matrix)
        fs.write("distortion_coefficients", np.asarray(cam.distortion, float).reshape(1, -1))
        if rms_px is not None:
            fs.write("avg_reprojection_error", float(rms_px))
        if cam.name:
            fs.write("camera_name", cam.name)
        # photoruler's own (other readers skip them): how its photos were held, what camera
        if cam.exif_orientation is not None:
            fs.write("exif_orientation", int(cam.exif_orientation))
        if cam.exif_camera:
            fs.write("exif_camera", cam.exif_camera)
        text = fs.releaseAndGetString()
    finally:
        fs.release()
    write_atomic(path, text.encode("utf-8"), force=force)


def camera_from_dict(d: dict[str, Any], *, source: str = "profile") -> CameraModel:
    """Read a profile written by :func:`camera_to_dict` (or an OpenCV-style K/dist JSON)."""
    try:
        if (
            "camera_matrix" in d
        ):  # {"camera_matrix": [[fx,0,cx],[0,fy,cy],[0,0,1]], "dist_coeffs": [...]}
            k = d["camera_matrix"]
            size = d.get("image_size_px") or d.get("image_size")
            return CameraModel(
                focal_px=float(k[0][0]),
                principal_px=(float(k[0][2]), float(k[1][2])),
                focal_source="profile",
                distortion_source="profile",
                distortion=_distortion(d.get("dist_coeffs", []), source),
                name=d.get("name"),
                aspect=float(k[1][1]) / float(k[0][0]),
                image_size_px=(int(size[0]), int(size[1])) if size else None,
                exif_orientation=_orientation(d.get("exif_orientation"), source),
                exif_camera=str(d["exif_camera"]) if d.get("exif_camera") else None,
            )
        size = d.get("image_size_px")
        return CameraModel(
            focal_px=float(d["focal_px"]),
            principal_px=(float(d["principal_px"][0]), float(d["principal_px"][1])),
            focal_source="profile",
            distortion_source="profile",
            distortion=_distortion(d.get("distortion", []), source),
            name=d.get("name"),
            aspect=float(d.get("aspect", 1.0)),
            image_size_px=(int(size[0]), int(size[1])) if size else None,
            exif_orientation=_orientation(d.get("exif_orientation"), source),
            exif_camera=str(d["exif_camera"]) if d.get("exif_camera") else None,
        )
    except (KeyError, TypeError, ValueError, IndexError) as e:
        raise CalibrationError(
            f"{source} is not a camera profile ({type(e).__name__}: {e})"
        ) from None


def save_profile(
    cam: CameraModel, name: str, *, rms_px: float | None = None, force: bool = False
) -> Path:
    """Save under a name; refuses to replace an existing profile unless ``force``."""
    if not _NAME.match(name):
        raise ConfigError(f"profile name {name!r}: use letters, digits, '.', '_' or '-'")
    path = profile_dir() / f"{name}.json"
    if path.exists() and not force:
        raise ConfigError(f"camera profile {name!r} exists ({path}); pass --force to replace it")
    data = json.dumps(camera_to_dict(replace(cam, name=name), rms_px=rms_px), indent=2)
    return write_atomic(path, data.encode("utf-8"), force=True)


def load_camera(
    *, name: str | None = None, path: str | os.PathLike[str] | None = None
) -> CameraModel:
    """A camera from a named profile or a calibration file (photoruler's JSON, or one OpenCV
    or ROS wrote: see :func:`camera_from_opencv_file`)."""
    if path is not None:
        p = Path(path)
        label = str(path)
    elif name is not None:
        p = profile_dir() / f"{name}.json"
        label = f"camera profile {name!r}"
        if not p.exists():
            have = (
                sorted(q.stem for q in profile_dir().glob("*.json"))
                if profile_dir().exists()
                else []
            )
            hint = (
                f" (saved: {', '.join(have)})"
                if have
                else " (none saved yet: run photoruler calibrate)"
            )
            raise ConfigError(f"no camera profile {name!r}{hint}")
    else:
        raise ConfigError("give a profile name or a calibration file")
    try:
        text = p.read_text(errors="replace")
    except FileNotFoundError:
        raise ConfigError(f"cannot read {label}: file not found") from None
    except OSError as e:
        raise CalibrationError(f"cannot read {label}: {e}") from None
    if p.suffix.lower() in _OPENCV_SUFFIXES or text.lstrip().startswith(("%YAML", "<?xml")):
        cam = camera_from_opencv_file(p, source=label)
    else:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise CalibrationError(f"cannot read {label}: {e}") from None
        if isinstance(data, dict) and any(isinstance(data.get(k), dict) for k in _MATRIX_KEYS):
            cam = camera_from_opencv_file(p, source=label)  # cv::FileStorage's JSON
        else:
            cam = camera_from_dict(data, source=label)
    return cam if cam.name else replace(cam, name=name or p.stem)


def camera_from_opencv_file(
    path: str | os.PathLike[str], *, source: str | None = None
) -> CameraModel:
    """A camera from a calibration file OpenCV reads (``cv::FileStorage``: YAML, XML, JSON):
    the camera matrix and the distortion under the names OpenCV's calibration samples write
    (``camera_matrix``, ``distortion_coefficients``; also ``cameraMatrix``/``distCoeffs``,
    ``K``/``D``), or a ROS ``camera_info`` YAML (the same names, each a map with ``data``);
    the image size from ``image_width`` and ``image_height`` (or ``image_size``), where given.

    Raises:
        CalibrationError: not a file OpenCV can parse, or no camera matrix in it.
    """
    import cv2

    label = source or str(path)
    try:  # a parse error surfaces as cv2.error or as a SystemError wrapping it
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
        opened = fs.isOpened()
    except (cv2.error, SystemError) as e:
        first = str(e.__cause__ or e).strip().splitlines()[-1]
        # OpenCV's own prefix (version, source file, error code) says nothing to a user
        first = re.sub(r"^OpenCV\([^)]*\) \S+: error: \([^)]*\) ", "", first)[:160]
        raise CalibrationError(
            f"cannot read {label}: not a calibration OpenCV can parse ({first})"
        ) from None
    if not opened:
        raise CalibrationError(f"cannot read {label}: not a calibration OpenCV can parse")
    try:
        k = _first_matrix(fs, _MATRIX_KEYS)
        if k is None or k.size != 9:
            raise CalibrationError(
                f"{label} holds no 3x3 camera matrix (looked for {', '.join(_MATRIX_KEYS)})"
            )
        k = k.reshape(3, 3)
        if abs(k[0, 1]) > 1e-6 * abs(k[0, 0]) or k[1, 0] or k[2, 0] or k[2, 1] or k[2, 2] != 1:
            raise CalibrationError(
                f"{label}: the camera matrix is not [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]"
            )
        dist = _first_matrix(fs, _DISTORTION_KEYS)
        size = _image_size(fs)
        name, held, seen = (
            fs.getNode(key) for key in ("camera_name", "exif_orientation", "exif_camera")
        )
        return camera_from_dict(
            {
                "camera_matrix": k.tolist(),
                "dist_coeffs": [] if dist is None else dist.ravel().tolist(),
                "image_size_px": size,
                "name": name.string() if name.isString() and name.string() else None,
                "exif_orientation": int(held.real()) if held.isInt() else None,
                "exif_camera": seen.string() if seen.isString() else None,
            },
            source=label,
        )
    finally:
        fs.release()


def _first_matrix(fs: Any, keys: tuple[str, ...]) -> np.ndarray | None:
    """The first of ``keys`` the file holds, as a float array: an OpenCV matrix, a sequence
    of numbers, or a map with its numbers under ``data`` (ROS)."""
    for key in keys:
        node = fs.getNode(key)
        if node.empty():
            continue
        values = _numbers(node)
        if values is not None:
            return values
    return None


def _numbers(node: Any) -> np.ndarray | None:
    if node.isSeq():
        return np.array([node.at(i).real() for i in range(node.size())], dtype=float)
    if node.isMap():
        if not node.getNode("dt").empty():  # an OpenCV matrix (rows, cols, dt, data)
            m = node.mat()
            return None if m is None else np.asarray(m, dtype=float)
        data = node.getNode("data")
        return None if data.empty() else _numbers(data)
    return None


def _image_size(fs: Any) -> list[int] | None:
    w, h = fs.getNode("image_width"), fs.getNode("image_height")
    if w.isReal() or w.isInt():
        if h.isReal() or h.isInt():
            return [int(w.real()), int(h.real())]
    for key in ("image_size", "imageSize"):
        node = fs.getNode(key)
        if not node.empty():
            v = _numbers(node)
            if v is not None and v.size == 2:
                return [int(v[0]), int(v[1])]
    return None


def exif_camera(exif: ExifInfo) -> str | None:
    """ "Make Model" as a photo's EXIF names its camera (the make once, where the model
    repeats it, as many phones write it); None where it names none."""
    make, model = (exif.make or "").strip(), (exif.model or "").strip()
    if make and model.lower().startswith(make.lower()):
        make = ""
    name = " ".join(v for v in (make, model) if v)
    return name or None


def other_camera_warning(cam: CameraModel, exif: ExifInfo) -> str | None:
    """A warning where the photo's EXIF names another camera than the profile's photos did
    (a profile fits one camera and lens: another's focal length and distortion differ)."""
    seen = exif_camera(exif)
    if cam.exif_camera is None or seen is None or seen.lower() == cam.exif_camera.lower():
        return None
    profile = f"camera profile {cam.name!r}" if cam.name else "the camera profile"
    return (
        f"{profile} was calibrated on photos from: {cam.exif_camera}; this photo's EXIF "
        f"says: {seen}; its focal length and distortion may not fit (pass that camera's "
        "profile, or calibrate it)"
    )


def turned(cam: CameraModel, quarter_turns: int) -> CameraModel:
    """The camera of its photos turned clockwise by ``quarter_turns`` x 90°, as a viewer turns
    a photo stored with EXIF orientation 6 (one turn), 3 (two) or 8 (three).

    A turn takes a pixel (x, y) of a W x H photo to (H - 1 - y, x) (pixel centres): fx and fy
    swap, the principal point moves with the pixels, and in the distortion the radial terms
    stay while the tangential ones turn with the axes, (p1, p2) -> (p2, -p1), as do the thin
    prism's, (s1, s2, s3, s4) -> (-s3, -s4, s1, s2). A tilted sensor's terms (OpenCV's
    tauX, tauY) are refused.
    """
    q = quarter_turns % 4
    if q == 0:
        return cam
    if cam.image_size_px is None:
        raise CalibrationError("a camera profile without its image size cannot be turned")
    d = list(cam.distortion)
    if len(d) == 14 and (d[12] or d[13]):
        raise CalibrationError(
            "a calibration with a tilted sensor (OpenCV's tauX, tauY) cannot be turned: "
            "calibrate with photos held as this one"
        )
    w, h = cam.image_size_px
    fx, fy = cam.focal_px, cam.focal_px * cam.aspect
    cx, cy = cam.principal_px
    for _ in range(q):
        if len(d) >= 4:
            d[2], d[3] = d[3], -d[2]
        if len(d) >= 12:
            d[8], d[9], d[10], d[11] = -d[10], -d[11], d[8], d[9]
        fx, fy = fy, fx
        cx, cy = h - 1 - cy, cx
        w, h = h, w
    return replace(
        cam,
        focal_px=fx,
        aspect=fy / fx,
        principal_px=(cx, cy),
        image_size_px=(w, h),
        distortion=tuple(d),
        exif_orientation=None if cam.exif_orientation is None else _turn_orientation(cam, q),
    )


def _turn_orientation(cam: CameraModel, q: int) -> int | None:
    """The EXIF orientation of photos shown turned ``q`` more quarter turns than the
    profile's (None where that is a mirrored one)."""
    t = EXIF_QUARTER_TURNS.get(cam.exif_orientation or 1)
    if t is None:
        return None
    return {v: k for k, v in EXIF_QUARTER_TURNS.items()}[(t + q) % 4]


def fit_to_image(
    cam: CameraModel, size_px: tuple[int, int], *, orientation: int = 1
) -> CameraModel:
    """The profile for a photo of ``size_px`` shown with EXIF ``orientation``: turned where
    the photo is held otherwise than the calibration's photos were (see :func:`turned`),
    scaled for a resized photo, else refused.

    Where the profile does not say how its photos were held (a file from OpenCV or an older
    profile), it is taken as calibrated on photos as stored, and turned only where the
    photo's size is its own turned.
    """
    if cam.image_size_px is None:
        return cam
    w0, h0 = cam.image_size_px
    w, h = size_px
    turn = EXIF_QUARTER_TURNS.get(orientation)
    held = None if cam.exif_orientation is None else EXIF_QUARTER_TURNS.get(cam.exif_orientation)
    if cam.exif_orientation == orientation:
        q: int | None = 0  # held as its photos were (a mirrored orientation too)
    elif cam.exif_orientation is not None:
        q = None if turn is None or held is None else (turn - held) % 4
    else:  # taken as of photos as stored: turned where the size says so
        q = turn if turn is not None and turn % 2 and _same_aspect((w, h), (h0, w0)) else 0
    fitted = None if q is None else turned(cam, q)
    if fitted is None or not _same_aspect((w, h), fitted.image_size_px or (w, h)):
        held_as = (
            ""
            if cam.exif_orientation is None
            else f", its photos held as EXIF orientation {cam.exif_orientation}"
        )
        raise CalibrationError(
            f"the camera profile was calibrated at {w0}x{h0} px{held_as}, but the photo is "
            f"{w}x{h} px with EXIF orientation {orientation} (another camera, a crop, or a "
            "photo turned by an editor?): calibrate with photos like this one"
        )
    cam = fitted
    w0, h0 = cam.image_size_px or (w, h)
    if (w0, h0) == (w, h):
        return cam
    s = w / w0
    cx, cy = cam.principal_px
    return replace(
        cam,
        focal_px=cam.focal_px * s,
        principal_px=((cx + 0.5) * s - 0.5, (cy + 0.5) * s - 0.5),
        image_size_px=(w, h),
    )


def _same_aspect(a: tuple[int, int], b: tuple[int, int]) -> bool:
    """Whether a photo of size ``a`` is one of size ``b`` resized (to 0.2 %)."""
    sx, sy = a[0] / b[0], a[1] / b[1]
    return abs(sx - sy) <= 0.002 * max(sx, sy)
