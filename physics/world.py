"""The Flatland simulator: a pymunk world behind a functional face.

``reset(scene) -> WorldState`` and ``step(scene, state, actions, strengths) -> (WorldState, Frames)`` are
pure: the result depends only on the arguments. A :class:`Simulator` is the fast live form used by
planners (``restore`` a state, ``advance`` decision steps, read it back); the pymunk ``Space`` never leaves
this module.

Exactness. A :class:`WorldState` is taken at a decision boundary and holds everything the future depends
on: positions, velocities, angles, angular velocities and attachments. At every decision boundary the
simulator clears pymunk's contact cache and re-creates the grab joints, so the solver's warm-start
impulses never carry across a boundary; within a decision step contacts persist as usual. Restoring a
state therefore reproduces the original continuation bit for bit (tested), the cost of a restore is a few
microseconds (no unpickling, no rebuilding of walls), and a state read back from a stimulus file is as
exact as the one that produced it.

Speed. Planners call ``restore``/``advance``/``snapshot`` hundreds of thousands of times, so these call
Chipmunk's C functions directly (``pymunk._chipmunk.lib``) instead of pymunk's Python properties, and a
decision boundary already taken by ``restore`` is not taken again by the ``advance`` that follows. The
dynamics are pymunk's, unchanged: the results are bit-identical to going through pymunk's Python layer.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from typing import NamedTuple, Sequence

import numpy as np
import pymunk
from pymunk._chipmunk import lib as _cp

from flatland_ppl.errors import SettingsError

from . import native
from .actions import DIRECTIONS, N_ACTIONS, Action
from .params import DEFAULT_PARAMS, PhysicsParams
from .scene import SceneSpec, validate_scene

NO_ATTACHMENT = -1
_JOINT_ERROR_BIAS = 1e-6  # fraction of a grab joint's length error left after 1 s: a grab pulls the pair together


class WorldState(NamedTuple):
    """The world at a decision boundary. n = number of entities, m = number of agents."""

    positions: np.ndarray  # (n, 2) float64
    velocities: np.ndarray  # (n, 2) float64
    angles: np.ndarray  # (n,) float64
    angular_velocities: np.ndarray  # (n,) float64
    attached: np.ndarray  # (m,) int64: entity index each agent holds, or -1


class Frames(NamedTuple):
    """Recorded frames, with a leading frame axis F on every field of :class:`WorldState`."""

    positions: np.ndarray  # (F, n, 2)
    velocities: np.ndarray  # (F, n, 2)
    angles: np.ndarray  # (F, n)
    angular_velocities: np.ndarray  # (F, n)
    attached: np.ndarray  # (F, m)

    def state(self, frame: int) -> WorldState:
        """The world state recorded at ``frame``."""
        return frozen_state(*(np.array(field[frame]) for field in self))

    @staticmethod
    def concatenate(parts: Sequence["Frames"]) -> "Frames":
        return Frames(*(np.concatenate([p[k] for p in parts]) for k in range(len(Frames._fields))))


def frozen_state(positions, velocities, angles, angular_velocities, attached) -> WorldState:
    out = WorldState(
        np.asarray(positions, dtype=np.float64),
        np.asarray(velocities, dtype=np.float64),
        np.asarray(angles, dtype=np.float64),
        np.asarray(angular_velocities, dtype=np.float64),
        np.asarray(attached, dtype=np.int64),
    )
    for arr in out:
        arr.setflags(write=False)
    return out


class ReferenceSimulator:
    """A live world for one scene, in Python: the documented reference of :class:`Simulator` (which does the same
    in C, bit for bit; ``tests/physics/test_native.py`` compares them). Not thread-safe.

    ``restore(state)`` then ``advance(actions, strengths)`` is the exact transition of :func:`step`.
    """

    def __init__(self, scene: SceneSpec, params: PhysicsParams = DEFAULT_PARAMS):
        validate_scene(scene)
        self.scene = scene
        self.params = params
        self.agent_indices = scene.agent_indices
        self._radii = np.array([e.radius for e in scene.entities])
        space = pymunk.Space(threaded=False)
        space.damping = params.damping
        space.iterations = 10
        for wall in scene.all_walls():
            seg = pymunk.Segment(space.static_body, wall.start, wall.end, params.wall_radius)
            seg.elasticity = params.elasticity
            seg.friction = params.friction
            space.add(seg)
        self._n_static_shapes = len(space.shapes)
        self._bodies: list[pymunk.Body] = []
        self._shapes: list[pymunk.Circle] = []
        for ent in scene.entities:
            body = pymunk.Body(ent.mass, pymunk.moment_for_circle(ent.mass, 0.0, ent.radius))
            body.position = ent.position
            body.velocity = ent.velocity
            shape = pymunk.Circle(body, ent.radius)
            shape.elasticity = params.elasticity
            shape.friction = params.friction
            space.add(body)
            self._bodies.append(body)
            self._shapes.append(shape)
        space.add(*self._shapes)
        space.step(0.0)  # let pymunk run its one-off checks of the new bodies; later steps call Chipmunk directly
        self._space = space
        self._cspace = space._space
        self._cbodies = [b._body for b in self._bodies]
        self._cshapes = [sh._shape for sh in self._shapes]
        self._fresh = False  # a decision boundary was just taken and nothing has moved since
        self._masses = np.array([b.mass for b in self._bodies])
        self._attached = np.full(len(self.agent_indices), NO_ATTACHMENT, dtype=np.int64)
        self._joints: list[pymunk.Constraint | None] = [None] * len(self.agent_indices)

    # -- state in and out -------------------------------------------------------------------------------------

    def restore(self, state: WorldState) -> None:
        """Put the world exactly in ``state``."""
        for body, p, v, a, w in zip(self._cbodies, state.positions.tolist(), state.velocities.tolist(),
                                    state.angles.tolist(), state.angular_velocities.tolist()):
            _cp.cpBodySetPosition(body, p)
            _cp.cpBodySetVelocity(body, v)
            _cp.cpBodySetAngle(body, a)
            _cp.cpBodySetAngularVelocity(body, w)
        self._attached = np.array(state.attached, dtype=np.int64)
        self._boundary()

    def snapshot(self) -> WorldState:
        """The current state (valid at a decision boundary, i.e. between calls to ``advance``)."""
        return frozen_state(*self._read())

    def positions(self) -> np.ndarray:
        """Entity positions, shape (n, 2); cheaper than a full snapshot."""
        return np.array([_xy(_cp.cpBodyGetPosition(b)) for b in self._cbodies])

    def velocities(self) -> np.ndarray:
        """Entity velocities, shape (n, 2)."""
        return np.array([_xy(_cp.cpBodyGetVelocity(b)) for b in self._cbodies])

    @property
    def attached(self) -> np.ndarray:
        """Entity index held by each agent (-1 for none), shape (m,)."""
        return self._attached.copy()

    def _read(self):
        bodies = self._cbodies
        return (
            [_xy(_cp.cpBodyGetPosition(b)) for b in bodies],
            [_xy(_cp.cpBodyGetVelocity(b)) for b in bodies],
            [_cp.cpBodyGetAngle(b) for b in bodies],
            [_cp.cpBodyGetAngularVelocity(b) for b in bodies],
            self._attached.copy(),
        )

    def _boundary(self) -> None:
        """Decision boundary: drop contact cache and joint impulses; rebuild joints from ``_attached``."""
        space, cspace = self._space, self._cspace
        for joint in self._joints:
            if joint is not None:
                space.remove(joint)
        # the shapes stay in pymunk's Python-side bookkeeping; only Chipmunk forgets and re-indexes them
        for shape in self._cshapes:
            _cp.cpSpaceRemoveShape(cspace, shape)
        _cp.cpSpaceSetShapeIDCounter(cspace, self._n_static_shapes)
        _cp.cpSpaceSetTimestamp(cspace, 0)
        for shape in self._cshapes:
            _cp.cpSpaceAddShape(cspace, shape)
        self._joints = [None] * len(self.agent_indices)
        for k, target in enumerate(self._attached.tolist()):
            if target != NO_ATTACHMENT:
                self._attach(k, target)
        self._fresh = True

    def _attach(self, agent_slot: int, target: int) -> None:
        i = self.agent_indices[agent_slot]
        joint = pymunk.PinJoint(self._bodies[i], self._bodies[target])
        joint.distance = float(self._radii[i] + self._radii[target] + self.params.grab_gap)
        joint.collide_bodies = True
        joint.error_bias = _JOINT_ERROR_BIAS
        self._space.add(joint)
        self._joints[agent_slot] = joint
        self._attached[agent_slot] = target

    def predict(self, state: WorldState, actions: np.ndarray, strengths: np.ndarray) -> WorldState:
        """One decision step from ``state`` for each row of ``actions`` and ``strengths`` (k, m): the k next
        states, stacked on a leading axis (``positions`` (k, n, 2), ...)."""
        out = []
        for acts, forces in zip(np.asarray(actions).tolist(), np.asarray(strengths, dtype=float).tolist()):
            self.restore(state)
            self.advance(acts, forces)
            out.append(self.snapshot())
        return WorldState(*(np.stack([o[f] for o in out]) for f in range(5)))

    # -- dynamics ---------------------------------------------------------------------------------------------

    def _carried(self, agent_slot: int) -> list[tuple[int, float]]:
        """The entities an agent's force acts on and their shares: itself, plus what it holds."""
        i = self.agent_indices[agent_slot]
        held = int(self._attached[agent_slot])
        if held == NO_ATTACHMENT:
            return [(i, 1.0)]
        total = self._masses[i] + self._masses[held]
        return [(i, self._masses[i] / total), (held, self._masses[held] / total)]

    def grab_target(self, agent_slot: int) -> int:
        """The entity agent ``agent_slot`` would grab now (nearest within reach), or -1."""
        i = self.agent_indices[agent_slot]
        pos = self.positions()
        gaps = np.linalg.norm(pos - pos[i], axis=1) - self._radii - self._radii[i]
        gaps[i] = np.inf
        j = int(np.argmin(gaps))
        return j if gaps[j] <= self.params.grab_reach else NO_ATTACHMENT

    def advance(self, actions: Sequence[int], strengths: Sequence[float], *, record: bool = False) -> Frames | None:
        """Hold each agent's action for one decision step; return the recorded frames if ``record``."""
        params = self.params
        m = len(self.agent_indices)
        if len(actions) != m or len(strengths) != m:
            raise SettingsError(f"expected {m} actions and {m} strengths, got {len(actions)} and {len(strengths)}")
        if not self._fresh:
            self._boundary()
        self._fresh = False
        forces: list[tuple[float, float] | None] = []
        brakes: list[tuple[int, float]] = []
        for k, (a, f) in enumerate(zip(actions, strengths)):
            a = int(a)
            if not 0 <= a < N_ACTIONS:
                raise SettingsError(f"action {a} of agent {k} is outside 0..{N_ACTIONS - 1}")
            if a < 8:
                forces.append((float(f * DIRECTIONS[a, 0]), float(f * DIRECTIONS[a, 1])))
                continue
            forces.append(None)
            if a == Action.STOP:
                brakes.append((k, float(f)))
            elif a == Action.GRAB and self._attached[k] == NO_ATTACHMENT:
                target = self.grab_target(k)
                if target != NO_ATTACHMENT:
                    self._attach(k, target)
            elif a == Action.RELEASE and self._joints[k] is not None:
                self._space.remove(self._joints[k])
                self._joints[k] = None
                self._attached[k] = NO_ATTACHMENT
        # A held entity moves with its holder: the push (or brake) is shared in proportion to mass, so the pair
        # accelerates as one body of the summed mass instead of swinging on the joint.
        pushed: dict[int, list[float]] = {}  # entity -> force; Chipmunk zeroes forces after each step
        for k, f in enumerate(forces):
            if f is not None:
                for e, share in self._carried(k):
                    acc = pushed.setdefault(e, [0.0, 0.0])
                    acc[0] += f[0] * share
                    acc[1] += f[1] * share
        cbodies = self._cbodies
        pushed_c = [(cbodies[e], (fx, fy)) for e, (fx, fy) in pushed.items()]
        braked = [(cbodies[e], f * share, float(self._masses[e])) for k, f in brakes for e, share in self._carried(k)]
        frames = [] if record else None
        dt = params.dt
        cspace = self._cspace
        for s in range(params.steps_per_frame * params.frames_per_decision):
            for body, force in pushed_c:
                _cp.cpBodySetForce(body, force)
            for body, f, mass in braked:
                v = _cp.cpBodyGetVelocity(body)
                vx, vy = v.x, v.y
                speed = math.hypot(vx, vy)
                if speed > 0.0:
                    mag = min(f, mass * speed / dt) / speed
                    force = _cp.cpBodyGetForce(body)
                    _cp.cpBodySetForce(body, (force.x - mag * vx, force.y - mag * vy))
            _cp.cpSpaceStep(cspace, dt)
            if record and (s + 1) % params.steps_per_frame == 0:
                frames.append(self._read())
        if not record:
            return None
        return Frames(*(np.array([fr[k] for fr in frames]) for k in range(5)))


