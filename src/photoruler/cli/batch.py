"""The batch and outline options of ``photoruler measure`` (the work is in photoruler.batch).

Batch mode starts when ``measure`` gets several inputs, a folder, a glob, a URL, ``--out``
or ``--dask``. Exit codes of a batch: 0 every photo measured, 1 some failed (see
OUT/failures.csv), 2 a usage error (nothing measured), 130 interrupted (finished photos
are kept; rerun with ``--resume``).
"""

from __future__ import annotations

import os
from typing import Any

import click

from ..config import MeasureOptions
from ..errors import ConfigError
from ..types import Measurement


def batch_options(fn: Any) -> Any:
    """Add the batch options (--out, --recursive, --jobs, ...) and the outline options."""
    opts = [
        click.option(
            "--out",
            "out_dir",
            metavar="DIR",
            default=None,
            help="Batch: write measurements.csv, measurements.jsonl, failures.csv (and "
            "annotated/, outlines/, fit-test/) into this folder.",
        ),
        click.option(
            "-r", "--recursive", is_flag=True, help="Batch: also measure photos in sub-folders."
        ),
        click.option(
            "-j",
            "--jobs",
            type=int,
            default=1,
            show_default=True,
            metavar="N",
            help="Batch: photos measured in parallel, one CPU core each (0: all cores).",
        ),
        click.option(
            "--resume",
            is_flag=True,
            help="Batch: skip photos an interrupted run into --out finished.",
        ),
        click.option("-q", "--quiet", is_flag=True, help="Batch: no progress bar or summary."),
        click.option(
            "--dask",
            "dask_address",
            metavar="ADDRESS",
            default=None,
            help="Batch: run on an existing Dask cluster, e.g. tcp://scheduler:8786 "
            '(pip install "photoruler[dask]").',
        ),
        click.option(
            "--svg",
            "svg_path",
            metavar="[FILE]",
            is_flag=False,
            flag_value="",
            default=None,
            help="Write the outlines as SVG at true size (mm); in a batch, one per photo "
            "in OUT/outlines/.",
        ),
        click.option(
            "--dxf",
            "dxf_path",
            metavar="[FILE]",
            is_flag=False,
            flag_value="",
            default=None,
            help="Write the outlines as DXF (mm, one layer per object); in a batch, one per "
            "photo in OUT/outlines/.",
        ),
        click.option(
            "--fit-test",
            "fit_test_path",
            metavar="[FILE]",
            is_flag=False,
            flag_value="",
            default=None,
            help="Write a PDF with the outlines at 1:1 (tiled, with a 100 mm check bar); in a "
            "batch, one per photo in OUT/fit-test/.",
        ),
        click.option(
            "--paper",
            type=click.Choice(["A4", "Letter"], case_sensitive=False),
            default="A4",
            show_default=True,
            help="Paper of the --fit-test PDF.",
        ),
        click.option(
            "--simplify",
            "simplify_mm",
            type=float,
            default=None,
            metavar="MM",
            help="Simplify outlines to this tolerance in mm, e.g. 0.2.",
        ),
        click.option(
            "--offset",
            "offset_mm",
            type=float,
            default=0.0,
            metavar="MM",
            help="Grow outlines outward by this clearance in mm (round corners), e.g. 2.",
        ),
        click.option(
            "--smooth", is_flag=True, help="Smooth outlines (rounds off pixel noise, 0.5 mm)."
        ),
    ]
    for o in reversed(opts):
        fn = o(fn)
    return fn


BATCH_KEYS = (
    "out_dir",
    "recursive",
    "jobs",
    "resume",
    "quiet",
    "dask_address",
    "svg_path",
    "dxf_path",
    "fit_test_path",
    "paper",
    "simplify_mm",
    "offset_mm",
    "smooth",
)


def _looks_like_many(path: str) -> bool:
    return "://" in path or any(ch in path for ch in "*?[") or os.path.isdir(path)


def is_batch(images: tuple[str, ...], batch_opts: dict[str, Any]) -> bool:
    """Whether ``measure`` runs as a batch."""
    return (
        len(images) != 1
        or _looks_like_many(images[0])
        or batch_opts.get("out_dir") is not None
        or batch_opts.get("dask_address") is not None
    )


