"""Turn a ``Page`` into PDF (fpdf2, vector), SVG (vector, mm units) or PNG (raster at a dpi).

Convention:
    * page coordinates are mm from the sheet's top-left corner, x right, y down; fpdf2 (unit
      "mm"), SVG (viewBox in mm) and the raster all use this orientation;
    * in the raster, pixel ``i`` covers ``[i, i + 1)`` px, i.e. page x in
      ``[i, i + 1) * 25.4 / dpi`` mm; rectangle edges are rounded to the nearest pixel edge.
"""

from __future__ import annotations

import io
from xml.sax.saxutils import escape, quoteattr

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from .page import PT_MM, Fill, Page, Text

__all__ = ["MAX_PNG_PIXELS", "page_to_pdf", "page_to_png", "page_to_svg"]

MAX_PNG_PIXELS = 400_000_000
_CREATOR = "photoruler"
_LATIN1_FALLBACK = {"—": "-", "–": "-", "×": "x", "≥": ">=", "≤": "<="}


def _latin1(text: str) -> str:
    """The PDF core font and Pillow's default font cover Latin-1: swap the few others."""
    for char, repl in _LATIN1_FALLBACK.items():
        text = text.replace(char, repl)
    return text.encode("latin-1", "replace").decode("latin-1")


def page_to_pdf(page: Page) -> bytes:
    """The page as a one-page PDF: each ``Fill`` one vector path, text in Helvetica."""
    # fpdf2 (with fontTools) takes ~0.2 s to import: only when a PDF is written, not on
    # every start of the command line
    from fpdf import FPDF
    from fpdf.drawing import DeviceGray, PaintedPath
    from fpdf.enums import PathPaintRule

    width, height = page.size_mm
    pdf = FPDF(unit="mm", format=(width, height))
    pdf.set_auto_page_break(False)
    pdf.set_margins(0, 0, 0)
    pdf.set_title(page.title)
    pdf.set_creator(_CREATOR)
    pdf.set_producer(_CREATOR)
    pdf.add_page()
    fills = [item for item in page.items if isinstance(item, Fill)]
    with pdf.drawing_context() as ctx:
        for fill in fills:
            path = PaintedPath()
            path.style.fill_color = DeviceGray(fill.gray)
            path.style.stroke_color = None
            path.style.paint_rule = PathPaintRule.FILL_NONZERO
            for x, y, w, h in fill.rects:
                path.rectangle(x, y, w, h)
            ctx.add_item(path)
    for item in page.items:
        if isinstance(item, Text):
            pdf.set_font("helvetica", size=item.size_pt)
            grey = round(255 * item.gray)
            pdf.set_text_color(grey, grey, grey)
            text = _latin1(item.text)
            w = pdf.get_string_width(text)
            x = item.x_mm - {"left": 0.0, "center": w / 2, "right": w}[item.align]
            pdf.text(x, item.y_mm, text)
    return bytes(pdf.output())


def _num(value: float) -> str:
    text = f"{value:.4f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def page_to_svg(page: Page) -> str:
    """The page as SVG: ``width``/``height`` in mm and a viewBox in mm, so 1 unit = 1 mm.

    Each ``Fill`` is one ``<path>`` of absolute ``M x y H x V y H x Z`` rectangles; markers
    carry ``id="marker-<id>"``.
    """
    width, height = page.size_mm
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" width="{_num(width)}mm" '
        f'height="{_num(height)}mm" viewBox="0 0 {_num(width)} {_num(height)}">',
        f"<title>{escape(page.title)}</title>",
        f'<rect x="0" y="0" width="{_num(width)}" height="{_num(height)}" fill="#ffffff"/>',
    ]
    for item in page.items:
        if isinstance(item, Fill):
            d = " ".join(
                f"M{_num(x)} {_num(y)}H{_num(x + w)}V{_num(y + h)}H{_num(x)}Z"
                for x, y, w, h in item.rects
            )
            grey = round(255 * item.gray)
            tag = f" id={quoteattr(item.tag)}" if item.tag.startswith("marker-") else ""
            cls = f" class={quoteattr(item.tag)}" if item.tag and not tag else ""
            out.append(
                f'<path{tag}{cls} fill="#{grey:02x}{grey:02x}{grey:02x}" '
                f'shape-rendering="crispEdges" d="{d}"/>'
            )
        else:
            anchor = {"left": "start", "center": "middle", "right": "end"}[item.align]
            grey = round(255 * item.gray)
            out.append(
                f'<text x="{_num(item.x_mm)}" y="{_num(item.y_mm)}" '
                'font-family="Helvetica, Arial, sans-serif" '
                f'font-size="{_num(item.size_pt * PT_MM)}" text-anchor="{anchor}" '
                f'fill="#{grey:02x}{grey:02x}{grey:02x}">{escape(item.text)}</text>'
            )
    out.append("</svg>")
    return "\n".join(out) + "\n"


def png_size_px(page: Page, dpi: int) -> tuple[int, int]:
    """(width, height) in pixels of the page rendered at ``dpi``."""
    width, height = page.size_mm
    return (round(width * dpi / 25.4), round(height * dpi / 25.4))


def page_to_png(page: Page, dpi: int) -> bytes:
    """The page as an 8-bit greyscale PNG at ``dpi``, with that dpi in its metadata."""
    w_px, h_px = png_size_px(page, dpi)
    scale = dpi / 25.4
    canvas = np.full((h_px, w_px), 255, dtype=np.uint8)
    for item in page.items:
        if not isinstance(item, Fill):
            continue
        value = round(255 * item.gray)
        for x, y, w, h in item.rects:
            c0, c1 = round(x * scale), round((x + w) * scale)
            r0, r1 = round(y * scale), round((y + h) * scale)
            if c1 == c0:  # keep hairlines visible at low dpi
                c1 = c0 + 1
            if r1 == r0:
                r1 = r0 + 1
            canvas[max(r0, 0) : max(r1, 0), max(c0, 0) : max(c1, 0)] = value
    image = Image.fromarray(canvas)
    draw = ImageDraw.Draw(image)
    for item in page.items:
        if isinstance(item, Text):
            size_px = max(1.0, item.size_pt * PT_MM * scale)
            font = ImageFont.load_default(size=size_px)
            text = _latin1(item.text)
            xy = (item.x_mm * scale, item.y_mm * scale)
            if isinstance(font, ImageFont.FreeTypeFont):
                anchor = {"left": "ls", "center": "ms", "right": "rs"}[item.align]
                draw.text(xy, text, fill=round(255 * item.gray), font=font, anchor=anchor)
            else:  # Pillow without FreeType: a small bitmap font, placed by its box
                w = draw.textlength(text, font=font)
                x = xy[0] - {"left": 0.0, "center": w / 2, "right": w}[item.align]
                draw.text((x, xy[1] - size_px), text, fill=round(255 * item.gray), font=font)
    buffer = io.BytesIO()
    image.save(buffer, format="PNG", dpi=(dpi, dpi), optimize=False)
    return buffer.getvalue()
