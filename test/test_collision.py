"""Tests of brm_ros.planning.world.collision against independent references.

Touch rule under test (the conservative supercover, see collision.py): a
segment touches every cell whose *closed* square it meets. Hence a segment
through a cell corner touches all four cells sharing the corner, one along a
grid line touches the cells on both sides, and an endpoint on an edge touches
both neighbours.

References used here:

* ``exact_touched``: brute force over every cell with exact rational
  arithmetic (fractions.Fraction) and Liang-Barsky clipping of the segment to
  the closed square -- a different algorithm from the implementation's slab
  sweep, and free of rounding.
* ``dense_sample_cells``: the cells holding samples spaced 1e-4 cell apart
  along the segment; they must be a subset of the touched cells.
* Hand-drawn supercovers on tiny grids.
"""
from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from brm_ros.planning.world import collision
from brm_ros.planning.world.collision import (
    inflate,
    line_of_sight,
    points_free,
    segments_free,
    supercover_cells,
)
from brm_ros.planning.world.occupancy_map import MapError, OccupancyMap


# ---------------------------------------------------------------- references

def segment_meets_closed_square(a, b, col: int, row: int) -> bool:
    """Exact test: does segment a-b (cell units) meet [col, col+1] x [row, row+1]?"""
    t_lo, t_hi = Fraction(0), Fraction(1)
    for start, end, low in ((a[0], b[0], col), (a[1], b[1], row)):
        start, end = Fraction(start), Fraction(end)
        d = end - start
        if d == 0:
            if not (low <= start <= low + 1):
                return False
            continue
        t0, t1 = (low - start) / d, (low + 1 - start) / d
        t_lo, t_hi = max(t_lo, min(t0, t1)), min(t_hi, max(t0, t1))
    return t_lo <= t_hi


def exact_touched(a, b) -> set[tuple[int, int]]:
    """All (row, col) whose closed square meets segment a-b (cell units)."""
    cols = range(math.floor(min(a[0], b[0])) - 1, math.floor(max(a[0], b[0])) + 2)
    rows = range(math.floor(min(a[1], b[1])) - 1, math.floor(max(a[1], b[1])) + 2)
    return {(r, c) for r in rows for c in cols if segment_meets_closed_square(a, b, c, r)}


def exact_free(a, b, blocked: np.ndarray, ignore_ends: bool = False) -> bool:
    """Reference for segments_free in cell units (identity grid placement)."""
    h, w = blocked.shape
    skip = exact_touched(a, a) | exact_touched(b, b) if ignore_ends else set()
    for r, c in exact_touched(a, b):
        if not (0 <= r < h and 0 <= c < w):
            return False
        if blocked[r, c] and (r, c) not in skip:
            return False
    return True


