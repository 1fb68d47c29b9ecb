"""Render a :class:`~photoruler.synth.scene.Scene` into a phone-like photo plus its exact truth.

Convention:
    output pixels: integer = pixel centre, origin at the top-left pixel's centre. The renderer
    draws on a canvas ``ss`` times finer; output ``x = (X_hi + 0.5) / ss - 0.5``, so the canvas
    camera matrix is ``S @ K`` with ``S = [[ss, 0, (ss-1)/2], [0, ss, (ss-1)/2], [0, 0, 1]]``, and
    ``cv2.resize(..., INTER_AREA)`` by the integer factor brings it back. With distortion the
    scene is drawn on a larger *undistorted* canvas and resampled through the radial model
    (``cv2.remap``) before the reduction.

Pipeline: table -> sheet -> markers -> inks (print, fingers) -> dust specks -> soft shadows -> objects (far to near) ->
[distortion] -> reduce -> light field and vignetting -> optical blur -> sensor noise -> [JPEG].
With ``Scene.tone_curve="srgb"`` the canvas is decoded to linear light first, and reduced,
distorted and blurred as light, then encoded, before the light field.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import cv2
import numpy as np

from ..errors import ConfigError
from ..types import FloatArray, ImageArray
from . import geometry as geo
from . import raster
from .scene import CameraSpec, Scene, SceneMarker, SceneObject
from .truth import CameraTruth, MarkerTruth, ObjectTruth, Truth, VisibleTruth

TRUTH_SAGITTA_MM = 1e-4  # curves in the truth are sampled this close to the exact shape
_NEAR_MM = 1.0


def _scale_matrix(ss: int) -> FloatArray:
    o = (ss - 1) / 2.0
    return np.array([[ss, 0.0, o], [0.0, ss, o], [0.0, 0.0, 1.0]])


def _periodic_noise(rng: np.random.Generator, n: int, sigma_px: float) -> np.ndarray:
    """Tileable Gaussian-filtered noise ``(n, n)`` float32 with zero mean and unit std."""
    white = rng.standard_normal((n, n))
    fy = np.fft.fftfreq(n)[:, None]
    fx = np.fft.rfftfreq(n)[None, :]
    kern = np.exp(-2.0 * (math.pi * sigma_px) ** 2 * (fx * fx + fy * fy))
    out = np.fft.irfft2(np.fft.rfft2(white) * kern, s=(n, n))
    out -= out.mean()
    out /= max(float(out.std()), 1e-12)
    return out.astype(np.float32)


class _Canvas:
    """The undistorted, supersampled drawing surface and its camera."""

    def __init__(self, cam: CameraSpec, ss: int) -> None:
        w, h = cam.image_size_px
        self.cam = cam
        self.ss = ss
        if cam.distorted:
            border = _border_pixels(w, h, 8.0)
            und = _undistort_pixels(cam, border)
            ox = min(0, math.floor(float(und[:, 0].min())) - 2)
            oy = min(0, math.floor(float(und[:, 1].min())) - 2)
            ex = max(w - 1, math.ceil(float(und[:, 0].max())) + 2)
            ey = max(h - 1, math.ceil(float(und[:, 1].max())) + 2)
        else:
            ox, oy, ex, ey = 0, 0, w - 1, h - 1
        self.origin = (ox, oy)  # output-pixel coordinates of the canvas's first pixel (at ss=1)
        self.low_size = (ex - ox + 1, ey - oy + 1)  # (w, h) at output resolution
        shift = np.array([[1.0, 0.0, -ox], [0.0, 1.0, -oy], [0.0, 0.0, 1.0]])
        self.k_low = shift @ cam.matrix
        self.k = _scale_matrix(ss) @ self.k_low
        self.shape = (self.low_size[1] * ss, self.low_size[0] * ss)
        self.image = np.empty((*self.shape, 3), np.float32)

    def project(self, points_mm: FloatArray, height: float | FloatArray = 0.0) -> FloatArray:
        """Plane points to canvas pixels (undistorted); all must be in front of the camera."""
        cam = self.cam.to_camera(points_mm, height)
        uvw = cam @ self.k.T
        return np.asarray(uvw[:, :2] / uvw[:, 2:3])

    def px_per_mm(self, points_mm: FloatArray, height: float = 0.0) -> float:
        """An upper bound of the canvas scale (px per mm) over the points."""
        depth = self.cam.to_camera(points_mm, height)[:, 2]
        return float(self.k[0, 0] / max(float(depth.min()), _NEAR_MM))


def _border_pixels(w: int, h: int, step: float) -> FloatArray:
    xs = np.linspace(-0.5, w - 0.5, max(2, int(w / step)))
    ys = np.linspace(-0.5, h - 0.5, max(2, int(h / step)))
    return np.vstack(
        [
            np.column_stack([xs, np.full_like(xs, -0.5)]),
            np.column_stack([xs, np.full_like(xs, h - 0.5)]),
            np.column_stack([np.full_like(ys, -0.5), ys]),
            np.column_stack([np.full_like(ys, w - 0.5), ys]),
        ]
    )


def _undistort_pixels(cam: CameraSpec, pix: FloatArray) -> FloatArray:
    k = cam.matrix
    n = (pix - k[:2, 2]) / k[0, 0]
    u = cam.undistort_normalized(n)
    return np.asarray(u * k[0, 0] + k[:2, 2])


# --------------------------------------------------------------------------- layers


def _ground_grid(
    cv: _Canvas, size: tuple[int, int], k: FloatArray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Plane coordinates (x, y) of every pixel of a grid with camera matrix ``k``, and 'far'."""
    wl, hl = size
    m = cv.cam.rotation.T @ np.linalg.inv(k)  # grid pixel -> world ray
    u = np.arange(wl, dtype=np.float64)[None, :]
    v = np.arange(hl, dtype=np.float64)[:, None]
    dx = m[0, 0] * u + m[0, 1] * v + m[0, 2]
    dy = m[1, 0] * u + m[1, 1] * v + m[1, 2]
    dz = m[2, 0] * u + m[2, 1] * v + m[2, 2]
    c = cv.cam.center_world
    hit = dz > 1e-6
    s = np.where(hit, -c[2] / np.where(hit, dz, 1.0), 0.0)
    gx = (c[0] + s * dx).astype(np.float32)
    gy = (c[1] + s * dy).astype(np.float32)
    far = ~hit | (np.hypot(gx - cv.cam.target_mm[0], gy - cv.cam.target_mm[1]) > 4000.0)
    gx[far] = 0.0
    gy[far] = 0.0
    return gx, gy, far


