"""One way to run independent jobs on the cores with a progress bar: ``imap_progress``.

Worker processes are spawned (no fork: JAX and pymunk state never cross), one per core by default; with one
worker the jobs run in this process. Results arrive as they finish, in no fixed order. ``warm_pool`` starts the
workers early, so that their start-up (a new interpreter and its imports) runs beside the caller's own.
"""

from __future__ import annotations

import contextlib
import gc
import importlib
import os
import threading
from multiprocessing import TimeoutError as PoolTimeout
from multiprocessing import get_context, parent_process
from typing import Any, Callable, Iterator, NamedTuple, Sequence

_SETTLED = False
_WARM: dict[int, Any] = {}  # worker count -> the pool ``warm_pool`` started, for ``imap_progress`` to use


class WarmStart(NamedTuple):
    """What a warm worker does before its first job (``warm_pool``): import ``modules``, then, if ``call`` is
    given (``"module:function"``), call that function with ``args`` (for example to build what the jobs will
    share: the scene's geometry for the likelihood tables)."""

    modules: tuple[str, ...] = ()
    call: str | None = None
    args: tuple = ()


def _start_worker(start: WarmStart) -> None:
    """A worker's start (every pool of ``warm_pool`` and ``imap_progress``): the collector's schedule
    (``collect_less_often``), then what ``start`` says. What fails (an import, the call) is left for the job that
    needs it to report (an initializer that raised would make the pool restart its workers for ever)."""
    collect_less_often()
    for name in start.modules:
        try:
            importlib.import_module(name)
        except Exception:  # noqa: BLE001 - see the docstring
            pass
    if start.call is not None:
        try:
            module, _, function = start.call.partition(":")
            getattr(importlib.import_module(module), function)(*start.args)
        except Exception:  # noqa: BLE001 - see the docstring
            pass


def worker_count(workers: int | None, n_jobs: int | None = None) -> int:
    """How many processes run ``n_jobs`` jobs with ``workers`` asked for (None: every core)."""
    n = max(1, workers or os.cpu_count() or 1)
    return n if n_jobs is None else max(1, min(n, n_jobs))


@contextlib.contextmanager
def warm_pool(workers: int | None, modules: Sequence[str] | WarmStart = ()) -> Iterator[None]:
    """Within this block, ``imap_progress`` with the same worker count uses processes started now, which import
    ``modules`` (or do what a :class:`WarmStart` says) while the caller goes on (for ``flatland infer`` they
    import the planner and build the scene's geometry, about 0.8 s each, during the command's own imports and
    prior check instead of before their first job). The jobs and their results are the same as without it; the
    pool is terminated at the end of the block. Does nothing for one worker, inside a worker, or inside another
    ``warm_pool``."""
    start = modules if isinstance(modules, WarmStart) else WarmStart(tuple(modules))
    n = worker_count(workers)
    if n == 1 or parent_process() is not None or _WARM:
        yield
        return
    pool = get_context("spawn").Pool(n, initializer=_start_worker, initargs=(start,))
    _WARM[n] = pool
    try:
        yield
    finally:
        _WARM.pop(n, None)
        pool.terminate()
        pool.join()


# the cyclic garbage collector's thresholds in the processes the project owns (``collect_less_often``); CPython's
# are (700, 10, 10)
COLLECTOR_THRESHOLDS = (50_000, 20, 100)


def collect_less_often() -> None:
    """In a process the project owns (the ``flatland`` command, a worker): the cyclic garbage collector's young
    collection every 50,000 net allocations of container objects instead of CPython's 700, the older ones rarer
    too (``COLLECTOR_THRESHOLDS``). The planner, the imports and JAX's tracing allocate millions of tuples, lists
    and dicts, nearly all freed by reference counting; at CPython's schedule the collector ran about 1,300 times
    for the demo's tables, 18 % of their time even with ``settle_worker_heap``'s freeze, and took 1.0 s of
    ``flatland infer``'s own process. Results do not depend on it; garbage in reference cycles only waits longer
    to be freed. A threshold already higher is kept; a disabled collector stays disabled. Library callers'
    processes keep their own schedule: only the command line and the worker processes call this."""
    gc.set_threshold(*(max(now, wanted) for now, wanted in zip(gc.get_threshold(), COLLECTOR_THRESHOLDS)))


