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
}


def object_label(o: ObjectMeasurement, units: str) -> str:
    """An object's label on the annotated image: ``"#3 177.2 ± 0.4 x 45.0 ± 0.3 mm"``, and
    its flags in words (``"(soft outline)"``)."""
    sig = (o.sigma_mm.length_mm, o.sigma_mm.width_mm) if o.sigma_mm else None
    text = f"#{o.id} " + label_text(o.length_mm, o.width_mm, sig, units)
    words = [_FLAG_WORDS[f] for f in o.flags if f in _FLAG_WORDS]
    return f"{text} ({', '.join(words)})" if words else text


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

    for mk in m.markers:
        colour = (255, 0, 255) if mk.reference else (200, 120, 200)
        cv2.polylines(out, [poly(mk.corners_px)], True, colour, thick, cv2.LINE_AA, shift)
        tl = mk.corners_px[0]
        cv2.putText(
            out,
            f"id {mk.id}",
            (int(tl[0]), int(tl[1] - 4 * thick)),
            font,
            font_scale * 0.7,
            colour,
            thick,
            cv2.LINE_AA,
        )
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
        for o, text in labels:
            text = text.replace("±", "+-").replace("×", "x")
            (tw, th), base = cv2.getTextSize(text, font, font_scale, thick)
            x = int(np.clip(o.center_px[0] - tw / 2, 2, max(2, w - tw - 2)))
            y = int(np.clip(o.center_px[1] + th / 2, th + 2, h - base - 2))
            cv2.rectangle(out, (x - 3, y - th - 3), (x + tw + 3, y + base + 1), (255, 255, 255), -1)
            cv2.putText(out, text, (x, y), font, font_scale, (20, 20, 20), thick, cv2.LINE_AA)
        return out
    from PIL import Image, ImageDraw

    pil = Image.fromarray(np.ascontiguousarray(out[:, :, ::-1]))
    draw = ImageDraw.Draw(pil)
    pad = max(2, round(diag / 900))
    for o, text in labels:
        bx0, by0, bx1, by1 = draw.textbbox((0, 0), text, font=pil_font)
        bw, bh = bx1 - bx0, by1 - by0
        lx = float(np.clip(o.center_px[0] - bw / 2, 2, max(2, w - bw - 2)))
        ly = float(np.clip(o.center_px[1] - bh / 2, 2, max(2, h - bh - 2)))
        draw.rectangle((lx - pad, ly - pad, lx + bw + pad, ly + bh + pad), fill=(255, 255, 255))
        draw.text((lx - bx0, ly - by0), text, font=pil_font, fill=(20, 20, 20))
    return np.ascontiguousarray(np.asarray(pil)[:, :, ::-1])
