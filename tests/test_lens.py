"""The lens stage: barrel distortion fitted to the sheet's straight edges (plumb lines)."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

import photoruler
from conftest import match, rendered
from photoruler.imaging import Pyramid
from photoruler.lens import K1_LIMIT, _fit_k1, fit_lens, unapplied_barrel_k1
from photoruler.markers import detect_markers
from photoruler.plane import prior_camera
from photoruler.synth import phone_exif
from photoruler.types import CameraModel, LensEstimate, LoadedImage
from photoruler.uncertainty import object_uncertainty


def _photo(seed: int, category: str):  # type: ignore[no-untyped-def]
    img, truth, scene = rendered(seed, category)
    return LoadedImage(pixels=img, exif=phone_exif(scene.camera)), truth, scene


def _size_errors(m, truth) -> list[float]:  # type: ignore[no-untyped-def]
    out = []
    for t, o, _ in match([t for t in truth.objects if not t.touches_border], m.objects):
        assert o is not None
        out += [
            abs(o.length_mm / t.visible.length_mm - 1),
            abs(o.width_mm / t.visible.width_mm - 1),
        ]
    return out


def test_k1_is_recovered_exactly_from_lines_it_bowed():
    """Straight lines across a 1600 x 1200 frame, bowed by k1 = -0.15: the fit finds k1
    and leaves them straight (the fit's own residual ~0)."""
    cam = CameraModel(1400.0, (799.5, 599.5), "exif-35mm", distortion=(-0.15, 0, 0, 0, 0))
    t = np.linspace(0, 1, 200)[:, None]
    lines = [((100, 80), (1500, 140)), ((1450, 100), (1520, 1100)), ((200, 1150), (1400, 1020))]
    sides = [cam.distort(np.asarray(a) + t * (np.asarray(b) - np.asarray(a))) for a, b in lines]
    k1, sigma, before, after = _fit_k1(sides, 1400.0, (799.5, 599.5))
    assert k1 == pytest.approx(-0.15, abs=1e-4)
    assert np.sqrt(np.mean(after**2)) < 0.01 < 5 < np.abs(before).max()
    assert sigma < 1e-3


def test_a_distorting_lens_is_fitted_to_the_sheets_edges_and_taken_off():
    """lens 1010: k1 -0.155 (k2 0), the sheet on a table with its sides in view. Without the
    fit its objects near the frame's edge read 3.6-7.6 % small; with it, within 1 %."""
    photo, truth, scene = _photo(1010, "lens")
    mk = scene.markers[0]
    prior = prior_camera((photo.pixels.shape[1], photo.pixels.shape[0]), photo.exif)
    dets = detect_markers(Pyramid(photo.pixels), dictionary=mk.dictionary)
    est = fit_lens(photo.pixels, dets, focal_px=prior.focal_px, principal_px=prior.principal_px)
    assert est is not None and est.significant and est.sides >= 2
    # the same pixel-domain bow at the focal length the fit assumed (EXIF, whole mm)
    k1_true = truth.camera.distortion[0] * (prior.focal_px / truth.camera.K[0][0]) ** 2
    assert est.k1 == pytest.approx(k1_true, rel=0.03)
    assert est.rms_fitted_px < 0.5 * est.rms_straight_px

    kw = {"marker_size_mm": mk.size_mm, "dictionary": mk.dictionary}
    fitted = photoruler.measure(photo, **kw)
    plain = photoruler.measure(photo, fit_lens=False, **kw)
    assert max(_size_errors(fitted, truth)) < 0.01
    # the error bars take the fit's own error in: each true size inside its 95 % interval,
    # wider than the plane's and the outline's parts alone
    for t, o, _ in match(list(truth.objects), fitted.objects):
        assert abs(o.length_mm - t.visible.length_mm) <= 1.96 * o.sigma_mm.length_mm
        assert abs(o.width_mm - t.visible.width_mm) <= 1.96 * o.sigma_mm.width_mm
        bare = object_uncertainty(o, fitted.plane)
        assert o.sigma_mm.length_mm > bare.length_mm
    assert max(_size_errors(plain, truth)) > 0.03
    assert plain.lens is None and not any("lens distorts" in w for w in plain.warnings)
    assert fitted.warnings[0].startswith("the lens distorts")
    doc = fitted.to_dict()
    assert doc["camera"]["distortion_source"] == "sheet_edges"
    assert doc["camera"]["distortion"][0] == pytest.approx(est.k1)
    assert doc["lens"]["applied"] is True and doc["lens"]["k1"] == pytest.approx(est.k1, abs=1e-5)
    jsonschema = pytest.importorskip("jsonschema")
    from test_cli import SCHEMA

    jsonschema.validate(json.loads(json.dumps(doc)), json.loads(SCHEMA.read_text()))


@pytest.mark.parametrize(("seed", "category"), [(1000, "flat"), (1002, "tilt_steep")])
def test_straight_edges_leave_an_undistorted_photo_as_it_was(seed, category):
    """No distortion: the sheet's sides are straight, the fit finds |k1| < 0.01 and straightens
    nothing, so it is not applied and every number is what it is without the fit."""
    photo, _, scene = _photo(seed, category)
    mk = scene.markers[0]
    kw = {"marker_size_mm": mk.size_mm, "dictionary": mk.dictionary}
    m = photoruler.measure(photo, **kw)
    assert m.lens is not None and not m.lens.significant and abs(m.lens.k1) < 0.01
    assert m.plane.camera is not None and m.plane.camera.distortion == ()
    plain = photoruler.measure(photo, fit_lens=False, **kw)
    assert [(o.length_mm, o.width_mm) for o in m.objects] == [
        (o.length_mm, o.width_mm) for o in plain.objects
    ]
    assert m.to_dict()["lens"]["applied"] is False


def test_where_the_paper_fills_the_frame_the_markers_sides_are_the_plumb_lines():
    """lens 1007: k1 -0.178, the paper fills the frame, so no edge of the sheet shows. The
    marker's own four sides bow a quarter of a pixel; fitted to them, k1 comes within 12 %,
    and the photo (refused without the fit: the distortion makes the marker look printed
    stretched) is measured within 1 %, each truth inside its 95 % interval."""
    photo, truth, scene = _photo(1007, "lens")
    mk = scene.markers[0]
    prior = prior_camera((photo.pixels.shape[1], photo.pixels.shape[0]), photo.exif)
    dets = detect_markers(Pyramid(photo.pixels), dictionary=mk.dictionary)
    assert all(len(d.side_points_px) == 4 for d in dets)
    est = fit_lens(photo.pixels, dets, focal_px=prior.focal_px, principal_px=prior.principal_px)
    assert est is not None and est.significant and est.source == "marker_edges"
    k1_true = truth.camera.distortion[0] * (prior.focal_px / truth.camera.K[0][0]) ** 2
    assert est.k1 == pytest.approx(k1_true, rel=0.12)
    assert est.rms_fitted_px < 0.5 * est.rms_straight_px

    kw = {"marker_size_mm": mk.size_mm, "dictionary": mk.dictionary}
    m = photoruler.measure(photo, **kw)
    errors = _size_errors(m, truth)
    assert errors and max(errors) < 0.01
    for t, o, _ in match([t for t in truth.objects if not t.touches_border], m.objects):
        assert abs(o.length_mm - t.visible.length_mm) <= 1.96 * o.sigma_mm.length_mm
        assert abs(o.width_mm - t.visible.width_mm) <= 1.96 * o.sigma_mm.width_mm
    assert "the marker's sides bow" in m.warnings[0] and "15 %" in m.warnings[0]
    doc = m.to_dict()
    assert doc["camera"]["distortion_source"] == "marker_edges"
    assert doc["lens"]["source"] == "marker_edges" and doc["lens"]["applied"] is True
    jsonschema = pytest.importorskip("jsonschema")
    from test_cli import SCHEMA

    jsonschema.validate(json.loads(json.dumps(doc)), json.loads(SCHEMA.read_text()))
    with pytest.raises(photoruler.PhotorulerError, match="printed stretched"):
        photoruler.measure(photo, fit_lens=False, **kw)


def test_an_undistorted_photo_filling_the_frame_is_left_as_it_was():
    """tilt_mid 1001: no distortion, the paper fills the frame. The marker's sides are
    straight: nothing is applied and every number is what it is without the fit."""
    photo, _, scene = _photo(1001, "tilt_mid")
    mk = scene.markers[0]
    kw = {"marker_size_mm": mk.size_mm, "dictionary": mk.dictionary}
    m = photoruler.measure(photo, **kw)
    assert m.lens is not None and m.lens.source == "marker_edges" and not m.lens.significant
    assert m.plane.camera is not None and m.plane.camera.distortion == ()
    plain = photoruler.measure(photo, fit_lens=False, **kw)
    # the estimate (k1 -0.16 +- 0.10) shows no distortion: not even the error bars move
    assert [(o.length_mm, o.width_mm, o.sigma_mm, o.flags) for o in m.objects] == [
        (o.length_mm, o.width_mm, o.sigma_mm, o.flags) for o in plain.objects
    ]
    assert not any("lens" in w for w in m.warnings)


def _square_sides(cam: CameraModel, centre, half: float):  # type: ignore[no-untyped-def]
    """The four sides of a square (as a marker's edge fit samples them), through ``cam``."""
    t = np.linspace(0.03, 0.97, 200)[:, None]
    c = np.asarray(centre, float)
    corners = c + half * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)
    return tuple(
        cam.distort(corners[k] + t * (corners[(k + 1) % 4] - corners[k])) for k in range(4)
    )


