"""Issue 17, the second round of attacks: tracebacks, memory, FIFOs, links, unclear errors, stale stamps.

Every case ends in a correct result or one line naming the file (exit status 2 for one
input), within the limits of docs/robustness.md: 60 s and 1.5 GiB (``MCDF_MAX_MEMORY``).
The memory claims are proved by running the command under ``RLIMIT_AS`` = 1.5 GiB. Every
input is built in code.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import struct
import subprocess
import sys
import zlib
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

import mcdf
from mcdf import budget, pipeline, testing
from mcdf.cli import cli
from mcdf.describe import describe, format_description
from mcdf.model import McdfImage, RenderParameters
from mcdf.text import display_path, display_text

GIB_1_5 = 3 << 29


def run_cli(*args, memory: int | None = GIB_1_5, timeout: float = 60, cwd=None, env=None):
    """``mcdf ARGS`` in a child process under RLIMIT_AS = ``memory``; the CompletedProcess."""
    def limit():
        if memory:
            resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
    return subprocess.run([sys.executable, "-m", "mcdf.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, preexec_fn=limit, cwd=cwd, env=env)


def assert_one_line(result, *needles):
    assert result.returncode == 2, (result.returncode, result.stdout, result.stderr)
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("mcdf: error: "), result.stderr
    assert "Traceback" not in result.stderr
    for needle in needles:
        assert needle in result.stderr, result.stderr


@contextmanager
def no_hang(seconds: int = 10):
    """Fail (instead of blocking the test run for ever) if the block takes longer than ``seconds``."""
    def alarm(*_):
        raise TimeoutError(f"blocked for more than {seconds} s")
    previous = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def png_header(width: int, height: int) -> bytes:
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 6, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(bytes(8192 * 8))) + chunk(b"IEND", b""))


def small_image(**info) -> McdfImage:
    image = mcdf.encode(testing.smiley(48), size=16)
    image.info.update(info)
    return image


# --------------------------------------------------------------------------- memory


def test_rendering_a_tiny_file_at_its_huge_declared_source_size_is_refused(tmp_path):
    """Before: a 4 KB file whose HEAD says source 8192x8192 took 7.5 GB (MemoryError traceback)."""
    image = small_image()
    image.source_size = (8192, 8192)
    mcdf.write_mcdf(image, tmp_path / "tiny.mcdf")
    assert (tmp_path / "tiny.mcdf").stat().st_size < 4096
    result = run_cli("render", tmp_path / "tiny.mcdf", "-o", tmp_path / "big.png")
    assert_one_line(result, "tiny.mcdf", "rendering at 8192x8192 needs about 9 GiB, over the memory budget of 1.5 GiB")
    assert not (tmp_path / "big.png").exists()
    with pytest.raises(budget.MemoryBudgetError):
        mcdf.render(image)
    assert mcdf.render(image, width=64).shape == (64, 64, 4)
    assert mcdf.render(image, width=64, max_memory=1 << 20).shape == (64, 64, 4)  # 64 x 64 x 144 < 1 MiB


def test_a_truncated_jpeg_declaring_8000x8000_is_refused_from_its_header(tmp_path):
    """Before: a 331-byte JPEG declaring 8000x8000 raised MemoryError in the encoder."""
    import io

    buffer = io.BytesIO()
    Image.new("RGB", (8, 8), (200, 30, 30)).save(buffer, format="JPEG")
    data = bytearray(buffer.getvalue())
    sof = data.index(b"\xff\xc0")
    struct.pack_into(">HH", data, sof + 5, 8000, 8000)  # height, width
    (tmp_path / "trunc.jpg").write_bytes(bytes(data[: data.index(b"\xff\xda") + 20]))  # cut in the scan
    result = run_cli("encode", tmp_path / "trunc.jpg", "-o", tmp_path / "trunc.mcdf")
    # one line under RLIMIT_AS = 1.5 GiB: refused from the header by the budget, or (when the working
    # size makes it fit) a decoding error for the truncated data; never a MemoryError
    assert_one_line(result, "trunc.jpg: ")
    assert "MemoryError" not in result.stderr
    assert not (tmp_path / "trunc.mcdf").exists()


def test_an_8192x8192_png_at_the_pixel_limit_is_refused_from_its_header(tmp_path):
    (tmp_path / "limit.png").write_bytes(png_header(8192, 8192))
    result = run_cli("encode", tmp_path / "limit.png", "-o", tmp_path / "limit.mcdf")
    # under RLIMIT_AS = 1.5 GiB: refused by the budget, or decoded (to the working size) and found corrupt
    assert_one_line(result, "limit.png: ")
    assert "MemoryError" not in result.stderr
    env = {**os.environ, "MCDF_MAX_MEMORY": "1M"}  # a budget it cannot fit: refused from the header
    result = run_cli("encode", tmp_path / "limit.png", "-o", tmp_path / "limit.mcdf", env=env)
    assert_one_line(result, "limit.png: ", "over the memory budget of 1 MiB")


def test_a_65535x1_strip_encodes_within_the_budget(tmp_path):
    """Before: 1.7 GB and 32 s at --size 64 (the colouring padded a (2 reach + 1)^2 square around the strip)."""
    strip = np.zeros((1, 65535, 4), np.uint8)
    strip[..., 3] = 255
    strip[:, ::7, :3] = 200
    Image.fromarray(strip).save(tmp_path / "strip.png")
    result = run_cli("encode", tmp_path / "strip.png", "-o", tmp_path / "strip.mcdf", "--size", 64, timeout=60)
    assert result.returncode == 0, result.stderr
    image = mcdf.read_mcdf(tmp_path / "strip.mcdf")
    assert (image.width, image.height) == (64, 1)


def test_an_exr_declaring_too_many_texels_is_refused_before_decoding(tmp_path):
    """Before: a 1.2 MB EXR import took 2 GB. Now the samples are costed from the header first."""
    rng = np.random.default_rng(1)
    w, h = 4096, 4096
    image = McdfImage(region_fields=np.zeros((4, h, w), np.uint8), region_indices=np.zeros((4, h, w), np.uint8),
                      lut=rng.integers(0, 256, (2, 4)).astype(np.uint8), params=RenderParameters(outline_metric="none"),
                      source_size=(w, h), info={})
    mcdf.export_image(image, tmp_path / "big.exr", format="exr")
    assert (tmp_path / "big.exr").stat().st_size < 3 << 20
    result = run_cli("import", tmp_path / "big.exr", "-o", tmp_path / "big.mcdf", env={**os.environ,
                     "MCDF_MAX_MEMORY": "1G"})
    assert_one_line(result, "big.exr: importing 4096x4096 texels needs about 1.12 GiB, over the memory budget of 1 GiB")
    assert mcdf.import_image(tmp_path / "big.exr").width == w  # within the default budget


def test_the_budget_setting():
    assert budget.max_memory() == budget.MAX_MEMORY == 1536 << 20
    assert budget.parse_bytes("4G") == 4 << 30 and budget.parse_bytes("1536M") == 1536 << 20
    with pytest.raises(ValueError):
        budget.parse_bytes("lots")
    with pytest.raises(ValueError):
        budget.max_memory(0)


# --------------------------------------------------------------------------- FIFOs


def fifo(path: Path) -> Path:
    os.mkfifo(path)
    return path


@pytest.mark.parametrize("name", ["x.mcdf", "x.png", "x.svg", "x.exr"])
def test_fifos_are_refused_without_blocking(tmp_path, name):
    """Before: opening a FIFO blocked for ever (no writer ever comes)."""
    path = fifo(tmp_path / name)
    with no_hang():
        if name.endswith(".mcdf"):
            with pytest.raises(mcdf.McdfFormatError, match="FIFO"):
                mcdf.read_mcdf(path)
            result = run_cli("render", path, "-o", tmp_path / "out.png", timeout=30)
        elif name.endswith(".exr"):
            with pytest.raises(mcdf.McdfFormatError):
                mcdf.import_image(path)
            result = run_cli("import", path, "-o", tmp_path / "out.mcdf", timeout=30)
        else:
            with pytest.raises(mcdf.InputImageError, match="FIFO"):
                mcdf.load_image(path)
            result = run_cli("encode", path, "-o", tmp_path / "out.mcdf", timeout=30)
    assert_one_line(result, name)


def test_a_fifo_in_an_export_folder_is_refused_without_blocking(tmp_path):
    image = small_image()
    for fmt in ("ktx2", "png-set"):
        folder = tmp_path / fmt
        mcdf.export_image(image, folder, format=fmt)
        texture = next(p for p in folder.iterdir() if p.name.startswith("mcdf_"))
        texture.unlink()
        fifo(texture)
        with no_hang(), pytest.raises(mcdf.McdfFormatError) as info:
            mcdf.import_image(folder)
        assert str(info.value).startswith(f"{texture}: is a FIFO"), info.value
        (folder / "mcdf.json").rename(folder / "saved.json")
        fifo(folder / "mcdf.json")
        with no_hang(), pytest.raises(mcdf.McdfFormatError):
            mcdf.import_image(folder)


def test_a_fifo_among_pipeline_inputs_and_stamps_does_not_block(tmp_path):
    (tmp_path / "in").mkdir()
    Image.fromarray(testing.smiley(32)).save(tmp_path / "in" / "a.png")
    fifo(tmp_path / "in" / "b.png")
    (tmp_path / "out" / pipeline.STAMP_DIR).mkdir(parents=True)
    fifo(tmp_path / "out" / pipeline.STAMP_DIR / "a.json")
    config = tmp_path / "batch.toml"
    config.write_text('[input]\npaths = ["in/a.png", "in/*.png"]\n[encode]\nsize = 16\n[output]\ndir = "out"\n'
                      '[run]\nexecutor = "inprocess"\nprogress = false\n')
    with no_hang(30):
        summary = pipeline.run(config)
    assert summary["counts"]["done"] == 1 and (tmp_path / "out" / "a.mcdf").is_file()
    fifo(tmp_path / "fifo.toml")
    with no_hang(), pytest.raises(pipeline.ConfigError, match="FIFO"):
        pipeline.load_config(tmp_path / "fifo.toml")


# --------------------------------------------------------------------------- links and names


def test_import_does_not_follow_links_out_of_an_export_folder(tmp_path):
    image = small_image()
    good = tmp_path / "good"
    mcdf.export_image(image, good, format="png-set")
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    for fmt in ("png-set", "ktx2"):
        folder = tmp_path / f"linked-{fmt}"
        mcdf.export_image(image, folder, format=fmt)
        texture = next(p for p in sorted(folder.iterdir()) if p.name.startswith("mcdf_"))
        texture.rename(outside / texture.name)
        texture.symlink_to(outside / texture.name)
        with pytest.raises(mcdf.McdfFormatError) as info:
            mcdf.import_image(folder)
        assert str(info.value).startswith(f"{texture}: ") and "symbolic link" in str(info.value), info.value
        sidecar = folder / "mcdf.json"
        sidecar.rename(outside / f"{fmt}.json")
        sidecar.symlink_to(outside / f"{fmt}.json")
        with pytest.raises(mcdf.McdfFormatError):
            mcdf.import_image(folder)
    assert mcdf.import_image(good).width == image.width


def test_a_linked_stamps_folder_is_refused(tmp_path):
    """Before: stamps were written and deleted through the link, outside the output folder."""
    (tmp_path / "in").mkdir()
    Image.fromarray(testing.smiley(32)).save(tmp_path / "in" / "a.png")
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "a.json").write_text("precious")
    (victim / ".a.json.abcdefgh.tmp").write_text("precious too")
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / pipeline.STAMP_DIR).symlink_to(victim)
    config = tmp_path / "batch.toml"
    config.write_text('[input]\npaths = ["in"]\n[encode]\nsize = 16\n[output]\ndir = "out"\n'
                      '[run]\nexecutor = "inprocess"\nprogress = false\n')
    with pytest.raises(pipeline.ConfigError, match="is a symbolic link"):
        pipeline.run(config)
    result = run_cli("pipeline", "run", config, memory=None)
    assert_one_line(result, "batch.toml", ".mcdf-stamps is a symbolic link")
    assert sorted(p.name for p in victim.iterdir()) == [".a.json.abcdefgh.tmp", "a.json"]
    assert (victim / "a.json").read_text() == "precious" and not (tmp_path / "out" / "a.mcdf").exists()


def test_inputs_whose_stem_is_dots_get_their_whole_name(tmp_path):
    """``...png`` has the stem ``..``: its export folder was ``OUT/..``, the output folder's parent."""
    (tmp_path / "in").mkdir()
    for name in ("...png", "..png", "a.png"):
        Image.fromarray(testing.smiley(32)).save(tmp_path / "in" / name, format="PNG")
    config = tmp_path / "batch.toml"
    config.write_text('[input]\npaths = ["in/...png", "in/..png", "in/a.png"]\n[encode]\nsize = 16\n'
                      '[output]\ndir = "out"\n[[output.export]]\nformat = "png-set"\n'
                      '[run]\nexecutor = "inprocess"\nprogress = false\n')
    summary = pipeline.run(config)
    assert summary["counts"]["done"] == 3
    assert sorted(i["name"] for i in summary["items"]) == ["...png", "..png", "a"]
    for item in summary["items"]:
        for rel in item["outputs"]:
            target = (tmp_path / "out" / rel)
            assert target.exists() and target.resolve().is_relative_to(tmp_path / "out") and target.resolve() != (
                tmp_path / "out").resolve()
    assert mcdf.import_image(tmp_path / "out" / "...png").width == 16


