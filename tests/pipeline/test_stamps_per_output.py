"""Stamps per output: a render or export change re-renders or re-exports only, never re-encodes."""

import json

import pytest

import mcdf
from mcdf import pipeline

CONFIG = """
[input]
paths = ["sprites/*.png"]
[encode]
size = 32
[output]
dir = "out"
{output}
[[output.render]]
width = {width}
[run]
executor = "inprocess"
"""


@pytest.fixture
def no_encode(monkeypatch):
    """Call to make any encode from then on fail the test."""
    def forbid():
        def encode(*args, **kwargs):
            raise AssertionError("re-encoded")
        monkeypatch.setattr(mcdf, "encode", encode)
    return forbid


def mtimes(folder):
    return {p.relative_to(folder).as_posix(): p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file()}


def test_a_render_change_re_renders_only(sprites, write_config, tmp_path, no_encode):
    out = tmp_path / "out"
    path = write_config(CONFIG.format(output="", width=40))
    assert pipeline.run(path)["counts"]["done"] == 3
    before = mtimes(out)
    stamp = json.loads((out / pipeline.STAMP_DIR / "a.json").read_text())
    assert stamp["encoded"] == "a.mcdf" and set(stamp["parts"]) == {"encode", "mcdf", "render 1"}
    no_encode()
    summary = pipeline.run(write_config(CONFIG.format(output="", width=50)))
    assert summary["counts"]["done"] == 3 and summary["counts"]["failed"] == 0, summary["failed"]
    after = mtimes(out)
    for name in "abc":
        assert after[f"{name}.mcdf"] == before[f"{name}.mcdf"]  # kept, not rewritten
        assert f"{name}@w50.png" in after
    item = summary["items"][0]
    assert item["outputs"] == ["a.mcdf", "a@w50.png"] and "render" in item["timings_s"]
    # Adding an export exports only: the .mcdf and the render stay as they are.
    with_export = CONFIG.format(output='[[output.export]]\nformat = "png-set"\ndir = "tex"', width=50)
    summary = pipeline.run(write_config(with_export))
    assert summary["counts"]["done"] == 3, summary["failed"]
    again = mtimes(out)
    assert again["a.mcdf"] == before["a.mcdf"] and again["a@w50.png"] == after["a@w50.png"]
    assert (out / "tex" / "a").is_dir()
    assert pipeline.run(write_config(with_export))["counts"]["skipped"] == 3


def test_without_mcdf_output_the_encoded_image_is_kept_in_the_stamps_folder(sprites, write_config, tmp_path,
                                                                             no_encode):
    out = tmp_path / "out"
    assert pipeline.run(write_config(CONFIG.format(output="mcdf = false", width=40)))["counts"]["done"] == 3
    assert not list(out.glob("*.mcdf")) and (out / pipeline.STAMP_DIR / "a.mcdf").is_file()
    first = (out / "a@w40.png").read_bytes()
    no_encode()
    summary = pipeline.run(write_config(CONFIG.format(output="mcdf = false", width=60)))
    assert summary["counts"]["done"] == 3, summary["failed"]
    # The same pixels as a fresh encode gives: back to 40 wide, forced, compares with the first run.
    (out / "a@w40.png").unlink()
    summary = pipeline.run(write_config(CONFIG.format(output="mcdf = false", width=40)))
    assert summary["counts"]["done"] == 3 and (out / "a@w40.png").read_bytes() == first


def test_what_shapes_the_image_re_encodes(sprites, write_config, tmp_path, monkeypatch):
    out = tmp_path / "out"
    assert pipeline.run(write_config(CONFIG.format(output="", width=40)))["counts"]["done"] == 3
    calls = []
    real = mcdf.encode
    monkeypatch.setattr(mcdf, "encode", lambda *a, **k: calls.append(1) or real(*a, **k))
    changed = CONFIG.format(output="", width=40).replace("size = 32", "size = 24")
    assert pipeline.run(write_config(changed))["counts"]["done"] == 3 and len(calls) == 3
    # A kept .mcdf whose bytes are not the ones stamped is not trusted: that item encodes again.
    calls.clear()
    (out / "b.mcdf").write_bytes((out / "a.mcdf").read_bytes())
    (out / "a@w40.png").unlink()
    (out / "b@w40.png").unlink()
    summary = pipeline.run(write_config(changed.replace("width = 40", "width = 44")))
    assert summary["counts"]["done"] == 3 and len(calls) == 1
    assert (out / "b.mcdf").read_bytes() != (out / "a.mcdf").read_bytes()  # b's own image again
    assert mcdf.read_mcdf(out / "b.mcdf").info["source"] == "b.png"
