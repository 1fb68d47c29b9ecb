"""Corner refinement: synthetic accuracy against exact truth, every method runs, real photos."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from corners import synthetic_case
from photoruler.errors import ConfigError
from photoruler.markers import (
    _LOCK_MIN_PX,
    _fit_sides,
    _marker_cells,
    _pooled_locking,
    _row_medians,
    detect_markers,
    edge_residual_px,
    fit_line,
    refine_corners_by_edges,
    refine_corners_by_model,
    undo_edge_shrink,
)
from photoruler.types import MarkerDetection
from realdata import PHOTOS, evaluate, interval_check

SEEDS = (0, 1)


def _errors(method: str, category: str, seed: int) -> tuple[np.ndarray, float]:
    """Per-corner error (px) and relative side error of the scene's marker."""
    case = synthetic_case(seed, category)
    dets = [
        d
        for d in detect_markers(case.image, dictionary=case.dictionary, refinement=method)
        if d.id == case.marker_id
    ]
    assert dets, f"{method} found no marker in {category}/{seed}"
    c = dets[0].corners_px
    side = float(np.mean(np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1)))
    return np.linalg.norm(c - case.corners_px, axis=1), side / case.side_px - 1.0


@pytest.mark.parametrize("category", ["flat", "tilt_steep", "small_marker"])
@pytest.mark.parametrize("seed", SEEDS)
def test_edges_corners_are_within_hundredths_of_a_pixel(category: str, seed: int) -> None:
    # 65-300 px markers: the edge-line fit is at 0.005-0.03 px; OpenCV's methods at 0.6 px
    err, bias = _errors("edges", category, seed)
    assert err.mean() < 0.03
    assert err.max() < 0.06
    assert abs(bias) < 0.001
    none_err, _ = _errors("none", category, seed)
    assert err.mean() < 0.2 * none_err.mean()


@pytest.mark.parametrize("category", ["tiny", "tiny_blur"])
@pytest.mark.parametrize("seed", SEEDS)
def test_small_jpeg_markers(category: str, seed: int) -> None:
    # 22-32 px markers, JPEG: edges within a tenth of a pixel, the model fit within 0.05 px
    edges, edges_bias = _errors("edges", category, seed)
    model, model_bias = _errors("model", category, seed)
    none, none_bias = _errors("none", category, seed)
    assert edges.mean() < 0.15 and abs(edges_bias) < 0.008
    assert model.mean() < 0.04 and abs(model_bias) < 0.001
    assert edges.mean() < 0.5 * none.mean()
    assert abs(edges_bias) < abs(none_bias)


@pytest.mark.parametrize("method", ["none", "subpix", "contour", "apriltag", "edges", "model"])
def test_every_method_runs(method: str) -> None:
    case = synthetic_case(0, "small_marker")
    dets = detect_markers(case.image, dictionary=case.dictionary, refinement=method)
    assert [d.id for d in dets] == [case.marker_id]
    assert dets[0].refinement == method
    assert np.abs(dets[0].corners_px - case.corners_px).max() < 1.5


def _warped_marker(side_px: float, seed: int, *, blur: float = 0.7, inverted: bool = False):  # type: ignore[no-untyped-def]
    """A DICT_4X4_50 marker of about ``side_px`` on white, with its exact corners."""
    rng = np.random.default_rng(seed)
    k = 16
    n = 6
    big = cv2.aruco.generateImageMarker(
        cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), 3, n * k, borderBits=1
    )
    canvas = np.full(((n + 4) * k, (n + 4) * k), 255, np.uint8)
    canvas[2 * k : (n + 2) * k, 2 * k : (n + 2) * k] = big
    if inverted:
        canvas = 255 - canvas
    src = np.array(
        [[2 * k, 2 * k], [(n + 2) * k, 2 * k], [(n + 2) * k, (n + 2) * k], [2 * k, (n + 2) * k]]
    )
    c = 40.0 + side_px / 2
    ang = rng.uniform(0, 2 * np.pi)
    square = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * side_px / 2
    rot = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    dst = c + square @ rot.T + rng.uniform(-0.08, 0.08, (4, 2)) * side_px
    # rendered 8x larger and area-averaged down; pixel-centre convention at both scales
    ss = 8
    big_dst = (dst + 0.5) * ss - 0.5
    h = cv2.getPerspectiveTransform((src - 0.5).astype(np.float32), big_dst.astype(np.float32))
    size = int(2 * c)
    fine = cv2.warpPerspective(
        canvas.astype(np.float32),
        h,
        (size * ss, size * ss),
        flags=cv2.INTER_LINEAR,
        borderValue=255.0 if not inverted else 0.0,
    )
    hi = cv2.resize(fine, (size, size), interpolation=cv2.INTER_AREA)
    img = np.asarray(cv2.GaussianBlur(40 + hi * (180 / 255), (0, 0), blur))
    img = img + rng.normal(0, 1.5, img.shape)
    return np.clip(img, 0, 255).astype(np.float32), dst


