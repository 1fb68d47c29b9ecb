"""Seeded scene generation: :func:`random_scene` per category, and the fixed :func:`demo_scene`.

Convention: as in :mod:`photoruler.synth.scene` (plane mm in the first marker's frame, heights
positive towards the camera, image pixels with integer = pixel centre).

Scenes are laid out in the sheet's own frame (origin at its centre, axes along its edges) and
finally moved into the reference marker's frame, so every choice is drawn from one
``numpy.random.Generator`` seeded by ``(seed, category)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..errors import ConfigError
from ..types import FloatArray
from . import geometry as geo
from .scene import (
    PAPER_SIZES_MM,
    CameraSpec,
    Color,
    Lighting,
    Scene,
    SceneMarker,
    SceneObject,
    SheetSpec,
    Speck,
    TableSpec,
    focal_from_fov,
)

CATEGORIES = (
    "flat",
    "tilt_mid",
    "tilt_steep",
    "shadows",
    "small_marker",
    "clutter",
    "light_grey",
    "thick",
    "lens",
    "across_edge",
)
DEFAULT_IMAGE_SIZE_PX = (1600, 1200)
SMALL_MARKER_IMAGE_SIZE_PX = (1920, 1080)
_EDGE_MARGIN_PX = 6.0
_MIN_OBJECT_PX = 8.0


@dataclass(frozen=True, slots=True)
class _Profile:
    tilt: tuple[float, float]
    distance: tuple[float, float]
    objects: tuple[int, int]
    heights: str  # "thin" (<= 2 mm) or "thick"
    colors: str  # "mixed" or "light_grey"
    shadows: str  # "soft" or "strong"
    gap_mm: float = 6.0
    max_length_mm: float = 250.0


_PROFILES = {
    "flat": _Profile((0.0, 5.0), (250.0, 650.0), (1, 4), "thin", "mixed", "soft"),
    "tilt_mid": _Profile((15.0, 35.0), (250.0, 650.0), (1, 4), "thin", "mixed", "soft"),
    "tilt_steep": _Profile((35.0, 55.0), (250.0, 600.0), (1, 4), "thin", "mixed", "soft"),
    "shadows": _Profile((0.0, 35.0), (250.0, 650.0), (1, 4), "thin", "mixed", "strong"),
    "small_marker": _Profile((0.0, 30.0), (450.0, 800.0), (1, 4), "thin", "mixed", "soft"),
    "clutter": _Profile((0.0, 30.0), (420.0, 800.0), (5, 8), "thin", "mixed", "soft", 4.0, 120.0),
    "light_grey": _Profile((0.0, 30.0), (250.0, 650.0), (1, 4), "thin", "light_grey", "soft"),
    "thick": _Profile((0.0, 45.0), (300.0, 700.0), (1, 4), "thick", "mixed", "soft", 8.0),
    "lens": _Profile((0.0, 20.0), (250.0, 600.0), (1, 4), "thin", "mixed", "soft"),
    "across_edge": _Profile(
        (0.0, 30.0), (420.0, 800.0), (2, 5), "thin", "mixed", "soft", 4.0, 120.0
    ),
}
_WHOLE_SHEET = ("clutter", "across_edge")  # the whole sheet in view, the table around it


# --------------------------------------------------------------------------- helpers


def _jitter(rng: np.random.Generator, color: tuple[float, float, float], amount: float) -> Color:
    c = np.clip(np.asarray(color) + rng.uniform(-amount, amount, 3), 0, 255)
    return (int(c[0]), int(c[1]), int(c[2]))


def _object_color(rng: np.random.Generator, palette: str) -> tuple[Color, str]:
    if palette == "light_grey":
        v = rng.uniform(170, 205)
        return _jitter(rng, (v, v, v), 4), "light_grey"
    family = str(
        rng.choice(
            ["black", "dark", "mid_grey", "saturated", "light_grey"],
            p=[0.18, 0.22, 0.2, 0.28, 0.12],
        )
    )
    if family == "black":
        v = rng.uniform(15, 35)
        return _jitter(rng, (v, v, v), 3), family
    if family == "dark":
        base = [(60, 55, 50), (40, 50, 80), (70, 45, 35), (45, 70, 45)][int(rng.integers(4))]
        return _jitter(rng, base, 12), family
    if family == "mid_grey":
        v = rng.uniform(105, 150)
        return _jitter(rng, (v, v, v), 5), family
    if family == "saturated":
        base = [(40, 40, 200), (200, 80, 20), (60, 160, 40), (40, 205, 230)][int(rng.integers(4))]
        return _jitter(rng, base, 18), family
    v = rng.uniform(170, 205)
    return _jitter(rng, (v, v, v), 4), family


def leaf_vertices(
    rng: np.random.Generator, length_mm: float, width_mm: float, n: int = 96
) -> FloatArray:
    """An irregular leaf-like outline (pointed ends, gentle serration), centred, long axis +x."""
    t = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    x = 0.5 * length_mm * np.cos(t)
    profile = np.abs(np.sin(t)) ** 0.85 * (1.0 + 0.18 * np.cos(t))
    y = 0.5 * width_mm * np.sign(np.sin(t)) * profile
    k = int(rng.integers(5, 11))
    amp = rng.uniform(0.0, 0.06) * width_mm
    phase = rng.uniform(0, 2 * math.pi)
    wob = amp * np.sin(k * t + phase) * np.abs(np.sin(t))
    y = y + np.sign(np.sin(t)) * wob
    pts = np.column_stack([x, y])
    pts[np.abs(np.sin(t)) < 1e-12, 1] = 0.0
    return geo.orient_positive(pts)


def _hull_distance(a: FloatArray, b: FloatArray) -> float:
    """Distance between two convex rings; 0 when they overlap."""
    if len(geo.intersect_convex(a, b)) >= 3:
        return 0.0
    da = _dense(a, 1.0)
    db = _dense(b, 1.0)
    d = da[:, None, :] - db[None, :, :]
    return float(np.sqrt((d * d).sum(axis=2).min()))


def _dense(ring: FloatArray, step: float) -> FloatArray:
    out = []
    for i in range(len(ring)):
        a, b = ring[i], ring[(i + 1) % len(ring)]
        k = max(1, math.ceil(float(np.linalg.norm(b - a)) / step))
        out.append(a + np.linspace(0, 1, k, endpoint=False)[:, None] * (b - a))
    return np.vstack(out)


def _visible_hull(cam: CameraSpec, obj: SceneObject) -> FloatArray:
    foot = obj.outline_mm(1.0)
    if obj.thin:
        return geo.convex_hull(foot)
    c = cam.center_mm
    top = c[:2] + (foot - c[:2]) * (c[2] / (c[2] - obj.height_mm))
    return geo.convex_hull(np.vstack([foot, top]))


def _in_frame(cam: CameraSpec, pts_mm: FloatArray, margin_px: float) -> bool:
    camz = cam.to_camera(pts_mm)[:, 2]
    if camz.min() <= 10.0:
        return False
    px = cam.project(pts_mm)
    w, h = cam.image_size_px
    return bool(
        px[:, 0].min() >= margin_px
        and px[:, 1].min() >= margin_px
        and px[:, 0].max() <= w - 1 - margin_px
        and px[:, 1].max() <= h - 1 - margin_px
    )


def _sample_ground(rng: np.random.Generator, cam: CameraSpec, inset: float = 0.05) -> FloatArray:
    """A plane point seen at a uniformly random image position (distortion honoured)."""
    w, h = cam.image_size_px
    px = np.array(
        [[rng.uniform(inset * w, (1 - inset) * w), rng.uniform(inset * h, (1 - inset) * h)]]
    )
    k = cam.matrix
    und = cam.undistort_normalized((px - k[:2, 2]) / k[0, 0]) * k[0, 0] + k[:2, 2]
    return np.asarray(cam.ground_point(und)[0])


def _local_scale(cam: CameraSpec, p: FloatArray) -> float:
    """Image pixels per mm at plane point ``p`` (geometric mean of the two axes)."""
    e = 0.5
    q = cam.project(np.array([p, p + np.array([e, 0.0]), p + np.array([0.0, e])]))
    jac = np.column_stack([(q[1] - q[0]) / e, (q[2] - q[0]) / e])
    return math.sqrt(abs(float(np.linalg.det(jac))))


# --------------------------------------------------------------------------- objects


def _random_object(rng: np.random.Generator, prof: _Profile, center: FloatArray) -> SceneObject:
    if prof.heights == "thick":
        kind = str(rng.choice(["rect", "rounded_rect", "circle"], p=[0.35, 0.35, 0.3]))
    else:
        kind = str(
            rng.choice(
                ["rect", "rounded_rect", "circle", "pen", "polygon"], p=[0.2, 0.25, 0.2, 0.15, 0.2]
            )
        )
    color, family = _object_color(rng, prof.colors)
    top = prof.max_length_mm
    verts = None
    if kind == "circle":
        size: tuple[float, ...] = (float(rng.uniform(18.0, min(100.0, top))),)
    elif kind == "pen":
        size = (float(rng.uniform(90.0, min(160.0, top))), float(rng.uniform(7.0, 12.0)))
    elif kind == "polygon":
        length = float(math.exp(rng.uniform(math.log(25.0), math.log(min(150.0, top)))))
        width = length * float(rng.uniform(0.3, 0.8))
        verts = leaf_vertices(rng, length, width)
        size = ()
    else:
        length = float(math.exp(rng.uniform(math.log(20.0), math.log(top))))
        width = max(8.0, length * float(rng.uniform(0.15, 1.0)))
        length = max(length, width)
        if kind == "rounded_rect":
            r = float(rng.uniform(1.0, min(15.0, width / 2)))
            size = (length, width, r)
        else:
            size = (length, width)
    if prof.heights == "thick":
        height = float(rng.uniform(10.0, 40.0))
    else:  # paper-thin: drawn as the footprint, so the visible outline is the footprint
        height = 0.0
    texture = None
    if kind != "pen" and rng.random() < 0.3:
        texture = str(rng.choice(["stripes", "noise", "print"]))
    return SceneObject(
        kind=kind,
        size_mm=size,
        center_mm=(float(center[0]), float(center[1])),
        rotation_deg=float(rng.uniform(0.0, 360.0)),
        height_mm=height,
        color_bgr=color,
        texture=texture,
        texture_seed=int(rng.integers(2**31)),
        vertices_mm=verts,
        name=f"{family}_{kind}",
    )


# --------------------------------------------------------------------------- layout


@dataclass(frozen=True, slots=True)
class _Layout:
    camera: CameraSpec
    sheet: SheetSpec
    marker: SceneMarker
    objects: tuple[SceneObject, ...]
    specks: tuple[Speck, ...]


def _to_reference(lay: _Layout) -> _Layout:
    """Move everything laid out in the sheet frame into the marker's reference frame."""
    theta = lay.marker.rotation_deg
    r_inv = geo.rotation_2d(-theta)
    t = np.asarray(lay.marker.tl_mm)

    def pt(p: tuple[float, float]) -> tuple[float, float]:
        q = r_inv @ (np.asarray(p, dtype=float) - t)
        return (float(q[0]), float(q[1]))

    cam, sheet = lay.camera, lay.sheet
    return _Layout(
        camera=replace(
            cam, target_mm=pt(cam.target_mm), azimuth_deg=(cam.azimuth_deg - theta) % 360.0
        ),
        sheet=replace(
            sheet, center_mm=pt(sheet.center_mm), rotation_deg=(sheet.rotation_deg - theta) % 360.0
        ),
        marker=replace(lay.marker, tl_mm=(0.0, 0.0), rotation_deg=0.0),
        objects=tuple(
            replace(o, center_mm=pt(o.center_mm), rotation_deg=(o.rotation_deg - theta) % 360.0)
            for o in lay.objects
        ),
        specks=tuple(replace(sp, center_mm=pt(sp.center_mm)) for sp in lay.specks),
    )


