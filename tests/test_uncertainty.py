"""The uncertainty stage: its helpers against the numpy expressions they replace, to the bit;
the terms an object's own circumstances add."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from conftest import measured_as_phone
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
