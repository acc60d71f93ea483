"""The GSPI likelihood (the paper's Eq. 5), made affordable by tables computed once per stimulus.

At decision step t, with observed states s^t -> s^{t+1} and hypothesis H = (g_i, f_i, alpha_i, g_j, f_j, alpha_j):

    L_t(H) = sum_{a_i, a_j} K_t(a_i, a_j; f_i, f_j) A_i^t(a_i; f_i, g_i, alpha_i, g_j) A_j^t(a_j; f_j, g_j, alpha_j, g_i)
    K_t    = exp(-beta * d(s^{t+1}, s_hat^{t+1}(s^t, a_i, a_j; f_i, f_j)))     one physics step from the observed state
    A_i^t  = sum_o pi^a(a_i | s^t, f_i, o) pi^o(o | s^t, f_i, g_i, g_j, alpha_i)  Eq. 3

The costly pieces depend on few variables and are computed on the host (pymunk + the planner), in parallel
over decision steps: the physics ``distance`` (T, 12, 12, F, F) and, per agent, the motion planner's action
action values and plan values for every *objective* (a goal of either agent, pursued or hindered; helping
j's goal "ball -> blue" is the same query as having it oneself) and strength. Every hypothesis is then a
tensor contraction (``flatland_ppl.gspi.contraction``), never a planner run.

d(s, s') = ||positions - positions'|| + velocity_weight ||velocities - velocities'|| + (number of differing
attachments): the decision-boundary state is exact (physics/world.py), so the true actions and strengths
predict the observed next state exactly and beta only sets how sharply the rest are ruled out.

With ``TableSettings(keep_predictions=True)`` the predicted next states themselves are kept as well
(``Predictions``, from ``compute_tables_with_predictions``): continuous strengths interpolate them between
the levels of a strength lattice (``flatland_ppl.gspi.continuous``).
"""

from __future__ import annotations

import hashlib
import json
import math
import threading
import time
import warnings
from dataclasses import dataclass, replace
from pathlib import Path
from typing import NamedTuple, Sequence

import numpy as np

from flatland_ppl.agents.goals import PAPER_GOAL_TYPES, check_goal_types, personal_goals
from flatland_ppl.agents.planner.compiled import PotentialValues
from flatland_ppl.agents.planner.hierarchical import PlannerConfig
from flatland_ppl.agents.planner.mcts import MCTSConfig, TransitionCache, distinct_actions, search
from flatland_ppl.agents.planner.potentials import Objective, Potential
from flatland_ppl.errors import ModelError, SettingsError
from flatland_ppl.gspi.seeding import SeededGenerators, pcg64_states
from flatland_ppl.parallel import settle_worker_heap
from flatland_ppl.physics import N_ACTIONS, SceneSpec, Simulator, WorldState
from flatland_ppl.physics.files import source_fingerprint
from flatland_ppl.physics.stimulus import Stimulus
from flatland_ppl.settings import Execution, SearchBudget


@dataclass(frozen=True)
class TableSettings:
    """What the tables depend on besides the stimulus (part of the cache key): the strength levels, the
    planner's search budget, the weight of velocities in the state distance, whether the predicted next
    states are kept too (continuous strengths), and the goal types of the hypothesis space."""

    strengths: tuple[float, ...] = (20.0, 30.0, 45.0)
    budget: SearchBudget = SearchBudget()
    velocity_weight: float = 0.1
    keep_predictions: bool = False  # also keep the predicted next states (``Predictions``); off: as before
    goal_types: tuple[str, ...] = PAPER_GOAL_TYPES  # whose instances are each agent's personal goals

    def __post_init__(self):
        if not self.strengths or any(not f > 0 for f in self.strengths):
            raise SettingsError(f"strength grid must be non-empty and positive, got {self.strengths}")
        object.__setattr__(self, "strengths", tuple(float(f) for f in self.strengths))
        object.__setattr__(self, "goal_types", check_goal_types(self.goal_types))

    @property
    def stride(self) -> int:
        return self.budget.stride

    @property
    def seed(self) -> int:
        return self.budget.seed

    def planner(self) -> PlannerConfig:
        return PlannerConfig(mcts=MCTSConfig(simulations=self.budget.simulations, depth=self.budget.depth))

    def cache_fields(self) -> dict:
        """The settings as the cache key has always spelled them (so caches written before stay valid)."""
        fields = {"strengths": list(self.strengths), "velocity_weight": self.velocity_weight,
                  "stride": self.budget.stride, "n_simulations": self.budget.simulations,
                  "max_depth": self.budget.depth, "seed": self.budget.seed}
        if self.keep_predictions:  # left out when off: the keys of caches written before the option existed
            fields["keep_predictions"] = True
        if self.goal_types != PAPER_GOAL_TYPES:  # likewise
            fields["goal_types"] = list(self.goal_types)
        return fields


