"""Output files: written whole or not at all, never over a file without force, and with the
permissions any other new file of the user's gets (not tempfile's private 0o600)."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from photoruler.errors import OutputExistsError, OutputWriteError
from photoruler.files import write_atomic

posix_only = pytest.mark.skipif(os.name != "posix", reason="POSIX file modes")


@pytest.fixture
def umask():
    """Set the process umask for one test, and put the old one back."""
    old = os.umask(0o022)
    try:
        yield lambda mask: os.umask(mask)
    finally:
        os.umask(old)


def _mode(p: Path) -> int:
    return stat.S_IMODE(p.stat().st_mode)


@posix_only
@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002])
def test_a_new_file_gets_the_mode_the_umask_gives(tmp_path, umask, mask):
    umask(mask)
    p = write_atomic(tmp_path / "out.csv", b"a,b\n")
    assert p.read_bytes() == b"a,b\n"
    assert _mode(p) == 0o666 & ~mask
    assert sorted(x.name for x in tmp_path.iterdir()) == ["out.csv"]  # no temporary left


@posix_only
def test_a_replaced_file_keeps_its_own_mode(tmp_path, umask):
    p = tmp_path / "out.svg"
    p.write_bytes(b"old")
    p.chmod(0o640)
    write_atomic(p, b"new", force=True)
    assert p.read_bytes() == b"new"
    assert _mode(p) == 0o640


def test_an_existing_file_is_kept_without_force(tmp_path):
    p = tmp_path / "out.dxf"
    p.write_bytes(b"mine")
    with pytest.raises(OutputExistsError, match="already exists; use --force"):
        write_atomic(p, b"theirs")
    assert p.read_bytes() == b"mine"


def test_a_folder_is_never_written_over(tmp_path):
    with pytest.raises(OutputExistsError, match="it is a directory"):
        write_atomic(tmp_path, b"x", force=True)


def test_the_parent_folder_is_made_or_refused(tmp_path):
    assert write_atomic(tmp_path / "new" / "deep" / "a.csv", b"x").read_bytes() == b"x"
    with pytest.raises(OutputWriteError, match=r"folder .* does not exist"):
        write_atomic(tmp_path / "missing" / "a.pdf", b"x", make_folder=False)
    assert not (tmp_path / "missing").exists()


def test_a_refused_write_is_one_error_naming_the_file_and_leaves_nothing(tmp_path):
    blocker = tmp_path / "report"
    blocker.write_bytes(b"a file where a folder should be")
    target = blocker / "out.csv"
    with pytest.raises(OutputWriteError) as e:
        write_atomic(target, b"x")
    msg = str(e.value)
    assert msg.startswith(f"cannot write {str(target)!r}: ") and "\n" not in msg
    assert e.value.exit_code == 6
    assert sorted(x.name for x in tmp_path.iterdir()) == ["report"]
