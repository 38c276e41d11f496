"""GL renderer: the reference shading as a GLSL fragment shader, drawn headless through OSMesa.

The shaders are plain files shipped next to this module (``mcdf.vert.glsl``,
``mcdf.frag.glsl``, and the same shading for Godot 4 in ``mcdf.gdshader``), documented in
``spec/mcdf-v1.md#reference-shader`` so that an engine can use them as they are. This module
only uploads the channels, sets the uniforms and reads the pixels back:

- unit 0 ``mcdf_fields``: the four region fields as one RGBA texture, linear, clamp-to-edge;
- unit 1 ``mcdf_outline``: the outline field, one channel, linear, clamp-to-edge;
- unit 2 ``mcdf_indices``: the four index channels as one RGBA8 texture, nearest;
- unit 3 ``mcdf_lut``: the CLUT (after any palette swap), N x 1 RGBA8, nearest;
- unit 4 ``mcdf_corners``: the corner channels (spec ``#chunk-crnr``), RG, linear, clamp-to-edge;
  a file without them binds one neutral texel and sets ``mcdf_has_corners`` false;

no mipmaps anywhere. Fields are uploaded as 16-bit unsigned-normalised textures by default,
also from 8-bit files (``q * 257 / 65535`` is exactly ``q / 255``): llvmpipe filters 8-bit
textures with 8-bit weights, 16-bit ones with full precision. ``texture_bits=8`` uploads
8-bit files as RGBA8, as an engine would.

PyOpenGL is imported on first use, with ``PYOPENGL_PLATFORM=osmesa`` (Debian's
``libosmesa6``), so importing this module never needs GL; rendering without it raises
:class:`mcdf.errors.StageError` with a one-line reason. One OpenGL 3.3 core context is made
per process, on the first render, and reused; outputs larger than 4096 pixels a side are
drawn in tiles whose corners lie on even pixels, so derivatives pair the same 2x2 quads as
``spec/mcdf-v1.md#render-fwidth``.
"""

from __future__ import annotations

import ctypes
import dataclasses
import os
import sys
import threading
import time
from collections import defaultdict
from importlib import resources

import numpy as np

from mcdf import hookimpl, layouts
from mcdf.errors import StageError
from mcdf.model import RELSDF2_RANGE, RELSDF3_RANGE, McdfImage
from mcdf.effects import Effects, resolve_effects

VERTEX_SHADER = "mcdf.vert.glsl"
FRAGMENT_SHADER = "mcdf.frag.glsl"
GODOT_SHADER = "mcdf.gdshader"

#: Texture unit of each sampler of the reference shader.
TEXTURE_UNITS = {"mcdf_fields": 0, "mcdf_outline": 1, "mcdf_indices": 2, "mcdf_lut": 3, "mcdf_corners": 4}

#: Largest tile side drawn at once (even, so tiles keep the spec's 2x2 quads).
TILE = 4096

_lock = threading.Lock()
_context: GLContext | None = None
_failure: str | None = None


def shader_source(name: str) -> str:
    """The text of a shader shipped with this module (``mcdf.frag.glsl``, ...)."""
    return resources.files("mcdf.plugins").joinpath(name).read_text(encoding="utf-8")


def layout_source(layout: str) -> str:
    """The fragment shader for a texture layout: ``#define MCDF_LAYOUT <code>`` after ``#version``."""
    version, rest = shader_source(FRAGMENT_SHADER).split("\n", 1)
    return f"{version}\n#define MCDF_LAYOUT {layouts.LAYOUT_CODES[layout]}\n{rest}"


