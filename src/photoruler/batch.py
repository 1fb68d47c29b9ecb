"""Batch measurement: many photos, several processes or a Dask cluster, resumable results.

A face on the core, like the CLI: it calls :func:`photoruler.pipeline.measure_image`,
:mod:`photoruler.io` and :mod:`photoruler.report`; nothing in the core imports it.

Output folder (``out_dir``)::

    measurements.csv      one row per object (file, object id, every measure, warning flags)
    measurements.jsonl    one JSON document per measured image (the single-image schema)
    failures.csv          file, category, exit_code, message: one row per file that failed
    annotated/NAME.jpg    with ``annotate=True``
    outlines/NAME.svg     with ``svg=True`` (and ``.dxf`` with ``dxf=True``)
    fit-test/NAME.pdf     with ``fit_test=True``
    .photoruler/          run settings and one done-marker per file, for ``resume=True``

Every finished image is first recorded in its own done-marker (written to a temporary file
and renamed, so it is whole or absent), then appended to the three tables with one
``write`` per image, flushed and fsynced. An interrupted run therefore keeps everything that
finished; ``resume=True`` skips files with a done-marker and rebuilds the tables from the
markers, which also drops a half-written last line left by a killed machine. At the end of
every run the tables are rewritten atomically in input order, so results do not depend on
``jobs`` or on the order in which the workers finished.

Each job is one process measuring one photo at a time on one CPU core (OpenCV's own
threads are set to 1), so ``jobs=N`` uses N cores.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import errno
import glob
import hashlib
import io
import json
import os
import platform
import stat
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import TYPE_CHECKING, Any

from .config import UNITS_PER_MM, MeasureOptions
from .errors import (
    NO_OBJECT_WARNING,
    ConfigError,
    ImageReadError,
    NoObjectError,
    OutputExistsError,
    OutputWriteError,
    PhotorulerError,
)
from .files import write_atomic
from .report.fit_test import PAPER_SIZES_MM
from .report.outlines import validate_outline_options

if TYPE_CHECKING:  # pragma: no cover
    from .types import LoadedImage, Measurement

MEASUREMENTS_CSV = "measurements.csv"
MEASUREMENTS_JSONL = "measurements.jsonl"
FAILURES_CSV = "failures.csv"
ANNOTATED_DIR = "annotated"
OUTLINES_DIR = "outlines"
FIT_TEST_DIR = "fit-test"
STATE_DIR = ".photoruler"
FAILURE_FIELDS = ("file", "category", "exit_code", "message")
OWNED_NAMES = (
    MEASUREMENTS_CSV,
    MEASUREMENTS_JSONL,
    FAILURES_CSV,
    ANNOTATED_DIR,
    OUTLINES_DIR,
    FIT_TEST_DIR,
    STATE_DIR,
)
DASK_HINT = 'the --dask option needs dask.distributed: pip install "photoruler[dask]"'
FSSPEC_HINT = 'reading URLs needs fsspec: pip install "photoruler[dask]" (and s3fs, gcsfs, ...)'
STATE_VERSION = 1
WORKER_MAX_TASKS = 500  # a pool worker is replaced after this many photos (bounds any leak)
_GLOB_MAGIC = set("*?[")

# ------------------------------------------------------------------------------ data types


@dataclass(frozen=True, slots=True)
class BatchInput:
    """One file to measure: ``source`` as read (path or URL), ``name`` for its outputs."""

    source: str
    name: str  # relative posix path below its input root, e.g. "trip/IMG_0001.jpg"
    local: bool = True

    @property
    def key(self) -> str:
        """Stable id of this input (its done-marker's name)."""
        return hashlib.sha1(self.source.encode("utf-8")).hexdigest()[:24]


@dataclass(frozen=True, slots=True)
class Failure:
    """One row of failures.csv."""

    file: str
    category: str
    exit_code: int
    message: str

    def as_row(self) -> dict[str, str]:
        """The CSV row."""
        return {
            "file": self.file,
            "category": self.category,
            "exit_code": str(self.exit_code),
            "message": self.message,
        }


@dataclass(slots=True)
class BatchSummary:
    """What a batch run did. ``exit_code``: 0 all measured, 1 some failed, 130 interrupted."""

    out_dir: str
    total: int = 0  # files to measure (given, and in the results of resumed runs)
    measured: int = 0  # files measured (in the results)
    failed: int = 0  # files in failures.csv
    skipped: int = 0  # files already done by an earlier run (resume)
    processed: int = 0  # files finished by this run
    objects: int = 0  # objects measured, all files
    seconds: float = 0.0  # wall time of this run
    interrupted: bool = False
    worker_peak_rss_mb: dict[str, float] = field(default_factory=dict)  # worker -> peak RSS
    worker_rss_mb: dict[str, list[float]] = field(default_factory=dict)  # RSS after each photo

    def _record_rss(self, worker: str, peak_mb: float, now_mb: float) -> None:
        self.worker_peak_rss_mb[worker] = max(self.worker_peak_rss_mb.get(worker, 0.0), peak_mb)
        trace = self.worker_rss_mb.setdefault(worker, [])
        trace.append(now_mb)
        if len(trace) > 4096:  # bounded: keep every other sample
            del trace[::2]

    @property
    def exit_code(self) -> int:
        """0 when every file was measured, 1 when some failed, 130 when interrupted."""
        if self.interrupted:
            return 130
        return 1 if self.failed else 0

    @property
    def images_per_s(self) -> float:
        """Files finished by this run per second of wall time."""
        return self.processed / self.seconds if self.seconds > 0 else 0.0


def format_summary(s: BatchSummary) -> str:
    """One line for the terminal, e.g. ``measured 198 of 200 photos (312 objects), 2 failed``."""
    parts = [f"measured {s.measured} of {s.total} photos ({s.objects} objects)"]
    if s.failed:
        parts.append(f"{s.failed} failed (see {os.path.join(s.out_dir, FAILURES_CSV)})")
    if s.skipped:
        parts.append(f"{s.skipped} already done")
    if s.processed:
        parts.append(f"{s.images_per_s:.2f} images/s")
    line = ", ".join(parts) + f"; results in {s.out_dir}"
    if s.interrupted:
        line = f"interrupted: {line}; run again with --resume to finish"
    return line


# ------------------------------------------------------------------------ input expansion


def _is_url(text: str) -> bool:
    head, sep, _ = text.partition("://")
    return bool(sep) and head.replace("+", "").replace("-", "").isalnum() and len(head) > 1


def _has_magic(text: str) -> bool:
    return any(ch in _GLOB_MAGIC for ch in text)


def _hidden(name: str) -> bool:
    return name.startswith(".")


def _unreadable(source: str, reason: str) -> Failure:
    err = ImageReadError(f"cannot read {source!r}: {reason}")
    return Failure(source, err.category, err.exit_code, str(err))


def _os_reason(e: OSError) -> str:
    if e.errno == errno.ELOOP:
        return "symlink loop (the link points back to itself)"
    if e.errno == errno.ENOENT:
        return "file not found"
    if e.errno in (errno.EACCES, errno.EPERM):
        return "permission denied"
    return e.strerror or type(e).__name__


def _rel(path: str, root: str) -> str:
    rel = os.path.relpath(path, root) if root else path
    if rel.startswith(".."):
        rel = os.path.basename(path)
    return PurePosixPath(*Path(rel).parts).as_posix()


class _Expander:
    """Collects files from paths, folders, globs and URLs, without duplicates."""

    def __init__(self, *, recursive: bool, exclude: Sequence[str]) -> None:
        self.recursive = recursive
        self.exclude = [os.path.realpath(p) for p in exclude]
        self.files: list[BatchInput] = []
        self.failures: list[Failure] = []
        self._seen: set[str] = set()

    def _excluded(self, real: str) -> bool:
        return any(real == e or real.startswith(e + os.sep) for e in self.exclude)

    def _add(self, source: str, name: str, *, local: bool = True, real: str | None = None) -> None:
        ident = real or source
        if ident in self._seen:
            return
        self._seen.add(ident)
        self.files.append(BatchInput(source=source, name=name, local=local))

    def _fail(self, f: Failure) -> None:
        if f.file not in self._seen:
            self._seen.add(f.file)
            self.failures.append(f)

    def add(self, text: str) -> None:
        if _is_url(text) and not text.startswith("file://"):
            self._add_url(text)
        elif _is_url(text):
            self.add(text[len("file://") :])
        elif _has_magic(text) and not os.path.lexists(text):
            self._add_glob(text)
        else:
            self._add_path(text, root=os.path.dirname(text), explicit=True)

    def _add_path(self, path: str, *, root: str, explicit: bool) -> None:
        try:
            st = os.stat(path)
        except OSError as e:
            self._fail(_unreadable(path, _os_reason(e)))
            return
        real = os.path.realpath(path)
        if self._excluded(real):
            return
        if stat.S_ISDIR(st.st_mode):
            if explicit or self.recursive:
                self._walk(path)
            return
        self._add(path, _rel(path, root), real=real)

    def _walk(self, top: str) -> None:
        visited: set[tuple[int, int]] = set()

        def walk(d: str, ancestors: frozenset[tuple[int, int]]) -> None:
            try:
                st = os.stat(d)
            except OSError as e:
                self._fail(_unreadable(d, _os_reason(e)))
                return
            ident = (st.st_dev, st.st_ino)
            if ident in ancestors:
                self._fail(
                    _unreadable(d, "symlink loop (the folder links back to one above it); skipped")
                )
                return
            if ident in visited:  # the same folder reached through a second link
                return
            visited.add(ident)
            try:
                with os.scandir(d) as it:
                    entries = sorted(it, key=lambda e: e.name)
            except OSError as e:
                self._fail(_unreadable(d, _os_reason(e)))
                return
            subdirs = []
            for entry in entries:
                if _hidden(entry.name):
                    continue
                path = os.path.join(d, entry.name)
                try:
                    is_dir = entry.is_dir()  # follows symlinks
                    if not is_dir:
                        os.stat(path)  # a dangling link or a loop fails here
                except OSError as e:
                    self._fail(_unreadable(path, _os_reason(e)))
                    continue
                real = os.path.realpath(path)
                if self._excluded(real):
                    continue
                if is_dir:
                    subdirs.append(path)
                else:
                    self._add(path, _rel(path, top), real=real)
            if self.recursive:
                for sub in subdirs:
                    walk(sub, ancestors | {ident})

        walk(top, frozenset())

    def _add_glob(self, pattern: str) -> None:
        matches = sorted(glob.glob(pattern, recursive=self.recursive))
        root = _glob_root(pattern)
        if not matches:
            err = ConfigError(f"no file matches {pattern!r}")
            self._fail(Failure(pattern, err.category, err.exit_code, str(err)))
            return
        for p in matches:
            if os.path.isdir(p):
                if self.recursive:
                    self._walk(p)
                continue
            if not _hidden(os.path.basename(p)):
                self._add_path(p, root=root, explicit=False)

    def _add_url(self, url: str) -> None:
        fs, path = _url_to_fs(url)
        try:
            if _has_magic(path):
                root = _glob_root(path)
                infos = fs.glob(path, detail=True)
                if not infos:
                    err = ConfigError(f"no file matches {url!r}")
                    self._fail(Failure(url, err.category, err.exit_code, str(err)))
                    return
            elif fs.isdir(path):
                root = path
                if self.recursive:
                    infos = fs.find(path, detail=True)
                else:
                    infos = {i["name"]: i for i in fs.ls(path, detail=True)}
            elif fs.exists(path):
                root, infos = str(PurePosixPath(path).parent), {path: {"type": "file"}}
            else:
                self._fail(_unreadable(url, "file not found"))
                return
        except OSError as e:
            self._fail(_unreadable(url, _os_reason(e)))
            return
        paths = sorted(p for p, info in infos.items() if info.get("type") != "directory")
        for p in paths:
            rel = str(PurePosixPath(p).relative_to(root)) if p.startswith(root) else p
            if any(_hidden(part) for part in PurePosixPath(rel).parts):
                continue
            self._add(fs.unstrip_protocol(p), rel.lstrip("/"), local=False)


def _glob_root(pattern: str) -> str:
    parts = PurePosixPath(pattern.replace(os.sep, "/")).parts
    fixed: list[str] = []
    for part in parts:
        if _has_magic(part):
            break
        fixed.append(part)
    return str(PurePosixPath(*fixed)) if fixed else ""


def _url_to_fs(url: str) -> tuple[Any, str]:
    try:
        import fsspec
    except ImportError:
        raise ConfigError(FSSPEC_HINT) from None
    try:
        fs, path = fsspec.core.url_to_fs(url)
    except (ImportError, ValueError) as e:
        raise ConfigError(f"cannot open {url!r}: {' '.join(str(e).split())}") from None
    return fs, path


def expand_inputs(
    inputs: Iterable[str | os.PathLike[str]],
    *,
    recursive: bool = False,
    exclude: Sequence[str | os.PathLike[str]] = (),
) -> tuple[list[BatchInput], list[Failure]]:
    """Turn files, folders, globs and fsspec URLs into a list of files to measure.

    Folders give their files (and, with ``recursive``, their sub-folders'); hidden entries
    (``.name``) are skipped; every other file is tried, so non-images end up in the failures.
    Globs (``'more/*.jpg'``, ``'**'`` with ``recursive``) are expanded here, so quoting them is
    fine. Symlinks are followed once: a file that links to itself and a folder that links back
    to one above it become failures rather than hangs; ``exclude`` (e.g. the output folder) is
    never entered. Files seen twice are measured once.

    Returns:
        ``(files, failures)``, files in input order (each input sorted by name).
    """
    ex = _Expander(recursive=recursive, exclude=[os.fspath(p) for p in exclude])
    for item in inputs:
        ex.add(os.fspath(item))
    _unique_names(ex.files)
    return ex.files, ex.failures


def _unique_names(files: list[BatchInput]) -> None:
    """Make output stems unique ("a.jpg" and "a.png" -> "a", "a-2"), case-insensitively."""
    used: set[str] = set()
    for i, f in enumerate(files):
        stem = str(PurePosixPath(f.name).with_suffix("")) or "image"
        cand, n = stem, 1
        while cand.lower() in used:
            n += 1
            cand = f"{stem}-{n}"
        used.add(cand.lower())
        suffix = PurePosixPath(f.name).suffix
        files[i] = dataclasses.replace(f, name=cand + suffix)


# ---------------------------------------------------------------------------- the worker


def _stem(name: str) -> str:
    return str(PurePosixPath(name).with_suffix(""))


def _measure_loaded(loaded: LoadedImage, options: MeasureOptions, source: str) -> Measurement:
    from .pipeline import measure_image

    return measure_image(loaded, options, source=source)


def _load(source: str, *, local: bool, max_pixels: int) -> LoadedImage:
    from . import io as pio

    if local:
        return pio.load_image(source, max_pixels=max_pixels)
    fs, path = _url_to_fs(source)
    try:
        with fs.open(path, "rb") as f:
            data = f.read()
    except FileNotFoundError:
        raise ImageReadError(f"cannot read image {source!r}: file not found") from None
    except OSError as e:
        raise ImageReadError(f"cannot read image {source!r}: {_os_reason(e)}") from None
    return pio.decode_image(data, source=source, max_pixels=max_pixels)


def _columns(units: str) -> list[str]:
    from .report.csv_report import header

    return list(header(units))


def _object_rows(m: Measurement, units: str) -> list[dict[str, Any]]:
    """One CSV row per object, as {column: value} (the single-measure CSV's columns)."""
    from .report.csv_report import rows

    cols = _columns(units)
    return [dict(zip(cols, r, strict=True)) for r in rows(m, units=units)]


def _document(m: Measurement) -> dict[str, Any]:
    from .report.json_report import to_dict

    return to_dict(m)


def _jsonable(doc: Any) -> Any:
    """Round-trip through JSON so the marker, the JSONL and the comparison see the same values."""
    return json.loads(json.dumps(doc, allow_nan=False, default=_json_default))


def _json_default(v: Any) -> Any:
    if hasattr(v, "tolist"):
        return v.tolist()
    if isinstance(v, tuple | set):
        return list(v)
    raise TypeError(f"{type(v).__name__} is not JSON serialisable")


def _artifacts(loaded: LoadedImage, m: Measurement, task: Mapping[str, Any]) -> dict[str, bytes]:
    """The per-image files requested, as {relative path: bytes}."""
    from .report import outlines

    want = task["artifacts"]
    stem = _stem(task["name"])
    oo = task["outline_options"]
    out: dict[str, bytes] = {}
    if want.get("annotate"):
        import cv2

        from .report.annotate import annotate

        img = annotate(loaded.pixels, m)
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90])
        if not ok:  # pragma: no cover
            raise ImageReadError(f"cannot encode the annotated image of {task['source']!r}")
        out[f"{ANNOTATED_DIR}/{stem}.jpg"] = buf.tobytes()
        del img, buf
    if want.get("svg"):
        out[f"{OUTLINES_DIR}/{stem}.svg"] = outlines.svg_bytes(m, **oo)
    if want.get("dxf"):
        out[f"{OUTLINES_DIR}/{stem}.dxf"] = outlines.dxf_bytes(m, **oo)
    if want.get("fit_test"):
        from .report.fit_test import fit_test_bytes

        out[f"{FIT_TEST_DIR}/{stem}.pdf"] = fit_test_bytes(m, paper=want.get("paper", "A4"), **oo)
    return out


