"""``mcdf export`` / ``mcdf import``: exact round trips, one-line errors, batches, atomic outputs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import mcdf
import mcdf.pluginmanager
import mcdf.atomic
from mcdf import hookimpl, testing
from mcdf import export as export_module
from mcdf.cli import cli
from mcdf.formats import png_set
from mcdf.formats.mcdf_container import encode_bytes
from mcdf.pluginmanager import build_registry, make_plugin_manager


@pytest.fixture
def runner():
    return CliRunner()


@pytest.fixture(scope="module")
def sprites(tmp_path_factory) -> dict[str, Path]:
    """Three real .mcdf files: 8-bit RelSDF, 16-bit, and one without an outline."""
    folder = tmp_path_factory.mktemp("sprites")
    rgba = testing.smiley(96)
    files = {
        "smiley": mcdf.encode(rgba, size=48),
        "deep": mcdf.encode(rgba, size=40, bits=16),
        "flat": mcdf.encode(rgba, size=32, outline_metric="none"),
    }
    paths = {}
    for name, image in files.items():
        paths[name] = folder / f"{name}.mcdf"
        mcdf.write_mcdf(image, paths[name])
    return paths


def run(runner, *args):
    return runner.invoke(cli, [str(a) for a in args], catch_exceptions=False)


def one_error_line(result) -> str:
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mcdf: error: "), result.output
    assert "Traceback" not in result.output
    return lines[0]


def test_help_has_examples(runner):
    for command in ("export", "import"):
        result = run(runner, command, "--help")
        assert result.exit_code == 0 and "Examples:" in result.output
    assert "[exr|ktx2|png-set]" in run(runner, "export", "--help").output


@pytest.mark.parametrize("fmt, layout, target", [
    ("png-set", None, "smiley-png"), ("png-set", "separate", "s"), ("png-set", "packed", "p"),
    ("ktx2", None, "smiley-ktx2"), ("ktx2", "paper", "k"), ("exr", None, "smiley.exr")])
def test_export_then_import_gives_back_the_same_file(runner, sprites, tmp_path, fmt, layout, target):
    out = tmp_path / target
    args = ["export", sprites["smiley"], "--format", fmt, "-o", out] + (["--layout", layout] if layout else [])
    result = run(runner, *args)
    assert result.exit_code == 0, result.output
    assert result.output.startswith(f"{sprites['smiley']} -> {out} ({fmt}")
    back = tmp_path / "back.mcdf"
    result = run(runner, "import", out, "-o", back)
    assert result.exit_code == 0, result.output
    assert back.read_bytes() == sprites["smiley"].read_bytes()


def test_16_bit_files_go_through_the_separate_layout_and_not_the_papers(runner, sprites, tmp_path):
    result = run(runner, "export", sprites["deep"], "--format", "png-set", "-o", tmp_path / "paper")
    assert result.exit_code == 2
    assert one_error_line(result) == (f"mcdf: error: {sprites['deep']}: the paper layout holds 8-bit fields; this "
                                      "file has 16-bit samples (use the separate layout)")
    assert not (tmp_path / "paper").exists()
    for fmt in ("png-set", "ktx2"):
        out = tmp_path / fmt
        assert run(runner, "export", sprites["deep"], "--format", fmt, "--layout", "separate", "-o", out).exit_code == 0
        assert run(runner, "import", out, "-o", tmp_path / f"{fmt}.mcdf").exit_code == 0
        assert (tmp_path / f"{fmt}.mcdf").read_bytes() == sprites["deep"].read_bytes()


def test_layout_option_errors(runner, sprites, tmp_path):
    result = run(runner, "export", sprites["smiley"], "--format", "exr", "--layout", "paper", "-o", tmp_path / "a.exr")
    assert result.exit_code == 2 and "--layout: the exr format has no texture layouts" in one_error_line(result)
    result = run(runner, "export", sprites["smiley"], "--format", "ktx2", "--layout", "tiled", "-o", tmp_path / "k")
    assert result.exit_code == 2
    assert "--layout: the ktx2 format writes layout separate, paper, packed, not 'tiled'" in one_error_line(result)
    result = runner.invoke(cli, ["export", str(sprites["smiley"]), "--format", "gif", "-o", str(tmp_path / "x")])
    assert result.exit_code == 2 and "'gif' is not one of" in result.output
    assert list(tmp_path.iterdir()) == []


def test_bad_exports_are_one_line_errors_naming_the_file(runner, sprites, tmp_path):
    out = tmp_path / "set"
    run(runner, "export", sprites["smiley"], "--format", "png-set", "-o", out)
    sidecar = out / "mcdf.json"
    meta = json.loads(sidecar.read_text())
    meta["lut_size"] = "three"
    sidecar.write_text(json.dumps(meta))
    result = run(runner, "import", out, "-o", tmp_path / "x.mcdf")
    assert result.exit_code == 2
    assert one_error_line(result) == f"mcdf: error: {sidecar}: lut_size must be an integer in 1..256, got 'three'"
    sidecar.write_text('{"format": "png-set", ')  # truncated: still recognised, and reported
    assert f"{sidecar}: not UTF-8 JSON" in one_error_line(run(runner, "import", out, "-o", tmp_path / "x.mcdf"))
    exr = tmp_path / "a.exr"
    run(runner, "export", sprites["smiley"], "--format", "exr", "-o", exr)
    exr.write_bytes(exr.read_bytes()[:-100])
    result = run(runner, "import", exr, "-o", tmp_path / "x.mcdf")
    assert result.exit_code == 2 and f"{exr}: corrupt or unreadable OpenEXR file" in one_error_line(result)
    result = run(runner, "import", sprites["smiley"], "-o", tmp_path / "x.mcdf")
    assert result.exit_code == 2 and "not a file or folder any exporter reads" in one_error_line(result)
    result = run(runner, "import", tmp_path / "none", "-o", tmp_path / "x.mcdf")
    assert result.exit_code == 2 and "none: no such file or folder" in one_error_line(result)
    assert not (tmp_path / "x.mcdf").exists()


def test_a_batch_with_one_bad_input_writes_the_others(runner, sprites, tmp_path):
    bad = tmp_path / "broken.mcdf"
    bad.write_bytes(b"not an mcdf file")
    out = tmp_path / "textures"
    result = run(runner, "export", sprites["smiley"], bad, sprites["flat"], "--format", "ktx2", "-o", out)
    assert result.exit_code == 1
    assert f"mcdf: error: {bad}: not an .mcdf file (bad signature)" in result.output
    assert "1 of 3 inputs failed" in result.output and "Traceback" not in result.output
    assert sorted(p.name for p in out.iterdir()) == ["flat", "smiley"]  # no partial or temporary folders
    result = run(runner, "export", sprites["smiley"], sprites["deep"], "--format", "exr", "-o", out)
    assert result.exit_code == 0 and sorted(p.name for p in out.iterdir()) == ["deep.exr", "flat", "smiley",
                                                                                "smiley.exr"]
    back = tmp_path / "back"
    inputs = [out / "smiley", out / "flat", out / "deep.exr", bad]
    result = run(runner, "import", *inputs, "-o", back)
    assert result.exit_code == 1 and "1 of 4 inputs failed" in result.output
    assert sorted(p.name for p in back.iterdir()) == ["deep.mcdf", "flat.mcdf", "smiley.mcdf"]
    for name in ("smiley", "flat", "deep"):
        assert (back / f"{name}.mcdf").read_bytes() == sprites[name].read_bytes()


def test_a_failed_export_leaves_no_partial_folder_and_the_old_one_intact(runner, sprites, tmp_path, monkeypatch):
    out = tmp_path / "sprite"
    assert run(runner, "export", sprites["smiley"], "--format", "png-set", "-o", out).exit_code == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    real, calls = png_set.png_bytes, []

    def failing(texture):
        calls.append(1)
        if len(calls) == 2:
            raise OSError("disk full")
        return real(texture)

    monkeypatch.setattr(png_set, "png_bytes", failing)
    result = run(runner, "export", sprites["flat"], "--format", "png-set", "-o", out)
    assert result.exit_code == 2 and one_error_line(result) == f"mcdf: error: {sprites['flat']}: disk full"
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sprite"]
    monkeypatch.undo()
    # exporting again over an export folder replaces it (one input and an existing export: not a batch)
    result = run(runner, "export", sprites["flat"], "--format", "png-set", "--layout", "packed", "-o", out)
    assert result.exit_code == 0 and result.output.startswith(f"{sprites['flat']} -> {out} ")
    assert json.loads((out / "mcdf.json").read_text())["layout"] == "packed"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sprite"]


def test_a_folder_that_is_not_an_export_is_never_replaced(runner, sprites, tmp_path):
    keep = tmp_path / "keep"
    keep.mkdir()
    (keep / "mcdf.json").write_text("{}")
    (keep / "notes.txt").write_text("mine")
    result = run(runner, "export", sprites["smiley"], "--format", "ktx2", "-o", keep)
    assert result.exit_code == 2 and "holds files other than an mcdf export" in one_error_line(result)
    assert sorted(p.name for p in keep.iterdir()) == ["mcdf.json", "notes.txt"]


def test_third_party_exporters_appear_in_format_and_import(runner, sprites, tmp_path, monkeypatch):
    def write_raw(image, path, *, layout=None):
        mcdf.atomic.atomic_write_bytes(path, b"RAW!" + encode_bytes(image))

    def read_raw(path):
        return mcdf.formats.mcdf_container.decode_bytes(Path(path).read_bytes()[4:], name=str(path))

    class RawPlugin:
        @hookimpl
        def mcdf_register_stages(self, register):
            register("exporter", "raw", write_raw, load=read_raw, suffix=".raw", layouts=(),
                     accept=lambda p: Path(p).is_file() and Path(p).read_bytes()[:4] == b"RAW!")

    pm = make_plugin_manager(autoload=False)
    pm.register(RawPlugin(), name="raw-plugin")
    registry = build_registry(pm)
    monkeypatch.setattr(mcdf.pluginmanager, "default_registry", lambda: registry)
    monkeypatch.setattr(export_module, "default_registry", lambda: registry)
    assert "[exr|ktx2|png-set|raw]" in run(runner, "export", "--help").output
    out = tmp_path / "out"
    result = run(runner, "export", sprites["smiley"], sprites["flat"], "--format", "raw", "-o", out)
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == ["flat.raw", "smiley.raw"]
    result = run(runner, "import", out / "smiley.raw", "-o", tmp_path / "back.mcdf")
    assert result.exit_code == 0 and (tmp_path / "back.mcdf").read_bytes() == sprites["smiley"].read_bytes()


def test_library_api_is_exported_from_the_package(sprites, tmp_path):
    image = mcdf.read_mcdf(sprites["flat"])
    mcdf.export_image(image, tmp_path / "t", format="ktx2", layout="packed")
    assert np.array_equal(mcdf.import_image(tmp_path / "t").region_indices, image.region_indices)
    with pytest.raises(mcdf.StageError, match="no exporter stage named 'bmp'"):
        mcdf.export_image(image, tmp_path / "b", format="bmp")
