"""Thin lines (about one texel wide): the thin-SVG derivation of benchmarks/lines.py, and
what DF / SDF / RelSDF do with a 4 px line encoded at 128 texels for a 512 px image
(paper 3.2: an SDF loses 1-texel lines, RelSDF keeps them)."""

import importlib.util
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import mcdf

_LINES = Path(__file__).resolve().parent.parent / "benchmarks" / "lines.py"


@pytest.fixture(scope="module")
def lines():
    spec = importlib.util.spec_from_file_location("benchmarks_lines", _LINES)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


SVG = """<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 72 72">
  <g id="g1" stroke="#000" stroke-width="2" fill="none">
    <path id="inherits" d="M10,10 L60,10"/>
    <line id="own" x1="10" y1="20" x2="60" y2="20" stroke-width="3"/>
  </g>
  <circle id="style" cx="36" cy="40" r="10" style="fill:none;stroke:#000000;stroke-width:2.5px"/>
  <rect id="nowidth" x="5" y="50" width="20" height="10" fill="none" stroke="black"/>
  <ellipse id="filled" cx="50" cy="55" rx="5" ry="3" fill="#000000"/>
  <polyline id="unstroked" points="1,1 2,2" stroke="none"/>
</svg>"""


def _by_id(text):
    root = ET.fromstring(text)
    return {e.get("id"): e for e in root.iter() if e.get("id")}


def _style(elem):
    return dict(kv.split(":", 1) for kv in elem.get("style", "").split(";") if ":" in kv)


@pytest.mark.parametrize("factor", [0.25, 0.5])
def test_thin_svg_scales_every_stroke_width_by_the_factor(lines, factor):
    out = _by_id(lines.thin_svg(SVG, factor=factor))
    assert float(out["g1"].get("stroke-width")) == 2 * factor  # attribute on a group
    assert out["inherits"].get("stroke-width") is None  # inherits the scaled group width once
    assert float(out["own"].get("stroke-width")) == 3 * factor  # attribute on a shape
    assert _style(out["style"])["stroke-width"] == f"{2.5 * factor:g}px"  # inline style, unit kept
    assert float(out["nowidth"].get("stroke-width")) == factor  # default width 1, scaled
    assert out["filled"].get("stroke-width") is None  # fills are not strokes
    assert out["unstroked"].get("stroke-width") is None
    assert out["filled"].get("fill") == "#000000"


def test_thin_svg_output_renders(lines, tmp_path):
    thick_path, thin_path = tmp_path / "thick.svg", tmp_path / "thin.svg"
    thick_path.write_text(SVG)
    thin_path.write_text(lines.thin_svg(SVG))
    ink = [(255 - lines.over_white(mcdf.load_image(p, input_size=144)).mean(axis=2)).sum()
           for p in (thick_path, thin_path)]
    assert 0 < ink[1] < 0.6 * ink[0]


def _line_image(x0, width=4, size=512):
    """A vertical black line ``width`` px wide from column ``x0``, on opaque white."""
    rgba = np.full((size, size, 4), 255, np.uint8)
    rgba[64:448, x0:x0 + width, :3] = 0
    return rgba


def _dark(rgba):
    return rgba[..., :3].mean(axis=2) < 128


def _render(rgba, metric, cutoff):
    image = mcdf.encode(rgba, size=128, outline_metric=metric)
    return mcdf.render(image, width=512, cutoff=cutoff, background=(255, 255, 255, 255))


# x0 = 256: the line is exactly one texel (64); 254: it straddles two texels; 255: between.
@pytest.mark.parametrize("x0", [256, 254, 255])
def test_relsdf_keeps_a_one_texel_line_at_cutoff_half(x0):
    rgba = _line_image(x0)
    ink_in = _dark(rgba).sum()
    rel = _dark(_render(rgba, "relsdf1", 0.5))  # the paper's RelSDF (metric 3)
    sdf = _dark(_render(rgba, "sdf", 0.5))
    # RelSDF keeps the whole line (every row of it inked, nothing far from it) ...
    assert rel[72:440].any(axis=1).all()
    assert not rel[:, : x0 - 8].any() and not rel[:, x0 + 12:].any()
    # ... somewhat thicker than drawn (measured: 1.24 to 1.49 times the input's dark area;
    # the paper notes the same), and always with more ink than the SDF, which keeps
    # 0.50 to 0.98 of it depending on where the line falls in its texel.
    assert 0.6 * ink_in <= rel.sum() <= 1.6 * ink_in
    assert rel.sum() > sdf.sum()


@pytest.mark.parametrize("x0", [256, 254])
def test_sdf_loses_a_one_texel_line_at_a_higher_cutoff(x0):
    rgba = _line_image(x0)
    # SDF values inside a 4 px line barely exceed 0.5 at 128 texels: at 0.65 it vanishes.
    assert not _dark(_render(rgba, "sdf", 0.65)).any()
    assert _dark(_render(rgba, "sdf", 0.35)).any()


def test_relsdf_keeps_a_texel_aligned_line_at_a_higher_cutoff():
    # Centred on a texel, the line's RelSDF texels stay near 0.78 (> 0.65) after
    # downsampling, so the line survives thinner; off centre (x0 = 254) it does not.
    rel = _dark(_render(_line_image(256), "relsdf1", 0.65))
    assert rel[72:440].any(axis=1).all()
    assert rel.sum() < _dark(_line_image(256)).sum()


