"""The planner stack: geodesic distances, objective potentials, MCTS, the hierarchical mixture, episodes."""

import math

import numpy as np
import pytest

from flatland_ppl.agents.episodes import run_episode
from flatland_ppl.agents.goals import ACTION_COSTS, Goal
from flatland_ppl.agents.planner.distance import distance_map, sample_point
from flatland_ppl.agents.planner.hierarchical import (
    DISTANCE_SCALE,
    AgentMind,
    PlannerConfig,
    candidate_objectives,
    plan,
    query_objective,
    softmax,
)
from flatland_ppl.agents.planner.mcts import MCTSConfig, search
from flatland_ppl.agents.planner.potentials import GRAB_COST, RELEASE_COST, Objective, Potential, geometry
from flatland_ppl.physics import N_ACTIONS, Action, default_scene, make_scene, reset, simulator

RED, GREEN, BLUE, YELLOW = range(4)
ORANGE, PURPLE, BALL = range(3)
NOTHING_HELD = np.array([-1, -1])
SMALL_MCTS = MCTSConfig(simulations=60, depth=3)
SMALL = PlannerConfig(mcts=MCTSConfig(simulations=30, depth=3))
SPLIT = "split-v-door-top"  # wall x=10 from y=0 to y=16, door at the top


def _scene(layout="empty", positions=((6.0, 10.0), (14.0, 10.0), (10.0, 4.0))):
    return make_scene(layout, positions=positions)


def _box_distance(scene, k, p):
    """Euclidean distance from point p to landmark k (0 inside)."""
    lm = scene.landmarks[k]
    dx = max(lm.lower[0] - p[0], 0.0, p[0] - lm.upper[0])
    dy = max(lm.lower[1] - p[1], 0.0, p[1] - lm.upper[1])
    return math.hypot(dx, dy)


def _potential(scene, goal, positions, attached=NOTHING_HELD, actor=ORANGE, owner=ORANGE, hinder=False):
    return Potential(scene, actor, Objective(goal, owner, hinder=hinder), np.asarray(positions, dtype=float),
                     np.asarray(attached))


def _ops(plan):
    return [(s.op, s.entity) for s in plan]


# -- 1. geodesic distances ------------------------------------------------------------------------------------------


def test_landmark_field_goes_around_the_wall():
    scene = _scene(SPLIT, ((4.0, 12.0), (15.0, 8.0), (7.0, 6.0)))
    dmap = distance_map(scene)
    lm = scene.landmarks[YELLOW]
    field = dmap.field_to_box(lm.lower, lm.upper)
    left, right = dmap.sample(field, [(8.0, 2.0), (12.0, 2.0)])
    assert _box_distance(scene, YELLOW, (8.0, 2.0)) == pytest.approx(7.0)
    # left of the wall the way leads up through the door at y > 16 and back down: > 2 * 14 room units
    assert left > 20.0
    assert left > 3 * _box_distance(scene, YELLOW, (8.0, 2.0))
    assert right == pytest.approx(3.0, abs=0.5)
    assert dmap.sample(field, [(17.5, 2.5)])[0] == 0.0  # inside the landmark


def test_landmark_field_is_nearly_euclidean_in_the_empty_room():
    scene = _scene()
    dmap = distance_map(scene)
    lm = scene.landmarks[YELLOW]
    field = dmap.field_to_box(lm.lower, lm.upper)
    for p in [(8.0, 2.0), (12.0, 2.0), (17.5, 12.0)]:
        assert dmap.sample(field, [p])[0] == pytest.approx(_box_distance(scene, YELLOW, p), abs=0.6)
    # everywhere: never shorter than Euclidean, longer by at most the 8-connected grid's factor plus a cell
    pts = np.random.default_rng(0).uniform(1.0, 19.0, size=(500, 2))
    geo = dmap.sample(field, pts)
    euc = np.array([_box_distance(scene, YELLOW, p) for p in pts])
    assert np.all(geo >= euc - 0.05)
    assert np.all(geo <= 1.09 * euc + 0.6)