DEFAULT_LATTICE_LEVELS = 7


def strength_lattice(strength_range: Sequence[float], levels: int = DEFAULT_LATTICE_LEVELS) -> tuple[float, ...]:
    """``levels`` forces, geometric from lo to hi (both exactly included): the strengths of the tables of a
    continuous-strength model file (``flatland_ppl.gspi.continuous``)."""
    lo, hi = map(float, strength_range)
    if levels < 2:
        raise SettingsError(f"a strength lattice needs at least 2 levels, got {levels}")
    if not 0 < lo < hi:
        raise SettingsError(f"strength range needs 0 < lo < hi, got {strength_range}")
    return tuple(float(f) for f in np.geomspace(lo, hi, levels))


class Tables(NamedTuple):
    """Host-side likelihood tables of one stimulus (T decision steps, F strengths, O objectives, G goals).

    Agent axis m = 2 (agent i = slot 0, j = slot 1); for agent i, "own" goals are its personal goals and
    "other" goals are j's personal goals, in ``personal_goals`` order.
    """

    distance: np.ndarray  # (T, 12, 12, F, F) d(observed s^{t+1}, predicted); log K_t = -beta * distance
    action_values: np.ndarray  # (m, T, F, O, 12) the motion planner's Q(s^t, a) for objective o (pi^a = softmax)
    delta_own: np.ndarray  # (m, T, F, O, G) change of R(s, g) for the agent's own goal g along o's best plan
    delta_other: np.ndarray  # (m, T, F, O, G) change of R(s, g_j) for the other agent's goal g_j along it
    own_objective: np.ndarray  # (m, G) objective index of pursuing own goal g
    help_objective: np.ndarray  # (m, G) objective index of helping the other's goal g
    hinder_objective: np.ndarray  # (m, G) objective index of hindering the other's goal g
    steps: np.ndarray  # (T,) decision indices used
    seconds: np.ndarray  # (T, 2) host seconds per step: physics predictions, planner queries


class Predictions(NamedTuple):
    """The predicted next states behind ``Tables.distance`` (n entities, m = 2 agents), and the observed ones."""

    positions: np.ndarray  # (T, 12, 12, F, F, n, 2) s_hat^{t+1} positions for (a_i, a_j, f_i, f_j)
    velocities: np.ndarray  # (T, 12, 12, F, F, n, 2)
    attached: np.ndarray  # (T, 12, 12, F, F, m) int64
    observed_positions: np.ndarray  # (T, n, 2) s^{t+1}
    observed_velocities: np.ndarray  # (T, n, 2)
    observed_attached: np.ndarray  # (T, m) int64


class Needed(NamedTuple):
    """Which parts of one step's tables to compute (F strengths, O objectives, G goals per agent); the rest are
    left as ``Needed.FILL`` values (distance inf, action values and plan-value changes 0). Online SMC with
    pruning (``flatland_ppl.gspi.online``) asks only for what the hypotheses still alive can read."""

    entries: np.ndarray  # (2, F, O) bool: planner queries (agent, strength, objective)
    pairs: np.ndarray  # (F, F) bool: physics predictions for strength pairs (f_i, f_j)
    own_goals: np.ndarray  # (2, G) bool: goals g whose R(s, g) change is recorded along each plan (delta_own)
    other_goals: np.ndarray  # (2, G) bool: the other agent's goals likewise (delta_other)

    @staticmethod
    def everything(n_strengths: int, n_objectives: int, n_goals: int) -> "Needed":
        return Needed(np.ones((2, n_strengths, n_objectives), bool), np.ones((n_strengths, n_strengths), bool),
                      np.ones((2, n_goals), bool), np.ones((2, n_goals), bool))

    def complement(self) -> "Needed":
        """What completes a step computed with ``self``: the missing queries and, for an agent whose plan-value
        changes were recorded for only some goals, all its queries again; always with every goal."""
        partial_goals = ~(self.own_goals.all(axis=1) & self.other_goals.all(axis=1))  # (2,)
        entries = ~self.entries | partial_goals[:, None, None]
        return Needed(entries, ~self.pairs, np.ones_like(self.own_goals), np.ones_like(self.other_goals))

    def is_everything(self) -> bool:
        return bool(self.entries.all() and self.pairs.all() and self.own_goals.all() and self.other_goals.all())

    def fraction(self) -> float:
        """The fraction of the step's planner queries asked for."""
        return float(self.entries.mean())


