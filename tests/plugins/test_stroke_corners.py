"""Outline corners (spec #outline-corners, version 1.7): the corners of the strokes' edges in the
corner channels of a RelSDF 3 file (an sCRN chunk), drawn by the median of the two edges'
relative distances and the outline's; the paper layout's corners in mcdf_outline B, A."""

import json
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

import mcdf
from mcdf import layouts
from mcdf.formats.mcdf_container import decode_bytes, encode_bytes
from mcdf.formats.png_set import read_png_set, write_png_set
from mcdf.plugins import corners

ROOT = Path(__file__).resolve().parents[2]
STAR = ROOT / "benchmarks" / "data" / "corners" / "star5-stroke.svg"
SIZE, INPUT, ZOOM = 128, 256, 8


def outer_tips(scale: float) -> np.ndarray:
    """The outer miter tips of star5-stroke's 12-unit stroke: each outer vertex of the star
    (centre (256, 270), radii 230, 92) moved out along its bisector by 6 / sin(half its angle)."""
    k = np.arange(0, 10, 2)
    a = np.radians(-90.0 + 36.0 * k)
    tip = np.stack([256 + 230 * np.cos(a), 270 + 230 * np.sin(a)], -1)
    inner = np.stack([256 + 92 * np.cos(a + np.radians(36)), 270 + 92 * np.sin(a + np.radians(36))], -1)
    side = inner - tip
    half = np.arccos(np.sum(side * (np.array([256.0, 270.0]) - tip), -1)
                     / (np.hypot(*side.T) * np.hypot(*(np.array([256.0, 270.0]) - tip).T)))
    out = (tip - np.array([256.0, 270.0])) / 230.0
    return (tip + out * 6.0 / np.sin(half)[:, None]) * scale


@pytest.fixture(scope="module")
def encoded():
    source = mcdf.load_image(STAR, input_size=INPUT)
    plain = mcdf.encode(source, size=SIZE, fit=False)
    sharp = mcdf.encode(source, size=SIZE, fit=False, corners=corners.polygon_corners)
    return plain, sharp


def disc_error(pixels, truth, points, radius=8.0):
    h, w = truth.shape[:2]
    yy, xx = np.mgrid[:h, :w] + 0.5
    near = np.zeros((h, w), bool)
    for x, y in points:
        near |= np.hypot(xx - x, yy - y) <= radius
    a = pixels[..., :3].astype(np.float64) * pixels[..., 3:] / 255 + 255 * (1 - pixels[..., 3:] / 255)
    b = truth[..., :3].astype(np.float64) * truth[..., 3:] / 255 + 255 * (1 - truth[..., 3:] / 255)
    return float(np.abs(a - b)[near].mean())


def test_the_strokes_tips_come_out_sharp(encoded):
    plain, sharp = encoded
    assert sharp.params.outline_metric == "relsdf3" and sharp.corners is not None
    stroke = corners.outline_mode(sharp.outline)
    assert ((sharp.corners[0] != 255) | (sharp.corners[1] != 0))[stroke].sum() > 50  # outline corner texels
    big = SIZE * ZOOM
    truth = mcdf.load_image(STAR, input_size=big)
    tips = outer_tips(big / 512.0)
    today = disc_error(mcdf.render(plain, width=big, height=big), truth, tips)
    now = disc_error(mcdf.render(sharp, width=big, height=big), truth, tips)
    assert now < 0.85 * today, (today, now)  # 18.3 -> 11.0 when measured (acute 36-degree tips at 128 texels)


def test_the_file_holds_scrn_version_1_7_and_reads_back(encoded):
    _, sharp = encoded
    data = encode_bytes(sharp)
    assert data[9 + 9] == 7 and b"sCRN" in data and b"cRNR" not in data
    again = decode_bytes(data)
    assert np.array_equal(again.corners, sharp.corners) and np.array_equal(again.outline, sharp.outline)