def dense_sample_cells(a, b, spacing: float = 1e-4) -> set[tuple[int, int]]:
    """Cells (half-open) holding points sampled every ``spacing`` cells along a-b."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = max(2, int(np.ceil(np.linalg.norm(b - a) / spacing)) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    pts = np.floor(a + t * (b - a)).astype(int)
    return set(zip(pts[:, 1].tolist(), pts[:, 0].tolist()))


def cells_of(grid, a, b) -> set[tuple[int, int]]:
    """Touched cells of one segment according to the implementation."""
    _, rc = supercover_cells(grid, np.array([a], float), np.array([b], float))
    return set(map(tuple, rc.tolist()))


def unit_grid(h: int, w: int) -> OccupancyMap:
    """A grid with 1 m cells at the world origin: world metres == cell units."""
    return OccupancyMap(np.zeros((h, w), np.int8), 1.0)


# ------------------------------------------------------- hand-made supercovers

class TestHandDrawnSupercover:
    grid = unit_grid(6, 6)

    def test_diagonal_through_corners_touches_all_four_cells_at_each(self):
        # (0.5,0.5)->(2.5,2.5) passes corners (1,1) and (2,2).
        expected = {(0, 0), (0, 1), (1, 0), (1, 1), (1, 2), (2, 1), (2, 2)}
        assert cells_of(self.grid, (0.5, 0.5), (2.5, 2.5)) == expected

    def test_shallow_line_through_one_corner(self):
        # slope 1/3 from (0.5,0.5): v = 1 exactly at u = 2 -> corner (u=2, v=1).
        expected = {(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (1, 3)}
        assert cells_of(self.grid, (0.5, 0.5), (3.5, 1.5)) == expected

    def test_segment_along_a_grid_line_touches_both_sides(self):
        expected = {(r, c) for r in (1, 2) for c in (0, 1, 2, 3)}
        assert cells_of(self.grid, (0.5, 2.0), (3.5, 2.0)) == expected

    def test_vertical_segment_inside_one_column(self):
        assert cells_of(self.grid, (2.5, 0.5), (2.5, 4.5)) == {(r, 2) for r in range(5)}

    def test_endpoint_on_an_edge_touches_both_neighbours(self):
        assert cells_of(self.grid, (1.5, 1.5), (3.0, 1.5)) == {(1, 1), (1, 2), (1, 3)}

    def test_point_on_a_corner_touches_four_cells(self):
        assert cells_of(self.grid, (2.0, 3.0), (2.0, 3.0)) == {(2, 1), (2, 2), (3, 1), (3, 2)}

    def test_general_segment_matches_a_drawing(self):
        # (0.2,0.3)->(3.8,1.6): v = 0.3 + (u - 0.2) * 1.3/3.6 crosses v=1 at
        # u = 2.138..., so columns 0-2 in row 0, columns 2-3 in row 1.
        expected = {(0, 0), (0, 1), (0, 2), (1, 2), (1, 3)}
        assert cells_of(self.grid, (0.2, 0.3), (3.8, 1.6)) == expected

    def test_direction_does_not_matter(self):
        a, b = (0.7, 4.1), (5.3, 0.2)
        assert cells_of(self.grid, a, b) == cells_of(self.grid, b, a)


# --------------------------------------------- exact and dense-sample agreement

lattice = st.integers(min_value=-8, max_value=8 * 7).map(lambda k: k / 8)


@settings(max_examples=300, deadline=None)
@given(ax=lattice, ay=lattice, bx=lattice, by=lattice)
def test_supercover_equals_exact_reference_on_a_lattice(ax, ay, bx, by):
    # Eighth-cell lattice: corners, grid lines and edge endpoints are frequent.
    grid = unit_grid(6, 7)
    assert cells_of(grid, (ax, ay), (bx, by)) == exact_touched((ax, ay), (bx, by))


def test_supercover_equals_exact_reference_on_random_floats():
    rng = np.random.default_rng(7)
    grid = unit_grid(9, 9)
    for a, b in rng.uniform(-0.5, 9.5, size=(400, 2, 2)):
        a, b = tuple(a), tuple(b)
        assert cells_of(grid, a, b) == exact_touched(a, b)


def clipped_length(a, b, col: int, row: int) -> float:
    """Length of segment a-b inside the closed square of cell (row, col)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    t_lo, t_hi = 0.0, 1.0
    for axis, low in ((0, col), (1, row)):
        if d[axis] == 0:
            continue
        t0, t1 = sorted(((low - a[axis]) / d[axis], (low + 1 - a[axis]) / d[axis]))
        t_lo, t_hi = max(t_lo, t0), min(t_hi, t1)
    return max(0.0, t_hi - t_lo) * float(np.linalg.norm(d))


def test_dense_samples_lie_in_the_supercover():
    rng = np.random.default_rng(3)
    grid = unit_grid(8, 8)
    for a, b in rng.uniform(0.01, 7.99, size=(60, 2, 2)):
        sampled = dense_sample_cells(a, b)
        touched = cells_of(grid, tuple(a), tuple(b))
        assert sampled <= touched
        # Sampling may only miss cells the segment barely clips (a corner).
        for row, col in touched - sampled:
            assert clipped_length(a, b, col, row) < 2e-4


