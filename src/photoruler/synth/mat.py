"""Seeded synthetic photos of the printed measuring mat (``photoruler mat``).

Convention: as in :mod:`photoruler.synth.scene`. The scene's frame is the FIRST scene marker's:
that is the first mat marker (in id order) that is printed in the photo; as every mat marker is
unrotated, the scene frame is the mat's own frame (:data:`photoruler.layouts.MAT_LAYOUTS`)
shifted by that marker's top-left corner (:func:`mat_offset_mm`), and scaled by the scene's
``print_scale`` when the print is stretched. Objects' lengths and widths do not depend on the
frame.

A mat scene holds: the mat's markers (``DICT_5X5_100``) at the layout's corners, on a sheet of
the paper's size, the title and the 100 mm check ruler as printed ink (never objects), ONE
loose DICT_5X5_50 marker of ``extra_marker_mm`` lying in the free area (so the single-marker
method can be compared on the very same photo), 1-6 paper-thin objects up to 250 mm long in the
free area (in 60 % of the scenes the first is a long one, 110-230 mm), and 0-3 mat markers covered: either left out of the print (the layout still lists
them) or under a finger resting on the sheet.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError
from ..layouts import MAT_DICTIONARY, MAT_FREE_AREA_MM, MAT_LAYOUTS, MAT_SPECS
from ..types import FloatArray
from . import geometry as geo
from .generate import (
    _EDGE_MARGIN_PX,
    _MIN_OBJECT_PX,
    DEFAULT_IMAGE_SIZE_PX,
    _dense,
    _hull_distance,
    _in_frame,
    _jitter,
    _object_color,
    _Profile,
    _random_object,
    _visible_hull,
)
from .scene import (
    CameraSpec,
    Ink,
    Lighting,
    Scene,
    SceneMarker,
    SceneObject,
    SheetSpec,
    TableSpec,
    focal_from_fov,
)

__all__ = ["MAT_PAPERS", "mat_layout_name", "mat_offset_mm", "mat_scene"]

#: Paper name -> mat layout name.
MAT_PAPERS = {"A4": "mat-a4", "Letter": "mat-letter", "A3": "mat-a3"}
_OBJECT_GAP_MM = 6.0
_FREE_INSET_MM = 5.0


def mat_layout_name(paper: str) -> str:
    """The layout name of the mat printed on ``paper`` ("A4", "Letter", "A3"; any case)."""
    for name, layout in MAT_PAPERS.items():
        if name.lower() == str(paper).strip().lower():
            return layout
    raise ConfigError(f"unknown mat paper {paper!r}; use one of {', '.join(MAT_PAPERS)}")


def mat_offset_mm(scene: Scene) -> tuple[float, float]:
    """Mat-frame position of the scene frame's origin (before any print stretch).

    ``scene_mm = print_scale * (mat_mm - offset)``.
    """
    ref = scene.markers[0]
    for layout in MAT_LAYOUTS.values():
        if ref.dictionary == layout.dictionary and ref.id in layout.corners_mm:
            tl = layout.corners_mm[ref.id][0]
            return (float(tl[0]), float(tl[1]))
    raise ConfigError("the scene's first marker is not a mat marker")


def _text_blobs(x: float, y: float, text: str, size_pt: float, align: str) -> list[FloatArray]:
    """Printed text as one small ink box per character (position and size as printed)."""
    from ..printables.page import PT_MM, text_width_mm

    em = size_pt * PT_MM
    width = text_width_mm(text, size_pt)
    x0 = x - width / 2 if align == "center" else (x - width if align == "right" else x)
    step = width / max(len(text), 1)
    out = []
    for k, ch in enumerate(text):
        if ch.isspace():
            continue
        tall = 0.72 * em if (ch.isupper() or ch.isdigit() or ch in "bdfhklt") else 0.52 * em
        a = x0 + k * step + 0.08 * step
        b = a + 0.78 * step
        out.append(np.array([[a, y - tall], [b, y - tall], [b, y], [a, y]]))
    return out


def _mat_ink_mm(paper: str) -> list[FloatArray]:
    """Rings (mat frame, mm) of everything the mat prints besides its markers."""
    from ..printables.compose import mat_page
    from ..printables.page import Fill, Text

    page = mat_page(paper=paper)
    rings: list[FloatArray] = []
    for item in page.items:
        if isinstance(item, Fill) and not item.tag.startswith("marker-"):
            for x, y, w, h in item.rects:
                rings.append(np.array([[x, y], [x + w, y], [x + w, y + h], [x, y + h]]))
        elif isinstance(item, Text):
            rings += _text_blobs(item.x_mm, item.y_mm, item.text, item.size_pt, item.align)
    return rings


def _finger(rng: np.random.Generator, corners: FloatArray, away: FloatArray) -> FloatArray:
    """A finger (a stadium 15-20 mm wide, 90 mm long) whose tip rests on a marker, pointing
    roughly ``away`` from the mat's middle (off the sheet)."""
    c = corners.mean(axis=0)
    side = float(np.linalg.norm(corners[1] - corners[0]))
    d = away / max(float(np.linalg.norm(away)), 1e-9)
    tip = c - float(rng.uniform(-0.15, 0.25)) * side * d
    ang = math.degrees(math.atan2(d[1], d[0])) + float(rng.uniform(-25.0, 25.0))
    width, length = float(rng.uniform(15.0, 20.0)), 90.0
    local = geo.footprint_local("rounded_rect", (length, width, width / 2 - 1e-6), 1.0, None)
    centre = tip + geo.rotation_2d(ang) @ np.array([length / 2, 0.0])
    return geo.orient_positive(geo.to_plane(local, (centre[0], centre[1]), ang))