def settle_worker_heap() -> None:
    """In a worker process, once (after its first job: the imports, scene geometry and compiled planner are
    built): collect, then freeze what is alive out of the cyclic garbage collector's reach, and collect less
    often (``collect_less_often``, for workers of pools started elsewhere). The planner allocates millions of
    short-lived tuples and sets; every full collection walked the whole heap again (about a tenth of a step's
    tables). Frozen objects are still freed by reference counting. Does nothing in the main process, whose heap
    is the user's."""
    global _SETTLED
    if _SETTLED or parent_process() is None:
        return
    _SETTLED = True
    gc.collect()
    gc.freeze()
    collect_less_often()


class Cancelled(Exception):
    """``imap_progress`` stopped because its ``cancel`` event was set."""


def _run_chunk(job: tuple) -> list:
    fn, chunk = job
    return [fn(x) for x in chunk]


def _results(pool, fn, jobs: Sequence, chunksize: int, cancel) -> Iterator[Any]:
    """``fn`` of every job on ``pool``, ``chunksize`` consecutive jobs to a task, as the tasks finish (the chunks
    ``Pool.imap_unordered`` makes, made here so that its iterator, with its timeout, is kept); with a ``cancel``
    event, checked four times a second while waiting."""
    jobs = list(jobs)
    chunks = [(fn, jobs[i:i + chunksize]) for i in range(0, len(jobs), chunksize)]
    iterator = pool.imap_unordered(_run_chunk, chunks)
    while True:
        if cancel is not None and cancel.is_set():
            raise Cancelled("cancelled")
        try:
            chunk = iterator.next(timeout=0.25 if cancel is not None else None)
        except StopIteration:
            return
        except PoolTimeout:
            continue
        yield from chunk


def imap_progress(fn: Callable[[Any], Any], jobs: Sequence, *, workers: int | None, desc: str, unit: str,
                  progress: bool = True, total: int | None = None, initial: int = 0,
                  chunksize: int = 1, cancel: threading.Event | None = None,
                  on_result: Callable[[], None] | None = None) -> Iterator[Any]:
    """``fn(job)`` for every job on ``workers`` processes (default: every core), yielded as each finishes, with
    a tqdm bar (``total``/``initial`` when the jobs are the rest of a resumed run). When the event ``cancel`` is
    set (by another thread), it raises ``Cancelled`` within a quarter of a second, or after the job in hand
    when the jobs run in this process, and the workers are terminated. ``on_result()`` is called as each
    result arrives (a count kept for a progress bar drawn elsewhere)."""
    from tqdm import tqdm

    workers = worker_count(workers, len(jobs))
    bar = tqdm(total=len(jobs) if total is None else total, initial=initial, desc=desc, unit=unit,
               disable=not progress)
    try:
        with _results_of(fn, jobs, workers, chunksize, cancel) as results:
            for out in results:
                yield out
                bar.update()
                if on_result is not None:
                    on_result()
    finally:
        bar.close()


@contextlib.contextmanager
def _results_of(fn: Callable[[Any], Any], jobs: Sequence, workers: int, chunksize: int, cancel) -> Iterator:
    """The results of ``fn`` on ``jobs``, as they finish: in this process (one worker), on the warm workers of
    ``warm_pool``, or on a pool of its own, closed at the end."""
    if workers == 1:
        yield _in_process(fn, jobs, cancel)
    elif workers in _WARM:
        pool = _WARM[workers]
        try:
            yield _results(pool, fn, jobs, chunksize, cancel)
        except BaseException:  # a job failed or the caller stopped: no later call may share its leftover jobs
            if _WARM.get(workers) is pool:
                del _WARM[workers]
                pool.terminate()
            raise
    else:
        with get_context("spawn").Pool(workers, initializer=_start_worker, initargs=(WarmStart(),)) as pool:
            yield _results(pool, fn, jobs, chunksize, cancel)


def _in_process(fn: Callable[[Any], Any], jobs: Sequence, cancel) -> Iterator[Any]:
    for job in jobs:
        if cancel is not None and cancel.is_set():
            raise Cancelled("cancelled")
        yield fn(job)