def test_glob_and_folder_inputs_do_not_follow_link_loops(tmp_path):
    """Before: ``**`` followed links to folders, and a few loops made it run for ever."""
    root = tmp_path / "in"
    (root / "a" / "b").mkdir(parents=True)
    for rel in ("x.png", "a/y.png", "a/b/z.png"):
        Image.fromarray(testing.smiley(16)).save(root / rel)
    for i, target in enumerate(("..", "../..", ".", "../a")):
        (root / "a" / "b" / f"loop{i}").symlink_to(target)
        (root / "a" / f"loop{i}").symlink_to(target)
    config = tmp_path / "batch.toml"
    for paths in ('["in/**/*.png"]', '["in"]'):
        config.write_text(f'[input]\npaths = {paths}\nrecursive = true\n[encode]\nsize = 8\n[output]\ndir = "out"\n')
        with no_hang(20):
            loaded = pipeline.load_config(config)
        assert sorted(p.name for p in loaded.input.files) == ["x.png", "y.png", "z.png"], paths


# --------------------------------------------------------------------------- tracebacks


@pytest.mark.parametrize("warnings", [1, None, {"a": 1}, "one message", [1, "text", None]])
def test_inspect_of_odd_info_warnings(tmp_path, warnings):
    """Before: ``"warnings": 1`` or ``null`` in iNFO broke ``mcdf inspect`` with a TypeError."""
    path = tmp_path / "w.mcdf"
    mcdf.write_mcdf(small_image(warnings=warnings), path)
    facts = describe(mcdf.read_mcdf(path), path=str(path))
    format_description(facts)
    json.dumps(facts)
    for args in (["inspect", path], ["inspect", path, "--json"]):
        result = CliRunner().invoke(cli, list(map(str, args)))
        assert result.exit_code == 0 and result.exception is None, result.output


