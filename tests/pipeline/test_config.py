"""Pipeline configs: defaults, and every kind of error named with file, line and key before any work."""

from pathlib import Path

import pytest

from mcdf import pipeline
from mcdf.pipeline import ConfigError

ROOT = Path(__file__).resolve().parents[2]
MINIMAL = """
[input]
paths = ["sprites/*.png"]

[output]
dir = "out"
"""


def test_minimal_config_has_sensible_defaults(sprites, write_config, tmp_path):
    config = pipeline.load_config(write_config(MINIMAL))
    assert [p.name for p in config.input.files] == ["a.png", "b.png", "c.png"]
    assert config.output.dir == tmp_path / "out"
    assert config.output.mcdf and config.output.summary and not config.output.renders
    assert config.encode == pipeline.EncodeConfig()
    assert (config.stages.flatten.name, config.stages.outline.name, config.encode.outline_metric,
            config.stages.colouring.name, config.stages.regions.name, config.stages.renderer.name) == (
        "default", "dark", "relsdf", "graph", "regsdf", "cpu")
    assert config.warnings == ()
    assert config.run.executor == "process" and config.run.workers == 0 and config.run.progress is None
    assert config.input_size == 512
    assert config.outputs("a") == ["a.mcdf"]


def test_inputs_from_files_globs_and_folders_relative_to_the_config(sprites, write_config, tmp_path):
    (sprites / "notes.txt").write_text("not an image")
    sub = sprites / "more"
    sub.mkdir()
    (sub / "d.png").write_bytes((sprites / "a.png").read_bytes())
    config_dir = tmp_path / "configs"
    config_dir.mkdir()
    path = write_config("""
        [input]
        paths = ["../sprites", "../sprites/a.png", "../sprites/*.png"]
        [output]
        dir = "../out"
    """, name="configs/c.toml")
    config = pipeline.load_config(path)
    assert [p.name for p in config.input.files] == ["a.png", "b.png", "c.png"]  # deduplicated, no .txt
    assert config.output.dir == tmp_path / "out"
    recursive = pipeline.load_config(write_config("""
        [input]
        paths = ["sprites"]
        recursive = true
        [output]
        dir = "out"
    """))
    assert [p.name for p in recursive.input.files] == ["a.png", "b.png", "c.png", "d.png"]


def test_full_config_maps_onto_encode_and_render(sprites, write_config):
    config = pipeline.load_config(write_config("""
        [input]
        paths = ["sprites/a.png"]
        [encode]
        size = 64
        input_size = 300
        outline_metric = "sdf"
        spread = 3
        reach = 1.5
        cutoff = 0.5
        bits = 16
        [stages.flatten]
        name = "default"
        merge_threshold = 12
        [output]
        dir = "out"
        metrics = ["psnr"]
        [[output.render]]
        scale = 2
        background = "white"
        [[output.render]]
        width = 100
        cutoff = 0.6
        dir = "thin"
        [run]
        executor = "inprocess"
        progress = false
    """))
    assert config.encode == pipeline.EncodeConfig(size=64, input_size=300, outline_metric="sdf", spread=3.0,
                                                  reach=1.5, cutoff=0.5, bits=16)
    assert config.stages.flatten.params == {"merge_threshold": 12.0}
    assert config.input_size == 300 and config.warnings == ()
    assert config.outputs("a") == ["a.mcdf", "a@2x.png", "thin/a@w100-c0.6.png"]
    assert config.output.renders[0].background == (255, 255, 255, 255)
    assert config.output.renders[1].background is None
    assert config.run == pipeline.RunConfig(executor="inprocess", progress=False)


def test_the_bundled_example_config_is_valid(mcdf_cli):
    result = mcdf_cli("pipeline", "check", ROOT / "examples" / "pipeline.toml")
    assert result.exit_code == 0, result.output
    assert "OK" in result.output and "6 files" in result.output and "renders/NAME@4x.png" in result.output


