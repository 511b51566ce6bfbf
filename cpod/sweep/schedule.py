"""The sweep's chunks, and the loop that runs them on an executor.

The loop is written once against concurrent.futures (submit / wait), so the process
pool and dask.distributed share it.  At most a few chunks per worker are in flight:
memory stays bounded and an interrupt loses at most the chunks then running.  A
chunk that fails (a dead worker, a lost dask worker) is retried, then split, so that
only a stride that always fails ends up an error row.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from cpod.sweep.executors import ExecutorHandle
from cpod.sweep.worker import ChunkNotSaved

MAX_ATTEMPTS = 3  # a chunk that fails this often is split; a single stride, given up
IN_FLIGHT_PER_WORKER = 3
STOP_POLL_SECONDS = 0.1  # how soon a stop request is seen while no chunk finishes


class StopRequested(Exception):
    """run_chunks stopped at a stop request (its chunks running are not awaited)."""


class SweepWorkersFailing(RuntimeError):
    """Workers fail on everything: a broken installation, not a bad stride."""


def chunks_of(gaps: list[tuple[int, int]], size: int, workers: int) -> deque:
    """The chunks (start, stop, attempts) covering ``gaps``, in row order, at most
    ``size`` rows each, and each at most 1/workers of the rows left (down to size/64):
    toward the end they shrink (guided self-scheduling: while one worker runs a
    chunk, the rows after it keep the others busy as long), so that the workers run
    out of work together instead of one finishing a full chunk while the others
    wait, and with few chunks of fixed cost each (with more workers than a sweep has
    chunks, all are small).  The results do not depend on where chunks begin."""
    work = deque()
    left = sum(stop - start for start, stop in gaps)
    smallest = max(1, size // 64)
    for start, stop in gaps:
        a = start
        while a < stop:
            take = min(size, max(smallest, -(-left // workers)), stop - a)
            work.append((a, a + take, 0))
            a += take
            left -= take
    return work


def run_chunks(
    handle: ExecutorHandle,
    gaps: list[tuple[int, int]],
    chunk_size: int,
    task: Callable[[int, int, bool], tuple],
    keep: Callable[[Any], int],
    keep_failed: Callable[[int, int], None],
    bar: Any,
    while_waiting: Callable[[], None] | None = None,
    stop_requested: Callable[[], bool] = lambda: False,
) -> int:
    """Run ``task(start, stop, with_csv)`` (what to submit for rows start .. stop;
    ``with_csv``: whether the worker writes the CSV lines) over the rows in ``gaps``,
    in chunks, and ``keep(result)`` each (it returns the rows kept); returns strides
    computed.  A chunk that fails every time is split down to single strides, which
    go to ``keep_failed(start, stop)``.  ``while_waiting()`` is called once, when the
    first chunk is done (the workers are all computing by then).  Once
    ``stop_requested()`` is true (a signal noted), it raises StopRequested at its next
    turn, within STOP_POLL_SECONDS, keeping no more results."""
    executor = handle.open()  # (on a dask scheduler, this learns how many workers)
    work = chunks_of(gaps, chunk_size, handle.workers)
    csv_in_workers = not handle.parent_has_a_core
    window = max(2, IN_FLIGHT_PER_WORKER * handle.workers)
    running: dict = {}
    computed = 0
    failures_in_a_row = 0
    while work or running:
        if stop_requested():
            raise StopRequested
        broken = False
        try:
            while work and len(running) < window:
                chunk = work.popleft()
                running[executor.submit(*task(chunk[0], chunk[1], csv_in_workers))] = chunk
        except BrokenProcessPool:  # a worker died since the last wait
            work.appendleft(chunk)
            broken = True
        finished = ()
        if running:
            finished = wait(list(running), STOP_POLL_SECONDS, return_when=FIRST_COMPLETED)[0]
        if while_waiting is not None and finished:
            # Only now: until the workers have their first chunks, this thread's work
            # (Python, holding the interpreter lock) would hold up the pool's threads
            # that hand the chunks over.
            while_waiting()
            while_waiting = None
        for future in finished:
            chunk = running.pop(future)
            try:
                result = future.result()
            except ChunkNotSaved as error:  # the disk, not the stride: no use retrying
                raise OSError(str(error)) from None
            except Exception as error:  # a dead worker, a lost dask worker, a crash
                broken = broken or isinstance(error, BrokenProcessPool)
                failures_in_a_row += 1
                if failures_in_a_row > 4 * window + 10:
                    raise SweepWorkersFailing(
                        f"the workers failed {failures_in_a_row} times in a row; last: "
                        f"{type(error).__name__}: {error}"
                    ) from error
                _retry(chunk, work, keep_failed, bar)
                continue
            failures_in_a_row = 0
            kept = keep(result)
            computed += kept
            bar.update(kept)
        if broken:  # every chunk still running on the dead pool is lost too
            for future, chunk in running.items():
                future.cancel()
                work.appendleft(chunk)
            running.clear()
            executor = handle.reopen()
    return computed


def _retry(
    chunk: tuple[int, int, int], work: deque, keep_failed: Callable[[int, int], None], bar: Any
) -> None:
    """A chunk failed: try it again; after MAX_ATTEMPTS split it in two, so that a
    stride that always fails ends up alone; such a stride becomes an error row."""
    start, stop, attempts = chunk
    if attempts + 1 < MAX_ATTEMPTS:
        work.appendleft((start, stop, attempts + 1))
    elif stop - start > 1:
        middle = (start + stop) // 2
        work.extendleft([(middle, stop, 0), (start, middle, 0)])
    else:
        keep_failed(start, stop)
        bar.update(1)
