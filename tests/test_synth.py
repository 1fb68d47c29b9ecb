"""Tests of the scene synthesizer, photoruler's ruler: its geometry must be exact."""

from __future__ import annotations

import json
import math
from dataclasses import fields, replace

import cv2
import numpy as np
import pytest

from photoruler.errors import ConfigError
from photoruler.synth import (
    CATEGORIES,
    CameraSpec,
    Lighting,
    Scene,
    SceneMarker,
    SceneObject,
    SheetSpec,
    demo_scene,
    random_scene,
    render,
    save_scene,
    scene_truth,
    square_to_pixels,
)
from photoruler.synth import geometry as geo
from photoruler.types import apply_homography

SMALL = (640, 480)


def _detect(image: np.ndarray, dictionary: str = "DICT_5X5_50") -> dict[int, np.ndarray]:
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    corners, ids, _ = cv2.aruco.ArucoDetector(d, params).detectMarkers(image)
    if ids is None:
        return {}
    return {int(i): c.reshape(4, 2) for i, c in zip(ids.ravel(), corners, strict=True)}


def _clean_scene(obj: SceneObject, *, tilt: float = 0.0, ss: int = 3) -> Scene:
    """One black object on infinite white paper: no noise, light field, shadow or JPEG."""
    cam = CameraSpec((400, 300), 500.0, tilt, 0.0, 0.0, 300.0, (90.0, 45.0))
    return Scene(
        camera=cam,
        markers=(SceneMarker("DICT_5X5_50", 1, 20.0),),
        objects=(obj,),
        sheet=SheetSpec(fills_frame=True, color_bgr=(230, 230, 230)),
        lighting=Lighting(field_min=1.0, vignetting=0.0, shadow_darkness=0.0),
        noise_sigma=0.0,
        blur_sigma_px=0.6,
        supersample=ss,
    )


# ----------------------------------------------------------------------------- determinism


def test_same_seed_same_scene_and_image() -> None:
    a_img, a_truth = render(random_scene(3, "tilt_mid", image_size_px=SMALL))
    b_img, b_truth = render(random_scene(3, "tilt_mid", image_size_px=SMALL))
    assert np.array_equal(a_img, b_img)
    assert json.dumps(a_truth.to_dict()) == json.dumps(b_truth.to_dict())
    c_img, _ = render(random_scene(4, "tilt_mid", image_size_px=SMALL))
    assert not np.array_equal(a_img, c_img)


# ----------------------------------------------------------------------------- pixel geometry


@pytest.mark.parametrize("ss", [1, 3])
@pytest.mark.parametrize(("rotation", "tilt"), [(0.0, 0.0), (7.0, 0.0), (33.0, 0.0), (12.0, 25.0)])
def test_rendered_edge_matches_truth(rotation: float, tilt: float, ss: int) -> None:
    """The left edge of a big black rectangle, located by its intensity profile, per row."""
    obj = SceneObject("rect", (80.0, 50.0), (105.3, 52.1), rotation, 0.0, (20, 20, 20))
    img, truth = render(_clean_scene(obj, tilt=tilt, ss=ss))
    g = img[..., 1].astype(np.float64)
    h_mm_px = truth.camera.plane_to_image
    assert h_mm_px is not None
    corners = apply_homography(h_mm_px, truth.objects[0].footprint_mm)
    ys = corners[:, 1]
    errors = []
    for r in range(math.ceil(ys.min()), math.floor(ys.max()) + 1):
        if np.abs(ys - r).min() < 10:  # keep away from the corners
            continue
        xs = []
        for i in range(4):
            a, b = corners[i], corners[(i + 1) % 4]
            if (a[1] - r) * (b[1] - r) < 0:
                xs.append(a[0] + (r - a[1]) / (b[1] - a[1]) * (b[0] - a[0]))
        edge = min(xs)
        lo, hi = int(edge) - 6, int(edge) + 6
        frac = (g[r, lo : hi + 1] - 20.0) / (230.0 - 20.0)
        errors.append(lo - 0.5 + frac.sum() - edge)
    err = np.array(errors)
    assert len(err) > 20
    assert abs(err.mean()) < 0.01
    assert np.abs(err).max() < 0.05