_TABLE_MAX_PX = 700_000


def _table_image(cv: _Canvas, scene: Scene) -> np.ndarray:
    """The textured table at output resolution (``low_size``), float32 BGR.

    Large images evaluate the texture on a coarser grid (at most ~0.7 MP) and enlarge it.
    """
    tab = scene.table
    rng = np.random.default_rng([tab.seed, 11])
    wl, hl = cv.low_size
    q = max(1, math.ceil(math.sqrt(wl * hl / _TABLE_MAX_PX)))
    wq, hq = math.ceil(wl / q), math.ceil(hl / q)
    kq = _scale_matrix(1) if q == 1 else np.linalg.inv(_scale_matrix(q))
    gx, gy, far = _ground_grid(cv, (wq, hq), kq @ cv.k_low)
    n_tile = 512

    def sample(tile: np.ndarray, cell_mm: float, angle: float = 0.0) -> np.ndarray:
        c, s = math.cos(angle), math.sin(angle)
        mx = np.mod((c * gx + s * gy) / cell_mm, n_tile).astype(np.float32)
        my = np.mod((-s * gx + c * gy) / cell_mm, n_tile).astype(np.float32)
        return np.asarray(cv2.remap(tile, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP))

    base = np.asarray(tab.color_bgr, dtype=np.float32)
    if tab.kind == "wood":
        angle = float(rng.uniform(0, math.pi))
        low = sample(_periodic_noise(rng, n_tile, 4.0), 12.0, angle)
        fine = sample(_periodic_noise(rng, n_tile, 1.0), 0.4, angle)
        c, s = math.cos(angle), math.sin(angle)
        across = (-s * gx + c * gy).astype(np.float32)
        warp = sample(_periodic_noise(rng, n_tile, 10.0), 6.0, angle)
        along = (c * gx + s * gy).astype(np.float32)
        phase = across / tab.scale_mm + 2.5 * low + 0.6 * warp + 0.002 * along
        rings = np.sin(2 * math.pi * phase) ** 3
        pattern = 0.45 * rings + 0.35 * fine + 0.35 * low
    elif tab.kind == "granite":
        fine = sample(_periodic_noise(rng, n_tile, 1.0), tab.scale_mm / 3.0)
        speck = sample(_periodic_noise(rng, n_tile, 0.7), tab.scale_mm / 2.0, 0.7)
        pattern = 0.6 * fine + 0.9 * np.tanh(2.5 * (speck - 1.2)) + 0.2
    else:
        pattern = 0.15 * sample(_periodic_noise(rng, n_tile, 6.0), 10.0)
    pattern = pattern.astype(np.float32)
    pattern[far] = 0.0
    tint = np.asarray(rng.uniform(-0.05, 0.05, 3), dtype=np.float32)
    img = base[None, None, :] * (1.0 + tab.contrast * pattern[..., None] * (1.0 + tint))
    img = np.clip(img, 0.0, 255.0).astype(np.float32)
    if q > 1:
        big = cv2.resize(img, (wq * q, hq * q), interpolation=cv2.INTER_LINEAR)
        return np.ascontiguousarray(big[:hl, :wl])
    return img


