"""The loop that runs a sweep's chunks on any executor (concurrent.futures' submit and
wait: thread pool, process pool, dask.distributed).  A few chunks per worker are in
flight: memory stays bounded, and a stop loses at most the chunks then running.  A
failed chunk is tried again, then split: only a stride that always fails is an error row."""

from __future__ import annotations

import signal
import sys
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager, suppress
from typing import Any

from cpod.sweep.executors import Pool

MAX_ATTEMPTS = 3  # a chunk that fails this often is split; a single stride, given up
IN_FLIGHT_PER_WORKER = 3
STOP_POLL_SECONDS = 0.1  # how soon a stop request is seen while no chunk finishes


class StopRequested(Exception):
    """run_chunks stopped at a stop request (its chunks running are not awaited)."""


class SweepWorkersFailing(RuntimeError):
    """Workers fail on everything: a broken installation, not a bad stride."""


# The signals sweeps in this process took (the caller's handler need not report them again)
STOPPED_BY: list[int] = []


class StopSignals:
    """SIGINT and SIGTERM while a sweep runs: the first noted (its number), not raised
    (into concurrent.futures' locking or a thread's join); the chunk loop stops next turn.
    A second one means the user will not wait for the stop: the cpod command ends at
    once with ``last_words()`` (cpod.command.end_now); elsewhere it gets what it would
    have got without the sweep (the previous handler: a KeyboardInterrupt, say)."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self.previous: dict[int, Any] = {}  # (stop_signals_noted: the handlers before)
        self.last_words: Callable[[], str] | None = None

    def __call__(self, signum: int, frame) -> None:
        if self.signum is None:
            self.signum = signum
            STOPPED_BY.append(signum)
            return
        command = sys.modules.get("cpod.command")
        if command is not None and self.last_words is not None:
            command.end_now(self.last_words(), self.signum)  # (only in the cpod command)
        previous = self.previous.get(signum)
        if previous == signal.SIG_DFL:
            signal.signal(signum, signal.SIG_DFL)
            signal.raise_signal(signum)
        elif callable(previous):
            previous(signum, frame)

    def requested(self) -> bool:
        return self.signum is not None


@contextmanager
def stop_signals_noted() -> Iterator[StopSignals]:
    """While it lasts, SIGINT and SIGTERM are noted (StopSignals), not raised; a second
    one is not ignored."""
    noted = StopSignals()
    previous = noted.previous
    with suppress(ValueError):  # not the main thread: signals are not ours to handle
        for signum in (signal.SIGINT, signal.SIGTERM):
            previous[signum] = signal.signal(signum, noted)
    try:
        yield noted
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def chunks_of(gaps: list[tuple[int, int]], size: int, workers: int) -> deque:
    """The chunks (start, stop, attempts) covering ``gaps`` in row order, of at most
    ``size`` rows and 1/workers of the rows left down to size/64 (guided self-scheduling:
    the workers run out of work together; the results do not depend on the chunks)."""
    work: deque = deque()
    left = sum(stop - start for start, stop in gaps)
    smallest = max(1, size // 64)
    for a, stop in gaps:
        while a < stop:
            take = min(size, max(smallest, -(-left // workers)), stop - a)
            work.append((a, a + take, 0))
            a += take
            left -= take
    return work


def run_chunks(
    pool: Pool,
    work: deque,
    task: Callable[[int, int], tuple],
    keep: Callable[[Any], None],
    give_up: Callable[[int, int], None],
    stop_requested: Callable[[], bool] = lambda: False,
) -> None:
    """Run ``task(start, stop)`` (a function and its arguments) for each chunk of
    ``work``, ``keep(result)`` as each finishes; a stride that always fails goes to
    ``give_up``.  Raises StopRequested within STOP_POLL_SECONDS of ``stop_requested()``."""
    executor = pool.open()
    window = max(2, IN_FLIGHT_PER_WORKER * pool.workers)
    running: dict = {}  # future -> its chunk
    failures_in_a_row = 0
    while work or running:
        if stop_requested():
            raise StopRequested
        broken = not _submit(executor, task, work, running, window)
        done = wait(list(running), STOP_POLL_SECONDS, FIRST_COMPLETED)[0] if running else ()
        for future in done:
            chunk = running.pop(future)
            try:
                result = future.result()
            except OSError:  # the disk, not the stride: no use trying again
                raise
            except Exception as error:  # a dead worker, a lost dask worker
                broken = broken or isinstance(error, BrokenProcessPool)
                failures_in_a_row += 1
                _check_not_failing(failures_in_a_row, window, error)
                _try_again(chunk, work, give_up)
                continue
            failures_in_a_row = 0
            keep(result)
        if broken:  # every chunk still running on the dead pool is lost too
            for future, chunk in running.items():
                future.cancel()
                work.appendleft(chunk)
            running.clear()
            executor = pool.reopen()  # keeps: a dead worker's chunk is run again


def _submit(executor, task: Callable, work: deque, running: dict, window: int) -> bool:
    """Submit chunks of ``work`` until ``window`` are running; False if the process
    pool is broken (a worker died since the last wait: the chunk goes back)."""
    while work and len(running) < window:
        chunk = work.popleft()
        try:
            running[executor.submit(*task(chunk[0], chunk[1]))] = chunk
        except BrokenProcessPool:
            work.appendleft(chunk)
            return False
    return True


def _check_not_failing(failures_in_a_row: int, window: int, error: Exception) -> None:
    """SweepWorkersFailing once the workers have failed far more often in a row than
    chunks are in flight: a broken installation, not a bad stride."""
    if failures_in_a_row > 4 * window + 10:
        raise SweepWorkersFailing(
            f"the workers failed {failures_in_a_row} times in a row; last: "
            f"{type(error).__name__}: {error}"
        ) from error


def _try_again(chunk: tuple[int, int, int], work: deque, give_up: Callable) -> None:
    """A failed chunk: tried again, then split, then (a single stride) given up."""
    start, stop, attempts = chunk
    if attempts + 1 < MAX_ATTEMPTS:
        work.appendleft((start, stop, attempts + 1))
    elif stop - start > 1:
        middle = (start + stop) // 2
        work.extendleft([(middle, stop, 0), (start, middle, 0)])
    else:
        give_up(start, stop)  # keeps: failures are rows, not the end
