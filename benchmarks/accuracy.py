"""Accuracy benchmark: photoruler and the thesis method side by side, on the same scenes.

    python benchmarks/accuracy.py                 # 20 scenes per category, all categories
    python benchmarks/accuracy.py --images 5 --categories flat,tilt_mid
    python benchmarks/accuracy.py --first-seed 30000 --no-real   # scenes never tuned on
    python benchmarks/accuracy.py --square-marker 1.5 --no-real  # markers square to the pixels
    python benchmarks/accuracy.py --worst 5 --no-real   # also each row's five worst objects

Every scene is rendered by ``photoruler.synth`` with a fixed seed, so a run is repeatable.
Objects are judged against the scene's exact truth: the visible outline on the plane (which
equals the footprint for the flat objects of every category but ``thick``). For ``thick``,
photoruler is also run with each object's true height (``--object-height``) and judged
against the footprint. Matching: a truth object is found when a reported object's centre lies
within 30 % of its width (at least 10 px) of the truth's centre; reports matching nothing
are false positives (for the thesis method that includes the marker itself, which it never
excludes). Each photo is handed to photoruler as a phone would, with the 35 mm equivalent focal
length in its EXIF (``synth.phone_exif``, whole millimetres); ``--no-exif`` measures the bare
pixels, and the ``thick`` footprint is shown both ways. The real-photo table follows
(benchmarks/real_photos.py).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import photoruler
from photoruler.synth import CATEGORIES, phone_exif, random_scene, render, square_to_pixels
from photoruler.types import CameraModel, ExifInfo, LoadedImage
from thesis_method import thesis_measure_objects


@dataclass
class Tally:
    """Errors and counts of one method on one category."""

    truth: int = 0
    found: int = 0
    false_pos: int = 0
    images: int = 0
    failed_images: int = 0
    err_l: list[float] = field(default_factory=list)
    err_w: list[float] = field(default_factory=list)
    seconds: list[float] = field(default_factory=list)
    covered: int = 0  # truth inside the reported 95 % interval (both length and width)
    covered_n: int = 0
    # (larger |error| of length and width %, what it is: seed, object, sizes), misses and
    # false positives as infinite errors: the --worst listing
    notes: list[tuple[float, str]] = field(default_factory=list)

    def row(self, name: str, method: str) -> str:
        recall = 100.0 * self.found / max(self.truth, 1)
        fp = self.false_pos / max(self.images, 1)
        el = np.array(self.err_l) * 100
        ew = np.array(self.err_w) * 100
        both = np.concatenate([el, ew]) if len(el) else np.zeros(1)
        cov = f"{100.0 * self.covered / self.covered_n:.0f} %" if self.covered_n else "—"
        mean_l = f"{el.mean():.2f}" if len(el) else "—"
        mean_w = f"{ew.mean():.2f}" if len(ew) else "—"
        return (
            f"| {name} | {method} | {recall:.1f} % | {fp:.2f} | {mean_l} | {mean_w} | "
            f"{np.percentile(both, 95):.2f} | {cov} | {np.median(self.seconds) if self.seconds else 0:.2f} |"
        )


def _camera_model(camera) -> CameraModel:  # type: ignore[no-untyped-def]
    """The scene's true camera as a photoruler camera profile."""
    k = np.asarray(camera.K, float)
    return CameraModel(
        focal_px=float(k[0, 0]),
        principal_px=(float(k[0, 2]), float(k[1, 2])),
        focal_source="profile",
        distortion=tuple(float(v) for v in camera.distortion),
        name="synthetic",
        aspect=float(k[1, 1] / k[0, 0]),
    )


def _visible_center_px(camera, t):  # type: ignore[no-untyped-def]
    """The visible outline's min-area-rectangle centre in the image (distortion applied).

    A thick object's visible outline (top face and walls) is centred off its footprint, by
    up to half its wall band: the visible measurement is matched against this centre.
    """
    h = np.asarray(camera.plane_to_image_undistorted, float)
    p = h @ np.array([t.visible.center_mm[0], t.visible.center_mm[1], 1.0])
    px = p[None, :2] / p[2]
    if any(camera.distortion):
        px = _camera_model(camera).distort(px)
    px = px.reshape(2)
    return float(px[0]), float(px[1])


