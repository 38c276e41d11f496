"""``[[output.export]]``: engine textures per item, checked before any work, resumable, never half-written."""

from __future__ import annotations

import colorsys
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import tomllib
import types
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import mcdf
from mcdf import hookimpl, pipeline, testing
from mcdf.atomic import atomic_output
from mcdf.formats import sidecar
from mcdf.formats.mcdf_container import encode_bytes
from mcdf.pipeline import ConfigError, ExportConfig
from mcdf.pluginmanager import build_registry, make_plugin_manager

ROOT = Path(__file__).resolve().parents[2]

CONFIG = """
[input]
paths = ["sprites/*.png"]
[encode]
size = 32
{encode}
[output]
dir = "out"
{output}
[run]
executor = "inprocess"
progress = false
"""

PACKED = '[[output.export]]\nformat = "png-set"\nlayout = "packed"\ndir = "textures"\n'


def config_text(output: str = "", encode: str = "") -> str:
    return CONFIG.format(output=output, encode=encode)


def summary_of(tmp_path: Path) -> dict:
    return json.loads((tmp_path / "out" / pipeline.SUMMARY_NAME).read_text())


def assert_same_as_mcdf(export: Path, mcdf_file: Path) -> None:
    """The export reads back to exactly the image of the .mcdf written beside it."""
    assert encode_bytes(mcdf.import_image(export)) == encode_bytes(mcdf.read_mcdf(mcdf_file))


def layout_of(folder: Path) -> str:
    return json.loads((folder / "mcdf.json").read_text())["layout"]


