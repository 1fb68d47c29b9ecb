"""Defaults and validated option sets: the one place where photoruler's defaults live."""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field

from .errors import ConfigError

DEFAULT_DICTIONARY = "DICT_5X5_50"
DEFAULT_MARKER_SIZE_MM = 50.0
DEFAULT_MAX_PIXELS = 150_000_000
DEFAULT_MIN_OBJECT_AREA_MM2 = 20.0
# the least 1-sigma of a k1 fitted to the photo's own straight edges, relative, by what was
# straightened (LensEstimate.source): the sheet's edges (the one radial term leaves out the
# lens's higher ones; calibrated on synthesized lens scenes, see photoruler.uncertainty), or
# the markers' own sides (a few short lines near the marker: on the synthesized lens scenes
# they read k1 from 11 % low to 4 % high)
LENS_K1_SIGMA_FRACTION = {"sheet_edges": 0.05, "marker_edges": 0.15}
DEFAULT_WORKING_SIZE_PX = 1024  # long side of the image the segmentation runs on
SMALL_MARKER_PX = 60.0
# An enclosing rectangle in another orientation whose area is within this fraction of the
# minimum's makes length and width ambiguous (flag "ambiguous_rectangle"; see
# geometry.rival_rect): on the benchmark's scenes a box seen at an angle, whose two
# rectangles differed by 2.6 % in area, read the other one (thick 1003, +29 % long)
RIVAL_RECT_AREA_FRACTION = 0.03
# ... and so does any orientation within this fraction, where the area runs along a flat
# valley instead of a second minimum (thick 40019: within 1 % from 43.5 x 28.4 to 47.1 x 26.2
# mm; the truth's minimum at one end, the measured one at the other)
RIVAL_RECT_VALLEY_FRACTION = 0.01
# an object whose outline lies at the sheet's edge (the paper against the table) over at least
# this much (mm) reaches it: it may go on beyond, over the table, where it is not always told
# from the table (flag "sheet_edge")
SHEET_EDGE_MIN_MM = 1.0
# ... and its measures are good only to this fraction of the extent of its part over the table
# (its 95 % interval reaches that much further): there the object is told from the table by
# its colour alone, and a quarter of such objects read 1-10 mm off (a pen's tip lost on a dark
# table, a box's side taking in some of the table). On the synthesized across_edge scenes
# (seeds 1000+ to 50000+, 68 flagged objects) the 16 read 1 mm or more off erred by 0.02-0.24
# of that extent, one by 0.54; one cut off at the edge, no part of it beyond, is not reached
SHEET_EDGE_BEYOND_FRACTION = 0.25
PARALLAX_REFERENCE_HEIGHT_MM = 10.0
PARALLAX_WARN_FRACTION = 0.02
# an outline whose edge is this many times wider than the markers' printed edge is soft: it
# follows a ramp (its shadow's rim, a faint edge), not the object's step. On the synthesized
# scenes (seeds 1000+ and 40000+, 666 objects) well-placed outlines stay under 1.7x; the soft
# ones reach 3-6x, and three of the four were 15-66 % off
SOFT_OUTLINE_RATIO = 2.5
# The same judgement on the outline's softest eighth (see segment.softest_stretch_px): one
# side of a light object against its own soft shadow can be a ramp while the rest is crisp
SOFT_STRETCH_RATIO = 3.0
# An outline whose refinement found an edge on fewer than this share of its profiles has gaps
# (flag "outline_gaps"): a light object against paper of its own shade, or its texture as
# light as the paper at its rim, shows no edge there, and the outline is filled in from its
# neighbours or caught on the texture inside. On the synthesized scenes (seeds 1000+, 70000+
# and 80000+, every category; 1,277 objects not at the sheet's edge) those over the share
# read 0.15 % off (median), 25 of 1,241 more than 2 %; those under it (36) 1.7 %, 18 of them
# more than 2 % (up to 15 %: a light circle of noise texture 9 % small), 9 of those with no
# flag before
OUTLINE_GAPS_MAX_FOUND = 0.95
# ... and each side of such an outline is located only to this many times the edge width it
# would have been given: their 95 % intervals held 47-90 % of the truths (97-98 % for the
# other objects); with it the benchmark's coverage of shadows and light_grey at 80000+ went
# from 91 and 90 % to 96 and 95 %, and no row's went down (seeds 1000+, 80000+, 90000+)
OUTLINE_GAPS_SIGMA_MULT = 3.0

UNITS_PER_MM = {"mm": 1.0, "cm": 0.1, "in": 1.0 / 25.4}

_LENGTH = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(mm|cm|in|inch|\")?\s*$")


