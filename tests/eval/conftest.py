"""Fixtures for ``mcdf eval`` tests: tiny synthetic SVGs and one small evaluation run."""

from __future__ import annotations

from pathlib import Path

import pytest

from mcdf import evaluation

HEAD = '<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 72 72">'
#: Line art (black strokes, transparent background), as the OpenMoji "black" set.
LINE_SVGS = {
    "ring": HEAD + '<g fill="none" stroke="#000" stroke-width="4" stroke-linecap="round">'
                   '<circle cx="36" cy="36" r="24"/><path d="M24 44 Q36 54 48 44"/>'
                   '<line x1="28" y1="26" x2="28" y2="32"/><line x1="44" y1="26" x2="44" y2="32"/></g></svg>',
    "zigzag": HEAD + '<path d="M10 60 L24 14 L38 60 L52 14 L64 60" fill="none" stroke="#000" stroke-width="5"/>'
                     '<rect x="14" y="64" width="44" height="3" fill="#000"/></svg>',
}
#: Colour art: flat regions with black outlines, as the OpenMoji "color" set.
COLOUR_SVGS = {
    "face": HEAD + '<circle cx="36" cy="36" r="26" fill="#fcea2b" stroke="#000" stroke-width="3"/>'
                   '<path d="M24 44 Q36 56 48 44 Z" fill="#ea5a47" stroke="#000" stroke-width="2"/>'
                   '<circle cx="28" cy="30" r="3"/><circle cx="44" cy="30" r="3"/></svg>',
    "flag": HEAD + '<rect x="10" y="14" width="52" height="40" fill="#3f8cd9" stroke="#000" stroke-width="3"/>'
                   '<rect x="10" y="27" width="52" height="14" fill="#ffffff"/>'
                   '<circle cx="36" cy="34" r="6" fill="#d22f27"/></svg>',
}

#: Small sizes so that a whole run takes seconds.
SMALL = evaluation.EvalConfig(input_size=96, field_size=48, small_field_size=24, zooms=(2, 4), windows=1, window=32,
                              thumb=48, metrics=("lpips", "psnr", "ssim", "flip"))


def write_svgs(folder: Path, svgs: dict) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in svgs.items():
        (folder / f"{name}.svg").write_text(text)
    return folder


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("eval-data")
    return {"lines": write_svgs(root / "lines", LINE_SVGS), "colour": write_svgs(root / "colour", COLOUR_SVGS),
            "root": root}


@pytest.fixture(scope="module")
def small_run(data):
    """All three tables on the synthetic SVGs, on a pool of two worker processes, written to disk."""
    result = evaluation.run_evaluation(SMALL, lines=data["lines"], colour=data["colour"], jobs=2)
    out = data["root"] / "out"
    written = evaluation.write_outputs(result, out)
    return result, out, written
