"""Fixtures for pipeline tests: a folder of small synthetic sprites and a config writer."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from mcdf import testing


def sprite(size: int, colour=testing.RED) -> np.ndarray:
    """A small outlined disc with an inner colour, so every stage has something to do."""
    k = size / 48
    return testing.draw(size, [
        testing.disc(24 * k, 24 * k, 19 * k, testing.YELLOW),
        testing.disc(24 * k, 24 * k, 19 * k, testing.BLACK, thickness=3 * k),
        testing.disc(24 * k, 30 * k, 6 * k, colour),
    ])


@pytest.fixture
def sprites(tmp_path) -> Path:
    """tmp_path/sprites with a.png (48), b.png (56), c.png (64)."""
    folder = tmp_path / "sprites"
    folder.mkdir()
    for name, size, colour in (("a", 48, testing.RED), ("b", 56, testing.BLUE), ("c", 64, testing.GREEN)):
        Image.fromarray(sprite(size, colour)).save(folder / f"{name}.png")
    return folder


@pytest.fixture
def write_config(tmp_path):
    """write_config(text, name="config.toml") -> path; the text is dedented."""
    def write(text: str, name: str = "config.toml") -> Path:
        path = tmp_path / name
        path.write_text(textwrap.dedent(text).lstrip())
        return path
    return write


@pytest.fixture
def make_sprite():
    return sprite


@pytest.fixture
def mcdf_cli():
    """mcdf_cli(*args) -> click Result of the ``mcdf`` command line, run in this process."""
    from mcdf.cli import cli

    def invoke(*args):
        return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
    return invoke
