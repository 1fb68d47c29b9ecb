"""The ``marker``, ``mat`` and ``board`` commands: printables at exact size.

They raise ``PhotorulerError``s; the ``photoruler`` group (``photoruler.cli``) prints each as
one line, ``Error: <what failed, the value, what to do>``, with the error's exit code (2 for
bad options and for an existing output without ``--force``).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any, TypeVar

import click

from ..config import DEFAULT_DICTIONARY, DEFAULT_MARKER_SIZE_MM, parse_length_mm
from ..errors import ConfigError
from ..layouts import MAT_DICTIONARY, mat_ids
from ..printables.write import DEFAULT_DPI, write_board, write_marker, write_mat

__all__ = ["board", "marker", "mat"]

F = TypeVar("F", bound=Callable[..., Any])


def _split(values: tuple[str, ...]) -> list[str]:
    return [part.strip() for value in values for part in value.split(",") if part.strip()]


def _parse_ids(values: tuple[str, ...]) -> list[int]:
    ids: list[int] = []
    for text in _split(values):
        if not re.fullmatch(r"[-+]?\d+", text):
            raise ConfigError(f"cannot read marker id {text!r}: use a whole number, e.g. --id 7")
        ids.append(int(text))
    return ids


def _parse_size(text: str, what: str = "marker size") -> float:
    if text.strip().startswith("-") or re.fullmatch(r"\s*[+]?0*\.?0*\s*(mm|cm|in)?\s*", text):
        raise ConfigError(f"the {what} must be positive, got {text!r}")
    return parse_length_mm(text)


def _parse_dpi(text: str | None) -> int | None:
    if text is None:
        return None
    if not re.fullmatch(r"\s*\d+\s*", text):
        raise ConfigError(f"cannot read --dpi {text!r}: use a whole number, e.g. 600")
    return int(text)


def _need_output(output: str | None) -> str:
    if not output:
        raise ConfigError("give the output file with -o/--output, e.g. -o marker.pdf")
    return output


def _common(fn: F) -> F:
    """Options every printable shares: output, paper, dpi, force."""
    fn = click.option("--force", is_flag=True, help="Overwrite the output file if it exists.")(fn)
    fn = click.option(
        "--dpi",
        metavar="N",
        default=None,
        help=f"Resolution of a .png output (default {DEFAULT_DPI}).",
    )(fn)
    fn = click.option(
        "--paper", default="A4", show_default=True, metavar="A4|letter|A3", help="Paper size."
    )(fn)
    fn = click.option(
        "-o",
        "--output",
        metavar="FILE",
        default=None,
        help="Output file (required): .pdf (vector), .svg (vector, mm) or .png (raster).",
    )(fn)
    return fn


def _done(path: str, what: str) -> None:
    click.echo(f"wrote {what} to {path}: print at 100 % / actual size and check the 100 mm ruler")


@click.command("marker")
@click.option(
    "--id",
    "ids",
    multiple=True,
    metavar="ID",
    help="Marker id (default 0); with --sheet repeat it or give a list: --id 1,2,3.",
)
@click.option(
    "--size",
    "sizes",
    multiple=True,
    metavar="LENGTH",
    help=(
        f"Side of the black square: 50, 5cm or 2in (default {DEFAULT_MARKER_SIZE_MM:g} mm); "
        "with --sheet one for all or one per id."
    ),
)
@click.option(
    "--dict",
    "dictionary",
    default=DEFAULT_DICTIONARY,
    show_default=True,
    help="ArUco/AprilTag dictionary, or the path of an OpenCV dictionary .yml file.",
)
@click.option("--sheet", is_flag=True, help="Put several markers on one page.")
@_common
def marker(
    ids: tuple[str, ...],
    sizes: tuple[str, ...],
    dictionary: str,
    sheet: bool,
    output: str | None,
    paper: str,
    dpi: str | None,
    force: bool,
) -> None:
    """Print an ArUco marker (or a sheet of them) at exact size, with a 100 mm check ruler.

    The black square is exactly --size on paper when printed at 100 % / "actual size".
    """
    target = _need_output(output)
    id_list = _parse_ids(ids) or [0]
    size_list = [_parse_size(s) for s in _split(sizes)] or [DEFAULT_MARKER_SIZE_MM]
    if len(id_list) > 1 and not sheet:
        raise ConfigError(f"{len(id_list)} marker ids given: add --sheet to print them on one page")
    if len(size_list) not in (1, len(id_list)):
        raise ConfigError(
            f"give one --size for all markers or one per id ({len(id_list)} ids, "
            f"{len(size_list)} sizes)"
        )
    info = write_marker(
        target,
        ids=id_list,
        sizes_mm=size_list,
        dictionary=dictionary,
        paper=paper,
        dpi=_parse_dpi(dpi),
        force=force,
    )
    for name, shared in mat_ids(id_list).items():
        click.echo(
            f"note: id {', '.join(map(str, shared))} is also on the {name} measuring mat; "
            "measure photos of it with --marker-size so it is not read as part of a mat",
            err=True,
        )
    what = "marker" if len(id_list) == 1 else f"{len(id_list)} markers"
    _done(info.path, what)


@click.command("mat")
@click.option(
    "--dict",
    "dictionary",
    default=MAT_DICTIONARY,
    show_default=True,
    help="Dictionary of the mat's markers (ids 50-59 A4, 60-69 letter, 70-82 A3).",
)
@_common
def mat(dictionary: str, output: str | None, paper: str, dpi: str | None, force: bool) -> None:
    """Print a measuring mat: a frame of markers around a free middle, and a check ruler.

    `photoruler measure` recognises the mat from its marker ids and fits the plane to every
    visible marker corner, so no --marker-size is needed.
    """
    target = _need_output(output)
    info = write_mat(target, paper=paper, dictionary=dictionary, dpi=_parse_dpi(dpi), force=force)
    _done(info.path, f"{info.paper} mat")


@click.command("board")
@click.option(
    "--squares", default="7x5", show_default=True, metavar="COLSxROWS", help="Chessboard squares."
)
@click.option(
    "--square-size", default="30", show_default=True, metavar="LENGTH", help="Square side."
)
@click.option(
    "--marker-size", default="22", show_default=True, metavar="LENGTH", help="Marker side."
)
@click.option(
    "--dict",
    "dictionary",
    default=DEFAULT_DICTIONARY,
    show_default=True,
    help="Dictionary of the board's markers.",
)
@_common
def board(
    squares: str,
    square_size: str,
    marker_size: str,
    dictionary: str,
    output: str | None,
    paper: str,
    dpi: str | None,
    force: bool,
) -> None:
    """Print a ChArUco board at exact size (OpenCV's CharucoBoard layout), with a ruler."""
    target = _need_output(output)
    m = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", squares)
    if not m:
        raise ConfigError(f"cannot read --squares {squares!r}: use COLSxROWS, e.g. 7x5")
    info = write_board(
        target,
        squares=(int(m.group(1)), int(m.group(2))),
        square_mm=_parse_size(square_size, "square size"),
        marker_mm=_parse_size(marker_size, "marker size"),
        dictionary=dictionary,
        paper=paper,
        dpi=_parse_dpi(dpi),
        force=force,
    )
    _done(info.path, "ChArUco board")
