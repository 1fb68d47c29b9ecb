"""Analytic checks of the plane geometry helpers."""

from __future__ import annotations

import numpy as np
import pytest

from photoruler.geometry import (
    feret_diameters,
    min_area_rect,
    parallax_growth,
    polygon_area,
    project_from_height,
    raise_to_plane,
    rect_along,
    rect_corners,
    rival_rect,
)
from photoruler.types import apply_homography


def _rect(length, w, a_deg, c=(0.0, 0.0)):
    return rect_corners(np.array(c), length, w, a_deg)


@pytest.mark.parametrize("angle", [0.0, 12.5, 45.0, 89.0, 90.0, 135.0, 179.0])
def test_min_area_rect_recovers_rectangle(angle):
    pts = _rect(120.0, 40.0, angle, (10.0, -5.0))
    c, length, width, a = min_area_rect(pts)
    assert length == pytest.approx(120.0, abs=1e-9)
    assert width == pytest.approx(40.0, abs=1e-9)
    assert np.allclose(c, [10.0, -5.0])
    assert 0.0 <= a < 180.0
    assert min(abs(a - angle % 180.0), 180.0 - abs(a - angle % 180.0)) < 1e-6


def test_circle_measures():
    t = np.linspace(0, 2 * np.pi, 4000, endpoint=False)
    pts = np.stack([12.0 * np.cos(t), 12.0 * np.sin(t)], axis=1)
    _, length, width, _ = min_area_rect(pts)
    assert length == pytest.approx(24.0, rel=1e-5)
    assert width == pytest.approx(24.0, rel=1e-5)
    fmax, fmin = feret_diameters(pts)
    assert fmax == pytest.approx(24.0, rel=1e-5)
    assert fmin == pytest.approx(24.0, rel=1e-5)
    assert polygon_area(pts) == pytest.approx(np.pi * 144.0, rel=1e-5)


def _noisy_outline(kind, rng, sigma=0.1):
    """An outline sampled every ~1.8 units with Gaussian noise, as the segmenter returns one."""
    if kind == "rect":
        c = _rect(60.0, 30.0, 23.0)
        out = []
        for a, b in zip(c, np.roll(c, -1, axis=0), strict=True):
            n = int(np.linalg.norm(b - a) / 1.8)
            out.append(a + np.linspace(0, 1, n, endpoint=False)[:, None] * (b - a))
        pts = np.concatenate(out)
    else:
        t = np.linspace(0, 2 * np.pi, int(2 * np.pi * 15 / 1.8), endpoint=False)
        pts = np.stack([15.0 * np.cos(t), 15.0 * np.sin(t)], axis=1)
    return pts + rng.normal(0.0, sigma, pts.shape)


def test_straight_sides_remove_the_noise_bias_of_extremes():
    # the outermost of many noisy points lies ~2 sigma out: 60 x 30 reads 0.2-0.4 too large
    rng = np.random.default_rng(3)
    plain, robust = [], []
    for _ in range(20):
        pts = _noisy_outline("rect", rng)
        plain.append(min_area_rect(pts)[1:3])
        robust.append(min_area_rect(pts, straight_band=1.0)[1:3])
        _, fmin = feret_diameters(pts, straight_band=1.0)
        assert fmin <= robust[-1][1] + 0.05
    plain_err = np.mean(plain, axis=0) - [60.0, 30.0]
    robust_err = np.mean(robust, axis=0) - [60.0, 30.0]
    assert (plain_err > 0.15).all()
    assert np.abs(robust_err).max() < 0.05


def test_straight_sides_leave_curves_to_their_extremes():
    rng = np.random.default_rng(4)
    for _ in range(10):
        pts = _noisy_outline("circle", rng)
        assert min_area_rect(pts, straight_band=1.0)[2] == min_area_rect(pts)[2]


def test_feret_of_square_is_diagonal():
    fmax, fmin = feret_diameters(_rect(30.0, 30.0, 17.0))
    assert fmax == pytest.approx(30.0 * np.sqrt(2))
    assert fmin == pytest.approx(30.0)


def test_triangle_feret_min_is_its_smallest_height():
    tri = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 4.0]])
    _, fmin = feret_diameters(tri)
    assert fmin == pytest.approx(10.0 * 4.0 / np.hypot(10.0, 4.0))


