"""Camera profiles: named calibrations saved as JSON in the user's config directory.

A profile holds the camera matrix and distortion at the image size it was calibrated at; a
photo of another size with the same aspect ratio (a resized export) scales the matrix, any
other size is refused.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import replace
from pathlib import Path
from typing import Any

from .errors import CalibrationError, ConfigError
from .types import CameraModel

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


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
        "rms_px": rms_px,
    }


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
                distortion=tuple(float(v) for v in d.get("dist_coeffs", []))[:5],
                name=d.get("name"),
                aspect=float(k[1][1]) / float(k[0][0]),
                image_size_px=(int(size[0]), int(size[1])) if size else None,
            )
        size = d.get("image_size_px")
        return CameraModel(
            focal_px=float(d["focal_px"]),
            principal_px=(float(d["principal_px"][0]), float(d["principal_px"][1])),
            focal_source="profile",
            distortion_source="profile",
            distortion=tuple(float(v) for v in d.get("distortion", []))[:5],
            name=d.get("name"),
            aspect=float(d.get("aspect", 1.0)),
            image_size_px=(int(size[0]), int(size[1])) if size else None,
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
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(camera_to_dict(replace(cam, name=name), rms_px=rms_px), indent=2))
    tmp.replace(path)
    return path


def load_camera(
    *, name: str | None = None, path: str | os.PathLike[str] | None = None
) -> CameraModel:
    """A camera from a named profile or a calibration JSON file."""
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
        data = json.loads(p.read_text())
    except FileNotFoundError:
        raise ConfigError(f"cannot read {label}: file not found") from None
    except (OSError, json.JSONDecodeError) as e:
        raise CalibrationError(f"cannot read {label}: {e}") from None
    cam = camera_from_dict(data, source=label)
    return cam if cam.name else replace(cam, name=name or p.stem)


def fit_to_image(cam: CameraModel, size_px: tuple[int, int]) -> CameraModel:
    """The profile for a photo of ``size_px``: scaled for a resized photo, else refused."""
    if cam.image_size_px is None or tuple(cam.image_size_px) == tuple(size_px):
        return cam
    w0, h0 = cam.image_size_px
    w, h = size_px
    if abs(w / w0 - h / h0) > 0.002 * max(w / w0, h / h0):
        raise CalibrationError(
            f"the camera profile was calibrated at {w0}x{h0} px but the photo is {w}x{h} px "
            "(another camera, a crop or a rotation?): calibrate at this size"
        )
    s = w / w0
    cx, cy = cam.principal_px
    return replace(
        cam,
        focal_px=cam.focal_px * s,
        principal_px=((cx + 0.5) * s - 0.5, (cy + 0.5) * s - 0.5),
        image_size_px=(w, h),
    )
