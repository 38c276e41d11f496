"""An unattended batch loses no work: kills leave no partial outputs, a re-run completes the batch,
and a config cannot write outside its output folder unless it says so.

The kills are real: ``mcdf pipeline run`` runs as a subprocess and gets SIGKILL once some
items are done (in-process, and on the process pool with its workers), or kills itself
half-way through writing a file.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from click.testing import CliRunner
from PIL import Image

import mcdf
from mcdf import pipeline, testing
from mcdf.cli import cli

N_ITEMS = 10


def sprite(size: int, colour) -> Image.Image:
    k = size / 48
    return Image.fromarray(testing.draw(size, [
        testing.disc(24 * k, 24 * k, 19 * k, testing.YELLOW),
        testing.disc(24 * k, 24 * k, 19 * k, testing.BLACK, thickness=3 * k),
        testing.disc(24 * k, 30 * k, 6 * k, colour),
    ]))


def make_batch(tmp_path, *, executor: str = "inprocess", n: int = N_ITEMS, extra: str = "") -> Path:
    (tmp_path / "in").mkdir()
    colours = (testing.RED, testing.BLUE, testing.GREEN)
    for i in range(n):
        sprite(96 + 8 * (i % 4), colours[i % 3]).save(tmp_path / "in" / f"s{i:02d}.png")
    config = tmp_path / "batch.toml"
    config.write_text(textwrap.dedent(f"""
        [input]
        paths = ["in"]
        [encode]
        size = 64
        [output]
        dir = "out"
        {extra}
        [[output.render]]
        scale = 2
        dir = "renders"
        [run]
        executor = "{executor}"
        workers = 2
        progress = false
    """))
    return config


def mcdf_command(*args) -> list[str]:
    return [sys.executable, "-m", "mcdf.cli", *map(str, args)]


def stamps(out: Path) -> list[Path]:
    folder = out / pipeline.STAMP_DIR
    return sorted(p for p in folder.glob("*.json")) if folder.is_dir() else []


def kill_after(command: list[str], out: Path, done: int, *, timeout: float = 120) -> int:
    """Start ``command``; SIGKILL its whole process group once ``done`` items have stamps; return how many had."""
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + timeout
    try:
        while len(stamps(out)) < done:
            assert proc.poll() is None, "the batch ended before it could be killed"
            assert time.monotonic() < deadline, "the batch made no progress"
            time.sleep(0.002)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    time.sleep(0.2)  # let the killed group go
    return len(stamps(out))


def final_files(out: Path) -> list[Path]:
    """Every file under ``out`` that is not hidden (temporaries and stamps are)."""
    return sorted(p for p in out.rglob("*") if p.is_file() and not any(part.startswith(".")
                                                                        for part in p.relative_to(out).parts))


def assert_no_partial_outputs(out: Path) -> None:
    for path in final_files(out):
        if path.suffix == ".mcdf":
            mcdf.read_mcdf(path)  # raises on a truncated file
        elif path.suffix == ".png":
            with Image.open(path) as img:
                img.load()
                assert img.size[0] >= 192
        else:
            assert path.name == pipeline.SUMMARY_NAME
            json.loads(path.read_text())
    for path in out.rglob(".*"):
        if path.is_file() and path.parent.name != pipeline.STAMP_DIR:
            assert path.name.endswith(".tmp"), path  # only hidden .NAME.XXXXXXXX.tmp temporaries


def assert_complete(out: Path, summary: dict, *, skipped: int) -> None:
    counts = summary["counts"]
    assert counts == {"inputs": N_ITEMS, "done": N_ITEMS - skipped, "skipped": skipped, "failed": 0, "not_run": 0}
    assert summary["interrupted"] is False and not summary["failed"]
    names = [f"s{i:02d}" for i in range(N_ITEMS)]
    assert [p.relative_to(out).as_posix() for p in final_files(out)] == sorted(
        [f"{n}.mcdf" for n in names] + [f"renders/{n}@2x.png" for n in names] + [pipeline.SUMMARY_NAME])
    assert_no_partial_outputs(out)
    assert len(stamps(out)) == N_ITEMS


def rerun(config: Path) -> dict:
    result = subprocess.run(mcdf_command("pipeline", "run", config), capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    return json.loads((config.parent / "out" / pipeline.SUMMARY_NAME).read_text())


@pytest.mark.parametrize("executor", ["inprocess", "process"])
def test_a_killed_batch_leaves_no_partial_outputs_and_a_rerun_completes_it(tmp_path, executor):
    config = make_batch(tmp_path, executor=executor)
    out = tmp_path / "out"
    finished = kill_after(mcdf_command("pipeline", "run", config), out, 3)
    assert 3 <= finished < N_ITEMS
    assert_no_partial_outputs(out)
    for stamp in stamps(out):  # an item with a stamp has all its outputs, complete
        name = stamp.stem
        mcdf.read_mcdf(out / f"{name}.mcdf")
        assert (out / "renders" / f"{name}@2x.png").is_file()

    summary = rerun(config)
    assert_complete(out, summary, skipped=finished)
    assert not [p for p in out.rglob(".*.tmp")]


def test_a_kill_half_way_through_a_write_leaves_only_a_hidden_temporary(tmp_path):
    """The run kills itself after writing half of the third .mcdf: its final name must not appear."""
    config = make_batch(tmp_path)
    out = tmp_path / "out"
    driver = textwrap.dedent(f"""
        import os, signal, sys
        import mcdf.atomic
        from mcdf.formats import mcdf_container
        calls = []
        def half_then_die(path, data):
            calls.append(path)
            if len(calls) == 3:
                with mcdf.atomic.atomic_output(path) as tmp:
                    with open(tmp, "wb") as f:
                        f.write(data[: len(data) // 2])
                        f.flush()
                    os.kill(os.getpid(), signal.SIGKILL)
            mcdf.atomic.atomic_write_bytes(path, data)
        mcdf_container.atomic_write_bytes = half_then_die
        from mcdf.cli import main
        main(["pipeline", "run", {str(config)!r}])
    """)
    result = subprocess.run([sys.executable, "-c", driver], capture_output=True, timeout=300)
    assert result.returncode == -signal.SIGKILL
    assert sorted(p.name for p in out.glob("*.mcdf")) == ["s00.mcdf", "s01.mcdf"]
    leftovers = sorted(p.name for p in out.glob(".*.tmp"))
    assert len(leftovers) == 1 and leftovers[0].startswith(".s02.mcdf.")
    assert_no_partial_outputs(out)

    # Stale temporaries of other files are not this batch's: a re-run leaves them alone.
    foreign = [out / ".notes.txt.abcdefgh.tmp", out / ".s02.mcdf.backup.tmp", out / ".s0.mcdf.abcdefgh.tmp"]
    for path in foreign:
        path.write_text("not mcdf's")
    summary = rerun(config)
    assert_complete(out, summary, skipped=2)
    assert sorted(p.name for p in out.glob(".*") if p.is_file()) == sorted(p.name for p in foreign)


def test_remove_stale_temporaries_matches_only_the_targets(tmp_path):
    names = [".a.mcdf.abc12_xy.tmp", ".a@2x.png.abc12_xy.png.tmp", ".a.mcdf.mcdf.abc12_xy.tmp", ".a.mcdf.short.tmp",
             "a.mcdf.abc12_xy.tmp", ".b.mcdf.abc12_xy.tmp", ".a.mcdf.ABC12_XY.tmp", ".a.mcdf.abc12_xy"]
    for name in names:
        (tmp_path / name).write_text("x")
    removed = pipeline.remove_stale_temporaries([tmp_path / "a.mcdf", tmp_path / "a@2x.png", tmp_path / "none" / "x"])
    assert removed == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names[2:])


# --------------------------------------------------------------------------- writing outside the output folder


@pytest.mark.parametrize("folder", ["../elsewhere", "/tmp/mcdf-outside", "renders/../../elsewhere", "link"])
def test_render_folders_outside_the_output_folder_are_refused(tmp_path, folder):
    config = make_batch(tmp_path, n=1)
    (tmp_path / "out").mkdir()
    os.symlink(tmp_path, tmp_path / "out" / "link")  # out/link leads out of the output folder
    config.write_text(config.read_text().replace('dir = "renders"', f'dir = "{folder}"'))
    with pytest.raises(pipeline.ConfigError) as info:
        pipeline.load_config(config)
    assert f"output.render[0].dir: must be a folder inside the output folder, got {folder!r}" in str(info.value)
    assert "output.allow_outside = true" in str(info.value)
    result = CliRunner().invoke(cli, ["pipeline", "run", str(config)])
    assert result.exit_code == 2 and len(result.stderr.splitlines()) == 1
    assert not (tmp_path / "elsewhere").exists() and not Path("/tmp/mcdf-outside").exists()


def test_allow_outside_lets_a_render_folder_leave_the_output_folder(tmp_path):
    config = make_batch(tmp_path, n=1, extra="allow_outside = true")
    config.write_text(config.read_text().replace('dir = "renders"', 'dir = "../previews"'))
    summary = pipeline.run(config)
    assert summary["counts"]["done"] == 1
    assert (tmp_path / "previews" / "s00@2x.png").is_file() and (tmp_path / "out" / "s00.mcdf").is_file()
    config.write_text(config.read_text().replace("allow_outside = true", 'allow_outside = "yes"'))
    with pytest.raises(pipeline.ConfigError, match="output.allow_outside: must be true or false"):
        pipeline.load_config(config)


def test_input_names_cannot_climb_out(tmp_path):
    """Output names come from input file stems, which hold no path separators; odd ones stay inside."""
    config = make_batch(tmp_path, n=1)
    for name in ("..png", "...png", "a b.png"):
        sprite(48, testing.RED).save(tmp_path / "in" / name, format="PNG")
    config.write_text(config.read_text().replace('paths = ["in"]', 'paths = ["in", "in/..png", "in/...png"]'))
    summary = pipeline.run(config)
    assert summary["counts"]["done"] == 4
    for item in summary["items"]:
        for rel in item["outputs"]:
            assert (tmp_path / "out" / rel).resolve().is_relative_to(tmp_path / "out")


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads child processes from /proc (Linux)")
def test_pool_workers_do_not_outlive_a_killed_batch(tmp_path):
    """SIGKILL to the `mcdf pipeline run` process alone (as the OOM killer does): its workers exit too."""
    config = make_batch(tmp_path, executor="process")
    out = tmp_path / "out"
    proc = subprocess.Popen(mcdf_command("pipeline", "run", config), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not stamps(out):
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.005)
        children = [int(pid) for pid in Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()]
        assert children  # the pool's workers (and multiprocessing's resource tracker)
        proc.kill()
        proc.wait()
        deadline = time.monotonic() + 10
        while any(Path(f"/proc/{pid}").exists() and "Z" not in _state(pid) for pid in children):
            assert time.monotonic() < deadline, "workers outlived the batch"
            time.sleep(0.05)
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # whatever is left of the group
        except ProcessLookupError:
            pass
    assert_no_partial_outputs(out)


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "Z"