def _peak_rss_mb() -> float:
    """Peak resident memory of this process (Linux: VmHWM, which a fork/exec does not inherit)."""
    try:
        with open("/proc/self/status", "rb") as f:
            for line in f:
                if line.startswith(b"VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        pass
    try:
        import resource

        kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        return kb / 1024.0 if sys.platform != "darwin" else kb / 2**20
    except (ImportError, OSError, AttributeError):  # pragma: no cover - Windows
        return 0.0


def _rss_now_mb() -> float:
    """Resident memory now (Linux /proc), else the peak."""
    try:
        with open("/proc/self/statm", "rb") as f:
            pages = int(f.read().split()[1])
        return pages * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError, AttributeError):
        return _peak_rss_mb()


def measure_task(task: Mapping[str, Any]) -> dict[str, Any]:
    """Measure one file for a batch (runs in a worker process or on a Dask worker).

    ``task`` is a small dict (source, name, options, requested outputs); the result is a small
    dict: the JSON document and CSV rows, or a failure; never the image itself. With
    ``task["out_dir"]`` set, the requested files (annotated image, SVG, DXF, PDF) are written
    there directly; otherwise (Dask, where workers may not share a disk) their bytes come
    back in ``result["artifacts"]``.
    """
    t0, cpu0 = time.perf_counter(), time.process_time()
    if task.get("one_thread"):  # a Dask worker
        _init_worker()
    res: dict[str, Any] = {
        "key": task["key"],
        "source": task["source"],
        "name": task["name"],
        "ok": False,
        "retry": False,
        "pid": f"{platform.node()}:{os.getpid()}",
    }
    try:
        opts: MeasureOptions = task["options"]
        loaded = _load(task["source"], local=task["local"], max_pixels=opts.max_pixels)
        m = _measure_loaded(loaded, opts, task["source"])
        if not m.objects:  # the single-photo measure fails with exit code 5 here too
            raise NoObjectError(f"{NO_OBJECT_WARNING} in {task['source']!r}")
        rows = _object_rows(m, task.get("units", "mm"))
        res.update(
            ok=True,
            document=_jsonable(_document(m)),
            rows=_jsonable(rows),
            objects=len(m.objects),
        )
        arts = _artifacts(loaded, m, task)
        del loaded
        out_dir = task.get("out_dir")
        if out_dir:
            for rel, data in arts.items():
                write_atomic(Path(out_dir) / rel, data, force=task["overwrite"])
            res["outputs"] = sorted(arts)
        else:
            res["artifacts"] = arts
            res["outputs"] = sorted(arts)
    except PhotorulerError as e:  # an output the disk refused is tried again on --resume
        res.update(
            ok=False,
            retry=isinstance(e, OutputWriteError),
            failure=[e.category, e.exit_code, _one_line(str(e))],
        )
        res.pop("document", None)
    except MemoryError:
        res.update(
            ok=False,
            retry=True,
            failure=["internal", 1, f"out of memory measuring {task['source']!r}"],
        )
    except Exception as e:  # a bug: record it, keep the batch going, retry on --resume
        msg = f"internal error ({type(e).__name__}): {_one_line(str(e))}"
        res.update(ok=False, retry=True, failure=["internal", 1, msg])
        res.pop("document", None)
    res["seconds"] = round(time.perf_counter() - t0, 4)
    res["cpu_seconds"] = round(time.process_time() - cpu0, 4)  # all threads of this process
    res["rss_mb"] = round(_peak_rss_mb(), 1)
    res["rss_now_mb"] = round(_rss_now_mb(), 1)
    return res


