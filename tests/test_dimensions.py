"""The footprint correction on exact prism geometry (no rendering): a visible outline built
as the hull of a footprint and its top face's projection, sampled densely with edge noise."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import match, measured_as_phone
from photoruler.dimensions import footprint_from_outline, footprint_outline, measure_region
from photoruler.errors import ConfigError
from photoruler.geometry import convex_hull, min_area_rect, project_from_height
from photoruler.report.json_report import object_dict
from photoruler.types import ObjectRegion


def _dense(poly: np.ndarray, step: float) -> np.ndarray:
    out = []
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out.append(a + (b - a) * np.arange(n)[:, None] / n)
    return np.concatenate(out)


def _visible(
    footprint: np.ndarray, cam: np.ndarray, h: float, noise: float, seed: int
) -> np.ndarray:
    top = project_from_height(footprint, cam, h)
    hull = convex_hull(np.vstack([footprint, top]))
    pts = _dense(hull, 0.25)
    tang = np.roll(pts, -1, axis=0) - np.roll(pts, 1, axis=0)
    normal = np.stack([tang[:, 1], -tang[:, 0]], axis=1)
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    return pts + np.random.default_rng(seed).normal(0.0, noise, len(pts))[:, None] * normal


@pytest.mark.parametrize("seed", range(4))
def test_footprint_outline_recovers_a_box(seed: int) -> None:
    rng = np.random.default_rng(seed)
    length, width, h = 60.0, 25.0, float(rng.uniform(10, 40))
    a = np.radians(rng.uniform(0, 180))
    u, v = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
    c = rng.uniform(-100, 100, 2)
    box = np.array(
        [
            c + sx * length / 2 * u + sy * width / 2 * v
            for sx, sy in [(-1, -1), (1, -1), (1, 1), (-1, 1)]
        ]
    )
    cam = np.array([*rng.uniform(-300, 300, 2), rng.uniform(300, 500)])
    seen = _visible(box, cam, h, noise=0.05, seed=seed)
    _, _, w_seen, _ = min_area_rect(seen)
    assert w_seen > width + 0.5  # parallax: the visible outline is clearly larger
    foot = footprint_outline(seen, cam, h, tolerance_mm=0.01)
    _, l_f, w_f, _ = min_area_rect(foot, straight_band=0.25)
    assert l_f == pytest.approx(length, abs=0.05)
    assert w_f == pytest.approx(width, abs=0.05)
    # the support-line hull rests on the outermost noisy points: it reads wide
    _, _, w_h, _ = min_area_rect(footprint_from_outline(seen, cam, h))
    assert w_h - width > abs(w_f - width)


def test_footprint_outline_recovers_a_cylinder() -> None:
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    disc = np.stack([40 + 20 * np.cos(t), -30 + 20 * np.sin(t)], axis=1)
    cam = np.array([150.0, 120.0, 350.0])
    seen = _visible(disc, cam, 25.0, noise=0.02, seed=1)
    foot = footprint_outline(seen, cam, 25.0, tolerance_mm=0.01)
    _, length, width, _ = min_area_rect(foot, straight_band=0.25)
    assert length == pytest.approx(40.0, abs=0.1)
    assert width == pytest.approx(40.0, abs=0.1)


def test_footprint_outline_refuses_a_height_above_the_camera() -> None:
    sq = _dense(np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float), 0.5)
    with pytest.raises(ConfigError, match="not below the camera"):
        footprint_outline(sq, np.array([0.0, 0.0, 100.0]), 150.0, tolerance_mm=0.01)


def test_a_box_whose_rectangle_slides_along_a_flat_valley_is_flagged_and_covered() -> None:
    """thick 40019: an 18 mm box whose visible outline's enclosing rectangles stay within 1 %
    of the least area from 43.5 x 28.4 to 47.1 x 26.2 mm. The truth's minimum lies at one
    end, the measured outline's at the other (+9 % long, -8 % wide); no two minima with a
    bump between, but a flat valley: flagged, and the truth inside the 95 % intervals."""
    truth, m = measured_as_phone(40019, "thick")
    pairs = {p[0].name: p[1] for p in match(truth.objects, m.objects)}
    t = next(o for o in truth.objects if o.name == "saturated_rounded_rect")
    o = pairs["saturated_rounded_rect"]
    assert o is not None and o.sigma_mm is not None and o.rival_rect_mm is not None
    assert "ambiguous_rectangle" in o.flags
    assert abs(o.length_mm - t.visible.length_mm) > 0.05 * t.visible.length_mm
    assert abs(o.length_mm - t.visible.length_mm) <= 1.96 * o.sigma_mm.length_mm
    assert abs(o.width_mm - t.visible.width_mm) <= 1.96 * o.sigma_mm.width_mm
    assert min(abs(v - t.visible.length_mm) for v in (o.length_mm, o.rival_rect_mm[0])) < 1.0
    # the two plain boxes beside it are no valley
    assert all(
        pairs[n] is not None and pairs[n].rival_rect_mm is None for n in pairs if n != t.name
    )


def test_a_box_whose_outline_fits_two_rectangles_is_flagged_and_its_interval_holds_both() -> None:
    """thick 1003: a box seen at 44 degrees, its hexagonal outline 53.5 x 46.3 mm by its
    min-area rectangle; the measured outline's minimum is the rival one, 68.9 x 35.1 (2.6 %
    less area on it). Flagged, warned, and the truth inside the 95 % intervals; the JSON
    carries the rival."""
    truth, m = measured_as_phone(1003, "thick")
    ((t, o, _),) = [p for p in match(truth.objects, m.objects) if p[0].name == "black_rect"]
    assert o is not None and o.sigma_mm is not None and o.rival_rect_mm is not None
    assert "ambiguous_rectangle" in o.flags
    assert abs(o.length_mm - t.visible.length_mm) <= 1.96 * o.sigma_mm.length_mm
    assert abs(o.width_mm - t.visible.width_mm) <= 1.96 * o.sigma_mm.width_mm
    ls = sorted([o.length_mm, o.rival_rect_mm[0]])
    assert ls[0] == pytest.approx(t.visible.length_mm, rel=0.01)  # one of the two is right
    assert any(f"object {o.id} fits two rectangles" in w for w in m.warnings)
    assert object_dict(o)["rival_rect_mm"] == pytest.approx(list(o.rival_rect_mm), abs=1e-3)
    # the other object, a rounded rect, is no hexagon
    others = [p[1] for p in match(truth.objects, m.objects) if p[0].name != "black_rect"]
    assert all(p is not None and p.rival_rect_mm is None for p in others)


def test_the_part_over_the_table_is_measured_along_the_objects_own_axes() -> None:
    """A 60 x 20 mm rect at 30 degrees whose last 15 mm lie over the table: flagged at the
    sheet's edge, its part beyond measures 15 mm along its length and 20 mm along its width
    (on the plane of a measured photo, the outline given in its pixels); without the flag's
    millimetre at the edge it has none. A mask of the wrong length is refused."""
    _, m = measured_as_phone(1000, "flat")
    a = np.radians(30.0)
    u, v = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
    corners = np.array([[-30, -10], [30, -10], [30, 10], [-30, 10]], float)
    rect_mm = _dense(corners, 0.5) @ np.stack([u, v]) + [40.0, 80.0]
    beyond = (rect_mm - [40.0, 80.0]) @ u > 15.0
    contour_px = m.plane.to_image(rect_mm)
    region = ObjectRegion(id=0, contour_px=contour_px, at_sheet_edge_mm=5.0, beyond_sheet=beyond)
    o = measure_region(region, m.plane)
    assert "sheet_edge" in o.flags and o.beyond_sheet_mm is not None
    assert o.beyond_sheet_mm == pytest.approx((15.0, 20.0), abs=0.1)
    o = measure_region(
        ObjectRegion(id=0, contour_px=contour_px, at_sheet_edge_mm=0.5, beyond_sheet=beyond),
        m.plane,
    )
    assert "sheet_edge" not in o.flags and o.beyond_sheet_mm is None
    with pytest.raises(ConfigError, match="one value per outline point"):
        ObjectRegion(id=0, contour_px=contour_px, beyond_sheet=beyond[:-1])


def test_object_heights_take_a_unit_and_zero():
    from photoruler.config import parse_heights

    assert parse_heights("1in") == pytest.approx(25.4)
    assert parse_heights("0:2.5cm,3:4") == {0: pytest.approx(25.0), 3: 4.0}
    assert parse_heights("0") == 0.0
    with pytest.raises(ConfigError, match="cannot read object height"):
        parse_heights("tall")
