"""Segmentation: soft shadow rims, gaps print leaves in outlines, wild refined points."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import photoruler
from conftest import match, rendered, true_camera
from conftest import measured_as_phone as _measured
from photoruler import segment as seg
from photoruler.report.annotate import object_label
from photoruler.report.json_report import object_dict
from photoruler.synth import phone_exif
from photoruler.types import LoadedImage

PAPER = 220.0


def _edges_of(img: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Canny edges, soft runs, sharp-step mask and gradient magnitude, as segment does it."""
    logimg = seg._log_image(np.repeat(img[..., None], 3, axis=2))
    dx, dy, mag, gx, gy = seg._gradients(logimg)
    edges = cv2.Canny(dx, dy, seg.CANNY_LOW * 1000, seg.CANNY_HIGH * 1000, L2gradient=True)
    runs, sharp, _ = seg._soft_edges(edges, gx, gy, mag, np.ones(edges.shape, bool))
    return edges, runs, sharp, mag


def test_a_penumbra_is_soft_and_a_faint_step_is_not() -> None:
    """Left half: a shadow's soft rim (darkness 0.3, penumbra sigma 5 px: 3 mm at 1.6 px/mm),
    strong enough to be an edge. Right half: a step of only 8 % contrast, blurred like a lens.
    The rim's edge pixels are soft runs, the step's are not."""
    h, w = 120, 240
    x = np.arange(w, dtype=np.float32)
    ramp = np.clip((x - 60.0) / 1.0, 0, None)  # a hard shadow edge at x = 60 ...
    shade = 1.0 - 0.3 * np.minimum(ramp, 1.0)
    img = np.tile(PAPER * shade, (h, 1)).astype(np.float32)
    img[:, :120] = cv2.GaussianBlur(img[:, :120], (0, 0), 5.0)  # ... softened to a penumbra
    step = np.where(x >= 180, PAPER * 0.92, PAPER).astype(np.float32)
    img[:, 120:] = cv2.GaussianBlur(np.tile(step, (h, 1)), (0, 0), 0.8)[:, 120:]
    rng = np.random.default_rng(1)
    img = np.clip(img + rng.normal(0, 1.0, img.shape), 0, 255).astype(np.uint8)
    edges, runs, sharp, _ = _edges_of(img)
    inner = slice(10, h - 10)
    rim = edges[inner, 40:80] > 0
    faint = edges[inner, 170:190] > 0
    assert rim.sum() > 50 and faint.sum() > 50  # both are edges to Canny
    assert (runs[inner, 40:80][rim] > 0).mean() > 0.9
    assert (runs[inner, 170:190][faint] > 0).mean() == 0.0
    assert sharp[inner, 170:190].any(axis=1).all()  # the faint step counts as a sharp step


def test_a_short_gap_on_a_step_is_bridged_and_one_in_plain_paper_is_not() -> None:
    edges = np.zeros((40, 80), np.uint8)
    edges[20, 5:30] = 255
    edges[20, 40:75] = 255  # a 10 px gap between (29, 20) and (40, 20)
    on_step = np.zeros(edges.shape, bool)
    on_step[19:22, :] = True
    bridged = edges.copy()
    seg._link_ends(bridged, on_step, seg.LINK_GAP_PX)
    assert (bridged[20, 30:40] > 0).all()
    plain = edges.copy()
    seg._link_ends(plain, np.zeros(edges.shape, bool), seg.LINK_GAP_PX)
    assert not (plain[20, 30:40] > 0).any()


def test_a_chain_ending_short_of_another_across_a_step_is_joined_to_it() -> None:
    """An outline's chain (two px thick at its end, as Canny leaves them) stops 4 px short of
    a print's closed outline, which has no loose end facing it: joined where the gap lies on a
    step, not across plain paper, and never back onto its own chain."""
    edges = np.zeros((60, 60), np.uint8)
    cv2.rectangle(edges, (20, 10), (45, 25), 255, 1)  # the print's closed chain
    edges[30:55, 30] = 255  # the outline, running up towards the print's lower side
    edges[30, 31] = 255  # its end two px thick
    on_step = np.zeros(edges.shape, bool)
    on_step[24:32, 29:33] = True
    joined = edges.copy()
    assert seg._link_ends(joined, on_step, seg.LINK_GAP_PX) == 1
    assert (joined[26:30, 29:33] > 0).any(axis=1).all()  # across the gap, on the step
    n, _ = cv2.connectedComponents(joined, connectivity=8)
    assert n == 2  # one chain now (and the background)
    plain = edges.copy()
    assert seg._link_ends(plain, np.zeros(edges.shape, bool), seg.LINK_GAP_PX) == 0
    assert (plain == edges).all()
    # the end of a lone chain (its own pixels behind it, steps all round) links to nothing
    lone = np.zeros((60, 60), np.uint8)
    lone[10:50, 30] = 255
    assert seg._link_ends(lone, np.ones(lone.shape, bool), seg.LINK_GAP_PX) == 0


def test_a_blob_of_the_paper_held_off_it_by_an_edge_nearly_all_round_is_an_object() -> None:
    """Two blobs 10 % darker than the paper model, both inside the paper's region: one
    enclosed by an outline's edge band but for a 3 px gap (the paper leaked in), one a
    shadow with no edge round it. Only the first is an object; nor is one whose band is
    open over a quarter of its rim."""
    h, w = 120, 260
    diff = np.zeros((h, w, 3), np.float32)
    yy, xx = np.mgrid[:h, :w]
    obj = (xx - 60) ** 2 + (yy - 60) ** 2 <= 30**2
    shadow = (xx - 190) ** 2 + (yy - 60) ** 2 <= 30**2
    diff[obj | shadow] = -0.1
    band = np.zeros((h, w), np.uint8)
    cv2.circle(band, (60, 60), 32, 255, 3)
    band[58:61, 88:96] = 0  # the gap
    paper = np.ones((h, w), bool)
    boxes = np.array([[0, 0, w, h]])
    got = seg._leaked_objects(paper, band, diff, 0.065, 50, 5.0, boxes)
    assert got[obj].mean() > 0.99 and not got[shadow].any() and not got[~obj].any()
    band[:, 60:] = 0  # open over half its rim
    got = seg._leaked_objects(paper, band, diff, 0.065, 50, 5.0, boxes)
    assert not got.any()


def test_a_small_loop_of_an_outline_is_cut_off_and_a_clean_outline_is_kept() -> None:
    """An ellipse sampled every ~0.7 px whose points 100-103 run 8-9 px out and fold back
    (a loop): cut at the crossing, the outline no longer reaches out there. A rectangle's
    corners and a thin pen-like outline's round ends turn far less than a loop: untouched."""
    t = np.linspace(0, 2 * np.pi, 800, endpoint=False)
    ellipse = np.stack([100 * np.cos(t), 60 * np.sin(t)], axis=1)
    looped = ellipse.copy()
    looped[100:104] += [[8, 3], [9, -3], [8, -6], [7, -9]]
    cut = seg._cut_small_loops(looped, seg.LOOP_MAX_POINTS)
    assert len(cut) < len(looped)
    reach = np.hypot(cut[:, 0] / 100, cut[:, 1] / 60).max()
    assert reach < np.hypot(looped[:, 0] / 100, looped[:, 1] / 60).max()
    assert reach < 1.03  # the loop's tip (9 px out, 1.08) is gone
    assert seg._cut_small_loops(ellipse, seg.LOOP_MAX_POINTS) is not None
    assert np.array_equal(seg._cut_small_loops(ellipse, seg.LOOP_MAX_POINTS), ellipse)
    rect = np.concatenate(
        [
            np.stack([np.linspace(0, 40, 40, endpoint=False), np.zeros(40)], 1),
            np.stack([np.full(10, 40.0), np.linspace(0, 10, 10, endpoint=False)], 1),
            np.stack([np.linspace(40, 0, 40, endpoint=False), np.full(40, 10.0)], 1),
            np.stack([np.zeros(10), np.linspace(10, 0, 10, endpoint=False)], 1),
        ]
    )
    assert np.array_equal(seg._cut_small_loops(rect, seg.LOOP_MAX_POINTS), rect)
    pen = np.stack([60 * np.cos(t[::4]), 4 * np.sin(t[::4])], axis=1)
    assert np.array_equal(seg._cut_small_loops(pen, seg.LOOP_MAX_POINTS), pen)