def hidden(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def many_colours(size: int = 64, n: int = 20) -> np.ndarray:
    """A grid of ``n`` distinct colour squares: region indices past 15, which the packed layout cannot hold."""
    shapes, cell = [], size / 5
    for i in range(n):
        r, g, b = colorsys.hsv_to_rgb(i / n, 0.9 if i % 2 else 0.55, 0.95 if i % 3 else 0.7)
        x, y = i % 5 * cell, i // 5 * cell
        shapes.append(testing.polygon([(x, y), (x + cell, y), (x + cell, y + cell), (x, y + cell)],
                                      (int(r * 255), int(g * 255), int(b * 255), 255)))
    return testing.draw(size, shapes)


# --------------------------------------------------------------------------- outputs


def test_every_builtin_format_lands_where_expected_and_reads_back_exactly(sprites, write_config, tmp_path,
                                                                         mcdf_cli):
    path = write_config(config_text(
        '[[output.export]]\nformat = "png-set"\ndir = "textures"\n'
        '[[output.export]]\nformat = "ktx2"\ndir = "ktx"\nsuffix = "-tex"\n'
        '[[output.export]]\nformat = "exr"\n'
    ).replace('executor = "inprocess"', 'executor = "process"\nworkers = 2'))  # ExportConfig goes to workers
    result = mcdf_cli("pipeline", "run", path, "-v")
    assert result.exit_code == 0, result.output
    assert "sprites/a.png -> a.mcdf, textures/a, ktx/a-tex, a.exr" in result.stdout
    out = tmp_path / "out"
    summary = summary_of(tmp_path)
    assert summary["counts"]["done"] == 3
    for item in summary["items"]:
        name = item["name"]
        assert item["outputs"] == [f"{name}.mcdf", f"textures/{name}", f"ktx/{name}-tex", f"{name}.exr"]
        assert set(item["timings_s"]) == {"load", "encode", "write", "export"}
        assert layout_of(out / "textures" / name) == "paper"  # each format's default layout
        assert layout_of(out / "ktx" / f"{name}-tex") == "separate"
        assert sorted(p.name for p in (out / "textures" / name).iterdir()) == [
            "mcdf.json", "mcdf_fields.png", "mcdf_indices.png", "mcdf_outline.png"]
        for export in (out / "textures" / name, out / "ktx" / f"{name}-tex", out / f"{name}.exr"):
            assert_same_as_mcdf(export, out / f"{name}.mcdf")
    assert pipeline.STEPS == ("load", "encode", "write", "render", "export", "metrics")
    assert summary["totals_s"]["export"] > 0 and summary["mean_s"]["export"] > 0
    assert hidden(out / "textures") == [] and hidden(out / "ktx") == []


def test_the_layout_is_honoured(sprites, write_config, tmp_path):
    exports = "".join(f'[[output.export]]\nformat = "png-set"\nlayout = "{layout}"\ndir = "png"\nsuffix = "-{layout}"\n'
                      for layout in ("separate", "paper", "packed"))
    path = write_config(config_text(exports + '[[output.export]]\nformat = "ktx2"\nlayout = "packed"\ndir = "ktx"\n'))
    summary = pipeline.run(path)
    assert summary["counts"]["done"] == 3
    out = tmp_path / "out"
    textures = {"separate": ["mcdf_fields", "mcdf_indices", "mcdf_lut", "mcdf_outline"],
                "paper": ["mcdf_fields", "mcdf_indices", "mcdf_outline"],
                "packed": ["mcdf_fields", "mcdf_lut", "mcdf_outline"]}
    for name in "abc":
        for layout, files in textures.items():
            folder = out / "png" / f"{name}-{layout}"
            meta = json.loads((folder / "mcdf.json").read_text())
            assert (meta["format"], meta["layout"], meta["layout_code"]) == (
                "png-set", layout, mcdf.layouts.LAYOUT_CODES[layout])
            assert sorted(p.name for p in folder.iterdir()) == ["mcdf.json"] + [f"{t}.png" for t in files]
            assert_same_as_mcdf(folder, out / f"{name}.mcdf")
        assert layout_of(out / "ktx" / name) == "packed"
        assert sorted(p.name for p in (out / "ktx" / name).iterdir()) == ["mcdf.json"] + [
            f"{t}.ktx2" for t in textures["packed"]]
        assert_same_as_mcdf(out / "ktx" / name, out / f"{name}.mcdf")


def test_16_bit_fields_export_in_the_separate_layout_and_fail_in_packed(sprites, write_config, tmp_path):
    exports = ('[[output.export]]\nformat = "png-set"\nlayout = "separate"\ndir = "png"\n'
               '[[output.export]]\nformat = "exr"\ndir = "exr"\n')
    path = write_config(config_text(exports, encode="bits = 16"))
    assert pipeline.run(path)["counts"]["done"] == 3
    out = tmp_path / "out"
    assert mcdf.read_mcdf(out / "a.mcdf").region_fields.dtype == np.uint16
    for name in "abc":
        assert_same_as_mcdf(out / "png" / name, out / f"{name}.mcdf")
        assert_same_as_mcdf(out / "exr" / f"{name}.exr", out / f"{name}.mcdf")
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and "summary" not in p.name
              and pipeline.STAMP_DIR not in p.parts}

    path.write_text(config_text(exports + PACKED, encode="bits = 16"))
    lines = []
    summary = pipeline.run(path, report=lines.append)
    assert summary["counts"] == {"inputs": 3, "done": 0, "skipped": 0, "failed": 3, "not_run": 0}
    for failure in summary["failed"]:
        assert failure["step"] == "export"
        assert failure["error"].endswith("export 3 (png-set, layout packed): the packed layout holds 8-bit fields; "
                                         "this file has 16-bit samples (use the separate layout)")
    assert len(lines) == 3 and all("\n" not in line for line in lines)
    assert not (out / "textures").exists()  # refused before any output of the item was written
    assert {p: p.stat().st_mtime_ns for p in before} == before


def test_mcdf_false_with_only_exports_is_valid(sprites, write_config, tmp_path):
    path = write_config(config_text('mcdf = false\n[[output.export]]\nformat = "exr"\ndir = "exr"\n'))
    config = pipeline.load_config(path)
    assert not config.output.mcdf and config.outputs("a") == ["exr/a.exr"]
    summary = pipeline.run(config)
    assert summary["counts"]["done"] == 3
    out = tmp_path / "out"
    assert not list(out.glob("*.mcdf"))
    for item in summary["items"]:
        assert item["outputs"] == [f"exr/{item['name']}.exr"]
        # "write": the encoded image kept in the stamps folder, so a later export change exports only
        assert set(item["timings_s"]) == {"load", "encode", "write", "export"}
        assert (out / pipeline.STAMP_DIR / f"{item['name']}.mcdf").is_file()
        assert mcdf.import_image(out / "exr" / f"{item['name']}.exr").width == 32
    assert pipeline.run(path)["counts"]["skipped"] == 3


