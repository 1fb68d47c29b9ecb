"""`import photoruler` stays light, and the stages keep the dependency rule."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

PKG = Path(__file__).resolve().parent.parent / "src" / "photoruler"


def test_import_is_light():
    # importlib.metadata too: __version__ is looked up on first use, not at import
    code = (
        "import sys, photoruler; print(sorted(m for m in ('cv2', 'click', 'rich', 'scipy', "
        "'ezdxf', 'fpdf', 'dask', 'importlib.metadata') if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-W", "error", "-c", code], capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "[]", out.stdout
    assert out.stderr == ""


STAGES = ("io", "markers", "plane", "segment", "dimensions", "uncertainty", "thickness")


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level >= 1 and node.module:
            names.add(node.module.split(".")[0])
        elif isinstance(node, ast.ImportFrom) and node.level >= 1:
            names.update(a.name for a in node.names)
    return names


def test_stages_do_not_import_each_other_or_the_faces():
    for stage in STAGES:
        used = _imports(PKG / f"{stage}.py")
        others = (set(STAGES) - {stage}) | {"pipeline", "cli", "batch", "report"}
        assert not (used & others), f"{stage}.py imports {sorted(used & others)}"


def test_faces_only_call_the_core():
    # the report package and the CLI never reach into the stages' internals directly
    for path in (PKG / "report").glob("*.py"):
        assert not (_imports(path) & {"segment", "markers", "plane", "cli", "batch"}), path.name


def test_version_is_found_on_first_use():
    import photoruler

    assert photoruler.__version__ == photoruler.__version__  # looked up once, then kept
    assert photoruler.__version__[0].isdigit()
    try:
        photoruler.no_such_name  # noqa: B018
    except AttributeError as e:
        assert "no_such_name" in str(e)
    else:
        raise AssertionError("an unknown attribute must raise AttributeError")