@pytest.mark.parametrize(
    ("seed", "category"),
    [
        (10002, "shadows"),  # a mid-grey rect: its contact shadow's rim traced from the corners
        (10005, "shadows"),  # the same with a polygon
        (10016, "light_grey"),  # print across a pointed end's outline
        (10008, "light_grey"),  # low contrast: refined points jump out onto noise
        (1006, "clutter"),  # a rect's corner 1 mm from a pen's end: both were one blob
        (1011, "shadows"),  # a light-grey circle as bright as the shadowed paper: no edges
        (1015, "light_grey"),  # light texture patches reach the outline: the paper flooded it
        (1007, "thick"),  # a light-grey circle's outline open where its crescent shadow ends
        (40006, "clutter"),  # a light rect 2 px from a circle: its profiles ran onto it, +17 %
        (40016, "tilt_mid"),  # a light circle whose noise blobs cut its inside: missed whole
        (30000, "tilt_steep"),  # a light blob of a circle's texture read as a neck: cut in two
        (30015, "shadows"),  # the sheet's hull cut a circle where the paper's corner lies dark
        (60011, "flat"),  # a light circle's outline open under its print: only the print read
        (60009, "light_grey"),  # text over a light polygon's edge left no loose end: the same
        (1012, "tilt_steep"),  # a loop of the refined outline out onto a shadow: +2.7 % wide
        (30011, "flat"),  # the same on a polygon's side: +1.9 % wide
    ],
)
def test_every_object_is_measured_whole(seed: int, category: str) -> None:
    truth, m = _measured(seed, category)
    objs = [t for t in truth.objects if not t.touches_border]
    assert len(m.objects) == len(objs)  # no piece of an object reported on its own
    for t, o, dist in match(objs, m.objects):
        assert o is not None and dist < 0.3 * t.visible.width_mm * t.px_per_mm, t.name
        assert o.width_mm == pytest.approx(t.visible.width_mm, rel=0.015), t.name
        assert o.length_mm == pytest.approx(t.visible.length_mm, rel=0.015), t.name


def test_a_striped_light_object_whose_light_stripes_read_as_paper_is_measured_whole() -> None:
    """light_grey 30004: a striped circle 81 mm across whose light stripes are as bright as
    the shadowed paper beside it fell apart into ten strips (false positives) and a sliver
    read 97 % narrow."""
    truth, m = _measured(30004, "light_grey")
    circle = next(t for t in truth.objects if t.texture == "stripes")
    pairs = match([circle], m.objects)
    ((_, o, _),) = pairs
    assert o is not None
    assert o.length_mm == pytest.approx(circle.visible.length_mm, rel=0.01)
    assert o.width_mm == pytest.approx(circle.visible.width_mm, rel=0.01)
    # every reported object is one of the scene's (one light rect, 23 x 11 mm, stays missed)
    others = [t for t in truth.objects if t is not circle]
    for x in m.objects:
        if x is o:
            continue
        assert any(
            np.hypot(x.center_px[0] - t.center_px[0], x.center_px[1] - t.center_px[1])
            < 0.3 * t.visible.width_mm * t.px_per_mm
            for t in others
        )


def test_parallel_strips_are_joined_only_where_the_gaps_between_them_are_not_paper() -> None:
    """Five strips 10 px wide, 4 px apart: gaps a tolerance darker than the paper (a light
    object's light stripes) make one object; paper-coloured gaps (pens side by side) keep
    five."""
    obj = np.zeros((200, 200), np.uint8)
    for k in range(5):
        obj[40 + 14 * k : 50 + 14 * k, 30:170] = 1
    paper = obj == 0
    paper[30:120, 25:175] = False  # the object's box, gaps included, is not the paper's
    diff = np.where(obj[..., None] > 0, -0.3, 0.0).astype(np.float32).repeat(3, axis=2)
    gaps = np.zeros(obj.shape, bool)
    for k in range(4):
        gaps[50 + 14 * k : 54 + 14 * k, 30:170] = True
    striped = diff.copy()
    striped[gaps] = -0.065
    joined = seg._join_stripes(obj, striped, paper, 0.065, 100)
    n, _ = cv2.connectedComponents(joined, connectivity=8)
    assert n - 1 == 1
    assert joined[40:106, 30:170].all()  # the gaps closed
    assert joined[36:40, 30:170].any()  # and widened across the strips (a light stripe each side)
    assert not joined[:, :25].any() and not joined[:, 175:].any()  # not along them
    apart = seg._join_stripes(obj, diff, paper, 0.065, 100)
    assert (apart == obj).all()


def test_objects_joined_by_a_paper_neck_are_cut_apart_and_one_object_stays_whole() -> None:
    """Left: a rect and a pen's end, joined by a strip 3 px wide of their edge bands'
    paper-coloured halves: two objects. Right: one rect crossed by a paper-coloured band from
    side to side (a light stripe of its texture): it stays one object."""
    obj = np.zeros((120, 260), np.uint8)
    cut = np.zeros(obj.shape, bool)
    obj[20:100, 20:80] = 1  # a rect ...
    obj[56:66, 86:140] = 1  # ... a pen's end near it
    obj[60:63, 80:86] = 1  # joined by their bands' paper-coloured halves
    cut[50:70, 78:88] = True
    obj[20:100, 160:240] = 1  # one rect, a band across it
    cut[20:100, 198:202] = True
    diff = np.where(cut, 0.0, 1.0).astype(np.float32)[..., None].repeat(3, axis=2)
    out = seg._split_at_paper_necks(obj, cut.astype(np.uint8), diff, 0.065, 100)
    n_before, _ = cv2.connectedComponents(obj, connectivity=8)
    n_after, lab = cv2.connectedComponents(out, connectivity=8)
    assert (n_before - 1, n_after - 1) == (2, 3)
    assert lab[60, 50] != lab[60, 120]  # the rect and the pen apart
    assert lab[60, 170] == lab[60, 230]  # the crossed rect whole
    assert (out[:, 150:] == obj[:, 150:]).all()


def test_a_textured_objects_paper_coloured_patch_by_its_outline_is_no_bay() -> None:
    """light_grey 1010: a noise-textured light circle 29 mm across, whose light patches are
    as bright as the paper, read 12.7 % narrow: the patches beside its outline were paper,
    held off the sheet only by the outline's thin edge band, and the opening cut that off."""
    truth, m = _measured(1010, "light_grey")
    circle = next(t for t in truth.objects if t.kind == "circle")
    ((_, o, _),) = match([circle], m.objects)
    assert o is not None
    assert o.length_mm == pytest.approx(circle.visible.length_mm, rel=0.015)
    assert o.width_mm == pytest.approx(circle.visible.width_mm, rel=0.015)


