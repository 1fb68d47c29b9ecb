"""End-to-end accuracy on synthesized photos, judged against the synthesizer's exact truth."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import photoruler
from conftest import demo, match, rendered
from photoruler.errors import ImageReadError, MarkerNotFoundError

SIZE = None  # the synthesizer's default, 1600 x 1200, as in benchmarks/accuracy.py


def _measure(image, truth, **kw):
    mk = truth.markers[0]
    return photoruler.measure(image, marker_size_mm=mk.size_mm, dictionary=mk.dictionary, **kw)


def _check(truth, m, *, rel: float, abs_mm: float) -> list[float]:
    """Every truth object found once, sizes within max(rel, abs_mm); returns relative errors."""
    errors = []
    objs = [t for t in truth.objects if not t.touches_border]
    pairs = match(objs, m.objects)
    for t, o, dist in pairs:
        assert o is not None, f"{t.kind} not found"
        limit_px = max(10.0, 0.3 * t.visible.width_mm / m.plane.mm_per_px)
        assert dist < limit_px, f"{t.kind} not found (nearest object {dist:.0f} px away)"
        for got, want in ((o.length_mm, t.visible.length_mm), (o.width_mm, t.visible.width_mm)):
            assert abs(got - want) <= max(rel * want, abs_mm), (t.kind, got, want)
            errors.append(abs(got - want) / want)
    assert len(m.objects) == len(objs), f"{len(m.objects)} objects reported, {len(objs)} true"
    return errors


def test_demo_scene_is_measured_within_half_a_percent():
    image, truth, _ = demo()
    m = _measure(image, truth)
    errors = _check(truth, m, rel=0.01, abs_mm=0.15)
    assert np.mean(errors) < 0.005


@pytest.mark.parametrize(
    "category, seeds",
    [
        ("flat", (1000, 1001)),
        ("tilt_mid", (1000, 1001)),
        ("tilt_steep", (1000, 1001)),
        ("shadows", (1000, 1002)),
        ("light_grey", (1000, 1001)),
        ("clutter", (1000,)),
    ],
)
def test_categories_within_tolerance(category, seeds):
    errs = []
    for seed in seeds:
        image, truth, _ = rendered(seed, category, SIZE)
        m = _measure(image, truth)
        errs += _check(truth, m, rel=0.015, abs_mm=0.3)
    # the benchmark's targets are 0.5 % mean over 20+ photos; two photos may sit a little above
    # (these seeds measure 0.05-0.42 % mean, 1.33 % at worst)
    assert np.mean(errs) < 0.006, f"mean error {100 * np.mean(errs):.2f} %"


def test_small_marker_full_hd():
    image, truth, _ = rendered(3, "small_marker")
    m = _measure(image, truth)
    _check(truth, m, rel=0.02, abs_mm=0.4)


def test_steep_view_beats_the_thesis_method():
    from thesis_method import thesis_measure_objects

    image, truth, _ = rendered(2, "tilt_steep", SIZE)
    mk = truth.markers[0]
    ours = _measure(image, truth)
    theirs = thesis_measure_objects(np.array(image), mk.size_mm, mk.dictionary)
    t = max(truth.objects, key=lambda t: t.visible.length_mm)
    o = min(
        ours.objects,
        key=lambda o: np.hypot(o.center_px[0] - t.center_px[0], o.center_px[1] - t.center_px[1]),
    )
    assert abs(o.length_mm - t.visible.length_mm) / t.visible.length_mm < 0.01
    if theirs:
        th = min(
            theirs,
            key=lambda o: np.hypot(
                o.center_px[0] - t.center_px[0], o.center_px[1] - t.center_px[1]
            ),
        )
        assert abs(th.length_mm - t.visible.length_mm) / t.visible.length_mm > 0.03


def test_json_document_has_the_contract_fields():
    image, truth, _ = demo()
    d = _measure(image, truth).to_dict()
    assert d["version"] == 1 and d["units"] == "mm"
    assert d["image_size_px"] == [image.shape[1], image.shape[0]]
    mk = d["markers"][0]
    assert mk["reference"] is True and mk["dictionary"] == truth.markers[0].dictionary
    assert np.allclose(mk["corners_mm"], [[0, 0], [50, 0], [50, 50], [0, 50]], atol=1e-6)
    assert np.allclose(mk["corners_px"], truth.markers[0].corners_px, atol=0.15)
    o = d["objects"][0]
    for key in ("center_px", "length_mm", "width_mm", "angle_deg", "area_mm2", "perimeter_mm",
                "feret_max_mm", "feret_min_mm", "equivalent_diameter_mm", "touches_border",
                "contour_px", "contour_mm"):  # fmt: skip
        assert key in o
    assert 0 <= o["angle_deg"] < 180
    assert o["feret_max_mm"] >= o["length_mm"] - 1e-6 and o["feret_min_mm"] <= o["width_mm"] + 1e-6
    assert d["plane"]["method"] == "homography" and d["plane"]["mm_per_px"] > 0


def test_angles_areas_and_centres_match_truth():
    image, truth, _ = demo()
    m = _measure(image, truth)
    for t, o, _ in match(truth.objects, m.objects):
        if t.visible.length_mm > 1.3 * t.visible.width_mm:  # angle is defined
            da = (o.angle_deg - t.visible.angle_deg + 90) % 180 - 90
            assert abs(da) < 0.6, (t.kind, o.angle_deg, t.visible.angle_deg)
        assert o.area_mm2 == pytest.approx(t.visible.area_mm2, rel=0.02)
        assert o.equivalent_diameter_mm == pytest.approx(np.sqrt(4 * o.area_mm2 / np.pi))


def test_blank_image_has_no_marker():
    with pytest.raises(MarkerNotFoundError, match="none seen"):
        photoruler.measure(np.full((480, 640, 3), 230, np.uint8), marker_size_mm=50)


def test_wrong_dictionary_names_what_was_found():
    image, _truth, _ = demo()
    with pytest.raises(MarkerNotFoundError, match=r"found 1 DICT_5X5_50; try --dict DICT_5X5_50"):
        photoruler.measure(image, marker_size_mm=50, dictionary="DICT_4X4_50")


def test_a_mirror_image_photo_is_named_as_one():
    """A front camera's mirrored photo: its marker decodes only flipped back."""
    image, _truth, _ = demo()
    mirrored = np.ascontiguousarray(np.asarray(image)[:, ::-1])
    with pytest.raises(MarkerNotFoundError, match=r"— 1 reads mirrored: the photo is a mirror"):
        photoruler.measure(mirrored, marker_size_mm=50)


