"""Where items run: in this process, on a local process pool, or on a Dask cluster."""

from __future__ import annotations

import os
import sys
from contextlib import contextmanager, nullcontext
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # imported where used: start_pool_server runs before numpy or the config are loaded
    from mcdf.pipeline.planning import WorkItem
    from mcdf.pipeline.schema import PipelineConfig


def _worker_init(parent_pid: int | None = None, environment: dict[str, str] | None = None) -> None:
    """Pool and cluster workers: one OpenCV and one BLAS thread each, so N workers use N cores, not N squared.

    Not in the parent process itself (a Dask cluster of threads runs there). Pool workers
    (``parent_pid`` None) also exit when the process that started them dies, killed say,
    instead of waiting for work as orphans for ever. ``environment``, when given, replaces
    the worker's: a fork server keeps the environment it started with, and the pool's
    workers must see the run's (``MCDF_MAX_MEMORY``, say), as spawned ones would.
    """
    from mcdf.threads import pin_threads

    if environment is not None:
        os.environ.clear()
        os.environ.update(environment)
    if os.getpid() != parent_pid:
        pin_threads(1)
    if parent_pid is None:
        _exit_with_parent()


def _exit_with_parent() -> None:
    import multiprocessing
    import multiprocessing.connection
    import threading

    parent = multiprocessing.parent_process()
    if parent is None:  # not a multiprocessing child
        return

    def watch():
        multiprocessing.connection.wait([parent.sentinel])
        os._exit(1)  # nobody is left to take this worker's results; a re-run redoes its item

    threading.Thread(target=watch, name="mcdf-exit-with-parent", daemon=True).start()


def cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


#: One thread per worker for the numeric libraries too (OpenBLAS threads spin while idle), unless set.
_WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@contextmanager
def _worker_environment():
    """Set :data:`_WORKER_ENV` (where unset) while worker processes are spawned; they inherit it."""
    added = {k: v for k, v in _WORKER_ENV.items() if k not in os.environ}
    os.environ.update(added)
    try:
        yield
    finally:
        for key in added:
            os.environ.pop(key, None)


def preload_modules() -> list[str]:
    """What a fork server imports once for all the pool's workers: :mod:`mcdf.pipeline.preload`,
    which imports the item's code, mcdf's own stages and what an item imports on first use.

    The built-in stages are found by the server itself (third-party plugins are imported by
    each worker, as it loads the registry): the process that starts the server lists no
    entry points first, so the server starts as soon as the command is known.
    """
    return ["mcdf.pipeline.preload"]


def pool_context():
    """The multiprocessing context of the pool: a fork server where the OS has one, else spawn.

    Workers start clean either way (no inherited threads or locks: never a fork of this
    process, which may hold OpenCV's or a BLAS's thread pool). A fork server is one fresh
    process that imports numpy, OpenCV, the encoder and the built-in stages once
    (:func:`preload_modules`) and forks every worker from that state, so workers do not each pay
    the imports (about 0.7 s of CPU apiece, and 0.1 s more that a first item imports). Each
    worker still finds the installed plugins itself. Spawn (Windows) imports them in every worker.
    The ``mcdf`` command on Linux forks its workers from itself instead, when it is safe to
    (:func:`prepare_pool`, :func:`_fork_context`); this is the context of every other pool.
    """
    import multiprocessing

    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(preload_modules())
    return context


#: Set by :func:`prepare_pool` when the ``mcdf`` command itself may be the workers' parent (Linux).
_FORK_FROM_COMMAND = False


def prepare_pool() -> None:
    """What ``mcdf pipeline run`` does first, before it imports anything else (:func:`mcdf.cli.main`).

    On Linux the pool forks its workers from the command's own process, which by then has
    imported numpy, OpenCV and the stages and loaded the config and the plugins, as every
    worker must (:func:`run_pool`): no second interpreter imports them all again (a fork
    server took about 1.0 s of CPU to start and preload, the command 1.0 s to load the same
    modules and the config; on two cores shared with other work that CPU was the quick start's
    to lose). The command is known to be clean: set here, :data:`_WORKER_ENV` keeps numpy's
    BLAS from starting a thread pool when it is imported (the command does no numeric work
    while a pool runs; mcdf calls no BLAS routine), and :func:`run_pool` forks only while the
    process has a single thread. Elsewhere (no safe ``fork``: macOS, Windows) the fork server
    starts now, as :func:`start_pool_server` says. Programs that call
    :func:`mcdf.pipeline.run` themselves get the fork server: their process may hold anything.
    """
    global _FORK_FROM_COMMAND
    import multiprocessing

    if sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods():
        for key, value in _WORKER_ENV.items():
            os.environ.setdefault(key, value)
        _FORK_FROM_COMMAND = True
    else:
        start_pool_server()


def _thread_count() -> int:
    """Threads of this process, native ones (a BLAS's, OpenCV's) included: Linux's ``/proc/self/task``."""
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:
        return 0  # unknown: not safe to fork


