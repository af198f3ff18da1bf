"""Executors of the sweeps and checks (thesis appendix F): a local pool of spawned
worker processes with single-threaded BLAS, or a Dask cluster's executor.  Every run
seeds its own randomness inside the worker, so results do not depend on the executor.
"""
from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager

__all__ = ["BLAS_VARS", "blas_single_thread", "pool", "executor_for"]


BLAS_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _quiet_worker():
    """A worker ignores Ctrl-C: the terminal sends it to the whole process group, and the
    parent alone reports it (one line) and ends the workers."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextmanager
def blas_single_thread():
    """Set the BLAS thread counts to 1 (worker processes inherit them: records that do
    not depend on the thread count) and restore the caller's values on exit.

    >>> import os
    >>> before = os.environ.get("OMP_NUM_THREADS")
    >>> with blas_single_thread():
    ...     os.environ["OMP_NUM_THREADS"]
    '1'
    >>> os.environ.get("OMP_NUM_THREADS") == before
    True
    """
    saved = {v: os.environ.get(v) for v in BLAS_VARS}
    os.environ.update({v: "1" for v in BLAS_VARS})
    try:
        yield
    finally:
        for v, old in saved.items():
            if old is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = old


@contextmanager
def pool(executor, workers, needed=True):
    """The executor given, or (when ``needed``) a local pool of ``workers`` spawned
    processes with single-threaded BLAS, shut down on exit.  On Ctrl-C (or any error)
    the pool's workers are ended at once instead of finishing their runs."""
    if executor is not None or not needed:
        yield executor
        return
    import multiprocessing as mp
    with blas_single_thread():
        before = set(mp.active_children())
        ex = ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1,
                                 mp_context=mp.get_context("spawn"), initializer=_quiet_worker)
        try:
            yield ex
        except BaseException:
            for p in set(mp.active_children()) - before:
                p.terminate()
            ex.shutdown(wait=False, cancel_futures=True)
            raise
        ex.shutdown(wait=True, cancel_futures=True)


def executor_for(a):
    """(executor, client) for the ``--scheduler`` of a command's arguments: a Dask
    cluster's executor, or (None, None) for a local pool."""
    if a.scheduler:
        from distributed import Client
        client = Client(a.scheduler)
        return client.get_executor(), client
    return None, None
