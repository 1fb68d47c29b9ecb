"""The printed measuring mat, photographed: found with no options, robust to covered markers,
and a mat printed stretched ("fit to page") is caught."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

import photoruler
from photoruler.cli import cli
from photoruler.errors import CalibrationError
from photoruler.layouts import MAT_FREE_AREA_MM, MAT_LAYOUTS, MAT_TEXT_BAND_MM
from photoruler.plane import print_scale_from_homography
from photoruler.synth import mat_offset_mm, mat_scene, render

SIZE = (1600, 1200)


@lru_cache(maxsize=16)
def mat_photo(seed: int, **kw):  # type: ignore[no-untyped-def]
    scene = mat_scene(seed, image_size_px=SIZE, **kw)
    image, truth = render(scene)
    image.setflags(write=False)
    return image, truth, scene


def measure_mat(image):  # type: ignore[no-untyped-def]
    return photoruler.measure(np.array(image), marker_size_mm=None, dictionary="DICT_5X5_100")


def assert_objects_match(m, truth, rel: float = 0.005) -> None:  # type: ignore[no-untyped-def]
    """Every truth object found once, nothing else, each within ``rel`` of its length and
    width (or half a pixel, for narrow ones); light-grey objects, whose faint edges are the
    segmentation's business and not the mat's, within 3 %."""
    assert len(m.objects) == len(truth.objects), [o.length_mm for o in m.objects]
    for t in truth.objects:
        o = min(m.objects, key=lambda o: np.hypot(*np.subtract(o.center_px, t.center_px)))
        assert np.hypot(*np.subtract(o.center_px, t.center_px)) < 0.3 * t.width_mm * t.px_per_mm
        r = 0.03 if t.name.startswith("light_grey") else rel
        for got, want in ((o.length_mm, t.length_mm), (o.width_mm, t.width_mm)):
            assert got == pytest.approx(want, abs=max(r * want, 0.5 / t.px_per_mm)), t.name


def test_the_synthesized_mat_is_the_layout() -> None:
    image, truth, scene = mat_photo(2, covered=(0, 0), tilt_range=(0.0, 10.0))
    ox, oy = mat_offset_mm(scene)
    mats = [mk for mk in truth.markers if mk.dictionary == "DICT_5X5_100"]
    assert sorted(mk.id for mk in mats) == sorted(MAT_LAYOUTS["mat-a4"].corners_mm)
    for mk in mats:
        want = MAT_LAYOUTS["mat-a4"].corners_mm[mk.id] - np.array([ox, oy])
        np.testing.assert_allclose(mk.corners_mm, want, atol=1e-9)
    # one loose DICT_5X5_50 marker and every object inside the free area
    x0, y0, x1, y1 = MAT_FREE_AREA_MM["mat-a4"]
    loose = [mk for mk in truth.markers if mk.dictionary == "DICT_5X5_50"]
    assert len(loose) == 1 and loose[0].size_mm == 50.0
    for pts in [loose[0].corners_mm] + [t.footprint_mm for t in truth.objects]:
        mat_xy = pts + np.array([ox, oy])
        assert np.all((mat_xy >= [x0, y0]) & (mat_xy <= [x1, y1]))
    assert image.shape == (SIZE[1], SIZE[0], 3)


def test_measure_finds_the_mat_with_no_options() -> None:
    image, truth, _ = mat_photo(2, covered=(0, 0), tilt_range=(0.0, 10.0))
    m = measure_mat(image)
    p = m.plane
    assert p.method == "board" and p.board == "mat-a4"
    on_mat = [pm for pm in p.markers if pm.reference]
    assert len(on_mat) == len(MAT_LAYOUTS["mat-a4"].corners_mm)
    assert p.points_used == 4 * len(on_mat)
    assert 0.0 < p.reprojection_error_px < 0.5
    assert p.scale_xy is not None and p.scale_xy[0] == pytest.approx(1.0, abs=0.005)
    # the sheet's edge, the title, the ruler and the loose marker are not objects
    assert_objects_match(m, truth)


def test_cli_measure_with_no_options(tmp_path: Path) -> None:
    import json

    image, truth, _ = mat_photo(2, covered=(0, 0), tilt_range=(0.0, 10.0))
    path = tmp_path / "photo.png"
    cv2.imwrite(str(path), np.array(image))
    r = CliRunner().invoke(cli, ["measure", str(path), "--json"], catch_exceptions=False)
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["plane"]["method"] == "board"
    assert len(doc["objects"]) == len(truth.objects)
    r = CliRunner().invoke(cli, ["measure", str(path)], catch_exceptions=False)
    assert r.exit_code == 0, r.stderr
    assert "length mm" in r.stdout


@pytest.mark.parametrize(
    ("seed", "kw", "board"),
    [
        (2, {"covered": (0, 0), "tilt_range": (0.0, 10.0)}, "mat-a4"),
        (5, {"paper": "Letter", "covered": (0, 0), "n_objects": (1, 3)}, "mat-letter"),
    ],
)
def test_a4_and_letter_are_never_confused(seed: int, kw: dict, board: str) -> None:
    image, truth, _ = mat_photo(seed, **kw)
    m = measure_mat(image)
    assert m.plane.board == board
    assert_objects_match(m, truth)


def test_covered_markers_still_work() -> None:
    image, truth, scene = mat_photo(1, covered=(3, 3), tilt_range=(20.0, 40.0))
    printed = {mk.id for mk in scene.markers if mk.dictionary == "DICT_5X5_100"}
    assert len(printed) <= len(MAT_LAYOUTS["mat-a4"].corners_mm)
    m = measure_mat(image)
    assert m.plane.method == "board"
    seen = {pm.id for pm in m.plane.markers if pm.reference}
    assert len(seen) <= len(MAT_LAYOUTS["mat-a4"].corners_mm) - 3 and len(seen) >= 4
    assert m.plane.points_used == 4 * len(seen)
    assert_objects_match(m, truth)


def test_a_2_percent_stretch_warns() -> None:
    image, _, _ = mat_photo(4, stretch=(1.0, 0.98), covered=(0, 0), tilt_range=(20.0, 45.0))
    m = measure_mat(image)
    assert m.plane.scale_xy is not None
    assert m.plane.scale_xy[0] == pytest.approx(1 / 0.98, abs=0.003)
    assert any("differ by 2.0 %" in w and "100 %" in w for w in m.warnings), m.warnings


def test_a_4_percent_stretch_is_refused(tmp_path: Path) -> None:
    image, _, _ = mat_photo(4, stretch=(1.04, 1.0), covered=(0, 0), tilt_range=(20.0, 45.0))
    with pytest.raises(CalibrationError, match=r"differ by 4\.0 %.*print at 100 %"):
        measure_mat(image)
    path = tmp_path / "stretched.png"
    cv2.imwrite(str(path), np.array(image))
    r = CliRunner().invoke(cli, ["measure", str(path)], catch_exceptions=False)
    assert r.exit_code == 3
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "fit to page" in lines[0], r.stderr


def test_print_scale_from_homography_sees_only_the_stretch() -> None:
    # a camera 40 degrees off straight down, tilted about an oblique axis, any focal length
    for f in (900.0, 1400.0):
        k = np.array([[f, 0, 799.5], [0, f, 599.5], [0, 0, 1.0]])
        ax = np.array([np.cos(0.6), np.sin(0.6), 0.0])
        r, _ = cv2.Rodrigues(np.radians(40.0) * ax)
        t = np.array([-100.0, -150.0, 450.0])
        for sx, sy in ((1.0, 1.0), (1.03, 1.0), (1.0, 0.97)):
            g = k @ np.column_stack([r[:, 0] * sx, r[:, 1] * sy, t])
            got = print_scale_from_homography(g, (799.5, 599.5), image_diagonal_px=2000.0)
            assert got == pytest.approx(sx / sy, abs=1e-9)


def test_the_text_band_is_outside_the_free_area() -> None:
    for name, (x0, _, x1, y1) in MAT_FREE_AREA_MM.items():
        tx0, ty0, tx1, ty1 = MAT_TEXT_BAND_MM[name]
        assert ty0 >= y1 and tx0 >= x0 and tx1 <= x1 and ty1 > ty0