def test_a_hole_is_filled_only_inside_one_object() -> None:
    """Left: a disc with a paper patch inside its rim band, the band open by 2 px (the gap
    closes): filled, though the opening left a bit of band on its own. Right: two rects 2 px
    apart, bridged at both ends, around a strip of paper: left as it is. A ring whose hole is
    most of it stays a ring, and a small loop the opening removed leaves no blob."""
    obj = np.zeros((140, 330), np.uint8)
    cv2.circle(obj, (60, 70), 50, 1, -1)
    cv2.ellipse(obj, (60, 70), (42, 42), 0, 150, 210, 0, 6)  # a patch inside the 4 px band
    obj[69:71, 8:20] = 0  # ... which a gap opens
    obj[20:120, 140:180] = 1
    obj[20:120, 182:222] = 1
    obj[20:24, 180:182] = obj[116:120, 180:182] = 1
    cv2.circle(obj, (280, 70), 40, 1, -1)
    cv2.circle(obj, (280, 70), 34, 0, -1)
    cv2.circle(obj, (240, 125), 12, 1, -1)  # a loop of edge band round a patch of paper ...
    cv2.circle(obj, (240, 125), 5, 0, -1)
    holes = seg._small_holes(obj)
    opened = obj.copy()
    opened[112:139, 227:254] = 0  # ... which the opening takes whole
    opened[40:100, 8:17] = 0  # the opening cut the band, a sliver of it left on its own
    opened[50:60, 12:15] = 1
    out = seg._fill_holes_within(opened, holes, 20)
    assert opened[70, 18] == 0 and opened[84, 21] == 0
    assert out[70, 18] == 1 and out[84, 21] == 1  # the patch is the disc's
    assert (out[24:116, 180:182] == 0).all()  # the strip between the rects stays paper
    assert out[70, 280] == 0  # the ring's hole too
    assert len(holes) == 2 and out[125, 240] == 0  # and a hole with no object round it
    assert ((out > 0) == ((opened > 0) | (out > opened))).all()


def test_two_objects_of_their_own_colours_joined_over_most_of_the_narrower_ones_width_are_cut_apart() -> (
    None
):
    """A light-grey blob and a green rect 12 px wide, joined by a paper-coloured strip 7 px
    long (its border 8 px, 0.73 of the rect's width: more than a neck of one colour may be):
    two objects. The same shapes in one colour (one object crossed by a light stripe) stay
    one."""
    obj = np.zeros((80, 140), np.uint8)
    cut = np.zeros(obj.shape, bool)
    obj[20:60, 20:60] = 1  # the blob
    obj[34:46, 68:120] = 1  # the rect
    obj[37:44, 60:68] = 1  # the strip between them
    cut[37:44, 58:70] = True
    for rect_colour, pieces in ((-1.6, 2), (-0.2, 1)):
        diff = np.full((*obj.shape, 3), -0.2, np.float32)
        diff[34:46, 68:120] = rect_colour
        diff[cut] = 0.0
        out = seg._split_at_paper_necks(obj, cut.astype(np.uint8), diff, 0.065, 60)
        n, lab = cv2.connectedComponents(out, connectivity=8)
        assert n - 1 == pieces, rect_colour
        assert (lab[40, 40] != lab[40, 100]) == (pieces == 2)


@pytest.mark.parametrize("seed", [10005, 10006])
def test_nearly_touching_objects_in_a_12_mp_photo_are_measured_apart(seed: int) -> None:
    """Clutter 10005 and 10006 at 4000 x 3000: a light-grey polygon 3-4 working px from a
    circle (and a green rect), the paper between them a little darker than the paper model
    there, as uneven light leaves it. The gap closed, and each pair was one object (a circle
    +20 % long; a polygon and a rect reported as one)."""
    image, truth, scene = rendered(seed, "clutter", (4000, 3000))
    mk = scene.markers[0]
    m = photoruler.measure(
        LoadedImage(pixels=np.ascontiguousarray(image), exif=phone_exif(scene.camera)),
        marker_size_mm=mk.size_mm,
        dictionary=mk.dictionary,
    )
    objs = [t for t in truth.objects if not t.touches_border]
    assert len(m.objects) == len(objs)
    for t, o, dist in match(objs, m.objects):
        assert o is not None and dist < 0.3 * t.visible.width_mm * t.px_per_mm, t.name
        assert o.width_mm == pytest.approx(t.visible.width_mm, rel=0.015), t.name
        assert o.length_mm == pytest.approx(t.visible.length_mm, rel=0.015), t.name


def test_a_blob_of_edge_band_no_bigger_than_a_speck_is_not_reported() -> None:
    """Clutter 1003: faint edges on the paper between two polygons make a blob of edge band
    whose coarse outline passes the minimum area (20 mm²) only because the band widens it;
    its refined outline is 3.7 x 3.0 mm. Before, it was reported as an object."""
    truth, m = _measured(1003, "clutter")
    objs = [t for t in truth.objects if not t.touches_border]
    assert len(m.objects) == len(objs)
    for t, o, dist in match(objs, m.objects):
        assert o is not None and dist < 0.3 * t.visible.width_mm * t.px_per_mm, t.name


def test_paper_model_matches_least_squares() -> None:
    """The normal-equation fit gives the same paper model as a least-squares solve."""
    rng = np.random.default_rng(3)
    h, w = 90, 120
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    truth = 5.3 + 0.2 * (xx / w) - 0.1 * (yy / h) ** 2
    logimg = np.repeat((truth + rng.normal(0, 0.004, truth.shape))[..., None], 3, axis=2)
    coef, spread = seg._fit_paper_model(logimg.astype(np.float32), np.ones((h, w), bool), rng)
    terms = seg._poly_terms(xx.ravel(), yy.ravel(), w, h)
    model = (terms @ coef)[:, 0].reshape(h, w)
    assert np.abs(model - truth).max() < 0.003
    assert spread == pytest.approx(0.004, rel=0.3)


def _across_the_sheets_edge(truth) -> set[int]:  # type: ignore[no-untyped-def]
    """Ids of the truth objects part of whose visible outline lies beyond the sheet."""
    return {t.id for t in truth.objects if truth.across_sheet_edge(t)}


def test_an_object_over_the_sheets_edge_is_measured_whole() -> None:
    """Thick scene 20003: a dark rounded box, seen from the side, reaches over the paper's
    edge onto the table (before, it was cut there and read 20 % short); every object is
    whole."""
    truth, m = _measured(20003, "thick")
    over = [t for t in truth.objects if t.id in _across_the_sheets_edge(truth)]
    assert [t.name for t in over] == ["dark_rounded_rect"]
    objs = [t for t in truth.objects if not t.touches_border]
    assert len(m.objects) == len(objs)
    for t, o, dist in match(objs, m.objects):
        assert o is not None and dist < t.visible.width_mm * t.px_per_mm, t.name
        assert o.width_mm == pytest.approx(t.visible.width_mm, rel=0.01), t.name
        assert o.length_mm == pytest.approx(t.visible.length_mm, rel=0.01), t.name


@pytest.mark.parametrize("seed", [1000, 1007])
def test_an_object_lying_across_the_sheets_edge_is_flagged_and_the_others_are_not(
    seed: int,
) -> None:
    """across_edge 1000 and 1007: a rect laid across the paper's edge onto the table (1007's
    reads 9.6 % short, its part over the table lost; 1000's is whole) is flagged
    ``sheet_edge`` and warned of; the objects wholly on the sheet, 4 mm or more from its
    edge, are not."""
    truth, m = _measured(seed, "across_edge")
    assert _across_the_sheets_edge(truth) == {0}
    objs = [t for t in truth.objects if not t.touches_border]
    pairs = match(objs, m.objects)
    assert all(o is not None for _, o, _ in pairs)
    for t, o, _ in pairs:
        assert ("sheet_edge" in o.flags) == (t.id == 0), (t.id, o.flags)
    (edge,) = [o for t, o, _ in pairs if t.id == 0]
    assert any(w.startswith(f"object {edge.id} reaches the sheet's edge") for w in m.warnings)
    assert "at the sheet's edge" in object_label(edge, "mm")


