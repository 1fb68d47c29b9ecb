"""The one place that chains the stages: load -> markers -> plane -> segment -> measure.

Every face (CLI, batch, Python API) calls :func:`measure_image` or :func:`measure_path`.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping
from dataclasses import fields, replace
from functools import partial
from typing import Any

import numpy as np

from . import io as image_io
from .config import (
    LENS_K1_SIGMA_FRACTION,
    OUTLINE_GAPS_MAX_FOUND,
    PARALLAX_REFERENCE_HEIGHT_MM,
    PARALLAX_WARN_FRACTION,
    SMALL_MARKER_PX,
    SOFT_OUTLINE_RATIO,
    SOFT_STRETCH_RATIO,
    MeasureOptions,
    parse_length_mm,
)
from .dimensions import measure_objects, with_uncertainty
from .errors import NO_OBJECT_WARNING, MarkerNotFoundError, PhotorulerError
from .geometry import parallax_excess, parallax_growth
from .imaging import Pyramid
from .layouts import MAT_FREE_AREA_MM, find_layout, get_layout
from .lens import fit_lens, unapplied_barrel_k1
from .markers import detect_markers, display_name, edge_residual_px, survey, undo_edge_shrink
from .plane import fit_plane, prior_camera
from .profiles import fit_to_image, other_camera_warning
from .segment import marker_edge_response, segment_objects
from .thickness import estimate_thickness
from .types import (
    CameraModel,
    LensEstimate,
    LoadedImage,
    Measurement,
    ObjectMeasurement,
    Plane,
)
from .uncertainty import object_uncertainty


def _no_marker_message(image: LoadedImage, options: MeasureOptions) -> str:
    rep = survey(image.pixels, dictionary=options.dictionary, inverted=options.inverted)
    name = os.path.basename(image.source) if image.source != "<array>" else "the image"
    want = display_name(options.dictionary)
    if rep.mirrored:
        turned = image.exif.orientation
        shown = f", as its EXIF orientation ({turned}) shows it," if turned != 1 else ""
        return (
            f"no {want} marker in {name} — {rep.mirrored} reads mirrored: the photo{shown} "
            "is a mirror image, as a front camera's can be; flip it left to right and "
            "measure that"
        )
    if rep.others:
        other, n = rep.others[0]
        return f"no {want} marker in {name} — found {n} {other}; try --dict {other}"
    hint = (
        f"{rep.candidates} square(s) seen that did not decode: wrong dictionary, blurred, "
        "or printed inverted (try --inverted)"
        if rep.candidates
        else "none seen: photograph the marker larger (at least ~40 px wide), sharper and fully in view"
    )
    return f"no {want} marker in {name} — {hint}"


def measure_image(
    image: LoadedImage | np.ndarray,
    options: MeasureOptions | None = None,
    *,
    source: str | None = None,
) -> Measurement:
    """Measure every object in one decoded photo.

    Raises:
        MarkerNotFoundError: no marker of the requested dictionary (exit code 3).
        CalibrationError: markers found but no usable plane.
    """
    t0 = time.perf_counter()
    opts = options or MeasureOptions()
    if not isinstance(image, LoadedImage):
        image = image_io.from_array(image, source=source or "<array>")
    elif source is not None:
        image = LoadedImage(pixels=image.pixels, source=source, exif=image.exif)
    pixels = image.pixels
    clock = _StageClock()
    pyramid = Pyramid(pixels)  # the marker search and the segmentation share its halvings
    ids = [opts.marker_id] if opts.marker_id is not None and opts.board is None else None
    detections = detect_markers(
        pyramid,
        dictionary=opts.dictionary,
        inverted=opts.inverted,
        refinement=opts.corner_refinement,
        require_ids=ids,
    )
    if ids is not None and detections and not any(d.id in ids for d in detections):
        found = ", ".join(str(d.id) for d in detections)
        raise MarkerNotFoundError(
            f"no marker with id {opts.marker_id} in {image.source} (found id {found}); "
            "check --marker-id"
        )
    if not detections:
        raise MarkerNotFoundError(_no_marker_message(image, opts))
    clock.lap("markers")
    camera = opts.camera if isinstance(opts.camera, CameraModel) else None
    other_camera = None
    if camera is not None:  # scaled to a resized photo, turned to one held otherwise
        camera = fit_to_image(camera, image.size_px, orientation=image.exif.orientation)
        other_camera = other_camera_warning(camera, image.exif)
    lens, prior = None, None
    if camera is None and opts.fit_lens:
        prior = prior_camera(image.size_px, image.exif)
        lens = fit_lens(
            pyramid, detections, focal_px=prior.focal_px, principal_px=prior.principal_px
        )
        if lens is not None and lens.significant:
            camera = replace(
                prior, distortion=(lens.k1, 0.0, 0.0, 0.0, 0.0), distortion_source=lens.source
            )
    clock.lap("lens")
    shrink = None  # measured on the markers through the lens, where it distorts
    if opts.tone_correction:
        detections, shrink = undo_edge_shrink(
            pyramid, detections, dictionary=opts.dictionary, camera=camera
        )
    layout = None
    if opts.board is not None:
        layout = get_layout(opts.board, opts.dictionary)
    elif opts.marker_id is None:
        layout = find_layout([d.id for d in detections], opts.dictionary, strict=False)
    ref = max(detections, key=lambda d: d.side_px)
    # the corner noise: the reference's side fit residual from detection, else resampled;
    # at least the pixel locking left in its corners (a third of the residual is the usual
    # noise, but a side crossing few pixel rows keeps the locking's shift and tilt, which
    # the residual cannot show)
    sigma_px = (
        ref.edge_residual_px
        if ref.edge_residual_px is not None
        else edge_residual_px(pixels, ref.corners_px)[0]
    ) / 3.0
    if ref.locking_px is not None:
        sigma_px = max(sigma_px, ref.locking_px)
    if shrink is not None and shrink.applied:  # the correction's own error moves every side
        sigma_px = float(np.hypot(sigma_px, shrink.sigma_px))
    fit = partial(
        fit_plane,
        detections,
        marker_size_mm=opts.marker_size_mm,
        image_size_px=image.size_px,
        reference_id=opts.marker_id,
        layout=layout,
        exif=image.exif,
        corner_sigma_px=float(np.clip(sigma_px, 0.02, 2.0)),
    )
    plane = replace(fit(camera=camera), edge_shrink=shrink)
    # the lens fit's own error: the plane again with k1 one (relative) sigma smaller (or
    # larger, should that plane be refused)
    lens_plane, rel = None, 0.0
    if lens is not None and lens.significant and camera is not None:
        rel = max(LENS_K1_SIGMA_FRACTION[lens.source], lens.k1_sigma / max(abs(lens.k1), 1e-12))
        for k1 in (lens.k1 * (1.0 - rel), lens.k1 * (1.0 + rel)):
            try:
                lens_plane = fit(camera=replace(camera, distortion=(k1, *camera.distortion[1:])))
                break
            except PhotorulerError:
                continue
    # a barrel lens the photo shows too weakly to correct: the error bars reach the sizes
    # measured with the strongest k1 it leaves possible (see lens.unapplied_barrel_k1)
    bound_plane = None
    k1_bound = unapplied_barrel_k1(lens, pixels.shape) if camera is None else None
    if k1_bound is not None and prior is not None and lens is not None:
        try:
            bound_plane = fit(
                camera=replace(
                    prior, distortion=(k1_bound, 0.0, 0.0, 0.0, 0.0), distortion_source=lens.source
                )
            )
        except PhotorulerError:
            bound_plane = None
    clock.lap("plane")
    search = None
    if plane.method == "board" and plane.board in MAT_FREE_AREA_MM:
        x0, y0, x1, y1 = MAT_FREE_AREA_MM[plane.board]
        search = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)
    # the markers' edges as an outline's are measured: their width judges the outlines'
    # softness, and where the photo's edges shrink, their shift corrects the outlines
    edge_response = marker_edge_response(pyramid, plane, working_size_px=opts.working_size_px)
    regions, _ = segment_objects(
        pyramid,
        plane,
        working_size_px=opts.working_size_px,
        min_area_mm2=opts.min_object_area_mm2,
        search_polygon_mm=search,
        edge_response=edge_response if edge_response and edge_response.shift_px else None,
    )
    clock.lap("segment")
    heights = opts.object_height_mm
    objects = measure_objects(regions, plane, heights_mm=heights)
    lens_mm = None
    if lens_plane is not None:  # each object's length and width moved by that k1 change
        moved = _moved_by(objects, measure_objects(regions, lens_plane, heights_mm=heights))
        lens_mm = {i: (abs(dl), abs(dw)) for i, (dl, dw, _) in moved.items()}
    lens_bias_mm = None
    if bound_plane is not None:  # signed: what the strongest possible k1 would change
        lens_bias_mm = _moved_by(objects, measure_objects(regions, bound_plane, heights_mm=heights))
    clock.lap("measure")
    marker_edge_px = edge_response.width_px if objects and edge_response else None
    objects, warnings = _judge(
        objects,
        plane,
        opts=opts,
        pixels=pixels,
        marker_edge_px=marker_edge_px,
        lens_mm=lens_mm,
        lens_bias_mm=lens_bias_mm,
    )
    clock.lap("judge")
    if other_camera is not None:
        warnings.insert(0, other_camera)
    if lens is not None and lens.significant:
        warnings.insert(0, _lens_warning(lens, rel))
    elif lens is not None and lens_bias_mm is not None:
        hint = _unapplied_lens_warning(lens, objects, lens_bias_mm)
        if hint:
            warnings.insert(0, hint)
    return Measurement(
        image=image.source,
        image_size_px=image.size_px,
        plane=plane,
        objects=tuple(objects),
        warnings=tuple(warnings),
        seconds=time.perf_counter() - t0,
        stage_seconds=tuple(clock.laps),
        lens=lens,
    )


def _moved_by(
    objects: list[ObjectMeasurement], moved: list[ObjectMeasurement]
) -> dict[int, tuple[float, float, float]]:
    """Per object id, the signed change in (length, width, area) from ``objects`` to the same
    regions measured on another plane (``moved``)."""
    return {
        o.id: (b.length_mm - o.length_mm, b.width_mm - o.width_mm, b.area_mm2 - o.area_mm2)
        for o, b in zip(objects, moved, strict=True)
    }


def _lens_warning(lens: LensEstimate, k1_rel_sigma: float) -> str:
    what = (
        f"the sheet's edges bow up to {lens.bow_px:.0f} px from straight"
        if lens.source == "sheet_edges"
        else f"the marker's sides bow up to {lens.bow_px:.2f} px from straight (no edge of "
        "the sheet shows)"
    )
    return (
        f"the lens distorts: {what}; corrected from them (k1 = {lens.k1:+.3f}, one radial "
        f"term, taken as good to {100 * k1_rel_sigma:.0f} % in the error bars); a "
        "calibration does better: photoruler calibrate, then --camera"
    )


def _unapplied_lens_warning(
    lens: LensEstimate,
    objects: list[ObjectMeasurement],
    bias_mm: Mapping[int, tuple[float, float, float]],
) -> str | None:
    """The warning for a barrel lens shown too weakly to correct, naming the object it may
    move most; None where it moves none beyond its error bars (none flagged)."""
    worst, worst_id = 0.0, -1
    for o in objects:
        if "lens_uncorrected" not in o.flags:
            continue
        dl, dw, _ = bias_mm[o.id]
        for d, size in ((dl, o.length_mm), (dw, o.width_mm)):
            # relative to the size the bound gives: "reads 37 % small" (positive: small)
            if size + d > 0 and abs(d) / (size + d) > abs(worst):
                worst, worst_id = d / (size + d), o.id
    if worst_id < 0:
        return None
    what = "the marker's sides bow" if lens.source == "marker_edges" else "the sheet's edge bows"
    return (
        f"the lens may distort: {what} as a barrel lens would (k1 = {lens.k1:+.3f} ± "
        f"{lens.k1_sigma:.3f}), too little to correct from; far from the marker objects may "
        f"read up to {100 * abs(worst):.0f} % too {'small' if worst > 0 else 'large'} (object "
        f"{worst_id}), and their error bars take it in (flag lens_uncorrected); let the sheet's "
        "edges show, or calibrate: photoruler calibrate, then --camera"
    )


class _StageClock:
    """Wall seconds between successive laps, named by the stage that just ended."""

    def __init__(self) -> None:
        self.laps: list[tuple[str, float]] = []
        self._t = time.perf_counter()

    def lap(self, stage: str) -> None:
        now = time.perf_counter()
        self.laps.append((stage, now - self._t))
        self._t = now


def _judge(
    objects: list[ObjectMeasurement],
    plane: Plane,
    *,
    opts: MeasureOptions,
    pixels: np.ndarray | None = None,
    marker_edge_px: float | None = None,
    lens_mm: Mapping[int, tuple[float, float]] | None = None,
    lens_bias_mm: Mapping[int, tuple[float, float, float]] | None = None,
) -> tuple[list[ObjectMeasurement], list[str]]:
    """Attach uncertainties and flags, and collect the photo's warnings.

    ``marker_edge_px``: the markers' edge width (see ``segment.marker_edge_width_px``), the
    yardstick of a soft outline; None: none is flagged. ``lens_mm``: per object id, the
    1-sigma (length, width) of a lens distortion fitted to the photo itself;
    ``lens_bias_mm``: per object id, the signed change in (length, width, area) the strongest barrel
    distortion the photo leaves possible would make, where none was corrected.
    """
    warnings = list(plane.warnings)
    gray = pixels if plane.pose is not None else None  # thickness samples it, BGR or gray
    ref_sides = [
        float(np.mean(np.linalg.norm(np.roll(m.corners_px, -1, 0) - m.corners_px, axis=1)))
        for m in plane.markers
        if m.reference
    ]
    if ref_sides and max(ref_sides) < SMALL_MARKER_PX:
        warnings.append(
            f"the marker is only {max(ref_sides):.0f} px wide (under {SMALL_MARKER_PX:.0f} px): "
            "expect larger errors; photograph it closer or print it larger"
        )
    cov = plane.coverage_mm
    centre = cov.mean(axis=0)
    radius = float(np.max(np.linalg.norm(cov - centre, axis=1))) if len(cov) else 1.0
    out: list[ObjectMeasurement] = []
    worst_parallax, worst_mm, worst_id = 0.0, 0.0, -1
    heights = opts.object_height_mm
    for o in objects:
        flags: list[str] = []
        if o.touches_border:
            warnings.append(f"object {o.id} touches the image border: its size is cut off")
        if o.rival_rect_mm is not None:
            warnings.append(
                f"object {o.id} fits two rectangles of nearly the same area, "
                f"{o.length_mm:.1f} x {o.width_mm:.1f} mm (reported) and "
                f"{o.rival_rect_mm[0]:.1f} x {o.rival_rect_mm[1]:.1f} mm: its length and width "
                "may be either, or between them (its area and Feret diameters are not ambiguous)"
            )
        softness = o.edge_sharpness_px / marker_edge_px if marker_edge_px else 0.0
        soft = softness > SOFT_OUTLINE_RATIO
        # or only a stretch of it: a light object's side against its own shadow
        stretch = o.softest_edge_px / marker_edge_px if marker_edge_px else 0.0
        part = not soft and stretch > SOFT_STRETCH_RATIO
        # no edge found along part of it (one at the sheet's edge meets the table there,
        # and is judged as such)
        gaps = o.edge_found_fraction < OUTLINE_GAPS_MAX_FOUND and "sheet_edge" not in o.flags
        sigma = object_uncertainty(
            o,
            plane,
            soft_outline=soft or part,
            soft_edge_px=o.softest_edge_px if part else None,
            gaps=gaps,
            lens_mm=lens_mm.get(o.id) if lens_mm else None,
            lens_bias_mm=lens_bias_mm.get(o.id) if lens_bias_mm else None,
        )
        if "sheet_edge" in o.flags:
            # its interval reaches part of the way across its part over the table (see
            # config.SHEET_EDGE_BEYOND_FRACTION)
            reach = (
                f" (its size here ±{1.96 * max(sigma.length_mm, sigma.width_mm):.1f} mm at 95 %)"
                if o.beyond_sheet_mm is not None
                else ""
            )
            warnings.append(
                f"object {o.id} reaches the sheet's edge: where it lies across it onto the "
                f"table, its part there may be lost or cut short{reach}; lay it wholly on the "
                "sheet",
            )
        if lens_bias_mm and o.id in lens_bias_mm:
            # flagged where the lens could move it beyond the rest of its 95 % interval
            bl, bw = abs(lens_bias_mm[o.id][0]), abs(lens_bias_mm[o.id][1])
            if bl > 1.96 * sigma.length_mm - bl or bw > 1.96 * sigma.width_mm - bw:
                flags.append("lens_uncorrected")
        if soft or part:
            flags.append("soft_outline")
            what = (
                f"outline is soft (its edge {o.edge_sharpness_px:.1f} px wide, "
                f"{softness:.0f}x the marker's)"
                if soft
                else f"outline is soft along an eighth of it (its edge {o.softest_edge_px:.1f} "
                f"px wide there, {stretch:.0f}x the marker's)"
            )
            warnings.append(
                f"object {o.id}'s {what}: it may follow a shadow's rim or a faint edge "
                "rather than the object; its size is less certain "
                f"(±{1.96 * max(sigma.length_mm, sigma.width_mm):.1f} mm at 95 %)"
            )
        if gaps:
            flags.append("outline_gaps")
            warnings.append(
                f"object {o.id}'s outline shows no edge along "
                f"{100.0 * (1.0 - o.edge_found_fraction):.0f} % of it (an object of about the "
                "paper's shade there, or its texture as light as the paper at its rim): it is "
                "filled in from the rest, and its size is less certain "
                f"(±{1.96 * max(sigma.length_mm, sigma.width_mm):.1f} mm at 95 %)"
            )
        far = float(np.max(np.linalg.norm(o.contour_mm - centre, axis=1)))
        if far > 5.0 * radius and plane.method == "homography":
            flags.append("outside_markers")
            warnings.append(
                f"object {o.id} reaches {far:.0f} mm from the marker, {far / radius:.0f}x the "
                "marker's reach: errors grow with distance (here "
                f"±{1.96 * max(sigma.length_mm, sigma.width_mm):.1f} mm at 95 %); use a bigger "
                "marker, several, or a mat"
            )
        given = heights.get(o.id) if isinstance(heights, Mapping) else heights
        est = None
        if plane.pose is not None and not given:
            g, g_mm = parallax_excess(
                o.contour_mm, plane.pose.center_mm, PARALLAX_REFERENCE_HEIGHT_MM
            )
            if g > worst_parallax:
                worst_parallax, worst_id = g, o.id
            worst_mm = max(worst_mm, g_mm)
            if gray is not None:
                est = estimate_thickness(gray, plane, o).height_mm
            if est is not None:
                flags.append("likely_thick")
                grow = parallax_growth(o.contour_mm, plane.pose.center_mm, est)
                warnings.append(
                    f"object {o.id} looks about {est:.0f} mm thick (its side walls show): its "
                    f"outline may read up to {100 * grow:.0f} % large; measure the footprint with "
                    f"--object-height {o.id}:{est:.0f} (or its true height)"
                )
        out.append(replace(with_uncertainty(o, sigma, tuple(flags)), estimated_height_mm=est))
    if plane.pose is not None and worst_parallax > PARALLAX_WARN_FRACTION:
        src = plane.camera.focal_source if plane.camera else "assumed"
        warnings.append(
            f"view is steep or close (camera ~{plane.pose.height_mm:.0f} mm above the plane, "
            f"{plane.pose.tilt_deg:.0f}° from straight down, focal length {src}): a "
            f"{PARALLAX_REFERENCE_HEIGHT_MM:.0f} mm-thick object here would read up to "
            f"{worst_mm:.1f} mm too large ({100 * worst_parallax:.0f} % of object {worst_id}, "
            "the most affected); give --object-height for thick objects"
        )
    if isinstance(heights, Mapping) and objects:
        unknown = sorted(set(heights) - {o.id for o in objects})
        if unknown:  # a height given for an object this photo does not have: not used
            ids = ", ".join(str(i) for i in unknown)
            have = ", ".join(str(o.id) for o in objects)
            which = f"object {ids}, which" if len(unknown) == 1 else f"objects {ids}, which"
            warnings.append(
                f"--object-height gives a height for {which} this photo does not have (its "
                f"objects: {have}): not used; check the ids in the table"
            )
    if not objects:
        warnings.append(NO_OBJECT_WARNING)
    return out, warnings


def measure_path(
    path: str | os.PathLike[str], options: MeasureOptions | None = None
) -> Measurement:
    """Load a photo from disk and measure it."""
    opts = options or MeasureOptions()
    img = image_io.load_image(path, max_pixels=opts.max_pixels)
    return measure_image(img, opts)


def measure(
    image: str | os.PathLike[str] | bytes | np.ndarray | LoadedImage,
    marker_size_mm: float | str | None = 50.0,
    dictionary: str = "DICT_5X5_50",
    **options: Any,
) -> Measurement:
    """Measure the objects in a photo: a path, the bytes of an image file (an upload, a
    download), a BGR/gray NumPy array or a LoadedImage.

    ``marker_size_mm``: a number of mm, or a length as the command line takes it ("5cm",
    "2in"). Keyword options are those of :class:`photoruler.config.MeasureOptions`
    (``marker_id``, ``inverted``, ``object_height_mm``, ``corner_refinement``, ...); another
    name raises TypeError naming them.

    Examples:
        >>> from photoruler.synth import demo_scene, render
        >>> img, truth = render(demo_scene())
        >>> m = measure(img, marker_size_mm=50, dictionary="DICT_5X5_50")
        >>> len(m.objects) == len(truth.objects)
        True
    """
    known = {f.name for f in fields(MeasureOptions)} - {"marker_size_mm", "dictionary"}
    unknown = sorted(set(options) - known)
    if unknown:
        raise TypeError(
            f"measure() got an unknown option {', '.join(map(repr, unknown))}; its options "
            f"are {', '.join(sorted(known))}"
        )
    if isinstance(marker_size_mm, str):
        marker_size_mm = parse_length_mm(marker_size_mm)
    opts = MeasureOptions(marker_size_mm=marker_size_mm, dictionary=dictionary, **options)
    if isinstance(image, str | os.PathLike):
        return measure_path(image, opts)
    if isinstance(image, bytes | bytearray | memoryview):
        return measure_image(image_io.decode_image(bytes(image), max_pixels=opts.max_pixels), opts)
    return measure_image(image, opts)
