"""The ``mcdf`` command line: thin command modules over the library API, loaded when used.

Exit status: 0 on success, 1 when some items of a batch failed, 2 on bad input or usage.
Errors are one line on stderr, never a traceback.

Each command lives in its own module (``mcdf.cli.encode``, ...) and imports numpy, the
encoder and the plugins only when it runs, so ``mcdf --version`` and ``mcdf --help`` start
at once. Commands that plugins add (the ``mcdf_register_commands`` hook) are looked up
only when a name is not one of the built-in commands, or for ``--help``. The click group
itself is :mod:`mcdf.cli.app` (``cli`` here, imported on first use): :func:`main` looks at
its arguments first, so that ``mcdf pipeline run`` prepares the process pool
(:func:`mcdf.pipeline.executors.prepare_pool`) before anything else is imported.
"""

from __future__ import annotations

import importlib
import sys

#: Built-in commands: name -> (module, attribute). Their order is the order of ``--help``.
COMMANDS = {
    "encode": ("mcdf.cli.encode", "encode_command"),
    "render": ("mcdf.cli.render", "render_command"),
    "inspect": ("mcdf.cli.inspect_file", "inspect_command"),
    "export": ("mcdf.cli.export", "export_command"),
    "import": ("mcdf.cli.export", "import_command"),
    "atlas": ("mcdf.cli.atlas", "atlas_command"),
    "view": ("mcdf.cli.view", "view_command"),
    "pipeline": ("mcdf.cli.pipeline", "pipeline_group"),
    "plugins": ("mcdf.cli.plugins", "plugins_group"),
    "eval": ("mcdf.cli.evaluate", "eval_command"),
}

#: Names resolved on first use from :mod:`mcdf.cli.app` (which imports click).
_LAZY = ("cli", "McdfGroup", "UserError")


def runs_process_pool(args: list[str]) -> bool:
    """Whether ``args`` (without the program name) are a ``pipeline run`` that may use the process pool.

    True unless ``--executor`` names another executor or help is asked for; the config's own
    ``[run] executor`` is not known yet (where a fork server is started early, a config that
    runs in process leaves it idle, as :func:`mcdf.pipeline.executors.start_pool_server` says).

    Examples
    --------
    >>> runs_process_pool(["pipeline", "run", "batch.toml"])
    True
    >>> runs_process_pool(["pipeline", "run", "batch.toml", "--executor=inprocess"])
    False
    """
    if args[:2] != ["pipeline", "run"]:
        return False
    rest = args[2:]
    for i, arg in enumerate(rest):
        if arg == "--":
            break
        if arg in ("-h", "--help"):
            return False
        value = rest[i + 1] if arg == "--executor" and i + 1 < len(rest) else \
            arg.partition("=")[2] if arg.startswith("--executor=") else None
        if value is not None and value != "process":
            return False
    return True


def main(argv=None):
    """Console entry point (``mcdf``)."""
    args = sys.argv[1:] if argv is None else list(argv)
    if runs_process_pool(args):
        # Before numpy is imported: the pool's workers fork from this process on Linux, with
        # one BLAS thread each; elsewhere the fork server starts now, its imports (numpy,
        # OpenCV, the encoder) overlapping this process's (click, the config, the plugins).
        from mcdf.pipeline.executors import prepare_pool

        prepare_pool()
    from mcdf.cli.app import cli

    if args[:2] != ["pipeline", "run"]:
        cli.main(args=argv, prog_name="mcdf")
        return
    try:
        cli.main(args=argv, prog_name="mcdf")
    except SystemExit as exc:
        _exit_without_teardown(exc)
        raise


def _exit_without_teardown(exc: SystemExit) -> None:
    """End the process now with ``exc``'s status, skipping the interpreter's teardown; return where unsafe.

    With numpy, OpenCV, Pillow and the stages loaded, freeing every module at exit took
    0.14 s of CPU (0.4 s of wall on a busy machine) after a pipeline run had written
    everything: the last step of the quick start. The exit handlers still run (atexit, as at a
    normal exit: multiprocessing's, logging's, coverage's), stdout and stderr are flushed, and
    then ``os._exit``. Only where no other thread is left (a normal exit would wait for it) and
    the exit handlers can be run (CPython's ``atexit._run_exitfuncs``); else the caller raises
    ``exc`` as usual. What the teardown would have done besides is garbage: every output is
    written and closed by then (the items' in their own processes, the summary atomically).
    """
    import atexit
    import os
    import threading

    run_exit_handlers = getattr(atexit, "_run_exitfuncs", None)
    if run_exit_handlers is None or threading.active_count() != 1:
        return
    code = exc.code
    if code is None:
        status = 0
    elif isinstance(code, int):
        status = code
    else:  # as the interpreter does with a SystemExit that is not a number: print it, exit 1
        print(code, file=sys.stderr)
        status = 1
    run_exit_handlers()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # closed, or a broken pipe: as at a normal exit, nothing to do
            pass
    os._exit(status & 0xFF)


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module 'mcdf.cli' has no attribute {name!r}")
    value = getattr(importlib.import_module("mcdf.cli.app"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


__all__ = ["cli", "main", "COMMANDS", "UserError", "runs_process_pool"]
