"""Object outlines at true scale: SVG and DXF files in millimetres (1 unit = 1 mm).

Convention:
    * input outlines are ``ObjectMeasurement.contour_mm``: ``(N, 2)`` points ``(x, y)`` in mm on
      the marker plane, origin at the reference marker's top-left corner, y pointing DOWN;
    * SVG keeps that frame (y down is SVG's own convention), so mm coordinates are written as
      they are and ``width``/``height`` in ``mm`` plus a matching ``viewBox`` make 1 unit = 1 mm;
    * DXF flips y (``y_dxf = -y_mm``) so the drawing is upright as CAD expects, with
      ``$INSUNITS = 4`` (mm).

``ezdxf`` and ``shapely`` are imported only when a function needs them, so importing
``photoruler`` stays light.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ConfigError
from ..files import check_writable, write_atomic
from ..types import FloatArray

if TYPE_CHECKING:  # pragma: no cover
    from ..types import Measurement

DEFAULT_SMOOTH_RADIUS_MM = 0.5
SVG_NS = "http://www.w3.org/2000/svg"
INKSCAPE_NS = "http://www.inkscape.org/namespaces/inkscape"
SODIPODI_NS = "http://sodipodi.sourceforge.net/DTD/sodipodi-0.dtd"
SVG_STROKE_MM = 0.2
ROUND_SEGMENTS_PER_QUARTER = 16  # vertices per quarter circle on offset corners


@dataclass(frozen=True, slots=True, eq=False)
class Outline:
    """One object's closed outline on the plane, in mm (y down), without a repeated end point."""

    id: int
    points_mm: FloatArray  # (N, 2)

    @property
    def area_mm2(self) -> float:
        """Enclosed area (shoelace formula), in mm²."""
        return polygon_area(self.points_mm)


def polygon_area(points: FloatArray) -> float:
    """Unsigned area of a closed polygon given as ``(N, 2)`` points.

    Examples:
        >>> polygon_area(np.array([[0, 0], [2, 0], [2, 3], [0, 3]], dtype=float))
        6.0
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if p.shape[0] < 3:
        return 0.0
    x, y = p[:, 0], p[:, 1]
    return float(abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2.0)


def _open_ring(points: FloatArray) -> FloatArray:
    """Drop a repeated closing point, if any."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if p.shape[0] > 1 and np.allclose(p[0], p[-1]):
        p = p[:-1]
    return p


def _largest_polygon(geom: Any) -> Any:
    """The largest Polygon of a (Multi)Polygon/GeometryCollection, or None when empty."""
    if geom.is_empty:
        return None
    if geom.geom_type == "Polygon":
        return geom
    parts = [g for g in getattr(geom, "geoms", []) if g.geom_type == "Polygon" and not g.is_empty]
    parts += [
        p for g in getattr(geom, "geoms", []) if g.geom_type == "MultiPolygon" for p in g.geoms
    ]
    return max(parts, key=lambda g: g.area) if parts else None


def validate_outline_options(
    *, simplify_mm: float | None = None, offset_mm: float = 0.0, smooth: bool | float = False
) -> float:
    """Check the outline options (raise ConfigError); return the smoothing radius in mm."""
    if simplify_mm is not None and not (np.isfinite(simplify_mm) and simplify_mm >= 0):
        raise ConfigError(
            f"simplify tolerance must be a non-negative number of mm, got {simplify_mm}"
        )
    if not np.isfinite(offset_mm):
        raise ConfigError(f"offset must be a number of mm, got {offset_mm}")
    radius = DEFAULT_SMOOTH_RADIUS_MM if smooth is True else float(smooth or 0.0)
    if not (np.isfinite(radius) and radius >= 0):
        raise ConfigError(f"smoothing radius must be a non-negative number of mm, got {smooth}")
    return radius