def _fork_context():
    """The ``fork`` context, after preloading here what a first item imports, when the command may be
    the workers' parent (:func:`prepare_pool`) and still has one thread; else None (use :func:`pool_context`).

    The preload (:func:`mcdf.pipeline.preload.preload`) runs here once, not in each worker: about
    0.2 s of CPU (the SVG sandbox's and the encoder's modules, OpenCV's CIELAB tables). It sets
    OpenCV to one thread, as the workers are; :func:`run_pool` gives this process its own
    setting back once the workers are forked.
    """
    if not _FORK_FROM_COMMAND or _thread_count() != 1:
        return None
    import multiprocessing

    from mcdf.pipeline import preload  # noqa: F401  (importing it is the preload)

    return multiprocessing.get_context("fork") if _thread_count() == 1 else None


def start_pool_server() -> None:
    """Start the pool's fork server now, so that its imports (numpy, OpenCV, the encoder: about
    0.5 s of CPU) run while this process loads the config and plans; :func:`run_pool` later
    forks its workers from it. Nothing where the pool spawns (no fork server) or forks from
    the ``mcdf`` command's own process (:func:`prepare_pool`). The server
    starts with :data:`_WORKER_ENV` set, as it does when the pool starts it; it stops with
    this process, whether or not a pool used it.
    """
    import multiprocessing.forkserver

    if _FORK_FROM_COMMAND or pool_context().get_start_method() != "forkserver":  # no server to start
        return
    with _worker_environment():
        multiprocessing.forkserver.ensure_running()


def largest_first(todo: list[WorkItem]) -> list[WorkItem]:
    """The items in the order workers take them: the largest input files first (equal sizes in plan order).

    A batch on N workers ends when its last item does; starting the items likely to take the
    longest first leaves short ones for the end, so that workers run out of work at about the
    same time (longest processing time first). A file's size is a rough guess at an item's
    time (pixels for rasters; an SVG is drawn at the input size whatever its size). Results,
    the summary and the outputs do not depend on the order.
    """
    def size(item: WorkItem) -> int:
        try:
            return os.stat(item.source).st_size
        except OSError:  # the item reports it
            return 0

    return sorted(todo, key=size, reverse=True)


def run_pool(todo: list[WorkItem], config: PipelineConfig, workers: int, finished, progress=None) -> int:
    """Run ``todo`` on a local process pool, calling ``finished(item, result)`` as each ends; the number of workers.

    ``progress``, a context manager (the progress bar, which draws from a thread of its own), is
    entered once the workers have started: a process forked while another thread holds a lock
    (the terminal's, say) would find it held for ever.
    """
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    from mcdf.pipeline.item import process_item

    todo = largest_first(todo)
    n = min(workers or cpu_count(), len(todo))
    with _worker_environment():
        environment = dict(os.environ)
    threads = _opencv_threads()
    context = _fork_context() or pool_context()
    pool = ProcessPoolExecutor(max_workers=n, mp_context=context, initializer=_worker_init,
                               initargs=(None, environment))
    try:
        with _worker_environment():  # the fork server and workers start as the first items are submitted
            futures = {pool.submit(process_item, item, config): item for item in todo}
        if context.get_start_method() == "fork" and threads is not None:
            # The first submit forked all n workers (a fork pool starts no more): this process's own again.
            sys.modules["cv2"].setNumThreads(threads)
        with progress if progress is not None else nullcontext():
            for future in as_completed(futures):
                item = futures[future]
                try:
                    result = future.result()
                except BrokenProcessPool as exc:
                    result = lost_item(item, f"worker process died ({exc or 'BrokenProcessPool'})")
                except Exception as exc:  # e.g. the result could not be pickled
                    result = lost_item(item, f"{type(exc).__name__}: {exc}")
                finished(item, result)
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return n


def _opencv_threads() -> int | None:
    """OpenCV's thread setting in this process, if OpenCV is loaded (the stages load it, with the config)."""
    cv2 = sys.modules.get("cv2")
    return None if cv2 is None else cv2.getNumThreads()


def run_dask(todo: list[WorkItem], config: PipelineConfig, address: str | None, workers: int, finished) -> dict:
    from mcdf.pipeline.item import process_item
    from mcdf.pipeline.schema import ConfigError

    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ConfigError("the dask executor needs the 'distributed' package (pip install 'mcdf[dask]')",
                          key="run.executor", source=config.source) from None
    cluster = None
    if address:
        client = Client(address, set_as_default=False)
    else:
        cluster = LocalCluster(n_workers=workers or cpu_count(), threads_per_worker=1, processes=True,
                               dashboard_address=None, env={**_WORKER_ENV, **{k: os.environ[k] for k in
                                                                             _WORKER_ENV if k in os.environ}})
        client = Client(cluster, set_as_default=False)
    futures = {}
    try:
        client.run(_worker_init, os.getpid())
        for item in largest_first(todo):
            future = client.submit(process_item, item, config, key=f"mcdf-{item.name}-{item.stamp_key[:16]}",
                                   pure=False)
            futures[future] = item
        for future in as_completed(list(futures), loop=client.loop):
            item = futures[future]
            try:
                result = future.result()
            except Exception as exc:  # e.g. KilledWorker
                result = lost_item(item, f"{type(exc).__name__}: {exc}")
            finished(item, result)
        return {"address": client.scheduler.address, "workers": len(client.nthreads())}
    except BaseException:
        client.cancel(list(futures))
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def lost_item(item: WorkItem, message: str) -> dict:
    return {"input": item.source, "name": item.name, "status": "failed", "outputs": [], "timings_s": {},
            "warnings": [], "metrics": {}, "step": "executor", "error": f"{item.source}: {message}"}
