"""Writing the files a user asked for: never half-written, never over an existing file
without ``force``, and with the permissions any other new file of theirs gets.

Each file is written under a temporary name beside it and then renamed into place, so a
crash or a full disk never leaves half a file where the output should be. The temporary is
created as ``open(path, "w")`` creates a file: mode 0o666 less the user's umask (usually
0o644). ``tempfile.mkstemp`` would make it 0o600, and then the file would stay readable only
by its owner. A file replaced with ``force`` keeps its own mode. Any error the system
reports (no permission, disk full, a read-only folder) becomes one :class:`OutputWriteError`
that names the file.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from .errors import OutputExistsError, OutputWriteError

_TEMP_TRIES = 100  # fresh random names to try before giving up (each is 8 hex digits)


def check_writable(path: str | os.PathLike[str], *, force: bool) -> Path:
    """Raise OutputExistsError when ``path`` exists and ``force`` is false, or is a folder;
    return it as a Path."""
    p = Path(path)
    if p.is_dir():
        raise OutputExistsError(f"cannot write {str(p)!r}: it is a directory")
    if (p.exists() or p.is_symlink()) and not force:
        raise OutputExistsError(f"{str(p)!r} already exists; use --force to overwrite it")
    return p


def _reason(e: OSError) -> str:
    return e.strerror or str(e) or type(e).__name__


def _temp_beside(p: Path) -> tuple[int, Path]:
    """A new temporary file in ``p``'s folder, opened for writing, and its path. It has
    the mode a new file gets (0o666 less the umask, which the system applies)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    for _ in range(_TEMP_TRIES):
        tmp = p.with_name(f".{p.name}.{os.urandom(4).hex()}.tmp")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
    raise OutputWriteError(f"cannot write {str(p)!r}: no free temporary name beside it")


def write_atomic(
    path: str | os.PathLike[str], data: bytes, *, force: bool = False, make_folder: bool = True
) -> Path:
    """Write ``data`` to ``path`` through a temporary file and a rename.

    Creates the parent folder unless ``make_folder`` is false. Raises OutputExistsError when
    the file exists (or appears meanwhile) and ``force`` is false, OutputWriteError when the
    system refuses the write.
    """
    p = check_writable(path, force=force)
    tmp: Path | None = None
    try:
        if make_folder:
            p.parent.mkdir(parents=True, exist_ok=True)
        elif not p.parent.is_dir():
            raise OutputWriteError(
                f"cannot write {str(p)!r}: folder {str(p.parent)!r} does not exist"
            )
        fd, tmp = _temp_beside(p)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        if p.exists():
            if not force:
                raise OutputExistsError(f"{str(p)!r} already exists; use --force to overwrite it")
            os.chmod(tmp, stat.S_IMODE(p.stat().st_mode))
        os.replace(tmp, p)
        tmp = None
    except OSError as e:
        raise OutputWriteError(f"cannot write {str(p)!r}: {_reason(e)}") from None
    finally:
        if tmp is not None:
            try:
                tmp.unlink(missing_ok=True)
            except OSError:  # the write's own error says more
                pass
    return p
