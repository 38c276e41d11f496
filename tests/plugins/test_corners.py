"""Corner channels (spec #chunk-crnr): found from the raster, stored in cRNR, drawn by the median rule."""

from pathlib import Path

import numpy as np
import pytest

import mcdf
from mcdf import layouts
from mcdf.formats.mcdf_container import decode_bytes, encode_bytes
from mcdf.plugins import corners

ROOT = Path(__file__).resolve().parents[2]
STAR = ROOT / "benchmarks" / "data" / "corners" / "star5.svg"


def star_vertices(scale: float) -> np.ndarray:
    """The star5 SVG's ten vertices (benchmarks/corners.py draws it: centre (256, 270), radii 230, 92)."""
    k = np.arange(10)
    r = np.where(k % 2 == 0, 230.0, 92.0)
    a = np.radians(-90.0 + 36.0 * k)
    return np.stack([256 + r * np.cos(a), 270 + r * np.sin(a)], -1) * scale


@pytest.fixture(scope="module")
def star():
    source = mcdf.load_image(STAR, input_size=256)
    image, found = found_corners(source, 128)
    plain = mcdf.encode(source, size=128, fit=False, outline_metric="none")
    return source, image, plain, found


def test_every_vertex_of_a_star_is_found_to_a_fraction_of_a_pixel(star):
    source, _, _, checked = star
    _, found = found_corners(source, 128, check=False)  # all that were found, before the check at 2x
    truth = star_vertices(0.5)  # the 256 input
    assert len(found) == 10 and 8 <= len(checked) <= 10
    errors = [np.hypot(*(truth - vertex).T).min() for vertex, _, _, _ in found]
    # the lines' crossing amplifies their offset errors at sharp tips (1 / sin(18 deg) = 3.2x)
    assert max(errors) < 0.75 and float(np.median(errors)) < 0.3, errors
    assert all(low < high for _, _, low, high in found)


def test_channels_are_neutral_away_from_corners(star):
    _, image, _, _ = star
    k = image.corners
    assert k.shape == (2, 128, 128) and k.dtype == np.uint8
    active = (k[0] != 255) | (k[1] != 0)
    ty, tx = np.nonzero(active)
    truth = star_vertices(128 / 512)
    dist = np.hypot(tx[:, None] + 0.5 - truth[None, :, 0], ty[:, None] + 0.5 - truth[None, :, 1]).min(axis=1)
    assert active.sum() > 10 * 10
    assert dist.max() <= corners.ZONE + corners.RING + 0.4  # the found vertices lie within 0.4 texel of the true ones


def test_neutral_channels_draw_exactly_as_none(star):
    _, _, plain, _ = star
    neutral = np.zeros((2, plain.height, plain.width), np.uint8)
    neutral[0] = 255
    with_neutral = mcdf.McdfImage(**{**plain.__dict__, "corners": neutral})
    for size in (128, 300, 1024):
        a = mcdf.render(plain, width=size, height=size, renderer="cpu").astype(int)
        b = mcdf.render(with_neutral, width=size, height=size, renderer="cpu").astype(int)
        assert np.abs(a - b).max() <= 1


def test_corners_are_sharper_at_8x(star):
    """The mean error within 8 px of the true vertices, rendered at 1024 from 128 fields, falls
    to at most half of what the fields alone give."""
    _, image, plain, _ = star
    truth = mcdf.load_image(STAR, input_size=1024).astype(int)
    y, x = np.mgrid[0:1024, 0:1024] + 0.5
    v = star_vertices(2.0)
    discs = np.hypot(x[..., None] - v[:, 0], y[..., None] - v[:, 1]).min(axis=-1) <= 8

    def disc_error(im):
        out = mcdf.render(im, width=1024, height=1024, renderer="cpu").astype(int)
        return np.abs(out - truth)[discs].mean()

    sharp, round_ = disc_error(image), disc_error(plain)
    assert sharp <= 0.5 * round_, (sharp, round_)


def test_cRNR_round_trip_and_version(star):
    _, image, plain, _ = star
    data = encode_bytes(image)
    assert data[9 + 8: 9 + 10] == bytes([1, 5])  # HEAD: version 1.5
    assert b"cRNR" in data
    back = decode_bytes(data)
    assert np.array_equal(back.corners, image.corners)
    assert decode_bytes(encode_bytes(plain)).corners is None
    assert encode_bytes(plain)[9 + 9] < 5