def test_distorted_edge_matches_truth() -> None:
    """Barrel distortion: the rendered (curved) edge follows the truth's distorted projection."""
    cam = CameraSpec((400, 300), 300.0, 10.0, 0.0, 0.0, 250.0, (90.0, 45.0), k1=-0.2)
    obj = SceneObject("rect", (120.0, 80.0), (100.3, 50.1), 0.0, 0.0, (20, 20, 20))
    scene = replace(_clean_scene(obj), camera=cam)
    img, truth = render(scene)
    assert truth.camera.plane_to_image is None
    g = img[..., 1].astype(np.float64)
    a = truth.objects[0].contour_px  # densified when distorted
    b = np.roll(a, -1, axis=0)
    errors = []
    for r in range(math.ceil(a[:, 1].min()) + 15, math.floor(a[:, 1].max()) - 15):
        cross = (a[:, 1] - r) * (b[:, 1] - r) < 0
        xs = a[cross, 0] + (r - a[cross, 1]) / (b[cross, 1] - a[cross, 1]) * (
            b[cross, 0] - a[cross, 0]
        )
        edge = float(xs.min())
        lo = int(edge) - 6
        frac = (g[r, lo : lo + 13] - 20.0) / (230.0 - 20.0)
        errors.append(lo - 0.5 + frac.sum() - edge)
    err = np.array(errors)
    assert len(err) > 30
    assert abs(err.mean()) < 0.01 and np.abs(err).max() < 0.03