def _antialiased_diagonal(width_px=3.5, size=512, ss=4):
    from PIL import Image, ImageDraw

    big = Image.new("L", (size * ss, size * ss), 255)
    ImageDraw.Draw(big).line([(100 * ss, 80 * ss), (420 * ss, 430 * ss)], fill=0, width=round(width_px * ss))
    grey = np.asarray(big.resize((size, size), Image.BOX))
    rgba = np.dstack([grey, grey, grey, np.full_like(grey, 255)])
    return rgba


def test_binarise_flatten_keeps_an_antialiased_thin_diagonal(lines):
    rgba = _antialiased_diagonal()
    centre = lines.skeleton(_dark(rgba))
    mask = lines.registry().get("outline", "dark")(lines.binarise_flatten(rgba)).mask
    assert mask[centre].mean() > 0.99


def test_default_flatten_keeps_an_antialiased_thin_diagonal(lines):
    # Up to commit 1b9addf the default flatten built its palette from flat 3x3 pixels only,
    # which a 3.5 px antialiased diagonal has none of: the whole line was lost (recall 0.0).
    from mcdf.pluginmanager import default_registry

    rgba = _antialiased_diagonal()
    centre = lines.skeleton(_dark(rgba))
    reg = default_registry()
    mask = reg.get("outline", "dark")(reg.get("flatten", "default")(rgba)).mask
    assert mask[centre].mean() > 0.9


def _antialiased_vertical(width_px, x_centre, size=512, ss=8):
    """A vertical black line ``width_px`` wide centred at ``x_centre`` (rows 64-448), antialiased."""
    from PIL import Image, ImageDraw

    big = Image.new("L", (size * ss, size * ss), 255)
    x0, x1 = (x_centre - width_px / 2) * ss, (x_centre + width_px / 2) * ss
    ImageDraw.Draw(big).rectangle([x0, 64 * ss, x1 - 1, 448 * ss - 1], fill=0)
    grey = np.asarray(big.resize((size, size), Image.BOX))
    return np.dstack([grey, grey, grey, np.full_like(grey, 255)])


def _relative_thickness(rgba, cutoff, metric="relsdf2"):
    """Ink of a RelSDF 2 (or 3) render (128 fields, 512 view) over the input's, rows 128-384, over eq. 2's factor."""
    image = mcdf.encode(rgba, size=128, outline_metric=metric)
    render = mcdf.render(image, width=512, cutoff=cutoff, background=(255, 255, 255, 255))
    ink = lambda x: (255.0 - x[128:384, :, :3].astype(np.float64).mean(axis=2)).sum()  # noqa: E731
    return ink(render) / ink(rgba) / 2 ** (10 * (0.5 - cutoff))


@pytest.mark.parametrize("x_centre", [256.0, 257.5])
def test_relsdf2_scales_a_thick_line_by_eq2(x_centre):
    # 16 px = 4 texels: within 10 % of eq. 2 at 0.35 and 0.65 (measured 1.00-1.01 and 0.97-1.01
    # over 12 angles and offsets; before sub-pixel, smoothed widths 0.89 at 0.65)
    rgba = _antialiased_vertical(16.0, x_centre)
    for cutoff in (0.35, 0.65):
        assert _relative_thickness(rgba, cutoff) == pytest.approx(1.0, abs=0.1)


@pytest.mark.parametrize("x_centre", [256.0, 258.0])
def test_relsdf2_keeps_a_one_texel_line_at_a_higher_cutoff(x_centre):
    # 4 px = 1 texel, centred between two texels (256) and on one (258). At 0.65 the line
    # vanished when the field was clamped before the texel averaging (ink 0.000 of eq. 2 at
    # 256); now 0.70-1.04 (docs/outline.md: the rule itself limits it to about 0.86 on average)
    rgba = _antialiased_vertical(4.0, x_centre)
    assert _relative_thickness(rgba, 0.65) > 0.6
    assert _relative_thickness(rgba, 0.5) == pytest.approx(1.0, abs=0.2)


@pytest.mark.parametrize("x_centre", [256.0, 257.5])
def test_relsdf3_scales_a_thick_line_by_eq2(x_centre):
    # 16 px = 4 texels (measured 1.00 / 1.01 of eq. 2 at 0.35 / 0.65 over 16 angles and offsets)
    rgba = _antialiased_vertical(16.0, x_centre)
    for cutoff in (0.35, 0.5, 0.65):
        assert _relative_thickness(rgba, cutoff, "relsdf3") == pytest.approx(1.0, abs=0.05)


@pytest.mark.parametrize("x_centre", [256.0, 257.0, 258.0])
def test_relsdf3_scales_a_one_texel_line_by_eq2(x_centre):
    # 4 px = 1 texel, between two texel centres (256), a quarter texel off (257) and on one
    # (258): within 10 % of eq. 2 at 0.35 and 0.65, where RelSDF 2 draws 0.96-1.21 and 0.70-1.04
    # (its R = 3 clamps the taps two texels out; its squared store has no steps near the centre)
    rgba = _antialiased_vertical(4.0, x_centre)
    for cutoff in (0.35, 0.5, 0.65):
        assert _relative_thickness(rgba, cutoff, "relsdf3") == pytest.approx(1.0, abs=0.1), cutoff


def test_relsdf3_is_the_default_and_keeps_a_one_texel_line_whole():
    # the default 'relsdf' stores metric 5; every centre pixel of a 1-texel line stays inked at 0.5
    from mcdf.plugins.render_cpu import render_cpu

    rgba = _antialiased_vertical(4.0, 257.0)
    image = mcdf.encode(rgba, size=128)
    assert image.params.outline_metric == "relsdf3"
    render = render_cpu(image, width=512, height=512, background=(255, 255, 255, 255))
    assert (render[128:384, 256, 0] < 128).all()