def _xy(v) -> tuple[float, float]:
    return (v.x, v.y)


class Simulator(ReferenceSimulator):
    """A live world for one scene, its transition compiled (``physics/native/world.c``): ``restore``,
    ``advance``, ``snapshot`` and ``grab_target`` run in C against pymunk's own Chipmunk functions and give the
    states of :class:`ReferenceSimulator` bit for bit. Without the compiled extension it is the reference.
    Not thread-safe; use one per thread or process.
    """

    def __init__(self, scene: SceneSpec, params: PhysicsParams = DEFAULT_PARAMS):
        super().__init__(scene, params)
        self._world = None
        if not native.usable():
            return
        ffi, lib = native.ffi, native.lib
        n, m = len(scene.entities), len(self.agent_indices)
        self._n, self._m = n, m
        self._keep = (  # the arrays the C world points into live as long as it does
            ffi.new("cpBody *[]", [native.cast("cpBody *", b) for b in self._cbodies]),
            ffi.new("cpShape *[]", [native.cast("cpShape *", sh) for sh in self._cshapes]),
            ffi.new("int[]", list(self.agent_indices) or [0]),
            ffi.new("double[]", self._radii.tolist()),
            ffi.new("double[]", self._masses.tolist()),
            ffi.new("double[]", DIRECTIONS[:8].ravel().tolist()),
        )
        bodies, shapes, agents, radii, masses, dirs = self._keep
        self._world = lib.fl_world_new(native.cast("cpSpace *", self._cspace), bodies, shapes, n, agents, m, radii,
                                       masses, self._n_static_shapes, params.dt, params.steps_per_frame,
                                       params.frames_per_decision, params.grab_gap, params.grab_reach,
                                       _JOINT_ERROR_BIAS, dirs)
        if self._world == ffi.NULL:  # pragma: no cover
            raise MemoryError("the compiled world could not be created")
        self._lib, self._ffi = lib, ffi
        self._actions = ffi.new("int64_t[]", max(m, 1))
        self._strengths = ffi.new("double[]", max(m, 1))

    def __del__(self):
        world = getattr(self, "_world", None)
        if world is not None:
            self._world = None
            self._lib.fl_world_free(world)  # removes its joints from the space, which is still alive here

    def restore(self, state: WorldState) -> None:
        if self._world is None:
            return super().restore(state)
        buf = self._ffi.from_buffer
        pos = np.ascontiguousarray(state.positions, dtype=np.float64)
        vel = np.ascontiguousarray(state.velocities, dtype=np.float64)
        ang = np.ascontiguousarray(state.angles, dtype=np.float64)
        angvel = np.ascontiguousarray(state.angular_velocities, dtype=np.float64)
        att = np.ascontiguousarray(state.attached, dtype=np.int64)
        self._lib.fl_world_restore(self._world, buf("double[]", pos), buf("double[]", vel), buf("double[]", ang),
                                   buf("double[]", angvel), buf("int64_t[]", att))

    def snapshot(self) -> WorldState:
        if self._world is None:
            return super().snapshot()
        n, m = self._n, self._m
        out = (np.empty((n, 2)), np.empty((n, 2)), np.empty(n), np.empty(n), np.empty(m, dtype=np.int64))
        buf = self._ffi.from_buffer
        self._lib.fl_world_read(self._world, buf("double[]", out[0]), buf("double[]", out[1]),
                                buf("double[]", out[2]), buf("double[]", out[3]), buf("int64_t[]", out[4]))
        for arr in out:
            arr.setflags(write=False)
        return WorldState(*out)

    def positions(self) -> np.ndarray:
        if self._world is None:
            return super().positions()
        out = np.empty((self._n, 2))
        null = self._ffi.NULL
        self._lib.fl_world_read(self._world, self._ffi.from_buffer("double[]", out), null, null, null, null)
        return out

    def velocities(self) -> np.ndarray:
        if self._world is None:
            return super().velocities()
        out = np.empty((self._n, 2))
        null = self._ffi.NULL
        self._lib.fl_world_read(self._world, null, self._ffi.from_buffer("double[]", out), null, null, null)
        return out

    @property
    def attached(self) -> np.ndarray:
        if self._world is None:
            return super().attached
        out = np.empty(self._m, dtype=np.int64)
        self._lib.fl_world_attached(self._world, self._ffi.from_buffer("int64_t[]", out))
        return out

    def grab_target(self, agent_slot: int) -> int:
        if self._world is None:
            return super().grab_target(agent_slot)
        return int(self._lib.fl_world_grab_target(self._world, agent_slot))

    def predict(self, state: WorldState, actions: np.ndarray, strengths: np.ndarray) -> WorldState:
        if self._world is None:
            return super().predict(state, actions, strengths)
        acts = np.ascontiguousarray(actions, dtype=np.int64)
        forces = np.ascontiguousarray(strengths, dtype=np.float64)
        k, m, n = len(acts), self._m, self._n
        if acts.shape != (k, m) or forces.shape != (k, m):
            raise SettingsError(f"predict: expected actions and strengths of shape (k, {m}), got {acts.shape} and "
                                f"{forces.shape}")
        if k and (acts.min() < 0 or acts.max() >= N_ACTIONS):
            raise SettingsError(f"predict: actions must be in 0..{N_ACTIONS - 1}")
        buf = self._ffi.from_buffer
        inputs = [np.ascontiguousarray(a, dtype=np.float64) for a in state[:4]]
        held = np.ascontiguousarray(state.attached, dtype=np.int64)
        out = WorldState(np.empty((k, n, 2)), np.empty((k, n, 2)), np.empty((k, n)), np.empty((k, n)),
                         np.empty((k, m), dtype=np.int64))
        self._lib.fl_world_predict(self._world, *(buf("double[]", a) for a in inputs), buf("int64_t[]", held), k,
                                   buf("int64_t[]", acts), buf("double[]", forces),
                                   *(buf("double[]", a) for a in out[:4]), buf("int64_t[]", out.attached))
        return out

    def advance(self, actions: Sequence[int], strengths: Sequence[float], *, record: bool = False) -> Frames | None:
        if self._world is None:
            return super().advance(actions, strengths, record=record)
        m = self._m
        if len(actions) != m or len(strengths) != m:
            raise SettingsError(f"expected {m} actions and {m} strengths, got {len(actions)} and {len(strengths)}")
        acts, forces = self._actions, self._strengths
        for k in range(m):
            a = int(actions[k])
            if not 0 <= a < N_ACTIONS:
                raise SettingsError(f"action {a} of agent {k} is outside 0..{N_ACTIONS - 1}")
            acts[k] = a
            forces[k] = float(strengths[k])
        null = self._ffi.NULL
        if not record:
            self._lib.fl_world_advance(self._world, acts, forces, null, null, null, null, null)
            return None
        n, f = self._n, self.params.frames_per_decision
        out = Frames(np.empty((f, n, 2)), np.empty((f, n, 2)), np.empty((f, n)), np.empty((f, n)),
                     np.empty((f, m), dtype=np.int64))
        buf = self._ffi.from_buffer
        self._lib.fl_world_advance(self._world, acts, forces, buf("double[]", out.positions),
                                   buf("double[]", out.velocities), buf("double[]", out.angles),
                                   buf("double[]", out.angular_velocities), buf("int64_t[]", out.attached))
        return out


