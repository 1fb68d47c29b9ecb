"""ArUco dictionaries by name, and the printed measuring mats as known marker layouts.

Convention:
    * a mat layout is in the mat's own frame: millimetres, origin at the top-left corner of the
      printed sheet, x to the right, y down (the page as printed, portrait);
    * each marker's corners are in OpenCV order TL, TR, BR, BL of the marker as printed; the
      side given is the black square's outer side (the white quiet zone is extra);
    * every mat uses its own range of ids, so the paper (and thus the layout) is recoverable
      from any single detected id.

The mat layouts below are a printed contract: a mat printed today must still be read by every
later version. Change them only by adding a new layout with new ids.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np

from .errors import ConfigError
from .types import BoardLayout, FloatArray

__all__ = [
    "DICTIONARY_NAMES",
    "MAT_DICTIONARY",
    "MAT_FREE_AREA_MM",
    "MAT_LAYOUTS",
    "MAT_SPECS",
    "MAT_TEXT_BAND_MM",
    "MatSpec",
    "canonical_dictionary_name",
    "dictionary_by_name",
    "dictionary_size",
    "find_layout",
    "get_layout",
    "mat_ids",
]

#: The dictionary mats are printed in unless ``--dict`` says otherwise. Its first 50 markers are
#: those of DICT_5X5_50 (photoruler's default for single markers); the mats use ids 50 and up,
#: so a single DICT_5X5_50 marker is never mistaken for part of a mat.
MAT_DICTIONARY = "DICT_5X5_100"


def _dictionary_sort_key(name: str) -> tuple[int, int, int, str]:
    m = re.fullmatch(r"DICT_(\d)X\d_(\d+)", name)
    if m:
        return (0, int(m.group(1)), int(m.group(2)), name)
    return (1, 0, 0, name)


#: Every predefined OpenCV ArUco / AprilTag dictionary, by its canonical (upper-case) name.
DICTIONARY_NAMES: tuple[str, ...] = tuple(
    sorted({n.upper() for n in dir(cv2.aruco) if n.startswith("DICT_")}, key=_dictionary_sort_key)
)

_YAML_SUFFIXES = (".yml", ".yaml", ".json", ".xml")


def _looks_like_file(name: str) -> bool:
    return name.lower().endswith(_YAML_SUFFIXES) or os.sep in name or "/" in name


def canonical_dictionary_name(name: str) -> str:
    """Return the canonical spelling of a dictionary name (or the path of a custom one).

    Accepts any case, the lower-case ``h`` spellings of the AprilTag names and a missing
    ``DICT_`` prefix.

    Examples:
        >>> canonical_dictionary_name("dict_apriltag_36h11")
        'DICT_APRILTAG_36H11'
        >>> canonical_dictionary_name("5x5_100")
        'DICT_5X5_100'
    """
    text = str(name).strip()
    if _looks_like_file(text):
        return text
    upper = text.upper()
    if not upper.startswith("DICT_"):
        upper = "DICT_" + upper
    if upper in DICTIONARY_NAMES:
        return upper
    few = ", ".join(("DICT_4X4_50", "DICT_5X5_100", "DICT_6X6_250", "DICT_APRILTAG_36H11"))
    raise ConfigError(
        f"unknown dictionary {text!r}: use one of {few} (any DICT_NxN_50/100/250/1000, "
        "DICT_APRILTAG_16H5/25H9/36H10/36H11, DICT_ARUCO_ORIGINAL, DICT_ARUCO_MIP_36H12) "
        "or the path of an OpenCV dictionary .yml file"
    )


def _read_dictionary_file(path: str) -> cv2.aruco.Dictionary:
    if not os.path.isfile(path):
        raise ConfigError(f"cannot read dictionary file {path!r}: file not found")
    try:
        fs = cv2.FileStorage(path, cv2.FILE_STORAGE_READ)
    except cv2.error as exc:
        msg = " ".join(str(exc).split())
        raise ConfigError(f"cannot read dictionary file {path!r}: {msg}") from None
    try:
        if not fs.isOpened():
            raise ConfigError(f"cannot read dictionary file {path!r}: not an OpenCV YAML/XML file")
        dictionary = cv2.aruco.Dictionary()
        ok = dictionary.readDictionary(fs.root())
    except cv2.error as exc:
        msg = " ".join(str(exc).split())
        raise ConfigError(f"cannot read dictionary file {path!r}: {msg}") from None
    finally:
        fs.release()
    if not ok or dictionary.bytesList is None or dictionary.bytesList.shape[0] == 0:
        raise ConfigError(
            f"cannot read dictionary file {path!r}: it needs nmarkers, markersize and marker_<i>"
        )
    return dictionary


def dictionary_by_name(name: str) -> cv2.aruco.Dictionary:
    """Return the OpenCV dictionary called ``name``, or one read from an OpenCV YAML file.

    ``name`` is a predefined name (see ``DICTIONARY_NAMES``; any case, ``36h11`` or ``36H11``)
    or the path of a file in the format of ``cv2.aruco.Dictionary.writeDictionary`` (keys
    ``nmarkers``, ``markersize``, ``maxCorrectionBits``, ``marker_0`` ...).

    Raises:
        ConfigError: the name is not a known dictionary, or the file cannot be read.

    Examples:
        >>> dictionary_by_name("DICT_4X4_50").markerSize
        4
    """
    canonical = canonical_dictionary_name(name)
    if canonical in DICTIONARY_NAMES:
        return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, canonical))
    return _read_dictionary_file(canonical)


def dictionary_size(dictionary: cv2.aruco.Dictionary) -> int:
    """Number of markers (ids ``0 .. n-1``) in ``dictionary``.

    Examples:
        >>> dictionary_size(dictionary_by_name("DICT_5X5_100"))
        100
    """
    return int(dictionary.bytesList.shape[0])


@dataclass(frozen=True, slots=True)
class MatSpec:
    """How one mat's frame of markers is laid out (all lengths in mm).

    Markers run clockwise from the top-left corner: ``n_top`` along the top edge (corners
    included), ``n_side`` between the corners down the right edge, the bottom-right and
    bottom-left corners, then ``n_side`` up the left edge. The bottom edge between its two
    corners holds the title and the 100 mm check ruler.
    """

    name: str
    paper: str
    paper_size_mm: tuple[float, float]
    marker_mm: float
    margin_mm: float
    first_id: int
    n_top: int
    n_side: int

    @property
    def count(self) -> int:
        """Number of markers on the mat."""
        return self.n_top + 2 * self.n_side + 2

    @property
    def ids(self) -> range:
        """The mat's marker ids."""
        return range(self.first_id, self.first_id + self.count)

    def top_left_corners_mm(self) -> FloatArray:
        """``(count, 2)`` top-left corners of the markers, in id order."""
        w, h = self.paper_size_mm
        s, m = self.marker_mm, self.margin_mm
        x_right, y_bottom = w - m - s, h - m - s
        out: list[tuple[float, float]] = []
        step_x = (x_right - m) / (self.n_top - 1)
        out += [(m + k * step_x, m) for k in range(self.n_top)]
        gap_y = (y_bottom - m - s - self.n_side * s) / (self.n_side + 1)
        side_y = [m + s + gap_y * (k + 1) + s * k for k in range(self.n_side)]
        out += [(x_right, y) for y in side_y]
        out += [(x_right, y_bottom), (m, y_bottom)]
        out += [(m, y) for y in reversed(side_y)]
        return np.asarray(np.round(np.array(out, dtype=np.float64), 3), dtype=np.float64)

    def free_area_mm(self) -> tuple[float, float, float, float]:
        """``(x0, y0, x1, y1)`` of the free middle, bounded by the markers' inner edges."""
        w, h = self.paper_size_mm
        s, m = self.marker_mm, self.margin_mm
        return (m + s, m + s, round(w - m - s, 3), round(h - m - s, 3))

    def text_band_mm(self) -> tuple[float, float, float, float]:
        """``(x0, y0, x1, y1)`` of the printed title and check ruler (between the bottom corners).

        It holds ink that is not an object: leave it out of the object search.
        """
        w, h = self.paper_size_mm
        s, m = self.marker_mm, self.margin_mm
        return (m + s, round(h - m - s, 3), round(w - m - s, 3), h - m)


