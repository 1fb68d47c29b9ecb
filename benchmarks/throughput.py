"""Batch throughput (images/s) and worker memory on synthesized photos, one run.

Rows: the thesis method in one process (benchmarks/thesis_method.py, when present),
photoruler with ``--jobs 1`` and ``--jobs 2``, and a Dask ``LocalCluster`` of 2 workers
(one thread each). Each row runs in a fresh Python process so that their memory does not
mix; every row reads the same JPEG files from disk, and photoruler rows go through
:func:`photoruler.batch.run_batch` exactly as ``photoruler measure DIR --out OUT`` does.

Targets (issue 5): ``--jobs 2`` >= 1.8x ``--jobs 1`` on 2 cores; Dask within 15 % of
``--jobs 2``; peak memory per worker under 1 GB for 12 MP photos; memory that does not grow
with the number of photos (compared between the first and the last quarter of each worker's
photos).

Usage::

    python benchmarks/throughput.py                      # 200 photos of 12 MP
    python benchmarks/throughput.py --images 40 --megapixels 3 --rows jobs1,jobs2
    python benchmarks/throughput.py --json results.json  # also write the numbers

The photos are ``--unique`` distinct synthetic scenes (photoruler.synth when available, else a
simple top-down scene) copied to ``--images`` files, since rendering 200 12 MP photos would
take longer than measuring them.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROWS = ("thesis", "jobs1", "jobs2", "dask")
MARKER_MM = 50.0
DICTIONARY = "DICT_5X5_50"


# ---------------------------------------------------------------------------- photos


def _synth_photo(index: int, size_px: tuple[int, int]) -> Any:
    """The ``index``-th "flat" photoruler.synth scene with a 50 mm marker, or None."""
    try:
        from photoruler.synth import random_scene, render
    except ImportError:
        return None
    found = -1
    for seed in range(1000):
        scene = random_scene(seed, "flat", image_size_px=size_px)
        if scene.markers[0].size_mm == MARKER_MM and scene.markers[0].dictionary == DICTIONARY:
            found += 1
            if found == index:
                img, _truth = render(scene, supersample=1)
                return img
    return None


def _simple_photo(seed: int, size_px: tuple[int, int]) -> Any:
    """A top-down scene: a 50 mm marker, a rotated rectangle and a disc (no synth needed)."""
    import cv2
    import numpy as np

    w, h = size_px
    rng = np.random.default_rng(seed)
    px_per_mm = w / 400.0  # the frame spans 400 mm
    img = np.full((h, w, 3), 232, np.uint8)
    img = cv2.add(img, rng.normal(0, 3, img.shape).astype(np.int8), dtype=cv2.CV_8U)
    side = round(MARKER_MM * px_per_mm)
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, DICTIONARY))
    x0 = y0 = round(20 * px_per_mm)
    img[y0 : y0 + side, x0 : x0 + side] = cv2.aruco.generateImageMarker(d, 0, side)[:, :, None]
    size = (rng.uniform(80, 160) * px_per_mm, rng.uniform(20, 60) * px_per_mm)
    centre = (w * 0.6 + rng.uniform(-40, 40) * px_per_mm, h * 0.5)
    box = cv2.boxPoints((centre, size, float(rng.uniform(0, 180))))
    cv2.fillPoly(img, [box.astype(np.int32)], (40, 60, 120), cv2.LINE_AA)
    cv2.circle(img, (round(w * 0.22), round(h * 0.72)), round(20 * px_per_mm), (90, 30, 30), -1)
    return cv2.GaussianBlur(img, (5, 5), 1.0)


def make_photos(folder: Path, n: int, megapixels: float, unique: int) -> list[Path]:
    """Write ``n`` JPEGs of ``megapixels`` MP (4:3) into ``folder``: ``unique`` distinct scenes."""
    import cv2

    folder.mkdir(parents=True, exist_ok=True)
    w = round(math.sqrt(megapixels * 1e6 * 4 / 3))
    size = (w, round(w * 3 / 4))
    sources = []
    for i in range(min(unique, n)):
        img = _synth_photo(i, size)
        if img is None:
            img = _simple_photo(i, size)
        p = folder / f"scene{i:03d}.jpg"
        cv2.imwrite(str(p), img, [cv2.IMWRITE_JPEG_QUALITY, 92])
        sources.append(p)
    files = []
    for i in range(n):
        p = folder / f"photo{i:04d}.jpg"
        shutil.copyfile(sources[i % len(sources)], p)
        files.append(p)
    for p in sources:
        p.unlink()
    return files


# --------------------------------------------------------------------------- the rows


def _rss_now_mb() -> float:
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except OSError:
        return 0.0


def _peak_rss_mb() -> float:
    from photoruler.batch import _peak_rss_mb as peak

    return peak()


def child_thesis(folder: Path) -> dict[str, Any]:
    """The thesis method, one process, one photo at a time."""
    import cv2

    sys.path.insert(0, str(HERE))
    try:
        from thesis_method import thesis_measure  # type: ignore[import-not-found]
    except ImportError:
        return {"skipped": "benchmarks/thesis_method.py not found"}
    files = sorted(folder.glob("*.jpg"))
    cv2.setNumThreads(1)
    trace = []
    t0, cpu0 = time.perf_counter(), time.process_time()
    ok = 0
    for p in files:
        img = cv2.imread(str(p))
        try:
            thesis_measure(img, MARKER_MM, DICTIONARY)
            ok += 1
        except Exception:
            pass
        del img
        trace.append(_rss_now_mb())
    dt = time.perf_counter() - t0
    return {
        "images": len(files),
        "measured": ok,
        "failed": len(files) - ok,
        "seconds": dt,
        "images_per_s": len(files) / dt,
        "cpu_s_per_image": (time.process_time() - cpu0) / max(1, len(files)),
        "workers": {"main": {"peak_mb": _peak_rss_mb(), "trace_mb": trace}},
    }


def child_photoruler(folder: Path, out: Path, jobs: int, dask: bool) -> dict[str, Any]:
    """photoruler's batch runner, as ``photoruler measure DIR --out OUT --jobs N``."""
    from photoruler import batch
    from photoruler.config import MeasureOptions

    def run(address: Any = None) -> Any:
        return batch.run_batch(
            [folder],
            out,
            options=MeasureOptions(marker_size_mm=MARKER_MM, dictionary=DICTIONARY),
            jobs=jobs,
            progress=False,
            dask_address=address,
            force=True,
        )

    if not dask:  # as the CLI does: with --jobs 1 its own process measures
        batch.keep_freed_memory()
    if dask:
        from dask.distributed import LocalCluster

        # as the README starts Dask workers: one malloc arena (see batch.keep_freed_memory)
        os.environ.setdefault("MALLOC_ARENA_MAX", "1")

        with LocalCluster(
            n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster:
            t0 = time.perf_counter()
            s = run(cluster.scheduler_address)
            dt = time.perf_counter() - t0
    else:
        t0 = time.perf_counter()
        s = run()
        dt = time.perf_counter() - t0
    workers = {
        pid: {"peak_mb": s.worker_peak_rss_mb[pid], "trace_mb": s.worker_rss_mb.get(pid, [])}
        for pid in s.worker_peak_rss_mb
    }
    cpu = [
        json.loads(p.read_text()).get("cpu_seconds", 0.0)
        for p in (out / ".photoruler" / "done").glob("*.json")
    ]
    return {
        "images": s.total,
        "measured": s.measured,
        "failed": s.failed,
        "seconds": dt,
        "images_per_s": s.total / dt if dt else 0.0,
        "cpu_s_per_image": sum(cpu) / max(1, len(cpu)),
        "workers": workers,
    }


def _growth_mb(trace: list[float]) -> float:
    """Median RSS of the last quarter minus that of the first quarter (after 2 warm-ups)."""
    import statistics

    t = trace[2:] if len(trace) > 6 else trace
    if len(t) < 4:
        return 0.0
    q = max(1, len(t) // 4)
    return statistics.median(t[-q:]) - statistics.median(t[:q])


def run_row(row: str, folder: Path, work: Path) -> dict[str, Any]:
    """Run one row in a fresh interpreter and return its numbers."""
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", row, "--folder", str(folder)]
    cmd += ["--work", str(work)]
    load0, cpu0 = os.getloadavg()[0], _cpu_ticks()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        return {"error": (proc.stderr or proc.stdout).strip().splitlines()[-1:]}
    res = dict(json.loads(proc.stdout.strip().splitlines()[-1]))
    res["load_avg"] = (load0, os.getloadavg()[0])  # other work on the machine, 1-min average
    cpu1 = _cpu_ticks()
    if cpu0 and cpu1:  # share of the machine's CPU time stolen by the hypervisor
        total = sum(cpu1) - sum(cpu0)
        res["steal_pct"] = 100.0 * (cpu1[7] - cpu0[7]) / total if total and len(cpu1) > 7 else 0.0
    return res


def _cpu_ticks() -> list[int]:
    """The machine's aggregate CPU counters (Linux /proc/stat), or [] elsewhere."""
    try:
        with open("/proc/stat") as f:
            return [int(v) for v in f.readline().split()[1:]]
    except (OSError, ValueError):
        return []


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--images", type=int, default=200, help="number of photos (default 200)")
    ap.add_argument("--megapixels", type=float, default=12.0, help="photo size (default 12)")
    ap.add_argument("--unique", type=int, default=8, help="distinct scenes among the photos")
    ap.add_argument("--rows", default=",".join(ROWS), help=f"comma list of {', '.join(ROWS)}")
    ap.add_argument(
        "--repeat", type=int, default=1, help="runs of each row, interleaved; the best is shown"
    )
    ap.add_argument("--workdir", type=Path, default=None, help="keep photos and results here")
    ap.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    ap.add_argument("--child", choices=ROWS, help=argparse.SUPPRESS)
    ap.add_argument("--folder", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--work", type=Path, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)

    if a.child:
        if a.child == "thesis":
            res = child_thesis(a.folder)
        else:
            jobs = 1 if a.child == "jobs1" else 2
            out = a.work / f"out-{a.child}"
            res = child_photoruler(a.folder, out, jobs, dask=a.child == "dask")
        print(json.dumps(res))
        return 0

    rows = [r.strip() for r in a.rows.split(",") if r.strip()]
    tmp = None
    if a.workdir is None:
        tmp = tempfile.mkdtemp(prefix="photoruler-bench-")
        work = Path(tmp)
    else:
        work = a.workdir
    try:
        folder = work / "photos"
        if folder.is_dir():
            shutil.rmtree(folder)
        t0 = time.perf_counter()
        make_photos(folder, a.images, a.megapixels, a.unique)
        print(
            f"{a.images} photos of {a.megapixels:g} MP ({a.unique} distinct scenes) in "
            f"{time.perf_counter() - t0:.0f} s; {os.cpu_count()} CPU cores",
            file=sys.stderr,
        )
        results: dict[str, Any] = {}
        runs: dict[str, list[dict[str, Any]]] = {row: [] for row in rows}
        for rep in range(a.repeat):  # interleaved, so a busy spell hits every row alike
            for row in rows:
                r = run_row(row, folder, work)
                runs[row].append(r)
                print(f"  {row} #{rep + 1}: {_brief(r)}", file=sys.stderr)
        for row in rows:  # the best of the repeats (the least disturbed by other work)
            ok = [r for r in runs[row] if "images_per_s" in r]
            best = max(ok, key=lambda r: (-r.get("failed", 0), r["images_per_s"]), default=None)
            results[row] = best or runs[row][-1]
            results[row]["all_images_per_s"] = [r.get("images_per_s") for r in runs[row]]
        print(table(results, a))
        if a.json:
            a.json.write_text(
                json.dumps(
                    {"args": vars(a) | {"json": str(a.json)}, **results}, default=str, indent=1
                )
            )
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    return 0


def _brief(r: dict[str, Any]) -> str:
    if "images_per_s" in r:
        return f"{r['images_per_s']:.2f} images/s"
    return str(r.get("skipped") or r.get("error"))


NAMES = {
    "thesis": "thesis method, 1 process",
    "jobs1": "photoruler --jobs 1",
    "jobs2": "photoruler --jobs 2",
    "dask": "photoruler --dask (LocalCluster, 2 workers)",
}


def table(results: dict[str, Any], a: argparse.Namespace) -> str:
    """The results as a Markdown table, with the targets checked."""
    lines = [
        f"Throughput on {a.images} synthesized {a.megapixels:g} MP photos, "
        f"{os.cpu_count()} CPU cores, best of {a.repeat} interleaved run(s)",
        "",
        "| run | images/s | vs --jobs 1 | peak RSS per worker (MB) "
        "| RSS growth, first to last quarter (MB) | failed | CPU s per image "
        "| load avg before/after | CPU stolen | all runs (images/s) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    base = results.get("jobs1", {}).get("images_per_s")
    for row, r in results.items():
        if "images_per_s" not in r:
            lines.append(f"| {NAMES[row]} | n/a ({_brief(r)}) | | | | | | | | |")
            continue
        peaks = [w["peak_mb"] for w in r["workers"].values()]
        growth = [_growth_mb(w["trace_mb"]) for w in r["workers"].values()]
        rel = f"{r['images_per_s'] / base:.2f}x" if base else ""
        lines.append(
            f"| {NAMES[row]} | {r['images_per_s']:.3f} | {rel} | "
            f"{max(peaks, default=0):.0f} | {max(growth, default=0):+.0f} | "
            f"{r.get('failed', 0)} | {r.get('cpu_s_per_image', 0):.3f} | "
            f"{r['load_avg'][0]:.1f} / {r['load_avg'][1]:.1f} | {r.get('steal_pct', 0):.0f} % | "
            f"{', '.join(f'{v:.3f}' for v in r['all_images_per_s'] if v)} |"
        )
    checks = []
    j1, j2 = results.get("jobs1", {}), results.get("jobs2", {})
    dk = results.get("dask", {})
    if "images_per_s" in j1 and "images_per_s" in j2:
        k = j2["images_per_s"] / j1["images_per_s"]
        checks.append(
            f"--jobs 2 / --jobs 1 = {k:.2f} (target >= 1.8): {'ok' if k >= 1.8 else 'MISSED'}"
        )
    if "images_per_s" in j2 and "images_per_s" in dk:
        k = dk["images_per_s"] / j2["images_per_s"]
        verdict = "ok" if k >= 0.85 else "MISSED"
        checks.append(f"Dask / --jobs 2 = {k:.2f} (target >= 0.85): {verdict}")
    peaks = [
        w["peak_mb"]
        for row in ("jobs1", "jobs2", "dask")
        for w in results.get(row, {}).get("workers", {}).values()
    ]
    if peaks:
        verdict = "ok" if max(peaks) < 1024 else "MISSED"
        checks.append(f"peak memory per worker {max(peaks):.0f} MB (target < 1024): {verdict}")
    lines += [""] + [f"- {c}" for c in checks]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