def objective_lists(scene: SceneSpec, goal_types=PAPER_GOAL_TYPES) -> list[list[Objective]]:
    """Per agent: own goals, then the other's goals helped (deduplicated with own), then hindered."""
    agents = scene.agent_indices
    out = []
    for i, me in enumerate(agents):
        other = agents[1 - i]
        objs = [Objective(g, me) for g in personal_goals(scene, me, goal_types)]
        for g in personal_goals(scene, other, goal_types):
            if all(o.goal != g or o.hinder for o in objs):
                objs.append(Objective(g, other))
        objs += [Objective(g, other, hinder=True) for g in personal_goals(scene, other, goal_types)]
        out.append(objs)
    return out


def objective_indices(scene: SceneSpec, objs: list[list[Objective]], goal_types=PAPER_GOAL_TYPES):
    agents = scene.agent_indices
    own, helped, hindered = [], [], []
    for i, me in enumerate(agents):
        other = agents[1 - i]
        index = {(o.goal, o.hinder): k for k, o in enumerate(objs[i])}
        own.append([index[(g, False)] for g in personal_goals(scene, me, goal_types)])
        helped.append([index[(g, False)] for g in personal_goals(scene, other, goal_types)])
        hindered.append([index[(g, True)] for g in personal_goals(scene, other, goal_types)])
    return np.array(own), np.array(helped), np.array(hindered)


def state_distance(a, b, velocity_weight: float) -> float:
    """|positions| + w |velocities| + attachments that differ: numpy's ``linalg.norm`` as it computes it
    (``sqrt(x.dot(x))`` of the flattened difference), without its per-call overhead."""
    dp = (a.positions - b.positions).ravel()
    dv = (a.velocities - b.velocities).ravel()
    return float(math.sqrt(dp.dot(dp)) + velocity_weight * math.sqrt(dv.dot(dv)) + np.sum(a.attached != b.attached))


def _sequential_norms(x: np.ndarray) -> np.ndarray:
    """The Euclidean norm of each row of ``x`` (k, d), its squares summed left to right: for d <= 14 that is
    bit for bit ``sqrt(row.dot(row))`` as numpy's BLAS computes it one row at a time (above, BLAS sums in SIMD
    blocks and the two differ in the last bits)."""
    total = x[:, 0] * x[:, 0]
    for j in range(1, x.shape[1]):
        total = total + x[:, j] * x[:, j]
    return np.sqrt(total)


def state_distances(predicted, observed, velocity_weight: float) -> np.ndarray:
    """``state_distance`` of each of k predicted states (a ``WorldState`` of stacked arrays) from one observed
    state, in one pass: (k,)."""
    k = len(predicted.positions)
    dp = (predicted.positions - observed.positions).reshape(k, -1)
    dv = (predicted.velocities - observed.velocities).reshape(k, -1)
    differ = np.sum(predicted.attached != observed.attached, axis=1)
    return _sequential_norms(dp) + velocity_weight * _sequential_norms(dv) + differ