def test_a_light_object_cut_off_at_the_sheets_edge_is_flagged() -> None:
    """across_edge 60002: a light-grey rect laid across the paper's edge onto a grey table of
    about its shade keeps only its part on the paper (a third of its width). The sheet's
    mask cuts it there, but its refined outline pulled in off the strip along the edge, and
    it was not flagged: a silent wrong number. It is flagged ``sheet_edge`` now (by its
    coarse outline, which runs along the cut); the objects wholly on the sheet are not."""
    truth, m = _measured(60002, "across_edge")
    (t0,) = [t for t in truth.objects if t.id in _across_the_sheets_edge(truth)]
    cut = min(m.objects, key=lambda o: float(np.hypot(*np.subtract(o.center_px, t0.center_px))))
    assert float(np.hypot(*np.subtract(cut.center_px, t0.center_px))) < t0.width_mm * t0.px_per_mm
    assert cut.width_mm < 0.7 * t0.visible.width_mm  # the case at hand: most of it lost
    assert "sheet_edge" in cut.flags
    for t, o, _ in match([t for t in truth.objects if t.id != t0.id], m.objects):
        assert o is not None and "sheet_edge" not in o.flags, (t.name, o.flags)


def test_an_objects_interval_reaches_into_its_part_over_the_table() -> None:
    """across_edge 1007: the pen laid across the paper's edge loses its tip over the dark
    table and reads about 10 mm short. Its 95 % interval reaches the truth (a quarter of its
    part over the table's extent further, see ``config.SHEET_EDGE_BEYOND_FRACTION``) and its
    warning says how far; the objects wholly on the sheet keep their sub-millimetre
    intervals."""
    truth, m = _measured(1007, "across_edge")
    objs = [t for t in truth.objects if not t.touches_border]
    pairs = match(objs, m.objects)
    for t, o, _ in pairs:
        assert o is not None and o.sigma_mm is not None
        err_l, err_w = o.length_mm - t.visible.length_mm, o.width_mm - t.visible.width_mm
        if t.id != 0:
            assert o.beyond_sheet_mm is None
            assert 1.96 * max(o.sigma_mm.length_mm, o.sigma_mm.width_mm) < 1.0, t.name
            continue
        assert err_l < -5.0  # the tip lost: the case at hand
        assert o.beyond_sheet_mm is not None
        assert o.beyond_sheet_mm[0] > 20.0 and o.beyond_sheet_mm[1] < 10.0  # half the pen
        assert object_dict(o)["beyond_sheet_mm"] == pytest.approx(list(o.beyond_sheet_mm), abs=1e-3)
        assert abs(err_l) <= 1.96 * o.sigma_mm.length_mm
        assert abs(err_w) <= 1.96 * o.sigma_mm.width_mm
        reach = 1.96 * max(o.sigma_mm.length_mm, o.sigma_mm.width_mm)
        assert any(
            w.startswith(f"object {o.id} reaches the sheet's edge") and f"±{reach:.1f} mm" in w
            for w in m.warnings
        )


def test_no_object_is_flagged_at_the_sheets_edge_where_the_paper_fills_the_frame() -> None:
    """flat 1018: the paper fills the frame, no edge of it shows: no ``sheet_edge`` flag."""
    truth, m = _measured(1018, "flat")
    assert truth.sheet_corners_mm is None and m.objects
    assert not any("sheet_edge" in o.flags for o in m.objects)


def test_an_object_beside_the_sheets_edge_does_not_take_in_the_strip_along_it() -> None:
    """Shadows 40013: a dark striped rounded rect 2 px inside the sheet's shadowed edge took
    in the strip along the edge, up to the sheet's corner (reported 50 % long and off its
    centre: missed, and a false positive); a part continued onto the table must reach
    further beyond the sheet than the edge's own band."""
    truth, m = _measured(40013, "shadows")
    rect = next(t for t in truth.objects if t.kind == "rounded_rect" and t.texture == "stripes")
    ((_, o, _),) = match([rect], m.objects)
    assert o is not None
    assert o.length_mm == pytest.approx(rect.visible.length_mm, rel=0.015)
    assert o.width_mm == pytest.approx(rect.visible.width_mm, rel=0.015)
    assert len(m.objects) == len([t for t in truth.objects if not t.touches_border])


def test_a_spur_of_the_coarse_outline_onto_the_paper_is_not_followed() -> None:
    """A coarse outline that bulges 14 px onto plain paper (a speck or faint shadow merged at
    the working scale): where no edge lies under the profiles, the refined outline bridges
    the bulge between the edges on either side instead of carrying it along."""
    h, w = 200, 300
    img = np.full((h, w), PAPER, np.float32)
    img[60:140, 50:250] = 40.0
    img = cv2.GaussianBlur(img, (0, 0), 1.0)
    bgr = np.repeat(np.clip(img, 0, 255).astype(np.uint8)[..., None], 3, axis=2)
    top = [(x, 58.0 - (14.0 if 140 <= x <= 160 else 0.0)) for x in np.arange(48.0, 252.0, 2.0)]
    right = [(252.0, y) for y in np.arange(58.0, 142.0, 2.0)]
    bottom = [(x, 142.0) for x in np.arange(252.0, 48.0, -2.0)]
    left = [(48.0, y) for y in np.arange(142.0, 58.0, -2.0)]
    coarse = np.array(top + right + bottom + left, dtype=float)
    refined, _ = seg.refine_outline(bgr, coarse, scale=2.0)
    # the bulge reached y = 44 and the edge is at 59.5: before, the refined outline still
    # reached y = 46.9; now only the bulge's shoulders, whose slanted profiles do meet the
    # edge, leave a few px of it
    assert refined[:, 1].min() > 54.0
    away = (refined[:, 0] < 120) | (refined[:, 0] > 180)
    top_side = away & (refined[:, 1] < 80) & (refined[:, 0] > 60) & (refined[:, 0] < 240)
    assert np.abs(refined[top_side, 1] - 59.5).max() < 0.3


def test_a_serrated_side_keeps_its_crests() -> None:
    """A leaf-like side waving 2.5 px either way every 60 px (its crests turn on a 36 px
    radius), rendered supersampled and blurred, refined from a coarse outline 1.5 px outside
    at the benchmark's working scale: every point lies on the true side, crests included.
    The harder smoothing of straight stretches, applied to turns of 12 working px radius and
    more, had pulled every crest 0.13 px inside (0.17 px at worst; the benchmark's polygons
    read 0.48 % narrow on average)."""
    h, w, ss, lam, amp, scale = 200, 320, 8, 60.0, 2.5, 1.5625

    def top(x: np.ndarray) -> np.ndarray:
        return 60.0 - amp * np.cos(2 * np.pi * (x - 160.0) / lam)

    yy, xx = np.mgrid[0 : h * ss, 0 : w * ss]
    x_fine, y_fine = (xx + 0.5) / ss - 0.5, (yy + 0.5) / ss - 0.5
    inside = (y_fine >= top(x_fine)) & (y_fine <= 140) & (x_fine >= 40) & (x_fine <= 280)
    img = cv2.resize(
        np.where(inside, 40.0, PAPER).astype(np.float32), (w, h), interpolation=cv2.INTER_AREA
    )
    img = cv2.GaussianBlur(img, (0, 0), 1.0)
    bgr = np.repeat(np.clip(img, 0, 255).astype(np.uint8)[..., None], 3, axis=2)
    xs = np.arange(38.0, 282.0, scale)
    coarse = np.array(
        [(x, top(x) - 1.5) for x in xs]
        + [(282.0, y) for y in np.arange(top(282.0) - 1.5, 142.0, scale)]
        + [(x, 141.5) for x in xs[::-1]]
        + [(38.0, y) for y in np.arange(141.5, top(38.0) - 1.5, -scale)]
    )
    refined, _ = seg.refine_outline(bgr, coarse, scale=scale)
    refined, _ = seg.refine_outline(bgr, refined, scale=scale, from_coarse=False)
    side = (refined[:, 1] < 90) & (refined[:, 0] > 70) & (refined[:, 0] < 250)
    assert side.sum() > 100
    assert np.abs(refined[side, 1] - top(refined[side, 0])).max() < 0.06


