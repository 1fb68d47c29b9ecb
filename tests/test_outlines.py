"""Outlines at true scale: SVG, DXF and the 1:1 fit-test PDF, read back and compared."""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from photoruler.errors import ConfigError, OutputExistsError
from photoruler.report.fit_test import PAPER_SIZES_MM, plan_tiles, write_fit_test
from photoruler.report.outlines import (
    dxf_layer_name,
    outline_polygons,
    polygon_area,
    write_dxf,
    write_svg,
)
from photoruler.types import Measurement, ObjectMeasurement, Plane

SVG = "{http://www.w3.org/2000/svg}"
INK = "{http://www.inkscape.org/namespaces/inkscape}"


def make_measurement(contours: list[np.ndarray], image: str = "scene.jpg") -> Measurement:
    """A hand-made Measurement whose objects have the given outlines (mm, y down)."""
    plane = Plane(
        image_to_plane=np.diag([0.1, 0.1, 1.0]),
        markers=(),
        method="homography",
        reprojection_error_px=0.1,
        points_used=4,
        mm_per_px=0.1,
        coverage_mm=np.array([[0, 0], [50, 0], [50, 50], [0, 50]], dtype=float),
    )
    objects = []
    for i, c in enumerate(contours):
        c = np.asarray(c, dtype=float)
        span = c.max(axis=0) - c.min(axis=0)
        objects.append(
            ObjectMeasurement(
                id=i,
                center_px=tuple(c.mean(axis=0) * 10),
                length_mm=float(span.max()),
                width_mm=float(span.min()),
                angle_deg=0.0,
                area_mm2=polygon_area(c),
                perimeter_mm=float(np.linalg.norm(np.roll(c, -1, 0) - c, axis=1).sum()),
                feret_max_mm=float(np.hypot(*span)),
                feret_min_mm=float(span.min()),
                equivalent_diameter_mm=math.sqrt(4 * polygon_area(c) / math.pi),
                touches_border=False,
                contour_px=c * 10,
                contour_mm=c,
            )
        )
    return Measurement(image=image, image_size_px=(4000, 3000), plane=plane, objects=tuple(objects))


def square(x: float, y: float, side: float) -> np.ndarray:
    return np.array([[x, y], [x + side, y], [x + side, y + side], [x, y + side]], dtype=float)


