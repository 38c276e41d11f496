"""Quality metrics against a reference image: PSNR and SSIM (scikit-image) and FLIP.

Inputs are (H, W, 3) uint8 sRGB images of the same size (composite transparent images
over a background first). The libraries are imported on first use, so mcdf works
without them; a missing one is reported by name.
"""

from __future__ import annotations

import numpy as np

from mcdf import hookimpl
from mcdf.errors import StageError


def _check(reference: np.ndarray, test: np.ndarray) -> None:
    if reference.shape != test.shape or reference.ndim != 3 or reference.shape[2] != 3:
        raise StageError(f"metrics need two (H, W, 3) images of one size, got {reference.shape} and {test.shape}")


def psnr(reference: np.ndarray, test: np.ndarray) -> float:
    """Peak signal-to-noise ratio in dB (higher is better)."""
    _check(reference, test)
    from skimage.metrics import peak_signal_noise_ratio

    return float(peak_signal_noise_ratio(reference, test, data_range=255))


def ssim(reference: np.ndarray, test: np.ndarray) -> float:
    """Structural similarity over the RGB channels (higher is better)."""
    _check(reference, test)
    from skimage.metrics import structural_similarity

    return float(structural_similarity(reference, test, channel_axis=2, data_range=255))


def flip(reference: np.ndarray, test: np.ndarray) -> float:
    """Mean LDR-FLIP error (NVIDIA, 2020; lower is better), default viewing conditions."""
    _check(reference, test)
    try:
        import flip_evaluator
    except ImportError:
        raise StageError("the flip metric needs the 'flip-evaluator' package (pip install flip-evaluator)") from None
    ref = reference.astype(np.float32) / 255.0
    tst = test.astype(np.float32) / 255.0
    _, mean_error, _ = flip_evaluator.evaluate(ref, tst, "LDR")
    return float(mean_error)


@hookimpl
def mcdf_register_stages(register):
    register("quality_metric", "psnr", psnr, higher_is_better=True)
    register("quality_metric", "ssim", ssim, higher_is_better=True)
    register("quality_metric", "flip", flip, higher_is_better=False)