@settings(max_examples=150, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    ends=st.lists(st.tuples(lattice, lattice, lattice, lattice), min_size=1, max_size=25),
    ignore=st.booleans(),
)
def test_segments_free_equals_exact_reference_on_random_grids(seed, ends, ignore):
    rng = np.random.default_rng(seed)
    blocked = rng.random((6, 7)) < 0.25
    grid = unit_grid(6, 7)
    ends = np.asarray(ends, float)
    got = segments_free(grid, blocked, ends[:, :2], ends[:, 2:], ignore_endpoint_cells=ignore)
    want = [exact_free(e[:2], e[2:], blocked, ignore) for e in ends]
    assert got.tolist() == want


def test_segments_free_with_float_segments_on_a_random_grid():
    rng = np.random.default_rng(11)
    blocked = rng.random((20, 30)) < 0.1
    grid = unit_grid(20, 30)
    p0 = rng.uniform(-1, 31, size=(300, 2)) * [1, 20 / 30]
    p1 = rng.uniform(-1, 31, size=(300, 2)) * [1, 20 / 30]
    want = [exact_free(a, b, blocked) for a, b in zip(p0, p1)]
    assert segments_free(grid, blocked, p0, p1).tolist() == want
    assert 10 < sum(want) < len(want) - 10                  # both answers were compared


def test_resolution_origin_and_yaw_are_honoured():
    # The same cell-unit segments on a grid with 0.25 m cells, rotated by 30
    # degrees about an offset origin: world = origin + R(yaw) * 0.25 * uv.
    rng = np.random.default_rng(5)
    blocked = rng.random((8, 10)) < 0.2
    res, ox, oy, yaw = 0.25, -3.0, 2.0, math.radians(30)
    grid = OccupancyMap(np.zeros((8, 10), np.int8), res, (ox, oy, yaw))
    rot = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    uv0 = rng.uniform(-0.5, 10.5, size=(300, 2)) * [1, 0.8]
    uv1 = rng.uniform(-0.5, 10.5, size=(300, 2)) * [1, 0.8]
    to_world = lambda uv: (res * uv) @ rot.T + [ox, oy]  # noqa: E731
    want = [exact_free(a, b, blocked) for a, b in zip(uv0, uv1)]
    assert segments_free(grid, blocked, to_world(uv0), to_world(uv1)).tolist() == want


def test_segments_free_sees_exactly_the_supercover():
    # Block one cell at a time: a segment inside the grid is free exactly when
    # that cell is not in its exact supercover. Includes diagonals through
    # corners, where a single column slab touches three cells.
    h, w = 6, 7
    grid = unit_grid(h, w)
    rng = np.random.default_rng(8)
    lattice_pts = rng.integers(1, 8 * 6, size=(300, 4)) / 8  # strictly inside
    hand = [(0.5, 0.5, 2.5, 2.5), (0.5, 2.5, 2.5, 0.5), (1.0, 1.0, 4.0, 4.0), (0.5, 0.5, 3.5, 1.5),
            (0.5, 2.0, 3.5, 2.0), (2.0, 3.0, 2.0, 3.0), (1.5, 1.5, 3.0, 1.5), (5.5, 0.5, 0.5, 5.5)]
    ends = np.vstack([lattice_pts, hand])
    touched = [exact_touched(e[:2], e[2:]) for e in ends]
    for r in range(h):
        for c in range(w):
            blocked = np.zeros((h, w), bool)
            blocked[r, c] = True
            got = segments_free(grid, blocked, ends[:, :2], ends[:, 2:])
            assert got.tolist() == [(r, c) not in t for t in touched], (r, c)