def sidecar_variant(tmp_path, edit) -> Path:
    folder = tmp_path / "set"
    if not folder.exists():
        mcdf.export_image(small_image(), folder, format="png-set")
    sidecar = json.loads((folder / "mcdf.json").read_text())
    edit(sidecar)
    (folder / "mcdf.json").write_text(json.dumps(sidecar))
    return folder


@pytest.mark.parametrize("value", [[], {}, None, 8, ["RGBA8"]])
def test_a_sidecar_texture_format_that_is_not_a_string(tmp_path, value):
    """Before: ``"format": []`` broke ``mcdf import`` (TypeError: unhashable type)."""
    folder = sidecar_variant(tmp_path, lambda s: s["textures"][0].update(format=value))
    with pytest.raises(mcdf.McdfFormatError, match="format must be"):
        mcdf.import_image(folder)


@pytest.mark.parametrize("edit, message", [
    (lambda s: s.update(format="nope"), "mcdf.json: format 'nope' is not one any exporter reads"),
    (lambda s: s.pop("format"), 'mcdf.json: has no "format" key'),
    (lambda s: s.update(format=7), "mcdf.json: format 7 is not one any exporter reads"),
])
def test_a_bad_mcdf_json_says_what_is_wrong(tmp_path, edit, message):
    """Before: "not a file or folder any exporter reads" for all of these."""
    folder = sidecar_variant(tmp_path, edit)
    with pytest.raises(mcdf.McdfFormatError, match=message):
        mcdf.import_image(folder)
    (folder / "mcdf.json").write_bytes(b"{not json")
    with pytest.raises(mcdf.McdfFormatError, match="mcdf.json: not UTF-8 JSON"):
        mcdf.import_image(folder)
    (folder / "mcdf.json").unlink()
    with pytest.raises(mcdf.McdfFormatError, match="a folder without mcdf.json"):
        mcdf.import_image(folder)


