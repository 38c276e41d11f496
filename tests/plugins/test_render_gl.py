"""GL renderer: the reference GLSL shader through OSMesa against the CPU reference renderer.

Parity is measured as the spec's renderers are judged (spec #conformance-renderer), on real
files (the bundled OpenMoji SVGs encoded at 128-256) and synthetic ones, zoomed in and out,
at several cutoffs, transparent and over a background. *Edges* are the pixels whose 3x3
neighbourhood in the CPU render is not constant; everything else is *away from edges*.

Where no GL context can be made these tests skip with the reason, except under CI
(``CI=true``), where they fail: a broken OSMesa install must never pass quietly.
"""

import json
import os
import re
import subprocess
import sys
from importlib import resources
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

import mcdf
from mcdf import testing
from mcdf.cli import cli
from mcdf.errors import StageError
from mcdf.plugins import render_gl
from mcdf.plugins.render_cpu import render_cpu
from mcdf.plugins.render_gl import render_gl as draw_gl

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "openmoji"
VECTORS = ROOT / "spec" / "vectors"

#: Stated parity bounds, in 8-bit levels (spec/mcdf-v1.md#reference-shader, README).
AWAY_MEAN = 0.05   # mean |CPU - GL| per channel away from edges (the bound is 1 level)
EDGE_MEAN = 0.25   # mean |CPU - GL| per channel at edges
D_WITHIN_1 = 0.999  # share of all pixels with the spec's alpha-weighted difference D <= 1


def edges(reference: np.ndarray) -> np.ndarray:
    """Pixels whose 3x3 neighbourhood in ``reference`` varies in any channel."""
    kernel = np.ones((3, 3), np.uint8)
    varies = np.zeros(reference.shape[:2], bool)
    for c in range(4):
        varies |= cv2.dilate(reference[..., c], kernel) != cv2.erode(reference[..., c], kernel)
    return varies


def spec_d(r: np.ndarray, e: np.ndarray) -> np.ndarray:
    """The per-pixel difference D of spec #conformance-renderer (colour weighted by alpha)."""
    ra, ea = r[..., 3:4].astype(np.float64), e[..., 3:4].astype(np.float64)
    colour = np.abs(r[..., :3] * ra - e[..., :3] * ea).max(axis=-1) / 255
    return np.maximum(np.abs(ra - ea)[..., 0], colour)


def parity(cpu: np.ndarray, gl_out: np.ndarray) -> dict:
    """Mean |difference| per channel away from and at edges, and the share of pixels with D <= 1."""
    at = edges(cpu)
    diff = np.abs(cpu.astype(np.int16) - gl_out.astype(np.int16)).astype(np.float64)
    away = diff[~at].mean(axis=0) if (~at).any() else np.zeros(4)
    edge = diff[at].mean(axis=0) if at.any() else np.zeros(4)
    d = spec_d(gl_out, cpu)
    return {"away": away, "edge": edge, "d_within_1": float((d <= 1).mean()), "d_max": float(d.max())}


def assert_parity(cpu, gl_out, label=""):
    p = parity(cpu, gl_out)
    assert p["away"].max() < AWAY_MEAN, (label, p)
    assert p["edge"].max() < EDGE_MEAN, (label, p)
    assert p["d_within_1"] >= D_WITHIN_1, (label, p)
    return p


# --------------------------------------------------------------------------- the files


def _shapes():
    return testing.draw(160, [
        testing.polygon([(10, 150), (80, 10), (150, 150)], testing.BLUE),
        testing.disc(80, 100, 30, testing.GREEN),
        testing.line((20, 20), (140, 60), 5, testing.BLACK),
    ], background=testing.WHITE)