def test_supercover_cells_refuses_far_away_points():
    grid = unit_grid(3, 3)
    with pytest.raises(MapError, match="^p1:"):
        supercover_cells(grid, [[1.0, 1.0]], [[1e300, 1.0]])
    seg, rc = supercover_cells(grid, [[0.5, 0.5], [2.5, 0.5]], [[1.5, 0.5], [2.5, 0.5]])
    assert seg.tolist() == [0, 0, 1] and rc.tolist() == [[0, 0], [0, 1], [0, 2]]


# ------------------------------------------------------------ segments_free

class TestSegmentsFree:
    def test_single_blocked_cell(self):
        grid = unit_grid(5, 6)
        blocked = np.zeros((5, 6), bool)
        blocked[2, 3] = True
        p0 = [[0.5, 2.5], [0.5, 0.5], [0.5, 1.5], [3.5, 4.5]]
        p1 = [[5.5, 2.5], [5.5, 0.5], [3.0, 2.0], [3.5, 3.0]]
        # row 2 passes the cell; row 0 does not; the third ends on the cell's
        # corner (3, 2); the fourth ends on its top edge.
        assert segments_free(grid, blocked, p0, p1).tolist() == [False, True, False, False]

    def test_leaving_the_grid_is_not_free(self):
        grid = unit_grid(4, 4)
        blocked = np.zeros((4, 4), bool)
        p0 = [[0.5, 0.5], [0.5, 0.5], [0.5, 0.5], [1.5, 1.5], [-0.5, 1.0]]
        p1 = [[4.5, 0.5], [3.5, 4.0], [0.0, 0.5], [3.99, 3.99], [2.0, 1.0]]
        # Touching the outer boundary (x = 0 or y = 4) touches an outside cell.
        assert segments_free(grid, blocked, p0, p1).tolist() == [False, False, False, True, False]

    def test_far_away_endpoints_are_cheap_and_not_free(self):
        grid = unit_grid(4, 4)
        blocked = np.zeros((4, 4), bool)
        out = segments_free(grid, blocked, [[1.0, 1.0]], [[1e15, -1e15]])
        assert out.tolist() == [False]

    def test_empty_input(self):
        grid = unit_grid(3, 3)
        out = segments_free(grid, np.zeros((3, 3), bool), np.zeros((0, 2)), np.zeros((0, 2)))
        assert out.shape == (0,) and out.dtype == bool

    def test_chunking_gives_the_same_answer(self, monkeypatch):
        rng = np.random.default_rng(2)
        grid = unit_grid(30, 40)
        blocked = rng.random((30, 40)) < 0.05
        p0 = rng.uniform(0.1, 29.9, size=(500, 2))
        p1 = rng.uniform(0.1, 29.9, size=(500, 2))
        whole = segments_free(grid, blocked, p0, p1)
        monkeypatch.setattr(collision, "_SLABS_PER_PASS", 37)
        assert np.array_equal(segments_free(grid, blocked, p0, p1), whole)

    def test_large_batch_on_an_office_sized_grid(self):
        """20,000 segments on an office-sized grid (the time is printed by benchmarks/bench_test_timings.py)."""
        grid = OccupancyMap(np.zeros((480, 800), np.int8), 0.05)
        blocked = np.zeros((480, 800), bool)
        blocked[:, 400] = True
        rng = np.random.default_rng(0)
        p0 = rng.uniform([0.1, 0.1], [19.9, 23.9], size=(20000, 2))
        p1 = rng.uniform([0.1, 0.1], [39.9, 23.9], size=(20000, 2))
        free = segments_free(grid, blocked, p0, p1)
        # Column 400 spans x in [20, 20.05): free exactly when both ends are left of it.
        assert np.array_equal(free, p1[:, 0] < 20.0 - 1e-9)
        assert 0.3 < free.mean() < 0.7                        # both answers occur

    @pytest.mark.parametrize(
        "args, field",
        [
            ((np.zeros((3, 3), bool), [[0.5, 0.5]], [[1.0, 1.0], [2, 2]]), "p1"),
            ((np.zeros((3, 3), bool), [[0.5, np.nan]], [[1.0, 1.0]]), "p0"),
            ((np.zeros((3, 3), bool), [0.5, 0.5, 0.5], [[1.0, 1.0]]), "p0"),
            ((np.zeros((3, 3), bool), [[0.5, 0.5]], [[np.inf, 1.0]]), "p1"),
            ((np.zeros((2, 3), bool), [[0.5, 0.5]], [[1.0, 1.0]]), "blocked"),
        ],
    )
    def test_bad_input_names_the_field(self, args, field):
        with pytest.raises(MapError, match=rf"^{field}:"):
            segments_free(unit_grid(3, 3), *args)