def _draw_base(cv: _Canvas, scene: Scene) -> None:
    """Table and sheet, drawn at output resolution and enlarged onto the canvas.

    Neither is measured, so the enlargement's slight softening of the sheet's edge is harmless;
    the sheet's edge position is still exact (anti-aliased coverage, symmetric resampling).
    """
    paper = np.asarray(scene.sheet.color_bgr, dtype=np.float32)
    if scene.sheet.fills_frame:
        cv.image[:] = paper
        return
    low = _table_image(cv, scene)
    shape_low = (cv.low_size[1], cv.low_size[0])
    cam = cv.cam.to_camera(scene.sheet.corners_mm())
    cam = geo.clip_polygon(cam, np.array([0.0, 0.0, 1.0]), _NEAR_MM)
    if len(cam) >= 3:
        uvw = cam @ cv.k_low.T
        ring = raster.clip_for_canvas(uvw[:, :2] / uvw[:, 2:3], shape_low)
        got = raster.ring_coverage(ring, shape_low) if len(ring) >= 3 else None
        if got is not None:
            raster.composite(low, got[0], got[1], paper)
    if cv.ss == 1:
        cv.image[:] = low
    else:
        cv2.resize(low, (cv.shape[1], cv.shape[0]), dst=cv.image, interpolation=cv2.INTER_LINEAR)


def _marker_geometry(marker: SceneMarker) -> tuple[np.ndarray, FloatArray, FloatArray]:
    """Bits, boundary segments ``(M, 2, 2)`` and black module quads ``(Q, 4, 2)``, module units."""
    bits = marker.bits()
    n = bits.shape[0]
    padded = np.pad(bits, 1)
    segs: list[list[list[int]]] = []
    quads: list[list[list[int]]] = []
    for j in range(n):
        for i in range(n):
            if not bits[j, i]:
                continue
            quads.append([[i, j], [i + 1, j], [i + 1, j + 1], [i, j + 1]])
            if not padded[j, i + 1]:  # above
                segs.append([[i, j], [i + 1, j]])
            if not padded[j + 2, i + 1]:  # below
                segs.append([[i, j + 1], [i + 1, j + 1]])
            if not padded[j + 1, i]:  # left
                segs.append([[i, j], [i, j + 1]])
            if not padded[j + 1, i + 2]:  # right
                segs.append([[i + 1, j], [i + 1, j + 1]])
    return bits, np.array(segs, dtype=np.float64), np.array(quads, dtype=np.float64)


def _affine(center: tuple[float, float], rotation_deg: float, scale: float = 1.0) -> FloatArray:
    r = geo.rotation_2d(rotation_deg) * scale
    return np.array([[r[0, 0], r[0, 1], center[0]], [r[1, 0], r[1, 1], center[1]], [0, 0, 1.0]])


def _draw_marker(cv: _Canvas, marker: SceneMarker, printed: FloatArray | None = None) -> None:
    bits, segs, quads = _marker_geometry(marker)
    n = bits.shape[0]
    module_to_plane = _affine(marker.tl_mm, marker.rotation_deg, marker.size_mm / n)
    if printed is not None:
        module_to_plane = printed @ module_to_plane
    h = cv.cam.plane_to_image_at(0.0, cv.k) @ module_to_plane
    h_inv = np.asarray(np.linalg.inv(h), dtype=np.float64)

    def apply(m: FloatArray, pts: FloatArray) -> FloatArray:
        hom = pts @ m[:, :2].T + m[:, 2]
        return np.asarray(hom[:, :2] / hom[:, 2:3])

    seg_px = apply(h, segs.reshape(-1, 2)).reshape(-1, 2, 2)
    quad_px = [apply(h, q) for q in quads]

    def inside(px: FloatArray) -> np.ndarray:
        uv = np.floor(apply(h_inv, px)).astype(np.int64)
        ok = (uv[:, 0] >= 0) & (uv[:, 0] < n) & (uv[:, 1] >= 0) & (uv[:, 1] < n)
        res = np.zeros(len(px), bool)
        res[ok] = bits[uv[ok, 1], uv[ok, 0]]
        return res

    got = raster.segments_coverage(seg_px, inside, quad_px, cv.shape)
    if got is not None:
        raster.composite(cv.image, got[0], got[1], np.asarray(marker.ink_bgr, np.float32))


def _draw_inks(cv: _Canvas, scene: Scene) -> None:
    s = scene.print_matrix()
    for ink in scene.inks:
        ring = ink.ring_mm
        if ink.printed:
            ring = ring @ s[:2, :2].T
        cam = geo.clip_polygon(cv.cam.to_camera(ring), np.array([0.0, 0.0, 1.0]), _NEAR_MM)
        if len(cam) < 3:
            continue
        uvw = cam @ cv.k.T
        px = raster.clip_for_canvas(uvw[:, :2] / uvw[:, 2:3], cv.shape)
        got = raster.ring_coverage(px, cv.shape) if len(px) >= 3 else None
        if got is not None:
            raster.composite(cv.image, got[0], got[1], np.asarray(ink.color_bgr, np.float32))