def test_sample_point_equals_sample():
    scene = _scene(SPLIT, ((4.0, 12.0), (15.0, 8.0), (7.0, 6.0)))
    dmap = distance_map(scene)
    geo = geometry(scene)
    rng = np.random.default_rng(1)
    pts = rng.uniform(-1.0, 21.0, size=(300, 2))  # including points outside the room (clipped)
    for k, lm in enumerate(scene.landmarks):
        field = dmap.field_to_box(lm.lower, lm.upper)
        expected = dmap.sample(field, pts)
        fast = np.array([sample_point(dmap, field, x, y) for x, y in pts])
        fast_list = np.array([sample_point(dmap, geo.landmark_fields[k], x, y) for x, y in pts])
        np.testing.assert_allclose(fast, expected, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(fast_list, expected, rtol=1e-12, atol=1e-9)



def test_one_point_lookups_are_the_array_lookups_bit_for_bit():
    """``corner_of`` and ``sample_at`` (one point, Python floats) against ``_corner`` and ``sample`` (arrays), at
    random points, on cell centres and edges, and outside the room (clipped): every bit the same."""
    scene = _scene(SPLIT, ((4.0, 12.0), (15.0, 8.0), (7.0, 6.0)))
    dmap = distance_map(scene)
    field = dmap.field_to_point((7.3, 4.2))
    rng = np.random.default_rng(2)
    grid = [(0.25 + 0.5 * k, 0.5 * k) for k in range(41)]  # centres and edges of the cells
    pts = np.concatenate([rng.uniform(-1.0, 21.0, size=(300, 2)), np.array(grid), np.array([[0.0, 0.0], [20.0, 20.0]])])
    (i0, j0), (wy, wx) = dmap._corner(pts)
    for k, (x, y) in enumerate(pts):
        assert dmap.corner_of(float(x), float(y)) == (int(i0[k]), int(j0[k]), float(wy[k]), float(wx[k]))
    expected = dmap.sample(field, pts)
    got = np.array([dmap.sample_at(field, float(x), float(y)) for x, y in pts])
    assert np.array_equal(got, expected)


def test_a_point_field_is_the_mix_of_its_four_cells_and_its_rows_are_its_array():
    from flatland_ppl.agents.planner.potentials import FieldRows

    scene = _scene(SPLIT, ((4.0, 12.0), (15.0, 8.0), (7.0, 6.0)))
    dmap = distance_map(scene)
    p = (7.3, 4.2)
    (i0, j0), (wy, wx) = dmap._corner(np.array([p]))
    i0, j0, wy, wx = int(i0[0]), int(j0[0]), float(wy[0]), float(wx[0])
    mix = np.zeros(dmap.free.size)
    for di, dj, w in ((0, 0, (1 - wy) * (1 - wx)), (0, 1, (1 - wy) * wx), (1, 0, wy * (1 - wx)), (1, 1, wy * wx)):
        mix += w * dmap.all_pairs[(i0 + di) * dmap.nx + (j0 + dj)]
    assert np.array_equal(dmap.field_to_point(p), mix.reshape(dmap.ny, dmap.nx))
    geo = geometry(scene)
    rows, bias = geo.point_field(p)
    assert isinstance(rows, FieldRows) and rows._rows is None  # no rows until a Python look-up asks for them
    assert bias == dmap.sample(rows.array, [p])[0]
    assert sample_point(dmap, rows, 12.0, 9.0) == sample_point(dmap, rows.array.tolist(), 12.0, 9.0)
    assert rows._rows == rows.array.tolist() and len(rows) == dmap.ny

@pytest.mark.parametrize("p", [(7.3, 4.2), (10.0, 10.0), (3.1, 16.9), (12.6, 7.75)])
def test_point_field_is_zero_at_its_point_and_grows_with_distance(p):
    scene = _scene()
    geo = geometry(scene)
    field, bias = geo.point_field(p)
    assert bias >= 0.0
    assert sample_point(geo.dmap, field, p[0], p[1]) - bias == pytest.approx(0.0, abs=1e-9)
    for q in [(p[0] + 5.0, p[1]), (p[0], p[1] - 3.0), (p[0] + 4.0, p[1] + 4.0)]:
        if not (1.0 <= q[0] <= 19.0 and 1.0 <= q[1] <= 19.0):
            continue
        d = sample_point(geo.dmap, field, q[0], q[1]) - bias
        assert d == pytest.approx(math.dist(p, q), rel=0.09, abs=0.45)


def test_point_field_goes_around_the_wall():
    scene = _scene(SPLIT, ((4.0, 12.0), (15.0, 8.0), (7.0, 6.0)))
    geo = geometry(scene)
    field, bias = geo.point_field((12.0, 2.0))
    assert sample_point(geo.dmap, field, 8.0, 2.0) - bias > 20.0  # 4 units apart through the wall
    assert sample_point(geo.dmap, field, 14.0, 2.0) - bias == pytest.approx(2.0, abs=0.5)


# -- 2. potentials ------------------------------------------------------------------------------------------------


def test_potential_is_zero_exactly_when_achieved_and_nothing_held():
    scene = _scene(positions=((10.0, 10.0), (16.0, 16.0), (6.0, 6.0)))
    pos = reset(scene).positions.copy()
    self_yellow = _potential(scene, Goal("on", ORANGE, landmark=YELLOW), pos)
    ball_blue = _potential(scene, Goal("on", BALL, landmark=BLUE), pos)
    assert self_yellow(pos, NOTHING_HELD) < 0 and ball_blue(pos, NOTHING_HELD) < 0
    on = pos.copy()
    on[ORANGE] = (17.0, 3.0)
    assert self_yellow(on, NOTHING_HELD) == 0.0
    assert self_yellow(on, np.array([BALL, -1])) == pytest.approx(-RELEASE_COST)  # achieved but still holding
    just_off = pos.copy()
    just_off[ORANGE] = (14.95, 3.0)  # 0.05 left of the landmark
    assert -0.5 < self_yellow(just_off, NOTHING_HELD) < 0.0
    on = pos.copy()
    on[BALL] = (2.0, 2.0)
    assert ball_blue(on, NOTHING_HELD) == 0.0
    assert ball_blue(on, np.array([BALL, -1])) == pytest.approx(-RELEASE_COST)
    # the other agent holding something does not matter to the actor's potential
    assert ball_blue(on, np.array([-1, BALL])) == 0.0
    # random states: 0 iff achieved and the actor holds nothing, negative otherwise
    rng = np.random.default_rng(2)
    for _ in range(50):
        q = pos.copy()
        q[ORANGE] = rng.uniform(1.2, 18.8, 2)
        q[BALL] = rng.uniform(1.2, 18.8, 2)
        for goal, pot in ((Goal("on", ORANGE, landmark=YELLOW), self_yellow), (Goal("on", BALL, landmark=BLUE), ball_blue)):
            for held in (NOTHING_HELD, np.array([BALL, -1])):
                phi = pot(q, held)
                if goal.achieved(scene, q) and held[0] == -1:
                    assert phi == 0.0
                else:
                    assert phi < 0.0


def test_potential_rises_toward_the_landmark():
    scene = _scene(positions=((10.0, 10.0), (16.0, 16.0), (6.0, 6.0)))
    pos = reset(scene).positions.copy()
    pot = _potential(scene, Goal("on", ORANGE, landmark=YELLOW), pos)
    phis = []
    for t in np.linspace(0.0, 1.0, 6):  # (10, 10) -> (15, 5), the corner of the landmark
        q = pos.copy()
        q[ORANGE] = (10.0 + 5.0 * t - 0.1, 10.0 - 5.0 * t + 0.1)
        phis.append(pot(q, NOTHING_HELD))
    assert np.all(np.diff(phis) > 0.5)
    assert phis[0] == pytest.approx(-_box_distance(scene, YELLOW, (9.9, 10.1)), rel=0.1)
    # carrying the ball: moving both toward the ball's landmark raises phi
    held = np.array([BALL, -1])
    carry = _potential(scene, Goal("on", BALL, landmark=BLUE), pos, held)
    phis = []
    for t in np.linspace(0.0, 1.0, 5):
        q = pos.copy()
        q[BALL] = (8.0 - 4.0 * t, 8.0 - 4.0 * t)
        q[ORANGE] = q[BALL] + (2.22, 0.0)
        phis.append(carry(q, held))
    assert np.all(np.diff(phis[:-1]) > 0.5)
    assert phis[-1] == -RELEASE_COST  # on the landmark, still held: only the release is left


def test_potential_is_geodesic_behind_a_wall():
    """Left of the wall, walking up toward the door (away from the landmark) is progress."""
    scene = _scene(SPLIT, ((8.0, 2.0), (15.0, 12.0), (4.0, 12.0)))
    pos = reset(scene).positions.copy()
    pot = _potential(scene, Goal("on", ORANGE, landmark=YELLOW), pos)
    up = pos.copy()
    up[ORANGE] = (8.0, 8.0)
    down_right = pos.copy()
    down_right[ORANGE] = (8.5, 1.5)  # Euclidean-closer to the landmark
    assert pot(up, NOTHING_HELD) > pot(pos, NOTHING_HELD) + 5.0
    assert pot(pos, NOTHING_HELD) < -20.0
    assert pot(down_right, NOTHING_HELD) <= pot(pos, NOTHING_HELD) + 0.3


def test_holding_the_object_raises_its_potential():
    scene = _scene(positions=((8.3, 6.0), (16.0, 16.0), (6.0, 6.0)))  # agent touching the ball, gap 0.1
    pos = reset(scene).positions.copy()
    goal = Goal("on", BALL, landmark=BLUE)
    pot = _potential(scene, goal, pos)
    free, held = pot(pos, NOTHING_HELD), pot(pos, np.array([BALL, -1]))
    assert held > free
    assert held - free == pytest.approx(0.1 + GRAB_COST, abs=0.05)  # the gap to close plus the grab
    # far from the ball the difference is the whole way to it
    far = pos.copy()
    far[ORANGE] = (14.0, 6.0)
    assert pot(far, np.array([BALL, -1])) - pot(far, NOTHING_HELD) > 5.0


def test_hindering_potential_rises_as_the_object_moves_away():
    # purple hinders orange's goal "ball -> blue"; the ball moves on a circle around purple, away from blue
    scene = _scene(positions=((10.0, 10.0), (16.0, 16.0), (6.0, 6.0)))
    pos = reset(scene).positions.copy()
    goal = Goal("on", BALL, landmark=BLUE)
    hinder = _potential(scene, goal, pos, actor=PURPLE, owner=ORANGE, hinder=True)
    helpful = _potential(scene, goal, pos, actor=ORANGE, owner=ORANGE)
    r = math.dist((16.0, 16.0), (6.0, 6.0))
    prev_h, prev_o = hinder(pos, NOTHING_HELD), helpful(pos, NOTHING_HELD)
    for deg in (215.0, 205.0, 195.0):
        q = pos.copy()
        q[BALL] = (16.0 + r * math.cos(math.radians(deg)), 16.0 + r * math.sin(math.radians(deg)))
        h, o = hinder(q, NOTHING_HELD), helpful(q, NOTHING_HELD)
        assert o < prev_o  # the owner is worse off ...
        assert h > prev_h + 0.5  # ... which the hinderer likes
        prev_h, prev_o = h, o
    # and the hinderer is pulled toward the ball: moving away from it lowers its potential
    away = pos.copy()
    away[PURPLE] = (18.0, 18.0)
    assert hinder(away, NOTHING_HELD) < hinder(pos, NOTHING_HELD)


def test_symbolic_plan_labels():
    scene = _scene(positions=((14.0, 14.0), (16.0, 4.0), (6.0, 6.0)))
    pos = reset(scene).positions.copy()
    goal = Goal("on", BALL, landmark=BLUE)
    names = (scene.entity_names, scene.landmark_names)
    far = _potential(scene, goal, pos).plan
    assert _ops(far) == [("reach", BALL), ("grab", BALL), ("carry", BALL), ("release", BALL)]
    assert [s.describe(*names) for s in far] == ["reach(ball)", "grab(ball)", "carry(ball, blue)", "release(ball)"]
    near = pos.copy()
    near[ORANGE] = (8.3, 6.0)
    assert _ops(_potential(scene, goal, near).plan)[:1] == [("grab", BALL)]
    held = _potential(scene, goal, near, np.array([BALL, -1])).plan
    assert [s.describe(*names) for s in held] == ["carry(ball, blue)", "release(ball)"]
    on = near.copy()
    on[BALL] = (2.5, 2.5)
    on[ORANGE] = (4.72, 2.5)
    assert [s.describe(*names) for s in _potential(scene, goal, on, np.array([BALL, -1])).plan] == ["release(ball)"]
    assert _potential(scene, goal, on).plan == []


def test_potential_is_one_release_when_achieved_while_holding_something_else():
    # the ball is on blue; orange holds purple: the plan is one release, so phi should be -RELEASE_COST
    scene = _scene(positions=((8.0, 8.0), (10.02, 8.0), (2.5, 2.5)))
    pos = reset(scene).positions
    held = np.array([PURPLE, -1])
    pot = _potential(scene, Goal("on", BALL, landmark=BLUE), pos, held)
    assert [s.op for s in pot.plan] == ["release"]
    assert pot(pos, held) == pytest.approx(-RELEASE_COST)


# -- 3. MCTS ------------------------------------------------------------------------------------------------------

COMPASS_CASES = [  # (agent position, landmark, the move straight at it)
    ((6.0, 17.5), GREEN, Action.E), ((14.0, 17.5), RED, Action.W), ((17.5, 8.0), GREEN, Action.N),
    ((17.5, 12.0), YELLOW, Action.S), ((2.5, 8.0), RED, Action.N), ((2.5, 12.0), BLUE, Action.S),
    ((6.0, 2.5), YELLOW, Action.E), ((14.0, 2.5), BLUE, Action.W),
    ((8.0, 8.0), GREEN, Action.NE), ((12.0, 12.0), BLUE, Action.SW), ((12.0, 8.0), RED, Action.NW),
    ((8.0, 12.0), YELLOW, Action.SE),
]


def _others_out_of_the_way(pos):
    if abs(pos[0] - 10) < 3 and abs(pos[1] - 10) < 3:
        return (3.0, 10.0), (17.0, 10.0)
    if pos[1] > 11 or pos[1] < 9:
        return (10.0, 10.0), (10.0, 4.0) if pos[1] > 11 else (10.0, 16.0)
    return (10.0, 16.0), (10.0, 4.0)


def _search(scene, goal, state=None, strength=20.0, seed=0, config=SMALL_MCTS):
    state = reset(scene) if state is None else state
    pot = Potential(scene, scene.agent_indices[0], Objective(goal, scene.agent_indices[0]), state.positions,
                    state.attached)
    return pot, search(simulator(scene), state, 0, strength, pot, np.random.default_rng(seed), config=config)


@pytest.mark.parametrize("pos,landmark,best", COMPASS_CASES, ids=[c[2].name + str(i) for i, c in enumerate(COMPASS_CASES)])
def test_mcts_moves_straight_at_the_landmark(pos, landmark, best):
    scene = _scene(positions=(pos, *_others_out_of_the_way(pos)))
    _, r = _search(scene, Goal("on", ORANGE, landmark=landmark))
    assert int(np.argmax(r.q)) == best
    assert r.q[best] > r.q[Action.NOOP]
    assert r.q[(best + 4) % 8] < r.q[Action.NOOP]  # moving straight away is worse than waiting
    assert r.n_transitions == SMALL_MCTS.simulations  # one expansion per simulation in a tree this big
    assert 1 <= r.depth <= SMALL_MCTS.depth


def test_mcts_heads_for_the_door_not_the_landmark():
    scene = _scene(SPLIT, ((8.0, 2.0), (15.0, 12.0), (4.0, 12.0)))
    for seed in range(3):
        _, r = _search(scene, Goal("on", ORANGE, landmark=YELLOW), seed=seed)
        # N and NE shorten the 8-connected geodesic equally; E and SE point at the landmark through the wall
        assert int(np.argmax(r.q)) in (Action.N, Action.NE)
        assert r.q[Action.N] > max(r.q[Action.E], r.q[Action.SE], r.q[Action.S])


def test_depth_one_search_values_are_the_shaped_rewards():
    scene = _scene(positions=((6.0, 17.5), (10.0, 10.0), (10.0, 4.0)))
    state = reset(scene)
    pot, r = _search(scene, Goal("on", ORANGE, landmark=GREEN), config=MCTSConfig(simulations=30, depth=1))
    assert r.n_transitions == 10  # 12 actions, GRAB and RELEASE equivalent to NOOP here
    sim = simulator(scene)
    phi0 = pot(state.positions, state.attached)
    for a in range(10):
        sim.restore(state)
        sim.advance([a, Action.NOOP], [20.0, 1.0])
        s = sim.snapshot()
        assert r.q[a] == pytest.approx(pot(s.positions, s.attached) - phi0 - ACTION_COSTS[a], abs=1e-12)
    assert r.q[Action.GRAB] == r.q[Action.NOOP] == r.q[Action.RELEASE] == 0.0
    assert int(np.argmax(r.q)) == Action.E


@pytest.mark.parametrize("agent,landmark", [((12.3, 6.0), BLUE), ((7.7, 6.0), BLUE), ((10.0, 8.3), YELLOW)])
def test_mcts_grabs_the_ball_in_reach(agent, landmark):
    scene = _scene(positions=(agent, (10.0, 16.0), (10.0, 6.0)))  # gap to the ball 0.1
    _, r = _search(scene, Goal("on", BALL, landmark=landmark))
    assert int(np.argmax(r.q)) == Action.GRAB
    # grabbing is worth at least the grab cost saved (minus its action cost) more than waiting
    assert r.q[Action.GRAB] > r.q[Action.NOOP] + GRAB_COST - 0.1
    assert r.q[Action.RELEASE] == r.q[Action.NOOP]  # nothing held


def test_equivalent_actions_share_values():
    # nothing in reach, nothing held: GRAB and RELEASE do what NOOP does
    scene = _scene(positions=((14.0, 14.0), (16.0, 4.0), (6.0, 6.0)))
    _, r = _search(scene, Goal("on", BALL, landmark=BLUE))
    assert r.q[Action.GRAB] == r.q[Action.NOOP]
    assert r.q[Action.RELEASE] == r.q[Action.NOOP]
    assert r.visits[Action.GRAB] == r.visits[Action.NOOP]
    # holding the ball on its landmark: GRAB does nothing, RELEASE finishes the goal
    scene = _scene(positions=((4.72, 2.5), (10.0, 16.0), (2.5, 2.5)))
    state = reset(scene)._replace(attached=np.array([BALL, -1]))
    _, r = _search(scene, Goal("on", BALL, landmark=BLUE), state=state)
    assert r.q[Action.GRAB] == r.q[Action.NOOP]
    assert int(np.argmax(r.q)) == Action.RELEASE
    assert r.q[Action.RELEASE] == pytest.approx(RELEASE_COST - ACTION_COSTS[Action.RELEASE], abs=0.05)


def test_search_is_deterministic_and_independent_of_the_simulator_history():
    scene = _scene(positions=((6.0, 17.5), (10.0, 10.0), (10.0, 4.0)))
    goal = Goal("on", ORANGE, landmark=GREEN)
    _, a = _search(scene, goal, seed=5)
    sim = simulator(scene)
    sim.restore(reset(scene))
    for _ in range(5):
        sim.advance([Action.SE, Action.GRAB], [30.0, 30.0])  # leave the cached simulator elsewhere
    _, b = _search(scene, goal, seed=5)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.visits, b.visits)
    np.testing.assert_array_equal(a.best_state.positions, b.best_state.positions)


