"""Fit score and honest warnings (issue 11, item 4): inputs that are not flat-colour art say so."""

import json

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

import mcdf
from mcdf import testing
from mcdf.cli import cli
from mcdf.errors import InputImageError


def _gradient(size=256):
    x = np.linspace(0, 255, size, dtype=np.float32)
    out = np.full((size, size, 4), 255, np.uint8)
    out[..., 0], out[..., 1], out[..., 2] = x[None], x[:, None], 128
    return out


def _noise(size=256):
    out = np.random.default_rng(1).integers(0, 256, (size, size, 4), dtype=np.uint8)
    out[..., 3] = 255
    return out


def test_clean_art_fits_well_and_says_nothing():
    image = mcdf.encode(testing.smiley(256), size=128, strict=True)
    fit = image.info["fit"]
    assert fit["size"] == [128, 128] and fit["psnr"] > 30 and fit["off"] < 0.05
    assert image.info["warnings"] == []


@pytest.mark.parametrize("make, words", [(_gradient, "gradients or shading"), (_noise, "noise or a photograph")])
def test_art_that_is_not_flat_colour_warns_with_cause_and_option(make, words):
    image = mcdf.encode(make(), size=128)
    found = [w for w in image.info["warnings"] if words in w]
    assert len(found) == 1 and "--merge-threshold" in found[0] and "\n" not in found[0]
    assert image.info["fit"]["psnr"] < 25
    with pytest.raises(InputImageError, match=words):
        mcdf.encode(make(), size=128, strict=True)


def test_a_tiny_input_magnified_warns():
    image = mcdf.encode(testing.smiley(16), size=256)
    assert image.info["warnings"] == ["the 16x16 input is magnified 16x by the 256-texel fields, which adds no "
                                      "detail (--size 16 or less, or a larger input)"]
    with pytest.raises(InputImageError, match="magnified"):
        mcdf.encode(testing.smiley(16), size=256, strict=True)


def test_svg_text_that_is_not_drawn_warns(tmp_path):
    path = tmp_path / "label.svg"
    path.write_text('<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100"><circle cx="50" cy="50" r="40" '
                    'fill="#dc2828"/><text x="20" y="55" font-size="20">Hi</text></svg>')
    image = mcdf.encode_file(path, size=64)
    assert any("<text>" in w for w in image.info["warnings"])
    with pytest.raises(InputImageError, match=r"label\.svg: the SVG has <text>"):
        mcdf.encode_file(path, size=64, strict=True)


def test_cli_strict_and_inspect_show_the_fit(tmp_path):
    Image.fromarray(_gradient(128)).save(tmp_path / "shade.png")
    Image.fromarray(testing.smiley(128)).save(tmp_path / "smiley.png")
    runner = CliRunner()
    done = runner.invoke(cli, ["encode", str(tmp_path / "shade.png"), "-o", str(tmp_path / "shade.mcdf"), "--size", "64"])
    assert done.exit_code == 0 and "warning" in done.output and "gradients" in done.output
    failed = runner.invoke(cli, ["encode", str(tmp_path / "shade.png"), "-o", str(tmp_path / "s2.mcdf"), "--size", "64",
                                 "--strict"])
    assert failed.exit_code == 2 and not (tmp_path / "s2.mcdf").exists()
    assert len(failed.output.strip().splitlines()) == 1 and "shade.png" in failed.output
    assert runner.invoke(cli, ["encode", str(tmp_path / "smiley.png"), "-o", str(tmp_path / "smiley.mcdf"),
                               "--size", "64", "--strict"]).exit_code == 0
    shown = runner.invoke(cli, ["inspect", str(tmp_path / "smiley.mcdf")])
    assert shown.exit_code == 0 and "fit: " in shown.output and "dB PSNR against the input at 64x64" in shown.output
    described = json.loads(runner.invoke(cli, ["inspect", "--json", str(tmp_path / "smiley.mcdf")]).output)
    assert described["fit"]["psnr"] > 30


def test_pipeline_strict_fails_the_item_and_the_summary_has_the_fit(tmp_path):
    from mcdf.pipeline.config import load_config

    folder = tmp_path / "in"
    folder.mkdir()
    Image.fromarray(_gradient(128)).save(folder / "shade.png")
    Image.fromarray(testing.smiley(128)).save(folder / "smiley.png")
    config = tmp_path / "config.toml"
    config.write_text(f'[input]\npaths = ["{folder}"]\n[encode]\nsize = 64\nstrict = true\n'
                      f'[output]\ndir = "{tmp_path / "out"}"\n[run]\nexecutor = "inprocess"\n')
    assert load_config(config).encode.strict is True
    result = CliRunner().invoke(cli, ["pipeline", "run", str(config)])
    assert result.exit_code == 1
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    text = json.dumps(summary)
    assert "gradients or shading" in text and "strict" in text and '"fit"' in text
    bad = tmp_path / "bad.toml"
    bad.write_text(config.read_text().replace("strict = true", "strict = 1"))
    checked = CliRunner().invoke(cli, ["pipeline", "check", str(bad)])
    assert checked.exit_code == 2 and "encode.strict: must be true or false, got 1" in checked.output