def test_allow_outside_lets_an_export_folder_leave_the_output_folder(sprites, write_config, tmp_path):
    path = write_config(config_text('allow_outside = true\n[[output.export]]\nformat = "ktx2"\ndir = "../engine"\n'))
    assert pipeline.run(path)["counts"]["done"] == 3
    assert_same_as_mcdf(tmp_path / "engine" / "b", tmp_path / "out" / "b.mcdf")
    assert pipeline.run(path)["counts"]["skipped"] == 3


# --------------------------------------------------------------------------- up-to-date stamps


def test_a_rerun_skips_exports_that_are_up_to_date_and_a_changed_export_reruns(sprites, write_config, tmp_path):
    path = write_config(config_text(PACKED))
    assert pipeline.run(path)["counts"]["done"] == 3
    out = tmp_path / "out"

    def written():
        return {p.relative_to(out).as_posix(): p.stat().st_mtime_ns for p in (out / "textures").rglob("*")}

    before = written()
    second = pipeline.run(path)
    assert second["counts"] == {"inputs": 3, "done": 0, "skipped": 3, "failed": 0, "not_run": 0}
    assert second["items"][0]["outputs"] == ["a.mcdf", "textures/a"]
    assert written() == before

    # Naming the default layout is the same settings as naming none; another layout is not.
    path.write_text(config_text(PACKED.replace("packed", "paper")))
    assert pipeline.run(path)["counts"]["done"] == 3
    assert layout_of(out / "textures" / "a") == "paper"
    path.write_text(config_text(PACKED.replace('layout = "packed"\n', "")))
    assert pipeline.run(path)["counts"]["skipped"] == 3
    path.write_text(config_text(PACKED))
    third = pipeline.run(path)
    assert third["counts"]["done"] == 3
    assert all(layout_of(out / "textures" / n) == "packed" for n in "abc")
    assert sorted(p.name for p in (out / "textures" / "a").iterdir()) == [
        "mcdf.json", "mcdf_fields.png", "mcdf_lut.png", "mcdf_outline.png"]  # the paper export replaced whole

    # A missing export folder re-runs its item only.
    shutil.rmtree(out / "textures" / "b")
    assert [i["name"] for i in pipeline.run(path)["items"] if i["status"] == "done"] == ["b"]
    assert_same_as_mcdf(out / "textures" / "b", out / "b.mcdf")

    # Other export settings re-run too: a new dir, a new format.
    path.write_text(config_text(PACKED.replace('"textures"', '"tex2"')))
    assert pipeline.run(path)["counts"]["done"] == 3 and (out / "tex2" / "c" / "mcdf.json").is_file()
    path.write_text(config_text(PACKED.replace('"png-set"', '"ktx2"')))
    assert pipeline.run(path)["counts"]["done"] == 3 and json.loads(
        (out / "textures" / "c" / "mcdf.json").read_text())["format"] == "ktx2"


# --------------------------------------------------------------------------- config errors