@pytest.mark.parametrize("side_px", [10.0, 14.0, 24.0])
@pytest.mark.parametrize("inverted", [False, True])
def test_model_fit_recovers_corners_of_a_rendered_marker(side_px: float, inverted: bool) -> None:
    img, truth = _warped_marker(side_px, int(side_px), inverted=inverted)
    start = truth + np.random.default_rng(1).uniform(-0.4, 0.4, (4, 2))
    cells = _marker_cells("DICT_4X4_50", 3)
    assert cells is not None and cells.shape == (6, 6)
    got = refine_corners_by_model(img, start, cells)
    assert got is not None
    # the rendering's own resampling limits the truth to a few hundredths of a pixel
    assert np.linalg.norm(got - truth, axis=1).max() < 0.06


def test_refinement_gives_up_on_a_blank_image() -> None:
    blank = np.full((80, 80), 128, np.float32)
    corners = np.array([[20.0, 20.0], [60.0, 20.0], [60.0, 60.0], [20.0, 60.0]])
    assert refine_corners_by_edges(blank, corners) is None
    cells = _marker_cells("DICT_4X4_50", 0)
    assert cells is not None
    assert refine_corners_by_model(blank, corners, cells) is None
    sigma, n = edge_residual_px(blank.astype(np.uint8), corners)
    assert n == 0 and sigma == 0.5


def _locked_side(
    y0: float, deg: float, rng: np.random.Generator, amp: float
) -> tuple[np.ndarray, np.ndarray]:
    """Edge points of a near-horizontal side, measured with pixel locking of ``amp`` px."""
    x = np.arange(0.0, 30.0, 0.5)
    y = y0 + x * np.tan(np.radians(deg))
    measured = y - amp * np.sin(2 * np.pi * (y + 0.5)) + rng.normal(0, 0.02, len(x))
    return np.stack([x, measured], axis=1), np.stack([x, y], axis=1)


@pytest.mark.parametrize("amp", [0.0, 0.12])
def test_pixel_locking_is_fitted_and_taken_off(amp: float) -> None:
    # sides at 1-9° give the locking error; sides at 1° (half a pixel row) are corrected
    rng = np.random.default_rng(0)
    down = np.array([0.0, 1.0])
    samples = [
        (
            [_locked_side(rng.uniform(0, 50), rng.uniform(1, 9), rng, amp)[0] for _ in range(4)],
            [down] * 4,
        )
        for _ in range(6)
    ]
    nodes = _pooled_locking(samples)
    assert nodes is not None  # the error, recovered from the sides' scatter alone
    if amp < _LOCK_MIN_PX:
        # an unlocked photo is left alone: what is fitted stays well under the threshold
        assert np.abs(nodes).max() < 0.5 * _LOCK_MIN_PX
        return
    phase = np.arange(1, len(nodes) + 1) / (2 * (len(nodes) + 1))
    assert np.abs(nodes + amp * np.sin(2 * np.pi * phase)).max() < 0.01
    plain, corrected = [], []
    for y0 in np.arange(100.05, 101.0, 0.1):
        measured, true = _locked_side(y0, 1.0, rng, amp)
        for fit, errors in (
            (fit_line(measured), plain),
            (_fit_sides([measured], [down], nodes)[0], corrected),
        ):
            assert fit is not None
            c, d, _ = fit
            ends = c[1] + (true[[0, -1], 0] - c[0]) * d[1] / d[0]
            errors.append(np.abs(ends - true[[0, -1], 1]).max())
    assert min(plain) > 0.1  # the plain line fit is off by a tenth of a pixel or more
    assert max(corrected) < 0.03


