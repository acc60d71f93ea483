"""Workers started ahead (``parallel.warm_pool``) and the command line's prompt exit (``cli.exit_promptly``)."""

import argparse
import os
import subprocess
import sys
from pathlib import Path

import pytest

from flatland_ppl import parallel
from flatland_ppl.cli.infer import warm_pool_modules
from flatland_ppl.parallel import WarmStart, imap_progress, warm_pool

MARKER = "xml.dom.minidom"  # a module that neither the test's jobs nor the worker's start-up import


def _imported_and_pid(_):
    return MARKER in sys.modules, os.getpid()


def _square(x):
    return x * x


def _fail_on_two(x):
    if x == 2:
        raise ValueError("job two failed")
    return x


def _run(fn, jobs, workers=2):
    return list(imap_progress(fn, jobs, workers=workers, desc="t", unit="job", progress=False))


def test_jobs_inside_the_block_run_on_the_warm_workers_which_imported_the_modules():
    with warm_pool(2, [MARKER]):
        assert set(parallel._WARM) == {2}
        inside = _run(_imported_and_pid, range(8))
        again = _run(_imported_and_pid, range(8))  # the same processes serve a second call
    assert all(imported for imported, _ in inside + again)
    pids = {pid for _, pid in inside + again}
    assert os.getpid() not in pids and len(pids) <= 2
    assert parallel._WARM == {}
    for pid in pids:  # terminated and reaped at the end of the block
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    outside = _run(_imported_and_pid, range(4))  # a pool of its own, which imports nothing ahead
    assert not any(imported for imported, _ in outside)


def test_the_results_are_the_same_with_and_without_warm_workers():
    with warm_pool(2, [MARKER]):
        warm = sorted(_run(_square, range(20)))
    assert warm == sorted(_run(_square, range(20))) == [x * x for x in range(20)]


def test_a_failed_job_raises_and_the_next_call_gets_fresh_workers():
    with warm_pool(2):
        with pytest.raises(ValueError, match="job two failed"):
            _run(_fail_on_two, range(6))
        assert parallel._WARM == {}  # the failed call's pool, with its leftover jobs, is not shared
        assert sorted(_run(_square, range(5))) == [0, 1, 4, 9, 16]


_WARMED = []


def mark_warm(value):
    _WARMED.append(value)


def _warmed(_):
    return list(_WARMED)


def test_a_warm_start_calls_its_function_in_each_worker_before_the_jobs():
    with warm_pool(2, WarmStart((MARKER,), f"{__name__}:mark_warm", ("ready",))):
        results = _run(_warmed, range(6)) + _run(_imported_and_pid, range(4))
    assert results[:6] == [["ready"]] * 6 and all(imported for imported, _ in results[6:])
    assert _WARMED == []  # in the workers, not here


def test_a_warm_start_whose_call_fails_is_left_to_the_jobs():
    for call in ("no_such_module_for_flatland_tests:f", f"{__name__}:no_such_function", f"{__name__}:mark_warm"):
        with warm_pool(2, WarmStart((), call, ("too", "many"))):
            assert sorted(_run(_square, range(4))) == [0, 1, 4, 9]


def test_a_module_that_fails_to_import_is_left_to_the_jobs():
    with warm_pool(2, ["no_such_module_for_flatland_tests"]):
        assert sorted(_run(_square, range(4))) == [0, 1, 4, 9]


def test_one_worker_or_another_count_uses_no_warm_pool():
    with warm_pool(1, [MARKER]):
        assert parallel._WARM == {}
        assert _run(_square, [3], workers=1) == [9]
    with warm_pool(2, [MARKER]):
        # one job runs in this process (one worker), not on the warm pool of two
        assert _run(_imported_and_pid, [0]) == [(MARKER in sys.modules, os.getpid())]


def _infer_args(method="enum", stimulus="s.npz"):
    return argparse.Namespace(method=method, stimulus=Path(stimulus))


def test_flatland_infer_warms_the_table_workers_only_where_it_computes_tables_in_a_pool():
    for method in ("enum", "is"):  # the planner imported, the stimulus's scene geometry built
        assert warm_pool_modules(_infer_args(method)) == WarmStart(("flatland_ppl.gspi.tables",),
                                                                   "flatland_ppl.gspi.tables:warm_worker", ("s.npz",))
    assert warm_pool_modules(_infer_args("smc")) is None  # online SMC starts its own workers
    assert warm_pool_modules(_infer_args("enum", "s.jsonl")) is None


EXIT_SCRIPT = """
import atexit, sys, threading, time
from pathlib import Path
from flatland_ppl.cli import exit_promptly
out = Path(sys.argv[1])
def late():
    time.sleep(0.3)
    (out / "thread").write_text("done")
threading.Thread(target=late).start()
atexit.register(lambda: (out / "atexit").write_text("done"))
sys.stdout.write("buffered")
exit_promptly(3)
"""


def test_the_prompt_exit_keeps_the_status_and_lets_threads_handlers_and_streams_finish(tmp_path):
    done = subprocess.run([sys.executable, "-c", EXIT_SCRIPT, str(tmp_path)], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 3, done.stderr
    assert done.stdout == "buffered"
    assert (tmp_path / "thread").read_text() == "done"
    assert (tmp_path / "atexit").read_text() == "done"


def test_the_command_line_exits_with_the_status_of_the_command(tmp_path):
    bad = tmp_path / "missing.npz"
    done = subprocess.run([sys.executable, "-m", "flatland_ppl.cli", "infer", str(bad), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().startswith("flatland infer: error:") and len(done.stderr.strip().splitlines()) == 1
