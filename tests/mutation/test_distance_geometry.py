"""The geodesic distances on hand-built grids and scenes: the 8-connected graph without corner cutting against an
explicit enumeration of neighbours, walls' clearance at its boundary, disconnected rooms, boxes whose edges pass
through cell centres, and bilinear sampling that never extrapolates beyond the grid."""

import itertools
import math

import numpy as np
import pytest

from flatland_ppl.agents.planner.distance import (
    DistanceMap,
    _grid_graph,
    _segment_distances,
    distance_map,
    sample_point,
)
from flatland_ppl.physics import EntitySpec, SceneSpec, Wall

PROBE = EntitySpec("probe", "object", 0.1, "#000000", (1.0, 1.0))


def room(width=6.0, height=4.0, walls=(), wall_radius=0.2):
    return SceneSpec(width=width, height=height, walls=tuple(walls), landmarks=(), entities=(PROBE,),
                     wall_radius=wall_radius)


def graph_by_hand(free: np.ndarray, h: float) -> np.ndarray:
    """The symmetric weight matrix of the 8-connected free grid, neighbour by neighbour: two free cells that touch
    are joined (h apart along an axis, h*sqrt 2 across), and a diagonal step only if both cells it passes are free."""
    ny, nx = free.shape
    out = np.zeros((ny * nx, ny * nx))
    for i, j, di, dj in itertools.product(range(ny), range(nx), (-1, 0, 1), (-1, 0, 1)):
        k, m = i + di, j + dj
        if (di, dj) == (0, 0) or not (0 <= k < ny and 0 <= m < nx) or not (free[i, j] and free[k, m]):
            continue
        if di and dj and not (free[k, j] and free[i, m]):
            continue
        out[i * nx + j, k * nx + m] = h * math.hypot(di, dj)
    return out


@pytest.mark.parametrize("seed", range(6))
def test_the_grid_graph_joins_exactly_the_free_neighbours(seed):
    rng = np.random.default_rng(seed)
    free = rng.random((5, 6)) < (1.0 if seed == 0 else 0.7)
    graph = _grid_graph(free, 0.5).toarray()
    np.testing.assert_array_equal(graph + graph.T, graph_by_hand(free, 0.5))
    assert np.count_nonzero(graph) == np.count_nonzero(graph_by_hand(free, 0.5)) // 2  # each edge stored once


def test_a_diagonal_step_needs_both_cells_it_passes():
    free = np.array([[True, False], [True, True]])  # the step (0,0) -> (1,1) passes the blocked (0,1)
    graph = _grid_graph(free, 1.0).toarray()
    assert graph[0, 3] == 0.0 and graph[3, 0] == 0.0
    assert graph[0, 2] == 1.0 and graph[2, 3] == 1.0


def test_segment_distances_beyond_either_end_are_to_that_end():
    a, b = np.array([1.0, 1.0]), np.array([3.0, 1.0])
    points = np.array([[0.0, 1.0], [4.0, 2.0], [2.0, 3.0], [-2.0, 5.0], [7.0, 4.0]])
    np.testing.assert_allclose(_segment_distances(points, a, b), [1.0, math.sqrt(2.0), 2.0, 5.0, 5.0])
    # a segment of no length is its point
    np.testing.assert_allclose(_segment_distances(points, a, a.copy()), np.linalg.norm(points - a, axis=1))


def test_a_cell_exactly_at_the_clearance_is_free():
    # resolution 0.5: centres at x = 0.25, 0.75, ...; the inner wall at x = 2 is 0.25 from the centres at 1.75, 2.25
    scene = room(walls=[Wall((2.0, 0.0), (2.0, 4.0))])
    dmap = DistanceMap(scene, clearance=0.25)
    assert dmap.free.all()  # the centres 0.25 from the inner wall, and the outer ring 0.25 from the outer walls
    tighter = DistanceMap(scene, clearance=0.2500001)
    for blocked in (0, 3, 4, 11):
        assert not tighter.free[:, blocked].any()
    assert tighter.free[1:-1, 1:3].all() and tighter.free[1:-1, 5:11].all()


def test_the_clearance_given_is_the_clearance_used():
    scene = room()
    default = DistanceMap(scene)  # wall_radius 0.2 + 0.45: the outer ring of centres (0.25 from a wall) is blocked
    assert default.resolution == 0.5 and (default.ny, default.nx) == (8, 12)
    assert not default.free[0].any() and not default.free[:, 0].any() and default.free[1:-1, 1:-1].all()
    loose = DistanceMap(scene, clearance=0.1)
    assert loose.free.all()


def test_distance_map_keeps_the_scenes_wall_radius_and_the_resolution_asked():
    scene = room(wall_radius=0.6)  # clearance 1.05: centres 0.25 and 0.75 from the outer walls are blocked
    dmap = distance_map(scene, resolution=0.25)
    assert dmap.resolution == 0.25 and (dmap.ny, dmap.nx) == (16, 24)
    np.testing.assert_array_equal(dmap.free, DistanceMap(scene, resolution=0.25).free)
    assert not dmap.free[:4].any() and dmap.free[5:-5, 5:-5].all()


