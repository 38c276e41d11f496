"""Line half widths (w of eq. 1-2) from the skeleton: smoothed along lines, so that one bump
pixel on a thick stroke's edge does not hand its own tiny width to the pixels around it."""

import numpy as np
import pytest
from PIL import Image, ImageDraw

import mcdf
from mcdf.plugins.outline import extract_outline, line_half_widths


def _stroke(width_px=14.0, bump=None, size=256, ss=8):
    """An antialiased black ring on white (an OpenMoji-like stroke), optionally with one
    extra black pixel on its outer edge at ``bump`` = (y, x)."""
    big = Image.new("L", (size * ss, size * ss), 255)
    r_out, r_in = 90 + width_px / 2, 90 - width_px / 2
    c = size * ss / 2
    draw = ImageDraw.Draw(big)
    draw.ellipse([c - r_out * ss, c - r_out * ss, c + r_out * ss, c + r_out * ss], fill=0)
    draw.ellipse([c - r_in * ss, c - r_in * ss, c + r_in * ss, c + r_in * ss], fill=255)
    grey = np.asarray(big.resize((size, size), Image.BOX)).copy()
    if bump is not None:
        grey[bump] = 0
    return np.dstack([grey, grey, grey, np.full_like(grey, 255)])


def _outline(rgba):
    return extract_outline(mcdf.stage("flatten", "default")(rgba))


def test_half_width_of_an_antialiased_ring_is_its_half_stroke():
    outline = _outline(_stroke(14.0))
    w = outline.half_width[outline.mask]
    # the ring's stroke is 14 px: w = 7 within a pixel everywhere on it, and smooth
    assert np.median(w) == pytest.approx(7.0, abs=0.6)
    assert np.percentile(w, 1) > 6.0 and np.percentile(w, 99) < 8.0


def test_a_bump_pixel_does_not_give_its_width_to_the_stroke_around_it():
    # the ring's outer edge at the right runs through x = 128 + 97 = 225; the pixel just
    # outside it, made black, becomes a skeleton pixel of its own with a width near 1
    bump = (128, 226)
    rgba = _stroke(14.0, bump=bump)
    flat = mcdf.stage("flatten", "default")(rgba)
    outline = extract_outline(flat)
    assert outline.skeleton[120:137, 222:232].any()
    raw = line_half_widths(outline.signed_distance, outline.skeleton, smoothing=0, bump_reach=0)
    smooth = outline.half_width
    around = np.s_[118:139, 222:236]  # the bump and 10 px of stroke edge and outside around it
    assert raw[around].min() < 3.0  # taken as it is, the bump hands its own width around
    assert smooth[around].min() > 6.0  # the pixels around it keep the stroke's width


def test_relsdf2_draws_no_bump_far_from_a_bump_pixel():
    """The rendered ring (RelSDF 2, 128 fields, 512 view) matches the render of the ring
    without the bump except within a few pixels of the bump."""
    white = (255, 255, 255, 255)
    plain, bumped = _stroke(14.0), _stroke(14.0, bump=(128, 226))
    renders = [mcdf.render(mcdf.encode(x, size=128, outline_metric="relsdf2"), width=512, background=white)
               for x in (plain, bumped)]
    dark = [r[..., :3].mean(axis=2) < 128 for r in renders]
    differ = np.argwhere(dark[0] != dark[1]) / 2.0  # in input pixels
    if len(differ):
        assert np.hypot(differ[:, 0] - 128, differ[:, 1] - 226).max() < 4.0


def test_the_smoothed_widths_are_computed_only_when_a_metric_reads_them(monkeypatch):
    """RelSDF 2 alone reads Outline.half_width: other metrics' encodes never pay for line_half_widths."""
    import mcdf.plugins.outline as outline_module

    calls = []
    original = outline_module.line_half_widths
    monkeypatch.setattr(outline_module, "line_half_widths", lambda *a, **k: calls.append(1) or original(*a, **k))
    rgba = _stroke()
    for metric in ("relsdf1", "sdf", "df"):
        mcdf.encode(rgba, size=64, outline_metric=metric)
    assert calls == []
    mcdf.encode(rgba, size=64, outline_metric="relsdf2")
    assert calls == [1]
    mcdf.encode(rgba, size=64)  # the default, RelSDF 3, reads them too
    assert calls == [1, 1]



def test_the_nearest_wide_pixel_within_reach_is_the_exact_nearest():
    # the bump search's cell lookup against all pairs, chunked and not, on random pixels
    from mcdf.plugins.outline import nearest_within

    rng = np.random.default_rng(3)
    for _ in range(200):
        side = int(rng.integers(1, 150))
        q = rng.integers(0, side, (2, int(rng.integers(0, 200))))
        p = rng.integers(0, side, (2, int(rng.integers(0, 200))))
        reach = float(rng.uniform(0, 30))
        got = nearest_within(q[0], q[1], p[0], p[1], reach, max_pairs=int(rng.choice([1, 64, 1 << 21])))
        expected = np.full(q.shape[1], -1)
        if p.shape[1] and q.shape[1]:
            d2 = (q[0][:, None] - p[0][None]) ** 2 + (q[1][:, None] - p[1][None]) ** 2
            expected = np.where(d2.min(axis=1) <= reach * reach, np.argmin(d2, axis=1), -1)  # ties: lowest index
        assert np.array_equal(got, expected)


def test_bumps_take_their_widths_from_the_exact_nearest_wide_pixel(monkeypatch):
    # line_half_widths with an all-pairs nearest wide pixel gives the same widths, bit for bit
    from pathlib import Path

    import mcdf.plugins.outline as outline_module

    def all_pairs(qy, qx, py, px, reach):
        d2 = (qy[:, None] - py[None]) ** 2 + (qx[:, None] - px[None]) ** 2
        return np.where(d2.min(axis=1) <= reach * reach, np.argmin(d2, axis=1), -1)

    real = outline_module.nearest_within
    for svg in sorted((Path(__file__).resolve().parents[2] / "examples" / "openmoji").glob("*.svg")):
        outline = _outline(mcdf.load_image(svg, input_size=512))
        if not outline.skeleton.any():
            continue
        monkeypatch.setattr(outline_module, "nearest_within", real)
        fast = line_half_widths(outline.signed_distance, outline.skeleton)
        monkeypatch.setattr(outline_module, "nearest_within", all_pairs)
        slow = line_half_widths(outline.signed_distance, outline.skeleton)
        assert np.array_equal(fast.view(np.uint32), slow.view(np.uint32)), svg.stem