@pytest.mark.parametrize("fmt, edit", [
    ("png-set", lambda s: s["params"].update(outline_spread=1e308)),
    ("png-set", lambda s: s["params"].update(relsdf_base=1e300)),
])
def test_imports_refuse_numbers_binary32_cannot_hold(tmp_path, fmt, edit):
    """Before: 1e308 passed the check and overflowed to inf: ``mcdf import`` wrote a file no reader accepts."""
    folder = sidecar_variant(tmp_path, edit)
    result = run_cli("import", folder, "-o", tmp_path / "x.mcdf", memory=None)
    assert_one_line(result, "mcdf.json", "binary32")
    assert not (tmp_path / "x.mcdf").exists()
    with pytest.raises(ValueError, match="binary32"):
        RenderParameters(relsdf_base=1e300)


def test_an_exr_whose_header_is_not_utf8(tmp_path):
    """Before: a bare "'utf-8' codec can't decode byte 0xff ..." message (or a traceback)."""
    mcdf.export_image(small_image(), tmp_path / "a.exr", format="exr")
    data = (tmp_path / "a.exr").read_bytes()
    for old, new in ((b"fields.R\x00", b"fields.\xff\x00"), (b"compression\x00", b"compr\xffssion\x00")):
        (tmp_path / "b.exr").write_bytes(data.replace(old, new, 1))
        with pytest.raises(mcdf.McdfFormatError) as info:
            mcdf.import_image(tmp_path / "b.exr")
        message = str(info.value)
        assert message.startswith(f"{tmp_path / 'b.exr'}: ") and "is not UTF-8 text" in message
        assert "codec" not in message


