"""A 1:1 fit-test PDF: the measured outlines printed at true size, tiled over A4 or Letter.

Lay the real object on the print before cutting material. Every page carries a 100 mm
check bar and a "print at 100 %" note; outlines larger than the printable area are split
into tiles that overlap by ``overlap_mm``, with tile labels, a dashed join line and
registration crosses in each overlap so the sheets can be taped together.

Convention: outlines are ``contour_mm`` on the marker plane (mm, y down), which is also the
PDF page's direction in fpdf2 (origin top-left, y down, unit mm), so points map directly
after a translation.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ConfigError
from ..files import check_writable, write_atomic
from .outlines import bounds_mm, outline_polygons

if TYPE_CHECKING:  # pragma: no cover
    from ..types import Measurement

PAPER_SIZES_MM: dict[str, tuple[float, float]] = {"a4": (210.0, 297.0), "letter": (215.9, 279.4)}
PAGE_MARGIN_MM = 10.0  # most printers cannot print the outer 4-6 mm
HEADER_MM = 14.0  # note and tile label
FOOTER_MM = 16.0  # 100 mm check bar
CONTENT_MARGIN_MM = 5.0  # blank space around the outlines' bounding box
DEFAULT_OVERLAP_MM = 15.0
CHECK_BAR_MM = 100.0
OUTLINE_WIDTH_MM = 0.3


@dataclass(frozen=True, slots=True)
class TilePlan:
    """How the outlines are laid out on pages (all lengths in mm)."""

    paper: str
    orientation: str  # "portrait" or "landscape"
    page_w_mm: float
    page_h_mm: float
    rows: int
    cols: int
    tile_w_mm: float  # printable outline area of one page
    tile_h_mm: float
    overlap_mm: float
    bounds_mm: tuple[float, float, float, float]  # area printed, in plane mm (y down)

    @property
    def step_w_mm(self) -> float:
        """Horizontal distance between the origins of neighbouring tiles."""
        return self.tile_w_mm - self.overlap_mm if self.cols > 1 else self.tile_w_mm

    @property
    def step_h_mm(self) -> float:
        """Vertical distance between the origins of neighbouring tiles."""
        return self.tile_h_mm - self.overlap_mm if self.rows > 1 else self.tile_h_mm

    @property
    def pages(self) -> int:
        """Number of pages (tiles)."""
        return self.rows * self.cols


def _paper(paper: str) -> tuple[float, float]:
    try:
        return PAPER_SIZES_MM[paper.strip().lower()]
    except KeyError:
        raise ConfigError(f"unknown paper {paper!r}: use A4 or Letter") from None


def _count(extent: float, tile: float, overlap: float) -> int:
    if extent <= tile:
        return 1
    return math.ceil((extent - overlap) / (tile - overlap))


def plan_tiles(
    m: Measurement,
    *,
    paper: str = "A4",
    overlap_mm: float = DEFAULT_OVERLAP_MM,
    **outline_options: Any,
) -> TilePlan:
    """Choose orientation and tiling for :func:`write_fit_test` (fewest pages, portrait on ties)."""
    pw, ph = _paper(paper)
    if not (0 <= overlap_mm < 50):
        raise ConfigError(f"tile overlap must be between 0 and 50 mm, got {overlap_mm}")
    outlines = outline_polygons(m, **outline_options)
    x0, y0, x1, y1 = bounds_mm(outlines)
    b = (
        x0 - CONTENT_MARGIN_MM,
        y0 - CONTENT_MARGIN_MM,
        x1 + CONTENT_MARGIN_MM,
        y1 + CONTENT_MARGIN_MM,
    )
    ew, eh = b[2] - b[0], b[3] - b[1]
    best: TilePlan | None = None
    for orientation, (w, h) in (("portrait", (pw, ph)), ("landscape", (ph, pw))):
        tw = w - 2 * PAGE_MARGIN_MM
        th = h - 2 * PAGE_MARGIN_MM - HEADER_MM - FOOTER_MM
        cols, rows = _count(ew, tw, overlap_mm), _count(eh, th, overlap_mm)
        plan = TilePlan(
            paper=paper,
            orientation=orientation,
            page_w_mm=w,
            page_h_mm=h,
            rows=rows,
            cols=cols,
            tile_w_mm=tw,
            tile_h_mm=th,
            overlap_mm=overlap_mm,
            bounds_mm=b,
        )
        if best is None or plan.pages < best.pages:
            best = plan
    assert best is not None
    return best


def _tile_name(row: int, col: int) -> str:
    letters = ""
    r = row
    while True:
        letters = chr(ord("A") + r % 26) + letters
        r = r // 26 - 1
        if r < 0:
            break
    return f"{letters}{col + 1}"


def fit_test_bytes(
    m: Measurement,
    *,
    paper: str = "A4",
    overlap_mm: float = DEFAULT_OVERLAP_MM,
    **outline_options: Any,
) -> bytes:
    """The PDF of :func:`write_fit_test`, as bytes."""
    from fpdf import FPDF

    plan = plan_tiles(m, paper=paper, overlap_mm=overlap_mm, **outline_options)
    outlines = outline_polygons(m, **outline_options)
    pdf = FPDF(unit="mm", format=(plan.page_w_mm, plan.page_h_mm))
    pdf.set_auto_page_break(False)
    pdf.set_margin(0)
    pdf.set_title(f"photoruler fit test: {m.image}")
    pdf.set_creator("photoruler")
    gx0, gy0, gx1, gy1 = plan.bounds_mm
    # centre the drawing when it is smaller than the tiles
    gx0 -= max(0.0, (plan.cols * plan.step_w_mm + _ov(plan.cols, plan) - (gx1 - gx0)) / 2)
    gy0 -= max(0.0, (plan.rows * plan.step_h_mm + _ov(plan.rows, plan) - (gy1 - gy0)) / 2)
    cx, cy = PAGE_MARGIN_MM, PAGE_MARGIN_MM + HEADER_MM  # content box's top-left on the page
    name = os.path.basename(m.image) or m.image
    for r in range(plan.rows):
        for c in range(plan.cols):
            pdf.add_page()
            tx, ty = gx0 + c * plan.step_w_mm, gy0 + r * plan.step_h_mm  # tile origin, plane mm
            _header(pdf, plan, r, c, name)
            _check_bar(pdf, plan)
            with pdf.rect_clip(cx, cy, plan.tile_w_mm, plan.tile_h_mm):
                _overlap_marks(pdf, plan, r, c, cx, cy)
                pdf.set_draw_color(0)
                pdf.set_dash_pattern()
                pdf.set_line_width(OUTLINE_WIDTH_MM)
                pdf.set_font("helvetica", size=9)
                for o in outlines:
                    if o.points_mm.shape[0] < 3:
                        continue
                    pts = [(cx + float(x) - tx, cy + float(y) - ty) for x, y in o.points_mm]
                    pdf.polygon(pts, style="D")
                    mx, my = o.points_mm.mean(axis=0)
                    pdf.text(cx + float(mx) - tx - 2, cy + float(my) - ty + 1.5, f"#{o.id}")
    return bytes(pdf.output())


def _ov(n: int, plan: TilePlan) -> float:
    return plan.overlap_mm if n > 1 else 0.0


def _header(pdf: Any, plan: TilePlan, r: int, c: int, name: str) -> None:
    pdf.set_text_color(0)
    pdf.set_font("helvetica", style="B", size=10)
    pdf.text(
        PAGE_MARGIN_MM,
        PAGE_MARGIN_MM + 4,
        "PRINT AT 100 % (actual size) - turn off 'fit to page' / 'scale to fit'.",
    )
    pdf.set_font("helvetica", size=8)
    tile = _tile_name(r, c)
    where = (
        f"Tile {tile} (row {r + 1} of {plan.rows}, column {c + 1} of {plan.cols}); "
        "tape tiles together with the dashed lines and crosses on top of each other."
        if plan.pages > 1
        else "One page: the outlines at 1:1."
    )
    pdf.text(PAGE_MARGIN_MM, PAGE_MARGIN_MM + 8.5, f"photoruler fit test - {name} - {where}"[:150])
    if plan.pages > 1:
        pdf.set_font("helvetica", style="B", size=16)
        pdf.text(plan.page_w_mm - PAGE_MARGIN_MM - 14, PAGE_MARGIN_MM + 7, tile)


def _check_bar(pdf: Any, plan: TilePlan) -> None:
    x = PAGE_MARGIN_MM
    y = plan.page_h_mm - PAGE_MARGIN_MM - FOOTER_MM + 5
    pdf.set_fill_color(0)
    pdf.set_draw_color(0)
    pdf.set_dash_pattern()
    pdf.rect(x, y, CHECK_BAR_MM, 2.5, style="F")
    pdf.set_line_width(0.2)
    for i in range(11):
        tick = 2.5 if i % 5 == 0 else 1.5
        pdf.line(x + i * 10.0, y + 2.5, x + i * 10.0, y + 2.5 + tick)
    pdf.set_font("helvetica", size=7)
    pdf.text(x, y + 8, "0")
    pdf.text(x + CHECK_BAR_MM - 6, y + 8, "100 mm")
    pdf.set_font("helvetica", size=8)
    pdf.text(
        x + CHECK_BAR_MM + 4,
        y + 2.5,
        "Check: this bar must measure exactly 100 mm.",
    )
    pdf.text(x + CHECK_BAR_MM + 4, y + 6, "If not, the print is scaled: reprint at 100 %.")


def _overlap_marks(pdf: Any, plan: TilePlan, r: int, c: int, cx: float, cy: float) -> None:
    """Dashed join lines and crosses at the middle of each overlap with a neighbouring tile."""
    pdf.set_draw_color(120)
    pdf.set_line_width(0.2)
    half = plan.overlap_mm / 2
    xs, ys = [], []
    if c > 0:
        xs.append(half)  # join with the tile on the left, in tile coordinates
    if c < plan.cols - 1:
        xs.append(plan.step_w_mm + half)
    if r > 0:
        ys.append(half)
    if r < plan.rows - 1:
        ys.append(plan.step_h_mm + half)
    pdf.set_dash_pattern(dash=3, gap=2)
    for x in xs:
        pdf.line(cx + x, cy, cx + x, cy + plan.tile_h_mm)
    for y in ys:
        pdf.line(cx, cy + y, cx + plan.tile_w_mm, cy + y)
    pdf.set_dash_pattern()
    # crosses along each join line, every quarter of the tile, the same on both sheets
    for x in xs:
        for y in np.linspace(0, plan.tile_h_mm, 5)[1:-1]:
            _cross(pdf, cx + x, cy + float(y))
    for y in ys:
        for x in np.linspace(0, plan.tile_w_mm, 5)[1:-1]:
            _cross(pdf, cx + float(x), cy + y)
    for x in xs:
        for y in ys:
            _cross(pdf, cx + x, cy + y)


def _cross(pdf: Any, x: float, y: float, size: float = 3.0) -> None:
    pdf.line(x - size, y, x + size, y)
    pdf.line(x, y - size, x, y + size)
    pdf.circle(x=x, y=y, radius=size / 2, style="D")


def write_fit_test(
    m: Measurement,
    path: str | os.PathLike[str],
    *,
    paper: str = "A4",
    force: bool = False,
    overlap_mm: float = DEFAULT_OVERLAP_MM,
    **outline_options: Any,
) -> Path:
    """Write the outlines at 1:1 to a PDF on A4 or Letter, tiled when larger than a page.

    ``outline_options`` (``simplify_mm``, ``offset_mm``, ``smooth``) are those of
    :func:`photoruler.report.outlines.outline_polygons`, so the print shows what will be cut.
    Raises OutputExistsError when ``path`` exists and ``force`` is false.
    """
    check_writable(path, force=force)
    data = fit_test_bytes(m, paper=paper, overlap_mm=overlap_mm, **outline_options)
    return write_atomic(path, data, force=force)