def render_gl(
    image: McdfImage,
    *,
    width: int,
    height: int,
    cutoff: float | None = None,
    background: tuple[int, int, int, int] | None = None,
    outline_colour=None,
    shadow=None,
    palette=None,
    layout: str = "separate",
    texture_bits: int = 16,
) -> np.ndarray:
    """Render ``image`` at ``width`` x ``height`` with the reference GLSL shader.

    Parameters and result as :func:`mcdf.plugins.render_cpu.render_cpu`, plus
    ``layout``, the texture layout drawn from (spec ``#layouts``: ``separate``, ``paper``
    or ``packed``; the shader variant of that ``MCDF_LAYOUT``), and ``texture_bits``
    {16, 8}: the precision textures are uploaded at. 16 stores every 8-bit value ``v``
    as ``v * 257``, the same number ``v / 255`` at full filtering precision; 8 uploads
    8-bit textures as they are, as an engine would.

    Raises
    ------
    StageError
        No OpenGL 3.3 context can be made (PyOpenGL or libOSMesa missing), or GL failed.
    ValueError
        The image does not fit the layout (:func:`mcdf.layouts.unsupported_reason`).
    """
    effects = resolve_effects(image, outline_colour=outline_colour, shadow=shadow, palette=palette)
    recoloured = image if effects.lut is image.lut else dataclasses.replace(image, lut=effects.lut)
    return _draw(layouts.pack(recoloured, layout), width, height, cutoff, background, effects, texture_bits)


def render_texture_set(
    textures: layouts.TextureSet,
    *,
    width: int,
    height: int,
    cutoff: float | None = None,
    background: tuple[int, int, int, int] | None = None,
    texture_bits: int = 16,
) -> np.ndarray:
    """Render the textures of a layout as they are (for example a PNG set read from disk).

    ``textures.textures`` are uploaded unchanged (apart from ``texture_bits``), with the
    uniforms their parameters give; the result is what :func:`render_gl` draws from the
    image they hold.
    """
    effects = Effects(None, textures.params.outline_colour, None, outline_from_lut=True)
    return _draw(textures, width, height, cutoff, background, effects, texture_bits)


def _draw(textures, width, height, cutoff, background, effects, texture_bits) -> np.ndarray:
    if texture_bits not in (8, 16):
        raise ValueError(f"texture_bits must be 8 or 16, got {texture_bits}")
    if textures.layout not in layouts.LAYOUT_CODES:
        raise ValueError(f"unknown texture layout {textures.layout!r}")
    cutoff = textures.params.cutoff if cutoff is None else float(cutoff)
    with _lock:
        return get_context().render(textures, width, height, cutoff, background, effects, texture_bits)


def get_context() -> GLContext:
    """The process's GL context, made on first call; StageError (remembered) if none can be made."""
    global _context, _failure
    if _context is None:
        if _failure is not None:
            raise StageError(_failure)
        try:
            _context = GLContext()
        except StageError as exc:
            _failure = str(exc)
            raise
    return _context


def gl_unavailable_reason() -> str | None:
    """None when the GL renderer works here, else the one-line reason it does not."""
    try:
        with _lock:
            get_context()
    except StageError as exc:
        return str(exc)
    return None


def _import_gl():
    if "OpenGL" not in sys.modules:
        os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    platform = os.environ.get("PYOPENGL_PLATFORM")
    if platform != "osmesa":
        raise StageError(f"gl renderer: needs PYOPENGL_PLATFORM=osmesa, but it is {platform!r}")
    try:
        from OpenGL import GL, osmesa
        from OpenGL.raw.osmesa import mesa as raw_osmesa

        raw_osmesa.OSMesaCreateContextAttribs  # resolves the library: fails here without libOSMesa
    except ImportError as exc:
        if getattr(exc, "name", None) == "OpenGL" or "No module named" in str(exc):
            raise StageError("gl renderer: PyOpenGL is not installed (pip install PyOpenGL)") from None
        raise StageError("gl renderer: libOSMesa not found (Debian: apt-get install libosmesa6)") from None
    except Exception as exc:  # noqa: BLE001 - any loader failure is "no GL here"
        raise StageError(f"gl renderer: cannot load OSMesa through PyOpenGL: {exc}".splitlines()[0]) from None
    return GL, osmesa


