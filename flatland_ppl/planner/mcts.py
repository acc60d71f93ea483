"""The motion planner: Monte-Carlo tree search over the 12 actions with the physics engine as its model.

Nodes store exact world snapshots, so an expansion is one ``restore`` of the parent plus one decision step
(the world is never rebuilt per transition). The reward of a transition is the change of the objective's
potential minus the action cost (potential-based shaping: leaves are valued by the wall-aware distance
field, so few simulations suffice). The physics is deterministic, so values are backed up by maximum.
Other agents are modelled as idle (``NOOP``) during the search.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, NamedTuple

import numpy as np

from physics import N_ACTIONS, Action, Simulator, WorldState

from ..goals import ACTION_COSTS


@dataclass(frozen=True)
class MCTSConfig:
    """Tuning of the motion planner (keyword-only in every call that takes it)."""

    n_simulations: int = 100
    max_depth: int = 6
    discount: float = 0.95
    exploration: float = 0.5
    rollout_steps: int = 0
    rollout_policy: str = "noop"  # "noop" | "random": the action held by the rollout after a leaf

    def __post_init__(self):
        if self.n_simulations < 1 or self.max_depth < 1 or self.rollout_steps < 0:
            raise ValueError("MCTSConfig: n_simulations and max_depth must be >= 1, rollout_steps >= 0")
        if self.rollout_policy not in ("noop", "random"):
            raise ValueError(f"MCTSConfig.rollout_policy must be 'noop' or 'random', got {self.rollout_policy!r}")


class SearchResult(NamedTuple):
    """Outcome of one search. ``q`` (12,): value of each first action (equivalent actions share it)."""

    q: np.ndarray
    visits: np.ndarray  # (12,) simulations through each first action
    best_state: WorldState  # end of the principal variation (best path)
    depth: int  # length of the principal variation
    n_transitions: int  # physics decision steps simulated


class _Node:
    __slots__ = ("state", "phi", "children", "untried", "n", "value", "reward", "depth")

    def __init__(self, state, phi, actions, depth, reward=0.0):
        self.state, self.phi, self.depth, self.reward = state, phi, depth, reward
        self.children: dict[int, _Node] = {}
        self.untried = list(actions)
        self.n = 0
        self.value = 0.0  # best discounted return from this node


def distinct_actions(sim: Simulator, slot: int) -> tuple[list[int], dict[int, int]]:
    """Actions with distinct effects now, and a map of every action to its representative."""
    held = sim.attached[slot] != -1
    can_grab = not held and sim.grab_target(slot) != -1
    rep = {a: a for a in range(N_ACTIONS)}
    if not can_grab:
        rep[Action.GRAB] = Action.NOOP
    if not held:
        rep[Action.RELEASE] = Action.NOOP
    return sorted(set(rep.values())), rep


def search(sim: Simulator, root: WorldState, slot: int, strength: float, potential: Callable,
           rng_key: np.random.Generator, *, config: MCTSConfig = MCTSConfig(),
           other_actions: dict[int, int] | None = None) -> SearchResult:
    """UCT search for agent ``slot`` from ``root`` maximising the shaped return of ``potential``."""
    m = len(sim.agent_indices)
    actions_of = [int(Action.NOOP)] * m
    strengths = [1.0] * m
    strengths[slot] = float(strength)
    for k, a in (other_actions or {}).items():
        actions_of[k] = a
    sim.restore(root)
    root_actions, rep = distinct_actions(sim, slot)
    root_node = _Node(root, potential(root.positions, root.attached), root_actions, 0)
    transitions = 0
    gamma = config.discount

    def expand(node: _Node, action: int) -> _Node:
        nonlocal transitions
        sim.restore(node.state)
        acts = list(actions_of)
        acts[slot] = action
        sim.advance(acts, strengths)
        transitions += 1
        state = sim.snapshot()
        phi = potential(state.positions, state.attached)
        reward = phi - node.phi - ACTION_COSTS[action]
        if node.depth + 1 < config.max_depth:
            child_actions, _ = distinct_actions(sim, slot)
        else:
            child_actions = []
        child = _Node(state, phi, child_actions, node.depth + 1, reward)
        child.value = _rollout(child) if config.rollout_steps else 0.0
        node.children[action] = child
        return child

    def _rollout(node: _Node) -> float:
        nonlocal transitions
        sim.restore(node.state)
        ret, disc, phi = 0.0, 1.0, node.phi
        for _ in range(config.rollout_steps):
            a = int(Action.NOOP) if config.rollout_policy == "noop" else int(rng_key.integers(N_ACTIONS))
            acts = list(actions_of)
            acts[slot] = a
            sim.advance(acts, strengths)
            transitions += 1
            pos = sim.positions()
            new_phi = potential(pos, sim.attached)
            ret += disc * (new_phi - phi - ACTION_COSTS[a])
            disc *= gamma
            phi = new_phi
        return gamma * ret

    for _ in range(config.n_simulations):
        node, path = root_node, [root_node]
        while not node.untried and node.children:
            log_n = math.log(node.n + 1)
            best, best_score = None, -math.inf
            for a, child in node.children.items():
                score = child.reward + gamma * child.value + config.exploration * math.sqrt(log_n / (child.n + 1))
                if score > best_score:
                    best, best_score = child, score
            if best is None:  # no finite score: nothing to refine below this node
                break
            node = best
            path.append(node)
        if node.untried:
            a = node.untried.pop(int(rng_key.integers(len(node.untried))))
            path.append(expand(node, a))
        for nd in reversed(path):
            nd.n += 1
            if nd.children:
                nd.value = max(c.reward + gamma * c.value for c in nd.children.values())
    q = np.full(N_ACTIONS, -np.inf)
    visits = np.zeros(N_ACTIONS, dtype=np.int64)
    for a, child in root_node.children.items():
        q[a] = child.reward + gamma * child.value
        visits[a] = child.n
    for a in range(N_ACTIONS):
        q[a], visits[a] = q[rep[a]], visits[rep[a]]
    # the principal variation
    node, depth = root_node, 0
    while node.children:
        node = max(node.children.values(), key=lambda c: c.reward + gamma * c.value)
        depth += 1
    return SearchResult(q=q, visits=visits, best_state=node.state, depth=depth, n_transitions=transitions)