def _long_object(rng: np.random.Generator, center: FloatArray, along_deg: float) -> SceneObject:
    """A long flat object (110-230 mm: a ruler, a spatula, a plank) roughly along the mat."""
    color, family = _object_color(rng, "mixed")
    length = float(rng.uniform(110.0, 230.0))
    width = float(rng.uniform(8.0, 35.0))
    kind = str(rng.choice(["rect", "rounded_rect"]))
    size: tuple[float, ...] = (length, width)
    if kind == "rounded_rect":
        size = (length, width, float(rng.uniform(1.0, width / 2)))
    return SceneObject(
        kind=kind,
        size_mm=size,
        center_mm=(float(center[0]), float(center[1])),
        rotation_deg=along_deg + float(rng.uniform(-30.0, 30.0)),
        color_bgr=color,
        texture=None if rng.random() < 0.7 else str(rng.choice(["stripes", "noise", "print"])),
        texture_seed=int(rng.integers(2**31)),
        name=f"{family}_long_{kind}",
    )


def _fit_distance(cam: CameraSpec, pts_mm: FloatArray, margin_px: float) -> float | None:
    """The smallest camera distance at which every point is in frame (bisection)."""
    lo, hi = 80.0, 3000.0
    if not _in_frame(_with_distance(cam, hi), pts_mm, margin_px):
        return None
    for _ in range(28):
        mid = 0.5 * (lo + hi)
        if _in_frame(_with_distance(cam, mid), pts_mm, margin_px):
            hi = mid
        else:
            lo = mid
    return hi


def _with_distance(cam: CameraSpec, d: float) -> CameraSpec:
    from dataclasses import replace

    return replace(cam, distance_mm=float(d))


def mat_scene(
    seed: int,
    *,
    paper: str = "A4",
    tilt_range: tuple[float, float] = (0.0, 55.0),
    n_objects: tuple[int, int] = (1, 6),
    extra_marker_mm: float | None = 50.0,
    covered: tuple[int, int] = (0, 3),
    stretch: tuple[float, float] = (1.0, 1.0),
    image_size_px: tuple[int, int] | None = None,
) -> Scene:
    """A random photo of the measuring mat, the same for the same arguments.

    Args:
        seed: any non-negative integer.
        paper: "A4", "Letter" or "A3" (the mat of that paper, see ``photoruler mat``).
        tilt_range: the camera's tilt from straight down, degrees (drawn uniformly).
        n_objects: least and most objects (paper-thin, 20-250 mm long, in the free area).
        extra_marker_mm: side of the loose DICT_5X5_50 marker in the free area; None for none.
        covered: least and most mat markers hidden (left out of the print, or under a finger).
        stretch: the print's ``(sx, sy)`` scale: (1, 1) is a print at 100 %; (1, 0.98) a print
            2 % short in y (the printer's "fit to page" in one direction). It applies to all
            printed ink, the loose marker included, not to objects or fingers.
        image_size_px: ``(width, height)``; default 1600 x 1200.

    The camera (65-75 degrees diagonal field of view, any azimuth and roll) looks at the mat's
    middle from the least distance at which every mat marker is in frame, times 1.0-1.15.

    Returns:
        A :class:`Scene` with ``category="mat"``; its first marker is a mat marker.

    Raises:
        ConfigError: bad arguments, or no valid layout found.
    """
    layout_name = mat_layout_name(paper)
    spec = MAT_SPECS[layout_name]
    layout = MAT_LAYOUTS[layout_name]
    lo_n, hi_n = int(n_objects[0]), int(n_objects[1])
    if not 0 <= lo_n <= hi_n:
        raise ConfigError(
            f"n_objects must be (least, most) with 0 <= least <= most, got {n_objects}"
        )
    if not 0 <= int(covered[0]) <= int(covered[1]) <= spec.count - 4:
        raise ConfigError(f"covered must be within 0..{spec.count - 4}, got {covered}")
    if not 0.0 <= tilt_range[0] <= tilt_range[1] < 80.0:
        raise ConfigError(f"tilt_range must be within [0, 80) degrees, got {tilt_range}")
    w, h = image_size_px if image_size_px is not None else DEFAULT_IMAGE_SIZE_PX
    sxy = np.array([float(stretch[0]), float(stretch[1])])
    paper_idx = list(MAT_PAPERS).index(next(k for k, v in MAT_PAPERS.items() if v == layout_name))
    rng = np.random.default_rng([int(seed), 7919, paper_idx, int(w), int(h)])
    ids = sorted(layout.corners_mm)
    for _attempt in range(200):
        scene = _try_mat(
            rng, seed, layout_name, ids, (w, h), tilt_range, (lo_n, hi_n), extra_marker_mm,
            covered, sxy,
        )  # fmt: skip
        if scene is not None:
            return scene
    raise ConfigError(f"no valid mat layout found for a {w}x{h} image (seed {seed})")


