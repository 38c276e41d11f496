"""`mcdf plugins list` and the plugin author's guide (docs/plugins.md)."""

import json
from pathlib import Path

from mcdf import hookspecs
from mcdf.pluginmanager import build_registry, make_plugin_manager
from mcdf.stages import STAGE_KINDS

ROOT = Path(__file__).resolve().parents[2]


def test_plugins_list_shows_every_stage_with_its_distribution(mcdf_cli):
    result = mcdf_cli("plugins", "list")
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert lines[0].split() == ["KIND", "NAME", "PLUGIN", "DISTRIBUTION", "VERSION", "DESCRIPTION"]
    registry = build_registry(make_plugin_manager())
    assert len(lines) == 1 + len(registry.all())
    flatten = next(line for line in lines if line.split()[:2] == ["flatten", "default"])
    assert flatten.split()[2:5] == ["flatten", "mcdf", "0.1.0"] and "Flat colours" in flatten
    for kind in STAGE_KINDS:
        assert any(line.split()[0] == kind for line in lines[1:]), kind


def test_plugins_list_json(mcdf_cli):
    result = mcdf_cli("plugins", "list", "--json")
    rows = json.loads(result.output)
    psnr = next(r for r in rows if r["name"] == "psnr")
    assert psnr == {"kind": "quality_metric", "name": "psnr", "plugin": "quality-metrics", "distribution": "mcdf",
                    "version": "0.1.0", "description": "Peak signal-to-noise ratio in dB (higher is better)."}


def test_every_hook_and_stage_kind_is_documented_for_plugin_authors():
    guide = (ROOT / "docs" / "plugins.md").read_text()
    hooks = [name for name in dir(hookspecs) if name.startswith("mcdf_")]
    assert hooks
    for hook in hooks:
        assert f"`{hook}(" in guide, hook
    for kind in STAGE_KINDS:
        assert f"`{kind}`" in guide, kind
    assert "[project.entry-points.mcdf]" in guide and "check_params" in guide