def _one_line(text: str) -> str:
    return " ".join(text.split()) or "unknown error"


def _init_worker() -> None:
    """Process-pool initializer: one CPU core per job, freed memory kept for the next photo."""
    with contextlib.suppress(Exception):
        import cv2

        cv2.setNumThreads(1)
    keep_freed_memory()


_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
# a 12 MP photo's pixels are 36 MB: over the largest mmap threshold glibc adapts to (32 MiB)
_MMAP_THRESHOLD_BYTES = 256 * 2**20
_TRIM_THRESHOLD_BYTES = 512 * 2**20
_malloc_tuned = False


def keep_freed_memory() -> bool:
    """Let this process keep the memory it frees for the next photo (glibc only; once per
    process, for the rest of its life). True where it took effect.

    glibc hands every allocation over its mmap threshold (adaptive, at most 32 MiB; Dask's
    nanny fixes it at 64 KiB with ``MALLOC_TRIM_THRESHOLD_``) straight back to the system when
    it is freed, so each of a 12 MP measurement's photo-sized arrays page-faults in afresh:
    about 8,000-11,000 faults, a sixth of the measuring time. With arrays up to 256 MiB taken
    from the heap and up to 512 MiB of free heap kept, a batch worker's next photo reuses
    them (``benchmarks/throughput.py``). A worker's resident memory then stays near its peak
    between photos instead of falling back; the batch faces call this for their worker
    processes, never the library's ``measure``.

    A Dask worker measures on a thread of its own, whose glibc arena (made before any task
    runs) unmaps a freed photo-sized heap whatever these settings say: start Dask workers
    with ``MALLOC_ARENA_MAX=1`` in their environment (one arena for every thread) for the
    same effect.
    """
    global _malloc_tuned
    if _malloc_tuned:
        return True
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        ok = bool(libc.mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD_BYTES)) and bool(
            libc.mallopt(_M_TRIM_THRESHOLD, _TRIM_THRESHOLD_BYTES)
        )
    except (OSError, AttributeError):  # not glibc (macOS, Windows, musl)
        return False
    _malloc_tuned = ok
    return ok


