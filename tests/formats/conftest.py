"""Real images for the export format tests (``test_png_set``, ``test_ktx2``, ``test_openexr``).

Encoded once per session from the synthetic smiley: with and without an outline, with outline
colour indices (``oIDX``), 8- and 16-bit, and one with 16-bit fields but an 8-bit outline
(which the container allows); and with corner channels (``cRNR``) from a polygon SVG, 8-bit,
16-bit with outline colour indices, and with 16 colours (the packed layout's limit).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import mcdf
from mcdf import testing

CORNER_ART = Path(__file__).resolve().parents[2] / "benchmarks" / "data" / "corners"


def _with_outline_indices(image: mcdf.McdfImage) -> mcdf.McdfImage:
    """A copy whose outline takes every CLUT entry somewhere (stripes of indices)."""
    h, w = image.height, image.width
    stripes = (np.arange(w)[None, :] // 3 + np.arange(h)[:, None] // 5) % len(image.lut)
    return dataclasses.replace(image, outline_indices=stripes.astype(np.uint8), info=dict(image.info))


@pytest.fixture(scope="session")
def export_images() -> dict[str, mcdf.McdfImage]:
    rgba = testing.smiley(128)
    u8 = mcdf.encode(rgba, size=64)
    u16 = mcdf.encode(rgba, size=48, bits=16)
    images = {
        "relsdf-u8": u8,
        "no-outline-u8": mcdf.encode(rgba, size=40, outline_metric="none"),
        "outline-indices-u8": _with_outline_indices(u8),
        "sdf-u16": mcdf.encode(rgba, size=40, bits=16, outline_metric="sdf"),
        "outline-indices-u16": _with_outline_indices(u16),
        "u16-fields-u8-outline": dataclasses.replace(u16, outline=(u16.outline >> 8).astype(np.uint8)),
        "corners-u8": mcdf.encode_file(CORNER_ART / "star-on-square.svg", size=48, corners="polygon"),
        "corners-u16-indices": _with_outline_indices(
            mcdf.encode_file(CORNER_ART / "star5-stroke.svg", size=64, bits=16, corners="polygon")),
    }
    for image in images.values():
        image.validate()
    assert images["outline-indices-u8"].outline_indices is not None
    for name in ("corners-u8", "corners-u16-indices"):  # corners, and neutral texels elsewhere
        k = images[name].corners
        assert k is not None and ((k[0] == 255) & (k[1] == 0)).any() and ((k[0] != 255) | (k[1] != 0)).any()
    return images


IMAGE_NAMES = ("relsdf-u8", "no-outline-u8", "outline-indices-u8", "sdf-u16", "outline-indices-u16",
               "u16-fields-u8-outline", "corners-u8", "corners-u16-indices")


@pytest.fixture(params=IMAGE_NAMES)
def image_name(request) -> str:
    """Each of :func:`export_images`' names in turn."""
    return request.param