def _retyped(data: bytes, old: bytes, new: bytes) -> bytes:
    """The file with chunk type ``old`` renamed ``new`` (CRC recomputed) and HEAD's minor version 6."""
    out, pos = bytearray(data[:9]), 9
    while pos < len(data):
        (length,) = struct.unpack_from("<I", data, pos)
        kind, body = data[pos + 4:pos + 8], bytearray(data[pos + 8:pos + 8 + length])
        kind = new if kind == old else kind
        if kind == b"HEAD":
            body[1] = 6
        out += struct.pack("<I", length) + kind + body + struct.pack("<I", zlib.crc32(kind + bytes(body)))
        pos += 12 + length
    return bytes(out)


def test_a_1_6_crnr_of_a_relsdf3_file_keeps_no_values_in_outline_mode(encoded):
    _, sharp = encoded
    old = decode_bytes(_retyped(encode_bytes(sharp), b"sCRN", b"cRNR"))
    near = np.zeros(sharp.outline.shape, bool)
    mode = corners.outline_mode(sharp.outline)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            near |= np.roll(np.roll(mode, dy, 0), dx, 1)
    assert (old.corners[0][near] == 255).all() and (old.corners[1][near] == 0).all()
    assert np.array_equal(old.corners[:, ~near], sharp.corners[:, ~near])


def test_an_scrn_chunk_needs_relsdf3(encoded):
    _, sharp = encoded
    other = mcdf.encode(mcdf.load_image(STAR, input_size=64), size=32, fit=False, outline_metric="relsdf1",
                        corners=corners.polygon_corners)
    if other.corners is None:
        other.corners = np.stack([np.full((32, 32), 255, np.uint8), np.zeros((32, 32), np.uint8)])
    data = _retyped(encode_bytes(other), b"cRNR", b"sCRN")
    with pytest.raises(mcdf.McdfError, match="sCRN chunk in a file whose outline metric is not relsdf3"):
        decode_bytes(data)


def test_neutral_channels_draw_a_relsdf3_file_as_without_them(encoded):
    plain, _ = encoded
    neutral = mcdf.McdfImage(**{**plain.__dict__,
                                "corners": np.stack([np.full(plain.outline.shape, 255, np.uint8),
                                                     np.zeros(plain.outline.shape, np.uint8)])})
    assert np.array_equal(mcdf.render(neutral, width=300, height=300), mcdf.render(plain, width=300, height=300))


def test_the_paper_layout_holds_the_corners_at_12_bytes_a_texel(encoded):
    _, sharp = encoded
    assert sharp.outline_indices is None
    textures = layouts.pack(sharp, "paper")
    assert textures.corners_in_outline and "mcdf_corners" not in textures.textures
    assert np.array_equal(np.moveaxis(textures.textures["mcdf_outline"][..., 2:], -1, 0), sharp.corners)
    assert layouts.layout_bytes("paper", SIZE, SIZE, len(sharp.lut), has_corners=True) == 12 * SIZE * SIZE
    back = layouts.unpack(textures, source_size=sharp.source_size)
    assert np.array_equal(back.corners, sharp.corners)
    assert np.array_equal(mcdf.render(sharp, width=512, height=512, layout="paper"),
                          mcdf.render(sharp, width=512, height=512))


def test_a_paper_png_set_carries_the_corners_in_mcdf_outline(encoded, tmp_path):
    _, sharp = encoded
    write_png_set(sharp, tmp_path / "set", layout="paper")
    sidecar = json.loads((tmp_path / "set" / "mcdf.json").read_text())
    assert sidecar["format_version"] == 3
    assert sidecar["uniforms"]["mcdf_has_corners"] is True and sidecar["uniforms"]["mcdf_corners_in_outline"] is True
    assert [t["sampler"] for t in sidecar["textures"]] == ["mcdf_outline", "mcdf_fields", "mcdf_indices"]
    assert sidecar["textures"][0]["channels"] == ["outline", "CLUT quarters", "K1", "K2"]
    back = read_png_set(tmp_path / "set")
    assert encode_bytes(back) == encode_bytes(sharp)