def outline_kwargs(batch_opts: dict[str, Any]) -> dict[str, Any]:
    """The outline options for outlines.write_svg / write_dxf / fit_test.write_fit_test."""
    return {
        "simplify_mm": batch_opts.get("simplify_mm"),
        "offset_mm": batch_opts.get("offset_mm") or 0.0,
        "smooth": bool(batch_opts.get("smooth")),
    }


def check_single_outputs(
    batch_opts: dict[str, Any], force: bool, *, annotate: str | None = None
) -> None:
    """Single photo: --svg/--dxf/--fit-test/--annotate need a FILE; refuse existing files."""
    from ..files import check_writable
    from ..report.outlines import validate_outline_options

    validate_outline_options(**outline_kwargs(batch_opts))
    if annotate == "":
        raise ConfigError(
            "--annotate needs a file name for a single photo, e.g. --annotate out.jpg"
        )
    for key, opt in (("svg_path", "--svg"), ("dxf_path", "--dxf"), ("fit_test_path", "--fit-test")):
        path = batch_opts.get(key)
        if path == "":
            ext = {"--svg": "svg", "--dxf": "dxf", "--fit-test": "pdf"}[opt]
            raise ConfigError(
                f"{opt} needs a file name for a single photo, e.g. {opt} outlines.{ext}"
            )
        if path:
            check_writable(path, force=force)
    for key, opt in (("recursive", "--recursive"), ("resume", "--resume")):
        if batch_opts.get(key):
            raise ConfigError(f"{opt} is a batch option: give --out DIR")


def write_single_outputs(m: Measurement, batch_opts: dict[str, Any], force: bool) -> None:
    """Single photo: write the requested SVG, DXF and fit-test PDF."""
    from ..report.outlines import write_dxf, write_svg

    kw = outline_kwargs(batch_opts)
    if batch_opts.get("svg_path"):
        write_svg(m, batch_opts["svg_path"], force=force, **kw)
    if batch_opts.get("dxf_path"):
        write_dxf(m, batch_opts["dxf_path"], force=force, **kw)
    if batch_opts.get("fit_test_path"):
        from ..report.fit_test import write_fit_test

        paper = batch_opts.get("paper") or "A4"
        write_fit_test(m, batch_opts["fit_test_path"], paper=paper, force=force, **kw)


def run_batch_command(
    images: tuple[str, ...],
    options: MeasureOptions,
    batch_opts: dict[str, Any],
    *,
    force: bool,
    units: str = "mm",
    annotate: str | None = None,
    csv_path: str | None = None,
    as_json: bool = False,
) -> int:
    """Run ``measure`` as a batch; return the exit code (0, 1 or 130)."""
    from ..batch import format_summary, keep_freed_memory, run_batch

    out = batch_opts.get("out_dir")
    if not out:
        raise ConfigError(
            "several photos (a folder, a glob or a URL) need an output folder: add --out DIR"
        )
    if as_json:
        raise ConfigError("--json is for one photo; a batch writes OUT/measurements.jsonl")
    if csv_path:
        raise ConfigError("--csv is for one photo; a batch writes OUT/measurements.csv")
    for key, opt in (("svg_path", "--svg"), ("dxf_path", "--dxf"), ("fit_test_path", "--fit-test")):
        if batch_opts.get(key):
            raise ConfigError(
                f"in a batch, {opt} takes no file name: the files go to {out}/ per photo"
            )
    if annotate:
        raise ConfigError(
            f"in a batch, --annotate takes no file name: annotated photos go to {out}/annotated/"
        )
    quiet = bool(batch_opts.get("quiet"))
    keep_freed_memory()  # this process measures too with --jobs 1
    summary = run_batch(
        list(images),
        out,
        options=options,
        jobs=int(batch_opts.get("jobs", 1)),
        recursive=bool(batch_opts.get("recursive")),
        resume=bool(batch_opts.get("resume")),
        force=force,
        annotate=annotate is not None,
        svg=batch_opts.get("svg_path") is not None,
        dxf=batch_opts.get("dxf_path") is not None,
        fit_test=batch_opts.get("fit_test_path") is not None,
        paper=batch_opts.get("paper") or "A4",
        units=units,
        quiet=quiet,
        dask_address=batch_opts.get("dask_address"),
        **outline_kwargs(batch_opts),
    )
    if not quiet or summary.interrupted:
        click.echo(format_summary(summary), err=True)
    return summary.exit_code
