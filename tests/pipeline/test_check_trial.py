"""`mcdf pipeline check` runs every configured stage, renderer, metric and exporter on a tiny sprite."""

import pytest

from mcdf import hookimpl, pipeline
from mcdf.pluginmanager import build_registry, make_plugin_manager

HEAD = """
[input]
paths = ["sprites/*.png"]
[output]
dir = "out"
"""


class Flaky:
    """Stages that are registered, named and typed right, and cannot run."""

    @hookimpl
    def mcdf_register_stages(self, register):
        def boom(rgba):
            return 1 / 0

        def garbage(rgba):
            return {"labels": None}

        def needs_a_package(reference, test):
            import mcdf_no_such_package  # noqa: F401

        def broken_exporter(image, path, *, layout=None):
            raise OSError("disk on fire")

        register("flatten", "boom", boom)
        register("flatten", "garbage", garbage)
        register("quality_metric", "missing", needs_a_package, higher_is_better=True)
        register("exporter", "broken", broken_exporter)


@pytest.fixture
def flaky_registry():
    pm = make_plugin_manager(autoload=True)
    pm.register(Flaky(), name="flaky-plugin")
    return build_registry(pm)


def test_a_working_config_passes_the_trial(sprites, write_config):
    config = pipeline.load_config(write_config(HEAD + """
        metrics = ["psnr", "ssim"]
        [[output.render]]
        width = 64
        [[output.export]]
        format = "png-set"
        [[output.export]]
        format = "exr"
        [encode]
        outline_metric = "sdf"
        bits = 16
    """.replace("\n        ", "\n")))
    assert pipeline.trial_run(config) == []
    assert not (sprites.parent / "out").exists()


def test_stages_that_cannot_run_are_config_errors_naming_them(sprites, write_config, flaky_registry):
    path = write_config(HEAD + """
        metrics = ["psnr", "missing"]
        [[output.export]]
        format = "broken"
        [stages.flatten]
        name = "boom"
    """.replace("\n        ", "\n"))
    config = pipeline.load_config(path, registry=flaky_registry)
    errors = pipeline.trial_run(config, flaky_registry)
    lines = [str(e) for e in errors]
    assert len(lines) == 3, lines
    assert lines[0].endswith("config.toml:10: stages.flatten.name: flatten stage 'boom' (plugin flaky-plugin) "
                             "failed on a test sprite: ZeroDivisionError: division by zero")
    assert "config.toml:6: output.metrics: quality_metric stage 'missing' (plugin flaky-plugin) failed on a " \
           "test sprite: ModuleNotFoundError: No module named 'mcdf_no_such_package'" in lines[1]
    assert "config.toml:8: output.export[0].format: exporter stage 'broken' (plugin flaky-plugin) failed on a " \
           "test sprite" in lines[2] and "disk on fire" in lines[2]
    with pytest.raises(pipeline.ConfigError) as info:
        pipeline.check_stages(config, flaky_registry)
    assert info.value.lines == lines
    garbage = pipeline.load_config(write_config(HEAD + '[stages.flatten]\nname = "garbage"\n'),
                                   registry=flaky_registry)
    [error] = pipeline.trial_run(garbage, flaky_registry)
    assert error.key == "stages.flatten.name" and "garbage" in str(error)


def test_check_fails_a_metric_whose_package_is_missing(sprites, write_config, mcdf_cli):
    from mcdf.plugins.quality_metrics import lpips_problem

    if not lpips_problem("alex"):
        pytest.skip("lpips and its weights are installed here: the metric can run")
    path = write_config(HEAD + 'metrics = ["psnr", "lpips"]\n')
    pipeline.load_config(path)  # the name is fine
    result = mcdf_cli("pipeline", "check", path)
    assert result.exit_code == 2, result.output
    [line] = result.output.strip().splitlines()
    assert line.startswith("mcdf: error: ") and "config.toml:5: output.metrics: quality_metric stage 'lpips'" in line
    assert "needs the packages" in line
