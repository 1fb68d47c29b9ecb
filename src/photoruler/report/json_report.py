"""The JSON document (schema version 1). Values are always in mm, whatever the display units."""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from ..types import Measurement, ObjectMeasurement, PlaneMarker

SCHEMA_VERSION = 1


def _r(v: float, nd: int = 3) -> float:
    return float(round(float(v), nd))


def _pts(a: np.ndarray, nd: int = 3) -> list[list[float]]:
    return [[_r(x, nd), _r(y, nd)] for x, y in np.asarray(a, float)]


def marker_dict(m: PlaneMarker) -> dict[str, Any]:
    """One marker's entry."""
    return {
        "id": m.id,
        "dictionary": m.dictionary,
        "corners_px": _pts(m.corners_px),
        "corners_mm": _pts(m.corners_mm),
        "size_mm": m.size_mm,
        "reference": m.reference,
        "edge_shift_px": _r(m.edge_shift_px, 4),
    }


def object_dict(o: ObjectMeasurement) -> dict[str, Any]:
    """One object's entry."""
    d: dict[str, Any] = {
        "id": o.id,
        "center_px": [_r(o.center_px[0], 2), _r(o.center_px[1], 2)],
        "length_mm": _r(o.length_mm),
        "width_mm": _r(o.width_mm),
        "angle_deg": _r(o.angle_deg, 2),
        "area_mm2": _r(o.area_mm2, 1),
        "perimeter_mm": _r(o.perimeter_mm, 2),
        "feret_max_mm": _r(o.feret_max_mm),
        "feret_min_mm": _r(o.feret_min_mm),
        "equivalent_diameter_mm": _r(o.equivalent_diameter_mm),
        "touches_border": o.touches_border,
        "height_mm": o.height_mm,
        "estimated_height_mm": None
        if o.estimated_height_mm is None
        else _r(o.estimated_height_mm, 1),
        "rival_rect_mm": None
        if o.rival_rect_mm is None
        else [_r(o.rival_rect_mm[0]), _r(o.rival_rect_mm[1])],
        "beyond_sheet_mm": None
        if o.beyond_sheet_mm is None
        else [_r(o.beyond_sheet_mm[0]), _r(o.beyond_sheet_mm[1])],
        "edge_found_fraction": _r(o.edge_found_fraction, 3),
        "flags": list(o.flags),
    }
    if o.sigma_mm is not None:
        s = o.sigma_mm
        d["uncertainty"] = {
            "level": s.level,
            "length_mm": _r(s.length_mm, 4),
            "width_mm": _r(s.width_mm, 4),
            "area_mm2": _r(s.area_mm2, 2),
            "length_95_mm": _r(1.96 * s.length_mm, 4),
            "width_95_mm": _r(1.96 * s.width_mm, 4),
        }
    d["contour_px"] = _pts(o.contour_px, 2)
    d["contour_mm"] = _pts(o.contour_mm, 3)
    return d


def to_dict(m: Measurement) -> dict[str, Any]:
    """The documented JSON document for one photo."""
    p = m.plane
    plane: dict[str, Any] = {
        "method": p.method,
        "mm_per_px": _r(p.mm_per_px, 6),
        "reprojection_error_px": _r(p.reprojection_error_px, 4),
        "points_used": p.points_used,
        "corner_sigma_px": _r(p.corner_sigma_px, 4),
        "image_to_plane": [[float(v) for v in row] for row in p.image_to_plane],
    }
    if p.board:
        plane["board"] = p.board
    if p.scale_xy is not None:
        plane["scale_xy"] = [_r(p.scale_xy[0], 5), _r(p.scale_xy[1], 5)]
    if p.edge_shrink is not None:
        e = p.edge_shrink
        plane["edge_shrink"] = {
            "shrink_px": _r(e.shrink_px, 4),
            "sigma_px": _r(e.sigma_px, 4),
            "markers": e.markers,
            "applied": e.applied,
        }
    doc: dict[str, Any] = {
        "version": SCHEMA_VERSION,
        "image": m.image,
        "image_size_px": [int(m.image_size_px[0]), int(m.image_size_px[1])],
        "units": "mm",
        "markers": [marker_dict(k) for k in m.markers],
        "plane": plane,
    }
    if p.camera is not None:
        cam: dict[str, Any] = {
            "focal_px": _r(p.camera.focal_px, 2),
            "focal_source": p.camera.focal_source,
            "principal_px": [_r(p.camera.principal_px[0], 2), _r(p.camera.principal_px[1], 2)],
            "distortion": list(p.camera.distortion),
        }
        if p.camera.distortion and p.camera.distortion_source:
            cam["distortion_source"] = p.camera.distortion_source
        if p.camera.name:
            cam["profile"] = p.camera.name
        if p.pose is not None:
            cam["height_mm"] = _r(p.pose.height_mm, 1)
            cam["tilt_deg"] = _r(p.pose.tilt_deg, 2)
            cam["center_mm"] = [_r(v, 1) for v in p.pose.center_mm]
        doc["camera"] = cam
    if m.lens is not None:
        doc["lens"] = {
            "k1": _r(m.lens.k1, 5),
            "k1_sigma": _r(m.lens.k1_sigma, 5),
            "focal_px": _r(m.lens.focal_px, 2),
            "sides": m.lens.sides,
            "points": m.lens.points,
            "bow_px": _r(m.lens.bow_px, 2),
            "rms_straight_px": _r(m.lens.rms_straight_px, 3),
            "rms_fitted_px": _r(m.lens.rms_fitted_px, 3),
            "applied": m.lens.significant,
            "source": m.lens.source,
        }
    doc["objects"] = [object_dict(o) for o in m.objects]
    doc["warnings"] = list(m.warnings)
    return doc


def dumps(m: Measurement, *, indent: int | None = 2) -> str:
    """The JSON document as text."""
    return json.dumps(to_dict(m), indent=indent, ensure_ascii=False)
