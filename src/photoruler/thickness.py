"""Stage 5c, thickness: spot objects whose side walls show, and estimate their height.

Convention: image points (x, y) in pixels, integer = pixel centre; plane points in mm.

Seen from a camera centre C at height H, a prism's top face appears on the plane magnified
about the camera's foot point c by k = H / (H - h). On the side of the outline that faces
the camera, the outline is the bottom edge q, and the top face's edge shows further along
the ray from c through q, at c + k (q - c): a wall band of width d = (k - 1) |q - c| on the
plane, so h = H d / (|q - c| + d).

Each ray from the near side is sampled into the object; its steps (local maxima of the
gradient on any colour channel, parted from the outline's own edge by a dip) are the places
where a wall's top may be. A height predicts the band's width on every ray at once; its
support is the share of rays with a step there, less the share that steps scattered at
random would give (a textured top has many). A wall is called where

* that support beyond chance is high (one height explains most rays),
* the band is wide enough to be told from the outline's edge blur (and measured to ~10 %),
* the supporting steps all change brightness the same way (one wall below one top), and
* the far side shows no band of the same depth with the same contrast: a printed border or
  a stripe along the outline shows all round, a wall only on the side facing the camera.

A flat object's print or texture rarely passes all four. Where the wall is too narrow, or
the outline covers only part of the object, no height is given.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .geometry import outward_normals
from .types import FloatArray, ObjectMeasurement, Plane

MIN_HEIGHT_MM = 3.0
_STEP_SCORE = 0.25  # a step climbs at least this share of the profile's range (not a ripple)
_NOISE_LEVELS = 6.0  # grey levels added to a profile's range: steps in flat areas are noise
_EDGE_MARGIN_PX = 3.0  # the outline's edge blur: a ray has left the object this far inside it
_OUTSIDE_PX = 2.0  # profiles start this far outside the outline, to find its edge on them
_VALLEY = 0.5  # a wall step is parted from the outline's edge by a dip below this share of it
_MIN_WALL_PX = 4.0  # a narrower band is lost in the edge's blur and reads several % wide
_MAX_WALL = 0.15  # the band spans at most this share of the foot distance (h <= 13 % of H)
_PEAKS = 3  # the strongest steps of each ray that may be the wall's top
_AGREE = 0.1  # a step agrees with a height within this share of the band width it predicts,
_AGREE_PX = 1.0  # or within this many pixels, whichever is more
# share of the near-side rays that must agree, beyond chance. On seeds 20000+ (not the
# benchmark's): flat objects are first flagged below 0.45 (2 of 405 at 0.4), thick ones are
# lost above 0.55 (65 of 68 found at 0.6, 66 at 0.45-0.55); 0.5 keeps a margin both ways
_MIN_SUPPORT = 0.5
_SAME_WAY = 0.9  # share of the agreeing steps that must change brightness the same way
_ECHO = 0.5  # the far side's band shows this share of the near wall's contrast: a printed border
_ECHO_PX = 4.0  # the echo compares bands this wide either side of the wall's depth


@dataclass(frozen=True, slots=True)
class Thickness:
    """The evidence for one object's side walls."""

    object_id: int
    height_mm: float | None  # estimated height, None when no consistent wall was seen
    support: float  # share of the near-side rays that agree on it, beyond chance


@dataclass(frozen=True, slots=True)
class _Wall:
    """The best-supported height on the near side's rays, and the steps that support it."""

    height_mm: float
    support: float  # share of rays agreeing, beyond chance (1 = all, 0 = as if at random)
    rays: np.ndarray  # (m,) the agreeing rays
    steps: np.ndarray  # (m,) their agreeing step's sample index