@pytest.fixture(scope="module")
def images():
    made = {}
    for name, size in (("1F409", 256), ("1F335", 192), ("1F604", 128)):
        made[f"{name}@{size}"] = mcdf.encode(mcdf.load_image(EXAMPLES / f"{name}.svg", input_size=2 * size), size=size)
    made["smiley@64"] = mcdf.encode(testing.smiley(128), size=64)
    made["shapes-sdf-u16@80"] = mcdf.encode(_shapes(), size=80, outline_metric="sdf", bits=16)
    made["shapes-df@80"] = mcdf.encode(_shapes(), size=80, outline_metric="df")
    made["shapes-none@80"] = mcdf.encode(_shapes(), size=80, outline_metric="none")
    return made


IMAGES = ["1F409@256", "1F335@192", "1F604@128", "smiley@64", "shapes-sdf-u16@80", "shapes-df@80", "shapes-none@80"]
VIEWS = {  # name: (scale or (W, H), cutoff, background)
    "zoom-in-x4": (4.0, None, None),
    "zoom-in-x2.7-cutoff-0.4-white": (2.7, 0.4, (255, 255, 255, 255)),
    "zoom-out-x0.5-cutoff-0.62": (0.5, 0.62, None),
    "333x97-white": ((333, 97), None, (255, 255, 255, 255)),
}


def view_size(image, zoom):
    return zoom if isinstance(zoom, tuple) else (round(image.width * zoom), round(image.height * zoom))


@pytest.mark.parametrize("view", list(VIEWS))
@pytest.mark.parametrize("name", IMAGES)
def test_gl_matches_cpu(gl, images, name, view):
    image = images[name]
    zoom, cutoff, background = VIEWS[view]
    width, height = view_size(image, zoom)
    kwargs = dict(width=width, height=height, cutoff=cutoff, background=background)
    assert_parity(render_cpu(image, **kwargs), draw_gl(image, **kwargs), f"{name} {view}")


@pytest.mark.parametrize("effects", [
    {"shadow": (3, 4, 2.5, (0, 0, 0, 128))},
    {"shadow": (0, 0, 3, "#ffcc00")},
    {"shadow": (-1.5, 0.5, 0, (40, 40, 200, 255)), "background": (250, 250, 210, 255)},
    {"outline_colour": "#ff00ff", "palette": {0: (10, 200, 90, 255)}},
])
@pytest.mark.parametrize("name", ["1F409@256", "smiley@64", "shapes-sdf-u16@80", "shapes-none@80"])
def test_gl_effects_match_cpu(gl, images, name, effects):
    image = images[name]
    for zoom in (3.0, 0.75):
        width, height = view_size(image, zoom)
        kwargs = dict(width=width, height=height, **effects)
        assert_parity(render_cpu(image, **kwargs), draw_gl(image, **kwargs), f"{name} x{zoom} {effects}")


@pytest.mark.parametrize("path", sorted(VECTORS.glob("*.json")), ids=lambda p: p.stem)
def test_gl_meets_the_conformance_bounds_on_every_vector(gl, path):
    facts = json.loads(path.read_text())
    settings = facts["render"]
    image = mcdf.read_mcdf(VECTORS / facts["file"])
    expected = np.array(Image.open(VECTORS / settings["png"]).convert("RGBA"))
    bg = tuple(settings["background"]) if settings["background"] is not None else None
    out = mcdf.render(image, width=settings["width"], height=settings["height"], cutoff=settings["cutoff"],
                      background=bg, renderer="gl")
    d = spec_d(out, expected)
    assert (d <= 1).mean() >= 0.99 and d.max() <= 8  # spec #conformance-renderer


@pytest.mark.parametrize("layout", ["separate", "packed"])
@pytest.mark.parametrize("size", [(256, 256), (77, 100), (64, 64)])
def test_gl_draws_corner_channels_as_the_cpu(gl, layout, size):
    """spec #chunk-crnr: the shader's median of the corner samples and S matches the CPU renderer
    in both layouts that carry mcdf_corners; without them the corners would differ visibly."""
    image = mcdf.read_mcdf(VECTORS / "corners.mcdf")
    assert image.corners is not None
    width, height = size
    cpu = render_cpu(image, width=width, height=height)
    assert_parity(cpu, draw_gl(image, width=width, height=height, layout=layout), f"corners {layout} {size}")
    rounded = render_cpu(mcdf.McdfImage(**{**image.__dict__, "corners": None}), width=width, height=height)
    assert (np.abs(cpu.astype(int) - rounded.astype(int)).max(axis=2) > 32).sum() > 10