# ------------------------------------------------------------------- results on disk


class _Results:
    """The output folder: done-markers, streaming tables and the final atomic rebuild."""

    def __init__(self, out_dir: Path, columns: Sequence[str]) -> None:
        self.out = out_dir
        self.state = out_dir / STATE_DIR
        self.done = self.state / "done"
        self.columns = list(columns)

    # -- settings and markers
    def settings_path(self) -> Path:
        return self.state / "run.json"

    def read_settings(self) -> dict[str, Any] | None:
        try:
            return dict(json.loads(self.settings_path().read_text("utf-8")))
        except (OSError, ValueError):
            return None

    def write_settings(self, settings: Mapping[str, Any]) -> None:
        data = json.dumps(settings, indent=1, sort_keys=True).encode()
        write_atomic(self.settings_path(), data, force=True)

    def markers(self) -> dict[str, dict[str, Any]]:
        out: dict[str, dict[str, Any]] = {}
        if not self.done.is_dir():
            return out
        for p in sorted(self.done.glob("*.json")):
            try:
                rec = json.loads(p.read_text("utf-8"))
            except (OSError, ValueError):
                p.unlink(missing_ok=True)  # cannot happen with renames, but never trust it
                continue
            out[p.stem] = rec
        return out

    def mark(self, rec: Mapping[str, Any]) -> None:
        data = json.dumps(rec, separators=(",", ":"), allow_nan=False).encode()
        write_atomic(self.done / f"{rec['key']}.json", data, force=True)

    # -- streaming appends
    def append(self, rec: Mapping[str, Any]) -> None:
        """Add one finished file to the tables: one write per table, then fsync."""
        if rec["ok"]:
            self._append(MEASUREMENTS_JSONL, lambda new: _jsonl_line(rec["document"]))
            cols = self.columns
            if rec.get("rows"):
                self._append(MEASUREMENTS_CSV, lambda new: _csv_text(cols, rec["rows"], new))
        else:
            row = [_failure(rec).as_row()]
            self._append(FAILURES_CSV, lambda new: _csv_text(FAILURE_FIELDS, row, new))

    def _append(self, name: str, text: Callable[[bool], str]) -> None:
        fd = os.open(self.out / name, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            new = os.fstat(fd).st_size == 0
            os.write(fd, text(new).encode("utf-8"))
            os.fsync(fd)
        finally:
            os.close(fd)

    # -- rebuild
    def rebuild(self, order: Sequence[str] = ()) -> tuple[int, int, int]:
        """Rewrite the three tables from the markers, atomically; return (ok, failed, objects)."""
        recs = self.markers()
        rank = {k: i for i, k in enumerate(order)}
        keys = sorted(recs, key=lambda k: (rank.get(k, len(rank)), recs[k].get("source", "")))
        jsonl: list[str] = []
        rows: list[dict[str, Any]] = []
        fails: list[dict[str, str]] = []
        ok = failed = objects = 0
        for k in keys:
            rec = recs[k]
            if rec.get("ok"):
                ok += 1
                objects += len(rec.get("rows") or [])
                jsonl.append(_jsonl_line(rec["document"]))
                rows.extend(rec.get("rows") or [])
            else:
                failed += 1
                fails.append(_failure(rec).as_row())
        write_atomic(self.out / MEASUREMENTS_JSONL, "".join(jsonl).encode(), force=True)
        csv_text = _csv_text(self.columns, rows)
        write_atomic(self.out / MEASUREMENTS_CSV, csv_text.encode(), force=True)
        failures_text = _csv_text(FAILURE_FIELDS, fails)
        write_atomic(self.out / FAILURES_CSV, failures_text.encode(), force=True)
        return ok, failed, objects


def _failure(rec: Mapping[str, Any]) -> Failure:
    cat, code, msg = rec["failure"]
    return Failure(rec["source"], str(cat), int(code), str(msg))


def _jsonl_line(doc: Any) -> str:
    return json.dumps(doc, separators=(",", ":"), allow_nan=False, ensure_ascii=False) + "\n"


def _csv_text(cols: Sequence[str], rows: Sequence[Mapping[str, Any]], header: bool = True) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(cols), extrasaction="ignore", lineterminator="\n")
    if header:
        w.writeheader()
    for r in rows:
        w.writerow({k: _cell(v) for k, v in r.items()})
    return buf.getvalue()


