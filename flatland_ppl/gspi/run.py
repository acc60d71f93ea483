"""Exact GSPI on one stimulus: the host tables, the model file's prior, and exact enumeration over the grid.

``run_exact(stimulus, model)`` returns an :class:`ExactRun`: the enumeration (joint, posterior, evidence)
with its axes in GSPI's order (g_i, f_i, alpha_i, g_j, f_j, alpha_j), the per-step log-likelihoods (the
filtered posterior over time is read from them) and the tables. ``flatland_ppl.results.summary.summarise``
turns it into what a person reads; ``flatland_ppl.results.datatree`` into an ArviZ DataTree.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import NamedTuple

import jax
import numpy as np

from flatland_ppl.errors import ModelError
from flatland_ppl.gspi.contraction import log_prior_grid
from flatland_ppl.gspi.model_file import ModelFile, exit_call, model_line, model_timeout, time_limit
from flatland_ppl.gspi.prepare import Prepared, prepare
from flatland_ppl.gspi.tables import Tables, TablesAhead
from flatland_ppl.inference.enumerate import EnumerationError, EnumerationResult, enumerate_model, enumerate_over
from flatland_ppl.inference.importance import NullLikelihood
from flatland_ppl.physics.stimulus import Stimulus
from flatland_ppl.settings import Execution, Observer, SearchBudget


class ExactRun(NamedTuple):
    """Exact enumeration of one stimulus (T used decision steps; grid (G, F, K, G, F, K))."""

    prepared: Prepared
    enumeration: EnumerationResult  # in the model file's site order
    log_joint: np.ndarray  # (G, F, K, G, F, K, *levels) log p(H, x), GSPI's axis order (noise levels last)
    step_log_likelihoods: np.ndarray  # (T, G, F, K, G, F, K, *levels) log L_t(H)
    times: np.ndarray  # (T,) seconds at the end of each used decision step
    tables: Tables
    noise_major_steps: object = None  # with noise levels: the JAX array step_log_likelihoods views (the summary reads it)
    log_likelihood: np.ndarray | None = None  # (G, F, K, G, F, K, *levels) log P(x | H), masses summed out

    @property
    def log_prior(self) -> np.ndarray:
        """(G, F, K, G, F, K) log p(H) as the model file declares it (the log joint less the likelihood: with
        ``MASS_FACTORS``, the mass mixture of the steps' summed log-likelihoods)."""
        if self.log_likelihood is not None:
            return self.log_joint - self.log_likelihood
        mf = self.prepared.model
        return log_prior_grid(self.log_joint, self.step_log_likelihoods,
                              (mf.mass_shifts, mf.mass_prior) if mf.mass_factors else None)


def enumerate_checked(prepared: Prepared, likelihood, known: EnumerationResult | None = None,
                      ) -> tuple[EnumerationResult, np.ndarray]:
    """Exact enumeration of the model file with ``likelihood``, its sites checked against the GSPI contract;
    returns (EnumerationResult, log joint with axes (g_i, f_i, alpha_i, g_j, f_j, alpha_j)). With ``known``
    (an earlier enumeration of the same model file) its sites are used, and the model runs once, not twice."""
    mf = prepared.model
    try:
        if known is None:
            result = enumerate_model(mf.model, likelihood)
        else:
            result = enumerate_over(mf.model, known.site_supports(), likelihood)
    except EnumerationError as err:
        raise ModelError(f"{mf.path}: {err}") from None
    expected = prepared.site_names
    if sorted(result.sites) != sorted(expected):
        raise ModelError(f"{mf.path}: the model's latent sites are {list(result.sites)}; GSPI expects exactly "
                         f"{expected}")
    for site, support in zip(result.sites, result.supports):
        want = site_size(prepared, site)
        if len(support) != want:
            raise ModelError(f"{mf.path}: site {site!r} has {len(support)} values; it indexes a grid of {want}")
    return result, np.transpose(result.log_joint, [result.sites.index(s) for s in expected])


def site_size(prepared: Prepared, site: str) -> int:
    """How many values a GSPI site indexes: goals, strength levels, alpha levels or noise levels."""
    if site in prepared.noise_grids:
        return len(prepared.noise_grids[site])
    kind = site.split("_")[0]
    return {"goal": prepared.n_goals, "strength": len(prepared.model.strengths), "alpha": len(prepared.model.alphas)}[kind]


def prior_grid(prepared: Prepared) -> np.ndarray:
    """log p(H) over (g_i, f_i, alpha_i, g_j, f_j, alpha_j) as the model file declares it. The model is
    traced under the model-file time limit, and what it raises is reported on one line with its line."""
    return prior_enumeration(prepared)[1]


def prior_enumeration(prepared: Prepared) -> tuple[EnumerationResult, np.ndarray]:
    """``enumerate_checked`` of the prior alone (the likelihood zero), under the model-file time limit and
    with what the model raises reported on one line with its line: (EnumerationResult, ``prior_grid``)."""
    path = prepared.model.path
    try:
        with jax.enable_x64(True), time_limit(model_timeout(), f"{path}: tracing model()"):
            return enumerate_checked(prepared, NullLikelihood(prepared.likelihood()))
    except ModelError:
        raise
    except SystemExit as err:
        raise ModelError(f"{model_line(path, err)}: model() called {exit_call(err)}; a model file must not "
                         "end the program") from None
    except Exception as err:  # the user's model() can raise anything
        raise ModelError(f"{model_line(path, err)}: model() failed: {type(err).__name__}: "
                         f"{str(err).splitlines()[0] if str(err) else ''}") from None


def run_exact(stimulus: Stimulus, model: ModelFile | str | Path | None = None, *,
              observer: Observer | Mapping | None = None, budget: SearchBudget = SearchBudget(),
              execution: Execution = Execution()) -> ExactRun:
    """Exact GSPI on ``stimulus`` with ``model`` (a ModelFile, a path, or None: ``models/gspi.py``).

    ``observer`` replaces the model file's (an ``Observer``) or some of its fields (a mapping); ``budget`` is
    the planner's search when the tables are computed; ``execution`` where (processes, the table cache).
    Runs with JAX's 64-bit mode on and restores it afterwards.
    """
    prepared = prepare(stimulus.scene, model, observer=observer, budget=budget)
    mf = prepared.model
    if mf.continuous:
        raise ModelError(f"{mf.path}: the strengths are continuous (STRENGTH_RANGE), which exact enumeration "
                         "cannot sum over: use importance sampling or SMC (flatland_ppl.gspi.continuous)")
    ahead = TablesAhead(stimulus, prepared.tables, execution)  # on the workers, beside the prior check
    try:
        prior, _ = prior_enumeration(prepared)  # checks the model file's sites; what it raises cancels the tables
        with jax.enable_x64(True):
            lik = prepared.likelihood(ahead.result)
            try:
                result, joint = enumerate_checked(prepared, lik, known=prior)
                tables = lik.host_tables()
                step_ll = lik.host_step_log_likelihoods()  # a view, with noise levels, of noise_major_steps
                device = lik.noise_major_steps() if lik.noise_grids else None
                log_likelihood = np.asarray(lik.marginal_grid(), dtype=np.float64)
            finally:
                lik.release()  # JAX's caches keep the likelihood object: free its arrays
    except BaseException:
        ahead.cancel()
        raise
    times = (tables.steps + 1) * stimulus.params.decision_seconds
    return ExactRun(prepared, result, joint, step_ll, times, tables, device, log_likelihood)


__all__ = ["ExactRun", "enumerate_checked", "prior_enumeration", "prior_grid", "run_exact", "site_size"]