@pytest.mark.parametrize(("k1", "applied"), [(-0.2, True), (-0.05, False), (0.2, False)])
def test_only_clear_barrel_distortion_is_taken_from_the_markers(k1, applied):
    """A 150 px marker 400 px off the centre of a 1600 x 1200 frame, bowed by k1: barrel
    distortion of -0.2 is found (to 1 %) and applied; a mild -0.05 is not (under
    ``MARKER_K1_MIN``), nor pincushion (real photos' markers fit +0.3: see photoruler.lens)."""
    from photoruler.types import MarkerDetection

    cam = CameraModel(1300.0, (799.5, 599.5), "exif-35mm", distortion=(k1, 0, 0, 0, 0))
    sides = _square_sides(cam, (1200.0, 850.0), 75.0)
    det = MarkerDetection(
        id=0,
        dictionary="DICT_5X5_50",
        corners_px=np.array([s[0] for s in sides]),
        side_points_px=sides,
    )
    blank = np.full((1200, 1600), 255, np.uint8)  # no sheet edge anywhere
    est = fit_lens(blank, [det], focal_px=1300.0, principal_px=(799.5, 599.5))
    if applied:
        assert est is not None and est.source == "marker_edges"
        assert est.k1 == pytest.approx(k1, rel=0.01)
    else:  # fitted, reported, not applied
        assert est is not None and est.source == "marker_edges" and not est.significant


