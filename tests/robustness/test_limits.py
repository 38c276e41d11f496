"""Absurd sizes are refused before anything big is allocated: PNG headers, SVG sizes, ``.mcdf`` headers.

The input limit is ``max_pixels`` (default :data:`mcdf.plugins.sources.MAX_INPUT_PIXELS`):
``mcdf.load_image(..., max_pixels=N)``, ``mcdf encode --max-pixels N`` and the pipeline's
``[input] max_pixels``. Each refusal here must be fast and allocate little (tracemalloc).
"""

from __future__ import annotations

import json
import struct
import textwrap
import time
import tracemalloc
import zlib

import pytest
from click.testing import CliRunner
from PIL import Image

import mcdf
from mcdf import pipeline
from mcdf.cli import cli
from mcdf.formats import mcdf_container as mc
from mcdf.pluginmanager import default_registry
from mcdf.plugins import sources


@pytest.fixture(autouse=True, scope="module")
def imports_done():
    """Load the plugins (and resvg) before any bound is measured: imports are not the reader's memory."""
    import resvg_py  # noqa: F401

    default_registry()


def png_claiming(path, width: int, height: int) -> None:
    """A PNG of a few dozen bytes whose IHDR claims ``width`` x ``height`` RGBA pixels."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 6, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(bytes(64)))
                     + chunk(b"IEND", b""))


def svg(path, attributes: str, body: str = '<rect width="10" height="10" fill="red"/>') -> None:
    path.write_text(f'<svg xmlns="http://www.w3.org/2000/svg" {attributes}>{body}</svg>')


class Bounded:
    """``with Bounded(seconds, mib):`` fails if the block takes longer or traces more memory."""

    def __init__(self, seconds: float = 1.0, mib: float = 16):
        self.seconds, self.bytes = seconds, mib * 2**20

    def __enter__(self):
        tracemalloc.start()
        self.t0 = time.perf_counter()
        return self

    def __exit__(self, *exc):
        elapsed = time.perf_counter() - self.t0
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        assert elapsed < self.seconds, f"took {elapsed:.2f} s"
        assert peak < self.bytes, f"peaked at {peak / 2**20:.1f} MiB"
        return False


def encode_cli(*args):
    return CliRunner().invoke(cli, ["encode", *map(str, args)])


# --------------------------------------------------------------------------- raster inputs


def test_a_tiny_png_claiming_100000x100000_is_refused_before_decoding(tmp_path):
    path = tmp_path / "bomb.png"
    png_claiming(path, 100_000, 100_000)
    assert path.stat().st_size < 100
    with Bounded(1.0, 8), pytest.raises(mcdf.InputImageError, match="exceeds the limit of"):
        mcdf.load_image(path)
    result = encode_cli(path, "-o", tmp_path / "bomb.mcdf")
    assert result.exit_code == 2 and len(result.stderr.splitlines()) == 1
    assert result.stderr.startswith(f"mcdf: error: {path}: image exceeds the limit of")
    assert not (tmp_path / "bomb.mcdf").exists()


def test_the_pixel_limit_is_checked_from_the_header(tmp_path):
    path = tmp_path / "big.png"
    png_claiming(path, 9000, 9000)  # 81 M pixels: over the default limit, under Pillow's own
    with Bounded(1.0, 8), pytest.raises(mcdf.InputImageError) as info:
        mcdf.load_image(path)
    assert str(info.value) == f"{path}: 9000x9000 image exceeds the limit of {sources.MAX_INPUT_PIXELS} pixels"


def test_max_pixels_is_exact_and_configurable(tmp_path):
    path = tmp_path / "small.png"
    Image.new("RGB", (40, 30), (200, 10, 10)).save(path)
    assert mcdf.load_image(path, max_pixels=1200).shape == (30, 40, 4)
    with pytest.raises(mcdf.InputImageError, match="40x30 image exceeds the limit of 1199 pixels"):
        mcdf.load_image(path, max_pixels=1199)
    result = encode_cli(path, "-o", tmp_path / "a.mcdf", "--size", 16, "--max-pixels", 1199)
    assert result.exit_code == 2
    assert result.stderr == f"mcdf: error: {path}: 40x30 image exceeds the limit of 1199 pixels\n"
    assert encode_cli(path, "-o", tmp_path / "a.mcdf", "--size", 16, "--max-pixels", 1200).exit_code == 0
    assert encode_cli(path, "-o", tmp_path / "a.mcdf", "--max-pixels", 0).exit_code == 2  # usage error


def test_pillows_own_guard_stays_as_a_backstop(tmp_path):
    """Above 2 x Image.MAX_IMAGE_PIXELS Pillow refuses by itself, whatever max_pixels says: still one line."""
    path = tmp_path / "huge.png"
    png_claiming(path, 20_000, 20_000)
    with Bounded(1.0, 8), pytest.raises(mcdf.InputImageError, match="exceeds the limit of 1000000000 pixels"):
        mcdf.load_image(path, max_pixels=10**9)


def test_pipeline_max_pixels_key(tmp_path):
    (tmp_path / "in").mkdir()
    Image.new("RGB", (40, 30), (200, 10, 10)).save(tmp_path / "in" / "a.png")
    png_claiming(tmp_path / "in" / "bomb.png", 100_000, 100_000)
    config = tmp_path / "batch.toml"
    config.write_text(textwrap.dedent("""
        [input]
        paths = ["in"]
        [encode]
        size = 16
        max_pixels = 1200
        [output]
        dir = "out"
        [run]
        executor = "inprocess"
    """))
    result = CliRunner().invoke(cli, ["pipeline", "run", str(config)])
    assert result.exit_code == 1  # one item failed, the other was written
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["counts"]["done"] == 1 and summary["counts"]["failed"] == 1
    assert summary["failed"][0]["step"] == "load"
    assert "bomb.png: image exceeds the limit of 1200 pixels" in summary["failed"][0]["error"]
    config.write_text(config.read_text().replace("max_pixels = 1200", "max_pixels = 0"))
    with pytest.raises(pipeline.ConfigError, match=r"encode\.max_pixels: must be >= 1"):
        pipeline.load_config(config)


# --------------------------------------------------------------------------- SVG inputs


def test_an_svg_claiming_a_million_pixels_a_side_renders_at_the_target_size(tmp_path):
    path = tmp_path / "huge.svg"
    svg(path, 'width="1000000" height="1000000"', '<rect width="1000000" height="500000" fill="red"/>')
    with Bounded(2.0, 16):
        rgba = mcdf.load_image(path, input_size=64)
    assert rgba.shape == (64, 64, 4) and tuple(rgba[10, 10]) == (255, 0, 0, 255) and rgba[50, 10, 3] == 0
    result = encode_cli(path, "-o", tmp_path / "huge.mcdf", "--size", 32)
    assert result.exit_code == 0, result.output
    assert mcdf.read_mcdf(tmp_path / "huge.mcdf").source_size == (64, 64)


def test_an_svg_at_its_own_huge_size_is_refused_before_rendering(tmp_path):
    path = tmp_path / "huge.svg"
    svg(path, 'width="1000000" height="1000000"')
    with Bounded(1.0, 4), pytest.raises(mcdf.InputImageError, match="1000000x1000000 image exceeds the limit"):
        mcdf.load_image(path, input_size=None)


@pytest.mark.parametrize("input_size", [16384, 10_000])
def test_a_huge_input_size_is_refused_before_rendering(tmp_path, input_size):
    path = tmp_path / "square.svg"
    svg(path, 'viewBox="0 0 10 10"')
    with Bounded(2.0, 16), pytest.raises(mcdf.InputImageError, match="over the limit of"):
        mcdf.load_image(path, input_size=input_size)
    result = encode_cli(path, "-o", tmp_path / "square.mcdf", "--input-size", input_size)
    assert result.exit_code == 2
    assert result.stderr == (f"mcdf: error: {path}: rendered at {input_size} pixels it would be up to "
                             f"{input_size}x{input_size}, over the limit of {sources.MAX_INPUT_PIXELS} pixels\n")


def test_a_sliver_fits_where_a_square_would_not(tmp_path):
    path = tmp_path / "sliver.svg"
    svg(path, 'viewBox="0 0 1000 1"', '<rect width="1000" height="1" fill="red"/>')
    with Bounded(3.0, 48):
        rgba = mcdf.load_image(path, input_size=16384)  # 16384^2 is over the limit, 16384 x 16 is not
    assert rgba.shape[1] == 16384 and rgba.shape[0] <= 17


def test_a_tall_sliver_at_the_default_size(tmp_path):
    """1 x 10^6: rendered 512 wide first (as before), it would be 512 million pixels tall and abort the process."""
    path = tmp_path / "tall.svg"
    svg(path, 'viewBox="0 0 1 1000000"', '<rect width="1" height="1000000" fill="red"/>')
    with Bounded(2.0, 16):
        rgba = mcdf.load_image(path)
    assert rgba.shape[0] == 512 and rgba.shape[1] <= 2
    result = encode_cli(path, "-o", tmp_path / "tall.mcdf", "--size", 32)
    assert result.exit_code == 0, result.output
    assert mcdf.read_mcdf(tmp_path / "tall.mcdf").height == 32


def test_svgs_that_give_no_size_need_a_target_size(tmp_path):
    path = tmp_path / "bbox.svg"
    svg(path, "", '<rect width="1000000" height="1000000"/>')
    with pytest.raises(mcdf.InputImageError, match="SVG gives no size"):
        mcdf.load_image(path, input_size=None)
    assert mcdf.load_image(path, input_size=32).shape == (32, 32, 4)


def test_max_pixels_covers_svg_renders(tmp_path):
    path = tmp_path / "icon.svg"
    svg(path, 'viewBox="0 0 10 10"')
    with pytest.raises(mcdf.InputImageError, match="over the limit of 1000 pixels"):
        mcdf.load_image(path, input_size=64, max_pixels=1000)
    assert mcdf.load_image(path, input_size=64, max_pixels=64 * 64).shape == (64, 64, 4)


@pytest.mark.parametrize("attributes, size", [('width="30mm" height="20mm"', (113, 76)),
                                              ('width="2in" height="72pt"', (192, 96)),
                                              ('width="10em" height="3ex"', (160, 24)),
                                              ('width="50%" height="20%" viewBox="0 0 200 100"', (100, 20))])
def test_svg_units(tmp_path, attributes, size):
    """Physical units are 96 dpi (CSS); resvg-py's own default of 0 dpi refused them."""
    path = tmp_path / "units.svg"
    svg(path, attributes)
    rgba = mcdf.load_image(path, input_size=None)
    assert rgba.shape[1::-1][0] == size[0] and abs(rgba.shape[0] - size[1]) <= 1


# --------------------------------------------------------------------------- .mcdf headers


def test_an_mcdf_header_claiming_16384x16384_is_one_line_error_at_once(tmp_path):
    parts = [mc._chunk(b"HEAD", mc._HEAD.pack(1, 0, 0, 16384, 16384, 0, 0)), mc._chunk(b"DONE", b"")]
    path = tmp_path / "bomb.mcdf"
    path.write_bytes(mc.SIGNATURE + b"".join(parts))
    with Bounded(1.0, 1), pytest.raises(mcdf.McdfFormatError, match="exceeds the limit of 33554432 texels"):
        mcdf.read_mcdf(path)
    for args in (["inspect", path], ["render", path, "-o", tmp_path / "x.png"]):
        result = CliRunner().invoke(cli, [str(a) for a in args])
        assert result.exit_code == 2 and len(result.stderr.splitlines()) == 1
        assert "field size 16384x16384 exceeds the limit" in result.stderr
    assert not (tmp_path / "x.png").exists()
