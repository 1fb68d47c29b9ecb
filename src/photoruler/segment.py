"""Stage 4, segment: find the objects lying on a homogeneous background (paper, a plain table).

Convention: points (x, y) in pixels of the loaded image, integer = pixel centre.

Method (see the README's "How it works"):
1. On a working copy (long side ``working_size_px``) take the log of each colour channel, so
   that an illumination change (uneven light, a shadow) is an additive offset and an edge's
   strength is its *relative* contrast, the same in bright and dim parts of the sheet.
2. Canny with hysteresis on the strongest channel's gradient. Object edges are steps, only
   as wide as the lens blur; a soft shadow's penumbra spreads the same darkening over
   millimetres. A dark contact shadow can still pass the thresholds, and hysteresis then traces
   its rim from the object's corners: the band between rim and object would read as object.
   So an edge pixel whose gradient hardly exceeds the gradient averaged over a box a few
   pixels wide is soft; a run of them with the paper on its bright side and a narrow band on
   its dark side is a shadow's rim and is dropped (and put back if that lets the paper flood
   a wide region: a light object whose own outline fades against its shadow).
   Where print meets an outline, the stronger print edge wins the non-maximum suppression and
   the outline stays open: loose chain ends facing each other across a gap that lies on a sharp
   step all the way are joined, and so is an end to the chain just ahead of it (print met at a
   slant, whose closed chain has no end facing the gap).
3. The regions between edges are labelled; the ones around the reference marker's white
   quiet zone are paper, and a smooth illumination model fitted to them classifies every
   other region as paper (a region cut off by an object) or not. Shadows sit inside paper
   regions (no edge separates them from lit paper) and so never swell an object.
   An object nearly as bright as the paper beside it (in a shadow, or with light texture
   reaching its outline) has no edge along part of its outline, and the paper floods it. Around
   blobs of paper pixels that are not paper-coloured, Canny runs again on the step excess, with
   thresholds above the paper's noise; a group of chains covering most of its convex hull is
   closed along the hull; the wide, not paper-coloured regions so cut out of the paper are
   objects, if their faint outline is a step all round (one fading into the object's own
   penumbra cannot be placed by the refinement). An object whose edge is too blurred for
   that, but whose hue differs from the paper's, is found by its hue: a shadow darkens the
   paper's colours alike, so the chroma (log colour less its channels' mean) is the paper's
   through the whole penumbra, and a wide piece whose chroma stands out of the noise is not
   paper.
4. Objects are the non-paper parts inside the sheet (the convex hull of the paper), minus
   the markers (a blob of the paper that is not paper-coloured and is held off it by an edge
   nearly all round is no paper: an object flooded through a short gap no chain end faces), with their holes filled where a hole's rim lies on one object only (a
   paper-coloured patch of an object's texture beside its outline is held off the paper by
   nothing but the outline's edge band, which the opening that removes thin bands would
   cut: a bay in the object); specks are dropped by a minimum area in mm² on the plane (of the coarse and
   of the refined outline: the coarse one carries the edge band). Two objects a few pixels
   apart are joined by their edge bands: where the join is a short neck of paper-coloured
   band, they are cut apart.
5. Each object's outline is refined at full resolution: along the outline's normal, the
   outermost 50 % crossing between the paper level and the object level, sub-pixel. Runs of
   points that jumped outwards from their neighbours (noise or a penumbra's rise beside a
   low-contrast edge) are dropped and filled from the neighbours. An outline with an edge at
   under a quarter of its points (a faint one) keeps its coarse outline, a working px in.
   The refined outline is refined once more along its own normals, which follow the edge
   where the coarse outline's did not; a small loop it makes (a few points run out onto a
   shadow's noise and back, crossing the outline) is cut off at the crossing. How much of
   it lies at the sheet's edge, where the paper meets the table, is measured (an object
   lying across the edge onto a table of its own colour is cut off there, and flagged).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, fields
from statistics import NormalDist

import cv2
import numpy as np

from .geometry import outward_normals
from .imaging import Pyramid, as_pyramid
from .types import EdgeResponse, FloatArray, ObjectRegion, Plane, apply_homography

CANNY_HIGH = 0.15  # Sobel-of-log-intensity units: 8 x relative contrast per pixel
CANNY_LOW = 0.07
MIN_OUTLINE_EDGE = 0.75 * CANNY_HIGH  # median edge strength along a real object's outline
PAPER_TOLERANCE = 0.065  # max |log colour - paper model| of a region that is still paper
_LOG_OFFSET = 4.0
_RIDGE = 1e-9  # keeps the paper model's normal equations regular (terms are O(1))
# An outline's end that turns round within a few px (a pen's tip, a leaf's point) is smoothed
# less in the second refinement pass (see refine_outline): where the outline turns between
# TIP_TURN_RAD[0] and [1] over +-TIP_HALF_POINTS points (each ~a working px apart; a
# rectangle's corner turns pi/2 there, a 4 px wide pen tip ~0.85 pi, a leaf's point ~0.7 pi),
# and the same number of points either side of it, its smoothing goes down to
# TIP_SMOOTH_FRACTION of OFFSET_SMOOTH_POINTS
TIP_HALF_POINTS = 4
TIP_TURN_RAD = (0.55 * np.pi, 0.72 * np.pi)
TIP_SMOOTH_FRACTION = 0.4
OFFSET_SMOOTH_POINTS = 1.5  # sigma of the outline smoothing, in points (~1 working px apart)
_PROFILE_INTERP = cv2.INTER_LINEAR
_GAP = 5  # px: edge gaps this wide are closed before the regions are labelled
LINK_GAP_PX = 14.0  # working px: loose chain ends this close may be joined by a line
LINK_MIN_STEP_FRACTION = 0.9  # of the points on such a line that must lie on a sharp step
LINK_CHAIN_GAP_PX = 8.0  # working px: a loose end this close ahead of another chain may join it
_NEAR = 4  # points: a corner within this many points keeps its shape (no shrink correction)
_FAR = 10  # points: straight stretches this far from any corner are smoothed harder
STRONG_SMOOTH_MIN_RADIUS_WORKING_PX = 24.0  # ... where no turn is tighter (full at 2x this)
SOFT_STRETCH_FRACTION = 0.125  # of an outline's points: its softest stretch is judged too
# refined points further out than this (working px) from the median of their +-WILD_HALF_POINTS
# neighbours are wild (a corner rounded by the coarse mask stands out less than a pixel)
WILD_OFFSET_WORKING_PX = 1.5
WILD_HALF_POINTS = 5
_ROWAVG = True  # average neighbouring profiles before looking for the edge
_LOW_CONTRAST_FRACTION = 0.3  # of the outline's median contrast: a profile crossed no edge
_LOW_CONTRAST_MAX_POINTS = 24  # in a run at most this long (~1 working px apart): a blob's flank
_PEAK_FRACTION = 0.4  # gradient peaks weaker than this fraction of the strongest are not edges
# A soft shadow's penumbra (millimetres wide) keeps its gradient when it is averaged over a
# box this wide (working px); a step blurred by the lens (~1 px) keeps under half of it.
SOFT_BOX_PX = 9
# An edge pixel is a step when its fine-scale gradient exceeds the box-averaged one by this
# much (Sobel-of-log units). The excess, unlike the ratio, is blind to a smooth ramp added to
# the step (an object's edge at the foot of its own shadow, shading beside its outline).
SOFT_EXCESS = 0.5 * CANNY_LOW
# a contact shadow's band between its soft rim and the object: its offset (1-3 mm, more for
# a taller object) plus the penumbra; regions at most this half-width (mm on the plane) qualify
SHADOW_BAND_HALF_WIDTH_MM = 3.0
# the strip along the sheet's edge, working px: beyond the sheet mask (which lies 4 px within
# the paper's hull, see _sheet, so the paper's own edge is 4-5 px out) and within it (see
# _sheet_edge_strip: an outline lying there is flagged sheet_edge)
SHEET_EDGE_STRIP_OUT_PX = 7
SHEET_EDGE_STRIP_IN_PX = 2
PENUMBRA_SIDE_PX = 3  # working px: where the regions on either side of a soft run are read
RIM_RESTORE_PX = 9  # working px: rims this close to a region the paper flooded are put back
PENUMBRA_RIM_FRACTION = 0.5  # of a soft run's pixels that must look like a rim for it to go
SOFT_MIN_RUN_PX = 8  # soft runs shorter than this (working px) stay: an outline must not open
# The coarse outline includes the edge band, so it lies about a working px outside the edge
# (refined points: median 1.0 working px inside it, on all categories of the benchmark; only a
# thick object's walls or a corner lie further out). A refined edge found more than this many
# working px beyond the coarse outline must be a clear step, climbing OUTER_MIN_RISE_FRACTION
# of the object/paper contrast within its window: a light object in its own shadow has hardly
# any step on that side, and noise on the penumbra's rise beyond it would otherwise win the
# outermost-peak rule (the outline swelled by up to 9 px there).
OUTER_FREE_WORKING_PX = 0.5
OUTER_MIN_RISE_FRACTION = 0.5
# An outline with an edge found at fewer than this fraction of its points (an object nearly as
# bright as the paper beside it, found by its faint outline) is not refined: the coarse outline
# is moved in by COARSE_INSET_WORKING_PX, the edge band's usual width (see above)
REFINE_MIN_GOOD_FRACTION = 0.25
# A faint outline whose edge points follow noise is good only to about a working px too (its
# edge width is set so, see COARSE_EDGE_WIDTH_WORKING_PX, and it is flagged soft): its median
# contrast under FAINT_EDGE_MAX_CONTRAST (log units: ~13 % against the paper) and its points
# scattered about their neighbours by more than FAINT_EDGE_MIN_SCATTER of the edge's own
# width; its refined points stand, as good as the coarse outline's on the whole. A light-grey
# box beside its own shadow (shadows 50009, 1012: its edge 13-15 levels above the paper, its
# points' scatter 0.3 of the edge's width) has a refined outline wobbling by a few px: +8-10 %
# wide, 9-10 standard errors out, no flag before. Contrasty outlines can scatter as much at
# corners and on small objects, with their edges right: hence the contrast limit.
FAINT_EDGE_MAX_CONTRAST = 0.13
FAINT_EDGE_MIN_SCATTER = 0.19
COARSE_INSET_WORKING_PX = 1.0
# Such an outline is good to about a working px, not to a fraction of the edge's blur: the edge
# width it is given makes the uncertainty stage (an edge located to 0.4 of its width) read it so
# (shadows seed 1011's circle, 0.47 mm long, had a 1-sigma of 0.18 mm with the blur's width)
COARSE_EDGE_WIDTH_WORKING_PX = 2.5
# Two objects a few working px apart are joined by their edge bands (the gap closing and the
# band's width fill the paper between them). They are cut apart where the join is a neck (the
# paper-coloured band pixels and one px more) no longer than this fraction of the narrower
# piece's width, as where a corner touches a pen's end; a cut across one object (a light stripe
# of its texture) is as long as the object is wide there, and stays.
NECK_MAX_WIDTH_FRACTION = 0.5
# ... or this fraction where the pieces differ in colour by more than this many tolerances
# (clutter 10006 at 12 MP: a light-grey polygon and a green rect 4 working px apart, joined
# over 9 px, 0.69 of the rect's width); a stripe across one object has its colour both sides
NECK_DISTINCT_WIDTH_FRACTION = 0.8
NECK_DISTINCT_COLOUR_TOL_MULT = 3.0
NECK_GAP_TOL_MULT = 2.0  # the gap between two objects is darkened by their blur and shadows
NECK_PAPER_MARGIN_PX = 6  # working px: the paper a part's gap is compared with lies this near
# A paper-coloured patch of an object's texture beside its outline is a hole in the object,
# held off the paper only by the outline's edge band, which the opening may cut: holes (a gap
# of up to 2 px in their rim closed) of at most this fraction of the area inside their
# object's outer boundary are filled, where their rim lies on one object only (parts under
# the second fraction of the largest one on it are bits of the rim the opening left)
HOLE_FILL_FRACTION = 0.25
HOLE_RIM_OTHER_FRACTION = 0.1
# the object mask's opening (thin bands and spurs go) and the closing of holes' rims before it
_DISC_5 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
# A light object whose texture is stripes (light_grey 30004: a striped circle), where the light
# stripes are as bright as the (shadowed) paper, falls apart into parallel strips of its dark
# stripes. At least this many strips, each this elongated, parallel to within this angle, of
# one colour, with gaps at most this many times a strip's width, and gaps darker or lighter
# than the paper around them by at least this fraction of the tolerance, are one object: the
# gaps across the strips are closed.
STRIPE_MIN_PIECES = 3
STRIPE_MIN_ELONGATION = 3.0
STRIPE_MAX_ANGLE_DEG = 8.0
STRIPE_MAX_GAP_WIDTHS = 3.0
STRIPE_MIN_GAP_OFFSET = 0.5
# Faint outlines: an object as bright as the (shadowed) paper around it has too little contrast
# for CANNY_LOW along much of its outline (or its light texture meets the paper), and the paper
# floods it. Near the paper, Canny runs a second time on the step excess (the gradient less its
# box average, as for SOFT_EXCESS): a step keeps most of its gradient there, a penumbra or
# shading none. Sobel-of-log units: the thresholds (hysteresis, high and low)...
FAINT_HIGH = 0.04
FAINT_LOW = 0.018
# ... or, where the photo is noisier, this many times the paper's step excess at this
# percentile (plain paper: 0.008-0.026 on the benchmark's photos)
FAINT_NOISE_MULT = 3.0
FAINT_NOISE_PERCENTILE = 90
# working px around a blob of not paper-coloured pixels (and half its size) that its outline
# is looked for in
FAINT_BOX_PAD_PX = 24
# a group of edge chains (old and faint, within HULL_GROUP_PX working px of each other) is looked
# at when it holds this many faint edge px off the old edges
FAINT_MIN_FRESH_PX = 10
HULL_GROUP_PX = 9
# the group's convex hull closes its outline when the edges lie within 2 px of at least this
# fraction of the hull's outline, and no uncovered stretch is longer than HULL_MAX_GAP of it (a
# sheet's edge or a scatter of noise chains leaves long stretches open)
HULL_MIN_COVER = 0.6
HULL_MAX_GAP = 0.15
HULL_BRIDGE_OVERLAP_PX = 3  # hull samples (~px) of covered outline a bridge takes in either side
# An outline its own hull nearly all round (the edges lie on this fraction of it: a convex
# object) encloses its hull: where no region inside counts alone, the hull is judged as a
# whole, as the object's own texture may cut its inside into regions too narrow to count
# alone (tilt_mid 40016: a light circle's noise blobs)
HULL_WHOLE_MIN_COVER = 0.9
LOOP_MAX_POINTS = 24  # outline points: a loop of the refined outline this short is cut off
LOOP_MIN_TURN_RAD = 1.5 * np.pi  # ... where the outline turns at least this much within it
# A blob of the paper that is not paper-coloured, held off the paper by an edge along this
# fraction of its rim or more, is an object the paper flooded through a short gap (see
# _leaked_objects); a shadow's rim is its soft penumbra
LEAK_MIN_RIM_ON_EDGE = 0.9
# of the hull's inside (and of a region it cuts out) that must have been paper: objects found
# already are left as they are
FAINT_MIN_OLD_PAPER = 0.5
# An object found by its faint outline alone must be a step all round, not a step beside a ramp:
# a step blurred by the lens keeps about this share of its gradient as step excess (0.57-0.62 on
# the benchmark's objects; noise raises it on a faint outline, 0.8), less where a light object's
# edge fades into its own shadow's penumbra (0.5). There the penumbra's rise beside the edge is
# larger than the edge's own step, the refinement cannot place the edge, and the object would be
# measured up to 14 % wide (shadows seed 30019's pen): it stays lost
FAINT_MIN_STEP_SHARE = 0.6
# an object as bright as its own shadow beside it, its edge too blurred to pass for a step,
# still differs from the paper in hue: a shadow darkens the paper's colours alike, so the log
# colour less its channels' mean (the chroma) stays the paper's through the whole penumbra
HUE_BOX_PX = 7  # working px: the chroma is averaged over this box (its noise falls 7x)
HUE_NOISE_MULT = 5.0  # a hue must stand this many times the lit paper's median chroma out
HUE_MIN = 0.008  # and at least this far (log units: a 0.8 % shift between channels)
# a piece whose rim is more than HUE_BLEED_RIM not paper, and that not paper HUE_BLEED_RATIO
# times as strongly hued as the piece, is chroma bled from its neighbours
HUE_BLEED_RIM = 0.2
HUE_BLEED_RATIO = 3.0
# an orthonormal basis of the plane of zero channel mean (the chroma of a log colour)
_CHROMA_BASIS = np.array(
    [
        [1.0 / np.sqrt(2.0), 0.0, -1.0 / np.sqrt(2.0)],
        [1.0 / np.sqrt(6.0), -2.0 / np.sqrt(6.0), 1.0 / np.sqrt(6.0)],
    ],
    dtype=np.float32,
)
_RING = np.ones((3, 3), np.uint8)  # a pixel all round
# the 8 neighbours as bits, clockwise from the top left (filter2D correlates: no flip), and
# per 8-bit code whether the set bits are one contiguous arc of 1 to 3 positions (a chain end)
_RING_BITS = np.array([[1, 2, 4], [128, 0, 8], [64, 32, 16]], np.float32)
_END_CODES = np.zeros(256, np.uint8)  # the 24 arcs' codes, set once (10 ms as a 256 x 24 scan)
_END_CODES[[sum(1 << ((s + k) % 8) for k in range(n)) for s in range(8) for n in (1, 2, 3)]] = 1
_EDGE_SHIFT_CORNER = 0.15  # marker_edge_response's shift leaves out this much of a side
# at each corner (where the outline rounds the corner)
_TONE_GAMMA = 2.2  # the tone curve refine_outline's tone correction scales contrast by
_TONE_MAX_WIDTH_RATIO = 2.0  # ... and an outline's edge width to the marker's, at most
_INV_NORMAL_CDF = np.frompyfunc(NormalDist().inv_cdf, 1, 1)
_EDGE_WIDTH_MARKERS = 4  # marker_edge_width_px measures at most this many markers,
_EDGE_WIDTH_POINTS = 256  # at this many points at most each


@dataclass(frozen=True, slots=True)
class SegmentDebug:
    """Intermediate images of a segmentation, for --debug and tests."""

    scale: float
    edges: np.ndarray
    paper: np.ndarray
    objects: np.ndarray


_LOG_LUT = np.log(np.arange(256, dtype=np.float32) + _LOG_OFFSET).astype(np.float32)


def _log_image(img: np.ndarray) -> np.ndarray:
    if img.dtype == np.uint8:  # a table lookup: exact, and 3x faster than np.log
        return np.asarray(cv2.LUT(img, _LOG_LUT))
    return np.log(img.astype(np.float32) + _LOG_OFFSET)


def _nonzero_yx(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ys, xs) of a 2-D mask's nonzero pixels in row-major order, as np.nonzero gives them
    (OpenCV's findNonZero is ~20x faster on a working-size image)."""
    m = mask.view(np.uint8) if mask.dtype == bool else (mask != 0).view(np.uint8)
    pts = cv2.findNonZero(np.ascontiguousarray(m))
    if pts is None:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    pts = pts.reshape(-1, 2)
    return pts[:, 1].astype(np.intp), pts[:, 0].astype(np.intp)


