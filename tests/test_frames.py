"""Animated GIF, APNG and WebP inputs: every frame is an item, NAME-0, NAME-1, ... (issue 11)."""

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image, ImageDraw

import mcdf
from mcdf import pipeline
from mcdf.cli import cli


def disc_frames(n: int = 3) -> list[Image.Image]:
    """A red disc with a black rim moving right by 8 px a frame."""
    frames = []
    for k in range(n):
        im = Image.new("RGBA", (64, 64), (0, 0, 0, 0))
        ImageDraw.Draw(im).ellipse((8 + 8 * k, 12, 40 + 8 * k, 44), fill=(220, 40, 40, 255), outline=(0, 0, 0, 255),
                                   width=3)
        frames.append(im)
    return frames


@pytest.fixture(params=["gif", "png", "webp"])
def animated(request, tmp_path) -> Path:
    path = tmp_path / f"spin.{request.param}"
    first, *rest = disc_frames()
    options = {"disposal": 2, "loop": 0} if request.param == "gif" else {"lossless": True} if request.param == "webp" else {}
    first.save(path, save_all=True, append_images=rest, duration=100, **options)
    return path


def red_centre_x(rgba: np.ndarray) -> float:
    red = (rgba[..., 0] > 150) & (rgba[..., 1] < 100) & (rgba[..., 3] > 128)
    return float(np.nonzero(red)[1].mean()) / rgba.shape[1]


def test_input_frames_lists_every_frame(animated, tmp_path):
    assert mcdf.input_frames(animated) == [(0, "spin-0"), (1, "spin-1"), (2, "spin-2")]
    still = tmp_path / "still.png"
    disc_frames(1)[0].save(still)
    assert mcdf.input_frames(still) == [(None, "still")]


def test_each_frame_is_loaded_as_a_viewer_shows_it(animated):
    centres = [red_centre_x(mcdf.load_image(animated, frame=k, input_size=None)) for k in range(3)]
    assert centres == sorted(centres) and centres[2] - centres[0] > 0.2
    with pytest.raises(mcdf.InputImageError, match="has no frame 3"):
        mcdf.load_image(animated, frame=3)


def test_encode_writes_one_file_per_frame(animated, tmp_path):
    out = tmp_path / "out"
    result = CliRunner().invoke(cli, ["encode", str(animated), "-o", f"{out}/", "--size", "32"])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == ["spin-0.mcdf", "spin-1.mcdf", "spin-2.mcdf"]
    centres = [red_centre_x(mcdf.render(mcdf.read_mcdf(out / f"spin-{k}.mcdf"), width=64)) for k in range(3)]
    assert centres == sorted(centres) and centres[2] - centres[0] > 0.2
    assert mcdf.read_mcdf(out / "spin-1.mcdf").info["frame"] == 1


def test_an_animated_input_and_a_file_output_is_an_error(animated, tmp_path):
    result = CliRunner().invoke(cli, ["encode", str(animated), "-o", str(tmp_path / "one.mcdf")])
    assert result.exit_code == 2 and "3 inputs need an output folder" in result.output
    assert not (tmp_path / "one.mcdf").exists()


def test_pipeline_items_per_frame(animated, tmp_path):
    config = tmp_path / "batch.toml"
    config.write_text(f'[input]\npaths = ["{animated.name}"]\n[encode]\nsize = 24\n[output]\ndir = "out"\n'
                      '[run]\nexecutor = "inprocess"\nprogress = false\n')
    summary = pipeline.run(config)
    assert [i["name"] for i in summary["items"]] == ["spin-0", "spin-1", "spin-2"]
    assert summary["counts"]["done"] == 3
    assert pipeline.run(config)["counts"]["skipped"] == 3  # stamps per frame
    other = tmp_path / "spin-1.png"  # its name is a frame's
    disc_frames(1)[0].save(other)
    config.write_text(config.read_text().replace(f'["{animated.name}"]', f'["{animated.name}", "spin-1.png"]'))
    with pytest.raises(pipeline.ConfigError, match=r"would write the same outputs \(spin-1\.\*\)"):
        pipeline.load_config(config)
