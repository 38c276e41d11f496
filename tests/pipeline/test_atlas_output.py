"""``[[output.atlas]]``: the batch's items packed into one sprite sheet after the items."""

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import mcdf
from mcdf import pipeline, testing


def write_config(tmp_path, atlas: str, *, mcdf_files: bool = False) -> Path:
    inputs = tmp_path / "in"
    inputs.mkdir(exist_ok=True)
    for name, size in (("a", 48), ("b", 40), ("c", 56)):
        Image.fromarray(testing.smiley(size)).save(inputs / f"{name}.png")
    config = tmp_path / "batch.toml"
    config.write_text(f'[input]\npaths = ["in"]\n[encode]\nsize = 24\n[output]\ndir = "out"\n'
                      f'mcdf = {"true" if mcdf_files else "false"}\n{atlas}\n'
                      '[run]\nexecutor = "inprocess"\nprogress = false\n')
    return config


def test_the_sheet_holds_every_item_and_draws_each_as_the_item_alone(tmp_path):
    config = write_config(tmp_path, '[[output.atlas]]\nname = "sheet"\nexport = "png-set"', mcdf_files=True)
    summary = pipeline.run(config)
    [entry] = summary["atlases"]
    assert entry["status"] == "done" and entry["frames"] == 3 and entry["outputs"] == ["sheet.mcdf", "sheet"]
    out = tmp_path / "out"
    sheet = mcdf.read_mcdf(out / "sheet.mcdf")
    assert [f.name for f in sheet.frames] == ["a", "b", "c"]
    for name in "abc":
        alone = mcdf.read_mcdf(out / f"{name}.mcdf")
        size = (alone.source_size[0] * 2, alone.source_size[1] * 2)
        drawn = mcdf.render(sheet, frame=name, width=size[0], height=size[1], background=(0, 0, 0, 255))
        expected = mcdf.render(alone, width=size[0], height=size[1], background=(0, 0, 0, 255))
        assert np.abs(drawn.astype(int) - expected.astype(int)).max() <= 1
    assert json.loads((out / "sheet" / "mcdf_frames.json").read_text())["frames"].keys() == {"a", "b", "c"}
    assert json.loads((out / "summary.json").read_text())["atlases"][0]["frames"] == 3


def test_a_failed_item_is_left_out_and_named(tmp_path):
    config = write_config(tmp_path, '[[output.atlas]]')
    (tmp_path / "in" / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\n not a png")
    summary = pipeline.run(config)
    [entry] = summary["atlases"]
    assert entry["status"] == "done" and entry["frames"] == 3 and entry["left_out"] == ["broken"]
    assert [f.name for f in mcdf.read_mcdf(tmp_path / "out" / "atlas.mcdf").frames] == ["a", "b", "c"]


def test_a_sheet_that_does_not_fit_fails_alone(tmp_path):
    config = write_config(tmp_path, '[[output.atlas]]\nmax_size = 16', mcdf_files=True)
    summary = pipeline.run(config)
    [entry] = summary["atlases"]
    assert entry["status"] == "failed" and "atlas 'atlas'" in entry["error"]
    assert summary["counts"]["failed_atlases"] == 1 and summary["counts"]["done"] == 3
    assert all((tmp_path / "out" / f"{name}.mcdf").is_file() for name in "abc")
    assert not (tmp_path / "out" / "atlas.mcdf").exists()


@pytest.mark.parametrize("atlas,message", [
    ('[[output.atlas]]\nname = "a"', "would write a.mcdf, as output.mcdf of a.png does"),
    ('[[output.atlas]]\nlayout = "paper"', "a layout needs an export format"),
    ('[[output.atlas]]\nexport = "nope"', "no exporter stage named 'nope'"),
    ('[[output.atlas]]\nname = "../x"', "must be a file name"),
    ('[[output.atlas]]\n[[output.atlas]]', "two atlases are named 'atlas'"),
])
def test_bad_atlas_tables_are_config_errors(tmp_path, atlas, message):
    config = write_config(tmp_path, atlas, mcdf_files=True)
    with pytest.raises(pipeline.ConfigError, match=message.replace("(", r"\(").replace(".", r"\.")):
        pipeline.load_config(config)
