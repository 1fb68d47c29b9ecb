"""Mat benchmark: the printed mat, one 50 mm marker and the thesis method, on the same photos.

    python benchmarks/mat.py                      # 10 scenes per tilt bucket
    python benchmarks/mat.py --images 4 --out mat.md

Every scene is ``photoruler.synth.mat_scene`` with a fixed seed (papers A4, Letter and A3 in
turn): the measuring mat at 0-55 degrees tilt, 1-6 paper-thin objects up to 250 mm long in its
free area, 0-3 of its markers covered (left out of the print or under a finger), and one loose
50 mm DICT_5X5_50 marker lying in the free area. Three references measure the very same photo:

* ``mat``: ``photoruler.measure(img, marker_size_mm=None, dictionary="DICT_5X5_100")`` (what
  ``photoruler measure photo.jpg`` does with no options): the plane fitted to every visible
  mat corner;
* ``marker 50 mm``: ``photoruler.measure(img, marker_size_mm=50, dictionary="DICT_5X5_50")``:
  the loose marker alone (it does not know the mat, so the mat's markers, title and ruler
  are reported as objects: counted as false positives);
* ``thesis``: benchmarks/thesis_method.py with the loose marker.

Errors are |measured - truth| / truth of the length and of the width, in % (the signed mean
over both shows a bias, e.g. outlines grown by the segmentation); a truth object is
found when a reported centre lies within 30 % of its width (at least 10 px) of the truth's.
The "far" rows keep only the objects whose centre is more than 3 marker sizes (150 mm) from
the loose marker's centre.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import photoruler
from photoruler.synth import mat_scene, render
from photoruler.synth.geometry import min_area_rect
from thesis_method import thesis_measure_objects

BUCKETS = ((0.0, 15.0), (15.0, 35.0), (35.0, 55.0))
PAPERS = ("A4", "Letter", "A3")
METHODS = ("mat", "marker 50 mm", "thesis")
LOOSE_MM = 50.0
FAR_SIZES = 3.0

Report = tuple[float, float, tuple[float, float]]  # length, width, centre px


@dataclass
class Tally:
    """Errors and counts of one method over some scenes."""

    truth: int = 0
    found: int = 0
    false_pos: int = 0
    images: int = 0
    failed: int = 0
    err_l: list[float] = field(default_factory=list)
    err_w: list[float] = field(default_factory=list)
    signed: list[float] = field(default_factory=list)  # (measured - truth) / truth, both sides

    def row(self, name: str, method: str) -> str:
        el = np.array(self.err_l) * 100
        ew = np.array(self.err_w) * 100

        def stat(v: np.ndarray) -> str:
            return f"{v.mean():.3f} | {np.percentile(v, 95):.3f}" if len(v) else "— | —"

        recall = 100.0 * self.found / max(self.truth, 1)
        fp = f"{self.false_pos / max(self.images, 1):.1f}" if self.images else "—"
        bias = f"{100 * np.mean(self.signed):+.3f}" if self.signed else "—"
        return (
            f"| {name} | {method} | {self.found}/{self.truth} ({recall:.0f} %) | {fp} | "
            f"{stat(el)} | {stat(ew)} | {bias} | {self.failed} |"
        )


@dataclass
class PlaneStats:
    """How the mat's plane fit went, per bucket."""

    points: list[int] = field(default_factory=list)
    printed: list[int] = field(default_factory=list)
    rms: list[float] = field(default_factory=list)
    scale_off: list[float] = field(default_factory=list)
    scale_none: int = 0
    warned: int = 0


def _match(truth_objs, reported: list[Report]):  # type: ignore[no-untyped-def]
    """Greedy nearest-centre matching: (truth, report) pairs and the unmatched report count."""
    used: set[int] = set()
    pairs = []
    for t in truth_objs:
        limit = max(10.0, 0.3 * t.width_mm * t.px_per_mm)
        best, dist = None, np.inf
        for k, r in enumerate(reported):
            if k in used:
                continue
            d = float(np.hypot(r[2][0] - t.center_px[0], r[2][1] - t.center_px[1]))
            if d < dist:
                best, dist = k, d
        if best is not None and dist <= limit:
            used.add(best)
            pairs.append((t, reported[best]))
    return pairs, len(reported) - len(used)


def _score(tally: Tally, far: Tally, truth, reported: list[Report], loose_c) -> None:  # type: ignore[no-untyped-def]
    tally.images += 1
    objs = [t for t in truth.objects if not t.touches_border]
    tally.truth += len(objs)
    pairs, fp = _match(objs, reported)
    tally.false_pos += fp
    tally.found += len(pairs)
    is_far = {
        t.id: float(np.hypot(*(np.asarray(t.center_mm) - loose_c))) > FAR_SIZES * LOOSE_MM
        for t in objs
    }
    far.truth += sum(is_far.values())
    for t, r in pairs:
        sl = (r[0] - t.length_mm) / t.length_mm
        sw = (r[1] - t.width_mm) / t.width_mm
        for tl in (tally, far) if is_far[t.id] else (tally,):
            tl.err_l.append(abs(sl))
            tl.err_w.append(abs(sw))
            tl.signed += [sl, sw]
        far.found += is_far[t.id]


def _photoruler(img: np.ndarray, **kw) -> tuple[list[Report], photoruler.Measurement | None]:  # type: ignore[no-untyped-def]
    try:
        m = photoruler.measure(img, **kw)
    except photoruler.PhotorulerError:
        return [], None
    return [(o.length_mm, o.width_mm, o.center_px) for o in m.objects], m


