"""Simulated UWB ranges: the planner's bias/noise law, range limit and walls.

Statistics as in test_sim_robot: sample means within ±3.29 σ/√n and
Σ (r - mean_true)²/σ² inside the two-sided 99.9 % χ²(n) interval.
"""
import numpy as np
import pytest
from scipy import stats

import reference_models as ref
from brm_ros.core.range_model import RangeModel
from brm_ros.planning.world.occupancy_map import OccupancyMap
from brm_ros.sim.uwb import grid_line_of_sight, reading_limits, sample_ranges


def ring(center, radius, count):
    angles = np.linspace(0.0, 2 * np.pi, count, endpoint=False)
    return np.asarray(center) + radius * np.column_stack([np.cos(angles), np.sin(angles)])


@pytest.mark.parametrize("distance", [1.5, 6.0, 11.0])
def test_readings_have_mean_d_plus_bias_and_std_sigma_of_d(distance):
    model = RangeModel()
    position = np.array([2.0, -1.0, 0.3])
    beacons = ring(position[:2], distance, 400)
    rng = np.random.default_rng(int(distance * 10))
    readings = np.concatenate([sample_ranges(position, beacons, model, rng).ranges for _ in range(50)])
    n = readings.size
    assert n == 20000  # every beacon is within range and there are no walls
    mean = ref.expected_range(distance, model)          # d + μ_m d + μ_c, from the formulas
    std = ref.range_std(distance, model)                # σ_m d + σ_c
    assert abs(readings.mean() - mean) < 3.29 * std / np.sqrt(n)
    low, high = stats.chi2.ppf([0.0005, 0.9995], n)
    assert low < np.sum(((readings - mean) / std) ** 2) < high


def test_no_reading_beyond_max_range():
    model = RangeModel(max_range=5.0)
    position = np.zeros(2)
    inside, outside = ring(position, 4.999, 50), ring(position, 5.001, 50)
    readings = sample_ranges(position, np.vstack([inside, outside]), model, np.random.default_rng(0))
    np.testing.assert_array_equal(readings.beacon_indices, np.arange(50))


def walled_grid():
    """4 m x 4 m, 0.1 m cells, a wall at x in [2.0, 2.2) with a door at y in [3.0, 3.5)."""
    data = np.zeros((40, 40), dtype=np.int8)
    data[:, 20:22] = 100
    data[30:35, 20:22] = 0
    return OccupancyMap(data, 0.1, (0.0, 0.0, 0.0))


# (robot, beacon, visible). Wall cells: x in [2.0, 2.2), y outside the door [3.0, 3.5).
WALL_CASES = [
    ((1.0, 1.05), (3.0, 1.05), False),   # straight through the wall
    ((1.0, 3.25), (3.0, 3.25), True),    # straight through the door's middle
    ((1.0, 1.0), (3.0, 3.9), False),     # diagonal: crosses x = 2.0..2.2 at y = 2.45..2.74, a wall
    ((1.0, 3.25), (1.0, 0.5), True),     # same side of the wall
    ((1.0, 1.55), (2.05, 1.55), True),   # beacon mounted in the wall's west cell, seen from the west
    ((3.5, 1.55), (2.05, 1.55), False),  # the same beacon from the east: the east wall cell blocks
]


@pytest.mark.parametrize("robot, beacon, visible", WALL_CASES)
def test_walls_block_readings_but_not_a_door_or_a_wall_mounted_beacon(robot, beacon, visible):
    grid = walled_grid()
    sight = grid_line_of_sight(grid, grid.obstacle_mask())
    rng = np.random.default_rng(0)
    for _ in range(5):
        readings = sample_ranges(robot, np.array([beacon]), RangeModel(), rng, sight)
        assert len(readings) == int(visible)
    # With the model's line-of-sight flag off, walls are ignored.
    assert len(sample_ranges(robot, np.array([beacon]), RangeModel(line_of_sight=False), rng, sight)) == 1


def test_diagonal_case_crosses_the_wall_outside_the_door():
    """Independent check of the diagonal case's geometry (no grid code)."""
    (x0, y0), (x1, y1), _ = WALL_CASES[2]
    heights = [y0 + (y1 - y0) * (x - x0) / (x1 - x0) for x in (2.0, 2.2)]
    assert all(h < 3.0 for h in heights)


def test_no_beacons_no_readings_and_message_limits():
    readings = sample_ranges([0.0, 0.0], np.zeros((0, 2)), RangeModel(), np.random.default_rng(0))
    assert len(readings) == 0
    model = RangeModel()
    low, high = reading_limits(model)
    assert low == 0.0
    assert high == pytest.approx(ref.expected_range(model.max_range, model) + 5 * ref.range_std(model.max_range, model))


def test_same_seed_same_readings():
    beacons = ring([0.0, 0.0], 3.0, 7)
    a = sample_ranges([0.1, 0.2], beacons, RangeModel(), np.random.default_rng(9)).ranges
    b = sample_ranges([0.1, 0.2], beacons, RangeModel(), np.random.default_rng(9)).ranges
    np.testing.assert_array_equal(a, b)
