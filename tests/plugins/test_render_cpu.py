"""CPU renderer: GPU-exact sampling, the shading rules of the spec, and renders of synthetic shapes."""

import cv2
import numpy as np
import pytest

import mcdf
from mcdf import testing
from mcdf.model import McdfImage, RenderParameters
from mcdf.plugins.render_cpu import _sample_linear, _sample_nearest, fwidth, top_two


def reference_bilinear(tex: np.ndarray, width: int, height: int) -> np.ndarray:
    """Textbook GPU bilinear filtering: texel centres at +0.5, clamp to edge."""
    h, w = tex.shape
    u = (np.arange(width) + 0.5) * w / width - 0.5
    v = (np.arange(height) + 0.5) * h / height - 0.5
    x0 = np.floor(u).astype(int)
    y0 = np.floor(v).astype(int)
    fx, fy = u - x0, v - y0
    cx = lambda x: np.clip(x, 0, w - 1)  # noqa: E731
    cy = lambda y: np.clip(y, 0, h - 1)  # noqa: E731
    t = tex.astype(np.float64)
    top = t[cy(y0)][:, cx(x0)] * (1 - fx) + t[cy(y0)][:, cx(x0 + 1)] * fx
    bottom = t[cy(y0 + 1)][:, cx(x0)] * (1 - fx) + t[cy(y0 + 1)][:, cx(x0 + 1)] * fx
    return top * (1 - fy)[:, None] + bottom * fy[:, None]


@pytest.mark.parametrize("size", [(64, 64), (333, 97), (16, 40), (7, 3), (1000, 1000)])
def test_linear_sampling_matches_gpu_bilinear(size):
    tex = np.random.default_rng(1).integers(0, 256, (23, 31)).astype(np.uint8)
    ours = _sample_linear(tex, *size, 255.0)
    assert ours == pytest.approx(reference_bilinear(tex, *size) / 255.0, abs=2e-5)


