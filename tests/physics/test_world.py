"""The simulator: determinism, exact restore, grab/release, actions, friction, layouts."""

import hashlib
import subprocess
import sys

import numpy as np
import pytest

from flatland_ppl.physics import (
    DEFAULT_PARAMS,
    DIRECTIONS,
    LAYOUTS,
    MOVE_ACTIONS,
    Action,
    PhysicsParams,
    SceneError,
    Simulator,
    default_scene,
    layout_walls,
    make_scene,
    reset,
    rollout,
    step,
)
from flatland_ppl.physics.scene import validate_scene

STRENGTHS = [20.0, 20.0]


def _random_actions(seed, n=60):
    rng = np.random.default_rng(seed)
    acts = rng.integers(0, 12, size=(n, 2))
    acts[:15] = [0, 4]  # run the two agents into each other first
    return acts


def _collision_scene():
    return make_scene("empty", positions=((6.0, 10.0), (14.0, 10.0), (10.0, 13.0)))


def _digest(frames):
    h = hashlib.sha256()
    for arr in frames:
        h.update(np.ascontiguousarray(arr).tobytes())
    return h.hexdigest()


def test_frames_have_documented_shapes():
    frames = rollout(default_scene(), _random_actions(0, 10), STRENGTHS)
    assert frames.positions.shape == (30, 3, 2) and frames.angles.shape == (30, 3)
    assert frames.attached.shape == (30, 2) and frames.attached.dtype == np.int64
    assert DEFAULT_PARAMS.fps == pytest.approx(30.0)
    assert 100 * DEFAULT_PARAMS.frames_per_decision == 300  # a 10 s stimulus is 300 frames


