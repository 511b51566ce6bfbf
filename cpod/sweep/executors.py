"""The executors a sweep runs on, behind concurrent.futures: threads (the compiled
integrator runs without the interpreter lock), processes (scipy's holds it; a dead
worker costs only its chunk) and dask.distributed (a scheduler, or a LocalCluster)."""

from __future__ import annotations

import logging
import math
import multiprocessing
import os
import signal
import threading
import time
import uuid
import warnings
from collections.abc import Callable
from concurrent.futures import Executor, ProcessPoolExecutor, ThreadPoolExecutor
from contextlib import suppress
from typing import Any

EXECUTORS = ("thread", "process", "dask")


class ExecutorUnavailable(Exception):
    """The executor cannot be started or reached (one line for the user)."""


class ExecutorWarning(UserWarning):
    """Something the user should know about the executor (one line for the user)."""


def default_executor(integrator: str) -> str:
    """Threads for the compiled integrator, processes for scipy's."""
    return "process" if integrator == "scipy" else "thread"


def default_workers() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0))


def _worker_setup(parent: int) -> None:
    """A worker process's initializer: Ctrl-C is the parent's; a thread watches for the
    parent's end (keeps: no worker outlives the sweep, even one killed with SIGKILL)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.2)
        os._exit(1)

    threading.Thread(target=watch, name="cpod-parent-watch", daemon=True).start()


class DaskStopFlag:
    """A stop request dask's workers see, a picklable callable: True once the worker is
    closing (a LocalCluster's, as the sweep closes it) or, for a scheduler's workers
    (``remote``: they may be on other machines, and are not closed), once the
    distributed Event ``name`` is set."""

    ASK_EVERY = 0.5  # [s] between questions to the scheduler (each is a round trip)

    def __init__(self, name: str, remote: bool) -> None:
        self.name, self.remote = name, remote
        self._asked = -math.inf  # (time.monotonic() of the last question)

    def __call__(self) -> bool:
        from distributed import Event, get_worker

        status = get_worker().status.name  # (closing, closing_gracefully, closed, failed)
        if status.startswith("clos") or status == "failed":
            return True
        if not self.remote or time.monotonic() - self._asked < self.ASK_EVERY:
            return False
        self._asked = time.monotonic()
        return Event(self.name).is_set()


class Pool:
    """Opens an executor of one ``kind``, replaces a broken process pool, closes it."""

    def __init__(self, kind: str, workers: int, address: str | None = None) -> None:
        if kind not in EXECUTORS:
            raise ValueError(f"executor must be one of {', '.join(EXECUTORS)}, got {kind!r}")
        self.kind, self.workers, self.address = kind, workers, address
        self.executor: Executor | None = None
        self._client: Any = None
        self._cluster: Any = None
        self._children_before: set = set()
        self._stop_event = f"cpod-stop-{uuid.uuid4().hex}"  # (dask: DaskStopFlag)

    def open(self) -> Executor:
        if self.kind == "thread":
            self.executor = ThreadPoolExecutor(self.workers, thread_name_prefix="cpod-strides")
        elif self.kind == "process":
            # (fork shares the loaded kernel, but is safe only with no other thread)
            ctx = multiprocessing.get_context("fork" if threading.active_count() == 1 else "spawn")
            self._children_before = set(multiprocessing.active_children())
            self.executor = ProcessPoolExecutor(
                self.workers, mp_context=ctx, initializer=_worker_setup, initargs=(os.getpid(),)
            )
        else:
            self.executor = self._open_dask()
        return self.executor

    def _open_dask(self) -> Executor:
        from distributed import Client, LocalCluster

        if self.address:
            try:
                self._client = Client(self.address, timeout="30s")
            except (OSError, ValueError, TimeoutError) as error:
                raise ExecutorUnavailable(
                    f"--address {self.address}: cannot reach a dask scheduler there "
                    f"({type(error).__name__}: {error})"
                ) from None
            threads = sum(self._client.nthreads().values())
            if not threads:  # (dask itself would wait without a word)
                problem = f"--address {self.address}: the scheduler has no workers yet"
                warnings.warn(f"{problem}; the sweep starts when some join", ExecutorWarning, 3)
            self.workers = max(self.workers, threads)  # keep every thread busy
        else:
            self._cluster = LocalCluster(
                n_workers=self.workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
            self._client = Client(self._cluster)
        return self._client.get_executor(pure=False)

    def stop_flag(self, requested: Callable[[], bool]) -> Callable[[], bool] | None:
        """What the workers ask between calls of the kernel to see a stop (run_chunk's
        ``stop``): threads, ``requested`` itself; dask's workers, a DaskStopFlag (which
        close(kill=True) raises); worker processes, nothing (they are killed)."""
        if self.kind == "thread":
            return requested
        if self.kind == "dask":
            return DaskStopFlag(self._stop_event, remote=self.address is not None)
        return None

    def reopen(self) -> Executor:
        """A fresh process pool after a worker died (dask reschedules; threads do not die)."""
        if self.kind != "process":
            return self.executor  # type: ignore[return-value]
        self.close(kill=True)
        return self.open()

    def close(self, kill: bool = False) -> None:
        """Close what was opened; ``kill``: kill a process pool's workers mid-chunk, stop
        threads and dask's workers at their next call of the kernel (stop_flag).  Threads
        are waited for (their current call of the kernel): none writes after the sweep."""
        executor, self.executor = self.executor, None
        if self.address is not None and self._client is not None and kill:
            from distributed import Event

            with suppress(Exception):  # (a scheduler gone: nothing runs there any more)
                Event(self._stop_event, self._client).set()
        if isinstance(executor, ProcessPoolExecutor) and kill:
            # (the children started since the pool opened: its workers)
            for child in set(multiprocessing.active_children()) - self._children_before:
                child.kill()
        if isinstance(executor, ThreadPoolExecutor | ProcessPoolExecutor):
            executor.shutdown(wait=True, cancel_futures=True)
        opened, self._client, self._cluster = (self._client, self._cluster), None, None
        for dask in opened:  # (the client first)
            if dask is not None:
                dask.close()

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
