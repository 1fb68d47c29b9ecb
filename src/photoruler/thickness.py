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
_STEP_SCORE = 0.25  # a step climbs at least this share of the profile's range (not a ripple)
_NOISE_LEVELS = 6.0
_EDGE_MARGIN_PX = 3.0
_AGREE = 0.1  # rays whose height is within this fraction (+ 1 mm) of the median agree
_MIN_SUPPORT = 0.7  # share of the near-side rays that must agree  # the outline's edge blur: profiles stop this far inside it  # grey levels added to a profile's range: steps in flat areas are noise
_ECHO = 0.5  # the far side's band shows this share of the near wall's contrast: a printed border


@dataclass(frozen=True, slots=True)
class Thickness:
    """The evidence for one object's side walls."""

    object_id: int
    height_mm: float | None  # estimated height, None when no consistent wall was seen
    support: float  # fraction of the near-side points that agree


def _sample(image: np.ndarray, pts_px: FloatArray) -> np.ndarray:
    """Bilinear samples of ``image`` at ``(..., 2)`` points: shape ``(..., C)`` (C = 1 for gray)."""
    shape = pts_px.shape[:-1]
    flat = pts_px.reshape(-1, 2).astype(np.float32)
    cols = min(max(len(flat), 1), 4096)
    rows = -(-len(flat) // cols)
    pad = np.zeros((rows * cols, 2), np.float32)
    pad[: len(flat)] = flat
    v = cv2.remap(
        image,
        np.ascontiguousarray(pad[:, 0].reshape(rows, cols)),
        np.ascontiguousarray(pad[:, 1].reshape(rows, cols)),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    v = np.asarray(v, dtype=np.float64).reshape(rows * cols, -1)
    return v[: len(flat)].reshape(*shape, v.shape[1])


def _inside(outline_px: FloatArray, pts_px: FloatArray, margin_px: float) -> np.ndarray:
    """Whether each point lies inside ``outline_px`` by more than ``margin_px``."""
    lo = np.floor(outline_px.min(axis=0)).astype(int) - 2
    hi = np.ceil(outline_px.max(axis=0)).astype(int) + 2
    mask = np.zeros((hi[1] - lo[1] + 1, hi[0] - lo[0] + 1), np.uint8)
    poly = np.round((outline_px - lo) * 16).astype(np.int32)
    cv2.fillPoly(mask, [poly], 1, cv2.LINE_8, shift=4)
    r = max(1, round(margin_px))
    mask = cv2.erode(mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
    ij = np.round(pts_px - lo).astype(int)
    ok = (
        (ij[..., 0] >= 0)
        & (ij[..., 0] < mask.shape[1])
        & (ij[..., 1] >= 0)
        & (ij[..., 1] < mask.shape[0])
    )
    out = np.zeros(pts_px.shape[:-1], bool)
    out[ok] = mask[ij[..., 1][ok], ij[..., 0][ok]] > 0
    return out


def _within(
    prof: np.ndarray, outline_px: FloatArray, pts_px: FloatArray, allowed: np.ndarray, start: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Profiles cut to where they run inside the outline (past its edge blur) and ``allowed``.

    Returns (profiles whose samples past the cut repeat the last one inside, the first
    sample inside, the last one), per profile; a profile never inside has first = len.
    """
    n, nt = prof.shape[:2]
    inside = _inside(outline_px, pts_px, _EDGE_MARGIN_PX)
    inside[:, :start] = False
    entered = np.cumsum(inside, axis=1) > 0
    first = np.where(entered.any(axis=1), np.argmax(entered, axis=1), nt)
    left = np.cumsum((entered & ~inside) | ~allowed, axis=1) > 0
    last = np.maximum(np.sum(~left, axis=1) - 1, 0)
    fill = prof[np.arange(n), last][:, None, :]
    return np.where(left[..., None], fill, prof), first, last


def _steps(prof: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Strongest step of each profile ``(n, T, C)`` beyond its sample ``start[i]``, over channels.

    Returns (index of the step, its score, the channel): the score is the smoothed gradient
    against the profile's own range inside the object (beyond its outline edge), so a dark
    wall below a black top counts as much as a grey one below a white top.
    """
    n, _, nc = prof.shape
    best_j = np.zeros(n, dtype=int)
    best_s = np.full(n, -1.0)
    best_c = np.zeros(n, dtype=int)
    for c in range(nc):
        sm = cv2.GaussianBlur(
            np.ascontiguousarray(prof[:, :, c], dtype=np.float32), (0, 0), sigmaX=1.5, sigmaY=0.01
        ).astype(np.float64)
        g = np.abs(np.gradient(sm, axis=1))
        cols = np.arange(g.shape[1])[None, :]
        g[cols <= start[:, None]] = 0
        j = np.argmax(g, axis=1)
        s0 = np.minimum(start, g.shape[1] - 2)
        inner = 0.5 * (prof[np.arange(n), s0, c] + prof[np.arange(n), s0 + 1, c])
        rng = np.abs(prof[:, -3:, c].mean(axis=1) - inner)
        score = g[np.arange(n), j] * 4.0 / (rng + _NOISE_LEVELS)
        better = score > best_s
        best_j = np.where(better, j, best_j)
        best_s = np.where(better, score, best_s)
        best_c = np.where(better, c, best_c)
    return best_j, best_s, best_c


def _band_contrast(
    prof: np.ndarray, t: FloatArray, d: FloatArray, ch: np.ndarray, start: np.ndarray
) -> float:
    """Median over profiles of (level in the band [start, d)) - (level in [d, 2 d)), per channel."""
    out = []
    for i in range(len(prof)):
        a = (np.arange(len(t)) >= start[i]) & (t < d[i])
        b = (t >= d[i]) & (t < 2.0 * d[i])
        if a.sum() >= 2 and b.sum() >= 2:
            out.append(prof[i, a, ch[i]].mean() - prof[i, b, ch[i]].mean())
    return float(np.median(out)) if out else 0.0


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
    reach = float(min(np.max(np.minimum(0.9 * chord, 0.15 * dist[idx])), 120.0)) + 1.0
    step = max(0.1, plane.mm_per_px * 0.5)
    t = np.arange(0.0, reach, step)
    pts_mm = q[idx, None, :] + t[None, :, None] * u[idx, None, :]
    pts_px = plane.to_image(pts_mm.reshape(-1, 2)).reshape(len(idx), len(t), 2)
    prof = _sample(gray, pts_px)
    start = max(2, round(4 * plane.mm_per_px / step))  # past the outline's own edge
    # a wall from a height of at most ~13 % of the camera's, and only while the ray is still
    # inside the outline (short of its edge's blur): a ray leaving through a side must not
    # read that side's edge as a wall's top
    limit = 0.15 * dist[idx]
    prof_lim, first, last = _within(prof, obj.contour_px, pts_px, t <= limit[:, None], start)
    j, score, ch = _steps(prof_lim, first)
    strong = (score > _STEP_SCORE) & (j > first) & (j < last - 2)
    d = t[j]
    k = 1.0 + d / np.maximum(dist[idx], 1e-9)
    h = big_h * (k - 1.0) / k
    h = h[strong]
    if len(h) < 0.5 * len(idx) or len(h) < 4:
        return Thickness(obj.id, None, float(len(h)) / len(idx))
    med = float(np.median(h))
    # a wall's rays all tell the same height (to a few %): texture or print steps do not
    agree = float(np.mean(np.abs(h - med) < _AGREE * med + 1.0)) * len(h) / len(idx)
    if med < MIN_HEIGHT_MM or agree < _MIN_SUPPORT:
        return Thickness(obj.id, None, agree)
    # A printed border (or a stripe along the outline) shows all round at the same depth; a
    # wall only on the side facing the camera: behind the far side's outline lies the top face
    # itself. So the far side's band as deep as the near wall must not repeat the wall's
    # contrast against what lies beyond it.
    d_med = float(np.median(d[strong]))
    near_c = _band_contrast(prof_lim[strong], t, d[strong], ch[strong], first[strong])
    back = np.nonzero(np.einsum("ij,ij->i", normal, u) > 0.7)[0]
    back = back[:: max(1, len(back) // 60)]
    if len(back) >= 6 and abs(near_c) > 0:
        inward = -normal[back]
        pts_b = q[back, None, :] + t[None, :, None] * inward[:, None, :]
        px_b = plane.to_image(pts_b.reshape(-1, 2)).reshape(len(back), len(t), 2)
        prof_b = _sample(gray, px_b)
        prof_b, first_b, _ = _within(
            prof_b, obj.contour_px, px_b, np.ones((1, len(t)), bool), start
        )
        ch_b = np.full(len(back), int(np.bincount(ch[strong]).argmax()))
        far_c = _band_contrast(prof_b, t, np.full(len(back), d_med), ch_b, first_b)
        if far_c * near_c > 0 and abs(far_c) > _ECHO * abs(near_c):
            return Thickness(obj.id, None, agree)
    return Thickness(obj.id, med, agree)