def _cell(v: Any) -> Any:
    if isinstance(v, list | tuple):
        return ";".join(str(x) for x in v)
    if v is None:
        return ""
    return v


def _settings(
    options: MeasureOptions, artifacts: Mapping[str, Any], outline: Mapping[str, Any]
) -> dict[str, Any]:
    opts = {f.name: repr(getattr(options, f.name)) for f in dataclasses.fields(options)}
    return {
        "version": STATE_VERSION,
        "options": opts,
        "artifacts": dict(artifacts),
        "outline": {k: repr(v) for k, v in outline.items()},
    }


def _settings_diff(old: Mapping[str, Any], new: Mapping[str, Any]) -> str:
    diffs = []
    for group in ("options", "artifacts", "outline"):
        a, b = old.get(group, {}), new.get(group, {})
        for k in sorted(set(a) | set(b)):
            if a.get(k) != b.get(k):
                diffs.append(f"{k}: {a.get(k)} -> {b.get(k)}")
    if old.get("version") != new.get("version"):
        diffs.append("state version")
    return ", ".join(diffs)


def _prepare_out(
    res: _Results, settings: dict[str, Any], *, resume: bool, force: bool
) -> dict[str, dict[str, Any]]:
    """Check and set up the output folder; return the done-markers to skip."""
    out = res.out
    if out.exists() and not out.is_dir():
        raise OutputExistsError(f"--out {str(out)!r} exists and is not a folder")
    old = res.read_settings()
    existing = [n for n in OWNED_NAMES if n != STATE_DIR and (out / n).exists()]
    if old is not None or (res.done.is_dir() and any(res.done.iterdir())):
        existing.append(STATE_DIR)
    if resume and old is not None:
        diff = _settings_diff(old, settings)
        if diff and not force:
            raise ConfigError(
                f"cannot resume in {str(out)!r}: its results were made with other settings "
                f"({diff}); use the same options, another --out, or --force to start over"
            )
        if not diff:
            done = res.markers()
            for key, rec in list(done.items()):
                if rec.get("retry"):  # a crash or a bug: try it again
                    (res.done / f"{key}.json").unlink(missing_ok=True)
                    del done[key]
            return done
    elif resume and existing and not force:
        raise OutputExistsError(
            f"cannot resume in {str(out)!r}: it holds {', '.join(existing)} but no photoruler "
            "batch state; use another --out or --force to overwrite"
        )
    elif existing and not force:
        raise OutputExistsError(
            f"--out {str(out)!r} already holds {', '.join(existing)}; use --resume to continue "
            "that run, another --out, or --force to overwrite"
        )
    # a fresh start (force may overwrite our own files, never the user's other files)
    if res.done.is_dir():
        for p in res.done.glob("*.json"):
            p.unlink()
    out.mkdir(parents=True, exist_ok=True)
    for name in (MEASUREMENTS_JSONL, MEASUREMENTS_CSV, FAILURES_CSV):
        (out / name).unlink(missing_ok=True)
    return {}