def _draw_specks(cv: _Canvas, scene: Scene) -> None:
    paper = np.asarray(scene.sheet.color_bgr, dtype=np.float32)
    for sp in scene.specks:
        r = sp.diameter_mm / 2
        step = 1.0 / cv.px_per_mm(np.array([sp.center_mm]))
        ring = geo.arc_points(sp.center_mm, r, 0.0, 2 * math.pi, step)[:-1]
        if len(ring) < 8:
            ring = geo.arc_points(sp.center_mm, r, 0.0, 2 * math.pi, 2 * math.pi * r / 8)[:-1]
        got = raster.ring_coverage(cv.project(ring), cv.shape)
        if got is not None:
            raster.composite(cv.image, got[0], got[1], paper * (1.0 - sp.darkness))


def _shadow_dir(scene: Scene) -> FloatArray:
    a = math.radians(scene.lighting.shadow_azimuth_deg)
    return np.array([math.cos(a), math.sin(a)])


def _draw_shadows(cv: _Canvas, scene: Scene) -> None:
    """Multiply the paper/table by ``1 - darkness * blurred shadow`` for every object.

    Each shadow is rasterised on a grid of ``cell`` canvas pixels fine enough for its blur
    (the blur sigma is at least 3 cells), blurred, and enlarged onto the canvas.
    """
    lt = scene.lighting
    if lt.shadow_darkness <= 0:
        return
    direction = _shadow_dir(scene)
    hc, wc = cv.shape
    for obj in scene.objects:
        foot = obj.outline_mm(0.5)
        off = direction * (lt.shadow_offset_mm + lt.shadow_per_height * obj.height_mm)
        if obj.convex:
            polys = [geo.convex_hull(np.vstack([foot, foot + off]))]
        else:
            polys = [foot + s * off for s in np.linspace(0.0, 1.0, 6)]
        cam_pts = [cv.cam.to_camera(p) for p in polys]
        if min(float(c[:, 2].min()) for c in cam_pts) <= _NEAR_MM:
            continue
        sigma_canvas = max(0.5, lt.penumbra_mm * cv.px_per_mm(foot))
        cell = max(1, int(sigma_canvas // 3))
        sigma = sigma_canvas / cell
        to_grid = np.linalg.inv(_scale_matrix(cell)) @ cv.k
        px = [(c @ to_grid.T)[:, :2] / (c @ to_grid.T)[:, 2:3] for c in cam_pts]
        pad = math.ceil(3.5 * sigma) + 2
        allp = np.vstack(px)
        gw, gh = math.ceil(wc / cell), math.ceil(hc / cell)
        x0 = max(0, math.floor(float(allp[:, 0].min())) - pad)
        y0 = max(0, math.floor(float(allp[:, 1].min())) - pad)
        x1 = min(gw, math.ceil(float(allp[:, 0].max())) + pad + 1)
        y1 = min(gh, math.ceil(float(allp[:, 1].max())) + pad + 1)
        if x1 <= x0 or y1 <= y0:
            continue
        mask = np.zeros((y1 - y0, x1 - x0), np.float32)
        shifted = [np.round((p - [x0, y0]) * 256).astype(np.int32) for p in px]
        cv2.fillPoly(mask, shifted, 1.0, cv2.LINE_AA, 8)
        soft = np.asarray(cv2.GaussianBlur(mask, (0, 0), sigma), dtype=np.float32)
        if cell > 1:
            size = ((x1 - x0) * cell, (y1 - y0) * cell)
            soft = np.asarray(cv2.resize(soft, size, interpolation=cv2.INTER_LINEAR), np.float32)
        cx0, cy0 = x0 * cell, y0 * cell
        cx1, cy1 = min(wc, x1 * cell), min(hc, y1 * cell)
        crop = cv.image[cy0:cy1, cx0:cx1]
        crop *= (1.0 - lt.shadow_darkness * soft[: cy1 - cy0, : cx1 - cx0])[..., None]


def _texture(obj: SceneObject, rho: float) -> tuple[np.ndarray, FloatArray]:
    """Top-face texture in the object's frame and the map from its pixels to object mm."""
    local = obj.local_outline(1.0)
    lo = local.min(axis=0) - 2.0
    hi = local.max(axis=0) + 2.0
    tw = max(4, math.ceil((hi[0] - lo[0]) * rho))
    th = max(4, math.ceil((hi[1] - lo[1]) * rho))
    rng = np.random.default_rng([obj.texture_seed, 23])
    base = np.asarray(obj.color_bgr, dtype=np.float32)
    yy, xx = np.mgrid[0:th, 0:tw].astype(np.float32)
    xm = xx / rho + lo[0]
    ym = yy / rho + lo[1]
    lum = float(base.mean())
    if obj.texture == "stripes":
        a = rng.uniform(0, math.pi)
        period = rng.uniform(3.0, 12.0)
        amp = rng.uniform(0.15, 0.35)
        wave = np.sin(2 * math.pi * (math.cos(a) * xm + math.sin(a) * ym) / period)
        sign = -1.0 if lum > 128 else 1.0
        tex = base[None, None, :] * (1.0 + sign * amp * (0.5 + 0.5 * wave))[..., None]
    elif obj.texture == "noise":
        n = _periodic_noise(rng, 256, rng.uniform(4.0, 10.0))
        tile = cv2.resize(n, (tw, th), interpolation=cv2.INTER_LINEAR)
        amp = rng.uniform(0.08, 0.18)
        tex = base[None, None, :] * (1.0 + amp * tile)[..., None]
    else:  # print: blocks, rules and letters in a contrasting ink, inside the middle 60 %
        tex8 = np.empty((th, tw, 3), np.uint8)
        tex8[:] = np.clip(np.rint(base), 0, 255).astype(np.uint8)
        ink = (30, 30, 30) if lum > 110 else (225, 225, 225)
        size = hi - lo
        c0 = lo + 0.2 * size + 2.0
        c1 = hi - 0.2 * size - 2.0
        for _ in range(int(rng.integers(3, 9))):
            p0 = rng.uniform(c0, c1)
            p1 = p0 + rng.uniform(0.05, 0.35) * size * np.array([1.0, 0.4])
            p1 = np.minimum(p1, c1)
            q0 = ((p0 - lo) * rho).astype(int)
            q1 = ((p1 - lo) * rho).astype(int)
            if rng.random() < 0.5:
                cv2.rectangle(tex8, tuple(q0.tolist()), tuple(q1.tolist()), ink, -1, cv2.LINE_AA)
            else:
                text = "".join(rng.choice(list("ABCDEFGHJKLMNPRSTUVWXYZ0123456789"), 4))
                scale = max(0.3, (q1[1] - q0[1]) / 22.0)
                cv2.putText(
                    tex8,
                    text,
                    (int(q0[0]), int(q1[1])),
                    cv2.FONT_HERSHEY_SIMPLEX,
                    scale,
                    ink,
                    max(1, int(scale * 2)),
                    cv2.LINE_AA,
                )
        tex = tex8.astype(np.float32)
    tex = np.clip(tex, 0.0, 255.0).astype(np.float32)
    tex_to_local = np.array([[1 / rho, 0.0, lo[0]], [0.0, 1 / rho, lo[1]], [0.0, 0.0, 1.0]])
    return tex, tex_to_local


def _top_field(cv: _Canvas, obj: SceneObject, box: raster.Box, height: float) -> np.ndarray:
    x0, y0, x1, y1 = box
    if obj.texture is None:
        field = np.empty((y1 - y0, x1 - x0, 3), np.float32)
        field[:] = np.asarray(obj.color_bgr, np.float32)
        return field
    rho = float(np.clip(cv.px_per_mm(obj.outline_mm(1.0), height), 2.0, 12.0))
    tex, tex_to_local = _texture(obj, rho)
    h_top = cv.cam.plane_to_image_at(height, cv.k) @ _affine(obj.center_mm, obj.rotation_deg)
    shift = np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]])
    m = shift @ h_top @ tex_to_local
    return np.asarray(
        cv2.warpPerspective(
            tex, m, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        ),
        dtype=np.float32,
    )