# -- 4. determinism of the planner and of episodes ------------------------------------------------------------------


def _social_minds():
    return (AgentMind(Goal("on", BALL, landmark=BLUE), 20.0, (0.0, 1.0)),
            AgentMind(Goal("on", PURPLE, landmark=GREEN), 20.0, (-1.0, 0.0)))


def test_plan_is_deterministic_given_the_seed():
    scene = default_scene()
    state = reset(scene)
    minds = _social_minds()
    for slot in (0, 1):
        a = plan(scene, state, slot, minds, np.random.default_rng(7), config=SMALL)
        moved = state._replace(positions=state.positions + np.array([[1.0, 0.0], [0.0, 1.0], [0.5, 0.5]]))
        plan(scene, moved, slot, minds, np.random.default_rng(8), config=SMALL)  # disturb the cached simulator
        b = plan(scene, state, slot, minds, np.random.default_rng(7), config=SMALL)
        np.testing.assert_array_equal(a.action_probs, b.action_probs)
        np.testing.assert_array_equal(a.objective_probs, b.objective_probs)
        assert a.subgoals == b.subgoals and a.n_transitions == b.n_transitions


def test_run_episode_is_deterministic_given_the_seed():
    scene = default_scene()
    minds = _social_minds()
    a = run_episode(scene, minds, np.random.default_rng(1), n_decisions=10, config=SMALL)
    b = run_episode(scene, minds, np.random.default_rng(1), n_decisions=10, config=SMALL)
    for fa, fb in zip(a.frames, b.frames):
        np.testing.assert_array_equal(fa, fb)
    np.testing.assert_array_equal(a.actions, b.actions)
    np.testing.assert_array_equal(a.chosen_objectives, b.chosen_objectives)
    assert a.subgoals == b.subgoals and a.n_transitions == b.n_transitions
    assert a.frames.positions.shape == (30, 3, 2) and a.actions.shape == (10, 2)
    assert a.objective_labels == (("ball → blue", "help purple: purple → green"),
                                  ("self → green", "hinder orange: ball → blue"))
    # the agents did move
    assert np.abs(a.frames.positions[-1, :2] - a.frames.positions[0, :2]).max() > 0.05