def outline_polygons(
    m: Measurement,
    *,
    simplify_mm: float | None = None,
    offset_mm: float = 0.0,
    smooth: bool | float = False,
) -> list[Outline]:
    """Each object's outline on the plane in mm, optionally smoothed, simplified and offset.

    Args:
        m: the measurement; its objects' ``contour_mm`` are used (y down, mm).
        simplify_mm: Douglas-Peucker tolerance in mm (topology preserved); None or 0 keeps
            every vertex.
        offset_mm: grow each outline outward by this clearance (round joins), in mm; negative
            values shrink it. 0 keeps it.
        smooth: round off pixel noise with a morphological opening then closing of this
            radius in mm (``True``: 0.5 mm). Straight edges and the overall size are kept.

    Returns:
        One :class:`Outline` per object, in the measurement's order. With no option set the
        points are the measured ``contour_mm`` unchanged. The steps run in the order smooth,
        simplify, offset, so an offset is exact whatever the simplification.
    """
    radius = validate_outline_options(simplify_mm=simplify_mm, offset_mm=offset_mm, smooth=smooth)
    need_shapely = bool(simplify_mm) or offset_mm != 0.0 or radius > 0
    out: list[Outline] = []
    for obj in m.objects:
        pts = _open_ring(obj.contour_mm)
        if need_shapely and pts.shape[0] >= 3:
            pts = _process(pts, simplify_mm or 0.0, float(offset_mm), radius)
        out.append(Outline(id=int(obj.id), points_mm=pts))
    return out


def _process(pts: FloatArray, simplify_mm: float, offset_mm: float, radius: float) -> FloatArray:
    try:
        import shapely
        from shapely.geometry import Polygon
    except ImportError:  # pragma: no cover - shapely is a core dependency
        raise ConfigError(
            'simplifying or offsetting outlines needs shapely: pip install "shapely>=2"'
        ) from None
    q = ROUND_SEGMENTS_PER_QUARTER
    geom: Any = Polygon(pts)
    if not geom.is_valid:
        geom = shapely.make_valid(geom)
    geom = _largest_polygon(geom)
    if geom is None:
        return pts
    if radius > 0:
        opened = geom.buffer(-radius, quad_segs=q).buffer(radius, quad_segs=q)
        closed = opened.buffer(radius, quad_segs=q).buffer(-radius, quad_segs=q)
        geom = _largest_polygon(closed) or geom
    if simplify_mm > 0:
        geom = _largest_polygon(geom.simplify(simplify_mm, preserve_topology=True)) or geom
    if offset_mm != 0.0:
        grown = geom.buffer(offset_mm, quad_segs=ROUND_SEGMENTS_PER_QUARTER, join_style="round")
        geom = _largest_polygon(grown)
        if geom is None:
            raise ConfigError(f"an offset of {offset_mm} mm leaves nothing of an outline")
    ring = np.asarray(geom.exterior.coords, dtype=np.float64)
    return _open_ring(ring)


def bounds_mm(outlines: Sequence[Outline]) -> tuple[float, float, float, float]:
    """``(min_x, min_y, max_x, max_y)`` of all outlines, in mm (y down)."""
    pts = [o.points_mm for o in outlines if o.points_mm.shape[0]]
    if not pts:
        return (0.0, 0.0, 0.0, 0.0)
    allp = np.vstack(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))


# --------------------------------------------------------------------------------------- files


def _fmt(v: float) -> str:
    """A coordinate in mm with 4 decimals (0.1 µm) and no trailing zeros."""
    s = f"{v:.4f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def svg_bytes(
    m: Measurement,
    *,
    simplify_mm: float | None = None,
    offset_mm: float = 0.0,
    smooth: bool | float = False,
    margin_mm: float = 5.0,
) -> bytes:
    """The SVG document of :func:`write_svg`, as UTF-8 bytes."""
    from xml.sax.saxutils import escape, quoteattr

    outlines = outline_polygons(m, simplify_mm=simplify_mm, offset_mm=offset_mm, smooth=smooth)
    x0, y0, x1, y1 = bounds_mm(outlines)
    x0, y0 = x0 - margin_mm, y0 - margin_mm
    w, h = max(x1 - x0 + margin_mm, 1.0), max(y1 - y0 + margin_mm, 1.0)
    lines = [
        '<?xml version="1.0" encoding="UTF-8" standalone="no"?>',
        f'<svg xmlns="{SVG_NS}" xmlns:inkscape="{INKSCAPE_NS}" xmlns:sodipodi="{SODIPODI_NS}"'
        f' version="1.1" width="{_fmt(w)}mm" height="{_fmt(h)}mm"'
        f' viewBox="{_fmt(x0)} {_fmt(y0)} {_fmt(w)} {_fmt(h)}">',
        f"  <title>{escape(f'photoruler outlines of {m.image} (1 unit = 1 mm)')}</title>",
        '  <sodipodi:namedview inkscape:document-units="mm"/>',
    ]
    for o in outlines:
        if o.points_mm.shape[0] < 2:
            continue
        d = "M " + " L ".join(f"{_fmt(x)} {_fmt(y)}" for x, y in o.points_mm) + " Z"
        lines += [
            f'  <g id="object-{o.id}" inkscape:groupmode="layer"'
            f" inkscape:label={quoteattr(f'object {o.id}')}>",
            f'    <path id="outline-{o.id}" d="{d}" fill="none" stroke="#000000"'
            f' stroke-width="{_fmt(SVG_STROKE_MM)}"/>',
            "  </g>",
        ]
    lines.append("</svg>")
    return ("\n".join(lines) + "\n").encode("utf-8")


