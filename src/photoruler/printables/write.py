"""Write printables to .pdf, .svg or .png files, refusing to overwrite unless asked."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..errors import ConfigError, OutputExistsError
from ..files import write_atomic
from ..types import FloatArray
from .compose import board_page, marker_page, mat_page
from .page import Page
from .render import MAX_PNG_PIXELS, page_to_pdf, page_to_png, page_to_svg, png_size_px

__all__ = [
    "DEFAULT_DPI",
    "FORMATS",
    "PrintInfo",
    "write_board",
    "write_marker",
    "write_mat",
    "write_page",
    "write_sheet",
]

DEFAULT_DPI = 600
FORMATS = (".pdf", ".svg", ".png")
_DPI_RANGE = (72, 2400)


@dataclass(frozen=True, slots=True, eq=False)
class PrintInfo:
    """What was written, and where its measurable parts are on the sheet (mm from top-left).

    ``markers_mm`` maps each id to the ``(4, 2)`` corners TL, TR, BR, BL of its black square;
    ``ruler_mm`` is ``(x0, x1, y)``: the 0 and 100 mm tick centres and the ruler's baseline.
    """

    path: str
    format: str  # "pdf", "svg" or "png"
    paper: str
    page_size_mm: tuple[float, float]
    dictionary: str
    markers_mm: Mapping[int, FloatArray]
    sizes_mm: Mapping[int, float]
    ruler_mm: tuple[float, float, float] | None
    dpi: int | None = None


def _check_output(path: str | os.PathLike[str], force: bool) -> tuple[Path, str]:
    target = Path(path)
    suffix = target.suffix.lower()
    if suffix not in FORMATS:
        raise ConfigError(
            f"cannot tell the format of {str(target)!r}: name the output .pdf, .svg or .png"
        )
    if target.is_dir():
        raise ConfigError(f"output {str(target)!r} is a folder: give a file name")
    if target.exists() and not force:
        raise OutputExistsError(f"output {str(target)!r} exists: use --force to overwrite it")
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise ConfigError(f"cannot write {str(target)!r}: folder {str(parent)!r} does not exist")
    return target, suffix[1:]


def _check_dpi(dpi: int | None) -> int:
    value = DEFAULT_DPI if dpi is None else int(dpi)
    lo, hi = _DPI_RANGE
    if not lo <= value <= hi:
        raise ConfigError(f"--dpi must be between {lo} and {hi}, got {dpi}")
    return value


def write_page(
    page: Page, path: str | os.PathLike[str], *, dpi: int | None = None, force: bool = False
) -> PrintInfo:
    """Write ``page`` to ``path`` (format from its suffix); replace a file only with ``force``.

    The file is written to a temporary name next to it and renamed, so a failed write leaves
    no half-written output. ``dpi`` applies to .png only (default 600).

    Raises:
        ConfigError: unknown suffix, missing folder, bad dpi or an image too large.
        OutputExistsError: ``path`` exists and ``force`` is False.
    """
    target, fmt = _check_output(path, force)
    used_dpi: int | None = None
    if fmt == "pdf":
        data = page_to_pdf(page)
    elif fmt == "svg":
        data = page_to_svg(page).encode("utf-8")
    else:
        used_dpi = _check_dpi(dpi)
        w_px, h_px = png_size_px(page, used_dpi)
        if w_px * h_px > MAX_PNG_PIXELS:
            raise ConfigError(
                f"a {page.paper} page at {used_dpi} dpi is {w_px} x {h_px} px, too large: "
                "use a lower --dpi"
            )
        data = page_to_png(page, used_dpi)
    write_atomic(target, data, force=force, make_folder=False)
    return PrintInfo(
        path=str(target),
        format=fmt,
        paper=page.paper,
        page_size_mm=page.size_mm,
        dictionary=page.dictionary,
        markers_mm=page.markers_mm,
        sizes_mm=page.sizes_mm,
        ruler_mm=page.ruler_mm,
        dpi=used_dpi,
    )


def _as_lists(
    ids: int | Sequence[int], sizes_mm: float | Sequence[float]
) -> tuple[list[int], list[float]]:
    id_list = [int(ids)] if isinstance(ids, int) else [int(i) for i in ids]
    if isinstance(sizes_mm, int | float):
        size_list = [float(sizes_mm)] * len(id_list)
    else:
        size_list = [float(s) for s in sizes_mm]
        if len(size_list) == 1:
            size_list *= len(id_list)
    return id_list, size_list


def write_marker(
    path: str | os.PathLike[str],
    *,
    ids: int | Sequence[int],
    sizes_mm: float | Sequence[float],
    dictionary: str,
    paper: str = "A4",
    dpi: int | None = None,
    force: bool = False,
) -> PrintInfo:
    """Write a marker page: one marker, or several on one sheet (one size for all, or one each).

    Each marker's black square is exactly its size on paper (printed at 100 %), with a white
    quiet zone of one module (at least 4 mm), cut marks, a label (dictionary, id, size) and the
    100 mm check ruler at the foot of the page.

    Raises:
        ConfigError: unknown dictionary or paper, an id outside the dictionary, a size not
            positive, markers that do not fit, or a bad output name.
        OutputExistsError: ``path`` exists and ``force`` is False.
    """
    id_list, size_list = _as_lists(ids, sizes_mm)
    _check_output(path, force)
    page = marker_page(id_list, size_list, dictionary=dictionary, paper=paper)
    return write_page(page, path, dpi=dpi, force=force)


def write_sheet(
    path: str | os.PathLike[str],
    *,
    ids: Sequence[int],
    sizes_mm: float | Sequence[float],
    dictionary: str,
    paper: str = "A4",
    dpi: int | None = None,
    force: bool = False,
) -> PrintInfo:
    """Write several markers on one sheet (``write_marker`` with a list of ids)."""
    return write_marker(
        path, ids=ids, sizes_mm=sizes_mm, dictionary=dictionary, paper=paper, dpi=dpi, force=force
    )


def write_mat(
    path: str | os.PathLike[str],
    *,
    paper: str = "A4",
    dictionary: str | None = None,
    dpi: int | None = None,
    force: bool = False,
) -> PrintInfo:
    """Write the measuring mat for ``paper`` (layout ``photoruler.layouts.get_layout``)."""
    _check_output(path, force)
    return write_page(mat_page(paper=paper, dictionary=dictionary), path, dpi=dpi, force=force)


def write_board(
    path: str | os.PathLike[str],
    *,
    squares: tuple[int, int],
    square_mm: float,
    marker_mm: float,
    dictionary: str,
    paper: str = "A4",
    dpi: int | None = None,
    force: bool = False,
) -> PrintInfo:
    """Write a ChArUco board at exact size (``cv2.aruco.CharucoBoard`` layout)."""
    _check_output(path, force)
    page = board_page(
        squares=squares,
        square_mm=square_mm,
        marker_mm=marker_mm,
        dictionary=dictionary,
        paper=paper,
    )
    return write_page(page, path, dpi=dpi, force=force)
