"""SVG inputs never fetch anything nor read files outside their own folder.

resvg's ``resources_dir`` only says where *relative* references start: resvg itself reads
``../secret.png`` and ``/abs/secret.png`` (pinned below), and ignores ``file:`` and ``http:``
URLs. So :func:`mcdf.plugins.sources.load_svg` checks every ``href`` before rendering and
refuses the SVG when one leaves the folder. SVGs embedded by ``<image>`` load no images of
their own in resvg (also pinned), so references inside them cannot leak either.
"""

from __future__ import annotations

import base64
import http.server
import os
import threading

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

import mcdf
from mcdf.cli import cli

RED, GREEN = (255, 0, 0, 255), (0, 255, 0, 255)
XLINK = 'xmlns:xlink="http://www.w3.org/1999/xlink"'


@pytest.fixture
def folder(tmp_path):
    """tmp_path/assets (the SVGs' folder) with inside.png (green) and sub/inner.png; tmp_path/secret.png (red)."""
    assets = tmp_path / "assets"
    (assets / "sub").mkdir(parents=True)
    for path, colour in ((tmp_path / "secret.png", RED), (assets / "inside.png", GREEN),
                         (assets / "sub" / "inner.png", GREEN)):
        Image.new("RGBA", (8, 8), colour).save(path)
    return assets


def write_svg(folder, body: str, *, name: str = "sprite.svg", doctype: str = "") -> "Path":  # noqa: F821
    path = folder / name
    path.write_text(f'{doctype}<svg xmlns="http://www.w3.org/2000/svg" {XLINK} width="16" height="16">{body}</svg>')
    return path


def image(href: str, attribute: str = "href") -> str:
    return f'<image {attribute}="{href}" width="16" height="16"/>'


def has_colour(rgba: np.ndarray, colour) -> bool:
    return bool((rgba == colour).all(axis=-1).any())


@pytest.fixture
def http_server():
    """A local HTTP server that counts requests; yields (base URL, list of requested paths)."""
    requests = []

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802
            requests.append(self.path)
            self.send_response(404)
            self.end_headers()

        def log_message(self, *args):
            pass

    server = http.server.HTTPServer(("127.0.0.1", 0), Handler)
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.02}, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}", requests
    finally:
        server.shutdown()
        server.server_close()


OUTSIDE = {  # case -> (href written into the SVG, a fragment of the error)
    "parent": ("../secret.png", "outside the SVG's folder"),
    "parent_via_sub": ("sub/../../secret.png", "outside the SVG's folder"),
    "padded": ("  ../secret.png ", "outside the SVG's folder"),
    "absolute": ("{tmp}/secret.png", "outside the SVG's folder"),
    "etc_passwd": ("/etc/passwd", "outside the SVG's folder"),
    "file_url": ("file://{tmp}/secret.png", "a URL"),
    "file_url_passwd": ("file:///etc/passwd", "a URL"),
    "http_url": ("http://127.0.0.1:9/secret.png", "a URL"),
    "https_url": ("https://example.invalid/secret.png", "a URL"),
}


@pytest.mark.parametrize("attribute", ["href", "xlink:href"])
@pytest.mark.parametrize("case", sorted(OUTSIDE))
def test_references_outside_the_folder_are_refused(folder, case, attribute):
    href, fragment = OUTSIDE[case]
    href = href.format(tmp=folder.parent)
    path = write_svg(folder, image(href, attribute))
    with pytest.raises(mcdf.InputImageError) as info:
        mcdf.load_image(path, input_size=16)
    message = str(info.value)
    assert message.startswith(f"{path}: refers to {href!r}, ") and fragment in message and "\n" not in message


def test_the_cli_refuses_with_one_line_and_writes_nothing(folder):
    path = write_svg(folder, image("../secret.png"))
    out = folder / "sprite.mcdf"
    result = CliRunner().invoke(cli, ["encode", str(path), "-o", str(out), "--size", "16"])
    assert result.exit_code == 2 and len(result.stderr.splitlines()) == 1
    assert result.stderr.startswith(f"mcdf: error: {path}: refers to '../secret.png', outside the SVG's folder")
    assert not out.exists()


def test_a_link_out_of_the_folder_is_refused(folder):
    os.symlink(folder.parent / "secret.png", folder / "link.png")
    path = write_svg(folder, image("link.png"))
    with pytest.raises(mcdf.InputImageError, match="refers to 'link.png', outside the SVG's folder"):
        mcdf.load_image(path, input_size=16)