def random_scene(
    seed: int,
    category: str = "flat",
    *,
    image_size_px: tuple[int, int] | None = None,
) -> Scene:
    """A random scene of one category, the same for the same ``(seed, category, size)``.

    Every category: one DICT_5X5_50 marker (30-100 mm, 100 px to 30 % of the short image side,
    with a one-module quiet zone, on the sheet), a 65-75 degree diagonal field of view, roll and
    azimuth anywhere, 1-4 paper-thin objects (drawn as their footprint; 20-250 mm long, 6 mm
    apart and from the quiet zone, fully inside the image, at least 8 px wide), mixed colours,
    some textured, soft shadows, mild uneven light, noise 1-4 levels, blur 0.4-1.2 px, JPEG
    80-95 half the time, dust specks (never objects) in half the scenes. Then per category:

    * ``flat`` tilt 0-5; ``tilt_mid`` 15-35; ``tilt_steep`` 35-55 degrees;
    * ``shadows``: tilt 0-35, shadows 25-35 % dark, light field down to 0.65, strong vignetting;
    * ``small_marker``: 1920 x 1080 by default, the marker 60-90 px wide;
    * ``clutter``: 5-8 objects up to 120 mm, the whole sheet in view with table around it;
    * ``light_grey``: objects BGR 170-205 on paper 225-245;
    * ``thick``: boxes and cylinders 10-40 mm high (side walls drawn), tilt 0-45;
    * ``lens``: radial distortion k1 in [-0.25, -0.1], k2 in [0, 0.03], objects near the edges;
    * ``across_edge``: as ``clutter`` with 2-5 objects, the first of them laid across the
      sheet's edge (its centre on the edge, 20-80 % along it): part of it over the table.

    Args:
        seed: any non-negative integer.
        category: one of ``CATEGORIES``.
        image_size_px: ``(width, height)``; default 1600 x 1200 (1920 x 1080 for small_marker).

    Returns:
        A :class:`Scene` whose first (and only) marker is at the origin of the plane frame.

    Raises:
        ConfigError: unknown category, or no valid layout found for this image size.
    """
    if category not in CATEGORIES:
        raise ConfigError(
            f"unknown scene category {category!r}; use one of {', '.join(CATEGORIES)}"
        )
    if image_size_px is None:
        image_size_px = (
            SMALL_MARKER_IMAGE_SIZE_PX if category == "small_marker" else (DEFAULT_IMAGE_SIZE_PX)
        )
    w, h = int(image_size_px[0]), int(image_size_px[1])
    prof = _PROFILES[category]
    rng = np.random.default_rng([int(seed), CATEGORIES.index(category), w, h])
    for _attempt in range(300):
        found = _try_layout(rng, prof, category, (w, h))
        if found is not None:
            lay = found
            break
    else:
        raise ConfigError(f"no valid {category} layout found for a {w}x{h} image (seed {seed})")
    shadows_strong = prof.shadows == "strong"
    lighting = Lighting(
        field_min=float(rng.uniform(0.65, 0.8) if shadows_strong else rng.uniform(0.82, 1.0)),
        field_seed=int(rng.integers(2**31)),
        vignetting=float(rng.uniform(0.15, 0.3) if shadows_strong else rng.uniform(0.03, 0.15)),
        shadow_azimuth_deg=float(rng.uniform(0, 360)),
        shadow_offset_mm=float(rng.uniform(1.0, 3.0)),
        shadow_per_height=float(rng.uniform(0.5, 1.2) if shadows_strong else rng.uniform(0.3, 1.0)),
        penumbra_mm=float(rng.uniform(3.0, 10.0)),
        shadow_darkness=float(rng.uniform(0.25, 0.35) if shadows_strong else rng.uniform(0.1, 0.2)),
    )
    table_kind = str(rng.choice(["wood", "granite", "plain"], p=[0.5, 0.35, 0.15]))
    if table_kind == "wood":
        tcol = _jitter(
            rng,
            [(40, 75, 120), (60, 100, 150), (30, 50, 80), (90, 140, 185)][int(rng.integers(4))],
            12,
        )
        scale, contrast = float(rng.uniform(3.0, 10.0)), float(rng.uniform(0.12, 0.3))
    elif table_kind == "granite":
        v = float(rng.uniform(60, 170))
        tcol = _jitter(rng, (v, v, v), 10)
        scale, contrast = float(rng.uniform(1.0, 4.0)), float(rng.uniform(0.1, 0.3))
    else:
        v = float(rng.uniform(40, 200))
        tcol = _jitter(rng, (v, v * 0.97, v * 0.93), 8)
        scale, contrast = 10.0, float(rng.uniform(0.05, 0.2))
    table = TableSpec(
        kind=table_kind,
        color_bgr=tcol,
        scale_mm=scale,
        contrast=contrast,
        seed=int(rng.integers(2**31)),
    )
    jpeg = None if rng.random() < 0.5 else int(rng.integers(80, 96))
    n_px = w * h
    return Scene(
        camera=lay.camera,
        markers=(lay.marker,),
        objects=lay.objects,
        sheet=lay.sheet,
        table=table,
        lighting=lighting,
        specks=lay.specks,
        noise_sigma=float(rng.uniform(1.0, 4.0)),
        blur_sigma_px=float(rng.uniform(0.4, 1.2)),
        jpeg_quality=jpeg,
        supersample=3 if n_px <= 3_200_000 else (2 if n_px <= 8_000_000 else 1),
        seed=int(seed),
        category=category,
    )


