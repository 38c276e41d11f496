"""Packaging: one import name (``mcdf``), every package listed, built-in stages via entry points."""

import importlib.util
import tomllib
from importlib.metadata import entry_points
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_no_generic_top_level_modules_are_importable():
    for name in ("plugins", "formats", "mcdf_cli"):
        assert importlib.util.find_spec(name) is None, name


def test_every_package_folder_is_listed_in_pyproject():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    folders = {prefix: ROOT / folder for prefix, folder in config["package-dir"].items()}
    found = set()
    for prefix, folder in folders.items():
        for init in folder.rglob("__init__.py"):
            rel = init.parent.relative_to(folder).parts
            found.add(".".join((prefix, *rel)))
    assert found == listed


def test_built_in_stages_come_from_the_mcdf_entry_point_group():
    names = {ep.name: ep.value for ep in entry_points(group="mcdf") if ep.dist and ep.dist.name == "mcdf"}
    for module in ("sources", "flatten", "outline", "field-metrics", "colouring", "regions", "render-cpu",
                   "quality-metrics"):
        assert module in names
        assert names[module].startswith("mcdf.plugins.")
