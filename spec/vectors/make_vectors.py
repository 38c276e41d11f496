"""Build the ``.mcdf`` v1 conformance vectors (``spec/mcdf-v1.md#conformance-vectors``).

Usage::

    python spec/vectors/make_vectors.py [OUTPUT_DIR]
    python spec/vectors/make_vectors.py --renders [FOLDER]   # only re-render the expected PNGs

``OUTPUT_DIR`` defaults to the folder holding this script. For every valid vector
``NAME`` it writes ``NAME.mcdf``, its expected render ``NAME.png`` (made by the CPU
reference renderer) and ``NAME.json`` (the render settings and the facts a reader must
find in the file). For every file a reader must reject it writes ``invalid-NAME.mcdf``
and ``invalid-NAME.txt`` (one line: why it must be rejected).

The sprites are drawn with numpy (hard-edged, no antialiasing) and encoded with
``mcdf.encode``; the ``iNFO`` chunk is replaced by a fixed one, so the files do not
change with the package version. Running the script twice gives byte-identical
``.mcdf`` files. Files that a careful reader must handle but the writer never produces
(chunk order, unknown chunks, a higher minor version) are built by rewriting chunks.
"""

from __future__ import annotations

import json
import struct
import sys
import zlib
from pathlib import Path

import numpy as np
from PIL import Image

import mcdf
from mcdf.formats.mcdf_container import decode_bytes, encode_bytes

SIGNATURE = b"\x8dMCDF\r\n\x1a\n"
SEMANTICS = {1: "outline", 2: "region-field", 3: "region-index"}
SAMPLE_TYPES = {1: "u8", 2: "u16"}
ENCODINGS = {0: "raw", 1: "zlib"}
FILTERS = {0: "none", 1: "sub"}

WHITE = (255, 255, 255, 255)
BLACK = (0, 0, 0, 255)
CLEAR = (0, 0, 0, 0)


# --------------------------------------------------------------------------- chunks
# Written from the spec, not taken from the module, so the vectors cross-check it.


def chunk(chunk_type: bytes, data: bytes) -> bytes:
    """``u32 length | type | data | u32 CRC-32(type + data)``, little-endian (spec #file-structure)."""
    return struct.pack("<I", len(data)) + chunk_type + data + struct.pack("<I", zlib.crc32(chunk_type + data))


def split_chunks(data: bytes) -> list[tuple[bytes, bytes]]:
    """The (type, data) chunks of a well-formed file."""
    assert data[:9] == SIGNATURE
    pos, out = 9, []
    while pos < len(data):
        (length,) = struct.unpack_from("<I", data, pos)
        out.append((data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + length]))
        pos += 12 + length
    return out


def join_chunks(chunks: list[tuple[bytes, bytes]]) -> bytes:
    return SIGNATURE + b"".join(chunk(t, d) for t, d in chunks)


def describe_chunks(data: bytes) -> tuple[list[str], list[dict]]:
    """Chunk types in file order, and each CHAN chunk's header fields."""
    types, channels = [], []
    for chunk_type, body in split_chunks(data):
        types.append(chunk_type.decode("ascii"))
        if chunk_type == b"CHAN":
            semantic, slot, sample_type, encoding, filt = body[:5]
            channels.append(
                {
                    "semantic": SEMANTICS[semantic],
                    "slot": slot,
                    "sample_type": SAMPLE_TYPES[sample_type],
                    "encoding": ENCODINGS[encoding],
                    "filter": FILTERS[filt],
                }
            )
    return types, channels


# --------------------------------------------------------------------------- sprites