@pytest.mark.parametrize("size", [(64, 64), (333, 97), (100, 50), (7, 3), (255, 255)])
def test_nearest_sampling_uses_texel_under_pixel_centre(size):
    tex = np.random.default_rng(2).integers(0, 256, (2, 32, 32)).astype(np.uint8)
    width, height = size
    out = _sample_nearest(tex, width, height)
    for x, y in [(0, 0), (width - 1, height - 1), (width // 3, height // 2)]:
        tx, ty = int((x + 0.5) * 32 / width), int((y + 0.5) * 32 / height)
        assert out[1, y, x] == tex[1, ty, tx]


def test_top_two_agrees_with_sorting():
    rng = np.random.default_rng(3)
    fields = [rng.random((50, 50)).astype(np.float32) for _ in range(4)]
    fields[2][:10] = fields[1][:10]  # ties
    indices = [np.full((50, 50), k, np.uint8) for k in range(4)]
    (f1, i1), (f2, i2) = top_two(np.stack(fields), np.stack(indices))
    stack = np.stack(fields)
    order = np.argsort(-stack, axis=0, kind="stable")
    assert np.array_equal(f1, np.take_along_axis(stack, order[:1], 0)[0])
    assert np.array_equal(f2, np.take_along_axis(stack, order[1:2], 0)[0])
    assert np.array_equal(i1, order[0]) and np.array_equal(i2, order[1])


def test_fwidth_of_a_linear_ramp_is_its_slope():
    ramp = np.add.outer(np.arange(9) * 0.25, np.arange(11) * 0.5).astype(np.float32)
    assert fwidth(ramp) == pytest.approx(np.full(ramp.shape, 0.75))


def half_plane_image(size=8) -> McdfImage:
    """Left half colour 1 (red), right half colour 2 (transparent): boundary at x = size / 2."""
    d = np.arange(size) + 0.5 - size / 2  # signed distance to the boundary, positive right
    spread = 4.0
    right = np.clip(0.5 + d / (2 * spread), 0, 1)
    fields = np.zeros((4, size, size), np.uint8)
    fields[0] = np.round((1 - right) * 255)[None, :]
    fields[1] = np.round(right * 255)[None, :]
    indices = np.zeros((4, size, size), np.uint8)
    indices[0], indices[1] = 1, 0
    lut = np.array([[0, 0, 0, 0], [255, 0, 0, 255]], np.uint8)
    return McdfImage(fields, indices, lut, RenderParameters(outline_metric="none", region_spread=spread),
                     source_size=(size, size))


def test_region_boundary_is_a_one_pixel_ramp_at_the_right_place():
    # width 65: the boundary (half way) passes through the centre of pixel 32
    out = mcdf.render(half_plane_image(), width=65, height=4)
    alpha = out[0, :, 3].astype(int)
    assert (alpha[:32] == 255).all() and (alpha[33:] == 0).all()
    assert abs(alpha[32] - 128) <= 3
    assert (out[0, :33, :3] == (255, 0, 0)).all()  # straight alpha keeps the colour at the edge
    # width 64: the boundary lies on a pixel edge, so a one-pixel box filter leaves it sharp
    alpha = mcdf.render(half_plane_image(), width=64, height=64)[10, :, 3]
    assert alpha[31] == 255 and alpha[32] == 0


def test_region_ramp_follows_each_axis_scale():
    # squashed 16x vertically: the horizontal ramp must stay one pixel wide
    alpha = mcdf.render(half_plane_image(), width=65, height=2)[0, :, 3].astype(int)
    assert alpha[31] == 255 and alpha[33] == 0 and abs(alpha[32] - 128) <= 3


def runner_up_image(n=16) -> McdfImage:
    """A red band (slot 2) between grey (slot 1, left) and white (slot 3, right), analytic fields, spread 4:
    inside the band the runner-up slot changes from 1 to 3, on either side of the band's slot."""
    x = np.arange(n) + 0.5
    left, right = x - 5.0, 11.0 - x  # the band's edges at x = 5 and 11: inside where both > 0
    d = np.stack([-left, np.minimum(left, right), -right, np.full(n, -8.0)])
    fields = np.broadcast_to(np.clip(np.round((0.5 + d / 8) * 255), 0, 255).astype(np.uint8)[:, None, :], (4, n, n))
    indices = np.broadcast_to(np.arange(4, dtype=np.uint8)[:, None, None], (4, n, n))
    lut = np.array([[128, 128, 128, 255], [220, 30, 30, 255], [255, 255, 255, 255], [0, 0, 0, 255]], np.uint8)
    return McdfImage(fields.copy(), indices.copy(), lut, RenderParameters(outline_metric="none"), source_size=(n, n))


@pytest.mark.parametrize("width", [128, 130, 64])
def test_a_fill_stays_flat_where_the_runner_up_changes(width):
    """Spec #render-shading (1.5): the ramp is the fields' own fwidth, so it does not jump on the
    band's centre line, where the second largest field changes slot (the 1.3 rule's fwidth(+-G)
    jumped by 2G there; along a diagonal it dotted the line with grey)."""
    image = runner_up_image()
    out = mcdf.render(image, width=width, height=width, renderer="cpu")
    scale = width / 16
    centres = (np.arange(width) + 0.5) / scale
    inside = (centres > 6.0) & (centres < 10.0)
    assert (out[:, inside, :3] == (220, 30, 30)).all()
    # ... and each boundary is still a ramp of about one pixel
    row = out[0, :, 0].astype(int)
    assert np.count_nonzero((row != 128) & (row != 220) & (row != 255)) <= 4


def test_a_diagonal_runner_up_change_leaves_no_specks():
    """The same on the conformance vector's diagonal band: at 8x the band's inside is flat red."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "spec" / "vectors" / "make_vectors.py"
    spec = importlib.util.spec_from_file_location("make_vectors", path)
    vectors = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(vectors)
    image = mcdf.formats.mcdf_container.decode_bytes(vectors.runner_up_file())
    out = mcdf.render(image, width=128, height=128, renderer="cpu")
    y, x = (np.mgrid[0:128, 0:128] + 0.5) / 8
    along = (x + y) / np.sqrt(2)
    inner = (along > 12) & (along < 17) & (np.hypot(x - 10.5, y - 4.0) > 3.5)
    assert inner.sum() > 4000
    assert (out[inner][:, :3] == (220, 30, 30)).all()


def test_ramp_axes_are_the_two_fields_quad_differences():
    """Across a two-region boundary t is the box coverage of G with the change of the two fields
    over a pixel along x and along y: their sum is fwidth(N_a) + fwidth(N_b) (spec #render-shading)."""
    from mcdf.plugins.render_cpu import _first_two, _packed, _quad_difference, _ramp_axes, field_numerators

    image = half_plane_image()
    fields = field_numerators(image.region_fields, 64, 64)
    packed = _sample_nearest(_packed(image.region_indices), 64, 64)
    gap, _, _, _, unit, slot1, slot2 = _first_two(fields, packed, slots=True)
    dx, dy = _ramp_axes(fields, slot1, slot2)
    assert np.array_equal(dx, sum(_quad_difference(fields[k], -1) for k in (0, 1)))
    assert np.array_equal(dy, sum(_quad_difference(fields[k], -2) for k in (0, 1)))
    assert np.array_equal(dx + dy, sum(fwidth(fields[k]) for k in (0, 1)))
    assert (dx[:, 28:36] > 0).all() and (dy == 0).all()  # a vertical boundary: x only
    # odd sizes take the general path: the same values
    fields = field_numerators(image.region_fields, 63, 61)
    packed = _sample_nearest(_packed(image.region_indices), 63, 61)
    _, _, _, _, _, slot1, slot2 = _first_two(fields, packed, slots=True)
    dx, dy = _ramp_axes(fields, slot1, slot2)
    assert np.array_equal(dx, sum(_quad_difference(fields[k], -1) for k in (0, 1)))


def _box_by_supersampling(d, gx, gy, n=2000):
    """The share of a unit pixel with f = d + gx x + gy y >= 0 (x, y in [-1/2, 1/2]), on an n x n grid."""
    c = (np.arange(n) + 0.5) / n - 0.5
    return float(((d + gx * c[None, :] + gy * c[:, None]) >= 0).mean())


@pytest.mark.parametrize("gx, gy", [(1.0, 0.0), (0.0, 2.0), (1.0, 1.0), (3.0, -1.0), (-0.3, 0.7), (5.0, 0.01)])
def test_box_coverage_is_the_area_of_the_pixel_inside_a_straight_edge(gx, gy):
    from mcdf.plugins.render_cpu import box_coverage_offset

    reach = (abs(gx) + abs(gy)) / 2
    d = np.linspace(-1.2 * reach, 1.2 * reach, 41, dtype=np.float32).reshape(1, -1)
    ours = box_coverage_offset(d, np.full_like(d, gx), np.full_like(d, gy)) + 0.5
    expected = [_box_by_supersampling(v, gx, gy) for v in d[0]]
    assert np.abs(ours[0] - expected).max() < 2e-3
    assert (np.diff(ours[0]) >= 0).all()  # monotone, and exactly 0 and 1 past the corners
    assert ours[0, 0] == 0.0 and ours[0, -1] == 1.0
    # symmetric, and the same when d, gx, gy are scaled together
    assert np.allclose(box_coverage_offset(-d, np.full_like(d, gx), np.full_like(d, gy)) + 0.5, 1 - ours, atol=1e-6)
    assert np.allclose(box_coverage_offset(8 * d, np.full_like(d, 8 * gx), np.full_like(d, 8 * gy)) + 0.5, ours,
                       atol=1e-6)


def test_box_coverage_degenerate_cases():
    from mcdf.plugins.render_cpu import box_coverage_offset

    d = np.float32([[-0.75, -0.25, 0.0, 0.25, 0.75, 1.0]])
    zero = np.zeros_like(d)
    # axis-aligned: the linear ramp clamp(0.5 + d / m)
    assert np.array_equal(box_coverage_offset(d, np.full_like(d, 2.0), zero) + 0.5, np.clip(0.5 + d / 2, 0, 1))
    # no gradient: a step (0.5 on the edge itself)
    assert np.array_equal(box_coverage_offset(d, zero, zero) + 0.5, np.float32([[0, 0, 0.5, 1, 1, 1]]))
    # 45 degrees: the quadratic 1 - (1 - d)^2 / 2 past the middle (m = n = 1: no linear part)
    one = np.ones_like(d)
    expected = np.where(d > 0, 1 - np.clip(1 - d, 0, 1) ** 2 / 2, np.clip(1 + d, 0, 1) ** 2 / 2)
    assert np.allclose(box_coverage_offset(d, one, one) + 0.5, expected, atol=1e-6)
    # any shape (the lone-pixel path): the same values
    row = box_coverage_offset(d, one, -one)
    assert np.array_equal(np.array([box_coverage_offset(d[:, i:i + 1], one[:, :1], -one[:, :1])[0, 0]
                                    for i in range(d.shape[1])]), row[0])


def test_background_is_composited_and_transparency_kept():
    image = half_plane_image()
    over = mcdf.render(image, width=16, background=(0, 0, 255, 255))
    assert (over[..., 3] == 255).all()
    assert tuple(over[0, -1]) == (0, 0, 255, 255)
    assert tuple(over[0, 0]) == (255, 0, 0, 255)


def test_outline_cutoff_changes_thickness(smiley):
    image = mcdf.encode(smiley, size=64)
    ink = [(mcdf.render(image, width=256, cutoff=c)[..., :3].max(axis=2) < 60).sum() for c in (0.35, 0.5, 0.65)]
    assert ink[0] > ink[1] > ink[2] > 0


@pytest.mark.parametrize("width,height", [(128, 128), (37, 300), (1, 1), (513, 257)])
def test_any_output_size(smiley, width, height):
    image = mcdf.encode(smiley, size=32)
    out = mcdf.render(image, width=width, height=height)
    assert out.shape == (height, width, 4) and out.dtype == np.uint8


def test_render_of_synthetic_sprite_is_close_to_a_supersampled_reference():
    source = testing.smiley(128)
    truth = testing.over_white(testing.smiley(512))
    image = mcdf.encode(source, size=64)
    render = mcdf.render(image, width=512, background=(255, 255, 255, 255))[..., :3]
    from mcdf.plugins.quality_metrics import psnr, ssim

    # 64x64 fields beat the 128x128 source raster magnified bilinearly
    raster = cv2.resize(testing.over_white(source), (512, 512), interpolation=cv2.INTER_LINEAR)
    assert psnr(truth, render) > psnr(truth, raster)
    assert ssim(truth, render) > ssim(truth, raster)
    # colours come from the LUT exactly: face centre yellow, mouth red, outside white
    assert tuple(render[200, 256]) == testing.YELLOW[:3]
    assert tuple(render[336, 256]) == testing.RED[:3]
    assert tuple(render[5, 5]) == (255, 255, 255)
    assert tuple(render[256, 60]) == (0, 0, 0)  # on the outline ring (radius 200 at 512)


def test_transparent_sprite_stays_transparent(smiley):
    out = mcdf.render(mcdf.encode(smiley, size=64), width=128)
    assert out[0, 0, 3] == 0 and out[64, 64, 3] == 255
    assert np.mean(np.abs(out[..., 3].astype(int) - smiley[..., 3])) < 4


@pytest.mark.parametrize("bits", [8, 16])
@pytest.mark.parametrize("size", [(1024, 1024), (700, 333), (97, 64), (40, 40)])
def test_relsdf3_far_texels_have_no_outline_and_columns_compute_alone(smiley, bits, size):
    """The clear margins' outline test (pixels whose nearest texel is far get offset -0.5 exactly,
    whatever the cutoff), and the outline by rows and columns is the whole image's."""
    from mcdf.plugins.render_cpu import (outline_level, relsdf3_coverage_offset, relsdf3_far_texels,
                                         relsdf3_offset_rows)

    image = mcdf.encode(smiley, size=64, bits=bits)
    width, height = size
    far = _sample_nearest(relsdf3_far_texels(image.outline), width, height)
    assert 0.1 < far.mean() < 0.9
    for cutoff in (0.27, 0.5, 0.8):
        k = -outline_level(image.params, cutoff)
        whole = relsdf3_coverage_offset(image.outline, width, height, k)
        assert (whole[far] == -0.5).all() and (whole[~far] > -0.5).any()
        rows = relsdf3_offset_rows(image.outline, width, height, k)
        for strip, cols in [(slice(0, height), slice(0, width)), (slice(6, 38), slice(10, 36)),
                            (slice(height - 2, height), slice(width // 3, width))]:
            assert np.array_equal(rows(strip, cols), whole[strip, cols])