def write_svg(
    m: Measurement,
    path: str | os.PathLike[str],
    *,
    force: bool = False,
    simplify_mm: float | None = None,
    offset_mm: float = 0.0,
    smooth: bool | float = False,
    margin_mm: float = 5.0,
) -> Path:
    """Write the objects' outlines as an SVG at true size (``width``/``height`` in mm).

    One Inkscape layer ``<g id="object-N" inkscape:label="object N">`` per object, holding a
    closed ``<path>`` in mm (1 user unit = 1 mm, y down as measured). The page is the
    outlines' bounding box plus ``margin_mm``. Raises OutputExistsError when ``path`` exists
    and ``force`` is false.
    """
    check_writable(path, force=force)
    data = svg_bytes(
        m, simplify_mm=simplify_mm, offset_mm=offset_mm, smooth=smooth, margin_mm=margin_mm
    )
    return write_atomic(path, data, force=force)


def dxf_layer_name(object_id: int) -> str:
    """The DXF layer of one object: ``OBJECT_<id>``."""
    return f"OBJECT_{object_id}"


def dxf_bytes(
    m: Measurement,
    *,
    simplify_mm: float | None = None,
    offset_mm: float = 0.0,
    smooth: bool | float = False,
) -> bytes:
    """The DXF document of :func:`write_dxf`, as bytes (ASCII DXF R2010)."""
    import io

    doc = _dxf_doc(m, simplify_mm=simplify_mm, offset_mm=offset_mm, smooth=smooth)
    stream = io.StringIO()
    doc.write(stream)
    return stream.getvalue().encode(doc.output_encoding)


def _dxf_doc(
    m: Measurement, *, simplify_mm: float | None, offset_mm: float, smooth: bool | float
) -> Any:
    try:
        import ezdxf
        from ezdxf import units
    except ImportError:  # pragma: no cover - ezdxf is a core dependency
        raise ConfigError('the DXF writer needs ezdxf: pip install "ezdxf>=1.1"') from None
    outlines = outline_polygons(m, simplify_mm=simplify_mm, offset_mm=offset_mm, smooth=smooth)
    doc = ezdxf.new("R2010", setup=False)
    doc.units = units.MM  # $INSUNITS = 4
    doc.header["$MEASUREMENT"] = 1  # metric
    doc.header["$LUNITS"] = 2  # decimal
    msp = doc.modelspace()
    for i, o in enumerate(outlines):
        if o.points_mm.shape[0] < 2:
            continue
        layer = dxf_layer_name(o.id)
        if layer not in doc.layers:
            doc.layers.add(layer, color=(i % 6) + 1)
        pts = [(float(x), -float(y)) for x, y in o.points_mm]
        msp.add_lwpolyline(pts, format="xy", close=True, dxfattribs={"layer": layer})
    x0, y0, x1, y1 = bounds_mm(outlines)
    doc.header["$EXTMIN"] = (x0, -y1, 0.0)
    doc.header["$EXTMAX"] = (x1, -y0, 0.0)
    auditor = doc.audit()
    if auditor.has_errors:  # pragma: no cover - would be a bug in this writer
        raise ConfigError(f"the DXF for {m.image!r} fails ezdxf's audit: {auditor.errors}")
    return doc


def write_dxf(
    m: Measurement,
    path: str | os.PathLike[str],
    *,
    force: bool = False,
    simplify_mm: float | None = None,
    offset_mm: float = 0.0,
    smooth: bool | float = False,
) -> Path:
    """Write the objects' outlines as a DXF in mm, y up, one layer ``OBJECT_<id>`` per object.

    Each object is a closed LWPOLYLINE; the header has ``$INSUNITS = 4`` (mm) and the file
    passes ``ezdxf``'s audit. Raises OutputExistsError when ``path`` exists and ``force`` is
    false.
    """
    check_writable(path, force=force)
    data = dxf_bytes(m, simplify_mm=simplify_mm, offset_mm=offset_mm, smooth=smooth)
    return write_atomic(path, data, force=force)
