"""Wall-aware (geodesic) distances in a scene: around walls and through doors.

The room is covered by a grid (``resolution`` room units); cells closer than ``clearance`` to a wall are
blocked. All-pairs shortest paths on the 8-connected free grid are computed once per wall layout (about
0.3 s at the default 0.5 resolution) and cached. Fields are made smooth by bilinear interpolation so that
small moves change the distance, which the motion planner's rewards rely on.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from flatland_ppl.physics import SceneSpec


class DistanceMap:
    """Geodesic distances for one wall layout; ``field_*`` return arrays of shape (ny, nx)."""

    def __init__(self, scene: SceneSpec, *, resolution: float = 0.5, clearance: float | None = None):
        self.resolution = h = float(resolution)
        self.width, self.height = scene.width, scene.height
        self.nx, self.ny = int(round(scene.width / h)), int(round(scene.height / h))
        clearance = scene.wall_radius + 0.45 if clearance is None else clearance
        xs = (np.arange(self.nx) + 0.5) * h
        ys = (np.arange(self.ny) + 0.5) * h
        self.centres = np.stack(np.meshgrid(xs, ys), axis=-1)  # (ny, nx, 2)
        free = np.ones((self.ny, self.nx), dtype=bool)
        for wall in scene.all_walls():
            d = _segment_distances(self.centres.reshape(-1, 2), np.array(wall.start), np.array(wall.end))
            free &= (d >= clearance).reshape(self.ny, self.nx)
        self.free = free
        self._graph = _grid_graph(free, h)
        # scipy is imported where a map is built (0.3 s): the command line's process imports the planner, builds none
        from scipy.ndimage import distance_transform_edt

        # every blocked cell borrows the distances of its nearest free cell
        _, (iy, ix) = distance_transform_edt(~free, return_indices=True)
        self._nearest_free = (iy * self.nx + ix).ravel()
        self._all_pairs: np.ndarray | None = None
        self.unreachable = 5.0 * (scene.width + scene.height)  # "distance" between disconnected rooms

    def connected(self, distance: float) -> bool:
        """Whether a distance from these fields is a real path (not the disconnected-rooms stand-in)."""
        return distance < 0.9 * self.unreachable

    # -- raw distances between cells -----------------------------------------------------------------------------

    @property
    def all_pairs(self) -> np.ndarray:
        """(ny*nx, ny*nx) geodesic distances between cell centres (blocked cells via their nearest free cell)."""
        if self._all_pairs is None:
            from scipy.sparse.csgraph import dijkstra

            free_idx = np.flatnonzero(self.free.ravel())
            sub = self._graph[free_idx][:, free_idx]
            d_free = dijkstra(sub, directed=False)
            # rooms with no door between them: a large finite distance keeps rewards finite and ordered
            d_free[~np.isfinite(d_free)] = self.unreachable
            full = np.full(self.free.size, -1, dtype=np.int64)
            full[free_idx] = np.arange(len(free_idx))
            rows = full[self._nearest_free]
            self._all_pairs = d_free[np.ix_(rows, rows)].astype(np.float32)
        return self._all_pairs

    def field_from_cells(self, cells: np.ndarray) -> np.ndarray:
        """Distance from the nearest of ``cells`` (flat indices) to every cell, shape (ny, nx)."""
        free_cells = np.unique(self._nearest_free[np.asarray(cells).ravel()])
        return self.all_pairs[free_cells].min(axis=0).reshape(self.ny, self.nx)

    # -- fields ------------------------------------------------------------------------------------------------

    def field_to_box(self, lower, upper) -> np.ndarray:
        """Distance to an axis-aligned box (0 inside it), e.g. a landmark."""
        inside = ((self.centres[..., 0] >= lower[0]) & (self.centres[..., 0] <= upper[0])
                  & (self.centres[..., 1] >= lower[1]) & (self.centres[..., 1] <= upper[1]))
        field = self.field_from_cells(np.flatnonzero(inside.ravel()))
        return np.where(inside, 0.0, field).astype(np.float64)

    def field_to_point(self, point) -> np.ndarray:
        """Distance to a point: the interpolated mix of the fields of its four neighbouring cells."""
        i0, j0, wy, wx = self.corner_of(float(point[0]), float(point[1]))
        ap = self.all_pairs
        out = np.zeros(self.free.size)
        for di, dj, w in ((0, 0, (1 - wy) * (1 - wx)), (0, 1, (1 - wy) * wx), (1, 0, wy * (1 - wx)), (1, 1, wy * wx)):
            if w > 0:
                out += w * ap[(i0 + di) * self.nx + (j0 + dj)]
        return out.reshape(self.ny, self.nx)

    # -- lookups -----------------------------------------------------------------------------------------------

    def _corner(self, points: np.ndarray):
        h = self.resolution
        gx = np.clip(points[:, 0] / h - 0.5, 0, self.nx - 1 - 1e-9)
        gy = np.clip(points[:, 1] / h - 0.5, 0, self.ny - 1 - 1e-9)
        j0, i0 = np.minimum(gx.astype(int), self.nx - 2), np.minimum(gy.astype(int), self.ny - 2)
        return (i0, j0), (gy - i0, gx - j0)

    def corner_of(self, x: float, y: float) -> tuple[int, int, float, float]:
        """``_corner`` of one point as Python numbers (the same arithmetic): (i0, j0, wy, wx)."""
        h = self.resolution
        gx = min(max(x / h - 0.5, 0.0), self.nx - 1 - 1e-9)
        gy = min(max(y / h - 0.5, 0.0), self.ny - 1 - 1e-9)
        j0, i0 = min(int(gx), self.nx - 2), min(int(gy), self.ny - 2)
        return i0, j0, gy - i0, gx - j0

    def sample_at(self, field: np.ndarray, x: float, y: float) -> float:
        """``sample`` at one point, bit for bit (the same products in the same order, in Python floats)."""
        i0, j0, wy, wx = self.corner_of(x, y)
        f00, f01 = float(field[i0, j0]), float(field[i0, j0 + 1])
        f10, f11 = float(field[i0 + 1, j0]), float(field[i0 + 1, j0 + 1])
        return f00 * (1 - wy) * (1 - wx) + f01 * (1 - wy) * wx + f10 * wy * (1 - wx) + f11 * wy * wx

    def sample(self, field: np.ndarray, points) -> np.ndarray:
        """Bilinear interpolation of ``field`` at ``points`` of shape (k, 2); returns (k,)."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        (i0, j0), (wy, wx) = self._corner(points)
        f00, f01 = field[i0, j0], field[i0, j0 + 1]
        f10, f11 = field[i0 + 1, j0], field[i0 + 1, j0 + 1]
        return (f00 * (1 - wy) * (1 - wx) + f01 * (1 - wy) * wx + f10 * wy * (1 - wx) + f11 * wy * wx)