def test_measure_takes_file_bytes_and_a_length_with_its_unit(tmp_path):
    image, _truth, _ = demo()
    ok, buf = cv2.imencode(".png", np.asarray(image))
    assert ok
    (tmp_path / "desk.png").write_bytes(buf.tobytes())
    from_path = photoruler.measure(tmp_path / "desk.png", marker_size_mm=50)
    from_bytes = photoruler.measure(buf.tobytes(), marker_size_mm="5cm")  # an upload, say
    assert from_bytes.image == "<bytes>"
    assert [o.length_mm for o in from_bytes.objects] == [o.length_mm for o in from_path.objects]
    with pytest.raises(ImageReadError, match="not an image file"):
        photoruler.measure(b"not a photo at all", marker_size_mm=50)


def test_an_unknown_option_is_named_with_the_known_ones():
    image, _truth, _ = demo()
    with pytest.raises(TypeError, match=r"unknown option 'marker_hight'.*object_height_mm"):
        photoruler.measure(image, marker_size_mm=50, marker_hight=3)


def test_annotating_a_measurement_of_an_array_needs_the_array():
    image, _truth, _ = demo()
    m = photoruler.measure(image, marker_size_mm=50)
    with pytest.raises(photoruler.ConfigError, match=r"made from an array.*m\.annotate\(image\)"):
        m.annotate()
    drawn = m.annotate(np.asarray(image))
    assert drawn.shape == np.asarray(image).shape and not np.array_equal(drawn, image)