# -- 5. the mixture over objectives (Eq. 3) -------------------------------------------------------------------------


def test_action_probs_are_the_mixture_over_objectives():
    scene = default_scene()
    state = reset(scene)
    minds = _social_minds()
    for slot in (0, 1):
        r = plan(scene, state, slot, minds, np.random.default_rng(3), config=SMALL)
        assert len(r.objectives) == 2 and r.action_probs_by_objective.shape == (2, N_ACTIONS)
        np.testing.assert_allclose(r.action_probs, r.objective_probs @ r.action_probs_by_objective, atol=1e-15)
        assert r.action_probs.sum() == pytest.approx(1.0, abs=1e-12)
        assert r.objective_probs.sum() == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(r.action_probs_by_objective.sum(axis=1), 1.0, atol=1e-12)
        assert np.all(r.action_probs >= SMALL.lapse / N_ACTIONS - 1e-15)
        assert np.all(r.action_probs_by_objective >= SMALL.lapse / N_ACTIONS - 1e-15)
        np.testing.assert_allclose(r.objective_probs, softmax(r.objective_values, SMALL.objective_temperature))
        # replay the motion-planner queries in the planner's order with the same key stream
        rng = np.random.default_rng(3)
        actor = scene.agent_indices[slot]
        own = Potential(scene, actor, Objective(minds[slot].goal, actor), state.positions, state.attached)
        for k, obj in enumerate(r.objectives):
            _, res = query_objective(scene, state, slot, obj, minds[slot].strength, rng, config=SMALL)
            expected = (1 - SMALL.lapse) * softmax(res.q, SMALL.action_temperature) + SMALL.lapse / N_ACTIONS
            np.testing.assert_allclose(r.action_probs_by_objective[k], expected, atol=1e-12)
            if k == 0:  # the own objective's value: own progress plus alpha-weighted progress of the other
                other = 1 - slot
                theirs = Potential(scene, scene.agent_indices[other], Objective(minds[other].goal,
                                   scene.agent_indices[other]), state.positions, state.attached)
                end = res.best_state
                u = ((own(end.positions, end.attached) - own(state.positions, state.attached))
                     + minds[slot].alpha[other] * (theirs(end.positions, end.attached)
                                                   - theirs(state.positions, state.attached))) / DISTANCE_SCALE
                assert r.objective_values[0] == pytest.approx(u, abs=1e-12)