# ------------------------------------------------------ points_free, LOS, inflate

def test_points_free():
    grid = unit_grid(3, 3)
    blocked = np.zeros((3, 3), bool)
    blocked[1, 1] = True
    xy = [[0.5, 0.5], [1.5, 1.5], [1.0, 0.5], [0.5, 1.0], [2.0, 2.0], [3.5, 0.5], [2.5, 2.5]]
    # free cell; blocked cell; on the edge of the blocked cell's neighbours
    # (1.0, 0.5 is between cells (0,0) and (0,1), both free); edge (0,0)/(1,0)
    # free; corner shared with the blocked cell; outside; free.
    assert points_free(grid, blocked, xy).tolist() == [True, False, True, True, False, False, True]


class TestLineOfSight:
    @staticmethod
    def room_with_wall(gap: bool) -> tuple[OccupancyMap, np.ndarray]:
        # 10 x 10 cells, 0.1 m; a wall in column 5, optionally with a gap in rows 4-5.
        grid = OccupancyMap(np.zeros((10, 10), np.int8), 0.1)
        blocked = np.zeros((10, 10), bool)
        blocked[:, 5] = True
        if gap:
            blocked[4:6, 5] = False
        return grid, blocked

    def test_wall_blocks_and_gap_lets_through(self):
        robot = [[0.25, 0.5]]
        beacon = [[0.85, 0.5]]
        grid, blocked = self.room_with_wall(gap=False)
        assert line_of_sight(grid, blocked, robot, beacon).tolist() == [[False]]
        grid, blocked = self.room_with_wall(gap=True)
        assert line_of_sight(grid, blocked, robot, beacon).tolist() == [[True]]
        # through the gap only if the ray stays inside it (rows 4-5 = y 0.4..0.6)
        assert line_of_sight(grid, blocked, [[0.25, 0.15]], beacon).tolist() == [[False]]

    def test_beacon_inside_a_wall_cell_is_visible_from_its_side(self):
        grid, blocked = self.room_with_wall(gap=False)
        wall_beacon = [[0.525, 0.75]]  # in wall cell (7, 5)
        from_west = [[0.15, 0.75]]
        # From (0.95, 0.85) the ray meets column 5 at y = 0.7676 (row 7) only.
        from_east = [[0.95, 0.85]]
        # From (0.95, 0.15) it meets column 5 at y = 0.644 (row 6, a wall cell).
        from_south_east = [[0.95, 0.15]]
        assert line_of_sight(grid, blocked, from_west, wall_beacon).tolist() == [[True]]
        assert line_of_sight(grid, blocked, from_east, wall_beacon).tolist() == [[True]]
        assert line_of_sight(grid, blocked, from_south_east, wall_beacon).tolist() == [[False]]
        # ...but a ray running along the wall crosses other wall cells.
        assert line_of_sight(grid, blocked, [[0.525, 0.05]], wall_beacon).tolist() == [[False]]

    def test_matches_pairwise_segments_free_and_chunks(self, monkeypatch):
        rng = np.random.default_rng(9)
        grid = OccupancyMap(np.zeros((20, 25), np.int8), 0.2)
        blocked = rng.random((20, 25)) < 0.15
        points = rng.uniform(0.05, 3.95, size=(37, 2))
        beacons = rng.uniform(0.05, 3.95, size=(5, 2))
        want = np.array([[exact_free(p / 0.2, b / 0.2, blocked, ignore_ends=True) for b in beacons]
                         for p in points])
        assert np.array_equal(line_of_sight(grid, blocked, points, beacons), want)
        monkeypatch.setattr(collision, "_PAIRS_PER_PASS", 7)
        assert np.array_equal(line_of_sight(grid, blocked, points, beacons), want)

    def test_empty_sets(self):
        grid, blocked = self.room_with_wall(gap=False)
        assert line_of_sight(grid, blocked, np.zeros((0, 2)), [[0.1, 0.1]]).shape == (0, 1)
        assert line_of_sight(grid, blocked, [[0.1, 0.1]], np.zeros((0, 2))).shape == (1, 0)


