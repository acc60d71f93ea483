"""Online GSPI: SMC that consumes a stimulus decision step by decision step, as its frames arrive.

Sources of frames: a stimulus file, a stream file that is still being written (``physics.stream``), or any
iterator of :class:`physics.WorldState` frames. Every ``frames_per_decision`` frames close a decision step
t: s^t -> s^{t+1}; its likelihood tables (physics predictions and planner queries, ``likelihood._step_tables``)
are computed in a pool of worker processes that runs ahead of the filter while frames keep coming, and the
step's log L_t(H) over the grid (``gspi.step_log_likelihoods``) is assimilated by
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
full tables: ``complete_tables`` computes what was skipped (``offline_summary`` calls it), and the completed
tables are bit-identical to ``--method enum``'s.
"""

from __future__ import annotations

import os
import threading
import time
from multiprocessing import get_context
from pathlib import Path
from typing import Callable, Iterable, Iterator, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from physics import N_ACTIONS, Frames, PhysicsParams, SceneSpec, WorldState, reset
from physics.stimulus import Stimulus

from .goals import goal_labels, personal_goals
from .gspi import GSPILikelihood, step_log_likelihoods
from .inference import smc
from .inference.enumerate import ModelError
from .inference.importance import NullLikelihood
from .likelihood import (Needed, TableSettings, Tables, Transition, _objective_indices, complete_step_tables,
                         objective_lists, run_step_jobs, save_tables, stack_step_tables, tables_key,
                         transition_tables)
from .model_file import ModelFile, load_model_file
from .posterior import GSPISummary, label_probs, summarise, summarise_posterior


def transitions(frames: Iterable[WorldState], scene: SceneSpec, params: PhysicsParams) -> Iterator[Transition]:
    """Decision transitions from frames (frame k is the state at time (k + 1) / fps; time 0 is the reset)."""
    before = reset(scene, params)
    t = 0
    for k, state in enumerate(frames):
        if (k + 1) % params.frames_per_decision == 0:
            yield Transition(t, before, state)
            before, t = state, t + 1


# Gibbs blocks of the rejuvenation moves: each agent's (goal, strength, alpha) drawn jointly, then both agents'
# goals and alphas jointly (strengths fixed). The last block lets a particle go from "i helps j's goal g" to
# "i and j both pursue g" in one move. With the agent blocks alone, SMC (1000 particles) was off the exact
# goal posterior by up to 0.41 and 0.25 on 2 of 30 test stimuli; with it, by at most 0.073 (benchmarks/pruning.py).
AGENT_BLOCKS = ((0, 1, 2), (3, 4, 5))
SOCIAL_BLOCK = (0, 2, 3, 5)
GIBBS_BLOCKS = AGENT_BLOCKS + (SOCIAL_BLOCK,)


def prior_grid(mf: ModelFile, scene: SceneSpec) -> np.ndarray:
    """log p(H) over (g_i, f_i, alpha_i, g_j, f_j, alpha_j) as the model file declares it."""
    from .infer import enumerate_checked

    agents = scene.agent_indices
    names = [scene.entities[a].name for a in agents]
    personal = [[g.label(scene, a) for g in personal_goals(scene, a)] for a in agents]
    lik = NullLikelihood(GSPILikelihood(None, n_goals=len(personal[0]), strengths=mf.strengths, alphas=mf.alphas,
                                        agent_names=names, goal_labels=personal, **mf.policy))
    return enumerate_checked(mf, lik, names, personal)[1]


DEAD_PENALTY = 1000.0  # nats below the step's best log L_t given to a pruned hypothesis


def masked_step_log_likelihood(step_log_likelihood: jnp.ndarray, alive: jnp.ndarray) -> jnp.ndarray:
    """log L_t(H) with every pruned hypothesis set DEAD_PENALTY nats below the step's best alive one."""
    best = jnp.max(jnp.where(alive, step_log_likelihood, -jnp.inf))
    return jnp.where(alive, step_log_likelihood, best - DEAD_PENALTY)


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


class OnlineResult(NamedTuple):
    """SMC through a stimulus (T used decision steps, grid (G, F, K, G, F, K))."""

    summary: GSPISummary  # from the final particle posterior; timeline = the online (SMC) posterior
    run: smc.SMCRun
    tables: Tables  # every step's tables; with pruning only the ``computed`` parts (see ``complete_tables``)
    stimulus: Stimulus  # the frames received, as a stimulus
    log_prior: np.ndarray  # (G, F, K, G, F, K) the model file's prior grid
    step_seconds: np.ndarray  # (T,) wall time from the step's last frame arriving to its SMC update
    filter_seconds: np.ndarray  # (T,) time of the step's likelihood contraction + SMC update
    wall_seconds: float  # from reading the first frame (after the workers and the filter warmed up) to the end
    settings: TableSettings
    computed: tuple[Needed, ...]  # (T,) what each step's tables hold
    alive_fraction: np.ndarray  # (T,) fraction of the grid's hypotheses not pruned when the step was assimilated
    warmup_seconds: float  # starting the workers and compiling the filter, before the first frame was read

    @property
    def complete(self) -> bool:
        """Whether every step's tables are complete (no pruning happened, or ``complete_tables`` ran)."""
        return all(n.is_everything() for n in self.computed)

    @property
    def query_fraction(self) -> np.ndarray:
        """(T,) fraction of each step's planner queries computed online."""
        return np.array([n.fraction() for n in self.computed])