@pytest.mark.parametrize("width,height", [(1, 1), (7, 3), (513, 257), (64, 1)])
def test_any_output_size(gl, images, width, height):
    image = images["smiley@64"]
    out = draw_gl(image, width=width, height=height)
    assert out.shape == (height, width, 4) and out.dtype == np.uint8
    # a GPU's quads reach past an odd last column or row: spec #render-fwidth allows it there
    d = spec_d(out, render_cpu(image, width=width, height=height))[: height - height % 2, : width - width % 2]
    assert d.size == 0 or (d <= 1).mean() >= 0.99


def test_tiles_are_seamless(gl, images, monkeypatch):
    image = images["1F604@128"]
    whole = draw_gl(image, width=300, height=210, cutoff=0.45)
    monkeypatch.setattr(render_gl, "TILE", 64)
    tiled = draw_gl(image, width=300, height=210, cutoff=0.45)
    # each tile's uv differs from the whole view's in the last bit only: a level at most, rarely
    diff = np.abs(tiled.astype(np.int16) - whole).max(axis=-1)
    assert diff.max() <= 1 and (diff > 0).mean() < 0.001


def test_eight_bit_textures_render_too(gl, images):
    # What an engine with RGBA8 textures gets; llvmpipe filters 8-bit textures with 8-bit
    # weights, so edges differ more, but colours away from edges stay exact.
    image = images["smiley@64"]
    cpu = render_cpu(image, width=256, height=256)
    p = parity(cpu, draw_gl(image, width=256, height=256, texture_bits=8))
    assert p["away"].max() < 0.05 and p["d_within_1"] > 0.9


def test_render_command_selects_gl(gl, tmp_path, images):
    source = tmp_path / "smiley.mcdf"
    mcdf.write_mcdf(images["smiley@64"], source)
    result = CliRunner().invoke(cli, ["render", str(source), "-o", str(tmp_path / "gl.png"), "--width", "200",
                                      "--renderer", "gl", "--background", "white", "--shadow", "2,2,1,#00000060"])
    assert result.exit_code == 0, result.output
    gl_png = np.array(Image.open(tmp_path / "gl.png"))
    cpu = mcdf.render(images["smiley@64"], width=200, background=(255, 255, 255, 255), shadow=(2, 2, 1, "#00000060"))
    assert_parity(cpu, gl_png)


def test_context_reports_llvmpipe_or_another_gl(gl):
    assert gl.version and gl.renderer and gl.creation_seconds > 0


# --------------------------------------------------------------------------- without GL


def run_python(code: str, **env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          env={**os.environ, **env})


def test_importing_the_module_needs_no_gl():
    code = "import sys, mcdf.plugins.render_gl; print('OpenGL' in sys.modules)"
    result = run_python(code)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "False"


def test_without_pyopengl_rendering_is_a_one_line_stage_error():
    code = """
import sys
sys.modules['OpenGL'] = None  # as if PyOpenGL were not installed
import mcdf
from mcdf import testing
from mcdf.errors import StageError
image = mcdf.encode(testing.smiley(32), size=16)
try:
    mcdf.render(image, width=32, renderer='gl')
except StageError as exc:
    print('StageError:', exc)
"""
    result = run_python(code, PYOPENGL_PLATFORM="osmesa")
    assert result.returncode == 0, result.stderr
    line = result.stdout.strip()
    assert line.startswith("StageError: gl renderer:") and "PyOpenGL" in line and "\n" not in line


