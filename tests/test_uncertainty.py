"""The uncertainty stage's helpers against the numpy expressions they replace, to the bit."""

from __future__ import annotations

import numpy as np

from photoruler.uncertainty import _map_each


def test_map_each_is_einsums_mapping_to_the_bit() -> None:
    rng = np.random.default_rng(8)
    for _ in range(300):
        h = rng.normal(size=(3, 3)) * 10 ** rng.uniform(-4, 2, (3, 3))
        hs = h + rng.normal(size=(int(rng.integers(1, 17)), 3, 3)) * 1e-3 * np.abs(h)
        hs[:, 2, 2] = 1.0
        pts = rng.uniform(0, 4000, (int(rng.integers(1, 300)), 2))[:: int(rng.integers(1, 3))]
        q = np.einsum("kij,nj->kni", hs, np.concatenate([pts, np.ones((len(pts), 1))], axis=1))
        assert np.array_equal(_map_each(hs, pts), q[..., :2] / q[..., 2:3])
