"""The conformance vectors in ``spec/vectors/`` (spec ``#conformance-vectors``).

Every valid vector must read, hold the facts its JSON lists, and render with the CPU
reference renderer to its PNG; every ``invalid-*`` file must be rejected with an error
naming the file; and the generator must be deterministic.
"""

from __future__ import annotations

import json
import re
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import mcdf
from mcdf.formats.mcdf_container import SIGNATURE, decode_bytes

VECTORS = Path(__file__).resolve().parents[2] / "spec" / "vectors"
VALID = sorted(p for p in VECTORS.glob("*.mcdf") if not p.name.startswith("invalid-"))
INVALID = sorted(VECTORS.glob("invalid-*.mcdf"))

#: What the reference reader's message must say for each invalid vector.
REJECTION = {
    "invalid-bad-crc.mcdf": "CRC mismatch in PARM",
    "invalid-bad-signature.mcdf": "bad signature",
    "invalid-huge-size.mcdf": "exceeds the limit",
    "invalid-index-past-lut.mcdf": "index channel refers to colour 200",
    "invalid-missing-channel.mcdf": "missing channels",
    "invalid-outline-with-none.mcdf": "outline channel present",
    "invalid-trailing-data.mcdf": "trailing data after DONE",
    "invalid-truncated.mcdf": "truncated CHAN chunk",
    "invalid-unknown-critical.mcdf": "unknown critical chunk XTRA",
    "invalid-version-2.mcdf": "unsupported format version 2",
    "invalid-zero-size.mcdf": "impossible field size 0x",
    "invalid-zlib-bomb.mcdf": "does not inflate to exactly",
    "invalid-oidx-past-lut.mcdf": "oIDX refers to colour 200",
    "invalid-frames-overlap.mcdf": "invalid fRMS: frames 'a' and 'b' overlap",
    "invalid-frames-outside.mcdf": "lies outside the 8x8 field",
    "invalid-frames-padding-overlap.mcdf": "overlap (each with its padding of 1 texels)",
    "invalid-crnr-size.mcdf": "cRNR (semantic 5, slot 0): holds 120 bytes of samples",
    "invalid-scrn-metric.mcdf": "sCRN chunk in a file whose outline metric is not relsdf3",
}

SEMANTICS = {1: "outline", 2: "region-field", 3: "region-index"}
SAMPLE_TYPES = {1: "u8", 2: "u16"}
ENCODINGS = {0: "raw", 1: "zlib"}
FILTERS = {0: "none", 1: "sub"}


def walk_chunks(data: bytes) -> list[tuple[bytes, bytes]]:
    """An independent, minimal chunk walker (the files here are known to be well formed)."""
    assert data[: len(SIGNATURE)] == SIGNATURE
    pos, chunks = len(SIGNATURE), []
    while pos < len(data):
        (length,) = struct.unpack_from("<I", data, pos)
        chunks.append((data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + length]))
        pos += 12 + length
    assert pos == len(data)
    return chunks


def record(path: Path) -> dict:
    return json.loads(path.with_suffix(".json").read_text())


def test_the_vector_set_is_complete():
    assert len(VALID) >= 4
    assert {p.name for p in INVALID} == set(REJECTION)
    for path in VALID:
        assert path.with_suffix(".json").is_file(), path
        assert path.with_suffix(".png").is_file(), path
    for path in INVALID:
        reason = path.with_suffix(".txt").read_text()
        assert reason.endswith("\n") and reason.count("\n") == 1 and len(reason) > 10, path
    total = sum(p.stat().st_size for p in VECTORS.iterdir() if p.is_file())
    assert total < 300_000


