"""Fuzzing the import readers (png-set sidecar and textures, KTX2, OpenEXR) and SVG structure.

Like ``test_fuzz_reader.py`` for ``.mcdf``: valid exports are mutated (the sidecar's JSON
values set to hostile ones, keys removed and added; texture and EXR files flipped,
truncated, extended; KTX2 header fields set to hostile values), and SVG documents are built
from hostile structure (deep nesting, huge sizes and transforms, filters, patterns,
references, embedded images declaring huge sizes, other encodings). Every case must:

- imports: read, and then validate and write as a ``.mcdf`` that reads the same, or raise
  :class:`mcdf.McdfFormatError` whose message is one line naming a path of the export;
- SVGs: render to an (H, W, 4) uint8 image no larger than the box, or raise
  :class:`mcdf.InputImageError` whose message is one line naming the SVG;

and nothing else (no other exception, no crash of the process: resvg runs in a child).

CI runs ``MCDF_FUZZ_IMPORT_CASES`` (default 150) cases per import format and
``MCDF_FUZZ_SVG_CASES`` (default 60) SVGs, derandomized (about 20 s together);
``MCDF_FUZZ_SEED`` picks another sequence. ``python benchmarks/fuzz.py --target imports
--cases 100000`` runs more.
"""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
import struct
import tempfile
import zlib
from collections import Counter
from functools import lru_cache
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, note, seed, settings
from hypothesis import strategies as st

import mcdf
from mcdf import testing
from mcdf.formats import mcdf_container as mc
from mcdf.plugins import sources

IMPORT_CASES = int(os.environ.get("MCDF_FUZZ_IMPORT_CASES", 150))
SVG_CASES = int(os.environ.get("MCDF_FUZZ_SVG_CASES", 60))
SEED = os.environ.get("MCDF_FUZZ_SEED")
#: Tallies for benchmarks/fuzz.py: per target, cases read / rejected, and the rejection messages.
TALLY: Counter = Counter()
REJECTIONS: Counter = Counter()


def _settings(cases):
    def apply(test):
        test = settings(max_examples=cases, deadline=None, derandomize=SEED is None, database=None,
                        suppress_health_check=list(HealthCheck), print_blob=True)(test)
        return seed(int(SEED))(test) if SEED is not None else test
    return apply


@lru_cache(maxsize=1)
def _work() -> Path:
    return Path(tempfile.mkdtemp(prefix="mcdf-fuzz-imports-"))


@lru_cache(maxsize=1)
def seed_image():
    return mcdf.encode(testing.smiley(32), size=8)


@lru_cache(maxsize=None)
def seed_export(fmt: str, layout: str | None) -> Path:
    path = _work() / f"seed-{fmt}-{layout}{'.exr' if fmt == 'exr' else ''}"
    mcdf.export_image(seed_image(), path, format=fmt, layout=layout)
    return path


HOSTILE_JSON = ([], {}, None, "", "x" * 300, -1, 0, 1, 7, 255, 256, 16385, 2 ** 31, 2 ** 64, 1e308, -1e308, 0.5,
                True, False, [0] * 5, [[[[[]]]]], {"a": 1}, "RGBA8", "R16", "nearest", "linear", "paper", "\ud800")


