"""Shared fixtures: rendered scenes (cached per session) and the real-photo folder."""

from __future__ import annotations

import sys
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))


@lru_cache(maxsize=64)
def rendered(seed: int, category: str, size: tuple[int, int] | None = None):  # type: ignore[no-untyped-def]
    """(image, truth, scene) of a seeded synthetic scene, rendered once per session."""
    from photoruler.synth import random_scene, render

    kwargs = {"image_size_px": size} if size else {}
    scene = random_scene(seed, category, **kwargs)
    image, truth = render(scene)
    image.setflags(write=False)
    return image, truth, scene


def true_camera(truth, **fields):  # type: ignore[no-untyped-def]
    """A rendered scene's exact camera as a photoruler camera profile (``fields`` override)."""
    from photoruler.types import CameraModel

    k = np.asarray(truth.camera.K, float)
    values = dict(
        focal_px=float(k[0, 0]),
        principal_px=(float(k[0, 2]), float(k[1, 2])),
        focal_source="profile",
        distortion=tuple(float(v) for v in truth.camera.distortion),
        aspect=float(k[1, 1] / k[0, 0]),
    )
    values.update(fields)
    return CameraModel(**values)


def measured_as_phone(seed: int, category: str):  # type: ignore[no-untyped-def]
    """(truth, measurement) of a seeded scene measured as a phone photo is: with the 35 mm
    equivalent focal length in its EXIF, against its reference marker."""
    import photoruler
    from photoruler.synth import phone_exif
    from photoruler.types import LoadedImage

    image, truth, scene = rendered(seed, category)
    mk = scene.markers[0]
    m = photoruler.measure(
        LoadedImage(pixels=np.ascontiguousarray(image), exif=phone_exif(scene.camera)),
        marker_size_mm=mk.size_mm,
        dictionary=mk.dictionary,
    )
    return truth, m


@lru_cache(maxsize=1)
def demo():  # type: ignore[no-untyped-def]
    """The built-in demo scene, rendered once."""
    from photoruler.synth import demo_scene, render

    scene = demo_scene()
    image, truth = render(scene)
    image.setflags(write=False)
    return image, truth, scene


def match(truth_objects, measured, px_tol_fraction: float = 0.3):  # type: ignore[no-untyped-def]
    """Pair each truth object with the measured object nearest its centre (or None)."""
    pairs = []
    used: set[int] = set()
    for t in truth_objects:
        best, dist = None, np.inf
        for o in measured:
            if o.id in used:
                continue
            d = float(np.hypot(o.center_px[0] - t.center_px[0], o.center_px[1] - t.center_px[1]))
            if d < dist:
                best, dist = o, d
        if best is not None:
            used.add(best.id)
        pairs.append((t, best, dist))
    return pairs


@pytest.fixture(scope="session")
def real_root():  # type: ignore[no-untyped-def]
    """The real photos of ../shared/data/real, or skip when they are absent."""
    from realdata import real_root as find

    root = find()
    if root is None:
        pytest.skip("../shared/data/real is absent (real photos ship beside the project only)")
    return root
