"""SVG rasterisation in a limited child process, embedded images under ``max_pixels``, SVG encodings.

resvg crashes the process on some inputs (300 nested groups overflow the main thread's
stack: SIGSEGV; a ``data:`` PNG declaring 100000x100000 aborts: SIGABRT). It now runs in a
child (:mod:`mcdf.sandbox`) with a memory limit, a time limit and a large stack, so a crash
costs one input, as one line naming the file. Every input here is built in code.
"""

from __future__ import annotations

import base64
import io
import struct
import textwrap
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

import mcdf
from mcdf import pipeline, sandbox
from mcdf.cli import cli
from mcdf.plugins import sources

SVG = 'xmlns="http://www.w3.org/2000/svg" width="10" height="10"'


def nested(depth: int) -> str:
    return f'<svg {SVG}>' + "<g>" * depth + '<rect width="5" height="5" fill="red"/>' + "</g>" * depth + "</svg>"


def png_header(width: int, height: int) -> bytes:
    """A 69-byte PNG whose IHDR declares ``width`` x ``height`` (the image data is a stub)."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 6, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(bytes(64))) + chunk(b"IEND", b""))


def data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode()


def image_svg(href: str) -> str:
    return f'<svg {SVG}><image width="10" height="10" href="{href}"/></svg>'


def one_line_error(exc: BaseException, path: Path) -> str:
    message = str(exc)
    assert message.startswith(f"{path}: ") and "\n" not in message, message
    return message


def test_300_nested_groups_render_instead_of_crashing(tmp_path):
    """Before: exit 139 (SIGSEGV in resvg) for a 2 KB file. Now rendered correctly, in a thread with a large stack."""
    for depth in (300, 1000):
        path = tmp_path / f"deep{depth}.svg"
        path.write_text(nested(depth))
        rgba = mcdf.load_image(path, input_size=16)
        assert tuple(rgba[2, 2]) == (255, 0, 0, 255) and rgba[12, 12, 3] == 0


def test_nesting_past_the_parser_limit_is_one_line(tmp_path):
    path = tmp_path / "deeper.svg"
    path.write_text(nested(5000))
    with pytest.raises(mcdf.InputImageError) as info:
        mcdf.load_image(path, input_size=16)
    assert "invalid SVG" in one_line_error(info.value, path)


def test_a_crash_of_the_renderer_is_one_line(tmp_path, monkeypatch):
    """A real SIGSEGV: resvg on 300 nested groups with a 1 MiB stack, as the main thread had (8 MiB) before."""
    monkeypatch.setattr(sources, "SVG_STACK_BYTES", 1 << 20)
    path = tmp_path / "deep.svg"
    path.write_text(nested(300))
    with pytest.raises(mcdf.InputImageError) as info:
        mcdf.load_image(path, input_size=16)
    assert "SVG renderer crashed (signal 11, SIGSEGV)" in one_line_error(info.value, path)


def test_the_renderer_out_of_memory_is_one_line(tmp_path):
    """A 6000x6000 PNG (100 KB) decoded by resvg under a 400 MiB limit: Rust aborts (SIGABRT); one line."""
    buffer = io.BytesIO()
    Image.fromarray(np.zeros((6000, 6000, 3), np.uint8)).save(buffer, format="PNG")
    path = tmp_path / "big-image.svg"
    path.write_text(image_svg(data_uri(buffer.getvalue())))
    with pytest.raises(mcdf.InputImageError) as info:
        sources.load_svg(path, target_size=16, max_memory=400 << 20)
    assert "SVG renderer ran out of its memory limit of 400 MiB" in one_line_error(info.value, path)
    assert sources.load_svg(path, target_size=16).shape == (16, 16, 4)  # within the default budget: fine


def test_the_child_is_stopped_past_its_time_limit():
    t0 = time.monotonic()
    with pytest.raises(sandbox.ChildFailed) as info:
        sandbox.run_child("while True:\n    pass\n", b"", max_memory=1 << 30, max_seconds=1.0)
    assert info.value.kind == "timeout" and time.monotonic() - t0 < 10


def test_the_child_reports_crashes_and_errors():
    with pytest.raises(sandbox.ChildFailed) as info:
        sandbox.run_child("import os, signal\nos.kill(os.getpid(), signal.SIGSEGV)\n", b"", max_memory=1 << 30,
                          max_seconds=10)
    assert info.value.kind == "crash" and info.value.signal == 11
    with pytest.raises(sandbox.ChildFailed) as info:
        sandbox.run_child("sys.stderr.write('bad input\\n'); sys.exit(3)\n", b"", max_memory=1 << 30, max_seconds=10)
    assert (info.value.kind, info.value.detail) == ("error", "bad input")
    assert sandbox.run_child("sys.stdout.buffer.write(sys.stdin.buffer.read()[::-1])\n", b"abc",
                             max_memory=1 << 30, max_seconds=10) == b"cba"


def test_a_data_uri_png_declaring_100000x100000_is_refused_before_rendering(tmp_path):
    """Before: a 222-byte SVG aborted the process (exit 134)."""
    path = tmp_path / "bomb.svg"
    path.write_text(image_svg(data_uri(png_header(100000, 100000))))
    assert path.stat().st_size < 300
    with pytest.raises(mcdf.InputImageError) as info:
        mcdf.load_image(path, input_size=16)
    assert "an image of 10000000000 pixels, over the limit of 67108864 pixels" in one_line_error(info.value, path)


def test_a_referenced_png_obeys_max_pixels(tmp_path):
    """Before: a 197-byte SVG referencing a 20000x20000 PNG took 2 GB under --max-pixels 1000000."""
    (tmp_path / "big.png").write_bytes(png_header(2000, 1000))
    path = tmp_path / "ref.svg"
    path.write_text(image_svg("big.png"))
    with pytest.raises(mcdf.InputImageError) as info:
        mcdf.load_image(path, input_size=16, max_pixels=1_000_000)
    assert "refers to 'big.png', a 2000x1000 image, over the limit of 1000000 pixels" in one_line_error(
        info.value, path)
    result = CliRunner().invoke(cli, ["encode", str(path), "-o", str(tmp_path / "ref.mcdf"), "--max-pixels",
                                      "1000000", "--size", "8"])
    assert result.exit_code == 2 and result.output.count("\n") == 1 and "over the limit" in result.output
    assert not (tmp_path / "ref.mcdf").exists()
    Image.new("RGBA", (20, 10), (0, 0, 255, 255)).save(tmp_path / "small.png")
    path.write_text(image_svg("small.png"))
    assert tuple(mcdf.load_image(path, input_size=16, max_pixels=1_000_000)[8, 8]) == (0, 0, 255, 255)


@pytest.mark.parametrize("executor", ["inprocess", "process"])
def test_a_crashing_svg_costs_one_item_of_a_batch(tmp_path, monkeypatch, executor):
    """Before: the crash killed the pool worker and every pending item failed; in-process the run died."""
    monkeypatch.setenv("MCDF_MAX_MEMORY", str(400 << 20))  # inherited by the pool's workers
    (tmp_path / "in").mkdir()
    buffer = io.BytesIO()
    Image.fromarray(np.zeros((6000, 6000, 3), np.uint8)).save(buffer, format="PNG")
    (tmp_path / "in" / "b-crash.svg").write_text(image_svg(data_uri(buffer.getvalue())))
    for name, colour in (("a", "red"), ("c", "blue"), ("d", "green")):
        (tmp_path / "in" / f"{name}.svg").write_text(f'<svg {SVG}><rect width="8" height="8" fill="{colour}"/></svg>')
    config = tmp_path / "batch.toml"
    config.write_text(textwrap.dedent(f"""
        [input]
        paths = ["in"]
        svg_size = 32
        [encode]
        size = 16
        [output]
        dir = "out"
        [run]
        executor = "{executor}"
        workers = 1
        progress = false
    """))
    summary = pipeline.run(config)
    assert summary["counts"] == {"inputs": 4, "done": 3, "skipped": 0, "failed": 1, "not_run": 0}
    (failed,) = summary["failed"]
    assert failed["name"] == "b-crash" and "SVG renderer ran out of its memory limit" in failed["error"]
    assert sorted(p.name for p in (tmp_path / "out").glob("*.mcdf")) == ["a.mcdf", "c.mcdf", "d.mcdf"]


# --------------------------------------------------------------------------- encodings

TEXT = '<svg xmlns="http://www.w3.org/2000/svg" width="10" height="10"><title>Zoë ∑</title>' \
       '<rect width="5" height="5" fill="red"/></svg>'


@pytest.mark.parametrize("name, data", [
    ("utf16-bom", ('<?xml version="1.0" encoding="UTF-16"?>' + TEXT).encode("utf-16")),
    ("utf16be-bom", b"\xfe\xff" + ('<?xml version="1.0" encoding="UTF-16"?>' + TEXT).encode("utf-16-be")),
    ("utf16le-no-bom", ('<?xml version="1.0" encoding="UTF-16"?>' + TEXT).encode("utf-16-le")),
    ("utf32", ('<?xml version="1.0" encoding="UTF-32"?>' + TEXT).encode("utf-32")),
    ("latin1", ('<?xml version="1.0" encoding="ISO-8859-1"?>' + TEXT.replace(" ∑", "")).encode("latin-1")),
    ("windows-1252", ("<?xml version='1.0' encoding='windows-1252'?>" + TEXT.replace("∑", "€")).encode("cp1252")),
    ("utf8-bom", b"\xef\xbb\xbf" + TEXT.encode()),
])
def test_svgs_in_other_encodings_are_decoded_as_declared(tmp_path, name, data):
    """Before: every one was refused with a UTF-8 decoding error."""
    path = tmp_path / f"{name}.svg"
    path.write_bytes(data)
    rgba = mcdf.load_image(path, input_size=10)
    assert tuple(rgba[2, 2]) == (255, 0, 0, 255) and rgba[8, 8, 3] == 0


@pytest.mark.parametrize("data, message", [
    (b'<?xml version="1.0" encoding="x-no-such"?>' + TEXT.encode(), "SVG declares an unknown encoding 'x-no-such'"),
    (b'<?xml version="1.0" encoding="UTF-16"?>' + TEXT.encode(), "declares encoding 'UTF-16' but is written in a "
                                                                 "1-byte encoding"),
    (b'<?xml version="1.0"?>' + TEXT.encode("latin-1", "replace").replace(b"?", b"\xe9"), "SVG is not valid utf-8 "
                                                                                          "text"),
])
def test_svgs_whose_bytes_contradict_their_encoding_are_one_line(tmp_path, data, message):
    path = tmp_path / "bad.svg"
    path.write_bytes(data)
    with pytest.raises(mcdf.InputImageError) as info:
        mcdf.load_image(path, input_size=10)
    assert message in one_line_error(info.value, path)


def test_the_child_starts_without_site_and_finds_the_modules_it_names():
    """Children start with ``-S`` (no .pth processing); the packages a program names are on its path."""
    from mcdf import sandbox

    no_site = sandbox.run_child("sys.stdout.write(str('site' in sys.modules))\n", b"", max_memory=1 << 30,
                                max_seconds=10)
    assert no_site == b"False"
    found = sandbox.run_child("import resvg_py\nsys.stdout.write('ok')\n", b"", max_memory=1 << 30, max_seconds=10,
                              modules=("resvg_py",))
    assert found == b"ok"
    with pytest.raises(sandbox.ChildFailed, match="not installed"):
        sandbox.run_child("pass\n", b"", max_memory=1 << 30, max_seconds=10, modules=("no_such_module_mcdf",))
