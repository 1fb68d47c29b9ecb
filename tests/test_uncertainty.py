"""The uncertainty stage: its helpers against the numpy expressions they replace, to the bit;
the terms an object's own circumstances add."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from conftest import match, measured_as_phone
from photoruler.config import SHEET_EDGE_BEYOND_FRACTION
from photoruler.uncertainty import _map_each, object_uncertainty


def test_map_each_is_einsums_mapping_to_the_bit() -> None:
    rng = np.random.default_rng(8)
    for _ in range(300):
        h = rng.normal(size=(3, 3)) * 10 ** rng.uniform(-4, 2, (3, 3))
        hs = h + rng.normal(size=(int(rng.integers(1, 17)), 3, 3)) * 1e-3 * np.abs(h)
        hs[:, 2, 2] = 1.0
        pts = rng.uniform(0, 4000, (int(rng.integers(1, 300)), 2))[:: int(rng.integers(1, 3))]
        q = np.einsum("kij,nj->kni", hs, np.concatenate([pts, np.ones((len(pts), 1))], axis=1))
        assert np.array_equal(_map_each(hs, pts), q[..., :2] / q[..., 2:3])


def test_the_interval_reaches_into_the_part_over_the_table() -> None:
    """An object lying across the sheet's edge: its 95 % interval reaches
    ``SHEET_EDGE_BEYOND_FRACTION`` of its part over the table's extent further, along its
    length and its width alike; its area's by that fraction of the part's bounding box."""
    _, m = measured_as_phone(1000, "flat")
    o = m.objects[0]
    base = object_uncertainty(o, m.plane)
    wide = object_uncertainty(replace(o, beyond_sheet_mm=(30.0, 8.0)), m.plane)
    assert 1.96 * (wide.length_mm - base.length_mm) == pytest.approx(
        30.0 * SHEET_EDGE_BEYOND_FRACTION
    )
    assert 1.96 * (wide.width_mm - base.width_mm) == pytest.approx(8.0 * SHEET_EDGE_BEYOND_FRACTION)
    assert 1.96 * (wide.area_mm2 - base.area_mm2) == pytest.approx(
        240.0 * SHEET_EDGE_BEYOND_FRACTION
    )


def test_a_marker_side_that_keeps_the_pixel_locking_widens_the_plane_part() -> None:
    """small_marker 1014: a 74 px marker two of whose sides lie within 0.4 degrees of the
    pixel columns, crossing half a column each. The photo's locking error (about 0.075 px) is
    too weak to take off, so those sides' lines keep its shift and tilt: the corners come out
    0.043 px rms off, against the 0.02 px the usual noise estimate gives, and the three
    objects, all beyond the marker, read 0.4-4 % large, their truths 2-4 standard errors out.
    With the locking left in taken as the corner noise, each truth is inside its interval."""
    truth, m = measured_as_phone(1014, "small_marker")
    assert m.plane.corner_sigma_px > 0.06  # the locking left in, not the 0.02 px floor
    pairs = [(t, o) for t, o, _ in match(truth.objects, m.objects) if o is not None]
    assert len(pairs) == 3
    worst = max(abs(o.length_mm - t.visible.length_mm) / t.visible.length_mm for t, o in pairs)
    assert worst > 0.03  # a wrong number that the error bars must own up to
    for t, o in pairs:
        assert o.sigma_mm is not None
        assert abs(o.length_mm - t.visible.length_mm) <= 1.96 * o.sigma_mm.length_mm
        assert abs(o.width_mm - t.visible.width_mm) <= 1.96 * o.sigma_mm.width_mm
