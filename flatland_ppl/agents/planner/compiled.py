"""The motion planner's compiled inner loop: :func:`mcts.search` runs in C (``physics/native/search.c``) when the
simulator is compiled, there are no rollouts and the potential is a :class:`~potentials.Potential`.

What the C code needs is marshalled here once and cached on the Python objects: a scene's distance grid, radii
and the planner's constants (:func:`native_geometry`, on the :class:`~potentials.Geometry`), each potential's
plan shape, fields and origins (:func:`native_potential`, on the potential), and a physics tree per shared
:class:`~mcts.TransitionCache`. The random draws come from the search's own ``numpy.random.Generator``, through
its bit generator's C interface, so the generator's state afterwards is the reference's too.
"""

from __future__ import annotations

import ctypes

import numpy as np

from flatland_ppl.agents.goals import ACTION_COSTS, AVOID, AVOID_GAP, ON, TOUCH, TOUCH_GAP
from flatland_ppl.physics import N_ACTIONS, WorldState, native
from flatland_ppl.physics.world import Simulator

from . import potentials as P

_KINDS = {ON: 0, TOUCH: 1, AVOID: 2}
_capsule_pointer = ctypes.pythonapi.PyCapsule_GetPointer
_capsule_pointer.restype = ctypes.c_void_p
_capsule_pointer.argtypes = [ctypes.py_object, ctypes.c_char_p]


def usable(sim, potential, config) -> bool:
    """Whether this search can run compiled (else the Python reference runs, with the same result)."""
    return (native.AVAILABLE and isinstance(sim, Simulator) and getattr(sim, "_world", None) is not None
            and config.rollout_steps == 0 and type(potential) is P.Potential)


def bit_generator(rng: np.random.Generator):
    """The ``bitgen_t *`` of a numpy Generator, for the C code to draw from."""
    return native.ffi.cast("fl_bitgen *", _capsule_pointer(rng.bit_generator.capsule, b"BitGenerator"))


def native_geometry(geo: P.Geometry):
    """The ``fl_geo`` of a scene's geometry (cached on it)."""
    cached = getattr(geo, "_native", None)
    if cached is not None:
        return cached[0]
    ffi = native.ffi
    radii = ffi.new("double[]", [float(r) for r in geo.radii])
    g = ffi.new("fl_geo *")
    g.nx, g.ny, g.h, g.radii = geo.dmap.nx, geo.dmap.ny, float(geo.dmap.resolution), radii
    g.hinder_cap, g.hinder_pull, g.avoid_gap = P.HINDER_CAP, P.HINDER_PULL, AVOID_GAP
    g.release_cost, g.grab_cost, g.drag_factor, g.touch_gap = P.RELEASE_COST, P.GRAB_COST, P.DRAG_FACTOR, TOUCH_GAP
    for a in range(N_ACTIONS):
        g.action_costs[a] = float(ACTION_COSTS[a])
    landmark_fields = [_field(f) for f in geo.landmark_fields]
    geo._native = (g, radii, landmark_fields)
    return g


_FIELDS: dict = {}  # id(field list) -> (the list, its array, the pointer): the potentials of a state share fields


def _field(field) -> tuple:
    """A field (the geometry's rows: a list, or a :class:`~potentials.FieldRows`, whose array is used as it is) as
    a C array, converted once per field object (the entry keeps the field alive, so its id is not reused while
    cached)."""
    hit = _FIELDS.get(id(field))
    if hit is None:
        if len(_FIELDS) >= 512:
            _FIELDS.clear()
        arr = field.array if isinstance(field, P.FieldRows) else np.asarray(field, dtype=np.float64)
        arr = np.ascontiguousarray(arr, dtype=np.float64)
        hit = _FIELDS[id(field)] = (field, arr, native.ffi.from_buffer("double[]", arr))
    return hit[1:]


def native_potential(pot: P.Potential):
    """The ``fl_pot`` of a potential (cached on it; what it points to lives as long as the potential)."""
    cached = getattr(pot, "_native", None)
    if cached is not None:
        return cached[0]
    ffi = native.ffi
    geo = pot.geo
    g = native_geometry(geo)
    keep = [g]
    p = ffi.new("fl_pot *")
    p.geo = g
    p.actor = pot.actor
    p.actor_slot = pot.slot.get(pot.actor, 0)
    if pot.objective.hinder:
        p.hinder = 1
        p.owner = native_potential(pot.owner_potential)
        keep.append(pot.owner_potential)
        p.key = pot.key
        bt = pot._block_towards
        if bt is None:
            p.block_kind = 0
        elif isinstance(bt, (int, np.integer)):
            p.block_kind, p.block_entity = 2, int(bt)
        else:
            p.block_kind = 1
            p.block_point = [float(v) for v in np.asarray(bt, dtype=float)]
        field, bias = pot._key_field
        arr = _field(field)
        keep.append(arr)
        p.key_field, p.key_bias = arr[1], float(bias)
        p.key_origin = [float(v) for v in np.asarray(pot._key_origin, dtype=float)]
        p.reach = geo.radii[pot.actor] + (0.0 if pot._block_towards is not None else geo.radii[pot.key])
    else:
        goal = pot.objective.goal
        p.kind = _KINDS[goal.kind]
        p.mover, p.dest_landmark, p.dest_entity = pot.mover, pot.dest_landmark, pot.dest_entity
        p.dest_has_field = int(pot.dest_entity in pot._fields)
        p.goal_entity = goal.entity
        p.goal_target = goal.target if goal.target >= 0 else 0
        if goal.kind == ON:
            lm = pot.scene.landmarks[goal.landmark]
            p.lm_lower, p.lm_upper = [float(v) for v in lm.lower], [float(v) for v in lm.upper]
        p.field_entity = [-2, -2]
        for k, (e, ((field, bias), origin)) in enumerate(pot._fields.items()):
            arr = _field(field)
            keep.append(arr)
            p.field_entity[k], p.field[k], p.bias[k] = e, arr[1], float(bias)
            p.origin[k] = [float(v) for v in np.asarray(origin, dtype=float)]
        if pot.dest_landmark >= 0:
            p.dest_field = geo._native[2][pot.dest_landmark][1]
    pot._native = (p, keep)
    return p


