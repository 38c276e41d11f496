"""``mcdf pipeline run`` prepares the process pool before it imports click or loads the config; on Linux
the workers fork from the command itself, once it has loaded everything they need, with one thread."""

import json
import multiprocessing
import subprocess
import sys
import textwrap

import pytest
from PIL import Image

from mcdf import testing
from mcdf.cli import runs_process_pool

LINUX_FORK = sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()


@pytest.mark.parametrize("args, expected", [
    (["pipeline", "run", "b.toml"], True),
    (["pipeline", "run", "b.toml", "--force", "--executor", "process"], True),
    (["pipeline", "run", "b.toml", "--executor=process"], True),
    (["pipeline", "run", "b.toml", "--executor", "inprocess"], False),
    (["pipeline", "run", "--executor=dask", "b.toml"], False),
    (["pipeline", "run", "--help"], False),
    (["pipeline", "run", "-h"], False),
    (["pipeline", "run", "--", "--executor", "inprocess"], True),  # a file named --executor
    (["pipeline", "check", "b.toml"], False),
    (["encode", "a.png", "-o", "a.mcdf"], False),
    ([], False),
])
def test_which_commands_start_the_pool(args, expected):
    assert runs_process_pool(args) is expected


def test_pipeline_run_prepares_the_pool_first(tmp_path):
    code = (
        "import os, sys\n"
        "import mcdf.pipeline.executors as executors\n"
        "calls = []\n"
        "original = executors.prepare_pool\n"
        "def prepare():\n"
        "    calls.append(sorted(m for m in ('click', 'numpy', 'mcdf.pipeline.config') if m in sys.modules))\n"
        "    original()\n"
        "executors.prepare_pool = prepare\n"
        "import atexit\n"  # a run ends with os._exit after the exit handlers (mcdf.cli._exit_without_teardown)
        "atexit.register(lambda: print('CALLS', calls[0] if calls else None, 'BLAS', os.environ.get('OPENBLAS_NUM_THREADS')))\n"
        "from mcdf.cli import main\n"
        "main(['pipeline', 'run', sys.argv[1]])\n"
    )
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "missing.toml")], capture_output=True,
                         text=True, timeout=120, env=_without_thread_settings())
    assert out.returncode == 2 and "CALLS []" in out.stdout, out.stdout + out.stderr  # prepared, before click, numpy or the config
    if LINUX_FORK:  # set before numpy is imported, so that its BLAS starts no thread pool in the workers' parent
        assert "BLAS 1" in out.stdout, out.stdout
    assert out.stderr.count("\n") == 1 and "missing.toml" in out.stderr  # and the error is one line as before


#: Runs ``mcdf pipeline run CONFIG [ARGS...]`` through mcdf.cli.main and prints, as JSON, how the pool
#: started: the start method of each pool, whether a fork server started and this process's thread count
#: at each of its forks. ``--thread`` first starts a thread that outlives the run.
PROBE = textwrap.dedent("""
    import json, os, sys, threading
    import multiprocessing.forkserver
    import mcdf.pipeline.executors as executors
    seen = {"methods": [], "servers": 0, "threads_at_fork": []}
    def record_context(original):
        def context():
            found = original()
            if found is not None:
                seen["methods"].append(found.get_start_method())
            return found
        return context
    executors._fork_context = record_context(executors._fork_context)
    executors.pool_context = record_context(executors.pool_context)
    server = multiprocessing.forkserver.ensure_running
    def ensure_running():
        seen["servers"] += 1
        server()
    multiprocessing.forkserver.ensure_running = ensure_running
    fork, parent = os.fork, os.getpid()
    def counted_fork():
        if os.getpid() == parent:
            seen["threads_at_fork"].append(len(os.listdir("/proc/self/task")))
        return fork()
    os.fork = counted_fork
    args = sys.argv[1:]
    if args[0] == "--thread":
        args = args[1:]
        stop = threading.Event()
        threading.Thread(target=stop.wait, daemon=True).start()
    import atexit  # a run ends with os._exit after the exit handlers (mcdf.cli._exit_without_teardown)
    atexit.register(lambda: print("PROBE " + json.dumps(seen)))
    from mcdf.cli import main
    main(["pipeline", "run", *args])
""")


def _without_thread_settings() -> dict:
    import os

    return {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                                                             "MKL_NUM_THREADS")}


def _probe(tmp_path, *args) -> tuple[dict, dict]:
    """Run PROBE on a batch of two small sprites; (what it saw, the summary)."""
    folder = tmp_path / "in"
    folder.mkdir(exist_ok=True)
    for name, colour in (("a", testing.RED), ("b", testing.BLUE)):
        Image.fromarray(testing.draw(48, [testing.disc(24, 24, 18, colour),
                                          testing.disc(24, 24, 18, testing.BLACK, thickness=3)])).save(folder / f"{name}.png")
    config = tmp_path / "batch.toml"
    config.write_text(textwrap.dedent("""
        [input]
        paths = ["in"]
        [encode]
        size = 32
        [output]
        dir = "out"
        [[output.render]]
        scale = 2
        [run]
        workers = 2
    """))
    out = subprocess.run([sys.executable, "-c", PROBE, *args, str(config)], capture_output=True, text=True,
                         timeout=300, cwd=tmp_path, env=_without_thread_settings())
    line = next((x for x in out.stdout.splitlines() if x.startswith("PROBE ")), None)
    assert out.returncode == 0 and line is not None, out.stdout + out.stderr
    return json.loads(line[6:]), json.loads((tmp_path / "out" / "summary.json").read_text())


@pytest.mark.skipif(not LINUX_FORK, reason="the workers fork from the command only on Linux")
@pytest.mark.parametrize("progress", [False, True])
def test_pool_workers_fork_from_the_command_with_one_thread(tmp_path, progress):
    """No fork server: the command, having loaded the stages and the config, is the workers' parent,
    and has one thread when it forks them; the progress bar's thread starts after."""
    seen, summary = _probe(tmp_path, "--progress" if progress else "--no-progress")
    assert summary["counts"]["done"] == 2, seen
    assert seen["methods"] == ["fork"] and seen["servers"] == 0, seen
    assert seen["threads_at_fork"] == [1, 1], seen  # two workers, each forked while the command had one thread
    renders = sorted(p.name for p in (tmp_path / "out").glob("*.png"))
    assert renders == ["a@2x.png", "b@2x.png"]


@pytest.mark.skipif(not LINUX_FORK, reason="the workers fork from the command only on Linux")
def test_a_command_with_a_second_thread_uses_the_fork_server(tmp_path):
    """A process with another thread is not forked (the thread's locks would stay held in the workers)."""
    seen, summary = _probe(tmp_path, "--thread", "--no-progress")
    assert summary["counts"]["done"] == 2, seen
    assert seen["methods"] == ["forkserver"] and seen["threads_at_fork"] == [], seen
