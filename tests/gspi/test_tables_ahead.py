"""The likelihood tables computed ahead (``TablesAhead``): the same tables, errors handed over, cancellation."""

import os
import time

import numpy as np
import pytest

from flatland_ppl import parallel
from flatland_ppl.errors import ModelError, StimulusError
from flatland_ppl.gspi import tables as tables_module
from flatland_ppl.gspi.run import run_exact
from flatland_ppl.gspi.tables import TablesAhead, TableSettings, compute_tables_with_predictions
from flatland_ppl.settings import Execution, SearchBudget

TINY_BUDGET = dict(simulations=6, depth=2)  # as in conftest.py: the budget of the tiny_tables fixture

SETTINGS = TableSettings(strengths=(20.0, 30.0, 45.0), budget=SearchBudget(**TINY_BUDGET))


def _same(a, b):
    for name in a._fields:
        if name == "seconds":  # how long each step took: the one field that is not a result
            continue
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_tables_computed_ahead_on_workers_equal_the_tables_computed_here(tiny_stimulus, tiny_tables):
    ahead = TablesAhead(tiny_stimulus, SETTINGS, Execution(workers=2, progress=False))
    assert ahead._thread is not None  # it runs ahead
    _same(ahead.result(), tiny_tables)
    assert ahead._done == tiny_tables.steps.shape[0]


def test_with_predictions_the_result_is_both_and_one_worker_computes_in_this_process(tiny_stimulus):
    settings = TableSettings(strengths=(20.0, 45.0), budget=SearchBudget(**TINY_BUDGET), keep_predictions=True)
    expected_tables, expected_pred = compute_tables_with_predictions(tiny_stimulus, settings,
                                                                     Execution(workers=1, progress=False))
    ahead = TablesAhead(tiny_stimulus, settings, Execution(workers=1, progress=False))
    assert ahead._thread is None
    got_tables, got_pred = ahead.result()
    _same(got_tables, expected_tables)
    _same(got_pred, expected_pred)


def test_an_error_computing_the_tables_is_raised_by_result(tiny_stimulus, monkeypatch):
    def broken(*args, **kwargs):
        raise ModelError("the tables broke")

    monkeypatch.setattr(tables_module, "_compute", broken)
    ahead = TablesAhead(tiny_stimulus, SETTINGS, Execution(workers=2, progress=False))
    with pytest.raises(ModelError, match="the tables broke"):
        ahead.result()


def _slow_step(job):
    time.sleep(30)
    return os.getpid()


def test_cancel_stops_the_workers_promptly(tiny_stimulus, monkeypatch):
    seen = []
    real = parallel.imap_progress

    def recording(fn, jobs, **kwargs):  # slow jobs, so that the tables are still being computed when cancelled
        seen.append(True)
        return real(_slow_step, jobs, **kwargs)

    monkeypatch.setattr(parallel, "imap_progress", recording)
    ahead = TablesAhead(tiny_stimulus, SETTINGS, Execution(workers=2, progress=False))
    time.sleep(0.5)
    started = time.perf_counter()
    ahead.cancel()
    assert time.perf_counter() - started < 10 and seen and not ahead._thread.is_alive()
    with pytest.raises(parallel.Cancelled):
        ahead.result()


BAD_MODEL = '''import numpyro, numpyro.distributions as dist, jax.numpy as jnp
STRENGTHS = (20.0, 45.0)
ALPHAS = (0.0, 1.0)
def model(likelihood):
    raise RuntimeError("a model that fails when traced")
'''


def test_a_model_file_that_fails_its_check_cancels_the_tables_started_beside_it(tiny_stimulus, tmp_path,
                                                                                monkeypatch):
    path = tmp_path / "bad.py"
    path.write_text(BAD_MODEL)
    cancelled = []
    real_cancel = TablesAhead.cancel

    def cancel(self):
        cancelled.append(self._thread is not None)
        real_cancel(self)
        assert not self._thread.is_alive()

    monkeypatch.setattr(TablesAhead, "cancel", cancel)
    with pytest.raises(ModelError, match="a model that fails when traced"):
        run_exact(tiny_stimulus, path, budget=SearchBudget(**TINY_BUDGET),
                  execution=Execution(workers=2, progress=False))
    assert cancelled == [True]


def test_a_warm_worker_builds_the_scenes_geometry_and_the_tables_are_the_same(tiny_stimulus, tiny_tables, tmp_path):
    from flatland_ppl.agents.planner.compiled import native
    from flatland_ppl.agents.planner.potentials import geometry
    from flatland_ppl.physics.stimulus import load_stimulus, save_stimulus

    path = save_stimulus(tmp_path / "s.npz", tiny_stimulus)
    geometry.cache_clear()
    tables_module.warm_worker(str(path))
    assert geometry.cache_info().currsize == 1
    geo = geometry(load_stimulus(path).scene)  # the scene as a job unpickles it: the same cached geometry
    assert geometry.cache_info().hits == 1 and (getattr(geo, "_native", None) is not None) == native.AVAILABLE
    with pytest.raises(StimulusError, match="file does not exist"):  # the warm start swallows it: the command
        tables_module.warm_worker(str(tmp_path / "missing.npz"))
    start = parallel.WarmStart(("flatland_ppl.gspi.tables",), "flatland_ppl.gspi.tables:warm_worker", (str(path),))
    with parallel.warm_pool(2, start):
        ahead = TablesAhead(tiny_stimulus, SETTINGS, Execution(workers=2, progress=False))
        _same(ahead.result(), tiny_tables)
