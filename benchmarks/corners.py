"""Synthetic corner accuracy of every corner-refinement method, against exact truth.

    python benchmarks/corners.py [--seeds N] [--methods none,apriltag,edges,model]

Each category renders ``N`` seeded scenes with :func:`photoruler.synth.random_scene` and
compares the detected corners of the reference marker with ``truth.markers[0].corners_px``.
Besides the generator's own categories there are two made from ``small_marker`` scenes:
``tiny`` (the image shrunk 3x with area averaging, then JPEG quality 80: markers 20-30 px,
like the 640x480 webcam photos) and ``tiny_blur`` (shrunk 2.5x, extra blur sigma 0.8 px,
JPEG 70), and ``flat+srgb`` and ``small_marker+srgb``, rendered with ``tone_curve="srgb"``
(light blurred, then encoded, as a camera does). photoruler's own methods (``edges``,
``model``) come with the photo's edge shrink undone, as the pipeline takes them
(``photoruler.markers.undo_edge_shrink``, measured on the marker's border; OpenCV's corners
are left as they are). Columns: mean / max corner error in px, the
mean side bias in % of the side (negative = the marker comes out too small), and the mean
time per image of detection plus refinement in ms.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, replace
from functools import lru_cache

import cv2
import numpy as np

METHODS = ("none", "subpix", "contour", "apriltag", "edges", "model")
CATEGORIES = (
    "flat",
    "tilt_steep",
    "small_marker",
    "lens",
    "tiny",
    "tiny_blur",
    "flat+srgb",
    "small_marker+srgb",
)
_DERIVED = {"tiny": (3.0, 0.0, 80), "tiny_blur": (2.5, 0.8, 70)}  # factor, blur, JPEG


@dataclass(frozen=True)
class Case:
    """One synthetic image with the true corners of its marker."""

    image: np.ndarray
    dictionary: str
    marker_id: int
    corners_px: np.ndarray  # (4, 2) TL, TR, BR, BL

    @property
    def side_px(self) -> float:
        """Mean true side in px."""
        c = self.corners_px
        return float(np.mean(np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1)))


@lru_cache(maxsize=128)
def synthetic_case(seed: int, category: str) -> Case:
    """The rendered scene ``(seed, category)`` (see module doc for the derived categories)."""
    from photoruler.synth import random_scene, render

    base, _, tone = category.partition("+")
    base = "small_marker" if base in _DERIVED else base
    scene = random_scene(seed, base)
    if tone:  # rendered as a camera does: the light blurred, then encoded
        scene = replace(scene, tone_curve=tone)
    image, truth = render(scene)
    image = np.asarray(image)
    m = truth.markers[0]
    corners = np.asarray(m.corners_px, dtype=np.float64)
    if category in _DERIVED:
        factor, blur, quality = _DERIVED[category]
        h, w = image.shape[:2]
        size = (round(w / factor), round(h / factor))
        image = np.asarray(cv2.resize(image, size, interpolation=cv2.INTER_AREA))
        fx, fy = w / size[0], h / size[1]
        corners = (corners + 0.5) / np.array([fx, fy]) - 0.5
        if blur > 0:
            image = np.asarray(cv2.GaussianBlur(image, (0, 0), blur))
        ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
        assert ok
        image = np.asarray(cv2.imdecode(buf, cv2.IMREAD_UNCHANGED))
    image.setflags(write=False)
    return Case(image, m.dictionary, int(m.id), corners)


@dataclass(frozen=True)
class CornerStats:
    """Corner errors of one method on one category."""

    errors_px: np.ndarray  # (n_found, 4) per-corner error
    side_bias: np.ndarray  # (n_found,) relative side error
    missed: int
    ms: float  # mean time per image

    @property
    def mean_px(self) -> float:
        """Mean corner error, px."""
        return float(self.errors_px.mean()) if self.errors_px.size else float("nan")

    @property
    def max_px(self) -> float:
        """Largest corner error, px."""
        return float(self.errors_px.max()) if self.errors_px.size else float("nan")


def corner_stats(method: str, category: str, seeds: range) -> CornerStats:
    """Detect the marker of every seed's image with ``method`` and compare with the truth."""
    from photoruler.markers import detect_markers, undo_edge_shrink

    errs, bias, missed, times = [], [], 0, []
    for seed in seeds:
        case = synthetic_case(seed, category)
        t0 = time.perf_counter()
        dets = detect_markers(case.image, dictionary=case.dictionary, refinement=method)
        dets, _ = undo_edge_shrink(case.image, dets)
        times.append(time.perf_counter() - t0)
        found = [d for d in dets if d.id == case.marker_id]
        if not found:
            missed += 1
            continue
        c = found[0].corners_px
        errs.append(np.linalg.norm(c - case.corners_px, axis=1))
        side = float(np.mean(np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1)))
        bias.append(side / case.side_px - 1.0)
    return CornerStats(
        np.array(errs).reshape(-1, 4), np.array(bias), missed, 1000 * float(np.mean(times))
    )


def corner_table(seeds: int = 6, methods: tuple[str, ...] = METHODS) -> list[str]:
    """Markdown table lines: one row per category, one column per method."""
    lines = [
        f"Synthetic corner error ({seeds} seeds per category): "
        "mean / max px, side bias %, ms per image",
        "",
        "| category | marker px | " + " | ".join(methods) + " |",
        "|---|---|" + "---|" * len(methods),
    ]
    for cat in CATEGORIES:
        px = [synthetic_case(s, cat).side_px for s in range(seeds)]
        cells = []
        for m in methods:
            st = corner_stats(m, cat, range(seeds))
            miss = f" ({st.missed} missed)" if st.missed else ""
            cells.append(
                f"{st.mean_px:.3f} / {st.max_px:.3f}, {100 * np.mean(st.side_bias):+.2f} %, "
                f"{st.ms:.0f} ms{miss}"
            )
        lines.append(f"| {cat} | {min(px):.0f}-{max(px):.0f} | " + " | ".join(cells) + " |")
    return lines


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--methods", default=",".join(METHODS))
    a = ap.parse_args()
    print("\n".join(corner_table(a.seeds, tuple(a.methods.split(",")))))