def test_principal_point_and_projection_convention() -> None:
    scene = random_scene(0, "flat", image_size_px=SMALL)
    truth = scene_truth(scene)
    k = truth.camera.K
    assert k[0, 2] == pytest.approx((SMALL[0] - 1) / 2)
    assert k[1, 2] == pytest.approx((SMALL[1] - 1) / 2)
    # X_cam = R @ [x, y, -z] + t projects the reference marker's corners to corners_px
    m = truth.markers[0]
    cam = np.column_stack([m.corners_mm, np.zeros(4)]) @ truth.camera.R.T + truth.camera.t
    px = cam @ k.T
    assert np.allclose(px[:, :2] / px[:, 2:], m.corners_px, atol=1e-9)
    assert np.allclose(truth.camera.R @ truth.camera.R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(truth.camera.R) == pytest.approx(1.0)
    # camera centre is above the plane (positive height) at the stated tilt
    assert truth.camera.center_mm[2] == pytest.approx(truth.camera.height_mm)
    assert truth.camera.height_mm > 0


def test_reference_marker_defines_the_frame() -> None:
    truth = scene_truth(random_scene(5, "tilt_steep"))
    m = truth.markers[0]
    s = m.size_mm
    assert m.reference
    assert np.allclose(m.corners_mm, [[0, 0], [s, 0], [s, s], [0, s]])


@pytest.mark.parametrize(
    ("seed", "category"), [(0, "flat"), (1, "tilt_steep"), (2, "lens"), (0, "small_marker")]
)
def test_marker_corners_match_an_independent_detector(seed: int, category: str) -> None:
    size = (960, 540) if category == "small_marker" else SMALL
    img, truth = render(random_scene(seed, category, image_size_px=size))
    m = truth.markers[0]
    found = _detect(img, m.dictionary)
    assert m.id in found
    assert np.abs(found[m.id] - m.corners_px).max() < 1.0


def test_demo_scene() -> None:
    img, truth = render(demo_scene())
    assert img.shape == (1200, 1600, 3) and img.dtype == np.uint8
    assert [o.name for o in truth.objects] == ["tv_remote", "credit_card", "coin", "pen", "leaf"]
    assert 25.0 <= truth.camera.tilt_deg <= 35.0
    m = truth.markers[0]
    assert (m.id, m.dictionary, m.size_mm) == (7, "DICT_5X5_50", 50.0)
    found = _detect(img)
    assert np.abs(found[7] - m.corners_px).max() < 0.5
    card = truth.objects[1]
    assert (card.length_mm, card.width_mm) == (85.6, 53.98)
    assert not any(o.touches_border for o in truth.objects)


# ----------------------------------------------------------------------------- truth


def test_circle_truth_is_analytic() -> None:
    obj = SceneObject("circle", (24.25,), (70.0, 40.0), 0.0, 0.0, (128, 128, 128))  # mm
    t = scene_truth(_clean_scene(obj)).objects[0]
    r = 24.25 / 2
    assert t.length_mm == t.width_mm == t.feret_max_mm == t.feret_min_mm == 24.25
    assert t.area_mm2 == pytest.approx(math.pi * r * r, rel=1e-12)
    assert t.perimeter_mm == pytest.approx(math.pi * 24.25, rel=1e-12)
    # the sampled outline is within the stated sagitta of the exact circle
    d = np.hypot(*(t.footprint_mm - [70.0, 40.0]).T)
    assert np.all(d <= r + 1e-9) and np.all(d >= r - 2e-4)
    assert geo.signed_area(t.footprint_mm) == pytest.approx(t.area_mm2, rel=3e-5)
    assert t.visible.length_mm == t.length_mm
    assert t.px_per_mm == pytest.approx(500.0 / 300.0, rel=1e-6)  # f / distance, seen head-on


def test_rounded_rect_truth_matches_its_outline() -> None:
    obj = SceneObject("rounded_rect", (85.6, 53.98, 3.2), (70.0, 40.0), 118.0, 0.0)
    t = scene_truth(_clean_scene(obj)).objects[0]
    center, length, width, angle, fmin = geo.min_area_rect(t.footprint_mm)
    assert (length, width) == pytest.approx((85.6, 53.98), abs=1e-6)
    assert angle == pytest.approx(118.0, abs=1e-6) and t.angle_deg == pytest.approx(118.0)
    assert t.area_mm2 == pytest.approx(geo.signed_area(t.footprint_mm), rel=1e-6)
    assert t.perimeter_mm == pytest.approx(geo.perimeter(t.footprint_mm), rel=1e-6)
    assert t.feret_max_mm == pytest.approx(geo.feret_max(t.footprint_mm), abs=3e-4)
    assert fmin == pytest.approx(t.feret_min_mm, abs=1e-6)
    assert np.allclose(center, t.center_mm, atol=1e-6)


def test_thick_objects_look_larger_than_their_footprint() -> None:
    seen = 0
    for seed in range(3):
        truth = scene_truth(random_scene(seed, "thick"))
        for t in truth.objects:
            assert 10.0 <= t.height_mm <= 40.0
            assert t.visible.length_mm >= t.length_mm - 1e-9
            assert t.visible.width_mm >= t.width_mm - 1e-9
            assert t.visible.area_mm2 > t.area_mm2
            seen += 1
    assert seen >= 3


def test_thick_silhouette_pixels_match_the_truth_outline() -> None:
    obj = SceneObject(
        "rect", (60.0, 30.0), (100.0, 50.0), 20.0, 25.0, (30, 30, 30), wall_color_bgr=(70, 70, 70)
    )
    img, truth = render(_clean_scene(obj, tilt=30.0))
    t = truth.objects[0]
    dark = (230.0 - img[..., 1].astype(np.float64)) / (230.0 - 30.0)
    inside = np.zeros(img.shape[:2], np.uint8)
    cv2.fillPoly(inside, [np.round(t.contour_px * 256).astype(np.int32)], 1, cv2.LINE_8, 8)
    area_px = abs(geo.signed_area(t.contour_px))
    assert float(inside.sum()) == pytest.approx(area_px, rel=0.02)
    x0, y0 = np.floor(t.contour_px.min(axis=0)).astype(int) - 5
    x1, y1 = np.ceil(t.contour_px.max(axis=0)).astype(int) + 5
    # walls are >= 0.8 dark, the top 1.0: threshold at half the walls' contrast
    assert float((dark[y0:y1, x0:x1] > 0.4).sum()) == pytest.approx(area_px, rel=0.015)
    assert t.visible.area_mm2 > t.area_mm2 * 1.05


# ----------------------------------------------------------------------------- categories


@pytest.mark.parametrize("category", CATEGORIES)
def test_every_category_renders(category: str) -> None:
    size = (960, 540) if category == "small_marker" else SMALL
    scene = random_scene(11, category, image_size_px=size)
    img, truth = render(scene)
    assert img.shape == (size[1], size[0], 3) and img.dtype == np.uint8
    json.dumps(truth.to_dict())
    assert truth.category == category and truth.seed == 11
    lo, hi = {"clutter": (5, 8), "across_edge": (2, 5)}.get(category, (1, 4))
    assert 1 <= len(truth.objects) <= hi and (category != "clutter" or len(truth.objects) >= 1)
    assert len(truth.objects) >= min(lo, 1)
    w, h = size
    for t in truth.objects:
        assert not t.touches_border
        assert t.length_mm >= t.width_mm > 0
        assert 0.0 <= t.angle_deg < 180.0
        assert np.all((t.contour_px >= 0) & (t.contour_px <= [w - 1, h - 1]))
    assert np.all((truth.markers[0].corners_px > 0) & (truth.markers[0].corners_px < [w, h]))
    if category == "lens":
        assert truth.camera.plane_to_image is None and truth.camera.distortion[0] < 0
    if category == "thick":
        assert all(t.height_mm >= 10.0 for t in truth.objects)
    else:
        assert all(t.visible.length_mm == t.length_mm for t in truth.objects)
    if category in ("clutter", "across_edge"):  # the whole sheet in view
        sheet = np.asarray(truth.sheet_corners_mm, np.float32).reshape(-1, 1, 2)
        inside = [
            [cv2.pointPolygonTest(sheet, (float(x), float(y)), True) for x, y in t.footprint_mm]
            for t in truth.objects
        ]
        # the first object of across_edge lies across the sheet's edge, every other one on it
        across = [min(d) < 0 < max(d) for d in inside]
        assert across == [category == "across_edge" and k == 0 for k in range(len(inside))]


def test_small_marker_is_small() -> None:
    for seed in range(3):
        truth = scene_truth(random_scene(seed, "small_marker"))
        assert truth.image_size_px == (1920, 1080)
        assert 60.0 <= truth.marker_side_px <= 90.0


def test_objects_on_the_sheet_apart_from_the_marker() -> None:
    scene = random_scene(2, "clutter")
    truth = scene_truth(scene)
    assert 5 <= len(truth.objects) <= 8
    sheet = truth.sheet_corners_mm
    assert sheet is not None
    quiet = geo.orient_positive(scene.markers[0].quiet_zone_mm(1.0))
    for t in truth.objects:
        assert np.all(geo.point_in_convex(geo.orient_positive(sheet), t.footprint_mm))
        assert len(geo.intersect_convex(geo.convex_hull(t.footprint_mm), quiet)) == 0
    # clutter: the whole sheet is in view, with table around it
    px = scene.camera.project(sheet)
    assert np.all((px > 0) & (px < np.array(truth.image_size_px) - 1))


# ----------------------------------------------------------------------------- errors, files


def test_errors() -> None:
    with pytest.raises(ConfigError, match="unknown scene category"):
        random_scene(0, "nope")
    with pytest.raises(ConfigError, match="kind"):
        SceneObject("triangle", (1.0,))
    leaf = np.array([[0, 0], [10, 0], [5, 2], [10, 8], [0, 8]], dtype=float)
    thick = SceneObject("polygon", (), (70.0, 40.0), 0.0, 5.0, vertices_mm=leaf)
    with pytest.raises(ConfigError, match="non-convex"):
        render(_clean_scene(thick))
    cam = CameraSpec((400, 300), 500.0, 0.0, 0.0, 0.0, 300.0, (0.0, 0.0))
    with pytest.raises(ConfigError, match="first marker"):
        Scene(camera=cam, markers=(SceneMarker(tl_mm=(1.0, 0.0)),))


def test_save_scene(tmp_path: object) -> None:
    from pathlib import Path

    assert isinstance(tmp_path, Path)
    img, truth = render(random_scene(1, "flat", image_size_px=(320, 240)))
    png, js = save_scene(tmp_path / "a" / "scene1", img, truth)
    assert png.suffix in (".png", ".jpg") and png.exists()
    doc = json.loads(js.read_text())
    assert doc["image"] == png.name and doc["category"] == "flat"
    assert len(doc["objects"]) == len(truth.objects)
    assert cv2.imread(str(png)).shape == img.shape


@pytest.mark.parametrize("category", ["flat", "tilt_steep", "small_marker"])
@pytest.mark.parametrize("off_deg", [0.0, 1.2, -30.0])
def test_a_scene_turned_square_to_the_pixels(category: str, off_deg: float) -> None:
    """The rendered marker's top side runs ``off_deg`` from the image's x axis (or y), and
    nothing but the camera's roll changed."""
    scene = random_scene(7, category)
    turned = square_to_pixels(scene, off_deg)
    for f in fields(scene):  # Scene compares by identity: field by field
        if f.name != "camera":
            assert getattr(turned, f.name) == getattr(scene, f.name), f.name
    assert turned.camera == replace(scene.camera, roll_deg=turned.camera.roll_deg)
    _, truth = render(replace(turned, supersample=1))
    tl, tr = truth.markers[0].corners_px[:2]
    angle = math.degrees(math.atan2(tr[1] - tl[1], tr[0] - tl[0]))
    assert (angle + 45.0) % 90.0 - 45.0 == pytest.approx(off_deg, abs=1e-3)


def test_a_scene_cannot_be_turned_square_by_45_degrees_or_more() -> None:
    with pytest.raises(ConfigError, match="off_deg"):
        square_to_pixels(random_scene(7, "flat"), 45.0)


def test_a_scene_turned_square_keeps_its_marker_in_the_frame() -> None:
    """flat 1006: the least roll squaring its marker would turn it half out of the top of
    the frame (corners at y = -46 px); a quarter turn more keeps it in."""
    scene = random_scene(1006, "flat")
    turned = square_to_pixels(scene, 0.7)
    w, h = scene.camera.image_size_px
    px = turned.camera.project(
        np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]) * scene.markers[0].size_mm
    )
    assert np.all(px > 0) and np.all(px < [w - 1, h - 1])


