"""``photoruler measure``: one photo to a table, JSON, CSV, annotated image (batch: see batch.py)."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import click

from ..config import (
    DEFAULT_DICTIONARY,
    DEFAULT_MAX_PIXELS,
    UNITS_PER_MM,
    MeasureOptions,
    bare_number,
    parse_heights,
    parse_length_mm,
)
from ..errors import (
    NO_OBJECT_WARNING,
    ConfigError,
    MarkerNotFoundError,
    NoObjectError,
)
from ..files import check_writable, write_atomic
from ..types import Measurement
from .batch import (
    batch_options,
    check_single_outputs,
    is_batch,
    run_batch_command,
    write_single_outputs,
)

REFINEMENTS = ("edges", "model", "apriltag", "subpix", "contour", "none")


def marker_options(fn: Any) -> Any:
    """Options shared by every command that detects markers."""
    opts = [
        click.option(
            "--marker-size",
            "marker_size",
            metavar="SIZE",
            help="Outer side of the marker's black square: 50 (mm), 5cm, 2in. "
            "Not needed for a printed photoruler mat.",
        ),
        click.option(
            "--dict",
            "dictionary",
            metavar="NAME",
            default=None,
            help=f"Marker dictionary (default {DEFAULT_DICTIONARY}), e.g. DICT_4X4_50, "
            "DICT_APRILTAG_36H11, or an OpenCV dictionary .yml file.",
        ),
        click.option(
            "--marker-id",
            type=int,
            default=None,
            help="Only this marker defines the plane; others are measured.",
        ),
        click.option("--inverted", is_flag=True, help="Also find white-on-black markers."),
        click.option(
            "--corners",
            "corners",
            type=click.Choice(REFINEMENTS),
            default="edges",
            show_default=True,
            help="Marker corner refinement.",
        ),
        click.option(
            "--max-pixels",
            type=int,
            default=DEFAULT_MAX_PIXELS,
            show_default=True,
            help="Refuse images with more pixels than this.",
        ),
        click.option(
            "--object-height",
            metavar="HEIGHT",
            default=None,
            help="Object height for the footprint correction: 25 (mm), 1in, or per id 0:25,2:8.",
        ),
    ]
    for o in reversed(opts):
        fn = o(fn)
    return fn


def build_options(
    *,
    marker_size: str | None,
    dictionary: str | None,
    marker_id: int | None,
    inverted: bool,
    corners: str,
    max_pixels: int,
    object_height: str | None,
    camera: object | None = None,
    fit_lens: bool = True,
    tone_correction: bool = True,
) -> MeasureOptions:
    """MeasureOptions from the shared command-line options."""
    size = parse_length_mm(marker_size) if marker_size is not None else None
    if dictionary is None:
        if size is None:
            from ..layouts import MAT_DICTIONARY

            dictionary = MAT_DICTIONARY
        else:
            dictionary = DEFAULT_DICTIONARY
    from ..layouts import canonical_dictionary_name

    canonical_dictionary_name(dictionary)  # validates, one-line error if unknown
    return MeasureOptions(
        marker_size_mm=size,
        dictionary=dictionary,
        marker_id=marker_id,
        inverted=inverted,
        corner_refinement=corners,
        max_pixels=max_pixels,
        object_height_mm=parse_heights(object_height),
        camera=camera,
        fit_lens=fit_lens,
        tone_correction=tone_correction,
    )


# the sizes a marker's side and an object's height plausibly have (mm): a number without its
# unit beside --units cm or in is refused where it is plausible in that unit too
_PLAUSIBLE_MM = {"--marker-size": (5.0, 500.0), "--object-height": (0.2, 300.0)}


def _refuse_bare_lengths(units: str, marker_size: str | None, object_height: str | None) -> None:
    """Raise ConfigError for a length without its unit beside ``--units cm`` or ``in`` that
    reads plausibly in either: the number is mm (``--units`` only sets how sizes are shown),
    and ``--marker-size 6 --units cm`` would take a 6 mm marker and read everything ten times
    too small. One plausible as mm only (``--marker-size 50 --units in``) stands as mm."""
    given = [("--marker-size", marker_size)] if marker_size is not None else []
    if object_height is not None:
        given += [
            ("--object-height", part.split(":")[-1]) for part in str(object_height).split(",")
        ]
    for opt, text in given:
        if not bare_number(text):
            continue
        value = float(text)
        lo, hi = _PLAUSIBLE_MM[opt]
        in_units = value / UNITS_PER_MM[units]
        if value > 0 and lo <= in_units <= hi:
            raise ConfigError(
                f"{opt} {text.strip()} has no unit, and a number alone is mm (--units {units} "
                f"only sets how sizes are shown): write {text.strip()}{units}, or "
                f"{text.strip()}mm if you meant mm"
            )


def print_table(m: Measurement, units: str) -> None:
    """The human-readable result on the terminal."""
    from rich.console import Console
    from rich.table import Table

    k = UNITS_PER_MM[units]
    nd = 1 if units == "mm" else (2 if units == "cm" else 3)
    console = Console(highlight=False, soft_wrap=True)
    name = os.path.basename(m.image)
    ref = [mk for mk in m.markers if mk.reference]
    how = (
        f"mat {m.plane.board}, {m.plane.points_used} corners"
        if m.plane.method == "board"
        else f"{len(ref)} marker(s) {', '.join(str(r.id) for r in ref)}"
    )
    console.print(
        f"[bold]{name}[/bold]  {m.image_size_px[0]}x{m.image_size_px[1]} px  "
        f"plane from {how}, {m.plane.mm_per_px:.3f} mm/px at the marker"
    )
    t = Table(show_edge=False, header_style="bold")
    for col in (
        "id",
        f"length {units}",
        f"width {units}",
        "±95 %",
        f"area {units}²",
        "angle °",
        "notes",
    ):
        if col == "notes":  # each flag whole, its comma too (rich wraps after it), not cut
            flag_px = max((len(f) + 1 for o in m.objects for f in o.flags), default=0)
            t.add_column(col, justify="left", min_width=max(len(col), flag_px))
        else:
            t.add_column(col, justify="right")
    for o in m.objects:
        pm = ""
        if o.sigma_mm is not None:
            pm = f"{1.96 * o.sigma_mm.length_mm * k:.{nd}f} / {1.96 * o.sigma_mm.width_mm * k:.{nd}f}"
        t.add_row(
            str(o.id),
            f"{o.length_mm * k:.{nd}f}",
            f"{o.width_mm * k:.{nd}f}",
            pm,
            f"{o.area_mm2 * k * k:.{max(0, nd - 1)}f}",
            f"{o.angle_deg:.1f}",
            ", ".join(o.flags),
        )
    if m.objects:
        console.print(t)
    others = [mk for mk in m.markers if not mk.reference]
    for mk in others:
        sides = mk.sides_mm * k
        console.print(
            f"marker {mk.id}: sides {' '.join(f'{s:.{nd}f}' for s in sides)} {units}, "
            f"centre ({mk.center_mm[0] * k:.{nd}f}, {mk.center_mm[1] * k:.{nd}f}) {units}"
        )
    print_warnings(m)


def print_warnings(m: Measurement) -> None:
    """Warnings go to stderr, so stdout stays clean for --json. An empty sheet's warning is
    left to the error line that ends the command (exit 5), which says the same."""
    for w in m.warnings:
        if w != NO_OBJECT_WARNING:
            click.secho(f"warning: {w}", fg="yellow", err=True)


@click.command()
@click.argument("images", nargs=-1, required=True)
@marker_options
@click.option(
    "--units",
    type=click.Choice(list(UNITS_PER_MM)),
    default="mm",
    show_default=True,
    help="Display units (JSON is always mm).",
)
@click.option("--json", "as_json", is_flag=True, help="Print the JSON document on stdout.")
@click.option("--csv", "csv_path", metavar="FILE", help="Write one CSV row per object.")
@click.option(
    "--annotate",
    "annotate_path",
    metavar="[FILE]",
    is_flag=False,
    flag_value="",
    default=None,
    help="Write the photo with outlines and sizes drawn; in a batch, one per photo in "
    "OUT/annotated/.",
)
@click.option("--force", is_flag=True, help="Overwrite existing output files.")
@click.option(
    "--camera",
    "camera_name",
    metavar="NAME",
    default=None,
    help="A saved camera profile (photoruler calibrate).",
)
@click.option(
    "--calibration",
    "calibration_file",
    metavar="FILE",
    default=None,
    help="A camera calibration file: photoruler's JSON, OpenCV's YAML or XML "
    "(camera_matrix and distortion_coefficients, as cv::FileStorage and OpenCV's "
    "calibration samples write them) or a ROS camera_info YAML.",
)
@click.option(
    "--lens-fit/--no-lens-fit",
    "lens_fit",
    default=True,
    show_default=True,
    help="Without a camera profile, fit the lens's barrel distortion to the sheet's "
    "straight edges where they show, else to the markers' sides "
    '(the JSON\'s "lens" block says what was found).',
)
@click.option(
    "--tone-correction/--no-tone-correction",
    "tone_correction",
    default=True,
    show_default=True,
    help="Measure on the markers how far the photo's dark areas shrink at their edges "
    "(a camera's tone curve) and correct the markers and the outlines for it "
    '(the JSON\'s plane "edge_shrink" says what was found).',
)
@batch_options
def measure(
    images: tuple[str, ...],
    marker_size: str | None,
    dictionary: str | None,
    marker_id: int | None,
    inverted: bool,
    corners: str,
    max_pixels: int,
    object_height: str | None,
    units: str,
    as_json: bool,
    csv_path: str | None,
    annotate_path: str | None,
    force: bool,
    camera_name: str | None,
    calibration_file: str | None,
    lens_fit: bool,
    tone_correction: bool,
    **batch_opts: Any,
) -> int | None:
    """Measure the objects in photo(s).

    \b
    Examples:
      photoruler measure photo.jpg --marker-size 50
      photoruler measure photo.jpg --marker-size 2in --dict DICT_4X4_50 --units in
      photoruler measure photo.jpg --marker-size 50 --json > result.json
      cat photo.jpg | photoruler measure - --marker-size 50 --json
      photoruler measure photo.jpg --marker-size 50 --annotate out.jpg --csv out.csv
      photoruler measure photo.jpg --marker-size 50 --svg o.svg --dxf o.dxf --offset 2
      photoruler measure photos/ 'more/*.jpg' -r --marker-size 50 --out results/ --jobs 4

    \b
    A batch (several photos, a folder, a glob, a URL, or --out) writes OUT/measurements.csv,
    OUT/measurements.jsonl and OUT/failures.csv; a bad file never stops it. Exit code 0:
    all measured; 1: some failed; 130: interrupted (rerun with --resume).
    """
    from ..io import load_image
    from ..pipeline import measure_image

    camera = None
    if camera_name or calibration_file:
        from ..profiles import load_camera

        camera = load_camera(name=camera_name, path=calibration_file)
    if units != "mm":  # a bare number is mm whatever --units shows: never guessed
        _refuse_bare_lengths(units, marker_size, object_height)
    opts = build_options(
        marker_size=marker_size,
        dictionary=dictionary,
        marker_id=marker_id,
        inverted=inverted,
        corners=corners,
        max_pixels=max_pixels,
        object_height=object_height,
        camera=camera,
        fit_lens=lens_fit,
        tone_correction=tone_correction,
    )
    batch = is_batch(images, batch_opts)
    if batch and "-" in images:
        raise ConfigError("- (the photo on standard input) is for one photo, without --out")
    if batch:
        return run_batch_command(
            images,
            opts,
            batch_opts,
            force=force,
            units=units,
            annotate=annotate_path,
            csv_path=csv_path,
            as_json=as_json,
        )
    check_single_outputs(batch_opts, force, annotate=annotate_path)
    for p in (csv_path, annotate_path):
        if p:
            check_writable(p, force=force)
    if annotate_path:
        annotated_format(annotate_path)
    if images[0] == "-":  # piped in: cat photo.jpg | photoruler measure - ...
        from ..io import decode_image

        loaded = decode_image(sys.stdin.buffer.read(), source="<stdin>", max_pixels=opts.max_pixels)
    else:  # decoded once, drawn on below
        loaded = load_image(images[0], max_pixels=opts.max_pixels)
    try:
        m = measure_image(loaded, opts)
    except MarkerNotFoundError:
        if opts.marker_size_mm is None and dictionary is None:
            raise ConfigError(
                f"no photoruler mat in {os.path.basename(images[0])}; for a single marker give "
                "its size, e.g. --marker-size 50"
            ) from None
        raise
    if opts.marker_size_mm is None and m.plane.method != "board":
        raise ConfigError(
            "no printed mat recognised: give the marker's size with --marker-size (e.g. --marker-size 50)"
        )
    if as_json:
        from ..report.json_report import dumps

        click.echo(dumps(m))
        print_warnings(m)
    else:
        print_table(m, units)
    if csv_path:
        from ..report.csv_report import write_csv

        write_csv([m], csv_path, units=units, force=force)
    if annotate_path:
        write_annotated(m, annotate_path, units=units, pixels=loaded.pixels, force=force)
    write_single_outputs(m, batch_opts, force)
    if not m.objects:
        raise NoObjectError(f"{NO_OBJECT_WARNING} in {os.path.basename(m.image)}")
    return None


def write_annotated(
    m: Measurement,
    path: str,
    *,
    units: str = "mm",
    pixels: Any | None = None,
    force: bool = False,
) -> None:
    """Draw and save the annotated photo (format from the file name).

    ``pixels`` is the decoded photo; without it the photo is read again from ``m.image``.
    """
    import cv2

    from ..io import load_image
    from ..report.annotate import annotate

    ext = annotated_format(path)
    img = annotate(pixels if pixels is not None else load_image(m.image).pixels, m, units=units)
    ok, buf = cv2.imencode(
        ext, img, [cv2.IMWRITE_JPEG_QUALITY, 92] if ext in (".jpg", ".jpeg") else []
    )
    if not ok:
        raise ConfigError(f"cannot write an image as {ext!r}: use .jpg or .png")
    write_atomic(path, buf.tobytes(), force=force)


def annotated_format(path: str) -> str:
    """The image format (a suffix such as ".jpg") an annotated photo is saved in: the file
    name's, or JPEG for a name without one. Raises ConfigError for a suffix OpenCV writes
    no image as (``--annotate out.csv``), before anything is measured."""
    import cv2

    ext = Path(path).suffix.lower() or ".jpg"
    if not cv2.haveImageWriter(f"x{ext}"):
        raise ConfigError(f"cannot write an annotated image as {ext!r} ({path}): use .jpg or .png")
    return ext