def _segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    denom = float(ab @ ab) or 1.0
    t = np.clip((points - a) @ ab / denom, 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1)


def _grid_graph(free: np.ndarray, h: float):
    """The 8-connected free grid as a ``scipy.sparse.csr_matrix`` of step lengths (no corner cutting)."""
    import scipy.sparse as sp

    ny, nx = free.shape
    idx = np.arange(ny * nx).reshape(ny, nx)
    rows, cols, weights = [], [], []
    for di, dj in ((0, 1), (1, 0), (1, 1), (1, -1)):
        i_lo, i_hi = 0, ny - di
        j_lo, j_hi = max(0, -dj), nx - max(0, dj)
        a = idx[i_lo:i_hi, j_lo:j_hi]
        b = idx[i_lo + di:i_hi + di, j_lo + dj:j_hi + dj]
        ok = free[i_lo:i_hi, j_lo:j_hi] & free[i_lo + di:i_hi + di, j_lo + dj:j_hi + dj]
        if di and dj:  # no corner cutting
            ok &= free[i_lo + di:i_hi + di, j_lo:j_hi] & free[i_lo:i_hi, j_lo + dj:j_hi + dj]
        rows.append(a[ok])
        cols.append(b[ok])
        weights.append(np.full(int(ok.sum()), h * np.hypot(di, dj)))
    n = ny * nx
    return sp.csr_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))


@lru_cache(maxsize=64)
def distance_map_for(walls, width: float, height: float, wall_radius: float, resolution: float = 0.5) -> DistanceMap:
    """A cached :class:`DistanceMap` per wall layout (scenes that share walls share it)."""
    from flatland_ppl.physics import EntitySpec, SceneSpec

    probe = EntitySpec("probe", "object", 1e-3, "#000000", (0.0, 0.0))
    scene = SceneSpec(width=width, height=height, walls=walls, landmarks=(), entities=(probe,), wall_radius=wall_radius)
    return DistanceMap(scene, resolution=resolution)


def distance_map(scene: SceneSpec, resolution: float = 0.5) -> DistanceMap:
    return distance_map_for(scene.walls, scene.width, scene.height, scene.wall_radius, resolution)


def sample_point(dmap: DistanceMap, field: np.ndarray, x: float, y: float) -> float:
    """Scalar fast path of :meth:`DistanceMap.sample` for one point (the planner's inner loop)."""
    h = dmap.resolution
    gx = min(max(x / h - 0.5, 0.0), dmap.nx - 1 - 1e-9)
    gy = min(max(y / h - 0.5, 0.0), dmap.ny - 1 - 1e-9)
    j0 = min(int(gx), dmap.nx - 2)
    i0 = min(int(gy), dmap.ny - 2)
    wx, wy = gx - j0, gy - i0
    row0, row1 = field[i0], field[i0 + 1]
    return float((row0[j0] * (1 - wx) + row0[j0 + 1] * wx) * (1 - wy) + (row1[j0] * (1 - wx) + row1[j0 + 1] * wx) * wy)
