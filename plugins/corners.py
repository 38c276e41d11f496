"""Corner channels (spec ``#chunk-crnr``): sharp corners of region boundaries, found from the raster.

Region fields are signed distances, sampled bilinearly: near a vertex the distance is not
linear in position, so a polygon's corner comes out rounded within about a texel of its tip.
Here, as in msdfgen's multi-channel fields (Chlumsky 2015), two extra channels hold at texels
near each corner the *pseudo-distances* to the two straight edges that meet there: signed
distances to the edges' lines, which are linear and so reproduced exactly by bilinear
filtering. A renderer takes the median of the two and the region difference ``S``: the median
of the two lines' distances and the true distance is the distance to the sharp corner (the
smaller one for a convex corner of the positive side, the larger for a concave one).

Channel values, in the region fields' normalisation (``P = 2 q - 1`` is a distance in units of
``region_spread`` texels, oriented positive inside the region of the lower of the two slots):

- in a corner's **zone** (texel centre within :data:`ZONE` texels of the vertex): the two edges'
  pseudo-distances ``p1``, ``p2``;
- in its **ring** (the next :data:`RING` texels): both ``S`` itself (``f_low - f_high`` of the
  texel), so that a pixel between zone and ring texels still takes the edges' value wherever
  the fields agree with them;
- elsewhere **neutral** ``(1, -1)`` (bytes 255, 0): ``median(1, -1, S) = S``, the file draws as
  without the channels, also where neutral texels are filtered with ring ones.

Zone and ring texels are written only where the corner's two slots are the two largest
fields at the texel and at its eight neighbours (so every pixel whose bilinear taps reach the
texel selects that pair); elsewhere the texels stay neutral: junctions of three regions keep
today's drawing.

Corners are found on each slot's region mask at input resolution: OpenCV traces its contours
(``cv2.findContours``) and simplifies them (``cv2.approxPolyDP``); a vertex whose two sides turn
by at least ``min_turn`` degrees and are straight (the contour's sub-pixel edge points, from the
antialiased source, lie within ``straightness`` pixels of the fitted line: RMS plus the bow of a
parabola through them, so that a gently curved side is no straight one) and long enough
(``min_side`` texels) is a corner; its two lines are least-squares fits to the edge points of
each side, away from the vertex, and the vertex is where they cross. A blunt tip that the
simplification cut with one short side is one corner. The edge points around the vertex must
follow the two lines to their crossing (:func:`_on_wedge`): a corner rounded in the art, or a
bevel, is left as the fields draw it (sharpening it would be an error, not a gain).

**Curved tips** (a leaf's, a flame's, a crescent's; ``curved=True``): where a simplified vertex
that is no such corner turns by ``min_turn`` or more, each of its two sides' sub-pixel edge
points up to :data:`CURVED_REACH` texels from the tip is fitted by a parabola in the side's own
frame (RMS ``straightness``). The two curves' tangents cross at the vertex; each side is then
the curve ``v = a u^2`` off its tangent (``u`` along the tangent into the side, ``v`` inward),
and its pseudo-distance is the distance to that curve where ``u > 0``, to the tangent beyond
the tip (msdfgen's pseudo-distance of a curved edge, extended along its end tangent). The edge
points around the tip must follow the two curves to the crossing, as for straight corners.
Straight corners have ``a = 0`` and keep the lines' exact pseudo-distances.

**Outline corners** (spec ``#outline-corners``, version 1.7, the ``sCRN`` chunk; a RelSDF 3
outline, ``outline=`` and ``outline_field=``): the corners of the outline mask's boundary are
found the same way (:func:`_outline_corners`, with two more tests: a turn of
:data:`STROKE_MIN_TURN`, and the contour reaching the vertex, :data:`TIP_REACH`), and their
texels hold the two edges' *relative* distances ``X_i = 1 - d_i / w`` (``q = (X + 1) / (R + 1)``;
``w`` fitted to the stored ``f / w`` beside each edge), which the renderer takes the median of
with the outline's ``f / w``. A texel whose outline sample is below the maximum is in *outline
mode* (:func:`outline_mode`) and may hold only outline corners; region corners go only to
texels whose 3 x 3 neighbourhood is out of it, outline corners only where it is all in it.
Around an outline corner, saturated outline samples are lowered by one step to put them in
outline mode (in place, in ``outline_field``). Outline corners also take curved tips (radii
down to :data:`STROKE_MIN_RADIUS`), and a straight outline corner whose side bends near the tip
(:func:`_bent`) is also tried as a tip of curves.

**The check at input resolution** (``check=True``, :func:`_scores`): the input is the fields'
2x, so the encoder can see what each corner does at 2x. The pixels around each corner are
drawn by the spec's rule (the median, a box-filter ramp) from the channels as they will be
stored, with and without the corner, and compared with the source's own coverage (each pixel's
colour between the colours on the two sides of the edge, its error weighted by their
difference); a corner that draws them worse is left out, and the channels written again. The
same pixels are also drawn at 8x (:data:`FINE` x :data:`FINE` sub-pixels each, averaged back): a
corner that costs at 2x and is better at 8x (an acute tip, whose box ramp fades beyond the vertex
over ``1 / sin(angle / 2)`` pixels at 2x and a quarter of that at 8x) is kept while the gains at 2x
of the corners that gain there pay for it (:data:`BUDGET`). Each
outline corner has candidates, tried at once and the best kept: its edges' ``X_i`` with the
drawn edge on the fitted edge line (``a_i`` = 1) or where the stored field puts it (``a_i``
fitted), and for a bent corner the same for its straight lines; a tip of curves is also refitted
from its sides' edge points near the tip (:data:`SHORT_REACH`: a curve and its tangents), and a
straight corner's lines from its sides' edge points near the tip (:data:`NEAR_SPAN`), models that
are kept only where they beat the corner's own by :data:`PREFERENCE`, over all pixels at 2x and
drawn at 8x (:func:`_pick`). Zone
texels are rounded to 8 bits so that the filtered edge stays on the line (:func:`_rounded`).

**Small features** (a letter's corners): a side too short for the fit's margins (a texel and a
half and a pixel from either end: about 5.5 texels of side at 2 input pixels a texel) is fitted
with less left out where it turns at both its ends, and makes a corner with its neighbour where
no other corner is (:func:`_contour_corners`).
"""

from __future__ import annotations

import cv2
import numpy as np

from mcdf import hookimpl

#: Texels from a vertex within which the channels hold the edges' pseudo-distances.
ZONE = 2.5
#: The zone of an outline corner (texels): wider, since near an acute miter the stroke's field
#: narrows the line well before the tip (its skeleton's spur runs into the tip with a falling
#: half width), which the two edges' pseudo-distances put right.
STROKE_ZONE = 4.0
#: Least turn (degrees) of an outline corner. (65 before the check at input resolution,
#: :func:`_costly`: OpenMoji's 135-degree joins are hardly rounded by the field, and sharpening
#: them cost 0.1 dB at 2x on 1F335; the check now leaves out such corners, and the 127-degree
#: corners of chevrons-stroke, which the field rounds visibly, are sharpened.)
STROKE_MIN_TURN = 50.0
#: Texels beyond the zone in which they hold S (the transition back to neutral).
RING = 1.5
#: Texels along each side of a curved tip whose edge points the side's parabola is fitted to.
CURVED_REACH = 6.0
#: Texels along each side of an outline corner's tip of curves whose edge points are fitted again,
#: for the check's other candidates (:func:`_curved_tips`): a side that runs straight into the tip
#: and bends further on (OpenMoji 1F335's spines, 1F409's holes) is a parabola over
#: :data:`CURVED_REACH` texels whose curvature and tangent at the tip are the far bend's, and the tip
#: came out thin and bent.
SHORT_REACH = 3.0
#: Smallest radius of curvature (texels) of a curved tip's side near the tip: three times the
#: fitting reach, so that the side turns by at most some 20 degrees where its parabola is
#: fitted. Tighter curves (lettering, small rounded parts at 256 texels: OpenMoji 1F6D1's "STOP",
#: radii of 8-18 texels) were modelled badly and lost 0.9 dB at 2x; tips of the curved
#: benchmark art fit radii of 24-1200 texels.
MIN_RADIUS = 3.0 * CURVED_REACH
#: Largest radius (texels) at which a straight corner's side counts as bent near its tip
#: (:func:`_bent`; outline corners): the corner is then tried as a tip of curves. (Region
#: corners keep their lines: on star8 it cost 0.02x.) The edge points' noise (RMS
#: about 0.2 px) fits radii of 33-40 texels near the straight tips of star5-stroke; the curved
#: sides of OpenMoji 1F409's holes 23. A narrow margin: the check at input resolution stands behind it.
STRAIGHT_RADIUS = 28.0
#: The same for a curved outline corner (texels): the tips of fills under strokes (OpenMoji
#: 1F409's spikes, radii 7-19 texels) are sharpened; a misfit is left out by the check at
#: input resolution (:func:`_costly`).
STROKE_MIN_RADIUS = 6.0
#: Outline mode (spec #chunk-crnr, version 1.7): texels whose stored RelSDF 3 sample is below
#: its maximum (``f / w`` < R = 5) hold outline corners; the others region corners. Around an
#: outline corner the writer lowers saturated samples by one step (``f / w`` 4.98 for 8 bits,
#: which no cutoff of 0.02 or more draws) to put them in outline mode: near an acute tip the
#: outline saturates within two texels.
MODE_REACH = 1.0
#: RelSDF 3's range R (spec metric 5): an outline corner channel ``q`` is ``f / w`` = ``(R + 1) q - 1``.
OUTLINE_RANGE = 5.0
#: Print the outline corners' fits (development).
DEBUG = False
#: Largest RMS (f / w) of an outline corner's side fit: near an acute miter the stored field
#: follows the skeleton's spur, not the side's line (star8-stroke: 0.4).
FIT_RMS = 0.5
#: Largest distance (input pixels) from an outline corner's vertex to the contour's nearest
#: sub-pixel edge point, times the sine of half the corner's angle: sharp tips of the polygon
#: art 0.05-0.77, a rounded one of OpenMoji 1F53C (radius about 3 pixels) 0.87. A narrow margin.
TIP_REACH = 0.8
#: Half the width (pixels) to which an acute tip narrows where its mask ends (:func:`_tip_of_curves`).
TIP_NARROW = 0.25
#: Rounds of the check at input resolution (:func:`_costly`): corners that cost are left out,
#: and the channels of the others written again (their zones and rings change), then checked again.
CHECK_ROUNDS = 2
#: Share of a corner's score without the channels by which a model other than its own (a refit
#: near the tip, a bent corner's lines, a straight corner's lines from near the tip) must beat it to be
#: kept: its score over all pixels at input resolution plus drawn at 8x, averaged back (:func:`_pick`).
PREFERENCE = 0.1
#: Share of the gains at input resolution of the corners that gain there which the corners that cost
#: there but gain at 8x may spend (:func:`_costly`).
BUDGET = 0.5
#: Share of a corner's score drawn at 8x without the channels within which the 8x drawing, averaged back
#: to the input's pixels, is no worse with them (:func:`_costly`): the average hides what a sharp tip
#: changes within a pixel (OpenMoji 1F3F7's tag corner: 0.9 % worse so, 5.8 -> 4.4 levels in its disc at 8x).
FINE_NOISE = 0.02
#: The same as an amount (the check's units: a squared coverage error times the colour difference): one
#: pixel's coverage off by 0.1 at a colour difference of 1. Where the fields alone draw a corner's window
#: almost right at 2x the share says nothing: star8-stroke's inner corners, 0.0116 -> 0.0124 averaged
#: back from 8x (7 %), 11.1 -> 4.2 levels in their discs at 8x.
FINE_FLOOR = 0.01
#: Half widths beyond a concave outline corner that the stroke must cover (:func:`_pinched`).
PINCH = 1.6


