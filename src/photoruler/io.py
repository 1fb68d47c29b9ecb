"""Stage 1, load: decode a photo into an 8-bit BGR array with EXIF orientation applied.

JPEG through simplejpeg (libjpeg-turbo, strict about damaged data); PNG, TIFF, WebP, BMP
and unusual JPEGs through Pillow; HEIC/HEIF when the ``heic`` extra (pillow-heif) is
installed. Grayscale, RGBA (composited on white), palette and 16-bit images are converted.
Unreadable, truncated, damaged or absurdly large inputs raise ImageReadError.
"""

from __future__ import annotations

import io as _io
import os
import re
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from .config import DEFAULT_MAX_PIXELS
from .errors import ImageReadError
from .types import EXIF_QUARTER_TURNS, ExifInfo, ImageArray, LoadedImage

_EXIF_IFD = 0x8769
_TAG_ORIENTATION = 274
_TAG_MAKE = 271
_TAG_MODEL = 272
_TAG_FOCAL = 37386
_TAG_FOCAL_35 = 41989

_heif_tried = False
_heif_opener = False  # pillow-heif's opener registered with Pillow (the heic extra)
# ISO base media file brands of HEIF stills and sequences (an iPhone's photos are "heic")
_HEIF_BRANDS = (
    b"heic",
    b"heix",
    b"heim",
    b"heis",
    b"hevc",
    b"hevx",
    b"hevm",
    b"hevs",
    b"mif1",
    b"msf1",
)


def _register_heif() -> None:
    global _heif_tried, _heif_opener
    if _heif_tried:
        return
    _heif_tried = True
    try:
        from pillow_heif import register_heif_opener
    except ImportError:
        return
    register_heif_opener()
    _heif_opener = True


def _is_heif(data: bytes) -> bool:
    """Whether the bytes start as a HEIF file (an ISO base media ``ftyp`` box, HEIF brand)."""
    return len(data) >= 12 and data[4:8] == b"ftyp" and data[8:12] in _HEIF_BRANDS


def _unidentified(data: bytes, source: str) -> ImageReadError:
    """The error for bytes Pillow does not recognise: a HEIC photo without the extra that
    reads it is named as one, with the extra to install."""
    if _is_heif(data) and not _heif_opener:
        return ImageReadError(
            f"cannot read image {source!r}: it is a HEIC/HEIF photo (an iPhone's default), "
            "which needs the heic extra: pip install pillow-heif (or export it as JPEG)"
        )
    if _is_heif(data):
        return ImageReadError(
            f"cannot read image {source!r}: a HEIC/HEIF file pillow-heif cannot decode "
            "(truncated, damaged or of a kind it does not read)"
        )
    return ImageReadError(f"cannot read image {source!r}: not an image file")


def _to_float(v: Any) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError, ZeroDivisionError):
        return None
    return f if np.isfinite(f) and f > 0 else None


def _read_exif(img: Any) -> ExifInfo:
    try:
        exif = img.getexif()
    except Exception:  # a broken EXIF block must not stop a measurement
        return ExifInfo()
    if not exif:
        return ExifInfo()
    try:
        sub = exif.get_ifd(_EXIF_IFD)
    except Exception:
        sub = {}
    orientation = exif.get(_TAG_ORIENTATION, 1)
    # pillow-heif turns a HEIC upright as it opens it and sets its EXIF orientation to 1,
    # keeping the photo's own here (camera profiles need it, see profiles.fit_to_image)
    original = getattr(img, "info", {}).get("original_orientation")
    if isinstance(original, int) and 1 <= original <= 8:
        orientation = original
    make = exif.get(_TAG_MAKE)
    model = exif.get(_TAG_MODEL)
    return ExifInfo(
        orientation=int(orientation) if isinstance(orientation, int) else 1,
        focal_length_mm=_to_float(sub.get(_TAG_FOCAL)),
        focal_length_35mm=_to_float(sub.get(_TAG_FOCAL_35)),
        make=str(make).strip("\x00 ") if make else None,
        model=str(model).strip("\x00 ") if model else None,
    )


def _pil_to_bgr(img: Any) -> ImageArray:
    mode = img.mode
    if mode in ("I;16", "I;16B", "I;16L", "I"):
        arr = np.asarray(img, dtype=np.float64)
        top = 65535.0 if arr.max() > 255 else 255.0
        gray = np.clip(arr * (255.0 / top) + 0.5, 0, 255).astype(np.uint8)
        return np.ascontiguousarray(np.repeat(gray[:, :, None], 3, axis=2))
    if mode == "F":
        arr = np.asarray(img, dtype=np.float64)
        top = 1.0 if arr.max() <= 1.0 else 255.0
        gray = np.clip(arr * (255.0 / top) + 0.5, 0, 255).astype(np.uint8)
        return np.ascontiguousarray(np.repeat(gray[:, :, None], 3, axis=2))
    if mode in ("RGBA", "LA", "PA") or (mode == "P" and "transparency" in img.info):
        from PIL import Image

        rgba = img.convert("RGBA")
        white = Image.new("RGBA", rgba.size, (255, 255, 255, 255))
        img = Image.alpha_composite(white, rgba).convert("RGB")
    elif mode == "L":
        gray = np.asarray(img, dtype=np.uint8)
        return np.ascontiguousarray(np.repeat(gray[:, :, None], 3, axis=2))
    elif mode != "RGB":
        img = img.convert("RGB")
    rgb = np.asarray(img, dtype=np.uint8)
    return np.ascontiguousarray(rgb[:, :, ::-1])