def square_to_pixels(scene: Scene, off_deg: float = 0.0) -> Scene:
    """The scene with its camera rolled so that the reference marker's top side (TL -> TR)
    runs ``off_deg`` degrees from the nearest image axis, as when a phone is held square
    over a marker laid square on the table. Such sides cross few pixel rows or columns, so
    their edge crossings sample few sub-pixel phases (see ``photoruler.markers``: pixel
    locking). The roll turns the image about its centre: of the four such rolls, the least
    that keeps the marker (and a quiet zone's width around it) inside the frame is taken, the
    least of all where none does; an object turned out of the frame is one of the truth's
    ``touches_border`` objects.
    """
    if not -45.0 < off_deg < 45.0:
        raise ConfigError(f"off_deg must be in (-45, 45), got {off_deg}")
    side = scene.markers[0].size_mm
    square = np.array([[0.0, 0.0], [side, 0.0], [side, side], [0.0, side]])
    w, h = scene.camera.image_size_px
    turned = []
    for quarter in (0.0, 90.0, -90.0, 180.0):
        cam = replace(scene.camera, roll_deg=scene.camera.roll_deg + quarter)
        for _ in range(4):  # the side's angle follows the roll nearly one for one
            a, b = cam.project(square[:2])
            angle = math.degrees(math.atan2(b[1] - a[1], b[0] - a[0]))
            off = (angle + 45.0) % 90.0 - 45.0
            cam = replace(cam, roll_deg=cam.roll_deg + off - off_deg)
        px = cam.project(square)
        margin = float(np.mean(np.linalg.norm(np.roll(px, -1, axis=0) - px, axis=1))) / 7.0
        inside = bool(np.all((px >= margin) & (px <= np.array([w - 1, h - 1]) - margin)))
        turned.append((not inside, abs(cam.roll_deg - scene.camera.roll_deg), cam))
    return replace(scene, camera=min(turned, key=lambda t: t[:2])[2])


