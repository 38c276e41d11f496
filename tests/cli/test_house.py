"""The house rules of issue 16: a CLI that starts at once, one name per setting, stage contracts
checked at registration, and output rules that never lose a file."""

import inspect
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

import mcdf
from mcdf import hookimpl, testing
from mcdf.cli import cli
from mcdf.errors import StageError
from mcdf.options import ENCODE, RENDER
from mcdf.pluginmanager import build_registry, make_plugin_manager


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture
def sprite(tmp_path) -> Path:
    path = tmp_path / "sprite.png"
    Image.fromarray(testing.smiley(64)).save(path)
    return path


@pytest.fixture
def fields(tmp_path, sprite) -> Path:
    path = tmp_path / "sprite.mcdf"
    assert run("encode", sprite, "-o", path, "--size", "32").exit_code == 0
    return path


# --------------------------------------------------------------------------- start-up


@pytest.mark.parametrize("argv", [["--version"], ["--help"], ["render", "--help"], ["pipeline", "--help"]])
def test_version_and_help_import_no_numpy(argv):
    code = ("import sys\nfrom mcdf.cli import main\ntry:\n    main(%r)\nexcept SystemExit as e:\n    code = e.code\n"
            "heavy = sorted(m for m in ('numpy', 'cv2', 'networkx', 'mcdf.api', 'mcdf.plugins.render_cpu') "
            "if m in sys.modules)\nprint('HEAVY', heavy, code)" % argv)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "HEAVY [] 0" in out


def test_import_mcdf_is_lazy_and_complete():
    code = "import sys, mcdf\nassert 'numpy' not in sys.modules\nmcdf.encode\nassert 'numpy' in sys.modules\nprint('ok')"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.strip() == "ok"
    assert set(mcdf.__all__) <= set(dir(mcdf))
    with pytest.raises(AttributeError):
        mcdf.no_such_name


def test_python_dash_m_runs_the_cli():
    out = subprocess.run([sys.executable, "-m", "mcdf.cli", "--version"], capture_output=True, text=True, check=True)
    assert mcdf.__version__ in out.stdout


# --------------------------------------------------------------------------- one name per setting


def test_api_defaults_are_the_settings_defaults():
    params = inspect.signature(mcdf.encode).parameters
    for setting in ENCODE:
        if setting.name in params:
            assert params[setting.name].default == setting.default, setting.name


def test_stage_parameter_defaults_match_the_builtin_stages():
    for setting in ENCODE:
        if setting.stage:
            name = {"flatten": "default", "outline": "dark"}[setting.stage]
            signature = inspect.signature(mcdf.stage(setting.stage, name).function)
            assert signature.parameters[setting.name].default == setting.default, setting.name


def test_cli_options_are_made_from_the_settings():
    encode = cli.get_command(None, "encode")
    render = cli.get_command(None, "render")
    flags = {opt for p in encode.params for opt in p.opts}
    assert {s.flag for s in ENCODE} <= flags
    assert {s.flag for s in RENDER} <= {opt for p in render.params for opt in p.opts}


def test_deprecated_names_still_work_and_warn():
    rgba = testing.smiley(48)
    with pytest.warns(DeprecationWarning, match="sample_bits"):
        image = mcdf.encode(rgba, size=24, sample_bits=16)
    assert image.region_fields.dtype == np.uint16
    with pytest.raises(TypeError, match="unexpected keyword argument 'bogus'"):
        mcdf.encode(rgba, bogus=1)
    svg = Path(__file__).resolve().parents[2] / "examples" / "openmoji" / "1F604.svg"
    with pytest.warns(DeprecationWarning, match="target_size"):
        assert mcdf.load_image(svg, target_size=40).shape[:2] == (40, 40)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert mcdf.load_image(svg, input_size=40).shape[:2] == (40, 40)


def test_encode_file_is_the_encode_command(tmp_path, sprite):
    image = mcdf.encode_file(sprite, size=32, bits=16, merge_threshold=8.0)
    assert (image.width, image.height) == (32, 32) and image.info["source"] == "sprite.png"
    assert image.region_fields.dtype == np.uint16


# --------------------------------------------------------------------------- stage contracts


def _registry_with(kind, function):
    class Plugin:
        @hookimpl
        def mcdf_register_stages(self, register):
            register(kind, "odd", function)

    pm = make_plugin_manager(autoload=False)
    pm.register(Plugin(), name="odd-plugin")
    return build_registry(pm)


@pytest.mark.parametrize("kind,function", [
    ("flatten", lambda: None),                                    # takes no image
    ("renderer", lambda image, *, width: None),                   # no height, cutoff, background
    ("quality_metric", lambda reference: 0.0),                    # one image only
    ("field_metric", lambda outline, *, spread, base: None),      # no rate
])
def test_a_stage_that_cannot_be_called_fails_at_registration(kind, function):
    with pytest.raises(StageError, match=rf"plugin 'odd-plugin' registers {kind} stage 'odd' that cannot be called"):
        _registry_with(kind, function)