def _megapixels(n: int) -> str:
    """Pixels as megapixels to three significant figures: 150, 12.2, 1.23, 0.1 (a photo
    just over a low limit must not read "1 MP, over the limit of 1 MP")."""
    return f"{n / 1e6:.3g}"


def decode_image(
    data: bytes, *, source: str = "<bytes>", max_pixels: int = DEFAULT_MAX_PIXELS
) -> LoadedImage:
    """Decode image bytes; raise ImageReadError with a one-line reason on any failure.

    Pillow's warnings about what it reads past (a damaged EXIF block: "Corrupt EXIF data")
    are not printed: what such a block holds is read, the rest taken as absent.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return _decode(data, source=source, max_pixels=max_pixels)


def _decode(data: bytes, *, source: str, max_pixels: int) -> LoadedImage:
    from PIL import Image, ImageOps, UnidentifiedImageError

    _register_heif()
    if len(data) == 0:
        raise ImageReadError(f"cannot read image {source!r}: the file is empty")
    Image.MAX_IMAGE_PIXELS = None  # photoruler applies its own, configurable limit below
    try:
        img = Image.open(_io.BytesIO(data))
    except UnidentifiedImageError:
        raise _unidentified(data, source) from None
    except Exception as e:  # Pillow raises many types on broken headers
        raise ImageReadError(f"cannot read image {source!r}: {_one_line(e)}") from None
    w, h = img.size
    if w * h > max_pixels:
        raise ImageReadError(
            f"image {source!r} is {w}x{h} = {_megapixels(w * h)} MP, over the limit of "
            f"{_megapixels(max_pixels)} MP; downscale it or raise --max-pixels"
        )
    if w < 16 or h < 16:
        raise ImageReadError(f"image {source!r} is only {w}x{h} px; too small to measure")
    exif = _read_exif(img)
    fast = _jpeg_pixels(data, img, exif.orientation, source)
    if fast is not None:
        return LoadedImage(pixels=fast, source=source, exif=exif)
    try:
        img.load()
    except Exception as e:
        reason = _one_line(e)
        if "truncated" in reason.lower() or isinstance(e, OSError):
            reason = f"the file is truncated or corrupt ({reason})"
        raise ImageReadError(f"cannot read image {source!r}: {reason}") from None
    try:
        img = ImageOps.exif_transpose(img)  # type: ignore[assignment]
    except Exception:
        pass  # an unreadable orientation tag: keep the stored orientation
    pixels = _pil_to_bgr(img)
    return LoadedImage(pixels=pixels, source=source, exif=exif)


# EXIF orientation -> what undoes it, as Pillow's exif_transpose does
_ORIENT: dict[int, Callable[[np.ndarray], np.ndarray]] = {
    2: lambda a: cv2.flip(a, 1),
    3: lambda a: cv2.rotate(a, cv2.ROTATE_180),
    4: lambda a: cv2.flip(a, 0),
    5: lambda a: cv2.transpose(a),
    6: lambda a: cv2.rotate(a, cv2.ROTATE_90_CLOCKWISE),
    7: lambda a: cv2.rotate(cv2.transpose(a), cv2.ROTATE_180),
    8: lambda a: cv2.rotate(a, cv2.ROTATE_90_COUNTERCLOCKWISE),
}


def stored_pixels(image: LoadedImage) -> ImageArray | None:
    """The photo's pixels as its camera stored them, before its EXIF orientation turned them
    for display; None for a mirrored orientation (2, 4, 5, 7), which no camera writes."""
    turns = EXIF_QUARTER_TURNS.get(image.exif.orientation)
    if turns is None:
        return None
    if turns == 0:
        return image.pixels
    return np.ascontiguousarray(np.rot90(image.pixels, turns))  # counter-clockwise, back


# libjpeg's warnings that leave every pixel decoded: an unknown JFIF revision or Adobe colour
# transform code, and a few stray bytes before a marker (some cameras write them; damaged
# data read as valid codes leaves hundreds)
_BENIGN_JPEG_WARNINGS = ("Warning:", "Unknown Adobe")
_STRAY_BYTES = re.compile(r"(\d+) extraneous bytes before marker")
_MAX_STRAY_BYTES = 64


def _benign(reason: str) -> bool:
    stray = _STRAY_BYTES.search(reason)
    if stray is not None:
        return int(stray.group(1)) <= _MAX_STRAY_BYTES
    return any(w in reason for w in _BENIGN_JPEG_WARNINGS)


def _jpeg_pixels(data: bytes, img: Any, orientation: int, source: str) -> ImageArray | None:
    """A plain 8-bit JPEG decoded straight into BGR by simplejpeg, or None for every other
    case (which Pillow handles); raise ImageReadError when pixels are missing or corrupt.

    Pillow's decode costs the same, but its pixels reach NumPy through two more copies of
    the photo (packing its 4-byte pixels, then reversing the channels): on a 12 MP photo
    they took 100 of the loader's 165 ms. OpenCV's imdecode, on its own libjpeg-turbo, takes
    59 ms there against simplejpeg's 34 ms. All three give identical pixels. simplejpeg's strict
    mode also reports what libjpeg only prints: a file cut short, or with its entropy-coded
    data damaged, decodes with grey or garbled rows, and Pillow and OpenCV hand those back
    without a word (a half-synced photo would be measured).
    """
    import simplejpeg  # a small wheel; imported on first use, as Pillow is

    # MPO: a phone's JPEG with more pictures appended (depth map, gain map); the first is the photo
    if img.format not in ("JPEG", "MPO") or img.mode not in ("RGB", "L"):
        return None
    try:
        arr = simplejpeg.decode_jpeg(data, colorspace="BGR", strict=True)
    except ValueError as e:
        reason = _one_line(e)
        if _benign(reason):
            try:
                arr = simplejpeg.decode_jpeg(data, colorspace="BGR", strict=False)
            except ValueError:  # a warning in the header, which simplejpeg never lets pass
                return None  # Pillow's libjpeg decodes it, the warning printed nowhere
        elif "JPEG" in reason:  # libjpeg's words for missing or damaged data
            raise ImageReadError(
                f"cannot read image {source!r}: the file is truncated or corrupt ({reason})"
            ) from None
        else:  # a JPEG simplejpeg does not decode (an unusual colour space): Pillow's turn
            return None
    if arr.shape[:2] != (img.size[1], img.size[0]):
        return None
    undo = _ORIENT.get(orientation)
    if undo is not None:
        arr = undo(arr)
    return np.ascontiguousarray(arr)


def load_image(
    path: str | os.PathLike[str], *, max_pixels: int = DEFAULT_MAX_PIXELS
) -> LoadedImage:
    """Read an image file (see :func:`decode_image`)."""
    p = Path(path)
    source = str(path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise ImageReadError(f"cannot read image {source!r}: file not found") from None
    except IsADirectoryError:
        raise ImageReadError(f"cannot read image {source!r}: it is a directory") from None
    except PermissionError:
        raise ImageReadError(f"cannot read image {source!r}: permission denied") from None
    except OSError as e:
        raise ImageReadError(f"cannot read image {source!r}: {_one_line(e)}") from None
    return decode_image(data, source=source, max_pixels=max_pixels)


def from_array(pixels: Any, *, source: str = "<array>") -> LoadedImage:
    """Wrap a NumPy image: (H, W) gray, (H, W, 3) BGR or (H, W, 4) BGRA; uint8, uint16 or float."""
    arr = np.asarray(pixels)
    if arr.ndim not in (2, 3) or (arr.ndim == 3 and arr.shape[2] not in (1, 3, 4)):
        raise ImageReadError(f"cannot use array of shape {arr.shape} as an image")
    h, w = arr.shape[:2]
    if w < 16 or h < 16:  # as decode_image refuses a file
        raise ImageReadError(f"the image is only {w}x{h} px; too small to measure")
    if arr.dtype == np.uint16:
        arr = (arr.astype(np.float64) / 257.0 + 0.5).astype(np.uint8)
    elif arr.dtype.kind == "f":
        finite = np.isfinite(arr)
        if not finite.any():
            raise ImageReadError("cannot use the image: it holds no finite values (all NaN)")
        top = 1.0 if float(np.max(arr, where=finite, initial=-np.inf)) <= 1.0 else 255.0
        arr = np.clip(np.nan_to_num(arr) * (255.0 / top) + 0.5, 0, 255).astype(np.uint8)
    elif arr.dtype == np.bool_:  # a mask: white where true
        arr = arr.astype(np.uint8) * np.uint8(255)
    elif arr.dtype != np.uint8:
        arr = np.clip(arr, 0, 255).astype(np.uint8)
    if arr.ndim == 2:
        arr = np.repeat(arr[:, :, None], 3, axis=2)
    elif arr.shape[2] == 1:
        arr = np.repeat(arr, 3, axis=2)
    elif arr.shape[2] == 4:
        alpha = arr[:, :, 3:4].astype(np.float64) / 255.0
        arr = (arr[:, :, :3] * alpha + 255.0 * (1 - alpha) + 0.5).astype(np.uint8)
    return LoadedImage(pixels=np.ascontiguousarray(arr), source=source)


def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split())
    return text or type(e).__name__