class TestInflate:
    @staticmethod
    def brute_force(mask: np.ndarray, radius_m: float, res: float) -> np.ndarray:
        rows, cols = np.nonzero(mask)
        out = np.zeros_like(mask)
        for r in range(mask.shape[0]):
            for c in range(mask.shape[1]):
                d = np.hypot(rows - r, cols - c) * res
                out[r, c] = d.size > 0 and d.min() <= radius_m + 1e-12
        return out

    @pytest.mark.parametrize("radius_m", [0.05, 0.1, 0.12, 0.2, 0.35])
    def test_matches_brute_force(self, radius_m):
        rng = np.random.default_rng(4)
        mask = rng.random((15, 17)) < 0.05
        assert np.array_equal(inflate(mask, radius_m, 0.05), self.brute_force(mask, radius_m, 0.05))

    def test_radius_of_whole_cells_is_inclusive(self):
        mask = np.zeros((7, 7), bool)
        mask[3, 3] = True
        grown = inflate(mask, 0.1, 0.05)  # exactly 2 cells
        assert grown[3, 5] and grown[1, 3] and not grown[3, 6] and not grown[5, 5]

    def test_zero_radius_and_empty_mask_copy(self):
        mask = np.zeros((3, 4), bool)
        mask[1, 2] = True
        out = inflate(mask, 0.0, 0.05)
        assert np.array_equal(out, mask) and out is not mask
        assert not inflate(np.zeros((3, 4), bool), 1.0, 0.05).any()

    @pytest.mark.parametrize(
        "args, field",
        [((np.zeros(3, bool), 0.1, 0.05), "mask"), ((np.zeros((2, 2), bool), -0.1, 0.05), "radius_m"),
         ((np.zeros((2, 2), bool), np.nan, 0.05), "radius_m"), ((np.zeros((2, 2), bool), 0.1, 0.0), "resolution")],
    )
    def test_bad_input(self, args, field):
        with pytest.raises(MapError, match=rf"^{field}:"):
            inflate(*args)


@settings(max_examples=300, deadline=None)
@given(ax=lattice, ay=lattice, bx=lattice, by=lattice)
def test_corner_hits_survive_rounding_on_a_rotated_grid(ax, ay, bx, by):
    # Lattice segments placed on a grid whose resolution (0.1 m), origin and yaw
    # make the world <-> cell round trip inexact: corner and edge hits must
    # still count (the implementation grows cells by TOUCH_EPS for this).
    res, ox, oy, yaw = 0.1, 0.3, -0.7, 0.3
    grid = OccupancyMap(np.zeros((6, 7), np.int8), res, (ox, oy, yaw))
    c, s = math.cos(yaw), math.sin(yaw)

    def to_world(u, v):
        return (ox + res * (c * u - s * v), oy + res * (s * u + c * v))

    assert cells_of(grid, to_world(ax, ay), to_world(bx, by)) == exact_touched((ax, ay), (bx, by))