def _draw_object(cv: _Canvas, scene: Scene, obj: SceneObject) -> None:
    coarse = obj.outline_mm(2.0)
    scale = cv.px_per_mm(coarse, obj.height_mm if not obj.thin else 0.0)
    foot = obj.outline_mm(1.0 / scale)
    if obj.thin:
        p0 = cv.project(foot)
        got = raster.ring_coverage(p0, cv.shape)
        if got is None:
            return
        cov, box = got
        raster.composite(cv.image, cov, box, _top_field(cv, obj, box, 0.0))
        return
    if not obj.convex:
        raise ConfigError("a non-convex polygon object must be thinner than 0.5 mm")
    h = obj.height_mm
    p0 = cv.project(foot, 0.0)
    p1 = cv.project(foot, h)
    hull = geo.convex_hull(np.vstack([p0, p1]))
    sil_box = raster.ring_box([hull], cv.shape)
    if sil_box is None:
        return
    box = sil_box
    x0, y0 = box[0], box[1]
    top = _top_field(cv, obj, box, h)
    field = top.copy()
    # side walls facing the camera, shaded by their direction to the light
    cam_xy = cv.cam.center_world[:2]
    nxt = np.roll(foot, -1, axis=0)
    d = nxt - foot
    out_n = np.column_stack([d[:, 1], -d[:, 0]])
    out_n /= np.maximum(np.linalg.norm(out_n, axis=1, keepdims=True), 1e-12)
    facing = np.einsum("ij,ij->i", cam_xy[None, :] - foot, out_n) > 0
    to_light = -_shadow_dir(scene)
    shade = 0.78 + 0.22 * (out_n @ to_light)
    levels = np.round(shade * 40) / 40
    wall = np.asarray(obj.wall_color(), np.float32)
    off = np.array([x0, y0], np.float64)
    n = len(foot)
    idx = np.arange(n)
    for lev in np.unique(levels[facing]):
        sel = idx[facing & (levels == lev)]
        quads = [
            np.round(
                (np.array([p0[i], p0[(i + 1) % n], p1[(i + 1) % n], p1[i]]) - off) * 256
            ).astype(np.int32)
            for i in sel
        ]
        col = tuple(float(c) for c in np.clip(wall * lev, 0, 255))
        cv2.fillPoly(field, quads, col, cv2.LINE_8, 8)
        cv2.polylines(field, quads, True, col, 2, cv2.LINE_8, 8)
    got_top = raster.ring_coverage(p1, cv.shape, box)
    if got_top is not None:
        c = got_top[0][..., None]
        field += (top - field) * c
    got = raster.ring_coverage(hull, cv.shape, box)
    if got is not None:
        raster.composite(cv.image, got[0], box, field)


