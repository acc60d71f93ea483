"""Multi-agent simulation: every agent plans from the same state and all act at once, each decision step."""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

from flatland_ppl.agents.planner.hierarchical import AgentMind, PlannerConfig, plan, sample_action
from flatland_ppl.errors import SettingsError
from flatland_ppl.physics import DEFAULT_PARAMS, Frames, PhysicsParams, SceneSpec, Simulator, WorldState, reset


class Episode(NamedTuple):
    """A simulated episode. D = decisions, m = agents."""

    frames: Frames
    actions: np.ndarray  # (D, m) int64
    chosen_objectives: np.ndarray  # (D, m) index into each agent's candidate objectives
    objective_labels: tuple[tuple[str, ...], ...]  # (m, K_i) labels of the candidates
    subgoals: list  # (D, m) first sub-goal of the chosen objective
    success_frame: np.ndarray  # (m,) first frame at which each agent's personal goal held, -1 if never
    n_transitions: int  # planner transitions simulated


def run_episode(scene: SceneSpec, minds: tuple[AgentMind, ...], rng_key: np.random.Generator, *,
                n_decisions: int = 100, config: PlannerConfig = PlannerConfig(), params: PhysicsParams = DEFAULT_PARAMS,
                perturb: Callable[[WorldState, WorldState, np.random.Generator], WorldState] | None = None,
                progress=None) -> Episode:
    """Simulate ``n_decisions`` steps of planning agents with the given minds, in a world with physics
    ``params`` (the agents plan with the same physics).

    ``perturb(before, after, rng)``, when given, replaces the world's state ``after`` a decision step that began
    at ``before`` (process noise: the world goes on from the returned state, which is what the decision step's
    last frame records); its random stream is one of its own, spawned after the agents'."""
    agents = scene.agent_indices
    if len(minds) != len(agents):
        raise SettingsError(f"the scene has {len(agents)} agents, got {len(minds)} minds")
    world = Simulator(scene, params)
    world.restore(reset(scene, params))
    strengths = [m.strength for m in minds]
    agent_keys = rng_key.spawn(len(agents))  # one stream per agent: an agent's draws do not depend on the other's
    noise_key = rng_key.spawn(1)[0] if perturb is not None else None
    frames, actions, chosen, subgoals, labels = [], [], [], [], None
    transitions = 0
    for _ in range(n_decisions):
        state = world.snapshot()
        acts, picks, subs = [], [], []
        results = [plan(scene, state, k, minds, agent_keys[k], config=config, params=params)
                   for k in range(len(agents))]
        for r, key in zip(results, agent_keys):
            a, k = sample_action(r, key)
            acts.append(a)
            picks.append(k)
            subs.append(r.subgoals[k] if k >= 0 else "idle")
            transitions += r.n_transitions
        if labels is None:
            labels = tuple(tuple(o.label(scene, agents[k]) for o in r.objectives) for k, r in enumerate(results))
        step = world.advance(acts, strengths, record=True)  # planners use their own simulator
        if perturb is not None:
            state = perturb(state, world.snapshot(), noise_key)
            world.restore(state)
            step = Frames(*(np.concatenate([f[:-1], np.asarray(v)[None]]) for f, v in zip(step, state)))
        frames.append(step)
        actions.append(acts)
        chosen.append(picks)
        subgoals.append(subs)
        if progress is not None:
            progress()
    frames = Frames.concatenate(frames)
    success = np.full(len(agents), -1)
    for k, mind in enumerate(minds):
        for f in range(len(frames.positions)):
            if mind.goal.achieved(scene, frames.positions[f]):
                success[k] = f
                break
    return Episode(frames, np.array(actions, dtype=np.int64), np.array(chosen, dtype=np.int64), labels, subgoals,
                   success, transitions)
