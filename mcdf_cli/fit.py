"""How well an encoding fits its input, and warnings for inputs that are not flat-colour art.

The fit score renders the encoded image and compares it with the input: PSNR over
premultiplied RGBA and the share of pixels off by more than :data:`OFF_LEVELS` levels in any
channel. It is stored in ``iNFO`` as ``"fit"`` (spec/mcdf-v1.md#chunk-info) and shown by
``mcdf inspect`` and in a pipeline's summary.
"""

from __future__ import annotations

import math
import re

import cv2
import numpy as np

#: A pixel is off when a premultiplied channel differs from the input's by more than this (8-bit levels).
OFF_LEVELS = 8
#: Below this fit PSNR (dB), with more than :data:`GRADIENT_OFF` of the pixels off, the input has
#: shading flat colours cannot hold. Clean OpenMoji fit at 27-37 dB with 0.3-2 % off.
GRADIENT_PSNR = 25.0
GRADIENT_OFF = 0.10
#: Fields this many times the input's longest side (or more) magnify it: a tiny icon (16 -> 256).
MAGNIFIED = 8
#: More regions than this per 1000 field texels: noise or a photograph, not cartoon art
#: (OpenMoji: 0.01-1.5; uniform noise: over 15).
REGIONS_PER_KILOTEXEL = 8.0
#: ... and at least this many regions (a 64x1 strip of fields has few texels, not many regions).
MANY_REGIONS = 100
#: A poorly fitting input is noise, not shading, when more than :data:`NOISY_SHARE` of its
#: pixels have a 3x3 spread over :data:`NOISY_SPREAD` levels (a gradient changes slowly).
NOISY_SPREAD = 24
NOISY_SHARE = 0.5
#: Fields smaller than this (longest side, texels) are too small for the fit to tell shading or
#: noise from edges: nearly every texel of a 16-texel sprite lies on an edge.
MIN_JUDGED_FIELDS = 64


def fit_score(rgba: np.ndarray, image, registry) -> dict:
    """Render ``image`` and compare it with its input ``rgba``.

    Rendered at the field size and compared with the input reduced to it (an area filter on
    premultiplied colour), or at the input's size when the fields are larger: about 6 % of
    a 512 -> 256 encode, where a render at 512 would cost 18 %.

    Returns
    -------
    dict
        ``psnr`` (dB, premultiplied RGBA, 99.0 when identical), ``off`` (share of pixels
        off by more than :data:`OFF_LEVELS` levels) and ``size`` [w, h] compared at.
    """
    h, w = rgba.shape[:2]
    if image.width * image.height < w * h:
        size = (image.width, image.height)
    else:
        size = (w, h)
    reference = _premultiplied8(rgba)
    if size != (w, h):
        reference = cv2.resize(reference, size, interpolation=cv2.INTER_AREA)
    test = _premultiplied8(registry.get("renderer", "cpu")(image, width=size[0], height=size[1], cutoff=None,
                                                           background=None))
    diff = cv2.absdiff(reference, test)
    mse = float(np.mean(np.square(diff, dtype=np.float32)))
    psnr = 99.0 if mse == 0 else min(99.0, 10 * math.log10(255.0 ** 2 / mse))
    # A pixel is off when any of its 4 channels is: each channel thresholded to 0 or 255, each
    # pixel's 4 bytes read as one uint32 (0 when none is off). 0.05 ms, where max(axis=2) took 4.
    over = cv2.threshold(np.ascontiguousarray(diff), OFF_LEVELS, 255, cv2.THRESH_BINARY)[1]
    off = int(np.count_nonzero(over.view(np.uint32))) / (size[0] * size[1])
    return {"psnr": round(psnr, 2), "off": round(off, 4), "size": list(size)}


def _premultiplied8(rgba: np.ndarray) -> np.ndarray:
    alpha = np.ascontiguousarray(rgba[..., 3])
    weights = cv2.merge([alpha, alpha, alpha, np.full_like(alpha, 255)])
    return cv2.multiply(np.ascontiguousarray(rgba), weights, scale=1 / 255)


def class_warnings(rgba: np.ndarray, image, fit: dict, *, size: int) -> list[str]:
    """One line per sign that ``rgba`` is not the flat-colour art mcdf is for, with the likely cause and what helps."""
    found = []
    h, w = rgba.shape[:2]
    if size >= MAGNIFIED * max(h, w):
        found.append(f"the {w}x{h} input is magnified {size / max(h, w):.0f}x by the {size}-texel fields, which "
                     f"adds no detail (--size {max(h, w)} or less, or a larger input)")
        return found  # the likely cause of any poor fit too
    regions = int(image.info.get("regions", 0))
    per_kilotexel = 1000.0 * regions / max(1, image.width * image.height)
    many = per_kilotexel > REGIONS_PER_KILOTEXEL and regions >= MANY_REGIONS
    judged = max(image.width, image.height) >= MIN_JUDGED_FIELDS
    if many or judged and fit["psnr"] < GRADIENT_PSNR and fit["off"] > GRADIENT_OFF:
        spread = cv2.morphologyEx(rgba, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)).max(axis=2)
        if many or np.mean(spread > NOISY_SPREAD) > NOISY_SHARE:
            found.append(f"noise or a photograph, not flat colours ({regions} regions; the encoding fits the input "
                         f"at {fit['psnr']:.1f} dB): a larger --merge-threshold or --min-region-area merges them")
        else:
            found.append(f"the encoding fits the input at {fit['psnr']:.1f} dB with {100 * fit['off']:.0f} % of the "
                         f"pixels off: gradients or shading, which flat colours cannot hold (a smaller "
                         f"--merge-threshold keeps more bands)")
    return found


_TEXT = re.compile(rb"<(?:[A-Za-z_][\w.-]*:)?text[\s>/]")


def svg_text_warning(data: bytes) -> str | None:
    """A warning when an SVG holds ``<text>``: SVGs are rendered without fonts, so its text is not drawn."""
    if _TEXT.search(data):
        return ("the SVG has <text>, drawn without fonts (SVG inputs load none), so the text is missing "
                "(convert the text to paths, e.g. Inkscape's Object to Path)")
    return None
