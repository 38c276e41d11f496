"""The WebGL2 runtime: the reference shader as GLSL ES 3.00, ``mcdf.js``, and ``mcdf view`` pages.

:func:`fragment_shader_es` is generated from ``plugins/mcdf.frag.glsl`` (the same text between
``// BEGIN mcdf-shading`` and ``// END mcdf-shading``; only the header and ``main`` differ), so
the browser draws what ``mcdf render --renderer gl`` and the CPU reference draw.
``plugins/mcdf.js`` carries a copy of it between the lines ``// BEGIN generated shaders`` and
``// END generated shaders``; ``python -m mcdf.webgl`` rewrites that block after a shader
change, and a test checks the two agree.

Usage::

    python -m mcdf.webgl          # refresh the shaders in plugins/mcdf.js
"""

from __future__ import annotations

import base64
import json
import re
import sys
from importlib import resources
from pathlib import Path

BEGIN, END = "// BEGIN mcdf-shading", "// END mcdf-shading"
JS_BEGIN, JS_END = "// BEGIN generated shaders", "// END generated shaders"

#: The vertex shader of the WebGL runtime: the reference one (``mcdf.vert.glsl``) with rows
#: flipped, since a canvas shows GL's last row at the top.
VERTEX_ES = """#version 300 es
// mcdf WebGL2 vertex shader: one triangle covering the viewport, no attributes (draw 3 vertices).
// v_uv = mcdf_uv_rect.xy + (x, y) * mcdf_uv_rect.zw with (x, y) from the viewport's top-left
// corner, (1, 1) its bottom-right: the canvas shows the top of the sprite at the top.
uniform vec4 mcdf_uv_rect;
out vec2 v_uv;
void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    v_uv = mcdf_uv_rect.xy + vec2(p.x, 1.0 - p.y) * mcdf_uv_rect.zw;
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
"""

_MAIN_ES = """
// The part of the texture that holds the sprite (the whole file, or one frame of a sheet):
// (u0, v0, u1, v1). Outside it the background is drawn; the shading is computed everywhere
// first, so that its derivatives stay in uniform control flow.
uniform vec4 mcdf_view_rect;

void main() {
    vec4 colour = mcdf_shade(v_uv);
    bool inside = all(greaterThanEqual(v_uv, mcdf_view_rect.xy)) && all(lessThan(v_uv, mcdf_view_rect.zw));
    mcdf_frag_colour = inside ? colour : mcdf_background;
}
"""


def reference_fragment_shader() -> str:
    """The text of ``plugins/mcdf.frag.glsl``."""
    return resources.files("mcdf.plugins").joinpath("mcdf.frag.glsl").read_text(encoding="utf-8")


def shading_block(source: str) -> str:
    """The text from ``// BEGIN mcdf-shading`` to ``// END mcdf-shading``, both lines included."""
    start, stop = source.index(BEGIN), source.index(END) + len(END)
    return source[start:stop]


def fragment_shader_es(source: str | None = None) -> str:
    """The reference fragment shader as GLSL ES 3.00 (WebGL2), generated from ``mcdf.frag.glsl``.

    The ``#version`` line becomes ``#version 300 es``, the desktop-only extension line goes
    (ES has no fine derivatives: ``mcdf_fwidth`` takes ``dFdx``/``dFdy``, which the spec
    allows), precision qualifiers come before the first uniform, and ``main`` draws the
    background outside ``mcdf_view_rect``. ``#define MCDF_LAYOUT N`` goes on the line after
    ``#version``, as for the desktop shader.
    """
    text = reference_fragment_shader() if source is None else source
    head, rest = text.split("\n", 1)
    if not head.startswith("#version"):
        raise ValueError("mcdf.frag.glsl must start with a #version line")
    rest = "\n".join(line for line in rest.split("\n") if not line.startswith("#extension"))
    rest = re.sub(r"^(uniform )", "precision highp float;\nprecision highp int;\nprecision highp sampler2D;\n\n\\1",
                  rest, count=1, flags=re.M)
    body = rest[:rest.index(END) + len(END)]
    return "#version 300 es\n" + body + "\n" + _MAIN_ES


def _js_block() -> str:
    return (f"{JS_BEGIN} from plugins/mcdf.frag.glsl by `python -m mcdf.webgl`: do not edit by hand\n"
            f"const FRAGMENT_SHADER = {json.dumps(fragment_shader_es())};\n"
            f"const VERTEX_SHADER = {json.dumps(VERTEX_ES)};\n{JS_END}")


