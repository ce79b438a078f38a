"""The compiled segment sweep and sphere tracing give the numpy answers, segment by segment."""
from __future__ import annotations

import numpy as np
import pytest

from brm_ros.planning.world import collision
from brm_ros.planning.world.occupancy_map import OccupancyMap
from brm_ros.planning.world.planning_world import trace_clear

from planning_fixtures import random_world

pytestmark = pytest.mark.skipif(not collision.compiled_available(),
                                reason="numba is not importable here; the numpy sweep is used instead")


def segments(grid: OccupancyMap, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Random segments, many of them on cell corners, grid lines and diagonals, some of zero length,
    some leaving the map."""
    rng = np.random.default_rng(seed)
    width, height = grid.size_m
    resolution = grid.resolution
    p0 = rng.uniform([-1.0, -1.0], [width + 1.0, height + 1.0], (count, 2))
    p1 = p0 + rng.normal(0.0, 3.0, (count, 2))
    snap = rng.random(count) < 0.3
    p0[snap] = np.round(p0[snap] / resolution) * resolution
    p1[snap] = np.round(p1[snap] / resolution) * resolution
    half = rng.random(count) < 0.1                       # on cell edges' midpoints
    p0[half] = (np.floor(p0[half] / resolution) + 0.5) * resolution
    axis = rng.random(count) < 0.1
    p1[axis, 1] = p0[axis, 1]
    diagonal = np.flatnonzero(rng.random(count) < 0.1)
    steps = rng.integers(-40, 40, diagonal.size) * resolution
    p1[diagonal] = p0[diagonal] + np.column_stack([steps, steps])
    zero = rng.random(count) < 0.05
    p1[zero] = p0[zero]
    return p0, p1


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("ignore_endpoint_cells", [False, True])
def test_compiled_sweep_equals_numpy(seed, ignore_endpoint_cells):
    world = random_world(seed)
    grid = world.occupancy_map
    p0, p1 = segments(grid, 20_000, seed)
    for blocked in (world.inflated, world.obstacles):
        want = collision._segments_free(grid, blocked, p0, p1, ignore_endpoint_cells, compiled=False)
        got = collision._segments_free(grid, blocked, p0, p1, ignore_endpoint_cells, compiled=True)
        assert got.dtype == want.dtype and got.shape == want.shape
        np.testing.assert_array_equal(got, want)
        assert 0.05 < want.mean() < 0.95                  # both answers occur


def test_compiled_sweep_on_a_rotated_grid():
    world = random_world(3)
    grid = OccupancyMap(world.occupancy_map.data, world.occupancy_map.resolution, (1.5, -2.0, 0.3))
    blocked = world.inflated
    p0, p1 = segments(grid, 10_000, 5)
    for ignore in (False, True):
        np.testing.assert_array_equal(collision._segments_free(grid, blocked, p0, p1, ignore, compiled=True),
                                      collision._segments_free(grid, blocked, p0, p1, ignore, compiled=False))


def test_segments_free_uses_the_compiled_sweep_by_default():
    world = random_world(4)
    grid = world.occupancy_map
    p0, p1 = segments(grid, 2_000, 4)
    np.testing.assert_array_equal(collision.segments_free(grid, world.inflated, p0, p1),
                                  collision._segments_free(grid, world.inflated, p0, p1, compiled=False))


@pytest.mark.parametrize("seed", [0, 1])
def test_compiled_sphere_tracing_equals_numpy(seed):
    world = random_world(seed)
    grid = world.occupancy_map
    p0, p1 = segments(grid, 20_000, seed + 10)
    inside = grid.contains(p0)
    p0, p1 = p0[inside], p1[inside]
    for iterations in (1, 16):
        want = trace_clear(grid, world.clearance, p0, p1, iterations, compiled=False)
        got = trace_clear(grid, world.clearance, p0, p1, iterations, compiled=True)
        np.testing.assert_array_equal(got, want)
    assert 0.05 < want.mean() < 0.95


def test_no_segments():
    world = random_world(0)
    empty = np.empty((0, 2))
    assert collision.segments_free(world.occupancy_map, world.inflated, empty, empty).shape == (0,)
    assert trace_clear(world.occupancy_map, world.clearance, empty, empty).shape == (0,)