def blob(cx: float, cy: float, r: float, n: int = 180, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rr = r * (1 + 0.15 * np.sin(3 * t)) + rng.normal(0, 0.05, n)
    return np.c_[cx + rr * np.cos(t), cy + rr * np.sin(t)]


@pytest.fixture
def m() -> Measurement:
    return make_measurement([square(60, 10, 40), blob(150, 40, 25), square(-30, 70, 12.5)])


def _svg_paths(path: Path) -> tuple[ET.Element, dict[int, np.ndarray]]:
    root = ET.parse(path).getroot()
    out: dict[int, np.ndarray] = {}
    for g in root.iter(f"{SVG}g"):
        assert g.get(f"{INK}groupmode") == "layer"
        oid = int(g.get("id", "").removeprefix("object-"))
        assert g.get(f"{INK}label") == f"object {oid}"
        (p,) = list(g.iter(f"{SVG}path"))
        d = p.get("d", "")
        assert d.startswith("M ") and d.endswith(" Z")
        nums = [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?", d)]
        out[oid] = np.array(nums, dtype=float).reshape(-1, 2)
    return root, out


def test_outline_polygons_unchanged_without_options(m: Measurement) -> None:
    outs = outline_polygons(m)
    assert [o.id for o in outs] == [0, 1, 2]
    for o, obj in zip(outs, m.objects, strict=True):
        np.testing.assert_array_equal(o.points_mm, obj.contour_mm)


def test_svg_true_size_and_geometry(m: Measurement, tmp_path: Path) -> None:
    path = write_svg(m, tmp_path / "o.svg")
    root, paths = _svg_paths(path)
    assert root.tag == f"{SVG}svg"
    w = float(root.get("width", "").removesuffix("mm"))
    h = float(root.get("height", "").removesuffix("mm"))
    vb = [float(v) for v in root.get("viewBox", "").split()]
    assert root.get("width", "").endswith("mm") and root.get("height", "").endswith("mm")
    assert vb[2] == pytest.approx(w) and vb[3] == pytest.approx(h)  # 1 user unit = 1 mm
    allp = np.vstack([o.contour_mm for o in m.objects])
    assert vb[0] <= allp[:, 0].min() and vb[1] <= allp[:, 1].min()
    assert vb[0] + vb[2] >= allp[:, 0].max() and vb[1] + vb[3] >= allp[:, 1].max()
    assert sorted(paths) == [0, 1, 2]
    for obj in m.objects:
        got = paths[obj.id]
        np.testing.assert_allclose(got, obj.contour_mm, atol=1e-4)  # vertex-wise, y down
        assert polygon_area(got) == pytest.approx(obj.area_mm2, rel=1e-6)


def test_dxf_units_layers_and_geometry(m: Measurement, tmp_path: Path) -> None:
    ezdxf = pytest.importorskip("ezdxf")
    path = write_dxf(m, tmp_path / "o.dxf")
    doc = ezdxf.readfile(path)
    assert doc.header["$INSUNITS"] == 4
    auditor = doc.audit()
    assert not auditor.has_errors and not auditor.has_fixes
    polys = list(doc.modelspace().query("LWPOLYLINE"))
    assert len(polys) == 3
    for obj, pl in zip(m.objects, polys, strict=True):
        assert pl.dxf.layer == dxf_layer_name(obj.id) == f"OBJECT_{obj.id}"
        assert pl.closed
        pts = np.array([(x, y) for x, y in pl.get_points("xy")], dtype=float)
        expected = obj.contour_mm * [1.0, -1.0]  # y up in CAD
        np.testing.assert_allclose(pts, expected, atol=1e-9)
        assert polygon_area(pts) == pytest.approx(obj.area_mm2, rel=1e-9)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        assert lo[1] == pytest.approx(-obj.contour_mm[:, 1].max())
        assert hi[1] == pytest.approx(-obj.contour_mm[:, 1].min())
    assert {layer.dxf.name for layer in doc.layers} >= {"OBJECT_0", "OBJECT_1", "OBJECT_2"}


def test_offset_grows_square_by_exactly_2mm(tmp_path: Path) -> None:
    m = make_measurement([square(10, 20, 30)])
    (o,) = outline_polygons(m, offset_mm=2.0)
    lo, hi = o.points_mm.min(axis=0), o.points_mm.max(axis=0)
    np.testing.assert_allclose(lo, [8.0, 18.0], atol=1e-9)
    np.testing.assert_allclose(hi, [42.0, 52.0], atol=1e-9)
    # round corners: area = s^2 + 4 s d + pi d^2 (up to the polygonal arcs)
    exact = 30**2 + 4 * 30 * 2 + math.pi * 4
    assert o.area_mm2 == pytest.approx(exact, rel=2e-4)
    assert o.area_mm2 < (30 + 4) ** 2 - 3  # not mitred
    # every vertex lies 2 mm from the square (outside its edges, or on the corner arcs)
    p = o.points_mm
    dx = np.maximum(np.maximum(10 - p[:, 0], p[:, 0] - 40), 0)
    dy = np.maximum(np.maximum(20 - p[:, 1], p[:, 1] - 50), 0)
    np.testing.assert_allclose(np.hypot(dx, dy), 2.0, atol=1e-9)
    # the same offset lands in the DXF
    ezdxf = pytest.importorskip("ezdxf")
    doc = ezdxf.readfile(write_dxf(m, tmp_path / "off.dxf", offset_mm=2.0))
    (pl,) = doc.modelspace().query("LWPOLYLINE")
    pts = np.array(list(pl.get_points("xy")), dtype=float)
    np.testing.assert_allclose(pts.min(axis=0), [8.0, -52.0], atol=1e-9)
    np.testing.assert_allclose(pts.max(axis=0), [42.0, -18.0], atol=1e-9)


def test_simplify_and_smooth_stay_within_tolerance(m: Measurement) -> None:
    shapely = pytest.importorskip("shapely")
    from shapely.geometry import Polygon

    raw = m.objects[1].contour_mm
    (_, s, _) = outline_polygons(m, simplify_mm=0.2)
    assert 3 <= len(s.points_mm) < len(raw)
    a, b = Polygon(raw), Polygon(s.points_mm)
    assert shapely.hausdorff_distance(a, b) <= 0.2 + 1e-9
    (_, sm, _) = outline_polygons(m, smooth=True)
    assert shapely.hausdorff_distance(a, Polygon(sm.points_mm)) < 1.0
    assert sm.area_mm2 == pytest.approx(m.objects[1].area_mm2, rel=0.02)
    (sq, _, _) = outline_polygons(m, smooth=True)  # smoothing keeps a square's size
    np.testing.assert_allclose(sq.points_mm.min(axis=0), [60, 10], atol=1e-6)
    np.testing.assert_allclose(sq.points_mm.max(axis=0), [100, 50], atol=1e-6)


def test_bad_options_and_refuse_overwrite(m: Measurement, tmp_path: Path) -> None:
    with pytest.raises(ConfigError):
        outline_polygons(m, simplify_mm=-1)
    target = tmp_path / "x.svg"
    target.write_text("mine")
    with pytest.raises(OutputExistsError, match="--force"):
        write_svg(m, target)
    with pytest.raises(OutputExistsError):
        write_dxf(m, target)
    with pytest.raises(OutputExistsError):
        write_fit_test(m, target)
    assert target.read_text() == "mine"
    write_svg(m, target, force=True)
    assert target.read_text().startswith("<?xml")
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp files left


def _pdf_pages(path: Path) -> int:
    return len(re.findall(rb"/Type\s*/Page\b", path.read_bytes()))


def test_fit_test_single_page(tmp_path: Path) -> None:
    m = make_measurement([square(0, 0, 40), blob(80, 30, 20)])
    path = write_fit_test(m, tmp_path / "fit.pdf")
    assert path.read_bytes().startswith(b"%PDF")
    assert _pdf_pages(path) == 1
    plan = plan_tiles(m, paper="A4")
    assert (plan.rows, plan.cols) == (1, 1)


def test_fit_test_tiles_large_outlines(tmp_path: Path) -> None:
    big = make_measurement([square(0, 0, 420), square(450, 0, 30)])  # 480 x 420 mm
    for paper in ("A4", "Letter"):
        plan = plan_tiles(big, paper=paper)
        assert plan.rows * plan.cols >= 4
        pw, ph = PAPER_SIZES_MM[paper.lower()]
        assert plan.tile_w_mm < max(pw, ph) and plan.tile_h_mm < max(pw, ph)
        # the tiles (less their overlaps) cover the outlines' bounding box
        x0, y0, x1, y1 = plan.bounds_mm
        assert plan.cols * plan.step_w_mm + plan.overlap_mm >= x1 - x0
        assert plan.rows * plan.step_h_mm + plan.overlap_mm >= y1 - y0
        path = write_fit_test(big, tmp_path / f"big-{paper}.pdf", paper=paper)
        assert _pdf_pages(path) == plan.rows * plan.cols
    with pytest.raises(ConfigError, match="paper"):
        plan_tiles(big, paper="B5")


@pytest.mark.skipif(shutil.which("pdftoppm") is None, reason="pdftoppm (poppler) not installed")
def test_fit_test_check_bar_prints_100mm(tmp_path: Path) -> None:
    """Rasterise at 254 dpi (10 px/mm): the check bar must be 100 mm long, the square 40 mm."""
    cv2 = pytest.importorskip("cv2")
    m = make_measurement([square(0, 0, 40)])
    pdf = write_fit_test(m, tmp_path / "fit.pdf")
    subprocess.run(
        ["pdftoppm", "-r", "254", "-gray", "-png", "-singlefile", str(pdf), str(tmp_path / "p")],
        check=True,
        timeout=60,
    )
    img = cv2.imread(str(tmp_path / "p.png"), cv2.IMREAD_GRAYSCALE)
    assert img.shape[1] == pytest.approx(2100, abs=2)  # A4 width at 10 px/mm
    dark = img < 128
    # the check bar is the longest solid horizontal run of dark pixels on the page
    best = 0
    for row in dark:
        padded = np.r_[False, row, False].astype(np.int8)
        d = np.diff(padded)
        starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
        if len(starts):
            best = max(best, int((ends - starts).max()))
    assert best == pytest.approx(1000, abs=4)  # 100 mm within 0.4 mm
    _, _, stats, _ = cv2.connectedComponentsWithStats(dark.astype(np.uint8))
    widths = sorted(int(s[2]) for s in stats[1:])
    assert any(abs(w - 400) <= 4 for w in widths)  # the 40 mm square's outline