def test_homography_maps_and_keeps_empty():
    h = np.array([[2.0, 0.1, 3.0], [0.0, 1.5, -1.0], [0.001, 0.0, 1.0]])
    pts = np.array([[1.0, 2.0], [3.0, 4.0]])
    back = apply_homography(np.linalg.inv(h), apply_homography(h, pts))
    assert np.allclose(back, pts)
    assert apply_homography(h, np.zeros((0, 2))).shape == (0, 2)


def test_height_projection_round_trip_and_growth():
    cam = np.array([100.0, -50.0, 400.0])
    sq = _rect(50.0, 50.0, 0.0, (0.0, 0.0))
    top = project_from_height(sq, cam, 20.0)
    assert np.allclose(raise_to_plane(top, cam, 20.0), sq)
    # straight above the object: the top face is magnified by H / (H - h)
    g = parallax_growth(sq, np.array([0.0, 0.0, 400.0]), 20.0)
    assert g == pytest.approx(400.0 / 380.0 - 1.0, rel=1e-9)


# a box's visible outline seen at an angle (thick 1003's truth, mm on the plane, to 0.1 mm):
# a hexagon that fits two rectangles, 70.3 x 35.3 and 53.5 x 46.3, within 0.03 % in area
_BOX_HEXAGON = np.array(
    [
        [89.0, -114.6],
        [98.8, -135.3],
        [130.8, -154.0],
        [153.8, -143.0],
        [142.9, -120.2],
        [109.8, -104.7],
    ]
)


def test_a_hexagon_fits_a_rival_rectangle_of_nearly_the_same_area():
    _, length, width, _ = min_area_rect(_BOX_HEXAGON)
    got = rival_rect(_BOX_HEXAGON)
    assert got is not None
    u, ratio = got
    assert 1.0 <= ratio < 1.003
    _, l2, w2, _ = rect_along(_BOX_HEXAGON, u)
    assert l2 * w2 == pytest.approx(ratio * length * width, rel=1e-9)
    both = sorted([(length, width), (l2, w2)])
    assert both[0] == pytest.approx((53.5, 46.3), abs=0.15)
    assert both[1] == pytest.approx((70.3, 35.3), abs=0.1)


# a lopsided hexagon whose enclosing rectangles stay within 0.3 % of the least area from
# 52.1 x 29.4 to 48.2 x 31.9 mm: one flat valley of area, no bump between two minima
_VALLEY_HEXAGON = np.array(
    [[13.6, 11.8], [6.5, 27.9], [-3.4, 24.7], [-17.2, -1.3], [-14.0, -22.5], [10.6, -20.1]]
)


def test_a_flat_valley_of_area_is_a_rival_too():
    _, length, width, _ = min_area_rect(_VALLEY_HEXAGON)
    assert (length, width) == pytest.approx((52.1, 29.4), abs=0.05)
    got = rival_rect(_VALLEY_HEXAGON)
    assert got is not None
    u, ratio = got
    assert 1.0 < ratio < 1.004
    _, l2, w2, _ = rect_along(_VALLEY_HEXAGON, u)
    assert (l2, w2) == pytest.approx((48.2, 31.9), abs=0.05)
    # a minimum parted from the least one by a bump would have been needed before
    assert rival_rect(_VALLEY_HEXAGON, valley_area_ratio=1.0) is None
    # and a rectangle that far off is no rival when the valley must be flatter than it is
    assert rival_rect(_VALLEY_HEXAGON, valley_area_ratio=1.002) is None


@pytest.mark.parametrize(
    "pts",
    [
        _rect(120.0, 40.0, 30.0),
        # an ellipse, densely sampled: its area rises smoothly on both sides of the minimum
        np.stack(
            [30 * np.cos(np.linspace(0, 6.28, 400)), 10 * np.sin(np.linspace(0, 6.28, 400))], 1
        ),
        # a circle: every turn gives the same rectangle
        np.stack(
            [12 * np.cos(np.linspace(0, 6.28, 400)), 12 * np.sin(np.linspace(0, 6.28, 400))], 1
        ),
    ],
)
def test_a_rectangle_an_ellipse_and_a_circle_have_no_rival(pts):
    assert rival_rect(pts) is None


