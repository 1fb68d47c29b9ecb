"""photoruler: measure real objects in ordinary photos with a printed ArUco marker.

>>> import photoruler
>>> callable(photoruler.measure)
True

The import is light: OpenCV and the stages load on the first measurement.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .config import MeasureOptions, parse_length_mm
from .errors import (
    CalibrationError,
    ConfigError,
    ImageReadError,
    MarkerNotFoundError,
    OutputExistsError,
    OutputWriteError,
    PhotorulerError,
)
from .types import Measurement, ObjectMeasurement, Plane, PlaneMarker


def __getattr__(name: str) -> Any:
    """``__version__``, looked up on first use: importlib.metadata's import (email, zipfile,
    ...) took 28 ms of every command's start-up, a twentieth of measuring one photo."""
    if name != "__version__":
        raise AttributeError(f"module 'photoruler' has no attribute {name!r}")
    try:
        from importlib.metadata import version as _version

        found = _version("photoruler")
    except Exception:  # running from a source tree
        found = "0.0.0+src"
    globals()["__version__"] = found
    return found


if TYPE_CHECKING:
    import numpy as np


def measure(
    image: Any, marker_size_mm: float | None = 50.0, dictionary: str = "DICT_5X5_50", **options: Any
) -> Measurement:
    """Measure the objects in a photo; see :func:`photoruler.pipeline.measure`."""
    from .pipeline import measure as _measure

    return _measure(image, marker_size_mm, dictionary, **options)


def annotate(image: np.ndarray, measurement: Measurement, *, units: str = "mm") -> np.ndarray:
    """Return a new BGR image with the measurement drawn on it."""
    from .report.annotate import annotate as _annotate

    return _annotate(image, measurement, units=units)


__all__ = [
    "CalibrationError",
    "ConfigError",
    "ImageReadError",
    "MarkerNotFoundError",
    "MeasureOptions",
    "Measurement",
    "ObjectMeasurement",
    "OutputExistsError",
    "OutputWriteError",
    "PhotorulerError",
    "Plane",
    "PlaneMarker",
    "__version__",
    "annotate",
    "measure",
    "parse_length_mm",
]
