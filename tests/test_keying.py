"""Background keying (issue 11): a flat background made transparent, edges unmixed, inner fills kept."""

import io

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

import mcdf
from mcdf import testing
from mcdf.cli import cli
from mcdf.cli.common import StageProgress
from mcdf.colours import composite_over
from mcdf.keying import border_key, key_background


def over(rgba: np.ndarray, colour) -> np.ndarray:
    return np.dstack([composite_over(rgba, colour), np.full(rgba.shape[:2], 255, np.uint8)])


@pytest.fixture
def sprite() -> np.ndarray:
    """The smiley (antialiased, transparent around it) with a white fill inside: the eye's highlight."""
    rgba = testing.smiley(96).copy()
    rgba[46:50, 30:34] = (255, 255, 255, 255)  # white inside the face, not connected to the border
    return rgba


def test_keying_white_gives_back_the_transparent_sprite(sprite):
    flat = over(sprite, (255, 255, 255))
    keyed = key_background(flat, (255, 255, 255))
    assert keyed[0, 0, 3] == 0 and (keyed[sprite[..., 3] == 0, 3] == 0).all()
    assert (keyed[46:50, 30:34] == 255).all()  # the inner white stays
    # composited over black, the keyed sprite looks like the original over black, edges included
    error = np.abs(over(keyed, (0, 0, 0)).astype(int) - over(sprite, (0, 0, 0)).astype(int))[..., :3]
    assert error.mean() < 1.0 and np.percentile(error, 99.5) <= 40


def test_auto_finds_a_flat_border_and_refuses_a_busy_one(sprite):
    assert border_key(over(sprite, (250, 250, 250))) == (250, 250, 250)
    noise = np.random.default_rng(1).integers(0, 256, (64, 64, 4), dtype=np.uint8)
    noise[..., 3] = 255
    assert border_key(noise) is None
    assert border_key(sprite) is None  # already transparent


def test_encode_with_a_key_renders_over_black_like_the_sprite(sprite):
    flat = over(sprite, (255, 255, 255))
    plain = mcdf.encode(flat, size=48)
    keyed = mcdf.encode(flat, size=48, key_colour="auto")
    assert keyed.info["key_colour"] == "#ffffff" and "key_colour" not in plain.info
    truth = mcdf.render(mcdf.encode(sprite, size=48), width=96, background=(0, 0, 0, 255)).astype(int)
    assert np.abs(mcdf.render(keyed, width=96, background=(0, 0, 0, 255)).astype(int) - truth).mean() < 2
    assert np.abs(mcdf.render(plain, width=96, background=(0, 0, 0, 255)).astype(int) - truth).mean() > 20
    noise = np.random.default_rng(2).integers(0, 256, (48, 48, 4), dtype=np.uint8)
    noise[..., 3] = 255
    busy = mcdf.encode(noise, size=16, key_colour="auto", fit=False)
    assert any("nothing was keyed out" in w for w in busy.info["warnings"])


def test_cli_key_colour(tmp_path, sprite):
    path = tmp_path / "photo.jpg"
    Image.fromarray(over(sprite, (255, 255, 255))[..., :3]).save(path, quality=90)
    result = CliRunner().invoke(cli, ["encode", str(path), "-o", str(tmp_path / "a.mcdf"), "--size", "48",
                                      "--key-colour", "white"])
    assert result.exit_code == 0, result.output
    image = mcdf.read_mcdf(tmp_path / "a.mcdf")
    assert image.info["key_colour"] == "#ffffff" and mcdf.render(image, width=96)[0, 0, 3] == 0


def test_progress_shows_steps_only_after_two_seconds_on_a_terminal():
    class Terminal(io.StringIO):
        def isatty(self):
            return True

    quick = Terminal()
    progress = StageProgress("a.png", stream=quick)
    progress("flatten")
    progress.done()
    assert quick.getvalue() == ""
    slow = Terminal()
    progress = StageProgress("a.png", stream=slow)
    progress.start -= 3
    progress("outline")
    progress.done()
    assert slow.getvalue().startswith("\r\x1b[Ka.png: outline (3 s)") and slow.getvalue().endswith("\r\x1b[K")
    piped = io.StringIO()
    progress = StageProgress("a.png", stream=piped)
    progress.start -= 3
    progress("outline")
    assert piped.getvalue() == ""


def test_encode_reports_its_steps():
    steps = []
    mcdf.encode(testing.smiley(48), size=24, progress=steps.append)
    assert steps == ["flatten", "outline", "colouring", "regions", "fit"]
