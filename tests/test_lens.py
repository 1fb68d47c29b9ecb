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
from photoruler.lens import _fit_k1, fit_lens
from photoruler.markers import detect_markers
from photoruler.plane import prior_camera
from photoruler.synth import phone_exif
from photoruler.types import CameraModel, LoadedImage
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


def test_no_sheet_edge_no_fit():
    """lens 1007: the paper fills the frame, no straight line to fit: no estimate (and the
    marker's stretch still gets the photo refused, as without the fit)."""
    photo, _, scene = _photo(1007, "lens")
    mk = scene.markers[0]
    prior = prior_camera((photo.pixels.shape[1], photo.pixels.shape[0]), photo.exif)
    dets = detect_markers(Pyramid(photo.pixels), dictionary=mk.dictionary)
    assert (
        fit_lens(photo.pixels, dets, focal_px=prior.focal_px, principal_px=prior.principal_px)
        is None
    )
    with pytest.raises(photoruler.PhotorulerError, match="printed stretched"):
        photoruler.measure(photo, marker_size_mm=mk.size_mm, dictionary=mk.dictionary)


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