def _step_tables(args):
    """All tables of one decision step t (run in a worker process); ``args = (stimulus, t, settings[, needed])``
    with ``needed`` a :class:`Needed` (default: everything). Every entry is computed from its own seed, so an
    entry does not depend on which others were asked for."""
    stim, t, settings = args[:3]
    needed = args[3] if len(args) > 3 else None
    started = time.perf_counter()
    scene = stim.scene
    agents = scene.agent_indices
    s_t, s_next = stim.decision_state(t), stim.decision_state(t + 1)
    sim = Simulator(scene, stim.params)
    F = len(settings.strengths)
    types = settings.goal_types
    objs = objective_lists(scene, types)
    O = max(len(o) for o in objs)
    G = len(personal_goals(scene, agents[0], types))
    if needed is None:
        needed = Needed.everything(F, O, G)
    # physics: one decision step from the observed state for every action pair and strength pair
    sim.restore(s_t)
    reps = [distinct_actions(sim, k) for k in range(2)]
    dist = np.full((N_ACTIONS, N_ACTIONS, F, F), np.inf)
    keep = settings.keep_predictions
    if keep:
        n, m = len(scene.entities), len(agents)
        pred = (np.zeros((N_ACTIONS, N_ACTIONS, F, F, n, 2)), np.zeros((N_ACTIONS, N_ACTIONS, F, F, n, 2)),
                np.full((N_ACTIONS, N_ACTIONS, F, F, m), -1, dtype=np.int64))
    combos = [(x, y, ai, aj) for x in range(F) for y in range(F) if needed.pairs[x, y]
              for ai in reps[0][0] for aj in reps[1][0]]
    strengths = settings.strengths
    predicted = sim.predict(s_t, [(ai, aj) for _, _, ai, aj in combos],
                            [(strengths[x], strengths[y]) for x, y, _, _ in combos]) if combos else None
    if combos:
        # every action pair reads the prediction of its distinct representatives: one index per table entry
        row = {c: k for k, c in enumerate(combos)}
        distances = state_distances(predicted, s_next, settings.velocity_weight)
        for x in range(F):
            for y in range(F):
                if not needed.pairs[x, y]:
                    continue
                index = np.array([[row[x, y, reps[0][1][a], reps[1][1][b]] for b in range(N_ACTIONS)]
                                  for a in range(N_ACTIONS)])
                dist[:, :, x, y] = distances[index]
                if keep:
                    pred[0][:, :, x, y], pred[1][:, :, x, y], pred[2][:, :, x, y] = (
                        predicted.positions[index], predicted.velocities[index], predicted.attached[index])
    physics_seconds = time.perf_counter() - started
    # the planner: every objective of every agent at every strength
    config = settings.planner()
    values = np.zeros((2, F, O, N_ACTIONS))
    d_own = np.zeros((2, F, O, G))
    d_other = np.zeros((2, F, O, G))
    # a potential depends on the state, the actor and the objective, not the strength: build each once (its
    # symbolic plan is most of a query's cost); one agent's own goals are the other's "other" goals, and a
    # hindering objective needs the owner's own potential
    cache: dict = {}

    def potential(actor: int, obj: Objective) -> Potential:
        if (actor, obj) not in cache:
            owner = potential(obj.owner, Objective(obj.goal, obj.owner)) if obj.hinder else None
            cache[actor, obj] = Potential(scene, actor, obj, s_t.positions, s_t.attached, owner_potential=owner)
        return cache[actor, obj]

    entries = [(i, x, k) for i in range(2) for x in range(F) for k in range(len(objs[i])) if needed.entries[i, x, k]]
    seeds = dict(zip(entries, pcg64_states([[settings.seed, t, i, x, k] for i, x, k in entries])))
    generators = SeededGenerators()
    for i, me in enumerate(agents):
        if not needed.entries[i].any():
            continue
        other = agents[1 - i]
        own_goals = [g for g, want in zip(personal_goals(scene, me, types), needed.own_goals[i]) if want]
        oth_goals = [g for g, want in zip(personal_goals(scene, other, types), needed.other_goals[i]) if want]
        own_r = PotentialValues([potential(me, Objective(g, me)) for g in own_goals])
        oth_r = PotentialValues([potential(other, Objective(g, other)) for g in oth_goals])
        r0_own = own_r(s_t.positions, s_t.attached)
        r0_oth = oth_r(s_t.positions, s_t.attached)
        for x, f in enumerate(settings.strengths):
            shared = TransitionCache(s_t, i, f)  # every objective's search explores the same physics
            for k, obj in enumerate(objs[i]):
                if not needed.entries[i, x, k]:
                    continue
                rng = generators.seeded(seeds[i, x, k])  # default_rng(SeedSequence([seed, t, i, x, k])), faster
                res = search(sim, s_t, i, f, potential(me, obj), rng, config=config.mcts, shared=shared)
                q = res.q.copy()
                finite = np.isfinite(q)
                q[~finite] = q[finite].min() - 1.0 if finite.any() else 0.0  # actions the search never tried
                values[i, x, k] = q
                end = res.best_state
                d_own[i, x, k, needed.own_goals[i]] = own_r(end.positions, end.attached) - r0_own
                d_other[i, x, k, needed.other_goals[i]] = oth_r(end.positions, end.attached) - r0_oth
    cache.clear()  # the potentials: ``potential`` refers to itself, so the cache would live on in a cycle
    planner_seconds = time.perf_counter() - started - physics_seconds
    settle_worker_heap()
    observed = (s_next.positions, s_next.velocities, s_next.attached) if keep else None
    return (t, dist, values, d_own, d_other, (physics_seconds, planner_seconds), (pred + observed if keep else None),
            needed)


