"""Thick objects: the footprint from --object-height, and the likely_thick warning without it.

The scenes are the synthesizer's ``thick`` category (extruded solids 10-40 mm high seen at
0-45°): their visible outline is larger than the footprint, which the truth gives exactly.
Each photo carries the EXIF focal length a phone writes (``phone_exif``).
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest

import photoruler
from conftest import match, rendered
from photoruler.synth import phone_exif
from photoruler.thickness import (
    _MIN_SUPPORT,
    _best_wall,
    _channel_max,
    _inside,
    _median,
    _rays,
    estimate_thickness,
)
from photoruler.types import CameraModel, LoadedImage

SEEDS = (1002, 1008, 1009, 1011)


def _photo(seed: int, category: str = "thick") -> tuple[LoadedImage, object, object]:
    image, truth, scene = rendered(seed, category)
    return LoadedImage(pixels=image, exif=phone_exif(scene.camera)), truth, scene


def _measure(photo, scene, **kw):  # type: ignore[no-untyped-def]
    mk = scene.markers[0]
    return photoruler.measure(photo, marker_size_mm=mk.size_mm, dictionary=mk.dictionary, **kw)


@pytest.mark.parametrize("seed", SEEDS)
def test_object_height_recovers_the_footprint(seed):
    photo, truth, scene = _photo(seed)
    plain = _measure(photo, scene)
    heights = {}
    for t, o, _ in match([t for t in truth.objects if not t.touches_border], plain.objects):
        if o is not None:
            heights[o.id] = t.height_mm
    m = _measure(photo, scene, object_height_mm=heights)
    assert m.plane.camera is not None and m.plane.camera.focal_source == "exif-35mm"
    for t, o, _ in match([t for t in truth.objects if not t.touches_border], m.objects):
        assert o is not None and o.height_mm == pytest.approx(t.height_mm)
        # the visible outline reads several % large; the footprint within 2 % (0.3 mm floor)
        raw = next(p for p in plain.objects if p.id == o.id)
        assert raw.width_mm > t.width_mm
        assert o.length_mm == pytest.approx(t.length_mm, rel=0.02, abs=0.3)
        assert o.width_mm == pytest.approx(t.width_mm, rel=0.02, abs=0.3)


# other seeds than the benchmark's (1000-1019), on which the detector was tuned
FLAG_SEEDS = tuple(range(20000, 20008))


def test_likely_thick_fires_on_thick_objects_with_their_height():
    hits, thick = 0, 0
    for seed in FLAG_SEEDS:
        photo, truth, scene = _photo(seed)
        m = _measure(photo, scene)
        for t, o, _ in match([t for t in truth.objects if not t.touches_border], m.objects):
            if o is None or t.height_mm < 10:
                continue
            thick += 1
            if "likely_thick" in o.flags:
                hits += 1
                assert o.estimated_height_mm == pytest.approx(t.height_mm, rel=0.1)
                assert any(f"--object-height {o.id}:" in w for w in m.warnings)
    # 14 of 15 (the miss: its outline covers only the wall), heights within 4 %
    assert thick >= 14
    assert hits >= 0.8 * thick


@pytest.mark.parametrize(
    ("seed", "category"),
    [
        (1000, "flat"),
        (1003, "tilt_mid"),
        (1001, "clutter"),
        (10002, "shadows"),
        (10004, "light_grey"),
        (10005, "tilt_steep"),
    ],
)
def test_flat_objects_are_not_called_thick(seed, category):
    photo, _truth, scene = _photo(seed, category)
    m = _measure(photo, scene)
    assert m.objects
    assert not [o.id for o in m.objects if "likely_thick" in o.flags]
    assert all(o.estimated_height_mm is None for o in m.objects)


def _with_border(image: np.ndarray, plane, obj, width_mm: float) -> np.ndarray:  # type: ignore[no-untyped-def]
    """``image`` with a dark border ``width_mm`` wide printed inside ``obj``'s outline."""
    res_mm = 0.05
    lo = obj.contour_mm.min(axis=0) - 1.0
    shape = tuple(np.ceil((obj.contour_mm.max(axis=0) + 1.0 - lo) / res_mm).astype(int)[::-1])
    grid = np.zeros(shape, np.uint8)
    poly = np.round((obj.contour_mm - lo) / res_mm * 16).astype(np.int32)
    cv2.fillPoly(grid, [poly], 1, cv2.LINE_8, shift=4)
    depth_mm = cv2.distanceTransform(grid, cv2.DIST_L2, 5) * res_mm
    x0, y0 = np.maximum(np.floor(obj.contour_px.min(axis=0)).astype(int) - 2, 0)
    x1, y1 = np.ceil(obj.contour_px.max(axis=0)).astype(int) + 2
    ys, xs = np.mgrid[y0:y1, x0:x1]
    ij = np.round((plane.to_plane(np.column_stack([xs.ravel(), ys.ravel()])) - lo) / res_mm)
    ij = np.clip(ij.astype(int), 0, np.array(shape[::-1]) - 1)
    band = depth_mm[ij[:, 1], ij[:, 0]].reshape(ys.shape)
    band = (band > 0) & (band < width_mm)
    out = image.copy()
    out[y0:y1, x0:x1][band] = (out[y0:y1, x0:x1][band] * 0.55).astype(np.uint8)
    return cv2.GaussianBlur(out, (0, 0), 0.7)


