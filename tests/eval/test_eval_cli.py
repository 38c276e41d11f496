"""`mcdf eval`: outputs, printed tables, exit codes (0 ok, 1 some images failed, 2 usage)."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from mcdf.cli import cli

SMALL = ["--input-size", "96", "--field-size", "48", "--small-field-size", "24", "--window", "32", "--windows", "1",
         "--jobs", "1"]


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def test_eval_writes_and_prints_the_tables(data, tmp_path):
    out = tmp_path / "out"
    result = run("eval", "--lines", data["lines"], "--colour", data["colour"], "-o", out, "--tables", "1,3",
                 "--limit", "1", "--no-report", *SMALL)
    assert result.exit_code == 0, result.output
    assert "Table 1: DF, SDF and RelSDF" in result.output and "Table 3:" in result.output
    assert "Table 2:" not in result.output
    assert "[1/2] colour face" in result.output and "[2/2] lines ring" in result.output
    assert sorted(p.name for p in out.iterdir()) == ["results.md", "run.json", "table1.csv", "table1.json",
                                                     "table1.md", "table3.csv", "table3.json", "table3.md"]
    facts = json.loads((out / "run.json").read_text())
    assert facts["run"]["images"] == 2 and facts["run"]["tables"] == [1, 3] and facts["run"]["jobs"] == 1
    if "lpips" in facts["skipped_metrics"]:
        assert "skipped metric lpips: the lpips metric needs" in result.output


def test_eval_options_reach_the_tables(data, tmp_path):
    out = tmp_path / "out"
    result = run("eval", "--lines", data["lines"], "-o", out, "--tables", "2", "--limit", "1", "--no-report",
                 "--metrics", "psnr", "--thin-cutoffs", "sdf=0.52", "--df-cutoff", "24=0.9", *SMALL)
    assert result.exit_code == 0, result.output
    table = json.loads((out / "table2.json").read_text())
    assert table["metrics"] == ["psnr"]
    settings = {r["key"]: r["setting"] for r in table["rows"]}
    assert "cutoff 0.52" in settings["thin-sdf"] and "cutoff 0.75" in settings["thin-df"]
    assert "cutoff 0.9 " in settings["small-df"]


def test_a_bad_image_is_reported_and_the_others_go_on(data, tmp_path):
    lines = tmp_path / "lines"
    lines.mkdir()
    for svg in data["lines"].glob("*.svg"):
        (lines / svg.name).write_text(svg.read_text())
    (lines / "broken.svg").write_text("<svg this is not")
    out = tmp_path / "out"
    result = run("eval", "--lines", lines, "-o", out, "--tables", "1", "--metrics", "psnr,ssim", "--no-report", *SMALL)
    assert result.exit_code == 1, result.output
    assert "broken.svg" in result.output and "1 of 3 images failed" in result.output
    table = json.loads((out / "table1.json").read_text())
    assert table["images"] == ["ring", "zigzag"]


@pytest.mark.parametrize("args, message", [
    (["--tables", "4"], "--tables: '4': choose from 1,2,3"),
    (["--tables", "x"], "not a comma-separated list"),
    (["--zooms", "0"], "magnifications must lie in 1..16"),
    (["--thin-cutoffs", "sdf=2"], "is not KEY=CUTOFF"),
    (["--thin-cutoffs", "mdf=0.6"], "is not KEY=CUTOFF"),
    (["--df-cutoff", "big"], "--df-cutoff: 'big' is not a cutoff"),
])
def test_bad_options_exit_2_with_one_line(data, tmp_path, args, message):
    result = run("eval", "--lines", data["lines"], "--colour", data["colour"], "-o", tmp_path / "out", *args)
    assert result.exit_code == 2
    assert message in result.output and result.output.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_missing_or_empty_folders_exit_2(tmp_path):
    result = run("eval", "--lines", tmp_path / "nowhere", "--tables", "1", "-o", tmp_path / "out")
    assert result.exit_code == 2 and "no such folder" in result.output
    (tmp_path / "empty").mkdir()
    result = run("eval", "--lines", tmp_path / "empty", "--tables", "1", "-o", tmp_path / "out")
    assert result.exit_code == 2 and "no SVG or raster images" in result.output


def test_rasters_work_for_tables_1_2_and_fail_for_table_3(tmp_path):
    from PIL import Image

    from mcdf import testing

    folder = tmp_path / "png"
    folder.mkdir()
    Image.fromarray(testing.smiley(96)).save(folder / "smiley.png")
    result = run("eval", "--lines", folder, "--colour", folder, "-o", tmp_path / "out", "--metrics", "psnr",
                 "--no-report", *SMALL)
    assert result.exit_code == 1
    assert "Table 3 needs vector ground truth" in result.output
    table = json.loads((tmp_path / "out" / "table1.json").read_text())
    assert table["images"] == ["smiley"]
