"""``photoruler calibrate``: a camera profile from photos of a printed ChArUco board."""

from __future__ import annotations

import glob
import os
import re

import click

from ..errors import ConfigError


@click.command()
@click.argument("photos", nargs=-1, required=True)
@click.option(
    "--board",
    type=click.Choice(["charuco"]),
    default="charuco",
    show_default=True,
    help="Calibration target.",
)
@click.option(
    "--squares",
    default="7x5",
    show_default=True,
    metavar="COLSxROWS",
    help="Chessboard squares of the board.",
)
@click.option(
    "--square-size",
    default="30",
    show_default=True,
    metavar="LENGTH",
    help="Square side (mm, or 3cm, 1.2in).",
)
@click.option(
    "--marker-size", default="22", show_default=True, metavar="LENGTH", help="Marker side."
)
@click.option(
    "--dict",
    "dictionary",
    default="DICT_5X5_50",
    show_default=True,
    help="Dictionary of the board's markers.",
)
@click.option(
    "--name",
    default=None,
    help="Save the result as a named profile (use it with measure --camera NAME).",
)
@click.option(
    "-o",
    "--output",
    default=None,
    metavar="FILE",
    help="Also write the profile to this file: JSON, or OpenCV's YAML or XML for a .yml, "
    ".yaml or .xml name (what OpenCV's calibration samples write).",
)
@click.option("--force", is_flag=True, help="Replace an existing profile or file.")
def calibrate(
    photos: tuple[str, ...],
    board: str,
    squares: str,
    square_size: str,
    marker_size: str,
    dictionary: str,
    name: str | None,
    output: str | None,
    force: bool,
) -> None:
    """Compute a camera's matrix and lens distortion from 10-20 photos of a ChArUco board.

    Print the board with 'photoruler board' (same --squares, --square-size, --marker-size,
    --dict), photograph it from many angles filling much of the frame, then:

    \b
      photoruler calibrate photos/*.jpg --name pixel7
      photoruler measure photo.jpg --marker-size 50 --camera pixel7
    """
    import json

    from rich.console import Console
    from rich.table import Table

    from ..calibrate import calibrate_photos
    from ..config import parse_length_mm
    from ..files import check_writable, write_atomic
    from ..io import load_image
    from ..profiles import camera_to_dict, save_profile, write_opencv_file

    m = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", squares)
    if not m:
        raise ConfigError(f"cannot read --squares {squares!r}: use COLSxROWS, e.g. 7x5")
    if output:
        check_writable(output, force=force)
    files: list[str] = []
    for p in photos:
        hits = sorted(glob.glob(p)) if any(c in p for c in "*?[") else [p]
        files.extend(hits)
    if not files:
        raise ConfigError("no calibration photos matched")
    res = calibrate_photos(
        [load_image(f) for f in files],
        names=[os.path.basename(f) for f in files],
        squares=(int(m.group(1)), int(m.group(2))),
        square_mm=parse_length_mm(square_size),
        marker_mm=parse_length_mm(marker_size),
        dictionary=dictionary,
        name=name,
    )
    console = Console(highlight=False)
    t = Table(show_edge=False, header_style="bold")
    for col in ("photo", "corners", "RMS px", "note"):
        t.add_column(col)
    for v in res.views:
        t.add_row(v.name, str(v.corners), "—" if v.rms_px is None else f"{v.rms_px:.3f}", v.note)
    console.print(t)
    cam = res.camera
    console.print(
        f"RMS reprojection error {res.rms_px:.3f} px over {sum(v.rms_px is not None for v in res.views)} views; "
        f"fx {cam.focal_px:.1f} px, fy {cam.focal_px * cam.aspect:.1f} px, principal point "
        f"({cam.principal_px[0]:.1f}, {cam.principal_px[1]:.1f}), distortion "
        + " ".join(f"{d:+.4f}" for d in cam.distortion)
    )
    if name:
        path = save_profile(cam, name, rms_px=res.rms_px, force=force)
        console.print(f"saved camera profile {name!r} to {path}")
    if output:
        if output.lower().endswith((".yml", ".yaml", ".xml")):
            write_opencv_file(cam, output, rms_px=res.rms_px, force=force)
        else:
            data = json.dumps(camera_to_dict(cam, rms_px=res.rms_px), indent=2)
            write_atomic(output, data.encode("utf-8"), force=force)
        console.print(f"wrote {output}")
