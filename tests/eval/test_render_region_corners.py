"""``render_region`` (the evaluation's windowed renders) draws a file's corner channels (``cRNR``)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import mcdf
from mcdf import evaluation, testing

CORNER_ART = Path(__file__).resolve().parents[2] / "benchmarks" / "data" / "corners"


@pytest.fixture(scope="module")
def star():
    image = mcdf.encode_file(CORNER_ART / "star5.svg", size=40, corners="polygon")
    assert image.corners is not None
    return image


@pytest.mark.parametrize("box", [(0, 0, 320, 320), (130, 0, 60, 50), (7, 101, 93, 77), (250, 200, 70, 120)])
def test_a_window_of_a_file_with_corners_is_the_full_renders(star, box):
    full = mcdf.render(star, width=320, height=320, background=testing.WHITE)  # 8x: the windowed path
    x, y, w, h = box
    part = evaluation.render_region(star, 320, 320, box, background=testing.WHITE)
    np.testing.assert_array_equal(part, full[y:y + h, x:x + w])


def test_the_window_at_a_tip_draws_it_sharp(star):
    rounded = dataclasses.replace(star, corners=None)
    box = (120, 0, 80, 60)  # star5's top tip
    sharp = evaluation.render_region(star, 320, 320, box, background=testing.WHITE)
    blunt = evaluation.render_region(rounded, 320, 320, box, background=testing.WHITE)
    assert np.abs(sharp.astype(int) - blunt).max() > 64