def test_candidate_objectives():
    scene = default_scene()
    g0, g1 = Goal("on", BALL, landmark=BLUE), Goal("on", PURPLE, landmark=GREEN)
    neutral = (AgentMind(g0, 20.0, (0.0, 0.0)), AgentMind(g1, 20.0, (0.0, 0.0)))
    assert candidate_objectives(scene, 0, neutral) == (Objective(g0, ORANGE),)
    assert candidate_objectives(scene, 1, neutral) == (Objective(g1, PURPLE),)
    assert candidate_objectives(scene, 0, (AgentMind(g0, 20.0, ()), neutral[1])) == (Objective(g0, ORANGE),)
    assert candidate_objectives(scene, 0, (AgentMind(g0, 20.0, (3.0, 0.0)), neutral[1])) == (Objective(g0, ORANGE),)
    friendly = (AgentMind(g0, 20.0, (0.0, 0.5)), neutral[1])
    assert candidate_objectives(scene, 0, friendly) == (Objective(g0, ORANGE), Objective(g1, PURPLE, hinder=False))
    adversarial = (neutral[0], AgentMind(g1, 20.0, (-0.5, 0.0)))
    assert candidate_objectives(scene, 1, adversarial) == (Objective(g1, PURPLE), Objective(g0, ORANGE, hinder=True))
    r = plan(scene, reset(scene), 0, neutral, np.random.default_rng(0), config=SMALL)
    assert len(r.objectives) == 1 and r.objective_probs.tolist() == [1.0]
    np.testing.assert_array_equal(r.action_probs, r.action_probs_by_objective[0])


