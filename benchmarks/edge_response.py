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

Each inner edge next to a white cell and each outer edge is found as a 50 % crossing along
profiles in the marker's own module frame (through the homography of its refined corners),
the levels the medians 0.4-0.6 module either side. Columns: the median ``d`` in px over a
photo's markers, and the size error it makes, ``-2 d / side`` in % (for the synthesized
scenes beside the marker's true size error, for the real photos beside nothing: their truth
is the layout, see benchmarks/real_photos.py).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from photoruler.types import MarkerDetection


def _crossing(profile: np.ndarray, v: np.ndarray) -> float:
    """Where a mean profile sampled at ``v`` (module units, -0.6..0.6) crosses halfway
    between its levels at either end (medians over 0.2 module), nearest ``v = 0``; NaN
    without a crossing."""
    first = float(np.median(profile[v <= v[0] + 0.2 + 1e-9]))
    last = float(np.median(profile[v >= v[-1] - 0.2 - 1e-9]))
    if first == last:
        return float("nan")
    d = (profile - first) / (last - first) - 0.5
    idx = np.nonzero(((d[:-1] < 0) & (d[1:] >= 0)) | ((d[:-1] > 0) & (d[1:] <= 0)))[0]
    if len(idx) == 0:
        return float("nan")
    k = int(idx[np.argmin(np.abs(v[idx]))])
    return float(v[k] + (v[k + 1] - v[k]) * (-d[k] / (d[k + 1] - d[k])))


def dark_shrink_px(gray: np.ndarray, corners_px: np.ndarray, cells: np.ndarray) -> float | None:
    """``d`` (px) of one marker (see module doc); None when no white cell adjoins its border.

    ``cells``: its (n, n) cells with the border, 1 = white, as printed (row 0 at the side
    TL -> TR).
    """
    n = cells.shape[0]
    square = np.array([[0, 0], [n, 0], [n, n], [0, n]], np.float64)
    h = cv2.getPerspectiveTransform(square.astype(np.float32), corners_px.astype(np.float32))
    side_px = float(np.mean(np.linalg.norm(np.roll(corners_px, -1, 0) - corners_px, axis=1)))
    module_px = side_px / n
    v = np.arange(-0.6, 0.6 + 1e-9, 0.02)
    u = np.linspace(0.25, 0.75, 11)
    widths = []
    # the top side; the other three by turning the module frame (and the cells) with it
    for quarter in range(4):
        c = np.rot90(cells, -quarter)  # the cells as seen with this side on top

        def to_marker(uu: np.ndarray, vv: np.ndarray, quarter: int = quarter) -> np.ndarray:
            pts = np.stack([uu, vv], axis=-1)
            for _ in range(quarter):  # undo the turn: (u, v) -> (n - v, u)
                pts = np.stack([n - pts[..., 1], pts[..., 0]], axis=-1)
            return pts

        for j in range(1, n - 1):
            if c[1, j] < 0.5:
                continue  # a black cell: no inner edge here
            uu, vv = np.meshgrid(j + u, v)
            outer = to_marker(uu, vv)
            inner = to_marker(uu, vv + 1.0)
            got = []
            for pts in (outer, inner):
                img = cv2.perspectiveTransform(pts.reshape(-1, 1, 2), h).reshape(pts.shape)
                prof = cv2.remap(
                    gray,
                    img[..., 0].astype(np.float32),
                    img[..., 1].astype(np.float32),
                    cv2.INTER_LINEAR,
                ).mean(axis=1)
                got.append(_crossing(prof.astype(np.float64), v))
            widths.append((1.0 + got[1] - got[0]) * module_px)
    widths_arr = np.asarray(widths)
    widths_arr = widths_arr[np.isfinite(widths_arr)]
    if len(widths_arr) == 0:
        return None
    border_px = float(np.median(widths_arr))
    return (module_px - border_px) / (2.0 - 2.0 / n)


def photo_shrink(
    image: np.ndarray, dictionary: str, inverted: bool = False
) -> tuple[float, float, list[MarkerDetection]]:
    """Median ``d`` (px) over a photo's markers, ``-2 d / side`` in %, and the markers."""
    from photoruler.markers import _marker_cells, detect_markers, to_gray

    gray = to_gray(image).astype(np.float32)
    if inverted:
        gray = 255.0 - gray
    ds, rel = [], []
    dets = detect_markers(image, dictionary=dictionary, inverted=inverted)
    for det in dets:
        cells = _marker_cells(dictionary, det.id)
        if cells is None:
            continue
        d = dark_shrink_px(gray, det.corners_px, cells)
        if d is not None:
            ds.append(d)
            rel.append(-200.0 * d / det.side_px)
    if not ds:
        return float("nan"), float("nan"), dets
    return float(np.median(ds)), float(np.median(rel)), dets


def main() -> None:
    """Command-line entry."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=8)
    args = ap.parse_args()
    from photoruler.synth import random_scene, render

    print("| photos | d px (median) | size error from d % | true marker size error % |")
    print("|---|---|---|---|")
    for cat in ("flat", "small_marker"):
        for tone in (None, "srgb"):
            d_all, rel_all, true_all = [], [], []
            for seed in range(1000, 1000 + args.seeds):
                scene = replace(random_scene(seed, cat), tone_curve=tone)
                image, truth = render(scene)
                d, rel, dets = photo_shrink(image, scene.markers[0].dictionary)
                det = max(dets, key=lambda m: m.side_px)
                t = truth.markers[0].corners_px
                side_t = np.mean(np.linalg.norm(np.roll(t, -1, 0) - t, axis=1))
                d_all.append(d)
                rel_all.append(rel)
                true_all.append(100.0 * (det.side_px / side_t - 1.0))
            name = f"{cat}{'' if tone is None else ', tone_curve=' + tone}"
            print(
                f"| synth {name} | {np.median(d_all):+.3f} | {np.median(rel_all):+.2f} | "
                f"{np.median(true_all):+.2f} |"
            )
    from photoruler.io import load_image
    from realdata import PHOTOS, real_root

    root = real_root()
    if root is None:
        print("(real photos not found: ../shared/data/real is absent)")
        return
    for p in PHOTOS:
        dictionary = str(root / p.dictionary) if p.dictionary.endswith(".yml") else p.dictionary
        d, rel, _ = photo_shrink(load_image(root / p.path).pixels, dictionary, p.inverted)
        print(f"| real {p.name} | {d:+.3f} | {rel:+.2f} | |")


if __name__ == "__main__":
    main()