def _pen_photo(tip_px: float) -> tuple[np.ndarray, np.ndarray]:
    """A dark pen on paper, 166 px long: a 12 px wide body with a round cap at x = 74, a cone
    down to a ``tip_px`` wide flat tip at x = 240; rendered supersampled and blurred as a lens
    would. Returns the BGR image and the pen's outline (px)."""
    h, w, ss = 120, 300, 8
    arc = np.linspace(0.5 * np.pi, 1.5 * np.pi, 40)
    cap = np.column_stack([80.0 + 6.0 * np.cos(arc), 60.0 + 6.0 * np.sin(arc)])
    cone = [[210.0, 54.0], [240.0, 60.0 - tip_px / 2], [240.0, 60.0 + tip_px / 2], [210.0, 66.0]]
    ring = np.vstack([cap, cone])
    canvas = np.full((h * ss, w * ss), PAPER, np.float32)
    fine = np.round(((ring + 0.5) * ss - 0.5) * 16).astype(np.int32)  # pixel-centre convention
    cv2.fillPoly(canvas, [fine], 30.0, cv2.LINE_8, shift=4)
    img = cv2.resize(canvas, (w, h), interpolation=cv2.INTER_AREA)
    img = cv2.GaussianBlur(img, (0, 0), 1.0)
    return np.repeat(np.clip(img, 0, 255).astype(np.uint8)[..., None], 3, axis=2), ring


def test_a_pens_narrow_tip_keeps_its_length(monkeypatch: pytest.MonkeyPatch) -> None:
    """Smoothing the refined points pulls an outline's end in where it turns round within a
    few px (a pen's tip, a leaf's point), and the rectangle rests on that end: a 4 px wide tip
    read 1.4 px short, its round cap 0.6 px (clutter pens read 0.6-1.0 % short). The second
    pass smooths such ends less: the tip comes within 0.55 px (the rest is the blurred narrow
    end's own), the cap within 0.3, and the body's sides stay as they were."""
    scale = 1.5625
    bgr, ring = _pen_photo(4.0)
    mask = np.zeros(bgr.shape[:2], np.uint8)
    cv2.fillPoly(mask, [np.round(ring).astype(np.int32)], 1)
    mask = cv2.dilate(mask, np.ones((3, 3), np.uint8))  # the coarse outline: ~1.5 px out
    cnts, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    coarse = cnts[0].reshape(-1, 2).astype(float)[::2]  # about a working px apart
    first, _ = seg.refine_outline(bgr, coarse, scale=scale)
    refined, _ = seg.refine_outline(bgr, first, scale=scale, from_coarse=False)
    assert refined[:, 0].max() == pytest.approx(240.0, abs=0.55)
    assert refined[:, 0].min() == pytest.approx(74.0, abs=0.3)
    # smoothed as everywhere else, the ends fall short by the amounts above; the body's sides
    # move by under 0.02 px
    monkeypatch.setattr(seg, "_tip_weight", lambda pts: np.zeros(len(pts)))
    plain, _ = seg.refine_outline(bgr, first, scale=scale, from_coarse=False)
    assert plain[:, 0].max() < 238.8 and plain[:, 0].min() > 74.5
    body = (plain[:, 0] > 100) & (plain[:, 0] < 200)
    assert body.sum() >= 90 and np.abs(refined[body] - plain[body]).max() < 0.02


@pytest.mark.parametrize("seed", [1011, 1015])
def test_pens_in_clutter_read_their_full_length(seed: int) -> None:
    """clutter 1011 and 1015 (0.4-0.6 mm per px): their pens' tips, 2-3 mm wide, read 0.87
    and 0.61 % short with every end smoothed alike; now within 0.45 %."""
    truth, m = _measured(seed, "clutter")
    pens = [t for t in truth.objects if t.kind == "pen" and not t.touches_border]
    assert pens
    for t, o, _ in match(pens, m.objects):
        assert o is not None
        assert o.length_mm == pytest.approx(t.visible.length_mm, rel=0.0045)


def test_a_rectangles_corner_is_no_tip() -> None:
    """A corner turns a quarter round over the tip rule's span, a pen's end half round."""
    side = np.arange(0.0, 40.0, 1.5)
    square = np.concatenate(
        [
            np.column_stack([side, np.zeros_like(side)]),
            np.column_stack([np.full_like(side, 40.0), side]),
            np.column_stack([40.0 - side, np.full_like(side, 40.0)]),
            np.column_stack([np.zeros_like(side), 40.0 - side]),
        ]
    )
    assert seg._tip_weight(square).max() == 0.0
    _, ring = _pen_photo(4.0)
    tip = seg._tip_weight(ring)
    assert tip[np.argmax(ring[:, 0])] == 1.0


def test_close_pairs_are_every_pair_within_the_radius():
    from photoruler.segment import _close_pairs

    rng = np.random.default_rng(5)
    pts = rng.integers(0, 120, (400, 2)).astype(float)  # integer pixels: many ties and equals
    got = _close_pairs(pts, 4.0)
    d = np.linalg.norm(pts[:, None] - pts[None, :], axis=2)
    i, j = np.nonzero(np.triu(d <= 4.0, k=1))
    assert np.array_equal(got, np.stack([i, j], axis=1))  # row-major: sorted by (i, j)


def test_a_faint_edge_in_its_own_shadow_is_not_left_for_the_penumbras_rise() -> None:
    """A light-grey rect (190) in its own contact shadow (35 % dark, penumbra sigma 20 px):
    beside it the shadowed paper is only ~4 % brighter, and the paper keeps rising over the
    penumbra. Before, noise on that rise won the outermost-peak rule and the refined outline
    swelled by up to 7 px on some side in most of these scenes; now it stays on the edge."""
    h, w = 240, 320
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    inside = (xx >= 100) & (xx < 220) & (yy >= 60) & (yy < 180)
    shadow = cv2.GaussianBlur(inside.astype(np.float32), (0, 0), 20.0)
    clean = cv2.GaussianBlur(
        np.where(inside, 190.0, PAPER * 1.09 * (1.0 - 0.35 * shadow)).astype(np.float32),
        (0, 0),
        1.0,
    )
    scale = 1.5625
    c = 1.5 * scale  # the coarse outline: 1.5 working px outside the edge
    x0, x1, y0, y1 = 99.5 - c, 219.5 + c, 59.5 - c, 179.5 + c
    coarse = np.array(
        [(x, y0) for x in np.arange(x0, x1, 1.5)]
        + [(x1, y) for y in np.arange(y0, y1, 1.5)]
        + [(x, y1) for x in np.arange(x1, x0, -1.5)]
        + [(x0, y) for y in np.arange(y1, y0, -1.5)]
    )
    worst = []
    for seed in range(10):
        rng = np.random.default_rng(seed)
        img = np.clip(clean + rng.normal(0, 2.5, clean.shape), 0, 255).astype(np.uint8)
        refined, _ = seg.refine_outline(np.repeat(img[..., None], 3, axis=2), coarse, scale=scale)
        worst.append(
            max(
                99.5 - refined[:, 0].min(),
                refined[:, 0].max() - 219.5,
                59.5 - refined[:, 1].min(),
                refined[:, 1].max() - 179.5,
            )
        )
    assert max(worst) < 3.0, np.round(worst, 1)


