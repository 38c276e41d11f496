"""Texture layouts: how the channels of a ``.mcdf`` go into GPU textures (spec ``#layouts``).

A layout is a set of textures the reference shader (``plugins/mcdf.frag.glsl``) samples
by name, with the shader variant selected by ``#define MCDF_LAYOUT <code>``:

``separate`` (code 0)
    ``mcdf_fields`` RGBA (F1..F4), ``mcdf_outline`` RG (outline field, outline colour
    index), ``mcdf_indices`` RGBA8 (X1..X4), ``mcdf_lut`` N x 1 RGBA8. 8- or 16-bit fields.
``paper`` (code 1)
    The paper's three RGBA8 textures (section 3.3, Fig. 5): ``mcdf_outline`` (R outline
    field, G the CLUT in four quarters, B outline colour index, A 255), ``mcdf_fields``
    and ``mcdf_indices``. 12 bytes a texel.
``packed`` (code 2)
    Two RGBA8 textures and the CLUT: ``mcdf_fields``, and ``mcdf_outline`` holding the
    outline field (R), the four region indices as 4-bit nibbles (G = X1 + 16 X2,
    B = X3 + 16 X4) and the outline colour index (A). 8 bytes a texel; needs every
    region index below 16.

A file's corner channels (spec ``#chunk-crnr``) go into one more texture, ``mcdf_corners``
(RG8: K1, K2; linear), in ``separate`` and ``packed`` (2 bytes a texel more: 12 and 10 with an
outline). In ``paper`` they take the B and A channels of ``mcdf_outline`` when the file has no
``oIDX`` (B, the outline colour index, is then 0 everywhere and A a constant 255): 12 bytes a
texel, as without them (``TextureSet.corners_in_outline``). A paper layout of a file with both
``oIDX`` and corners has no room for them and drops them (it draws rounded corners); the
texture exports (``spec/exports.md`` 2.5) add ``mcdf_corners`` to it (14 bytes a texel, if bound).

:func:`pack` and :func:`unpack` are exact inverses: ``unpack(pack(image))`` holds the
same channels, LUT and parameters (``source_size`` and ``info`` travel beside a texture
set, not in it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcdf.model import McdfImage, RenderParameters
from mcdf.options import LAYOUTS

#: Layout name -> the code the shader's ``MCDF_LAYOUT`` takes.
LAYOUT_CODES = {name: code for code, name in enumerate(LAYOUTS)}

#: Largest region index the packed layout's 4-bit nibbles hold.
PACKED_MAX_REGION_INDEX = 15


@dataclass(frozen=True)
class TextureSpec:
    """One texture of a layout: its sampler name, format, filtering and what each channel holds."""

    name: str
    channels: tuple[str, ...]
    filter: str  # "linear" for fields sampled with texture(), "nearest" for texelFetch-only data
    bits: int = 8

    @property
    def format(self) -> str:
        return ("R", "RG", "RGB", "RGBA")[len(self.channels) - 1] + str(self.bits)

    def bytes_per_texel(self) -> int:
        return len(self.channels) * self.bits // 8


@dataclass
class TextureSet:
    """The textures of one layout, with what a shader needs besides them.

    Attributes
    ----------
    layout : str
        One of :data:`LAYOUTS`.
    textures : dict of str to ndarray
        Sampler name -> (H, W, C) uint8 or uint16 array, row 0 the top row.
    params : RenderParameters
    lut_size : int
        Entries of the CLUT (the paper layout's LUT quarter is longer).
    outline_from_lut : bool
        The outline colour is the CLUT entry the outline index names (the file has an
        ``oIDX`` chunk); else ``params.outline_colour``.
    corners_in_outline : bool
        The paper layout's ``mcdf_outline`` holds the corner channels K1, K2 in B and A (a
        file with corner channels and without ``oIDX``).
    """

    layout: str
    textures: dict[str, np.ndarray]
    params: RenderParameters
    lut_size: int
    outline_from_lut: bool = False
    corners_in_outline: bool = False

    @property
    def has_corners(self) -> bool:
        """The textures hold the corner channels (``mcdf_corners``, or paper's B and A)."""
        return self.corners_in_outline or "mcdf_corners" in self.textures

    @property
    def has_outline(self) -> bool:
        return self.params.outline_metric != "none"

    @property
    def specs(self) -> tuple[TextureSpec, ...]:
        """The layout's textures, in order, at the precision of ``mcdf_fields``."""
        field_bits = 8 * self.textures["mcdf_fields"].dtype.itemsize
        return texture_specs(self.layout, has_outline=self.has_outline, field_bits=field_bits,
                             has_corners=self.has_corners, outline_indices=self.outline_from_lut)

    def nbytes(self) -> int:
        """Bytes the textures take in GPU memory (uncompressed, no mipmaps)."""
        return sum(t.nbytes for t in self.textures.values())


def texture_specs(layout: str, *, has_outline: bool = True, field_bits: int = 8,
                  has_corners: bool = False, outline_indices: bool = False) -> tuple[TextureSpec, ...]:
    """The textures of ``layout`` (a file without an outline has no outline texture in ``separate``;
    one with corner channels has ``mcdf_corners`` too, except in ``paper``, which holds them in
    ``mcdf_outline`` B and A for a file without ``oIDX`` (``outline_indices`` False) and drops
    them for one with it)."""
    if layout == "separate":
        specs = [TextureSpec("mcdf_fields", ("F1", "F2", "F3", "F4"), "linear", field_bits)]
        if has_outline:
            specs.append(TextureSpec("mcdf_outline", ("outline", "outline index"), "linear", field_bits))
        specs += [TextureSpec("mcdf_indices", ("X1", "X2", "X3", "X4"), "nearest"),
                  TextureSpec("mcdf_lut", ("R", "G", "B", "A"), "nearest")]
    elif layout == "paper":
        last = ("K1", "K2") if has_corners and not outline_indices else ("outline index", "255")
        specs = [TextureSpec("mcdf_outline", ("outline", "CLUT quarters", *last), "linear"),
                 TextureSpec("mcdf_fields", ("F1", "F2", "F3", "F4"), "linear"),
                 TextureSpec("mcdf_indices", ("X1", "X2", "X3", "X4"), "nearest")]
    elif layout == "packed":
        specs = [TextureSpec("mcdf_fields", ("F1", "F2", "F3", "F4"), "linear"),
                 TextureSpec("mcdf_outline", ("outline", "X1 + 16 X2", "X3 + 16 X4", "outline index"), "linear"),
                 TextureSpec("mcdf_lut", ("R", "G", "B", "A"), "nearest")]
    else:
        raise ValueError(f"unknown texture layout {layout!r} (known: {', '.join(LAYOUTS)})")
    if has_corners and layout != "paper":
        specs.append(TextureSpec("mcdf_corners", ("K1", "K2"), "linear"))
    return tuple(specs)


def layout_bytes(layout: str, width: int, height: int, lut_size: int, *, has_outline: bool = True,
                 field_bits: int = 8, has_corners: bool = False, outline_indices: bool = False) -> int:
    """GPU bytes of ``layout`` for fields of ``width`` x ``height`` and a CLUT of ``lut_size``."""
    total = 0
    for spec in texture_specs(layout, has_outline=has_outline, field_bits=field_bits, has_corners=has_corners,
                              outline_indices=outline_indices):
        texels = lut_size if spec.name == "mcdf_lut" else width * height
        total += texels * spec.bytes_per_texel()
    return total


def unsupported_reason(image: McdfImage, layout: str) -> str | None:
    """Why ``image`` cannot go into ``layout`` exactly, or None if it can."""
    if layout not in LAYOUT_CODES:
        return f"unknown texture layout {layout!r} (known: {', '.join(LAYOUTS)})"
    if layout == "separate":
        return None
    if image.region_fields.dtype != np.uint8 or (image.outline is not None and image.outline.dtype != np.uint8):
        return f"the {layout} layout holds 8-bit fields; this file has 16-bit samples (use the separate layout)"
    if layout == "paper" and len(image.lut) > paper_lut_quarter(image.width, image.height):
        return (f"the paper layout keeps the CLUT in a quarter of one channel: {image.width}x{image.height} texels "
                f"hold {paper_lut_quarter(image.width, image.height)} colours, this file has {len(image.lut)}")
    if layout == "packed" and int(image.region_indices.max(initial=0)) > PACKED_MAX_REGION_INDEX:
        return (f"the packed layout holds region indices 0-{PACKED_MAX_REGION_INDEX} in 4 bits; this file's "
                f"regions use LUT index {int(image.region_indices.max())}")
    return None


def paper_lut_quarter(width: int, height: int) -> int:
    """Texels in each quarter of the paper layout's CLUT channel: floor(width * height / 4)."""
    return width * height // 4


def pack(image: McdfImage, layout: str = "separate") -> TextureSet:
    """Put ``image``'s channels into the textures of ``layout``.

    Raises
    ------
    ValueError
        The image does not fit the layout exactly (see :func:`unsupported_reason`).
    """
    image.validate()
    reason = unsupported_reason(image, layout)
    if reason:
        raise ValueError(reason)
    h, w = image.height, image.width
    fields = np.ascontiguousarray(np.moveaxis(image.region_fields, 0, -1))
    indices = np.ascontiguousarray(np.moveaxis(image.region_indices, 0, -1))
    has_outline = image.outline is not None
    outline = image.outline if has_outline else np.zeros((h, w), image.region_fields.dtype)
    outline_index = image.outline_indices if image.outline_indices is not None else np.zeros((h, w), np.uint8)
    textures: dict[str, np.ndarray] = {}
    if layout == "separate":
        textures["mcdf_fields"] = fields
        if has_outline:
            # the index rides in a channel of the outline's precision: i * 257 as unorm16 is i / 255
            scale = 257 if outline.dtype == np.uint16 else 1
            textures["mcdf_outline"] = np.stack([outline, outline_index.astype(outline.dtype) * outline.dtype.type(scale)], -1)
        textures["mcdf_indices"] = indices
        textures["mcdf_lut"] = np.ascontiguousarray(image.lut[None])
    elif layout == "paper":
        lut_channel = np.zeros(h * w, np.uint8)
        quarter = paper_lut_quarter(w, h)
        for c in range(4):
            lut_channel[c * quarter : c * quarter + len(image.lut)] = image.lut[:, c]
        if image.corners is not None and image.outline_indices is None:  # K1, K2 in B, A
            last = [image.corners[0], image.corners[1]]
        else:
            last = [outline_index, np.full((h, w), 255, np.uint8)]
        textures["mcdf_outline"] = np.stack([outline, lut_channel.reshape(h, w), *last], -1)
        textures["mcdf_fields"] = fields
        textures["mcdf_indices"] = indices
    else:  # packed
        x = image.region_indices
        textures["mcdf_fields"] = fields
        textures["mcdf_outline"] = np.stack([outline, x[0] | (x[1] << 4), x[2] | (x[3] << 4), outline_index], -1)
        textures["mcdf_lut"] = np.ascontiguousarray(image.lut[None])
    if image.corners is not None and layout != "paper":
        textures["mcdf_corners"] = np.ascontiguousarray(np.moveaxis(image.corners, 0, -1))
    return TextureSet(layout, textures, image.params, len(image.lut), image.outline_indices is not None,
                      layout == "paper" and image.corners is not None and image.outline_indices is None)


def unpack(textures: TextureSet, *, source_size: tuple[int, int] = (0, 0), info: dict | None = None) -> McdfImage:
    """The :class:`McdfImage` a texture set holds; ValueError if the textures are inconsistent."""
    layout, t = textures.layout, textures.textures
    required = [s.name for s in texture_specs(layout, has_outline=textures.has_outline)]
    missing = [name for name in required if name not in t]
    if missing:
        raise ValueError(f"{layout} layout: missing textures {', '.join(missing)}")
    fields = t["mcdf_fields"]
    if fields.ndim != 3 or fields.shape[2] != 4:
        raise ValueError(f"{layout} layout: mcdf_fields must have 4 channels, has shape {fields.shape}")
    h, w = fields.shape[:2]
    for name in required:
        if name != "mcdf_lut" and t[name].shape[:2] != (h, w):
            raise ValueError(f"{layout} layout: {name} is {t[name].shape[1]}x{t[name].shape[0]}, "
                             f"mcdf_fields {w}x{h}")
    n = textures.lut_size
    outline = outline_index = None
    if layout == "paper":
        packed = t["mcdf_outline"]
        quarter = paper_lut_quarter(w, h)
        if not 1 <= n <= quarter:
            raise ValueError(f"paper layout: a CLUT of {n} colours does not fit {w}x{h} texels")
        flat = packed[..., 1].reshape(-1)
        lut = np.stack([flat[c * quarter : c * quarter + n] for c in range(4)], -1)
        indices = np.moveaxis(t["mcdf_indices"], -1, 0)
        outline, outline_index = packed[..., 0], packed[..., 2]
        if textures.corners_in_outline:
            outline_index = np.zeros((h, w), np.uint8)
    else:
        lut_texture = t["mcdf_lut"]
        if lut_texture.shape[:2] != (1, n) or lut_texture.shape[2:] != (4,):
            raise ValueError(f"{layout} layout: mcdf_lut must be {n}x1 RGBA, is {lut_texture.shape}")
        lut = lut_texture[0]
        if layout == "separate":
            indices = np.moveaxis(t["mcdf_indices"], -1, 0)
            if textures.has_outline:
                pair = t["mcdf_outline"]
                outline = pair[..., 0]
                outline_index = pair[..., 1] // (257 if pair.dtype == np.uint16 else 1)
        else:
            packed = t["mcdf_outline"]
            indices = np.stack([packed[..., 1] & 15, packed[..., 1] >> 4, packed[..., 2] & 15, packed[..., 2] >> 4])
            outline, outline_index = packed[..., 0], packed[..., 3]
    image = McdfImage(
        region_fields=np.ascontiguousarray(np.moveaxis(fields, -1, 0)),
        region_indices=np.ascontiguousarray(indices, np.uint8),
        lut=np.ascontiguousarray(lut, np.uint8),
        params=textures.params,
        outline=np.ascontiguousarray(outline) if textures.has_outline else None,
        outline_indices=(np.ascontiguousarray(outline_index, np.uint8)
                         if textures.has_outline and textures.outline_from_lut else None),
        source_size=source_size,
        info=dict(info or {}),
        corners=(np.ascontiguousarray(np.moveaxis(t["mcdf_outline"][..., 2:], -1, 0), np.uint8)
                 if layout == "paper" and textures.corners_in_outline
                 else np.ascontiguousarray(np.moveaxis(t["mcdf_corners"], -1, 0), np.uint8)
                 if "mcdf_corners" in t else None),
    )
    image.validate()
    return image
