"""Anti-aliased polygon coverage on the (supersampled) canvas.

Convention:
    canvas points are ``(x, y)`` pixels, integer = pixel centre, origin at the top-left pixel's
    centre (OpenCV's drawing convention). Rings follow :mod:`photoruler.synth.geometry`.

A polygon's coverage is exact away from its outline (a binary ``cv2.fillPoly``) and, within
1.5 px of it, computed from the signed distance ``d`` of the pixel centre to the true outline:
``coverage = clip(0.5 - d / w, 0, 1)`` with ``w = |n_x| + |n_y|`` for the edge's unit normal
``n`` -- the box-filter coverage of a straight edge, exact for edges along the pixel grid and
unbiased for every other direction. Edge positions therefore carry no quantisation error.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import cv2
import numpy as np

from ..types import FloatArray
from . import geometry as geo

Box = tuple[int, int, int, int]  # x0, y0, x1, y1 (exclusive), canvas pixels
_SHIFT = 8
_ONE = 1 << _SHIFT


def ring_box(rings: list[FloatArray], shape_hw: tuple[int, int], margin: int = 3) -> Box | None:
    """Integer bounding box of the rings grown by ``margin``, clipped to the canvas."""
    pts = np.vstack(rings)
    h, w = shape_hw
    x0 = max(0, math.floor(pts[:, 0].min()) - margin)
    y0 = max(0, math.floor(pts[:, 1].min()) - margin)
    x1 = min(w, math.ceil(pts[:, 0].max()) + margin + 1)
    y1 = min(h, math.ceil(pts[:, 1].max()) + margin + 1)
    if x1 <= x0 or y1 <= y0:
        return None
    return (x0, y0, x1, y1)


def _fixed(points: FloatArray) -> np.ndarray:
    return np.round(points * _ONE).astype(np.int32)


def clip_for_canvas(ring: FloatArray, shape_hw: tuple[int, int], pad: float = 8.0) -> FloatArray:
    """Clip a (straight-edged) ring to the canvas grown by ``pad`` px (keeps numbers small)."""
    h, w = shape_hw
    return geo.clip_to_box(ring, -pad, -pad, w - 1 + pad, h - 1 + pad)


def _ramp(px: FloatArray, a: FloatArray, b: FloatArray, inside: np.ndarray) -> np.ndarray:
    """Coverage from the nearest segment ``a -> b`` of each point and its inside flag."""
    d = b - a
    length = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)
    t = np.clip(np.einsum("ij,ij->i", px - a, d) / (length * length), 0.0, 1.0)
    q = a + t[:, None] * d
    dist = np.hypot(px[:, 0] - q[:, 0], px[:, 1] - q[:, 1])
    w = (np.abs(d[:, 0]) + np.abs(d[:, 1])) / length
    sd = np.where(inside, -dist, dist)
    return np.asarray(np.clip(0.5 - sd / w, 0.0, 1.0), dtype=np.float32)


def ring_coverage(
    ring: FloatArray, shape_hw: tuple[int, int], box: Box | None = None
) -> tuple[np.ndarray, Box] | None:
    """Coverage ``(h, w)`` float32 in [0, 1] of a simple ring, cropped to ``box``.

    Args:
        ring: ``(N, 2)`` canvas pixels, either orientation, no repeated closing vertex.
        shape_hw: the canvas's ``(height, width)``.
        box: crop to compute (default: the ring's bounding box plus 3 px).

    Returns:
        ``(coverage, box)`` or None when the ring misses the canvas.
    """
    ring = geo.orient_positive(ring)
    if len(ring) < 3:
        return None
    if box is None:
        box = ring_box([ring], shape_hw)
        if box is None:
            return None
    x0, y0, x1, y1 = box
    local = ring - np.array([x0, y0], dtype=np.float64)
    hh, ww = y1 - y0, x1 - x0
    inside = np.zeros((hh, ww), np.uint8)
    cv2.fillPoly(inside, [_fixed(local)], 1, cv2.LINE_8, _SHIFT)
    label = np.zeros((hh, ww), np.int32)
    fx = _fixed(local).tolist()
    n = len(fx)
    for k in range(n):
        p, q = fx[k], fx[(k + 1) % n]
        cv2.line(label, (p[0], p[1]), (q[0], q[1]), k + 1, 3, cv2.LINE_8, _SHIFT)
    ys, xs = np.nonzero(label)
    cov = inside.astype(np.float32)
    if len(ys) == 0:
        return cov, box
    px = np.column_stack([xs, ys]).astype(np.float64)
    k0 = label[ys, xs] - 1
    seg_len = np.hypot(*(np.roll(local, -1, axis=0) - local).T)
    win = int(np.clip(math.ceil(3.5 / max(float(np.median(seg_len)), 1e-6)) + 1, 2, 40))
    cand = (k0[:, None] + np.arange(-win, win + 1)[None, :]) % n  # (M, 2 win + 1)
    a = local[cand]
    b = local[(cand + 1) % n]
    d = b - a
    len2 = np.maximum(np.sum(d * d, axis=2), 1e-24)
    rel = px[:, None, :] - a
    t = np.clip(np.sum(rel * d, axis=2) / len2, 0.0, 1.0)
    diff = rel - t[..., None] * d
    dist2 = np.sum(diff * diff, axis=2)
    best = np.argmin(dist2, axis=1)
    rows = np.arange(len(px))
    seg = cand[rows, best]
    tb = t[rows, best]
    seg_prev = (seg - 1) % n
    seg_next = (seg + 1) % n

    def side(s: np.ndarray) -> np.ndarray:
        sa = local[s]
        sd_ = local[(s + 1) % n] - sa
        return np.asarray(sd_[:, 0] * (px[:, 1] - sa[:, 1]) - sd_[:, 1] * (px[:, 0] - sa[:, 0]))

    def convex(s0: np.ndarray, s1: np.ndarray) -> np.ndarray:
        d0 = local[(s0 + 1) % n] - local[s0]
        d1 = local[(s1 + 1) % n] - local[s1]
        return np.asarray(d0[:, 0] * d1[:, 1] - d0[:, 1] * d1[:, 0] >= 0)

    c_seg = side(seg) > 0
    at_start = tb <= 1e-9
    at_end = tb >= 1.0 - 1e-9
    c_prev = side(seg_prev) > 0
    c_next = side(seg_next) > 0
    vx_start = np.where(convex(seg_prev, seg), c_prev & c_seg, c_prev | c_seg)
    vx_end = np.where(convex(seg, seg_next), c_seg & c_next, c_seg | c_next)
    ins = np.where(at_start, vx_start, np.where(at_end, vx_end, c_seg))
    cov[ys, xs] = _ramp(px, local[seg], local[(seg + 1) % n], ins)
    return cov, box


def segments_coverage(
    segments: FloatArray,
    inside_fn: Callable[[FloatArray], np.ndarray],
    fill_rings: list[FloatArray],
    shape_hw: tuple[int, int],
) -> tuple[np.ndarray, Box] | None:
    """Coverage of a region given by its boundary segments and an exact inside test.

    Used for the union of a marker's black modules: ``segments`` ``(M, 2, 2)`` canvas px are the
    boundary edges, ``fill_rings`` the module quads (for the binary interior), and
    ``inside_fn(points (N, 2)) -> bool (N,)`` an exact point test in canvas px.
    """
    box = ring_box([segments.reshape(-1, 2)], shape_hw)
    if box is None:
        return None
    x0, y0, x1, y1 = box
    off = np.array([x0, y0], dtype=np.float64)
    hh, ww = y1 - y0, x1 - x0
    inside = np.zeros((hh, ww), np.uint8)
    cv2.fillPoly(inside, [_fixed(r - off) for r in fill_rings], 1, cv2.LINE_8, _SHIFT)
    band = np.zeros((hh, ww), np.uint8)
    fs = _fixed(segments - off).tolist()
    for p, q in fs:
        cv2.line(band, (p[0], p[1]), (q[0], q[1]), 1, 3, cv2.LINE_8, _SHIFT)
    ys, xs = np.nonzero(band)
    cov = inside.astype(np.float32)
    if len(ys) == 0:
        return cov, box
    px = np.column_stack([xs, ys]).astype(np.float64)
    seg_a = segments[:, 0] - off
    seg_b = segments[:, 1] - off
    best = np.zeros(len(px), np.int64)
    for i in range(0, len(px), 4096):
        p = px[i : i + 4096, None, :]
        d = (seg_b - seg_a)[None]
        rel = p - seg_a[None]
        t = np.clip(np.sum(rel * d, axis=2) / np.maximum(np.sum(d * d, axis=2), 1e-24), 0, 1)
        diff = rel - t[..., None] * d
        best[i : i + 4096] = np.argmin(np.sum(diff * diff, axis=2), axis=1)
    ins = np.asarray(inside_fn(px + off)).astype(bool)
    cov[ys, xs] = _ramp(px, seg_a[best], seg_b[best], ins)
    return cov, box


def composite(
    canvas: np.ndarray, cov: np.ndarray, box: Box, color: np.ndarray | tuple[float, ...]
) -> None:
    """``canvas = canvas * (1 - cov) + color * cov`` inside ``box`` (in place).

    ``color`` is a BGR triple or a ``(h, w, 3)`` float32 field of the box's size.
    """
    x0, y0, x1, y1 = box
    crop = canvas[y0:y1, x0:x1]
    col = np.asarray(color, dtype=np.float32)
    full = cov >= 1.0
    part = (cov > 0.0) & ~full
    if col.ndim == 1:
        c = cov[part][:, None]
        crop[part] = crop[part] * (1.0 - c) + col[None, :] * c
        crop[full] = col
    else:
        c = cov[part][:, None]
        crop[part] = crop[part] * (1.0 - c) + col[part] * c
        crop[full] = col[full]