def test_reader_rejects_a_second_or_malformed_cRNR(star):
    from mcdf.formats.mcdf_container import _chunk

    _, image, _, _ = star
    data = encode_bytes(image)
    at = data.index(b"cRNR") - 4
    length = int.from_bytes(data[at:at + 4], "little")
    chunk = data[at:at + 12 + length]
    with pytest.raises(mcdf.McdfFormatError, match="more than one cRNR"):
        decode_bytes(data[:at] + chunk + data[at:])
    body = bytearray(chunk[8:8 + length])
    body[0] = 4  # semantic 4 in cRNR
    with pytest.raises(mcdf.McdfFormatError, match="cRNR must hold semantic 5"):
        decode_bytes(data[:at] + _chunk(b"cRNR", bytes(body)) + data[at + 12 + length:])


@pytest.mark.parametrize("layout", ["separate", "packed", "paper"])
def test_layouts_carry_corners(star, layout):
    _, image, _, _ = star
    textures = layouts.pack(image, layout)
    back = layouts.unpack(textures)
    if layout == "paper":  # a file without oIDX: K1, K2 in mcdf_outline B, A, still 12 bytes a texel
        assert "mcdf_corners" not in textures.textures and textures.corners_in_outline
        assert np.array_equal(back.corners, image.corners)
        assert textures.nbytes() == 12 * 128 * 128
    else:
        assert textures.textures["mcdf_corners"].shape == (128, 128, 2)
        assert np.array_equal(back.corners, image.corners)
        # 2 bytes a texel more than the layout without corners
        assert textures.nbytes() - layouts.pack(mcdf.McdfImage(**{**image.__dict__, "corners": None}),
                                                layout).nbytes() == 2 * 128 * 128


def test_no_corner_on_curves():
    """A disc has no vertex: no corner channels."""
    rgba = np.zeros((128, 128, 4), np.uint8)
    y, x = np.mgrid[0:128, 0:128] + 0.5
    inside = np.clip(40.5 - np.hypot(x - 64, y - 64), 0, 1)
    rgba[..., 0] = 200
    rgba[..., 3] = np.round(inside * 255).astype(np.uint8)
    image = mcdf.encode(rgba, size=64, fit=False, outline_metric="none", corners=corners.polygon_corners)
    assert image.corners is None


def test_polygon_is_a_registered_corners_stage_and_encode_takes_its_name():
    from mcdf.pluginmanager import default_registry

    assert default_registry().get("corners", "polygon").function is corners.polygon_corners
    source = mcdf.load_image(STAR, input_size=128)
    by_name = mcdf.encode(source, size=64, fit=False, corners="polygon")
    by_function = mcdf.encode(source, size=64, fit=False, corners=corners.polygon_corners)
    assert by_name.corners is not None and np.array_equal(by_name.corners, by_function.corners)
    assert mcdf.encode(source, size=64, fit=False, corners="none").corners is None
    with pytest.raises(Exception, match="no corners stage named 'nosuch'"):
        mcdf.encode(source, size=64, fit=False, corners="nosuch")


def test_cli_and_pipeline_write_corners_and_inspect_counts_their_bytes(tmp_path):
    import json
    import subprocess
    import sys

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "mcdf.cli", *map(str, args)], capture_output=True, text=True)

    out = tmp_path / "star.mcdf"
    done = cli("encode", STAR, "-o", out, "--size", 64, "--corners", "polygon", "--outline-metric", "relsdf1")
    assert done.returncode == 0, done.stderr
    described = json.loads(cli("inspect", out, "--json").stdout)
    assert described["version"] == "1.5"  # cRNR with the paper's metric (format 1.0 without it)
    assert any(c["name"].startswith("corner 1") for c in described["channels"])
    per_texel = {d["name"]: d["gpu_bytes"] / (64 * 64) for d in described["layouts"]}
    assert per_texel["paper"] == 12 and 12 <= per_texel["separate"] < 12.1 and 10 <= per_texel["packed"] < 10.1

    bad = cli("encode", STAR, "-o", tmp_path / "bad.mcdf", "--corners", "nosuch")
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "no corners stage named 'nosuch'" in bad.stderr

    config = tmp_path / "run.toml"
    config.write_text(f'[input]\npaths = ["{STAR}"]\n[encode]\nsize = 64\ncorners = "polygon"\n'
                      f'[output]\ndir = "{tmp_path / "out"}"\n')
    done = cli("pipeline", "run", config)
    assert done.returncode == 0, done.stderr
    assert mcdf.read_mcdf(tmp_path / "out" / "star5.mcdf").corners is not None
    config.write_text(config.read_text().replace('"polygon"', '"nosuch"'))
    checked = cli("pipeline", "check", config)
    assert checked.returncode != 0 and "encode.corners: no corners stage named 'nosuch'" in checked.stderr


# --------------------------------------------------------------------------- curved tips

CURVED = ROOT / "benchmarks" / "data" / "corners"