#: The mats, by layout name. Ids: A4 50-59, Letter 60-69, A3 70-82 (disjoint).
MAT_SPECS: dict[str, MatSpec] = {
    "mat-a4": MatSpec("mat-a4", "A4", (210.0, 297.0), 30.0, 12.0, 50, 4, 2),
    "mat-letter": MatSpec("mat-letter", "letter", (215.9, 279.4), 30.0, 12.0, 60, 4, 2),
    "mat-a3": MatSpec("mat-a3", "A3", (297.0, 420.0), 40.0, 12.0, 70, 5, 3),
}


def _build_layout(spec: MatSpec, dictionary: str) -> BoardLayout:
    s = spec.marker_mm
    square = np.array([[0.0, 0.0], [s, 0.0], [s, s], [0.0, s]])
    corners = {
        marker_id: square + tl
        for marker_id, tl in zip(spec.ids, spec.top_left_corners_mm(), strict=True)
    }
    return BoardLayout(
        name=spec.name, dictionary=dictionary, corners_mm=corners, paper_size_mm=spec.paper_size_mm
    )


#: The mats in their default dictionary (``MAT_DICTIONARY``), by layout name.
MAT_LAYOUTS: dict[str, BoardLayout] = {
    name: _build_layout(spec, MAT_DICTIONARY) for name, spec in MAT_SPECS.items()
}

