"""How far a photo's dark squares shrink at their edges, measured on the markers themselves.

    python benchmarks/edge_response.py              # synthesized scenes and the real photos
    python benchmarks/edge_response.py --seeds 10

photoruler places a marker's sides, and an object's outline, at an edge's 50 % level. A camera
that blurs light and then encodes it (a tone curve, sRGB) puts that level on the dark side of
the true edge, so dark squares read small; the synthesizer's default photos blur the encoded
levels and do not (``Scene.tone_curve``). A marker can show which a photo does: its black
border is exactly one module wide, so where a white cell adjoins it, the border's inner edge
lies one module inside the outer one. If dark areas shrink by ``d`` px at every edge, the
corners (from the outer edges) make the marker ``2 d`` px small and its module ``2 d / n``
small (``n`` modules across), while the border measures ``2 d`` less than a module:
``d = (module - border) / (2 - 2 / n)``.

The measurement is photoruler's own (``photoruler.markers.border_shrink_px`` per marker,
``undo_edge_shrink`` over a photo's markers, which also corrects them where the shrink is
significant): each inner edge next to a white cell and each outer edge is a 50 % crossing
along profiles in the marker's module frame (through the homography of its refined
corners), the levels the medians 0.4-0.6 module either side. Columns: the photo's ``d`` in
px (positive: dark areas shrink; a white-on-black marker's border grows by it), the size
error it makes of the largest marker, ``-2 d / side`` in %, and for the synthesized scenes
that marker's true size error as detected and after the correction (for the real photos
their truth is the layout: see benchmarks/real_photos.py).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from photoruler.types import MarkerDetection


def photo_shrink(
    image: np.ndarray, dictionary: str, inverted: bool = False
) -> tuple[float, float, list[MarkerDetection], list[MarkerDetection]]:
    """The photo's dark-area shrink ``d`` (px, ``photoruler.markers.undo_edge_shrink``:
    the median over its largest markers), the size error it makes of the largest marker,
    ``-2 d / side`` in %, and the markers as detected and as corrected (the same where the
    shrink is not significant)."""
    from photoruler.markers import detect_markers, undo_edge_shrink

    dets = detect_markers(image, dictionary=dictionary, inverted=inverted)
    fixed, shrink = undo_edge_shrink(image, dets, dictionary=dictionary)
    if shrink is None:
        return float("nan"), float("nan"), dets, fixed
    side = max(d.side_px for d in dets)
    return shrink.shrink_px, -200.0 * shrink.shrink_px / side, dets, fixed


def main() -> None:
    """Command-line entry."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=8)
    args = ap.parse_args()
    from photoruler.synth import random_scene, render

    print(
        "| photos | d px | size error from d % | true marker size error % | "
        "after the correction % |"
    )
    print("|---|---|---|---|---|")
    for cat in ("flat", "small_marker"):
        for tone in (None, "srgb"):
            d_all, rel_all, true_all, after_all = [], [], [], []
            for seed in range(1000, 1000 + args.seeds):
                scene = replace(random_scene(seed, cat), tone_curve=tone)
                image, truth = render(scene)
                d, rel, dets, fixed = photo_shrink(image, scene.markers[0].dictionary)
                t = truth.markers[0].corners_px
                side_t = np.mean(np.linalg.norm(np.roll(t, -1, 0) - t, axis=1))
                d_all.append(d)
                rel_all.append(rel)
                for got, into in ((dets, true_all), (fixed, after_all)):
                    det = max(got, key=lambda m: m.side_px)
                    into.append(100.0 * (det.side_px / side_t - 1.0))
            name = f"{cat}{'' if tone is None else ', tone_curve=' + tone}"
            print(
                f"| synth {name} | {np.median(d_all):+.3f} | {np.median(rel_all):+.2f} | "
                f"{np.median(true_all):+.2f} | {np.median(after_all):+.2f} |"
            )
    from photoruler.io import load_image
    from realdata import PHOTOS, real_root

    root = real_root()
    if root is None:
        print("(real photos not found: ../shared/data/real is absent)")
        return
    for p in PHOTOS:
        dictionary = str(root / p.dictionary) if p.dictionary.endswith(".yml") else p.dictionary
        d, rel, _, _ = photo_shrink(load_image(root / p.path).pixels, dictionary, p.inverted)
        print(f"| real {p.name} | {d:+.3f} | {rel:+.2f} | | |")


if __name__ == "__main__":
    main()
