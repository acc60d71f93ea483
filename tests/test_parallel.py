"""Jobs on worker processes: results, and the worker's heap settled once."""

import gc
from multiprocessing import get_context

from flatland_ppl.parallel import imap_progress, settle_worker_heap


def _square(x):
    return x * x


def _settle_and_count(_):
    before = gc.get_freeze_count()
    settle_worker_heap()
    first = gc.get_freeze_count()
    settle_worker_heap()
    return before, first, gc.get_freeze_count()


def test_jobs_run_on_workers_and_in_this_process():
    assert sorted(imap_progress(_square, [1, 2, 3], workers=2, desc="t", unit="job", progress=False)) == [1, 4, 9]
    assert sorted(imap_progress(_square, [1, 2, 3], workers=1, desc="t", unit="job", progress=False)) == [1, 4, 9]


def test_a_worker_freezes_its_heap_once_and_the_main_process_never():
    frozen = gc.get_freeze_count()
    settle_worker_heap()
    assert gc.get_freeze_count() == frozen  # the user's process: untouched
    with get_context("spawn").Pool(1) as pool:
        before, first, second = pool.map(_settle_and_count, [0])[0]
    assert first > before + 1000 and second == first
