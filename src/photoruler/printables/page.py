"""A printable page as a few drawing primitives, independent of the output format.

Convention:
    * every coordinate is in millimetres on the sheet: origin at its top-left corner, x to
      the right, y down (as in PDF viewers, SVG and images);
    * a ``Fill`` is the union of axis-aligned rectangles painted in one operation (one PDF
      path, one SVG ``<path>``), so abutting rectangles show no hairline seams;
    * a ``Text`` is placed by its baseline point; ``align`` says whether that point is the
      text's left end, centre or right end.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from ..errors import ConfigError
from ..types import FloatArray

PT_MM = 25.4 / 72.0  # one typographic point in mm
PRINTER_MARGIN_MM = 10.0  # nothing is printed closer than this to the sheet's edge

#: Paper sizes (width, height) in mm, portrait.
PAPER_SIZES_MM: dict[str, tuple[float, float]] = {
    "A4": (210.0, 297.0),
    "letter": (215.9, 279.4),
    "A3": (297.0, 420.0),
}


def paper_name(name: str) -> str:
    """Return the canonical paper name (``A4``, ``letter``, ``A3``) for any spelling.

    Examples:
        >>> paper_name("a4"), paper_name("Letter"), paper_name("us-letter")
        ('A4', 'letter', 'letter')
    """
    key = str(name).strip().lower().replace("us-", "").replace("us ", "")
    for canonical in PAPER_SIZES_MM:
        if canonical.lower() == key:
            return canonical
    raise ConfigError(f"unknown paper {name!r}: use A4, letter or A3")


@dataclass(frozen=True, slots=True)
class Fill:
    """The union of rectangles ``(x_mm, y_mm, w_mm, h_mm)``, filled in one grey level.

    ``gray`` runs from 0.0 (black) to 1.0 (white); ``tag`` names the shape (SVG ``id``).
    """

    rects: tuple[tuple[float, float, float, float], ...]
    gray: float = 0.0
    tag: str = ""


@dataclass(frozen=True, slots=True)
class Text:
    """One line of Helvetica-like text; ``(x_mm, y_mm)`` is on its baseline."""

    x_mm: float
    y_mm: float
    text: str
    size_pt: float = 7.0
    align: str = "left"  # "left", "center" or "right"
    gray: float = 0.0

    def width_mm(self) -> float:
        """Rough width (Helvetica averages about 0.52 em per character)."""
        return text_width_mm(self.text, self.size_pt)


def text_width_mm(text: str, size_pt: float) -> float:
    """Rough printed width of ``text`` at ``size_pt`` (layout estimate, not exact).

    Examples:
        >>> round(text_width_mm("abcd", 10.0), 2)
        7.34
    """
    return 0.52 * len(text) * size_pt * PT_MM


@dataclass(frozen=True, slots=True, eq=False)
class Page:
    """One sheet: its size, what is drawn on it, and where the measurable parts are.

    ``markers_mm`` maps each marker id to its ``(4, 2)`` corners on the sheet (TL, TR, BR, BL
    of the black square); ``ruler_mm`` is ``(x0, x1, y)``: the check ruler's 0 and 100 mm tick
    centres and its baseline.
    """

    paper: str
    size_mm: tuple[float, float]
    items: tuple[Fill | Text, ...]
    title: str
    dictionary: str
    markers_mm: Mapping[int, FloatArray] = field(default_factory=dict)
    sizes_mm: Mapping[int, float] = field(default_factory=dict)
    ruler_mm: tuple[float, float, float] | None = None
