"""Render effects (spec ``#effects``): outline colour, palette swaps and a drop shadow or glow.

Both renderers, and the API that hands effects to any renderer, check and normalise them here
(:func:`resolve_effects`), so a CPU render and a GL render of the same options agree.
"""

from __future__ import annotations

import math
import re

import numpy as np

from mcdf.model import McdfImage


class Effects:
    """Checked render effects (spec ``#effects``), as both renderers use them.

    Attributes
    ----------
    lut : (N, 4) ndarray of uint8
        The CLUT after palette swaps.
    outline_colour : (r, g, b, a) of int
        The outline colour where the file has no outline colour indices (or overridden).
    shadow : (dx, dy, softness, (r, g, b, a)) or None
        Offset and softness in texels; None when there is no shadow (or it is transparent).
    """

    def __init__(self, lut, outline_colour, shadow, outline_from_lut=True):
        self.lut, self.outline_colour, self.shadow = lut, outline_colour, shadow
        #: False when an outline colour override replaces the file's per-texel outline colours
        self.outline_from_lut = outline_from_lut


def resolve_effects(image: McdfImage, *, outline_colour=None, shadow=None, palette=None) -> Effects:
    """Check and normalise the render effects; ValueError names the bad one.

    Parameters
    ----------
    image : McdfImage
    outline_colour : (r, g, b[, a]) of int or '#rrggbb[aa]', optional
        Replaces ``PARM.outline_colour``.
    shadow : (dx, dy, softness, colour), optional
        Drop shadow: the sprite's alpha shifted by (dx, dy) texels (x right, y down), its
        edges ramped over ``softness`` texels (at least one output pixel), drawn in
        ``colour`` under the sprite. Offset (0, 0) makes a glow.
    palette : dict, optional
        ``{key: colour}``: key a LUT index, or '#rrggbbaa' (that exact entry) or '#rrggbb'
        (the opaque entry of that colour); every entry the key names gets ``colour``. A key
        naming no entry is an error.

    Returns
    -------
    Effects
    """
    lut = image.lut
    if palette:
        lut = lut.copy()
        for key, value in dict(palette).items():
            rows = _palette_rows(image.lut, key)
            lut[rows] = _rgba(value, f"palette[{key!r}]")
    ink = image.params.outline_colour if outline_colour is None else _rgba(outline_colour, "outline_colour")
    resolved = None
    if shadow is not None:
        try:
            dx, dy, softness, colour = shadow
            dx, dy, softness = float(dx), float(dy), float(softness)
        except (TypeError, ValueError):
            raise ValueError(f"shadow must be (dx, dy, softness, colour), got {shadow!r}") from None
        if not all(math.isfinite(v) for v in (dx, dy, softness)) or softness < 0:
            raise ValueError(f"shadow offset and softness must be finite, softness >= 0, got {shadow!r}")
        rgba = _rgba(colour, "shadow colour")
        # the shader takes these as binary32 uniforms: so does the CPU
        dx, dy, softness = (float(np.float32(v)) for v in (dx, dy, softness))
        resolved = (dx, dy, softness, rgba) if rgba[3] > 0 else None
    return Effects(lut, tuple(int(c) for c in ink), resolved, outline_from_lut=outline_colour is None)


_HEX = re.compile(r"#?([0-9a-fA-F]{6})([0-9a-fA-F]{2})?")


def _rgba(value, what: str) -> tuple[int, int, int, int]:
    """(r, g, b[, a]) ints 0-255 or '#rrggbb[aa]' to an RGBA tuple."""
    if isinstance(value, str):
        m = _HEX.fullmatch(value.strip())
        if not m:
            raise ValueError(f"{what}: {value!r} is not a colour (#rrggbb or #rrggbbaa)")
        digits = m.group(1) + (m.group(2) or "ff")
        return tuple(int(digits[i:i + 2], 16) for i in range(0, 8, 2))
    try:
        parts = [int(v) for v in value]
    except (TypeError, ValueError):
        raise ValueError(f"{what}: {value!r} is not a colour ((r, g, b[, a]) or #rrggbb[aa])") from None
    if len(parts) not in (3, 4) or not all(0 <= v <= 255 for v in parts):
        raise ValueError(f"{what}: {value!r} is not a colour ((r, g, b[, a]), each 0-255)")
    return tuple(parts + [255] * (4 - len(parts)))


def _palette_rows(lut: np.ndarray, key) -> np.ndarray:
    """LUT rows a palette key names: an index, '#rrggbbaa' exactly, or '#rrggbb' opaque."""
    if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
        if not 0 <= key < len(lut):
            raise ValueError(f"palette: LUT index {key} out of range (the LUT has {len(lut)} entries)")
        return np.array([int(key)])
    rgba = np.array(_rgba(key, "palette key"), np.uint8)
    rows = np.flatnonzero((lut == rgba).all(axis=1))
    if not len(rows):
        entries = " ".join("#" + "".join(f"{c:02x}" for c in e) for e in lut.tolist())
        raise ValueError(f"palette: no LUT entry is {key!r} (LUT: {entries})")
    return rows
