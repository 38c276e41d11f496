"""Running untrusted work in a child process with memory and time limits.

Some libraries mcdf calls crash the whole process on hostile input instead of raising: resvg
overflows its stack on 300 nested ``<g>`` (SIGSEGV) and aborts when an embedded image asks
for terabytes (SIGABRT). In a pipeline such a crash takes the pool worker down, and every item
queued on it with it; in-process, the whole run. :func:`run_child` runs a small Python program
in a fresh interpreter (``python -I``: no user site, no ``PYTHON*`` variables, not the current
folder on ``sys.path``) limited by ``RLIMIT_AS`` and ``RLIMIT_CPU`` and killed past a
wall-clock timeout, so a crash costs one call: it becomes :class:`ChildFailed`, which says why.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys

#: Prepended to every child program: limits first, before any library is imported.
_PRELUDE = r"""
import resource, sys
_limit, _cpu = int(sys.argv[1]), int(sys.argv[2])
sys.path[:0] = sys.argv[3:]  # the folders of the modules the program imports (run_child's modules)
resource.setrlimit(resource.RLIMIT_CORE, (0, 0))  # a crash leaves no core file behind
if _limit > 0:
    resource.setrlimit(resource.RLIMIT_AS, (_limit, _limit))
if _cpu > 0:
    resource.setrlimit(resource.RLIMIT_CPU, (_cpu, _cpu + 1))
"""
#: Exit status a child program uses for an error it caught and wrote to stderr (one line).
ERROR_STATUS = 3


class ChildFailed(Exception):
    """The child did not produce a result.

    Attributes
    ----------
    kind : {'error', 'crash', 'memory', 'timeout'}
        'error': the program reported an error (``detail`` is its message); 'crash': killed by
        a signal (``signal`` its number); 'memory': it ran out of its address-space limit;
        'timeout': it ran past the time limit and was killed.
    detail : str
        One line saying what happened.
    """

    def __init__(self, kind: str, detail: str, *, signal_number: int | None = None):
        super().__init__(detail)
        self.kind, self.detail, self.signal = kind, detail, signal_number


def signal_name(number: int) -> str:
    """``'SIGSEGV'`` for 11; ``'signal 99'`` for a number without a name."""
    try:
        return signal.Signals(number).name
    except ValueError:
        return f"signal {number}"


def run_child(program: str, data: bytes, *, max_memory: int, max_seconds: float, modules: tuple[str, ...] = ()) -> bytes:
    """Run ``program`` (Python source) in a limited child; return what it wrote to stdout.

    The child reads ``data`` from stdin. It reports an error of its own by writing one line
    to stderr and exiting with :data:`ERROR_STATUS`. It starts without the ``site`` module
    (``python -I -S``): the standard library is there, installed packages only as named in
    ``modules``. Processing the environment's ``.pth`` files was 40 of the 50 ms of CPU an
    interpreter took to start, paid once per SVG.

    Parameters
    ----------
    program : str
        Python source; it runs after the limits are set.
    data : bytes
        The child's stdin.
    max_memory : int
        Address-space limit (``RLIMIT_AS``) in bytes; includes the interpreter itself
        (about 100 MiB of address space before anything is imported).
    max_seconds : float
        Wall-clock limit; the CPU-time limit is the same, rounded up.
    modules : tuple of str
        Top-level modules outside the standard library that ``program`` imports: the folders
        they are installed in go first on the child's ``sys.path``.

    Raises
    ------
    ChildFailed
        The program failed, crashed, ran out of memory or of time.
    """
    cpu = max(1, int(max_seconds + 0.999))
    args = [sys.executable, "-I", "-S", "-c", _PRELUDE + program, str(int(max_memory)), str(cpu),
            *_module_folders(modules)]
    try:
        done = subprocess.run(args, input=data, capture_output=True, timeout=max_seconds,
                              env={"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "LC_ALL": "C.UTF-8"})
    except subprocess.TimeoutExpired:  # subprocess.run has killed it already
        raise ChildFailed("timeout", f"took longer than {max_seconds:g} s and was stopped") from None
    except OSError as exc:
        raise ChildFailed("error", f"cannot start a child process ({exc.strerror or exc})") from None
    message = _last_line(done.stderr)
    text = done.stderr.decode("utf-8", "replace")
    if done.returncode == 0:
        return done.stdout
    if done.returncode == ERROR_STATUS:
        if "MemoryError" in message:
            raise ChildFailed("memory", f"ran out of its memory limit of {max_memory >> 20} MiB")
        raise ChildFailed("error", message or "failed")
    if done.returncode < 0:
        number = -done.returncode
        if number == signal.SIGXCPU:
            raise ChildFailed("timeout", f"used more than {cpu} s of CPU time and was stopped",
                              signal_number=number)
        if any(marker in text for marker in ("memory allocation of", "MemoryError", "bad_alloc", "Cannot allocate")):
            raise ChildFailed("memory", f"ran out of its memory limit of {max_memory >> 20} MiB "
                                        f"({signal_name(number)})", signal_number=number)
        raise ChildFailed("crash", f"crashed (signal {number}, {signal_name(number)})", signal_number=number)
    if "MemoryError" in message:
        raise ChildFailed("memory", f"ran out of its memory limit of {max_memory >> 20} MiB")
    raise ChildFailed("error", f"exited with status {done.returncode}" + (f" ({message})" if message else ""))


def _module_folders(modules: tuple[str, ...]) -> list[str]:
    """The distinct folders that hold ``modules`` (found, not imported); ChildFailed for one not installed."""
    import importlib.util

    folders = []
    for name in modules:
        spec = importlib.util.find_spec(name)
        if spec is None or spec.origin is None:
            raise ChildFailed("error", f"cannot start a child process (module {name!r} is not installed)")
        origin = os.path.dirname(os.path.abspath(spec.origin))
        folder = os.path.dirname(origin) if spec.submodule_search_locations else origin
        if folder not in folders:
            folders.append(folder)
    return folders


def _last_line(stderr: bytes) -> str:
    lines = [line.strip() for line in stderr.decode("utf-8", "replace").splitlines()
             if line.strip() and not line.startswith("note: run with `RUST_BACKTRACE")]
    text = lines[-1] if lines else ""
    return text if len(text) <= 300 else text[:297] + "..."
