"""Speed benchmark: time per 12 MP photo for decoding alone, photoruler, and the thesis method.

    python benchmarks/speed.py                  # 3 synthesized 12 MP JPEG photos, 5 runs each
    python benchmarks/speed.py --photos 5 --runs 7 --size 4000x3000
    python benchmarks/speed.py --working-size 512   # the segmentation on a smaller copy
    python benchmarks/speed.py --cold 5             # also one photo in a fresh process, as a user waits
    python benchmarks/speed.py --category clutter   # other scenes (default tilt_mid: 500, 501, 502)
    python benchmarks/speed.py --cold 9 --cold-against ../old/src   # the CLI beside another checkout's

Everything runs on one core (OpenCV's and BLAS's thread pools are set to 1). "decode" is
photoruler's own loader (a JPEG straight into BGR by simplejpeg's libjpeg-turbo, EXIF
orientation; until 2026-12-12 it went through Pillow, whose two extra copies of the photo
made decoding 2.6x slower and every "x decode" figure look better, then through OpenCV's
imdecode, 1.5x slower than simplejpeg);
"photoruler" is decode + the whole measurement (and its stages, from
``Measurement.stage_seconds``); "thesis" is decode + the thesis method. The
three are timed in turn within every run, so that a slow spell of the machine hits all of
them alike; the table gives median seconds, and each as the median over runs of its
multiple of that run's decoding. ``--keep-freed-memory`` first tunes glibc as the batch
faces do for their workers (see ``photoruler.batch.keep_freed_memory``): decoding and
measuring then reuse freed memory instead of page-faulting it in.

``--cold N`` also times what a user waits for one photo: N fresh processes each, in turn
(pinned to one core where the OS allows; Python's bytecode written first, as pip install
does), of ``photoruler measure PHOTO --json`` (start-up, imports, decode, measurement and
report), of the thesis method's script (Python, OpenCV and NumPy imports, decode,
measurement) and of a bare decode (Python, simplejpeg import, decode);
the table gives median wall seconds. ``--cold-against SRC`` times the CLI of another
checkout too (its ``src`` folder first on ``PYTHONPATH``), in turn with the others: start-up
changes under the machine's spread between runs show only side by side.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import cv2  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from photoruler.batch import keep_freed_memory  # noqa: E402
from photoruler.config import MeasureOptions  # noqa: E402
from photoruler.io import load_image  # noqa: E402
from photoruler.pipeline import measure_image  # noqa: E402
from photoruler.synth import random_scene, render  # noqa: E402
from photoruler.types import Measurement  # noqa: E402
from thesis_method import thesis_measure_objects  # noqa: E402


def _timed(fn) -> float:  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main() -> None:
    """Command-line entry."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--photos", type=int, default=3)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--size", default="4000x3000")
    ap.add_argument(
        "--category",
        default="tilt_mid",
        help="the scenes' category (photoruler.synth.CATEGORIES; seeds 500, 501, ...)",
    )
    ap.add_argument(
        "--keep-freed-memory",
        action="store_true",
        help="tune glibc as a batch worker is (photoruler.batch.keep_freed_memory)",
    )
    ap.add_argument(
        "--working-size",
        type=int,
        default=None,
        help="long side (px) of the segmentation's working copy (default: photoruler's own)",
    )
    ap.add_argument(
        "--cold",
        type=int,
        default=0,
        metavar="N",
        help="also time one photo in N fresh processes each (CLI, thesis script, bare decode)",
    )
    ap.add_argument(
        "--cold-against",
        metavar="SRC",
        default=None,
        help="with --cold: also the CLI of another checkout, its src folder on PYTHONPATH",
    )
    args = ap.parse_args()
    if args.keep_freed_memory and not keep_freed_memory():
        ap.error("--keep-freed-memory needs glibc")
    w, h = (int(v) for v in args.size.split("x"))
    cv2.setNumThreads(1)
    tmp = Path(tempfile.mkdtemp(prefix="photoruler-speed-"))
    rows = []
    stages: list[dict[str, float]] = []
    refs = []  # each photo's reference marker
    for i in range(args.photos):
        scene = random_scene(500 + i, args.category, image_size_px=(w, h))
        img, _ = render(scene, supersample=1)
        path = tmp / f"photo{i}.jpg"
        cv2.imwrite(str(path), img, [cv2.IMWRITE_JPEG_QUALITY, 92])
        mk = scene.markers[0]
        refs.append(mk)
        opts = MeasureOptions(marker_size_mm=mk.size_mm, dictionary=mk.dictionary)
        if args.working_size:
            opts = replace(opts, working_size_px=args.working_size)
        for _ in range(args.runs):
            decode = _timed(lambda p=path: load_image(p))
            got: list[Measurement] = []
            ours = _timed(lambda p=path, o=opts, g=got: g.append(measure_image(load_image(p), o)))
            stages.append(dict(got[0].stage_seconds))
            thesis = _timed(
                lambda p=path, s=mk.size_mm: thesis_measure_objects(load_image(p).pixels, s)
            )
            rows.append((decode, ours, thesis))
        last = rows[-args.runs :]
        own = stages[-args.runs :]
        print(
            f"photo {i}: decode {statistics.median(r[0] for r in last):.3f} s, "
            f"photoruler {statistics.median(r[1] for r in last):.3f} s "
            f"(markers {statistics.median(st['markers'] for st in own):.3f} s, "
            f"segment {statistics.median(st['segment'] for st in own):.3f} s), "
            f"thesis {statistics.median(r[2] for r in last):.3f} s",
            flush=True,
        )
    d = statistics.median(r[0] for r in rows)
    o = statistics.median(r[1] for r in rows)
    t = statistics.median(r[2] for r in rows)
    o_x = statistics.median(r[1] / r[0] for r in rows)
    t_x = statistics.median(r[2] / r[0] for r in rows)
    print()
    tuned = ", freed memory kept (as in a batch worker)" if args.keep_freed_memory else ""
    print(
        f"Time per {w}x{h} ({w * h / 1e6:.0f} MP) JPEG photo ({args.category}), one core, median of {args.photos} photos x {args.runs} runs{tuned}"
    )
    print()
    print("| step | seconds | x decode |")
    print("|---|---|---|")
    print(f"| decode only (photoruler.io.load_image) | {d:.3f} | 1.00 |")
    print(f"| photoruler: decode + measure | {o:.3f} | {o_x:.2f} |")
    print(f"| thesis method: decode + measure | {t:.3f} | {t_x:.2f} |")
    print()
    print("Where photoruler's measuring time goes (median seconds per stage, same runs):")
    print()
    print("| stage | seconds | x decode |")
    print("|---|---|---|")
    for name in stages[0]:
        sec = statistics.median(st[name] for st in stages)
        print(f"| {name} | {sec:.3f} | {sec / d:.2f} |")
    if args.cold_against and not (Path(args.cold_against) / "photoruler").is_dir():
        ap.error(f"--cold-against {args.cold_against}: no photoruler package in it")
    if args.cold:
        _cold(tmp / "photo0.jpg", refs[0], args.cold, against=args.cold_against)