def _distort_canvas(cv: _Canvas) -> np.ndarray:
    """Resample the undistorted canvas into the distorted output geometry (still ``ss`` x)."""
    cam = cv.cam
    ss = cv.ss
    w, h = cam.image_size_px
    wd, hd = w * ss, h * ss
    g = 8
    kx = np.arange(-1, math.ceil(wd / g) + 1)
    ky = np.arange(-1, math.ceil(hd / g) + 1)
    cxs = g * kx + (g - 1) / 2.0
    cys = g * ky + (g - 1) / 2.0
    gx, gy = np.meshgrid(cxs, cys)
    hi = np.column_stack([gx.ravel(), gy.ravel()])
    out_px = (hi + 0.5) / ss - 0.5
    und = _undistort_pixels(cam, out_px)
    canvas_xy = ss * (und - np.array(cv.origin) + 0.5) - 0.5
    mx = canvas_xy[:, 0].reshape(gx.shape).astype(np.float32)
    my = canvas_xy[:, 1].reshape(gx.shape).astype(np.float32)
    size = (gx.shape[1] * g, gx.shape[0] * g)
    mx = cv2.resize(mx, size, interpolation=cv2.INTER_LINEAR)[g : g + hd, g : g + wd]
    my = cv2.resize(my, size, interpolation=cv2.INTER_LINEAR)[g : g + hd, g : g + wd]
    return np.asarray(
        cv2.remap(cv.image, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    )


def _light_field(scene: Scene) -> np.ndarray:
    """Smooth multiplicative light in [field_min, 1] times vignetting, ``(H, W)`` float32."""
    lt = scene.lighting
    w, h = scene.camera.image_size_px
    q = max(1, min(w, h) // 150)
    wq, hq = math.ceil(w / q), math.ceil(h / q)
    rng = np.random.default_rng([lt.field_seed, 31])
    yy, xx = np.mgrid[0:hq, 0:wq].astype(np.float32)
    xx = (xx + 0.5) * q - 0.5
    yy = (yy + 0.5) * q - 0.5
    xn = (xx - (w - 1) / 2) / (max(w, h) / 2)
    yn = (yy - (h - 1) / 2) / (max(w, h) / 2)
    a = rng.uniform(0, 2 * math.pi)
    grad = math.cos(a) * xn + math.sin(a) * yn
    n = _periodic_noise(rng, 64, 10.0)
    blob = cv2.resize(n[:16, :16], (wq, hq), interpolation=cv2.INTER_CUBIC)
    g = 0.65 * grad + 0.35 * blob
    g = (g - g.min()) / max(float(g.max() - g.min()), 1e-6)
    field = 1.0 - (1.0 - lt.field_min) * g
    r2 = (xn * xn + yn * yn) / float(((w - 1) / max(w, h)) ** 2 + ((h - 1) / max(w, h)) ** 2)
    field *= 1.0 - lt.vignetting * r2
    field = field.astype(np.float32)
    if q > 1:
        field = cv2.resize(field, (wq * q, hq * q), interpolation=cv2.INTER_LINEAR)[:h, :w]
    return np.ascontiguousarray(field)


def srgb_to_linear(levels: np.ndarray) -> np.ndarray:
    """sRGB-encoded levels 0-255 to linear light 0-1 (IEC 61966-2-1), float32."""
    v = np.clip(np.asarray(levels, np.float32) / 255.0, 0.0, 1.0)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4).astype(np.float32)


def linear_to_srgb(light: np.ndarray) -> np.ndarray:
    """Linear light 0-1 to sRGB-encoded levels 0-255, float32 (inverse of srgb_to_linear)."""
    v = np.clip(np.asarray(light, np.float32), 0.0, 1.0)
    enc = np.where(v <= 0.0031308, 12.92 * v, 1.055 * v ** (1 / 2.4) - 0.055)
    return (255.0 * enc).astype(np.float32)


def _sensor(scene: Scene, img: np.ndarray, *, blurred: bool = False) -> ImageArray:
    if scene.blur_sigma_px > 0 and not blurred:
        img = cv2.GaussianBlur(img, (0, 0), scene.blur_sigma_px)
    if scene.noise_sigma > 0:
        rng = np.random.default_rng([scene.seed, 41])
        noise = rng.standard_normal(img.shape, dtype=np.float32)
        img = img + noise * np.float32(scene.noise_sigma)
    out = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    if scene.jpeg_quality is not None:
        ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, int(scene.jpeg_quality)])
        if not ok:  # pragma: no cover
            raise ConfigError("JPEG encoding failed")
        out = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    return np.ascontiguousarray(out)