def test_a_blob_of_jpeg_ringing_on_the_coarse_outline_does_not_widen_the_object() -> None:
    """lens scene 1012 (its camera profile given): beside a saturated yellow object's edge the
    JPEG's chroma ringing leaves a patch of yellowish paper that the coarse mask took in.
    The coarse outline's normals there were off by up to 90°; profiles crossing the edge aslant
    put points 4 px onto the paper, and the 17.0 mm wide object read 18.6 mm (+9 %). Now
    profiles of little contrast are filled from their neighbours and a second pass runs along
    the refined outline's own normals."""

    img, truth, scene = rendered(1012, "lens")
    camera = true_camera(truth, name="synthetic")
    mk = scene.markers[0]
    m = photoruler.measure(
        LoadedImage(pixels=img, exif=phone_exif(scene.camera)),
        marker_size_mm=mk.size_mm,
        dictionary=mk.dictionary,
        camera=camera,
    )
    objs = [t for t in truth.objects if not t.touches_border]
    yellow = [(t, o) for t, o, _ in match(objs, m.objects) if t.name == "saturated_rounded_rect"]
    assert len(yellow) == 1 and yellow[0][1] is not None
    t, o = yellow[0]
    assert o.width_mm == pytest.approx(t.visible.width_mm, rel=0.01)
    assert o.length_mm == pytest.approx(t.visible.length_mm, rel=0.01)


def test_a_faint_outline_with_a_gap_is_closed_by_its_hull_and_a_penumbra_is_not() -> None:
    """A light disc on a shadow's gradient, its outline a step of 5 % (no Canny edge) with a
    stretch of no contrast at all, is found; a soft shadow of the same depth alone is not."""
    h, w = 260, 320
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    r = np.hypot(xx - 160, yy - 130)
    shade = 1.0 - 0.25 * np.clip(1.2 - r / 90.0, 0, 1)  # a soft shadow, deepest at the centre
    disc = np.clip(60.5 - r, 0, 1)  # anti-aliased disc of radius 60 px
    # the disc is 5 % lighter than the shadowed paper beside it, except across a 20-degree
    # stretch where it is just as bright
    ang = np.degrees(np.arctan2(yy - 130, xx - 160))
    step = np.where(np.abs(ang - 150) < 10, 0.0, 0.05)
    flat = PAPER * shade
    lit = flat * (1.0 + step * disc)
    rng = np.random.default_rng(3)
    for img, found in ((lit, True), (flat, False)):
        noisy = np.clip(cv2.GaussianBlur(img, (0, 0), 0.8) + rng.normal(0, 0.6, img.shape), 0, 255)
        logimg = seg._log_image(np.repeat(noisy.astype(np.uint8)[..., None], 3, axis=2))
        dx, dy, mag, gx, gy = seg._gradients(logimg)
        edges = cv2.Canny(dx, dy, seg.CANNY_LOW * 1000, seg.CANNY_HIGH * 1000, L2gradient=True)
        _, _, excess = seg._soft_edges(edges, gx, gy, mag, np.ones(edges.shape, bool))
        # against the paper model: the lit paper (the fit trims shadows)
        diff = (logimg - np.float32(np.log(PAPER + seg._LOG_OFFSET))).astype(np.float32)
        paper = np.ones((h, w), bool)  # the paper flooded everything
        seeds = np.array([[5, 5], [w - 6, 5]])
        planes = seg._Planes(edges, excess, gx, gy, mag, paper, diff)
        boxes = seg._odd_boxes(paper, diff, 0.065, 400)
        out = seg._faint_objects(planes, 0.065, seeds, 400, 8.0, boxes)
        assert bool(out[130, 160]) is found
        if found:  # the disc, not its shadow
            assert not out[130, 160 + 80] and not out[130 - 80, 160]


def test_an_object_as_bright_as_its_shadow_is_found_by_its_hue_and_the_shadow_is_not() -> None:
    """A light disc (radius 60 px) lying in a soft shadow, as bright as the shadowed paper
    around it and its edge blurred (sigma 3 px: no step), but 3 % warmer in hue (red up, blue
    down by 1.5 % each) is found by its hue; the shadow alone, which darkens the paper's
    colours alike, is not, nor is a disc of the paper's own hue (5 % brighter)."""
    h, w = 260, 320
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    r = np.hypot(xx - 160, yy - 130)
    shade = 1.0 - 0.25 * np.clip(1.2 - r / 90.0, 0, 1)  # a soft shadow, deepest at the centre
    disc = cv2.GaussianBlur(np.clip(60.5 - r, 0, 1), (0, 0), 3.0)
    rng = np.random.default_rng(4)
    warm, brighter = (-0.015, 0.0, 0.015), (0.05, 0.05, 0.05)
    for tint, found in ((warm, True), (brighter, False), (None, False)):
        bgr = np.stack([PAPER * shade] * 3, axis=2)
        if tint is not None:
            bgr *= 1.0 + np.asarray(tint)[None, None, :] * disc[..., None]
        noisy = np.clip(bgr + rng.normal(0, 1.5, bgr.shape), 0, 255).astype(np.uint8)
        logimg = seg._log_image(noisy)
        diff = (logimg - np.float32(np.log(PAPER + seg._LOG_OFFSET))).astype(np.float32)
        paper = np.ones((h, w), bool)  # the paper flooded everything
        seeds = np.array([[5, 5], [w - 6, 5]])
        boxes = seg._odd_boxes(paper, diff, 0.065, 400)
        out = seg._hue_objects(paper, diff, 0.065, seeds, 400, 8.0, boxes)
        assert bool(out[130, 160]) is found, tint
        if found:  # the disc, to within its blur, and not its shadow
            assert not out[130, 160 + 75] and not out[130 - 75, 160]
            assert abs(np.count_nonzero(out) - np.pi * 60**2) < 0.15 * np.pi * 60**2


@pytest.mark.parametrize(
    ("seed", "name"), [(1010, "light_grey_rect"), (30006, "light_grey_circle")]
)
def test_a_light_object_deep_in_its_own_shadow_is_found_by_its_hue(seed: int, name: str) -> None:
    """Shadows seeds 1010 and 30006: a light-grey object as bright as its shadow around it,
    its edge blurred (no step, not even a faint one), was missed; its hue differs from the
    paper's, a shadow's does not. The circle's edge, blurred over a few px, refines to within
    2 % (the other objects within 1.5 %); the rect's, on a very noisy photo, does not, and its
    coarse outline is flagged soft, its 95 % interval holding the truth (so does that of any
    other object flagged soft on that photo: its mid-grey rect, 8 mm wide, reads 0.9-1.7 %
    wide as its noisy outline wobbles)."""
    truth, m = _measured(seed, "shadows")
    objs = [t for t in truth.objects if not t.touches_border]
    assert len(m.objects) == len(objs)
    for t, o, dist in match(objs, m.objects):
        assert o is not None and o.sigma_mm is not None, t.name
        assert dist < 0.3 * t.visible.width_mm * t.px_per_mm, t.name
        if seed == 1010 and (t.name == name or "soft_outline" in o.flags):
            assert "soft_outline" in o.flags
            assert abs(o.width_mm - t.visible.width_mm) <= 1.96 * o.sigma_mm.width_mm
            assert abs(o.length_mm - t.visible.length_mm) <= 1.96 * o.sigma_mm.length_mm
        else:
            rel = 0.02 if t.name == name else 0.015
            assert o.width_mm == pytest.approx(t.visible.width_mm, rel=rel), t.name
            assert o.length_mm == pytest.approx(t.visible.length_mm, rel=rel), t.name


