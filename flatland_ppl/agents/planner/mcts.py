"""The motion planner: Monte-Carlo tree search over the 12 actions with the physics engine as its model.

Nodes store exact world snapshots, so an expansion is one ``restore`` of the parent plus one decision step
(the world is never rebuilt per transition). The reward of a transition is the change of the objective's
potential minus the action cost (potential-based shaping: leaves are valued by the wall-aware distance
field, so few simulations suffice). The physics is deterministic, so values are backed up by maximum.
Other agents are modelled as idle (``NOOP``) during the search.

The physics of a tree does not depend on the objective: searches for several objectives from the same root
(same agent, strength and other agents' actions) can share a :class:`TransitionCache`, so each decision step
below the root is simulated once for all of them. The physics is deterministic and restores are exact, so a
shared cache changes no result, only the cost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, NamedTuple

import numpy as np

from flatland_ppl.agents.goals import ACTION_COSTS
from flatland_ppl.errors import SettingsError
from flatland_ppl.physics import N_ACTIONS, Action, Simulator, WorldState

from . import compiled


@dataclass(frozen=True)
class MCTSConfig:
    """Tuning of the motion planner (keyword-only in every call that takes it)."""

    simulations: int = 100
    depth: int = 6
    discount: float = 0.95
    exploration: float = 0.5
    rollout_steps: int = 0
    rollout_policy: str = "noop"  # "noop" | "random": the action held by the rollout after a leaf

    def __post_init__(self):
        if self.simulations < 1 or self.depth < 1 or self.rollout_steps < 0:
            raise SettingsError("MCTSConfig: simulations and depth must be >= 1, rollout_steps >= 0")
        if self.rollout_policy not in ("noop", "random"):
            raise SettingsError(f"MCTSConfig.rollout_policy must be 'noop' or 'random', got {self.rollout_policy!r}")


class SearchResult(NamedTuple):
    """Outcome of one search. ``q`` (12,): value of each first action (equivalent actions share it)."""

    q: np.ndarray
    visits: np.ndarray  # (12,) simulations through each first action
    best_state: WorldState  # end of the principal variation (best path)
    depth: int  # length of the principal variation
    n_transitions: int  # physics decision steps simulated


class TransitionCache:
    """Decision steps simulated from one root for one agent (``slot``), strength and set of other agents'
    actions, keyed by the action path from the root: (state, distinct actions there)."""

    def __init__(self, root: WorldState, slot: int, strength: float, other_actions: dict[int, int] | None = None):
        self.root, self.slot, self.strength = root, slot, float(strength)
        self.other_actions = dict(other_actions or {})
        self.paths: dict[tuple[int, ...], tuple[WorldState, list[int], list]] = {}  # (state, actions, positions)
        self._simulated = 0  # decision steps actually simulated (the rest were shared)
        self.native = None  # the compiled form of the cache (a physics tree), made by the first compiled search

    @property
    def simulated(self) -> int:
        """Decision steps actually simulated for the searches sharing the cache (the rest were shared)."""
        return self._simulated + (self.native.simulated if self.native is not None else 0)

    @simulated.setter
    def simulated(self, value: int) -> None:
        self._simulated = value - (self.native.simulated if self.native is not None else 0)

    def matches(self, root: WorldState, slot: int, strength: float, other_actions: dict[int, int] | None) -> bool:
        return (root is self.root and slot == self.slot and float(strength) == self.strength
                and dict(other_actions or {}) == self.other_actions)


class _Node:
    __slots__ = ("state", "phi", "children", "scores", "untried", "n", "value", "reward", "depth", "path")

    def __init__(self, state, phi, actions, depth, reward=0.0, path=()):
        self.state, self.phi, self.depth, self.reward, self.path = state, phi, depth, reward, path
        self.children: dict[int, _Node] = {}
        self.scores: dict[int, float] = {}  # action -> child's reward + discount * child's value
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
           other_actions: dict[int, int] | None = None, shared: TransitionCache | None = None) -> SearchResult:
    """UCT search for agent ``slot`` from ``root`` maximising the shaped return of ``potential``.

    ``shared``: a cache of transitions from this same root (built for the same slot, strength and other
    actions) that other searches have filled or will reuse; the result is the same with or without it.
    """
    if shared is not None and not shared.matches(root, slot, strength, other_actions):
        raise SettingsError("search: the shared TransitionCache was built for another root, agent, strength or "
                         "other agents' actions")
    if compiled.usable(sim, potential, config):
        return SearchResult(*compiled.search(sim, root, slot, strength, potential, rng_key, config=config,
                                             other_actions=other_actions, shared=shared))
    return reference_search(sim, root, slot, strength, potential, rng_key, config=config, other_actions=other_actions,
                            shared=shared)


def reference_search(sim: Simulator, root: WorldState, slot: int, strength: float, potential: Callable,
                     rng_key: np.random.Generator, *, config: MCTSConfig = MCTSConfig(),
                     other_actions: dict[int, int] | None = None, shared: TransitionCache | None = None
                     ) -> SearchResult:
    """:func:`search` in Python: the documented reference of the compiled search (``physics/native/search.c``),
    which returns the same values bit for bit; also the search for rollouts and for potentials of other kinds."""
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

    def simulate(node: _Node, action: int) -> tuple[WorldState, list[int], list]:
        sim.restore(node.state)
        acts = list(actions_of)
        acts[slot] = action
        sim.advance(acts, strengths)
        leaf = node.depth + 1 >= config.depth  # the same for every search sharing a cache: same path length
        state = sim.snapshot()
        # positions as Python lists once per state: potentials read them so (every objective sharing the cache)
        return state, [] if leaf else distinct_actions(sim, slot)[0], state.positions.tolist()

    def expand(node: _Node, action: int) -> _Node:
        nonlocal transitions
        path = node.path + (action,)
        if shared is None:
            state, next_actions, positions = simulate(node, action)
        else:
            hit = shared.paths.get(path)
            if hit is None:
                hit = shared.paths[path] = simulate(node, action)
                shared.simulated += 1
            state, next_actions, positions = hit
        transitions += 1
        phi = potential(positions, state.attached)
        reward = phi - node.phi - ACTION_COSTS[action]
        child = _Node(state, phi, next_actions, node.depth + 1, reward, path)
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

    exploration = config.exploration
    sqrt, log = math.sqrt, math.log
    for _ in range(config.simulations):
        node, path = root_node, [root_node]
        while not node.untried and node.children:
            log_n = log(node.n + 1)
            best, best_score = None, -math.inf
            scores = node.scores
            for a, child in node.children.items():
                score = scores[a] + exploration * sqrt(log_n / (child.n + 1))
                if score > best_score:
                    best, best_score = child, score
            if best is None:  # no finite score: nothing to refine below this node
                break
            node = best
            path.append(node)
        if node.untried:
            a = node.untried.pop(int(rng_key.integers(len(node.untried))))
            path.append(expand(node, a))
        # back up by maximum: only the nodes on the path changed, so each parent updates one child's score
        for k in range(len(path) - 1, -1, -1):
            nd = path[k]
            nd.n += 1
            if nd.children:
                nd.value = max(nd.scores.values())
            if k:
                path[k - 1].scores[nd.path[-1]] = nd.reward + gamma * nd.value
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