def test_stages_may_take_a_subset_of_optional_arguments_or_kwargs():
    assert _registry_with("renderer", lambda image, *, width, height, cutoff, background: None).get("renderer", "odd")
    assert _registry_with("renderer", lambda image, **kw: None).get("renderer", "odd")
    assert _registry_with("flatten", lambda rgba, *, levels=4: None).get("flatten", "odd")


def test_a_plugin_builds_on_another_stage_through_the_registry():
    flat = mcdf.stage("flatten", "default")(testing.smiley(32), merge_threshold=8.0)
    assert flat.labels.shape == (32, 32)
    with pytest.raises(StageError, match="no flatten stage named 'nope'"):
        mcdf.stage("flatten", "nope")


# --------------------------------------------------------------------------- output rules


def test_several_inputs_and_a_file_output_is_an_error(tmp_path, sprite):
    other = tmp_path / "other.png"
    other.write_bytes(sprite.read_bytes())
    result = run("encode", sprite, other, "-o", tmp_path / "both.mcdf")
    assert result.exit_code == 2 and result.output.count("\n") == 1
    assert "need an output folder" in result.output and not (tmp_path / "both.mcdf").exists()


def test_an_output_that_would_overwrite_an_input_is_refused(tmp_path, sprite, fields):
    before = sprite.read_bytes()
    result = run("encode", sprite, "-o", sprite)
    assert result.exit_code == 2 and "would overwrite the input" in result.output
    assert sprite.read_bytes() == before
    before = fields.read_bytes()
    result = run("render", fields, "-o", tmp_path / "sprite.mcdf")
    assert result.exit_code == 2 and fields.read_bytes() == before


def test_two_inputs_with_one_output_name_are_refused_before_any_work(tmp_path, sprite):
    (tmp_path / "a").mkdir()
    twin = tmp_path / "a" / "sprite.png"
    twin.write_bytes(sprite.read_bytes())
    out = tmp_path / "out"
    result = run("encode", sprite, twin, "-o", f"{out}/")
    assert result.exit_code == 2 and "would both write" in result.output
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize("suffix,magic", [(".jpg", b"\xff\xd8\xff"), (".jpeg", b"\xff\xd8\xff"),
                                          (".webp", b"RIFF"), (".png", b"\x89PNG")])
def test_render_writes_the_format_its_name_says(tmp_path, fields, suffix, magic):
    target = tmp_path / f"out{suffix}"
    result = run("render", fields, "-o", target, "--background", "white")
    assert result.exit_code == 0, result.output
    assert target.read_bytes().startswith(magic)
    assert Image.open(target).size == (64, 64)


def test_render_refuses_formats_it_cannot_write_and_transparent_jpegs(tmp_path, fields):
    result = run("render", fields, "-o", tmp_path / "out.gif")
    assert result.exit_code == 2 and "cannot write images of type '.gif'" in result.output
    result = run("render", fields, "-o", tmp_path / "out.jpg")  # transparent background
    assert result.exit_code == 2 and "JPEG holds no transparency" in result.output
    assert not (tmp_path / "out.jpg").exists()


def test_render_keeps_the_aspect_ratio_unless_asked(tmp_path, fields):
    result = run("render", fields, "-o", tmp_path / "fit.png", "--width", 300, "--height", 100)
    assert result.exit_code == 0 and Image.open(tmp_path / "fit.png").size == (100, 100)
    result = run("render", fields, "-o", tmp_path / "fill.png", "--width", 300, "--height", 100, "--stretch")
    assert result.exit_code == 0 and Image.open(tmp_path / "fill.png").size == (300, 100)


@pytest.mark.parametrize("argv", [["encode"], ["render", "x.mcdf"], ["nosuchcommand"], ["encode", "--size", "x"]])
def test_usage_errors_are_one_line(argv):
    result = CliRunner().invoke(cli, argv)
    assert result.exit_code == 2
    assert result.output.startswith("mcdf: error: ") and result.output.count("\n") == 1, result.output


def test_no_public_name_of_a_package_is_also_one_of_its_submodules():
    """A submodule import sets the package attribute of its name: ``pipeline.plan`` would become
    the module ``mcdf.pipeline.plan`` instead of the function, depending on import order."""
    import pkgutil

    import mcdf.evaluation
    import mcdf.pipeline

    for package in (mcdf, mcdf.pipeline, mcdf.evaluation):
        submodules = {m.name for m in pkgutil.iter_modules(package.__path__)}
        assert not submodules & set(package.__all__), package.__name__