def _with_markers(seed: int, ratios: tuple[float, ...]):  # type: ignore[no-untyped-def]
    """A flat scene with more markers of its dictionary beside its own, ``ratios`` its size."""
    import dataclasses

    from photoruler.synth import random_scene, render
    from photoruler.synth.scene import SceneMarker

    scene = random_scene(seed, "flat", image_size_px=(1920, 1440))
    m0 = scene.markers[0]
    extra = tuple(
        SceneMarker(
            dictionary=m0.dictionary,
            id=(m0.id + 1 + k) % 50,
            size_mm=m0.size_mm * r,
            tl_mm=(
                m0.tl_mm[0] + m0.size_mm * 1.5 * (k + 1),
                m0.tl_mm[1] + m0.size_mm * 1.5 * (k % 2),
            ),
            rotation_deg=m0.rotation_deg,
        )
        for k, r in enumerate(ratios)
    )
    image, truth = render(dataclasses.replace(scene, markers=(m0, *extra)))
    return image, truth, m0, extra


def test_two_markers_of_different_sizes_are_refused_not_averaged():
    """A 30 mm marker beside the 50 mm one, --marker-size 50: fitted as one plane of 50 mm
    squares they read the objects 3-90 % off (6 px rms); which one is 50 mm the photo cannot
    tell, so the user is asked to name it, and with it the sizes are right."""
    image, truth, m0, (other,) = _with_markers(58, (0.6,))
    with pytest.raises(
        photoruler.CalibrationError, match=r"differ in size: marker \d+ reads 0\.60x.*--marker-id"
    ):
        photoruler.measure(image, marker_size_mm=m0.size_mm, dictionary=m0.dictionary)
    m = photoruler.measure(
        image, marker_size_mm=m0.size_mm, dictionary=m0.dictionary, marker_id=m0.id
    )
    placed = {pm.id: pm for pm in m.plane.markers}
    side = np.linalg.norm(np.diff(placed[other.id].corners_mm, axis=0), axis=1).mean()
    assert side == pytest.approx(other.size_mm, rel=0.01)  # the other, measured
    for t, o, _ in match(truth.objects, m.objects):
        assert o is not None and o.length_mm == pytest.approx(t.visible.length_mm, rel=0.01)


def test_a_marker_of_another_size_among_peers_is_left_out_with_a_warning():
    image, truth, m0, (peer, odd) = _with_markers(58, (1.0, 0.6))
    m = photoruler.measure(image, marker_size_mm=m0.size_mm, dictionary=m0.dictionary)
    assert sorted(pm.id for pm in m.plane.markers if pm.reference) == sorted([m0.id, peer.id])
    (said,) = [w for w in m.warnings if "of another size" in w]
    assert f"marker {odd.id} reads 0.60x" in said and "--marker-id" in said
    for t, o, _ in match(truth.objects, m.objects):
        assert o is not None and o.length_mm == pytest.approx(t.visible.length_mm, rel=0.01)


def test_uncertainty_is_reported_and_plausible():
    image, truth, _ = demo()
    m = _measure(image, truth)
    for _t, o, _ in match(truth.objects, m.objects):
        assert o.sigma_mm is not None
        assert 0.005 < o.sigma_mm.length_mm < 2.0
        assert 0.005 < o.sigma_mm.width_mm < 2.0


def test_light_stripe_touching_the_outline():
    image, truth, _ = rendered(1001, "shadows", SIZE)
    _check(truth, _measure(image, truth), rel=0.02, abs_mm=0.3)


def test_steep_view_warns_how_much_a_thick_object_would_grow():
    """The parallax warning's figures come from the fitted camera pose; the synthesizer's
    exact camera and footprints give the same growth for a 10 mm-thick object."""
    import re

    from photoruler.config import PARALLAX_REFERENCE_HEIGHT_MM
    from photoruler.geometry import parallax_excess

    image, truth, _ = rendered(2, "tilt_steep", SIZE)
    m = _measure(image, truth)
    (warning,) = [w for w in m.warnings if w.startswith("view is steep or close")]
    got = re.search(r"up to ([\d.]+) mm too large \((\d+) % of object (\d+), the most", warning)
    assert got, warning
    cam = truth.camera.center_mm
    objs = [t for t in truth.objects if not t.touches_border]
    grow = [parallax_excess(t.footprint_mm, cam, PARALLAX_REFERENCE_HEIGHT_MM) for t in objs]
    assert float(got.group(1)) == pytest.approx(max(g[1] for g in grow), rel=0.1)
    assert float(got.group(2)) == pytest.approx(100 * max(g[0] for g in grow), rel=0.1, abs=1.0)
    worst = objs[int(np.argmax([g[0] for g in grow]))]
    named = m.objects[int(got.group(3))]
    assert named.width_mm == pytest.approx(worst.visible.width_mm, rel=0.05)