def test_a_faint_object_fading_into_its_own_penumbra_is_not_reported_wide() -> None:
    """Shadows seed 30019: a light-grey pen whose long side fades into its own shadow's
    penumbra (its faint outline a step beside a ramp) read 14 % wide when found by that outline;
    it stays lost, and the objects reported are measured within 1.5 %."""
    truth, m = _measured(30019, "shadows")
    objs = [t for t in truth.objects if not t.touches_border and t.name != "light_grey_pen"]
    assert len(m.objects) == len(objs)
    for t, o, dist in match(objs, m.objects):
        assert o is not None and dist < 0.3 * t.visible.width_mm * t.px_per_mm, t.name
        assert o.width_mm == pytest.approx(t.visible.width_mm, rel=0.015), t.name
        assert o.length_mm == pytest.approx(t.visible.length_mm, rel=0.015), t.name


def test_a_faint_outline_kept_coarse_has_error_bars_of_a_working_px() -> None:
    """Shadows seed 1011: the light-grey circle's outline is too faint to refine, and its coarse
    outline (good to about a working px) is kept; its 95 % interval holds the true size (with
    the 1-sigma of a refined edge, 0.18 mm, the length's 0.47 mm error lay outside it)."""
    truth, m = _measured(1011, "shadows")
    circle = [t for t in truth.objects if t.name == "light_grey_circle"]
    ((t, o, _),) = match(circle, m.objects)
    assert o is not None and o.sigma_mm is not None
    assert abs(o.length_mm - t.visible.length_mm) <= 1.96 * o.sigma_mm.length_mm
    assert abs(o.width_mm - t.visible.width_mm) <= 1.96 * o.sigma_mm.width_mm


@pytest.mark.parametrize(
    ("seed", "name"), [(50009, "light_grey_rect"), (1012, "light_grey_rounded_rect")]
)
def test_a_faint_outline_whose_points_follow_noise_is_flagged_and_covered(
    seed: int, name: str
) -> None:
    """Shadows 50009 and 1012: a light-grey box, its edge 13-15 levels above the paper, beside
    its own shadow. Its refined points scatter about their neighbours by 0.3 of the edge's
    width and its outline wobbles by a few px: +9.8 and +7.7 % wide, 10 and 9 standard errors
    out, with no flag. Good to about a working px, as a coarse outline is, it is flagged soft
    and its 95 % intervals hold the truth; the other objects of the photo keep their crisp
    outlines, within 0.5 %."""
    truth, m = _measured(seed, "shadows")
    for t, o, _ in match([t for t in truth.objects if not t.touches_border], m.objects):
        assert o is not None and o.sigma_mm is not None, t.name
        assert ("soft_outline" in o.flags) is (t.name == name), t.name
        if t.name == name:
            assert abs(o.width_mm - t.visible.width_mm) <= 1.96 * o.sigma_mm.width_mm
            assert abs(o.length_mm - t.visible.length_mm) <= 1.96 * o.sigma_mm.length_mm
        else:
            assert o.width_mm == pytest.approx(t.visible.width_mm, rel=0.005), t.name
            assert o.length_mm == pytest.approx(t.visible.length_mm, rel=0.005), t.name


def test_only_a_faint_outline_that_scatters_counts_as_following_noise() -> None:
    n = 200
    rng = np.random.default_rng(3)
    wave = 2.0 * np.sin(np.linspace(0.0, 2.0 * np.pi, n, endpoint=False))  # a real bulge
    good = np.ones(n, bool)
    width = np.full(n, 1.0)
    noisy = wave + rng.normal(0.0, 0.4, n)
    smooth = wave + rng.normal(0.0, 0.05, n)
    faint, strong = np.full(n, 0.08), np.full(n, 0.5)
    assert seg._faint_and_noisy(noisy, good, width, faint)
    assert not seg._faint_and_noisy(smooth, good, width, faint)  # faint, but on its edge
    assert not seg._faint_and_noisy(noisy, good, width, strong)  # a contrasty edge's corners
    assert not seg._faint_and_noisy(noisy, good, np.full(n, 4.0), faint)  # a blur that wide
    few = np.zeros(n, bool)
    few[:10] = True
    assert not seg._faint_and_noisy(noisy, few, width, faint)


def test_the_markers_edge_width_follows_the_photos_blur() -> None:
    """The markers' printed edge is as sharp as the photo: as wide as crisp objects' outlines,
    and still so when the whole photo is blurred (a Gaussian of sigma 2 px), so that a
    blurrier photo does not make its crisp objects look soft."""
    image, _, scene = rendered(1000, "flat")
    mk = scene.markers[0]
    for img in (image, cv2.GaussianBlur(image, (0, 0), 2.0)):
        m = photoruler.measure(img, marker_size_mm=mk.size_mm, dictionary=mk.dictionary)
        width = seg.marker_edge_width_px(img, m.plane, working_size_px=1024)
        assert width is not None
        objects = np.median([o.edge_sharpness_px for o in m.objects])
        assert 0.75 < width / objects < 1.33
        assert not [o.id for o in m.objects if "soft_outline" in o.flags]
        if img is image:
            crisp = width
    assert width > 1.5 * crisp


@pytest.mark.parametrize(
    ("seed", "category", "name"),
    [
        (40002, "shadows", "light_grey_polygon"),  # on its shadow's rim: 15 % wide
        (40017, "clutter", "light_grey_pen"),  # the same: 50 % wide
        # one side on its shadow's soft rim, the rest crisp: 10.6 % wide, unflagged before
        (1011, "light_grey", "light_grey_rect"),
    ],
)
def test_an_outline_on_a_shadows_rim_is_flagged_soft_and_the_crisp_ones_are_not(
    seed: int, category: str, name: str
) -> None:
    """A light-grey object's outline that follows the rim of its own shadow lies on a ramp
    5x as wide as the marker's edge: it is flagged and said, with the ramp's width as its
    error bar per side (which, for the polygon, now holds its true width: it was 0.7 mm at
    95 %, 3 mm short). Where only one side lies on the rim (light_grey 1011's rect: its
    median edge is crisp, its softest eighth 7x the marker's), that stretch decides, and its
    width is the error bar. Every other object of the scene keeps its crisp outline
    unflagged."""
    truth, m = _measured(seed, category)
    objs = [t for t in truth.objects if not t.touches_border]
    for t, o, _ in match(objs, m.objects):
        assert o is not None and o.sigma_mm is not None
        assert ("soft_outline" in o.flags) is (t.name == name), t.name
        # and the annotated image's label says so
        assert ("(soft outline" in object_label(o, "mm")) is (t.name == name), t.name
        if t.name == name:
            assert any(w.startswith(f"object {o.id}'s outline is soft") for w in m.warnings)
            assert o.sigma_mm.width_mm > 1.0
    if seed in (40002, 1011):
        ((t, o, _),) = match([t for t in objs if t.name == name], m.objects)
        assert abs(o.width_mm - t.visible.width_mm) <= 1.96 * o.sigma_mm.width_mm


def test_the_softest_stretch_is_the_widest_edge_over_an_eighth_of_the_outline() -> None:
    """Crisp edges (0.8 px) with a soft quarter (4 px) read 4 px; a soft run of a sixteenth
    (under half the window) does not lift it; points without an edge count as the median."""
    n = 160
    widths = np.full(n, 0.8)
    widths[150:] = 4.0
    widths[:30] = 4.0  # a quarter of the outline, wrapping round its start
    assert seg.softest_stretch_px(widths, 1.5) == pytest.approx(4.0)
    short = np.full(n, 0.8)
    short[40:50] = 4.0
    assert seg.softest_stretch_px(short, 1.5) == pytest.approx(0.8)
    failed = np.full(n, 0.8)
    failed[60:100] = np.nan
    assert seg.softest_stretch_px(failed, 1.5) == pytest.approx(0.8)
    # an outline too faint to refine: every point the coarse outline's edge width
    assert seg.softest_stretch_px(np.full(n, 2.5), 1.5) == 2.5


