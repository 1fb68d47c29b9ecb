"""Draw a measurement onto a copy of the photo: outlines, min-area rectangles, labels, markers."""

from __future__ import annotations

import cv2
import numpy as np

from ..config import UNITS_PER_MM
from ..geometry import STRAIGHT_BAND_PX, min_area_rect, rect_corners
from ..types import ImageArray, Measurement, ObjectMeasurement

_COLOURS = [
    (60, 200, 60),
    (255, 160, 0),
    (0, 140, 255),
    (230, 60, 230),
    (0, 220, 220),
    (255, 80, 80),
]


def _fmt(v_mm: float, units: str) -> str:
    v = v_mm * UNITS_PER_MM[units]
    return f"{v:.1f}" if units == "mm" else f"{v:.2f}"


def label_text(
    o_length: float, o_width: float, sigma: tuple[float, float] | None, units: str
) -> str:
    """``"177.2 ± 0.4 x 45.0 ± 0.3 mm"`` (or without ± when no uncertainty is known)."""
    if sigma is None:
        return f"{_fmt(o_length, units)} x {_fmt(o_width, units)} {units}"
    return (
        f"{_fmt(o_length, units)} ± {_fmt(1.96 * sigma[0], units)} x "
        f"{_fmt(o_width, units)} ± {_fmt(1.96 * sigma[1], units)} {units}"
    )


# what a flag means, said on the label: the number beside it is less sure than it looks
_FLAG_WORDS = {
    "soft_outline": "soft outline",
    "likely_thick": "looks thick",
    "outside_markers": "far from the marker",
    "ambiguous_rectangle": "two rectangles fit",
    "lens_uncorrected": "lens may distort",
    "sheet_edge": "at the sheet's edge",
    "outline_gaps": "gaps in outline",
}


def object_label(o: ObjectMeasurement, units: str) -> str:
    """An object's label on the annotated image: ``"#3 177.2 ± 0.4 x 45.0 ± 0.3 mm"``, and
    its flags in words (``"(soft outline)"``)."""
    sig = (o.sigma_mm.length_mm, o.sigma_mm.width_mm) if o.sigma_mm else None
    text = f"#{o.id} " + label_text(o.length_mm, o.width_mm, sig, units)
    words = [_FLAG_WORDS[f] for f in o.flags if f in _FLAG_WORDS]
    return f"{text} ({', '.join(words)})" if words else text


def place_labels(
    anchors_px: np.ndarray,
    sizes_px: np.ndarray,
    image_size_px: tuple[int, int],
    *,
    gap_px: float = 3.0,
    taken_px: np.ndarray | None = None,
) -> np.ndarray:
    """Top-left corners (x, y) for label boxes of ``sizes_px`` (w, h) centred near
    ``anchors_px``: each at least ``gap_px`` clear of every other, inside the image where it
    fits.

    Each label in turn goes to its anchor, or else to the nearest free place above or below
    it, a label's height at a time; then beside it, a label's width at a time (small objects
    side by side in clutter). ``taken_px``: boxes (x0, y0, x1, y1) already drawn (the markers'
    ids). A label that finds no free place within reach stays centred on its anchor.
    """
    w, h = image_size_px
    boxes = [tuple(float(v) for v in b) for b in (taken_px if taken_px is not None else [])]
    anchors = np.asarray(anchors_px, float).reshape(-1, 2)
    sizes = np.asarray(sizes_px, float).reshape(-1, 2)
    out = np.zeros((len(anchors), 2))

    def inside(x: float, y: float, bw: float, bh: float) -> tuple[float, float]:
        return float(np.clip(x, 0, max(0, w - bw))), float(np.clip(y, 0, max(0, h - bh)))

    for k in range(len(anchors)):
        (ax, ay), (bw, bh) = anchors[k], sizes[k]
        shifts = [(0.0, 0.0)]
        shifts += [(0.0, s * n * (bh + gap_px)) for n in range(1, 7) for s in (1, -1)]
        shifts += [(s * n * (bw + gap_px), 0.0) for n in range(1, 3) for s in (1, -1)]
        spot = inside(ax - bw / 2, ay - bh / 2, bw, bh)  # crowded all round: on its anchor
        for dx, dy in shifts:
            x, y = inside(ax - bw / 2 + dx, ay - bh / 2 + dy, bw, bh)
            if not any(
                x < b[2] + gap_px
                and b[0] < x + bw + gap_px
                and y < b[3] + gap_px
                and b[1] < y + bh + gap_px
                for b in boxes
            ):
                spot = (x, y)
                break
        out[k] = spot
        boxes.append((spot[0], spot[1], spot[0] + bw, spot[1] + bh))
    return out


def label_anchor(
    contour_px: np.ndarray, size_px: tuple[float, float], image_size_px: tuple[int, int]
) -> tuple[float, float]:
    """Where an object's label (box ``size_px``, w x h) is centred: on the object where it
    fits inside the object's bounding box with room to spare, else just below the object
    (above it where the image ends there), so that it hides no small object's outline."""
    pts = np.asarray(contour_px, float).reshape(-1, 2)
    x0, y0 = pts.min(axis=0)
    x1, y1 = pts.max(axis=0)
    bw, bh = size_px
    cx, cy = (x0 + x1) / 2.0, (y0 + y1) / 2.0
    if bw <= 0.8 * (x1 - x0) and bh <= 0.5 * (y1 - y0):
        return float(cx), float(cy)
    gap = max(2.0, 0.25 * bh)
    if y1 + gap + bh <= image_size_px[1]:
        return float(cx), float(y1 + gap + bh / 2.0)
    return float(cx), float(y0 - gap - bh / 2.0)


