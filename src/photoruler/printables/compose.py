"""Lay out printable pages: single markers and sheets, the measuring mats, ChArUco boards.

Convention:
    * all lengths are millimetres on the sheet, origin at its top-left corner, x right, y down;
    * a marker's size is the side of its black square (border bits included); the white quiet
      zone around it is extra and is left free of any ink;
    * marker corners are TL, TR, BR, BL of the marker as printed.

These functions are pure: they return a ``Page`` and write nothing.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from ..errors import ConfigError
from ..layouts import (
    MAT_SPECS,
    canonical_dictionary_name,
    dictionary_by_name,
    dictionary_size,
    get_layout,
)
from ..types import FloatArray
from .page import PAPER_SIZES_MM, PRINTER_MARGIN_MM, PT_MM, Fill, Page, Text, paper_name

RULER_LENGTH_MM = 100.0
RULER_TEXT = "100 mm — print at 100 % / Actual size, then check with a ruler"
RULER_HEIGHT_MM = 15.0  # from the end ticks' tops to below the instruction line
END_TICK_MM = 6.0  # the 0 and 100 mm ticks; every other tick is at most 4 mm tall
TICK_WIDTH_MM = 0.2
BASELINE_WIDTH_MM = 0.25
CUT_GAP_MM = 1.5  # cut marks start this far from the cut rectangle's corner ...
CUT_LEN_MM = 4.0  # ... and are this long
CUT_WIDTH_MM = 0.15
CELL_PAD_MM = CUT_GAP_MM + CUT_LEN_MM  # a cell's cut marks reach this far beyond its cut line
CELL_GAP_MM = 1.0  # between two cells' outermost marks on a sheet
MIN_QUIET_MM = 4.0
TITLE_Y_MM = 16.0  # baseline of a page's title line
CONTENT_TOP_MM = 21.0  # markers and boards start below this

__all__ = [
    "RULER_LENGTH_MM",
    "RULER_TEXT",
    "board_page",
    "check_marker_ids",
    "dictionary_label",
    "marker_modules",
    "marker_page",
    "mat_page",
    "quiet_zone_mm",
]


def dictionary_label(dictionary: str) -> str:
    """Short name of a dictionary for labels: the canonical name, or a file's base name."""
    canonical = canonical_dictionary_name(dictionary)
    return os.path.basename(canonical) if os.sep in canonical or "/" in canonical else canonical


def check_marker_ids(ids: Sequence[int], dictionary: str) -> cv2.aruco.Dictionary:
    """Return the dictionary, or raise ConfigError when an id is outside it or repeated."""
    aruco = dictionary_by_name(dictionary)
    n = dictionary_size(aruco)
    seen: set[int] = set()
    for marker_id in ids:
        if not 0 <= int(marker_id) < n:
            raise ConfigError(
                f"marker id {marker_id} is outside {dictionary_label(dictionary)}: "
                f"its ids are 0-{n - 1}"
            )
        if marker_id in seen:
            raise ConfigError(f"marker id {marker_id} is given twice: each id prints once")
        seen.add(int(marker_id))
    return aruco


def marker_modules(aruco: cv2.aruco.Dictionary, marker_id: int) -> NDArray[np.bool_]:
    """``(n + 2, n + 2)`` bool grid of the marker's modules, True where black (border included).

    Examples:
        >>> grid = marker_modules(dictionary_by_name("DICT_4X4_50"), 0)
        >>> grid.shape, bool(grid[0].all()), bool(grid[:, -1].all())
        ((6, 6), True, True)
    """
    cells = int(aruco.markerSize) + 2
    image = cv2.aruco.generateImageMarker(aruco, int(marker_id), cells, borderBits=1)
    return np.asarray(image < 128)


def quiet_zone_mm(size_mm: float, aruco: cv2.aruco.Dictionary) -> float:
    """Width of the white margin kept around a marker: one module, at least 4 mm."""
    return max(size_mm / (int(aruco.markerSize) + 2), MIN_QUIET_MM)