def test_without_osmesa_rendering_is_a_one_line_stage_error():
    code = """
import mcdf
from mcdf import testing
image = mcdf.encode(testing.smiley(32), size=16)
try:
    mcdf.render(image, width=32, renderer='gl')
except mcdf.errors.StageError as exc:
    print('StageError:', exc)
"""
    result = run_python(code, PYOPENGL_PLATFORM="glx-that-is-not-osmesa")
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().startswith("StageError: gl renderer: needs PYOPENGL_PLATFORM=osmesa")


def test_cli_reports_missing_gl_in_one_line(tmp_path):
    source = tmp_path / "s.mcdf"
    mcdf.write_mcdf(mcdf.encode(testing.smiley(32), size=16), source)
    result = subprocess.run([sys.executable, "-m", "mcdf.cli", "render", str(source), "-o", str(tmp_path / "o.png"),
                             "--renderer", "gl"], capture_output=True, text=True, timeout=120,
                            env={**os.environ, "PYOPENGL_PLATFORM": "none"})
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("mcdf: error:") and "gl renderer" in result.stderr


def test_remembered_failure_is_raised_again(monkeypatch):
    monkeypatch.setattr(render_gl, "_context", None)
    monkeypatch.setattr(render_gl, "_failure", "gl renderer: test failure")
    with pytest.raises(StageError, match="test failure"):
        draw_gl(mcdf.encode(testing.smiley(32), size=16), width=8, height=8)
    assert render_gl.gl_unavailable_reason() == "gl renderer: test failure"


def test_gl_is_a_registered_renderer(registry):
    assert "gl" in registry.names("renderer") and "cpu" in registry.names("renderer")


# --------------------------------------------------------------------------- the shader files


def block(text: str) -> str:
    start, end = text.index("// BEGIN mcdf-shading"), text.index("// END mcdf-shading")
    return text[start:end]


def uniforms(text: str) -> dict[str, str]:
    return dict((name, kind) for kind, name in re.findall(r"^uniform\s+(\w+)\s+(\w+)", text, re.M))


def test_shaders_ship_as_package_data():
    files = resources.files("mcdf.plugins")
    for name in (render_gl.VERTEX_SHADER, render_gl.FRAGMENT_SHADER, render_gl.GODOT_SHADER):
        assert files.joinpath(name).is_file(), name
    import tomllib

    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    assert {"*.glsl", "*.gdshader"} <= set(data["mcdf.plugins"])


def test_godot_shader_keeps_in_step_with_the_glsl():
    glsl = render_gl.shader_source(render_gl.FRAGMENT_SHADER)
    godot = render_gl.shader_source(render_gl.GODOT_SHADER)
    assert block(godot) == block(glsl)  # the same shading function body, character for character
    assert uniforms(godot) == uniforms(glsl)  # the same uniform names and types
    assert godot.startswith("// ") and "shader_type canvas_item;" in godot
    for name in render_gl.TEXTURE_UNITS:
        assert re.search(rf"uniform sampler2D {name}\s*:", godot), name
    # the shared block avoids what Godot's language lacks; its preprocessor (Godot 4.0 on)
    # has the conditionals that pick a texture layout
    shared = block(glsl)
    for construct in ("gl_", "uniform ", "varying", "texture2D", " in vec", " out vec", "#extension", "#version"):
        assert construct not in shared, construct
    directives = set(re.findall(r"^\s*(#\w+)", shared, re.M))
    assert directives <= {"#if", "#elif", "#else", "#endif"}, directives
    assert re.search(r"^#define MCDF_LAYOUT 0$", godot, re.M)


def test_spec_documents_every_uniform_and_texture_binding():
    spec = (ROOT / "spec" / "mcdf-v1.md").read_text()
    section = spec[spec.index('<a id="reference-shader"></a>'):]
    section = section[:section.index("\n## ")]
    glsl = render_gl.shader_source(render_gl.FRAGMENT_SHADER) + render_gl.shader_source(render_gl.VERTEX_SHADER)
    for name in uniforms(glsl):
        assert f"`{name}`" in section, name
    for name, unit in render_gl.TEXTURE_UNITS.items():
        assert re.search(rf"\| {unit} \| `{name}`", section), name