def _try_layout(
    rng: np.random.Generator, prof: _Profile, category: str, size: tuple[int, int]
) -> _Layout | None:
    w, h = size
    # sheet, in its own frame
    paper = str(
        rng.choice(
            ["A4", "Letter", "A3"],
            p=[0.3, 0.2, 0.5] if category in _WHOLE_SHEET else [0.55, 0.25, 0.2],
        )
    )
    long_side, short_side = PAPER_SIZES_MM[paper]
    sheet_size = (long_side, short_side) if rng.random() < 0.6 else (short_side, long_side)
    v = float(rng.uniform(225, 245) if category == "light_grey" else rng.uniform(228, 250))
    paper_color = _jitter(rng, (v + 2, v, v - 2), 3)
    fills = category not in _WHOLE_SHEET and rng.random() < 0.1
    sheet = SheetSpec(paper=paper, size_mm=sheet_size, color_bgr=paper_color, fills_frame=fills)
    sheet_ring = (
        sheet.corners_mm()
        if not fills
        else geo.orient_positive(
            np.array([[-3000.0, -3000.0], [3000.0, -3000.0], [3000.0, 3000.0], [-3000.0, 3000.0]])
        )
    )
    # camera
    fov = float(rng.uniform(65.0, 75.0))
    k1 = float(rng.uniform(-0.25, -0.1)) if category == "lens" else 0.0
    k2 = float(rng.uniform(0.0, 0.03)) if category == "lens" else 0.0
    target = np.asarray(rng.uniform(-0.2, 0.2, 2)) * np.asarray(sheet_size)
    cam = CameraSpec(
        image_size_px=(w, h),
        focal_px=focal_from_fov((w, h), fov),
        tilt_deg=float(rng.uniform(*prof.tilt)),
        azimuth_deg=float(rng.uniform(0, 360)),
        roll_deg=float(rng.uniform(0, 360)),
        distance_mm=float(rng.uniform(*prof.distance)),
        target_mm=(float(target[0]), float(target[1])),
        k1=k1,
        k2=k2,
    )
    if category in _WHOLE_SHEET and not _in_frame(cam, _dense(sheet.corners_mm(), 5.0), 10.0):
        return None
    # marker
    safe = geo.offset_convex(sheet_ring, 3.0)
    if len(safe) < 3:
        return None
    marker = None
    for _ in range(40):
        c = _sample_ground(rng, cam, 0.08)
        if not np.all(np.isfinite(c)):
            continue
        scale = _local_scale(cam, c)
        if category == "small_marker":
            size_mm = float(rng.uniform(60.0, 90.0)) / scale
            if not 12.0 <= size_mm <= 80.0:
                continue
        else:
            lo_px = min(100.0, 0.2 * min(w, h))
            options = [
                s
                for s in (30.0, 40.0, 50.0, 60.0, 75.0, 80.0, 100.0)
                if lo_px <= s * scale <= 0.3 * min(w, h)
            ]
            if not options:
                continue
            size_mm = float(rng.choice(options))
        rot = (
            float(rng.choice([0.0, 90.0, 180.0, 270.0]))
            if rng.random() < 0.75
            else float(rng.uniform(0, 360))
        )
        tl = c - geo.rotation_2d(rot) @ np.array([size_mm / 2, size_mm / 2])
        cand = SceneMarker(
            dictionary="DICT_5X5_50",
            id=int(rng.integers(0, 50)),
            size_mm=size_mm,
            tl_mm=(float(tl[0]), float(tl[1])),
            rotation_deg=rot,
            ink_bgr=_jitter(rng, (26, 26, 28), 6),
        )
        qz = cand.quiet_zone_mm(1.0)
        if not np.all(geo.point_in_convex(safe, qz)) or not _in_frame(cam, qz, 8.0):
            continue
        if category == "small_marker":
            side = cam.project(cand.corners_mm())
            side_px = float(np.mean(np.linalg.norm(np.roll(side, -1, axis=0) - side, axis=1)))
            if not 60.0 <= side_px <= 90.0:
                continue
        marker = cand
        break
    if marker is None:
        return None
    keep_out = [geo.orient_positive(marker.quiet_zone_mm(1.0))]
    # objects
    n_obj = int(rng.integers(prof.objects[0], prof.objects[1] + 1))
    objects: list[SceneObject] = []
    hulls: list[FloatArray] = []
    sheet_inner = geo.offset_convex(sheet_ring, 4.0)
    for _ in range(n_obj * 40):
        if len(objects) >= n_obj:
            break
        across = category == "across_edge" and not objects
        if across:  # centred on one of the sheet's edges, 20-80 % along it
            ring = sheet.corners_mm()
            i = int(rng.integers(len(ring)))
            c = ring[i] + float(rng.uniform(0.2, 0.8)) * (ring[(i + 1) % len(ring)] - ring[i])
        else:
            c = _sample_ground(rng, cam, 0.03)
        if not np.all(np.isfinite(c)):
            continue
        obj = _random_object(rng, prof, c)
        foot = obj.outline_mm(1.0)
        if not across and not np.all(geo.point_in_convex(sheet_inner, foot)):
            continue
        vis = _visible_hull(cam, obj)
        if not _in_frame(cam, _dense(vis, 2.0), _EDGE_MARGIN_PX):
            continue
        if any(_hull_distance(vis, o) < prof.gap_mm for o in keep_out + hulls):
            continue
        px = cam.project(_dense(vis, 2.0))
        if geo.min_area_rect(px)[2] < _MIN_OBJECT_PX:
            continue
        if category == "lens":
            ctr = px.mean(axis=0) - np.array([(w - 1) / 2, (h - 1) / 2])
            if np.hypot(*ctr) < 0.5 * math.hypot(w, h) / 2:
                continue
        objects.append(obj)
        hulls.append(vis)
    if len(objects) < (prof.objects[0] if category in _WHOLE_SHEET else 1):
        return None
    # dust specks: tiny, on the paper, away from everything measured
    specks: list[Speck] = []
    if category not in _WHOLE_SHEET and rng.random() < 0.5:
        for _ in range(60):
            if len(specks) >= 8:
                break
            c = _sample_ground(rng, cam, 0.05)
            if not np.all(np.isfinite(c)) or not geo.point_in_convex(safe, c[None])[0]:
                continue
            d = float(rng.uniform(0.2, 0.8))
            dot = geo.orient_positive(geo.arc_points((c[0], c[1]), 3.0, 0, 2 * math.pi, 1.0)[:-1])
            if any(_hull_distance(dot, o) < 4.0 for o in keep_out + hulls):
                continue
            specks.append(Speck((float(c[0]), float(c[1])), d, float(rng.uniform(0.3, 0.7))))
    return _to_reference(_Layout(cam, sheet, marker, tuple(objects), tuple(specks)))