@pytest.mark.parametrize("seed", range(6))
def test_the_largest_running_median_is_scipys_to_the_bit(seed: int) -> None:
    """max_running_median is SciPy's circular median filter's maximum, exactly, on random
    edge widths with ties and with windows from 3 values to more than the outline holds."""
    from scipy.ndimage import median_filter

    rng = np.random.default_rng(seed)
    for _ in range(200):
        n = int(rng.integers(8, 300))
        half = int(rng.integers(1, n // 2 + 1))
        v = rng.gamma(2.0, 0.6, n)
        if rng.random() < 0.5:  # coarse steps: many ties
            v = np.round(v * 2) / 2
        want = float(median_filter(v, size=2 * half + 1, mode="wrap").max())
        assert seg.max_running_median(v, half) == want


def test_an_outline_shorter_than_the_smoothing_kernel_is_smoothed_round_its_loop() -> None:
    """A small object on a coarse working copy has fewer outline points than the smoothing
    kernel is wide (this raised a broadcasting error with ``working_size_px=512``); each
    point is the kernel-weighted mean of its neighbours taken round the closed loop."""
    rng = np.random.default_rng(5)
    for n in (5, 6, 9, 40):
        pts = rng.normal(size=(n, 2))
        for sigma in (1.0, 4.5):
            r = int(np.ceil(3 * sigma))
            k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
            k /= k.sum()
            want = np.array(
                [sum(k[j + r] * pts[(i + j) % n] for j in range(-r, r + 1)) for i in range(n)]
            )
            np.testing.assert_allclose(seg._smooth_closed(pts, sigma), want, atol=1e-12)


def test_circular_runs_are_every_run_of_true_wrapping_round():
    from photoruler.segment import _circular_runs, _short_runs

    rng = np.random.default_rng(2)
    for _ in range(200):
        mask = rng.random(int(rng.integers(1, 25))) < rng.random()
        n = len(mask)
        runs = _circular_runs(mask)
        covered = np.zeros(n, bool)
        for start, length in runs:
            idx = (start + np.arange(length)) % n
            assert mask[idx].all() and not covered[idx].any()
            covered[idx] = True
            if length < n:  # a run is bounded by a False on either side
                assert not mask[(start - 1) % n] and not mask[(start + length) % n]
        assert np.array_equal(covered, mask)
        short = _short_runs(mask, 3)
        assert np.array_equal(
            short,
            mask
            & np.isin(np.arange(n), [i for s, k in runs if k <= 3 for i in (s + np.arange(k)) % n]),
        )


def _simulated_shift_per_sigma(lo: float, hi: float, gamma: float) -> float:
    """A step between encoded levels lo < hi, its light blurred by a unit Gaussian and then
    encoded with ``gamma``: how far its encoded halfway level lies on the dark side."""
    from scipy.special import ndtr

    x = np.linspace(-4.0, 4.0, 80001)
    light = lo**gamma + (hi**gamma - lo**gamma) * ndtr(x)
    encoded = light ** (1.0 / gamma)
    return float(-np.interp((lo + hi) / 2.0, encoded, x))


def test_the_tone_shift_of_an_edge_is_a_blurred_encoded_steps():
    """refine_outline's tone correction moves each edge by the marker's shift scaled by
    z(levels) / z(marker's levels): z is exactly what a blurred step encoded with gamma 2.2
    gives, and the ratio holds within 8 % for gamma 1.5 and 3 (the camera's own curve is
    not known, only the marker's shift)."""
    from photoruler.segment import _tone_shift_per_sigma

    marker = (0.1, 0.9)
    for lo, hi in [(0.1, 0.9), (0.3, 0.9), (0.6, 0.95), (0.05, 0.5)]:
        z = float(_tone_shift_per_sigma(np.array([lo]), np.array([hi]))[0])
        assert z == pytest.approx(_simulated_shift_per_sigma(lo, hi, 2.2), abs=1e-3)
        assert z > 0
        ratio = z / float(_tone_shift_per_sigma(np.array([marker[0]]), np.array([marker[1]]))[0])
        for gamma in (1.5, 3.0):
            true = _simulated_shift_per_sigma(lo, hi, gamma) / _simulated_shift_per_sigma(
                *marker, gamma
            )
            assert ratio == pytest.approx(true, rel=0.08)
    # the same edge seen the other way round (a light object on darker paper)
    assert _tone_shift_per_sigma(np.array([0.9]), np.array([0.3]))[0] == pytest.approx(
        _tone_shift_per_sigma(np.array([0.3]), np.array([0.9]))[0]
    )


def test_label_counts_are_bincounts() -> None:
    from photoruler.segment import _label_counts

    rng = np.random.default_rng(4)
    free = (rng.random((300, 400)) > 0.6).astype(np.uint8)
    n, labels = cv2.connectedComponents(free, connectivity=4)
    assert n > 1000
    assert np.array_equal(_label_counts(labels, n), np.bincount(labels.ravel(), minlength=n))
    one = np.zeros((5, 7), np.int32)  # a single region: no label but 0
    assert np.array_equal(_label_counts(one, 1), [35])
    wide = np.arange(70000, dtype=np.int32).reshape(280, 250)  # more labels than 16 bits
    assert np.array_equal(_label_counts(wide, 70000), np.ones(70000, np.int64))


def test_an_outline_with_gaps_is_flagged_and_its_interval_widened() -> None:
    """shadows 80003: a light-grey circle of noise texture, its texture as light as the
    paper along a quarter of its rim. No edge shows there; the outline is caught on the
    texture inside, and the circle read 9 % small with a ±0.5 mm interval, unflagged. Its
    refinement found an edge on fewer than 95 % of its profiles: it is flagged
    ``outline_gaps``, warned of, and its interval is three times as wide; the crisp objects
    beside it are not flagged, their intervals as they were."""
    from photoruler.config import OUTLINE_GAPS_MAX_FOUND

    truth, m = _measured(80003, "shadows")
    pairs = match([t for t in truth.objects if not t.touches_border], m.objects)
    assert all(o is not None for _, o, _ in pairs)
    for t, o, _ in pairs:
        assert o is not None and o.sigma_mm is not None
        if t.kind == "circle" and t.width_mm < 25.0:  # the textured one
            assert o.edge_found_fraction < OUTLINE_GAPS_MAX_FOUND
            assert "outline_gaps" in o.flags
            assert o.width_mm < 0.95 * t.width_mm  # the case at hand: it reads small
            assert 1.96 * o.sigma_mm.width_mm > 1.2  # was 0.5 mm
            assert object_dict(o)["edge_found_fraction"] == pytest.approx(
                o.edge_found_fraction, abs=1e-3
            )
            assert "gaps in outline" in object_label(o, "mm")
            assert any(
                w.startswith(f"object {o.id}'s outline shows no edge along") for w in m.warnings
            )
        else:
            assert o.edge_found_fraction >= OUTLINE_GAPS_MAX_FOUND, t.name
            assert "outline_gaps" not in o.flags
            assert 1.96 * o.sigma_mm.width_mm < 0.8, t.name


def test_an_object_region_refuses_an_edge_share_outside_0_to_1() -> None:
    from photoruler.types import ObjectRegion

    square = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    assert ObjectRegion(id=0, contour_px=square, edge_found_fraction=0.5).edge_found_fraction == 0.5
    with pytest.raises(photoruler.ConfigError, match="edge_found_fraction"):
        ObjectRegion(id=0, contour_px=square, edge_found_fraction=1.5)