@pytest.mark.parametrize("path", VALID, ids=lambda p: p.stem)
def test_vector_facts(path):
    expected = record(path)["facts"]
    image = mcdf.read_mcdf(path)
    assert image.width == expected["width"]
    assert image.height == expected["height"]
    assert list(image.source_size) == expected["source_size"]
    assert image.params.to_dict() == expected["parameters"]
    assert ["#" + bytes(entry).hex() for entry in image.lut.tolist()] == expected["lut"]
    assert image.info == expected["info"]

    # The container layout, read independently of the module.
    chunks = walk_chunks(path.read_bytes())
    assert [t.decode() for t, _ in chunks] == expected["chunks"]
    major, minor = struct.unpack_from("<BB", chunks[0][1])
    assert f"{major}.{minor}" == expected["version"]
    channels = [
        {
            "semantic": SEMANTICS[body[0]],
            "slot": body[1],
            "sample_type": SAMPLE_TYPES[body[2]],
            "encoding": ENCODINGS[body[3]],
            "filter": FILTERS[body[4]],
        }
        for t, body in chunks
        if t == b"CHAN"
    ]
    assert channels == expected["channels"]
    assert image.outline_colours().tolist() == expected["outline_colours"]
    assert [f.to_dict() for f in image.frames] == expected.get("frames", [])
    assert image.frame_padding == expected.get("frame_padding", 0)
    assert (b"fRMS" in [t for t, _ in chunks]) == bool(image.frames) == (expected["version"] == "1.2")
    assert (b"oIDX" in [t for t, _ in chunks]) == (image.outline_indices is not None) == (expected["version"] == "1.1")

    # ... and consistent with what the reader returned.
    bits = {c["semantic"]: c["sample_type"] for c in channels}
    assert (image.outline is not None) == ("outline" in bits) == (image.params.outline_metric != "none")
    assert f"u{image.region_fields.dtype.itemsize * 8}" == bits["region-field"]
    if image.outline is not None:
        assert f"u{image.outline.dtype.itemsize * 8}" == bits["outline"]


@pytest.mark.parametrize("path", VALID, ids=lambda p: p.stem)
def test_vector_renders_to_its_png(path):
    settings = record(path)["render"]
    background = settings["background"]
    pixels = mcdf.render(
        mcdf.read_mcdf(path),
        width=settings["width"],
        height=settings["height"],
        cutoff=settings["cutoff"],
        background=None if background is None else tuple(background),
        renderer="cpu",
    )
    with Image.open(VECTORS / settings["png"]) as png:
        assert png.mode == "RGBA"
        expected = np.asarray(png)
    assert pixels.shape == expected.shape == (settings["height"], settings["width"], 4)
    difference = np.abs(pixels.astype(np.int16) - expected.astype(np.int16))
    assert int(difference.max()) <= 1, f"{path.name}: {int((difference > 1).any(axis=2).sum())} pixels differ by more than 1"
    # ... which is within the tolerance the spec sets for every conforming renderer.
    d = conformance_difference(pixels, expected)
    assert np.mean(d <= 1) >= 0.99 and d.max() <= 8


def conformance_difference(rendered: np.ndarray, expected: np.ndarray) -> np.ndarray:
    """Per pixel D of spec #conformance-renderer: alpha, and colour weighted by alpha, in 8-bit levels."""
    r, e = rendered.astype(np.float64), expected.astype(np.float64)
    alpha = np.abs(r[..., 3] - e[..., 3])
    colour = np.abs(r[..., :3] * r[..., 3:] - e[..., :3] * e[..., 3:]).max(axis=2) / 255.0
    return np.maximum(alpha, colour)


def test_conformance_difference():
    a = np.zeros((1, 3, 4), np.uint8)
    b = a.copy()
    b[0, 0] = (255, 0, 0, 0)  # colour of a transparent pixel: no difference
    b[0, 1] = (0, 0, 0, 2)  # alpha off by 2
    b[0, 2] = (0, 0, 0, 0)
    np.testing.assert_allclose(conformance_difference(b, a), [[0, 2, 0]])


def test_runner_up_vector_is_flat_inside_its_band():
    """spec #render-shading (1.5): where the runner-up slot changes inside a fill the fill stays flat."""
    with Image.open(VECTORS / "runner-up.png") as png:
        pixels = np.asarray(png)
    y, x = (np.mgrid[0:128, 0:128] + 0.5) / 8
    along = (x + y) / np.sqrt(2)
    inner = (along > 12) & (along < 17) & (np.hypot(x - 10.5, y - 4.0) > 3.5)
    assert (pixels[inner] == (220, 30, 30, 255)).all()


