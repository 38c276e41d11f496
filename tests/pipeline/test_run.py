"""Running pipelines: outputs, resume, failure isolation, failing plugins, the process pool, progress."""

import json
import os
import time

import numpy as np
import pytest
from PIL import Image

import mcdf
from mcdf import hookimpl, pipeline
from mcdf.pluginmanager import build_registry, make_plugin_manager

INPROCESS = """
[input]
paths = ["sprites/*.png"]
[encode]
size = 32
[output]
dir = "out"
{output}
[run]
executor = "inprocess"
"""


def summary_of(tmp_path):
    return json.loads((tmp_path / "out" / "summary.json").read_text())


def test_minimal_config_encodes_every_input_on_the_process_pool(sprites, write_config, tmp_path, mcdf_cli):
    path = write_config('[input]\npaths = ["sprites/*.png"]\n\n[output]\ndir = "out"\n')
    result = mcdf_cli("pipeline", "run", path)
    assert result.exit_code == 0, result.output
    assert "3 done, 0 up to date, 0 failed" in result.output
    for name, size in (("a", 48), ("b", 56), ("c", 64)):
        image = mcdf.read_mcdf(tmp_path / "out" / f"{name}.mcdf")
        assert image.source_size == (size, size) and image.info["source"] == f"{name}.png"
    summary = summary_of(tmp_path)
    assert summary["executor"] == {"kind": "process", "workers": min(3, pipeline.cpu_count())}
    assert summary["counts"] == {"inputs": 3, "done": 3, "skipped": 0, "failed": 0, "not_run": 0}
    assert [item["status"] for item in summary["items"]] == ["done"] * 3
    for item in summary["items"]:
        assert set(item["timings_s"]) == {"load", "encode", "write"}
    assert summary["totals_s"]["encode"] > 0 and summary["failed"] == [] and summary["skipped"] == []


def test_process_pool_with_renders_and_metrics(sprites, write_config, tmp_path):
    path = write_config(INPROCESS.format(output='metrics = ["psnr", "ssim"]\n[[output.render]]\nscale = 2\n'
                                                'background = "white"\ndir = "renders"')
                        .replace('executor = "inprocess"', 'executor = "process"\nworkers = 2'))
    summary = pipeline.run(path)
    assert summary["counts"]["done"] == 3 and summary["executor"] == {"kind": "process", "workers": 2}
    png = np.array(Image.open(tmp_path / "out" / "renders" / "b@2x.png"))
    assert png.shape == (112, 112, 4) and (png[..., 3] == 255).all()
    for item in summary["items"]:
        assert item["outputs"] == [f"{item['name']}.mcdf", f"renders/{item['name']}@2x.png"]
        assert item["metrics"]["psnr"] > 15 and 0 < item["metrics"]["ssim"] <= 1
        assert set(item["timings_s"]) == {"load", "encode", "write", "render", "metrics"}
    assert set(summary["metrics_mean"]) == {"psnr", "ssim"}
    assert summary["totals_s"]["render"] > 0 and summary["totals_s"]["metrics"] > 0


def test_a_rerun_skips_what_is_up_to_date_and_redoes_what_changed(sprites, write_config, tmp_path, make_sprite):
    path = write_config(INPROCESS.format(output="[[output.render]]\nwidth = 40"))
    first = pipeline.run(path)
    assert first["counts"]["done"] == 3
    out = tmp_path / "out"
    mtimes = {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.is_file()}
    assert sorted(p.name for p in (out / pipeline.STAMP_DIR).iterdir()) == ["a.json", "b.json", "c.json"]

    second = pipeline.run(path)
    assert second["counts"] == {"inputs": 3, "done": 0, "skipped": 3, "failed": 0, "not_run": 0}
    assert second["skipped"] == ["a", "b", "c"]
    assert all(item["status"] == "skipped" for item in second["items"])
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.is_file() and p.name != "summary.json"} == {
        k: v for k, v in mtimes.items() if k != "summary.json"}

    # Changing an input re-runs that item only (stamps hash the bytes: a bare touch changes nothing).
    Image.fromarray(make_sprite(48, mcdf.testing.GREEN)).save(sprites / "a.png")
    os.utime(sprites / "c.png")
    third = pipeline.run(path)
    assert [i["name"] for i in third["items"] if i["status"] == "done"] == ["a"]
    assert third["skipped"] == ["b", "c"]

    # A missing output (or stamp, as after an interrupted batch) re-runs that item.
    (out / "b@w40.png").unlink()
    (out / pipeline.STAMP_DIR / "c.json").unlink()
    fourth = pipeline.run(path)
    assert [i["name"] for i in fourth["items"] if i["status"] == "done"] == ["b", "c"]

    # Changing the config re-runs everything; --force too.
    path.write_text(path.read_text().replace("size = 32", "size = 24"))
    fifth = pipeline.run(path)
    assert fifth["counts"]["done"] == 3
    assert mcdf.read_mcdf(out / "a.mcdf").width == 24
    assert pipeline.run(path)["counts"]["skipped"] == 3
    assert pipeline.run(path, force=True)["counts"]["done"] == 3