# -- the functional face ---------------------------------------------------------------------------------------

_CACHE: "OrderedDict[tuple, Simulator]" = OrderedDict()
_CACHE_SIZE = 32


def simulator(scene: SceneSpec, params: PhysicsParams = DEFAULT_PARAMS) -> Simulator:
    """A cached :class:`Simulator` for ``scene`` (results never depend on the cache: restore is exact)."""
    key = (scene, params)
    sim = _CACHE.get(key)
    if sim is None:
        sim = Simulator(scene, params)
        _CACHE[key] = sim
        if len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    else:
        _CACHE.move_to_end(key)
    return sim


def reset(scene: SceneSpec, params: PhysicsParams = DEFAULT_PARAMS) -> WorldState:
    """The initial state of ``scene``: its entities' positions and velocities, no rotation, nothing held."""
    validate_scene(scene)
    n = len(scene.entities)
    return frozen_state(
        [e.position for e in scene.entities],
        [e.velocity for e in scene.entities],
        np.zeros(n),
        np.zeros(n),
        np.full(len(scene.agent_indices), NO_ATTACHMENT),
    )


def step(scene: SceneSpec, state: WorldState, actions: Sequence[int], strengths: Sequence[float], *,
         params: PhysicsParams = DEFAULT_PARAMS) -> tuple[WorldState, Frames]:
    """One decision step from ``state``: the next state and the frames recorded along the way."""
    sim = simulator(scene, params)
    sim.restore(state)
    frames = sim.advance(actions, strengths, record=True)
    return sim.snapshot(), frames


def rollout(scene: SceneSpec, actions: np.ndarray, strengths: Sequence[float], *,
            state: WorldState | None = None, params: PhysicsParams = DEFAULT_PARAMS) -> Frames:
    """Frames of a whole action sequence, shape of ``actions``: (n_decisions, m)."""
    actions = np.asarray(actions, dtype=np.int64)
    sim = simulator(scene, params)
    sim.restore(reset(scene, params) if state is None else state)
    return Frames.concatenate([sim.advance(a, strengths, record=True) for a in actions])