def _pin_to_one_core() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})


def _cold(path: Path, mk, runs: int, *, against: str | None = None) -> None:  # type: ignore[no-untyped-def]
    """Wall seconds of one photo (``mk``: its reference marker) in fresh processes: the CLI,
    the thesis script, a decode (and the CLI of the checkout whose ``src`` is ``against``)."""
    here = str(Path(__file__).resolve().parent)
    cli = [
        sys.executable,
        "-m",
        "photoruler",
        "measure",
        str(path),
        "--marker-size",
        str(mk.size_mm),
        "--dict",
        mk.dictionary,
        "--json",
    ]
    commands = {
        "photoruler measure PHOTO --json (CLI)": cli,
        "thesis method script": [
            sys.executable,
            "-c",
            f"import sys; sys.path.insert(0, {here!r}); import cv2; "
            "from thesis_method import thesis_measure_objects as t; "
            f"t(cv2.imread({str(path)!r}), {mk.size_mm})",
        ],
        "decode only (Python + simplejpeg)": [
            sys.executable,
            "-c",
            f"import simplejpeg; simplejpeg.decode_jpeg(open({str(path)!r}, 'rb').read(), "
            "colorspace='BGR')",
        ],
    }
    # bytecode written and used, as after a pip install (which compiles it): a first,
    # untimed round writes what is missing where PYTHONDONTWRITEBYTECODE would forbid it
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    envs = {name: env for name in commands}
    if against:
        name = f"the same CLI of {against}"
        commands[name] = cli
        src = str(Path(against).resolve())
        envs[name] = {
            **env,
            "PYTHONPATH": os.pathsep.join(filter(None, [src, env.get("PYTHONPATH")])),
        }
    times: dict[str, list[float]] = {k: [] for k in commands}
    for run in range(runs + 1):
        for name, cmd in commands.items():  # in turn, as in the warm runs
            t0 = time.perf_counter()
            subprocess.run(
                cmd,
                check=True,
                env=envs[name],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                preexec_fn=_pin_to_one_core,
            )
            if run:
                times[name].append(time.perf_counter() - t0)
    print()
    print(f"One photo in a fresh process (wall seconds, median of {runs}, one core):")
    print()
    print("| command | seconds |")
    print("|---|---|")
    for name, ts in times.items():
        print(f"| {name} | {statistics.median(ts):.2f} |")


if __name__ == "__main__":
    main()