# Each case: what follows HEAD (lines 1-4), and the expected "FILE:LINE: KEY: message".
HEAD = '[input]\npaths = ["sprites/*.png"]\n[output]\ndir = "out"\n'
BAD = {
    "unknown key": ('[[output.export]]\nformat = "png-set"\nlayuot = "packed"\n',
                    r"config.toml:7: output\.export\[0\]\.layuot: unknown key \(allowed: format, layout, dir, suffix\); "
                    r"did you mean 'layout'\?"),
    "missing format": ('[[output.export]]\ndir = "textures"\n',
                       r"config.toml:5: output\.export\[0\]\.format: missing \(required\)"),
    "format not a string": ("[[output.export]]\nformat = 3\n",
                            r"config.toml:6: output\.export\[0\]\.format: must be the name of an exporter stage "
                            r"\(a string\), got 3"),
    "unknown format": ('[[output.export]]\nformat = "tga"\n',
                       r"config.toml:6: output\.export\[0\]\.format: no exporter stage named 'tga' "
                       r"\(available: exr, ktx2, png-set"),
    "unknown layout": ('[[output.export]]\nformat = "png-set"\nlayout = "tiled"\n',
                       r"config.toml:7: output\.export\[0\]\.layout: the png-set format writes layout separate, paper, "
                       r"packed, not 'tiled' \(plugin exporters\)"),
    "a layout the format does not take": ('[[output.export]]\nformat = "exr"\nlayout = "packed"\n',
                                          r"config.toml:7: output\.export\[0\]\.layout: the exr format has no texture "
                                          r"layouts \(got layout 'packed'\)"),
    "layout not a string": ('[[output.export]]\nformat = "ktx2"\nlayout = 2\n',
                            r"config.toml:7: output\.export\[0\]\.layout: must be a texture layout name \(a string\)"),
    "dir outside": ('[[output.export]]\nformat = "exr"\ndir = "../elsewhere"\n',
                    r"config.toml:7: output\.export\[0\]\.dir: must be a folder inside the output folder, got "
                    r"'\.\./elsewhere' \(output\.allow_outside = true allows others\)"),
    "absolute dir": ('[[output.export]]\nformat = "png-set"\ndir = "/tmp/mcdf-outside-export"\n',
                     r"config.toml:7: output\.export\[0\]\.dir: must be a folder inside the output folder"),
    "bad suffix": ('[[output.export]]\nformat = "png-set"\nsuffix = "a/b"\n',
                   r'config.toml:7: output\.export\[0\]\.suffix: must be a string of letters, digits and \._@\+-, '
                   r'got "a/b"'),
    "two exports, one path": ('[[output.export]]\nformat = "png-set"\ndir = "t"\n'
                              '[[output.export]]\nformat = "ktx2"\ndir = "t/"\n',
                              r"config.toml:8: output\.export\[1\]\.suffix: exports 1 and 2 would both write t/NAME; "
                              r"give one a different suffix"),
    "an export on a render": ('[[output.render]]\nscale = 2\n[[output.export]]\nformat = "png-set"\nsuffix = "@2x.png"\n',
                              r"config.toml:9: output\.export\[0\]\.suffix: render 1 and export 1 would both write "
                              r"NAME@2x\.png; give export 1 a different suffix"),
    "an export on the mcdf": ('[[output.export]]\nformat = "ktx2"\nsuffix = ".mcdf"\n',
                              r"config.toml:7: output\.export\[0\]\.suffix: output\.mcdf and export 1 would both write "
                              r"NAME\.mcdf; give export 1 a different suffix"),
    "a render inside an export folder": ('[[output.export]]\nformat = "png-set"\n[[output.render]]\nscale = 2\n'
                                         'dir = "b"\n',
                                         r"config.toml:9: output\.render\[0\]\.dir: render 1 of [abc]\.png would write "
                                         r"b/[abc]@2x\.png inside the export folder of export 1 of b\.png"),
    "one item's export on another's": ('[[output.export]]\nformat = "exr"\nsuffix = "-x"\n[[output.export]]\n'
                                       'format = "exr"\nsuffix = "-x-x"\ndir = "."\n',
                                       None),
    "an export on summary.json": ('[[output.render]]\nscale = 2\n[[output.export]]\nformat = "png-set"\n'
                                  'suffix = ".json"\ndir = "."\n', None),
    "not a table": ("export = 3\n",
                    r"config.toml:5: output\.export: must be a table \(\[output\.export\]\) or tables"),
    "nothing to write": ("mcdf = false\n",
                         r"config.toml:5: output\.mcdf: nothing to write: mcdf = false and no renders, exports, "
                         r"atlases or metrics"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_invalid_export_configs_give_one_error_with_file_line_and_key(case, sprites, write_config, tmp_path,
                                                                      mcdf_cli):
    extra, expected = BAD[case]
    if case == "an export on summary.json":  # an input named summary
        shutil.copy(sprites / "a.png", sprites / "summary.png")
        expected = (r"config.toml:10: output\.export\[0\]\.dir: export 1 of summary\.png would write summary\.json, "
                    r"which is summary\.json; give it a different dir or suffix")
    elif expected is None:  # needs inputs named so that one's export is another's: a.png and a-x.png
        shutil.copy(sprites / "a.png", sprites / "a-x.png")
        expected = (r"config.toml:11: output\.export\[1\]\.dir: export 1 of a-x\.png and export 2 of a\.png would "
                    r"both write a-x-x\.exr$")
    path = write_config(HEAD + extra)
    with pytest.raises(ConfigError, match=expected):
        pipeline.load_config(path)
    for command in ("check", "run"):
        result = mcdf_cli("pipeline", command, path)
        assert result.exit_code == 2
        lines = result.output.strip().splitlines()
        assert len(lines) == 1 and re.match(r"mcdf: error: .*config\.toml:\d+: ", lines[0]), result.output
    assert not (tmp_path / "out").exists() and not Path("/tmp/mcdf-outside-export").exists()


def test_a_single_export_table_is_one_export(sprites, write_config):
    config = pipeline.load_config(write_config(HEAD + '[output.export]\nformat = "ktx2"\n'))
    assert config.output.exports == (ExportConfig("ktx2", "separate", "", ".", ""),)
    assert config.outputs("a") == ["a.mcdf", "a"]
    with pytest.raises(ConfigError, match=r"config.toml:6: output\.export\.layout: the ktx2 format writes layout"):
        pipeline.load_config(write_config(HEAD + '[output.export]\nlayout = "best"\nformat = "ktx2"\n'))


def test_the_commented_example_in_examples_pipeline_toml_is_valid():
    text = (ROOT / "examples" / "pipeline.toml").read_text()
    block = re.search(r"^# \[\[output\.export\]\].*?(?=^\s*$)", text, re.M | re.S)[0]
    assert len(block.splitlines()) >= 4
    uncommented = text.replace(block, "\n".join(line[2:] for line in block.splitlines()))
    config = pipeline.parse_config(tomllib.loads(uncommented), base_dir=ROOT / "examples",
                                   source="examples/pipeline.toml", text=uncommented)
    assert config.output.exports == (ExportConfig("png-set", "packed", "", "textures", ""),)
    assert config.outputs("x") == ["x.mcdf", "renders/x@4x.png", "textures/x"]


# --------------------------------------------------------------------------- failures


def test_an_item_that_cannot_be_packed_fails_alone(sprites, write_config, tmp_path, mcdf_cli):
    Image.fromarray(many_colours()).save(sprites / "many.png")
    path = write_config(config_text(PACKED + '[[output.export]]\nformat = "exr"\ndir = "exr"\n'))
    result = mcdf_cli("pipeline", "run", path)
    assert result.exit_code == 1
    (error,) = [line for line in result.stderr.splitlines() if line.startswith("mcdf: error:")]
    assert re.fullmatch(r"mcdf: error: \S+/sprites/many\.png: export 1 \(png-set, layout packed\): the packed layout "
                        r"holds region indices 0-15 in 4 bits; this file's regions use LUT index \d+", error), error
    assert "1 of 4 inputs failed" in result.stderr
    summary = summary_of(tmp_path)
    assert summary["counts"] == {"inputs": 4, "done": 3, "skipped": 0, "failed": 1, "not_run": 0}
    (failure,) = summary["failed"]
    assert failure["name"] == "many" and failure["step"] == "export" and "traceback" not in summary["items"][1]
    out = tmp_path / "out"
    for name in "abc":  # the others' outputs are complete
        assert_same_as_mcdf(out / "textures" / name, out / f"{name}.mcdf")
        assert_same_as_mcdf(out / "exr" / f"{name}.exr", out / f"{name}.mcdf")
    # The item fails before it writes anything, and nothing claims it is up to date.
    assert sorted(p.name for p in out.iterdir()) == [".mcdf-stamps", "a.mcdf", "b.mcdf", "c.mcdf", "exr",
                                                     "summary.json", "textures"]
    assert sorted(p.name for p in (out / "textures").iterdir()) == ["a", "b", "c"]
    assert sorted(p.name for p in (out / "exr").iterdir()) == ["a.exr", "b.exr", "c.exr"]
    assert sorted(p.name for p in (out / pipeline.STAMP_DIR).iterdir()) == ["a.json", "b.json", "c.json"]
    # The re-run retries only the failed item; with a layout that holds it, it is done.
    again = pipeline.run(path)
    assert again["skipped"] == ["a", "b", "c"] and [f["name"] for f in again["failed"]] == ["many"]
    path.write_text(path.read_text().replace('layout = "packed"', 'layout = "separate"'))
    assert pipeline.run(path)["counts"]["done"] == 4
    assert_same_as_mcdf(out / "textures" / "many", out / "many.mcdf")


class _Os(types.ModuleType):
    """``os`` for :mod:`mcdf.formats.sidecar`, with ``rename`` (the last step of a folder export) replaced."""

    def __init__(self, rename):
        super().__init__("os")
        self.rename = rename

    def __getattr__(self, name):
        return getattr(os, name)


@pytest.mark.parametrize("problem", [OSError(28, "No space left on device"), KeyboardInterrupt()])
def test_a_failed_or_interrupted_export_leaves_the_previous_one_and_no_partial_folder(problem, sprites, write_config,
                                                                                       tmp_path, monkeypatch):
    path = write_config(config_text(PACKED))
    assert pipeline.run(path)["counts"]["done"] == 3
    out = tmp_path / "out"
    previous = {p.name: p.read_bytes() for p in (out / "textures" / "b").iterdir()}

    def rename(src, dst):
        if Path(dst) == out / "textures" / "b":
            assert sorted(p.name for p in Path(src).iterdir()) == sorted(previous)  # the new export, complete
            raise problem
        os.rename(src, dst)

    monkeypatch.setattr(sidecar, "os", _Os(rename))
    if isinstance(problem, KeyboardInterrupt):
        with pytest.raises(KeyboardInterrupt):
            pipeline.run(path, force=True)
        assert summary_of(tmp_path)["interrupted"] is True
    else:
        summary = pipeline.run(path, force=True)
        assert summary["counts"]["done"] == 2 and summary["failed"][0]["step"] == "export"
        assert "No space left on device" in summary["failed"][0]["error"]
    assert {p.name: p.read_bytes() for p in (out / "textures" / "b").iterdir()} == previous
    assert sorted(p.name for p in (out / "textures").iterdir()) == ["a", "b", "c"]  # nothing hidden left over
    assert not (out / pipeline.STAMP_DIR / "b.json").exists()
    monkeypatch.undo()
    again = pipeline.run(path)
    assert "b" not in again["skipped"] and again["counts"]["failed"] == 0
    assert_same_as_mcdf(out / "textures" / "b", out / "b.mcdf")


def test_a_kill_half_way_through_an_export_leaves_only_a_hidden_folder_that_the_rerun_removes(sprites, write_config,
                                                                                               tmp_path):
    """The run kills itself (SIGKILL) as it is about to rename b's finished export folder into place."""
    path = write_config(config_text(PACKED))
    out = tmp_path / "out"
    driver = textwrap.dedent(f"""
        import os, signal, types
        from mcdf.formats import sidecar

        class Os(types.ModuleType):
            def __getattr__(self, name):
                return getattr(os, name)

        def rename(src, dst):
            if dst.name == "b":
                os.kill(os.getpid(), signal.SIGKILL)
            os.rename(src, dst)

        sidecar.os = Os("os")
        sidecar.os.rename = rename
        from mcdf.cli import main
        main(["pipeline", "run", {str(path)!r}])
    """)
    result = subprocess.run([sys.executable, "-c", driver], capture_output=True, timeout=300)
    assert result.returncode == -signal.SIGKILL, result.stderr
    entries = sorted(p.name for p in (out / "textures").iterdir())
    assert len(entries) == 2 and re.fullmatch(r"\.b\.[a-z0-9_]{8}\.tmp", entries[0]) and entries[1] == "a"
    assert (out / "textures" / entries[0]).is_dir() and not (out / "textures" / "b").exists()
    assert [p.name for p in (out / pipeline.STAMP_DIR).iterdir()] == ["a.json"]

    # A stale temporary of another target, or one holding files an export does not write, stays.
    foreign = [out / "textures" / ".d.abcdefgh.tmp", out / "textures" / ".c.abcdefgh.tmp"]
    for folder in foreign:
        folder.mkdir()
    (foreign[1] / "notes.txt").write_text("not mcdf's")
    summary = pipeline.run(path)
    assert summary["skipped"] == ["a"] and summary["counts"]["done"] == 2
    assert sorted(p.name for p in (out / "textures").iterdir()) == [".c.abcdefgh.tmp", ".d.abcdefgh.tmp",
                                                                    "a", "b", "c"]
    for name in "abc":
        assert_same_as_mcdf(out / "textures" / name, out / f"{name}.mcdf")


def test_remove_stale_temporaries_of_export_folders_and_exr_files(tmp_path):
    def folder(name, *files):
        (tmp_path / name).mkdir()
        for f in files:
            (tmp_path / name / f).write_bytes(b"x")

    folder(".a.abc12_xy.tmp", "mcdf_fields.png")           # a killed export of a: removed
    folder(".a.abc12_xz.tmp")                               # killed before its first file: removed
    folder(".c.abc12_xy.old", "mcdf.json", "mcdf_lut.png")  # c's previous export, c in place: removed
    folder("c", "mcdf.json")
    folder(".e.abc12_xy.old", "mcdf.json")                  # e's previous export and no e: the only copy, kept
    folder(".a.abc12_xw.tmp", "mcdf.json", "notes.txt")     # holds a file an export does not write: kept
    folder(".d.abc12_xy.tmp", "mcdf.json")                  # not a target: kept
    (tmp_path / ".a.exr.abc12_xy.exr.tmp").write_bytes(b"x")  # atomic_output(a.exr, suffix=".exr"): removed
    (tmp_path / ".a.abc12_xv.old").write_bytes(b"x")         # a file named like an old folder: kept
    removed = pipeline.remove_stale_temporaries([tmp_path / n for n in ("a", "a.exr", "c", "e")])
    assert removed == 4
    assert sorted(p.name for p in tmp_path.iterdir()) == [".a.abc12_xv.old", ".a.abc12_xw.tmp", ".d.abc12_xy.tmp",
                                                          ".e.abc12_xy.old", "c"]
    with atomic_output(tmp_path / "x.exr", suffix=".exr") as tmp:  # the names are atomic_output's
        assert re.fullmatch(r"\.x\.exr\.[a-z0-9_]{8}\.exr\.tmp", tmp.name)
        assert pipeline.remove_stale_temporaries([tmp_path / "x.exr"]) == 1
        tmp.write_bytes(b"x")


# --------------------------------------------------------------------------- a third-party exporter


class NpzExporter:
    """A plugin's exporter: one .npz file of the channels, in one layout."""

    @hookimpl
    def mcdf_register_stages(self, register):
        def write(image, path, *, layout=None):
            with atomic_output(path, suffix=".npz") as tmp:
                with open(tmp, "wb") as f:
                    np.savez(f, fields=image.region_fields, indices=image.region_indices, lut=image.lut)

        register("exporter", "npz", write, description="channels in a NumPy .npz", layouts=("separate",),
                 default_layout="separate", suffix=".npz")


def test_a_plugin_exporter_is_an_export_format_like_the_builtin_ones(sprites, write_config, tmp_path):
    pm = make_plugin_manager(autoload=False)
    pm.register(NpzExporter(), name="npz-plugin")
    registry = build_registry(pm)
    path = write_config(config_text('[[output.export]]\nformat = "npz"\ndir = "npz"\n'))
    with pytest.raises(ConfigError, match=r"no exporter stage named 'npz' \(available: exr, ktx2, png-set"):
        pipeline.load_config(path)  # the installed plugins do not have it
    config = pipeline.load_config(path, registry=registry)
    assert config.output.exports == (ExportConfig("npz", "separate", "", "npz", ".npz"),)
    summary = pipeline.run(config, registry=registry)
    assert summary["counts"]["done"] == 3 and summary["items"][0]["outputs"] == ["a.mcdf", "npz/a.npz"]
    with np.load(tmp_path / "out" / "npz" / "a.npz") as data:
        assert np.array_equal(data["fields"], mcdf.read_mcdf(tmp_path / "out" / "a.mcdf").region_fields)
    assert pipeline.run(config, registry=registry)["counts"]["skipped"] == 3
    path = write_config(config_text('[[output.export]]\nformat = "npz"\nlayout = "packed"\n'))
    with pytest.raises(ConfigError, match=r"config.toml:10: output\.export\[0\]\.layout: the npz format writes layout "
                                          r"separate, not 'packed' \(plugin npz-plugin\)"):
        pipeline.load_config(path, registry=registry)
