"""The hierarchical planner: objectives → symbolic sub-goals (A*) → forces (MCTS), re-planned every step.

For agent i with personal goal g_i, the other agent j's goal g_j and relationship alpha_ij (Eq. 1), the
candidate objectives are g_i, plus g_j helped when alpha_ij > 0 or hindered when alpha_ij < 0. For each
objective o the motion planner returns action values Q_o and its best plan Pi_o; the plan's value under
the agent's own social reward is U(o) = ΔR(g_i) + alpha_ij ΔR(g_j) - C along Pi_o; the objective is chosen
with pi^o(o) ∝ exp(U(o)/tau_o) and the action with pi^a(a | o) ∝ exp(Q_o(a)/tau_a) (with a small lapse
rate). The agent's action distribution is the mixture sum_o pi^a(a | o) pi^o(o) (the paper's Eq. 3).

``plan`` is a pure function of (scene, state, agent, goals, strength, alpha, config, rng key).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from flatland_ppl.agents.goals import Goal
from flatland_ppl.agents.planner.mcts import MCTSConfig, SearchResult, search
from flatland_ppl.agents.planner.potentials import Objective, Potential
from flatland_ppl.errors import SettingsError
from flatland_ppl.physics import DEFAULT_PARAMS, N_ACTIONS, Action, PhysicsParams, SceneSpec, WorldState, simulator

DISTANCE_SCALE = 1.0  # R(s, g) = phi_g(s) / DISTANCE_SCALE


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of the hierarchical planner."""

    mcts: MCTSConfig = field(default_factory=MCTSConfig)
    objective_temperature: float = 0.05
    action_temperature: float = 0.01
    lapse: float = 0.02  # probability mass spread uniformly over all actions

    def __post_init__(self):
        if self.objective_temperature <= 0 or self.action_temperature <= 0 or not 0 <= self.lapse < 1:
            raise SettingsError("PlannerConfig: temperatures must be > 0 and lapse in [0, 1)")


@dataclass(frozen=True)
class AgentMind:
    """An agent's latent variables: personal goal, strength, and alpha toward each other agent (by slot)."""

    goal: Goal
    strength: float
    alpha: tuple[float, ...] = ()
    own_weight: float = 1.0  # weight of R(s, g_i) in Eq. 1; 0 for a purely social agent (the generator's helpers)


class PlanResult(NamedTuple):
    """The planner's answer at one state for one agent."""

    action_probs: np.ndarray  # (12,) mixture over objectives, Eq. 3
    objectives: tuple[Objective, ...]  # candidates, own goal first
    objective_probs: np.ndarray  # (K,) pi^o
    objective_values: np.ndarray  # (K,) U(o)
    action_probs_by_objective: np.ndarray  # (K, 12) pi^a(a | o)
    subgoals: tuple[str, ...]  # (K,) first sub-goal of each objective's symbolic plan
    n_transitions: int


def softmax(x: np.ndarray, temperature: float) -> np.ndarray:
    z = np.asarray(x, dtype=float) / temperature
    z = z - np.max(z[np.isfinite(z)]) if np.isfinite(z).any() else np.zeros_like(z)
    p = np.where(np.isfinite(z), np.exp(z), 0.0)
    return p / p.sum()


def candidate_objectives(scene: SceneSpec, slot: int, minds: tuple[AgentMind, ...]) -> tuple[Objective, ...]:
    """g_i (unless its weight is 0), then for each other agent j: g_j helped (alpha > 0) or hindered (< 0)."""
    agents = scene.agent_indices
    me = minds[slot]
    out = [Objective(me.goal, agents[slot])] if me.own_weight != 0 else []
    for j, other in enumerate(minds):
        if j == slot:
            continue
        a = me.alpha[j] if j < len(me.alpha) else 0.0
        if a != 0:
            out.append(Objective(other.goal, agents[j], hinder=a < 0))
    return tuple(out)


def query_objective(scene: SceneSpec, state: WorldState, slot: int, objective: Objective, strength: float,
                    rng_key: np.random.Generator, *, config: PlannerConfig,
                    params: PhysicsParams = DEFAULT_PARAMS) -> tuple[Potential, SearchResult]:
    """One motion-planner query: the deduplicable unit of work (agent, objective, strength, state)."""
    actor = scene.agent_indices[slot]
    potential = Potential(scene, actor, objective, state.positions, state.attached)
    result = search(simulator(scene, params), state, slot, strength, potential, rng_key, config=config.mcts)
    return potential, result


def plan(scene: SceneSpec, state: WorldState, slot: int, minds: tuple[AgentMind, ...],
         rng_key: np.random.Generator, *, config: PlannerConfig = PlannerConfig(),
         params: PhysicsParams = DEFAULT_PARAMS) -> PlanResult:
    """The hierarchical planner for agent ``slot`` at ``state`` (in a world with physics ``params``)."""
    agents = scene.agent_indices
    me = minds[slot]
    objectives = candidate_objectives(scene, slot, minds)
    if not objectives:  # nothing to pursue: idle
        idle = np.full(N_ACTIONS, config.lapse / N_ACTIONS)
        idle[Action.NOOP] += 1 - config.lapse
        return PlanResult(idle, (), np.zeros(0), np.zeros(0), np.zeros((0, N_ACTIONS)), (), 0)
    own_r = {slot: Potential(scene, agents[slot], Objective(me.goal, agents[slot]), state.positions, state.attached)}
    for j, other in enumerate(minds):
        if j != slot and j < len(me.alpha) and me.alpha[j] != 0:
            own_r[j] = Potential(scene, agents[j], Objective(other.goal, agents[j]), state.positions, state.attached)
    r_now = {j: r(state.positions, state.attached) for j, r in own_r.items()}
    values, by_objective, subgoals, transitions = [], [], [], 0
    for obj in objectives:
        potential, result = query_objective(scene, state, slot, obj, me.strength, rng_key, config=config,
                                            params=params)
        transitions += result.n_transitions
        end = result.best_state
        u = 0.0
        for j, r in own_r.items():
            weight = me.own_weight if j == slot else me.alpha[j]
            u += weight * (r(end.positions, end.attached) - r_now[j]) / DISTANCE_SCALE
        values.append(u)
        pi_a = softmax(result.q, config.action_temperature)
        by_objective.append((1 - config.lapse) * pi_a + config.lapse / N_ACTIONS)
        subgoals.append(potential.plan[0].describe(scene.entity_names, scene.landmark_names) if potential.plan
                        else "stay")
    values = np.array(values)
    pi_o = softmax(values, config.objective_temperature)
    by_objective = np.array(by_objective)
    return PlanResult(action_probs=pi_o @ by_objective, objectives=objectives, objective_probs=pi_o,
                      objective_values=values, action_probs_by_objective=by_objective, subgoals=tuple(subgoals),
                      n_transitions=transitions)


def sample_action(result: PlanResult, rng_key: np.random.Generator) -> tuple[int, int]:
    """Draw an objective from pi^o, then an action from pi^a(. | o): returns (action, objective index).

    An agent with nothing to pursue draws from its idle distribution and reports objective -1.
    """
    if not result.objectives:
        return int(rng_key.choice(N_ACTIONS, p=result.action_probs)), -1
    k = int(rng_key.choice(len(result.objectives), p=result.objective_probs))
    return int(rng_key.choice(N_ACTIONS, p=result.action_probs_by_objective[k])), k
