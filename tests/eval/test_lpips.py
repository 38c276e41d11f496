"""The optional lpips metric: a clear StageError naming what is missing, and never a download."""

from __future__ import annotations

import sys
import types

import numpy as np
import pytest

from mcdf.errors import StageError
from mcdf.pluginmanager import default_registry
from mcdf.plugins import quality_metrics
from mcdf.plugins.quality_metrics import LPIPS_BACKBONES, lpips, lpips_problem

IMAGE = np.zeros((16, 16, 3), np.uint8)


def test_lpips_is_a_registered_optional_quality_metric():
    stage = default_registry().get("quality_metric", "lpips")
    assert stage.attributes["higher_is_better"] is False
    assert stage.attributes["unavailable"] is lpips_problem


def test_without_the_packages_the_error_names_them_and_the_weights(monkeypatch, tmp_path):
    monkeypatch.setenv("TORCH_HOME", str(tmp_path / "torch"))
    for name in ("torch", "torch.hub", "torchvision", "lpips"):
        monkeypatch.setitem(sys.modules, name, None)  # import raises ImportError
    problem = lpips_problem()
    assert "torch" in problem and "torchvision" in problem and "lpips" in problem and "pip install lpips" in problem
    assert str(tmp_path / "torch" / "hub" / "checkpoints" / LPIPS_BACKBONES["alex"]) in problem
    assert "missing" in problem and "never downloads" in problem
    with pytest.raises(StageError) as error:
        lpips(IMAGE, IMAGE)
    assert str(error.value) == problem


def _fake_packages(monkeypatch, tmp_path):
    """Stand-ins for torch, torchvision and lpips, so the weight checks run without PyTorch."""
    hub = tmp_path / "hub"
    torch = types.ModuleType("torch")
    torch.hub = types.ModuleType("torch.hub")
    torch.hub.get_dir = lambda: str(hub)
    package = tmp_path / "site" / "lpips"
    package.mkdir(parents=True)
    fake_lpips = types.ModuleType("lpips")
    fake_lpips.__file__ = str(package / "__init__.py")
    fake_lpips.LPIPS = lambda **_: pytest.fail("the model must not be built when weights are missing")
    for name, module in (("torch", torch), ("torch.hub", torch.hub), ("torchvision", types.ModuleType("torchvision")),
                         ("lpips", fake_lpips)):
        monkeypatch.setitem(sys.modules, name, module)
    return hub / "checkpoints" / LPIPS_BACKBONES["alex"], package / "weights" / "v0.1" / "alex.pth"


def test_with_the_packages_but_no_weights_the_error_names_each_missing_file(monkeypatch, tmp_path):
    backbone, linear = _fake_packages(monkeypatch, tmp_path)
    quality_metrics._lpips_model.cache_clear()
    problem = lpips_problem()
    assert problem.startswith("the lpips metric (alex) needs network weights that are not present locally")
    assert str(backbone) in problem and str(linear) in problem
    assert "https://download.pytorch.org/models/alexnet-owt-7be5be79.pth" in problem and "never downloads" in problem
    with pytest.raises(StageError, match="not present locally"):
        lpips(IMAGE, IMAGE)
    # only the backbone missing: only it is named
    linear.parent.mkdir(parents=True)
    linear.write_bytes(b"")
    problem = lpips_problem()
    assert str(backbone) in problem and str(linear) not in problem
    # both present: nothing to report (the metric would load them from disk)
    backbone.parent.mkdir(parents=True)
    backbone.write_bytes(b"")
    assert lpips_problem() is None


def test_mcdf_eval_lists_lpips_as_skipped_with_the_reason(monkeypatch, tmp_path):
    from mcdf import evaluation

    monkeypatch.setitem(sys.modules, "lpips", None)
    usable, skipped = evaluation.metric_availability(("lpips", "psnr", "ssim", "flip"))
    assert usable == ["psnr", "ssim", "flip"]
    assert list(skipped) == ["lpips"] and "lpips" in skipped["lpips"] and "weights" in skipped["lpips"]