def complete_step_tables(partial: tuple, rest: tuple) -> tuple:
    """One step's tables from a result computed with some ``Needed`` and the result for its ``complement()``
    (the planner and physics seconds are added): bit-identical to computing everything at once."""
    a, b = partial[7], rest[7]
    if partial[0] != rest[0] or not ((a.entries | b.entries).all() and (a.pairs | b.pairs).all()):
        raise SettingsError(f"the tables of step {rest[0]} do not complete those of step {partial[0]}")
    dist = np.where(a.pairs[None, None], partial[1], rest[1])
    from_rest = b.entries[..., None]  # the rest recomputes, with every goal, whatever it was asked for
    values, d_own, d_other = (np.where(from_rest, rest[k], partial[k]) for k in (2, 3, 4))
    seconds = tuple(x + y for x, y in zip(partial[5], rest[5]))
    predictions = None
    if partial[6] is not None and rest[6] is not None:  # the predicted next states, by strength pair as the distance
        pairs = a.pairs[None, None, :, :]
        predictions = tuple(np.where(pairs.reshape(pairs.shape + (1,) * (p.ndim - 4)), p, r) for p, r in
                            zip(partial[6][:3], rest[6][:3])) + tuple(partial[6][3:])
    return (partial[0], dist, values, d_own, d_other, seconds, predictions,
            Needed.everything(*a.entries.shape[1:], a.own_goals.shape[1]))


def stack_predictions(results: list) -> Predictions | None:
    """The Predictions of several decision steps from ``_step_tables`` results (None when not kept)."""
    if not results or any(r[6] is None for r in results):
        return None
    return Predictions(*(np.stack([r[6][k] for r in results]) for k in range(len(Predictions._fields))))


def stack_step_tables(results: list, scene: SceneSpec, goal_types=PAPER_GOAL_TYPES) -> Tables:
    """The Tables of several decision steps from ``_step_tables`` results, in the given order."""
    own, helped, hindered = objective_indices(scene, objective_lists(scene, goal_types), goal_types)
    return Tables(distance=np.stack([r[1] for r in results]), action_values=np.stack([r[2] for r in results], axis=1),
                  delta_own=np.stack([r[3] for r in results], axis=1),
                  delta_other=np.stack([r[4] for r in results], axis=1), own_objective=own, help_objective=helped,
                  hinder_objective=hindered, steps=np.array([r[0] for r in results]),
                  seconds=np.array([r[5] for r in results]))


class Transition(NamedTuple):
    """One observed decision step t: s^t -> s^{t+1} (what a streaming source delivers)."""

    step: int
    before: WorldState
    after: WorldState


class _TransitionView:
    """What ``_step_tables`` reads of a stimulus, for one transition."""

    def __init__(self, scene: SceneSpec, params, tr: Transition):
        self.scene, self.params, self._states = scene, params, {tr.step: tr.before, tr.step + 1: tr.after}

    def decision_state(self, d: int) -> WorldState:
        return self._states[d]


def transition_tables(args) -> tuple:
    """``_step_tables`` of one transition ``(scene, params, transition, settings[, needed])`` (a worker-process
    job that does not import JAX)."""
    scene, params, tr, settings = args[:4]
    return _step_tables((_TransitionView(scene, params, tr), tr.step, settings, *args[4:]))


# what the tables depend on: the physics, the agents' planner, the table code and its settings
TABLE_CODE = ("physics", "agents", "gspi", "settings.py")


def tables_key(stim: Stimulus, settings: TableSettings) -> str:
    """The cache file's key: the stimulus (frames, scene, physics), the settings and the code that computes the
    tables (``TABLE_CODE``), so another version's tables are never reused."""
    h = hashlib.sha256()
    for arr in stim.frames:
        h.update(np.ascontiguousarray(arr).tobytes())
    h.update(json.dumps({"settings": settings.cache_fields(), "scene": repr(stim.scene), "params": repr(stim.params),
                         "code": source_fingerprint(TABLE_CODE)}, sort_keys=True).encode())
    return h.hexdigest()[:20]