def _sharp_board(seed: int, steepness: float) -> tuple[np.ndarray, dict[int, np.ndarray]]:
    """3x3 DICT_6X6_250 markers of 24 px within 4° of the pixel axes, box-sampled, nearly
    unblurred, then through an S-shaped tone curve of ``steepness`` (0: linear): the
    curve makes the one partly covered pixel of each edge nearly black or white, i.e.
    pixel locking. Returns the image and the exact corners by id."""
    from scipy.special import ndtr

    rng = np.random.default_rng(seed)
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_6X6_250)
    ss, size = 8, 220
    fine = np.full((size * ss, size * ss), 255, np.float32)
    truth = {}
    src = np.array([[0, 0], [128, 0], [128, 128], [0, 128]], np.float32) - 0.5
    square = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * 12.0
    for k in range(9):
        marker = cv2.aruco.generateImageMarker(dictionary, k, 128, borderBits=1)
        centre = np.array([40 + 60 * (k % 3), 40 + 60 * (k // 3)]) + rng.uniform(-3, 3, 2)
        a = np.radians(rng.uniform(-4, 4))
        rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        truth[k] = centre + square @ rot.T + rng.uniform(-0.3, 0.3, (4, 2))
        h = cv2.getPerspectiveTransform(src, ((truth[k] + 0.5) * ss - 0.5).astype(np.float32))
        warped = cv2.warpPerspective(
            marker.astype(np.float32), h, (size * ss, size * ss), borderValue=-1.0
        )
        fine = np.where(warped >= 0, warped, fine)
    img = cv2.GaussianBlur(
        cv2.resize(fine, (size, size), interpolation=cv2.INTER_AREA), (0, 0), 0.35
    )
    img = img / 255.0 if steepness == 0 else ndtr(steepness * (img / 255.0 - 0.5))
    img = 40 + 170 * img + rng.normal(0, 1.0, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8), truth


@pytest.mark.parametrize("steepness", [0.0, 8.0])
def test_pixel_locking_correction_on_a_sharp_board(steepness: float, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    # measured: 0.15 px either way without locking; with it 0.28 px plain, 0.15 px corrected
    import photoruler.markers as markers

    def mean_error() -> float:
        errors = []
        for seed in (0, 1):
            img, truth = _sharp_board(seed, steepness)
            dets = detect_markers(img, dictionary="DICT_6X6_250")
            assert sorted(d.id for d in dets) == list(range(9))
            errors += [np.linalg.norm(d.corners_px - truth[d.id], axis=1).mean() for d in dets]
        return float(np.mean(errors))

    corrected = mean_error()
    monkeypatch.setattr(markers, "_LOCK_MIN_PX", np.inf)
    plain = mean_error()
    if steepness == 0.0:
        assert corrected == plain  # no locking found, nothing changed
    else:
        assert plain > 0.25 and corrected < 0.65 * plain


@pytest.mark.parametrize("name", [p.name for p in PHOTOS])
def test_real_photo_edges_beat_plain_opencv(real_root, name: str) -> None:  # type: ignore[no-untyped-def]
    # img_02 (24 px markers within a few degrees of the pixel axes, sharp JPEG) needs the
    # pixel-locking correction: 11.8 % without it, 3.0 % with it, against 10.5 % for "none"
    photo = next(p for p in PHOTOS if p.name == name)
    edges = evaluate(photo, real_root, "edges")
    none = evaluate(photo, real_root, "none")
    assert edges.found == none.found
    e, n = np.median(edges.all_errors), np.median(none.all_errors)
    assert e < n, f"{name}: edges {100 * e:.2f} % vs none {100 * n:.2f} %"


def test_real_photos_with_large_markers_within_half_a_percent(real_root) -> None:  # type: ignore[no-untyped-def]
    for photo in PHOTOS:
        if photo.name.startswith("halcon"):  # 80 px markers, sharp industrial camera
            e = np.median(evaluate(photo, real_root, "edges").all_errors)
            assert e <= 0.005, f"{photo.name}: {100 * e:.2f} %"  # measured 0.37 and 0.30 %


def test_large_photo_is_searched_one_halving_further_down_with_the_same_corners(monkeypatch):
    """On a large photo whose marker is wide, the marker is found on a copy a quarter of the
    usual search size, and its refined corners agree with the usual search's."""
    import photoruler.markers as mk
    from photoruler.imaging import Pyramid
    from photoruler.synth import random_scene, render

    scene = random_scene(501, "flat", image_size_px=(4000, 3000))
    image, truth = render(scene, supersample=1)
    ref = truth.markers[0]
    pyr = Pyramid(image)
    det = mk._detector(ref.dictionary, inverted=False, refinement="none")
    found = mk._coarse_search(det, pyr, None)
    assert found is not None and found[2] == pytest.approx(4.0)  # taken from the quarter copy
    coarse = detect_markers(pyr, dictionary=ref.dictionary)
    monkeypatch.setattr(mk, "COARSE_MIN_SIDE_PX", 1e9)  # never good enough: the usual search
    usual = detect_markers(Pyramid(image), dictionary=ref.dictionary)
    assert [d.id for d in coarse] == [d.id for d in usual]
    for a, b in zip(coarse, usual, strict=True):
        assert np.max(np.abs(a.corners_px - b.corners_px)) < 0.01
    got = next(d for d in coarse if d.id == ref.id)
    assert np.max(np.linalg.norm(got.corners_px - ref.corners_px, axis=1)) < 0.1


def test_markers_too_small_one_halving_further_down_are_searched_as_usual():
    import photoruler.markers as mk
    from photoruler.imaging import Pyramid
    from photoruler.synth import random_scene, render

    scene = random_scene(3, "small_marker", image_size_px=(3840, 2160))  # a 74 px marker
    image, truth = render(scene, supersample=1)
    ref = truth.markers[0]
    det = mk._detector(ref.dictionary, inverted=False, refinement="none")
    found = mk._coarse_search(det, Pyramid(image), None)
    assert found is None or not found.stands
    dets = detect_markers(image, dictionary=ref.dictionary)
    assert ref.id in [d.id for d in dets]


def test_where_the_coarse_finds_do_not_stand_only_smaller_markers_are_searched_for(monkeypatch):
    """A 12 MP photo whose marker is 45 px wide on the coarse copy (under COARSE_MIN_SIDE_PX):
    one halving up, the search with OpenCV's small thresholding windows finds the marker
    with the same corners as its full set of windows, in about half the time, and a marker
    five times smaller beside it, which the coarse copy cannot see."""
    import dataclasses

    import photoruler.markers as mk
    from photoruler.imaging import Pyramid
    from photoruler.synth import random_scene, render
    from photoruler.synth.scene import SceneMarker

    scene = random_scene(501, "tilt_mid", image_size_px=(4000, 3000))
    big = scene.markers[0]
    small = SceneMarker(
        dictionary=big.dictionary,
        id=(big.id + 1) % 50,
        size_mm=big.size_mm / 5,
        tl_mm=(big.tl_mm[0] + big.size_mm + 10, big.tl_mm[1]),
    )
    image, truth = render(dataclasses.replace(scene, markers=(big, small)), supersample=1)
    det = mk._detector(big.dictionary, inverted=False, refinement="none")
    coarse = mk._coarse_search(det, Pyramid(image), None)
    assert coarse is not None and not coarse.stands
    assert [int(i) for i in coarse.ids.ravel()] == [big.id]  # the small one is out of its reach
    got = detect_markers(Pyramid(image), dictionary=big.dictionary)
    # searched in crops around what the coarse copy saw: a small share of the copy, and
    # exactly what the search of the whole copy finds
    small_copy, f = mk._scaled(Pyramid(image))
    boxes = mk._fine_boxes(mk._fine_squares(coarse, coarse.factor / f), small_copy.shape)
    assert 0 < sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in boxes) < 0.1 * small_copy.size
    with monkeypatch.context() as m:
        m.setattr(mk, "_FINE_MAX_SQUARES", -1)  # the whole copy
        whole = detect_markers(Pyramid(image), dictionary=big.dictionary)
    assert [(d.id, d.corners_px.tolist()) for d in got] == [
        (d.id, d.corners_px.tolist()) for d in whole
    ]
    monkeypatch.setattr(mk, "_FINE_WINDOWS_PX", (3, 23))  # OpenCV's own windows
    full = detect_markers(Pyramid(image), dictionary=big.dictionary)
    assert [d.id for d in got] == [d.id for d in full] == sorted([big.id, small.id])
    for a, b in zip(got, full, strict=True):
        assert np.max(np.abs(a.corners_px - b.corners_px)) < 0.01
    for d in got:
        true = next(t for t in truth.markers if t.id == d.id).corners_px
        assert np.max(np.linalg.norm(d.corners_px - true, axis=1)) < 0.15


def test_a_coarse_find_the_fine_search_lacks_is_kept_once():
    from photoruler.markers import _merged

    sq = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [0.0, 100.0]])
    coarse = [(3, sq + 0.8), (5, sq + 500.0)]
    fine = [(3, sq), (3, sq + 1000.0)]  # id 3 twice (two prints of one marker), 5 not found
    got = _merged(fine, coarse)
    assert [i for i, _ in got] == [3, 3, 5]  # the coarse 3 is the fine one beside it
    assert np.array_equal(got[2][1], sq + 500.0)


def test_a_named_marker_missing_from_the_coarse_search_is_searched_for_as_usual():
    """A marker 12x smaller than the one beside it is below the coarse copy's reach: it is
    not reported by default (see COARSE_MIN_SIDE_PX), but found when it is the one asked for
    (``--marker-id``)."""
    import dataclasses

    from photoruler.imaging import Pyramid
    from photoruler.synth import random_scene, render
    from photoruler.synth.scene import SceneMarker

    scene = random_scene(501, "flat", image_size_px=(4000, 3000))
    big = scene.markers[0]
    tiny = SceneMarker(
        dictionary=big.dictionary,
        id=(big.id + 1) % 50,
        size_mm=4.0,
        tl_mm=(big.tl_mm[0] + big.size_mm + 15, big.tl_mm[1]),
    )
    image, _ = render(dataclasses.replace(scene, markers=(big, tiny)), supersample=1)
    default = [d.id for d in detect_markers(Pyramid(image), dictionary=big.dictionary)]
    asked = detect_markers(Pyramid(image), dictionary=big.dictionary, require_ids=[tiny.id])
    assert default == [big.id]
    assert sorted(d.id for d in asked) == sorted([big.id, tiny.id])


def test_row_medians_are_numpys_to_the_bit() -> None:
    rng = np.random.default_rng(2)
    for n in range(1, 25):  # odd and even rows, repeated values
        a = np.round(rng.normal(100, 40, (30, n)))
        assert np.array_equal(_row_medians(a), np.median(a, axis=1))


@pytest.mark.parametrize("category", ["flat", "tilt_steep", "tiny"])
def test_edge_fit_reads_only_the_converted_window(category: str, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """The edge fit converts only its profiles' reach around a marker to float: from start
    corners anywhere within the move it allows, it gives the corners of the whole region."""
    import photoruler.markers as mk

    case = synthetic_case(SEEDS[0], category)
    rng = np.random.default_rng(1)
    truth = case.corners_px
    starts = [truth + rng.uniform(-1, 1, (4, 2)) * mk._max_move_px(truth) * f for f in (0.3, 0.7)]
    found = [(case.marker_id, s) for s in starts]
    windowed = mk._refine_ours(case.image, found, case.dictionary, "edges")
    monkeypatch.setattr(mk, "_edges_reach_px", lambda pts, refinement: None)
    whole = mk._refine_ours(case.image, found, case.dictionary, "edges")
    for (a, method_a, res_a, pts_a, lock_a), (b, method_b, res_b, pts_b, lock_b) in zip(
        windowed, whole, strict=True
    ):
        assert method_a == method_b and res_a == res_b and lock_a == lock_b
        assert (a is None) == (b is None) and (a is None or np.array_equal(a, b))
        assert len(pts_a) == len(pts_b) and all(
            np.array_equal(p, q) for p, q in zip(pts_a, pts_b, strict=True)
        )


@pytest.mark.parametrize(("seed", "locked"), [(1014, True), (1018, False)])
def test_a_marker_says_how_much_locking_its_corners_keep(seed: int, locked: bool) -> None:
    """small_marker 1014's marker has sides within 0.4 degrees of the pixel columns; 1018's
    lies 43 degrees off the axes, where the crossings sample every phase and average it out."""
    from photoruler.synth import random_scene, render

    scene = random_scene(seed, "small_marker")
    image, _ = render(scene)
    (ref,) = detect_markers(image, dictionary=scene.markers[0].dictionary)
    if not locked:
        assert ref.locking_px is None
        return
    # weaker than the threshold for taking it off, yet twice the usual corner noise
    assert ref.locking_px is not None and 0.04 < ref.locking_px < _LOCK_MIN_PX


def test_a_negative_locking_is_refused() -> None:
    with pytest.raises(ConfigError, match="locking_px"):
        MarkerDetection(
            id=0, dictionary="DICT_5X5_50", corners_px=np.zeros((4, 2)), locking_px=-0.1
        )


def test_real_photo_whose_marker_keeps_the_locking_has_honest_error_bars(real_root) -> None:  # type: ignore[no-untyped-def]
    """singlemarkersoriginal (iPhone, 35-44 px markers, 19 of 24 sides near a pixel axis):
    its 0.09 px of locking is too weak to take off (taking it off made its sides worse, 2.8
    to 4.3 %), and the distances to the other five markers lay 6 standard errors out with
    the 0.02 px corner noise its residuals gave; with the locking as the noise, all inside."""
    photo = next(p for p in PHOTOS if p.name == "singlemarkersoriginal")
    check = interval_check(photo, real_root)
    assert len(check.z) == 5 and check.inside == 5


@pytest.mark.parametrize("tone", [None, "srgb"])
def test_a_markers_cells_show_how_far_its_dark_squares_shrink(tone: str | None) -> None:
    """flat 1002 (blur 1.1 px): rendered as a camera does (light blurred, then encoded), the
    marker's black square reads 0.8 % small, and its border, one module wide, measures that
    shrink: the size error it predicts is the true one to 0.1 %, and the corrected marker is
    within 0.05 % of its true size; without the tone curve both are nil and nothing moves."""
    from dataclasses import replace

    from edge_response import photo_shrink
    from photoruler.synth import random_scene, render

    scene = replace(random_scene(1002, "flat"), tone_curve=tone)
    image, truth = render(scene)
    t = truth.markers[0].corners_px
    side_t = np.linalg.norm(np.roll(t, -1, 0) - t, axis=1).mean()
    d_px, predicted_pct, (det,), (fixed,) = photo_shrink(image, scene.markers[0].dictionary)
    true_pct = 100.0 * (det.side_px / side_t - 1)
    if tone is None:
        assert abs(d_px) < 0.02 and abs(true_pct) < 0.02
        assert fixed is det and fixed.edge_shift_px == 0.0
    else:
        assert true_pct < -0.5
        assert predicted_pct == pytest.approx(true_pct, abs=0.1)
        assert fixed.edge_shift_px == pytest.approx(d_px)
        assert 100.0 * abs(fixed.side_px / side_t - 1) < 0.05
        # every corner moves out, along its diagonal
        centre = det.corners_px.mean(axis=0)
        grown = np.linalg.norm(fixed.corners_px - centre, axis=1)
        assert np.all(grown > np.linalg.norm(det.corners_px - centre, axis=1))


def test_a_white_on_black_marker_measures_the_shrink_with_its_sign() -> None:
    """The same toned photo with its levels inverted: the marker is white on black, and its
    white border is what shrinks (dark areas grow: the shrink is negative), by as much as the
    black one did; its sides still move out, and it reads its true size."""
    from dataclasses import replace

    from photoruler.synth import random_scene, render

    scene = replace(random_scene(1002, "flat"), tone_curve="srgb")
    image, truth = render(scene)
    dictionary = scene.markers[0].dictionary
    t = truth.markers[0].corners_px
    side_t = np.linalg.norm(np.roll(t, -1, 0) - t, axis=1).mean()
    (black,) = detect_markers(image, dictionary=dictionary)
    _, normal = undo_edge_shrink(image, [black])
    inverse = 255 - image
    (white,) = detect_markers(inverse, dictionary=dictionary, inverted=True)
    (fixed,), shrink = undo_edge_shrink(inverse, [white])
    assert normal is not None and shrink is not None and shrink.applied
    assert shrink.shrink_px == pytest.approx(-normal.shrink_px, abs=0.02)
    assert fixed.edge_shift_px == pytest.approx(-shrink.shrink_px)
    assert 100.0 * abs(fixed.side_px / side_t - 1) < 0.05


def test_opencvs_corners_are_not_moved_by_the_shrink() -> None:
    """The correction is for photoruler's own corners; OpenCV's keep their bias (they are
    compared, as they are, in benchmarks/corners.py and real_photos.py)."""
    from dataclasses import replace

    from photoruler.synth import random_scene, render

    scene = replace(random_scene(1002, "flat"), tone_curve="srgb")
    image, _ = render(scene)
    dets = detect_markers(image, dictionary=scene.markers[0].dictionary, refinement="subpix")
    out, shrink = undo_edge_shrink(image, dets)
    assert shrink is None and out == dets


def test_the_model_fits_corners_are_corrected_from_where_they_lie() -> None:
    """The model fit's corners do not lie on the outer edges' 50 % crossings, as the edge
    fit's do: the border measures the shrink all the same (its outer crossings' offset from
    the corners taken in), and the corrected marker reads its true size to 0.1 % (taking the
    corners as crossings would overshoot, +0.5 % here)."""
    from dataclasses import replace

    from photoruler.synth import random_scene, render

    scene = replace(random_scene(1002, "flat"), tone_curve="srgb")
    image, truth = render(scene)
    t = truth.markers[0].corners_px
    side_t = np.linalg.norm(np.roll(t, -1, 0) - t, axis=1).mean()
    dictionary = scene.markers[0].dictionary
    (edges,) = detect_markers(image, dictionary=dictionary)
    (model,) = detect_markers(image, dictionary=dictionary, refinement="model")
    (_,), by_edges = undo_edge_shrink(image, [edges])
    (fixed,), by_model = undo_edge_shrink(image, [model])
    assert by_edges is not None and by_model is not None and by_model.applied
    assert by_model.shrink_px == pytest.approx(by_edges.shrink_px, abs=0.05)
    assert 100.0 * abs(fixed.side_px / side_t - 1) < 0.1


def test_a_marker_beyond_the_measured_ones_is_moved_by_its_own_polarity() -> None:
    """Only the 8 largest markers measure the shrink; the others are moved by it, outwards
    where their border is black and inwards where it is white (their border against the
    quiet zone, sampled at mid-border)."""
    from dataclasses import replace

    from photoruler.markers import _polarity
    from photoruler.synth import random_scene, render

    scene = replace(random_scene(1002, "flat"), tone_curve="srgb")
    image, _ = render(scene)
    (det,) = detect_markers(image, dictionary=scene.markers[0].dictionary)
    n = 7  # DICT_5X5_50 with its border
    assert _polarity(image, det.corners_px, n) == 1.0
    assert _polarity(255 - image, det.corners_px, n) == -1.0
    assert _polarity(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), det.corners_px, n) == 1.0


@pytest.mark.parametrize(
    "seed, category", [(1007, "clutter"), (1002, "flat"), (1000, "small_marker")]
)
def test_every_white_cell_beside_the_border_is_measured(seed: int, category: str) -> None:
    """Each side's white cells next to the border are found through the marker turned to put
    that side on top (clutter 1007's marker has one such cell on top and four on its other
    sides): the border's shrink is the true one (half the detected side's shortfall) to
    0.03 px, with a standard error under 0.03 px."""
    from dataclasses import replace

    from photoruler.markers import _marker_cells, border_shrink_px
    from photoruler.synth import random_scene, render

    scene = replace(random_scene(seed, category), tone_curve="srgb")
    image, truth = render(scene)
    (det,) = detect_markers(image, dictionary=scene.markers[0].dictionary)
    cells = _marker_cells(det.dictionary, det.id)
    assert cells is not None
    t = truth.markers[0].corners_px
    true_px = (np.linalg.norm(np.roll(t, -1, 0) - t, axis=1).mean() - det.side_px) / 2.0
    got = border_shrink_px(image, det.corners_px, cells)
    assert got is not None and true_px > 0.2
    assert got.shrink_px == pytest.approx(true_px, abs=0.03)
    assert got.sigma_px < 0.03
