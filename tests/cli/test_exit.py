"""``mcdf pipeline run`` ends without the interpreter's teardown once everything is written
(mcdf.cli._exit_without_teardown): the same exit status, output and exit handlers as a normal exit."""

import subprocess
import sys
import textwrap

from PIL import Image

from mcdf import testing

#: The console script's own code (``sys.exit(main())``), with an exit handler that leaves a mark and a
#: module-level object whose finaliser says when the teardown ran. ``--thread`` keeps a thread alive.
SCRIPT = textwrap.dedent("""
    import atexit, sys, threading
    class Canary:
        def __del__(self):
            sys.stderr.write("TORN DOWN\\n")
    canary = Canary()
    atexit.register(lambda: sys.stderr.write("EXIT HANDLER\\n"))
    args = sys.argv[1:]
    if args[0] == "--thread":
        args = args[1:]
        threading.Thread(target=threading.Event().wait, args=(60,), daemon=True).start()
    from mcdf.cli import main
    sys.exit(main(args))
""")


def _run(tmp_path, *args):
    return subprocess.run([sys.executable, "-c", SCRIPT, *map(str, args)], capture_output=True, text=True,
                          timeout=300, cwd=tmp_path)


def _batch(tmp_path, *, broken: bool = False):
    folder = tmp_path / "in"
    folder.mkdir()
    Image.fromarray(testing.draw(40, [testing.disc(20, 20, 15, testing.RED)])).save(folder / "a.png")
    if broken:
        (folder / "b.png").write_bytes(b"\x89PNG\r\n\x1a\nnot a png")
    config = tmp_path / "batch.toml"
    config.write_text('[input]\npaths = ["in"]\n[encode]\nsize = 32\n[output]\ndir = "out"\n[run]\nworkers = 1\n')
    return config


def test_a_run_exits_without_teardown_and_keeps_its_output(tmp_path):
    out = _run(tmp_path, "pipeline", "run", _batch(tmp_path))
    assert out.returncode == 0, out.stderr
    assert "1 done, 0 up to date, 0 failed" in out.stdout  # flushed before the exit
    assert "EXIT HANDLER" in out.stderr and "TORN DOWN" not in out.stderr, out.stderr
    assert (tmp_path / "out" / "summary.json").is_file()


def test_the_exit_status_is_the_commands(tmp_path):
    failed = _run(tmp_path, "pipeline", "run", _batch(tmp_path, broken=True))
    assert failed.returncode == 1 and "1 of 2 inputs failed" in failed.stderr, failed.stderr
    assert "EXIT HANDLER" in failed.stderr and "TORN DOWN" not in failed.stderr
    missing = _run(tmp_path, "pipeline", "run", tmp_path / "missing.toml")
    assert missing.returncode == 2 and "missing.toml" in missing.stderr and "TORN DOWN" not in missing.stderr


def test_another_thread_means_a_normal_exit(tmp_path):
    out = _run(tmp_path, "--thread", "pipeline", "run", _batch(tmp_path))
    assert out.returncode == 0, out.stderr
    assert "EXIT HANDLER" in out.stderr and "TORN DOWN" in out.stderr, out.stderr


def test_other_commands_exit_as_usual(tmp_path):
    out = _run(tmp_path, "--version")
    assert out.returncode == 0 and "TORN DOWN" in out.stderr
