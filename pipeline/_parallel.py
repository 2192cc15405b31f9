"""Running independent chunks of work serially, on a process pool or on a Dask cluster.

Shared by feature extraction and simulation: each chunk ``(a, b)`` of items
is processed by a module-level ``func(data, a, *args)`` whose result depends
only on its inputs, so the results are the same in every execution mode.
"""
from __future__ import annotations

import itertools
import sys

from ._validation import ParameterError

__all__ = ["DASK_WINDOW", "connect", "fork_is_safe", "inherited", "limit_threads", "progress_bar", "run_dask",
           "run_pool", "start_fork_pool", "start_pool", "NoBar"]

#: Chunks in flight per Dask worker thread (bounds the memory of the parent).
DASK_WINDOW = 4

#: What the workers of the fork pool being started inherit (:func:`start_fork_pool`'s ``inherit``).
_INHERITED = None


def limit_threads():
    """Worker initialiser: one BLAS/OpenMP thread per process (no oversubscription)."""
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except Exception:  # pragma: no cover - threadpoolctl is a scikit-learn dependency
        pass


def _one_thread():
    """A context in which BLAS/OpenMP run one thread (restored on exit)."""
    try:
        from threadpoolctl import threadpool_limits

        return threadpool_limits(1)
    except Exception:  # pragma: no cover - threadpoolctl is a scikit-learn dependency
        import contextlib

        return contextlib.nullcontext()


def fork_is_safe():
    """Forking is cheap and safe on Linux when no other thread runs in this process."""
    import multiprocessing
    import threading

    return (
        sys.platform.startswith("linux")
        and threading.active_count() == 1
        and "fork" in multiprocessing.get_all_start_methods()
    )


def start_fork_pool(workers, inherit=None):
    """A started fork-based process pool (workers inherit the imported modules: no start-up cost).

    The workers inherit one BLAS/OpenMP thread each: the limit is set in this
    process around the fork and restored after it, since the same call in
    each new worker costs it some 20 ms of CPU (threadpoolctl's first call).

    ``inherit`` (any object, e.g. the array of signals to work on) is what
    :func:`inherited` returns in the workers: they share its memory with this
    process (copy-on-write), so tasks can name a slice of it instead of
    carrying the data through the pool's pipes. This process keeps no
    reference to it.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    global _INHERITED
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("fork"))
    _INHERITED = inherit
    try:
        with _one_thread():
            # With 'fork' the pool launches all its processes at the first submit, before
            # it starts its own manager thread: do it now, while this process is single-threaded.
            pool.submit(int).result()
    finally:
        _INHERITED = None
    return pool


def inherited():
    """In a worker of :func:`start_fork_pool`, the object passed as ``inherit``."""
    if _INHERITED is None:
        raise RuntimeError("Nothing was inherited: this is not a worker of start_fork_pool(..., inherit=...).")
    return _INHERITED


def start_pool(workers):
    """A started process pool: forked where that is safe, else spawned (workers import afresh)."""
    if fork_is_safe():
        return start_fork_pool(workers)
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=workers, initializer=limit_threads)


def run_pool(func, get, chunks, args, pool, workers, bar, on_result=None):
    """``[func(get(a, b), a, *args) for (a, b) in chunks]`` on a started ``concurrent.futures`` pool.

    A bounded number of chunks is in flight; ``bar`` advances by ``b - a`` per finished chunk,
    and ``on_result(k, result)`` (if given) sees chunk ``k``'s result as it finishes.
    """
    from concurrent.futures import FIRST_COMPLETED, wait

    results = [None] * len(chunks)
    pending = iter(enumerate(chunks))
    running = {}

    def submit(item):
        k, (a, b) = item
        running[pool.submit(func, get(a, b), a, *args)] = k

    for item in itertools.islice(pending, 2 * workers):
        submit(item)
    try:
        while running:
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in done:
                k = running.pop(fut)
                results[k] = fut.result()  # re-raises the worker's exception
                a, b = chunks[k]
                bar.update(b - a)
                if on_result is not None:
                    on_result(k, results[k])
                nxt = next(pending, None)
                if nxt is not None:
                    submit(nxt)
    finally:
        for fut in running:
            fut.cancel()
    return results


def run_dask(func, get, chunks, args, client, bar, on_result=None):
    """As :func:`run_pool` on a Dask ``client``: the data scattered, a bounded window of tasks."""
    from distributed import as_completed

    n_threads = max(sum(client.nthreads().values()), 1)
    window = DASK_WINDOW * n_threads
    results = [None] * len(chunks)
    pending = iter(enumerate(chunks))

    chunk_of = {}

    def submit(item):
        k, (a, b) = item
        data = client.scatter(get(a, b), direct=False)
        fut = client.submit(func, data, a, *args, pure=False)
        chunk_of[fut.key] = k
        return fut

    first = [submit(item) for _, item in zip(range(window), pending)]
    queue = as_completed(first)
    for fut in queue:
        k = chunk_of.pop(fut.key)
        results[k] = fut.result()  # re-raises the worker's exception
        a, b = chunks[k]
        bar.update(b - a)
        if on_result is not None:
            on_result(k, results[k])
        nxt = next(pending, None)
        if nxt is not None:
            queue.add(submit(nxt))
    return results


class NoBar:
    """Stand-in for a disabled tqdm bar.

    A disabled tqdm bar still starts tqdm's monitor thread and never stops it,
    which would make forking unsafe afterwards; this one does nothing.
    """

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def update(self, n=1):
        pass


def progress_bar(progress, **kwargs):
    """A tqdm bar without tqdm's monitor thread (it outlives the bar and makes forking unsafe)."""
    if not progress:
        return NoBar()
    from tqdm.auto import tqdm

    class _Bar(tqdm):
        monitor_interval = 0

    return _Bar(**kwargs)


def connect(client):
    """Return (client, owned): a ``distributed.Client`` or a new one to ``client`` (an address)."""
    if isinstance(client, str):
        from distributed import Client

        try:
            return Client(client, timeout="20s"), True
        except (OSError, TimeoutError) as err:
            raise ParameterError(
                f"Could not connect to the Dask scheduler at {client!r}: {err}. Check the address "
                "(e.g. 'tcp://host:8786') and that the scheduler is running."
            ) from None
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover - distributed is a dependency
        Client = ()
    if not isinstance(client, Client):
        raise TypeError(
            f"'client' must be None, a distributed.Client or a scheduler address (str), "
            f"got {type(client).__name__}."
        )
    return client, False