def test_rooms_without_a_door_are_a_large_finite_distance_apart():
    scene = room(width=8.0, height=4.0, walls=[Wall((4.0, 0.0), (4.0, 4.0))])
    dmap = DistanceMap(scene)
    left, right = 2 * dmap.nx + 2, 2 * dmap.nx + dmap.nx - 3  # row 2, columns 2 and nx-3
    same_side = dmap.all_pairs[left, left + 1]
    assert same_side == pytest.approx(0.5)
    assert dmap.unreachable == 5.0 * (8.0 + 4.0)
    assert dmap.all_pairs[left, right] == dmap.unreachable
    assert dmap.connected(float(same_side)) and dmap.connected(20.0)
    assert not dmap.connected(dmap.unreachable) and not dmap.connected(0.9 * dmap.unreachable)
    longest_real = dmap.all_pairs[dmap.all_pairs < dmap.unreachable].max()
    assert longest_real < 0.9 * dmap.unreachable


def test_a_box_whose_edges_pass_through_centres_holds_them():
    dmap = DistanceMap(room(), clearance=0.1)  # every cell free
    field = dmap.field_to_box((1.25, 1.25), (2.75, 2.25))  # centres 1.25..2.75 across, 1.25..2.25 up
    assert field.dtype == np.float64
    inside = field == 0.0
    assert inside.sum() == 4 * 3
    assert inside[2:5, 2:6].all()
    assert field[1, 2] == pytest.approx(0.5) and field[2, 6] == pytest.approx(0.5)


def test_a_points_field_mixes_its_four_neighbouring_cells():
    dmap = DistanceMap(room(), clearance=0.1)
    centre = dmap.centres[2, 3]
    np.testing.assert_array_equal(dmap.field_to_point(centre), dmap.field_from_cells([2 * dmap.nx + 3]))
    assert dmap.field_to_point(centre)[2, 3] == 0.0
    # 0.3 of a cell to the right and 0.6 up from that centre
    point = centre + np.array([0.3, 0.6]) * dmap.resolution
    cells = {(di, dj): dmap.field_from_cells([(2 + di) * dmap.nx + 3 + dj]) for di in (0, 1) for dj in (0, 1)}
    mix = 0.4 * 0.7 * cells[0, 0] + 0.4 * 0.3 * cells[0, 1] + 0.6 * 0.7 * cells[1, 0] + 0.6 * 0.3 * cells[1, 1]
    np.testing.assert_allclose(dmap.field_to_point(point), mix, rtol=1e-6)
    np.testing.assert_allclose(dmap.field_to_point(tuple(int(v) for v in (2, 1))),
                               dmap.field_to_point((2.0, 1.0)))


# -- bilinear sampling: any field, at the grid's edges and beyond them ------------------------------------------

def ramp_field(dmap):
    """A field that changes steeply along both axes, so that an edge cell differs from its neighbour."""
    iy, ix = np.mgrid[0:dmap.ny, 0:dmap.nx]
    return 1000.0 * ix + 10.0 * iy ** 2


def both_samplers(dmap, field, x, y):
    return dmap.sample(field, [(x, y)])[0], sample_point(dmap, field, x, y)


@pytest.mark.parametrize("i, j", [(0, 0), (0, 11), (7, 0), (7, 11), (3, 0), (0, 5), (7, 6), (4, 11)])
def test_sampling_at_a_centre_gives_that_cells_value(i, j):
    dmap = DistanceMap(room())
    field = ramp_field(dmap)
    x, y = dmap.centres[i, j]
    for value in both_samplers(dmap, field, x, y):
        assert value == pytest.approx(field[i, j], abs=1e-4)


@pytest.mark.parametrize("x, y", [(-3.0, 2.25), (9.0, 2.25), (3.25, -2.0), (3.25, 7.0), (-1.0, -1.0), (6.0, 4.0),
                                  (50.0, 50.0), (0.1, 3.95), (5.9, 0.25)])
def test_sampling_never_extrapolates_beyond_the_grid(x, y):
    dmap = DistanceMap(room())
    field = ramp_field(dmap)
    i = min(max(int(round(y / dmap.resolution - 0.5)), 0), dmap.ny - 1)
    j = min(max(int(round(x / dmap.resolution - 0.5)), 0), dmap.nx - 1)
    for value in both_samplers(dmap, field, x, y):
        assert field.min() <= value <= field.max()
        # beyond an edge (the other coordinate at a centre, or beyond an edge too): the value of the edge cell
        assert value == pytest.approx(field[i, j], abs=1e-4)


def test_sampling_between_centres_is_bilinear():
    dmap = DistanceMap(room())
    field = ramp_field(dmap)
    x0, y0 = dmap.centres[0, 0]
    x, y = x0 + 0.25 * 0.5, y0 + 0.5 * 0.5
    expected = 0.5 * (0.75 * field[0, 0] + 0.25 * field[0, 1]) + 0.5 * (0.75 * field[1, 0] + 0.25 * field[1, 1])
    for value in both_samplers(dmap, field, x, y):
        assert value == pytest.approx(expected, rel=1e-12)
    np.testing.assert_allclose(dmap.sample(field, [(1, 1)]), dmap.sample(field, [(1.0, 1.0)]))


@pytest.mark.parametrize("axis", [0, 1])
def test_a_field_rising_to_an_edge_is_never_exceeded_beyond_it(axis):
    dmap = DistanceMap(room())
    iy, ix = np.mgrid[0:dmap.ny, 0:dmap.nx]
    field = (1000.0 * ix if axis == 0 else 1000.0 * iy).astype(float)
    for x, y in [(50.0, 50.0), (6.0, 4.0), (5.99, 3.99), (50.0, 2.25), (3.25, 50.0)]:
        for value in both_samplers(dmap, field, x, y):
            assert value <= field.max()
