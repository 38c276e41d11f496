"""An example third-party mcdf plugin: posterise, then flatten.

Quantises each colour channel to ``levels`` evenly spaced values (0 and 255 included),
then hands the image to mcdf's own flattening (the registered ``flatten`` stage ``default``, looked up with :func:`mcdf.stage`),
so the palette holds only posterised colours.
"""

from __future__ import annotations

import numpy as np

import mcdf
from mcdf.stages import FlatImage


def posterise(rgba: np.ndarray, *, levels: int = 4, merge_threshold: float = 8.0) -> FlatImage:
    """Quantise RGB to ``levels`` values per channel, then flatten.

    Parameters
    ----------
    rgba : (H, W, 4) ndarray of uint8
        sRGB with straight alpha; alpha is kept as it is.
    levels : int
        Values per channel, 2..256.
    merge_threshold : float
        Passed to mcdf's own flatten stage.
    """
    check_params(levels=levels, merge_threshold=merge_threshold)
    step = 255.0 / (levels - 1)
    out = rgba.copy()
    out[..., :3] = np.clip(np.rint(np.rint(rgba[..., :3] / step) * step), 0, 255).astype(np.uint8)
    return mcdf.stage("flatten", "default")(out, merge_threshold=merge_threshold)


def check_params(*, levels: int = 4, merge_threshold: float = 8.0) -> None:
    """Range checks, run by ``mcdf pipeline check`` before any work (and by the stage itself)."""
    if not 2 <= levels <= 256:
        raise ValueError(f"levels must lie in 2..256, got {levels}")
    if not 0 <= merge_threshold <= 200:
        raise ValueError(f"merge_threshold must lie in 0..200, got {merge_threshold}")


@mcdf.hookimpl
def mcdf_register_stages(register):
    register("flatten", "posterise", posterise, description="Posterise to N levels per channel, then flatten",
             check_params=check_params)