def _paths(obj, prefix=()):
    """Every key path in a JSON value."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield (*prefix, k)
            yield from _paths(v, (*prefix, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield (*prefix, i)
            yield from _paths(v, (*prefix, i))


@st.composite
def json_mutation(draw, obj) -> str:
    """Mutate a JSON object in place: a value set to a hostile one, a key removed or added."""
    paths = list(_paths(obj))
    path = draw(st.sampled_from(paths))
    parent = obj
    for key in path[:-1]:
        parent = parent[key]
    kind = draw(st.sampled_from(("set", "set", "set", "remove", "add")))
    if kind == "remove" and isinstance(parent, dict):
        del parent[path[-1]]
        return f"remove {path}"
    if kind == "add" and isinstance(parent, dict):
        parent["extra"] = draw(st.sampled_from(HOSTILE_JSON))
        return f"add 'extra' beside {path}"
    value = draw(st.sampled_from(HOSTILE_JSON))
    parent[path[-1]] = value
    return f"set {path} to {value!r:.40}"


@st.composite
def byte_edit(draw, raw: bytes) -> tuple[bytes, str]:
    kind = draw(st.sampled_from(("flip", "set", "insert", "delete", "truncate", "extend")))
    n = len(raw)
    pos = draw(st.integers(0, max(n - 1, 0)))
    if kind == "flip" and n:
        bit = draw(st.integers(0, 7))
        return raw[:pos] + bytes([raw[pos] ^ (1 << bit)]) + raw[pos + 1:], f"flip byte {pos} bit {bit}"
    if kind == "set" and n:
        value = draw(st.sampled_from((0, 1, 0x7F, 0x80, 0xFF)))
        return raw[:pos] + bytes([value]) + raw[pos + 1:], f"set byte {pos} to {value}"
    if kind == "insert":
        extra = draw(st.binary(min_size=1, max_size=16))
        return raw[:pos] + extra + raw[pos:], f"insert {len(extra)} bytes at {pos}"
    if kind == "delete" and n:
        k = draw(st.integers(1, 16))
        return raw[:pos] + raw[pos + k:], f"delete {k} bytes at {pos}"
    if kind == "truncate":
        return raw[:pos], f"truncate to {pos}"
    return raw + draw(st.binary(min_size=1, max_size=32)), "append"


def check_import(path: Path, where: Path) -> str:
    """Import ``path``; 'read' (the image is sound and round-trips) or 'rejected' (one line), else raise."""
    try:
        image = mcdf.import_image(path)
    except mcdf.McdfFormatError as exc:
        message = str(exc)
        assert "\n" not in message and message.startswith(str(where)), message
        REJECTIONS[re.sub(r"\d+", "N", message[len(str(where)):])[:70]] += 1
        return "rejected"
    image.validate()
    again = mc.decode_bytes(mc.encode_bytes(image), name="again")
    np.testing.assert_array_equal(again.region_fields, image.region_fields)
    assert again.params == image.params and again.info == image.info
    return "read"


def _case_folder(name: str) -> Path:
    folder = _work() / name
    if folder.exists():
        shutil.rmtree(folder) if folder.is_dir() else folder.unlink()
    return folder


@_settings(IMPORT_CASES)
@given(st.data())
def test_hostile_png_sets_and_ktx2_folders_import_or_raise_one_line(data):
    fmt = data.draw(st.sampled_from(("png-set", "ktx2")))
    layout = data.draw(st.sampled_from(("separate", "paper", "packed")))
    folder = _case_folder("case")
    shutil.copytree(seed_export(fmt, layout), folder)
    steps = [f"{fmt} {layout}"]
    for _ in range(data.draw(st.integers(1, 3))):
        target = data.draw(st.sampled_from(("sidecar", "sidecar", "texture", "ktx2_field")))
        if target == "sidecar":
            sidecar = json.loads((folder / "mcdf.json").read_text())
            steps.append(data.draw(json_mutation(sidecar)))
            try:
                text = json.dumps(sidecar)
            except (ValueError, TypeError):
                text = json.dumps(sidecar, ensure_ascii=False).encode("utf-8", "surrogatepass").decode("utf-8", "replace")
            (folder / "mcdf.json").write_text(text)
            continue
        textures = sorted(p for p in folder.iterdir() if p.name.startswith("mcdf_"))
        texture = data.draw(st.sampled_from(textures))
        raw = texture.read_bytes()
        if target == "ktx2_field" and fmt == "ktx2" and len(raw) >= 104:
            offset = data.draw(st.sampled_from(range(12, 104, 4)))
            value = data.draw(st.sampled_from((0, 1, 2, 8, 9, 37, 91, 16384, 16385, 1 << 31, (1 << 32) - 1)))
            raw = raw[:offset] + struct.pack("<I", value) + raw[offset + 4:]
            steps.append(f"{texture.name}: u32 at {offset} = {value}")
        else:
            raw, what = data.draw(byte_edit(raw))
            steps.append(f"{texture.name}: {what}")
        texture.write_bytes(raw)
    note("; ".join(steps))
    TALLY[f"{fmt} " + check_import(folder, folder)] += 1


def _exr_with_meta(meta: dict, path: Path) -> None:
    """An EXR of the seed image's channels with the ``mcdf`` attribute ``meta`` (any JSON)."""
    import OpenEXR

    from mcdf.formats import openexr

    image = seed_image()
    channels = {n: (image.region_fields[k].astype(np.float64) / 255).astype(np.float32)
                for k, n in enumerate(openexr.FIELD_CHANNELS)}
    channels.update({n: image.region_indices[k].astype(np.uint32) for k, n in enumerate(openexr.INDEX_CHANNELS)})
    channels[openexr.OUTLINE_CHANNEL] = (image.outline.astype(np.float64) / 255).astype(np.float32)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
              openexr.ATTRIBUTE: json.dumps(meta, ensure_ascii=False).encode("utf-8", "replace").decode()}
    with OpenEXR.File(header, channels) as exr:
        exr.write(str(path))


