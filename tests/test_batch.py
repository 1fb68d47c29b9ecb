"""Batch runs: bad files land in failures.csv, results survive interruption, resume, jobs, Dask."""

from __future__ import annotations

import csv
import json
import os
import platform
import stat
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from photoruler import batch
from photoruler.batch import (
    FAILURES_CSV,
    MEASUREMENTS_CSV,
    MEASUREMENTS_JSONL,
    BatchSummary,
    expand_inputs,
    run_batch,
)
from photoruler.config import MeasureOptions
from photoruler.errors import ConfigError, OutputExistsError, OutputWriteError

# ~0.1 s per photo: small, sharp, top-down; corner refinement kept cheap for speed
OPTIONS = MeasureOptions(marker_size_mm=50.0, corner_refinement="subpix", uncertainty_samples=8)


def photo(seed: int, w: int = 700, h: int = 500, px_per_mm: float = 2.0) -> np.ndarray:
    """A top-down photo: a 50 mm DICT_5X5_50 marker, a rotated rectangle and a 40 mm disc."""
    rng = np.random.default_rng(seed)
    img = np.full((h, w, 3), 235, np.uint8)
    side = int(50 * px_per_mm)
    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_5X5_50)
    img[40 : 40 + side, 40 : 40 + side] = cv2.aruco.generateImageMarker(d, 0, side)[:, :, None]
    size = (rng.uniform(60, 110) * px_per_mm, rng.uniform(20, 45) * px_per_mm)
    centre = (w * 0.62 + rng.uniform(-30, 30), h * 0.5 + rng.uniform(-30, 30))
    box = cv2.boxPoints((centre, size, float(rng.uniform(0, 180))))
    cv2.fillPoly(img, [box.astype(np.int32)], (40, 60, 120), cv2.LINE_AA)
    cv2.circle(img, (int(w * 0.25), int(h * 0.72)), int(20 * px_per_mm), (90, 30, 30), -1)
    return cv2.GaussianBlur(img, (3, 3), 0.8)


@pytest.fixture(scope="module")
def jpegs(tmp_path_factory: pytest.TempPathFactory) -> list[bytes]:
    return [
        cv2.imencode(".jpg", photo(s), [cv2.IMWRITE_JPEG_QUALITY, 95])[1].tobytes()
        for s in range(4)
    ]


