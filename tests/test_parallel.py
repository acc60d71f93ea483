"""Jobs on worker processes: results, the worker's heap settled once, and the collector's schedule of the
project's own processes."""

import gc
from multiprocessing import get_context

from flatland_ppl.parallel import COLLECTOR_THRESHOLDS, collect_less_often, imap_progress, settle_worker_heap, warm_pool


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


def _thresholds(_):
    return gc.get_threshold()


def _settle_and_thresholds(_):
    before = gc.get_threshold()
    settle_worker_heap()
    return before, gc.get_threshold()


def test_workers_collect_less_often_and_the_main_process_keeps_its_schedule():
    mine = gc.get_threshold()
    assert mine != COLLECTOR_THRESHOLDS  # else this test could not tell
    assert set(imap_progress(_thresholds, range(4), workers=2, desc="t", unit="job", progress=False)) == {
        COLLECTOR_THRESHOLDS}  # a pool of imap_progress's own: from the workers' start
    with warm_pool(2, ()):
        assert set(imap_progress(_thresholds, range(4), workers=2, desc="t", unit="job", progress=False)) == {
            COLLECTOR_THRESHOLDS}
    with get_context("spawn").Pool(1) as pool:  # a pool started elsewhere (online SMC's): after the first job
        before, after = pool.map(_settle_and_thresholds, [0])[0]
    assert before != COLLECTOR_THRESHOLDS and after == COLLECTOR_THRESHOLDS
    settle_worker_heap()
    assert gc.get_threshold() == mine  # the user's process: untouched


def test_collecting_less_often_keeps_a_higher_threshold_and_a_disabled_collector():
    saved, enabled = gc.get_threshold(), gc.isenabled()
    try:
        gc.set_threshold(100_000, 5, 500)
        collect_less_often()
        assert gc.get_threshold() == (100_000, 20, 500)
        gc.disable()
        collect_less_often()
        assert not gc.isenabled()
    finally:
        gc.set_threshold(*saved)
        if enabled:
            gc.enable()


def test_the_command_line_collects_less_often_but_main_does_not(monkeypatch):
    import flatland_ppl.cli as cli

    saved = gc.get_threshold()
    seen, statuses = [], []
    monkeypatch.setattr(cli, "exit_promptly", statuses.append)
    try:
        assert cli.main(["layouts"]) == 0
        assert gc.get_threshold() == saved  # main, as Python callers use it
        monkeypatch.setattr(cli, "main", lambda: seen.append(gc.get_threshold()) or 0)
        cli.entry()
        assert seen == [COLLECTOR_THRESHOLDS] and statuses == [0]
    finally:
        gc.set_threshold(*saved)