def _square_px(h, x0_mm: float, y0_mm: float, side_mm: float):  # type: ignore[no-untyped-def]
    """A marker's corners TL, TR, BR, BL in px, seen through the plane-to-image ``h``."""
    from photoruler.types import apply_homography

    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float) * side_mm + [x0_mm, y0_mm]
    return apply_homography(h, sq)


def test_markers_off_one_plane_are_said_to_be():
    """Two 50 mm markers, the second raised on something (it reads 8 % larger, within what a
    lone marker's plane extrapolates, so not of another size) fit no one plane: the fit
    warns, and its corner noise, and so the error bars, take the misfit in."""
    from photoruler.plane import fit_plane
    from photoruler.types import MarkerDetection

    h = np.array([[4.0, 0.3, 400.0], [-0.2, 3.6, 300.0], [1e-4, 3e-4, 1.0]])
    flat = _square_px(h, 0.0, 0.0, 50.0)
    raised = _square_px(h, 90.0, 10.0, 54.0)  # a 50 mm square seen 8 % nearer
    dets = [
        MarkerDetection(id=1, dictionary="DICT_5X5_50", corners_px=flat),
        MarkerDetection(id=2, dictionary="DICT_5X5_50", corners_px=raised),
    ]
    plane = fit_plane(dets, marker_size_mm=50.0, image_size_px=(1600, 1200))
    assert [pm.reference for pm in plane.markers] == [True, True]
    (said,) = [w for w in plane.warnings if "fit one plane only" in w]
    assert ("markers 2, 1" in said or "markers 1, 2" in said) and "--marker-id" in said
    assert plane.reprojection_error_px > 1.0
    assert plane.corner_sigma_px == pytest.approx(plane.reprojection_error_px)
    alone = fit_plane(dets[:1], marker_size_mm=50.0, image_size_px=(1600, 1200))
    assert not any("fit one plane" in w for w in alone.warnings)


def test_a_named_reference_seen_twice_is_its_largest_copy_and_said():
    from photoruler.plane import fit_plane
    from photoruler.types import MarkerDetection

    h = np.array([[4.0, 0.3, 400.0], [-0.2, 3.6, 300.0], [1e-4, 3e-4, 1.0]])
    small = MarkerDetection(id=7, dictionary="DICT_5X5_50", corners_px=_square_px(h, 0, 0, 30.0))
    big = MarkerDetection(id=7, dictionary="DICT_5X5_50", corners_px=_square_px(h, 80, 0, 50.0))
    plane = fit_plane([small, big], marker_size_mm=50.0, image_size_px=(1600, 1200), reference_id=7)
    assert [pm.reference for pm in plane.markers] == [False, True]
    side = np.linalg.norm(np.diff(plane.markers[1].corners_mm, axis=0), axis=1)
    assert side == pytest.approx(50.0, abs=1e-6)
    assert any("marker 7 is seen 2 times; the largest" in w for w in plane.warnings)


def test_markers_of_the_size_most_of_them_share_make_the_plane():
    """The largest marker in the photo is the odd one (80 mm beside two 50 mm ones): the
    two of one size make the plane, and the warning names the other."""
    from photoruler.plane import fit_plane
    from photoruler.types import MarkerDetection

    h = np.array([[4.0, 0.3, 400.0], [-0.2, 3.6, 300.0], [1e-4, 3e-4, 1.0]])
    dets = [
        MarkerDetection(id=1, dictionary="DICT_5X5_50", corners_px=_square_px(h, 0, 0, 80.0)),
        MarkerDetection(id=2, dictionary="DICT_5X5_50", corners_px=_square_px(h, 100, 0, 50.0)),
        MarkerDetection(id=3, dictionary="DICT_5X5_50", corners_px=_square_px(h, 100, 70, 50.0)),
    ]
    plane = fit_plane(dets, marker_size_mm=50.0, image_size_px=(1600, 1200))
    assert [pm.reference for pm in plane.markers] == [False, True, True]
    assert plane.reprojection_error_px < 0.01
    side = np.linalg.norm(np.diff(plane.markers[0].corners_mm, axis=0), axis=1)
    assert side == pytest.approx(80.0, rel=1e-6)  # the odd one, measured at its true size
    (said,) = [w for w in plane.warnings if "of another size" in w]
    assert said.startswith("marker 1 reads 1.60x the size of marker 2, 3")
