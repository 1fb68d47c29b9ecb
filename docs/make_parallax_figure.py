"""Draw docs/parallax.svg: the parallax model photoruler corrects with --object-height.

    python docs/make_parallax_figure.py

Left, a side view: the camera centre C at height H, an object of height h, and the rays
through its top corners meeting the plane beyond the footprint. Right, the view from above:
the footprint F, the top face as seen on the plane (F magnified by H / (H - h) about the
camera's foot point c), their convex hull (the visible outline), and the footprint
recovered from that outline by photoruler.dimensions.footprint_from_outline.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from photoruler.dimensions import footprint_from_outline
from photoruler.geometry import convex_hull, project_from_height


def _poly(pts: np.ndarray, style: str) -> str:
    d = " ".join(f"{x:.1f},{y:.1f}" for x, y in pts)
    return f'<polygon points="{d}" {style}/>'


def _line(a, b, style: str) -> str:  # type: ignore[no-untyped-def]
    return f'<line x1="{a[0]:.1f}" y1="{a[1]:.1f}" x2="{b[0]:.1f}" y2="{b[1]:.1f}" {style}/>'


def _text(p, s: str, size: int = 13, anchor: str = "start") -> str:  # type: ignore[no-untyped-def]
    return f'<text x="{p[0]:.1f}" y="{p[1]:.1f}" font-size="{size}" font-family="sans-serif" text-anchor="{anchor}">{s}</text>'


def main() -> None:
    """Write the figure."""
    big_h, h = 300.0, 60.0
    cam_x = -120.0
    x0, x1 = 40.0, 140.0  # footprint extent in the side view (mm)
    el: list[str] = []
    # side view: plane at y = 360, 1 mm = 1 px, x offset 200
    ox, oy = 200.0, 360.0

    def sv(x: float, z: float) -> tuple[float, float]:
        return (ox + x, oy - z)

    el.append(_line(sv(-180, 0), sv(240, 0), 'stroke="#444" stroke-width="2"'))
    el.append(_poly(np.array([sv(x0, 0), sv(x1, 0), sv(x1, h), sv(x0, h)]), 'fill="#9ab" stroke="#345"'))
    c = sv(cam_x, big_h)
    el.append(f'<circle cx="{c[0]:.1f}" cy="{c[1]:.1f}" r="5" fill="#c33"/>')
    el.append(_text((c[0] + 8, c[1] - 6), "camera centre C"))
    for x in (x0, x1):
        far = cam_x + (x - cam_x) * big_h / (big_h - h)
        el.append(_line(c, sv(far, 0), 'stroke="#c33" stroke-dasharray="4 3"'))
    far1 = cam_x + (x1 - cam_x) * big_h / (big_h - h)
    el.append(_line(sv(x1, -12), sv(far1, -12), 'stroke="#c33" stroke-width="3"'))
    el.append(_text(sv((x1 + far1) / 2, -26), "top edge seen here", 12, "middle"))
    el.append(_line(sv(cam_x, 0), c, 'stroke="#999" stroke-dasharray="2 3"'))
    el.append(_text(sv(cam_x - 6, big_h / 2), "H", 14, "end"))
    el.append(_text(sv(x1 + 6, h / 2), "h", 14))
    el.append(_text(sv(cam_x, -14), "c", 14, "middle"))
    el.append(_text((30, 24), "side view", 15))
    # top view: footprint, projected top, hull, recovered footprint
    cam3 = np.array([-60.0, -40.0, big_h])
    t = np.linspace(0, 2 * np.pi, 5)[:-1] + 0.3
    foot = np.stack([70 + 50 * np.cos(t), 60 + 32 * np.sin(t)], axis=1)
    top = project_from_height(foot, cam3, h)
    hull = convex_hull(np.vstack([foot, top]))
    rec = footprint_from_outline(hull, cam3, h)
    tx, ty, s = 560.0, 150.0, 1.6

    def tv(p: np.ndarray) -> np.ndarray:
        return np.column_stack([tx + s * p[:, 0], ty + s * p[:, 1]])

    el.append(_poly(tv(hull), 'fill="#eef" stroke="#55a" stroke-width="2"'))
    el.append(_poly(tv(top), 'fill="none" stroke="#c33" stroke-dasharray="5 3"'))
    el.append(_poly(tv(foot), 'fill="#9ab" stroke="#345" stroke-width="2"'))
    el.append(_poly(tv(rec), 'fill="none" stroke="#2a2" stroke-width="2" stroke-dasharray="2 2"'))
    cp = tv(cam3[None, :2])[0]
    el.append(f'<circle cx="{cp[0]:.1f}" cy="{cp[1]:.1f}" r="5" fill="#c33"/>')
    el.append(_text((cp[0] + 8, cp[1] - 4), "c (below the camera)"))
    el.append(_text((520, 24), "view from above (the plane)", 15))
    legend = [
        ("#345", "footprint F (what you want)"),
        ("#c33", "top face as seen on the plane: c + k (F - c), k = H / (H - h)"),
        ("#55a", "visible outline: hull of both (what the photo shows)"),
        ("#2a2", "footprint recovered from the outline and h"),
    ]
    for i, (col, txt) in enumerate(legend):
        y = 395 + 18 * i
        el.append(f'<rect x="520" y="{y - 10}" width="14" height="10" fill="{col}"/>')
        el.append(_text((540, y), txt, 12))
    svg = (
        '<svg xmlns="http://www.w3.org/2000/svg" width="980" height="480" viewBox="0 0 980 480">'
        '<rect width="100%" height="100%" fill="white"/>' + "".join(el) + "</svg>\n"
    )
    out = Path(__file__).resolve().parent / "parallax.svg"
    out.write_text(svg)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