def _font(px: int):  # type: ignore[no-untyped-def]
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=px)
    except (TypeError, OSError):  # Pillow without FreeType
        return None


def annotate(image: ImageArray, m: Measurement, *, units: str = "mm") -> ImageArray:
    """Return a new BGR image with the measurement drawn on it (the input is not modified).

    Labels give length x width with 95 % intervals; line widths and text scale with the
    image so they stay readable at any resolution.
    """
    out = np.array(image, dtype=np.uint8, copy=True)
    if out.ndim == 2:
        out = np.asarray(cv2.cvtColor(out, cv2.COLOR_GRAY2BGR), dtype=np.uint8)
    h, w = out.shape[:2]
    diag = float(np.hypot(w, h))
    thick = max(1, round(diag / 900))
    font_scale = max(0.4, diag / 2600)
    font = cv2.FONT_HERSHEY_SIMPLEX
    shift = 4
    mul = 1 << shift

    def poly(pts: np.ndarray) -> np.ndarray:
        return np.round((np.asarray(pts, float)) * mul).astype(np.int32).reshape(-1, 1, 2)

    taken = []  # the markers' id tags: the objects' labels keep off them
    for mk in m.markers:
        colour = (255, 0, 255) if mk.reference else (200, 120, 200)
        cv2.polylines(out, [poly(mk.corners_px)], True, colour, thick, cv2.LINE_AA, shift)
        tl = mk.corners_px[0]
        org = (int(tl[0]), int(tl[1] - 4 * thick))
        tag = f"id {mk.id}"
        cv2.putText(out, tag, org, font, font_scale * 0.7, colour, thick, cv2.LINE_AA)
        (tw, th), base = cv2.getTextSize(tag, font, font_scale * 0.7, thick)
        taken.append((org[0], org[1] - th, org[0] + tw, org[1] + base))
    labels = []
    for o in m.objects:
        colour = _COLOURS[o.id % len(_COLOURS)]
        cv2.polylines(out, [poly(o.contour_px)], True, colour, thick, cv2.LINE_AA, shift)
        # the same rectangle the measures come from (straight sides on their runs' median)
        band_mm = STRAIGHT_BAND_PX * m.plane.mm_per_px_near(o.contour_px)
        c, length, width, angle = min_area_rect(o.contour_mm, straight_band=band_mm)
        box_px = m.plane.to_image(rect_corners(c, length, width, angle))
        cv2.polylines(
            out, [poly(box_px)], True, (0, 0, 255), max(1, thick // 2), cv2.LINE_AA, shift
        )
        labels.append((o, object_label(o, units)))
    pil_font = _font(max(11, round(diag / 95)))
    if pil_font is None:  # Hershey fonts have no ± or ×
        texts = [text.replace("±", "+-").replace("×", "x") for _, text in labels]
        sized = [cv2.getTextSize(t, font, font_scale, thick) for t in texts]
        boxes = [(tw + 6, th + base + 4) for (tw, th), base in sized]
        spots = place_labels(  # the white box: 3 px round the text, 1 below its baseline
            np.array(
                [
                    label_anchor(o.contour_px, b, (w, h))
                    for (o, _), b in zip(labels, boxes, strict=True)
                ]
            ).reshape(-1, 2),
            np.array(boxes).reshape(-1, 2),
            (w, h),
            taken_px=np.array(taken).reshape(-1, 4),
        )
        for text, ((tw, th), base), (x0, y0) in zip(texts, sized, spots, strict=True):
            x, y = int(x0) + 3, int(y0) + 3 + th  # the text's baseline origin in its box
            cv2.rectangle(out, (x - 3, y - th - 3), (x + tw + 3, y + base + 1), (255, 255, 255), -1)
            cv2.putText(out, text, (x, y), font, font_scale, (20, 20, 20), thick, cv2.LINE_AA)
        return out
    from PIL import Image, ImageDraw

    pil = Image.fromarray(np.ascontiguousarray(out[:, :, ::-1]))
    draw = ImageDraw.Draw(pil)
    pad = max(2, round(diag / 900))
    bbox = [draw.textbbox((0, 0), text, font=pil_font) for _, text in labels]
    sizes = [(b[2] - b[0] + 2 * pad, b[3] - b[1] + 2 * pad) for b in bbox]
    spots = place_labels(  # the white box: the text and ``pad`` round it
        np.array(
            [label_anchor(o.contour_px, b, (w, h)) for (o, _), b in zip(labels, sizes, strict=True)]
        ).reshape(-1, 2),
        np.array(sizes).reshape(-1, 2),
        (w, h),
        gap_px=max(3, pad),
        taken_px=np.array(taken).reshape(-1, 4),
    )
    for (_, text), (bx0, by0, bx1, by1), (x0, y0) in zip(labels, bbox, spots, strict=True):
        draw.rectangle(
            (x0, y0, x0 + bx1 - bx0 + 2 * pad, y0 + by1 - by0 + 2 * pad), fill=(255, 255, 255)
        )
        draw.text((x0 + pad - bx0, y0 + pad - by0), text, font=pil_font, fill=(20, 20, 20))
    return np.ascontiguousarray(np.asarray(pil)[:, :, ::-1])