def test_transparent_vectors_stay_transparent():
    """Where the sprite's LUT colour has alpha 0 the render does too (spec #chunk-clut)."""
    with Image.open(VECTORS / "transparent.png") as png:
        alpha = np.asarray(png)[..., 3]
    assert alpha[0, 0] == alpha[-1, -1] == 0
    assert alpha.max() == 255


@pytest.mark.parametrize("path", INVALID, ids=lambda p: p.stem)
def test_invalid_vector_is_rejected(path):
    with pytest.raises(mcdf.McdfFormatError) as info:
        mcdf.read_mcdf(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ")
    assert REJECTION[path.name] in message


def test_spec_examples_match_the_vectors():
    """The annotated bytes of the spec's Appendix B are the start of disc.mcdf, and the HEAD example its HEAD."""
    spec = (VECTORS.parent / "mcdf-v1.md").read_text()
    appendix = spec[spec.index('<a id="example"></a>') :]
    listing = appendix[appendix.index("    8D 4D") : appendix.index("    ...")]
    hex_bytes = [re.match(r"\s*((?:[0-9A-F]{2}\s{1,2})*[0-9A-F]{2})", line) for line in listing.splitlines()]
    expected = bytes.fromhex(" ".join(m.group(1) for m in hex_bytes if m))
    data = (VECTORS / "disc.mcdf").read_bytes()
    assert data.startswith(expected) and len(expected) == 9 + 32 + 40 + 28
    assert data.endswith(bytes.fromhex("00 00 00 00 44 4F 4E 45 1F 0D B8 26"))
    head_example = re.search(r"Example: `(14 00 00 00 48 45 41 44[0-9A-F \n]+)` is the `HEAD` chunk", spec)
    assert bytes.fromhex(head_example.group(1)) == data[9 : 9 + 32]


def _generate(folder: Path) -> dict[str, bytes]:
    result = subprocess.run(
        [sys.executable, str(VECTORS / "make_vectors.py"), str(folder)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def test_generator_is_deterministic(tmp_path):
    """Running make_vectors.py twice gives byte-identical .mcdf files (and the same JSON and reasons).

    The committed vectors are frozen conformance files: they are not compared with a fresh
    run, since any change to the encoder stages changes the bytes (not the validity) of the
    files it makes. After an intended change, re-running ``python spec/vectors/make_vectors.py``
    refreshes them; note it in spec/CHANGES.md.
    """
    first = _generate(tmp_path / "first")
    second = _generate(tmp_path / "second")
    kept = sorted(p.name for p in VECTORS.iterdir() if p.suffix in (".mcdf", ".json", ".png", ".txt"))
    assert sorted(first) == sorted(second) == kept
    for name in sorted(first):
        if name.endswith((".mcdf", ".json", ".txt")):
            assert first[name] == second[name], name


def test_relsdf3_vectors_exercise_metric_5():
    """The RelSDF 3 vectors (spec 1.6): one file at three cutoffs, eq. 2 scaling the ink; a sample
    of 255 beside values below 0.2 (f / w < 1: a line's inside); 16-bit samples."""
    files = {name: (VECTORS / f"relsdf3-{name}.mcdf").read_bytes() for name in ("c35", "c50", "c65")}
    assert files["c35"] == files["c50"] == files["c65"]
    image = decode_bytes(files["c50"])
    assert image.params.outline_metric == "relsdf3" and image.outline.dtype == np.uint8
    assert files["c50"][files["c50"].index(b"HEAD") + 4 : files["c50"].index(b"HEAD") + 6] == bytes([1, 6])
    ink = {}
    for name in files:
        png = np.asarray(Image.open(VECTORS / f"relsdf3-{name}.png").convert("RGB")).astype(np.float64)
        ink[name] = (png.mean(axis=2) < 128).sum()
    assert ink["c35"] > ink["c50"] > ink["c65"] > 0
    saturated = decode_bytes((VECTORS / "relsdf3-saturated.mcdf").read_bytes()).outline
    beside = (saturated == 255) & (np.roll(saturated, 1, axis=1) < 51)  # 51 / 255 = 0.2: f / w < 1
    assert beside.any()
    wide = decode_bytes((VECTORS / "relsdf3-u16.mcdf").read_bytes())
    assert wide.params.outline_metric == "relsdf3" and wide.outline.dtype == np.uint16