def test_a_detection_checks_its_side_points():
    from photoruler.errors import ConfigError
    from photoruler.types import MarkerDetection

    square = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float)
    with pytest.raises(ConfigError, match="four sides"):
        MarkerDetection(0, "DICT_5X5_50", square, side_points_px=(square,))
    with pytest.raises(ConfigError, match="side_points_px"):
        MarkerDetection(0, "DICT_5X5_50", square, side_points_px=(square,) * 3 + (np.ones(3),))


def test_the_cli_can_turn_the_fit_off(tmp_path):
    from click.testing import CliRunner

    from photoruler.cli import cli

    img, _, scene = rendered(1010, "lens")
    p = tmp_path / "wide.png"
    cv2.imwrite(str(p), np.array(img))
    size = str(scene.markers[0].size_mm)
    on = CliRunner().invoke(cli, ["measure", str(p), "--marker-size", size, "--json"])
    off = CliRunner().invoke(
        cli, ["measure", str(p), "--marker-size", size, "--json", "--no-lens-fit"]
    )
    assert on.exit_code == 0 and off.exit_code == 0, on.stderr + off.stderr
    a, b = json.loads(on.stdout), json.loads(off.stdout)
    assert a["lens"]["applied"] and "lens" not in b
    assert "lens distorts" in a["warnings"][0] and not any("lens" in w for w in b["warnings"])
    la = max(o["length_mm"] for o in a["objects"])
    lb = max(o["length_mm"] for o in b["objects"])
    assert not math.isclose(la, lb, rel_tol=0.01)