def test_inspect_says_where_each_layout_keeps_the_corners(encoded):
    from mcdf.describe import describe_layouts

    _, sharp = encoded
    found = {d["name"]: d for d in describe_layouts(sharp)}
    assert found["paper"]["gpu_bytes"] == 12 * SIZE * SIZE and found["paper"]["corners"] == "in mcdf_outline"
    assert found["packed"]["gpu_bytes"] == 10 * SIZE * SIZE + 4 * len(sharp.lut)
    assert found["packed"]["corners"] == "in mcdf_corners"
    # and names the chunk a RelSDF 3 file keeps them in
    from mcdf.describe import describe

    names = [c["name"] for c in describe(sharp)["channels"]]
    assert names[-2:] == ["corner 1 (sCRN)", "corner 2 (sCRN)"]


@pytest.mark.parametrize("layout", layouts.LAYOUTS)
def test_the_shipped_shader_draws_the_outline_corners_as_the_cpu_renderer(gl, encoded, layout):
    from mcdf.plugins import render_gl

    _, sharp = encoded
    cpu = mcdf.render(sharp, width=1024, height=1024, layout=layout)
    drawn = render_gl.render_gl(sharp, width=1024, height=1024, layout=layout)
    difference = np.abs(cpu.astype(int) - drawn).max(-1)
    assert difference.max() <= 1 and difference.mean() < 0.01, (difference.max(), difference.mean())


CACTUS = ROOT / "examples" / "openmoji" / "1F335.svg"
#: Cusps of OpenMoji 1F335 (at 2048) where a spine's side runs straight into its tip and bends
#: further on: a parabola over the side's 6 texels took the far bend for the tip's, and drew the
#: tip thin and bent, costly at 2x (left out).
CUSPS = [(888.0, 209.0), (1590.0, 753.0), (853.0, 1581.0)]


def test_tips_whose_sides_bend_away_from_them_are_sharpened():
    from mcdf.evaluation.metrics import render_region

    source = mcdf.load_image(CACTUS, input_size=512)
    plain = mcdf.encode(source, size=256, fit=False)
    sharp = mcdf.encode(source, size=256, fit=False, corners=corners.polygon_corners)
    truth = mcdf.load_image(CACTUS, input_size=2048)
    for x, y in CUSPS:
        box = (int(x) - 16, int(y) - 16, 32, 32)
        crop = truth[box[1]:box[1] + 32, box[0]:box[0] + 32]
        centre = [(16.0 + x - int(x), 16.0 + y - int(y))]
        before = disc_error(render_region(plain, 2048, 2048, box), crop, centre)
        after = disc_error(render_region(sharp, 2048, 2048, box), crop, centre)
        assert after < 0.75 * before, ((x, y), before, after)  # 16.1 -> 8.2, 13.9 -> 10.1, 11.1 -> 7.9 measured


