"""Worker processes pin OpenCV and the BLAS/OpenMP pools to one thread each."""

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor

import cv2
import pytest

from mcdf.pipeline.executors import _worker_init, pool_context


@pytest.mark.parametrize("kind", ["spawn", "pool"])
def test_pool_workers_run_one_thread_each(kind):
    context = pool_context() if kind == "pool" else multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=1, mp_context=context, initializer=_worker_init) as pool:
        assert pool.submit(cv2.getNumThreads).result(timeout=60) == 1
        assert pool.submit(os.getenv, "OMP_NUM_THREADS").result(timeout=60) == "1"
        assert pool.submit(os.getenv, "OPENBLAS_NUM_THREADS").result(timeout=60) == "1"


@pytest.mark.skipif("forkserver" not in multiprocessing.get_all_start_methods(), reason="no fork server on this OS")
def test_pool_workers_come_from_a_fork_server_with_the_encoder_loaded():
    """Workers are forked from one clean server (not from this process) that imported the stages once."""
    context = pool_context()
    assert context.get_start_method() == "forkserver"
    with ProcessPoolExecutor(max_workers=1, mp_context=context, initializer=_worker_init) as pool:
        assert pool.submit(os.getppid).result(timeout=60) != os.getpid()
        loaded = "__import__('sys').modules.keys() & {'mcdf.plugins.render_cpu', 'cv2', 'networkx'}"
        assert pool.submit(eval, loaded).result(timeout=60) == {"mcdf.plugins.render_cpu", "cv2"}  # no networkx


def test_pool_workers_see_the_environment_of_the_run(monkeypatch):
    """A fork server keeps the environment it started with; workers get the run's (MCDF_MAX_MEMORY, say)."""
    context = pool_context()
    with ProcessPoolExecutor(max_workers=1, mp_context=context, initializer=_worker_init) as pool:
        pool.submit(os.getpid).result(timeout=60)  # the fork server is up, with this environment
    monkeypatch.setenv("MCDF_TEST_PROBE", "run")
    environment = dict(os.environ)
    with ProcessPoolExecutor(max_workers=1, mp_context=context, initializer=_worker_init,
                             initargs=(None, environment)) as pool:
        assert pool.submit(os.getenv, "MCDF_TEST_PROBE").result(timeout=60) == "run"
    with ProcessPoolExecutor(max_workers=1, mp_context=context, initializer=_worker_init) as pool:
        assert pool.submit(os.getenv, "MCDF_TEST_PROBE").result(timeout=60) is None  # the server's own


@pytest.mark.skipif("forkserver" not in multiprocessing.get_all_start_methods(), reason="no fork server on this OS")
def test_pool_workers_find_what_an_item_imports_on_first_use_loaded():
    """The fork server also imports what a first item would (the SVG sandbox, Pillow's PNG decoder, ...)."""
    from mcdf.pipeline.preload import ON_FIRST_USE

    context = pool_context()
    wanted = {*ON_FIRST_USE, "PIL.PngImagePlugin", "mcdf.plugins.sources", "mcdf.pipeline.item"}
    with ProcessPoolExecutor(max_workers=1, mp_context=context, initializer=_worker_init) as pool:
        loaded = f"__import__('sys').modules.keys() & {sorted(wanted)!r}"
        assert pool.submit(eval, loaded).result(timeout=60) == wanted
        assert pool.submit(eval, "__import__('mcdf.pipeline.preload').pipeline.preload.FAILED").result(timeout=60) == []
