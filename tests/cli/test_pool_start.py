"""``mcdf pipeline run`` starts the process pool's fork server before it imports click or loads the config."""

import subprocess
import sys

import pytest

from mcdf.cli import runs_process_pool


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


def test_pipeline_run_starts_the_fork_server_first(tmp_path):
    code = (
        "import sys\n"
        "import mcdf.pipeline.executors as executors\n"
        "calls = []\n"
        "original = executors.start_pool_server\n"
        "def start():\n"
        "    calls.append(sorted(m for m in ('click', 'numpy', 'mcdf.pipeline.config') if m in sys.modules))\n"
        "    original()\n"
        "executors.start_pool_server = start\n"
        "from mcdf.cli import main\n"
        "try:\n"
        "    main(['pipeline', 'run', sys.argv[1]])\n"
        "except SystemExit as exc:\n"
        "    print('EXIT', exc.code, 'CALLS', calls[0] if calls else None)\n"
    )
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "missing.toml")], capture_output=True,
                         text=True, timeout=120)
    assert "EXIT 2 CALLS []" in out.stdout, out.stdout + out.stderr  # started, before click, numpy or the config
    assert out.stderr.count("\n") == 1 and "missing.toml" in out.stderr  # and the error is one line as before
