"""Quality metrics against a reference image: PSNR and SSIM (scikit-image), FLIP, and
LPIPS (optional: lpips, PyTorch and locally present weights; nothing is downloaded).

Inputs are (H, W, 3) uint8 sRGB images of the same size (composite transparent images
over a background first). The libraries are imported on first use, so mcdf works
without them; a missing one is reported by name.
"""

from __future__ import annotations

import importlib
import os
from functools import lru_cache
from pathlib import Path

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


#: torchvision checkpoints lpips loads as its backbone, by ``net``; torchvision would
#: download them from https://download.pytorch.org/models/ into ``TORCH_HOME/hub/checkpoints``.
LPIPS_BACKBONES = {"alex": "alexnet-owt-7be5be79.pth", "vgg": "vgg16-397923af.pth",
                   "squeeze": "squeezenet1_1-b8a52dc0.pth"}


def _torch_hub_dir() -> Path:
    """torch.hub's cache folder, worked out the way torch does when torch is not importable."""
    try:
        import torch.hub

        return Path(torch.hub.get_dir())
    except ImportError:
        home = os.environ.get("TORCH_HOME") or os.path.join(os.environ.get("XDG_CACHE_HOME") or "~/.cache", "torch")
        return Path(home).expanduser() / "hub"


def lpips_weights(net: str = "alex", version: str = "0.1") -> list[Path]:
    """The weight files the lpips metric needs: lpips's linear layers and the torchvision backbone."""
    import lpips as lpips_package

    linear = Path(lpips_package.__file__).resolve().parent / "weights" / f"v{version}" / f"{net}.pth"
    return [linear, _torch_hub_dir() / "checkpoints" / LPIPS_BACKBONES[net]]


def lpips_problem(net: str = "alex") -> str | None:
    """Why the lpips metric cannot run here, or None when it can. Checks only; never downloads."""
    backbone = _torch_hub_dir() / "checkpoints" / LPIPS_BACKBONES[net]
    url = f"https://download.pytorch.org/models/{backbone.name}"
    missing = []
    for module in ("torch", "torchvision", "lpips"):
        try:
            importlib.import_module(module)
        except ImportError:
            missing.append(module)
    if missing:
        state = "present" if backbone.is_file() else "missing"
        return (f"the lpips metric needs the packages {', '.join(missing)} (not installed: pip install lpips, which "
                f"installs PyTorch) and the network weights {backbone} ({state}; from {url}) plus lpips's own "
                f"weights/v0.1/{net}.pth; mcdf never downloads them at run time")
    absent = [path for path in lpips_weights(net) if not path.is_file()]
    if absent:
        return (f"the lpips metric ({net}) needs network weights that are not present locally: "
                f"{', '.join(str(p) for p in absent)}; mcdf never downloads at run time: put "
                + " and ".join(url if p == backbone else f"the lpips package's {p.name}" for p in absent)
                + " there")
    return None


@lru_cache(maxsize=2)
def _lpips_model(net: str):
    import lpips as lpips_package

    return lpips_package.LPIPS(net=net, verbose=False).eval()


def lpips(reference: np.ndarray, test: np.ndarray, *, net: str = "alex") -> float:
    """LPIPS distance (Zhang et al. 2018, AlexNet; lower is better); needs lpips, PyTorch and local weights."""
    _check(reference, test)
    problem = lpips_problem(net)
    if problem:
        raise StageError(problem)
    import torch

    def tensor(image):
        return torch.from_numpy(image.astype(np.float32) / 127.5 - 1.0).permute(2, 0, 1)[None]

    with torch.no_grad():
        return float(_lpips_model(net)(tensor(reference), tensor(test)).mean())


@hookimpl
def mcdf_register_stages(register):
    register("quality_metric", "psnr", psnr, higher_is_better=True)
    register("quality_metric", "ssim", ssim, higher_is_better=True)
    register("quality_metric", "flip", flip, higher_is_better=False)
    # optional: ``unavailable()`` says why it cannot run (missing packages or weights) without running it
    register("quality_metric", "lpips", lpips, higher_is_better=False, unavailable=lpips_problem)
