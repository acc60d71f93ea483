"""Online GSPI: SMC that consumes a stimulus decision step by decision step, as its frames arrive.

Sources of frames: a stimulus file, a stream file that is still being written (``flatland_ppl.physics.stream``),
or any iterator of :class:`flatland_ppl.physics.WorldState` frames. Every ``frames_per_decision`` frames close a decision step
t: s^t -> s^{t+1}; its likelihood tables (physics predictions and planner queries, ``tables._step_tables``)
are computed in a pool of worker processes that runs ahead of the filter while frames keep coming, and the
step's log L_t(H) over the grid (``contraction.step_log_likelihoods``) is assimilated by
``inference.smc.step``. After every step the particle posterior gives the online answer to "what does the
model believe at 2.3 s?"; at the end the tables of all steps (once complete: see pruning) are saved in the
same cache as ``--method enum`` uses, so the exact (offline) answer costs only the contraction.

Pruning (``prune_margin``, default 30 nats). The planner queries are the whole cost, and the posterior
concentrates within a few seconds: a hypothesis whose filtered log posterior falls more than ``prune_margin``
below the best one's is dropped for good (from then on its log L_t is 1000 nats below the step's best: it
keeps no weight, and no NaN can arise), and the workers compute only the table entries that the hypotheses
still alive read (``needed_entries``: their planner queries, strength pairs and plan-value goals). A dropped
hypothesis held less than exp(-margin) of the posterior mass of the best one when it was dropped; it could
only come back if later evidence favoured it by more than ``margin`` nats. The workers run at most
``lookahead`` steps ahead of the filter, so what they compute is never more than a few steps out of date
(out of date only means more is computed: the alive set only shrinks). The exact offline answer needs the
full tables: ``complete_tables`` computes what was skipped (``offline_exact`` calls it), and the completed
tables are bit-identical to ``--method enum``'s.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Callable, Iterable, Iterator, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from flatland_ppl.errors import SettingsError
from flatland_ppl.gspi.contraction import (
    mass_marginal_grid,
    mass_read_cells,
    noisy_step_log_likelihoods,
)
from flatland_ppl.gspi.labels import label_probs
from flatland_ppl.gspi.model_file import ModelFile
from flatland_ppl.gspi.prepare import Prepared, prepare
from flatland_ppl.gspi.run import ExactRun, prior_grid
from flatland_ppl.gspi.tables import (
    Needed,
    Predictions,
    Tables,
    Transition,
    complete_step_tables,
    objective_indices,
    objective_lists,
    run_step_jobs,
    save_tables,
    stack_predictions,
    stack_step_tables,
    tables_key,
    transition_tables,
)
from flatland_ppl.inference import smc
from flatland_ppl.inference.enumerate import EnumerationResult
from flatland_ppl.physics import N_ACTIONS, Frames, PhysicsParams, SceneSpec, WorldState, reset
from flatland_ppl.physics.stimulus import Stimulus
from flatland_ppl.settings import Execution, Observer, SearchBudget


@dataclass(frozen=True)
class SMCSettings:
    """The online filter: ``particles``, resampling (when the ESS falls below ``ess_threshold`` x N, with
    BlackJAX's ``resampler``), ``sweeps`` Gibbs sweeps after each resampling, pruning (``prune_margin`` nats;
    None: never prune) and how many steps the table workers may run ahead of the filter (``lookahead``;
    None: twice the workers)."""

    particles: int = 1000
    ess_threshold: float = 0.5
    resampler: str = "systematic"
    sweeps: int = 1
    prune_margin: float | None = 30.0
    lookahead: int | None = None

    def __post_init__(self):
        if isinstance(self.particles, bool) or not isinstance(self.particles, int) or self.particles < 1:
            raise SettingsError(f"SMC: particles must be an integer >= 1, got {self.particles!r}")
        if not 0.0 <= self.ess_threshold <= 1.0:
            raise SettingsError(f"SMC: ess_threshold must be in [0, 1], got {self.ess_threshold}")
        if self.resampler not in smc.RESAMPLERS:
            raise SettingsError(f"unknown resampler {self.resampler!r}; choose one of {', '.join(smc.RESAMPLERS)}")
        if isinstance(self.sweeps, bool) or not isinstance(self.sweeps, int) or self.sweeps < 1:
            raise SettingsError(f"SMC: sweeps must be an integer >= 1, got {self.sweeps!r}")
        if self.prune_margin is not None and not self.prune_margin > 0:
            raise SettingsError(f"prune_margin must be > 0 nats (or None: no pruning), got {self.prune_margin}")
        if self.lookahead is not None and self.lookahead < 1:
            raise SettingsError(f"SMC: lookahead must be >= 1 (or None), got {self.lookahead}")


def transitions(frames: Iterable[WorldState], scene: SceneSpec, params: PhysicsParams) -> Iterator[Transition]:
    """Decision transitions from frames (frame k is the state at time (k + 1) / fps; time 0 is the reset)."""
    before = reset(scene, params)
    t = 0
    for k, state in enumerate(frames):
        if (k + 1) % params.frames_per_decision == 0:
            yield Transition(t, before, state)
            before, t = state, t + 1


# Gibbs blocks of the rejuvenation moves: each agent's (goal, strength, alpha) drawn jointly, then both agents'
# goals and alphas jointly (strengths fixed); with latent noise levels a last block draws those jointly. The last block lets a particle go from "i helps j's goal g" to
# "i and j both pursue g" in one move. With the agent blocks alone, SMC (1000 particles) was off the exact
# goal posterior by up to 0.41 and 0.25 on 2 of 30 test stimuli; with it, by at most 0.073 (benchmarks/pruning.py).
AGENT_BLOCKS = ((0, 1, 2), (3, 4, 5))
SOCIAL_BLOCK = (0, 2, 3, 5)
GIBBS_BLOCKS = AGENT_BLOCKS + (SOCIAL_BLOCK,)


def gibbs_blocks(n_noise: int) -> tuple[tuple[int, ...], ...]:
    """GIBBS_BLOCKS, then the noise levels jointly (axes 6 .. 5 + n_noise)."""
    return GIBBS_BLOCKS + ((tuple(range(6, 6 + n_noise)),) if n_noise else ())


DEAD_PENALTY = 1000.0  # nats below the step's best log L_t given to a pruned hypothesis


def masked_step_log_likelihood(step_log_likelihood: jnp.ndarray, alive: jnp.ndarray) -> jnp.ndarray:
    """log L_t(H) with every pruned hypothesis set DEAD_PENALTY nats below the step's best alive one."""
    shape = step_log_likelihood.shape  # as one row: XLA's loops over the grid's short trailing axes are slow
    step_log_likelihood, alive = step_log_likelihood.reshape(-1), jnp.asarray(alive).reshape(-1)
    best = jnp.max(jnp.where(alive, step_log_likelihood, -jnp.inf))
    return jnp.where(alive, step_log_likelihood, best - DEAD_PENALTY).reshape(shape)