# -- 6. planning agents achieve simple goals -----------------------------------------------------------------------


@pytest.mark.parametrize("landmark", [RED, BLUE])  # both in orange's (left) room of the default scene
def test_agent_reaches_a_landmark_in_its_room(landmark):
    scene = default_scene()
    goal = Goal("on", ORANGE, landmark=landmark)
    minds = (AgentMind(goal, 20.0, (0.0, 0.0)), AgentMind(Goal("on", PURPLE, landmark=GREEN), 20.0, (0.0, 0.0)))
    ep = run_episode(scene, minds, np.random.default_rng(0), n_decisions=60)
    assert ep.success_frame[0] >= 0
    assert goal.achieved(scene, ep.frames.positions[ep.success_frame[0]])
    assert not goal.achieved(scene, reset(scene).positions)


def test_agent_fetches_the_ball_to_blue():
    scene = default_scene()
    goal = Goal("on", BALL, landmark=BLUE)
    minds = (AgentMind(goal, 20.0, (0.0, 0.0)), AgentMind(Goal("on", PURPLE, landmark=GREEN), 20.0, (0.0, 0.0)))
    ep = run_episode(scene, minds, np.random.default_rng(0), n_decisions=100)
    assert ep.success_frame[0] >= 0
    assert goal.achieved(scene, ep.frames.positions[ep.success_frame[0]])
    assert (ep.frames.attached[:, 0] == BALL).any()  # it carried the ball there
    assert Action.GRAB in ep.actions[:, 0]