def _marker_fill(
    grid: NDArray[np.bool_], x_mm: float, y_mm: float, size_mm: float, tag: str
) -> Fill:
    """The black modules as rectangles, one per horizontal run, filled as one shape."""
    cells = grid.shape[0]
    module = size_mm / cells
    rects: list[tuple[float, float, float, float]] = []
    for row in range(cells):
        col = 0
        while col < cells:
            if not grid[row, col]:
                col += 1
                continue
            start = col
            while col < cells and grid[row, col]:
                col += 1
            x0, x1 = x_mm + start * module, x_mm + col * module
            y0, y1 = y_mm + row * module, y_mm + (row + 1) * module
            if col == cells:
                x1 = x_mm + size_mm  # exact outer edge, free of rounding
            if row == cells - 1:
                y1 = y_mm + size_mm
            rects.append((x0, y0, x1 - x0, y1 - y0))
    return Fill(tuple(rects), 0.0, tag)


def _square(x_mm: float, y_mm: float, size_mm: float) -> FloatArray:
    return np.array(
        [
            [x_mm, y_mm],
            [x_mm + size_mm, y_mm],
            [x_mm + size_mm, y_mm + size_mm],
            [x_mm, y_mm + size_mm],
        ],
        dtype=np.float64,
    )


def _ruler(
    center_x_mm: float, top_mm: float
) -> tuple[list[Fill | Text], tuple[float, float, float]]:
    """The 100 mm check ruler: ticks every mm rising from a baseline, labels every 10 mm.

    The 0 and 100 mm ticks are ``END_TICK_MM`` tall (every other tick at most 4 mm), so a row
    of pixels 5 mm above the baseline crosses only those two. Returns the items and
    ``(x0, x1, y_baseline)``.
    """
    x0 = center_x_mm - RULER_LENGTH_MM / 2
    base = top_mm + END_TICK_MM
    rects = [(x0 - TICK_WIDTH_MM / 2, base, RULER_LENGTH_MM + TICK_WIDTH_MM, BASELINE_WIDTH_MM)]
    items: list[Fill | Text] = []
    for mm in range(int(RULER_LENGTH_MM) + 1):
        if mm in (0, int(RULER_LENGTH_MM)):
            tall = END_TICK_MM
        elif mm % 10 == 0:
            tall = 4.0
        elif mm % 5 == 0:
            tall = 3.0
        else:
            tall = 2.0
        x = x0 + mm
        rects.append((x - TICK_WIDTH_MM / 2, base - tall, TICK_WIDTH_MM, tall))
        if mm % 10 == 0:
            items.append(Text(x, base + 2.9, str(mm), 5.0, "center"))
    items.insert(0, Fill(tuple(rects), 0.0, "check-ruler"))
    items.append(Text(x0 + RULER_LENGTH_MM + 2.0, base + 0.8, "mm", 5.0, "left"))
    items.append(Text(center_x_mm, base + 7.5, RULER_TEXT, 6.5, "center"))
    return items, (x0, x0 + RULER_LENGTH_MM, base)


def _cut_marks(x_mm: float, y_mm: float, w_mm: float, h_mm: float) -> Fill:
    """Crop marks: the cut rectangle's edges extended beyond each corner, not touching it."""
    rects: list[tuple[float, float, float, float]] = []
    half = CUT_WIDTH_MM / 2
    for cx, dx in ((x_mm, -1.0), (x_mm + w_mm, 1.0)):
        for cy, dy in ((y_mm, -1.0), (y_mm + h_mm, 1.0)):
            hx = cx + dx * CUT_GAP_MM if dx > 0 else cx - CUT_GAP_MM - CUT_LEN_MM
            rects.append((hx, cy - half, CUT_LEN_MM, CUT_WIDTH_MM))
            vy = cy + dy * CUT_GAP_MM if dy > 0 else cy - CUT_GAP_MM - CUT_LEN_MM
            rects.append((cx - half, vy, CUT_WIDTH_MM, CUT_LEN_MM))
    return Fill(tuple(rects), 0.0, "cut-marks")