def prune(alive: np.ndarray, log_target: np.ndarray, margin: float) -> np.ndarray:
    """The hypotheses still alive after a step: alive before, and within ``margin`` nats of the best."""
    return alive & (log_target >= log_target[alive].max() - margin)


def needed_entries(alive: np.ndarray, own: np.ndarray, helped: np.ndarray, hindered: np.ndarray, alphas,
                   own_weight_when_social: float, n_objectives: int) -> Needed:
    """The table entries that the hypotheses in ``alive`` (G, F, K, G, F, K) read in the GSPI contraction
    (``gspi.agent_action_probs``): agent i's own-goal query when its weight on its own goal is > 0, its
    help (alpha > 0) or hinder (alpha < 0) query of the other's goal, the strength pairs of the physics
    predictions, and the goals whose plan-value changes enter plan selection (only when an alive hypothesis
    mixes an own and a social objective)."""
    alphas = np.asarray(alphas, dtype=float)
    social = alphas != 0
    weight = np.where(social, own_weight_when_social, 1.0)
    G, F = alive.shape[0], alive.shape[1]
    entries = np.zeros((2, F, n_objectives), bool)
    own_goals, other_goals = np.zeros((2, G), bool), np.zeros((2, G), bool)
    per_agent = (alive.any(axis=(4, 5)),  # agent i: (g_i, f_i, alpha_i, g_j)
                 alive.any(axis=(1, 2)).transpose(1, 2, 3, 0))  # agent j: (g_j, f_j, alpha_j, g_i)
    for a, live in enumerate(per_agent):
        pursues_own = live[:, :, weight > 0, :].any(axis=(2, 3))  # (g, f)
        for g in range(G):
            entries[a, :, own[a][g]] |= pursues_own[g]
        for index, levels in ((helped[a], alphas > 0), (hindered[a], alphas < 0)):
            social_use = live[:, :, levels, :].any(axis=(0, 2))  # (f, other's g)
            for g in range(G):
                entries[a, :, index[g]] |= social_use[:, g]
        mixed = social & (weight > 0)
        if mixed.any():
            own_goals[a] = live[:, :, mixed, :].any(axis=(1, 2, 3))
            other_goals[a] = live[:, :, mixed, :].any(axis=(0, 1, 2))
    return Needed(entries, alive.any(axis=(0, 2, 3, 5)), own_goals, other_goals)


