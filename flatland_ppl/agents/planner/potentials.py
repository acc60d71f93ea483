"""Objective potentials: the cost-to-go of a symbolic plan, estimated with wall-aware distances.

For an actor pursuing an objective, the symbolic planner's sub-goal sequence has one shape: (release what
is held) → (reach X, grab X) → move X to a destination (a landmark or an entity) → (release X), where X is
the actor itself or the entity it must move. ``phi(s) = -cost_to_go(s)`` in room units: geodesic distances
plus a fixed cost per grab and release; it is 0 exactly when the objective holds. The motion planner's
reward is the change of ``phi`` (potential-based shaping, so the best plan's return is its progress), and
R(s, g) of the paper's Eq. 1 is ``phi / distance_scale``.

An ``avoid`` goal has no sub-goals: its cost-to-go is the gap still missing, ``max(0, AVOID_GAP - gap)``
(straight-line, surface to surface), plus a release if something is held.

Hindering objectives maximise the owner's cost-to-go for its goal (capped), minus a pull toward the entity
the hindering sub-goal acts on, so the hinderer goes to the object or agent it must block or push away.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from flatland_ppl.agents.goals import AVOID, AVOID_GAP, ON, Goal
from flatland_ppl.agents.planner.distance import distance_map, sample_point
from flatland_ppl.agents.planner.symbolic import Problem, SubGoal, astar
from flatland_ppl.physics import SceneSpec

GRAB_COST = 0.5
RELEASE_COST = 0.5
DRAG_FACTOR = 1.5  # moving an entity you drag costs more per unit than moving yourself
HINDER_CAP = 40.0
HINDER_PULL = 0.5
REACH = 0.25  # gap at which the actor can grab (below the physics' grab reach)


@dataclass(frozen=True)
class Objective:
    """What an agent pursues: ``goal`` (owned by agent entity ``owner``), helped or, if ``hinder``, hindered."""

    goal: Goal
    owner: int
    hinder: bool = False

    def label(self, scene: SceneSpec, actor: int) -> str:
        base = self.goal.label(scene, self.owner if self.owner == actor else None)
        if self.owner == actor:
            return base
        return f"{'hinder' if self.hinder else 'help'} {scene.entities[self.owner].name}: {base}"


class Geometry:
    """Per-scene distance fields (cached by wall layout) and fast geodesic look-ups."""

    def __init__(self, scene: SceneSpec):
        self.scene = scene
        self.dmap = distance_map(scene)
        self.landmark_fields = [self.dmap.field_to_box(lm.lower, lm.upper).tolist() for lm in scene.landmarks]
        self.radii = [e.radius for e in scene.entities]
        self._point_fields: dict = {}

    def to_landmark(self, k: int, p) -> float:
        return sample_point(self.dmap, self.landmark_fields[k], p[0], p[1])

    def point_field(self, p) -> tuple[FieldRows, float]:
        """A field toward point p and its own value at p (subtracted so the distance at p is 0); memoised by the
        point (the potentials of one state ask for the fields toward the same entities' positions)."""
        key = (float(p[0]), float(p[1]))
        hit = self._point_fields.get(key)
        if hit is None:
            if len(self._point_fields) >= 256:
                self._point_fields.clear()
            field = self.dmap.field_to_point(key)
            hit = self._point_fields[key] = (FieldRows(field), self.dmap.sample_at(field, *key))
        return hit


class FieldRows:
    """A field's rows as lists of Python floats, for ``sample_point`` (the Python planner's look-ups), made from
    ``array`` on first use: the compiled planner reads the array itself, and most fields never need the rows."""

    __slots__ = ("_rows", "array")

    def __init__(self, array: np.ndarray):
        self.array = array
        self._rows = None

    def __getitem__(self, i):
        rows = self._rows
        if rows is None:
            rows = self._rows = self.array.tolist()
        return rows[i]

    def __len__(self) -> int:
        return len(self.array)


@lru_cache(maxsize=64)
def geometry(scene: SceneSpec) -> Geometry:
    return Geometry(scene)


class Potential:
    """phi(positions, attached) for one (actor, objective) from the state at which it was built.

    Entity targets use a geodesic field toward the target's position at build time, corrected to first
    order for the target's later motion.
    """

    def __init__(self, scene: SceneSpec, actor: int, objective: Objective, positions: np.ndarray,
                 attached: np.ndarray, *, owner_potential: "Potential | None" = None):
        """``owner_potential`` (for a hindering objective): the owner's own potential for the goal, built from
        the same state, if the caller already has it."""
        self.scene, self.actor, self.objective = scene, actor, objective
        self.geo = geometry(scene)
        self.slot = {e: k for k, e in enumerate(scene.agent_indices)}
        if objective.hinder:
            self.owner_potential = owner_potential or Potential(scene, objective.owner,
                                                                Objective(objective.goal, objective.owner),
                                                                positions, attached)
            self.plan = hinder_plan(scene, actor, objective, positions, attached)
            first = self.plan[0] if self.plan else None
            self.key = first.entity if first is not None and first.entity >= 0 else objective.goal.entity
            # "block": stand halfway between the entity and where it is going; otherwise go to the entity itself
            self._block_towards = None
            if first is not None and first.op == "block":
                goal = objective.goal
                self._block_towards = (np.array(scene.landmarks[goal.landmark].centre) if goal.kind == ON
                                       else None)
                if self._block_towards is None:
                    other = goal.target if self.key == goal.entity else goal.entity
                    self._block_towards = other
            origin = self._key_point(positions)
            self._key_field = self.geo.point_field(origin)
            self._key_origin = origin
            return
        self.plan = plan_for(scene, actor, objective.goal, positions, attached)
        self.mover, self.dest_landmark, self.dest_entity = _plan_shape(self.plan, actor, objective.goal, scene.object_indices)
        self._fields = {}
        for e in {self.mover, self.dest_entity} - {-1}:
            self._fields[e] = (self.geo.point_field(positions[e]), np.array(positions[e]))

    def _key_point(self, positions) -> np.ndarray:
        """Where a hinderer heads: the key entity, or halfway between it and its destination when blocking."""
        p = np.asarray(positions[self.key], dtype=float)
        if self._block_towards is None:
            return p
        dest = positions[self._block_towards] if isinstance(self._block_towards, int) else self._block_towards
        return 0.5 * (p + np.asarray(dest, dtype=float))

    def _gap(self, a: int, b: int, positions) -> float:
        """Geodesic gap between entity a and entity b's surface."""
        (field, bias), origin = self._fields[b]
        pa, pb = positions[a], positions[b]
        d = sample_point(self.geo.dmap, field, pa[0], pa[1]) - bias
        shift = math.dist(pa, pb) - math.dist(pa, origin)  # the target moved since the field was built
        d = max(d + shift, math.dist(pa, pb))
        return max(0.0, d - self.geo.radii[a] - self.geo.radii[b])

    def __call__(self, positions, attached) -> float:
        """phi at entity ``positions`` (n, 2) and ``attached`` (m,). Positions are read as Python floats (the
        planner's inner loop: much faster than NumPy scalars, and the same IEEE arithmetic)."""
        if isinstance(positions, np.ndarray):
            positions = positions.tolist()
        obj = self.objective
        if obj.hinder:
            cost = min(-self.owner_potential(positions, attached), HINDER_CAP)
            field, bias = self._key_field
            p = positions[self.actor]
            d = max(sample_point(self.geo.dmap, field, p[0], p[1]) - bias, 0.0)
            d += math.dist(p, self._key_point(positions)) - math.dist(p, self._key_origin)
            reach = self.geo.radii[self.actor] + (0.0 if self._block_towards is not None else self.geo.radii[self.key])
            return cost - HINDER_PULL * max(0.0, d - reach)
        goal = obj.goal
        i, x = self.actor, self.mover
        held = attached[self.slot[i]]
        if goal.kind == AVOID:
            pa, pb = positions[goal.entity], positions[goal.target]
            gap = math.dist(pa, pb) - self.geo.radii[goal.entity] - self.geo.radii[goal.target]
            return -(max(0.0, AVOID_GAP - gap) + (0.0 if held == -1 else RELEASE_COST))
        if goal.achieved(self.scene, positions if goal.kind == ON else np.asarray(positions)):
            return 0.0 if held == -1 else -RELEASE_COST
        cost = 0.0
        if x != i:
            if held != x:
                if held != -1:
                    cost += RELEASE_COST
                cost += self._gap(i, x, positions) + GRAB_COST
            cost += RELEASE_COST
        elif held != -1:
            cost += RELEASE_COST
        factor = DRAG_FACTOR if x != i else 1.0
        if self.dest_landmark >= 0:
            cost += factor * self.geo.to_landmark(self.dest_landmark, positions[x])
        elif self.dest_entity >= 0:
            cost += factor * self._gap(x, self.dest_entity, positions) if self.dest_entity in self._fields else 0.0
        return -cost


def _plan_shape(plan: list[SubGoal], actor: int, goal: Goal, objects=()) -> tuple[int, int, int]:
    """(mover, destination landmark, destination entity) of a plan; the goal's own when the plan is empty
    (``objects``: the scene's object indices; an object touching an entity is moved by whoever pursues it)."""
    for sub in plan:
        if sub.op in ("carry", "bring"):
            return sub.entity, sub.landmark, sub.target
        if sub.op == "go":
            return actor, sub.landmark, -1
    if goal.kind == ON:
        return goal.entity, goal.landmark, -1
    if goal.kind == AVOID:  # no fields: the cost-to-go is a straight-line gap
        return -1, -1, -1
    if goal.entity in objects:
        return goal.entity, -1, goal.target
    mover = goal.entity if goal.entity == actor else goal.target
    return actor if goal.entity == actor else mover, -1, goal.target if goal.entity == actor else goal.entity


_FACTS: dict = {}  # (scene, positions, attached) -> the facts of that state (the last few states)
_FACTS_KEPT = 8


def symbolic_facts(scene: SceneSpec, positions, attached) -> frozenset:
    """On / Reachable (near) / Attached (held) facts of a physical state, memoised: every symbolic plan of a step
    starts from the facts of one state."""
    key = (scene, np.asarray(positions, dtype=float).tobytes(), np.asarray(attached, dtype=np.int64).tobytes())
    facts = _FACTS.get(key)
    if facts is None:
        if len(_FACTS) >= _FACTS_KEPT:
            _FACTS.pop(next(iter(_FACTS)))
        facts = _FACTS[key] = _facts_of(scene, positions, attached)
    return facts


def _facts_of(scene: SceneSpec, positions, attached) -> frozenset:
    facts = set()
    pos = np.asarray(positions)
    for e in range(len(scene.entities)):
        for k, lm in enumerate(scene.landmarks):
            if lm.contains(pos[e]):
                facts.add(("on", e, k))
        for f in range(len(scene.entities)):
            if f != e:
                gap = np.linalg.norm(pos[e] - pos[f]) - scene.entities[e].radius - scene.entities[f].radius
                if gap <= REACH:
                    facts.add(("near", e, f))
    for k, agent in enumerate(scene.agent_indices):
        if attached[k] != -1:
            facts.add(("held", agent, int(attached[k])))
    return frozenset(facts)


_COSTS: dict = {}  # (scene, positions) -> the memoised cost function of that state (the last few states)
_COSTS_KEPT = 8


def _physical_cost(scene, positions):
    """The cost function of sub-goals from a state, memoised: every A* of a step shares it (each sub-goal's cost
    is the same function of the state, so sharing changes no plan, only the time)."""
    key = (scene, np.asarray(positions, dtype=float).tobytes())
    cached = _COSTS.get(key)
    if cached is None:
        if len(_COSTS) >= _COSTS_KEPT:
            _COSTS.pop(next(iter(_COSTS)))
        cached = _COSTS[key] = _new_physical_cost(scene, positions)
    return cached


def _new_physical_cost(scene, positions):
    """The memoised sub-goal costs of one state; ``cost.successor_costs`` lets A* keep each facts' successors with
    their costs (the same numbers, looked up once per state instead of once per search), and ``cost.searches``
    lets the searches from one start share one uniform-cost search (:class:`symbolic.SharedSearch`)."""
    cost = _cost_function(scene, positions)
    cost.successor_costs = {}
    cost.searches = {}
    return cost


def _cost_function(scene, positions):
    geo = geometry(scene)
    positions = np.asarray(positions, dtype=float).tolist()  # Python floats: faster, same arithmetic

    def gap(a, b):
        return max(0.0, math.dist(positions[a], positions[b]) - geo.radii[a] - geo.radii[b])

    memo: dict = {}

    def cost(op: SubGoal, facts) -> float:
        """The cost of a sub-goal from this state (it does not depend on ``facts``), memoised per search."""
        value = memo.get(op)
        if value is None:
            value = memo[op] = _cost(op)
        return value

    def _cost(op: SubGoal) -> float:
        if op.op in ("grab", "release"):
            return GRAB_COST
        if op.op == "reach":
            return gap(op.actor, op.entity) + 0.01
        if op.op == "go":
            return geo.to_landmark(op.landmark, positions[op.actor]) + 0.01
        if op.op == "carry":
            return DRAG_FACTOR * geo.to_landmark(op.landmark, positions[op.entity]) + 0.01
        if op.op == "bring":
            return DRAG_FACTOR * gap(op.entity, op.target) + 0.01
        if op.op == "block":
            return 0.5 * gap(op.actor, op.entity) + 1.0
        return 1.0  # push_away, take_away

    return cost


def plan_for(scene: SceneSpec, actor: int, goal: Goal, positions, attached) -> list[SubGoal]:
    """The symbolic planner's sub-goals for ``actor`` to achieve ``goal`` from a physical state (none for
    ``avoid``: keeping away is motion, not a sequence of symbolic steps)."""
    if goal.kind == AVOID:
        return []
    facts = symbolic_facts(scene, positions, attached)
    target = frozenset({("on", goal.entity, goal.landmark)} if goal.kind == ON else {("near", goal.entity, goal.target)})
    forbidden = frozenset(("held", actor, e) for e in range(len(scene.entities)) if e != actor)
    problem = Problem(actor, facts, goal=target, forbidden=forbidden, n_landmarks=len(scene.landmarks),
                      movable=tuple(e for e in range(len(scene.entities)) if e != actor),
                      entities=tuple(range(len(scene.entities))))
    plan = astar(problem, _physical_cost(scene, positions))
    return plan if plan is not None else []


def hinder_plan(scene: SceneSpec, actor: int, objective: Objective, positions, attached) -> list[SubGoal]:
    """Sub-goals that hinder ``objective.goal``: block the way, push the entity away, or take it away."""
    goal = objective.goal
    if goal.kind == AVOID:  # hindering "keep away from t": go to the avoider (with t, or being t)
        return []
    facts = symbolic_facts(scene, positions, attached)
    where = goal.landmark if goal.kind == ON else -1
    targets = [goal.entity] if goal.kind == ON else [goal.entity, goal.target]
    best = None
    cost = _physical_cost(scene, positions)
    for e in targets:
        if e == actor:
            continue
        for fact in (("away", e, where), ("blocked", e, where)):
            problem = Problem(actor, facts, goal=frozenset({fact}), n_landmarks=len(scene.landmarks),
                              movable=tuple(x for x in range(len(scene.entities)) if x != actor),
                              entities=tuple(range(len(scene.entities))), hinder=True)
            plan = astar(problem, cost)
            if plan is not None:
                total = sum(cost(s, facts) for s in plan)
                if best is None or total < best[0]:
                    best = (total, plan)
    return best[1] if best else []