def render(scene: Scene, *, supersample: int | None = None) -> tuple[ImageArray, Truth]:
    """Render ``scene`` into an ``(H, W, 3)`` uint8 BGR photo and its exact :class:`Truth`.

    Args:
        scene: what to draw.
        supersample: canvas factor overriding ``scene.supersample`` (1 or 2 for 12 MP images).

    Returns:
        ``(image_bgr, truth)``; the same scene always gives the same image.
    """
    ss = int(supersample if supersample is not None else scene.supersample)
    if not 1 <= ss <= 8:
        raise ConfigError(f"supersample must be in 1..8, got {ss}")
    for obj in scene.objects:
        if not obj.thin and not obj.convex:
            raise ConfigError("a non-convex polygon object must be thinner than 0.5 mm")
    truth = scene_truth(scene, supersample=ss)
    cv = _Canvas(scene.camera, ss)
    _draw_base(cv, scene)
    printed = None if scene.print_scale == (1.0, 1.0) else scene.print_matrix()
    for marker in scene.markers:
        _draw_marker(cv, marker, printed)
    _draw_inks(cv, scene)
    _draw_specks(cv, scene)
    _draw_shadows(cv, scene)
    depth = [
        float(scene.camera.to_camera(np.array([o.center_mm]), o.height_mm / 2)[0, 2])
        for o in scene.objects
    ]
    for i in np.argsort(depth)[::-1]:
        _draw_object(cv, scene, scene.objects[int(i)])
    if scene.tone_curve == "srgb":  # integrate and blur the light, then encode it
        cv.image = srgb_to_linear(cv.image)
    hi = _distort_canvas(cv) if scene.camera.distorted else cv.image
    w, h = scene.camera.image_size_px
    low = hi if ss == 1 else cv2.resize(hi, (w, h), interpolation=cv2.INTER_AREA)
    blurred = scene.tone_curve == "srgb"
    if blurred:
        if scene.blur_sigma_px > 0:
            low = cv2.GaussianBlur(low, (0, 0), scene.blur_sigma_px)
        low = linear_to_srgb(low)
    low = low * _light_field(scene)[..., None]
    return _sensor(scene, low, blurred=blurred), truth


# --------------------------------------------------------------------------- truth


def _truth_step(obj: SceneObject) -> float:
    if obj.kind == "rounded_rect":
        radius = obj.size_mm[2]
    elif obj.kind == "circle":
        radius = obj.size_mm[0] / 2
    elif obj.kind == "pen":
        radius = obj.size_mm[1] / 2
    else:
        return 1.0
    return geo.arc_step_for_sagitta(radius, TRUTH_SAGITTA_MM)


class _Measures(NamedTuple):
    length_mm: float
    width_mm: float
    angle_deg: float
    area_mm2: float
    perimeter_mm: float
    feret_max_mm: float
    feret_min_mm: float
    center_mm: tuple[float, float]


def _footprint_measures(obj: SceneObject, foot: FloatArray) -> _Measures:
    """Analytic measures for rect, rounded_rect and circle; from ``foot`` for the others."""
    if obj.kind in ("rect", "rounded_rect", "circle"):
        if obj.kind == "circle":
            d = obj.size_mm[0]
            length = width = d
            r = d / 2
            area, perim, fmax, fmin, angle = math.pi * r * r, math.pi * d, d, d, 0.0
        else:
            length, width = obj.size_mm[0], obj.size_mm[1]
            r = obj.size_mm[2] if obj.kind == "rounded_rect" else 0.0
            area = length * width - (4.0 - math.pi) * r * r
            perim = 2 * (length + width) - 8 * r + 2 * math.pi * r
            fmax = math.hypot(length - 2 * r, width - 2 * r) + 2 * r
            fmin = width
            period = 90.0 if abs(length - width) < 1e-12 else 180.0
            angle = obj.rotation_deg % period
        return _Measures(
            float(length),
            float(width),
            float(angle),
            float(area),
            float(perim),
            float(fmax),
            float(fmin),
            (float(obj.center_mm[0]), float(obj.center_mm[1])),
        )
    center, length, width, angle, fmin = geo.min_area_rect(foot)
    return _Measures(
        length,
        width,
        angle,
        geo.signed_area(foot),
        geo.perimeter(foot),
        geo.feret_max(foot),
        fmin,
        (float(center[0]), float(center[1])),
    )


def _densify(ring: FloatArray, step: float) -> FloatArray:
    out = []
    n = len(ring)
    for i in range(n):
        a, b = ring[i], ring[(i + 1) % n]
        k = max(1, math.ceil(float(np.linalg.norm(b - a)) / step))
        out.append(a + np.linspace(0.0, 1.0, k, endpoint=False)[:, None] * (b - a))
    return np.vstack(out)


def visible_outline_mm(cam: CameraSpec, obj: SceneObject, foot: FloatArray) -> FloatArray:
    """The silhouette centrally projected onto z = 0 (the footprint for thin objects)."""
    if obj.thin:
        return foot
    c = cam.center_mm
    top = c[:2] + (foot - c[:2]) * (c[2] / (c[2] - obj.height_mm))
    return geo.convex_hull(np.vstack([foot, top]))