def run_online(scene: SceneSpec, params: PhysicsParams, frames: Iterable[WorldState], *, model=None,
               rng_key: jax.Array, n_particles: int = 1000, ess_threshold: float = 0.5, resampler: str = "systematic",
               n_sweeps: int = 1, beta: float = 20.0, stride: int = 1, simulations: int = 48, depth: int = 4,
               workers: int | None = None, seed: int = 0, cache_dir: Path | None = None,
               prune_margin: float | None = 30.0, lookahead: int | None = None,
               on_step: Callable[[int, float, np.ndarray, smc.SMCInfo], None] | None = None,
               ground_truth: dict | None = None) -> OnlineResult:
    """SMC over the frames as they arrive. ``on_step(t, seconds, label_probs (m, 12), info)`` is called after
    each assimilated step (for progress display or a live plot). ``prune_margin`` (nats; None: never prune)
    and ``lookahead`` (steps the workers may run ahead of the filter; default twice the workers) are
    described in the module docstring."""
    mf = model if isinstance(model, ModelFile) else load_model_file(model)
    agents = scene.agent_indices
    if len(agents) != 2:
        raise ModelError(f"GSPI needs exactly 2 agents; the scene has {len(agents)}")
    if resampler not in smc.RESAMPLERS:
        raise ValueError(f"unknown resampler {resampler!r}; choose one of {', '.join(smc.RESAMPLERS)}")
    if prune_margin is not None and not prune_margin > 0:
        raise ValueError(f"prune_margin must be > 0 nats (or None: no pruning), got {prune_margin}")
    log_prior = prior_grid(mf, scene)
    settings = TableSettings(strengths=mf.strengths, stride=stride, n_simulations=simulations, max_depth=depth,
                             seed=seed)
    policy = dict(mf.policy, beta=beta)
    alphas = mf.alphas
    objective_index = _objective_indices(scene, objective_lists(scene))
    n_objectives = max(len(o) for o in objective_lists(scene))
    own, helped, hindered = (jnp.asarray(a) for a in objective_index)

    @jax.jit
    def contract(tables, alive):
        return masked_step_log_likelihood(step_log_likelihoods(tables, alphas, **policy)[0], alive)

    workers = max(1, workers or os.cpu_count() or 1)
    lookahead = max(1, lookahead or 2 * workers)
    alive = np.isfinite(log_prior)  # hypotheses the prior rules out are never computed
    pruning = prune_margin is not None
    latest = {"needed": needed_entries(alive, *objective_index, alphas, mf.own_weight_when_social, n_objectives)
              if pruning else None}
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
                yield scene, params, tr, settings, latest["needed"]

    key, init_key = jax.random.split(rng_key)
    state = smc.init(init_key, log_prior, n_particles)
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
        jax.block_until_ready(smc.step(jax.random.PRNGKey(0), state, contract(dummy, jnp.asarray(alive)),
                                       ess_threshold=ess_threshold, resampler=resampler, n_sweeps=n_sweeps,
                                       blocks=GIBBS_BLOCKS))
        started = time.perf_counter()  # the wall time counts from the first frame read
        stream = pool.imap(transition_tables, jobs()) if pool else map(transition_tables, jobs())
        for r in stream:
            t0 = time.perf_counter()
            results.append(r)
            tables = {"distance": r[1][None], "action_values": r[2][:, None], "delta_own": r[3][:, None],
                      "delta_other": r[4][:, None], "own_objective": own, "help_objective": helped,
                      "hinder_objective": hindered}
            key, sub = jax.random.split(key)
            alive_fraction.append(float(alive.mean()))
            state, info = smc.step(sub, state, contract(tables, jnp.asarray(alive)), ess_threshold=ess_threshold,
                                   resampler=resampler, n_sweeps=n_sweeps, blocks=GIBBS_BLOCKS)
            if pruning:
                alive = prune(alive, np.asarray(state.log_target), prune_margin)
                latest["needed"] = needed_entries(alive, *objective_index, alphas, mf.own_weight_when_social,
                                                  n_objectives)
            slots.release()
            post = smc.particle_posterior(state)
            for name, value in (("posteriors", post), ("log_evidence", state.log_evidence), ("ess", info.ess),
                                ("resampled", info.resampled), ("move_rate", info.move_rate)):
                out[name].append(value)
            post = np.asarray(post)
            done = time.perf_counter()
            filter_seconds.append(done - t0)
            step_seconds.append(done - arrived[r[0]])
            if on_step is not None:
                on_step(int(r[0]), (r[0] + 1) * params.decision_seconds, label_probs(post, alphas)[0], info)
    finally:
        stopping.set()
        if pool is not None:
            pool.terminate()
    if not results:
        raise ValueError("the stimulus ended before its first decision step")
    run = smc.SMCRun(*(jnp.stack(out[k]) for k in ("posteriors", "log_evidence", "ess", "resampled", "move_rate")),
                     final=state)
    tables = stack_step_tables(results, scene)
    stim = Stimulus(scene=scene, params=params, frames=Frames(*(np.stack([getattr(s, f) for s in received])
                                                                for f in Frames._fields)),
                    actions=np.zeros((len(received) // params.frames_per_decision, len(agents)), dtype=np.int64),
                    ground_truth=ground_truth, metadata={"name": "online", "created_by": "flatland infer --method smc"})
    posts = np.asarray(run.posteriors)
    names = [scene.entities[a].name for a in agents]
    summary = summarise_posterior(posts[-1], log_evidence=float(run.log_evidence[-1]),
                                  timeline_probs=np.array([label_probs(p, alphas)[0] for p in posts]),
                                  strengths=mf.strengths, alphas=alphas, agent_names=names,
                                  goal_labels=[goal_labels(scene, a) for a in agents],
                                  times=(tables.steps + 1) * params.decision_seconds)
    result = OnlineResult(summary, run, tables, stim, log_prior, np.array(step_seconds), np.array(filter_seconds),
                          time.perf_counter() - started, settings, tuple(r[7] for r in results),
                          np.array(alive_fraction), started - warming)
    if result.complete:
        _save(result, cache_dir)
    return result


def _ready(_) -> bool:
    """A worker's warm-up task (unpickling it imports the planner)."""
    return True


def _save(result: OnlineResult, cache_dir: Path | None) -> None:
    """The complete tables into the cache ``--method enum`` reads (when the stimulus ended on a decision step)."""
    stim = result.stimulus
    if cache_dir is not None and stim.n_frames % stim.params.frames_per_decision == 0:
        save_tables(Path(cache_dir) / f"tables_{tables_key(stim, result.settings)}.npz", result.tables)


def complete_tables(result: OnlineResult, *, workers: int | None = None, cache_dir: Path | None = None,
                    progress: bool = False) -> OnlineResult:
    """``result`` with the table entries that pruning skipped computed (on ``workers`` processes), bit-identical
    to computing the tables offline; saved in the cache under ``cache_dir`` when given."""
    if result.complete:
        return result
    stim, settings = result.stimulus, result.settings
    steps = [k for k, n in enumerate(result.computed) if not n.is_everything()]
    jobs = [(stim, int(result.tables.steps[k]), settings, result.computed[k].complement()) for k in steps]
    rest = run_step_jobs(jobs, workers=workers, desc="tables skipped online", progress=progress)
    t = result.tables
    parts = []
    for k, step in enumerate(t.steps):
        partial = (int(step), t.distance[k], t.action_values[:, k], t.delta_own[:, k], t.delta_other[:, k],
                   tuple(t.seconds[k]), None, result.computed[k])
        parts.append(complete_step_tables(partial, rest[int(step)]) if int(step) in rest else partial)
    full = stack_step_tables(parts, stim.scene)
    completed = result._replace(tables=full, computed=tuple(p[7] for p in parts))
    _save(completed, cache_dir)
    return completed


def offline_summary(result: OnlineResult, mf: ModelFile, *, beta: float = 20.0, workers: int | None = None,
                    cache_dir: Path | None = None) -> tuple[GSPISummary, np.ndarray]:
    """The exact (enumeration) answer from the same tables and prior, the reference the online SMC
    approximates, and the exact running log evidence log p(x_{1:t}) (T,). ``mf`` is the model file of the run.
    Tables that pruning left incomplete are completed first (``complete_tables``, on ``workers`` processes;
    pass the completed result in to avoid computing them twice)."""
    result = complete_tables(result, workers=workers, cache_dir=cache_dir)
    scene = result.stimulus.scene
    agents = scene.agent_indices
    log_prior = result.log_prior
    step_ll = np.asarray(step_log_likelihoods({k: jnp.asarray(v) for k, v in result.tables._asdict().items()},
                                              mf.alphas, **dict(mf.policy, beta=beta)))
    running = np.logaddexp.reduce((log_prior[None] + np.cumsum(step_ll, axis=0)).reshape(len(step_ll), -1), axis=1)
    return summarise(log_prior + step_ll.sum(axis=0), step_ll, strengths=mf.strengths, alphas=mf.alphas,
                     agent_names=[scene.entities[a].name for a in agents],
                     goal_labels=[goal_labels(scene, a) for a in agents],
                     times=(result.tables.steps + 1) * result.stimulus.params.decision_seconds), running


def _recording(frames: Iterable[WorldState], into: list) -> Iterator[WorldState]:
    for state in frames:
        into.append(state)
        yield state


def stimulus_frames(stim: Stimulus) -> Iterator[WorldState]:
    """The frames of a stimulus file, one at a time (as a live source would deliver them)."""
    for k in range(stim.n_frames):
        yield stim.frames.state(k)


__all__ = ["Transition", "transitions", "prior_grid", "run_online", "offline_summary", "OnlineResult",
           "complete_tables", "needed_entries", "GIBBS_BLOCKS", "masked_step_log_likelihood", "prune", "DEAD_PENALTY",
           "stimulus_frames"]
