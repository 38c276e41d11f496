"""``mcdf view`` and ``mcdf.js`` in a real browser: headless Chromium (SwiftShader WebGL2) against ``mcdf render``.

Where no Chromium is installed the browser tests skip with the reason, except under CI
(``CI=true``), where they fail: .ci/run installs Chromium, so a missing browser must not pass.
"""

from __future__ import annotations

import base64
import functools
import http.server
import re
import shutil
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

import mcdf
from mcdf import testing
from mcdf.cli import cli
from mcdf.webgl import (JS_BEGIN, JS_END, fragment_shader_es, reference_fragment_shader, runtime_js, runtime_path,
                        shading_block)

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "openmoji"



def screenshot(target: str, out: Path, tmp_path: Path, size=(512, 512)) -> np.ndarray:
    command = [testing.chromium("the WebGL tests"), "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
               f"--window-size={size[0]},{size[1]}", "--virtual-time-budget=5000", "--hide-scrollbars",
               "--no-first-run", "--disable-background-networking", "--disable-component-update",
               f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={out}", target]
    done = subprocess.run(command, capture_output=True, text=True, timeout=180)
    assert out.is_file(), f"chromium wrote no screenshot (exit {done.returncode}): {done.stderr[-2000:]}"
    return np.asarray(Image.open(out).convert("RGB")).astype(np.int16)


def assert_close(shot: np.ndarray, want: np.ndarray) -> None:
    assert shot.shape == want.shape
    diff = np.abs(shot - want.astype(np.int16))
    assert diff.mean() < 1.0, f"mean difference {diff.mean():.3f} levels"
    within = (diff.max(axis=2) <= 2).mean()
    assert within >= 0.99, f"only {within:.2%} of pixels within 2 levels"


# --------------------------------------------------------------------------- no browser needed


def test_es_shader_is_generated_from_the_reference_shader():
    reference = reference_fragment_shader()
    es = fragment_shader_es()
    assert es.startswith("#version 300 es\n") and "#extension" not in es and "precision highp float;" in es
    assert shading_block(es) == shading_block(reference)  # the same shading, character for character


def test_mcdf_js_carries_the_current_shaders():
    shipped = runtime_path().read_text(encoding="utf-8")
    assert JS_BEGIN in shipped and JS_END in shipped
    assert shipped == runtime_js(fresh=True), "plugins/mcdf.js is stale: run `python -m mcdf.webgl`"


def test_view_page_is_self_contained(tmp_path):
    image = mcdf.encode(testing.smiley(64), size=32)
    mcdf.write_mcdf(image, tmp_path / "s.mcdf")
    result = CliRunner().invoke(cli, ["view", str(tmp_path / "s.mcdf"), "-o", str(tmp_path / "s.html")])
    assert result.exit_code == 0, result.output
    text = (tmp_path / "s.html").read_text()
    assert "http://" not in text and "https://" not in text and "<script src" not in text
    uris = re.findall(r'"(data:image/png;base64,[^"]*)"', text)
    assert len(uris) >= 3
    for uri in uris:
        assert base64.b64decode(uri.split(",", 1)[1]).startswith(b"\x89PNG\r\n\x1a\n")
    assert "Content-Security-Policy" in text and "default-src 'none'" in text


def test_view_errors_are_one_line(tmp_path):
    result = CliRunner().invoke(cli, ["view", str(tmp_path / "none.mcdf"), "-o", str(tmp_path / "x.html")])
    assert result.exit_code == 2 and len(result.output.strip().splitlines()) == 1
    assert "none.mcdf" in result.output
    mcdf.write_mcdf(mcdf.encode(testing.smiley(32), size=16), tmp_path / "s.mcdf")
    result = CliRunner().invoke(cli, ["view", str(tmp_path / "s.mcdf"), "-o", str(tmp_path / "x.png")])
    assert result.exit_code == 2 and "must be an .html file" in result.output


# --------------------------------------------------------------------------- in Chromium


@pytest.mark.parametrize("background", ["white", "#203040"])
def test_view_page_draws_what_mcdf_render_draws(tmp_path, background):
    source = tmp_path / "cactus.mcdf"
    mcdf.write_mcdf(mcdf.encode_file(EXAMPLES / "1F335.svg", size=128), source)
    page, ref = tmp_path / "page.html", tmp_path / "ref.png"
    runner = CliRunner()
    assert runner.invoke(cli, ["view", str(source), "-o", str(page), "--background", background]).exit_code == 0
    assert runner.invoke(cli, ["render", str(source), "--width", "512", "--background", background,
                               "-o", str(ref)]).exit_code == 0
    shot = screenshot(page.resolve().as_uri(), tmp_path / "shot.png", tmp_path)
    assert_close(shot, np.asarray(Image.open(ref).convert("RGB")))


JS_PAGE = """<!DOCTYPE html><html><body style="margin:0;background:#000">
<canvas id="c" width="{w}" height="{h}" style="display:block"></canvas>
<script type="module">
import {{ loadUrl }} from "./mcdf.js";
const gl = document.getElementById("c").getContext("webgl2", {{ premultipliedAlpha: false, antialias: false }});
const sprite = await loadUrl(gl, "export/");
sprite.draw({{ x: 0, y: 0, width: {w}, height: {h}, frame: "{frame}", background: [0, 0, 0, 1] }});
</script></body></html>
"""


@pytest.mark.parametrize("layout", ["paper", "separate"])
def test_mcdf_js_draws_a_frame_of_a_png_set_export(tmp_path, layout):
    from mcdf.atlas import make_atlas

    sheet = make_atlas([EXAMPLES / "1F335.svg", EXAMPLES / "1F34D.svg", EXAMPLES / "1F3BB.svg"], size=96)
    site = tmp_path / "site"
    site.mkdir()
    mcdf.export_image(sheet, site / "export", format="png-set", layout=layout)
    shutil.copy(runtime_path(), site / "mcdf.js")
    frame = sheet.frame("1F34D")
    w, h = 2 * frame.width, 2 * frame.height
    (site / "index.html").write_text(JS_PAGE.format(w=w, h=h, frame="1F34D"))
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(site))
    handler.log_message = lambda *args: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        shot = screenshot(f"http://127.0.0.1:{server.server_address[1]}/index.html", tmp_path / "shot.png", tmp_path,
                          size=(w, h))
    finally:
        server.shutdown()
    want = mcdf.render(sheet, frame="1F34D", width=w, height=h, background=(0, 0, 0, 255))[..., :3]
    assert_close(shot, want)