def _through(m: photoruler.Measurement, truth) -> list[Report]:  # type: ignore[no-untyped-def]
    """The truth's exact image outlines measured through the fitted plane (no segmentation)."""
    out: list[Report] = []
    for t in truth.objects:
        _, length, width, _, _ = min_area_rect(m.plane.to_plane(t.contour_px))
        out.append((length, width, t.center_px))
    return out


def run(n_images: int, size: tuple[int, int] | None) -> list[str]:
    """Run the benchmark; returns the markdown lines (two tables)."""
    tallies = {(b, m): Tally() for b in range(len(BUCKETS)) for m in METHODS}
    far = {m: Tally() for m in METHODS}
    plane_only = {(b, m): Tally() for b in range(len(BUCKETS)) for m in METHODS[:2]}
    plane_far = {m: Tally() for m in METHODS[:2]}
    stats = [PlaneStats() for _ in BUCKETS]
    t_start = time.perf_counter()
    for b, tilt in enumerate(BUCKETS):
        for k in range(n_images):
            seed = 5000 + 100 * b + k
            scene = mat_scene(
                seed, paper=PAPERS[k % len(PAPERS)], tilt_range=tilt, image_size_px=size
            )
            img, truth = render(scene)
            loose = next(mk for mk in truth.markers if mk.dictionary == "DICT_5X5_50")
            loose_c = loose.corners_mm.mean(axis=0)
            rep, m = _photoruler(img, marker_size_mm=None, dictionary="DICT_5X5_100")
            tallies[b, "mat"].failed += m is None
            _score(tallies[b, "mat"], far["mat"], truth, rep, loose_c)
            if m is not None:
                st = stats[b]
                st.points.append(m.plane.points_used)
                st.printed.append(
                    4 * sum(1 for mk in scene.markers if mk.dictionary == "DICT_5X5_100")
                )
                st.rms.append(m.plane.reprojection_error_px)
                if m.plane.scale_xy is None:
                    st.scale_none += 1
                else:
                    st.scale_off.append(abs(m.plane.scale_xy[0] - 1.0))
                st.warned += any("scales differ" in w for w in m.warnings)
            if m is not None:
                _score(plane_only[b, "mat"], plane_far["mat"], truth, _through(m, truth), loose_c)
            rep, m1 = _photoruler(img, marker_size_mm=LOOSE_MM, dictionary="DICT_5X5_50")
            if m1 is not None:
                _score(
                    plane_only[b, "marker 50 mm"],
                    plane_far["marker 50 mm"],
                    truth,
                    _through(m1, truth),
                    loose_c,
                )
            tallies[b, "marker 50 mm"].failed += m1 is None
            _score(tallies[b, "marker 50 mm"], far["marker 50 mm"], truth, rep, loose_c)
            try:
                th = thesis_measure_objects(img, LOOSE_MM, "DICT_5X5_50")
            except Exception:
                th = []
            rep = [(o.length_mm, o.width_mm, o.center_px) for o in th]
            tallies[b, "thesis"].failed += not th
            _score(tallies[b, "thesis"], far["thesis"], truth, rep, loose_c)
    lines = [
        "| tilt ° | reference | objects found | false pos / image | mean abs err length % | "
        "p95 length % | mean abs err width % | p95 width % | mean signed err % | failed images |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for b, (lo, hi) in enumerate(BUCKETS):
        for meth in METHODS:
            lines.append(tallies[b, meth].row(f"{lo:g}–{hi:g}", meth))
    for meth in METHODS:
        lines.append(
            far[meth].row(f"far (> {FAR_SIZES:g} × {LOOSE_MM:g} mm from the marker)", meth)
        )
    lines += [
        "",
        "Plane alone: each object's exact outline in the image (from the truth) mapped through "
        "the fitted plane, so segmentation plays no part:",
        "",
        lines[0],
        lines[1],
    ]
    for b, (lo, hi) in enumerate(BUCKETS):
        for meth in METHODS[:2]:
            lines.append(plane_only[b, meth].row(f"{lo:g}–{hi:g}", meth))
    for meth in METHODS[:2]:
        lines.append(plane_far[meth].row(f"far (> {FAR_SIZES:g} × {LOOSE_MM:g} mm)", meth))
    lines += [
        "",
        "| tilt ° | mat corners used / printed (median) | median reprojection px | "
        "print-scale check: max abs(sx/sy - 1) % | check unavailable | false warnings |",
        "|---|---|---|---|---|---|",
    ]
    for b, (lo, hi) in enumerate(BUCKETS):
        st = stats[b]
        off = f"{100 * max(st.scale_off):.3f}" if st.scale_off else "—"
        med_p = f"{np.median(st.points):.0f} / {np.median(st.printed):.0f}" if st.points else "—"
        rms = f"{np.median(st.rms):.3f}" if st.rms else "—"
        lines.append(
            f"| {lo:g}–{hi:g} | {med_p} | {rms} | {off} | {st.scale_none}/{len(st.points)} | "
            f"{st.warned} |"
        )
    lines.append("")
    lines.append(f"{n_images} scenes per bucket, {time.perf_counter() - t_start:.0f} s in all.")
    return lines


def main() -> None:
    """Command-line entry."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--images", type=int, default=10, help="scenes per tilt bucket")
    ap.add_argument("--size", default=None, help="image size, e.g. 1600x1200 (the default)")
    ap.add_argument("--out", default=None, help="also write the tables to this markdown file")
    args = ap.parse_args()
    size = tuple(int(v) for v in args.size.split("x")) if args.size else None
    lines = run(args.images, size)  # type: ignore[arg-type]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        Path(args.out).write_text(text)


if __name__ == "__main__":
    main()
