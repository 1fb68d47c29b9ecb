"""Thick objects: the footprint from --object-height, and the likely_thick warning without it.

The scenes are the synthesizer's ``thick`` category (extruded solids 10-40 mm high seen at
0-45°): their visible outline is larger than the footprint, which the truth gives exactly.
Each photo carries the EXIF focal length a phone writes (``phone_exif``).
"""

from __future__ import annotations

import numpy as np
import pytest

import photoruler
from conftest import match, rendered
from photoruler.synth import phone_exif
from photoruler.types import LoadedImage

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


def test_likely_thick_fires_on_thick_objects_with_their_height():
    hits, thick = 0, 0
    for seed in SEEDS:
        photo, truth, scene = _photo(seed)
        m = _measure(photo, scene)
        for t, o, _ in match([t for t in truth.objects if not t.touches_border], m.objects):
            if o is None or t.height_mm < 10:
                continue
            thick += 1
            if "likely_thick" in o.flags:
                hits += 1
                assert o.estimated_height_mm == pytest.approx(t.height_mm, rel=0.1, abs=1.0)
                assert any(f"--object-height {o.id}:" in w for w in m.warnings)
    assert thick >= 10
    assert hits >= 0.6 * thick


@pytest.mark.parametrize(
    ("seed", "category"), [(1000, "flat"), (1003, "tilt_mid"), (1001, "clutter")]
)
def test_flat_objects_are_not_called_thick(seed, category):
    photo, _truth, scene = _photo(seed, category)
    m = _measure(photo, scene)
    assert m.objects
    assert not [o.id for o in m.objects if "likely_thick" in o.flags]
    assert all(o.estimated_height_mm is None for o in m.objects)


def test_height_above_the_camera_is_refused():
    photo, _truth, scene = _photo(SEEDS[0])
    with pytest.raises(photoruler.PhotorulerError, match="not below the camera"):
        _measure(photo, scene, object_height_mm=5000.0)


def test_footprint_is_smaller_than_the_outline_everywhere():
    photo, _truth, scene = _photo(1004)
    plain = _measure(photo, scene)
    m = _measure(photo, scene, object_height_mm=20.0)
    for a, b in zip(plain.objects, m.objects, strict=True):
        assert b.area_mm2 < a.area_mm2
        assert np.isfinite(b.contour_mm).all()
