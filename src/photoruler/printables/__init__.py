"""Printable markers, marker sheets, measuring mats and ChArUco boards at exact size.

``write_marker``, ``write_sheet``, ``write_mat`` and ``write_board`` write .pdf (vector, via
fpdf2), .svg (vector, mm units) or .png (raster at a dpi). Every page carries a 100 mm check
ruler: print at 100 % / "actual size" and check it with a real ruler.
"""

from __future__ import annotations

from .compose import RULER_LENGTH_MM, RULER_TEXT, board_page, marker_page, mat_page
from .page import PAPER_SIZES_MM, Fill, Page, Text, paper_name
from .write import (
    DEFAULT_DPI,
    FORMATS,
    PrintInfo,
    write_board,
    write_marker,
    write_mat,
    write_page,
    write_sheet,
)

__all__ = [
    "DEFAULT_DPI",
    "FORMATS",
    "PAPER_SIZES_MM",
    "RULER_LENGTH_MM",
    "RULER_TEXT",
    "Fill",
    "Page",
    "PrintInfo",
    "Text",
    "board_page",
    "marker_page",
    "mat_page",
    "paper_name",
    "write_board",
    "write_marker",
    "write_mat",
    "write_page",
    "write_sheet",
]