class OnlineRun(NamedTuple):
    """SMC through a stimulus (T used decision steps, grid (G, F, K, G, F, K)).

    ``flatland_ppl.results.summary.summarise`` reads the final particles and the online timeline from it;
    ``offline_exact`` gives the exact answer from the same tables and prior.
    """

    prepared: Prepared
    smc: smc.SMCRun  # the particle posterior after every step, and the diagnostics
    tables: Tables  # every step's tables; with pruning only the ``computed`` parts (see ``complete_tables``)
    stimulus: Stimulus  # the frames received, as a stimulus
    log_prior: np.ndarray  # (G, F, K, G, F, K) the model file's prior grid
    times: np.ndarray  # (T,) seconds at the end of each used decision step
    step_seconds: np.ndarray  # (T,) wall time from the step's last frame arriving to its SMC update
    filter_seconds: np.ndarray  # (T,) time of the step's likelihood contraction + SMC update
    wall_seconds: float  # from reading the first frame (after the workers and the filter warmed up) to the end
    computed: tuple[Needed, ...]  # (T,) what each step's tables hold
    alive_fraction: np.ndarray  # (T,) fraction of the grid's hypotheses not pruned when the step was assimilated
    warmup_seconds: float  # starting the workers and compiling the filter, before the first frame was read
    settings: SMCSettings
    predictions: Predictions | None = None  # the predicted next states, when the observer's force scale needs them

    @property
    def complete(self) -> bool:
        """Whether every step's tables are complete (no pruning happened, or ``complete_tables`` ran)."""
        return all(n.is_everything() for n in self.computed)

    @property
    def query_fraction(self) -> np.ndarray:
        """(T,) fraction of each step's planner queries computed online."""
        return np.array([n.fraction() for n in self.computed])