def compute_tables(stim: Stimulus, settings: TableSettings = TableSettings(),
                   execution: Execution = Execution()) -> Tables:
    """The likelihood tables of a two-agent stimulus, on ``execution.workers`` processes, cached on disk
    under ``execution.cache_dir`` when it is given."""
    return _compute(stim, settings, execution)[0]


def compute_tables_with_predictions(stim: Stimulus, settings: TableSettings = TableSettings(),
                                    execution: Execution = Execution()) -> tuple[Tables, Predictions]:
    """``compute_tables`` that also keeps the predicted next states (``settings.keep_predictions`` is set)."""
    if not settings.keep_predictions:
        settings = replace(settings, keep_predictions=True)
    return _compute(stim, settings, execution)


_PREDICTION_PREFIX = "prediction_"


def table_steps(stim: Stimulus, settings: TableSettings) -> list[int]:
    """The decision steps the tables are computed at (every ``settings.stride``-th)."""
    return list(range(0, stim.n_decisions, settings.stride))


def warm_worker(stimulus_path: str) -> None:
    """A warm worker's head start on the tables of the stimulus file at ``stimulus_path``
    (``parallel.WarmStart``): its scene's geometry (the all-pairs distance fields and their C form, cached by the
    scene), which the worker's first step would otherwise build (0.2-0.4 s per worker for the demo, at the start
    of the tables). A file that does not load is left for the command to report."""
    from flatland_ppl.agents.planner.compiled import native, native_geometry
    from flatland_ppl.agents.planner.potentials import geometry
    from flatland_ppl.physics.stimulus import load_stimulus

    geo = geometry(load_stimulus(stimulus_path).scene)
    if native.AVAILABLE:
        native_geometry(geo)


def _compute(stim: Stimulus, settings: TableSettings, execution: Execution, cancel: threading.Event | None = None,
             on_result=None) -> tuple[Tables, Predictions | None]:
    workers, cache_dir, progress = execution.workers, execution.cache_dir, execution.progress
    if len(stim.scene.agent_indices) != 2:
        raise ModelError(f"GSPI needs exactly 2 agents; the stimulus has {len(stim.scene.agent_indices)}")
    if cache_dir is not None:
        path = Path(cache_dir) / f"tables_{tables_key(stim, settings)}.npz"
        # tables kept with their predictions serve a request without them too (the same arrays, bit for bit)
        superset = Path(cache_dir) / f"tables_{tables_key(stim, replace(settings, keep_predictions=True))}.npz"
        for candidate in dict.fromkeys((path, superset)):
            wait_for_cache_writes(candidate)
            if not candidate.exists():
                continue
            with np.load(candidate, allow_pickle=False) as data:
                pred_keys = [_PREDICTION_PREFIX + k for k in Predictions._fields] if settings.keep_predictions else []
                if set(Tables._fields) | set(pred_keys) <= set(data.files):  # else: an older layout, recompute
                    tables = Tables(**{k: data[k] for k in Tables._fields})
                    pred = Predictions(*(data[k] for k in pred_keys)) if pred_keys else None
                    return tables, pred
    steps = table_steps(stim, settings)
    results = run_step_jobs([(stim, t, settings) for t in steps], workers=workers, desc="likelihood tables",
                            progress=progress, cancel=cancel, on_result=on_result)
    ordered = [results[t] for t in steps]
    tables = stack_step_tables(ordered, stim.scene, settings.goal_types)
    pred = None
    if settings.keep_predictions:
        pred = Predictions(*(np.stack([r[6][k] for r in ordered]) for k in range(len(Predictions._fields))))
    if cache_dir is not None:
        _save_in_background(path, tables, pred)
    return tables, pred


_WRITING: dict[Path, threading.Thread] = {}  # cache files being written, by path
_WRITING_LOCK = threading.Lock()


def _save_in_background(path: Path, tables: Tables, predictions: Predictions | None) -> None:
    """``save_tables`` in a thread, off the critical path: compressing the default's tables took 0.57 s,
    while the contraction that follows runs in XLA's threads (zlib releases the GIL). The file appears whole
    or not at all (``atomic_open``); the thread is not a daemon, so the interpreter finishes the write before
    it exits, and a later read of the same file in this process waits for it (``wait_for_cache_writes``). The
    cache only saves time: a failed write is reported as a warning, and the tables are recomputed next time."""
    path = Path(path)

    def write():
        try:
            save_tables(path, tables, predictions)
        except OSError as err:
            warnings.warn(f"the likelihood tables could not be cached in {path}: {err}", RuntimeWarning,
                          stacklevel=1)
        finally:
            with _WRITING_LOCK:
                if _WRITING.get(path) is threading.current_thread():
                    del _WRITING[path]

    thread = threading.Thread(target=write, name=f"save {path.name}")
    with _WRITING_LOCK:
        _WRITING[path] = thread
    thread.start()


