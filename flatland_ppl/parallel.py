"""One way to run independent jobs on the cores with a progress bar: ``imap_progress``.

Worker processes are spawned (no fork: JAX and pymunk state never cross), one per core by default; with one
worker the jobs run in this process. Results arrive as they finish, in no fixed order.
"""

from __future__ import annotations

import gc
import os
from multiprocessing import get_context, parent_process
from typing import Any, Callable, Iterator, Sequence

_SETTLED = False


def settle_worker_heap() -> None:
    """In a worker process, once (after its first job: the imports, scene geometry and compiled planner are
    built): collect, then freeze what is alive out of the cyclic garbage collector's reach. The planner
    allocates millions of short-lived tuples and sets; every full collection walked the whole heap again (about
    a tenth of a step's tables). Frozen objects are still freed by reference counting. Does nothing in the
    main process, whose heap is the user's."""
    global _SETTLED
    if _SETTLED or parent_process() is None:
        return
    _SETTLED = True
    gc.collect()
    gc.freeze()


def imap_progress(fn: Callable[[Any], Any], jobs: Sequence, *, workers: int | None, desc: str, unit: str,
                  progress: bool = True, total: int | None = None, initial: int = 0,
                  chunksize: int = 1) -> Iterator[Any]:
    """``fn(job)`` for every job on ``workers`` processes (default: every core), yielded as each finishes, with
    a tqdm bar (``total``/``initial`` when the jobs are the rest of a resumed run)."""
    from tqdm import tqdm

    workers = max(1, min(workers or os.cpu_count() or 1, len(jobs)))
    bar = tqdm(total=len(jobs) if total is None else total, initial=initial, desc=desc, unit=unit,
               disable=not progress)
    try:
        if workers == 1:
            for job in jobs:
                yield fn(job)
                bar.update()
        else:
            with get_context("spawn").Pool(workers) as pool:
                for out in pool.imap_unordered(fn, jobs, chunksize=chunksize):
                    yield out
                    bar.update()
    finally:
        bar.close()