@dataclass(frozen=True, slots=True)
class _Cell:
    """One marker with its quiet zone and label (the cut rectangle) plus cut marks around it."""

    marker_id: int
    size_mm: float
    quiet_mm: float
    lines: tuple[str, ...]
    label_pt: float

    @property
    def cut_w_mm(self) -> float:
        return self.size_mm + 2 * self.quiet_mm

    @property
    def label_band_mm(self) -> float:
        return len(self.lines) * 1.2 * self.label_pt * PT_MM + 1.0

    @property
    def cut_h_mm(self) -> float:
        return self.size_mm + 2 * self.quiet_mm + self.label_band_mm

    @property
    def outer_w_mm(self) -> float:
        return self.cut_w_mm + 2 * CELL_PAD_MM

    @property
    def outer_h_mm(self) -> float:
        return self.cut_h_mm + 2 * CELL_PAD_MM

    def items(
        self, grid: NDArray[np.bool_], left_mm: float, top_mm: float
    ) -> tuple[list[Fill | Text], FloatArray]:
        """Items with the cell's outer box at ``(left_mm, top_mm)``; also the marker corners."""
        cut_x, cut_y = left_mm + CELL_PAD_MM, top_mm + CELL_PAD_MM
        mx, my = cut_x + self.quiet_mm, cut_y + self.quiet_mm
        items: list[Fill | Text] = [
            _marker_fill(grid, mx, my, self.size_mm, f"marker-{self.marker_id}"),
            _cut_marks(cut_x, cut_y, self.cut_w_mm, self.cut_h_mm),
        ]
        em = self.label_pt * PT_MM
        baseline = my + self.size_mm + self.quiet_mm + 0.8 * em
        for line in self.lines:
            items.append(Text(cut_x + self.cut_w_mm / 2, baseline, line, self.label_pt, "center"))
            baseline += 1.2 * em
        return items, _square(mx, my, self.size_mm)


def _cell(marker_id: int, size_mm: float, aruco: cv2.aruco.Dictionary, label: str) -> _Cell:
    quiet = quiet_zone_mm(size_mm, aruco)
    width = size_mm + 2 * quiet - 2.0
    one = (f"{label} · id {marker_id} · {size_mm:g} mm",)
    two = (label, f"id {marker_id} · {size_mm:g} mm")
    for lines in (one, two):
        longest = max(len(s) for s in lines)
        pt = min(6.0, width / (0.52 * longest * PT_MM))
        if pt >= 4.0 or lines is two:
            return _Cell(marker_id, size_mm, quiet, lines, max(pt, 2.5))
    raise AssertionError("unreachable")  # pragma: no cover


def _page_size(paper: str) -> tuple[str, tuple[float, float]]:
    name = paper_name(paper)
    return name, PAPER_SIZES_MM[name]


def _largest_fitting_size(
    aruco: cv2.aruco.Dictionary, label: str, area_w: float, area_h: float, start: float
) -> float:
    size = float(np.floor(start))
    while size >= 1:
        cell = _cell(0, size, aruco, label)
        if cell.outer_w_mm <= area_w and cell.outer_h_mm <= area_h:
            return size
        size -= 1.0
    return 0.0