@contextlib.contextmanager
def _locked(out: Path) -> Iterator[None]:
    """One batch at a time per output folder (a lock file naming this host and process)."""
    state = out / STATE_DIR
    created_state = not state.exists()
    try:
        state.mkdir(parents=True, exist_ok=True)
    except OSError as e:  # a file on the way, no permission: one line, exit code 6
        raise OutputWriteError(
            f"cannot make the output folder {str(out)!r}: {e.strerror or e}"
        ) from None
    lock = state / "lock"
    me = f"{platform.node()}:{os.getpid()}"
    try:
        fd = os.open(lock, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    except FileExistsError:
        other = lock.read_text("utf-8", errors="replace").strip()
        host, _, pid = other.partition(":")
        if host == platform.node() and pid.isdigit() and _alive(int(pid)):
            raise ConfigError(
                f"another photoruler batch (process {pid}) is writing to {str(out)!r}; "
                "wait for it to finish or stop it"
            ) from None
        fd = os.open(lock, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)  # a stale lock
    try:
        os.write(fd, me.encode())
    finally:
        os.close(fd)
    try:
        yield
    finally:
        lock.unlink(missing_ok=True)
        if created_state:
            with contextlib.suppress(OSError):
                state.rmdir()  # only when empty: nothing was written


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


# -------------------------------------------------------------------------- progress


def _rate_column() -> Any:
    """A rich progress column showing images/s."""
    from rich.progress import ProgressColumn
    from rich.text import Text

    class RateColumn(ProgressColumn):
        def render(self, task: Any) -> Text:
            speed = task.finished_speed or task.speed
            text = f"{speed:.2f} images/s" if speed else "-- images/s"
            return Text(text, style="progress.data.speed")

    return RateColumn()


@contextlib.contextmanager
def _progress(total: int, done: int, enabled: bool) -> Iterator[Callable[[int, str], None]]:
    if not enabled:
        yield lambda n, msg: None
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    console = Console(stderr=True)
    with Progress(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        _rate_column(),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        TextColumn("{task.fields[failed]}"),
        console=console,
        transient=False,
    ) as bar:
        task = bar.add_task("measuring", total=total, completed=done, failed="")
        bar.start_task(task)
        failed = 0

        def update(n: int, status: str) -> None:
            nonlocal failed
            if status == "failed":
                failed += n
            bar.update(task, advance=n, failed=f"[red]{failed} failed" if failed else "")

        yield update


# -------------------------------------------------------------------------- running


def run_batch(
    inputs: Iterable[str | os.PathLike[str]],
    out_dir: str | os.PathLike[str],
    *,
    options: MeasureOptions | None = None,
    jobs: int = 1,
    recursive: bool = False,
    resume: bool = False,
    force: bool = False,
    annotate: bool = False,
    svg: bool = False,
    dxf: bool = False,
    fit_test: bool = False,
    paper: str = "A4",
    simplify_mm: float | None = None,
    offset_mm: float = 0.0,
    smooth: bool | float = False,
    units: str = "mm",
    quiet: bool = False,
    dask_address: Any = None,
    progress: bool = True,
) -> BatchSummary:
    """Measure many photos into ``out_dir`` (see the module docstring for the files).

    Args:
        inputs: files, folders, globs or fsspec URLs (``s3://bucket/photos/*.jpg``).
        out_dir: the results folder (local). Files photoruler writes there are never
            overwritten without ``force``; other files in it are left alone.
        options: the measurement options (defaults: :class:`MeasureOptions`).
        jobs: worker processes (0: one per CPU core); 1 measures in this process.
        recursive: descend into sub-folders (and let ``**`` in globs match them).
        resume: skip files an earlier run into ``out_dir`` finished (same settings only).
        force: start over in an ``out_dir`` that holds earlier results.
        annotate, svg, dxf, fit_test: also write these files per photo.
        paper, simplify_mm, offset_mm, smooth: fit-test paper and outline options.
        units: units of the CSV's lengths (the JSON documents are always in mm).
        quiet: no progress bar.
        dask_address: a Dask scheduler address (``tcp://host:8786``), a
            ``dask.distributed.Client`` or a cluster object; measures there instead.
        progress: show the progress bar (ignored with ``quiet``).

    Returns:
        A :class:`BatchSummary`; its ``exit_code`` is 0 when every file was measured, 1 when
        some failed and 130 when the run was interrupted (everything finished is kept).

    Raises:
        OutputExistsError: ``out_dir`` holds earlier results and neither resume nor force.
        ConfigError: bad options, no inputs at all, or resuming with other settings.
    """
    t0 = time.perf_counter()
    options = options or MeasureOptions()
    if jobs < 0:
        raise ConfigError(f"--jobs must be 0 (all cores) or a positive number, got {jobs}")
    jobs = jobs or os.cpu_count() or 1
    out = Path(out_dir)
    if _is_url(os.fspath(out_dir)):
        raise ConfigError(f"--out must be a local folder, got {os.fspath(out_dir)!r}")
    outline_options = {"simplify_mm": simplify_mm, "offset_mm": offset_mm, "smooth": smooth}
    validate_outline_options(simplify_mm=simplify_mm, offset_mm=offset_mm, smooth=smooth)
    if fit_test and paper.strip().lower() not in PAPER_SIZES_MM:
        raise ConfigError(f"unknown paper {paper!r}: use A4 or Letter")
    want = {"annotate": annotate, "svg": svg, "dxf": dxf, "fit_test": fit_test, "paper": paper}
    files, input_failures = expand_inputs(inputs, recursive=recursive, exclude=[out])
    if not files and not input_failures:
        raise ConfigError("no input files: give photos, folders or globs")
    if units not in UNITS_PER_MM:
        raise ConfigError(f"unknown units {units!r}: use {', '.join(UNITS_PER_MM)}")
    res = _Results(out, _columns(units))
    settings = _settings(options, {**want, "units": units}, outline_options)
    if out.exists() and not out.is_dir():
        raise OutputExistsError(f"--out {str(out)!r} exists and is not a folder")
    with _locked(out):
        done = _prepare_out(res, settings, resume=resume, force=force)
        res.write_settings(settings)
        order = [f.key for f in files] + [BatchInput(f.file, f.file).key for f in input_failures]
        summary = BatchSummary(out_dir=str(out))
        # failures found while expanding the inputs are results too
        for f in input_failures:
            key = BatchInput(f.file, f.file).key
            if key in done:
                continue
            rec = {
                "key": key,
                "source": f.file,
                "name": f.file,
                "ok": False,
                "retry": f.category == "usage",
                "failure": [f.category, f.exit_code, f.message],
            }
            res.mark(rec)
            res.append(rec)
            summary.processed += 1
        if resume:
            res.rebuild(order)  # drops half-written lines of an interrupted run
        todo = [f for f in files if f.key not in done]
        summary.skipped = len(files) - len(todo)
        tasks = [
            {
                "key": f.key,
                "source": f.source,
                "name": f.name,
                "local": f.local,
                "options": options,
                "artifacts": want,
                "outline_options": outline_options,
                "out_dir": None if dask_address is not None else str(out),
                "overwrite": force or resume,
                "units": units,
                "one_thread": dask_address is not None,
            }
            for f in todo
        ]
        show = progress and not quiet
        try:
            with _progress(len(files), summary.skipped, show) as update:

                def finish(r: dict[str, Any]) -> None:
                    arts = r.pop("artifacts", None) or {}
                    for rel, data in arts.items():
                        try:
                            write_atomic(out / rel, data, force=force or resume)
                        except PhotorulerError as e:
                            r.update(
                                ok=False,
                                retry=isinstance(e, OutputWriteError),
                                failure=[e.category, e.exit_code, str(e)],
                            )
                    pid = r.pop("pid", "?")
                    summary._record_rss(pid, r.pop("rss_mb", 0.0), r.pop("rss_now_mb", 0.0))
                    res.mark(r)
                    res.append(r)
                    summary.processed += 1
                    update(1, "ok" if r["ok"] else "failed")

                if dask_address is not None:
                    _run_dask(tasks, dask_address, finish)
                elif jobs == 1 or len(tasks) <= 1:
                    _run_here(tasks, finish)
                else:
                    _run_pool(tasks, jobs, finish)
        except KeyboardInterrupt:
            summary.interrupted = True
        finally:
            ok, failed, objects = res.rebuild(order)
            summary.measured, summary.failed, summary.objects = ok, failed, objects
            summary.total = max(ok + failed, len(files) + len(input_failures))
            summary.seconds = time.perf_counter() - t0
        return summary


def _run_here(tasks: Sequence[dict[str, Any]], finish: Callable[[dict[str, Any]], None]) -> None:
    """Measure in this process, on one core like a pool worker (OpenCV threads set to 1)."""
    import cv2

    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        for t in tasks:
            finish(measure_task(t))
    finally:
        cv2.setNumThreads(threads)


def _crash_record(task: Mapping[str, Any], why: str) -> dict[str, Any]:
    return {
        "key": task["key"],
        "source": task["source"],
        "name": task["name"],
        "ok": False,
        "retry": True,
        "failure": ["internal", 1, why],
        "pid": "?",
        "rss_mb": 0.0,
    }


_SINGLE_THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def _worker_env() -> Iterator[None]:
    """Children inherit one-thread settings for BLAS/OpenMP (set before they import numpy)."""
    saved = {k: os.environ.get(k) for k in _SINGLE_THREAD_ENV}
    for k in _SINGLE_THREAD_ENV:
        os.environ.setdefault(k, "1")
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _run_pool(
    tasks: Sequence[dict[str, Any]], jobs: int, finish: Callable[[dict[str, Any]], None]
) -> None:
    """A spawn-started process pool with a bounded queue; a dying worker costs one file.

    When a worker dies (out of memory, a crash inside a library), the files that were in
    flight are run again one at a time in a fresh pool, so only the culprit is recorded.
    """
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    ctx = multiprocessing.get_context("spawn")
    pending = list(reversed(tasks))
    suspects: list[dict[str, Any]] = []
    attempts: dict[str, int] = {}
    while pending or suspects:
        with _worker_env():
            pool = ProcessPoolExecutor(
                max_workers=jobs,
                mp_context=ctx,
                initializer=_init_worker,
                max_tasks_per_child=WORKER_MAX_TASKS,
            )
        broken = False
        inflight: dict[Future[dict[str, Any]], dict[str, Any]] = {}
        try:
            while (pending or suspects or inflight) and not broken:
                while not (suspects and inflight) and len(inflight) < (1 if suspects else 2 * jobs):
                    if not (suspects or pending):
                        break
                    t = suspects.pop() if suspects else pending.pop()
                    inflight[pool.submit(measure_task, t)] = t
                finished, _ = wait(list(inflight), return_when=FIRST_COMPLETED)
                for fut in finished:
                    t = inflight.pop(fut)
                    try:
                        r = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        attempts[t["key"]] = attempts.get(t["key"], 0) + 1
                        if attempts[t["key"]] >= 2:
                            why = "the worker process died (out of memory or a crash in a library)"
                            finish(_crash_record(t, why))
                        else:
                            suspects.append(t)
                        continue
                    except Exception as e:  # pickling problems and the like
                        msg = f"internal error ({type(e).__name__}): {_one_line(str(e))}"
                        finish(_crash_record(t, msg))
                        continue
                    finish(r)
            if broken:  # whatever else was in flight is retried one at a time
                for t in inflight.values():
                    attempts[t["key"]] = attempts.get(t["key"], 0) + 1
                    suspects.append(t)
        except BaseException:  # Ctrl-C: keep what is finished, drop what is in flight
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=not broken, cancel_futures=True)


