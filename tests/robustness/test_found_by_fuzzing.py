"""Regression tests for what the fuzz harness (``test_fuzz_reader.py``) found, each fixed in the reader.

1. An ``iNFO`` number that overflows binary64 (``1e999``) read as ``inf``: the image then could
   not be written back (``allow_nan=False``), and ``inspect --json`` printed ``Infinity``.
2. An ``iNFO`` string with an escaped lone surrogate (``"\\ud800"``) read fine, and then
   ``mcdf inspect`` crashed with a traceback (UnicodeEncodeError) printing it. The writer wrote
   such files itself for an input whose file name is not UTF-8.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

import mcdf
from mcdf.formats import mcdf_container as mc
from mcdf.model import McdfImage, RenderParameters


def tiny(info: dict | None = None) -> McdfImage:
    return McdfImage(region_fields=np.full((4, 2, 3), 128, np.uint8), region_indices=np.zeros((4, 2, 3), np.uint8),
                     lut=np.array([[10, 20, 30, 255]], np.uint8), params=RenderParameters(outline_metric="none"),
                     info={"encoder": "test"} if info is None else info)


def with_info(body: bytes) -> bytes:
    good = mc.encode_bytes(tiny())
    pos, parts = len(mc.SIGNATURE), []
    while pos < len(good):
        length = int.from_bytes(good[pos : pos + 4], "little")
        kind, data = good[pos + 4 : pos + 8], good[pos + 8 : pos + 8 + length]
        parts.append(mc._chunk(kind, body if kind == b"iNFO" else data))
        pos += 12 + length
    return mc.SIGNATURE + b"".join(parts)


@pytest.mark.parametrize("body", [b'{"a": 1e999}', b'{"a": [-1E400]}', b'{"a": "\\ud800"}', b'{"\\udfff": 1}',
                                  b'{"a": {"b": ["x\\udc80y"]}}'])
def test_info_that_no_writer_could_write_is_rejected(body):
    with pytest.raises(mcdf.McdfFormatError, match="^x.mcdf: iNFO chunk is not UTF-8 JSON$"):
        mc.decode_bytes(with_info(body), name="x.mcdf")


@pytest.mark.parametrize("body", [b'{"a": 1e308}', b'{"a": "\\ud83d\\ude00"}', b'{"a": "\\u00e9", "b": 1e-999}'])
def test_big_numbers_and_surrogate_pairs_are_fine(body):
    image = mc.decode_bytes(with_info(body))
    assert image.info == json.loads(body)
    assert mc.decode_bytes(mc.encode_bytes(image)).info == image.info


@pytest.mark.parametrize("info", [{"a": "\ud800"}, {"a": float("inf")}])
def test_the_writer_refuses_info_the_reader_would_reject(info):
    with pytest.raises(ValueError):
        mc.encode_bytes(tiny(info))


@pytest.mark.skipif(sys.platform != "linux", reason="needs a file system that takes any bytes as a name")
def test_an_input_whose_name_is_not_utf8_still_gives_a_readable_file(tmp_path):
    name = os.fsdecode(b"\xff\xfe sprite.png")  # surrogate escapes, as Python decodes such names
    path = tmp_path / name
    Image.new("RGBA", (8, 8), (200, 30, 30, 255)).save(path, format="PNG")
    out = tmp_path / "sprite.mcdf"
    command = [sys.executable, "-m", "mcdf.cli"]
    result = subprocess.run([*command, "encode", os.fsencode(path), "-o", out, "--size", "8"], capture_output=True)
    assert result.returncode == 0, result.stderr
    assert mcdf.read_mcdf(out).info["source"] == "\ufffd\ufffd sprite.png"
    for extra in ([], ["--json"]):
        result = subprocess.run([*command, "inspect", out, *extra], capture_output=True)
        assert result.returncode == 0 and b"Traceback" not in result.stderr