def marker_page(
    ids: Sequence[int], sizes_mm: Sequence[float], *, dictionary: str, paper: str = "A4"
) -> Page:
    """One page with a marker (or several, as a sheet), each with its cut marks and label.

    Args:
        ids: marker ids, each printed once, in reading order.
        sizes_mm: black square side of each marker (same length as ``ids``), mm.
        dictionary: dictionary name or custom dictionary file.
        paper: ``A4``, ``letter`` or ``A3`` (portrait).

    Raises:
        ConfigError: an id outside the dictionary or repeated, a size not positive, or the
            markers do not fit the printable area.
    """
    if not ids:
        raise ConfigError("give at least one marker id")
    if len(sizes_mm) != len(ids):
        raise ConfigError(
            f"give one size for all markers or one per id ({len(ids)} ids, {len(sizes_mm)} sizes)"
        )
    for size in sizes_mm:
        if not (np.isfinite(size) and size > 0):
            raise ConfigError(f"a marker size must be a positive number of mm, got {size:g}")
    aruco = check_marker_ids(ids, dictionary)
    label = dictionary_label(dictionary)
    paper_key, (width, height) = _page_size(paper)
    area_x0, area_x1 = PRINTER_MARGIN_MM, width - PRINTER_MARGIN_MM
    area_y0, area_y1 = CONTENT_TOP_MM, height - PRINTER_MARGIN_MM - RULER_HEIGHT_MM - 2.0
    area_w, area_h = area_x1 - area_x0, area_y1 - area_y0
    cells = [_cell(int(i), float(s), aruco, label) for i, s in zip(ids, sizes_mm, strict=True)]
    for cell in cells:
        if cell.outer_w_mm > area_w or cell.outer_h_mm > area_h:
            biggest = _largest_fitting_size(aruco, label, area_w, area_h, cell.size_mm)
            raise ConfigError(
                f"a {cell.size_mm:g} mm marker does not fit on {paper_key} "
                f"({width:g} x {height:g} mm): with its quiet zone, label, cut marks and the "
                f"check ruler the largest that fits is {biggest:g} mm; use a smaller --size "
                "or a larger --paper"
            )
    rows: list[list[_Cell]] = [[]]
    row_w = 0.0
    for cell in cells:
        if rows[-1] and row_w + CELL_GAP_MM + cell.outer_w_mm > area_w:
            rows.append([])
            row_w = 0.0
        row_w += (CELL_GAP_MM if rows[-1] else 0.0) + cell.outer_w_mm
        rows[-1].append(cell)
    total_h = sum(max(c.outer_h_mm for c in row) for row in rows) + CELL_GAP_MM * (len(rows) - 1)
    if total_h > area_h:
        raise ConfigError(
            f"these {len(cells)} markers do not fit on one {paper_key} sheet "
            f"(they need {total_h:.0f} mm of height, {area_h:.0f} mm is free): "
            "print fewer or smaller markers, or use a larger --paper"
        )
    items: list[Fill | Text] = []
    corners: dict[int, FloatArray] = {}
    y = area_y0
    for row in rows:
        row_w = sum(c.outer_w_mm for c in row) + CELL_GAP_MM * (len(row) - 1)
        x = (width - row_w) / 2
        for cell in row:
            cell_items, square = cell.items(marker_modules(aruco, cell.marker_id), x, y)
            items += cell_items
            corners[cell.marker_id] = square
            x += cell.outer_w_mm + CELL_GAP_MM
        y += max(c.outer_h_mm for c in row) + CELL_GAP_MM
    if len(cells) == 1:
        title = (
            f"photoruler · ArUco marker {label} · id {cells[0].marker_id} · {cells[0].size_mm:g} mm"
        )
    else:
        title = f"photoruler · ArUco markers {label} · ids " + ", ".join(
            str(c.marker_id) for c in cells
        )
    items.insert(0, Text(width / 2, TITLE_Y_MM, title, 8.0, "center"))
    ruler_items, ruler = _ruler(width / 2, height - PRINTER_MARGIN_MM - RULER_HEIGHT_MM)
    items += ruler_items
    return Page(
        paper=paper_key,
        size_mm=(width, height),
        items=tuple(items),
        title=title,
        dictionary=canonical_dictionary_name(dictionary),
        markers_mm=corners,
        sizes_mm={c.marker_id: c.size_mm for c in cells},
        ruler_mm=ruler,
    )


def mat_page(*, paper: str = "A4", dictionary: str | None = None) -> Page:
    """The measuring mat for ``paper``: a frame of markers, title and check ruler below.

    The markers are placed exactly as ``photoruler.layouts.get_layout`` says; the title and
    ruler sit between the two bottom corner markers, outside every marker's quiet zone.
    """
    paper_key, (width, height) = _page_size(paper)
    spec = next(s for s in MAT_SPECS.values() if s.paper == paper_key)
    layout = get_layout(spec.name, dictionary)
    aruco = dictionary_by_name(layout.dictionary)
    label = dictionary_label(layout.dictionary)
    items: list[Fill | Text] = []
    for marker_id, corners in layout.corners_mm.items():
        x, y = float(corners[0, 0]), float(corners[0, 1])
        items.append(
            _marker_fill(
                marker_modules(aruco, marker_id), x, y, spec.marker_mm, f"marker-{marker_id}"
            )
        )
    band_top = height - spec.margin_mm - spec.marker_mm
    top = band_top + (spec.marker_mm - 22.5) / 2
    title = (
        f"photoruler measuring mat · {paper_key} · {label} · ids "
        f"{spec.ids.start}-{spec.ids.stop - 1} · {spec.marker_mm:g} mm markers"
    )
    items.append(Text(width / 2, top + 2.0, title, 7.0, "center"))
    ruler_items, ruler = _ruler(width / 2, top + 4.0)
    items += ruler_items
    items.append(
        Text(
            width / 2,
            top + 21.5,
            "Lay the objects flat inside the frame of markers.",
            6.0,
            "center",
        )
    )
    return Page(
        paper=paper_key,
        size_mm=(width, height),
        items=tuple(items),
        title=title,
        dictionary=layout.dictionary,
        markers_mm=dict(layout.corners_mm),
        sizes_mm={i: spec.marker_mm for i in layout.corners_mm},
        ruler_mm=ruler,
    )


