"""The command line: exit codes, one-line errors, batches that survive bad items, atomic outputs."""

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

import mcdf
from mcdf import testing
from mcdf.cli import cli

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "openmoji"


@pytest.fixture
def runner():
    return CliRunner()


@pytest.fixture
def sprite(tmp_path) -> Path:
    path = tmp_path / "sprite.png"
    Image.fromarray(testing.smiley(96)).save(path)
    return path


def run(runner, *args):
    return runner.invoke(cli, [str(a) for a in args], catch_exceptions=False)


def test_version_and_help(runner):
    result = run(runner, "--version")
    assert result.exit_code == 0 and mcdf.__version__ in result.output
    for command in ("encode", "render", "inspect"):
        result = run(runner, command, "--help")
        assert result.exit_code == 0 and "Examples:" in result.output


def test_encode_render_inspect_round_trip(runner, sprite, tmp_path):
    out = tmp_path / "sprite.mcdf"
    result = run(runner, "encode", sprite, "-o", out, "--size", 48)
    assert result.exit_code == 0, result.output
    image = mcdf.read_mcdf(out)
    assert (image.width, image.height) == (48, 48)
    assert image.params.outline_metric == "relsdf3"  # the default 'relsdf' stores RelSDF 3 (metric 5, 1.6)
    head = out.read_bytes().index(b"HEAD") + 4
    assert out.read_bytes()[head : head + 2] == bytes([1, 6])  # HEAD.version 1.6

    png = tmp_path / "big.png"
    result = run(runner, "render", out, "-o", png, "--scale", 2.5, "--background", "white")
    assert result.exit_code == 0, result.output
    pixels = np.array(Image.open(png))
    assert pixels.shape == (240, 240, 4) and (pixels[..., 3] == 255).all()

    sheet = tmp_path / "sheet.png"
    result = run(runner, "inspect", out, "--channels", sheet)
    assert result.exit_code == 0
    assert "48x48 texels from a 96x96 source" in result.output and "problems: none" in result.output
    assert Image.open(sheet).size[0] > 0
    result = run(runner, "inspect", out, "--json")
    import json

    facts = json.loads(result.output)
    assert facts["width"] == 48 and len(facts["channels"]) == 9 and facts["problems"] == []


@pytest.mark.parametrize("metric, stored", [("df", "df"), ("sdf", "sdf"), ("none", "none"), ("relsdf1", "relsdf"),
                                            ("relsdf2", "relsdf2"), ("relsdf3", "relsdf3"), ("relsdf", "relsdf3")])
def test_encode_outline_metrics(runner, sprite, tmp_path, metric, stored):
    out = tmp_path / f"{metric}.mcdf"
    assert run(runner, "encode", sprite, "-o", out, "--outline-metric", metric, "--size", 32).exit_code == 0
    image = mcdf.read_mcdf(out)
    assert image.params.outline_metric == stored
    assert (image.outline is None) == (stored == "none")


def test_svg_input(runner, tmp_path):
    out = tmp_path / "cactus.mcdf"
    result = run(runner, "encode", EXAMPLES / "1F335.svg", "-o", out, "--size", 64)
    assert result.exit_code == 0, result.output
    image = mcdf.read_mcdf(out)
    assert image.source_size == (128, 128)  # rasterised at twice the field size
    assert image.lut.tolist() == [[0, 0, 0, 0], [177, 204, 51, 255]]  # transparent, green: black is outline
    assert image.params.outline_colour == (0, 0, 0, 255)


def test_bad_mcdf_is_a_one_line_error(runner, tmp_path):
    bad = tmp_path / "bad.mcdf"
    bad.write_bytes(b"not a file at all")
    for args in (("inspect", bad), ("render", bad, "-o", tmp_path / "x.png")):
        result = runner.invoke(cli, [str(a) for a in args])
        assert result.exit_code == 2
        lines = result.output.strip().splitlines()
        assert lines == [f"mcdf: error: {bad}: not an .mcdf file (bad signature)"]
    assert not (tmp_path / "x.png").exists()


def test_missing_and_unsupported_inputs(runner, tmp_path):
    result = runner.invoke(cli, ["encode", str(tmp_path / "none.png"), "-o", str(tmp_path / "a.mcdf")])
    assert result.exit_code == 2 and "none.png: no such file" in result.output
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    result = runner.invoke(cli, ["encode", str(text), "-o", str(tmp_path / "a.mcdf")])
    assert result.exit_code == 2 and "unsupported input type" in result.output
    fake = tmp_path / "fake.png"
    fake.write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    result = runner.invoke(cli, ["encode", str(fake), "-o", str(tmp_path / "a.mcdf")])
    assert result.exit_code == 2 and "fake.png" in result.output and "Traceback" not in result.output


def test_usage_errors_exit_2(runner, sprite, tmp_path):
    assert runner.invoke(cli, ["encode", str(sprite), "-o", str(tmp_path / "a.mcdf"), "--size", "0"]).exit_code == 2
    run(runner, "encode", sprite, "-o", tmp_path / "a.mcdf", "--size", 16)
    result = runner.invoke(cli, ["render", str(tmp_path / "a.mcdf"), "-o", str(tmp_path / "a.png"),
                                 "--background", "blurple"])
    assert result.exit_code == 2 and result.output.strip().count("\n") == 0 and "not a colour" in result.output
    result = runner.invoke(cli, ["render", str(tmp_path / "a.mcdf"), "-o", str(tmp_path / "a.png"),
                                 "--scale", "2", "--width", "10"])
    assert result.exit_code == 2


def test_batch_continues_past_a_bad_item(runner, sprite, tmp_path):
    bad = tmp_path / "broken.png"
    bad.write_bytes(b"nope")
    outdir = tmp_path / "fields"
    result = runner.invoke(cli, ["encode", str(bad), str(sprite), "-o", str(outdir) + "/", "--size", 32])
    assert result.exit_code == 1
    assert "broken.png" in result.output and "1 of 2 inputs failed" in result.output
    assert sorted(p.name for p in outdir.iterdir()) == ["sprite.mcdf"]  # no partial or temporary files
    mcdf.read_mcdf(outdir / "sprite.mcdf")


def test_outputs_are_written_atomically(runner, sprite, tmp_path, monkeypatch):
    out = tmp_path / "keep.mcdf"
    run(runner, "encode", sprite, "-o", out, "--size", 16)
    before = out.read_bytes()

    def explode(*args, **kwargs):
        raise OSError("disk full")

    import mcdf.formats.mcdf_container as container

    monkeypatch.setattr(container, "encode_bytes", lambda *a, **k: explode())
    result = runner.invoke(cli, ["encode", str(sprite), "-o", str(out), "--size", 32])
    assert result.exit_code == 2 and "disk full" in result.output
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.mcdf", "sprite.png"]


def test_outputs_get_the_usual_permissions(runner, sprite, tmp_path):
    import os
    import stat

    out = tmp_path / "perm.mcdf"
    run(runner, "encode", sprite, "-o", out, "--size", 16)
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o666 & ~mask