# --------------------------------------------------------------------------- demo


def demo_scene() -> Scene:
    """The fixed built-in example used by ``photoruler demo``.

    A 1600 x 1200 photo at about 30 degrees tilt of an A4 sheet with a 50 mm DICT_5X5_50 marker
    (id 7) and five objects: a dark TV remote (177 x 45 mm rounded rectangle), a blue credit card
    (85.6 x 53.98 mm, r = 3.2 mm), a mid-grey coin (24.25 mm), a thin black pen (140 x 9 mm) and a
    light-grey leaf; soft shadows.
    """
    rng = np.random.default_rng(20240607)
    leaf = leaf_vertices(rng, 74.0, 36.0)
    objects = (
        SceneObject(
            "rounded_rect",
            (177.0, 45.0, 9.0),
            (180.0, 24.0),
            2.5,
            0.0,
            (52, 47, 44),
            texture="print",
            texture_seed=3,
            name="tv_remote",
        ),
        SceneObject(
            "rounded_rect",
            (85.6, 53.98, 3.2),
            (62.0, 118.0),
            -11.0,
            0.0,
            (190, 92, 18),
            texture="print",
            texture_seed=5,
            name="credit_card",
        ),
        SceneObject("circle", (24.25,), (137.0, 84.0), 0.0, 0.0, (128, 126, 122), name="coin"),
        SceneObject("pen", (140.0, 9.0), (192.0, 168.0), -4.0, 0.0, (24, 24, 26), name="pen"),
        SceneObject(
            "polygon", (), (222.0, 98.0), 28.0, 0.0, (192, 196, 194), vertices_mm=leaf, name="leaf"
        ),
    )
    camera = CameraSpec(
        image_size_px=(1600, 1200),
        focal_px=focal_from_fov((1600, 1200), 70.0),
        tilt_deg=30.0,
        azimuth_deg=8.0,
        roll_deg=4.0,
        distance_mm=390.0,
        target_mm=(136.0, 96.0),
    )
    return Scene(
        camera=camera,
        markers=(SceneMarker("DICT_5X5_50", 7, 50.0),),
        objects=objects,
        sheet=SheetSpec("A4", (297.0, 210.0), (133.5, 90.0), 0.0, (236, 239, 240)),
        table=TableSpec("wood", (58, 96, 142), 6.0, 0.22, seed=7),
        lighting=Lighting(
            field_min=0.82,
            field_seed=5,
            vignetting=0.12,
            shadow_azimuth_deg=55.0,
            shadow_offset_mm=2.0,
            shadow_per_height=0.8,
            penumbra_mm=5.0,
            shadow_darkness=0.22,
        ),
        specks=(
            Speck((100.0, 20.0), 0.5, 0.5),
            Speck((250.0, 60.0), 0.4, 0.4),
            Speck((30.0, 180.0), 0.6, 0.5),
        ),
        noise_sigma=2.0,
        blur_sigma_px=0.7,
        jpeg_quality=None,
        supersample=3,
        seed=7,
        category="demo",
    )
