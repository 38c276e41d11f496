"""A real third-party plugin: examples/plugin-posterise installed into this venv, used by a pipeline."""

import importlib.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import mcdf
from mcdf.pluginmanager import default_registry

ROOT = Path(__file__).resolve().parents[2]
PLUGIN = ROOT / "examples" / "plugin-posterise"


def pip(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pip", *args], capture_output=True, text=True,
                          env={**os.environ, "PIP_DISABLE_PIP_VERSION_CHECK": "1"})


def _can_build_without_isolation() -> bool:
    """Building needs bdist_wheel: in setuptools >= 70.1, or from the wheel package."""
    try:
        import setuptools
    except ImportError:
        return False
    version = tuple(int(p) for p in setuptools.__version__.split(".")[:2] if p.isdigit())
    return version >= (70, 1) or importlib.util.find_spec("wheel") is not None


@pytest.fixture(scope="module")
def posterise_installed(tmp_path_factory):
    source = tmp_path_factory.mktemp("plugin") / "plugin-posterise"
    shutil.copytree(PLUGIN, source)  # builds write build/ and *.egg-info: keep them out of the repo
    isolation = ["--no-build-isolation"] if _can_build_without_isolation() else []
    done = pip("install", "--quiet", "--no-deps", *isolation, str(source))
    if done.returncode:
        pytest.fail(f"pip install {source} failed:\n{done.stdout}\n{done.stderr}")
    default_registry.cache_clear()
    yield source
    pip("uninstall", "--yes", "--quiet", "mcdf-posterise")
    default_registry.cache_clear()


def mcdf_command(*args, cwd) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mcdf.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env={k: v for k, v in os.environ.items() if k != "MCDF_DISABLE_PLUGIN_AUTOLOAD"})


def test_a_pipeline_uses_the_installed_posterise_stage(posterise_installed, sprites, write_config, tmp_path):
    listed = mcdf_command("plugins", "list", "--json", cwd=tmp_path)
    assert listed.returncode == 0, listed.stderr
    (row,) = [r for r in json.loads(listed.stdout) if r["name"] == "posterise"]
    assert row == {"kind": "flatten", "name": "posterise", "plugin": "posterise", "distribution": "mcdf-posterise",
                   "version": "0.1.0", "description": "Posterise to N levels per channel, then flatten"}

    path = write_config("""
        [input]
        paths = ["sprites/*.png"]
        [encode]
        size = 32
        [stages.flatten]
        name = "posterise"
        levels = 3
        [output]
        dir = "out"
    """)
    done = mcdf_command("pipeline", "run", path.name, cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "3 done" in done.stdout
    for name in "abc":
        image = mcdf.read_mcdf(tmp_path / "out" / f"{name}.mcdf")
        assert image.info["stages"]["flatten"] == "posterise"
        colours = {tuple(c) for c in image.lut.tolist()}
        assert len(colours) >= 2
        for r, g, b, a in colours:
            assert (a == 0 and (r, g, b) == (0, 0, 0)) or (a == 255 and {r, g, b} <= {0, 128, 255}), colours

    # Its check_params runs at validation: a bad level count is refused before any work, with the line.
    path.write_text(path.read_text().replace("levels = 3", "levels = 1"))
    refused = mcdf_command("pipeline", "check", path.name, cwd=tmp_path)
    assert refused.returncode == 2
    assert refused.stderr.strip() == ("mcdf: error: config.toml:7: stages.flatten.levels: levels must lie in 2..256, "
                                      "got 1 (flatten stage 'posterise', plugin posterise)")
    path.write_text(path.read_text().replace("levels = 1", 'levels = "three"'))
    refused = mcdf_command("pipeline", "check", path.name, cwd=tmp_path)
    assert refused.returncode == 2 and 'stages.flatten.levels: must be an integer, got "three"' in refused.stderr