def evaluate(potentials: list, positions: np.ndarray, attached: np.ndarray) -> np.ndarray:
    """``[phi(positions, attached) for phi in potentials]`` in C (bit for bit ``Potential.__call__``); the Python
    reference for potentials the C code does not know."""
    if not native.AVAILABLE or not all(type(p) is P.Potential for p in potentials):
        return np.array([p(positions, attached) for p in potentials])
    ffi, lib = native.ffi, native.lib
    pos = ffi.from_buffer("double[]", np.ascontiguousarray(positions, dtype=np.float64))
    held = ffi.from_buffer("int64_t[]", np.ascontiguousarray(attached, dtype=np.int64))
    return np.array([lib.fl_potential(native_potential(p), pos, held) for p in potentials])


class PotentialValues:
    """``evaluate`` for one list of potentials asked at many states (a step's tables ask each agent's goal
    potentials at the end of every search): their C potentials gathered once, all evaluated in one call."""

    def __init__(self, potentials: list):
        self.potentials = list(potentials)
        self._pointers = None
        if native.AVAILABLE and self.potentials and all(type(p) is P.Potential for p in self.potentials):
            self._pointers = native.ffi.new("fl_pot *[]", [native_potential(p) for p in self.potentials])

    def __call__(self, positions: np.ndarray, attached: np.ndarray) -> np.ndarray:
        """``evaluate(potentials, positions, attached)``, bit for bit."""
        if self._pointers is None:
            return evaluate(self.potentials, positions, attached)
        ffi = native.ffi
        out = np.empty(len(self.potentials))
        native.lib.fl_potentials(self._pointers, len(self.potentials),
                                 ffi.from_buffer("double[]", np.ascontiguousarray(positions, dtype=np.float64)),
                                 ffi.from_buffer("int64_t[]", np.ascontiguousarray(attached, dtype=np.int64)),
                                 ffi.from_buffer("double[]", out))
        return out


class PhysicsTree:
    """The compiled :class:`~mcts.TransitionCache`: decision steps from one root for one agent and strength."""

    def __init__(self, sim: Simulator, root: WorldState, slot: int, strength: float, other_actions, depth: int):
        ffi, lib = native.ffi, native.lib
        m, n = len(sim.agent_indices), len(sim.scene.entities)
        acts = [9] * m
        for k, a in (other_actions or {}).items():
            acts[k] = int(a)
        arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in root[:4]]
        held = np.ascontiguousarray(root.attached, dtype=np.int64)
        tree = lib.fl_ptree_new(sim._world, slot, float(strength), ffi.new("int64_t[]", acts or [0]), m, n, depth,
                                *(ffi.from_buffer("double[]", a) for a in arrays), ffi.from_buffer("int64_t[]", held))
        if tree == ffi.NULL:  # pragma: no cover
            raise MemoryError("the compiled physics tree could not be created")
        self.tree = ffi.gc(tree, lib.fl_ptree_free)
        self.sim, self.depth, self.n, self.m = sim, depth, n, m

    @property
    def simulated(self) -> int:
        return int(native.lib.fl_ptree_simulated(self.tree))


def search(sim, root, slot, strength, potential, rng_key, *, config, other_actions=None, shared=None) -> tuple:
    """:func:`mcts.search` in C (the same arguments): the fields of its ``SearchResult`` (q, visits, best state,
    depth, transitions)."""
    ffi, lib = native.ffi, native.lib
    tree = shared.native if shared is not None else None
    if tree is None or tree.sim is not sim or tree.depth != config.depth:
        tree = PhysicsTree(sim, root, slot, strength, other_actions, config.depth)
        if shared is not None and shared.native is None:
            shared.native = tree
    n, m = tree.n, tree.m
    q = np.empty(N_ACTIONS)
    visits = np.empty(N_ACTIONS, dtype=np.int64)
    best = (np.empty((n, 2)), np.empty((n, 2)), np.empty(n), np.empty(n), np.empty(max(m, 1), dtype=np.int64))
    depth, transitions = ffi.new("int *"), ffi.new("int *")
    buf = ffi.from_buffer
    status = lib.fl_search(tree.tree, native_potential(potential), bit_generator(rng_key), config.simulations,
                           config.discount, config.exploration, buf("double[]", q), buf("int64_t[]", visits),
                           *(buf("double[]", a) for a in best[:4]), buf("int64_t[]", best[4]), depth, transitions)
    if status != 0:  # pragma: no cover
        raise MemoryError("the compiled search ran out of memory")
    state = best[:4] + (best[4][:m],)
    for arr in state:
        arr.setflags(write=False)
    return q, visits, WorldState(*state), int(depth[0]), int(transitions[0])