def run_online(scene: SceneSpec, params: PhysicsParams, frames: Iterable[WorldState],
               model: ModelFile | str | Path | None = None, *, rng_key: jax.Array,
               observer: Observer | dict | None = None, budget: SearchBudget = SearchBudget(),
               execution: Execution = Execution(), settings: SMCSettings = SMCSettings(),
               on_step: Callable[[int, float, np.ndarray, smc.SMCInfo], None] | None = None,
               ground_truth: dict | None = None) -> OnlineRun:
    """SMC over the frames as they arrive. ``on_step(t, seconds, label_probs (m, 12), info)`` is called after
    each assimilated step (for progress display or a live plot). The pruning margin and the workers'
    lookahead (``settings``) are described in the module docstring; at the end the complete tables are saved
    in ``execution.cache_dir`` (where ``--method enum`` finds them)."""
    prepared = prepare(scene, model, observer=observer, budget=budget)
    mf, observer = prepared.model, prepared.observer
    if mf.continuous:
        raise SettingsError(f"{mf.path}: online SMC reads grid model files (STRENGTHS); continuous strengths "
                            "are sampled by flatland_ppl.gspi.continuous")
    agents = scene.agent_indices
    log_prior = prior_grid(prepared)
    # with MASS_FACTORS the masses are summed out exactly (Rao-Blackwellised): the particles hold (H, noise
    # levels), and the filter keeps the steps' summed log-likelihood at the tables' strength levels, whose mass
    # mixture (contraction.mass_marginal_grid) is the target's likelihood; a step's increment is its change
    shifts = mf.mass_shifts if mf.mass_factors else ()
    alphas = mf.alphas
    types = prepared.goal_types
    objective_index = objective_indices(scene, objective_lists(scene, types), types)
    n_objectives = max(len(o) for o in objective_lists(scene, types))
    own, helped, hindered = (jnp.asarray(a) for a in objective_index)
    stride = budget.stride
    table_settings = prepared.tables
    prune_margin = settings.prune_margin

    noise_grids, state_dims = prepared.noise_grids, prepared.state_dims
    velocity_weight = table_settings.velocity_weight
    blocks = gibbs_blocks(len(noise_grids))

    def needed(alive):
        if shifts:  # an alive H reads its cells at every pair of mass factors
            n = len(shifts)
            core = mass_read_cells(np.broadcast_to(alive[..., None, None], alive.shape + (n, n)), shifts)
        else:
            core = alive.any(axis=tuple(range(6, alive.ndim))) if alive.ndim > 6 else alive
        return needed_entries(core, *objective_index, alphas, observer.own_weight_when_social, n_objectives)

    with jax.enable_x64(True):
        @jax.jit
        def contract(tables, alive, summed, marginal):
            """(the step's masked log-likelihood increment, the steps' summed log-likelihood, its mass mixture)."""
            step = noisy_step_log_likelihoods(tables, alphas, observer, noise_grids, state_dims=state_dims,
                                              velocity_weight=velocity_weight)[0]
            if not shifts:
                return masked_step_log_likelihood(step, alive), summed, marginal
            summed = summed + step.reshape(-1)  # summed and marginal as rows: see masked_step_log_likelihood
            mixed = mass_marginal_grid(summed.reshape(step.shape), shifts, mf.mass_prior).reshape(-1)
            increment = jnp.where(jnp.isneginf(marginal), 0.0, mixed - marginal)  # ruled out before: stays so
            return masked_step_log_likelihood(increment.reshape(step.shape), alive), summed, mixed

        workers = max(1, execution.workers or os.cpu_count() or 1)
        lookahead = max(1, settings.lookahead or 2 * workers)
        alive = np.isfinite(log_prior)  # hypotheses the prior rules out are never computed
        pruning = prune_margin is not None
        latest = {"needed": needed(alive) if pruning else None}
        slots = threading.Semaphore(lookahead)  # steps handed to the workers and not yet assimilated
        stopping = threading.Event()
        received: list[WorldState] = []
        arrived: dict[int, float] = {}

        def jobs():
            for tr in transitions(_recording(frames, received), scene, params):
                arrived[tr.step] = time.perf_counter()
                if tr.step % stride == 0:
                    while not slots.acquire(timeout=0.1):
                        if stopping.is_set():
                            return
                    yield scene, params, tr, table_settings, latest["needed"]

        step_kw = dict(ess_threshold=settings.ess_threshold, resampler=settings.resampler, n_sweeps=settings.sweeps,
                       blocks=blocks)
        key, init_key = jax.random.split(rng_key)
        state = smc.init(init_key, log_prior, settings.particles)
        results, step_seconds, filter_seconds, alive_fraction = [], [], [], []
        out = {k: [] for k in ("posteriors", "log_evidence", "ess", "resampled", "move_rate")}
        pool = get_context("spawn").Pool(workers) if workers > 1 else None
        warming = time.perf_counter()
        try:
            # warm up before the first frame is read: the workers import the planner, and the filter compiles
            if pool is not None:
                pool.map(_ready, range(workers))
            G, F = log_prior.shape[:2]
            dummy = {"distance": jnp.zeros((1, N_ACTIONS, N_ACTIONS, F, F)),
                     "action_values": jnp.zeros((2, 1, F, n_objectives, N_ACTIONS)),
                     "delta_own": jnp.zeros((2, 1, F, n_objectives, G)),
                     "delta_other": jnp.zeros((2, 1, F, n_objectives, G)),
                     "own_objective": own, "help_objective": helped, "hinder_objective": hindered}
            if table_settings.keep_predictions:
                n, m = len(scene.entities), len(agents)
                dummy.update(prediction_arrays((np.zeros((N_ACTIONS, N_ACTIONS, F, F, n, 2)),
                                                np.zeros((N_ACTIONS, N_ACTIONS, F, F, n, 2)),
                                                np.zeros((N_ACTIONS, N_ACTIONS, F, F, m), np.int64),
                                                np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(m, np.int64))))
            summed = marginal = jnp.zeros(log_prior.size, dtype=jnp.float64)  # no step yet: log 1
            warm, _ = smc.step(jax.random.PRNGKey(0), state, contract(dummy, jnp.asarray(alive), summed, marginal)[0],
                               **step_kw)
            jax.block_until_ready(smc.particle_posterior(warm))
            alive_device = jnp.asarray(alive)
            started = time.perf_counter()  # the wall time counts from the first frame read
            stream = pool.imap(transition_tables, jobs()) if pool else map(transition_tables, jobs())
            for r in stream:
                t0 = time.perf_counter()
                results.append(r)
                tables = {"distance": r[1][None], "action_values": r[2][:, None], "delta_own": r[3][:, None],
                          "delta_other": r[4][:, None], "own_objective": own, "help_objective": helped,
                          "hinder_objective": hindered}
                if r[6] is not None:
                    tables.update(prediction_arrays(r[6]))
                key, sub = jax.random.split(key)
                alive_fraction.append(float(alive.mean()))
                increment, summed, marginal = contract(tables, alive_device, summed, marginal)
                state, info = smc.step(sub, state, increment, **step_kw)
                if pruning:
                    alive = prune(alive, np.asarray(state.log_target), prune_margin)
                    alive_device = jnp.asarray(alive)
                    latest["needed"] = needed(alive)
                slots.release()
                post = smc.particle_posterior(state)
                for name, value in (("posteriors", post), ("log_evidence", state.log_evidence), ("ess", info.ess),
                                    ("resampled", info.resampled), ("move_rate", info.move_rate)):
                    out[name].append(value)
                jax.block_until_ready(post)
                done = time.perf_counter()
                filter_seconds.append(done - t0)
                step_seconds.append(done - arrived[r[0]])
                if on_step is not None:  # the display's work is not the filter's
                    on_step(int(r[0]), (r[0] + 1) * params.decision_seconds,
                            label_probs(np.asarray(post), alphas)[0], info)
        finally:
            stopping.set()
            if pool is not None:
                pool.terminate()
        if not results:
            raise SettingsError("the stimulus ended before its first decision step")
        run = smc.SMCRun(*(jnp.stack(out[k]) for k in ("posteriors", "log_evidence", "ess", "resampled",
                                                         "move_rate")), final=state)
    tables = stack_step_tables(results, scene, types)
    stim = Stimulus(scene=scene, params=params, frames=Frames(*(np.stack([getattr(s, f) for s in received])
                                                                for f in Frames._fields)),
                    actions=np.zeros((len(received) // params.frames_per_decision, len(agents)), dtype=np.int64),
                    ground_truth=ground_truth, metadata={"name": "online", "created_by": "flatland infer --method smc"})
    result = OnlineRun(prepared, run, tables, stim, log_prior, (tables.steps + 1) * params.decision_seconds,
                       np.array(step_seconds), np.array(filter_seconds), time.perf_counter() - started,
                       tuple(r[7] for r in results), np.array(alive_fraction), started - warming, settings,
                       stack_predictions(results))
    if result.complete:
        _save(result, execution.cache_dir)
    return result


def prediction_arrays(step_predictions: tuple) -> dict:
    """One step's predicted next states (as ``_step_tables`` returns them) as contraction inputs of one step."""
    return {f"prediction_{k}": jnp.asarray(v)[None] for k, v in zip(Predictions._fields, step_predictions)}


def _ready(_) -> bool:
    """A worker's warm-up task (unpickling it imports the planner)."""
    return True


def _save(result: OnlineRun, cache_dir: Path | None) -> None:
    """The complete tables into the cache ``--method enum`` reads (when the stimulus ended on a decision step)."""
    stim = result.stimulus
    if cache_dir is not None and stim.n_frames % stim.params.frames_per_decision == 0:
        save_tables(Path(cache_dir) / f"tables_{tables_key(stim, result.prepared.tables)}.npz", result.tables,
                    result.predictions)


def complete_tables(result: OnlineRun, execution: Execution = Execution(progress=False)) -> OnlineRun:
    """``result`` with the table entries that pruning skipped computed (on ``execution.workers`` processes),
    bit-identical to computing the tables offline; saved in ``execution.cache_dir`` when given."""
    if result.complete:
        return result
    stim, settings = result.stimulus, result.prepared.tables
    steps = [k for k, n in enumerate(result.computed) if not n.is_everything()]
    jobs = [(stim, int(result.tables.steps[k]), settings, result.computed[k].complement()) for k in steps]
    rest = run_step_jobs(jobs, workers=execution.workers, desc="tables skipped online", progress=execution.progress)
    t, pred = result.tables, result.predictions
    parts = []
    for k, step in enumerate(t.steps):
        step_pred = None if pred is None else tuple(field[k] for field in pred)
        partial = (int(step), t.distance[k], t.action_values[:, k], t.delta_own[:, k], t.delta_other[:, k],
                   tuple(t.seconds[k]), step_pred, result.computed[k])
        parts.append(complete_step_tables(partial, rest[int(step)]) if int(step) in rest else partial)
    full = stack_step_tables(parts, stim.scene, settings.goal_types)
    completed = result._replace(tables=full, computed=tuple(p[7] for p in parts), predictions=stack_predictions(parts))
    _save(completed, execution.cache_dir)
    return completed


def offline_exact(result: OnlineRun, execution: Execution = Execution(progress=False)
                  ) -> tuple[ExactRun, np.ndarray]:
    """The exact (enumeration) answer from the same tables and prior, the reference the online SMC
    approximates, and the exact running log evidence log p(x_{1:t}) (T,). Tables that pruning left incomplete
    are completed first (``complete_tables``; pass the completed result in to avoid computing them twice)."""
    result = complete_tables(result, execution)
    prepared, log_prior = result.prepared, result.log_prior
    arrays = dict(result.tables._asdict())
    if result.predictions is not None:
        arrays.update({f"prediction_{k}": v for k, v in result.predictions._asdict().items()})
    with jax.enable_x64(True):
        step_ll = np.asarray(noisy_step_log_likelihoods(
            {k: jnp.asarray(v) for k, v in arrays.items()}, prepared.model.alphas, prepared.observer,
            prepared.noise_grids, state_dims=prepared.state_dims, velocity_weight=prepared.tables.velocity_weight))
    masses = (prepared.model.mass_shifts, prepared.model.mass_prior) if prepared.model.mass_factors else None
    if masses:  # log p(x_1..t) = log sum_H p(H) sum_m p(m) L_1..t(H at m's levels)
        cumulative = np.cumsum(step_ll, axis=0)
        running = np.array([np.logaddexp.reduce((log_prior + mass_marginal_grid(c, *masses)).ravel())
                            for c in cumulative])
        joint = log_prior + mass_marginal_grid(cumulative[-1], *masses)
    else:
        running = np.logaddexp.reduce((log_prior[None] + np.cumsum(step_ll, axis=0)).reshape(len(step_ll), -1),
                                      axis=1)
        joint = log_prior + step_ll.sum(axis=0)
    log_ev = float(np.logaddexp.reduce(joint.ravel()))
    enumeration = EnumerationResult(tuple(prepared.site_names), tuple(np.arange(k) for k in joint.shape), joint,
                                    log_ev, np.exp(joint - log_ev))
    return ExactRun(prepared, enumeration, joint, step_ll, result.times, result.tables), running


def _recording(frames: Iterable[WorldState], into: list) -> Iterator[WorldState]:
    for state in frames:
        into.append(state)
        yield state


def stimulus_frames(stim: Stimulus) -> Iterator[WorldState]:
    """The frames of a stimulus file, one at a time (as a live source would deliver them)."""
    for k in range(stim.n_frames):
        yield stim.frames.state(k)


__all__ = ["DEAD_PENALTY", "GIBBS_BLOCKS", "OnlineRun", "SMCSettings", "Transition", "complete_tables",
           "masked_step_log_likelihood", "needed_entries", "offline_exact", "prune", "run_online", "stimulus_frames",
           "transitions"]
