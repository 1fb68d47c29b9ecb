"""The 2024 thesis method, reimplemented exactly as the thesis describes it (the baseline).

* Marker: OpenCV's ArucoDetector, DICT_5X5_50, default parameters; pixels per cm from the
  marker's perimeter: ``cv2.arcLength(corners, True) / (4 * side_cm)``.
* Objects: grayscale -> ``adaptiveThreshold(MEAN_C, THRESH_BINARY_INV, block 19, C 5)`` ->
  external contours (CHAIN_APPROX_SIMPLE) with area > 2000 px -> ``minAreaRect``; width and
  height divided by the pixels-per-cm ratio. Nothing else: the marker itself, the sheet's
  edge and shadows are not excluded, exactly as in the thesis.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class ThesisObject:
    """One object as the thesis method reports it (mm, and the rectangle's centre in px)."""

    length_mm: float
    width_mm: float
    center_px: tuple[float, float]


def thesis_detect_objects(image_bgr: np.ndarray) -> list[np.ndarray]:
    """HomogeneousBgDetector.detect_objects from the thesis."""
    gray = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2GRAY)
    mask = cv2.adaptiveThreshold(
        gray, 255, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY_INV, 19, 5
    )
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return [c for c in contours if cv2.contourArea(c) > 2000]


def thesis_measure_objects(
    image_bgr: np.ndarray, marker_size_mm: float = 50.0, dictionary: str = "DICT_5X5_50"
) -> list[ThesisObject]:
    """Objects with their sizes in mm; [] when no marker is found (the thesis stops there)."""
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    det = cv2.aruco.ArucoDetector(d, cv2.aruco.DetectorParameters())
    corners, ids, _ = det.detectMarkers(image_bgr)
    if ids is None or len(corners) == 0:
        return []
    perimeter_px = cv2.arcLength(corners[0], True)
    pixel_cm_ratio = perimeter_px / (4.0 * marker_size_mm / 10.0)
    out = []
    for cnt in thesis_detect_objects(image_bgr):
        (x, y), (w, h), _ = cv2.minAreaRect(cnt)
        w_cm, h_cm = w / pixel_cm_ratio, h / pixel_cm_ratio
        out.append(
            ThesisObject(10.0 * max(w_cm, h_cm), 10.0 * min(w_cm, h_cm), (float(x), float(y)))
        )
    return out


def thesis_measure(
    image_bgr: np.ndarray, marker_size_mm: float = 50.0, dictionary: str = "DICT_5X5_50"
) -> list[tuple[float, float]]:
    """(length_mm, width_mm) per object (the interface other benchmarks use)."""
    return [
        (o.length_mm, o.width_mm)
        for o in thesis_measure_objects(image_bgr, marker_size_mm, dictionary)
    ]