@_settings(IMPORT_CASES)
@given(st.data())
def test_hostile_exr_files_import_or_raise_one_line(data):
    path = _case_folder("case.exr")
    if data.draw(st.booleans()):
        import OpenEXR

        with OpenEXR.File(str(seed_export("exr", None)), header_only=True) as exr:
            meta = json.loads(exr.header()["mcdf"])
        step = data.draw(json_mutation(meta))
        _exr_with_meta(meta, path)
    else:
        raw = seed_export("exr", None).read_bytes()
        for _ in range(data.draw(st.integers(1, 2))):
            raw, step = data.draw(byte_edit(raw))
        path.write_bytes(raw)
    note(step)
    TALLY["exr " + check_import(path, path)] += 1


# --------------------------------------------------------------------------- SVG structure


def _png_header(width: int, height: int) -> bytes:
    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 6, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(bytes(64))) + chunk(b"IEND", b""))


HREFS = ("#a", "#missing", "", "data:image/png;base64," + base64.b64encode(_png_header(100000, 100000)).decode(),
         "data:image/png;base64," + base64.b64encode(_png_header(4, 4)).decode(), "data:image/png;base64,!!!",
         "data:image/svg+xml;utf8,<svg xmlns='http://www.w3.org/2000/svg'/>", "data:,", "missing.png",
         "../outside.png", "/etc/passwd", "http://127.0.0.1:9/x.png", "file:///etc/passwd", "big.png")
NUMBERS = ("0", "-1", "1e9", "1e30", "-1e30", "NaN", "inf", "1e-30", "50%", "3mm", "2em", "", "x", "10")
TRANSFORMS = ("scale(1e30)", "scale(0)", "rotate(45)", "matrix(0 0 0 0 0 0)", "translate(1e30)", "skewX(90)",
              "scale(", "")
LEAVES = ("rect", "circle", "ellipse", "path", "text", "image", "use", "line", "polygon")
CONTAINERS = ("g", "svg", "a", "clipPath", "mask", "pattern", "symbol", "defs", "marker", "switch", "filter")


@st.composite
def svg_element(draw, depth: int) -> str:
    if depth <= 0 or draw(st.integers(0, 3)) == 0:
        tag = draw(st.sampled_from(LEAVES))
        attrs = {"x": draw(st.sampled_from(NUMBERS)), "width": draw(st.sampled_from(NUMBERS)),
                 "height": draw(st.sampled_from(NUMBERS)), "r": draw(st.sampled_from(NUMBERS)),
                 "fill": draw(st.sampled_from(("red", "url(#a)", "url(#missing)", "none", "#zzz")))}
        if tag in ("image", "use"):
            attrs["href"] = draw(st.sampled_from(HREFS))
        if tag == "path":
            attrs["d"] = draw(st.sampled_from(("M0 0L10 10Z", "M0 0" + " L1e30 1e30" * 20, "M", "M0 0A1e30 1 0 1 1 5 5",
                                               "m0 0 " + "c1 1 2 2 3 3 " * 200)))
        body = "hi" if tag == "text" else ""
    else:
        tag = draw(st.sampled_from(CONTAINERS))
        attrs = {"id": "a", "transform": draw(st.sampled_from(TRANSFORMS)),
                 "filter": draw(st.sampled_from(("", "url(#a)", "blur(1e9)"))),
                 "opacity": draw(st.sampled_from(("0.5", "", "NaN")))}
        if tag == "filter":
            body = draw(st.sampled_from((
                '<feGaussianBlur stdDeviation="1e9"/>', '<feMorphology radius="1e9"/>',
                '<feTurbulence baseFrequency="1e9" numOctaves="1000000"/>', '<feImage href="big.png"/>',
                '<feConvolveMatrix order="3000"/>')))
        else:
            body = "".join(draw(svg_element(depth - 1)) for _ in range(draw(st.integers(1, 3))))
    text = " ".join(f'{k}="{v}"' for k, v in attrs.items() if v)
    return f"<{tag} {text}>{body}</{tag}>"


