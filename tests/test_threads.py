"""Worker processes pin OpenCV and the BLAS/OpenMP pools to one thread each."""

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor

import cv2

from mcdf.pipeline.executors import _worker_init


def test_pool_workers_run_one_thread_each():
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=1, mp_context=context, initializer=_worker_init) as pool:
        assert pool.submit(cv2.getNumThreads).result(timeout=60) == 1
        assert pool.submit(os.getenv, "OMP_NUM_THREADS").result(timeout=60) == "1"
        assert pool.submit(os.getenv, "OPENBLAS_NUM_THREADS").result(timeout=60) == "1"