def test_the_parabola_fit_is_numpys_least_squares():
    mask = mcdf.load_image(ROOT / "benchmarks" / "data" / "corners" / "curved-crescent.svg", input_size=256)[..., 3] > 127
    import cv2

    contour = cv2.findContours(mask.view(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)[0][0][:, 0, :].astype(float)
    for start in range(0, len(contour) - 12, 37):
        u = np.cumsum(np.r_[0.5, np.hypot(*np.diff(contour[start:start + 12], axis=0).T)])
        v = contour[start:start + 12, 1] - contour[start, 1]
        assert np.allclose(corners._parabola(u, v), np.polyfit(u, v, 2)[::-1], rtol=1e-7, atol=1e-9)


DRAGON = ROOT / "examples" / "openmoji" / "1F409.svg"


@pytest.fixture(scope="module")
def dragon():
    source = mcdf.load_image(DRAGON, input_size=512)
    return source, mcdf.encode(source, size=256, fit=False), mcdf.encode(source, size=256, fit=False,
                                                                          corners=corners.polygon_corners)


def test_acute_tips_are_kept_where_they_gain_at_8x_and_2x_stays_no_worse(dragon):
    """Two acute tips of holes between the dragon's strokes (16 and about 30 degrees): the first's mask
    ends 3 px before its tangents cross (``TIP_NARROW``), the second costs at 2x (its box ramp fades
    beyond the tip) and gains at 8x, and the others' gains at 2x pay for it (``BUDGET``)."""
    from mcdf.evaluation.metrics import render_region

    source, plain, sharp = dragon
    truth = mcdf.load_image(DRAGON, input_size=2048)
    for x, y in [(1077.0, 667.0), (446.0, 880.0)]:  # at 2048
        box = (int(x) - 16, int(y) - 16, 32, 32)
        crop = truth[box[1]:box[1] + 32, box[0]:box[0] + 32]
        centre = [(16.0 + x - int(x), 16.0 + y - int(y))]
        before = disc_error(render_region(plain, 2048, 2048, box), crop, centre)
        after = disc_error(render_region(sharp, 2048, 2048, box), crop, centre)
        assert after < 0.8 * before, ((x, y), before, after)  # 35.4 -> 19.2, 21.8 -> 15.4 measured
    for bg in (255.0, 0.0):  # the whole image at the input's resolution (2x), over white and black
        def error(image, bg=bg):
            p = mcdf.render(image, width=512, height=512).astype(np.float64)
            over = [q[..., :3] * q[..., 3:] / 255 + bg * (1 - q[..., 3:] / 255) for q in (p, source.astype(np.float64))]
            return float(np.mean((over[0] - over[1]) ** 2))
        assert error(sharp) <= error(plain)


def test_the_check_keeps_the_scores_of_corners_whose_texels_did_not_change(dragon, monkeypatch):
    """The check's second round draws again only the corners near texels the first round changed:
    the same channels as drawing every corner again."""
    source, _, sharp = dragon
    costly = corners._costly
    monkeypatch.setattr(corners, "_costly", lambda *a, previous=None, **k: costly(*a, previous=None, **k))
    again = mcdf.encode(source, size=256, fit=False, corners=corners.polygon_corners)
    assert np.array_equal(again.corners, sharp.corners) and np.array_equal(again.outline, sharp.outline)


def test_the_check_draws_the_outline_as_the_cpu_renderer(encoded):
    """The check at input resolution draws the outline without corners as the CPU renderer does
    (Catmull-Rom squared taps, the coverage of ``2 (k - x) max(x, k / 4)`` with the taps' gradient),
    at the input's pixels and at 8x: an OpenCV bicubic of ``f / w`` and its own differences drew the
    strokes' edges with a ripple and left out acute tips that the renderer draws right."""
    from mcdf.plugins.render_cpu import relsdf3_coverage_offset

    plain, _ = encoded
    field = plain.outline
    top = float(np.iinfo(field.dtype).max)
    squares = (field.astype(np.float32) * np.float32(corners.OUTLINE_RANGE / top)) ** 2
    slopes = np.gradient(squares)
    for zoom in (2, ZOOM):
        size = zoom * SIZE
        y, x = np.mgrid[:size, :size] + 0.5
        u, v = (x / zoom - 0.5).astype(np.float32), (y / zoom - 0.5).astype(np.float32)
        _, drawn = corners._outline_drawn(squares, slopes, u, v, (zoom, zoom))
        renderer = relsdf3_coverage_offset(field, size, size, 1.0) + 0.5
        assert np.abs(drawn - renderer).max() < 1e-3, zoom  # the old model: 0.47 at 2x, 1.0 at 8x


def test_a_tip_moved_along_its_axis_is_the_same_tip_shifted():
    """``_shifted`` (the check's moves of an acute tip's vertex, ``_placed``) moves the vertex and both
    edges, lines and curves alike, by the same offset along the bisector: the pseudo-distances are the
    original's, shifted."""
    half = np.radians(20.0)  # a 40-degree tip pointing along +x
    n1, n2 = np.array([np.sin(half), np.cos(half)]), np.array([np.sin(half), -np.cos(half)])
    vertex = np.array([10.0, 5.0])
    t2 = np.array([-np.cos(half), -np.sin(half)])  # along the second side, into it
    lines = ((n1, float(n1 @ vertex)), (n2, float(n2 @ vertex), t2, 0.05, vertex))
    stroke = (vertex, lines, ((1.0, 0.3), (1.0, 0.3)), ((1.0, 0.3), (1.0, 0.3)))
    moved = corners._shifted(stroke, 0.7)
    axis = (n1 + n2) / np.hypot(*(n1 + n2))
    assert np.allclose(moved[0], vertex + 0.7 * axis) and moved[2:] == stroke[2:]
    x, y = np.random.default_rng(3).uniform(0.0, 20.0, (2, 200))
    for before, after in zip(lines, moved[1]):
        assert np.allclose(corners._pseudo_distance(after, x + 0.7 * axis[0], y + 0.7 * axis[1]),
                           corners._pseudo_distance(before, x, y))
    assert corners._shifted(stroke, 0.0) is stroke


def test_the_check_keys_a_corners_scores_by_what_it_is():
    """The check's second round finds a corner's scores by its numbers, not by the object's identity."""
    vertex = np.array([3.0, 4.0])
    edge = (np.array([0.0, 1.0]), 4.0)
    corner = (vertex, (edge, edge), 0, 1)
    copy = (vertex.copy(), ((edge[0].copy(), 4.0), (edge[0].copy(), 4.0)), 0, 1)
    assert corners._corner_key(corner, False) == corners._corner_key(copy, False)
    assert corners._corner_key(corner, False) != corners._corner_key(corner, True)
    assert corners._corner_key(corner, False) != corners._corner_key((vertex + 0.5, (edge, edge), 0, 1), False)


PINEAPPLE = ROOT / "examples" / "openmoji" / "1F34D.svg"


def test_a_gap_tip_whose_sides_bend_near_it_takes_the_lines_from_near_the_tip():
    """The gap between 1F34D's strokes at (1319, 391) (at 2048): its sides bend near the tip (the art's
    edge 0.3 px off the whole side's line 2 px from the vertex), so the side fits' crossing drew the tip
    short and off its axis. The lines refitted to the edge points near the tip (``_near_lines``) are a
    candidate, which the check picks by its 2x and 8x margins: the window lies between ink and
    transparency, where a dark background's zero margin made every candidate tie."""
    from mcdf.evaluation.metrics import render_region

    source = mcdf.load_image(PINEAPPLE, input_size=512)
    plain = mcdf.encode(source, size=256, fit=False)
    sharp = mcdf.encode(source, size=256, fit=False, corners=corners.polygon_corners)
    truth = mcdf.load_image(PINEAPPLE, input_size=2048)
    x, y = 1319.0, 391.0
    box = (int(x) - 16, int(y) - 16, 32, 32)
    crop = truth[box[1]:box[1] + 32, box[0]:box[0] + 32]
    centre = [(16.0 + x - int(x), 16.0 + y - int(y))]
    before = disc_error(render_region(plain, 2048, 2048, box), crop, centre)
    after = disc_error(render_region(sharp, 2048, 2048, box), crop, centre)
    assert after < 0.5 * before, (before, after)  # 22.8 -> 7.1 measured (21.7 with the side fits' lines)


def test_the_near_lines_follow_the_sides_where_they_bend_near_the_tip():
    """Edge points of a 40-degree tip whose sides turn by 4 degrees at 6 px from the vertex: the
    lines from near the tip are the near parts' (to a hundredth of a degree), the whole sides' far off."""
    vertex = np.array([100.0, 100.0])
    half = np.radians(20.0)
    points, lines = [], []
    for sign in (1.0, -1.0):
        far = np.array([np.cos(sign * half), np.sin(sign * half)])  # along the side, away from the tip
        bend = sign * np.radians(4.0)
        rot = np.array([[np.cos(bend), -np.sin(bend)], [np.sin(bend), np.cos(bend)]])
        near = rot @ far  # the first 6 px run 4 degrees off the far part's direction
        u = np.arange(0.5, 30.0, 0.5)
        knee = vertex + 6.0 * near
        points.append(np.where(u[:, None] <= 6.0, vertex + u[:, None] * near, knee + (u[:, None] - 6.0) * far))
        normal = sign * np.array([far[1], -far[0]])  # outward: away from the tip's inside
        lines.append((normal, float(normal @ knee)))  # the far part's line (through the knee)
    edge = np.concatenate(points)
    got = corners._near_lines(vertex, tuple(lines), edge, px=2.0)
    assert got is not None
    moved, refit = got
    assert np.hypot(*(moved - vertex)) < 0.05
    for (n, _), (n0, _) in zip(refit, lines):
        assert abs(np.degrees(np.arccos(np.clip(n @ n0, -1, 1))) - 4.0) < 0.01