@pytest.fixture
def folder(tmp_path: Path, jpegs: list[bytes]) -> Path:
    """photos/: 3 good photos, a non-image, a truncated JPEG, an empty file, a symlink loop;
    photos/sub/: one more photo and a folder link back up (a loop for --recursive)."""
    root = tmp_path / "photos"
    (root / "sub").mkdir(parents=True)
    for i in range(3):
        (root / f"img{i}.jpg").write_bytes(jpegs[i])
    (root / "sub" / "deep.jpg").write_bytes(jpegs[3])
    (root / "notes.txt").write_text("not a photo\n")
    (root / "truncated.jpg").write_bytes(jpegs[0][: len(jpegs[0]) // 2])
    (root / "empty.jpg").write_bytes(b"")
    os.symlink("loop.jpg", root / "loop.jpg")
    os.symlink("..", root / "sub" / "up")
    (root / ".DS_Store").write_bytes(b"\0\0")  # hidden: skipped
    return root


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text("utf-8").splitlines()]


def strip_timing(doc: Any) -> Any:
    if isinstance(doc, dict):
        return {k: strip_timing(v) for k, v in doc.items() if k not in ("seconds",)}
    if isinstance(doc, list):
        return [strip_timing(v) for v in doc]
    return doc


def results(out: Path, root: Path | None = None) -> dict[str, Any]:
    """The run's tables, with file names made relative so that two folders compare."""

    def rel(s: str) -> str:
        s = s.removeprefix("file://")
        return os.path.relpath(s, root) if root is not None and os.path.isabs(s) else s

    docs = {
        rel(d["image"]): strip_timing({**d, "image": ""})
        for d in read_jsonl(out / MEASUREMENTS_JSONL)
    }
    rows = [{**r, "file": rel(r["file"])} for r in read_csv(out / MEASUREMENTS_CSV)]
    fails = [{**r, "file": rel(r["file"])} for r in read_csv(out / FAILURES_CSV)]
    return {"docs": docs, "rows": rows, "failures": fails}


def run(inputs: list[Any], out: Path, **kw: Any) -> BatchSummary:
    kw.setdefault("options", OPTIONS)
    kw.setdefault("progress", False)
    return run_batch(inputs, out, **kw)


def test_bad_files_land_in_failures_and_the_rest_is_measured(folder: Path, tmp_path: Path) -> None:
    out = tmp_path / "results"
    s = run([folder], out, recursive=True)
    assert (s.measured, s.failed, s.total) == (4, 5, 9)
    assert s.exit_code == 1
    fails = {Path(r["file"]).name: r for r in read_csv(out / FAILURES_CSV)}
    assert set(fails) == {"notes.txt", "truncated.jpg", "empty.jpg", "loop.jpg", "up"}
    assert list(read_csv(out / FAILURES_CSV)[0]) == ["file", "category", "exit_code", "message"]
    for r in fails.values():
        assert (r["category"], r["exit_code"]) == ("unreadable", "4")
        assert "\n" not in r["message"]
    assert "not an image" in fails["notes.txt"]["message"]
    assert "empty" in fails["empty.jpg"]["message"]
    assert "truncated" in fails["truncated.jpg"]["message"]
    assert "symlink loop" in fails["loop.jpg"]["message"]
    assert "symlink loop" in fails["up"]["message"]
    docs = read_jsonl(out / MEASUREMENTS_JSONL)
    names = [Path(d["image"]).name for d in docs]
    assert names == ["img0.jpg", "img1.jpg", "img2.jpg", "deep.jpg"]  # input order
    for d in docs:  # the single-measure schema
        assert {"image", "image_size_px", "units", "markers", "objects", "warnings"} <= set(d)
        assert len(d["objects"]) == 2
    rows = read_csv(out / MEASUREMENTS_CSV)
    assert len(rows) == 8  # one row per object
    assert {"file", "object_id", "length_mm", "width_mm", "flags", "warnings"} <= set(rows[0])
    disc = [float(r["length_mm"]) for r in rows if abs(float(r["length_mm"]) - 40) < 2]
    assert len(disc) == 4 and all(abs(v - 40) < 1.0 for v in disc)
    assert not list(out.glob("*.tmp")) and not list(out.glob(".*.tmp"))


def test_not_recursive_and_globs(folder: Path, tmp_path: Path) -> None:
    files, fails = expand_inputs([folder])
    assert sorted(f.name for f in files) == [
        "empty.jpg",
        "img0.jpg",
        "img1.jpg",
        "img2.jpg",
        "notes.txt",
        "truncated.jpg",
    ]
    assert [Path(f.file).name for f in fails] == ["loop.jpg"]
    files, fails = expand_inputs(
        [str(folder / "img*.jpg"), str(folder / "sub" / "*.jpg"), str(folder / "img0.jpg")]
    )
    assert [f.name for f in files] == [
        "img0.jpg",
        "img1.jpg",
        "img2.jpg",
        "deep.jpg",
    ]  # no duplicates
    files, fails = expand_inputs([str(folder / "**" / "*.jpg")], recursive=True)
    assert "sub/deep.jpg" in [f.name for f in files]
    files, fails = expand_inputs([str(tmp_path / "nothing-*.jpg"), str(tmp_path / "missing.jpg")])
    assert not files
    assert [f.category for f in fails] == ["usage", "unreadable"]
    assert "no file matches" in fails[0].message and "not found" in fails[1].message


def test_resume_skips_done_files_and_repairs_an_interrupted_run(
    folder: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "results"
    first = run([folder], out)
    assert first.processed == 7
    reference = results(out)
    calls: list[str] = []
    real = batch._measure_loaded

    def counting(loaded: Any, options: Any, source: str) -> Any:
        calls.append(source)
        return real(loaded, options, source)

    monkeypatch.setattr(batch, "_measure_loaded", counting)
    again = run([folder], out, resume=True)
    assert calls == [] and again.skipped == 6  # every file, also those that failed
    assert again.processed == 0 and results(out) == reference and again.exit_code == 1

    # a killed machine: two files lost their done-markers, the JSONL ends in half a line
    done = sorted((out / ".photoruler" / "done").glob("*.json"))
    victims = [json.loads(p.read_text())["source"] for p in done]
    lost = [
        p for p, src in zip(done, victims, strict=True) if src.endswith(("img1.jpg", "img2.jpg"))
    ]
    for p in lost:
        p.unlink()
    with open(out / MEASUREMENTS_JSONL, "a") as f:
        f.write('{"image": "half a li')
    with open(out / MEASUREMENTS_CSV, "a") as f:
        f.write("half,a,row")
    s = run([folder], out, resume=True)
    assert sorted(Path(c).name for c in calls) == ["img1.jpg", "img2.jpg"]
    assert s.processed == 2 and results(out) == reference


def test_interrupt_keeps_finished_work(
    folder: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "results"
    real = batch._measure_loaded
    n = {"calls": 0}

    def ctrl_c_on_third(loaded: Any, options: Any, source: str) -> Any:
        n["calls"] += 1
        if n["calls"] == 3:
            raise KeyboardInterrupt
        return real(loaded, options, source)

    monkeypatch.setattr(batch, "_measure_loaded", ctrl_c_on_third)
    s = run([folder / "img0.jpg", folder / "img1.jpg", folder / "img2.jpg", folder / "sub"], out)
    assert s.interrupted and s.exit_code == 130
    assert s.measured == 2 and len(read_jsonl(out / MEASUREMENTS_JSONL)) == 2
    assert "resume" in batch.format_summary(s)
    monkeypatch.setattr(batch, "_measure_loaded", real)
    s = run(
        [folder / "img0.jpg", folder / "img1.jpg", folder / "img2.jpg", folder / "sub"],
        out,
        resume=True,
    )
    assert (s.skipped, s.processed, s.measured, s.exit_code) == (2, 2, 4, 0)
    assert [Path(d["image"]).name for d in read_jsonl(out / MEASUREMENTS_JSONL)] == [
        "img0.jpg",
        "img1.jpg",
        "img2.jpg",
        "deep.jpg",
    ]


def test_never_overwrites_without_force(folder: Path, tmp_path: Path) -> None:
    out = tmp_path / "results"
    out.mkdir()
    (out / "README.txt").write_text("mine")  # other files in --out are fine and kept
    run([folder / "img0.jpg"], out)
    before = (out / MEASUREMENTS_JSONL).read_bytes()
    with pytest.raises(OutputExistsError, match="--force"):
        run([folder / "img1.jpg"], out)
    assert (out / MEASUREMENTS_JSONL).read_bytes() == before
    with pytest.raises(ConfigError, match="other settings"):
        run([folder / "img1.jpg"], out, resume=True, options=MeasureOptions(marker_size_mm=40.0))
    s = run([folder / "img1.jpg"], out, force=True)
    assert s.measured == 1 and (out / "README.txt").read_text() == "mine"
    assert [Path(d["image"]).name for d in read_jsonl(out / MEASUREMENTS_JSONL)] == ["img1.jpg"]
    (tmp_path / "user").mkdir()
    (tmp_path / "user" / "measurements.csv").write_text("theirs")
    with pytest.raises(OutputExistsError):
        run([folder / "img1.jpg"], tmp_path / "user", resume=True)
    assert (tmp_path / "user" / "measurements.csv").read_text() == "theirs"


def test_an_output_folder_that_cannot_be_made_is_one_error(folder: Path, tmp_path: Path) -> None:
    blocker = tmp_path / "taken"
    blocker.write_text("a file where a folder should be")
    with pytest.raises(OutputWriteError, match=r"cannot make the output folder .*taken/out"):
        run([folder / "img0.jpg"], blocker / "out")
    assert blocker.read_text() == "a file where a folder should be"


def test_outputs_per_photo_and_too_large(folder: Path, tmp_path: Path) -> None:
    out = tmp_path / "results"
    big = tmp_path / "big.png"
    cv2.imwrite(str(big), np.zeros((1200, 1000, 3), np.uint8))
    opts = MeasureOptions(marker_size_mm=50.0, corner_refinement="subpix", max_pixels=1_000_000)
    s = run(
        [folder / "img0.jpg", folder / "sub", big],
        out,
        options=opts,
        annotate=True,
        svg=True,
        dxf=True,
        offset_mm=2.0,
    )
    assert (s.measured, s.failed) == (2, 1)
    (fail,) = read_csv(out / FAILURES_CSV)
    assert fail["category"] == "unreadable" and "over the limit" in fail["message"]
    for stem in ("img0", "deep"):
        assert cv2.imread(str(out / "annotated" / f"{stem}.jpg")).shape == (500, 700, 3)
        assert (out / "outlines" / f"{stem}.svg").read_text().startswith("<?xml")
        ezdxf = pytest.importorskip("ezdxf")
        doc = ezdxf.readfile(out / "outlines" / f"{stem}.dxf")
        assert len(doc.modelspace().query("LWPOLYLINE")) == 2
    if os.name == "posix":  # each with the mode any new file gets (not private to the owner)
        umask = os.umask(0)
        os.umask(umask)
        written = [p for p in out.rglob("*") if p.is_file() and ".photoruler" not in p.parts]
        assert len(written) >= 9
        for p in written:
            assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask, p


def test_jobs_2_equals_jobs_1(folder: Path, tmp_path: Path) -> None:
    one = run([folder], tmp_path / "one", recursive=True, jobs=1)
    two = run([folder], tmp_path / "two", recursive=True, jobs=2)
    assert (one.measured, one.failed) == (two.measured, two.failed) == (4, 5)
    assert results(tmp_path / "one") == results(tmp_path / "two")
    assert len(two.worker_peak_rss_mb) >= 1


def test_fsspec_urls(folder: Path, tmp_path: Path) -> None:
    pytest.importorskip("fsspec")
    s = run([f"file://{folder}/img*.jpg"], tmp_path / "url")
    local = run([str(folder / "img*.jpg")], tmp_path / "local")
    assert s.measured == local.measured == 3
    assert results(tmp_path / "url") == results(tmp_path / "local")


def test_dask_local_cluster_equals_local_run(folder: Path, tmp_path: Path) -> None:
    distributed = pytest.importorskip("dask.distributed")
    run([folder], tmp_path / "local", recursive=True)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        s = run(
            [folder],
            tmp_path / "dask",
            recursive=True,
            annotate=True,
            dask_address=cluster.scheduler_address,
        )
    assert (s.measured, s.failed, s.exit_code) == (4, 5, 1)
    assert results(tmp_path / "dask") == results(tmp_path / "local")
    assert len(list((tmp_path / "dask" / "annotated").rglob("*.jpg"))) == 4


def test_dask_missing_gives_install_hint(
    monkeypatch: pytest.MonkeyPatch, folder: Path, tmp_path: Path
) -> None:
    import builtins

    real_import: Callable[..., Any] = builtins.__import__

    def no_dask(name: str, *a: Any, **k: Any) -> Any:
        if name.startswith("dask"):
            raise ImportError(name)
        return real_import(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_dask)
    with pytest.raises(ConfigError, match=r"pip install \"photoruler\[dask\]\""):
        run([folder / "img0.jpg"], tmp_path / "d", dask_address="tcp://127.0.0.1:1")


def test_unreadable_file(folder: Path, tmp_path: Path) -> None:
    if os.geteuid() == 0:
        pytest.skip("root reads every file")
    p = folder / "img0.jpg"
    p.chmod(0)
    try:
        s = run([p], tmp_path / "r")
    finally:
        p.chmod(0o644)
    (fail,) = read_csv(tmp_path / "r" / FAILURES_CSV)
    assert s.exit_code == 1 and "permission denied" in fail["message"]


def huge_png_header(width: int, height: int) -> bytes:
    """A PNG whose header claims ``width`` x ``height`` (the pixel data is cut short)."""
    import struct
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64))


def test_a_200_megapixel_image_is_refused_quickly(folder: Path, tmp_path: Path) -> None:
    (folder / "huge.png").write_bytes(huge_png_header(20_000, 10_000))
    s = run(
        [folder / "huge.png", folder / "img0.jpg"],
        tmp_path / "r",
        options=MeasureOptions(marker_size_mm=50.0, corner_refinement="subpix"),
    )
    (fail,) = read_csv(tmp_path / "r" / FAILURES_CSV)
    assert (s.measured, s.failed) == (1, 1)
    assert (
        fail["category"] == "unreadable"
        and "200 MP" in fail["message"]
        and "limit" in fail["message"]
    )


# ------------------------------------------------------------------------------ the CLI


def cli_run(args: list[str]) -> Any:
    from click.testing import CliRunner

    from photoruler.cli import cli

    return CliRunner().invoke(cli, args)


def test_cli_batch_exit_codes_and_outputs(folder: Path, tmp_path: Path) -> None:
    out = tmp_path / "results"
    args = ["measure", str(folder), "--marker-size", "50", "--corners", "subpix", "--out", str(out)]
    r = cli_run([*args, "-q", "--svg", "--dxf", "--fit-test", "--offset", "2"])
    assert r.exit_code == 1, r.output  # some files failed
    assert r.stderr == "" and r.stdout == ""  # --quiet
    assert len(read_csv(out / FAILURES_CSV)) == 4
    assert sorted(p.name for p in (out / "outlines").iterdir()) == [
        f"img{i}.{ext}" for i in range(3) for ext in ("dxf", "svg")
    ]
    assert len(list((out / "fit-test").glob("*.pdf"))) == 3
    r = cli_run(args)
    assert r.exit_code == 2 and r.stderr.startswith("Error: ") and "--force" in r.stderr
    assert r.stderr.count("\n") == 1
    r = cli_run([*args, "--resume", "--svg", "--dxf", "--fit-test", "--offset", "2"])
    assert r.exit_code == 1 and "already done" in r.stderr
    ok = tmp_path / "ok"
    r = cli_run(
        [
            "measure",
            str(folder / "img*.jpg"),
            "--marker-size",
            "50",
            "--corners",
            "subpix",
            "--out",
            str(ok),
            "--jobs",
            "1",
        ]
    )
    assert r.exit_code == 0, r.output
    assert "measured 3 of 3 photos" in r.stderr
    r = cli_run(["measure", str(folder), "--marker-size", "50"])
    assert r.exit_code == 2 and "--out" in r.stderr


def test_cli_single_photo_outlines(folder: Path, tmp_path: Path) -> None:
    svg, dxf, pdf = tmp_path / "o.svg", tmp_path / "o.dxf", tmp_path / "fit.pdf"
    base = ["measure", str(folder / "img0.jpg"), "--marker-size", "50", "--corners", "subpix"]
    r = cli_run(
        [*base, "--svg", str(svg), "--dxf", str(dxf), "--fit-test", str(pdf), "--simplify", "0.2"]
    )
    assert r.exit_code == 0, r.output
    assert svg.read_text().startswith("<?xml") and pdf.read_bytes().startswith(b"%PDF")
    r = cli_run([*base, "--svg", str(svg)])
    assert r.exit_code == 2 and "--force" in r.stderr
    r = cli_run([*base, "--dxf", "--json"])
    assert r.exit_code == 2 and "file name" in r.stderr


def test_lock_refuses_a_second_run_into_the_same_folder(folder: Path, tmp_path: Path) -> None:
    out = tmp_path / "results"
    (out / ".photoruler").mkdir(parents=True)
    (out / ".photoruler" / "lock").write_text(f"{platform.node()}:{os.getpid()}")
    with pytest.raises(ConfigError, match="another photoruler batch"):
        run([folder / "img0.jpg"], out)
    (out / ".photoruler" / "lock").write_text(f"{platform.node()}:999999999")  # stale
    assert run([folder / "img0.jpg"], out).measured == 1
    assert not (out / ".photoruler" / "lock").exists()


def _synth_photos(folder: Path, n: int) -> list[Any]:
    """``n`` photoruler.synth "flat" scenes with a 50 mm marker, saved as PNG; their truths."""
    synth = pytest.importorskip("photoruler.synth")
    folder.mkdir(parents=True, exist_ok=True)
    truths = []
    for seed in range(200):
        scene = synth.random_scene(seed, "flat", image_size_px=(1024, 768))
        if scene.markers[0].size_mm != 50.0 or scene.markers[0].dictionary != "DICT_5X5_50":
            continue
        image, truth = synth.render(scene)
        cv2.imwrite(str(folder / f"scene{seed:03d}.png"), image)
        truths.append(truth)
        if len(truths) == n:
            break
    return truths


def test_end_to_end_on_synthetic_photos(tmp_path: Path) -> None:
    import photoruler
    from photoruler.report.outlines import polygon_area

    truths = _synth_photos(tmp_path / "synth", 2)
    out = tmp_path / "results"
    s = run([tmp_path / "synth"], out, options=MeasureOptions(marker_size_mm=50.0), svg=True)
    assert (s.measured, s.failed) == (2, 0)
    docs = read_jsonl(out / MEASUREMENTS_JSONL)
    for doc, truth, png in zip(
        docs, truths, sorted((tmp_path / "synth").glob("*.png")), strict=True
    ):
        direct = photoruler.measure(png, marker_size_mm=50.0)  # the same as one measure
        assert strip_timing(doc) == strip_timing(json.loads(json.dumps(direct.to_dict())))
        assert len(doc["objects"]) == len(truth.objects)
        got = sorted(o["length_mm"] for o in doc["objects"])
        want = sorted(o.length_mm for o in truth.objects)
        np.testing.assert_allclose(got, want, rtol=0.03, atol=1.0)
        # the SVG outlines are the measured outlines, in mm, with the true areas
        _, paths = _svg_paths(out / "outlines" / f"{png.stem}.svg")
        for o in direct.objects:
            assert polygon_area(paths[o.id]) == pytest.approx(o.area_mm2, rel=1e-4)


def _svg_paths(path: Path) -> tuple[Any, dict[int, np.ndarray]]:
    import re
    import xml.etree.ElementTree as ET

    ns = "{http://www.w3.org/2000/svg}"
    root = ET.parse(path).getroot()
    out = {}
    for g in root.iter(f"{ns}g"):
        d = next(iter(g.iter(f"{ns}path"))).get("d", "")
        nums = [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?", d)]
        out[int(g.get("id", "").removeprefix("object-"))] = np.array(nums).reshape(-1, 2)
    return root, out


_FAULTS_SCRIPT = """
import resource, sys
import numpy as np
from photoruler.batch import keep_freed_memory
if sys.argv[1] == "tuned" and not keep_freed_memory():
    print("untuned")
    raise SystemExit
def photo():  # a 12 MP BGR photo's worth of memory, written as a decoder would
    a = np.empty(36_000_000, np.uint8)
    a[::4096] = 1
    return a
photo()
f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
photo()
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc")
def test_batch_workers_reuse_freed_photo_memory() -> None:
    # a fresh process each: the tuning lasts for the rest of a process's life
    def faults(mode: str) -> str:
        run = subprocess.run(
            [sys.executable, "-c", _FAULTS_SCRIPT, mode], capture_output=True, text=True, check=True
        )
        return run.stdout.strip()

    plain, tuned = faults("plain"), faults("tuned")
    if tuned == "untuned":
        pytest.skip("not glibc")
    # untuned, the second photo-sized array is a fresh mmap that faults in again (4 KiB pages,
    # or 2 MiB ones where NumPy asks for transparent huge pages: at least 17 faults, each
    # zeroing its page); tuned, it reuses the first one's memory
    assert int(plain) >= 17
    assert int(tuned) * 10 < int(plain)