@st.composite
def hostile_svgs(draw) -> tuple[bytes, str]:
    size = draw(st.sampled_from(('width="10" height="10"', 'width="1e9" height="1"', 'viewBox="0 0 0 0"',
                                 'width="100%" height="100%"', 'viewBox="0 0 1e30 1"', "", 'width="-5" height="5"')))
    if draw(st.integers(0, 4)) == 0:  # deep: a chain of groups around one element
        depth = draw(st.sampled_from((100, 300, 1000, 1025, 3000)))
        inner = "<g>" * depth + draw(svg_element(0)) + "</g>" * depth
        what = f"{depth} nested groups"
    else:
        inner = "".join(draw(svg_element(draw(st.integers(0, 6)))) for _ in range(draw(st.integers(1, 4))))
        what = "tree"
    text = f'<svg xmlns="http://www.w3.org/2000/svg" {size}>{inner}</svg>'
    encoding = draw(st.sampled_from(("utf-8", "utf-8", "utf-16", "iso-8859-1", "none-declared-wrongly")))
    if encoding == "utf-8":
        return text.encode(), what
    if encoding == "none-declared-wrongly":
        return b'<?xml version="1.0" encoding="UTF-16"?>' + text.encode(), what + ", declared UTF-16 in ASCII"
    return f'<?xml version="1.0" encoding="{encoding}"?>{text}'.encode(encoding), f"{what}, {encoding}"


@_settings(SVG_CASES)
@given(hostile_svgs())
def test_hostile_svg_structure_renders_or_raises_one_line(case):
    data, what = case
    folder = _work() / "svg"
    folder.mkdir(exist_ok=True)
    (folder / "big.png").write_bytes(_png_header(20000, 20000))
    path = folder / "case.svg"
    path.write_bytes(data)
    note(f"{what}: {data[:300]!r}")
    try:
        rgba = sources.load_svg(path, target_size=32, max_pixels=1 << 20)
    except mcdf.InputImageError as exc:
        message = str(exc)
        assert "\n" not in message and message.startswith(f"{path}: "), message
        REJECTIONS[re.sub(r"\d+", "N", message[len(str(path)) + 2:])[:60]] += 1
        TALLY["svg rejected"] += 1
        return
    assert isinstance(rgba, np.ndarray) and rgba.dtype == np.uint8 and rgba.ndim == 3 and rgba.shape[2] == 4
    assert max(rgba.shape[:2]) <= 32
    TALLY["svg read"] += 1


def test_seed_exports_read_and_the_report():
    """Every seed export imports (else the fuzzing proves little); with MCDF_FUZZ_REPORT, write the tallies."""
    for fmt, layout in (("png-set", "separate"), ("png-set", "paper"), ("png-set", "packed"), ("ktx2", "separate"),
                        ("ktx2", "paper"), ("ktx2", "packed"), ("exr", None)):
        path = seed_export(fmt, layout)
        assert check_import(path, path) == "read"
    report = os.environ.get("MCDF_FUZZ_REPORT")
    if report:
        with open(report, "w", encoding="utf-8") as f:
            json.dump({"tally": dict(TALLY), "rejections": dict(REJECTIONS.most_common())}, f, indent=1)
