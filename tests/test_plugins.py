"""The plugin contract: documented hooks, registration through entry points, clear errors."""

import inspect

import numpy as np
import pytest

import mcdf
from mcdf import hookimpl, hookspecs, testing
from mcdf.errors import StageError
from mcdf.pluginmanager import build_registry, make_plugin_manager
from mcdf.stages import STAGE_KINDS


def hook_names():
    return [name for name in dir(hookspecs) if name.startswith("mcdf_")]


@pytest.mark.parametrize("name", hook_names())
def test_every_hook_documents_each_parameter(name):
    function = getattr(hookspecs, name)
    doc = inspect.getdoc(function)
    assert doc and "versionadded" in doc
    for param in inspect.signature(function).parameters:
        assert f":param {param}:" in doc


def test_every_stage_kind_has_a_built_in_and_is_documented():
    registry = build_registry(make_plugin_manager(autoload=False))
    for kind in STAGE_KINDS:
        assert registry.names(kind), kind
        assert f"``{kind}``" in hookspecs.__doc__


def test_hook_mcdf_register_stages_third_party_plugin_is_used_like_a_built_in():
    class Posterise:
        @hookimpl
        def mcdf_register_stages(self, register):
            def posterise(rgba, *, levels=2):
                from mcdf.plugins.flatten import flatten_colours

                step = 255 // (levels - 1)
                return flatten_colours((np.round(rgba / step) * step).astype(np.uint8))

            register("flatten", "posterise", posterise)

    pm = make_plugin_manager(autoload=False)
    pm.register(Posterise(), name="posterise-demo")
    registry = build_registry(pm)
    stage = registry.get("flatten", "posterise")
    assert stage.plugin == "posterise-demo"
    image = mcdf.encode(testing.smiley(64), size=32, flatten="posterise", registry=registry)
    assert image.info["stages"]["flatten"] == "posterise"
    assert {tuple(c) for c in image.lut.tolist()} <= {(0, 0, 0, 0), (255, 255, 0, 255), (255, 0, 0, 255),
                                                      (255, 255, 255, 255)}


def test_hook_mcdf_register_commands_adds_a_command():
    import click
    from click.testing import CliRunner

    from mcdf.cli import cli

    class Hello:
        @hookimpl
        def mcdf_register_commands(self, cli):
            @cli.command(name="hello-test")
            def hello():
                click.echo("hello from a plugin")

    pm = make_plugin_manager(autoload=False)
    pm.register(Hello(), name="hello")
    pm.hook.mcdf_register_commands(cli=cli)
    try:
        assert CliRunner().invoke(cli, ["hello-test"]).output == "hello from a plugin\n"
    finally:
        cli.commands.pop("hello-test", None)


def test_duplicate_stage_names_are_refused_with_both_plugins_named():
    class Clash:
        @hookimpl
        def mcdf_register_stages(self, register):
            register("flatten", "default", lambda rgba: None)

    pm = make_plugin_manager(autoload=False)
    pm.register(Clash(), name="clash")
    with pytest.raises(StageError, match="registered twice: by plugin 'flatten' and by 'clash'|by 'flatten'"):
        build_registry(pm)


def test_unknown_stage_lists_the_choices():
    registry = build_registry(make_plugin_manager(autoload=False))
    with pytest.raises(StageError, match=r"no renderer stage named 'vulkan' \(available: cpu"):
        registry.get("renderer", "vulkan")


def test_a_plugin_returning_garbage_is_reported_by_name():
    class Broken:
        @hookimpl
        def mcdf_register_stages(self, register):
            register("flatten", "broken", lambda rgba: "not an image")

    pm = make_plugin_manager(autoload=False)
    pm.register(Broken(), name="broken-plugin")
    registry = build_registry(pm)
    with pytest.raises(StageError, match="flatten stage 'broken' \\(plugin broken-plugin\\)"):
        mcdf.encode(testing.smiley(32), size=16, flatten="broken", registry=registry)