def test_an_eps_named_png_never_reaches_ghostscript(tmp_path):
    path = tmp_path / "evil.png"
    path.write_bytes(b"%!PS-Adobe-3.0 EPSF-3.0\n%%BoundingBox: 0 0 10 10\nnewpath 0 0 moveto showpage\n")
    with pytest.raises(mcdf.InputImageError, match="not an image Pillow can read"):
        mcdf.load_image(path)


def test_a_1000_deep_toml_array_is_a_config_error(tmp_path):
    """Before: RecursionError traceback from tomllib."""
    config = tmp_path / "deep.toml"
    config.write_text("[input]\npaths = " + "[" * 1000 + "]" * 1000 + '\n[output]\ndir = "out"\n')
    with pytest.raises(pipeline.ConfigError, match="nested too deeply"):
        pipeline.load_config(config)
    result = run_cli("pipeline", "check", config, memory=None)
    assert_one_line(result, "deep.toml", "nested too deeply")


def test_a_read_only_output_folder_does_not_break_the_summary(tmp_path):
    """Before: the summary.json write raised PermissionError with a traceback.

    Root writes into read-only folders, so as root (CI) the run goes without the
    capabilities that let it (util-linux ``setpriv`` drops them from the bounding set).
    """
    (tmp_path / "in").mkdir()
    Image.fromarray(testing.smiley(32)).save(tmp_path / "in" / "a.png")
    (tmp_path / "out").mkdir()
    config = tmp_path / "batch.toml"
    config.write_text('[input]\npaths = ["in"]\n[encode]\nsize = 16\n[output]\ndir = "out"\n'
                      '[run]\nexecutor = "inprocess"\nprogress = false\n')
    prefix = ["setpriv", "--bounding-set=-dac_override,-dac_read_search", "--"] if os.geteuid() == 0 else []
    (tmp_path / "out").chmod(0o555)
    try:
        result = subprocess.run([*prefix, sys.executable, "-m", "mcdf.cli", "pipeline", "run", str(config)],
                                capture_output=True, text=True, timeout=60)
    finally:
        (tmp_path / "out").chmod(0o755)
    assert result.returncode in (1, 2) and "Traceback" not in result.stderr, result.stderr
    assert "Permission denied" in result.stderr, result.stderr
    assert not (tmp_path / "out" / "a.mcdf").exists()