def test_deterministic_across_processes():
    code = (
        "import numpy as np, hashlib\n"
        "from physics import rollout, make_scene\n"
        "rng = np.random.default_rng(7); acts = rng.integers(0, 12, size=(60, 2)); acts[:15] = [0, 4]\n"
        "sc = make_scene('empty', positions=((6.0, 10.0), (14.0, 10.0), (10.0, 13.0)))\n"
        "fr = rollout(sc, acts, [20.0, 20.0])\n"
        "h = hashlib.sha256()\n"
        "[h.update(np.ascontiguousarray(a).tobytes()) for a in fr]\n"
        "print(h.hexdigest())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=".")
    acts = np.random.default_rng(7).integers(0, 12, size=(60, 2))
    acts[:15] = [0, 4]
    assert out.stdout.strip() == _digest(rollout(_collision_scene(), acts, STRENGTHS))


def test_restore_after_contacts_is_bit_identical():
    scene = _collision_scene()
    acts = _random_actions(1)
    frames = rollout(scene, acts, STRENGTHS)
    radii = np.array([e.radius for e in scene.entities])
    gap = np.linalg.norm(frames.positions[:, 0] - frames.positions[:, 1], axis=1) - radii[0] - radii[1]
    first_contact = int(np.argmax(gap < 0.01))
    assert gap[first_contact] < 0.01, "the agents must collide for this test to mean anything"
    k = first_contact // 3 + 1  # a decision boundary during or just after the contact
    state = frames.state(3 * k - 1)
    used = Simulator(scene)  # a simulator with an unrelated history
    used.restore(reset(scene))
    for a in acts[::-1][:20]:
        used.advance(a, [30.0, 5.0])
    used.restore(state)
    again = [used.advance(a, STRENGTHS, record=True) for a in acts[k:]]
    for field, original in zip(frames._fields, frames):
        replay = np.concatenate([getattr(fr, field) for fr in again])
        assert np.array_equal(replay, original[3 * k:]), field
    # the functional face gives the same
    nxt, fr = step(scene, state, acts[k], STRENGTHS)
    assert np.array_equal(fr.positions, frames.positions[3 * k:3 * k + 3])
    assert np.array_equal(nxt.positions, frames.positions[3 * k + 2])


def test_states_are_immutable():
    state = reset(default_scene())
    with pytest.raises(ValueError):
        state.positions[0, 0] = 1.0


def _touching_scene():
    # orange touches the ball (gap 0.1 < reach 0.3); purple is far away
    return make_scene("empty", positions=((6.0, 10.0), (16.0, 16.0), (8.3, 10.0)), radii=(1.0, 1.0, 1.2))


def test_grab_attaches_and_pair_keeps_distance_then_release_frees():
    scene = _touching_scene()
    radii = [e.radius for e in scene.entities]
    acts = [[Action.GRAB, Action.NOOP]] + [[Action.N, Action.NOOP]] * 15 + [[Action.RELEASE, Action.NOOP]] \
        + [[Action.N, Action.NOOP]] * 15
    frames = rollout(scene, np.array(acts), STRENGTHS)
    held = frames.attached[:, 0]
    assert (held[: 16 * 3] == 2).all() and (held[16 * 3:] == -1).all()
    dist = np.linalg.norm(frames.positions[:, 0] - frames.positions[:, 2], axis=1)
    pin = radii[0] + radii[2] + DEFAULT_PARAMS.grab_gap
    assert np.abs(dist[3:16 * 3] - pin).max() < 0.02
    assert frames.positions[16 * 3 - 1, 2, 1] > 10.3, "the held ball is dragged north"
    free = rollout(scene, np.array(acts[1:16]), STRENGTHS)
    assert frames.positions[16 * 3 - 1, 0, 1] < free.positions[-1, 0, 1], "dragging the ball slows the agent"
    assert dist[-1] > pin + 1.0, "after release the agent leaves the ball behind"


def test_grab_out_of_reach_does_nothing():
    scene = make_scene("empty", positions=((6.0, 10.0), (16.0, 16.0), (9.0, 10.0)))
    frames = rollout(scene, np.array([[Action.GRAB, Action.GRAB]] * 3), STRENGTHS)
    assert (frames.attached == -1).all()
    assert np.array_equal(frames.positions[-1], reset(scene).positions)


@pytest.mark.parametrize("action", MOVE_ACTIONS)
def test_each_move_accelerates_in_its_direction_stronger_more(action):
    scene = default_scene()
    speeds = []
    for f in (10.0, 20.0, 30.0):
        nxt, _ = step(scene, reset(scene), [action, Action.NOOP], [f, 20.0])
        v = nxt.velocities[0]
        assert v @ DIRECTIONS[action] / np.linalg.norm(v) > 0.999
        speeds.append(np.linalg.norm(v))
    assert speeds[0] < speeds[1] < speeds[2]


def test_bodies_come_to_rest_and_stop_brakes_faster():
    base = default_scene()
    scene = base.with_positions([e.position for e in base.entities], [(3.0, 1.0), (-2.0, 0.0), (0.0, 2.0)])
    coast = rollout(scene, np.array([[Action.NOOP, Action.NOOP]] * 50), STRENGTHS)
    assert np.linalg.norm(coast.velocities[-1], axis=1).max() < 1e-2
    braked = rollout(scene, np.array([[Action.STOP, Action.STOP]] * 5), STRENGTHS)
    coasted = coast.velocities[14]
    assert np.linalg.norm(braked.velocities[-1, :2], axis=1).max() < 0.5 * np.linalg.norm(coasted[:2], axis=1).min()


def test_walls_block_movement():
    scene = make_scene("split-v-closed", positions=((7.0, 10.0), (14.0, 10.0), (4.0, 4.0)))
    frames = rollout(scene, np.array([[Action.E, Action.NOOP]] * 40), STRENGTHS)
    assert frames.positions[:, 0, 0].max() < 10.0 - scene.wall_radius - 1.0 + 0.1


def test_layout_catalogue():
    assert len(LAYOUTS) >= 10
    walls = {layout_walls(name) for name in LAYOUTS}
    assert len(walls) == len(LAYOUTS), "every named layout is distinct"
    for name in LAYOUTS:
        validate_scene(make_scene(name, positions=((3.0, 8.0), (17.0, 8.0), (3.0, 12.5))))


@pytest.mark.parametrize("kwargs, message", [
    ({"dt": 0.0}, "dt"), ({"steps_per_frame": 0}, "steps_per_frame"), ({"damping": 1.5}, "damping"),
])
def test_bad_physics_parameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PhysicsParams(**kwargs)


@pytest.mark.parametrize("positions, message", [
    (((0.5, 10.0), (14.0, 10.0), (10.0, 4.0)), "outside"),
    (((10.0, 5.0), (14.0, 10.0), (4.0, 4.0)), "inside wall"),
    (((6.0, 10.0), (6.5, 10.0), (4.0, 4.0)), "overlap"),
])
def test_bad_scenes(positions, message):
    with pytest.raises(SceneError, match=message):
        make_scene("split-v-closed", positions=positions)


def test_unknown_layout_and_bad_action():
    with pytest.raises(SceneError, match="unknown layout 'nope'"):
        make_scene("nope")
    sim = Simulator(default_scene())
    with pytest.raises(ValueError, match="outside 0..11"):
        sim.advance([12, 0], STRENGTHS)
    with pytest.raises(ValueError, match="expected 2 actions"):
        sim.advance([0], STRENGTHS)