def test_a_shared_transition_cache_changes_no_search_result_only_the_physics_simulated():
    """Searches for different objectives from one root share their physics exactly (tables stay bit-identical)."""
    from flatland_ppl.agents.planner.mcts import TransitionCache

    scene = _scene(SPLIT, ((8.0, 2.0), (15.0, 12.0), (4.0, 12.0)))
    state = reset(scene)
    objectives = [Objective(Goal("on", ORANGE, landmark=k), ORANGE) for k in range(4)]
    objectives += [Objective(Goal("on", BALL, landmark=BLUE), PURPLE, hinder=True)]
    shared = TransitionCache(state, 0, 30.0)
    total = 0
    for k, obj in enumerate(objectives):
        pot = Potential(scene, ORANGE, obj, state.positions, state.attached)
        alone = search(simulator(scene), state, 0, 30.0, pot, np.random.default_rng(k), config=SMALL_MCTS)
        with_cache = search(simulator(scene), state, 0, 30.0, pot, np.random.default_rng(k), config=SMALL_MCTS,
                            shared=shared)
        np.testing.assert_array_equal(alone.q, with_cache.q)
        np.testing.assert_array_equal(alone.visits, with_cache.visits)
        assert alone.n_transitions == with_cache.n_transitions
        for a, b in zip(alone.best_state, with_cache.best_state):
            np.testing.assert_array_equal(a, b)
        total += alone.n_transitions
    assert shared.simulated < 0.8 * total  # the first level (at least) is simulated once for all objectives


def test_a_transition_cache_refuses_another_root_agent_or_strength():
    from flatland_ppl.agents.planner.mcts import TransitionCache

    scene = _scene()
    state = reset(scene)
    pot = Potential(scene, ORANGE, Objective(Goal("on", ORANGE, landmark=RED), ORANGE), state.positions,
                    state.attached)
    for cache in (TransitionCache(state, 1, 30.0), TransitionCache(state, 0, 20.0),
                  TransitionCache(reset(scene), 0, 30.0), TransitionCache(state, 0, 30.0, {1: int(Action.N)})):
        with pytest.raises(ValueError, match="shared TransitionCache was built for another root"):
            search(simulator(scene), state, 0, 30.0, pot, np.random.default_rng(0), config=SMALL_MCTS, shared=cache)
