"""The planner's through-wall range model (``roadmap.nlos_max_walls``; issue #20, item 3).

With ``nlos_max_walls = k > 0`` a beacon behind 1 … k walls still gives a
reading, with ``k_walls (b² + s²)`` more variance (b = mean bias per wall, s =
extra std per √wall: what the NLOS-aware localizer expects); walls block
otherwise. Checked against the information written out here, on known
geometry, and the incremental updates against full rebuilds.
"""
from functools import lru_cache

import numpy as np
import pytest

from brm_ros.core.nlos import NlosModel
from brm_ros.core.range_model import RangeModel
from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams, build_roadmap
from brm_ros.planning.roadmap.incremental import update_beacons, update_map
from brm_ros.planning.world.occupancy_map import OccupancyMap
from brm_ros.planning.world.planning_world import PlanningWorld

from planning_fixtures import empty_grid, random_world
from test_incremental import MAP_CHANGES, assert_same_graph, with_data

RESOLUTION = 0.1
MODEL = RangeModel(bias_slope=0.02, bias_offset=0.05, std_slope=0.01, std_offset=0.05, max_range=12.0)
NLOS = NlosModel(bias_per_wall=0.3, std_per_wall=0.1)


def walled_world(max_walls: int) -> PlanningWorld:
    """10 m × 4 m, walls (0.3 m thick, full height) at x = 4 and x = 6; one beacon at (1, 2)."""
    data = empty_grid(10.0, 4.0, RESOLUTION)
    data[1:-1, 40:43] = 100
    data[1:-1, 60:63] = 100
    return PlanningWorld(OccupancyMap(data, RESOLUTION), [[1.0, 2.0]], range_model=MODEL,
                 nlos=NLOS if max_walls else None, nlos_max_walls=max_walls)


def expected_information(state, beacon, walls):
    """(1 + μ_m)² u uᵀ / (σ(d)² + walls (b² + s²)), u the unit vector from the beacon; heading row zero."""
    offset = np.asarray(state[:2]) - np.asarray(beacon)
    d = np.hypot(*offset)
    variance = (MODEL.std_slope * d + MODEL.std_offset) ** 2 + walls * (0.3 ** 2 + 0.1 ** 2)
    M = np.zeros((3, 3))
    M[:2, :2] = (1 + MODEL.bias_slope) ** 2 * np.outer(offset / d, offset / d) / variance
    return M


@pytest.mark.parametrize("max_walls", [0, 1, 2])
def test_information_behind_walls_is_the_reading_with_the_nlos_variance(max_walls):
    world = walled_world(max_walls)
    beacon = world.beacons[0]
    # In sight (x = 3), behind one wall (x = 5), behind two (x = 8).
    for x, walls in ((3.0, 0), (5.0, 1), (8.0, 2)):
        state = np.array([x, 2.3, 0.4])
        answers = walls <= max_walls
        assert world.visible(state)[0] == answers
        want = expected_information(state, beacon, walls) if answers else np.zeros((3, 3))
        np.testing.assert_allclose(world.information(state), want, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(world.walls([[3.0, 2.3], [5.0, 2.3], [8.0, 2.3]], [beacon] * 3), [0, 1, 2])


def test_without_a_model_nlos_walls_are_refused():
    with pytest.raises(ValueError, match="NlosModel"):
        PlanningWorld(walled_world(0).occupancy_map, [[1.0, 2.0]], nlos_max_walls=1)
    with pytest.raises(ValueError, match="nlos_max_walls"):
        PlanningWorld(walled_world(0).occupancy_map, [[1.0, 2.0]], nlos=NLOS, nlos_max_walls=-1)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_readings_in_sight_are_unchanged_and_hidden_ones_add_information(seed):
    plain = random_world(seed)
    through = nlos_world(plain)
    rng = np.random.default_rng(seed)
    states = np.column_stack([rng.uniform(0.5, 19.5, 400), rng.uniform(0.5, 11.5, 400), rng.uniform(-3, 3, 400)])
    seen, seen_through = plain.visible(states), through.visible(states)
    assert np.all(seen_through[seen]) and (seen_through & ~seen).any()
    M, M_through = plain.information(states, seen), through.information(states, seen_through)
    only_sight = ~(seen_through & ~seen).any(axis=1)
    np.testing.assert_array_equal(M[only_sight], M_through[only_sight])
    # More readings: more information (PSD difference), and each hidden one as the formula says.
    assert np.all(np.linalg.eigvalsh(M_through - M) > -1e-9)
    state, beacon = np.argwhere(seen_through & ~seen)[0]
    walls = int(through.walls(states[state, None, :2], through.beacons[beacon, None])[0])
    alone = np.zeros_like(seen_through[state])
    alone[beacon] = True
    np.testing.assert_allclose(through.information(states[state], alone),
                               expected_information_for(through, states[state], beacon, walls), rtol=1e-12)


def expected_information_for(world, state, beacon, walls):
    offset = state[:2] - world.beacons[beacon]
    d = np.hypot(*offset)
    model = world.range_model
    variance = (model.std_slope * d + model.std_offset) ** 2 + walls * (0.3 ** 2 + 0.1 ** 2)
    M = np.zeros((3, 3))
    M[:2, :2] = (1 + model.bias_slope) ** 2 * np.outer(offset, offset) / d ** 2 / variance
    return M


def nlos_world(world: PlanningWorld, occupancy_map=None) -> PlanningWorld:
    return PlanningWorld(world.occupancy_map if occupancy_map is None else occupancy_map, world.beacons,
                 noise=world.noise, range_model=world.range_model, robot_radius=world.robot_radius,
                 nlos=NLOS, nlos_max_walls=2)


@lru_cache(maxsize=None)
def nlos_base():
    world = nlos_world(random_world(3))
    return world, build_roadmap(world, RoadmapParams(samples=160, k=6, sampler="uniform", seed=4, tile_size=2.0))


@pytest.mark.parametrize("change", ["add-box", "toggle-2m-window"])
def test_map_update_with_readings_through_walls_equals_full_rebuild(change):
    world, roadmap = nlos_base()
    changed = with_data(world, MAP_CHANGES[change])
    updated, _ = update_map(roadmap, changed)
    assert_same_graph(updated, build_roadmap(nlos_world(world, changed), roadmap.params, density=roadmap.density))


def test_a_map_of_another_size_keeps_the_readings_through_walls():
    world, roadmap = nlos_base()
    grid = world.occupancy_map
    wider = OccupancyMap(np.hstack([grid.data, np.zeros((grid.data.shape[0], 10), grid.data.dtype)]),
                         grid.resolution, grid.origin)
    updated, _ = update_map(roadmap, wider)               # a rebuild on the new grid
    assert (updated.world.nlos, updated.world.nlos_max_walls) == (NLOS, 2)
    assert_same_graph(updated, build_roadmap(nlos_world(world, wider), roadmap.params, density=updated.density))


def test_beacon_update_with_readings_through_walls_equals_full_rebuild():
    world, roadmap = nlos_base()
    beacons = np.vstack([world.beacons[:2], world.beacons[2] + [1.7, -0.9], world.beacons[3:]])
    updated, _ = update_beacons(roadmap, beacons)
    assert_same_graph(updated, build_roadmap(world.with_beacons(beacons), roadmap.params, density=roadmap.density))
