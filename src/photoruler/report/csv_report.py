"""CSV: one row per object, ImageJ-style columns (lengths in the chosen display units)."""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Iterable
from typing import Any

from ..config import UNITS_PER_MM
from ..files import write_atomic
from ..types import Measurement

MEASURES = (
    "length",
    "width",
    "feret_max",
    "feret_min",
    "equivalent_diameter",
    "perimeter",
)


def header(units: str = "mm") -> list[str]:
    """Column names."""
    cols = ["file", "object_id"]
    cols += [f"{k}_{units}" for k in MEASURES]
    cols += [f"area_{units}2", "angle_deg", "center_x_px", "center_y_px"]
    cols += [f"length_sigma_{units}", f"width_sigma_{units}", "touches_border", "flags", "warnings"]
    return cols


def rows(m: Measurement, *, units: str = "mm") -> list[list[Any]]:
    """One row per object of one measurement."""
    k = UNITS_PER_MM[units]
    out = []
    warn = " | ".join(m.warnings)
    for o in m.objects:
        vals = [getattr(o, f"{name}_mm") * k for name in MEASURES]
        row: list[Any] = [m.image, o.id]
        row += [round(v, 4) for v in vals]
        row += [round(o.area_mm2 * k * k, 3), round(o.angle_deg, 2)]
        row += [round(o.center_px[0], 2), round(o.center_px[1], 2)]
        if o.sigma_mm is not None:
            row += [round(o.sigma_mm.length_mm * k, 5), round(o.sigma_mm.width_mm * k, 5)]
        else:
            row += ["", ""]
        row += [int(o.touches_border), ";".join(o.flags), warn]
        out.append(row)
    return out


def to_csv(measurements: Iterable[Measurement], *, units: str = "mm") -> str:
    """CSV text for several measurements, with a header."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header(units))
    for m in measurements:
        w.writerows(rows(m, units=units))
    return buf.getvalue()


def write_csv(
    measurements: Iterable[Measurement],
    path: str | os.PathLike[str],
    *,
    units: str = "mm",
    force: bool = False,
) -> None:
    """Write the CSV file whole or not at all (see :func:`photoruler.files.write_atomic`);
    an existing file only with ``force``."""
    write_atomic(path, to_csv(measurements, units=units).encode("utf-8"), force=force)
