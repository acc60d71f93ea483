"""The resumable batch runner: nothing redone or lost on resume, corrupt files redone, one failure isolated,
and a Dask cluster giving the same results as the local process pool."""

import json

import pytest

from flatland_ppl.evaluation.batch import BatchError, load_result, run_batch


def square(x):
    """A picklable batch function (the process pool and Dask workers import it by name)."""
    if x == 13:
        raise ValueError("unlucky thirteen")
    return {"x": x, "square": x * x}


class Counting:
    """Counts calls (in-process runs only) and can stop the run like Ctrl-C at a given item."""

    def __init__(self, interrupt_at=None):
        self.calls, self.interrupt_at = [], interrupt_at

    def __call__(self, x):
        if x == self.interrupt_at:
            raise KeyboardInterrupt
        self.calls.append(x)
        return square(x)


ITEMS = [(f"item_{i}", i) for i in range(6)]


def test_interrupted_batch_resumes_without_redoing_or_losing(tmp_path):
    first = Counting(interrupt_at=3)
    with pytest.raises(KeyboardInterrupt):
        run_batch(first, ITEMS, tmp_path, workers=1, progress=False)
    assert first.calls == [0, 1, 2]
    assert sorted(p.name for p in tmp_path.glob("*.json")) == ["item_0.json", "item_1.json", "item_2.json"]
    second = Counting()
    results = run_batch(second, ITEMS, tmp_path, workers=1, progress=False)
    assert second.calls == [3, 4, 5]
    assert results == {f"item_{i}": {"x": i, "square": i * i} for i in range(6)}
    assert list(results) == [k for k, _ in ITEMS]
    third = Counting()
    assert run_batch(third, ITEMS, tmp_path, workers=1, progress=False) == results and third.calls == []
    assert not list(tmp_path.glob(".*.tmp"))


def test_corrupt_or_partial_result_is_redone(tmp_path):
    run_batch(square, ITEMS[:3], tmp_path, workers=1, progress=False)
    (tmp_path / "item_1.json").write_text('{"x": 1, "squ')  # a write cut short
    (tmp_path / "item_2.json").write_text("[1, 2]")  # valid JSON, but not a result object
    counter = Counting()
    results = run_batch(counter, ITEMS[:3], tmp_path, workers=1, progress=False)
    assert counter.calls == [1, 2]
    assert results["item_1"] == {"x": 1, "square": 1} and load_result(tmp_path, "item_2") == {"x": 2, "square": 4}


def test_one_failure_is_recorded_and_the_others_kept(tmp_path):
    items = [(f"k{i}", i) for i in (11, 12, 13, 14)]
    with pytest.raises(BatchError, match=r"1 of 4 items failed; first: k13: ValueError: unlucky thirteen") as info:
        run_batch(square, items, tmp_path, workers=2, progress=False)
    assert set(info.value.results) == {"k11", "k12", "k14"} and set(info.value.failures) == {"k13"}
    assert "unlucky thirteen" in (tmp_path / "k13.error.txt").read_text()
    assert "Traceback" in (tmp_path / "k13.error.txt").read_text()
    assert json.loads((tmp_path / "k14.json").read_text()) == {"x": 14, "square": 196}
    # a rerun retries only the failure; once it succeeds its error file goes
    counter = Counting()
    results = run_batch(lambda x: counter(x - 100 if x == 13 else x), items, tmp_path, workers=1, progress=False)
    assert counter.calls == [-87] and results["k13"] == {"x": -87, "square": 7569}
    assert not (tmp_path / "k13.error.txt").exists()


def test_bad_results_and_keys_are_refused(tmp_path):
    with pytest.raises(BatchError, match="must return a dict"):
        run_batch(lambda x: [x], [("a", 1)], tmp_path, workers=1, progress=False)
    with pytest.raises(BatchError, match="not JSON serializable"):
        run_batch(lambda x: {"x": object()}, [("b", 1)], tmp_path, workers=1, progress=False)
    with pytest.raises(ValueError, match="appears twice"):
        run_batch(square, [("a", 1), ("a", 2)], tmp_path, workers=1, progress=False)
    with pytest.raises(ValueError, match="file-name stems"):
        run_batch(square, [("../x", 1)], tmp_path, workers=1, progress=False)


def test_folder_with_other_settings_is_refused(tmp_path):
    run_batch(square, ITEMS[:1], tmp_path, workers=1, progress=False, settings={"beta": 20})
    run_batch(square, ITEMS[:2], tmp_path, workers=1, progress=False, settings={"beta": 20})
    with pytest.raises(BatchError, match="other settings .beta differ"):
        run_batch(square, ITEMS[:2], tmp_path, workers=1, progress=False, settings={"beta": 10})
    assert load_result(tmp_path, "item_1") == {"x": 1, "square": 1}


@pytest.mark.parametrize("processes", [False, True])
def test_dask_cluster_matches_local_pool(tmp_path, processes):
    from distributed import Client, LocalCluster

    local = run_batch(square, ITEMS, tmp_path / "local", workers=2, progress=False)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=processes, dashboard_address=None) as cluster:
        remote = run_batch(square, ITEMS[:4], tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False)
        with Client(cluster) as client:  # resume on the cluster through a Client
            remote = run_batch(square, ITEMS, tmp_path / "dask", scheduler=client, progress=False)
            with pytest.raises(BatchError, match="k13: ValueError: unlucky thirteen"):
                run_batch(square, [("k13", 13)], tmp_path / "dask", scheduler=client, progress=False)
    assert remote == local
    for key, _ in ITEMS:
        assert (tmp_path / "dask" / f"{key}.json").read_text() == (tmp_path / "local" / f"{key}.json").read_text()


def test_unreachable_scheduler_is_one_line(tmp_path):
    with pytest.raises(BatchError, match="could not connect to the Dask scheduler at 'nonsense://x'"):
        run_batch(square, ITEMS[:1], tmp_path, scheduler="nonsense://x", progress=False)