def listed_tips(path: Path, scale: float) -> np.ndarray:
    """The tips a benchmark SVG lists in its data-vertices attributes, at ``scale`` of its 512 units."""
    import re

    text = path.read_text()
    pts = [[float(v) for v in p.split(",")] for m in re.finditer(r'data-vertices="([^"]*)"', text) for p in m.group(1).split()]
    return np.array(pts) * scale


def found_corners(source, size, **options):
    found = []
    original = corners._rasterise

    def spy(found_corners, fields, spread, scale, *rest, **named):
        found[:] = found_corners  # the last call's: the corners the check at input resolution kept
        return original(found_corners, fields, spread, scale, *rest, **named)

    corners._rasterise = spy
    try:
        image = mcdf.encode(source, size=size, fit=False, outline_metric="none",
                            corners=lambda *a, **k: corners.polygon_corners(*a, **k, **options))
    finally:
        corners._rasterise = original
    return image, found


@pytest.mark.parametrize("name", ["curved-flame", "curved-crescent", "curved-pie"])
def test_tips_of_curved_sides_are_found_to_a_pixel(name):
    path = CURVED / f"{name}.svg"
    source = mcdf.load_image(path, input_size=512)
    _, found = found_corners(source, 256)
    truth = listed_tips(path, 1.0)
    errors = [np.hypot(*(vertex - truth).T).min() for vertex, _, _, _ in found]
    # (the crescent's cusps, two curves meeting at a few degrees, are ill-conditioned along their
    # axis: drawn at 1x-4x before area reduction, its tip lands 0.5-1.8 px from the listed one)
    assert len(found) == len(truth) and max(errors) < (2.0 if name == "curved-crescent" else 1.5), errors
    curves = [edge for _, lines, _, _ in found for edge in lines if len(edge) == 5]
    assert curves and all(edge[3] != 0 for edge in curves)
    _, straight_only = found_corners(source, 256, curved=False)
    assert len(straight_only) < len(found)  # what the straight-sided detection misses


def test_a_curved_tip_is_sharp_at_8x():
    path = CURVED / "curved-flame.svg"
    source = mcdf.load_image(path, input_size=256)
    image, _ = found_corners(source, 128)
    assert image.corners is not None
    plain = mcdf.encode(source, size=128, fit=False, outline_metric="none")
    truth = mcdf.load_image(path, input_size=1024)[..., 3].astype(int)
    tip = listed_tips(path, 2.0)[0]
    y, x = np.mgrid[0:1024, 0:1024] + 0.5
    disc = np.hypot(x - tip[0], y - tip[1]) < 12
    sharp = np.abs(mcdf.render(image, width=1024)[..., 3].astype(int) - truth)[disc].mean()
    rounded = np.abs(mcdf.render(plain, width=1024)[..., 3].astype(int) - truth)[disc].mean()
    assert sharp < 0.5 * rounded, (sharp, rounded)


def test_curved_tips_leave_polygons_alone():
    source = mcdf.load_image(STAR, input_size=256)
    with_curves, _ = found_corners(source, 128)
    without, _ = found_corners(source, 128, curved=False)
    assert np.array_equal(with_curves.corners, without.corners)


def test_a_curved_edges_pseudo_distance_is_the_curves_and_the_tangents_beyond_the_tip():
    # the parabola v = a u^2 off the x axis, inside below it (y > 0 is "inward" for n = (0, -1))
    a = 0.02
    edge = (np.array([0.0, -1.0]), 0.0, np.array([1.0, 0.0]), a, np.array([0.0, 0.0]))
    u = np.linspace(-5, 10, 31)
    on_curve = corners._pseudo_distance(edge, u, np.where(u > 0, a * u * u, 0.0))
    assert np.abs(on_curve).max() < 1e-9  # zero on the curve, and on the tangent beyond the tip
    normal = np.array([-2 * a * 4, 1.0]) / np.hypot(2 * a * 4, 1.0)  # the curve's inward normal at u = 4
    inside = corners._pseudo_distance(edge, np.array([4.0 + normal[0]]), np.array([a * 16 + normal[1]]))
    assert inside[0] == pytest.approx(1.0, abs=0.01)  # a pixel inside the curve, measured across it
    flipped = corners._pseudo_distance(corners._flipped(edge), u, np.full_like(u, 0.7))
    assert np.allclose(flipped, -corners._pseudo_distance(edge, u, np.full_like(u, 0.7)))


