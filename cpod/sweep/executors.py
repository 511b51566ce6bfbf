"""The executors a sweep runs on, all behind the concurrent.futures interface: the
standard library's thread pool (the default for the compiled integrators) and
process pool, and dask.distributed (an existing scheduler, or a LocalCluster started
and closed here).

Threads are the default because the compiled kernel and the strides.csv writer run
without the interpreter lock (cpod.model._jit: nogil): the threads compute on every
core at once, and nothing has to be forked, pickled, piped or copied between
processes (docs/sweep.md measures what that saves).  The scipy integrator is Python,
which holds the lock: it gets processes.  A process pool is also there for a kernel
that might crash: a dead worker process costs only its chunk."""

from __future__ import annotations

import logging
import multiprocessing
import os
import threading
import warnings
from collections.abc import Callable
from concurrent.futures import Executor, ProcessPoolExecutor, ThreadPoolExecutor
from typing import Any

from cpod.sweep.worker import worker_setup

EXECUTORS = ("thread", "process", "dask")


def default_executor(integrator: str) -> str:
    """Threads for the compiled integrators (they release the interpreter lock),
    processes for scipy's (Python, which holds it)."""
    return "process" if integrator == "scipy" else "thread"


# Threads closing process pools in the background (ExecutorHandle.close_soon): the
# next pool opened waits for them, since a fork beside other threads is not safe, and
# so does the interpreter at exit (they are not daemons).
_CLOSING: list[threading.Thread] = []


def wait_for_closing_pools() -> None:
    """Until the process pools closing in the background are closed (their workers
    exited and reaped)."""
    while _CLOSING:
        _CLOSING.pop().join()


# At exit, before concurrent.futures wakes its pools' threads (registered when it was
# imported, above; these run last registered first): one still closing would race it.
if hasattr(threading, "_register_atexit"):  # (private, so guarded)
    threading._register_atexit(wait_for_closing_pools)


class ExecutorUnavailable(Exception):
    """The executor cannot be started or reached (one line for the user)."""


class ExecutorWarning(UserWarning):
    """Something the user should know about the executor (one line for the user)."""


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover (not Linux)
        return os.cpu_count() or 1


class ExecutorHandle:
    """Opens an executor, can replace a broken one, and closes what it opened."""

    def __init__(self, kind: str, workers: int, address: str | None = None) -> None:
        self.kind, self.workers, self.address = kind, workers, address
        self.executor: Executor | None = None
        self.forked = False  # a process pool forked from this process (see open)
        self._client: Any = None
        self._cluster: Any = None

    def open(self) -> Executor:
        if self.kind == "thread":
            self.executor = ThreadPoolExecutor(self.workers, thread_name_prefix="cpod-strides")
        elif self.kind == "process":
            wait_for_closing_pools()
            # fork shares the already loaded kernel with the workers at no cost; it is
            # only safe while this process runs no other thread.
            method = "fork" if threading.active_count() == 1 and os.name == "posix" else "spawn"
            self.forked = method == "fork"
            self.executor = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=multiprocessing.get_context(method),
                initializer=worker_setup,
            )
        else:
            from distributed import Client, LocalCluster

            if self.address:
                try:
                    self._client = Client(self.address, timeout="30s")
                except (OSError, ValueError, TimeoutError) as error:
                    raise ExecutorUnavailable(
                        f"--address {self.address}: cannot reach a dask scheduler there "
                        f"({type(error).__name__}: {error})"
                    ) from None
                # Keep every thread of the cluster busy, not just --workers of them
                # (which still counts for a cluster that is starting up).
                threads = sum(self._client.nthreads().values())
                if not threads:  # (dask itself waits without a word)
                    warnings.warn(
                        f"--address {self.address}: the scheduler has no workers yet; "
                        "the sweep starts when some join",
                        ExecutorWarning,
                        stacklevel=2,
                    )
                self.workers = max(self.workers, threads)
            else:
                self._cluster = LocalCluster(
                    n_workers=self.workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
                self._client = Client(self._cluster)
            self.executor = self._client.get_executor(pure=False)
        return self.executor

    @property
    def parent_has_a_core(self) -> bool:
        """Whether this process has a core to itself beside the workers (a thread or
        process pool smaller than the machine): then it can encode results itself."""
        return self.kind != "dask" and self.workers < default_workers()

    def reopen(self) -> Executor:
        """A fresh process pool after a worker died (dask reschedules by itself, and a
        thread does not die)."""
        if self.kind == "process":
            # (its threads are waited for, so that the new pool can be forked, the
            # kernel and inputs inherited, rather than spawned)
            self._shutdown_pool(kill=True)
            return self.open()
        return self.executor  # type: ignore[return-value]

    def describe(self) -> str:
        """What ran the sweep, for its manifest: "thread pool, 2 threads"."""
        n = self.workers
        if self.kind == "thread":
            return f"thread pool, {n} thread{'s' * (n != 1)}"
        if self.kind == "process":
            return f"process pool, {n} worker{'s' * (n != 1)}"
        if self.address:
            return f"dask scheduler at {self.address}, {n} thread{'s' * (n != 1)}"
        return f"dask LocalCluster, {n} worker{'s' * (n != 1)}"

    def _shutdown_pool(self, kill: bool) -> None:
        """Shut the process pool down, ``kill``ing its workers first (on an interrupt,
        or a pool broken by a dead worker: a survivor may be blocked writing a result
        nobody will read), and wait for its threads and workers to end: a pool whose
        threads outlive it makes the next fork unsafe, and races the interpreter's
        exit (which then prints a traceback; gh-84176).  Killed workers end at once.
        (A pool can wait at its first shutdown only: it then forgets its threads.)"""
        pool = self.executor
        if isinstance(pool, ProcessPoolExecutor):
            if kill:
                for process in list((getattr(pool, "_processes", None) or {}).values()):
                    process.kill()
            pool.shutdown(wait=True, cancel_futures=True)

    def close(self, wait: bool = True) -> None:
        """Close what was opened (again: nothing); without ``wait``, a process pool's
        workers are killed rather than let finish what they run.  A thread cannot be
        stopped: a thread pool's chunks not yet started are cancelled, and those
        running are waited for (they save their rows), so that no thread of this
        sweep still writes in its folder once it is over."""
        if self.kind == "thread":
            if self.executor is not None:
                self.executor.shutdown(wait=True, cancel_futures=True)
        elif self.kind == "process":
            self._shutdown_pool(kill=not wait)
        else:
            client, cluster, self._client, self._cluster = self._client, self._cluster, None, None
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()
        self.executor = None

    def close_soon(self) -> Callable[[], None]:
        """Start closing, once no result is awaited any more; returns what finishes
        the close.  A process pool closes in the background: its workers exit and
        its threads end while this process goes on (the next pool opened waits for
        that, see _CLOSING).  A thread pool, idle by then, closes at once; dask's
        client is closed by the returned function, in this thread."""
        if self.kind == "thread":
            self.close()
            return lambda: None
        if self.kind != "process":
            return self.close
        closing = threading.Thread(target=self.close, name="cpod-pool-closing")
        _CLOSING.append(closing)
        closing.start()
        return lambda: None
