"""Real photos of printed boards: one marker as the reference, the others measured.

    python benchmarks/real_photos.py

For each photo in ../shared/data/real (skipped when absent), the largest marker is the
reference; the other markers' sides and the centre-to-centre distances (within a board) are
compared with the board's layout. Columns: median / max |error| % for plain OpenCV corners
(no refinement), OpenCV's SUBPIX, CONTOUR and APRILTAG refinements, and photoruler's
edge-line fit (the default); then how many of the centre distances from the reference to
the other markers lie within photoruler's 95 % interval (``photoruler.measure`` with the
reference as ``marker_id``: the plane's error bars, the part every object's size has from
the markers; see ``realdata.interval_check``). A second table measures the photos whose
camera's OpenCV calibration is supplied (the ``img_0x`` webcam's ``tutorial_camera_charuco.yml``)
as a user would, without it and with it as ``--calibration``: a real check of reading an
OpenCV calibration file and undistorting with it (``realdata.measured_errors``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from realdata import PHOTOS, evaluate, interval_check, measured_errors, real_root

METHODS = ("none", "subpix", "contour", "apriltag", "edges")


def real_table() -> list[str]:
    """Markdown table lines (or a note when the real photos are absent)."""
    root = real_root()
    if root is None:
        return ["(real photos not found: ../shared/data/real is absent)"]
    head = (
        "| photo | marker px | found | "
        + " | ".join("photoruler (edges)" if m == "edges" else f"OpenCV {m}" for m in METHODS)
        + " | truth in 95 % interval |"
    )
    lines = [
        "Real photos, one marker as reference: median / max |error| % of the other markers' sides and centre distances",
        "",
        head,
        "|---|---|---|" + "---|" * (len(METHODS) + 1),
    ]
    inside, total = 0, 0
    pooled: dict[str, list[float]] = {m: [] for m in METHODS}
    pooled60: dict[str, list[float]] = {m: [] for m in METHODS}
    for p in PHOTOS:
        cells = []
        px = 0.0
        found = ""
        for m in METHODS:
            r = evaluate(p, root, m)
            e = r.all_errors * 100
            if m == "edges":
                px, found = r.marker_px, f"{r.found}/{r.expected}"
            if len(e):
                cells.append(f"{np.median(e):.2f} / {np.max(e):.1f}")
                pooled[m].extend(e)
                if r.marker_px >= 60:
                    pooled60[m].extend(e)
            else:
                cells.append("—")
        check = interval_check(p, root)
        inside, total = inside + check.inside, total + len(check.z)
        cells.append(f"{check.inside}/{len(check.z)}" if len(check.z) else "—")
        lines.append(f"| {p.name} | {px:.0f} | {found} | " + " | ".join(cells) + " |")
    lines.append(
        "| **all, median** | | | "
        + " | ".join(f"{np.median(pooled[m]):.2f}" for m in METHODS)
        + f" | {inside}/{total} ({100 * inside / max(total, 1):.0f} %) |"
    )
    lines.append(
        "| **markers ≥ 60 px, median** | | | "
        + " | ".join(f"{np.median(pooled60[m]):.2f}" if pooled60[m] else "—" for m in METHODS)
        + " | |"
    )
    return lines


def calibration_table() -> list[str]:
    """Markdown table lines: the photos whose camera's OpenCV calibration is supplied,
    measured as a user would without it and with it (``--calibration FILE``)."""
    root = real_root()
    if root is None:
        return ["(real photos not found: ../shared/data/real is absent)"]
    lines = [
        "Real photos with their camera's OpenCV calibration (`--calibration "
        "tutorial_camera_charuco.yml`): median / max |error| % of the other markers' sides "
        "and centre distances, measured as a user would (the largest marker as --marker-id)",
        "",
        "| photo | without (lens fitted where significant) | with the calibration |",
        "|---|---|---|",
    ]
    pooled: dict[bool, list[float]] = {False: [], True: []}
    for p in PHOTOS:
        if p.calibration is None:
            continue
        cells = []
        for calibrated in (False, True):
            e = measured_errors(p, root, calibrated=calibrated) * 100
            pooled[calibrated].extend(e)
            cells.append(f"{np.median(e):.2f} / {np.max(e):.1f}" if len(e) else "—")
        lines.append(f"| {p.name} | " + " | ".join(cells) + " |")
    lines.append(
        "| **all, median / max** | "
        + " | ".join(f"{np.median(pooled[c]):.2f} / {np.max(pooled[c]):.1f}" for c in (False, True))
        + " |"
    )
    return lines


if __name__ == "__main__":
    print("\n".join(real_table()))
    print()
    print("\n".join(calibration_table()))