def board_page(
    *,
    squares: tuple[int, int],
    square_mm: float,
    marker_mm: float,
    dictionary: str,
    paper: str = "A4",
) -> Page:
    """A ChArUco board (``cv2.aruco.CharucoBoard``'s layout) at exact size, with the ruler.

    ``squares`` is ``(columns, rows)``. The page turns to landscape when the board only fits
    that way. ``markers_mm`` holds the board's marker corners on the sheet.
    """
    cols, rows = squares
    if cols < 2 or rows < 2:
        raise ConfigError(f"a ChArUco board needs at least 2x2 squares, got {cols}x{rows}")
    for name, value in (("square size", square_mm), ("marker size", marker_mm)):
        if not (np.isfinite(value) and value > 0):
            raise ConfigError(f"the {name} must be a positive number of mm, got {value:g}")
    if marker_mm >= square_mm:
        raise ConfigError(
            f"the marker size ({marker_mm:g} mm) must be smaller than "
            f"the square size ({square_mm:g} mm)"
        )
    aruco = dictionary_by_name(dictionary)
    label = dictionary_label(dictionary)
    needed = (cols * rows) // 2
    if needed > dictionary_size(aruco):
        raise ConfigError(
            f"a {cols}x{rows} board needs {needed} markers but {label} has only "
            f"{dictionary_size(aruco)}: use a larger dictionary"
        )
    board = cv2.aruco.CharucoBoard((cols, rows), float(square_mm), float(marker_mm), aruco)
    board_w, board_h = cols * square_mm, rows * square_mm
    paper_key, (pw, ph) = _page_size(paper)
    quiet = max(MIN_QUIET_MM, marker_mm / (int(aruco.markerSize) + 2))
    fitting = None
    for width, height in ((pw, ph), (ph, pw)):
        free_w = width - 2 * PRINTER_MARGIN_MM - 2 * quiet
        free_h = height - CONTENT_TOP_MM - PRINTER_MARGIN_MM - RULER_HEIGHT_MM - 2.0 - 2 * quiet
        if board_w <= free_w and board_h <= free_h:
            fitting = (width, height)
            break
    if fitting is None:
        raise ConfigError(
            f"a {cols}x{rows} board of {square_mm:g} mm squares ({board_w:g} x {board_h:g} mm) "
            f"does not fit on {paper_key}: use smaller squares or a larger --paper"
        )
    width, height = fitting
    x0 = (width - board_w) / 2
    y0 = CONTENT_TOP_MM + quiet
    ids = [int(i) for i in np.asarray(board.getIds()).ravel()]
    obj = [np.asarray(p, dtype=np.float64).reshape(4, 3)[:, :2] for p in board.getObjPoints()]
    with_marker = {
        (int(p[:, 0].mean() // square_mm), int(p[:, 1].mean() // square_mm)) for p in obj
    }
    black = tuple(
        (x0 + c * square_mm, y0 + r * square_mm, square_mm, square_mm)
        for r in range(rows)
        for c in range(cols)
        if (c, r) not in with_marker
    )
    items: list[Fill | Text] = [Fill(black, 0.0, "chessboard")]
    corners: dict[int, FloatArray] = {}
    for marker_id, pts in zip(ids, obj, strict=True):
        x, y = float(pts[0, 0]) + x0, float(pts[0, 1]) + y0
        items.append(
            _marker_fill(marker_modules(aruco, marker_id), x, y, marker_mm, f"marker-{marker_id}")
        )
        corners[marker_id] = _square(x, y, marker_mm)
    title = (
        f"photoruler · ChArUco board {cols}x{rows} · squares {square_mm:g} mm · "
        f"markers {marker_mm:g} mm · {label}"
    )
    items.insert(0, Text(width / 2, TITLE_Y_MM, title, 8.0, "center"))
    ruler_items, ruler = _ruler(width / 2, height - PRINTER_MARGIN_MM - RULER_HEIGHT_MM)
    items += ruler_items
    return Page(
        paper=paper_key,
        size_mm=(width, height),
        items=tuple(items),
        title=title,
        dictionary=canonical_dictionary_name(dictionary),
        markers_mm=corners,
        sizes_mm=dict.fromkeys(corners, marker_mm),
        ruler_mm=ruler,
    )