def _try_mat(
    rng: np.random.Generator,
    seed: int,
    layout_name: str,
    ids: list[int],
    size: tuple[int, int],
    tilt_range: tuple[float, float],
    n_objects: tuple[int, int],
    extra_marker_mm: float | None,
    covered: tuple[int, int],
    sxy: FloatArray,
) -> Scene | None:
    layout = MAT_LAYOUTS[layout_name]
    mspec = MAT_SPECS[layout_name]
    w, h = size
    n_cov = int(rng.integers(covered[0], covered[1] + 1))
    hidden = sorted(int(i) for i in rng.choice(ids, size=n_cov, replace=False)) if n_cov else []
    how = {i: ("absent" if rng.random() < 0.5 else "finger") for i in hidden}
    printed_ids = [i for i in ids if how.get(i) != "absent"]
    ref_tl = layout.corners_mm[printed_ids[0]][0]

    def to_scene(p: FloatArray) -> FloatArray:  # mat mm -> physical scene mm
        return np.asarray((np.asarray(p, dtype=np.float64) - ref_tl) * sxy)

    pw, ph = mspec.paper_size_mm
    sheet_centre = to_scene(np.array([pw / 2, ph / 2]))
    v = float(rng.uniform(232, 250))
    sheet = SheetSpec(
        paper="Letter" if mspec.paper == "letter" else mspec.paper,
        size_mm=(pw, ph),
        center_mm=(float(sheet_centre[0]), float(sheet_centre[1])),
        rotation_deg=0.0,
        color_bgr=_jitter(rng, (v + 2, v, v - 2), 3),
    )
    ink_col = _jitter(rng, (26, 26, 28), 6)
    markers = [
        SceneMarker(
            dictionary=MAT_DICTIONARY,
            id=i,
            size_mm=mspec.marker_mm,
            tl_mm=(
                float(layout.corners_mm[i][0][0] - ref_tl[0]),
                float(layout.corners_mm[i][0][1] - ref_tl[1]),
            ),
            rotation_deg=0.0,
            ink_bgr=ink_col,
        )
        for i in printed_ids
    ]
    all_corners = np.concatenate([to_scene(layout.corners_mm[i]) for i in ids])
    # camera
    fov = float(rng.uniform(65.0, 75.0))
    target = sheet_centre + rng.uniform(-0.06, 0.06, 2) * np.array([pw, ph])
    cam = CameraSpec(
        image_size_px=(w, h),
        focal_px=focal_from_fov((w, h), fov),
        tilt_deg=float(rng.uniform(*tilt_range)),
        azimuth_deg=float(rng.uniform(0, 360)),
        roll_deg=float(rng.uniform(0, 360)),
        distance_mm=500.0,
        target_mm=(float(target[0]), float(target[1])),
    )
    quiet = mspec.marker_mm / 7.0
    grown = np.concatenate(
        [
            to_scene(layout.corners_mm[i] + np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * quiet)
            for i in ids
        ]
    )
    d_min = _fit_distance(cam, grown, 10.0)
    if d_min is None:
        return None
    cam = _with_distance(cam, d_min * float(rng.uniform(1.0, 1.15)))
    if not _in_frame(cam, all_corners, 10.0):
        return None
    # the printed title, ruler and instructions (nominal print coordinates, scene frame)
    inks = [
        Ink(ring - ref_tl, color_bgr=ink_col, printed=True) for ring in _mat_ink_mm(mspec.paper)
    ]
    # fingers over some markers, pointing off the sheet
    mid = np.array([pw / 2, ph / 2])
    skin = _jitter(rng, (110, 140, 190), 20)
    for i in hidden:
        if how[i] == "finger":
            c = layout.corners_mm[i]
            ring_mat = _finger(rng, c, c.mean(axis=0) - mid)
            inks.append(Ink(to_scene(ring_mat), color_bgr=skin, printed=False))
    # the free area (physical), shrunk
    x0, y0, x1, y1 = MAT_FREE_AREA_MM[layout_name]
    free = geo.orient_positive(
        to_scene(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64))
    )
    inner = geo.offset_convex(free, _FREE_INSET_MM)
    keep_out: list[FloatArray] = []
    if extra_marker_mm is not None:
        extra = None
        s = float(extra_marker_mm)
        for _ in range(200):
            c = rng.uniform(inner.min(axis=0), inner.max(axis=0))
            rot = (
                float(rng.choice([0.0, 90.0, 180.0, 270.0]))
                if rng.random() < 0.6
                else float(rng.uniform(0, 360))
            )
            tl = c - geo.rotation_2d(rot) @ np.array([s / 2, s / 2])
            # the loose marker is printed too: its nominal pose, stretched by the renderer
            cand = SceneMarker(
                dictionary="DICT_5X5_50",
                id=int(rng.integers(0, 50)),
                size_mm=s,
                tl_mm=(float(tl[0] / sxy[0]), float(tl[1] / sxy[1])),
                rotation_deg=rot,
                ink_bgr=_jitter(rng, (26, 26, 28), 6),
            )
            qz = cand.quiet_zone_mm(1.0) * sxy
            if np.all(geo.point_in_convex(inner, qz)):
                extra = cand
                keep_out.append(geo.orient_positive(qz))
                break
        if extra is None:
            return None
        markers.append(extra)
    prof = _Profile(tilt_range, (0.0, 0.0), n_objects, "thin", "mixed", "soft")
    n_obj = int(rng.integers(n_objects[0], n_objects[1] + 1))
    want_long = rng.random() < 0.6  # the first object is a long one
    objects: list[SceneObject] = []
    hulls: list[FloatArray] = []
    for _ in range(n_obj * 60):
        if len(objects) >= n_obj:
            break
        c = rng.uniform(inner.min(axis=0), inner.max(axis=0))
        if not objects and want_long:
            obj = _long_object(rng, c, 90.0 if y1 - y0 > x1 - x0 else 0.0)
        else:
            obj = _random_object(rng, prof, c)
        foot = obj.outline_mm(1.0)
        if not np.all(geo.point_in_convex(inner, foot)):
            continue
        vis = _visible_hull(cam, obj)
        if not _in_frame(cam, _dense(vis, 2.0), _EDGE_MARGIN_PX):
            continue
        if any(_hull_distance(vis, o) < _OBJECT_GAP_MM for o in keep_out + hulls):
            continue
        if geo.min_area_rect(cam.project(_dense(vis, 2.0)))[2] < _MIN_OBJECT_PX:
            continue
        objects.append(obj)
        hulls.append(vis)
    if len(objects) < n_objects[0]:
        return None
    lighting = Lighting(
        field_min=float(rng.uniform(0.82, 1.0)),
        field_seed=int(rng.integers(2**31)),
        vignetting=float(rng.uniform(0.03, 0.15)),
        shadow_azimuth_deg=float(rng.uniform(0, 360)),
        shadow_offset_mm=float(rng.uniform(1.0, 3.0)),
        shadow_per_height=float(rng.uniform(0.3, 1.0)),
        penumbra_mm=float(rng.uniform(3.0, 10.0)),
        shadow_darkness=float(rng.uniform(0.1, 0.2)),
    )
    tv = float(rng.uniform(50, 170))
    table = TableSpec(
        kind=str(rng.choice(["wood", "granite", "plain"], p=[0.5, 0.35, 0.15])),
        color_bgr=_jitter(rng, (tv * 0.7, tv * 0.9, tv * 1.2), 10),
        scale_mm=float(rng.uniform(2.0, 8.0)),
        contrast=float(rng.uniform(0.1, 0.25)),
        seed=int(rng.integers(2**31)),
    )
    n_px = w * h
    return Scene(
        camera=cam,
        markers=tuple(markers),
        objects=tuple(objects),
        sheet=sheet,
        table=table,
        lighting=lighting,
        noise_sigma=float(rng.uniform(1.0, 4.0)),
        blur_sigma_px=float(rng.uniform(0.4, 1.2)),
        jpeg_quality=None if rng.random() < 0.5 else int(rng.integers(80, 96)),
        supersample=3 if n_px <= 3_200_000 else (2 if n_px <= 8_000_000 else 1),
        seed=int(seed),
        category="mat",
        inks=tuple(inks),
        print_scale=(float(sxy[0]), float(sxy[1])),
    )