def canvas(size: int, colour) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An RGBA canvas filled with ``colour`` and the x, y coordinates of its pixel centres."""
    rgba = np.empty((size, size, 4), np.uint8)
    rgba[...] = colour
    y, x = np.mgrid[0:size, 0:size] + 0.5
    return rgba, x, y


def two_colour_disc() -> np.ndarray:
    """A disc, left half red, right half yellow, with a black ring, on white."""
    rgba, x, y = canvas(192, WHITE)
    r = np.hypot(x - 96, y - 96)
    rgba[(r < 70) & (x < 96)] = (220, 40, 40, 255)
    rgba[(r < 70) & (x >= 96)] = (250, 200, 30, 255)
    rgba[(r >= 62) & (r < 70)] = BLACK
    return rgba


def pinwheel() -> np.ndarray:
    """Four blades meeting at the centre, filling the square: needs all four region IDs."""
    rgba, x, y = canvas(192, WHITE)
    angle = (np.degrees(np.arctan2(y - 96, x - 96)) + 30.0 + 20.0 * np.hypot(x - 96, y - 96) / 96) % 360.0
    colours = [(230, 60, 60, 255), (60, 170, 75, 255), (60, 100, 230, 255), (240, 200, 40, 255)]
    for k, colour in enumerate(colours):
        rgba[(angle >= 90 * k) & (angle < 90 * (k + 1))] = colour
    return rgba


def transparent_sprite() -> np.ndarray:
    """A green ellipse with a black outline and a white eye, on a transparent background."""
    rgba, x, y = canvas(192, CLEAR)
    e = np.hypot((x - 96) / 80, (y - 100) / 56)
    rgba[e < 1.0] = BLACK
    rgba[e < 0.88] = (90, 190, 80, 255)
    eye = np.hypot(x - 120, y - 86)
    rgba[eye < 14] = BLACK
    rgba[eye < 10] = WHITE
    return rgba


def rounded_square() -> np.ndarray:
    """A blue rounded square with a thick black outline and a thin black bar, on white."""
    rgba, x, y = canvas(192, WHITE)
    dx = np.maximum(np.abs(x - 96) - 50, 0)
    dy = np.maximum(np.abs(y - 96) - 50, 0)
    d = np.hypot(dx, dy)
    rgba[d < 24] = BLACK
    rgba[d < 14] = (40, 90, 220, 255)
    rgba[(np.abs(y - 96) < 3) & (np.abs(x - 96) < 40)] = BLACK
    return rgba


def line_drawing() -> np.ndarray:
    """Black strokes of three thicknesses on white: a ring, a bar and a diagonal."""
    rgba, x, y = canvas(144, WHITE)
    r = np.hypot(x - 72, y - 72)
    rgba[np.abs(r - 50) < 5] = BLACK
    rgba[(np.abs(y - 72) < 2) & (np.abs(x - 72) < 40)] = BLACK
    rgba[(np.abs((x - 72) - (y - 72)) < 3) & (r < 36) & (y < 64)] = BLACK
    return rgba


def two_inks() -> np.ndarray:
    """A yellow disc ringed in black on the left and in dark brown on the right, on white."""
    rgba, x, y = canvas(192, WHITE)
    r = np.hypot(x - 96, y - 96)
    rgba[r < 70] = (250, 200, 30, 255)
    rgba[(r >= 60) & (r < 70) & (x < 96)] = BLACK
    rgba[(r >= 60) & (r < 70) & (x >= 96)] = (60, 25, 5, 255)
    return rgba


def relsdf3_strokes() -> np.ndarray:
    """A thick black ring and a bar, and a black stroke one texel wide (4 px at 4 px per texel)
    at a sub-texel offset, on a light blue fill and white: what RelSDF 3 (metric 5) is for."""
    rgba, x, y = canvas(160, WHITE)
    r = np.hypot(x - 62, y - 70)
    rgba[r < 40] = (150, 200, 240, 255)
    rgba[np.abs(r - 40) < 7] = BLACK  # a 14 px (3.5 texel) ring
    rgba[(np.abs(y - 135.5) < 6) & (x > 20) & (x < 140)] = BLACK  # a 12 px bar
    # a one-texel (4 px) slanted stroke, centred between pixel rows: 1.4 texels off the texel grid
    u = (x - 122.7) * 0.96 + (y - 70) * 0.28
    rgba[(np.abs(u) < 2) & (np.abs(y - 70) < 50)] = BLACK
    return rgba


def relsdf3_saturated_file() -> bytes:
    """The RelSDF 3 strokes at 40 texels with hand-set outline samples: a texel of 255 (f / w at
    the clamp, R) beside a line's centre texels, so its square, R^2, meets values below 1 in the
    bicubic sums."""
    image = decode_bytes(encoded("relsdf3-saturated", relsdf3_strokes(), size=40, outline_metric="relsdf3"))
    outline = image.outline.copy()
    row = outline[17]
    centre = int(np.argmin(row[26:])) + 26  # the thin stroke's centre texel in row 17
    outline[16:19, centre + 1] = 255  # three texels right beside it saturated
    image.outline = outline
    image.info = {"generator": "spec/vectors/make_vectors.py", "vector": "relsdf3-saturated"}
    return encode_bytes(image)


def tiny_sprite() -> np.ndarray:
    """A small red square with a black border on white: the base of the invalid files."""
    rgba, x, y = canvas(32, WHITE)
    rgba[(np.abs(x - 16) < 10) & (np.abs(y - 16) < 10)] = BLACK
    rgba[(np.abs(x - 16) < 7) & (np.abs(y - 16) < 7)] = (220, 40, 40, 255)
    return rgba


def ties_file() -> bytes:
    """Hand-made u8 fields whose bilinear numerators tie exactly (spec #render-shading), outline metric none."""
    from mcdf.model import McdfImage, RenderParameters

    n = 8
    y, x = np.mgrid[0:n, 0:n]
    levels = np.array([0, 64, 128, 192, 255], np.uint8)
    a = levels[(x + 2 * y) % 5]
    b = levels[(3 * x + y) % 5]
    # F3 mirrors F1 top to bottom and F4 mirrors F2 left to right: mirrored taps meet in ties of
    # the first and the second place, with either slot order
    fields = np.stack([a, b, a[::-1], b[:, ::-1]])
    fields[:, :2, :2] = 128  # all four equal
    fields[:, 6:, 6:] = 0  # all four 0
    fields[0, 6:, :2] = 200  # the second place tied three ways, and every fwidth 0
    fields[1:, 6:, :2] = 90
    lut = np.array([[230, 40, 40, 255], [40, 200, 60, 255], [40, 60, 220, 255], [240, 220, 40, 255],
                    [255, 0, 255, 0], [0, 255, 0, 1]], np.uint8)
    indices = np.stack([(x + y) % 4, (x * y + 1) % 6, (2 * x + 3) % 6, np.full((n, n), 4)]).astype(np.uint8)
    # alpha 0 (with a colour) against alpha 1: mixed, alpha rounds to 0 on one side
    indices[:, 4:, :4] = np.array([4, 5, 4, 5], np.uint8)[:, None, None]
    image = McdfImage(region_fields=fields, region_indices=indices, lut=lut,
                      params=RenderParameters(outline_metric="none"), source_size=(n, n),
                      info={"generator": "spec/vectors/make_vectors.py", "vector": "ties"})
    return encode_bytes(image)


def _box_reduced(big: np.ndarray, ss: int) -> np.ndarray:
    """``big`` (straight-alpha RGBA8) averaged over ``ss`` x ``ss`` squares, premultiplied, back to straight RGBA8."""
    premultiplied = big.astype(np.float64)
    premultiplied[..., :3] *= premultiplied[..., 3:] / 255.0
    h, w = big.shape[0] // ss, big.shape[1] // ss
    small = premultiplied.reshape(h, ss, w, ss, 4).mean(axis=(1, 3))
    alpha = small[..., 3:]
    rgb = np.divide(small[..., :3] * 255.0, alpha, out=np.zeros_like(small[..., :3]), where=alpha > 0)
    return np.clip(np.round(np.concatenate([rgb, alpha], -1)), 0, 255).astype(np.uint8)


def _star(centre, radii: np.ndarray) -> np.ndarray:
    """The ten vertices of a five-pointed star (tips up first) at ``radii`` (tip, notch, ...) from ``centre``."""
    angles = np.radians(-90 + 36 * np.arange(10))
    return np.stack([centre[0] + radii * np.cos(angles), centre[1] + radii * np.sin(angles)], -1)


def corner_sprite(size: int = 128) -> np.ndarray:
    """A five-pointed star and a chevron on a transparent background, antialiased (4x4 supersampled)."""
    import cv2

    ss = 4
    big = np.zeros((size * ss, size * ss, 4), np.uint8)
    star = _star((0.36 * size, 0.38 * size), np.where(np.arange(10) % 2 == 0, 0.30, 0.12) * size)
    chevron = np.array([[0.55, 0.55], [0.75, 0.75], [0.95, 0.55], [0.95, 0.70], [0.75, 0.90], [0.55, 0.70]]) * size
    for points, colour in ((star, (245, 197, 24, 255)), (chevron, (124, 58, 237, 255))):
        cv2.fillPoly(big, [np.round(points * ss * 16).astype(np.int32)], colour, lineType=cv2.LINE_8, shift=4)
    return _box_reduced(big, ss)


def corners_file() -> bytes:
    """The corner sprite encoded with corner channels (a cRNR chunk, version 1.5)."""
    from mcdf.plugins.corners import polygon_corners

    image = mcdf.encode(corner_sprite(), size=32, outline_metric="none", cutoff=0.5, corners=polygon_corners)
    assert image.corners is not None
    image.info = {"generator": "spec/vectors/make_vectors.py", "vector": "corners"}
    return encode_bytes(image)


def stroke_corner_sprite(size: int = 160) -> np.ndarray:
    """A yellow five-pointed star with a black mitred stroke on a transparent background (4x4 supersampled)."""
    import cv2

    ss = 4
    big = np.zeros((size * ss, size * ss, 4), np.uint8)
    radii = np.where(np.arange(10) % 2 == 0, 0.40, 0.18) * size
    star = _star((0.5 * size, 0.53 * size), radii)
    inner = _star((0.5 * size, 0.53 * size), 0.55 * radii)
    cv2.fillPoly(big, [np.round(star * ss * 16).astype(np.int32)], (0, 0, 0, 255), lineType=cv2.LINE_8, shift=4)
    cv2.fillPoly(big, [np.round(inner * ss * 16).astype(np.int32)], (245, 197, 24, 255), lineType=cv2.LINE_8, shift=4)
    return _box_reduced(big, ss)


def stroke_corners_file() -> bytes:
    """The stroked star, RelSDF 3, with corner channels in an sCRN chunk (version 1.7): outline corners."""
    from mcdf.plugins.corners import outline_mode, polygon_corners

    image = mcdf.encode(stroke_corner_sprite(), size=40, cutoff=0.5, corners=polygon_corners)
    assert image.params.outline_metric == "relsdf3" and image.corners is not None
    stroke = outline_mode(image.outline)
    assert ((image.corners[0] != 255) | (image.corners[1] != 0))[stroke].any(), "no outline corner texels"
    image.info = {"generator": "spec/vectors/make_vectors.py", "vector": "stroke-corners"}
    return encode_bytes(image)


def runner_up_file() -> bytes:
    """Hand-made u8 fields where the runner-up slot changes inside a fill (spec #render-shading), metric none.

    A red band (slot 2) runs diagonally between a grey region (slot 1) above-left and a white one
    (slot 3) below-right, with a small blue disc (slot 4) on the band's edge: inside the red, on the
    band's centre line, the second largest field changes from slot 1 to slot 3, on either side of
    slot 2. A ramp taken from the selected difference (version 1.3's ``S = +-G``) jumps there and
    dots the line with grey and white; the ramp of the fields' own derivatives draws flat red.
    """
    from mcdf.model import McdfImage, RenderParameters

    n, spread = 16, 4.0
    y, x = np.mgrid[0:n, 0:n] + 0.5
    along = (x + y) / np.sqrt(2.0)  # texels across the diagonal band
    band = (along - 11.0, 18.0 - along)  # the band's two edges: inside where both are positive
    d_red = np.minimum(*band)
    disc = 2.5 - np.hypot(x - 10.5, y - 4.0)
    d = np.stack([-band[0], np.minimum(d_red, -disc), -band[1], disc])
    d[0] = np.minimum(d[0], -disc)
    fields = np.clip(np.round((0.5 + d / (2 * spread)) * 255), 0, 255).astype(np.uint8)
    lut = np.array([[128, 128, 128, 255], [220, 30, 30, 255], [255, 255, 255, 255], [30, 60, 220, 255]], np.uint8)
    indices = np.broadcast_to(np.arange(4, dtype=np.uint8)[:, None, None], (4, n, n)).copy()
    image = McdfImage(region_fields=fields, region_indices=indices, lut=lut,
                      params=RenderParameters(outline_metric="none", region_spread=spread), source_size=(n, n),
                      info={"generator": "spec/vectors/make_vectors.py", "vector": "runner-up"})
    return encode_bytes(image)


# --------------------------------------------------------------------------- vectors


def encoded(name: str, rgba: np.ndarray, *, compress: bool = True, **options) -> bytes:
    options.setdefault("cutoff", 0.5)  # a fixed default cutoff keeps PARM (and Appendix B) stable
    image = mcdf.encode(rgba, **options)
    image.info = {"generator": "spec/vectors/make_vectors.py", "vector": name}
    return encode_bytes(image, compress=compress)


def sprite_sheet() -> bytes:
    """Two sprites packed by ``mcdf.make_atlas`` into one sheet with a frame table (fRMS, version 1.2)."""
    from mcdf.atlas import make_atlas

    sheet = make_atlas([("disc", two_colour_disc()), ("square", rounded_square())], size=32, padding=2, cutoff=0.5,
                       outline_metric="relsdf1")
    sheet.info = {"generator": "spec/vectors/make_vectors.py", "vector": "frames"}
    return encode_bytes(sheet)


def frms(frames, padding: int) -> bytes:
    """fRMS data (spec #chunk-frms), written from the spec: count, padding, then per frame
    x, y, width, height, source width, source height (u32), cutoff (f32), name length (u16), name."""
    out = struct.pack("<HH", len(frames), padding)
    for name, x, y, w, h in frames:
        raw = name.encode()
        out += struct.pack("<IIIIIIfH", x, y, w, h, 0, 0, 0.5, len(raw)) + raw
    return out


def tolerant_reader_file(base: bytes) -> bytes:
    """The transparent sprite, rewritten into a layout the reference writer never produces but a reader must accept.

    HEAD says version 1.3; iNFO comes first and CLUT before PARM; an unknown public
    ancillary chunk (``tEST``) and a private ancillary chunk (``prIV``) are present;
    the CHAN chunks are in reverse order; region index 1 uses the sub filter and the raw
    encoding; reserved bytes stay zero.
    """
    chunks = dict.fromkeys([b"HEAD", b"PARM", b"CLUT", b"iNFO", b"DONE"])
    chans = []
    for chunk_type, body in split_chunks(base):
        if chunk_type == b"CHAN":
            chans.append(body)
        else:
            chunks[chunk_type] = body
    head = bytearray(chunks[b"HEAD"])
    head[1] = 3  # minor version
    width, height = struct.unpack_from("<II", head, 4)
    for i, body in enumerate(chans):
        if body[0] == 3 and body[1] == 1:  # region index 1: sub filter, raw
            samples = np.frombuffer(zlib.decompress(body[8:]), np.uint8).reshape(height, width)
            filtered = samples.copy()
            filtered[:, 1:] = samples[:, 1:] - samples[:, :-1]  # modulo 256
            chans[i] = bytes([3, 1, 1, 0, 1, 0, 0, 0]) + filtered.tobytes()
    info = json.dumps({"generator": "spec/vectors/make_vectors.py", "vector": "tolerant-reader"}).encode()
    layout = [(b"HEAD", bytes(head)), (b"iNFO", info), (b"CLUT", chunks[b"CLUT"]),
              (b"tEST", b"unknown public ancillary chunk: skip me"), (b"PARM", chunks[b"PARM"])]
    layout += [(b"CHAN", body) for body in reversed(chans)]
    layout += [(b"prIV", bytes(range(16))), (b"DONE", b"")]
    return join_chunks(layout)


VALID = [
    # name, description, builder, render settings
    (
        "disc",
        "Two-colour disc with a black RelSDF outline, 8-bit, zlib; rendered at 2x.",
        lambda: encoded("disc", two_colour_disc(), size=64, outline_metric="relsdf1"),
        {"width": 128, "height": 128, "cutoff": None, "background": None},
    ),
    (
        "pinwheel",
        "Four curved blades meeting at the centre (all four region IDs), outline metric 'none'; "
        "stretched to 2.5x across and 2x down.",
        lambda: encoded("pinwheel", pinwheel(), size=64, outline_metric="none"),
        {"width": 160, "height": 128, "cutoff": None, "background": None},
    ),
    (
        "transparent",
        "Sprite on a transparent background (LUT entry with alpha 0) with outline; kept transparent; 4x.",
        lambda: encoded("transparent", transparent_sprite(), size=48, outline_metric="relsdf1"),
        {"width": 192, "height": 192, "cutoff": None, "background": None},
    ),
    (
        "sdf-u16",
        "SDF outline metric and 16-bit samples; rendered at 2x with a thinner cutoff.",
        lambda: encoded("sdf-u16", rounded_square(), size=64, outline_metric="sdf", bits=16),
        {"width": 128, "height": 128, "cutoff": 0.55, "background": None},
    ),
    (
        "df-raw",
        "DF outline metric, uncompressed (raw) channels; composited over white at 2x, cutoff 0.75.",
        lambda: encoded("df-raw", line_drawing(), size=48, outline_metric="df", compress=False),
        {"width": 96, "height": 96, "cutoff": 0.75, "background": [255, 255, 255, 255]},
    ),
    (
        "outline-colours",
        "Outlines of two colours from the CLUT, black and dark brown (an oIDX chunk, version 1.1); "
        "rendered at 2x over white.",
        lambda: encoded("outline-colours", two_inks(), size=64, outline_metric="relsdf1"),
        {"width": 128, "height": 128, "cutoff": None, "background": [255, 255, 255, 255]},
    ),
    (
        "ties",
        "Hand-made 8-bit fields whose bilinear numerators tie exactly: all four equal, the first place "
        "tied, the second place tied two and three ways on either side of the first, no change of the fields over a pixel (fwidth = 0), and "
        "a colourful alpha-0 CLUT entry against an alpha-1 one (pixels whose alpha rounds to 0 are "
        "(0, 0, 0, 0)); stretched to 2.5x, off the 1/256-texel grid.",
        ties_file,
        {"width": 20, "height": 20, "cutoff": None, "background": None},
    ),
    (
        "runner-up",
        "Hand-made 8-bit fields: a red diagonal band (slot 2) between grey (slot 1) and white (slot 3) "
        "regions and a blue disc (slot 4): inside the band the runner-up slot changes from 1 to 3; "
        "rendered at 8x, where the ramp must stay one pixel wide and the band's centre flat red.",
        runner_up_file,
        {"width": 128, "height": 128, "cutoff": None, "background": None},
    ),
    (
        "corners",
        "A five-pointed star and a chevron on a transparent background, 32 texels, with corner channels "
        "(a cRNR chunk, version 1.5): pseudo-distances to the edges at each sharp corner, neutral elsewhere; "
        "rendered at 8x, where the tips are sharp.",
        corners_file,
        {"width": 256, "height": 256, "cutoff": None, "background": None},
    ),
    (
        "stroke-corners",
        "A yellow five-pointed star with a thick black mitred stroke, 40 texels, RelSDF 3, with corner "
        "channels in an sCRN chunk (version 1.7): in outline mode (outline samples below 255) they hold "
        "the relative distances of the stroke's edges at its outer and inner corners; rendered at 8x, "
        "where the stroke's tips are sharp.",
        stroke_corners_file,
        {"width": 320, "height": 320, "cutoff": None, "background": None},
    ),
    (
        "tolerant-reader",
        "The transparent sprite with version 1.3, iNFO first, CLUT before PARM, unknown public "
        "and private ancillary chunks, CHAN chunks reversed, a sub-filtered raw index channel; "
        "composited over a translucent blue at 2x, cutoff 0.6.",
        lambda: tolerant_reader_file(encoded("transparent", transparent_sprite(), size=48, outline_metric="relsdf1")),
        {"width": 96, "height": 96, "cutoff": 0.6, "background": [40, 60, 200, 128]},
    ),
    *[
        (
            f"relsdf3-{label}",
            "Outline metric 5, RelSDF 3 (version 1.6): a thick ring and bar and a stroke one texel wide at a "
            f"sub-texel offset, 40 texels; rendered at 2.7x over white at cutoff {cutoff}, where eq. 2 scales "
            "every line by the same factor.",
            lambda: encoded("relsdf3", relsdf3_strokes(), size=40, outline_metric="relsdf3"),
            {"width": 108, "height": 108, "cutoff": cutoff, "background": [255, 255, 255, 255]},
        )
        for label, cutoff in (("c35", 0.35), ("c50", 0.5), ("c65", 0.65))
    ],
    (
        "relsdf3-saturated",
        "Outline metric 5 with three hand-set samples of 255 (f / w = R) right beside the one-texel stroke's "
        "centre texels; rendered at 2.7x, transparent.",
        relsdf3_saturated_file,
        {"width": 108, "height": 108, "cutoff": None, "background": None},
    ),
    (
        "relsdf3-u16",
        "Outline metric 5 with 16-bit samples; rendered at 3.3x over white at cutoff 0.42.",
        lambda: encoded("relsdf3-u16", relsdf3_strokes(), size=40, outline_metric="relsdf3", bits=16),
        {"width": 132, "height": 132, "cutoff": 0.42, "background": [255, 255, 255, 255]},
    ),
    (
        "frames",
        "A sprite sheet (version 1.2): the disc and the rounded square at 32 texels, packed with 2 texels "
        "of padding that repeat each frame's edge, one merged CLUT, and a frame table (fRMS); the whole "
        "sheet rendered at 2x.",
        sprite_sheet,
        {"width": 72, "height": 144, "cutoff": None, "background": None},
    ),
]


def _head_with(chunks, **fields):
    """Rewrite HEAD fields: major, minor, width, height."""
    out = []
    for chunk_type, body in chunks:
        if chunk_type == b"HEAD":
            major, minor, flags, w, h, sw, sh = struct.unpack("<BBHIIII", body)
            major = fields.get("major", major)
            w, h = fields.get("width", w), fields.get("height", h)
            body = struct.pack("<BBHIIII", major, minor, flags, w, h, sw, sh)
        out.append((chunk_type, body))
    return out


def _replace_chan(chunks, semantic, slot, body):
    return [(t, body if t == b"CHAN" and d[0] == semantic and d[1] == slot else d) for t, d in chunks]


def invalid_files(base: bytes) -> list[tuple[str, str, bytes]]:
    """(name, reason, bytes): each has exactly one defect a reader MUST reject."""
    chunks = split_chunks(base)
    types = [t for t, _ in chunks]
    _, _, _, w, h, _, _ = struct.unpack("<BBHIIII", chunks[0][1])
    out = []

    out.append(("bad-signature", "the signature's first byte is 0x89 (PNG's), not 0x8D", b"\x89" + base[1:]))

    last_chan = max(i for i, t in enumerate(types) if t == b"CHAN")
    cut = len(join_chunks(chunks[:last_chan])) + 12 + len(chunks[last_chan][1]) // 2
    out.append(("truncated", "the file ends in the middle of the last CHAN chunk", base[:cut]))

    data = bytearray(base)
    parm_at = len(join_chunks(chunks[:1]))
    data[parm_at + 8 + 8] ^= 0x01  # a bit of relsdf_rate; the CRC no longer matches
    out.append(("bad-crc", "one bit of the PARM chunk's data is flipped, so its CRC-32 does not match", bytes(data)))

    out.append(
        (
            "unknown-critical",
            "holds an unknown critical chunk XTRA (upper-case first letter)",
            join_chunks(chunks[:-1] + [(b"XTRA", b"must not be skipped")] + chunks[-1:]),
        )
    )
    out.append(("zero-size", "HEAD gives a field width of 0", join_chunks(_head_with(chunks, width=0))))
    out.append(
        (
            "huge-size",
            "HEAD claims a 16384x16384 field: over MAX_PIXELS (and the channels do not match it)",
            join_chunks(_head_with(chunks, width=16384, height=16384)),
        )
    )
    out.append(("version-2", "HEAD gives major version 2", join_chunks(_head_with(chunks, major=2))))

    index = np.full((h, w), 200, np.uint8)  # the LUT holds far fewer colours
    body = bytes([3, 2, 1, 0, 0, 0, 0, 0]) + index.tobytes()
    out.append(
        ("index-past-lut", "region index channel 2 holds 200, past the end of the CLUT", join_chunks(_replace_chan(chunks, 3, 2, body)))
    )
    out.append(
        (
            "missing-channel",
            "the region index channel of slot 4 is missing",
            join_chunks([(t, d) for t, d in chunks if not (t == b"CHAN" and d[0] == 3 and d[1] == 4)]),
        )
    )
    bomb = bytes([2, 3, 1, 1, 0, 0, 0, 0]) + zlib.compress(bytes(1 << 20), 9)
    out.append(
        (
            "zlib-bomb",
            f"region field channel 3's zlib stream inflates to 1 MiB, not the {w * h} bytes a {w}x{h} field needs",
            join_chunks(_replace_chan(chunks, 2, 3, bomb)),
        )
    )
    none_parm = [(t, bytes([0]) + d[1:] if t == b"PARM" else d) for t, d in chunks]
    out.append(("outline-with-none", "PARM says outline metric 'none' but an outline channel is present", join_chunks(none_parm)))
    out.append(("trailing-data", "16 bytes follow the DONE chunk", base + bytes(16)))
    oidx = bytes([4, 0, 1, 0, 0, 0, 0, 0]) + np.full((h, w), 200, np.uint8).tobytes()
    out.append(("oidx-past-lut", "the oIDX chunk holds outline colour index 200, past the end of the CLUT (a reader "
                                 "that implements oIDX must reject it; a 1.0 reader skips the chunk)",
                join_chunks(chunks[:-1] + [(b"oIDX", oidx)] + chunks[-1:])))

    # fRMS (version 1.2): well formed but for one rule each
    def with_frames(frames, padding=0):
        return join_chunks(chunks[:-1] + [(b"fRMS", frms(frames, padding))] + chunks[-1:])

    out.append(("frames-overlap", "the fRMS chunk's two frames overlap (each 5x5 texels, at (0, 0) and (3, 3))",
                with_frames([("a", 0, 0, 5, 5), ("b", 3, 3, 5, 5)])))
    out.append(("frames-outside", f"the fRMS chunk's frame reaches column {w + 1}, past the {w}-texel-wide field",
                with_frames([("a", 2, 0, w, 4)])))
    out.append(("frames-padding-overlap", "the fRMS chunk's frames are 1 texel apart, but each has 1 texel of padding",
                with_frames([("a", 0, 0, 3, 3), ("b", 4, 0, 3, 3)], padding=1)))

    # a cRNR chunk (semantic 5, slot 0, u8, raw) one row short of its 2 h rows
    crnr = bytes([5, 0, 1, 0, 0, 0, 0, 0]) + bytes(w * (2 * h - 1))
    with_corners = chunks[:-1] + [(b"cRNR", crnr), chunks[-1]]
    out.append(("crnr-size", f"the cRNR chunk holds {2 * h - 1} rows of samples, two {w}x{h} channels need {2 * h}",
                join_chunks(with_corners)))
    # an sCRN chunk (1.7) in a file whose outline metric is not 5, and one beside a cRNR chunk
    good = bytes([5, 0, 1, 0, 0, 0, 0, 0]) + bytes(w * 2 * h)
    out.append(("scrn-metric", "an sCRN chunk (outline corners, version 1.7) in a file whose outline metric is "
                               "not 5 (RelSDF 3)",
                join_chunks(chunks[:-1] + [(b"sCRN", good), chunks[-1]])))
    return out


def lut_hex(lut: np.ndarray) -> list[str]:
    return ["#" + "".join(f"{c:02x}" for c in entry) for entry in lut.tolist()]


def facts(data: bytes) -> dict:
    """What a reader must find in the file (``mcdf inspect``-like)."""
    image = decode_bytes(data)
    major, minor = data[9 + 8], data[9 + 9]
    types, channels = describe_chunks(data)
    return {
        "version": f"{major}.{minor}",
        "width": image.width,
        "height": image.height,
        "source_size": list(image.source_size),
        "parameters": image.params.to_dict(),
        "lut": lut_hex(image.lut),
        "chunks": types,
        "channels": channels,
        "outline_colours": image.outline_colours().tolist(),
        "info": image.info,
        # only in a file with a frame table, so the vectors made before fRMS keep their bytes
        **({"frames": [f.to_dict() for f in image.frames], "frame_padding": image.frame_padding}
           if image.frames else {}),
    }


def main(out_dir: Path) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []

    def write(name: str, content: bytes) -> None:
        path = out_dir / name
        path.write_bytes(content)
        written.append(path)

    for name, description, build, settings in VALID:
        data = build()
        write(f"{name}.mcdf", data)
        image = decode_bytes(data, name=f"{name}.mcdf")
        bg = settings["background"]
        pixels = mcdf.render(
            image,
            width=settings["width"],
            height=settings["height"],
            cutoff=settings["cutoff"],
            background=None if bg is None else tuple(bg),
        )
        Image.fromarray(pixels, "RGBA").save(out_dir / f"{name}.png")
        written.append(out_dir / f"{name}.png")
        record = {
            "description": description,
            "file": f"{name}.mcdf",
            "facts": facts(data),
            "render": {"png": f"{name}.png", **settings},
        }
        write(f"{name}.json", (json.dumps(record, indent=2) + "\n").encode())

    base = encoded("tiny", tiny_sprite(), size=8, outline_metric="relsdf1")
    decode_bytes(base)  # the base itself is valid
    for name, reason, data in invalid_files(base):
        write(f"invalid-{name}.mcdf", data)
        write(f"invalid-{name}.txt", (reason + "\n").encode())
    return written


def renders(folder: Path) -> list[str]:
    """Re-render the expected PNG of every valid vector in ``folder`` from its ``.mcdf`` file as
    it is (the committed files are frozen: a fresh encode changes their bytes whenever an
    encoder stage changes), after a revision of the rendering rule; write the PNGs whose pixels
    change. Returns the names of those vectors."""
    changed = []
    for name, _, _, settings in VALID:
        image = decode_bytes((folder / f"{name}.mcdf").read_bytes(), name=f"{name}.mcdf")
        bg = settings["background"]
        pixels = mcdf.render(image, width=settings["width"], height=settings["height"], cutoff=settings["cutoff"],
                             background=None if bg is None else tuple(bg))
        with Image.open(folder / f"{name}.png") as png:
            same = np.array_equal(np.asarray(png.convert("RGBA")), pixels)
        if not same:
            Image.fromarray(pixels, "RGBA").save(folder / f"{name}.png")
            changed.append(name)
    return changed


if __name__ == "__main__":
    if sys.argv[1:2] == ["--renders"]:  # python make_vectors.py --renders [FOLDER]
        folder = Path(sys.argv[2]) if len(sys.argv) > 2 else Path(__file__).resolve().parent
        names = renders(folder)
        print(f"re-rendered {len(names)} expected PNGs in {folder}: {', '.join(names) or 'none'}")
        sys.exit(0)
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent
    paths = main(target)
    total = sum(p.stat().st_size for p in paths)
    print(f"wrote {len(paths)} files, {total} bytes, to {target}")