def test_one_corrupt_input_fails_alone(sprites, write_config, tmp_path, mcdf_cli):
    (sprites / "bad.png").write_bytes(b"\x89PNG\r\n\x1a\n this is not really a PNG")
    path = write_config(INPROCESS.format(output="").replace('executor = "inprocess"', "workers = 2"))
    result = mcdf_cli("pipeline", "run", path)
    assert result.exit_code == 1
    (error,) = [line for line in result.stderr.splitlines() if line.startswith("mcdf: error:")]
    assert "bad.png" in error and ("cannot decode image" in error or "not an image" in error)
    assert "1 of 4 inputs failed" in result.stderr
    assert sorted(p.name for p in (tmp_path / "out").glob("*.mcdf")) == ["a.mcdf", "b.mcdf", "c.mcdf"]
    summary = summary_of(tmp_path)
    assert summary["counts"]["failed"] == 1 and summary["counts"]["done"] == 3
    (failure,) = summary["failed"]
    assert failure["name"] == "bad" and failure["step"] == "load" and "bad.png" in failure["error"]
    assert not (tmp_path / "out" / pipeline.STAMP_DIR / "bad.json").exists()
    # The re-run retries only the failed item.
    again = pipeline.run(path)
    assert again["skipped"] == ["a", "b", "c"] and [f["name"] for f in again["failed"]] == ["bad"]


class Broken:
    """Flatten stages that fail in the ways a buggy plugin can."""

    @hookimpl
    def mcdf_register_stages(self, register):
        def boom(rgba):
            return 1 / 0

        def garbage(rgba):
            return {"labels": None}

        register("flatten", "boom", boom)
        register("flatten", "garbage", garbage)


@pytest.fixture
def broken_registry():
    pm = make_plugin_manager(autoload=False)
    pm.register(Broken(), name="broken-plugin")
    return build_registry(pm)


@pytest.mark.parametrize("stage, expected", [
    ("boom", "flatten stage 'boom' (plugin broken-plugin) raised ZeroDivisionError: division by zero"),
    ("garbage", "flatten stage 'garbage' (plugin broken-plugin) returned an invalid FlatImage"),
])
def test_a_failing_plugin_is_named_and_leaves_outputs_intact(stage, expected, sprites, write_config, tmp_path,
                                                             broken_registry):
    good = pipeline.run(write_config(INPROCESS.format(output="")), registry=broken_registry)
    assert good["counts"]["done"] == 3
    before = (tmp_path / "out" / "a.mcdf").read_bytes()
    path = write_config(INPROCESS.format(output="") + f'[stages.flatten]\nname = "{stage}"\n')
    lines = []
    summary = pipeline.run(path, registry=broken_registry, report=lines.append)
    assert summary["counts"]["failed"] == 3 and summary["counts"]["done"] == 0
    for failure in summary["failed"]:
        assert expected in failure["error"] and failure["step"] == "encode"
    assert any(expected in line for line in lines)
    if stage == "boom":
        assert "ZeroDivisionError" in summary["items"][0]["traceback"]
    assert (tmp_path / "out" / "a.mcdf").read_bytes() == before  # old output untouched, still readable
    mcdf.read_mcdf(tmp_path / "out" / "a.mcdf")
    assert not list((tmp_path / "out" / pipeline.STAMP_DIR).iterdir())  # nothing claims to be up to date
    assert not [p for p in (tmp_path / "out").iterdir() if p.name.endswith(".tmp")]


def test_a_custom_registry_needs_the_inprocess_executor(sprites, write_config, broken_registry):
    with pytest.raises(ValueError, match="executor='inprocess'"):
        pipeline.run(write_config(INPROCESS.format(output="")), executor="process", registry=broken_registry)


def test_progress_bar_when_asked(sprites, write_config, mcdf_cli):
    path = write_config(INPROCESS.format(output=""))
    result = mcdf_cli("pipeline", "run", path, "--progress", "-v")
    assert result.exit_code == 0, result.output
    assert "3/3" in result.stderr and "items/s" in result.stderr and "ETA" in result.stderr
    assert "sprites/a.png -> a.mcdf" in result.stdout
    quiet = mcdf_cli("pipeline", "run", path, "--force")  # not a terminal: no bar
    assert quiet.exit_code == 0 and "items/s" not in quiet.stderr


def test_summary_is_written_atomically_and_is_complete_json(sprites, write_config, tmp_path):
    start = time.time()
    summary = pipeline.run(write_config(INPROCESS.format(output="")))
    on_disk = summary_of(tmp_path)
    assert on_disk == json.loads(json.dumps(summary))
    assert on_disk["mcdf"] == mcdf.__version__ and on_disk["config"].endswith("config.toml")
    assert on_disk["wall_s"] <= time.time() - start + 1
    assert not [p for p in (tmp_path / "out").iterdir() if p.name.startswith(".summary")]


def test_work_items_are_small_and_picklable(sprites, write_config):
    import pickle

    config = pipeline.load_config(write_config(INPROCESS.format(output="[[output.render]]\nscale = 2")))
    the_plan = pipeline.plan(config)
    payload = pickle.dumps((the_plan.todo[0], config))
    assert len(payload) < 8192  # a path and the config: no pixels, no registry
    item, copy = pickle.loads(payload)
    assert copy == config and item == the_plan.todo[0]