def test_fe_image_and_entity_tricks_are_seen(folder):
    fe = write_svg(folder, '<filter id="f"><feImage href="../secret.png"/></filter>'
                           '<rect width="16" height="16" filter="url(#f)"/>', name="fe.svg")
    entity = write_svg(folder, "&img;", name="entity.svg",
                       doctype="<!DOCTYPE svg [<!ENTITY img '<image href=\"../secret.png\" width=\"16\" height=\"16\"/>'>]>")
    for path in (fe, entity):
        with pytest.raises(mcdf.InputImageError, match="outside the SVG's folder"):
            mcdf.load_image(path, input_size=16)


def test_resvg_itself_would_read_outside_its_resources_dir(folder):
    """Why the check exists: resources_dir does not confine resvg (if this ever fails, resvg got stricter)."""
    import io

    import resvg_py

    svg = f'<svg xmlns="http://www.w3.org/2000/svg" width="16" height="16">{image("../secret.png")}</svg>'
    png = resvg_py.svg_to_bytes(svg_string=svg, resources_dir=str(folder), skip_system_fonts=True)
    assert has_colour(np.array(Image.open(io.BytesIO(bytes(png))).convert("RGBA")), RED)


@pytest.mark.parametrize("href", ["inside.png", "./inside.png", "sub/inner.png", "sub/../inside.png"])
def test_files_beside_the_svg_are_used(folder, href):
    rgba = mcdf.load_image(write_svg(folder, image(href)), input_size=16)
    assert tuple(rgba[8, 8]) == GREEN


def test_data_uris_fragments_and_hyperlinks_are_fine(folder, http_server):
    url, requests = http_server
    data = base64.b64encode((folder / "inside.png").read_bytes()).decode()
    body = (f'<defs><rect id="r" width="4" height="4" fill="blue"/></defs>{image("data:image/png;base64," + data)}'
            f'<use href="#r"/><a href="{url}/page.html"><rect x="12" y="12" width="4" height="4"/></a>'
            f'{image("missing.png")}')
    rgba = mcdf.load_image(write_svg(folder, body), input_size=16)
    assert tuple(rgba[8, 8]) == GREEN and tuple(rgba[1, 1]) == (0, 0, 255, 255) and rgba[14, 14, 3] == 255
    assert requests == []


def test_embedded_svgs_load_no_images_at_all(folder, http_server):
    """An SVG inside the folder (or a data: URI) may name ../secret.png or a URL: resvg loads neither."""
    url, requests = http_server
    inner = (f'<svg xmlns="http://www.w3.org/2000/svg" width="16" height="16">{image("../secret.png")}'
             f'{image(str(folder.parent / "secret.png"))}{image(url + "/secret.png")}'
             f'<rect width="4" height="4" fill="blue"/></svg>')
    (folder / "inner.svg").write_text(inner)
    data = "data:image/svg+xml;base64," + base64.b64encode(inner.encode()).decode()
    for href in ("inner.svg", data):
        rgba = mcdf.load_image(write_svg(folder, image(href)), input_size=16)
        assert tuple(rgba[1, 1]) == (0, 0, 255, 255)  # the embedded SVG is drawn
        assert not has_colour(rgba, RED)  # but not the secret
    assert requests == []


def test_not_a_regular_file_is_refused(folder):
    (folder / "dir.png").mkdir()
    with pytest.raises(mcdf.InputImageError, match="not a regular file"):
        mcdf.load_image(write_svg(folder, image("dir.png")), input_size=16)


def test_malformed_xml_is_a_one_line_error(folder):
    path = folder / "broken.svg"
    path.write_text('<svg xmlns="http://www.w3.org/2000/svg"><rect></svg>')
    with pytest.raises(mcdf.InputImageError, match=r"broken.svg: invalid SVG \(mismatched tag"):
        mcdf.load_image(path, input_size=16)
    lol = "".join(f'<!ENTITY l{i + 1} "' + f"&l{i};" * 10 + '">' for i in range(9))
    bomb = write_svg(folder, "<text>&l9;</text>", name="lol.svg", doctype=f'<!DOCTYPE svg [<!ENTITY l0 "lol">{lol}]>')
    with pytest.raises(mcdf.InputImageError, match="invalid SVG"):
        mcdf.load_image(bomb, input_size=16)