# --------------------------------------------------------------------------- corner channels (spec 8.9)

CORNER_ART = Path(__file__).resolve().parents[2] / "benchmarks" / "data" / "corners"


@pytest.fixture(scope="module")
def star():
    """A polygon with sharp tips, its corner channels (cRNR), and the same file without them."""
    import dataclasses

    image = mcdf.encode_file(CORNER_ART / "star-on-square.svg", size=64, corners="polygon")
    assert image.corners is not None
    return image, dataclasses.replace(image, corners=None)


def corner_error(shot: np.ndarray, want: np.ndarray) -> float:
    """Mean difference (levels) over the pixels where the render with corners and without them differ."""
    return float(np.abs(shot.astype(np.int16) - want.astype(np.int16)).mean())


def test_view_page_draws_the_corner_channels_as_mcdf_render(tmp_path, star):
    image, rounded = star
    source, page = tmp_path / "star.mcdf", tmp_path / "page.html"
    mcdf.write_mcdf(image, source)
    result = CliRunner().invoke(cli, ["view", str(source), "-o", str(page), "--background", "white",
                                      "--width", "512", "--height", "512"])
    assert result.exit_code == 0, result.output
    assert '"mcdf_corners.png"' in page.read_text()  # the corners texture travels in the page
    shot = screenshot(page.resolve().as_uri(), tmp_path / "shot.png", tmp_path)
    want = mcdf.render(image, width=512, height=512, background=(255, 255, 255, 255))[..., :3]
    assert_close(shot, want)
    without = mcdf.render(rounded, width=512, height=512, background=(255, 255, 255, 255))[..., :3]
    changed = np.abs(want.astype(int) - without).max(axis=2) > 16  # the corners: where they change the picture
    assert changed.sum() > 200
    # at the corners the page is the render with corner channels, not the one without them
    near, far = corner_error(shot[changed], want[changed]), corner_error(shot[changed], without[changed])
    assert near < 2.0 and far > 5 * near, (near, far)


CORNERS_PAGE = """<!DOCTYPE html><html><body style="margin:0;background:#000">
<canvas id="c" width="{w2}" height="{h}" style="display:block"></canvas>
<script type="module">
import {{ loadUrl }} from "./mcdf.js";
const gl = document.getElementById("c").getContext("webgl2", {{ premultipliedAlpha: false, antialias: false }});
const sharp = await loadUrl(gl, "export/");
const rounded = await loadUrl(gl, "export/", {{ corners: false }});
if (!sharp.hasCorners || rounded.hasCorners) throw new Error("corners not loaded as asked");
sharp.draw({{ x: 0, y: 0, width: {w}, height: {h}, background: [0, 0, 0, 1] }});
rounded.draw({{ x: {w}, y: 0, width: {w}, height: {h}, background: [0, 0, 0, 1] }});
</script></body></html>
"""


def serve_and_shoot(site: Path, tmp_path: Path, size) -> np.ndarray:
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(site))
    handler.log_message = lambda *args: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        return screenshot(f"http://127.0.0.1:{server.server_address[1]}/index.html", tmp_path / "shot.png", tmp_path,
                          size=size)
    finally:
        server.shutdown()


@pytest.mark.parametrize("layout", ["packed", "paper"])
def test_mcdf_js_binds_the_corner_texture_of_a_png_set_export(tmp_path, star, layout):
    image, rounded = star
    site = tmp_path / "site"
    site.mkdir()
    mcdf.export_image(image, site / "export", format="png-set", layout=layout)
    # paper (the file has no oIDX): the corners are mcdf_outline B, A, no texture of their own
    assert (site / "export" / "mcdf_corners.png").is_file() == (layout != "paper")
    shutil.copy(runtime_path(), site / "mcdf.js")
    w = h = 384  # 6x
    (site / "index.html").write_text(CORNERS_PAGE.format(w=w, w2=2 * w, h=h))
    shot = serve_and_shoot(site, tmp_path, (2 * w, h))
    black = (0, 0, 0, 255)
    want = mcdf.render(image, width=w, height=h, background=black)[..., :3]
    without = mcdf.render(rounded, width=w, height=h, background=black)[..., :3]
    assert_close(shot[:, :w], want)  # loaded with corners: the CPU renderer's corners
    assert_close(shot[:, w:], without)  # corners: false: the file drawn as without cRNR
    assert np.abs(want.astype(int) - without).max() > 64