@pytest.mark.parametrize("seed", [1000, 1005])
@pytest.mark.parametrize("width_mm", [2.0, 3.0])
def test_a_printed_border_is_not_a_wall(seed, width_mm):
    # a border along the outline makes the near side look like a wall of some height (the
    # border's inner edge is parallel to the outline, as a wall's top edge would be); its
    # repeat on the far side gives it away
    photo, _truth, scene = _photo(seed, "flat")
    m = _measure(photo, scene)
    assert m.objects
    for o in m.objects:
        printed = _with_border(np.asarray(photo.pixels), m.plane, o, width_mm)
        assert estimate_thickness(printed, m.plane, o).height_mm is None


def _steps_for(d_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``_best_wall``'s input for band widths ``d_mm`` ``(n, K)``, all of them strong steps."""
    order = np.tile(np.arange(d_mm.shape[1]), (len(d_mm), 1))
    return order, np.ones(d_mm.shape), d_mm


def test_best_wall_reads_the_height_that_the_pinhole_law_explains():
    rng = np.random.default_rng(0)
    n, big_h, h = 40, 500.0, 20.0
    dist = np.linspace(180.0, 260.0, n)  # the near side's distances from the camera's foot
    d = np.column_stack([h * dist / (big_h - h), rng.uniform(0.5, 25.0, (n, 2))])
    wall = _best_wall(*_steps_for(d), dist, big_h, 0.3, np.full(n, 30.0))
    assert wall is not None
    assert wall.height_mm == pytest.approx(h, rel=0.01)
    assert wall.support > 0.9
    assert len(wall.rays) == n


@pytest.mark.parametrize("steps_per_ray", [3, 8])
def test_best_wall_sees_no_wall_in_scattered_steps(steps_per_ray):
    # texture: steps anywhere. With many per ray, some height meets most rays by chance (a
    # plain share of agreeing rays would call a wall); the support beyond chance stays low
    n, big_h = 40, 500.0
    dist = np.linspace(180.0, 260.0, n)
    shares = []
    for seed in range(10):
        d = np.random.default_rng(seed).uniform(0.5, 25.0, (n, steps_per_ray))
        wall = _best_wall(*_steps_for(d), dist, big_h, 0.3, np.full(n, 30.0))
        assert wall is None or wall.support < _MIN_SUPPORT
        shares.append(0.0 if wall is None else len(wall.rays) / n)
    if steps_per_ray == 8:
        assert max(shares) > _MIN_SUPPORT


def test_height_above_the_camera_is_refused():
    photo, _truth, scene = _photo(SEEDS[0])
    with pytest.raises(photoruler.PhotorulerError, match="not below the camera"):
        _measure(photo, scene, object_height_mm=5000.0)


def test_a_height_for_an_object_the_photo_lacks_is_said_not_used():
    photo, _truth, scene = _photo(SEEDS[0])
    plain = _measure(photo, scene)
    first = plain.objects[0].id
    absent = max(o.id for o in plain.objects) + 7
    m = _measure(photo, scene, object_height_mm={first: 10.0, absent: 5.0})
    (said,) = [w for w in m.warnings if w.startswith("--object-height")]
    assert f"object {absent}, which this photo does not have" in said and "not used" in said
    assert next(o for o in m.objects if o.id == first).height_mm == 10.0  # the rest is used
    assert not any(w.startswith("--object-height") for w in plain.warnings)


def test_footprint_is_smaller_than_the_outline_everywhere():
    photo, _truth, scene = _photo(1004)
    plain = _measure(photo, scene)
    m = _measure(photo, scene, object_height_mm=20.0)
    for a, b in zip(plain.objects, m.objects, strict=True):
        assert b.area_mm2 < a.area_mm2
        assert np.isfinite(b.contour_mm).all()


def _inside_whole_mask(outline_px, pts_px, margin_px):  # type: ignore[no-untyped-def]
    """``_inside`` as it was first written: the outline's whole mask, eroded."""
    lo = np.floor(outline_px.min(axis=0)).astype(int) - 2
    hi = np.ceil(outline_px.max(axis=0)).astype(int) + 2
    mask = np.zeros((hi[1] - lo[1] + 1, hi[0] - lo[0] + 1), np.uint8)
    cv2.fillPoly(mask, [np.round((outline_px - lo) * 16).astype(np.int32)], 1, cv2.LINE_8, shift=4)
    r = max(1, round(margin_px))
    mask = cv2.erode(mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
    ij = np.round(pts_px - lo).astype(int)
    ok = (ij >= 0).all(axis=-1) & (ij < mask.shape[::-1]).all(axis=-1)
    out = np.zeros(pts_px.shape[:-1], bool)
    out[ok] = mask[ij[..., 1][ok], ij[..., 0][ok]] > 0
    return out


def test_inside_erodes_a_window_with_the_whole_masks_answer() -> None:
    # star-shaped outlines and point clouds around them, some reaching past the mask's box
    rng = np.random.default_rng(3)
    for _ in range(300):
        n = int(rng.integers(3, 120))
        ang = np.sort(rng.uniform(0, 2 * np.pi, n))
        rad = rng.uniform(5, 300) * rng.uniform(0.5, 1.0, n)
        c = rng.uniform(-20, 2000, 2)
        outline = np.stack([c[0] + rad * np.cos(ang), c[1] + rad * np.sin(ang)], axis=1)
        pts = c + rng.normal(0, rng.uniform(5, 400), (int(rng.integers(1, 40)), 50, 2))
        margin = float(rng.choice([0.4, 3.0, 5.0]))
        got = _inside(outline, pts, margin)
        assert np.array_equal(got, _inside_whole_mask(outline, pts, margin))


def test_channel_max_median_and_rays_match_numpy_to_the_bit() -> None:
    rng = np.random.default_rng(4)
    q, u, t = rng.normal(0, 300, (7, 2)), rng.normal(0, 1, (7, 2)), np.arange(-3, 40) * 0.37
    assert np.array_equal(_rays(q, u, t), q[:, None, :] + t[None, :, None] * u[:, None, :])
    score = np.where(rng.random((3, 20, 30)) < 0.3, rng.random((3, 20, 30)), 0.0)
    score[1, 0, :5] = score[0, 0, :5]  # ties go to the first channel, as argmax's
    best, chan = _channel_max(score.astype(np.float32))
    assert np.array_equal(chan, np.argmax(score.astype(np.float32), axis=0))
    assert np.array_equal(best, score.astype(np.float32).max(axis=0))
    for n in range(1, 12):
        v = rng.normal(0, 1, n)
        assert _median(v) == float(np.median(v))


def _best_wall_every_candidate(order, val, d_mm, dist, big_h, tol_mm, span_mm):  # type: ignore[no-untyped-def]
    """``_best_wall``'s choice as it was first written: every candidate's strength summed."""
    found = val > 0.25
    d = np.where(found, d_mm, np.nan)
    heights = big_h * d / (dist[:, None] + d)
    cand = heights[found]
    cand = cand[cand >= 3.0]
    if len(cand) == 0:
        return None
    pred = cand[:, None] * dist[None, :] / (big_h - cand[:, None])
    tol = np.maximum(0.1 * pred, tol_mm)
    hit = np.abs(d[None, :, :] - pred[:, :, None]) <= tol[:, :, None]
    ray_hit = hit.any(axis=2)
    span = np.maximum(span_mm, 1e-6)
    chance = np.minimum(1.0, found.sum(axis=1)[None, :] * 2.0 * tol / span[None, :]).mean(axis=1)
    support = (ray_hit.mean(axis=1) - chance) / np.maximum(1.0 - chance, 1e-6)
    m, n, nk = hit.shape
    agreeing = np.where(hit.reshape(m, n * nk), val.reshape(1, n * nk), 0.0)
    strength = agreeing.sum(axis=1) / (val.size * val.max())
    b = int(np.argmax(support + 1e-3 * strength))
    rays = np.nonzero(ray_hit[b])[0]
    k = np.argmax(hit[b][rays], axis=1)
    return _median(heights[rays, k]), float(support[b]), rays, order[rays, k]


def test_best_wall_sums_strength_where_it_can_decide_with_every_candidates_answer() -> None:
    # few distinct widths and scores: many candidates tie on support, strength decides
    rng = np.random.default_rng(6)
    for _ in range(300):
        n, nk = int(rng.integers(6, 60)), int(rng.integers(1, 4))
        dist = rng.uniform(100.0, 400.0, n)
        d = rng.choice(rng.uniform(0.5, 25.0, int(rng.integers(1, 6))), (n, nk))
        val = rng.choice([0.1, 0.3, 0.5, 0.5, 1.0], (n, nk))
        order = rng.integers(0, 200, (n, nk))
        args = (order, val, d, dist, 500.0, float(rng.uniform(0.1, 1.0)), rng.uniform(5, 40, n))
        got, want = _best_wall(*args), _best_wall_every_candidate(*args)
        if want is None:
            assert got is None
            continue
        assert got is not None
        assert (got.height_mm, got.support) == want[:2]
        assert np.array_equal(got.rays, want[2]) and np.array_equal(got.steps, want[3])


def test_the_planes_mapping_is_the_plain_homography_formula_to_the_bit() -> None:
    """The rays go through plane.to_image, whose apply_homography divides axis by axis for
    speed: the same sums as the plain broadcast formula, bit for bit (lens or none)."""
    photo, _truth, scene = _photo(SEEDS[0])
    plane = _measure(photo, scene).plane
    lens = CameraModel(3000.0, (2000.0, 1500.0), "profile", distortion=(0.05, -0.02, 0, 0, 0))
    pts = np.random.default_rng(7).normal(0, 200, (9 * 31, 2))
    h = plane.plane_to_image
    hom = pts @ h[:, :2].T + h[:, 2]
    plain = hom[:, :2] / hom[:, 2:3]
    assert np.array_equal(plane.to_image(pts), plain)
    assert np.array_equal(replace(plane, camera=lens).to_image(pts), lens.distort(plain))