def test_check_command_reports_ok_and_what_would_run(sprites, write_config, mcdf_cli):
    result = mcdf_cli("pipeline", "check", write_config(MINIMAL))
    assert result.exit_code == 0, result.output
    assert "config.toml: OK" in result.output
    assert "3 files (3 to run, 0 up to date)" in result.output
    assert not (sprites.parent / "out").exists()  # checking writes nothing


# Each case: what follows HEAD (lines 1-4), and the expected "FILE:LINE: KEY: message".
HEAD = '[input]\npaths = ["sprites/*.png"]\n[output]\ndir = "out"\n'
BAD = {
    "unknown table": ("[inputs]\npaths = []\n", r"config.toml:5: inputs: unknown key .*did you mean 'input'"),
    "unknown key": ('fromat = "png"\n', r"config.toml:5: output.fromat: unknown key \(allowed: dir, mcdf"),
    "unknown stage": ('[stages.flatten]\nname = "nope"\n',
                      r"config.toml:6: stages.flatten.name: no flatten stage named 'nope' \(available: default"),
    "unknown stage kind": ('[stages.flaten]\nname = "default"\n',
                           r"config.toml:5: stages.flaten: unknown key .*did you mean 'flatten'"),
    "unknown stage parameter": ("[stages.flatten]\nlevels = 3\n",
                                r"config.toml:6: stages.flatten.levels: unknown parameter of flatten stage 'default' "
                                r"\(plugin flatten; parameters: merge_threshold"),
    "bad parameter type": ('[stages.flatten]\nmerge_threshold = "big"\n',
                           r'config.toml:6: stages.flatten.merge_threshold: must be a number, got "big"'),
    "bad type": ('[encode]\nsize = "large"\n', r'config.toml:6: encode.size: must be an integer, got "large"'),
    "float for int": ("[encode]\nsize = 64.5\n", r"config.toml:6: encode.size: must be an integer, got 64.5"),
    "out of range": ("[encode]\nsize = 0\n", r"config.toml:6: encode.size: must be >= 1 and <= 8192, got 0"),
    "bad choice": ("[encode]\nbits = 12\n", r"config.toml:6: encode.bits: must be one of 8, 16, got 12"),
    "bad metric name": ('metrics = ["mse"]\n', r"config.toml:5: output.metrics: no quality_metric stage named 'mse'"),
    "bad render": ("[[output.render]]\nscale = 2\n[[output.render]]\nscale = -1\n",
                   r"config.toml:8: output.render\[1\].scale: must be > 0"),
    "bad colour": ('[[output.render]]\nbackground = "blurple"\n',
                   r"config.toml:6: output.render\[0\].background: 'blurple' is not a colour"),
    "clashing renders": ("[[output.render]]\nscale = 2\n[[output.render]]\nscale = 2\n",
                         r"config.toml:7: output.render\[1\].suffix: renders 1 and 2 would both write NAME@2x.png"),
    "bad executor": ('[run]\nexecutor = "threads"\n',
                     r'config.toml:6: run.executor: must be one of process, inprocess, dask, got "threads"'),
    "address without dask": ('[run]\naddress = "tcp://localhost:8786"\n',
                             r"config.toml:6: run.address: only the dask executor takes an address"),
    "field metric not storable": ('[encode]\noutline_metric = "log"\n',
                                  r'config.toml:6: encode.outline_metric: must be one of relsdf, sdf, df, none, relsdf1, relsdf2, '
                                  r'relsdf3, got "log"'),
    "old field metric not storable": ('[stages.field_metric]\nname = "log"\n',
                                      r"config.toml:6: stages.field_metric.name: must be one of relsdf, sdf, df, none, relsdf1, relsdf2, relsdf3"),
    "relsdf base range": ("[encode]\nrelsdf_base = 1\n", r"config.toml:6: encode.relsdf_base: must be > 1 and <= 1e\+06"),
    "max_pixels range": ("[encode]\nmax_pixels = 0\n", r"config.toml:6: encode.max_pixels: must be >= 1, got 0"),
    "stage parameter in encode": ("[encode]\nmerge_threshold = 3\n",
                                  r"config.toml:6: encode.merge_threshold: unknown key .*merge_threshold is a "
                                  r"parameter of \[stages.flatten\]"),
    "alias and new name": ('[encode]\noutline_metric = "df"\n[stages.field_metric]\nname = "sdf"\n',
                           r"config.toml:8: stages.field_metric.name: encode.outline_metric and "
                           r"stages.field_metric.name are the same setting; give only encode.outline_metric"),
    "params on a fixed stage": ("[stages.colouring]\nreach = 3\n",
                                r"config.toml:6: stages.colouring.reach: unknown key.*did you mean encode.reach"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_invalid_configs_give_one_error_with_file_line_and_key(case, sprites, write_config, mcdf_cli):
    extra, expected = BAD[case]
    path = write_config(HEAD + extra)
    with pytest.raises(ConfigError, match=expected):
        pipeline.load_config(path)
    result = mcdf_cli("pipeline", "check", path)
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mcdf: error: ") and "config.toml:" in lines[0], result.output
    assert not (sprites.parent / "out").exists()


def test_missing_inputs_are_named_with_their_line(sprites, write_config):
    path = write_config("""
        [input]
        paths = [
            "sprites/a.png",
            "sprites/missing.png",
        ]
        [output]
        dir = "out"
    """)
    with pytest.raises(ConfigError) as info:
        pipeline.load_config(path)
    assert info.value.key == "input.paths" and info.value.line == 4
    assert "input 'sprites/missing.png' does not exist" in str(info.value)
    with pytest.raises(ConfigError, match=r"config.toml:2: input.paths: 'nothing/\*.png' matches no input files"):
        pipeline.load_config(write_config('[input]\npaths = ["nothing/*.png"]\n[output]\ndir = "out"\n'))
    (sprites / "notes.txt").write_text("x")
    with pytest.raises(ConfigError, match=r"'sprites/notes.txt': unsupported input type '.txt'"):
        pipeline.load_config(write_config('[input]\npaths = ["sprites/notes.txt"]\n[output]\ndir = "out"\n'))


def test_required_keys(sprites, write_config):
    with pytest.raises(ConfigError, match=r"config.toml: output: missing table \[output\]"):
        pipeline.load_config(write_config('[input]\npaths = ["sprites/*.png"]\n'))
    with pytest.raises(ConfigError, match=r"config.toml:3: output.dir: missing \(required\)"):
        pipeline.load_config(write_config('[input]\npaths = ["sprites/*.png"]\n[output]\nmcdf = true\n'))
    with pytest.raises(ConfigError, match=r"config.toml: input: missing table \[input\]"):
        pipeline.load_config(write_config('[output]\ndir = "out"\n'))
    with pytest.raises(ConfigError, match=r"input.paths: must be a non-empty list"):
        pipeline.load_config(write_config('[input]\npaths = []\n[output]\ndir = "out"\n'))


def test_invalid_toml_and_missing_file(write_config, tmp_path, mcdf_cli):
    with pytest.raises(ConfigError, match=r"config.toml:2: invalid TOML: .*line 2"):
        pipeline.load_config(write_config('[input]\npaths = \n'))
    result = mcdf_cli("pipeline", "run", tmp_path / "nope.toml")
    assert result.exit_code == 2 and "nope.toml: no such file" in result.output


def test_two_inputs_with_one_name_are_refused(sprites, write_config):
    other = sprites / "more"
    other.mkdir()
    (other / "a.png").write_bytes((sprites / "a.png").read_bytes())
    with pytest.raises(ConfigError, match=r"input.paths: two inputs would write the same outputs \(a\.\*\)"):
        pipeline.load_config(write_config('[input]\npaths = ["sprites", "sprites/more"]\n[output]\ndir = "out"\n'))


def test_dotted_keys_and_inline_tables_still_get_lines(sprites, write_config):
    path = write_config('input.paths = ["sprites/a.png"]\noutput.dir = "out"\noutput.colour = 3\n')
    with pytest.raises(ConfigError, match=r"config.toml:3: output.colour: unknown key"):
        pipeline.load_config(path)
    path = write_config('[input]\npaths = ["sprites/a.png"]\n[output]\ndir = "out"\n'
                        'render = [{scale = 2}, {scale = "x"}]\n')
    with pytest.raises(ConfigError, match=r"config.toml:5: output.render\[1\].scale: must be a number"):
        pipeline.load_config(path)


def test_parse_config_from_python_data(sprites, tmp_path):
    config = pipeline.parse_config({"input": {"paths": ["sprites/*.png"]}, "output": {"dir": "out"}},
                                   base_dir=tmp_path)
    assert len(config.input.files) == 3
    with pytest.raises(ConfigError, match=r"^config: encode.size: must be an integer"):
        pipeline.parse_config({"input": {"paths": ["sprites"]}, "output": {"dir": "o"}, "encode": {"size": "x"}},
                              base_dir=tmp_path)


def test_the_output_folder_is_never_read_as_input(sprites, write_config):
    (sprites / "out").mkdir()
    (sprites / "out" / "a@4x.png").write_bytes((sprites / "a.png").read_bytes())
    config = pipeline.load_config(write_config("""
        [input]
        paths = ["sprites"]
        recursive = true
        [output]
        dir = "sprites/out"
    """))
    assert [p.name for p in config.input.files] == ["a.png", "b.png", "c.png"]


def test_encode_takes_every_encode_setting_by_its_one_name(sprites, write_config):
    """[encode] keys are the names of mcdf.options.ENCODE (those no stage takes), checked by the Setting."""
    from mcdf.options import ENCODE

    assert pipeline.schema.ENCODE_KEYS == tuple(s.name for s in ENCODE if s.stage is None)
    assert pipeline.EncodeConfig() == pipeline.EncodeConfig(**{s.name: s.default for s in ENCODE if s.stage is None})
    config = pipeline.load_config(write_config(MINIMAL + """
        [encode]
        size = 32
        input_size = 100
        outline_metric = "df"
        relsdf_base = 3
        relsdf_rate = 5
        min_region_area = 2
        max_pixels = 5000
    """.replace("\n        ", "\n")))
    assert config.encode == pipeline.EncodeConfig(size=32, input_size=100, outline_metric="df", relsdf_base=3.0,
                                                  relsdf_rate=5.0, min_region_area=2, max_pixels=5000)
    assert config.warnings == ()


def test_old_key_names_still_work_with_one_warning_each(sprites, write_config, mcdf_cli):
    path = write_config("""
        [input]
        paths = ["sprites/*.png"]
        svg_size = 300
        max_pixels = 5000
        [encode]
        size = 32
        [stages.field_metric]
        name = "sdf"
        base = 3.0
        rate = 5.0
        [output]
        dir = "out"
    """)
    config = pipeline.load_config(path)
    assert config.encode == pipeline.EncodeConfig(size=32, input_size=300, max_pixels=5000, outline_metric="sdf",
                                                  relsdf_base=3.0, relsdf_rate=5.0)
    assert config.warnings == (
        f"{path}:3: input.svg_size: deprecated; use encode.input_size",
        f"{path}:4: input.max_pixels: deprecated; use encode.max_pixels",
        f"{path}:8: stages.field_metric.name: deprecated; use encode.outline_metric",
        f"{path}:9: stages.field_metric.base: deprecated; use encode.relsdf_base",
        f"{path}:10: stages.field_metric.rate: deprecated; use encode.relsdf_rate",
    )
    result = mcdf_cli("pipeline", "check", path)
    assert result.exit_code == 0, result.output
    warnings = [line for line in result.output.splitlines() if line.startswith("mcdf: warning: ")]
    assert len(warnings) == 5 and "input.svg_size: deprecated; use encode.input_size" in warnings[0]
    # the same keys with their current names give the same stamps
    same = pipeline.load_config(write_config(MINIMAL + """
        [encode]
        size = 32
        input_size = 300
        max_pixels = 5000
        outline_metric = "sdf"
        relsdf_base = 3.0
        relsdf_rate = 5.0
    """.replace("\n        ", "\n"), name="new.toml"))
    assert same.item_settings() == config.item_settings()


def test_every_independent_error_is_reported_at_once(sprites, write_config, mcdf_cli):
    path = write_config("""
        [input]
        paths = ["sprites/*.png", "sprites/missing.png"]
        recursive = "yes"
        [encode]
        size = 0
        bits = 12
        colours = 3
        [stages.flatten]
        name = "nope"
        [stages.outline]
        max_luminance = "dim"
        [output]
        dir = "out"
        metrics = ["mse", "psnr", "nope"]
        [[output.render]]
        scale = -1
        [[output.render]]
        background = "blurple"
        [[output.export]]
        format = "npz"
        [run]
        executor = "threads"
        progress = "sometimes"
    """)
    with pytest.raises(ConfigError) as info:
        pipeline.load_config(path)
    expected = [
        "config.toml:2: input.paths: input 'sprites/missing.png' does not exist",
        'config.toml:3: input.recursive: must be true or false, got "yes"',
        "config.toml:5: encode.size: must be >= 1 and <= 8192, got 0",
        "config.toml:6: encode.bits: must be one of 8, 16, got 12",
        "config.toml:7: encode.colours: unknown key",
        "config.toml:9: stages.flatten.name: no flatten stage named 'nope'",
        'config.toml:11: stages.outline.max_luminance: must be a number, got "dim"',
        "config.toml:14: output.metrics: no quality_metric stage named 'mse'",
        "config.toml:14: output.metrics: no quality_metric stage named 'nope'",
        "config.toml:16: output.render[0].scale: must be > 0",
        "config.toml:18: output.render[1].background: 'blurple' is not a colour",
        "config.toml:20: output.export[0].format: no exporter stage named 'npz'",
        'config.toml:22: run.executor: must be one of process, inprocess, dask, got "threads"',
        "config.toml:23: run.progress: must be \"auto\", true or false, got 'sometimes'",
    ]
    error = info.value
    assert len(error.errors) == len(expected), error.lines
    for line, want in zip(error.lines, expected):
        assert line.startswith(str(path.parent)) and want in line, (line, want)
    assert str(error) == "\n".join(error.lines)  # one line each
    assert (error.key, error.line) == ("input.paths", 2)  # the first error's
    result = mcdf_cli("pipeline", "check", path)
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert lines == [f"mcdf: error: {line}" for line in error.lines]
    result = mcdf_cli("pipeline", "run", path)
    assert result.exit_code == 2 and len(result.output.strip().splitlines()) == len(expected)
    assert not (sprites.parent / "out").exists()


def test_the_defaults_examples_pipeline_toml_shows_are_the_defaults():
    """examples/pipeline.toml comments out each key at its default: uncommented, nothing changes."""
    import re
    import tomllib

    text = (ROOT / "examples" / "pipeline.toml").read_text()
    section, lines, shown = None, [], 0
    for line in text.splitlines():
        header = re.match(r"^(?:# )?\[+([\w.]+)\]", line)  # [encode], [[output.render]], # [run]
        if header:
            section = header[1]
            line = "[run]" if section == "run" else line
        entry = re.match(r"^# (\w+ = .+?)\s+#(.*)$", line)
        if entry and section in ("encode", "output", "run") and "default:" not in entry[2]:
            line, shown = entry[1], shown + 1
        lines.append(line)
    uncommented = "\n".join(lines)
    assert shown >= 15, shown
    kwargs = dict(base_dir=ROOT / "examples", source="examples/pipeline.toml")
    as_shipped = pipeline.parse_config(tomllib.loads(text), text=text, **kwargs)
    spelled_out = pipeline.parse_config(tomllib.loads(uncommented), text=uncommented, **kwargs)
    assert spelled_out.encode == as_shipped.encode
    assert spelled_out.output == as_shipped.output
    assert spelled_out.run == as_shipped.run