def test_a_summary_that_cannot_be_written_is_one_line_after_the_items(tmp_path):
    """summary.json is a folder (as a full disk, the write fails): the items are written, then one error."""
    (tmp_path / "in").mkdir()
    Image.fromarray(testing.smiley(32)).save(tmp_path / "in" / "a.png")
    (tmp_path / "out" / "summary.json").mkdir(parents=True)
    (tmp_path / "out" / "summary.json" / "keep").write_text("x")
    config = tmp_path / "batch.toml"
    config.write_text('[input]\npaths = ["in"]\n[encode]\nsize = 16\n[output]\ndir = "out"\n'
                      '[run]\nexecutor = "inprocess"\nprogress = false\n')
    with pytest.raises(mcdf.McdfError, match="summary.json: cannot write the summary") as info:
        pipeline.run(config)
    assert info.value.summary["counts"]["done"] == 1
    assert mcdf.read_mcdf(tmp_path / "out" / "a.mcdf").width == 16
    result = run_cli("pipeline", "run", config, "--force", memory=None)
    assert_one_line(result, "summary.json: cannot write the summary")


def test_names_that_are_not_text_print_under_a_strict_locale(tmp_path):
    name = os.fsdecode(b"sprite\xff\xc3\xa9.png")
    assert display_path(tmp_path / name, encoding="ascii").endswith("sprite\\xff\\u00e9.png")
    assert display_path(name, encoding="utf-8") == "sprite\\xff\u00e9.png"
    assert display_text("a \udcff b \U0001f600", encoding="ascii") == "a \\xff b \\U0001f600"
    display_path(tmp_path / name).encode(sys.stdout.encoding or "ascii")
    Image.fromarray(testing.smiley(32)).save(tmp_path / name, format="PNG")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("LC_", "LANG", "PYTHONIOENCODING"))}
    env.update(LC_ALL="C", PYTHONUTF8="0")
    result = run_cli("encode", tmp_path / name, "-o", tmp_path / "x.mcdf", "--size", 16, memory=None, env=env)
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr


# --------------------------------------------------------------------------- stamps


def test_the_stamp_hashes_the_bytes_that_were_encoded(tmp_path):
    """Before: the plan hashed the input, the encoder read it later: a file swapped in between was encoded
    and stamped with the old hash, and the next run called that stale output up to date."""
    from mcdf.pipeline.item import process_item
    from mcdf.pipeline.planning import plan as make_plan

    (tmp_path / "in").mkdir()
    Image.fromarray(testing.draw(32, [testing.disc(16, 16, 12, testing.RED)])).save(tmp_path / "in" / "a.png")
    config_path = tmp_path / "batch.toml"
    config_path.write_text('[input]\npaths = ["in"]\n[encode]\nsize = 16\n[output]\ndir = "out"\n'
                           '[run]\nexecutor = "inprocess"\nprogress = false\n')
    config = pipeline.load_config(config_path)
    the_plan = make_plan(config)
    (item,) = the_plan.todo
    # the input is swapped after the plan, before the item reads it
    Image.fromarray(testing.draw(32, [testing.disc(16, 16, 12, testing.BLUE)])).save(tmp_path / "in" / "a.png")
    result = process_item(item, config)
    assert result["status"] == "done"
    stamp = json.loads((tmp_path / "out" / pipeline.STAMP_DIR / "a.json").read_text())
    import hashlib

    assert stamp["input_sha256"] == hashlib.sha256((tmp_path / "in" / "a.png").read_bytes()).hexdigest()
    assert stamp["input_sha256"] != item.input_sha256
    lut = mcdf.read_mcdf(tmp_path / "out" / "a.mcdf").lut.tolist()
    assert list(testing.BLUE)[:3] in [c[:3] for c in lut]  # what was encoded is the new file
    again = make_plan(config)
    assert [i.name for i in again.skipped] == ["a"]  # the output matches the input now: up to date
    Image.fromarray(testing.draw(32, [testing.disc(16, 16, 12, testing.GREEN)])).save(tmp_path / "in" / "a.png")
    assert [i.name for i in make_plan(config).todo] == ["a"]