#: ``(x0, y0, x1, y1)`` in mm of each mat's free middle (inside the markers' inner edges).
MAT_FREE_AREA_MM: dict[str, tuple[float, float, float, float]] = {
    name: spec.free_area_mm() for name, spec in MAT_SPECS.items()
}

#: ``(x0, y0, x1, y1)`` in mm of each mat's printed title and check ruler (not objects).
MAT_TEXT_BAND_MM: dict[str, tuple[float, float, float, float]] = {
    name: spec.text_band_mm() for name, spec in MAT_SPECS.items()
}


def _layout_name(name: str) -> str:
    key = str(name).strip().lower()
    if not key.startswith("mat-"):
        key = "mat-" + key
    if key not in MAT_SPECS:
        raise ConfigError(f"unknown layout {name!r}: use one of {', '.join(MAT_SPECS)}")
    return key


def get_layout(name: str, dictionary: str | None = None) -> BoardLayout:
    """Return the mat layout ``name`` ("mat-a4", "mat-letter", "mat-a3"; "A4" works too).

    Args:
        name: layout name, any case, with or without the ``mat-`` prefix.
        dictionary: the dictionary the mat was printed in; None for ``MAT_DICTIONARY``.

    Raises:
        ConfigError: unknown name or dictionary, or a dictionary too small for the mat's ids.

    Examples:
        >>> layout = get_layout("A4")
        >>> layout.name, len(layout.corners_mm), layout.corners_mm[50][0].tolist()
        ('mat-a4', 10, [12.0, 12.0])
    """
    key = _layout_name(name)
    if dictionary is None:
        return MAT_LAYOUTS[key]
    canonical = canonical_dictionary_name(dictionary)
    spec = MAT_SPECS[key]
    n = dictionary_size(dictionary_by_name(canonical))
    if spec.ids.stop > n:
        raise ConfigError(
            f"the {spec.paper} mat needs marker ids {spec.ids.start}-{spec.ids.stop - 1} but "
            f"{canonical} has only ids 0-{n - 1}: use a dictionary with at least "
            f"{spec.ids.stop} markers, e.g. {MAT_DICTIONARY}"
        )
    if canonical == MAT_DICTIONARY:
        return MAT_LAYOUTS[key]
    return _build_layout(spec, canonical)


def mat_ids(ids: Iterable[int]) -> dict[str, list[int]]:
    """Group ``ids`` by the mat they belong to; ids of no mat are left out.

    Examples:
        >>> mat_ids([7, 50, 53, 61])
        {'mat-a4': [50, 53], 'mat-letter': [61]}
    """
    out: dict[str, list[int]] = {}
    for marker_id in sorted({int(i) for i in ids}):
        for name, spec in MAT_SPECS.items():
            if marker_id in spec.ids:
                out.setdefault(name, []).append(marker_id)
    return out


def find_layout(ids: Iterable[int], dictionary: str, *, strict: bool = True) -> BoardLayout | None:
    """Return the mat layout whose ids contain the detected ``ids``, or None.

    Args:
        ids: the detected marker ids.
        dictionary: the dictionary they were detected in (the layout is returned in it).
        strict: when True (default) every id must belong to the one mat; when False, ids
            that belong to no mat (e.g. a loose marker lying on the mat) are ignored, but ids
            of two different mats still give None.

    Returns:
        The layout, or None when the ids are empty, not a mat's, from two mats, or the
        dictionary cannot hold the mat's ids.

    Examples:
        >>> find_layout([51, 55, 58], "DICT_5X5_100").name
        'mat-a4'
        >>> find_layout([51, 61], "DICT_5X5_100") is None
        True
        >>> find_layout([7, 51], "DICT_5X5_100", strict=False).name
        'mat-a4'
    """
    wanted = {int(i) for i in ids}
    if not wanted:
        return None
    groups = mat_ids(wanted)
    if len(groups) != 1:
        return None
    ((name, members),) = groups.items()
    if strict and len(members) != len(wanted):
        return None
    try:
        return get_layout(name, dictionary)
    except ConfigError:
        return None
