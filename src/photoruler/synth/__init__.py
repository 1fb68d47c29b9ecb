"""Seeded synthetic photos of measured scenes, with exact ground truth.

The synthesizer is the project's ruler: ``photoruler demo``, the tests and the accuracy benchmark
all compare photoruler's output with the truth it returns.

Convention:
    * plane points are ``(x, y)`` mm in the reference frame of the scene's FIRST marker (origin at
      its TL corner, x along TL -> TR, y along TL -> BL), directly comparable with photoruler's
      plane frame; heights are mm above the plane;
    * the camera maps ``(x, y, -height)`` by ``X_cam = R @ X + t`` (a right-handed world frame
      whose z points into the table), like :class:`photoruler.types.CameraPose`;
    * image points are output pixels, integer = pixel centre, origin at the top-left pixel's
      centre.

Examples:
    >>> from photoruler.synth import random_scene, render
    >>> image, truth = render(random_scene(1, "flat", image_size_px=(480, 360)))
    >>> image.shape, truth.markers[0].corners_mm[1].tolist() == [truth.markers[0].size_mm, 0.0]
    ((360, 480, 3), True)
"""

from __future__ import annotations

from .generate import CATEGORIES, demo_scene, random_scene, square_to_pixels
from .mat import mat_layout_name, mat_offset_mm, mat_scene
from .render import render, scene_truth
from .scene import (
    CameraSpec,
    Ink,
    Lighting,
    Scene,
    SceneMarker,
    SceneObject,
    SheetSpec,
    Speck,
    TableSpec,
    focal_from_fov,
    phone_exif,
)
from .truth import CameraTruth, MarkerTruth, ObjectTruth, Truth, VisibleTruth, save_scene

__all__ = [
    "CATEGORIES",
    "CameraSpec",
    "CameraTruth",
    "Ink",
    "Lighting",
    "MarkerTruth",
    "ObjectTruth",
    "Scene",
    "SceneMarker",
    "SceneObject",
    "SheetSpec",
    "Speck",
    "TableSpec",
    "Truth",
    "VisibleTruth",
    "demo_scene",
    "focal_from_fov",
    "mat_layout_name",
    "mat_offset_mm",
    "mat_scene",
    "phone_exif",
    "random_scene",
    "render",
    "save_scene",
    "scene_truth",
    "square_to_pixels",
]