def _dask_client(address: Any) -> tuple[Any, bool]:
    try:
        from dask.distributed import Client
    except ImportError:
        raise ConfigError(DASK_HINT) from None
    if isinstance(address, Client):
        return address, False
    if isinstance(address, str):
        try:
            return Client(address, timeout="20s"), True
        except OSError as e:
            raise ConfigError(
                f"cannot reach the Dask scheduler at {address!r}: {_one_line(str(e))}"
            ) from None
    return Client(address), True  # a cluster object (LocalCluster, ...)


def _run_dask(
    tasks: Sequence[dict[str, Any]], address: Any, finish: Callable[[dict[str, Any]], None]
) -> None:
    """The same tasks on a Dask cluster; at most two per worker thread in flight."""
    client, own = _dask_client(address)  # first: it gives the install hint
    from dask.distributed import as_completed

    inflight: dict[Any, dict[str, Any]] = {}
    try:
        window = 2 * max(1, sum(client.nthreads().values()))
        pending = list(reversed(tasks))

        def submit() -> Any:
            t = pending.pop()
            fut = client.submit(measure_task, t, pure=False)
            inflight[fut] = t
            return fut

        ac = as_completed([submit() for _ in range(min(window, len(pending)))])
        for fut in ac:
            t = inflight.pop(fut)
            try:
                r = fut.result()
            except Exception as e:  # KilledWorker, a lost connection...
                why = f"the Dask task failed ({type(e).__name__}): {_one_line(str(e))}"
                r = _crash_record(t, why)
            fut.release()
            finish(r)
            if pending:
                ac.add(submit())
    except BaseException:
        if inflight:
            with contextlib.suppress(Exception):
                client.cancel(list(inflight))
        raise
    finally:
        if own:
            client.close()