def test_the_check_at_input_resolution_leaves_2x_no_worse(star):
    """The corners the check keeps draw the input's resolution (the fields' 2x) at least as close to
    the source as all corners found (it leaves out corners that cost there)."""
    source, checked, _, _ = star
    unchecked, _ = found_corners(source, 128, check=False)
    truth = source.astype(float)

    def error(image):
        out = mcdf.render(image, width=256, height=256, renderer="cpu").astype(float)
        return float(np.mean((out - truth) ** 2))

    assert error(checked) <= error(unchecked)


def test_zone_texels_are_rounded_to_keep_the_filtered_edge_on_its_line():
    """A linear channel (a line at 30 degrees, the edge where it is 0.5) rounded to 8 bits texel by
    texel to the nearest step draws its bilinear edge further from the line than _rounded's (a
    small gain: 0.197 -> 0.175 steps RMS here, 2-15 % on other slopes and angles)."""
    h = w = 24
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    exact = 0.5 + 0.013 * ((x - 11.3) * np.cos(0.52) + (y - 12.1) * np.sin(0.52))
    zone = np.ones((h, w), bool)
    owner = np.ones((h, w), np.int64)
    edge = np.full((h, w), 0.5, np.float32)
    rounded = corners._rounded(exact.astype(np.float32), zone, owner, edge).astype(np.float64)
    nearest = np.rint(exact * 255) / 255
    assert np.all(np.abs(rounded * 255 - exact * 255) < 1.0)  # still one of the two nearest steps
    fine = np.linspace(0, h - 1, 8 * (h - 1) + 1)

    def edge_error(values):
        import cv2
        up = values.astype(np.float32)
        gy, gx = np.meshgrid(fine, fine, indexing="ij")
        sampled = cv2.remap(up, gx.astype(np.float32), gy.astype(np.float32), cv2.INTER_LINEAR)
        truth = cv2.remap(exact.astype(np.float32), gx.astype(np.float32), gy.astype(np.float32), cv2.INTER_LINEAR)
        near = np.abs(truth - 0.5) < 0.01
        return float(np.sqrt(np.mean((sampled - truth)[near] ** 2)))

    assert edge_error(rounded) < 0.95 * edge_error(nearest)


def test_the_corners_of_small_letters_are_sharpened():
    """OpenMoji 1F6D1's "STOP": sides of 4-5 texels, too short for the side fit's margins of a
    texel and a half and a pixel at each end, fitted with less left out (``_fit_side(short=True)``)."""
    from mcdf.evaluation.metrics import render_region

    stop = ROOT / "examples" / "openmoji" / "1F6D1.svg"
    source = mcdf.load_image(stop, input_size=512)
    plain = mcdf.encode(source, size=256, fit=False)
    sharp = mcdf.encode(source, size=256, fit=False, corners=corners.polygon_corners)
    truth = mcdf.load_image(stop, input_size=2048).astype(float)
    # corners of the T's bar and of the S, and the P's counter's lower left (at 2048), whose lower side
    # of 12 px kept 2 of its centres in the short fit until the margin left 3 for sides of odd lengths
    for x, y in [(1333.0, 955.0), (869.0, 955.0), (1333.0, 992.0)]:
        box = (int(x) - 16, int(y) - 16, 32, 32)
        yy, xx = np.mgrid[:32, :32] + 0.5
        disc = np.hypot(xx - 16 - x % 1, yy - 16 - y % 1) <= 8
        want = truth[box[1]:box[1] + 32, box[0]:box[0] + 32]
        errors = []
        for image in (plain, sharp):
            got = render_region(image, 2048, 2048, box).astype(float)
            over = [p[..., :3] * p[..., 3:] / 255 + 255 * (1 - p[..., 3:] / 255) for p in (got, want)]
            errors.append(float(np.abs(over[0] - over[1])[disc].mean()))
        assert errors[1] < 0.5 * errors[0], ((x, y), errors)  # 8.4 -> 0.9, 8.5 -> 2.3, 15.1 -> 1.3 measured


def test_a_short_side_of_an_odd_length_keeps_three_edge_points():
    """``_fit_side(short=True)`` leaves out as much at each end as leaves 3 points: a straight chain of
    12 pixels (ends 11 px apart) kept only 2 before, and gave no line."""
    sd = np.zeros((20, 30), np.float32)
    sd[:10] = 1.0  # inside above row 10: the edge runs along the top of row 10's pixels
    sd[10:] = -1.0
    sd[9] = 0.5
    gy, gx = np.gradient(sd)
    for length in (11, 12, 13):
        chain = np.stack([np.arange(5, 5 + length), np.full(length, 9)], -1)
        fit = corners._fit_side(chain, sd, gx, gy, 2.0, short=True)
        assert fit is not None, length
        assert abs(abs(float(fit[0][1])) - 1.0) < 1e-6 and fit[3] < 0.05
