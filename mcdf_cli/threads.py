"""Thread pinning for worker processes: one thread each for OpenCV and the BLAS/OpenMP pools.

A process pool runs one worker per core. If each worker also lets OpenCV and numpy's BLAS
start a thread per core, two workers on two cores run four or more busy threads that
preempt each other and thrash the caches: the batch gets slower, not faster. Workers
call :func:`pin_threads` once at start-up (the pool's ``initializer``).
"""

from __future__ import annotations

import os

#: Environment variables read by OpenMP, OpenBLAS, MKL, BLIS and Apple Accelerate when
#: their thread pool starts (too late once the library is loaded: then threadpoolctl).
THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
              "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")


def pin_threads(threads: int = 1) -> str:
    """Limit this process to ``threads`` threads in OpenCV and the native numeric libraries.

    Sets ``cv2.setNumThreads(threads)``; limits the BLAS/OpenMP pools already loaded with
    threadpoolctl when it is installed, and otherwise (and for pools loaded later) through
    the environment variables of :data:`THREAD_ENV`, which child processes inherit too.

    Parameters
    ----------
    threads : int
        At least 1.

    Returns
    -------
    str
        'threadpoolctl' or 'environment': how the BLAS/OpenMP pools were limited.

    Examples
    --------
    >>> pin_threads() in ("threadpoolctl", "environment")
    True
    """
    threads = max(1, int(threads))
    for name in THREAD_ENV:
        os.environ[name] = str(threads)
    import cv2

    cv2.setNumThreads(threads)
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return "environment"
    # Kept for the process's life: threadpool_limits restores the old limits only when
    # used as a context manager or when its result is collected by restore_original_limits.
    global _LIMITS
    _LIMITS = threadpool_limits(limits=threads)
    return "threadpoolctl"


_LIMITS = None