def _gradients(
    logimg: np.ndarray, *, from_8bit: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """dx, dy (int16, x1000) of the channel with the largest gradient, that magnitude, and
    the float gradients themselves (``from_8bit``: ``logimg`` is the log of 8-bit levels)."""
    # plane by plane into reused buffers (fresh working-size arrays cost page faults), the
    # strongest channel picked with OpenCV's masked copies: numpy's where() over interleaved
    # channels took most of this stage's time
    c = 1 if logimg.ndim == 2 else logimg.shape[2]
    h, w = logimg.shape[:2]
    # one block for the nine planes: NumPy asks for huge pages on blocks of 4 MB and more,
    # a working-size plane alone (3 MB) would fault in 4 kB pages, ~750 faults each
    plane, b1, b2, x, y, m, gx, gy, mag = np.empty((9, h, w), np.float32)
    sel = np.empty((h, w), bool)
    # the channels blurred in one pass over the interleaved image, the same numbers as plane
    # by plane, then split into the block's first three planes (no channel extracted first)
    if c == 1:
        blurred = [cv2.GaussianBlur(logimg, (0, 0), 1.0, dst=plane)]
    else:
        blurred = list(cv2.split(cv2.GaussianBlur(logimg, (0, 0), 1.0), [plane, b1, b2]))
    for k in range(c):
        sm = blurred[k]
        if k == 0:
            cv2.Sobel(sm, cv2.CV_32F, 1, 0, dst=gx, ksize=3)
            cv2.Sobel(sm, cv2.CV_32F, 0, 1, dst=gy, ksize=3)
            cv2.magnitude(gx, gy, magnitude=mag)
            continue
        cv2.Sobel(sm, cv2.CV_32F, 1, 0, dst=x, ksize=3)
        cv2.Sobel(sm, cv2.CV_32F, 0, 1, dst=y, ksize=3)
        cv2.magnitude(x, y, magnitude=m)
        np.greater(m, mag, out=sel)
        cv2.copyTo(x, sel.view(np.uint8), gx)
        cv2.copyTo(y, sel.view(np.uint8), gy)
        cv2.max(mag, m, dst=mag)
    # the int16 copies for Canny through the spent planes, not fresh temporaries; the log of
    # 8-bit levels spans 5.6 - 1.4 (see _LOG_OFFSET), and a 3x3 Sobel is at most 4x that:
    # 16700 at x1000, no clipping needed
    # (the blurred planes are spent)
    np.multiply(gx, 1000.0, out=plane)
    np.multiply(gy, 1000.0, out=b1)
    if not from_8bit:
        np.clip(plane, -32767, 32767, out=plane)
        np.clip(b1, -32767, 32767, out=b1)
    dx, dy = plane.astype(np.int16), b1.astype(np.int16)
    return dx, dy, mag, gx, gy


def _soft_edges(
    edges: np.ndarray, gx: np.ndarray, gy: np.ndarray, mag: np.ndarray, where: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The runs of edge pixels that are soft ramps (a penumbra), not blurred steps, as labels
    (0: none), the mask of all pixels on a sharp, strong step (for bridging gaps), and every
    pixel's step excess (its gradient less the box-averaged one).

    The gradient averaged over a box of ``SOFT_BOX_PX`` (the gradient at a coarser scale) keeps
    nearly all of a ramp's fine-scale gradient when the ramp is wider than the box, but only a
    fraction of a step's, whose gradient is concentrated within the lens blur. Only edge
    pixels inside ``where`` are judged.
    """
    bx, by, excess = np.empty((3, *gx.shape), np.float32)  # one block: see _gradients
    cv2.blur(gx, (SOFT_BOX_PX, SOFT_BOX_PX), dst=bx)
    cv2.blur(gy, (SOFT_BOX_PX, SOFT_BOX_PX), dst=by)
    cv2.magnitude(bx, by, magnitude=excess)
    np.subtract(mag, excess, out=excess)
    sharp = (mag >= CANNY_HIGH) & (excess >= SOFT_EXCESS)
    runs = np.zeros(edges.shape, np.int32)
    ys, xs = _nonzero_yx((edges > 0) & where)
    soft = excess[ys, xs] < SOFT_EXCESS
    ys, xs = ys[soft], xs[soft]
    if len(xs) == 0:
        return runs, sharp, excess
    # a penumbra is soft all along; a few soft pixels in a chain are noise or a corner. Runs
    # are counted with their neighbours a pixel apart (noise breaks a penumbra's run), on the
    # soft pixels' bounding box only
    y0, x0 = max(0, int(ys.min()) - 2), max(0, int(xs.min()) - 2)
    sub = np.zeros((int(ys.max()) + 3 - y0, int(xs.max()) + 3 - x0), np.uint8)
    sy, sx = ys - y0, xs - x0
    sub[sy, sx] = 1
    n, lab = cv2.connectedComponents(cv2.dilate(sub, np.ones((3, 3), np.uint8)), connectivity=8)
    run_id = lab[sy, sx]
    long_run = np.bincount(run_id, minlength=n) >= SOFT_MIN_RUN_PX
    long_run[0] = False
    keep = long_run[run_id]
    runs[ys[keep], xs[keep]] = run_id[keep]
    return runs, sharp, excess


def _regions(edges: np.ndarray) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """Label the regions between the edges: (count, labels, areas in px, edge band)."""
    # close small gaps in the edge chains (an object's outline must not leak into the paper
    # where its contrast dips for a few pixels), then give the lines some width
    closed = cv2.morphologyEx(
        edges, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (_GAP, _GAP))
    )
    band = cv2.dilate(closed, np.ones((3, 3), np.uint8))
    free = (band == 0).view(np.uint8)  # 1 off the band (a bool image, read as bytes)
    n_lab, labels = cv2.connectedComponents(free, connectivity=4)
    return n_lab, labels, _label_counts(labels, n_lab), band


def _label_counts(labels: np.ndarray, n_lab: int) -> np.ndarray:
    """Pixels per label (int64, ``n_lab`` of them), as ``np.bincount`` counts them.

    connectedComponentsWithStats' bounding boxes cost 3x the labelling, and bincount as much
    as the labelling: OpenCV's histogram of the labels as 16-bit levels takes half that,
    exact while every count fits float32's 24 bits.
    """
    if n_lab > 1 << 16 or labels.size >= 1 << 24:
        return np.bincount(labels.ravel(), minlength=n_lab)
    hist = cv2.calcHist([labels.astype(np.uint16)], [0], None, [n_lab], [0, n_lab])
    return hist.ravel().astype(np.int64)


def _penumbra_runs(
    runs: np.ndarray,
    labels: np.ndarray,
    wide: np.ndarray,
    paper_side: np.ndarray,
    gx: np.ndarray,
    gy: np.ndarray,
    mag: np.ndarray,
) -> np.ndarray:
    """Mask of the soft runs that are the outer rim of a contact shadow (``wide``: per region
    of ``labels``, whether it is wider than a shadow's band, see ``_wide_regions``).

    Such a rim has the paper (``paper_side``: per region) on its bright side and, on its dark
    side, the band it encloses with the object's outline: no wider than the shadow's offset
    plus its penumbra, often so narrow that the two edges' bands merge. The rim must go, or the band reads as part of the
    object. Other soft runs stay: shading inside an object (its regions keep a light patch at
    the outline from flooding the whole object) and a light object's outline against its own
    shadow, where the contrast fades (removing it would open the object to the paper).
    """
    ys, xs = _nonzero_yx(runs)
    if len(xs) == 0:
        return np.zeros(runs.shape, bool)
    narrow = ~wide
    narrow[0] = True  # another edge's band right beside the run
    h, w = runs.shape
    nx = gx[ys, xs] / np.maximum(mag[ys, xs], 1e-9)  # towards the brighter side
    ny = gy[ys, xs] / np.maximum(mag[ys, xs], 1e-9)

    def side(d: float) -> tuple[np.ndarray, np.ndarray]:
        sx = np.clip(np.round(xs + d * nx).astype(int), 0, w - 1)
        sy = np.clip(np.round(ys + d * ny).astype(int), 0, h - 1)
        return sy, sx

    bright = side(PENUMBRA_SIDE_PX)
    dark = side(-PENUMBRA_SIDE_PX)
    # beyond the rim, a narrow band or the paper itself (where the band is open already)
    rim_px = paper_side[labels[bright]] & (narrow | paper_side)[labels[dark]]
    run_id = runs[ys, xs]
    votes = np.bincount(run_id, weights=rim_px.astype(np.float64))
    total = np.bincount(run_id).astype(np.float64)
    rim = votes >= PENUMBRA_RIM_FRACTION * np.maximum(total, 1)
    rim[0] = False
    return np.asarray(np.take(rim, runs))


def _region_means(labels: np.ndarray, diff: np.ndarray, n_lab: int) -> np.ndarray:
    """(n_lab, channels) mean of ``diff`` per region, from every other pixel each way."""
    lab_flat = labels[::2, ::2].ravel()
    resid = diff[::2, ::2].reshape(-1, diff.shape[2])
    counts = np.bincount(lab_flat, minlength=n_lab).astype(np.float64)
    counts[counts == 0] = 1
    return np.stack(
        [
            np.bincount(lab_flat, weights=resid[:, c], minlength=n_lab) / counts
            for c in range(resid.shape[1])
        ],
        axis=1,
    )


def _wide_regions(labels: np.ndarray, band: np.ndarray, n_lab: int, half_px: float) -> np.ndarray:
    """Per region: does it hold a disc of radius ``half_px`` clear of the edge band?"""
    depth = cv2.distanceTransform((band == 0).astype(np.uint8), cv2.DIST_L2, 3)
    return np.bincount(labels[depth > half_px], minlength=n_lab) > 0


def _flooded(
    first: tuple[int, np.ndarray, np.ndarray, np.ndarray],
    wide: np.ndarray,
    labels: np.ndarray,
    paper_labels: set[int],
    diff: np.ndarray,
    tol: float,
) -> np.ndarray:
    """Mask of the wide (``wide``: per region), not paper-coloured regions of the ``first``
    labelling that have become part of the paper in ``labels``."""
    n0, lab0, st0, _ = first
    coloured = np.max(np.abs(_region_means(lab0, diff, n0)), axis=1) >= tol
    now_paper = np.zeros(int(labels.max()) + 1, bool)
    now_paper[list(paper_labels)] = True
    area = np.maximum(st0, 1).astype(np.float64)
    in_paper = (
        np.bincount(lab0.ravel(), weights=np.take(now_paper, labels).ravel(), minlength=n0) / area
    )
    gone = wide & coloured & (in_paper > 0.5)  # mostly paper now
    gone[0] = False
    return np.asarray(np.take(gone, lab0))


def _small_holes(obj: np.ndarray) -> list[np.ndarray]:
    """The outlines (contours on the working copy) of the holes in ``obj`` (uint8 0/1), gaps
    of up to 2 px in their rims closed, that cover at most ``HOLE_FILL_FRACTION`` of the area
    inside their object's outer boundary: paper-coloured patches of an object's texture
    between its outline's band and the texture's own edges. The opening that follows would
    cut the thin band off and leave each a bay (light_grey 1010: a noise-textured circle read
    13 % narrow)."""
    closed = cv2.morphologyEx(obj, cv2.MORPH_CLOSE, _DISC_5)
    cnts, hier = cv2.findContours(closed, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if hier is None:
        return []
    parent = hier[0][:, 3]
    return [
        c
        for c, p in zip(cnts, parent, strict=True)
        if p >= 0 and cv2.contourArea(c) <= HOLE_FILL_FRACTION * cv2.contourArea(cnts[p])
    ]


def _fill_holes_within(obj: np.ndarray, holes: list[np.ndarray], min_px: int) -> np.ndarray:
    """``obj`` with each of the ``holes`` filled whose rim lies on one object only: a patch of
    paper enclosed by two objects nearly touching (cut apart at their neck) stays. Parts
    under ``min_px`` pixels or ``HOLE_RIM_OTHER_FRACTION`` of the largest part on the rim
    are no second object: the bits of a hole's rim that the opening left."""
    if not holes:
        return obj
    h, w = obj.shape
    _, lab, stats, _ = cv2.connectedComponentsWithStats(obj, connectivity=8)
    big = stats[:, cv2.CC_STAT_AREA] >= min_px
    big[0] = False
    out = obj.copy()
    for c in holes:
        x, y, bw, bh = cv2.boundingRect(c)
        x0, y0, x1, y1 = max(0, x - 2), max(0, y - 2), min(w, x + bw + 2), min(h, y + bh + 2)
        fill = np.zeros((y1 - y0, x1 - x0), np.uint8)
        cv2.drawContours(fill, [c], -1, 1, -1, offset=(-x0, -y0))
        ring = cv2.dilate(fill, np.ones((3, 3), np.uint8)) > fill
        on_rim = np.unique(lab[y0:y1, x0:x1][ring])
        area = np.where(big[on_rim], stats[on_rim, cv2.CC_STAT_AREA], 0)
        # one object on the rim (none: the opening took the whole rim, a band's loop)
        if area.max() > 0 and np.count_nonzero(area >= HOLE_RIM_OTHER_FRACTION * area.max()) == 1:
            out[y0:y1, x0:x1] |= fill
    return out


def _split_at_paper_necks(
    obj: np.ndarray,
    band: np.ndarray,
    diff: np.ndarray,
    tol: float,
    min_piece_px: int,
    paper: np.ndarray | None = None,
) -> np.ndarray:
    """The object mask with pieces joined only through a narrow neck of edge band that looks
    like paper cut apart.

    Paper-coloured: ``band`` pixels whose ``diff`` lies within ``tol``. Within each connected
    part of ``obj``, the pixels outside that band, less a pixel all round, form the cores. A
    part holding two or more cores of at least ``min_piece_px`` (pieces) is divided between
    them (every pixel goes to its nearest piece, and a 1-px line on each side of the border
    between two pieces is cleared) when the border is at most ``NECK_MAX_WIDTH_FRACTION`` of
    the narrowest piece's width (its minimum-area rectangle's short side), or at most
    ``NECK_DISTINCT_WIDTH_FRACTION`` of it where every piece has a colour of its own (two
    objects, not one crossed by a light stripe, whose colour is on both sides). Where that
    leaves the part whole, and ``paper`` is given, the band is judged once more, against the
    median of the ``paper`` around the part, within ``NECK_GAP_TOL_MULT * tol``; that cut is
    made only between pieces of colours of their own. Each part is looked at in its bounding
    box.
    """
    cnts, _ = cv2.findContours(obj, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    out = obj
    for c in cnts:
        x0, y0, bw, bh = cv2.boundingRect(c)
        if bw * bh < 2 * min_piece_px:
            continue
        in_part = np.zeros((bh, bw), np.uint8)
        cv2.drawContours(in_part, [c], -1, 1, -1, offset=(-x0, -y0))
        sl = np.s_[y0 : y0 + bh, x0 : x0 + bw]
        part = (in_part > 0) & (obj[sl] > 0)
        d = diff[sl]
        on_band = part & (band[sl] > 0)
        border, n_pieces = None, 2
        if paper is not None:
            # the model may be off by more than its tolerance under uneven light (clutter
            # 10006 at 12 MP: 0.08 beside a gap), and a gap is darkened by the blur and
            # shadows of the objects either side: judged against the paper around it, more
            # loosely, but cut only between pieces of colours of their own (a light blob of
            # one object's texture is as paper-coloured: tilt_steep 30000's circle, cut in two)
            level = _local_paper_level(paper, diff, x0, y0, bw, bh)
            if level is not None:
                loose = on_band & _within_all(d, NECK_GAP_TOL_MULT * tol, centre=level)
                border, n_pieces = _neck_border(part, loose, d, tol, min_piece_px, distinct=True)
                if n_pieces < 2 and np.all(np.abs(level) <= (NECK_GAP_TOL_MULT - 1.0) * tol):
                    # the strict band lies within the loose one, so its cores hold the
                    # loose ones: more pieces only where a run of band pixels three thick
                    # forms one (no different outline over 33 scenes, with or without this)
                    continue
        if border is None:
            # paper-coloured against the whole model, as the regions were judged
            strict = on_band & _within_all(d, tol)
            border, _ = _neck_border(part, strict, d, tol, min_piece_px, distinct=False)
        if border is not None:
            if out is obj:
                out = obj.copy()
            out[sl][border] = 0
    return out


def _neck_border(
    part: np.ndarray,
    cut: np.ndarray,
    d: np.ndarray,
    tol: float,
    min_piece_px: int,
    *,
    distinct: bool,
) -> tuple[np.ndarray | None, int]:
    """(The border to clear between the pieces of one part of the object mask (``part``)
    that the paper-coloured ``cut`` leaves, or None where it stays whole (see
    ``_split_at_paper_necks``); the number of pieces). ``distinct``: only between pieces of
    colours of their own (``d``: the diff over the part's box)."""
    ring = _RING
    # a pixel off: where the objects nearly touch, the blurred gap is not paper-coloured
    core = cv2.erode((part & ~cut).astype(np.uint8), ring)
    n_c, lab_c = cv2.connectedComponents(core, connectivity=8)
    if n_c < 3:
        return None, n_c - 1
    big = np.bincount(lab_c.ravel(), minlength=n_c) >= min_piece_px
    big[0] = False
    n_pieces = int(big.sum())
    if n_pieces < 2:
        return None, n_pieces
    pieces = big[lab_c]
    # every pixel of the part to its nearest big piece
    _, near = cv2.distanceTransformWithLabels(
        (~pieces).astype(np.uint8), cv2.DIST_L2, 3, labelType=cv2.DIST_LABEL_CCOMP
    )
    # a pixel next to one of another piece (outside the part counts as neither)
    lo = cv2.erode(np.where(part, near, n_c + 1).astype(np.float32), ring)
    hi = cv2.dilate(np.where(part, near, 0).astype(np.float32), ring)
    border = part & ((lo != near) | (hi != near))
    ids = np.unique(near[pieces])
    widths = [
        min(
            cv2.minAreaRect(
                np.stack(_nonzero_yx((near == k) & part)[::-1], axis=1).astype(np.float32)
            )[1]
        )
        for k in ids
    ]
    # the border is two pixels wide: its length is half its area
    neck = 0.5 * border.sum()
    if neck <= 0:
        return None, n_pieces
    limit = NECK_MAX_WIDTH_FRACTION
    if distinct or neck > limit * min(widths):
        colours = np.stack([np.median(d[(near == k) & pieces], axis=0) for k in ids])
        apart = np.max(np.abs(colours[:, None, :] - colours[None, :, :]), axis=2)
        np.fill_diagonal(apart, np.inf)
        if apart.min() > NECK_DISTINCT_COLOUR_TOL_MULT * tol:
            limit = NECK_DISTINCT_WIDTH_FRACTION
        elif distinct:
            return None, n_pieces
    return (border if neck <= limit * min(widths) else None), n_pieces


def _join_stripes(
    obj: np.ndarray, diff: np.ndarray, paper: np.ndarray, tol: float, min_piece_px: int
) -> np.ndarray:
    """The object mask with groups of parallel strips (one light object's dark stripes, its
    light ones read as paper) joined into one: the gaps are closed across the strips.

    A group: at least ``STRIPE_MIN_PIECES`` pieces of ``obj`` of ``min_piece_px`` or more,
    each a strip (its minimum-area rectangle ``STRIPE_MIN_ELONGATION`` times longer than
    wide), chained by neighbours that run parallel (within ``STRIPE_MAX_ANGLE_DEG``), overlap
    along their length, lie at most ``STRIPE_MAX_GAP_WIDTHS`` strip widths apart and have
    one colour (their median ``diff`` within ``tol``); and whose gaps, once closed, are not
    paper-coloured (their median ``diff`` off the paper's around by at least
    ``STRIPE_MIN_GAP_OFFSET`` of ``tol``). Two objects side by side have the paper between them.
    The group is closed across its strips, and widened across them by its widest gap each
    side (the light stripe past the last dark one).
    """
    cnts, _ = cv2.findContours(obj, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    # the pieces' shapes from their outlines (cheap), their colours only for the strips
    shapes = []  # (piece, centre, unit direction, length, width)
    for k, c in enumerate(cnts):
        if len(c) < 4 or cv2.contourArea(c) < min_piece_px:
            continue
        (cx, cy), (a, b), ang = cv2.minAreaRect(c)
        length, width = max(a, b), max(min(a, b), 1.0)
        if length < STRIPE_MIN_ELONGATION * width:
            continue
        t = np.radians(ang if a >= b else ang + 90.0)
        shapes.append((k, np.array([cx, cy]), np.array([np.cos(t), np.sin(t)]), length, width))
    if len(shapes) < STRIPE_MIN_PIECES:
        return obj
    strips = []  # (piece, centre, unit direction, length, width, colour)
    for k, *shape in shapes:
        x0, y0, bw, bh = cv2.boundingRect(cnts[k])
        inside = np.zeros((bh, bw), np.uint8)
        cv2.drawContours(inside, cnts, k, 1, -1, offset=(-x0, -y0))
        ys, xs = _nonzero_yx(inside)
        colour = np.median(diff[ys[::3] + y0, xs[::3] + x0], axis=0)  # every third: ample
        strips.append((k, *shape, colour))
    m = len(strips)
    link = np.zeros((m, m), bool)
    cos_max = np.cos(np.radians(STRIPE_MAX_ANGLE_DEG))
    for i in range(m):
        _, ci, ui, li, wi, coli = strips[i]
        for j in range(i + 1, m):
            _, cj, uj, lj, wj, colj = strips[j]
            if abs(float(ui @ uj)) < cos_max or np.max(np.abs(coli - colj)) > tol:
                continue
            off = cj - ci
            across = abs(float(off @ np.array([-ui[1], ui[0]])))
            along = abs(float(off @ ui))
            gap = across - 0.5 * (wi + wj)
            if gap > STRIPE_MAX_GAP_WIDTHS * max(wi, wj) or along > 0.5 * (li + lj):
                continue
            link[i, j] = link[j, i] = True
    n_g, group = _graph_groups(link)
    out = obj
    for g in range(n_g):
        members = np.nonzero(group == g)[0]
        if len(members) < STRIPE_MIN_PIECES:
            continue
        u = strips[members[0]][2]
        normal = np.array([-u[1], u[0]])
        order = sorted(members, key=lambda i: float(strips[i][1] @ normal))
        offs = np.array([float(strips[i][1] @ normal) for i in order])
        half_w = 0.5 * np.array([strips[i][4] for i in order])
        gap_px = float(np.max(np.diff(offs) - half_w[1:] - half_w[:-1])) + 2.0
        if gap_px < 3.0:
            continue
        size = int(np.ceil(gap_px)) | 1
        kernel = np.zeros((size, size), np.uint8)
        half = 0.5 * (size - 1)
        cv2.line(
            kernel,
            (round(half - half * normal[0]), round(half - half * normal[1])),
            (round(half + half * normal[0]), round(half + half * normal[1])),
            1,
        )
        mine = np.zeros(obj.shape, np.uint8)
        for i in members.tolist():
            cv2.drawContours(mine, cnts, strips[i][0], 1, -1)
        x0, y0, bw, bh = cv2.boundingRect(mine)
        pad = size
        ya, yb = max(0, y0 - pad), min(obj.shape[0], y0 + bh + pad)
        xa, xb = max(0, x0 - pad), min(obj.shape[1], x0 + bw + pad)
        sl = np.s_[ya:yb, xa:xb]
        closed = cv2.morphologyEx(mine[sl], cv2.MORPH_CLOSE, kernel)
        # and a gap wider each side: past the last dark stripe lies a light one (up to
        # the object's edge, which the refinement finds)
        closed = cv2.dilate(closed, kernel)
        gaps = (closed > 0) & (obj[sl] == 0)
        if not gaps.any():
            continue
        level = _local_paper_level(paper, diff, xa, ya, xb - xa, yb - ya)
        if level is None:
            continue
        offset = np.max(np.abs(np.median(diff[sl][gaps], axis=0) - level))
        if offset < STRIPE_MIN_GAP_OFFSET * tol:
            continue
        if out is obj:
            out = obj.copy()
        out[sl][gaps] = 1
    return out


def _graph_groups(link: np.ndarray) -> tuple[int, np.ndarray]:
    """Connected components of the graph whose adjacency matrix is ``link``."""
    from scipy.sparse.csgraph import connected_components

    n_g, group = connected_components(link, directed=False)
    return int(n_g), np.asarray(group)


def _local_paper_level(
    paper: np.ndarray, diff: np.ndarray, x0: int, y0: int, bw: int, bh: int
) -> np.ndarray | None:
    """Median ``diff`` (per channel) of the ``paper`` pixels in the box (x0, y0, bw, bh)
    grown by ``NECK_PAPER_MARGIN_PX``, from a grid of at most about 4096 of its pixels (every
    other one each way, or sparser); None where fewer than 25 of those are paper."""
    h, w = paper.shape
    m = NECK_PAPER_MARGIN_PX
    ya, yb = max(0, y0 - m), min(h, y0 + bh + m)
    xa, xb = max(0, x0 - m), min(w, x0 + bw + m)
    k = max(2, math.isqrt((yb - ya) * (xb - xa) // 4096))
    sl = np.s_[ya:yb:k, xa:xb:k]
    ys, xs = _nonzero_yx(paper[sl])
    if len(ys) < 25:
        return None
    return np.asarray(np.median(diff[sl][ys, xs], axis=0), np.float32)


@dataclass(frozen=True, slots=True)
class _Planes:
    """The working-size planes the faint-outline search reads (or crops of them)."""

    edges: np.ndarray  # uint8 Canny edges
    excess: np.ndarray  # step excess (see _soft_edges)
    gx: np.ndarray
    gy: np.ndarray
    mag: np.ndarray
    paper: np.ndarray  # bool: paper so far
    diff: np.ndarray  # (h, w, c) log colour less the paper model

    def crop(self, sl: tuple[slice, slice]) -> _Planes:
        return _Planes(*(getattr(self, f.name)[sl] for f in fields(self)))


def _odd_boxes(paper: np.ndarray, diff: np.ndarray, tol: float, min_px: int) -> np.ndarray:
    """(K, 4) boxes (x0, y0, width, height) around the blobs of at least ``min_px`` pixels
    inside the paper that are not paper-coloured (an object the paper flooded is one, and
    so is a shadow): where ``_faint_objects`` and ``_hue_objects`` look, so that a photo with
    none costs a colour test and a labelling.

    At a quarter of the resolution (a sixteenth of the cost: the boxes are generous anyway).
    Each blob's box is grown by half its size (its light parts may reach the outline) and
    overlapping boxes are merged, so that an object's edge chains lie inside one box, clear of
    its border.
    """
    odd = (paper[::4, ::4] & ~_within_all(diff[::4, ::4], tol)).view(np.uint8)
    _, _, st, _ = cv2.connectedComponentsWithStats(odd, connectivity=8)
    boxes = np.zeros(odd.shape, np.uint8)
    for x0, y0, bw, bh, area in st[1:]:
        if 16 * area >= min_px:
            pad = FAINT_BOX_PAD_PX // 4 + max(bw, bh) // 2
            boxes[max(0, y0 - pad) : y0 + bh + pad, max(0, x0 - pad) : x0 + bw + pad] = 1
    _, _, st, _ = cv2.connectedComponentsWithStats(boxes, connectivity=4)
    return np.asarray(4 * st[1:, :4])


def _leaked_objects(
    paper: np.ndarray,
    band: np.ndarray,
    diff: np.ndarray,
    tol: float,
    min_px: int,
    wide_half_px: float,
    boxes: np.ndarray,
) -> np.ndarray:
    """Mask of the objects the paper flooded through a short gap in their outline: in the
    ``boxes`` of ``_odd_boxes``, the blobs of paper pixels that are not paper-coloured, wide
    (a disc of radius ``wide_half_px`` fits), clear of the box's border, whose rim lies on the
    edge ``band`` at ``LEAK_MIN_RIM_ON_EDGE`` of its pixels or more.

    Where print or a texture stripe crosses an object's outline, the outline between the
    strokes loses to their stronger edges and may stay open where no loose end faces the gap
    (``light_grey`` 60009: a light polygon with text over its edge, only the print measured,
    -63 %). The object is then a blob of its own colour inside the paper, held off it by its
    outline's edge nearly all round. A shadow in the paper is such a blob too, but its rim is
    its soft penumbra, no edge, but for the side along the object that casts it.
    """
    out = np.zeros(paper.shape, bool)
    for x0, y0, bw, bh in boxes:
        sl = np.s_[y0 : y0 + bh, x0 : x0 + bw]
        odd = (paper[sl] & ~_within_all(diff[sl], tol)).view(np.uint8)
        n, lab, st, _ = cv2.connectedComponentsWithStats(odd, connectivity=8)
        hh, ww = odd.shape
        for i in range(1, n):
            x, y, sw, sh, area = (int(v) for v in st[i])
            if area < min_px or x == 0 or y == 0 or x + sw == ww or y + sh == hh:
                continue
            # the blob in its box, a pixel all round: wide, and its rim on the edge band
            crop = np.s_[y - 1 : y + sh + 1, x - 1 : x + sw + 1]
            blob = (lab[crop] == i).view(np.uint8)
            if float(cv2.distanceTransform(blob, cv2.DIST_L2, 3).max()) <= wide_half_px:
                continue
            rim = (cv2.dilate(blob, _RING) > 0) & (blob == 0)
            on_band = np.count_nonzero(band[sl][crop][rim])
            if on_band >= LEAK_MIN_RIM_ON_EDGE * max(int(np.count_nonzero(rim)), 1):
                out[sl][crop] |= blob > 0
    return out


def _faint_objects(
    planes: _Planes,
    tol: float,
    seeds: np.ndarray,
    min_px: int,
    wide_half_px: float,
    boxes: np.ndarray,
) -> np.ndarray:
    """Mask of the objects the paper flooded through gaps in their faint outlines, searched
    in the ``boxes`` of ``_odd_boxes`` (see ``_faint_in_box``)."""
    paper, excess = planes.paper, planes.excess
    out = np.zeros(paper.shape, bool)
    if len(boxes) == 0:
        return out
    noise = float(np.percentile(excess[::4, ::4][paper[::4, ::4]], FAINT_NOISE_PERCENTILE))
    high = max(FAINT_HIGH, FAINT_NOISE_MULT * noise)
    for x0, y0, bw, bh in boxes:
        sl = np.s_[y0 : y0 + bh, x0 : x0 + bw]
        out[sl] |= _faint_in_box(planes.crop(sl), tol, seeds - [x0, y0], min_px, wide_half_px, high)
    return out


def _hue_objects(
    paper: np.ndarray,
    diff: np.ndarray,
    tol: float,
    seeds: np.ndarray,
    min_px: int,
    wide_half_px: float,
    boxes: np.ndarray,
) -> np.ndarray:
    """Mask of the objects the paper flooded that differ from it in hue (see ``HUE_MIN``):
    in each of the ``boxes``, the paper pixels whose chroma, averaged over ``HUE_BOX_PX``
    (found on a copy at half the resolution, then traced at full resolution around each piece
    by ``_hue_trace``), stands out of the lit paper's noise, in pieces of at least ``min_px``
    that hold a disc of radius ``wide_half_px`` (not the rim a coloured object's chroma blurs
    onto the paper beside it), clear of the box's border and of the markers' quiet zones."""
    out = np.zeros(paper.shape, bool)
    if diff.ndim < 3 or diff.shape[2] < 3:
        return out
    k = max(2, (HUE_BOX_PX + 1) // 2)
    for x0, y0, bw, bh in boxes:
        sl = np.s_[y0 : y0 + bh, x0 : x0 + bw]
        bh, bw = paper[sl].shape  # (a box may reach past the image's edge)
        if bw < 4 or bh < 4:
            continue
        # at half the resolution (2x2 means: a quarter of the cost, the same averaging)
        d = cv2.resize(diff[sl], (bw // 2, bh // 2), interpolation=cv2.INTER_AREA)
        on_paper = paper[sl][: 2 * (bh // 2) : 2, : 2 * (bw // 2) : 2]
        hue = _hue_map(d, k)
        lit = on_paper & _within_all(d, tol)
        if 4 * np.count_nonzero(lit) < min_px:
            continue
        thr = max(HUE_MIN, HUE_NOISE_MULT * float(np.median(hue[::2, ::2][lit[::2, ::2]])))
        cand = cv2.morphologyEx((on_paper & (hue > thr)).view(np.uint8), cv2.MORPH_OPEN, _RING)
        n, lab, st, _ = cv2.connectedComponentsWithStats(cand, connectivity=8)
        if n < 2:
            continue
        acc = _wide_regions(lab, cand == 0, n, wide_half_px / 2) & (4 * st[:, 4] >= min_px)
        acc[0] = False
        acc[_border_labels(lab)] = False
        sx, sy = (seeds[:, 0] - x0) // 2, (seeds[:, 1] - y0) // 2
        inside = (sx >= 0) & (sy >= 0) & (sx < lab.shape[1]) & (sy < lab.shape[0])
        acc[lab[sy[inside], sx[inside]]] = False
        for i in np.nonzero(acc)[0]:
            cx, cy, cw, ch = (int(v) for v in st[i, :4])
            half_piece = lab[cy : cy + ch, cx : cx + cw] == i
            _hue_trace(
                out,
                paper,
                diff,
                tol,
                thr,
                half_piece,
                (x0 + 2 * cx, y0 + 2 * cy),
                min_px,
                wide_half_px,
            )
    return out


def _hue_trace(
    out: np.ndarray,
    paper: np.ndarray,
    diff: np.ndarray,
    tol: float,
    thr: float,
    half_piece: np.ndarray,
    origin: tuple[int, int],
    min_px: int,
    wide_half_px: float,
) -> None:
    """Trace a piece ``_hue_objects`` found on the half-size copy (``half_piece``: its mask in
    its bounding box there, whose top-left is full-resolution ``origin``) at full resolution,
    around it only, into ``out``: the chroma averaged over ``HUE_BOX_PX`` above ``thr`` (or
    above the full-resolution noise, where that is higher), its parts overlapping the piece
    that are wide and large at full resolution too and are not chroma bled onto the paper
    from strongly coloured objects beside them."""
    h, w = paper.shape
    pad = 2 * HUE_BOX_PX
    ox, oy = origin
    xa, ya = max(0, ox - pad), max(0, oy - pad)
    xb = min(w, ox + 2 * half_piece.shape[1] + pad)
    yb = min(h, oy + 2 * half_piece.shape[0] + pad)
    crop_paper, crop_diff = paper[ya:yb, xa:xb], diff[ya:yb, xa:xb]
    hue = _hue_map(crop_diff, HUE_BOX_PX)
    # the noise at full resolution, from the lit paper around the piece (more than on the
    # half-size copy: a 7 px box averages fewer pixels than 2x2 then 4x4)
    lit = crop_paper & _within_all(crop_diff, tol)
    if np.count_nonzero(lit) >= HUE_BOX_PX**2:
        thr = max(thr, HUE_NOISE_MULT * float(np.median(hue[lit])))
    piece = cv2.morphologyEx((crop_paper & (hue > thr)).view(np.uint8), cv2.MORPH_OPEN, _RING)
    n, lab = cv2.connectedComponents(piece, connectivity=8)
    # its parts that overlap the half-size piece
    half = np.repeat(np.repeat(half_piece, 2, 0), 2, 1)
    hy, hx = oy - ya, ox - xa
    core = lab[hy : hy + half.shape[0], hx : hx + half.shape[1]][
        half[: yb - ya - hy, : xb - xa - hx]
    ]
    keep = np.zeros(n, bool)
    keep[core] = True
    # and wide at full resolution too (a rim of chroma beside two coloured objects, joined
    # across the gap between them, is not)
    keep &= _wide_regions(lab, piece == 0, n, wide_half_px)
    keep &= np.bincount(lab.ravel(), minlength=n) >= min_px
    keep[0] = False
    for j in np.nonzero(keep)[0]:
        # not chroma bled onto the paper from a strongly coloured object beside it (the gap
        # between two red ones): the piece's hue is its own, not a fraction of its neighbours'
        mine = (lab == j).view(np.uint8)
        rim = (cv2.dilate(mine, np.ones((5, 5), np.uint8)) > 0) & (mine == 0)
        other = rim & ~crop_paper
        if np.count_nonzero(other) > HUE_BLEED_RIM * np.count_nonzero(rim) and float(
            np.median(hue[other])
        ) > HUE_BLEED_RATIO * float(np.median(hue[mine > 0])):
            keep[j] = False
    out[ya:yb, xa:xb] |= np.take(keep, np.asarray(lab))


def _hue_map(diff: np.ndarray, box_px: int) -> np.ndarray:
    """The chroma's magnitude averaged over a ``box_px`` box: the log colour less its mean,
    in an orthonormal basis of that plane (one pass of cv2.transform; numpy's reductions over
    a last axis of 3 are several times slower)."""
    chroma = cv2.blur(cv2.transform(diff, _CHROMA_BASIS), (box_px, box_px))
    return np.asarray(cv2.magnitude(chroma[..., 0], chroma[..., 1]))


def _border_labels(lab: np.ndarray) -> np.ndarray:
    """The labels on a labelling's border rows and columns."""
    return np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))


def _faint_in_box(
    planes: _Planes,
    tol: float,
    seeds: np.ndarray,
    min_px: int,
    wide_half_px: float,
    high: float,
) -> np.ndarray:
    """``_faint_objects`` in one box: the planes' crops (seeds shifted), Canny's ``high``.

    Canny runs a second time, on the step excess (see ``FAINT_HIGH``), with thresholds above
    the paper's own excess noise; only near the paper. Each group of edge chains (the old and
    the faint ones, a few px apart) that holds faint pixels off the old edges is looked at in
    its bounding box: where the chains cover most of their convex hull's outline with no long
    gap, the hull's outline closes them (an object's outline may fade where its light texture
    meets the paper). The regions so cut out of the paper that are wide, mostly paper before,
    not paper-coloured, and clear of the box's border (and of the marker's quiet zone) are the
    objects; with their edge band.
    """
    edges, excess, gx, gy = planes.edges, planes.excess, planes.gx, planes.gy
    mag, paper, diff = planes.mag, planes.paper, planes.diff
    h, w = paper.shape
    out = np.zeros((h, w), bool)
    low = high * (FAINT_LOW / FAINT_HIGH)
    # the gradient scaled down to the step excess: a penumbra's ramp has none
    near = cv2.dilate(paper.view(np.uint8), np.ones((5, 5), np.uint8))
    ratio = cv2.divide(excess, cv2.max(mag, 1e-9), scale=1000.0)  # x1000: Canny's int16 units
    cv2.threshold(ratio, 1000.0, 1000.0, cv2.THRESH_TRUNC, dst=ratio)
    cv2.max(ratio, 0.0, dst=ratio)
    np.multiply(ratio, near, out=ratio)  # nothing to trace off the paper (quick over zeros)
    sdx = cv2.multiply(gx, ratio).astype(np.int16)
    sdy = cv2.multiply(gy, ratio).astype(np.int16)
    fe = cv2.Canny(sdx, sdy, low * 1000, high * 1000, L2gradient=True)
    fe = cv2.bitwise_and(fe, fe, mask=near)
    fresh = (fe > 0) & (cv2.dilate(edges, np.ones((3, 3), np.uint8)) == 0)
    if int(np.count_nonzero(fresh)) < FAINT_MIN_FRESH_PX:
        return out
    comb = edges | fe
    on = cv2.morphologyEx(
        (comb > 0).view(np.uint8) & near,
        cv2.MORPH_CLOSE,
        cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (_GAP, _GAP)),
    )
    # the groups: labelled at half resolution (a 2x2 maximum), where the labelling costs a
    # quarter; a group's chains lie within HULL_GROUP_PX of each other
    half = np.ascontiguousarray(cv2.dilate(on, np.ones((2, 2), np.uint8), anchor=(0, 0))[::2, ::2])
    g = HULL_GROUP_PX // 2
    grp = cv2.dilate(half, np.ones((g, g), np.uint8))
    n, lab_half, st, _ = cv2.connectedComponentsWithStats(grp, connectivity=8)
    fy, fx = _nonzero_yx(fresh)
    fresh_count = np.bincount(lab_half[fy // 2, fx // 2], minlength=n)
    k = 2 * int(np.ceil(wide_half_px)) + 1
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    pad = HULL_GROUP_PX
    for i in np.nonzero(fresh_count >= FAINT_MIN_FRESH_PX)[0]:
        if i == 0:
            continue
        x0, y0, bw, bh = (2 * int(v) for v in st[i, :4])
        if bw * bh < min_px or min(bw, bh) < k:
            continue
        xa, ya = max(0, x0 - pad), max(0, y0 - pad)
        xb, yb = min(w, x0 + bw + pad), min(h, y0 + bh + pad)
        sl = np.s_[ya:yb, xa:xb]
        if paper[sl].mean() < FAINT_MIN_OLD_PAPER:
            continue  # an object found already, with a faint chain on it
        cut = comb[sl].copy()
        in_grp = lab_half[ya // 2 : (yb + 1) // 2, xa // 2 : (xb + 1) // 2] == i
        in_grp = np.repeat(np.repeat(in_grp, 2, axis=0), 2, axis=1)
        oy, ox = ya - 2 * (ya // 2), xa - 2 * (xa // 2)
        in_grp = in_grp[oy : oy + yb - ya, ox : ox + xb - xa]
        mine = (in_grp & (on[sl] > 0)).astype(np.uint8)
        # the faint chains may close an outline themselves: the regions are looked at either way
        whole = _close_by_hull(cut, mine, on[sl], paper[sl], min_px, disc)
        n2, lab2, areas2, band2 = _regions(cut)
        border = _border_labels(lab2)
        means = _region_means(lab2, diff[sl], n2)
        coloured = np.max(np.abs(means), axis=1) >= tol
        old = np.bincount(lab2.ravel(), weights=paper[sl].ravel(), minlength=n2)
        wide = _wide_regions(lab2, band2, n2, wide_half_px)
        acc = coloured & (old >= FAINT_MIN_OLD_PAPER * areas2) & wide & (areas2 >= min_px)
        acc[0] = False
        acc[border] = False
        sx, sy = seeds[:, 0] - xa, seeds[:, 1] - ya
        inside = (sx >= 0) & (sy >= 0) & (sx < xb - xa) & (sy < yb - ya)
        acc[lab2[sy[inside], sx[inside]]] = False
        got = np.take(acc, lab2)
        on_edge = whole is not None and (
            whole[0].any() or whole[-1].any() or whole[:, 0].any() or whole[:, -1].any()
        )
        if (
            whole is not None
            and not acc.any()
            and not on_edge
            and not whole[sy[inside], sx[inside]].any()
        ):
            # where no region counted alone, the hull as one: mostly paper before, not
            # paper-coloured, wide (where one did, the hull may hold a shadow beside it:
            # tilt_steep 10016 at 12 MP, a light rounded rect +0.9 -> +4.4 % wide)
            d_in = diff[sl][whole]
            depth = cv2.distanceTransform(whole.view(np.uint8), cv2.DIST_L2, 3)
            if (
                paper[sl][whole].mean() >= FAINT_MIN_OLD_PAPER
                and np.max(np.abs(d_in.mean(axis=0))) >= tol
                and float(depth.max()) > wide_half_px
            ):
                got |= whole
        if not got.any():
            continue
        grown = cv2.dilate(got.view(np.uint8), np.ones((7, 7), np.uint8)) > 0
        out[sl] |= got | (grown & (band2 > 0))
    return out


def _faint_outline(mag: np.ndarray, exc: np.ndarray, on_faint: np.ndarray) -> bool:
    """Is an outline too weak for ``MIN_OUTLINE_EDGE`` (``mag``: the gradient near its points)
    a faint object's? Mostly on the faint objects' mask (``on_faint``), a step (``exc``: the
    step excess) of at least ``FAINT_HIGH``, and a step all round (``FAINT_MIN_STEP_SHARE``)."""
    return bool(
        np.mean(on_faint) > 0.5
        and np.median(exc) >= FAINT_HIGH
        and np.median(exc / np.maximum(mag, 1e-9)) >= FAINT_MIN_STEP_SHARE
    )


def _circular_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, length) of each run of True in a circular boolean sequence (runs may wrap)."""
    n = len(mask)
    if mask.all():
        return [(0, n)] if n else []
    shift = int(np.argmin(mask))  # start on a False: no run wraps round from there
    edges = np.flatnonzero(np.diff(np.concatenate([[0], np.roll(mask, -shift).view(np.int8), [0]])))
    return [(int(a + shift) % n, int(b - a)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _circular_span(start: int, length: int, n: int) -> np.ndarray:
    """The indices of a run found by ``_circular_runs``."""
    return (start + np.arange(length)) % n


def _close_by_hull(
    cut: np.ndarray,
    mine: np.ndarray,
    on: np.ndarray,
    paper: np.ndarray,
    min_px: int,
    disc: np.ndarray,
) -> np.ndarray | None:
    """Draw the convex hull of the chains ``mine`` into ``cut`` (in place) where the edges
    ``on`` cover at least ``HULL_MIN_COVER`` of the hull's outline, with no uncovered stretch
    over ``HULL_MAX_GAP`` of it, and the hull (less ``disc``'s radius) was mostly paper.

    Returns the hull's fill (a mask) where it was drawn and the edges cover at least
    ``HULL_WHOLE_MIN_COVER`` of it (the outline is its hull), else None.
    """
    pts = cv2.findNonZero(mine)
    if pts is None:
        return None
    hull = cv2.convexHull(pts)
    if cv2.contourArea(hull) < min_px:
        return None
    bh, bw = mine.shape
    hp = hull.reshape(-1, 2).astype(np.float64)
    seg = np.roll(hp, -1, axis=0) - hp
    seg_len = np.linalg.norm(seg, axis=1)
    per = float(seg_len.sum())
    steps = [
        hp[j] + np.arange(int(np.ceil(seg_len[j])))[:, None] / np.ceil(seg_len[j]) * seg[j]
        for j in range(len(hp))
        if seg_len[j] > 0
    ]
    if not steps:
        return None
    sp = np.rint(np.concatenate(steps)).astype(int)
    sp[:, 0] = np.clip(sp[:, 0], 0, bw - 1)
    sp[:, 1] = np.clip(sp[:, 1], 0, bh - 1)
    any_near = cv2.dilate(on, np.ones((5, 5), np.uint8))
    hit = any_near[sp[:, 1], sp[:, 0]] > 0
    gap = max((r[1] for r in _circular_runs(~hit)), default=0) * per / len(hit)
    if hit.mean() < HULL_MIN_COVER or gap > HULL_MAX_GAP * per:
        return None
    fill = np.zeros_like(mine)
    cv2.fillPoly(fill, [hull], 1)
    inner = cv2.erode(fill, disc) > 0
    if not inner.any() or paper[inner].mean() < FAINT_MIN_OLD_PAPER:
        return None
    whole = fill > 0 if hit.mean() >= HULL_WHOLE_MIN_COVER else None
    # only the stretches of the hull over the gaps are drawn (with HULL_BRIDGE_OVERLAP_PX of
    # the covered outline either side, so that they meet the chains): where the chains are,
    # they are the outline
    m = len(hit)
    gaps = ~hit
    span = gaps.copy()
    for d in range(1, HULL_BRIDGE_OVERLAP_PX + 1):
        span |= np.roll(gaps, d) | np.roll(gaps, -d)
    if span.all():
        cv2.polylines(cut, [hull], True, 255, 1)
        return whole
    for start, length in _circular_runs(span):
        piece = sp[_circular_span(start, length, m)].astype(np.int32)
        cv2.polylines(cut, [piece], False, 255, 1)
    return whole


def _paper_labels(labels: np.ndarray, areas: np.ndarray, seeds: np.ndarray) -> set[int]:
    """The region that holds most of the quiet-zone seed points (or the largest one)."""
    h, w = labels.shape
    n_lab = len(areas)
    seed_labels = labels[seeds[:, 1], seeds[:, 0]] if len(seeds) else np.zeros(0, int)
    seed_labels = seed_labels[seed_labels > 0]
    paper_labels: set[int] = set()
    if len(seed_labels):
        vals, counts = np.unique(seed_labels, return_counts=True)
        paper_labels.add(int(vals[np.argmax(counts)]))
    if not paper_labels:
        # no quiet zone visible: take the largest bright region as paper
        bright = [(int(areas[i]), i) for i in range(1, n_lab) if areas[i] > 0.01 * h * w]
        if bright:
            paper_labels.add(max(bright)[1])
    return paper_labels


def _link_ends(
    edges: np.ndarray, step: np.ndarray, max_gap_px: float, where: np.ndarray | None = None
) -> int:
    """Join the loose ends of edge chains across a short gap that lies on a step (in place).

    Where print or a texture stripe meets an outline, the stronger edge a few pixels inside
    wins Canny's non-maximum suppression and the outline stays open for a few pixels; an open
    outline lets the paper flood the object. A gap is bridged when the line across it runs
    over a step all the way (``step``: per pixel, a sharp gradient above the high threshold),
    as an outline does under the print's stronger flank and a gap in plain paper does not.
    An end is an edge pixel whose neighbours are one contiguous arc of at most three of the
    eight around it; an end left without a partner may join the chain just ahead of it (see
    ``_link_ends_to_chains``). Only ends inside ``where`` (if given) are looked at. Returns the
    number of links drawn.
    """
    on = (edges > 0).astype(np.uint8)
    # an end: its neighbours one contiguous arc of at most 3 of the 8 around it (a chain
    # two px thick at its end has two neighbours side by side)
    code = cv2.filter2D(on, cv2.CV_8U, _RING_BITS, borderType=cv2.BORDER_CONSTANT)  # <= 255
    loose = cv2.LUT(code, _END_CODES).view(bool) & (on > 0)
    if where is not None:
        loose &= where
    ys, xs = _nonzero_yx(loose)
    if len(xs) == 0:
        return 0
    pts = np.stack([xs, ys], axis=1).astype(np.float64)
    near_step = cv2.dilate(step.view(np.uint8), np.ones((3, 3), np.uint8))  # within a pixel
    used = np.zeros(len(pts), bool)
    paired = _link_end_pairs(edges, pts, used, near_step, max_gap_px)
    return paired + _link_ends_to_chains(edges, on, pts, used, near_step)


def _link_end_pairs(
    edges: np.ndarray, pts: FloatArray, used: np.ndarray, near_step: np.ndarray, max_gap_px: float
) -> int:
    """Join loose ends (``pts``) to each other across gaps of at most ``max_gap_px`` that lie
    on a step (``near_step``), in place; marks the joined ones in ``used``. Returns the number
    of links drawn."""
    if len(pts) < 2:
        return 0
    pairs = _close_pairs(pts, max_gap_px)
    if len(pairs) == 0:
        return 0
    mid = np.round(0.5 * (pts[pairs[:, 0]] + pts[pairs[:, 1]])).astype(int)
    pairs = pairs[near_step[mid[:, 1], mid[:, 0]] > 0]  # a quick look at the middle first
    p0, p1 = pts[pairs[:, 0]], pts[pairs[:, 1]]
    t = np.linspace(0.0, 1.0, int(np.ceil(max_gap_px)) + 1, dtype=np.float32)
    line = p0[:, None, :].astype(np.float32) + t[None, :, None] * (p1 - p0)[:, None, :]
    li = np.rint(line).astype(np.intp)
    on_step = near_step[li[..., 1], li[..., 0]].mean(axis=1) >= LINK_MIN_STEP_FRACTION
    pairs = pairs[on_step]
    if len(pairs) == 0:
        return 0
    d = np.linalg.norm(pts[pairs[:, 0]] - pts[pairs[:, 1]], axis=1)
    # greedily, shortest first (ties in the order of the ends): each end joins one partner,
    # its nearest still free
    keep = []
    for k in np.argsort(d, kind="stable"):
        i, j = pairs[k]
        if not (used[i] or used[j]):
            used[i] = used[j] = True
            keep.append(k)
    if keep:
        segs = np.stack([pts[pairs[keep, 0]], pts[pairs[keep, 1]]], axis=1).astype(np.int32)
        cv2.polylines(edges, list(segs), False, 255, 1)
    return len(keep)


def _link_ends_to_chains(
    edges: np.ndarray, on: np.ndarray, ends: FloatArray, used: np.ndarray, near_step: np.ndarray
) -> int:
    """Join each loose end not yet linked (``used`` False) to the nearest edge pixel ahead of
    it, within ``LINK_CHAIN_GAP_PX``, across a gap that lies on a step (in place; ``on``: the
    edges before any link, as 0/1). Returns the number of links drawn.

    Where print meets an outline at a slant, the outline's chain ends short of the print's
    edge and the print's closed chain has no loose end facing it (``flat`` 60011: a light
    circle's outline open for 4 px under its print, the paper flooding the circle, only the
    print measured, -74 %). Ahead: within 45 degrees of the chain's direction at its end (from
    the edge pixels around it), so that the end's own chain is not a target.
    """
    idx = np.flatnonzero(~used)
    if len(idx) == 0:
        return 0
    h, w = on.shape
    r = int(np.ceil(LINK_CHAIN_GAP_PX))
    p = ends[idx].astype(np.intp)
    # the chain's direction at its end: from the centroid of the edge pixels within 2 px
    oy, ox = np.mgrid[-2:3, -2:3]
    wy = np.clip(p[:, 1, None] + oy.ravel()[None, :], 0, h - 1)
    wx = np.clip(p[:, 0, None] + ox.ravel()[None, :], 0, w - 1)
    wgt = on[wy, wx].astype(np.float64)
    cnt = np.maximum(wgt.sum(axis=1) - 1.0, 1.0)  # the end itself sits at offset (0, 0)
    back = np.stack([(wgt * ox.ravel()).sum(axis=1), (wgt * oy.ravel()).sum(axis=1)], axis=1)
    fwd = -back / cnt[:, None]
    norm = np.linalg.norm(fwd, axis=1)
    ok = norm > 0.3
    if not ok.any():
        return 0
    idx, p, fwd = idx[ok], p[ok], fwd[ok] / norm[ok, None]
    # candidate targets: edge pixels in a disc ahead of each end
    dy, dx = np.mgrid[-r : r + 1, -r : r + 1]
    dist = np.hypot(dx, dy).ravel()
    disc = (dist >= 2.0) & (dist <= LINK_CHAIN_GAP_PX)
    dx, dy, dist = dx.ravel()[disc], dy.ravel()[disc], dist[disc]
    ahead = (fwd[:, 0, None] * dx[None, :] + fwd[:, 1, None] * dy[None, :]) >= np.cos(
        np.radians(45.0)
    ) * dist[None, :]
    tx = p[:, 0, None] + dx[None, :]
    ty = p[:, 1, None] + dy[None, :]
    inside = (tx >= 0) & (tx < w) & (ty >= 0) & (ty < h)
    cand = ahead & inside
    cand[cand] = on[ty[cand], tx[cand]] > 0
    e_i, c_i = np.nonzero(cand)
    if len(e_i) == 0:
        return 0
    # the line across the gap must lie on a step
    t = np.linspace(0.0, 1.0, r + 1, dtype=np.float64)
    lx = np.rint(p[e_i, 0, None] + t[None, :] * dx[c_i, None]).astype(np.intp)
    ly = np.rint(p[e_i, 1, None] + t[None, :] * dy[c_i, None]).astype(np.intp)
    good = near_step[ly, lx].mean(axis=1) >= LINK_MIN_STEP_FRACTION
    e_i, c_i = e_i[good], c_i[good]
    if len(e_i) == 0:
        return 0
    # each end its nearest target
    order = np.lexsort((dist[c_i], e_i))
    e_i, c_i = e_i[order], c_i[order]
    first = np.ones(len(e_i), bool)
    first[1:] = e_i[1:] != e_i[:-1]
    e_i, c_i = e_i[first], c_i[first]
    segs = np.stack(
        [p[e_i], np.stack([p[e_i, 0] + dx[c_i], p[e_i, 1] + dy[c_i]], axis=1)], axis=1
    ).astype(np.int32)
    cv2.polylines(edges, list(segs), False, 255, 1)
    used[idx[e_i]] = True
    return len(e_i)


def _close_pairs(pts: FloatArray, radius: float) -> np.ndarray:
    """(K, 2) index pairs ``i < j`` of the points at most ``radius`` apart, in the order of
    ``(i, j)``: a sweep along x over the sorted points (SciPy's k-d tree would do the same
    but costs ~0.2 s to import, on every start of the command line)."""
    n = len(pts)
    order = np.argsort(pts[:, 0], kind="stable")
    xs = pts[order, 0]
    hi = np.searchsorted(xs, xs + radius, side="right")
    counts = hi - np.arange(n) - 1  # the points after each one in x order, within radius in x
    a = np.repeat(np.arange(n), counts)
    first = np.cumsum(counts) - counts
    b = a + 1 + np.arange(int(counts.sum())) - np.repeat(first, counts)
    d2 = np.sum((pts[order[a]] - pts[order[b]]) ** 2, axis=1)
    near = d2 <= radius * radius
    pairs = np.sort(np.stack([order[a[near]], order[b[near]]], axis=1), axis=1)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def _within_all(a: np.ndarray, limit: float, *, centre: np.ndarray | None = None) -> np.ndarray:
    """Mask of the pixels where every channel of ``a`` lies strictly within ``(-limit,
    limit)`` (of ``centre``, per channel, where given): one pass of cv2.inRange, no
    per-channel temporaries."""
    hi = float(np.nextafter(np.float32(limit), np.float32(0.0)))
    c = 1 if a.ndim == 2 else a.shape[2]
    mid = np.zeros(c) if centre is None else np.asarray(centre, float).reshape(c)
    return np.asarray(
        cv2.inRange(np.ascontiguousarray(a, dtype=np.float32), tuple(mid - hi), tuple(mid + hi)) > 0
    )


def _poly_terms(x: np.ndarray, y: np.ndarray, w: int, h: int) -> np.ndarray:
    u = x / w - 0.5
    v = y / h - 0.5
    uu, vv = u * u, v * v  # products, not **: NumPy's power for 3 is ~100x slower
    return np.stack([np.ones_like(u), u, v, uu, u * v, vv, uu * u, vv * v, uu * v, u * vv], axis=1)


def _fit_paper_model(
    logimg: np.ndarray, mask: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, float]:
    """Smooth per-channel model of the paper's log colour (cubic in x, y), robust to shadows."""
    h, w = mask.shape
    step = max(1, int(np.sqrt(h * w / 24000)))
    ys, xs = np.nonzero(mask[::step, ::step])
    ys, xs = ys * step, xs * step
    if len(xs) > 12000:
        pick = rng.choice(len(xs), 12000, replace=False)
        xs, ys = xs[pick], ys[pick]
    a = _poly_terms(xs.astype(np.float64), ys.astype(np.float64), w, h)
    vals = logimg[ys, xs].astype(np.float64)  # (n, 3)
    coef = np.zeros((a.shape[1], vals.shape[1]))
    keep = np.ones(len(xs), dtype=bool)
    resid = np.zeros_like(vals)
    for _ in range(4):
        # normal equations: a 10 x 10 solve (LAPACK's lstsq on the tall system is far slower)
        ak = a[keep]
        coef = np.linalg.solve(ak.T @ ak + _RIDGE * np.eye(a.shape[1]), ak.T @ vals[keep])
        resid = vals - a @ coef
        # shadows and stains only darken: trim low outliers harder than high ones
        lum = resid.mean(axis=1)
        s = 1.4826 * np.median(np.abs(lum[keep])) + 1e-3
        keep = (lum > -2.5 * s) & (lum < 4 * s)
        if keep.sum() < 50:
            break
    spread = float(np.median(np.abs(resid[keep].mean(axis=1)))) * 1.4826 if keep.any() else 0.05
    return coef, spread


def _model_image(coef: np.ndarray, w: int, h: int) -> np.ndarray:
    """The paper model evaluated on the whole (h, w) image (coarse grid, bilinear)."""
    gw, gh = max(2, w // 8), max(2, h // 8)
    xs = (np.arange(gw) + 0.5) * (w / gw) - 0.5
    ys = (np.arange(gh) + 0.5) * (h / gh) - 0.5
    gx, gy = np.meshgrid(xs, ys)
    vals = _poly_terms(gx.ravel(), gy.ravel(), w, h) @ coef
    grid = vals.reshape(gh, gw, -1).astype(np.float32)
    return np.asarray(cv2.resize(grid, (w, h), interpolation=cv2.INTER_LINEAR))


def _working_factor(shape: tuple[int, ...], working_size_px: int) -> tuple[int, int, int]:
    """(halvings, width, height) of the working copy of an image of this shape: its long
    side about ``working_size_px``, by halvings where the factor is 2, 4 or 8 (OpenCV's 2x2
    area path is several times faster), else by area averaging (halvings 0)."""
    full_h, full_w = shape[:2]
    f = max(full_w, full_h) / float(working_size_px)
    if f >= 2.0:  # an integer factor: OpenCV's fast path for area averaging
        k = round(f)
        if k in (2, 4, 8):
            h = k.bit_length() - 1
            return h, full_w >> h, full_h >> h
        return 0, full_w // k, full_h // k
    if f > 1.0:
        return 0, round(full_w / f), round(full_h / f)
    return 0, full_w, full_h


def _working_copy(pyr: Pyramid, working_size_px: int) -> tuple[np.ndarray, float]:
    """The photo with its long side about ``working_size_px``, and the factor f it is smaller
    by (a working px (x, y) covers full-resolution ((x + 0.5) f - 0.5, (y + 0.5) f - 0.5))."""
    image = pyr.base
    halvings, w, h = _working_factor(image.shape, working_size_px)
    if halvings:
        small = pyr.level(halvings)
    elif (w, h) != (image.shape[1], image.shape[0]):
        small = cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA)
    else:
        return image, 1.0
    return small, image.shape[1] / small.shape[1]


def marker_edge_width_px(
    image: np.ndarray | Pyramid, plane: Plane, *, working_size_px: int = 1600
) -> float | None:
    """The photo's own edge width where a step is known to be sharp: the median edge width
    (1 sigma, full-resolution px) of the markers' outer squares against their quiet zones,
    measured as an object's outline is (:func:`refine_outline` at the working copy's scale),
    so that the two compare. None when no marker's edge could be measured.

    An object's outline much softer than this follows a ramp, not a printed or cut step:
    the rim of its own shadow, or a faint edge (see the pipeline's ``soft_outline`` flag).
    """
    response = marker_edge_response(image, plane, working_size_px=working_size_px)
    return None if response is None else response.width_px


def marker_edge_response(
    image: np.ndarray | Pyramid, plane: Plane, *, working_size_px: int = 1600
) -> EdgeResponse | None:
    """The markers' outer edges measured as an object's outline is (:func:`refine_outline`
    at the working copy's scale): their median edge width (see
    :func:`marker_edge_width_px`) and, where the photo's edges shrink
    (``plane.edge_shrink`` applied, the markers' corners already corrected), how far that
    outline lies on the dark side of the markers' sides, away from their corners: what
    the outlines of objects as dark as the marker are moved back by (see
    :func:`refine_outline`'s ``tone``). None when no marker's edge could be measured.
    """
    pyr = as_pyramid(image)
    base = pyr.base
    _, w, _ = _working_factor(base.shape, working_size_px)
    f = base.shape[1] / w
    shrink = plane.edge_shrink
    widths, shifts = [], []
    refs = [m for m in plane.markers if m.reference] or list(plane.markers)
    # the largest few: a board's dozens of markers would cost a millisecond each
    refs.sort(key=lambda m: -cv2.contourArea(m.corners_px.astype(np.float32)))
    for m in refs[:_EDGE_WIDTH_MARKERS]:
        corners = np.asarray(m.corners_px, float)
        perimeter = float(np.sum(np.linalg.norm(np.roll(corners, -1, 0) - corners, axis=1)))
        # a working px apart, as an outline's points lie, but at most _EDGE_WIDTH_POINTS
        pts = _densify(corners, max(f, perimeter / _EDGE_WIDTH_POINTS))
        if len(pts) < 16:
            continue
        # from a working px outside, as a coarse outline lies
        got, width = refine_outline(
            base, pts + f * outward_normals(pts), scale=f, from_coarse=False
        )
        widths.append(median_edge_px(width, f))
        if shrink is not None and shrink.applied and m.edge_shift_px != 0.0:
            shift = _shift_to_dark_px(corners, got, float(np.sign(m.edge_shift_px)))
            if shift is not None:
                shifts.append(shift)
    if not widths:
        return None
    width_px = float(np.median(widths))
    if shrink is None or not shrink.applied or not shifts:
        return EdgeResponse(width_px=width_px)
    lo = float(np.clip(shrink.dark_level / 255.0, 0.0, 0.99))
    return EdgeResponse(
        width_px=width_px,
        shift_px=float(np.median(shifts)),
        dark_level=lo,
        light_level=float(np.clip(shrink.light_level / 255.0, lo + 0.01, 1.0)),
    )


def _shift_to_dark_px(corners_px: FloatArray, got_px: FloatArray, polarity: float) -> float | None:
    """The median distance (px) of a marker's refined outline from its sides, towards its
    border's dark side (``polarity`` 1: inwards, a black border; -1: outwards, a white
    one), over the points at least ``_EDGE_SHIFT_CORNER`` of a side from the corners; None
    if none."""
    c = np.asarray(corners_px, float)
    ends = np.roll(c, -1, 0)
    side = float(np.mean(np.linalg.norm(ends - c, axis=1)))
    near = np.min(np.linalg.norm(got_px[:, None, :] - c[None], axis=2), axis=1)
    keep = got_px[near > _EDGE_SHIFT_CORNER * side]
    if len(keep) == 0:
        return None
    # the signed distance inside the (convex) quadrilateral: the least over its sides' lines
    # of the distance on the centre's side of each, exact away from the corners
    along = (ends - c) / np.linalg.norm(ends - c, axis=1, keepdims=True)
    normal = np.stack([-along[:, 1], along[:, 0]], axis=1)
    normal *= np.sign(np.sum((c.mean(axis=0) - c) * normal, axis=1))[:, None]
    inside = np.min(np.einsum("pkj,kj->pk", keep[:, None, :] - c[None], normal), axis=1)
    return float(np.median(inside)) * polarity


def _marker_mask_and_seeds(
    plane: Plane, shape: tuple[int, int], to_small: Callable[[FloatArray], FloatArray]
) -> tuple[np.ndarray, np.ndarray]:
    """The markers grown by a margin of one module (never objects), as a working-size mask,
    and integer seed points in their white quiet zones (the paper), inside the image."""
    h, w = shape
    marker_mask = np.zeros((h, w), np.uint8)
    seed_pts: list[FloatArray] = []
    for m in plane.markers:
        c_mm = m.corners_mm
        side = float(np.mean(np.linalg.norm(np.roll(c_mm, -1, 0) - c_mm, axis=1)))
        ctr = c_mm.mean(axis=0)
        grown = ctr + (c_mm - ctr) * (1.0 + 2 * 0.16)
        poly = to_small(plane.to_image(grown))
        cv2.fillPoly(marker_mask, [np.round(poly * 16).astype(np.int32)], 1, cv2.LINE_8, shift=4)
        # seed points inside the quiet zone: half a module (~0.07 side) beyond the black square
        gap = max(0.08 * side, 6.0 * plane.mm_per_px)
        ring = ctr + (c_mm - ctr) * (1.0 + 2 * gap / side)
        t = np.linspace(0, 1, 9, endpoint=False)
        pts_mm = np.concatenate(
            [ring[k] + t[:, None] * (ring[(k + 1) % 4] - ring[k]) for k in range(4)]
        )
        seed_pts.append(to_small(plane.to_image(pts_mm)))
    seeds = np.concatenate(seed_pts) if seed_pts else np.zeros((0, 2))
    inside = (
        (seeds[:, 0] >= 0) & (seeds[:, 0] < w - 0.5) & (seeds[:, 1] >= 0) & (seeds[:, 1] < h - 0.5)
    )
    return marker_mask, np.round(seeds[inside]).astype(int)


def _shaded(diff: np.ndarray, where: np.ndarray, tol: float) -> np.ndarray:
    """Mask of the pixels of ``where`` darker than the paper model with the paper's hue
    (every channel's ``diff`` within ``tol`` of their mean, which is negative): paper in
    shadow, which darkens the channels alike. All False for a gray image (no hue)."""
    out = np.zeros(diff.shape[:2], bool)
    if diff.ndim < 3 or diff.shape[2] < 3:
        return out
    ys, xs = _nonzero_yx(where)
    v = diff[ys, xs]  # (N, 3): the few pixels asked about
    mean = v.mean(axis=1, keepdims=True)
    out[ys, xs] = (np.abs(v - mean).max(axis=1) < tol) & (mean[:, 0] < 0)
    return out


def _sheet(paper_like: np.ndarray) -> np.ndarray:
    """The sheet (uint8 mask): the convex hull of the largest solid piece of ``paper_like``
    (the paper's regions, only where the pixels look like paper themselves: a region that
    leaked into the table through a gap in the sheet's edge is cut off again), a few px in;
    the whole image when there is none."""
    big_mask = cv2.morphologyEx(
        paper_like.astype(np.uint8), cv2.MORPH_OPEN, np.ones((7, 7), np.uint8)
    )
    n_b, lab_b = cv2.connectedComponents(big_mask, connectivity=4)
    if n_b > 2:  # (with one piece, it is the mask itself)
        big_mask = (lab_b == 1 + int(np.argmax(np.bincount(lab_b.ravel())[1:]))).astype(np.uint8)
    sheet = np.zeros(paper_like.shape, np.uint8)
    cnts, _ = cv2.findContours(big_mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not cnts:
        sheet[:] = 1
        return sheet
    cv2.fillPoly(sheet, [cv2.convexHull(np.concatenate(cnts))], 1)
    return np.asarray(
        cv2.erode(sheet, np.ones((9, 9), np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=1),
        dtype=np.uint8,
    )


def segment_objects(
    image: np.ndarray | Pyramid,
    plane: Plane,
    *,
    working_size_px: int = 1600,
    min_area_mm2: float = 20.0,
    search_polygon_mm: FloatArray | None = None,
    edge_response: EdgeResponse | None = None,
    debug: bool = False,
) -> tuple[list[ObjectRegion], SegmentDebug | None]:
    """Segment the objects lying on the plane.

    Args:
        image: (H, W, 3) BGR uint8, the loaded photo, or a Pyramid over it (its halvings
            are shared with the marker search).
        plane: the fitted plane (its markers are masked out; areas are judged in mm²).
        working_size_px: long side of the working copy the regions are found on.
        min_area_mm2: smaller regions are specks, not objects.
        search_polygon_mm: only look inside this polygon on the plane (a mat's free area).
        edge_response: the markers' edge response (:func:`marker_edge_response`); where it
            has a shift, the photo's edges shrink and the outlines are corrected for it.
        debug: also return the intermediate masks.

    Returns:
        (objects, debug) — objects sorted by area, largest first, ids 0..n-1.
    """
    pyr = as_pyramid(image)
    image = pyr.base
    small, f = _working_copy(pyr, working_size_px)
    h, w = small.shape[:2]

    def to_small(p: FloatArray) -> FloatArray:
        return (np.asarray(p, float) + 0.5) / f - 0.5

    def to_full(p: FloatArray) -> FloatArray:
        return (np.asarray(p, float) + 0.5) * f - 0.5

    logimg = _log_image(small)
    dx, dy, mag, gx, gy = _gradients(logimg, from_8bit=small.dtype == np.uint8)
    edges = cv2.Canny(dx, dy, CANNY_LOW * 1000, CANNY_HIGH * 1000, L2gradient=True)
    n_lab, labels, areas, band = _regions(edges)

    marker_mask, seeds = _marker_mask_and_seeds(plane, (h, w), to_small)
    paper_labels = _paper_labels(labels, areas, seeds)
    rng = np.random.default_rng(0)
    seed_lut = np.zeros(n_lab, dtype=bool)
    seed_lut[list(paper_labels)] = True
    # np.take: a table lookup over an image of labels, twice as fast as indexing by it
    seed_mask = np.take(seed_lut, labels) if paper_labels else np.ones((h, w), bool)
    coef, spread = _fit_paper_model(logimg, seed_mask, rng)
    tol = max(PAPER_TOLERANCE, 3.0 * spread)
    model = _model_image(coef, w, h)
    diff = np.subtract(logimg, model, out=model)  # in the model's buffer: one array less

    # drop the soft rims of contact shadows, bridge the gaps print leaves in outlines, and
    # label the regions again (the paper model stays: the seed region only gains shadow)
    # a shadow's rim and an object's outline border the paper: only edges next to it are
    # looked at (the table's texture around the sheet has thousands of loose ends)
    side_px = 2 * _GAP + 1
    near_paper = cv2.dilate(seed_mask.view(np.uint8), np.ones((side_px, side_px), np.uint8)) > 0
    runs, steps, excess = _soft_edges(edges, gx, gy, mag, near_paper)
    band_half_px = SHADOW_BAND_HALF_WIDTH_MM / (plane.mm_per_px * f)
    # the first labelling's regions wider than a shadow's band (one distance transform, for
    # the rims and for the regions they let the paper flood)
    wide0 = _wide_regions(labels, band, n_lab, band_half_px) if runs.any() else np.zeros(0, bool)
    rim = _penumbra_runs(runs, labels, wide0, seed_lut, gx, gy, mag)
    first = (n_lab, labels, areas, band)
    cut = edges
    for _ in range(2):
        cut = edges.copy()
        cut[rim] = 0
        if _link_ends(cut, steps, LINK_GAP_PX, near_paper) == 0 and not rim.any():
            break  # nothing changed: the first labelling stands
        n_lab, labels, areas, band = _regions(cut)
        paper_labels = _paper_labels(labels, areas, seeds)
        if not rim.any():
            break
        # a rim whose removal let the paper flood an object (a light one, whose own outline
        # fades against its shadow) stays: a swollen object is better than a lost one
        flooded = _flooded(first, wide0, labels, paper_labels, diff, tol)
        if not flooded.any():
            break
        near = cv2.dilate(
            flooded.view(np.uint8), np.ones((3, 3), np.uint8), iterations=RIM_RESTORE_PX
        )
        rim &= near == 0
    edges = cut
    seed_lut = np.zeros(n_lab, dtype=bool)
    seed_lut[list(paper_labels)] = True

    # classify every region by its median colour against the paper model at its centre
    is_paper = np.zeros(n_lab, dtype=bool)
    for i in paper_labels:
        is_paper[i] = True
    min_region = max(12, int(0.00002 * h * w))
    means = _region_means(labels, diff, n_lab)
    small_enough = areas >= min_region
    is_paper |= small_enough & (np.max(np.abs(means), axis=1) < tol)
    is_paper[0] = False
    paper = np.take(is_paper, labels)
    paper &= marker_mask == 0

    # the sheet: convex hull of the paper around the marker (the table outside is not searched;
    # a bright patch of a table must not stretch the sheet over it), with the paper in deep
    # shadow (shadows 30015: a circle cut by the hull where the paper's corner lies dark)
    big = seed_lut.copy() if paper_labels else is_paper & (areas > 0.002 * h * w)
    on_paper = np.take(big, labels)
    paper_like = on_paper & _within_all(diff, 2.0 * tol)
    sheet = _sheet(paper_like | _shaded(diff, on_paper & ~paper_like, tol))

    # objects the paper flooded through the gaps in their faint outlines
    min_piece_px = int(min_area_mm2 / (plane.mm_per_px * f) ** 2)
    boxes = _odd_boxes(paper, diff, tol, min_piece_px)
    # and those it flooded through a short gap in an outline that is a step all round else
    paper &= ~_leaked_objects(paper, band, diff, tol, min_piece_px, band_half_px, boxes)
    faint = _faint_objects(
        _Planes(edges, excess, gx, gy, mag, paper, diff),
        tol,
        seeds,
        min_piece_px,
        band_half_px,
        boxes,
    )
    # and those that differ from it in hue (their edge may be too blurred to be a step)
    hued = _hue_objects(paper & ~faint, diff, tol, seeds, min_piece_px, band_half_px, boxes)
    faint |= hued
    paper &= ~faint

    if search_polygon_mm is not None:
        area = np.zeros((h, w), np.uint8)
        poly = to_small(plane.to_image(_densify(np.asarray(search_polygon_mm, float), 5.0)))
        cv2.fillPoly(area, [np.round(poly * 16).astype(np.int32)], 1, cv2.LINE_8, shift=4)
        sheet &= area
    obj = ((~paper) & (sheet > 0) & (marker_mask == 0)).astype(np.uint8)
    holes = _small_holes(obj)
    obj = cv2.morphologyEx(obj, cv2.MORPH_OPEN, _DISC_5)
    obj = _split_at_paper_necks(obj, band, diff, tol, max(1, min_piece_px), paper)
    obj = _join_stripes(obj, diff, paper, tol, max(1, min_piece_px))
    obj = _fill_holes_within(obj, holes, max(1, min_piece_px)) & (marker_mask == 0)
    edge_strip = table = None
    if search_polygon_mm is None:
        # beyond the sheet, where it is not a marker nor paper (the sheet's margin outside
        # the searched area): the table
        outside = ((sheet == 0) & (marker_mask == 0) & ~paper).view(np.uint8)
        obj = _over_the_sheet_edge(obj, outside, logimg, _DISC_5)
        edge_strip = _sheet_edge_strip(sheet, outside)
        if edge_strip is not None:  # the table beyond the strip along the sheet's edge
            table = (outside > 0) & ~edge_strip
    cnts, _ = cv2.findContours(obj, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)

    # an object is enclosed by real edges; a blob cut out of a shadow by noise is not (an
    # object found by its faint outline: see _faint_outline)
    mag_near = cv2.dilate(mag, np.ones((5, 5), np.uint8))
    found_faint = bool(faint.any())
    if found_faint:  # rare: only then the extra images
        exc_near = cv2.dilate(excess, np.ones((5, 5), np.uint8))
        faint_near = cv2.dilate(faint.view(np.uint8), np.ones((5, 5), np.uint8)) > 0
        hued_near = cv2.dilate(hued.view(np.uint8), np.ones((5, 5), np.uint8)) > 0
    gray_full = image  # refinement samples the full-resolution colour image
    regions: list[
        tuple[float, FloatArray, bool, float, float, float, np.ndarray | None, float]
    ] = []
    border = 2
    # the objects' coarse masks by label: a profile must not run into a neighbour
    obj_labels = np.zeros((h, w), np.int32) if len(cnts) > 1 else None
    if obj_labels is not None:
        for k in range(len(cnts)):
            cv2.drawContours(obj_labels, cnts, k, k + 1, -1)
    for k, c in enumerate(cnts):
        if len(c) < 8:
            continue
        pts_small = c.reshape(-1, 2).astype(np.float64)
        area_mm2 = _area_mm2(plane, to_full(pts_small))
        if area_mm2 < min_area_mm2:
            continue
        ci = np.clip(np.round(pts_small).astype(int), 0, [w - 1, h - 1])
        mag_line = mag_near[ci[:, 1], ci[:, 0]]
        if float(np.median(mag_line)) < MIN_OUTLINE_EDGE and not (
            found_faint
            and (
                _faint_outline(
                    mag_line, exc_near[ci[:, 1], ci[:, 0]], faint_near[ci[:, 1], ci[:, 0]]
                )
                # an object told from the paper by its hue: a shadow has none
                or float(np.mean(hued_near[ci[:, 1], ci[:, 0]])) > 0.5
            )
        ):
            continue
        x0, y0 = pts_small.min(axis=0)
        x1, y1 = pts_small.max(axis=0)
        touches = bool(x0 <= border or y0 <= border or x1 >= w - 1 - border or y1 >= h - 1 - border)
        others = (obj_labels, k + 1) if obj_labels is not None else None
        refined, widths = refine_outline(
            gray_full, to_full(pts_small), scale=f, others=others, tone=edge_response
        )
        sharp, softest = median_edge_px(widths, f), softest_stretch_px(widths, f)
        found = float(np.mean(np.isfinite(widths)))  # the profiles that found an edge
        # the coarse outline carries the edge band (a working px all round), which lifts a
        # speck over the minimum area: the refined outline decides
        if _area_mm2(plane, refined) < min_area_mm2:
            continue
        # once more, along the refined outline's own normals (see refine_outline)
        refined, _ = refine_outline(
            gray_full, refined, scale=f, from_coarse=False, others=others, tone=edge_response
        )
        refined = _cut_small_loops(refined, LOOP_MAX_POINTS)
        if _area_mm2(plane, refined) < min_area_mm2:
            continue
        at_edge, beyond = 0.0, None
        if edge_strip is not None and table is not None:
            # the refined outline's points in the working copy's pixels
            ri = np.clip(np.round(to_small(refined)).astype(int), 0, [w - 1, h - 1])
            # the refined outline in the strip, or the coarse one: a light object lying
            # across the edge onto a table of about its shade is cut there by the sheet's
            # mask, and its refined outline may pull in off the strip (across_edge 60002: a
            # light rect read half its width, unflagged)
            at_edge = max(
                _at_the_sheet_edge_mm(plane, refined, edge_strip[ri[:, 1], ri[:, 0]]),
                _at_the_sheet_edge_mm(plane, to_full(pts_small), edge_strip[ci[:, 1], ci[:, 0]]),
            )
            if at_edge > 0.0:
                beyond = table[ri[:, 1], ri[:, 0]]
                beyond = beyond if beyond.any() else None
        regions.append((area_mm2, refined, touches, sharp, softest, at_edge, beyond, found))
    regions.sort(key=lambda r: -r[0])
    out = [
        ObjectRegion(
            id=k,
            contour_px=r[1],
            touches_border=r[2],
            edge_sharpness_px=r[3],
            softest_edge_px=r[4],
            at_sheet_edge_mm=r[5],
            beyond_sheet=r[6],
            edge_found_fraction=r[7],
        )
        for k, r in enumerate(regions)
    ]
    dbg = SegmentDebug(scale=f, edges=edges, paper=paper, objects=obj) if debug else None
    return out, dbg


_ACROSS_GROWTH = 2.0  # the part beyond the sheet's edge is at most this times the part on it
# working px: a part beyond the sheet's edge reaches further than the edge's own band (~3 px)
_ACROSS_MIN_DEPTH_PX = 4.0
_ACROSS_SPREAD_FLOOR = 0.02  # log colour: the least spread a colour model is given
_ACROSS_SHADE = 0.25  # log brightness: the least spread, as shadows darken the table
_ACROSS_MARGIN = (
    4.0  # a pixel beyond is the object's when this much likelier its colour than the table's
)


def _lum_chroma(logimg: np.ndarray) -> np.ndarray:
    """Log colour as (brightness, B - G, R - G): shadows and shading move the first only."""
    if logimg.shape[2] < 3:
        return logimg
    lum = logimg.mean(axis=2)
    g = logimg[..., 1]
    return np.stack([lum, logimg[..., 0] - g, logimg[..., 2] - g], axis=2)


def _colour_model(vals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    med = np.median(vals, axis=0)
    spread = 1.4826 * np.median(np.abs(vals - med), axis=0)
    floor = np.full(vals.shape[1], _ACROSS_SPREAD_FLOOR)
    floor[0] = _ACROSS_SHADE  # brightness varies with shadows and shading: a weak cue
    return med, np.maximum(spread, floor)


def _over_the_sheet_edge(
    obj: np.ndarray, outside: np.ndarray, logimg: np.ndarray, kernel: np.ndarray
) -> np.ndarray:
    """Objects lying over the sheet's edge, continued onto the table by their colour.

    Only the sheet is searched (the table's texture is no background), so an object lying
    across the paper's edge is cut there. Each object piece that reaches the sheet's edge
    takes in the pixels beyond it that are connected to it and ``_ACROSS_MARGIN`` times
    likelier its colour than the table's (normalised distances to robust medians and
    spreads of brightness and two chroma differences; the table's from the surroundings
    beyond the edge; brightness weighs little, as shadows darken the table) — unless that
    part would be more than ``_ACROSS_GROWTH`` times the piece, which means the table itself
    looks like the object, or reaches no more than ``_ACROSS_MIN_DEPTH_PX`` beyond the sheet,
    the strip along its edge (shadows 40013: a dark rect beside the sheet's shadowed edge took
    it in up to the corner, +50 %); then the piece stays as it is. ``outside`` (uint8) marks
    the table: beyond the sheet, never a marker nor paper (the sheet's margin outside the
    searched area).
    """
    if not outside.any():
        return obj
    _, lab = cv2.connectedComponents(obj, connectivity=8)
    touching = np.unique(lab[(cv2.dilate(outside, np.ones((3, 3), np.uint8)) > 0) & (obj > 0)])
    if not (touching > 0).any():
        return obj
    depth = cv2.distanceTransform(outside, cv2.DIST_L2, 3)  # px beyond the sheet
    h, w = obj.shape
    out = obj.copy()
    for i in touching[touching > 0]:
        ys, xs = _nonzero_yx(lab == i)
        pad = max(int(np.ptp(xs)), int(np.ptp(ys))) + 2
        x0, x1 = max(0, int(xs.min()) - pad), min(w, int(xs.max()) + pad + 1)
        y0, y1 = max(0, int(ys.min()) - pad), min(h, int(ys.max()) + pad + 1)
        piece = lab[y0:y1, x0:x1] == i
        beyond = outside[y0:y1, x0:x1] > 0
        roi = _lum_chroma(logimg[y0:y1, x0:x1].reshape(y1 - y0, x1 - x0, -1))
        if beyond.sum() < 10:
            continue
        m_obj, s_obj = _colour_model(roi[piece])
        m_tab, s_tab = _colour_model(roi[beyond])
        z_obj = (((roi - m_obj) / s_obj) ** 2).sum(axis=2)
        z_tab = (((roi - m_tab) / s_tab) ** 2).sum(axis=2)
        like = ((_ACROSS_MARGIN * z_obj < z_tab) & beyond).astype(np.uint8)
        like = cv2.morphologyEx(like, cv2.MORPH_OPEN, kernel) > 0
        _, lab2 = cv2.connectedComponents((piece | like).astype(np.uint8), connectivity=8)
        joined = np.isin(lab2, np.unique(lab2[piece])) & like
        if not joined.any() or depth[y0:y1, x0:x1][joined].max() < _ACROSS_MIN_DEPTH_PX:
            continue  # only the strip along the sheet's edge (its edge band, its shadow)
        if joined.sum() <= _ACROSS_GROWTH * piece.sum():
            out[y0:y1, x0:x1] |= joined.astype(np.uint8)
    return out


def _sheet_edge_strip(sheet: np.ndarray, outside: np.ndarray) -> np.ndarray | None:
    """Mask of the strip along the sheet's edge where the paper meets the table (working px):
    from ``SHEET_EDGE_STRIP_IN_PX`` on the sheet mask to ``SHEET_EDGE_STRIP_OUT_PX`` beyond it
    (the paper's own edge lies 4-5 px beyond the mask, see ``_sheet``); None where no table
    shows (the sheet fills the frame). ``outside`` (uint8): the table, as
    ``_over_the_sheet_edge`` takes it."""
    if not outside.any():
        return None
    k_in = np.ones((2 * SHEET_EDGE_STRIP_IN_PX + 1,) * 2, np.uint8)
    k_out = np.ones((2 * SHEET_EDGE_STRIP_OUT_PX + 1,) * 2, np.uint8)
    near_table = cv2.dilate(outside, k_in) > 0
    near_sheet = cv2.dilate(sheet, k_out) > 0
    return np.asarray((near_table & (sheet > 0)) | (near_sheet & (outside > 0)))


def _at_the_sheet_edge_mm(plane: Plane, outline_px: FloatArray, hit: np.ndarray) -> float:
    """Length (mm on the plane) of a closed outline (full-resolution px, its points about a
    working px apart, as refined outlines are) whose points ``hit`` (per point) lie in the
    strip along the sheet's edge (see ``_sheet_edge_strip``). An outline crossing the sheet's
    edge spends a few mm there; one cut off by it runs along it."""
    if not hit.any():
        return 0.0
    mm = plane.to_plane(np.asarray(outline_px, float))
    step = np.linalg.norm(np.roll(mm, -1, axis=0) - mm, axis=1)
    return float(np.sum(step[hit & np.roll(hit, -1)]))  # segments with both ends in it


def _densify(poly: FloatArray, step: float) -> FloatArray:
    """Closed polygon with extra vertices every ``step`` (so it stays exact after a homography)."""
    out = []
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out.append(a + np.linspace(0, 1, n, endpoint=False)[:, None] * (b - a))
    return np.concatenate(out)


def _area_mm2(plane: Plane, pts_px: FloatArray) -> float:
    mm = apply_homography(plane.image_to_plane, pts_px)
    x, y = mm[:, 0], mm[:, 1]
    return float(abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2)


def _smooth_closed(pts: FloatArray, sigma: float) -> FloatArray:
    n = len(pts)
    if n < 5 or sigma <= 0:
        return pts
    r = int(np.ceil(3 * sigma))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    # wrapped round by index: the kernel may be wider than a short outline (a small object
    # on a coarse working copy has a few dozen points)
    ext = pts[np.arange(-r, n + r) % n]
    xs = np.convolve(ext[:, 0], k, mode="valid")
    ys = np.convolve(ext[:, 1], k, mode="valid")
    return np.stack([xs, ys], axis=1)[:n]


def median_edge_px(widths: np.ndarray, scale: float) -> float:
    """The median of an outline's edge widths (see :func:`refine_outline`; the working
    copy's ``scale`` where no point found its edge)."""
    return float(np.nanmedian(widths)) if np.isfinite(widths).any() else float(scale)


def softest_stretch_px(widths: np.ndarray, scale: float) -> float:
    """The edge width of an outline's softest stretch: the largest median width over any
    ``SOFT_STRETCH_FRACTION`` of its points in a row (points without an edge count as the
    outline's median). A light object's side against its own soft shadow is a ramp there
    while the rest of its outline is crisp (light_grey 1011: a rect read 10.6 % wide, its
    median edge 0.9 px, a quarter of it 4 px)."""
    med = median_edge_px(widths, scale)
    if len(widths) < 8:
        return med
    w = np.where(np.isfinite(widths), widths, med)
    half = max(2, round(SOFT_STRETCH_FRACTION * len(w) / 2))
    return max_running_median(w, half)


def max_running_median(v: np.ndarray, half: int) -> float:
    """The largest of a closed sequence's running medians over ``2 half + 1`` values (each
    window centred on one value, wrapping round: SciPy's ``median_filter(v, 2 half + 1,
    mode="wrap").max()``, exactly, without importing scipy.ndimage, which costs a single
    photo's measurement a quarter of a second).

    A window's median is at least t when at least ``half + 1`` of its values are; that
    count is a running sum, so the answer is found by bisection over the sorted values.
    """
    vals = np.asarray(v, dtype=np.float64)
    n, k = len(vals), 2 * half + 1
    ring = np.arange(-half, n + half) % n  # the values each window reaches, in a row

    def some_median_reaches(t: float) -> bool:
        c = np.concatenate(([0], np.cumsum(vals[ring] >= t)))
        return bool(np.max(c[k:] - c[:-k]) >= half + 1)

    levels = np.unique(vals)
    lo, hi = 0, len(levels) - 1  # the smallest value always qualifies
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if some_median_reaches(float(levels[mid])):
            lo = mid
        else:
            hi = mid - 1
    return float(levels[lo])


def refine_outline(
    image: np.ndarray,
    pts_px: FloatArray,
    *,
    scale: float,
    from_coarse: bool = True,
    others: tuple[np.ndarray, int] | None = None,
    tone: EdgeResponse | None = None,
) -> tuple[FloatArray, np.ndarray]:
    """Move a coarse outline onto the object's edge, sub-pixel, at full resolution.

    ``pts_px`` is a closed outline (full-resolution pixels) found on an image ``scale`` times
    smaller, lying up to ~2 working pixels outside the edge. Returns the refined outline and
    each point's edge width (1 sigma, px; NaN where none was found; every point the coarse
    outline's usual edge width where the outline was too faint to refine).

    The segmentation runs it twice: first from the coarse outline, then (``from_coarse``
    False) from its result. The coarse outline follows the working copy's pixel steps and
    any blob its mask took in (a patch of JPEG ringing beside a saturated edge, a speck):
    there its normals are off by tens of degrees, and a profile crossing the edge aslant, its
    paper level read on the blob, puts the point up to a few px off the edge (+9 % on a 17 mm
    wide object). In the first pass a short run of such profiles, whose own contrast is under
    ``_LOW_CONTRAST_FRACTION`` of the outline's median, crossed no edge of the object and is
    filled from its neighbours; the second pass runs along normals that follow the edge.

    ``others``: (labels, own) — the objects' coarse masks as labels on the working copy, and
    this outline's label. A profile stops where it enters another object (its samples beyond
    repeat the last one before): a neighbour a few px away would otherwise give the profile
    its far level and its edge (clutter 40006: a rect's side pulled onto a circle beside it,
    +17 % wide).

    ``tone``: the markers' edge response, where the photo's edges shrink (see
    :func:`marker_edge_response`). Each point then moves towards its edge's light side by
    what the marker's outline was off, scaled by the outline's edge width against the
    marker's and by its own contrast: a camera that blurs light, then encodes it, shifts an
    edge by ``sigma * z(levels)`` (``z`` from a tone curve of gamma ``_TONE_GAMMA``; the
    ratio of two edges' ``z`` is within 8 % of it for gamma 1.5-3), so a faint edge moves
    little and an edge as dark as the marker's as much.
    """
    pts = _smooth_closed(np.asarray(pts_px, float), 1.0)
    n = len(pts)
    normal = outward_normals(pts)
    reach_out = 3.0 * scale + 3.0
    reach_in = 4.0 * scale + 3.0
    ds = 0.25 if scale <= 2 else 0.5
    s = np.arange(-reach_in, reach_out + 1e-9, ds)  # negative = inside
    # the profiles' sample points straight into remap's two float32 maps, (n, len(s)) each
    mx = (pts[:, 0, None] + s[None, :] * normal[:, 0, None]).astype(np.float32)
    my = (pts[:, 1, None] + s[None, :] * normal[:, 1, None]).astype(np.float32)
    samp = cv2.remap(image, mx, my, _PROFILE_INTERP, borderMode=cv2.BORDER_REPLICATE)
    lin = samp.reshape(n, len(s), -1).astype(np.float64)
    if others is not None:
        _stop_at_others(lin, mx, my, s, scale, *others)
    q = max(2, round(1.0 * scale / ds))
    outside = _median_rows(lin[:, -q:, :])  # (n, 3)
    inside = _median_rows(lin[:, :q, :])
    # the channel with the largest relative contrast decides; the crossing itself is found in
    # linear intensity, where a blurred or anti-aliased step crosses 50 % exactly at the edge
    rel = np.log(inside + _LOG_OFFSET) - np.log(outside + _LOG_OFFSET)
    ch = np.argmax(np.abs(rel), axis=1)
    rows = np.arange(n)
    c_sel = (inside - outside)[rows, ch]
    p_sel = lin[rows, :, ch]  # (n, len(s))
    # orient every profile so that it rises from the object to the paper
    o = p_sel * np.sign(-c_sel)[:, None]
    ok = np.abs(rel[rows, ch]) > 0.05
    if from_coarse and ok.any():
        low = ok & (np.abs(c_sel) < _LOW_CONTRAST_FRACTION * np.median(np.abs(c_sel[ok])))
        # only short runs: a long one is a real edge of less contrast (against the table
        # beyond the sheet's edge, or in a shadow)
        ok &= ~_short_runs(low, _LOW_CONTRAST_MAX_POINTS)
    offset, width = _edge_offsets(o, s, ds, scale, c_sel, ok)
    if tone is not None and tone.shift_px != 0.0:
        full = float(np.iinfo(image.dtype).max) if image.dtype.kind in "ui" else 1.0
        offset = offset + _tone_shift_px(
            inside[rows, ch] / full, outside[rows, ch] / full, width, tone
        )
    good = np.isfinite(offset)
    # a run of points that jumped outwards onto noise or a penumbra's rise, away from its
    # neighbours on both sides, is dropped before the gaps are filled (the median below only
    # removes single wild points)
    if good.sum() >= 2 * WILD_HALF_POINTS + 1:
        ref = _circular_median(offset, WILD_HALF_POINTS, skip_nan=True)
        good &= ~(offset - ref > WILD_OFFSET_WORKING_PX * scale)
    if good.sum() < max(3, REFINE_MIN_GOOD_FRACTION * n):
        # too faint to refine (an object nearly as bright as the paper beside it): the coarse
        # outline, moved in by the edge band's usual width (see COARSE_EDGE_WIDTH_WORKING_PX);
        # in the second pass, the first pass's outline stands
        sharp_coarse = np.full(n, COARSE_EDGE_WIDTH_WORKING_PX * scale)
        if not from_coarse:
            return np.asarray(pts_px, float), sharp_coarse
        return pts - COARSE_INSET_WORKING_PX * scale * normal, sharp_coarse
    # fill failed points from their neighbours (circularly)
    idx = np.arange(n)
    failed = ~good
    offset_raw = offset
    offset = np.interp(idx, idx[good], offset[good], period=n)
    # The min-area rectangle and the Feret diameters rest on the outline's extreme points, so
    # per-point noise would read as extra size: wild points are pulled back to their
    # neighbours (median), then the offsets are smoothed along the outline.
    offset = _circular_median(offset, 2)
    # Noise on the outline would read as extra size (the rectangle rests on its extreme
    # points), so the outline is smoothed. Smoothing shrinks curves by about s^2 / 2R; that
    # shrink is estimated by smoothing once more and added back where it is small (gentle
    # curves, a coin's rim), not at corners, which would overshoot.
    raw = pts + offset[:, None] * normal
    if failed.any():
        # where no edge was found, the coarse outline itself may be off the object (a spur
        # onto the paper): the point goes onto the line between its good neighbours' edges
        for c in range(2):
            raw[failed, c] = np.interp(idx[failed], idx[good], raw[good, c], period=n)
    once = _smooth_closed(raw, OFFSET_SMOOTH_POINTS)
    if not from_coarse:
        # at an end that turns round within a few px (a pen's tip, a leaf's point) the
        # smoothing pulls the outline in (~1 px on a 4 px wide tip: clutter pens read
        # 0.6-1.0 % short), and the rectangle rests on that end: there, in the second pass
        # (whose points are already smooth, and whose turning is the edge's own), it is
        # smoothed less
        tip = _tip_weight(pts)
        tip[failed] = 0.0
        if tip.any():
            less = _smooth_closed(raw, TIP_SMOOTH_FRACTION * OFFSET_SMOOTH_POINTS)
            once = once + tip[:, None] * (less - once)
    shrink = once - _smooth_closed(once, OFFSET_SMOOTH_POINTS)
    # curvature from the turning of the outline over +-3 points: corners turn fast
    t = np.roll(once, -3, axis=0) - np.roll(once, 3, axis=0)
    ang = np.unwrap(np.arctan2(t[:, 1], t[:, 0]))
    turn = np.abs((np.roll(ang, -3) - np.roll(ang, 3) + np.pi) % (2 * np.pi) - np.pi)
    arc = np.linalg.norm(np.roll(once, -3, axis=0) - np.roll(once, 3, axis=0), axis=1) + 1e-9
    radius = arc / np.maximum(turn, 1e-9)
    # the smallest turning radius within +-4 points decides (a corner's flank counts too)
    near = _circular_min(radius, _NEAR)
    gain = np.clip((near - 6.0 * scale) / (6.0 * scale), 0.0, 1.0)
    # along straight sides and gentle curves, smooth harder (and correct its shrink). Only
    # where every turning radius within _FAR points is over STRONG_SMOOTH_MIN_RADIUS working
    # px: the shrink correction is first-order, exact on a circle's arc but not on a wavy
    # side, whose crests it left flattened (a leaf's serrated side with crests of 36 px
    # radius: 0.13 px inside; the benchmark's polygons read 0.48 % narrow on average, 0.34 %
    # since the limit went from 12 to 24 working px)
    strong = _smooth_closed(raw, 3.0 * OFFSET_SMOOTH_POINTS)
    strong = strong + (strong - _smooth_closed(strong, 3.0 * OFFSET_SMOOTH_POINTS))
    far = _circular_min(radius, _FAR)
    r_min = STRONG_SMOOTH_MIN_RADIUS_WORKING_PX * scale
    gain2 = np.clip((far - r_min) / r_min, 0.0, 1.0)
    refined = once + gain[:, None] * shrink
    refined = refined + gain2[:, None] * (strong - refined)
    if from_coarse and _faint_and_noisy(offset_raw, good, width, np.abs(rel[rows, ch])):
        # its points follow noise (see FAINT_EDGE_MAX_CONTRAST): the outline stands, good to
        # about a working px as a coarse one is (see COARSE_EDGE_WIDTH_WORKING_PX)
        width = np.full(n, COARSE_EDGE_WIDTH_WORKING_PX * scale)
    return refined, width


def _faint_and_noisy(
    offset: np.ndarray, good: np.ndarray, width: np.ndarray, contrast_log: np.ndarray
) -> bool:
    """Whether a first pass's edge points follow noise on a faint outline: its median
    contrast (``contrast_log``, per point) under ``FAINT_EDGE_MAX_CONTRAST`` and its points
    scattered about their neighbours (the robust sigma of each offset less the median of the
    +-5 around it) by more than ``FAINT_EDGE_MIN_SCATTER`` of the edge's own median width."""
    if good.sum() < 11:
        return False
    if float(np.median(contrast_log[good])) >= FAINT_EDGE_MAX_CONTRAST:
        return False
    d = (offset - _circular_median(offset, 5, skip_nan=True))[good]
    scatter = 1.4826 * float(np.median(np.abs(d - np.median(d))))
    return scatter > FAINT_EDGE_MIN_SCATTER * max(float(np.nanmedian(width[good])), 1e-6)


def _tip_weight(pts: FloatArray) -> np.ndarray:
    """Per point of a closed outline, 0-1: how much it lies on an end that turns round within
    a few px (see ``TIP_TURN_RAD``), spread ``TIP_HALF_POINTS`` points either side."""
    chord = np.roll(pts, -1, axis=0) - np.roll(pts, 1, axis=0)
    ang = np.arctan2(chord[:, 1], chord[:, 0])
    h = TIP_HALF_POINTS
    turn = np.abs((np.roll(ang, -h) - np.roll(ang, h) + np.pi) % (2 * np.pi) - np.pi)
    lo, hi = TIP_TURN_RAD
    w = np.clip((turn - lo) / (hi - lo), 0.0, 1.0)
    return np.asarray(_circular_windows(w, h).max(axis=1))


def _cut_small_loops(pts: FloatArray, max_points: int) -> FloatArray:
    """The closed outline ``pts`` with every small loop cut off: where two of its segments at
    most ``max_points`` apart cross, the points between go and the crossing takes their place.

    An outline cannot cross itself; a few refined points that ran out onto a shadow's noise
    and back can (``shadows`` 60005: a grey rect's side with a loop 4 px out over 8 points,
    the rectangle resting on it, +9.8 % wide).
    """
    p = np.asarray(pts, float)
    for _ in range(len(p)):  # each pass cuts one loop (rare: most outlines have none)
        n = len(p)
        kmax = min(max_points, n // 2 - 1)  # the loop is the smaller part
        if kmax < 2:
            return p
        r = np.roll(p, -1, axis=0) - p  # segment i: p[i] -> p[i] + r[i]
        # a loop turns the outline by a full turn within it, a corner or a pen's round end
        # by half of one at most: only then are the segments' crossings looked for
        ring = np.concatenate([r, r[: kmax + 1]])  # the segments once round, and on
        ang = np.unwrap(np.arctan2(ring[:, 1], ring[:, 0]))
        win = np.lib.stride_tricks.sliding_window_view(ang, kmax + 1)[:n]
        if float((win.max(axis=1) - win.min(axis=1)).max()) < LOOP_MIN_TURN_RAD:
            return p
        ks = np.arange(2, kmax + 1)
        j = (np.arange(n)[:, None] + ks[None, :]) % n  # (n, K): segment i + k
        s_, q = r[j], p[j] - p[:, None, :]
        den = r[:, None, 0] * s_[..., 1] - r[:, None, 1] * s_[..., 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (q[..., 0] * s_[..., 1] - q[..., 1] * s_[..., 0]) / den
            u = (q[..., 0] * r[:, None, 1] - q[..., 1] * r[:, None, 0]) / den
        cross = (np.abs(den) > 1e-12) & (t > 0) & (t < 1) & (u > 0) & (u < 1)
        if not cross.any():
            return p
        i, kk = (int(v[0]) for v in np.nonzero(cross))
        k = int(ks[kk])
        x = p[i] + t[i, kk] * r[i]
        # the points i + 1 .. i + k (circularly) go; the crossing takes their place
        order = (i + 1 + k + np.arange(n - k)) % n  # from just after the loop round to i
        p = np.vstack([p[order], x[None, :]])
    return p


def _stop_at_others(
    lin: np.ndarray,
    mx: np.ndarray,
    my: np.ndarray,
    s: np.ndarray,
    scale: float,
    labels: np.ndarray,
    own: int,
) -> None:
    """In place: each profile (row of ``lin``), from its first outward sample on another
    object's label (``labels``, working copy, ``scale`` times smaller) on, repeats the sample
    before it."""
    h, w = labels.shape
    out = s > 0
    sx = np.clip(np.round((mx[:, out] + 0.5) / scale - 0.5).astype(np.intp), 0, w - 1)
    sy = np.clip(np.round((my[:, out] + 0.5) / scale - 0.5).astype(np.intp), 0, h - 1)
    lab = labels[sy, sx]
    blocked = (lab != 0) & (lab != own)
    rows = np.flatnonzero(blocked.any(axis=1))
    if len(rows) == 0:
        return
    first = int(np.argmax(out))  # index of the first outward sample in s
    for r in rows:
        j = first + int(np.argmax(blocked[r]))
        lin[r, j:, :] = lin[r, j - 1, :]


def _tone_shift_per_sigma(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """How far (in sigmas of the light's blur) an edge between encoded levels ``lo`` and
    ``hi`` (0-1) reads towards its dark side, under a tone curve of gamma ``_TONE_GAMMA``:
    the encoded halfway level's light, as a fraction of the step, through the inverse
    normal CDF (the standard library's: SciPy's ``special`` would cost a single photo
    0.2 s of import)."""
    a = np.clip(np.minimum(lo, hi), 1e-3, 1.0)
    b = np.clip(np.maximum(lo, hi), 1e-3, 1.0)
    la, lb = a**_TONE_GAMMA, b**_TONE_GAMMA
    mid = ((a + b) / 2.0) ** _TONE_GAMMA
    t = np.clip((mid - la) / np.maximum(lb - la, 1e-9), 1e-4, 0.5)
    return -np.asarray(_INV_NORMAL_CDF(t), dtype=float)


def _tone_shift_px(
    inside: np.ndarray, outside: np.ndarray, width: np.ndarray, tone: EdgeResponse
) -> np.ndarray:
    """Per outline point, the move (px, along the outward normal) that undoes the tone
    curve's shift of its edge (see :func:`refine_outline`'s ``tone``): towards the light
    side. ``inside``/``outside``: the point's levels (0-1) either side of its edge;
    ``width``: the points' edge widths (1 sigma px, NaN where none was found)."""
    marker = float(
        _tone_shift_per_sigma(np.array([tone.dark_level]), np.array([tone.light_level]))[0]
    )
    fin = np.isfinite(width)
    ratio = float(np.median(width[fin])) / tone.width_px if fin.any() else 1.0
    ratio = float(np.clip(ratio, 1.0 / _TONE_MAX_WIDTH_RATIO, _TONE_MAX_WIDTH_RATIO))
    shift = tone.shift_px * ratio * _tone_shift_per_sigma(inside, outside) / max(marker, 1e-6)
    return np.where(inside < outside, shift, -shift)


def _edge_offsets(
    o: np.ndarray, s: np.ndarray, ds: float, scale: float, contrast: np.ndarray, ok: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel edge position along each profile (rows of ``o``, rising object -> paper).

    ``R(s) = o(s + a) - o(s - a)`` is the rise across a short window (a ~ one pixel): it
    averages the noise away and, for a blurred or anti-aliased step, is symmetric about the
    edge whatever the blur. The edge is the outermost peak of R that climbs at least half
    the object/paper contrast (an object's wall, texture or print never lies outside its
    outline; a noise wiggle or a soft shadow never climbs that much in a pixel), located at
    the centroid of its lobe. Beyond the coarse outline (``OUTER_FREE_WORKING_PX``) a peak
    must climb ``OUTER_MIN_RISE_FRACTION`` of the contrast: a faint edge's noise cannot lead
    the outline out onto a penumbra's rise. Returns (offsets, edge widths as 1-sigma in px).
    """
    # neighbouring profiles are nearly parallel: averaging them along the outline halves the
    # noise before any edge is looked for
    kern = np.array([1.0, 2.0, 3.0, 2.0, 1.0]) / 9.0
    if len(o) >= 7 and _ROWAVG:
        ext = np.concatenate([o[-2:], o, o[:2]])
        o = sum(kern[i] * ext[i : i + len(o)] for i in range(5))
    inner = 2.5 * scale + 2.0
    outer = OUTER_FREE_WORKING_PX * scale
    offset, width = _edge_pass(o, s, ds, max(1.0, 0.8 * scale), np.abs(contrast), ok, inner, outer)
    again = ok & ~np.isfinite(offset)
    if again.any():  # a blurred edge: a wider window
        o2, w2 = _edge_pass(
            o[again],
            s,
            ds,
            max(2.0, 1.6 * scale),
            np.abs(contrast[again]),
            ok[again],
            outer_px=outer,
        )
        offset[again], width[again] = o2, w2
    return offset, width


def _edge_pass(
    o: np.ndarray,
    s: np.ndarray,
    ds: float,
    half_window_px: float,
    contrast: np.ndarray,
    ok: np.ndarray,
    inner_px: float = 1e9,
    outer_px: float = 1e9,
) -> tuple[np.ndarray, np.ndarray]:
    n, k = o.shape
    m = max(2, round(half_window_px / ds))
    r = np.full_like(o, -1e30)
    r[:, m : k - m] = o[:, 2 * m :] - o[:, : k - 2 * m]
    # the outline lies within a few working pixels inside the coarse contour (s = 0): edges
    # deeper inside are the object's own texture or print, however strong
    r[:, s < -inner_px] = -1e30
    rmax = r.max(axis=1)
    ok = ok & (rmax >= 0.3 * contrast)
    need = np.maximum(0.6 * rmax, 0.25 * contrast)
    peak = np.zeros_like(o, dtype=bool)
    peak[:, 1:-1] = (
        (r[:, 1:-1] >= r[:, :-2]) & (r[:, 1:-1] > r[:, 2:]) & (r[:, 1:-1] > need[:, None])
    )
    # beyond the coarse outline's edge band only a clear step counts (see OUTER_FREE_WORKING_PX)
    peak &= ~((s > outer_px)[None, :] & (r < OUTER_MIN_RISE_FRACTION * contrast[:, None]))
    has = peak.any(axis=1) & ok
    rows = np.arange(n)
    j = (k - 1) - np.argmax(peak[:, ::-1], axis=1)
    rpk = r[rows, j]
    thr = 0.5 * rpk
    above = r > thr[:, None]
    breaks = np.cumsum(~above, axis=1)
    lobe = above & (breaks == breaks[rows, j][:, None])
    wgt = np.where(lobe, r - thr[:, None], 0.0)
    tot = wgt.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        offset = np.where(has & (tot > 0), (wgt * s[None, :]).sum(axis=1) / tot, np.nan)
        var = (wgt * (s[None, :] - offset[:, None]) ** 2).sum(axis=1) / tot
    # lobe rms -> edge sigma: remove the window's own spread (uniform over 2a)
    a_px = m * ds
    sig2 = np.maximum(var * 2.5 - a_px**2 / 3.0, 0.04)
    return offset, np.where(np.isfinite(offset), np.sqrt(sig2), np.nan)


def _smooth_offsets(offset: np.ndarray, normal: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing of offsets along a closed outline, across neighbours whose normals
    agree within 30 degrees (a bilateral filter on the outline's direction)."""
    n = len(offset)
    r = min(int(np.ceil(2.5 * sigma)), max(1, n // 2 - 1))
    acc = np.zeros(n)
    wsum = np.zeros(n)
    for k in range(-r, r + 1):
        wk = np.exp(-0.5 * (k / sigma) ** 2)
        nb = np.roll(normal, -k, axis=0)
        same = np.einsum("ij,ij->i", normal, nb) > 0.866
        w = wk * same
        acc += w * np.roll(offset, -k)
        wsum += w
    return acc / np.maximum(wsum, 1e-12)


def _smooth_1d(v: np.ndarray, sigma: float) -> np.ndarray:
    """Circular Gaussian smoothing of a closed sequence."""
    n = len(v)
    if sigma <= 0 or n < 5:
        return v
    r = min(int(np.ceil(3 * sigma)), n // 2 - 1)
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    ext = np.concatenate([v[-r:], v, v[:r]])
    return np.asarray(np.convolve(ext, k, mode="valid"))[:n]


def _short_runs(mask: np.ndarray, max_len: int) -> np.ndarray:
    """The True runs of a circular boolean sequence that are at most ``max_len`` long."""
    out = np.zeros(len(mask), bool)
    for start, length in _circular_runs(mask):
        if length <= max_len:
            out[_circular_span(start, length, len(mask))] = True
    return out


def _median_rows(a: np.ndarray) -> np.ndarray:
    """``np.median(a, axis=1)``, the same values (NaN where a row holds one), by sorting:
    several times faster over short rows."""
    srt = np.sort(a, axis=1)
    k = srt.shape[1]
    mid = srt[:, k // 2] if k % 2 else 0.5 * (srt[:, k // 2 - 1] + srt[:, k // 2])
    return np.where(np.isnan(srt[:, -1]), np.nan, mid)  # NaNs sort last


def _circular_windows(v: np.ndarray, half: int) -> np.ndarray:
    """(n, 2 half + 1) windows of a closed outline's values, centred on each point (wrapping
    round; any length)."""
    n = len(v)
    return np.asarray(v[(np.arange(n)[:, None] + np.arange(-half, half + 1)[None, :]) % n])


def _circular_min(v: np.ndarray, half: int) -> np.ndarray:
    """Running minimum over ``2 half + 1`` points of a closed outline's values."""
    return np.asarray(_circular_windows(v, half).min(axis=1))


def _circular_median(v: np.ndarray, half: int, *, skip_nan: bool = False) -> np.ndarray:
    """Running median over ``2 half + 1`` points of a closed outline's values (NaNs left out
    with ``skip_nan``; an all-NaN window gives NaN)."""
    win = _circular_windows(v, half)
    out = _median_rows(win)
    if skip_nan:
        gaps = np.isnan(out)  # only windows holding a NaN: nanmedian is ~20x slower
        if gaps.any():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN windows
                out[gaps] = np.nanmedian(win[gaps], axis=1)
    return out