def wait_for_cache_writes(path: Path | None = None) -> None:
    """Wait until the table cache file ``path`` (default: every one this process is writing) is on disk."""
    with _WRITING_LOCK:
        threads = list(_WRITING.values()) if path is None else [t for t in [_WRITING.get(Path(path))] if t]
    for thread in threads:
        thread.join()


def run_step_jobs(jobs: list, *, workers: int | None, desc: str, progress: bool,
                  cancel: threading.Event | None = None, on_result=None) -> dict[int, tuple]:
    """``_step_tables`` of every job, on ``workers`` processes (default: every core), by decision step
    (``cancel``, ``on_result``: see ``imap_progress``)."""
    from flatland_ppl.parallel import imap_progress

    return {r[0]: r for r in imap_progress(_step_tables, jobs, workers=workers, desc=desc, unit="step",
                                           progress=progress, chunksize=2, cancel=cancel, on_result=on_result)}


class TablesAhead:
    """The tables of ``compute_tables`` (``settings.keep_predictions``: and the predictions, as
    ``compute_tables_with_predictions`` returns them), started now on the worker processes by a thread of this
    process, which goes on meanwhile (``run_exact`` checks the model file's prior beside them). The jobs and the
    tables are those of ``compute_tables``. ``result()`` waits for them and raises what computing them raised;
    ``cancel()`` stops them (the workers are terminated) and waits until they have stopped. The progress bar
    (``execution.progress``) is drawn only while ``result()`` waits, so that an error found meanwhile is the
    only thing printed. With one worker nothing runs ahead: ``result()`` computes the tables in this process,
    as ``compute_tables`` does."""

    def __init__(self, stim: Stimulus, settings: TableSettings, execution: Execution = Execution()):
        from flatland_ppl.parallel import worker_count

        self._job = (stim, settings, execution)
        self._cancel = threading.Event()
        self._out: tuple | None = None
        self._error: BaseException | None = None
        self._thread = None
        self._done = 0  # results arrived
        self._total = len(table_steps(stim, settings))
        if worker_count(execution.workers) > 1:
            self._thread = threading.Thread(target=self._run, name="likelihood tables", daemon=True)
            self._thread.start()

    def _count(self) -> None:
        self._done += 1

    def _run(self) -> None:
        stim, settings, execution = self._job
        try:
            self._out = _compute(stim, settings, replace(execution, progress=False), cancel=self._cancel,
                                 on_result=self._count)
        except BaseException as err:  # noqa: BLE001 - handed to the thread that asks for the result
            self._error = err

    def _wait(self) -> None:
        if not self._job[2].progress or not self._thread.is_alive():
            self._thread.join()
            return
        from tqdm import tqdm

        with tqdm(total=self._total, initial=self._done, desc="likelihood tables", unit="step") as bar:
            while self._thread.is_alive():
                self._thread.join(0.1)
                bar.update(self._done - bar.n)

    def result(self):
        """``Tables``, or ``(Tables, Predictions)`` when the settings keep the predictions."""
        if self._thread is None:
            if self._out is None:
                self._out = _compute(*self._job)
        else:
            self._wait()
            if self._error is not None:
                raise self._error
        tables, predictions = self._out
        return (tables, predictions) if self._job[1].keep_predictions else tables

    def cancel(self) -> None:
        if self._thread is not None:
            self._cancel.set()
            self._thread.join()


def save_tables(path: Path, tables: Tables, predictions: Predictions | None = None) -> None:
    """Write tables (and predictions) to the cache file ``path`` atomically."""
    from flatland_ppl.physics.files import atomic_open

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    extra = {_PREDICTION_PREFIX + k: v for k, v in predictions._asdict().items()} if predictions is not None else {}
    with atomic_open(path, "wb") as fh:  # a file object: numpy appends no suffix
        np.savez_compressed(fh, **tables._asdict(), **extra)