def test_a_camera_tone_curve_moves_a_dark_edge_but_no_flat_level() -> None:
    """``tone_curve="srgb"``: light integrated and blurred, then encoded. Far from any edge
    the levels are the plain render's; at an edge the 50 % level lies on the dark side, so a
    marker's black square reads small (flat 1002, blur 1.1 px: 0.8 % on a 159 px side)."""
    from photoruler.markers import detect_markers

    scene = random_scene(1002, "flat")
    plain, truth = render(scene)
    toned, toned_truth = render(replace(scene, tone_curve="srgb"))
    assert toned_truth.tone_curve == "srgb" and truth.tone_curve is None
    # without noise or JPEG: where a 9x9 box sees the levels change by under 2, the two
    # agree to a level
    quiet = replace(scene, noise_sigma=0.0, jpeg_quality=None)
    a, b = render(quiet)[0], render(replace(quiet, tone_curve="srgb"))[0]
    box = np.ones((9, 9), np.uint8)
    spread = (cv2.dilate(a, box) - cv2.erode(a, box)).max(axis=2)
    flat = spread < 2
    assert flat.mean() > 0.2
    assert np.abs(a.astype(int) - b.astype(int))[flat].max() <= 1

    def side_error(image: np.ndarray) -> float:
        (d,) = detect_markers(image, dictionary=scene.markers[0].dictionary)
        c, t = d.corners_px, truth.markers[0].corners_px
        sides = [np.linalg.norm(np.roll(p, -1, 0) - p, axis=1).mean() for p in (c, t)]
        return float(sides[0] / sides[1] - 1.0)

    assert abs(side_error(plain)) < 2e-4
    assert side_error(toned) < -0.005


def test_an_unknown_tone_curve_is_refused() -> None:
    with pytest.raises(ConfigError, match="tone_curve"):
        replace(random_scene(1, "flat"), tone_curve="gamma")


def test_the_truth_knows_which_objects_lie_across_the_sheets_edge() -> None:
    """across_edge 1000: its rect is laid across the paper's edge onto the table; the other
    objects, and every object where the paper fills the frame, lie wholly on the sheet."""
    truth = scene_truth(random_scene(1000, "across_edge"))
    assert [t.id for t in truth.objects if truth.across_sheet_edge(t)] == [0]
    filled = replace(random_scene(1000, "across_edge"), sheet=SheetSpec(fills_frame=True))
    full = scene_truth(filled)
    assert full.sheet_corners_mm is None
    assert not any(full.across_sheet_edge(t) for t in full.objects)