def _estimate(k1: float, sigma: float, *, significant: bool = False) -> LensEstimate:
    return LensEstimate(
        k1=k1,
        k1_sigma=sigma,
        focal_px=1400.0,
        principal_px=(799.5, 599.5),
        sides=4,
        points=200,
        bow_px=0.1,
        rms_straight_px=0.03,
        rms_fitted_px=0.03,
        significant=significant,
        source="marker_edges",
    )


def test_the_bound_of_a_barrel_lens_too_weak_to_correct():
    """Only an unapplied estimate showing barrel distortion gives a bound: k1 grown by a
    marker fit's relative error and three standard errors, within the fit's limit."""
    shape = (1200, 1600, 3)
    assert unapplied_barrel_k1(None, shape) is None
    assert unapplied_barrel_k1(_estimate(-0.14, 0.009, significant=True), shape) is None
    assert unapplied_barrel_k1(_estimate(-0.14, 0.06), shape) is None  # 2.3 sigma: noise
    # as mild as the markers of undistorted steep views fake it (tilt_steep 1003: -0.049, 5 sigma)
    assert unapplied_barrel_k1(_estimate(-0.05, 0.01), shape) is None
    assert unapplied_barrel_k1(_estimate(+0.2, 0.01), shape) is None  # pincushion: never
    bound = unapplied_barrel_k1(_estimate(-0.14, 0.009), shape)
    assert bound == pytest.approx(-0.14 * 1.15 - 3 * 0.009)
    # clipped to the fit's limit, and backed off towards the estimate where that folds the frame
    bound = unapplied_barrel_k1(_estimate(-0.28, 0.05), shape)
    assert bound is not None and -0.95 * K1_LIMIT <= bound < -0.28


def test_a_barrel_lens_too_weak_to_correct_widens_the_error_bars_and_says_so():
    """lens 60003: k1 -0.164, the paper fills the frame, one 140 px marker near a corner. Its
    sides fit k1 -0.140 +- 0.009, too little straightening to correct from, and objects across
    the frame read up to 32 % small. Nothing is corrected (every size as without the fit), but
    each true size lies inside its 95 % interval, the objects are flagged, and the first
    warning names the worst."""
    photo, truth, scene = _photo(60003, "lens")
    mk = scene.markers[0]
    kw = {"marker_size_mm": mk.size_mm, "dictionary": mk.dictionary}
    m = photoruler.measure(photo, **kw)
    plain = photoruler.measure(photo, fit_lens=False, **kw)
    assert m.lens is not None and not m.lens.significant and m.lens.source == "marker_edges"
    assert [(o.length_mm, o.width_mm) for o in m.objects] == [
        (o.length_mm, o.width_mm) for o in plain.objects
    ]
    pairs = match([t for t in truth.objects if not t.touches_border], m.objects)
    assert len(pairs) == 4 and max(_size_errors(m, truth)) > 0.25
    for t, o, _ in pairs:
        assert abs(o.length_mm - t.visible.length_mm) <= 1.96 * o.sigma_mm.length_mm
        assert abs(o.width_mm - t.visible.width_mm) <= 1.96 * o.sigma_mm.width_mm
        assert "lens_uncorrected" in o.flags
    # without the fit nothing says the error bars are too narrow
    assert not any("lens_uncorrected" in o.flags for o in plain.objects)
    assert any(
        abs(o.width_mm - t.visible.width_mm) > 10 * o.sigma_mm.width_mm
        for t, o, _ in match(list(truth.objects), plain.objects)
    )
    assert m.warnings[0].startswith("the lens may distort: the marker's sides bow")
    assert "% too small (object " in m.warnings[0] and "--camera" in m.warnings[0]
    quoted = float(m.warnings[0].split("read up to ")[1].split(" %")[0])
    assert quoted >= 100 * max(_size_errors(m, truth))  # "up to" reaches the worst error
    doc = m.to_dict()
    assert doc["lens"]["applied"] is False and doc["lens"]["source"] == "marker_edges"
    jsonschema = pytest.importorskip("jsonschema")
    from test_cli import SCHEMA

    jsonschema.validate(json.loads(json.dumps(doc)), json.loads(SCHEMA.read_text()))