def _half_size(photo):  # type: ignore[no-untyped-def]
    """The photo exported at half size (its EXIF kept)."""
    px = photo.pixels if isinstance(photo, LoadedImage) else photo
    h, w = px.shape[:2]
    half = cv2.resize(px, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
    return replace(photo, pixels=half) if isinstance(photo, LoadedImage) else half


def _held_upright(photo):  # type: ignore[no-untyped-def]
    """The photo as a phone held upright shows it: the same pixels turned 90° clockwise for
    display by EXIF orientation 6 (pixel (x, y) of the stored photo at (H - 1 - y, x))."""
    px = photo.pixels if isinstance(photo, LoadedImage) else photo
    exif = photo.exif if isinstance(photo, LoadedImage) else ExifInfo()
    return LoadedImage(
        pixels=np.ascontiguousarray(cv2.rotate(px, cv2.ROTATE_90_CLOCKWISE)),
        exif=replace(exif, orientation=6),
    )


def _match(truth_objs, reported, kind, camera=None):  # type: ignore[no-untyped-def]
    """Greedy nearest-centre matching; returns list of (truth, report) and unmatched count.

    With ``camera`` (the truth's), a visible measurement is matched against the visible
    outline's centre, else against the footprint's (the same for flat objects).
    """
    used: set[int] = set()
    pairs = []
    for t in truth_objs:
        ref = t.visible if kind == "visible" else t
        width_px = ref.width_mm * t.px_per_mm
        limit = max(10.0, 0.3 * width_px)
        c = _visible_center_px(camera, t) if kind == "visible" and camera else t.center_px
        best, dist = None, np.inf
        for k, r in enumerate(reported):
            if k in used:
                continue
            d = float(np.hypot(r[2][0] - c[0], r[2][1] - c[1]))
            if d < dist:
                best, dist = k, d
        if best is not None and dist <= limit:
            used.add(best)
            pairs.append((t, reported[best]))
    return pairs, len(reported) - len(used)


def _measure(photo, mk, **options):  # type: ignore[no-untyped-def]
    """photoruler's measurement of a photo with its reference marker, or None when refused."""
    try:
        return photoruler.measure(
            photo, marker_size_mm=mk.size_mm, dictionary=mk.dictionary, **options
        )
    except photoruler.PhotorulerError:
        return None


def _reported(m):  # type: ignore[no-untyped-def]
    """(length, width, centre px, 1-sigma (length, width), flags) per reported object (none
    if None)."""
    if m is None:
        return []
    return [
        (
            o.length_mm,
            o.width_mm,
            o.center_px,
            (o.sigma_mm.length_mm, o.sigma_mm.width_mm) if o.sigma_mm else None,
            o.flags,
        )
        for o in m.objects
    ]


THICK_FLAGS: dict[str, list[int]] = {}


SHEET_FLAGS: dict[str, list[int]] = {}


def _count_flags(truth, m) -> None:  # type: ignore[no-untyped-def]
    """Tally two flags over one matching of the photo's objects (``m`` None: refused).

    'likely_thick': on the thick objects found (>= 10 mm) and on the flat ones (< 2 mm).
    'sheet_edge': on the objects lying across the sheet's edge (part of the visible outline
    beyond the sheet) and on those wholly on it; how many of each were found at all.
    """
    objs = [t for t in truth.objects if not t.touches_border]
    pairs, _ = _match(
        objs,
        [(o.length_mm, o.width_mm, o.center_px, o) for o in m.objects] if m is not None else [],
        "visible",
        truth.camera,
    )
    for t, r in pairs:
        key = (
            "thick objects (>= 10 mm)"
            if t.height_mm >= 10
            else "flat objects (< 2 mm)"
            if t.height_mm < 2
            else None
        )
        if key:
            c = THICK_FLAGS.setdefault(key, [0, 0])
            c[0] += int("likely_thick" in r[3].flags)
            c[1] += 1
    if truth.sheet_corners_mm is None:
        return
    found = {id(t): r for t, r in pairs}
    for t in objs:
        key = (
            "objects lying across the sheet's edge"
            if truth.across_sheet_edge(t)
            else "objects wholly on the sheet"
        )
        c = SHEET_FLAGS.setdefault(key, [0, 0, 0])
        c[2] += 1
        r = found.get(id(t))
        if r is not None:
            c[1] += 1
            c[0] += int("sheet_edge" in r[3].flags)


def _score(tally: Tally, truth, reported, seconds, kind="visible", seed=None) -> None:  # type: ignore[no-untyped-def]
    tally.images += 1
    tally.seconds.append(seconds)
    objs = [t for t in truth.objects if not t.touches_border]
    tally.truth += len(objs)
    pairs, fp = _match(objs, reported, kind, truth.camera)
    # an object cut by the frame's border is not scored, nor is what is reported on it
    cut = [t.contour_px.astype(np.float32) for t in truth.objects if t.touches_border]
    if cut and fp:
        matched = {id(r) for _, r in pairs}
        fp -= sum(
            1
            for r in reported
            if id(r) not in matched
            and any(
                cv2.pointPolygonTest(c, (float(r[2][0]), float(r[2][1])), False) >= 0 for c in cut
            )
        )
    tally.false_pos += fp
    tally.found += len(pairs)
    if fp > 0:
        tally.notes.append((np.inf, f"seed {seed}: {fp} false positive(s)"))
    found = {id(t) for t, _ in pairs}
    for t in objs:
        if id(t) not in found:
            ref = t.visible if kind == "visible" else t
            tally.notes.append(
                (
                    np.inf,
                    f"seed {seed}: {t.kind} {ref.length_mm:.1f} x {ref.width_mm:.1f} mm missed",
                )
            )
    for t, r in pairs:
        ref = t.visible if kind == "visible" else t
        tally.err_l.append(abs(r[0] - ref.length_mm) / ref.length_mm)
        tally.err_w.append(abs(r[1] - ref.width_mm) / ref.width_mm)
        el = 100.0 * (r[0] - ref.length_mm) / ref.length_mm
        ew = 100.0 * (r[1] - ref.width_mm) / ref.width_mm
        tally.notes.append(
            (
                max(abs(el), abs(ew)),
                f"seed {seed}: {t.kind} {ref.length_mm:.1f} x {ref.width_mm:.1f} mm read "
                f"{r[0]:.1f} x {r[1]:.1f} ({el:+.2f} / {ew:+.2f} %"
                + (f", {' '.join(r[4])})" if len(r) > 4 and r[4] else ")"),
            )
        )
        if r[3] is not None:
            tally.covered_n += 1
            tally.covered += int(
                abs(r[0] - ref.length_mm) <= 1.96 * r[3][0]
                and abs(r[1] - ref.width_mm) <= 1.96 * r[3][1]
            )


def run(
    categories: list[str],
    n_images: int,
    size: tuple[int, int] | None,
    *,
    exif: bool = True,
    first_seed: int = 1000,
    working_size_px: int | None = None,
    square_deg: float | None = None,
    tone_curve: str | None = None,
    worst: int = 0,
) -> list[str]:
    """Run the benchmark; returns the markdown table lines (``working_size_px``: photoruler's
    segmentation working copy, None for its default; ``square_deg``: each scene's camera
    rolled so that its marker's top side lies within this many degrees of an image axis,
    the offset drawn from the scene's seed, see ``photoruler.synth.square_to_pixels``;
    ``tone_curve``: each scene's ``Scene.tone_curve``, e.g. "srgb"; ``worst``: also list,
    per photoruler row, its ``worst`` largest errors with the flags they carry, misses and
    false positives first)."""
    base = {"working_size_px": working_size_px} if working_size_px else {}
    lines = [
        "| category | method | recall | false pos / image | mean abs err length % | mean abs err width % | p95 abs err % | truth in 95 % interval | median s / image |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    worst_lines: list[str] = []
    for cat in categories:
        pr, th, pr_h, pr_n = Tally(), Tally(), Tally(), Tally()
        pr_half, pr_turn = Tally(), Tally()  # lens: the profile fitted to other photos
        for seed in range(n_images):
            kwargs = {"image_size_px": size} if size else {}
            scene = random_scene(first_seed + seed, cat, **kwargs)
            if square_deg is not None:
                off = np.random.default_rng(first_seed + seed).uniform(-square_deg, square_deg)
                scene = square_to_pixels(scene, float(off))
            if tone_curve is not None:
                scene = replace(scene, tone_curve=tone_curve)
            img, truth = render(scene)
            mk = scene.markers[0]
            # what a phone photo carries: the 35 mm equivalent focal length in its EXIF
            photo = LoadedImage(pixels=img, exif=phone_exif(scene.camera)) if exif else img
            t0 = time.perf_counter()
            m = _measure(photo, mk, **base)
            if m is None:
                pr.failed_images += 1
            _count_flags(truth, m)
            _score(pr, truth, _reported(m), time.perf_counter() - t0, seed=first_seed + seed)
            t0 = time.perf_counter()
            try:
                th_objs = thesis_measure_objects(img, mk.size_mm, mk.dictionary)
            except Exception:
                th_objs = []
            _score(
                th,
                truth,
                [(o.length_mm, o.width_mm, o.center_px, None) for o in th_objs],
                time.perf_counter() - t0,
            )
            if cat == "lens":  # without the fit to the sheet's edges; with the true profile
                cam = _camera_model(truth.camera)
                for tally, extra in ((pr_n, {"fit_lens": False}), (pr_h, {"camera": cam})):
                    t0 = time.perf_counter()
                    got = _reported(_measure(photo, mk, **extra, **base))
                    _score(tally, truth, got, time.perf_counter() - t0, seed=first_seed + seed)
                # the profile as a calibration gives it (at the photo's size), fitted to the
                # photo exported at half size, and to the photo held upright (stored as the
                # sensor saw it, shown turned by EXIF orientation 6)
                h_px, w_px = img.shape[:2]
                sized = replace(cam, image_size_px=(w_px, h_px))
                for tally, shown, back in (
                    (pr_half, _half_size(photo), lambda c: ((c[0] + 0.5) * 2 - 0.5, (c[1] + 0.5) * 2 - 0.5)),
                    (pr_turn, _held_upright(photo), lambda c, h=h_px: (c[1], h - 1 - c[0])),
                ):  # fmt: skip
                    t0 = time.perf_counter()
                    got = [
                        (r[0], r[1], back(r[2]), *r[3:])
                        for r in _reported(_measure(shown, mk, camera=sized, **base))
                    ]
                    _score(tally, truth, got, time.perf_counter() - t0, seed=first_seed + seed)
            if cat == "thick":  # a refused photo scores as nothing found, as above
                # give each reported object the height of the truth object it lies on
                heights = {
                    o.id: min(
                        truth.objects,
                        key=lambda t, o=o: np.hypot(
                            o.center_px[0] - t.center_px[0], o.center_px[1] - t.center_px[1]
                        ),
                    ).height_mm
                    for o in (m.objects if m is not None else ())
                }
                # with the EXIF focal length, and without it (a screenshot, a scan)
                runs = [(pr_h, photo)] + ([(pr_n, img)] if exif else [])
                for tally, shown in runs:
                    t0 = time.perf_counter()
                    got = (
                        _reported(_measure(shown, mk, object_height_mm=heights, **base))
                        if m is not None
                        else []
                    )
                    _score(
                        tally,
                        truth,
                        got,
                        time.perf_counter() - t0,
                        kind="footprint",
                        seed=first_seed + seed,
                    )
        ours = [(cat, pr)]
        if cat == "thick":
            ours.append((cat + " (footprint, --object-height)", pr_h))
            if exif:
                ours.append((cat + " (footprint, --object-height, no EXIF)", pr_n))
        if cat == "lens":
            ours.append((cat + " (--no-lens-fit)", pr_n))
            ours.append((cat + " (--camera profile)", pr_h))
            ours.append((cat + " (--camera profile, photo at half size)", pr_half))
            ours.append((cat + " (--camera profile, held upright)", pr_turn))
        rows = [tally.row(name, "photoruler") for name, tally in ours]
        rows.append(th.row(cat, "thesis"))
        for r in rows:
            print(r, flush=True)
        lines.extend(rows)
        for name, tally in ours if worst else ():
            notes = sorted(tally.notes, key=lambda n: -n[0])[:worst]
            worst_lines.append(f"* {name}: " + "; ".join(text for _, text in notes))
    if THICK_FLAGS:
        lines += ["", "| 'likely_thick' warning without --object-height | flagged |", "|---|---|"]
        for key, (hit, n) in THICK_FLAGS.items():
            lines.append(f"| {key} | {hit} of {n} ({100.0 * hit / max(n, 1):.0f} %) |")
    if SHEET_FLAGS:
        lines += [
            "",
            "| 'sheet_edge' flag (the outline reaches the sheet's edge) | flagged | found |",
            "|---|---|---|",
        ]
        for key in sorted(SHEET_FLAGS):
            hit, n, total = SHEET_FLAGS[key]
            lines.append(
                f"| {key} | {hit} of {n} found ({100.0 * hit / max(n, 1):.0f} %) | {n} of {total} |"
            )
    if worst_lines:
        lines += ["", f"Worst {worst} per row (signed error of length / width):", "", *worst_lines]
    return lines


def main() -> None:
    """Command-line entry."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--images", type=int, default=20, help="scenes per category")
    ap.add_argument("--categories", default=",".join(CATEGORIES))
    ap.add_argument("--size", default=None, help="override image size, e.g. 1600x1200")
    ap.add_argument("--out", default=None, help="also write the tables to this markdown file")
    ap.add_argument(
        "--no-exif",
        action="store_true",
        help="measure the bare pixels (by default each photo carries the EXIF focal length a phone writes)",
    )
    ap.add_argument("--no-real", action="store_true", help="skip the real-photo table")
    ap.add_argument(
        "--first-seed",
        type=int,
        default=1000,
        help="seed of the first scene (1000: the README's table; 30000, 40000: scenes the "
        "segmentation was never tuned on)",
    )
    ap.add_argument(
        "--working-size",
        type=int,
        default=None,
        help="long side (px) of photoruler's segmentation working copy (default: photoruler's own)",
    )
    ap.add_argument(
        "--square-marker",
        type=float,
        default=None,
        metavar="DEG",
        help="roll each camera so that the marker's top side lies within DEG degrees of an "
        "image axis (a phone held square over a marker laid square: pixel locking)",
    )
    ap.add_argument(
        "--tone-curve",
        choices=["srgb"],
        default=None,
        help="render each photo as a camera does: light integrated and blurred, then "
        "encoded (Scene.tone_curve)",
    )
    ap.add_argument(
        "--worst",
        type=int,
        default=0,
        metavar="N",
        help="also list each photoruler row's N worst objects (seed, truth, reading), misses "
        "and false positives first",
    )
    args = ap.parse_args()
    size = tuple(int(v) for v in args.size.split("x")) if args.size else None
    cats = [c for c in args.categories.split(",") if c]
    lines = run(
        cats,
        args.images,
        size,  # type: ignore[arg-type]
        exif=not args.no_exif,
        first_seed=args.first_seed,
        working_size_px=args.working_size,
        square_deg=args.square_marker,
        tone_curve=args.tone_curve,
        worst=args.worst,
    )
    real: list[str] = []
    if not args.no_real:
        from real_photos import calibration_table, real_table

        real = real_table() + [""] + calibration_table()
    text = "\n".join(lines) + "\n\n" + "\n".join(real) + "\n"
    print()
    print(text)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text)


if __name__ == "__main__":
    main()