def parse_length_mm(text: str | float) -> float:
    """Parse ``"50"``, ``"5cm"``, ``"2in"`` or a number (mm) into millimetres.

    Examples:
        >>> parse_length_mm("2in")
        50.8
        >>> parse_length_mm("5 cm")
        50.0
    """
    if isinstance(text, int | float):
        value = float(text)
    else:
        m = _LENGTH.match(str(text))
        if not m:
            raise ConfigError(f"cannot read length {text!r}: use a number of mm, or e.g. 5cm, 2in")
        unit = m.group(2) or "mm"
        factor = {"mm": 1.0, "cm": 10.0, "in": 25.4, "inch": 25.4, '"': 25.4}[unit]
        value = float(m.group(1)) * factor
    if not value > 0:
        raise ConfigError(f"a length must be positive, got {text!r}")
    return round(value, 9)


def bare_number(text: str) -> bool:
    """Whether a length the user wrote has no unit (``"6"``, not ``"6cm"``): it is mm."""
    m = _LENGTH.match(str(text))
    return m is not None and m.group(2) is None


def _height_mm(text: str) -> float:
    """One object height: mm, or with its unit as a length (``"1in"``); 0 is allowed."""
    s = str(text).strip()
    try:
        value = float(s)
    except ValueError:
        m = _LENGTH.match(s)
        if not m:
            raise ConfigError(f"cannot read object height {text!r}") from None
        value = parse_length_mm(s)
    if value < 0:
        raise ConfigError(f"object height must not be negative, got {text}")
    return value


def parse_heights(text: str | float | None) -> float | Mapping[int, float] | None:
    """Parse ``--object-height``: ``"25"`` (all objects) or ``"0:25,2:8"`` (per object id);
    each height mm, or with its unit (``"1in"``, ``"0:2.5cm"``).

    Examples:
        >>> parse_heights("0:25,2:8")
        {0: 25.0, 2: 8.0}
        >>> parse_heights("1in")
        25.4
    """
    if text is None:
        return None
    if isinstance(text, int | float):
        value = float(text)
        if value < 0:
            raise ConfigError(f"object height must not be negative, got {text}")
        return value
    s = str(text).strip()
    if ":" not in s:
        return _height_mm(s)
    out: dict[int, float] = {}
    for part in s.split(","):
        try:
            k, v = part.split(":")
            key = int(k)
        except ValueError:
            raise ConfigError(
                f"cannot read object height {part!r}: use ID:MM, e.g. 0:25,2:8"
            ) from None
        out[key] = _height_mm(v)
    return out


@dataclass(frozen=True, slots=True, kw_only=True)
class MeasureOptions:
    """Everything that steers one measurement. All lengths in mm."""

    marker_size_mm: float | None = DEFAULT_MARKER_SIZE_MM  # None: only a known board/mat
    dictionary: str = DEFAULT_DICTIONARY
    marker_id: int | None = None  # only this marker defines the plane
    inverted: bool = False  # also look for white-on-black markers
    corner_refinement: str = "edges"  # "edges", "model", "apriltag", "subpix", "contour", "none"
    max_pixels: int = DEFAULT_MAX_PIXELS
    min_object_area_mm2: float = DEFAULT_MIN_OBJECT_AREA_MM2
    working_size_px: int = DEFAULT_WORKING_SIZE_PX
    object_height_mm: float | Mapping[int, float] | None = None
    camera: object | None = None  # a CameraModel from a profile (photoruler.types.CameraModel)
    board: str | None = None  # a named layout; None: recognise a known mat automatically
    uncertainty_samples: int = 64
    # fit the lens's radial distortion to the sheet's straight edges (or the markers' sides)
    # where no camera profile is given (see photoruler.lens); False: assume an undistorted lens
    fit_lens: bool = True
    # measure on the markers how far the photo's dark areas shrink at their edges (a camera's
    # tone curve) and undo it in the markers' corners and the outlines (see
    # photoruler.markers.undo_edge_shrink); False: take every edge's 50 % level as it is
    tone_correction: bool = True
    extra: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.marker_size_mm is not None and not self.marker_size_mm > 0:
            raise ConfigError(
                f"marker size must be a positive number of mm, got {self.marker_size_mm}"
            )
        if self.max_pixels < 1:
            raise ConfigError(f"max pixels must be positive, got {self.max_pixels}")
        if self.corner_refinement not in (
            "edges",
            "model",
            "apriltag",
            "subpix",
            "contour",
            "none",
        ):
            raise ConfigError(
                f"unknown corner refinement {self.corner_refinement!r}: "
                "use edges, model, apriltag, subpix, contour or none"
            )
        if self.min_object_area_mm2 < 0:
            raise ConfigError("minimum object area must not be negative")
        if self.working_size_px < 200:
            raise ConfigError("working size must be at least 200 px")
        h = self.object_height_mm
        if isinstance(h, int | float) and h < 0:
            raise ConfigError(f"object height must not be negative, got {h}")