def test_stage_seconds_cover_the_measurement():
    image, truth, _ = demo()
    m = _measure(image, truth)
    names = [name for name, _ in m.stage_seconds]
    assert names == ["markers", "lens", "plane", "segment", "measure", "judge"]
    total = sum(sec for _, sec in m.stage_seconds)
    assert all(sec >= 0 for _, sec in m.stage_seconds)
    assert m.seconds is not None and 0.9 * m.seconds <= total <= m.seconds


def test_far_object_warning_gives_its_error_bar():
    """An object far beyond the marker's reach is flagged, and the warning says how large its
    95 % interval is there (the same as the object's own uncertainty)."""
    import re

    image, truth, _ = demo()
    m = _measure(image, truth)
    far = [o for o in m.objects if "outside_markers" in o.flags]
    assert far
    for o in far:
        (w,) = [w for w in m.warnings if w.startswith(f"object {o.id} reaches")]
        got = re.search(r"\(here ±([\d.]+) mm at 95 %\)", w)
        assert got, w
        assert o.sigma_mm is not None
        want = 1.96 * max(o.sigma_mm.length_mm, o.sigma_mm.width_mm)
        assert float(got.group(1)) == pytest.approx(want, abs=0.051)


@pytest.mark.parametrize(
    "category, seed", [("flat", 1002), ("tilt_mid", 1000), ("small_marker", 1000)]
)
def test_a_camera_tone_curve_is_measured_on_the_marker_and_undone(category, seed):
    """Rendered as a camera does (light blurred, then encoded: ``tone_curve="srgb"``), dark
    squares shrink: uncorrected, these photos read 0.6-2.1 % off on average. The shrink is
    measured on the marker's border and undone in its corners and the outlines: every
    object within 0.5 %, 0.3 % on average."""
    from dataclasses import replace

    from photoruler.synth import random_scene, render

    scene = replace(random_scene(seed, category), tone_curve="srgb")
    image, truth = render(scene)
    m = _measure(image, truth)
    shrink = m.plane.edge_shrink
    assert shrink is not None and shrink.applied and shrink.shrink_px > 0.1
    assert all(k.edge_shift_px == pytest.approx(shrink.shrink_px) for k in m.plane.markers)
    errors = _check(truth, m, rel=0.005, abs_mm=0.05)
    assert np.mean(errors) < 0.003
    plain = _measure(image, truth, tone_correction=False)
    assert plain.plane.edge_shrink is None
    assert np.mean(_check(truth, plain, rel=0.05, abs_mm=1.0)) > 0.005


def test_an_untoned_photo_is_left_as_it_was():
    """The synthesizer's default photos blur encoded levels: no shrink, so the tone
    correction changes nothing (the shrink is measured and found insignificant)."""
    image, truth, _ = rendered(1001, "flat", SIZE)
    m = _measure(image, truth)
    plain = _measure(image, truth, tone_correction=False)
    assert m.plane.edge_shrink is not None and not m.plane.edge_shrink.applied
    assert abs(m.plane.edge_shrink.shrink_px) < 0.03
    for a, b in zip(m.objects, plain.objects, strict=True):
        assert np.array_equal(a.contour_px, b.contour_px)
    np.testing.assert_array_equal(m.plane.image_to_plane, plain.plane.image_to_plane)


def test_the_real_diamonds_photo_rests_its_plane_on_markers_of_one_size(real_root):  # type: ignore[no-untyped-def]
    """diamondmarkers.png (OpenCV's tutorial): three printed ChArUco diamonds of different
    sizes. The plane once averaged six markers of all three (2.2 px rms); it now rests on
    those of one size and names the others."""
    folder = real_root / "opencv_contrib_aruco_tutorial"
    m = photoruler.measure(
        folder / "diamondmarkers.png",
        marker_size_mm=12.0,
        dictionary=str(folder / "tutorial_dict.yml"),
    )
    refs = [pm for pm in m.plane.markers if pm.reference]
    assert len(refs) >= 3 and m.plane.reprojection_error_px < 0.5
    (said,) = [w for w in m.warnings if "of another size" in w]
    left_out = {pm.id for pm in m.plane.markers if not pm.reference}
    assert all(f"marker {i} reads" in said for i in left_out - {pm.id for pm in refs})