class GLContext:
    """An OSMesa OpenGL 3.3 core context with the mcdf program, its textures and a framebuffer.

    Attributes
    ----------
    version, renderer, glsl : str
        What ``glGetString`` reports.
    creation_seconds : float
        Time taken to make the context and compile the program.
    """

    def __init__(self):
        start = time.perf_counter()
        GL, osmesa = _import_gl()
        self.GL = GL
        attributes = [
            osmesa.OSMESA_FORMAT, GL.GL_RGBA, osmesa.OSMESA_DEPTH_BITS, 0, osmesa.OSMESA_STENCIL_BITS, 0,
            osmesa.OSMESA_PROFILE, osmesa.OSMESA_CORE_PROFILE,
            osmesa.OSMESA_CONTEXT_MAJOR_VERSION, 3, osmesa.OSMESA_CONTEXT_MINOR_VERSION, 3, 0,
        ]
        try:
            self._osmesa = osmesa
            self._ctx = osmesa.OSMesaCreateContextAttribs((ctypes.c_int * len(attributes))(*attributes), None)
        except Exception as exc:  # noqa: BLE001
            raise StageError(f"gl renderer: OSMesa failed to make a context: {exc}".splitlines()[0]) from None
        if not self._ctx:
            raise StageError("gl renderer: OSMesa could not make an OpenGL 3.3 core context")
        # OSMesa needs a default framebuffer to make the context current; drawing goes to an FBO.
        self._buffer = np.zeros((1, 1, 4), np.uint8)
        self._make_current()
        try:
            self.version = GL.glGetString(GL.GL_VERSION).decode()
            self.renderer = GL.glGetString(GL.GL_RENDERER).decode()
            self.glsl = GL.glGetString(GL.GL_SHADING_LANGUAGE_VERSION).decode()
            self._programs = {}  # layout -> (program, {uniform name: location})
            self._program_for("separate")
            self._vao = GL.glGenVertexArrays(1)
            self._textures = dict(zip(TEXTURE_UNITS, GL.glGenTextures(len(TEXTURE_UNITS))))
            self._fbo = GL.glGenFramebuffers(1)
            self._colour = GL.glGenRenderbuffers(1)
            self._fbo_size = None
        except StageError:
            raise
        except Exception as exc:  # noqa: BLE001 - GL errors become one-line stage errors
            raise StageError(f"gl renderer: setting up GL failed: {exc}".splitlines()[0]) from None
        self.creation_seconds = time.perf_counter() - start

    def _make_current(self):
        ok = self._osmesa.OSMesaMakeCurrent(self._ctx, self._buffer.ctypes.data_as(ctypes.c_void_p),
                                            self.GL.GL_UNSIGNED_BYTE, 1, 1)
        if not ok:
            raise StageError("gl renderer: OSMesaMakeCurrent failed")

    def _program_for(self, layout: str):
        """The program of a layout's shader variant (compiled on first use) and its uniforms."""
        if layout not in self._programs:
            GL = self.GL
            program = self._link(shader_source(VERTEX_SHADER), layout_source(layout))
            uniforms = {}
            for i in range(GL.glGetProgramiv(program, GL.GL_ACTIVE_UNIFORMS)):
                name = GL.glGetActiveUniform(program, i)[0].decode()
                uniforms[name] = GL.glGetUniformLocation(program, name)
            GL.glUseProgram(program)
            for name, unit in TEXTURE_UNITS.items():
                if name in uniforms:
                    GL.glUniform1i(uniforms[name], unit)
            self._programs[layout] = program, uniforms
        return self._programs[layout]

    def _link(self, vertex: str, fragment: str):
        GL = self.GL
        program = GL.glCreateProgram()
        for source, kind, label in ((vertex, GL.GL_VERTEX_SHADER, VERTEX_SHADER),
                                    (fragment, GL.GL_FRAGMENT_SHADER, FRAGMENT_SHADER)):
            shader = GL.glCreateShader(kind)
            GL.glShaderSource(shader, source)
            GL.glCompileShader(shader)
            if not GL.glGetShaderiv(shader, GL.GL_COMPILE_STATUS):
                log = GL.glGetShaderInfoLog(shader).decode(errors="replace").strip()
                raise StageError(f"gl renderer: {label} does not compile: {log.splitlines()[0] if log else '?'}")
            GL.glAttachShader(program, shader)
        GL.glLinkProgram(program)
        if not GL.glGetProgramiv(program, GL.GL_LINK_STATUS):
            log = GL.glGetProgramInfoLog(program).decode(errors="replace").strip()
            raise StageError(f"gl renderer: the program does not link: {log.splitlines()[0] if log else '?'}")
        return program

    # ----------------------------------------------------------------------- drawing

    def render(self, textures: layouts.TextureSet, width: int, height: int, cutoff: float, background, effects,
               texture_bits: int) -> np.ndarray:
        try:
            return self._render(textures, width, height, cutoff, background, effects, texture_bits)
        except StageError:
            raise
        except Exception as exc:  # noqa: BLE001
            raise StageError(f"gl renderer: drawing failed: {exc}".splitlines()[0]) from None

    def _render(self, textures, width, height, cutoff, background, effects, texture_bits) -> np.ndarray:
        GL = self.GL
        self._make_current()
        program, uniforms = self._program_for(textures.layout)
        GL.glUseProgram(program)
        self._upload(textures, texture_bits)
        u = defaultdict(lambda: -1, uniforms)  # -1: a uniform the compiler dropped; glUniform ignores it
        params = textures.params

        def colour(rgba):
            return [c / 255.0 for c in rgba] if rgba is not None else [0.0, 0.0, 0.0, 0.0]

        GL.glUniform1i(u["mcdf_has_outline"], int(textures.has_outline))
        GL.glUniform1i(u["mcdf_has_corners"], int(textures.has_corners))
        GL.glUniform1i(u["mcdf_corners_in_outline"], int(textures.corners_in_outline))
        GL.glUniform1i(u["mcdf_outline_from_lut"], int(textures.outline_from_lut and effects.outline_from_lut))
        GL.glUniform1f(u["mcdf_cutoff"], cutoff)
        GL.glUniform4f(u["mcdf_outline_colour"], *colour(effects.outline_colour))
        GL.glUniform4f(u["mcdf_background"], *colour(background))
        relsdf2 = params.outline_metric == "relsdf2"  # RelSDF 2: bicubic samples, eq. 2 after sampling
        relsdf3 = params.outline_metric == "relsdf3"  # RelSDF 3: bicubic of squared taps, analytic ramp
        GL.glUniform1f(u["mcdf_relsdf2_range"], RELSDF2_RANGE if relsdf2 else 0.0)
        GL.glUniform1f(u["mcdf_relsdf3_range"], RELSDF3_RANGE if relsdf3 else 0.0)
        if relsdf2 or relsdf3:
            GL.glUniform2f(u["mcdf_relsdf"], params.relsdf_base, params.relsdf_rate)
        if effects.shadow is not None:
            dx, dy, softness, rgba = effects.shadow
            GL.glUniform4f(u["mcdf_shadow_colour"], *colour(rgba))
            GL.glUniform2f(u["mcdf_shadow_offset"], dx, dy)
            GL.glUniform1f(u["mcdf_shadow_softness"], softness)
            GL.glUniform1f(u["mcdf_region_spread"], params.region_spread)
            relsdf = params.outline_metric in ("relsdf", "relsdf2", "relsdf3")
            GL.glUniform1f(u["mcdf_outline_spread"], params.outline_spread)
            GL.glUniform2f(u["mcdf_relsdf"], *((params.relsdf_base, params.relsdf_rate) if relsdf else (0, 0)))
        else:
            GL.glUniform4f(u["mcdf_shadow_colour"], 0.0, 0.0, 0.0, 0.0)

        tile_w, tile_h = min(width, TILE), min(height, TILE)
        self._framebuffer(tile_w, tile_h)
        GL.glBindVertexArray(self._vao)
        GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
        out = np.empty((height, width, 4), np.uint8)
        tile = np.empty((tile_h, tile_w, 4), np.uint8)
        for y0 in range(0, height, TILE):
            for x0 in range(0, width, TILE):
                tw, th = min(TILE, width - x0), min(TILE, height - y0)
                GL.glViewport(0, 0, tw, th)
                GL.glUniform4f(u["mcdf_uv_rect"], x0 / width, y0 / height, tw / width, th / height)
                GL.glDrawArrays(GL.GL_TRIANGLES, 0, 3)
                part = tile[:th, :tw] if (th, tw) == tile.shape[:2] else np.empty((th, tw, 4), np.uint8)
                GL.glReadPixels(0, 0, tw, th, GL.GL_RGBA, GL.GL_UNSIGNED_BYTE, part)
                out[y0:y0 + th, x0:x0 + tw] = part  # GL row 0 is the tile's top row (see the vertex shader)
        return out

    def _framebuffer(self, width: int, height: int) -> None:
        GL = self.GL
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, self._fbo)
        if self._fbo_size != (width, height):
            GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, self._colour)
            GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, GL.GL_RGBA8, width, height)
            GL.glFramebufferRenderbuffer(GL.GL_FRAMEBUFFER, GL.GL_COLOR_ATTACHMENT0, GL.GL_RENDERBUFFER, self._colour)
            if GL.glCheckFramebufferStatus(GL.GL_FRAMEBUFFER) != GL.GL_FRAMEBUFFER_COMPLETE:
                raise StageError(f"gl renderer: a {width}x{height} RGBA8 framebuffer is incomplete")
            self._fbo_size = (width, height)

    def _upload(self, textures: layouts.TextureSet, texture_bits: int) -> None:
        for spec in textures.specs:
            array = textures.textures[spec.name]
            if array.dtype == np.uint8 and texture_bits == 16:
                # exactly v / 255 as unorm16; the CLUT too, so that its colours are the same
                # floats as those of the paper layout's CLUT channel
                array = array.astype(np.uint16) * np.uint16(257)
            self._texture(spec.name, np.ascontiguousarray(array), linear=spec.filter == "linear")
        if "mcdf_outline" not in textures.textures:  # separate layout without an outline: never read
            self._texture("mcdf_outline", np.zeros((1, 1, 2), np.uint8), linear=True)
        corners = textures.textures.get("mcdf_corners")  # spec #chunk-crnr: RG, linear
        if corners is None:  # never read (mcdf_has_corners false): one neutral texel
            corners = np.array([[[255, 0]]], np.uint8)
        if corners.dtype == np.uint8 and texture_bits == 16:
            corners = corners.astype(np.uint16) * np.uint16(257)
        self._texture("mcdf_corners", np.ascontiguousarray(corners), linear=True)

    def _texture(self, name: str, data: np.ndarray, *, linear: bool) -> None:
        GL = self.GL
        h, w = data.shape[:2]
        channels = 1 if data.ndim == 2 else data.shape[2]
        sixteen = data.dtype == np.uint16
        internal = {(1, False): GL.GL_R8, (1, True): GL.GL_R16, (2, False): GL.GL_RG8, (2, True): GL.GL_RG16,
                    (4, False): GL.GL_RGBA8, (4, True): GL.GL_RGBA16}
        pixel_format = {1: GL.GL_RED, 2: GL.GL_RG, 4: GL.GL_RGBA}
        GL.glActiveTexture(GL.GL_TEXTURE0 + TEXTURE_UNITS[name])
        GL.glBindTexture(GL.GL_TEXTURE_2D, self._textures[name])
        GL.glPixelStorei(GL.GL_UNPACK_ALIGNMENT, 1)
        GL.glTexImage2D(GL.GL_TEXTURE_2D, 0, internal[channels, sixteen], w, h, 0,
                        pixel_format[channels],
                        GL.GL_UNSIGNED_SHORT if sixteen else GL.GL_UNSIGNED_BYTE, data)
        mode = GL.GL_LINEAR if linear else GL.GL_NEAREST
        GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MIN_FILTER, mode)
        GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MAG_FILTER, mode)
        GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_WRAP_S, GL.GL_CLAMP_TO_EDGE)
        GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_WRAP_T, GL.GL_CLAMP_TO_EDGE)
        GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_BASE_LEVEL, 0)
        GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MAX_LEVEL, 0)


@hookimpl
def mcdf_register_stages(register):
    register("renderer", "gl", render_gl, description="GLSL reference shader, headless through OSMesa (PyOpenGL)")