def runtime_path() -> Path:
    """Where ``mcdf.js`` lives (``plugins/mcdf.js``, shipped with the shaders)."""
    return Path(str(resources.files("mcdf.plugins").joinpath("mcdf.js")))


def runtime_js(*, fresh: bool = True) -> str:
    """The text of ``mcdf.js``; ``fresh`` puts in the shaders generated now from ``mcdf.frag.glsl``."""
    text = runtime_path().read_text(encoding="utf-8")
    if fresh:
        start, stop = text.index(JS_BEGIN), text.index(JS_END) + len(JS_END)
        text = text[:start] + _js_block() + text[stop:]
    return text


def update_runtime() -> bool:
    """Rewrite the generated block of ``plugins/mcdf.js``; True when it changed."""
    from mcdf.atomic import atomic_write_bytes

    path = runtime_path()
    old, new = path.read_text(encoding="utf-8"), runtime_js(fresh=True)
    if old != new:
        atomic_write_bytes(path, new.encode("utf-8"))
    return old != new


# --------------------------------------------------------------------------- mcdf view


def _export_files(image) -> tuple[dict, dict[str, bytes]]:
    """The ``separate``-layout png-set of ``image``, in memory: its sidecar and its files."""
    import tempfile

    from mcdf.export import export_image

    with tempfile.TemporaryDirectory() as folder:
        target = Path(folder) / "export"
        export_image(image, target, format="png-set", layout="separate")
        files = {p.name: p.read_bytes() for p in target.iterdir()}
    sidecar = json.loads(files.pop("mcdf.json"))
    return sidecar, files


def view_page(image, *, width: int | None = None, height: int | None = None,
              background: tuple[int, int, int, int] | None = None, title: str = "mcdf") -> str:
    """One self-contained HTML page that draws ``image`` with WebGL2 (``mcdf view``).

    Parameters
    ----------
    image : McdfImage
    width, height : int, optional
        The canvas size in CSS pixels; by default the page's window.
    background : rgba8 tuple, optional
        What the sprite is drawn over at load (None: transparent, over the page's checkerboard).
    title : str
        The page's title (the file's name).

    Returns
    -------
    str
        HTML: the textures as ``data:`` URIs of the ``separate`` layout's PNGs and ``mcdf.js``
        inlined; nothing is fetched from the network. At load, before any input, it draws the
        image (or a sheet's first view: the whole sheet) fitted to the canvas over the
        background; moving the pointer or pressing a key shows the controls.
    """
    import html

    sidecar, files = _export_files(image)
    data = {name: "data:image/png;base64," + base64.b64encode(raw).decode("ascii")
            for name, raw in files.items() if name.endswith(".png")}
    config = {"sidecar": sidecar, "files": data, "width": width, "height": height,
              "background": list(background) if background is not None else None}
    module = re.sub(r"^export (async function|function|class|const)", r"\1", runtime_js(), flags=re.M)
    viewer = resources.files("mcdf.plugins").joinpath("mcdf_view.js").read_text(encoding="utf-8")
    config_text = json.dumps(config, separators=(",", ":")).replace("</", "<\\/")
    return _PAGE.format(title=html.escape(title), config=config_text, runtime=module, viewer=viewer)


_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; img-src data:; style-src 'unsafe-inline'; script-src 'unsafe-inline'; connect-src data:">
<title>{title}</title>
<style>
html, body {{ margin: 0; padding: 0; overflow: hidden; background: #808080; font: 13px system-ui, sans-serif; }}
canvas {{ display: block; touch-action: none; }}
#panel {{ position: fixed; top: 8px; right: 8px; background: rgba(255,255,255,0.94); padding: 8px 10px;
  border-radius: 6px; box-shadow: 0 1px 6px rgba(0,0,0,0.3); display: none; max-height: 90vh; overflow: auto; }}
#panel label {{ display: block; margin: 4px 0; }}
#panel input[type=number] {{ width: 4em; }}
#lut span {{ display: inline-block; margin: 1px; }}
</style></head>
<body><canvas id="mcdf-canvas"></canvas>
<form id="panel" onsubmit="return false"></form>
<script type="application/json" id="mcdf-config">{config}</script>
<script type="module">
{runtime}
{viewer}
</script>
</body></html>
"""


def main(argv=None) -> int:
    """``python -m mcdf.webgl``: refresh the generated shaders in ``plugins/mcdf.js``."""
    changed = update_runtime()
    print(f"{runtime_path()}: {'updated' if changed else 'up to date'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