def _sample(image: np.ndarray, pts_px: FloatArray) -> np.ndarray:
    """Bilinear samples of ``image`` at ``(..., 2)`` points: shape ``(C, ...)`` (C = 1 for gray).

    Channel first: every later step works along the profiles, one channel at a time.
    """
    shape = pts_px.shape[:-1]
    flat = pts_px.reshape(-1, 2)
    n = len(flat)
    cols = min(max(n, 1), 4096)
    rows = -(-n // cols)
    # remap's two float32 maps, written straight from the points (zeros pad the last row)
    maps = np.zeros((2, rows * cols), np.float32)
    maps[0, :n], maps[1, :n] = flat[:, 0], flat[:, 1]
    v = cv2.remap(
        image,
        maps[0].reshape(rows, cols),
        maps[1].reshape(rows, cols),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    v = v.reshape(rows * cols, -1)[:n]
    return np.ascontiguousarray(v.T, dtype=np.float64).reshape(v.shape[1], *shape)


def _rays(start: FloatArray, direction: FloatArray, t: FloatArray) -> FloatArray:
    """``start + t direction`` for each of ``(n, 2)`` starts and ``(T,)`` steps: ``(n, T, 2)``.

    Axis by axis: numpy's loops over a last axis of 2 (or 3 channels) are several times
    slower than over the T samples; the values are the same.
    """
    out = np.empty((len(start), len(t), 2))
    for c in range(2):
        out[:, :, c] = start[:, None, c] + t[None, :] * direction[:, None, c]
    return out


def _inside(outline_px: FloatArray, pts_px: FloatArray, margin_px: float) -> np.ndarray:
    """Whether each point lies inside ``outline_px`` by more than ``margin_px``.

    The outline's mask (its bounding box and 2 px) is eroded only over the points' own box
    and the erosion's reach: the profiles of one side cover a fraction of a large object,
    and within its reach of a point the erosion meets no edge the whole mask does not have.
    """
    lo = np.floor(outline_px.min(axis=0)).astype(int) - 2
    hi = np.ceil(outline_px.max(axis=0)).astype(int) + 2
    mask = np.zeros((hi[1] - lo[1] + 1, hi[0] - lo[0] + 1), np.uint8)
    poly = np.round((outline_px - lo) * 16).astype(np.int32)
    cv2.fillPoly(mask, [poly], 1, cv2.LINE_8, shift=4)
    # a point off the mask is moved onto its edge, which the 2 px margin keeps 0 (eroded
    # too): outside either way, without masking every array by the points that are on it
    x = np.round(pts_px[..., 0] - lo[0]).astype(int)  # per axis: see _rays
    y = np.round(pts_px[..., 1] - lo[1]).astype(int)
    np.clip(x, 0, mask.shape[1] - 1, out=x)
    np.clip(y, 0, mask.shape[0] - 1, out=y)
    r = max(1, round(margin_px))
    # the window eroded: the points' box and the erosion's reach
    x0, y0 = max(int(x.min()) - r, 0), max(int(y.min()) - r, 0)
    x1, y1 = min(int(x.max()) + r + 1, mask.shape[1]), min(int(y.max()) + r + 1, mask.shape[0])
    win = cv2.erode(
        mask[y0:y1, x0:x1], cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    )
    return np.asarray(win[y - y0, x - x0] > 0)


def _within(
    prof: np.ndarray, outline_px: FloatArray, pts_px: FloatArray, allowed: np.ndarray, start: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Profiles cut to where they run inside the outline (past its edge blur) and ``allowed``.

    ``prof`` ``(C, n, T)``. Returns (profiles whose samples past the cut repeat the last one
    inside, the first sample inside, the last one), per profile; a profile never inside has
    first = len.
    """
    n, nt = prof.shape[1:]
    inside = _inside(outline_px, pts_px, _EDGE_MARGIN_PX)
    inside[:, :start] = False
    cols = np.arange(nt)
    first = _first_true(inside)
    entered = cols[None, :] >= first[:, None]
    cut = _first_true((entered & ~inside) | ~allowed)  # the first sample left out
    left = cols[None, :] >= cut[:, None]
    last = np.maximum(cut - 1, 0)
    fill = prof[:, np.arange(n), last][:, :, None]
    return np.where(left, fill, prof), first, last


def _first_true(a: np.ndarray) -> np.ndarray:
    """Index of each row's first True, or the row's length where it has none."""
    return np.where(a.any(axis=1), np.argmax(a, axis=1), a.shape[1])


def _gradients(prof: np.ndarray) -> np.ndarray:
    """Smoothed signed gradient along each profile ``(C, n, T)``, per channel: ``(C, n, T)``.

    In float32: these arrays are the bulk of the work. The channels are blurred as one image
    of ``C n`` rows: the blur does not reach across rows (sigmaY=0.01 makes a 1-tap kernel).
    """
    c, n, nt = prof.shape
    rows = prof.reshape(c * n, nt).astype(np.float32)
    sm = cv2.GaussianBlur(rows, (0, 0), sigmaX=1.5, sigmaY=0.01)
    return np.gradient(sm.reshape(c, n, nt), axis=2)


def _step_scores(
    prof: np.ndarray, mag: np.ndarray, first: np.ndarray, last: np.ndarray, edge_at: slice
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Score ``(n, T)`` of a wall/top step at each sample of each profile (0: none there).

    A step is a local maximum of a channel's gradient (``mag`` ``(C, n, T)``, its magnitude,
    along the profiles ``prof`` ``(C, n, T)``), past the outline's own edge (the strongest
    gradient within ``edge_at``) and parted from it by a dip below ``_VALLEY`` of the step,
    short of where the profile leaves the object (``last``). Its score is the gradient
    against the channel's range inside the object (from ``first`` to the end), so a dark wall
    below a black top counts as much as a grey one below a white top; the best channel's
    score is kept. Returns (score, its channel ``(n, T)``, the edge's sample ``(n,)``).
    """
    _, n, nt = prof.shape
    cols = np.arange(nt)
    edge = edge_at.start + np.argmax(mag[:, :, edge_at].max(axis=0), axis=1)
    past_edge = cols[None, :] > edge[:, None]
    # the lowest gradient from the outline's edge up to each sample
    low = np.where(past_edge, mag, mag.dtype.type(np.inf))
    np.fmin.accumulate(low, axis=2, out=low)  # as np.minimum's (no NaN here), but faster
    mid = mag[..., 1:-1]
    peak = np.zeros(mag.shape, dtype=bool)
    peak[..., 1:-1] = (
        (mid >= mag[..., :-2]) & (mid > mag[..., 2:]) & (low[..., :-2] < _VALLEY * mid)
    )
    peak &= past_edge & (cols[None, :] < last[:, None] - 2)
    rows = np.arange(n)
    s0 = np.minimum(first, nt - 2)
    inner = 0.5 * (prof[:, rows, s0] + prof[:, rows, s0 + 1])  # (C, n)
    # the mean of the last three samples, summed in order
    rng = np.abs((prof[:, :, -3] + prof[:, :, -2] + prof[:, :, -1]) / 3.0 - inner)
    gain = (4.0 / (rng + _NOISE_LEVELS)).astype(mag.dtype)
    score = np.where(peak, mag * gain[:, :, None], mag.dtype.type(0.0))
    best, chan = _channel_max(score)
    return best, chan, edge


def _channel_max(score: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The maximum of ``(C, n, T)`` over its channels, and the first channel that has it (as
    ``np.argmax(axis=0)``, which is several times slower over so short an axis)."""
    best = score[0].copy()
    chan = np.zeros(best.shape, dtype=np.intp)
    for c in range(1, score.shape[0]):
        chan[score[c] > best] = c
        np.maximum(best, score[c], out=best)
    return best, chan


def _peak_offset(left: np.ndarray, mid: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Sub-sample offset (-0.5..0.5) of peaks from three samples around each (a parabola)."""
    curv = left - 2.0 * mid + right
    safe = np.where(curv < -1e-9, curv, -1.0)
    return np.where(curv < -1e-9, np.clip(0.5 * (left - right) / safe, -0.5, 0.5), 0.0)


def _strongest_steps(
    score: np.ndarray, chan: np.ndarray, mag: np.ndarray, edge: np.ndarray, step_mm: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each ray's ``_PEAKS`` strongest steps: (samples, scores, band widths in mm), ``(n, K)``.

    A band's width runs from the outline's edge to the step, both to a fraction of a sample
    (``mag`` ``(C, n, T)`` is the gradient's magnitude per channel).
    """
    n, nt = score.shape
    k = min(_PEAKS, nt)
    top = np.argpartition(-score, k - 1, axis=1)[:, :k]
    val = np.take_along_axis(score, top, axis=1)
    by = np.argsort(-val, axis=1)
    order = np.take_along_axis(top, by, axis=1)
    val = np.take_along_axis(val, by, axis=1)
    rows = np.arange(n)[:, None]
    j = np.clip(order, 1, nt - 2)
    c = chan[rows, j]
    at = order + _peak_offset(mag[c, rows, j - 1], mag[c, rows, j], mag[c, rows, j + 1])
    e = np.clip(edge, 1, nt - 2)
    r = np.arange(n)
    at_e = e + _peak_offset(*(mag[:, r, e + o].max(axis=0) for o in (-1, 0, 1)))
    return order, val, (at - at_e[:, None]) * step_mm


def _best_wall(
    order: np.ndarray,
    val: np.ndarray,
    d_mm: np.ndarray,
    dist: FloatArray,
    big_h: float,
    tol_mm: float,
    span_mm: FloatArray,
) -> _Wall | None:
    """The height that most rays' steps agree on, beyond what chance would give.

    ``order``, ``val``, ``d_mm`` ``(n, K)``: each ray's strongest steps (see
    ``_strongest_steps``); ``dist`` each ray's distance from the camera's foot, ``big_h``
    the camera's height, ``tol_mm`` the least tolerance on a band's width, ``span_mm`` how
    far each ray was searched.
    """
    found = val > _STEP_SCORE
    d = np.where(found, d_mm, np.nan)
    heights = big_h * d / (dist[:, None] + d)
    cand = heights[found]
    cand = cand[cand >= MIN_HEIGHT_MM]
    if len(cand) == 0:
        return None
    pred = cand[:, None] * dist[None, :] / (big_h - cand[:, None])  # (M, n) predicted widths
    tol = np.maximum(_AGREE * pred, tol_mm)
    m, n, nk = len(cand), *d.shape
    # (K, M, n), step by step: broadcasting along so short a last axis is several times slower
    hit = np.empty((nk, m, n), dtype=bool)
    off = np.empty((m, n))
    for k in range(nk):
        np.subtract(d[None, :, k], pred, out=off)
        np.less_equal(np.abs(off, out=off), tol, out=hit[k])
    ray_hit = hit[0].copy()  # hit.any(axis=0)
    for k in range(1, nk):
        ray_hit |= hit[k]
    share = ray_hit.mean(axis=1)
    # a ray's steps strewn evenly over its search would meet a window of 2 tol this often
    span = np.maximum(span_mm, 1e-6)
    chance = np.multiply(found.sum(axis=1)[None, :] * 2.0, tol, out=off)
    np.divide(chance, span[None, :], out=chance)
    chance = np.minimum(1.0, chance, out=chance).mean(axis=1)
    support = (share - chance) / np.maximum(1.0 - chance, 1e-6)
    # the steps' strength (at most 1) only breaks near-ties: it is summed for the candidates
    # that it could lift to the top, as the sum over (n, K) of the agreeing scores, on rows
    # of n K (one axis, as for every candidate)
    near = np.nonzero(support >= support.max() - 2e-3)[0]
    rows = hit[:, near].transpose(1, 2, 0).reshape(len(near), n * nk)
    agreeing = np.where(rows, val.reshape(1, n * nk), 0.0)
    strength = agreeing.sum(axis=1) / (val.size * val.max())
    b = int(near[np.argmax(support[near] + 1e-3 * strength)])  # ties: the stronger steps
    rays = np.nonzero(ray_hit[b])[0]
    k = np.argmax(hit[:, b, rays], axis=0)  # the strongest agreeing step of each ray
    return _Wall(
        height_mm=_median(heights[rays, k]),
        support=float(support[b]),
        rays=rays,
        steps=order[rays, k],
    )


def _median(values: np.ndarray) -> float:
    """``np.median`` of a finite 1-D array, to the bit, without its overhead (a sort)."""
    s = np.sort(values)
    n = len(s)
    if n == 0:
        return float("nan")  # as np.median's (without its warning)
    return float(s[n // 2] if n % 2 else (s[n // 2 - 1] + s[n // 2]) / 2.0)


def _band_contrast(
    prof: np.ndarray, t: FloatArray, d: FloatArray, ch: np.ndarray, start: np.ndarray, w: float
) -> float:
    """Median over profiles of level in [d - w, d) minus level in [d, d + w), in channel ``ch``.

    ``prof`` ``(C, m, T)``. Only samples from ``start`` on count (past the outline's edge).
    """
    m, nt = prof.shape[1:]
    wi = np.minimum(d, w)[:, None]
    near = (np.arange(nt)[None, :] >= start[:, None]) & (t < d[:, None]) & (t >= d[:, None] - wi)
    far = (t >= d[:, None]) & (t < d[:, None] + wi)
    v = prof[ch[:, None], np.arange(m)[:, None], np.arange(nt)[None, :]]
    n_near, n_far = near.sum(axis=1), far.sum(axis=1)
    ok = (n_near >= 2) & (n_far >= 2)
    if not ok.any():
        return 0.0
    diff = (v * near).sum(axis=1)[ok] / n_near[ok] - (v * far).sum(axis=1)[ok] / n_far[ok]
    return _median(diff)


def estimate_thickness(gray: np.ndarray, plane: Plane, obj: ObjectMeasurement) -> Thickness:
    """Look for the wall/top edge along the near side of ``obj``'s outline (see module doc)."""
    pose = plane.pose
    if pose is None or len(obj.contour_mm) < 12:
        return Thickness(obj.id, None, 0.0)
    cam = pose.center_mm
    foot = cam[:2]
    big_h = float(cam[2])
    q = obj.contour_mm
    normal = outward_normals(q)
    away = q - foot[None, :]
    dist = np.linalg.norm(away, axis=1)
    u = away / np.maximum(dist[:, None], 1e-9)
    facing = np.einsum("ij,ij->i", normal, -u) > 0.7  # the outline faces the camera's foot
    idx = np.nonzero(facing)[0][:: max(1, int(np.sum(facing)) // 60)]
    if len(idx) < 6:
        return Thickness(obj.id, None, 0.0)
    # each profile runs from just outside the outline through the object along the ray, up
    # to short of its far side
    # (the outline's extent along each ray beyond its start: max_j (q_j - q_i) . u_i)
    chord = (q @ u[idx].T).max(axis=0) - np.einsum("ij,ij->i", q[idx], u[idx])
    reach = float(min(np.max(np.minimum(0.9 * chord, _MAX_WALL * dist[idx])), 120.0)) + 1.0
    mm_per_px = plane.mm_per_px
    step = max(0.1, mm_per_px * 0.5)
    pre = int(np.ceil(_OUTSIDE_PX * mm_per_px / step))  # samples outside the outline
    t = np.arange(-pre, int(reach / step)) * step
    pts_mm = _rays(q[idx], u[idx], t)
    pts_px = plane.to_image(pts_mm.reshape(-1, 2)).reshape(pts_mm.shape)
    prof = _sample(gray, pts_px)
    start = pre + max(2, round(4 * mm_per_px / step))  # past the outline's own edge
    # only while the ray is still inside the outline (short of its edge's blur): a ray
    # leaving through a side must not read that side's edge as a wall's top
    limit = _MAX_WALL * dist[idx]
    prof_lim, first, last = _within(prof, obj.contour_px, pts_px, t <= limit[:, None], start)
    grad = _gradients(prof_lim)
    mag = np.abs(grad)
    score, chan, edge = _step_scores(prof_lim, mag, first, last, slice(0, 2 * pre + 1))
    score[:, t < _MIN_WALL_PX * mm_per_px] = 0.0  # too narrow a band to tell or measure
    order, val, d_mm = _strongest_steps(score, chan, mag, edge, step)
    wall = _best_wall(order, val, d_mm, dist[idx], big_h, _AGREE_PX * mm_per_px, t[last])
    if wall is None:
        return Thickness(obj.id, None, 0.0)
    if wall.height_mm < MIN_HEIGHT_MM or wall.support < _MIN_SUPPORT:
        return Thickness(obj.id, None, wall.support)
    # one wall below one top: every supporting step changes brightness the same way
    rise = grad.sum(axis=0)[wall.rays, wall.steps]
    if max(np.mean(rise > 0), np.mean(rise < 0)) < _SAME_WAY:
        return Thickness(obj.id, None, wall.support)
    # A printed border (or a stripe along the outline) shows all round at the same depth; a
    # wall only on the side facing the camera: behind the far side's outline lies the top face
    # itself. So the far side's edge as deep as the near wall (across the outline: the rays
    # cross the near side aslant) must not repeat the wall's contrast.
    d = t[wall.steps]
    ch = chan[wall.rays, wall.steps]
    w = _ECHO_PX * mm_per_px
    near_c = _band_contrast(prof_lim[:, wall.rays], t, d, ch, np.full(len(d), pre + 1), w)
    back = np.nonzero(np.einsum("ij,ij->i", normal, u) > 0.7)[0]
    back = back[:: max(1, len(back) // 60)]
    if len(back) >= 6 and abs(near_c) > 0:
        inward = -normal[back]
        pts_b = _rays(q[back], inward, t)
        px_b = plane.to_image(pts_b.reshape(-1, 2)).reshape(pts_b.shape)
        prof_b = _sample(gray, px_b)
        prof_b, first_b, _ = _within(
            prof_b, obj.contour_px, px_b, np.ones((1, len(t)), bool), start
        )
        ch_b = np.full(len(back), int(np.bincount(ch).argmax()))
        aslant = np.einsum("ij,ij->i", normal[idx], -u[idx])[wall.rays]
        d_b = np.full(len(back), _median(d * aslant))
        far_c = _band_contrast(prof_b, t, d_b, ch_b, first_b, w)
        if far_c * near_c > 0 and abs(far_c) > _ECHO * abs(near_c):
            return Thickness(obj.id, None, wall.support)
    return Thickness(obj.id, wall.height_mm, wall.support)