def polygon_corners(
    layer,
    slot_map: np.ndarray,
    fields: np.ndarray,
    *,
    spread: float,
    min_turn: float = 50.0,
    min_side: float = 2.0,
    straightness: float = 0.3,
    curved: bool = True,
    outline=None,
    outline_field: np.ndarray | None = None,
    check: bool = True,
) -> np.ndarray | None:
    """Corner channels for region boundaries whose corners are vertices of straight edges.

    Parameters
    ----------
    layer : mcdf.stages.FlatImage
        The colour layer the regions came from; its ``signed_distance`` places edges with
        sub-pixel accuracy.
    slot_map : (H, W) ndarray of int
        The slot (0-3: region ID - 1, after the encoder's slot order) of every input pixel.
    fields : (4, h, w) ndarray of float32 in [0, 1]
        The region fields as stored (quantised), slot order as ``slot_map``.
    spread : float
        ``region_spread`` in texels.
    min_turn : float
        Degrees the boundary must turn at a vertex for it to be a corner. Obtuse corners (an
        octagon's 45 degrees) are hardly rounded by the fields, and a vertex placed a fraction
        of a pixel off costs more there than sharpening gains (OpenMoji 1F6D1).
    min_side : float
        Texels each of the two sides must run straight from the vertex.
    straightness : float
        Largest distance (input pixels) of a side's edge points from its line, RMS plus bow (or,
        for a curved tip, RMS from its parabola).
    curved : bool
        Also sharpen tips where curved sides meet (module docstring).
    outline : mcdf.stages.Outline, optional
        The outline stage's result (its ``mask`` and sub-pixel ``signed_distance``), for a
        RelSDF 3 outline (metric 5): the corners of the strokes' edges are found on its mask
        (version 1.7, *outline corners* in the module docstring).
    outline_field : (h, w) ndarray of uint8 or uint16, optional
        The outline channel's samples as stored (``f / (w R)``), with ``outline``. Where outline
        corners are written, saturated samples around them are lowered by one step **in place**
        (outline mode, :data:`MODE_REACH`).
    check : bool
        Leave out every corner that draws its surroundings at input resolution (2x of 256
        fields from 512) further from the source than the fields alone (:func:`_costly`).

    Returns
    -------
    (2, h, w) ndarray of float32 in [0, 1], or None
        The two corner channels' normalised values; None when no corner was found.
    """
    _, h, w = fields.shape
    height, width = slot_map.shape
    sx, sy = width / w, height / h  # input pixels per texel
    px = 0.5 * (sx + sy)
    corners, smaller = [], []  # corners, and those of short sides (small features')
    distances = {}  # each slot's sub-pixel signed distance, for the check at input resolution
    for k in range(4):
        mask = slot_map == k
        if not mask.any() or mask.all():
            continue
        sd = layer.signed_distance(mask, limit=4.0)
        distances[k] = sd
        gy, gx = np.gradient(np.where(np.abs(sd) < 8, sd, np.sign(sd) * 8).astype(np.float32))
        contours, _ = cv2.findContours(mask.view(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
        for contour in contours:
            small = []
            found = _contour_corners(contour[:, 0, :], sd, gx, gy, px, min_turn, min_side * px, straightness,
                                     curved, small=small)
            for group, kept in ((found, corners), (small, smaller)):
                for vertex, lines in group:
                    other = _slot_outside(slot_map, vertex, lines, k)
                    if other is None:
                        continue
                    if other < k:  # orient towards the lower slot: positive inside it
                        lines = tuple(_flipped(edge) for edge in lines)
                    kept.append((vertex, lines, min(k, other), max(k, other)))
    corners = _distinct(corners + smaller, px)  # a small feature's corner where no other slot's is
    strokes = []
    original = None
    if outline_field is not None:
        original = outline_field.copy()
        if outline is not None and outline.mask.any():
            strokes = _outline_corners(outline, original.astype(np.float32) / np.float32(np.iinfo(original.dtype).max),
                                       px, max(min_turn, STROKE_MIN_TURN), min_side * px, straightness, curved,
                                       (sx, sy))
    if not corners and not strokes:
        return None
    scale = (sx, sy)
    pairs = _pair_codes(fields)
    clear = None
    observed = None
    if check and layer.source is not None:  # premultiplied RGBA of the antialiased input, float32
        observed = np.asarray(layer.source, np.float32) / np.float32(255.0)
        observed[..., :3] *= observed[..., 3:4]
    if strokes and check:  # pixels by transparency: there a stroke's edge shows over light backgrounds only
        clear = cv2.dilate((np.asarray(layer.palette)[layer.labels][..., 3] == 0).view(np.uint8),
                           np.ones((7, 7), np.uint8)).astype(bool)
    checking = (slot_map, distances, None if outline is None else outline.signed_distance, scale)
    memo = {}  # the source's coverage of each corner's window, for every call of the check
    # each outline corner's candidates: its fits with the offset 1 or fitted, for each of its lines
    options = [[(v, lines, fit, alt), (v, lines, alt, fit)]
               + [c for v2, l2, f2, a2 in others for c in ((v2, l2, f2, a2), (v2, l2, a2, f2))]
               for v, lines, fit, alt, others in strokes]
    strokes = [o[0] for o in options]
    if check and strokes:  # the best candidate of each at input resolution (all tried at once, by rank;
        # the channels rounded to the nearest step: the rounding for the filtered edge is for the result)
        margins, wide = [], []
        others = {len(corners) + i for i, o in enumerate(options) if len(o) > 2}  # other models: drawn at 8x too
        for rank in range(max(len(o) for o in options)):
            candidate = [o[min(rank, len(o) - 1)] for o in options]
            channels, stored = _channels(corners, candidate, fields, spread, scale, original, pairs, rounding=False)
            new = {len(corners) + i for i, o in enumerate(options) if len(o) > rank}  # the others' are scored
            fine, overall = {}, {}
            got = {} if channels is None else _scores(channels, corners, candidate, fields, stored, *checking,
                                                       clear=clear, observed=observed, only=new, memo=memo,
                                                       fine=fine, every=others, overall=overall)
            margins.append([np.subtract(*got.get(len(corners) + i, (0.0, 0.0))[::-1]) for i in range(len(strokes))])
            # the other models' margins: over all pixels at 2x and drawn at 8x, averaged back (the same units)
            both = {j: tuple(np.add(overall.get(j, got[j]), fine.get(j, (0.0, 0.0)))) for j in got}
            wide.append([np.subtract(*both.get(len(corners) + i, (0.0, 0.0))[::-1]) for i in range(len(strokes))])
            if rank == 0:
                without = [both.get(len(corners) + i, (0.0, 0.0))[0] for i in range(len(strokes))]
        strokes = [o[_pick([margins[r][i] for r in range(len(o))], [wide[r][i] for r in range(len(o))], without[i])]
                   for i, o in enumerate(options)]
        strokes = _placed(strokes, corners, fields, spread, scale, original, pairs, checking, clear=clear,
                          observed=observed, memo=memo)
    current = None  # the channels of the corners as they are, once drawn
    previous = None  # the last round's channels and scores: a corner whose texels did not change keeps its scores
    for _ in range(CHECK_ROUNDS if check else 0):
        current = channels, stored = _channels(corners, strokes, fields, spread, scale, original, pairs)
        if channels is None:
            break
        worse, previous = _costly(channels, corners, strokes, fields, stored, *checking, clear=clear,
                                  observed=observed, memo=memo, previous=previous)
        if DEBUG:
            print("costly", len(corners), len(strokes), sorted(worse))
        if not worse:
            break
        count = len(corners)
        corners = [c for i, c in enumerate(corners) if i not in worse]
        strokes = [c for i, c in enumerate(strokes) if count + i not in worse]
        current = None
    channels, stored = _channels(corners, strokes, fields, spread, scale, original, pairs) if current is None else current
    if outline_field is not None and channels is not None:
        outline_field[...] = stored
    return channels


def _placed(strokes, corners, fields, spread, scale, original, pairs, checking, **options):
    """The outline corners with each acute tip's vertex moved along its axis (:data:`TIP_SHIFTS`) to
    where the tip drawn at 8x (:data:`FINE`), averaged back to the input's pixels, is nearest the
    source's coverage (:func:`_scores`). An acute tip's vertex is the crossing of two lines or
    tangents fitted away from it, which magnifies their error along the axis by ``1 / sin(angle / 2)``,
    and crossings up to :data:`TIP_NARROW` beyond the contour's tip are taken: OpenMoji's gaps between
    strokes came out up to a pixel too long at 8x. A tip whose moves all draw it further from the
    source keeps its vertex."""
    # tips of less than 60 degrees, where the crossing doubles the lines' error or more (a right angle's
    # vertex moved along its bisector leaves both edges: OpenMoji 1F39A's square corners came out round)
    acute = [i for i, (_, lines, *_) in enumerate(strokes) if float(lines[0][0] @ lines[1][0]) < -0.5]
    if not acute:
        return strokes
    count = len(corners)
    sx, sy = checking[-1]
    # shorter: a convex tip's vertex back along -(n1 + n2), a concave one's (a gap's tip) along +(n1 + n2)
    inward = {i: -1.0 if _is_convex(strokes[i][0], strokes[i][1], checking[2], 0.5 * (sx + sy)) else 1.0
              for i in acute}
    margins = {}  # (shift, corner) -> the 8x drawing's margin over the fields alone
    for shift in (0.0, *TIP_SHIFTS):
        candidate = list(strokes)
        for i in acute:
            candidate[i] = _shifted(strokes[i], inward[i] * shift)
        channels, stored = _channels(corners, candidate, fields, spread, scale, original, pairs, rounding=False)
        if channels is None:
            return strokes
        fine = {}
        _scores(channels, corners, candidate, fields, stored, *checking, only={count + i for i in acute}, fine=fine,
                every=True, **options)
        for i in acute:
            if count + i in fine:
                margins[shift, i] = fine[count + i][1] - fine[count + i][0]
    out = list(strokes)
    for i in acute:
        tried = [(margins[shift, i], k, shift) for k, shift in enumerate((0.0, *TIP_SHIFTS)) if (shift, i) in margins]
        if DEBUG:
            print("placed", strokes[i][0], [(round(float(m), 4), shift) for m, _, shift in tried])
        if tried:
            out[i] = _shifted(strokes[i], inward[i] * min(tried)[2])
    return out


#: Moves (input pixels) of an acute outline tip's vertex along its axis, shortening the tip, that
#: :func:`_placed` tries. (Both ways, 1 and 0.5 px, was tried: on OpenMoji 1F409 the 8x drawing's
#: score, whose differences there are small, lengthened a gap's tip that was right into a thin spur.)
TIP_SHIFTS = (0.5, 1.0)


def _shifted(stroke, shift):
    """An outline corner with its vertex and both edges moved by ``shift`` pixels along its bisector
    (``n1 + n2``, the edges' outward normals): the same angle and curves, the tip further out or in."""
    if shift == 0.0:
        return stroke
    vertex, lines, *rest = stroke
    axis = lines[0][0] + lines[1][0]
    axis = shift * axis / max(float(np.hypot(*axis)), 1e-9)

    def moved(edge):
        n, c = edge[0], edge[1]
        if len(edge) == 2:
            return n, c + float(n @ axis)
        return n, c + float(n @ axis), edge[2], edge[3], edge[4] + axis

    return (vertex + axis, tuple(moved(e) for e in lines), *rest)


def _pick(margins, wide, without) -> int:
    """The candidate of an outline corner to keep: the better of the corner's own two fits (ranks 0
    and 1) by their margins at input resolution (``margins``: score with the channels less score
    without), unless another model of it (its tip refitted near the tip, its straight lines, its lines
    from near the tip: ranks 2 on) is better than that one by :data:`PREFERENCE` of the score without
    (``without``) in ``wide``: the margins over all pixels at 2x plus those drawn at 8x, averaged back.
    The check at 2x tells the models apart by a few per cent where their tips differ at 8x (OpenMoji
    1F34D's leaves: a short fit 2 % better at 2x, 55 % worse in the disc at 8x), and between ink and
    transparency, where a dark background's pixels count (``clear``), their margins all tie at 0
    (1F34D's gap tip at (1319, 391): its lines from near the tip, 21.7 -> 7.1 levels in its disc)."""
    best = int(np.argmin(margins[:2]))
    if len(margins) > 2:
        other = 2 + int(np.argmin(wide[2:]))
        if wide[other] < wide[best] - PREFERENCE * without:
            return other
    return best


def _costly(channels, corners, strokes, fields, stored, *checking, previous=None, **options):
    """The corners whose channels cost (:func:`_scores`), and what the next round needs (``previous``).

    A corner that draws its surroundings at input resolution further from the source than the
    fields alone is left out where it does so drawn at 8x too (:data:`FINE`: a wrong model, a vertex
    placed off, a corner the art rounds), and where it is better at 8x (an acute tip, whose box ramp
    fades beyond the vertex over ``1 / sin(angle / 2)`` pixels at 2x and a quarter of that at 8x)
    but the gains at input resolution of the corners that gain there do not pay for it: they pay
    :data:`BUDGET` of theirs, for those with the most gain at 8x for their cost first. (Leaving out
    the corners that gain at 2x but not at 8x as well cost star8-stroke's sharp tips: 8x differences
    of 1-10 % there are the model's noise.) ``previous`` (the last call's)
    lets a corner none of whose texels changed since keep its scores (the same numbers, not drawn again).

    (Session 8 kept corners up to 25 % worse at 2x while the others' gains paid for them, without
    the test at 8x: on OpenMoji 1F335 the discs at 8x rose 0.87x -> 0.89x and the 2x PSNR over white
    fell under the fields' alone. The test at 8x leaves out the wrong models among them.)"""
    everyone = list(corners) + list(strokes)
    kept, only = {}, None
    if previous is not None:
        changed = np.any(channels != previous[0], axis=0)
        if stored is not None:
            changed |= stored != previous[1]
        # a texel reaches the pixels of its bilinear cell, bicubic taps two texels on
        changed = cv2.dilate(changed.view(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)
        sx, sy = checking[-1]
        px = 0.5 * (sx + sy)
        only = set()
        for i, corner in enumerate(everyone):
            reach = ((ZONE if i < len(corners) else STROKE_ZONE) + RING + 1.0) * px
            (x, y), key = corner[0], _corner_key(corner, i >= len(corners))
            x0, x1 = max(0, int((x - reach) / sx - 1)), int(np.ceil((x + reach) / sx)) + 1
            y0, y1 = max(0, int((y - reach) / sy - 1)), int(np.ceil((y + reach) / sy)) + 1
            if key in previous[2] and not changed[y0:y1, x0:x1].any():
                kept[i] = previous[2][key]
            else:
                only.add(i)
    fine = {}
    scores = _scores(channels, corners, strokes, fields, stored, *checking, fine=fine, only=only, **options)
    for i, (score, fine_score) in kept.items():
        scores[i] = score
        if fine_score is not None:
            fine[i] = fine_score
    scores = dict(sorted(scores.items()))
    state = (channels, stored, {_corner_key(everyone[i], i >= len(corners)): (scores[i], fine.get(i)) for i in scores})
    worse, costly, gains = set(), [], 0.0
    for i, (before, after) in scores.items():
        before_f, after_f = fine.get(i, (before, after))
        if after <= before + 1e-6:
            gains += before - after
        elif after_f - before_f < max(FINE_NOISE * before_f, FINE_FLOOR):
            costly.append(i)  # costly at 2x, better at 8x (an acute tip's fade) or no worse there
        else:
            worse.add(i)  # worse at 8x too: a wrong model
    budget = BUDGET * gains
    for i in sorted(costly, key=lambda i: -(fine[i][0] - fine[i][1]) / (scores[i][1] - scores[i][0])):
        cost = scores[i][1] - scores[i][0]
        if cost <= budget:
            budget -= cost
        else:
            worse.add(i)
    return worse, state


def _corner_key(corner, stroke: bool) -> tuple:
    """What a corner's scores are kept under between rounds of the check (:func:`_costly`): its kind
    and every number of it (vertex, edges, fits, slots), so that a corner keeps its scores for as
    long as it is the same corner, whatever its place in the list (the rounds leave corners out)."""
    numbers = []

    def walk(item):
        if isinstance(item, (tuple, list)):
            for part in item:
                walk(part)
        else:
            numbers.append(np.asarray(item, np.float64).ravel())

    walk(corner)
    return stroke, np.concatenate(numbers).tobytes()


def _scores(channels, corners, strokes, fields, stored, slot_map, distances, outline_sd, scale, clear=None,
            observed=None, only=None, memo=None, fine=None, every=False, overall=None) -> dict:
    """How far from the source each corner (numbered region corners first, then outline corners)
    draws the pixels around it at input resolution: {number: (without, with the channels)}.

    The model is the spec's rule (#render-shading) at the input's pixel centres, with the
    channels as stored (8 bits): a region corner's box coverage of its lower slot from ``M =
    median(P1, P2, S)`` (``S`` the bilinear region difference; :func:`_coverage`), an outline
    corner's coverage from ``median(X1, X2, X)`` (``X`` from Catmull-Rom-like bicubic taps of
    ``(R t)^2``), each against the source's coverage (:func:`_observed_coverage`). A corner's score is the squared coverage error of the pixels within its reach, each times the
    colour difference that it makes (:func:`_observed_coverage`); a corner that is worse with the
    channels than without (a vertex placed off, a corner the art rounds, a tip that the fitted
    lines overshoot) costs PSNR at 2x and draws a wrong tip at 8x. An outline corner's score
    with the channels is the worse of those over all pixels and over the pixels away from
    transparency (``clear``, bool (H, W)): over a background as dark as the ink only those show.
    ``only``: the numbers of the corners to score (default all); ``memo``: a dict that keeps the
    source's coverage of each window between calls (it depends on the window alone); ``fine``: a
    dict to which the costly corners' scores drawn at 8x are added (:data:`FINE`, :func:`_costly`), and
    with ``every`` those of every corner scored (:func:`_placed`), or with a set ``every`` those of the
    outline corners of these numbers only; ``overall``: a dict to which the outline
    corners' scores over all pixels are added where the pixels away from transparency gave theirs."""
    if not corners and not strokes:
        return {}
    sx, sy = scale
    px = 0.5 * (sx + sy)
    height, width = slot_map.shape
    k = np.round(channels * np.float32(255.0)) / np.float32(255.0)  # as the file stores them
    mode = None if stored is None else outline_mode(stored)
    scores = {}
    for i, (vertex, _, low, high) in enumerate(corners):
        if only is not None and i not in only:
            continue
        got = _pixels(vertex, (ZONE + RING + 1.0) * px, scale, width, height)
        if got is None:
            continue
        (rows, cols), u, v, near = got
        s = _remap(fields[low] - fields[high], u, v)
        gl, gh = _gradient(_remap(fields[low], u, v)), _gradient(_remap(fields[high], u, v))
        ramp = (np.abs(gl[0]) + np.abs(gh[0]), np.abs(gl[1]) + np.abs(gh[1]))  # the two fields' change
        p1, p2 = (2.0 * _remap(c, u, v) - 1.0 for c in k)
        m = np.maximum(np.minimum(p1, p2), np.minimum(np.maximum(p1, p2), s))
        if mode is not None:
            m = np.where(_remap(mode.view(np.uint8), u, v, cv2.INTER_NEAREST) > 0, s, m)
        truth, weight = _memo_coverage(memo, ("region", low), observed, distances[low], rows, cols)
        sel = near & ((slot_map[rows, cols] == low) | (slot_map[rows, cols] == high))
        scores[i] = (_error(_coverage(s, ramp), truth, sel, weight), _error(_coverage(m, ramp), truth, sel, weight))
        if fine is not None and scores[i][1] > scores[i][0] + 1e-6:  # costly: drawn at 8x too (FINE), averaged back
            fu, fv = _fine(rows, cols, scale)
            s = _remap(fields[low] - fields[high], fu, fv)
            gl, gh = _gradient(_remap(fields[low], fu, fv)), _gradient(_remap(fields[high], fu, fv))
            ramp = (np.abs(gl[0]) + np.abs(gh[0]), np.abs(gl[1]) + np.abs(gh[1]))
            p1, p2 = (2.0 * _remap(c, fu, fv) - 1.0 for c in k)
            m = np.maximum(np.minimum(p1, p2), np.minimum(np.maximum(p1, p2), s))
            if mode is not None:
                m = np.where(_remap(mode.view(np.uint8), fu, fv, cv2.INTER_NEAREST) > 0, s, m)
            fine[i] = (_error(_blocks(_coverage(s, ramp)), truth, sel, weight),
                       _error(_blocks(_coverage(m, ramp)), truth, sel, weight))
    if strokes:
        top = float(np.iinfo(stored.dtype).max)
        squares = (stored.astype(np.float32) * np.float32(OUTLINE_RANGE / top)) ** 2
        slopes = np.gradient(squares)  # (d/dv, d/du) of the squared taps: the renderer's gradient taps
        for i, (vertex, *_) in enumerate(strokes, len(corners)):
            if only is not None and i not in only:
                continue
            got = _pixels(vertex, (STROKE_ZONE + RING + 1.0) * px, scale, width, height)
            if got is None:
                continue
            (rows, cols), u, v, near = got
            x, before = _outline_drawn(squares, slopes, u, v, scale)
            x1, x2 = ((OUTLINE_RANGE + 1.0) * _remap(c, u, v) - 1.0 for c in k)
            sharp = np.maximum(np.minimum(x1, x2), np.minimum(np.maximum(x1, x2), x))
            sharp = np.where(_remap(mode.view(np.uint8), u, v, cv2.INTER_NEAREST) > 0, sharp, x)
            after = np.where(sharp != x, _coverage(1.0 - sharp, _gradient(sharp)), before)
            truth, weight = _memo_coverage(memo, ("outline",), observed, outline_sd, rows, cols)
            # over a light background every pixel counts, over a dark one (as dark as the ink)
            # those away from transparency (``clear``): costly if worse over either
            score = (_error(before, truth, near, weight), _error(after, truth, near, weight))
            if clear is not None:  # over a dark background: the worse of the two
                dark = near & ~clear[rows, cols]
                before_dark, after_dark = _error(before, truth, dark, weight), _error(after, truth, dark, weight)
                if overall is not None:
                    overall[i] = score
                if after_dark - before_dark > score[1] - score[0]:
                    score = (before_dark, after_dark)
            scores[i] = score
            drawn = i in every if isinstance(every, (set, frozenset)) else every or score[1] > score[0] + 1e-6
            if fine is not None and drawn:  # costly (or ``every``): drawn at 8x too
                fu, fv = _fine(rows, cols, scale)
                x, before_f = _outline_drawn(squares, slopes, fu, fv, (sx * FINE, sy * FINE))
                x1, x2 = ((OUTLINE_RANGE + 1.0) * _remap(c, fu, fv) - 1.0 for c in k)
                sharp = np.maximum(np.minimum(x1, x2), np.minimum(np.maximum(x1, x2), x))
                sharp = np.where(_remap(mode.view(np.uint8), fu, fv, cv2.INTER_NEAREST) > 0, sharp, x)
                after_f = _blocks(np.where(sharp != x, _coverage(1.0 - sharp, _gradient(sharp)), before_f))
                before_f = _blocks(before_f)
                got = (_error(before_f, truth, near, weight), _error(after_f, truth, near, weight))
                if clear is not None:  # over a dark background: the worse of the two where it is worse
                    dark_f = (_error(before_f, truth, dark, weight), _error(after_f, truth, dark, weight))
                    if dark_f[1] - dark_f[0] > max(got[1] - got[0], 1e-6):
                        got = dark_f
                fine[i] = got
    return scores


def _catmull_rom(t):
    """The four Catmull-Rom weights of taps -1, 0, 1, 2 at fractions ``t`` (the renderer's bicubic)."""
    t2, t3 = t * t, t * t * t
    return (0.5 * (-t3 + 2.0 * t2 - t), 0.5 * (3.0 * t3 - 5.0 * t2 + 2.0), 0.5 * (-3.0 * t3 + 4.0 * t2 + t),
            0.5 * (t3 - t2))


def _bicubic(taps, u, v):
    """Catmull-Rom samples of ``taps`` (h, w), clamped to the edge, at the grid of texel index
    coordinates ``u`` (columns, 1-D) by ``v`` (rows, 1-D): separable, (len(v), len(u))."""
    h, w = taps.shape
    u0, v0 = np.floor(u), np.floor(v)
    wu, wv = _catmull_rom(u - u0), _catmull_rom(v - v0)
    u0, v0 = u0.astype(np.int64), v0.astype(np.int64)
    rows = np.clip(v0[None, :] + np.arange(-1, 3)[:, None], 0, h - 1)  # (4, len(v))
    lo, hi = int(rows.min()), int(rows.max()) + 1
    part = taps[lo:hi].astype(np.float64)
    across = sum(wu[i][None, :] * part[:, np.clip(u0 + i - 1, 0, w - 1)] for i in range(4))  # (hi - lo, len(u))
    return sum(wv[j][:, None] * across[rows[j] - lo] for j in range(4))


def _outline_drawn(squares, slopes, u, v, scale):
    """The outline as the renderer draws it without corners (spec metric 5, ``relsdf3_coverage_offset``)
    at a grid of pixels centred on texel index coordinates ``u``, ``v`` (2-D, ``u`` the same down each
    column, ``v`` along each row), ``scale`` = (sx, sy) pixels a texel:
    ``x = f / w`` (the square root of the Catmull-Rom sample ``N`` of the squared taps) and the
    pixels' box coverage by the line at cutoff 0.5 (``k`` = 1), from
    ``2 (k - x) max(x, k / 4)`` and the gradient of ``N`` (bilinear samples of the taps' central
    differences, ``slopes``). (An OpenCV bicubic of ``x``'s own differences drew the strokes' edges
    with a ripple of a texel's period, and acute tips that the renderer draws sharp as blunt.)"""
    x = np.sqrt(np.maximum(_bicubic(squares, u[0], v[:, 0]), 0.0))  # u, v: a grid's (rows of pixels)
    gv, gu = (_remap(g, u, v) for g in slopes)
    d = 2.0 * (1.0 - x) * np.maximum(x, 0.25)
    return x, _coverage(d, (gu / scale[0], gv / scale[1]))


#: Sub-pixels on a side of an input pixel at which the check also draws the corners (:func:`_costly`):
#: 8x of the fields from a 2x input, where the box ramp's fade beyond an acute tip is a quarter as long.
FINE = 4


def _fine(rows, cols, scale):
    """Texel index coordinates (u, v: float32) of the centres of :data:`FINE` x :data:`FINE` sub-pixels
    of each input pixel of a window."""
    sx, sy = scale
    y = rows.start + (np.arange((rows.stop - rows.start) * FINE) + 0.5) / FINE
    x = cols.start + (np.arange((cols.stop - cols.start) * FINE) + 0.5) / FINE
    cy, cx = np.meshgrid(y, x, indexing="ij")
    return (cx / sx - 0.5).astype(np.float32), (cy / sy - 0.5).astype(np.float32)


def _blocks(a):
    """The mean of each input pixel's :data:`FINE` x :data:`FINE` sub-pixels."""
    h, w = a.shape[0] // FINE, a.shape[1] // FINE
    return a.reshape(h, FINE, w, FINE).mean(axis=(1, 3))


def _error(coverage, truth, sel, weight=None) -> float:
    """The squared error of ``coverage`` from ``truth`` over ``sel``, each pixel's times ``weight``."""
    e = (coverage[sel] - truth[sel]) ** 2
    return float(np.sum(e if weight is None else weight[sel] * e))


def _memo_coverage(memo, key, observed, sd, rows, cols):
    """:func:`_observed_coverage` of a window, kept in ``memo`` (a dict, or None) under ``key`` and the window."""
    if memo is None:
        return _observed_coverage(observed, sd, rows, cols)
    key = (*key, rows.start, rows.stop, cols.start, cols.stop)
    if key not in memo:
        memo[key] = _observed_coverage(observed, sd, rows, cols)
    return memo[key]


def _observed_coverage(observed, sd, rows, cols, reach: float = 1.5):
    """How much of each pixel of a window the inside of an edge covers in the antialiased source,
    and how much that shows: ``(t, |A - B|^2)``.

    ``sd`` is the edge's sub-pixel signed distance (positive inside, input pixels). ``A`` and ``B``
    are the source's premultiplied colours ``reach`` pixels inside and outside the edge along the
    distance's gradient, and ``t`` the pixel's colour's position between them (least squares,
    clamped to [0, 1]): the box coverage the raster drew, which the distance (whose sub-pixel value
    sees both sides of an acute tip and rounds it) does not give near a tip; ``|A - B|^2`` turns
    a coverage error into the colour error it makes. Without a source, the distance's box coverage
    and weight 1."""
    d = sd[rows, cols].astype(np.float64)
    g = _gradient(d)
    if observed is None:
        return _coverage(d, g), None
    norm = np.maximum(np.hypot(g[0], g[1]), 1e-6)
    nx, ny = g[0] / norm, g[1] / norm  # inward
    cy, cx = np.mgrid[rows, cols] + 0.5  # pixel centres
    inside = _sample_colour(observed, cx + (reach - d) * nx, cy + (reach - d) * ny)
    outside = _sample_colour(observed, cx - (reach + d) * nx, cy - (reach + d) * ny)
    here = observed[rows, cols].astype(np.float64)
    span = inside - outside
    weight = np.sum(span * span, axis=-1)
    t = np.sum((here - outside) * span, axis=-1) / np.maximum(weight, 1e-6)
    return np.clip(t, 0.0, 1.0), weight


def _sample_colour(observed, x, y):
    """Bilinear samples of an (H, W, 4) float32 image at pixel positions x, y (pixel (0, 0)'s top-left at 0)."""
    return cv2.remap(observed, (x - 0.5).astype(np.float32), (y - 0.5).astype(np.float32), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE).astype(np.float64)


def _pixels(vertex, reach, scale, width, height):
    """The input pixels within ``reach`` pixels of ``vertex``: their (rows, cols) slices, their
    centres in texel index coordinates (u, v: texel (0, 0)'s centre at 0) and the disc mask."""
    x, y = vertex
    x0, x1 = max(0, int(np.floor(x - reach))), min(width, int(np.ceil(x + reach)) + 1)
    y0, y1 = max(0, int(np.floor(y - reach))), min(height, int(np.ceil(y + reach)) + 1)
    if x0 >= x1 or y0 >= y1:
        return None
    cy, cx = np.mgrid[y0:y1, x0:x1] + 0.5
    sx, sy = scale
    u, v = (cx / sx - 0.5).astype(np.float32), (cy / sy - 0.5).astype(np.float32)
    return (slice(y0, y1), slice(x0, x1)), u, v, np.hypot(cx - x, cy - y) <= reach


def _remap(channel, u, v, interpolation=cv2.INTER_LINEAR):
    """``channel`` sampled at texel index coordinates ``u``, ``v`` (float32)."""
    return cv2.remap(np.ascontiguousarray(channel, np.float32), u, v, interpolation,
                     borderMode=cv2.BORDER_REPLICATE)


def _coverage(d, g):
    """A pixel's box-filter coverage by a straight edge (spec #render-shading's ``box``): ``d`` the
    signed value at its centre (positive inside), ``g = (gx, gy)`` its change over a pixel
    along x and y (:func:`_gradient`). Linear ``0.5 + d / max(|gx|, |gy|)`` while the edge
    crosses two opposite sides, quadratic where it cuts a corner off."""
    big = np.maximum(np.maximum(np.abs(g[0]), np.abs(g[1])), 1e-6)
    small = np.minimum(np.abs(g[0]), np.abs(g[1]))
    half = 0.5 * (big + small)
    u = np.minimum(np.abs(d), half)
    e = np.maximum(u - (half - small), 0.0)
    f = (u - e * e / np.maximum(2.0 * small, 1e-30)) / big
    return 0.5 + np.copysign(np.minimum(f, 0.5), d)


def _gradient(a):
    """``(d/dx, d/dy)`` of a window of pixels (central differences)."""
    if min(a.shape) < 2:
        return np.zeros_like(a), np.zeros_like(a)
    gy, gx = np.gradient(a)
    return gx, gy


#: Bilinear weights of the sample points of a cell (4 x 4 points) for its four texels, (2, 2, 16).
_CELL = np.linspace(0.125, 0.875, 4)
_CELL_WEIGHTS = np.array([[np.outer(1 - _CELL, 1 - _CELL).ravel(), np.outer(1 - _CELL, _CELL).ravel()],
                          [np.outer(_CELL, 1 - _CELL).ravel(), np.outer(_CELL, _CELL).ravel()]], np.float32)
#: Sweeps of :func:`_rounded` over the four classes of texels.
ROUNDING_SWEEPS = 3


def _rounded(channel, zone, owner, edge, bits: int = 8):
    """A corner channel's values on the 8-bit grid, each zone texel rounded down or up so that the
    bilinear interpolation of the stored values puts the drawn edge (``edge``, the value where the
    corner's line is drawn) where the exact values put it; other texels rounded to the nearest.

    Rounding to the nearest step moves a filtered edge by up to half a step, a constant offset
    over each cell, which an acute tip magnifies by ``1 / sin(angle / 2)`` (8-bit outline
    corners: a step is 0.07 texel on a 3-texel half width). Here the squared error of the
    interpolated values at 4 x 4 points of every cell of zone texels of one corner, within
    0.75 texel of the edge, is minimised by flipping texels' rounding: texels of one parity class
    (x mod 2, y mod 2) share no cell, so a whole class is decided at once, exactly."""
    top = float((1 << bits) - 1)
    h, w = channel.shape
    target = channel.astype(np.float64) * top
    lo_q, hi_q = np.floor(target), np.ceil(target)
    q = np.rint(target)
    if h < 2 or w < 2:
        return (q / top).astype(np.float32)
    same = (owner[:-1, :-1] == owner[:-1, 1:]) & (owner[:-1, :-1] == owner[1:, :-1]) & (owner[:-1, :-1] == owner[1:, 1:])
    cells = same & zone[:-1, :-1] & zone[:-1, 1:] & zone[1:, :-1] & zone[1:, 1:]
    if not cells.any():
        return (q / top).astype(np.float32)
    cy, cx = np.nonzero(cells)
    corners4 = [[target[cy + dy, cx + dx] for dx in (0, 1)] for dy in (0, 1)]
    exact = sum(corners4[dy][dx][:, None] * _CELL_WEIGHTS[dy, dx][None, :] for dy in (0, 1) for dx in (0, 1))
    gx = 0.5 * (corners4[0][1] - corners4[0][0] + corners4[1][1] - corners4[1][0])
    gy = 0.5 * (corners4[1][0] - corners4[0][0] + corners4[1][1] - corners4[0][1])
    band = 0.75 * np.hypot(gx, gy)[:, None]
    near = np.abs(exact - edge[cy, cx][:, None] * top) < band
    crossed = near.any(axis=1)  # cells the edge crosses: the others' weights are all 0
    if not crossed.any():
        return (q / top).astype(np.float32)
    cy, cx, near = cy[crossed], cx[crossed], near[crossed]
    weights = near[None, None] * _CELL_WEIGHTS[:, :, None, :]  # (2, 2, cells, 16)
    # the texels of the cells, numbered 0..n-1: each cell's four as indices into them
    texels, inverse = np.unique(np.concatenate([(cy + dy) * w + cx + dx for dy in (0, 1) for dx in (0, 1)]),
                                return_inverse=True)
    index = inverse.reshape(2, 2, -1)
    n = len(texels)
    t_target, t_lo, t_hi = (a.ravel()[texels] for a in (target, lo_q, hi_q))
    t_q = q.ravel()[texels]
    klass = (texels // w % 2) * 2 + texels % w % 2
    curv = sum(np.bincount(index[dy, dx], np.einsum("cs,s->c", weights[dy, dx], _CELL_WEIGHTS[dy, dx]), n)
               for dy in (0, 1) for dx in (0, 1))
    for _ in range(ROUNDING_SWEEPS):
        changed = False
        for c in range(4):
            delta = t_q - t_target
            err = sum(np.multiply.outer(delta[index[dy, dx]], _CELL_WEIGHTS[dy, dx]) for dy in (0, 1) for dx in (0, 1))
            grad = 2.0 * sum(np.bincount(index[dy, dx], np.einsum("cs,cs->c", err, weights[dy, dx]), n)
                             for dy in (0, 1) for dx in (0, 1))
            other = np.where(t_q == t_lo, t_hi, t_lo)
            step = other - t_q
            flip = (klass == c) & (curv > 0) & (grad * step + curv * step * step < -1e-12)
            if flip.any():
                t_q[flip] = other[flip]
                changed = True
        if not changed:
            break
    q.ravel()[texels] = t_q
    return (np.clip(q, 0.0, top) / top).astype(np.float32)


def _lowered(outline_field, strokes, scale):
    """The outline samples with the saturated ones around outline corners one step lower (outline mode)."""
    if not strokes:
        return outline_field
    sx, sy = scale
    top = np.iinfo(outline_field.dtype).max
    near = np.zeros(outline_field.shape, np.uint8)
    for vertex, *_ in strokes:
        centre = (int(round(vertex[0] / sx - 0.5)), int(round(vertex[1] / sy - 0.5)))
        cv2.circle(near, centre, int(np.ceil(STROKE_ZONE + RING + MODE_REACH)) + 1, 1, -1)
    out = outline_field.copy()
    out[near.astype(bool) & (outline_field == top)] = top - 1
    return out


def _channels(corners, strokes, fields, spread, scale, original, pairs=None, rounding=True):
    """The corner channels of these corners and the outline samples they go with (or None, None);
    ``pairs`` the fields' :func:`_pair_codes`, if known; ``rounding`` as :func:`_rasterise`'s."""
    if original is None:
        return _rasterise(corners, fields, spread, scale, pairs=pairs, rounding=rounding), None
    stored = _lowered(original, strokes, scale)
    normalised = stored.astype(np.float32) / np.float32(np.iinfo(stored.dtype).max)
    return _rasterise(corners, fields, spread, scale, outline_mode(stored), strokes, normalised, pairs=pairs,
                      rounding=rounding), stored


def outline_mode(outline: np.ndarray) -> np.ndarray:
    """The texels whose corner channels hold outline corners (spec #chunk-crnr, version 1.7) in a
    RelSDF 3 file: those whose outline sample (uint8 or uint16) is below its maximum, bool (h, w)."""
    return outline < np.iinfo(outline.dtype).max


def legacy_corners(corners: np.ndarray, outline: np.ndarray) -> np.ndarray:
    """The corner channels of a file written before version 1.7 (region corners only) in the
    1.7 reading of a RelSDF 3 file: texels in outline mode (:func:`outline_mode`) and their
    eight neighbours, which an outline-mode pixel filters, become neutral (their region corners
    lay under or beside a stroke); every other texel keeps its value. uint8 (2, h, w)."""
    near = cv2.dilate(outline_mode(outline).view(np.uint8), np.ones((3, 3), np.uint8),
                      borderType=cv2.BORDER_REPLICATE).astype(bool)
    if not near.any():
        return corners
    out = corners.copy()
    out[0][near], out[1][near] = 255, 0
    return out


def _flipped(edge):
    """The edge with its pseudo-distance negated: (n, c) lines, and (n, c, t, a, V) curves (v -> -v)."""
    if len(edge) == 2:
        return -edge[0], -edge[1]
    n, c, t, a, vertex = edge
    return -n, -c, t, -a, vertex


def _distinct(corners, px):
    """Each corner once: both sides' contours find it (a sharp tip best from its own side,
    whose contour follows the tip furthest); of two within a texel with the same pair of
    slots, the first (lower slots' contours come first) is kept."""
    kept = []
    for corner in corners:
        vertex, _, low, high = corner
        if any(k[2] == low and k[3] == high and np.hypot(*(k[0] - vertex)) < px for k in kept):
            continue
        kept.append(corner)
    return kept


def _contour_corners(points, sd, gx, gy, px, min_turn, min_side, straightness, curved=False, min_radius=None,
                     small=None):
    """[(vertex (x, y), (edge1, edge2))] of one closed contour, in input pixel coordinates.

    Edges are lines ``(n, c)``, ``n . x = c`` with ``n`` the outward unit normal (``c - n . x``
    is the signed distance, positive inside), or for curved tips ``(n, c, t, a, V)``: the
    tangent line at the vertex ``V``, the unit direction ``t`` along it into the side, and the
    curve's inward offset ``a u^2`` from it (:func:`_pseudo_distance`). Corners of a short side
    (too short for :func:`_fit_side`'s margins: a small feature's, OpenMoji 1F6D1's letters) come
    after the others, or go to the list ``small`` if one is given.
    """
    n = len(points)
    if n < 8:
        return []
    approx = cv2.approxPolyDP(points.reshape(-1, 1, 2), max(1.0, 0.25 * px), True)[:, 0, :]
    if len(approx) < 3:
        return []
    # positions of the simplified vertices along the contour
    lookup = {tuple(p): i for i, p in enumerate(points.tolist())}
    at = [lookup.get(tuple(p)) for p in approx.tolist()]
    if any(a is None for a in at):
        return []
    lines = []
    m = len(approx)
    for j in range(m):  # the side from vertex j to vertex j + 1
        a, b = at[j], at[(j + 1) % m]
        if float(np.hypot(*(approx[(j + 1) % m] - approx[j]).astype(np.float64))) + 1.5 < min_side:
            lines.append(None)  # too short to be a corner's side (its chain is shorter than its chord + 1.5)
            continue
        idx = np.arange(a, b + (n if b <= a else 0)) % n
        lines.append(_fit_side(points[idx], sd, gx, gy, px))
    chord = [float(np.hypot(*(approx[(j + 1) % m] - approx[j]).astype(np.float64))) for j in range(m)]
    good = [j for j in range(m) if lines[j] is not None and lines[j][2] >= min_side and lines[j][3] <= straightness]
    out, bent = [], []
    for i, j in enumerate(good):
        k = good[(i + 1) % len(good)]
        between = (k - j) % m - 1  # sides skipped between the two straight ones
        # a blunt tip: the simplification may cut it with one short side, which belongs to the corner
        if len(good) < 2 or between > 1 or (between == 1 and chord[(j + 1) % m] > 2 * min_side):
            continue
        got = _side_pair(points, approx, at, lines[j], lines[k], j, between, chord, sd, gx, gy, px, min_turn)
        if got is None:
            continue
        vertex, first, last = got
        (n1, c1, _, _), (n2, c2, _, _) = lines[j], lines[k]
        if curved and min_radius is not None and _bent(points, first, last, sd, gx, gy, px):
            bent.append((vertex, ((n1, c1), (n2, c2))))  # an outline corner's curved side: also a tip of curves
            continue
        out.append((vertex, ((n1, c1), (n2, c2))))
    if curved:
        out = _curved_tips(points, approx, at, sd, gx, gy, px, min_turn, straightness, out,
                           MIN_RADIUS if min_radius is None else min_radius, alternatives=min_radius is not None)
    # corners of a small feature (a letter's): a side too short for the fit's margins, that turns by
    # 0.6 min_turn or more at both its ends (not a curve's chord by a tip), is fitted with less left
    # out at its ends, and makes a corner with its neighbour where no other corner is
    short = {}
    step = [(approx[(j + 1) % m] - approx[j]).astype(np.float64) for j in range(m)]

    def chord_turn(i, k):
        cos = float(step[i] @ step[k]) / max(float(np.hypot(*step[i]) * np.hypot(*step[k])), 1e-9)
        return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))

    for j in range(m):
        if m < 4 or min(chord_turn((j - 1) % m, j), chord_turn(j, (j + 1) % m)) < 0.6 * min_turn:
            continue
        if lines[j] is None and chord[j] + 1.5 >= min_side:
            a, b = at[j], at[(j + 1) % m]
            fit = _fit_side(points[np.arange(a, b + (n if b <= a else 0)) % n], sd, gx, gy, px, short=True)
            if fit is not None and fit[2] >= min_side and fit[3] <= straightness:
                short[j] = fit
    taken = [v for v, _ in out + bent]
    kept = set(good)
    for j in short:
        for first, second in ((j - 1) % m, j), (j, (j + 1) % m):
            if first not in short and first not in kept or second not in short and second not in kept:
                continue
            if first in short and second in short and first != j:
                continue  # two short sides: tried once, from the first
            side1, side2 = short.get(first, lines[first]), short.get(second, lines[second])
            got = _side_pair(points, approx, at, side1, side2, first, 0, chord, sd, gx, gy, px, min_turn)
            if got is None or any(np.hypot(*(got[0] - v)) < 2.0 * px for v in taken):
                continue
            (out if small is None else small).append((got[0], ((side1[0], side1[1]), (side2[0], side2[1]))))
            taken.append(got[0])
    return out + bent  # a bent corner after the tip of curves at its vertex, if one was found


def _side_pair(points, approx, at, side1, side2, j, between, chord, sd, gx, gy, px, min_turn):
    """Where the straight sides ``side1`` (side ``j`` of the simplified contour) and ``side2`` (the
    next one after ``between`` skipped sides) make a corner: ``(vertex, first, last)``, the crossing
    of their lines and the contour's indices of the tip, or None: they turn by less than
    ``min_turn`` degrees, cross away from the simplified vertex, or the edge around it does not
    follow the two lines to their crossing (a bevel, a corner rounded in the art)."""
    n, m = len(points), len(approx)
    (n1, c1, _, _), (n2, c2, _, _) = side1, side2
    cross = n1[0] * n2[1] - n1[1] * n2[0]
    turn = np.degrees(np.arccos(np.clip(float(n1 @ n2), -1.0, 1.0)))
    if turn < min_turn or abs(cross) < 1e-6:
        return None
    vertex = np.linalg.solve(np.array([n1, n2]), np.array([c1, c2]))
    near = [approx[(j + 1 + q) % m].astype(np.float64) + 0.5 for q in range(between + 1)]
    if min(np.hypot(*(vertex - v)) for v in near) > 2.0 * px + (chord[(j + 1) % m] if between else 0.0):
        return None
    # the edge around the vertex must follow the two lines to their crossing: a short side of
    # its own (a bevel) or a rounded corner is left as the fields draw it
    first, last = at[(j + 1) % m], at[(j + 1 + between) % m]
    reach = int(round(1.5 * px)) + 1
    if not _on_wedge(points, (first - reach) % n, (last + reach) % n, sd, gx, gy, (n1, c1), (n2, c2),
                     tolerance=(0.25, 0.75)):
        return None
    return vertex, first, last


def _bent(points, first, last, sd, gx, gy, px) -> bool:
    """Whether a side of a straight corner (its tip the contour's indices ``first`` to ``last``)
    bends near the tip: its edge points up to :data:`CURVED_REACH` texels from the tip fit a
    parabola of radius under :data:`STRAIGHT_RADIUS` texels. Such a side's line, fitted to the
    whole side, is a chord, not the tangent at the tip: the corner comes out too long (OpenMoji
    1F409's holes between curved strokes)."""
    n = len(points)
    reach = int(round(CURVED_REACH * px))
    if n < 4 * reach:
        return False
    skip = int(round(0.5 * px)) + 1
    for start, step in ((last, 1), (first, -1)):
        idx = (start + step * np.arange(skip, reach + 1)) % n
        edge, inward = _edge_points(points[idx], sd, gx, gy)
        side = _fit_curve(edge, inward, edge[0], 10.0, px)  # any smooth curve: its bend is the test
        if side is None or abs(_tangent_edge(side, edge[0])[3]) * 2.0 * STRAIGHT_RADIUS * px <= 1.0:
            continue
        return True
    return False


def _edge_points(points, sd, gx, gy):
    """Each contour pixel's centre moved across the edge by its sub-pixel signed distance: points of the edge."""
    r, q = points[:, 1], points[:, 0]
    g = np.stack([gx[r, q], gy[r, q]], -1).astype(np.float64)
    norm = np.maximum(np.hypot(g[:, 0], g[:, 1]), 1e-6)[:, None]
    return points + 0.5 - np.clip(sd[r, q], -2.0, 2.0)[:, None] * g / norm, g / norm


def _wedge_offsets(chain, edges):
    """Distances (pixels) of edge points from the corner two edges make (0 on its boundary)."""
    q1, q2 = (_pseudo_distance(e, chain[:, 0], chain[:, 1]) for e in edges)
    return np.minimum(np.abs(np.minimum(q1, q2)), np.abs(np.maximum(q1, q2)))


def _curved_tips(points, approx, at, sd, gx, gy, px, min_turn, straightness, straight, min_radius=MIN_RADIUS,
                 alternatives=False):
    """``straight`` (the contour's straight corners) and the tips of curved sides at the simplified
    vertices that are none of them (module docstring). (Putting curves in place of straight
    corners whose edge points follow the curves better was tried: on the polygons of
    benchmarks/corners.py it took the noise at acute tips for curvature and moved star8's tips.)"""
    n, m = len(points), len(approx)
    reach = int(round(CURVED_REACH * px))
    if n < 4 * reach or m < 3:
        return straight
    edge, inward = _edge_points(points, sd, gx, gy)
    skip = int(round(0.5 * px)) + 1  # next to the tip the sub-pixel distance sees both sides
    out = list(straight)
    taken = [v for v, _ in straight]
    for j in range(m):
        tip = approx[j].astype(np.float64) + 0.5
        if any(np.hypot(*(tip - v)) < 2.0 * px for v in taken):
            continue
        a, b = approx[j - 1].astype(np.float64), approx[(j + 1) % m].astype(np.float64)
        d1, d2 = tip - 0.5 - a, b - tip + 0.5
        chord_turn = np.degrees(np.arccos(np.clip(d1 @ d2 / max(np.hypot(*d1) * np.hypot(*d2), 1e-9), -1, 1)))
        if chord_turn < 0.6 * min_turn:
            continue
        t0 = at[j]
        tip = _tip_of_curves(points, edge, inward, t0, skip, reach, straightness, px, min_turn, min_radius)
        if tip is None:
            continue
        out.append(tip)
        taken.append(tip[0])
        if alternatives:  # the same tip from the sides' ends near it: a curve and its tangent
            short = _tip_of_curves(points, edge, inward, t0, skip, int(round(SHORT_REACH * px)), straightness, px,
                                   min_turn, min_radius)
            if short is not None:
                out.append(short)
                out.append((short[0], tuple(e[:2] for e in short[1])))
    return out


def _tip_of_curves(points, edge, inward, t0, skip, reach, straightness, px, min_turn, min_radius):
    """(vertex, (curve1, curve2)) of the tip at contour index ``t0`` from the parabolas fitted to
    each side's edge points ``skip`` to ``reach`` pixels along the contour, or None where the sides
    are no smooth curves, turn by less than ``min_turn``, bend tighter than ``min_radius`` texels
    or the edge points around the tip do not follow the two curves to their crossing."""
    n = len(points)
    sides = []
    for step in (1, -1):
        idx = (t0 + step * np.arange(skip, reach + 1)) % n
        sides.append(_fit_curve(edge[idx], inward[idx], edge[t0], straightness, px))
    if sides[0] is None or sides[1] is None:
        return None
    vertex = _curves_cross(sides, edge[t0])
    if vertex is None:
        return None
    lines = tuple(_tangent_edge(side, vertex) for side in sides)
    n1, n2 = lines[0][0], lines[1][0]
    if np.degrees(np.arccos(np.clip(float(n1 @ n2), -1.0, 1.0))) < min_turn:
        return None
    # the contour's tip is the mask's: an acute tip's mask ends where the shape narrows to about half
    # a pixel, 0.25 / tan(half the angle) pixels before the vertex (OpenMoji 1F409's holes: 3 px at 16 degrees)
    half = max(np.sqrt(max(0.0, 0.5 * (1.0 + float(n1 @ n2)))), 1e-3)  # sin of half the angle
    if np.hypot(*(vertex - edge[t0])) > px + 1.0 + TIP_NARROW * np.sqrt(max(0.0, 1.0 - half * half)) / half:
        return None
    if any(abs(e[3]) * 2.0 * min_radius * px > 1.0 for e in lines):
        return None
    near = int(round(1.5 * px)) + 1
    off = _wedge_offsets(edge[(t0 + np.arange(-near, near + 1)) % n], lines)
    if not (np.median(off) < 0.25 and off.max() < 0.75):
        return None
    return vertex, lines


def _fit_curve(pts, inward, origin, straightness, px):
    """One side of a curved tip: a parabola ``v = c0 + c1 u + c2 u^2`` in the frame of its chord
    (origin the tip's edge point, ``d`` along the side, ``w`` inward), or None when its edge points
    are not one smooth curve within ``straightness`` pixels (RMS)."""
    chord = pts[-1] - pts[0]
    length = np.hypot(*chord)
    if length < 2.0 * px or len(pts) < 5:
        return None
    d = chord / length
    w = np.array([-d[1], d[0]])
    if float(np.mean(inward @ w)) < 0:
        w = -w
    u, v = (pts - origin) @ d, (pts - origin) @ w
    if np.any(np.diff(u) <= 0):  # the side doubles back: not a curve of u
        return None
    coeffs = _parabola(u, v)
    if coeffs is None or float(np.sqrt(np.mean((coeffs[0] + u * (coeffs[1] + u * coeffs[2]) - v) ** 2))) > straightness:
        return None
    return origin, d, w, coeffs  # c0, c1, c2


def _parabola(u, v):
    """Least-squares ``(c0, c1, c2)`` of ``v = c0 + c1 u + c2 u^2`` (normal equations of ``u`` scaled
    to [-1, 1]: a 3 x 3 solve, a tenth of ``np.polyfit``'s time on a side's few points), or None."""
    scale = max(float(np.max(np.abs(u))), 1e-9)
    t = u / scale
    t2 = t * t
    m = np.array([[len(t), t.sum(), t2.sum()], [0.0, t2.sum(), (t2 * t).sum()], [0.0, 0.0, (t2 * t2).sum()]])
    m[1, 0], m[2, 0], m[2, 1] = m[0, 1], m[0, 2], m[1, 2]
    try:
        c = np.linalg.solve(m, np.array([v.sum(), (t * v).sum(), (t2 * v).sum()]))
    except np.linalg.LinAlgError:
        return None
    return np.array([c[0], c[1] / scale, c[2] / (scale * scale)])


def _curve_tangent(side, u):
    """Point and unit direction (into the side) of a fitted side's curve at chord coordinate ``u``."""
    origin, d, w, (c0, c1, c2) = side
    point = origin + u * d + (c0 + c1 * u + c2 * u * u) * w
    direction = d + (c1 + 2 * c2 * u) * w
    return point, direction / np.hypot(*direction)


def _curves_cross(sides, start, rounds: int = 4):
    """Where the two fitted curves meet near ``start``: their tangents' crossing, refined a few times."""
    vertex = np.asarray(start, np.float64)
    for _ in range(rounds):
        (p1, t1), (p2, t2) = (_curve_tangent(s, float((vertex - s[0]) @ s[1])) for s in sides)
        matrix = np.array([t1, -t2]).T
        if abs(np.linalg.det(matrix)) < 1e-6:
            return None
        s1, _ = np.linalg.solve(matrix, p2 - p1)
        vertex = p1 + s1 * t1
    return vertex


def _tangent_edge(side, vertex):
    """(n, c, t, a, V) of a fitted side at the vertex V: outward normal and offset of its tangent line,
    the tangent's direction into the side and the curve's inward offset ``a u^2`` from it."""
    origin, d, w, (c0, c1, c2) = side
    u = float((vertex - origin) @ d)
    _, t = _curve_tangent(side, u)
    normal = np.array([t[1], -t[0]])
    if normal @ w > 0:  # outward: against the inward axis
        normal = -normal
    slope = c1 + 2 * c2 * u
    a = c2 / (1.0 + slope * slope) ** 1.5  # half the curvature, inward positive
    return normal, float(normal @ vertex), t, float(a), np.asarray(vertex, np.float64)


def _pseudo_distance(edge, x, y):
    """Signed distance (input pixels, positive inside) to an edge at points ``x``, ``y``: to the
    line ``(n, c)``, or to the curve of ``(n, c, t, a, V)`` where it runs (``u > 0`` from ``V``
    along ``t``) and to its tangent beyond the tip."""
    n, c = edge[0], edge[1]
    v = c - (n[0] * x + n[1] * y)
    if len(edge) == 2 or edge[3] == 0.0:
        return v
    _, _, t, a, vertex = edge
    u = t[0] * (x - vertex[0]) + t[1] * (y - vertex[1])
    return np.where(u > 0, (v - a * u * u) / np.sqrt(1.0 + (2.0 * a * u) ** 2), v)


def _on_wedge(points, a, b, sd, gx, gy, line1, line2, *, tolerance: tuple[float, float]) -> bool:
    """Whether the sub-pixel edge points of the contour from index ``a`` to ``b`` lie on the
    corner the two lines make: their median and largest distance from it under ``tolerance``
    pixels. (Sharp polygon corners rasterised by resvg: median 0.2, largest 0.55; the rounded
    corners of OpenMoji's stop sign, radius about a texel: 0.25-0.5 and 0.9-2.4.)"""
    n = len(points)
    chain = points[np.arange(a, b + (n if b < a else 0) + 1) % n]
    r, q = chain[:, 1], chain[:, 0]
    g = np.stack([gx[r, q], gy[r, q]], -1).astype(np.float64)
    norm = np.hypot(g[:, 0], g[:, 1])[:, None]
    edge = chain + 0.5 - np.clip(sd[r, q], -2.0, 2.0)[:, None] * g / np.maximum(norm, 1e-6)
    (n1, c1), (n2, c2) = line1, line2
    p1, p2 = c1 - edge @ n1, c2 - edge @ n2
    # on the corner's boundary: min(p1, p2) = 0 for a convex corner, max(p1, p2) = 0 for a concave one
    off = np.minimum(np.abs(np.minimum(p1, p2)), np.abs(np.maximum(p1, p2)))
    return bool(np.median(off) < tolerance[0] and off.max() < tolerance[1])


def _fit_side(chain, sd, gx, gy, px, short=False):
    """The line of one side: (outward normal, offset, length, residual: RMS plus bow), or None if too short.

    ``chain`` are the contour's pixels (inside the mask) from one vertex to the next; those
    within a texel and a half of either end are left out (the corner bends the edge there; with
    ``short``, less on a side too short for that). Each pixel's centre moved outward by its
    sub-pixel signed distance is a point of the edge.
    """
    ends = np.hypot(*(chain[-1] - chain[0]).astype(np.float64))
    margin = 1.5 * px + 1.0
    if short:  # a side too short for that: as much as leaves 3 points, at least 2 px (a hair under half
        # of ends - 3: a side of an odd number of pixels kept only 2 of its centres, OpenMoji 1F6D1's P counter)
        margin = min(margin, max(2.0, 0.5 * (ends - 3.0) - 0.01))
    centres = chain.astype(np.float64) + 0.5
    keep = (np.hypot(*(centres - centres[0]).T) > margin) & (np.hypot(*(centres - centres[-1]).T) > margin)
    if keep.sum() < 3:
        return None
    c = centres[keep]
    r, q = chain[keep, 1], chain[keep, 0]
    direction = chain[-1] - chain[0]
    normal = np.array([direction[1], -direction[0]], np.float64)
    normal /= np.hypot(*normal)
    if float(np.mean(gx[r, q] * normal[0] + gy[r, q] * normal[1])) > 0:  # sd grows inward: n points out
        normal = -normal
    # refine the direction by a least-squares fit of the edge points
    d = sd[r, q].astype(np.float64)
    d = np.clip(d, -2.0, 2.0)
    edge = c + d[:, None] * normal[None, :]
    vx, vy, _, _ = cv2.fitLine(edge.astype(np.float32), cv2.DIST_L2, 0, 0.01, 0.01).ravel()
    fitted = np.array([vy, -vx], np.float64)
    if fitted @ normal < 0:
        fitted = -fitted
    offsets = edge @ fitted
    offset = float(offsets.mean())
    residual = float(np.sqrt(np.mean((offsets - offset) ** 2)))
    # A gently curved side's RMS from its line is about a third of its bow, and from edges with
    # little noise (exact-coverage antialiasing) that alone passes for straight: its chord then
    # stands in for the tangent at the tip (curved-flame). The bow of the residuals' parabola counts too.
    along = edge @ np.array([-fitted[1], fitted[0]])
    coeffs = _parabola(along - along.mean(), offsets - offset) if len(edge) >= 5 else None
    if coeffs is not None:
        half = 0.5 * float(np.ptp(along))
        residual += abs(float(coeffs[2])) * half * half
    return fitted, offset, ends, residual


def _slot_outside(slot_map, vertex, lines, k):
    """The slot just outside the corner (along the outward bisector), or None off the image."""
    bisector = lines[0][0] + lines[1][0]
    norm = np.hypot(*bisector)
    if norm < 1e-6:
        return None
    x, y = vertex + 2.5 * bisector / norm
    i, j = int(np.floor(y)), int(np.floor(x))
    height, width = slot_map.shape
    if not (0 <= i < height and 0 <= j < width):
        return None
    other = int(slot_map[i, j])
    return None if other == k else other


def _outline_corners(outline, field, px, min_turn, min_side, straightness, curved, scale):
    """Sharp corners of the strokes' edges: [(vertex, (edge1, edge2), ((a1, b1), (a2, b2)), offsets, others)].

    The corners are found on the outline mask as a region's are on its slot's mask (edges
    positive inside the stroke). Each side's relative pseudo-distance is ``X_i = a_i - b_i d_i``,
    ``d_i`` the signed distance to the side's edge in texels: a least-squares fit of the stored
    ``f / w`` at the texels beside that side, away from the vertex (``b_i`` = 1 / w, ``a_i`` near
    1: the encoder's ``f = w - d``). The fit is ``a_i`` = 1 (the drawn edge on the edge line
    fitted to the sub-pixel edge points); ``offsets`` are the same with ``a_i`` fitted too (the
    drawn edge where the stored field puts it), the other candidate of the check at input
    resolution (:func:`polygon_corners`); ``others`` the same corner's other candidates as
    ``(vertex, edges, fits, offsets)``: the straight lines of a tip of curves whose sides the
    straight test took for lines (:func:`_bent`). A corner whose texels do not follow the fit
    (a line thinner than the fit's reach, a junction) is left out.
    """
    mask = np.ascontiguousarray(outline.mask)
    sd = np.asarray(outline.signed_distance, np.float32)
    gy, gx = np.gradient(np.where(np.abs(sd) < 8, sd, np.sign(sd) * 8).astype(np.float32))
    contours, _ = cv2.findContours(mask.view(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    x_stored = field.astype(np.float64) * OUTLINE_RANGE
    found = []
    for contour in contours:
        points = contour[:, 0, :]
        edge = None
        for vertex, lines in _contour_corners(points, sd, gx, gy, px, min_turn, min_side, straightness, curved,
                                              STROKE_MIN_RADIUS):
            twin = [k for k in found if np.hypot(*(k[0] - vertex)) < px]
            if twin and len(lines[0]) == 2 and len(twin[0][1][0]) == 2:
                continue  # found already (the contour of each side finds it)
            # the edge must reach the vertex: a corner rounded in the art whose contour follows
            # the two lines on both sides of its arc passes _on_wedge, but stops short of the tip
            edge = _edge_points(points, sd, gx, gy)[0] if edge is None else edge
            # (a sharp tip's last edge points lie about a constant distance from its sides: from
            # its vertex, that over the sine of half its angle)
            n1, n2 = lines[0][0], lines[1][0]
            half = np.sqrt(max(0.0, 0.5 * (1.0 + float(n1 @ n2))))  # sin of half the angle: cos(turn / 2)
            reach = float(np.min(np.hypot(*(edge - vertex).T))) * half
            if DEBUG:
                print("reach", vertex, reach)
            if reach > TIP_REACH:
                continue
            convex = _is_convex(vertex, lines, sd, px)
            got = _stroke_fits(vertex, lines, convex, x_stored, scale, px)
            if got is None or not (convex or not _pinched(mask, vertex, lines, px / max(got[0][0][1], got[0][1][1]))):
                continue
            fits, offsets = got
            if twin:  # a bent corner's straight lines: the other candidates of the tip of curves there
                twin[0][4].append((vertex, lines, fits, offsets))
                continue
            others = []
            near = _near_lines(vertex, lines, edge, px) if len(lines[0]) == 2 else None
            if near is not None:  # the same corner's lines from the edge near its tip: another candidate
                refit = _stroke_fits(near[0], near[1], convex, x_stored, scale, px)
                if refit is not None:
                    others.append((near[0], near[1], *refit))
            found.append((vertex, lines, fits, offsets, others))
    return found


def _stroke_fits(vertex, lines, convex, x_stored, scale, px):
    """``(fits, offsets)`` of an outline corner's two edges (:func:`_outline_corners`): each edge's
    ``(a, b)`` of ``X = a - b d`` with ``a`` = 1 and with ``a`` fitted as well, from the stored ``f / w``
    (``x_stored``, (h, w)) at the texels beside that edge 1 to 7 texels from the vertex; or None where
    the texels do not follow the fit (a line thinner than the fit's reach, a junction)."""
    h, w = x_stored.shape
    sx, sy = scale
    vx, vy = vertex[0] / sx, vertex[1] / sy
    x0, x1 = max(0, int(vx - 7)), min(w, int(vx + 8))
    y0, y1 = max(0, int(vy - 7)), min(h, int(vy + 8))
    if x0 >= x1 or y0 >= y1:
        return None
    ty, tx = np.mgrid[y0:y1, x0:x1] + 0.5
    dist = np.hypot(tx - vx, ty - vy)
    d = [_pseudo_distance(e, tx * sx, ty * sy) / px for e in lines]  # texels, positive inside
    xs = x_stored[y0:y1, x0:x1]
    sign = 1.0 if convex else -1.0
    fits, offsets = [], []
    for i in (0, 1):
        sel = ((np.abs(d[i]) < 2.0) & (sign * d[1 - i] > 2.0) & (xs < 0.9 * OUTLINE_RANGE)
               & (dist > 1.0) & (dist < 7.0))
        if sel.sum() < 4:
            return None
        # X = 1 - b d: the drawn edge (X = 1 at cutoff 0.5) on the fitted edge line, the
        # slope b (1 / w) a least-squares fit
        di, xi = d[i][sel], xs[sel]
        b = float(di @ (1.0 - xi) / max(float(di @ di), 1e-9))
        rms = float(np.sqrt(np.mean((1.0 - b * di - xi) ** 2)))
        if DEBUG:
            print("fit", vertex, i, int(sel.sum()), b, rms)
        if not (b > 0.05 and rms < FIT_RMS):
            return None
        fits.append((1.0, b))
        # the other candidate: X = a - b d, the offset fitted as well (the edge line
        # where the stored field puts it; the check at input resolution picks one)
        slope, offset = np.polyfit(di, xi, 1)
        offsets.append((float(offset), float(-slope)) if -slope > 0.05 else (1.0, b))
    return tuple(fits), tuple(offsets)


#: Pixels from a straight outline corner's vertex between which its sides' edge points give the lines
#: of its near-tip candidate (:func:`_near_lines`): past the first pixel or so, where the sub-pixel
#: distance sees both sides, and short of where the side's own fit starts (a texel and a half and a
#: pixel from the tip, :func:`_fit_side`).
NEAR_SPAN = (1.5, 6.0)


def _near_lines(vertex, lines, edge, px):
    """``(vertex, lines)`` of a straight outline corner from its sides' edge points near the tip
    (:data:`NEAR_SPAN`, scaled by ``px`` / 2), or None. A side's line is fitted to the whole side
    away from its ends: where the side bends near the tip (a gap's tip between strokes whose edges
    are offset curves, OpenMoji 1F34D's (1319, 391): the art's edge 0.3 px off the line 2 px from
    the vertex), it is a chord, and the tip is drawn off its axis. ``edge``: the contour's sub-pixel
    edge points."""
    lo, hi = (v * 0.5 * px for v in NEAR_SPAN)
    out = []
    for i in (0, 1):
        n, c = lines[i]
        other = lines[1 - i]
        own = np.abs(c - edge @ n)
        on = (own < 0.75) & (own < np.abs(other[1] - edge @ other[0]))  # on this side's line, not the other's
        along = (edge - vertex) @ np.array([-n[1], n[0]])
        # the side runs from the vertex whichever way its edge points lie (a convex or a concave corner)
        sel = max((on & (sign * along >= lo) & (sign * along <= hi) for sign in (1.0, -1.0)), key=np.sum)
        if sel.sum() < 4:
            return None
        vx, vy, _, _ = cv2.fitLine(edge[sel].astype(np.float32), cv2.DIST_L2, 0, 0.01, 0.01).ravel()
        fitted = np.array([vy, -vx], np.float64)
        if fitted @ n < 0:
            fitted = -fitted
        offset = float(np.mean(edge[sel] @ fitted))
        if float(np.degrees(np.arccos(np.clip(fitted @ n, -1.0, 1.0)))) > 15.0:
            return None
        out.append((fitted, offset))
    (n1, c1), (n2, c2) = out
    if abs(n1[0] * n2[1] - n1[1] * n2[0]) < 1e-6:
        return None
    moved = np.linalg.solve(np.array([n1, n2]), np.array([c1, c2]))
    if np.hypot(*(moved - vertex)) > px:
        return None
    return moved, tuple(out)


def _pinched(mask, vertex, lines, half) -> bool:
    """Whether a concave corner of the outline mask (a fill's tip under a stroke) is a pinch: the
    mask ends within :data:`PINCH` half widths (``half``, input pixels) beyond the tip, along its
    bisector, where a stroke round a real tip is two half widths across or more. A fill that
    narrows below a pixel between two strokes (OpenMoji 1F409's flames) leaves such a tip in the
    mask; sharpening it cut the fill off square."""
    direction = -(lines[0][0] + lines[1][0])
    norm = np.hypot(*direction)
    if norm < 1e-6:
        return False
    t = np.arange(1.0, PINCH * half, 0.5)
    x, y = (vertex[:, None] + direction[:, None] / norm * t[None, :])
    rows, cols = np.floor(y).astype(int), np.floor(x).astype(int)
    height, width = mask.shape
    inside = (rows >= 0) & (rows < height) & (cols >= 0) & (cols < width)
    return bool(np.any(~mask[rows[inside], cols[inside]]))


def _is_convex(vertex, lines, sd, px) -> bool:
    """Whether the mask is convex at the corner (inside: both edges' sides, min of the two
    pseudo-distances) rather than concave (either side, max), from the signed distance around it."""
    angles = np.linspace(0.0, 2.0 * np.pi, 16, endpoint=False)
    qx, qy = vertex[0] + px * np.cos(angles), vertex[1] + px * np.sin(angles)
    rows = np.clip(np.floor(qy).astype(int), 0, sd.shape[0] - 1)
    cols = np.clip(np.floor(qx).astype(int), 0, sd.shape[1] - 1)
    truth = np.clip(sd[rows, cols], -2.0 * px, 2.0 * px)
    d1, d2 = (np.clip(_pseudo_distance(e, qx, qy), -2.0 * px, 2.0 * px) for e in lines)
    return float(np.mean(np.abs(np.minimum(d1, d2) - truth))) <= float(np.mean(np.abs(np.maximum(d1, d2) - truth)))


def _relative(x):
    """A relative distance ``f / w`` as an outline corner channel's value ``(x + 1) / (R + 1)``."""
    return np.clip((x + 1.0) / (OUTLINE_RANGE + 1.0), 0.0, 1.0)


def _pair_codes(fields):
    """Each texel's pair of slots whose fields are the two largest, as a bit mask (0 where a tie for
    the third place makes the pair ambiguous)."""
    order = np.argsort(-fields, axis=0, kind="stable")
    top = np.take_along_axis(fields, order[:3], axis=0)
    return np.where(top[1] > top[2], (1 << order[0]) | (1 << order[1]), 0)


def _rasterise(corners, fields, spread, scale, mode=None, strokes=(), outline_field=None, pairs=None, rounding=True):
    """The two channels from the corners: zone, ring and neutral texels (module docstring).

    ``corners`` are region corners, ``strokes`` outline corners (:func:`_outline_corners`);
    ``mode`` the outline-mode texels (None without a RelSDF 3 outline). A region corner takes
    only texels whose eight neighbours are all out of outline mode, an outline corner only
    texels whose eight neighbours are all in it: a pixel reads its corner samples in the mode
    of its nearest texel, so it never filters values of the other kind. ``rounding``: zone texels
    rounded for the filtered edge (:func:`_rounded`), else the values as they are."""
    _, h, w = fields.shape
    sx, sy = scale
    px = 0.5 * (sx + sy)
    # the pair of slots whose fields are the two largest at every texel (a tie for the third
    # place makes the pair ambiguous: none)
    pair_code = _pair_codes(fields) if pairs is None else pairs
    cross = np.ones((3, 3), np.uint8)
    if mode is None:
        region_ok = np.ones((h, w), bool)
        outline_ok = np.zeros((h, w), bool)
    else:
        region_ok = cv2.erode((~mode).view(np.uint8), cross, borderType=cv2.BORDER_REPLICATE).astype(bool)
        outline_ok = cv2.erode(mode.view(np.uint8), cross, borderType=cv2.BORDER_REPLICATE).astype(bool)
    out = np.empty((2, h, w), np.float32)
    out[0], out[1] = 1.0, 0.0
    best = np.full((h, w), np.inf)
    owner = np.full((h, w), -1, np.int64)  # the corner each texel belongs to
    ring = np.zeros((h, w), np.float32)  # its ring value, for texels demoted from zone to ring
    in_zone = np.zeros((h, w), bool)

    def window(vertex, reach):
        vx, vy = vertex[0] / sx, vertex[1] / sy  # texels
        x0, x1 = max(0, int(np.floor(vx - reach))), min(w, int(np.ceil(vx + reach)) + 1)
        y0, y1 = max(0, int(np.floor(vy - reach))), min(h, int(np.ceil(vy + reach)) + 1)
        if x0 >= x1 or y0 >= y1:
            return None
        ty, tx = np.mgrid[y0:y1, x0:x1] + 0.5
        return (slice(y0, y1), slice(x0, x1)), tx, ty, np.hypot(tx - vx, ty - vy)

    def write(number, region, take, dist, v1, v2, ring_value, zone):
        in_zone[region] = np.where(take, zone, in_zone[region])
        out[0][region] = np.where(take, v1, out[0][region])
        out[1][region] = np.where(take, v2, out[1][region])
        best[region] = np.where(take, dist, best[region])
        owner[region] = np.where(take, number, owner[region])
        ring[region] = np.where(take, ring_value, ring[region])

    number = 0
    reach = ZONE + RING
    for vertex, (edge1, edge2), low, high in corners:
        got = window(vertex, reach)
        if got is None:
            continue
        region, tx, ty, dist = got
        code = (1 << low) | (1 << high)
        y0, x0 = region[0].start, region[1].start
        y1, x1 = region[0].stop, region[1].stop
        ok = pair_code[max(0, y0 - 1):y1 + 1, max(0, x0 - 1):x1 + 1] == code
        ok = cv2.erode(ok.view(np.uint8), cross, borderType=cv2.BORDER_REPLICATE).astype(bool)
        ok = ok[y0 - max(0, y0 - 1):, x0 - max(0, x0 - 1):][: y1 - y0, : x1 - x0]
        take = ok & region_ok[region] & (dist <= reach) & (dist < best[region])
        number += 1
        if not take.any():
            continue
        # pseudo-distances at the texel centres (input pixels), in units of spread texels
        cx, cy = tx * sx, ty * sy
        p1 = _pseudo_distance(edge1, cx, cy) / (px * spread)
        p2 = _pseudo_distance(edge2, cx, cy) / (px * spread)
        s = fields[low][region] - fields[high][region]
        zone = dist <= ZONE
        v1 = np.where(zone, np.clip(p1, -1.0, 1.0), s)
        v2 = np.where(zone, np.clip(p2, -1.0, 1.0), s)
        write(number, region, take, dist, 0.5 * (v1 + 1.0), 0.5 * (v2 + 1.0), 0.5 * (s + 1.0), zone)
    reach = STROKE_ZONE + RING
    for vertex, (edge1, edge2), ((a1, b1), (a2, b2)), *_ in strokes:
        got = window(vertex, reach)
        if got is None:
            continue
        region, tx, ty, dist = got
        take = outline_ok[region] & (dist <= reach) & (dist < best[region])
        number += 1
        if not take.any():
            continue
        cx, cy = tx * sx, ty * sy
        x1 = a1 - b1 * _pseudo_distance(edge1, cx, cy) / px  # f / w of each side's edge line
        x2 = a2 - b2 * _pseudo_distance(edge2, cx, cy) / px
        stored = OUTLINE_RANGE * outline_field[region]
        # zone texels on the corner's side of both lines' centres (f / w >= 0 there): past a
        # centre line the stroke's other edge is nearer, which the lines know nothing of
        zone = (dist <= STROKE_ZONE) & (x1 >= -0.25) & (x2 >= -0.25)
        kept = _relative(stored)
        write(number, region, take, dist, np.where(zone, _relative(x1), kept), np.where(zone, _relative(x2), kept),
              kept, zone)
    if (owner < 0).all():
        return None
    # A zone texel beside a texel of no corner or of another corner would be filtered with
    # values of other lines: it takes the ring's value instead (which meets neutral texels cleanly).
    padded = np.pad(owner, 1, constant_values=-1)
    alone = np.zeros((h, w), bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            alone |= padded[1 + dy:1 + dy + h, 1 + dx:1 + dx + w] != owner
    demote = alone & (owner >= 0) & in_zone
    out[0][demote] = out[1][demote] = ring[demote]
    zone = in_zone & ~demote
    if not zone.any() or not rounding:
        return out
    # the drawn edge in each zone texel's units: P = 0 (region corners), X = 1 (outline corners)
    edge = np.where(owner > len(corners), np.float32(2.0 / (OUTLINE_RANGE + 1.0)), np.float32(0.5))
    return np.stack([_rounded(c, zone, owner, edge) for c in out])


@hookimpl
def mcdf_register_stages(register):
    register("corners", "polygon", polygon_corners,
             description="Sharp corners where straight edges of the regions meet (cRNR channels)")
