"""Stage 5c, thickness: spot objects whose side walls show, and estimate their height.

Convention: image points (x, y) in pixels, integer = pixel centre; plane points in mm.

Seen from a camera centre C at height H, a prism's top face appears on the plane magnified
about the camera's foot point c by k = H / (H - h). On the side of the outline that faces
the camera, the outline is the bottom edge q, and the top face's edge shows further along
the ray from c through q, at c + k (q - c): a wall band of width (k - 1) |q - c| on the
plane. Where such an inner edge runs along the near side at the distance that one height
explains, the object is thick; the height follows from k. A flat object has no such edge
(its print or texture does not follow the law).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .types import FloatArray, ObjectMeasurement, Plane

MIN_HEIGHT_MM = 3.0
_ECHO = 0.4  # a wall-like edge on this share of the far side too means a printed border


@dataclass(frozen=True, slots=True)
class Thickness:
    """The evidence for one object's side walls."""

    object_id: int
    height_mm: float | None  # estimated height, None when no consistent wall was seen
    support: float  # fraction of the near-side points that agree


def _sample_gray(gray: np.ndarray, pts_px: FloatArray) -> np.ndarray:
    shape = pts_px.shape[:-1]
    flat = pts_px.reshape(-1, 2).astype(np.float32)
    cols = min(max(len(flat), 1), 4096)
    rows = -(-len(flat) // cols)
    pad = np.zeros((rows * cols, 2), np.float32)
    pad[: len(flat)] = flat
    v = cv2.remap(
        gray,
        np.ascontiguousarray(pad[:, 0].reshape(rows, cols)),
        np.ascontiguousarray(pad[:, 1].reshape(rows, cols)),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    v = np.asarray(v, dtype=np.float64)
    if v.ndim == 3:  # a colour image: its luminance (BGR)
        v = v @ np.array([0.114, 0.587, 0.299])
    return v.ravel()[: len(flat)].reshape(shape)


def estimate_thickness(gray: np.ndarray, plane: Plane, obj: ObjectMeasurement) -> Thickness:
    """Look for the wall/top edge along the near side of ``obj``'s outline (see module doc)."""
    pose = plane.pose
    if pose is None or len(obj.contour_mm) < 12:
        return Thickness(obj.id, None, 0.0)
    cam = pose.center_mm
    foot = cam[:2]
    big_h = float(cam[2])
    q = obj.contour_mm
    tang = np.roll(q, -2, axis=0) - np.roll(q, 2, axis=0)
    area2 = float(np.sum(q[:, 0] * np.roll(q[:, 1], -1) - np.roll(q[:, 0], -1) * q[:, 1]))
    normal = np.stack([tang[:, 1], -tang[:, 0]], axis=1)
    if area2 < 0:
        normal = -normal
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    away = q - foot[None, :]
    dist = np.linalg.norm(away, axis=1)
    u = away / np.maximum(dist[:, None], 1e-9)
    facing = np.einsum("ij,ij->i", normal, -u) > 0.7  # the outline faces the camera's foot
    idx = np.nonzero(facing)[0][:: max(1, int(np.sum(facing)) // 60)]
    if len(idx) < 6:
        return Thickness(obj.id, None, 0.0)
    # each profile runs through the object along the ray, up to short of its far side
    chord = ((q[None, :, :] - q[idx, None, :]) * u[idx, None, :]).sum(axis=2).max(axis=1)
    reach = float(min(np.max(np.minimum(0.6 * chord, 0.15 * dist[idx])), 120.0)) + 1.0
    step = max(0.1, plane.mm_per_px * 0.5)
    t = np.arange(0.0, reach, step)
    pts_mm = q[idx, None, :] + t[None, :, None] * u[idx, None, :]
    pts_px = plane.to_image(pts_mm.reshape(-1, 2)).reshape(len(idx), len(t), 2)
    prof = _sample_gray(gray, pts_px)
    sm = cv2.GaussianBlur(prof.astype(np.float32), (0, 0), sigmaX=1.5, sigmaY=0.01).astype(
        np.float64
    )
    g = np.abs(np.gradient(sm, axis=1))
    start = max(2, round(4 * plane.mm_per_px / step))  # past the outline's own edge
    g[:, :start] = 0
    # a wall at most 0.6 of the way through, from a height of at most ~13 % of the camera's
    limit = np.minimum(0.6 * chord, 0.15 * dist[idx])
    g[t[None, :] > limit[:, None]] = 0
    contrast = np.abs(prof[:, -3:].mean(axis=1) - prof[:, :2].mean(axis=1)) + 10.0
    j = np.argmax(g, axis=1)
    strong = g[np.arange(len(idx)), j] * 4.0 > 0.25 * contrast  # a step, not a ripple
    d = t[j]
    k = 1.0 + d / np.maximum(dist[idx], 1e-9)
    h = big_h * (k - 1.0) / k
    h = h[strong]
    if len(h) < 0.5 * len(idx) or len(h) < 4:
        return Thickness(obj.id, None, float(len(h)) / len(idx))
    med = float(np.median(h))
    agree = float(np.mean(np.abs(h - med) < 0.3 * med + 1.0)) * len(h) / len(idx)
    if med < MIN_HEIGHT_MM or agree < 0.5:
        return Thickness(obj.id, None, agree)
    # a printed border shows all round; a wall only on the side facing the camera
    d_med = float(np.median(d[strong]))
    back = np.nonzero(np.einsum("ij,ij->i", normal, u) > 0.7)[0]
    back = back[:: max(1, len(back) // 60)]
    if len(back) >= 6:
        inward = -normal[back]
        pts_b = q[back, None, :] + t[None, : len(t)][..., None] * inward[:, None, :]
        prof_b = _sample_gray(
            gray, plane.to_image(pts_b.reshape(-1, 2)).reshape(len(back), len(t), 2)
        )
        sm_b = cv2.GaussianBlur(prof_b.astype(np.float32), (0, 0), sigmaX=1.5, sigmaY=0.01).astype(
            np.float64
        )
        g_b = np.abs(np.gradient(sm_b, axis=1))
        near = np.abs(t - d_med) < 0.3 * d_med + 2 * step
        c_b = np.abs(prof_b[:, -3:].mean(axis=1) - prof_b[:, :2].mean(axis=1)) + 10.0
        echo = (g_b[:, near].max(axis=1) * 4.0 > 0.25 * c_b).mean() if near.any() else 0.0
        if echo > _ECHO:
            return Thickness(obj.id, None, agree)
    return Thickness(obj.id, med, agree)