def _object_truth(scene: Scene, i: int, obj: SceneObject) -> ObjectTruth:
    cam = scene.camera
    foot = obj.outline_mm(_truth_step(obj))
    meas = _footprint_measures(obj, foot)
    vis = visible_outline_mm(cam, obj, foot)
    if obj.thin:
        visible = VisibleTruth(
            length_mm=meas.length_mm,
            width_mm=meas.width_mm,
            angle_deg=meas.angle_deg,
            area_mm2=meas.area_mm2,
            center_mm=meas.center_mm,
            outline_mm=vis,
        )
    else:
        vc, vl, vw, va, _ = geo.min_area_rect(vis)
        visible = VisibleTruth(vl, vw, va, geo.signed_area(vis), (float(vc[0]), float(vc[1])), vis)
    outline = _densify(vis, 1.0) if cam.distorted else vis
    contour_px = cam.project(outline)
    w, h = cam.image_size_px
    touches = bool(
        contour_px[:, 0].min() < 0.5
        or contour_px[:, 1].min() < 0.5
        or contour_px[:, 0].max() > w - 1.5
        or contour_px[:, 1].max() > h - 1.5
    )
    center_mm = meas.center_mm
    c = np.array(center_mm)
    near = cam.project(np.array([c, c + np.array([0.5, 0.0]), c + np.array([0.0, 0.5])]))
    cpx = near[0]
    scale = float(np.linalg.norm(near[1] - cpx) + np.linalg.norm(near[2] - cpx))  # 2 x 0.5 mm
    return ObjectTruth(
        id=i,
        kind=obj.kind,
        name=obj.name,
        height_mm=float(obj.height_mm),
        footprint_mm=foot,
        length_mm=meas.length_mm,
        width_mm=meas.width_mm,
        angle_deg=meas.angle_deg,
        area_mm2=meas.area_mm2,
        perimeter_mm=meas.perimeter_mm,
        feret_max_mm=meas.feret_max_mm,
        feret_min_mm=meas.feret_min_mm,
        equivalent_diameter_mm=math.sqrt(4.0 * meas.area_mm2 / math.pi),
        center_mm=center_mm,
        center_px=(float(cpx[0]), float(cpx[1])),
        px_per_mm=scale,
        visible=visible,
        touches_border=touches,
        contour_px=contour_px,
        color_bgr=obj.color_bgr,
        texture=obj.texture,
    )


def scene_truth(scene: Scene, *, supersample: int | None = None) -> Truth:
    """The exact truth of ``scene`` (computed from the geometry alone, no pixels)."""
    cam = scene.camera
    h_plane = cam.plane_to_image_at(0.0)
    camera = CameraTruth(
        K=cam.matrix,
        distortion=cam.distortion,
        R=cam.rotation,
        t=cam.translation,
        center_mm=cam.center_mm,
        tilt_deg=cam.tilt_deg,
        azimuth_deg=cam.azimuth_deg,
        roll_deg=cam.roll_deg,
        distance_mm=cam.distance_mm,
        height_mm=cam.height_mm,
        focal_px=cam.focal_px,
        plane_to_image=None if cam.distorted else h_plane / h_plane[2, 2],
        plane_to_image_undistorted=h_plane / h_plane[2, 2],
    )
    sxy = np.asarray(scene.print_scale, dtype=np.float64)
    markers = tuple(
        MarkerTruth(
            id=m.id,
            dictionary=m.dictionary,
            size_mm=m.size_mm,
            corners_mm=m.corners_mm() * sxy,
            corners_px=cam.project(m.corners_mm() * sxy),
            reference=(k == 0),
        )
        for k, m in enumerate(scene.markers)
    )
    ref = markers[0]
    c = ref.corners_mm.mean(axis=0)
    e = 0.01
    pts = cam.project(np.array([c, c + np.array([e, 0.0]), c + np.array([0.0, e])]))
    jac = np.column_stack([(pts[1] - pts[0]) / e, (pts[2] - pts[0]) / e])
    mm_per_px = 1.0 / math.sqrt(abs(float(np.linalg.det(jac))))
    side_px = float(
        np.mean(np.linalg.norm(np.roll(ref.corners_px, -1, axis=0) - ref.corners_px, axis=1))
    )
    return Truth(
        seed=scene.seed,
        category=scene.category,
        image_size_px=cam.image_size_px,
        camera=camera,
        markers=markers,
        objects=tuple(_object_truth(scene, i, o) for i, o in enumerate(scene.objects)),
        sheet_corners_mm=None if scene.sheet.fills_frame else scene.sheet.corners_mm(),
        mm_per_px=mm_per_px,
        marker_side_px=side_px,
        specks=len(scene.specks),
        jpeg_quality=scene.jpeg_quality,
        supersample=int(supersample if supersample is not None else scene.supersample),
        noise_sigma=scene.noise_sigma,
        blur_sigma_px=scene.blur_sigma_px,
        tone_curve=scene.tone_curve,
    )
