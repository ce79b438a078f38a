"""Every goal the map connects to the start gets a path (issue #18).

The truth here is a grid flood fill written in the test: a cell is blocked
when an obstacle cell centre lies within the robot radius of its centre (a
disc dilation, not the planner's distance transform), and two free cells are
connected when they share an edge (a straight drive between their centres
touches only those two cells; a corner-only contact does not let a robot
through). Maps are generated (doors just wider than the robot, warehouse
aisles of 1–1.5 m, dead ends, a sealed room, rotated origins) and queried at
random pairs over many seeds and every sampler.
"""
from collections import deque

import numpy as np
import pytest
from scipy import ndimage

from brm_ros import BeliefPlanner
from brm_ros.planning.roadmap.connectivity import nearest_by_grid
from brm_ros.planning.errors import PlanningError
from brm_ros.planning.roadmap.incremental import update_map
from brm_ros.planning.world.occupancy_map import OccupancyMap
from brm_ros.planning.planner import (RoadmapParams, SearchParams, default_start_covariance, resolve_parameters,
                                      world_from_parameters)
from brm_ros.planning.search.plan import plan_steps
from brm_ros.planning.roadmap.query import _nearest_connectable, attach_query
from brm_ros.planning.roadmap.belief_roadmap import build_roadmap
from brm_ros.planning.search.dispatch import plan_query
from brm_ros.resources import config_file
from brm_ros.scenarios.narrow_passages import GENERATORS, dead_end_corridors, rooms_and_doors
import reference_models as ref

START_COV = np.diag([0.01, 0.01, 0.0025])


# ------------------------------------------------------------------------- the reference
def reference_regions(occupancy_map: OccupancyMap, robot_radius: float) -> np.ndarray:
    """Region id of every cell (-1 blocked) by a breadth-first flood fill over edge-sharing free cells."""
    obstacles = (occupancy_map.data >= 65) | (occupancy_map.data < 0)
    reach = robot_radius / occupancy_map.resolution
    span = int(np.ceil(reach))
    offsets = np.arange(-span, span + 1)
    disc = (offsets[:, None] ** 2 + offsets[None, :] ** 2) <= reach ** 2 + 1e-6
    blocked = ndimage.binary_dilation(obstacles, structure=disc)
    height, width = blocked.shape
    free = (~blocked).ravel().tolist()               # Python lists: the fill is ~5x faster than on numpy items
    region = [-1] * (height * width)
    count = 0
    for start in np.flatnonzero(~blocked).tolist():
        if region[start] >= 0:
            continue
        region[start] = count
        queue = deque([start])
        while queue:
            cell = queue.popleft()
            r, c = divmod(cell, width)
            for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                other = rr * width + cc
                if 0 <= rr < height and 0 <= cc < width and free[other] and region[other] < 0:
                    region[other] = count
                    queue.append(other)
        count += 1
    return np.array(region, np.int64).reshape(height, width)


def random_pairs(occupancy_map: OccupancyMap, region: np.ndarray, rng, count: int, connected: bool = True):
    """``count`` (start cell centre, goal cell centre) pairs in one region (``connected``) or in two."""
    free = np.argwhere(region >= 0)
    pairs = []
    while len(pairs) < count:
        a = free[rng.integers(len(free))]
        same = region[free[:, 0], free[:, 1]] == region[a[0], a[1]]
        pool = free[same] if connected else free[~same]
        if not len(pool):
            continue
        b = pool[rng.integers(len(pool))]
        # Points jittered inside their cells, as a user's clicks would be.
        jitter = rng.uniform(-0.4, 0.4, size=(2, 2)) * occupancy_map.resolution
        start, goal = occupancy_map.cell_to_world(np.stack([a, b]))
        local = occupancy_map.world_to_local(np.stack([start, goal]) + jitter)
        if np.array_equal(np.floor(local[:, ::-1]).astype(int), np.stack([a, b])):
            start, goal = start + jitter[0], goal + jitter[1]
        pairs.append((start, goal))
    return pairs


def planner_on(occupancy_map, beacons, **overrides) -> BeliefPlanner:
    values = resolve_parameters(None, overrides)
    world = world_from_parameters(occupancy_map, beacons, values)
    return BeliefPlanner.build(world, RoadmapParams.from_parameters(values), SearchParams.from_parameters(values),
                               start_covariance=default_start_covariance(values))


# ------------------------------------------------------------------------- every reachable pair
CASES = [(name, seed, sampler) for name in GENERATORS for seed in range(3)
         for sampler in ("medial_axis", "uniform", "beacon_biased")]


@pytest.mark.parametrize("name,seed,sampler", CASES)
def test_every_pair_the_flood_fill_connects_is_planned(name, seed, sampler):
    occupancy_map, beacons = GENERATORS[name](seed)
    planner = planner_on(occupancy_map, beacons, seed=seed + 1, sampler=sampler, samples=80)
    region = reference_regions(occupancy_map, planner.world.robot_radius)
    rng = np.random.default_rng(100 + seed)
    for start, goal in random_pairs(occupancy_map, region, rng, 8):
        plan = planner.plan((*start, float(rng.uniform(-3, 3))), goal)
        poses = plan.waypoints
        assert np.allclose(poses[0, :2], start) and np.allclose(poses[-1, :2], goal)
        assert np.all(planner.world.segments_free(poses[:-1, :2], poses[1:, :2]))
    # The roadmap itself: one component per free-space region that holds nodes.
    cells = occupancy_map.world_to_cell(planner.roadmap.nodes)
    node_region = region[cells[:, 0], cells[:, 1]]
    components = planner.roadmap.components()
    for r in np.unique(node_region):
        assert np.unique(components[node_region == r]).size == 1, (r, planner.roadmap.statistics())


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_with_the_shipped_defaults_every_reachable_pair_is_planned(name):
    occupancy_map, beacons = GENERATORS[name](7)
    planner = planner_on(occupancy_map, beacons)            # config/brm_planner.yaml as shipped
    region = reference_regions(occupancy_map, planner.world.robot_radius)
    rng = np.random.default_rng(7)
    for start, goal in random_pairs(occupancy_map, region, rng, 10):
        planner.plan((*start, 0.0), goal)


def test_a_goal_the_map_does_not_connect_is_refused_saying_so():
    occupancy_map, beacons = dead_end_corridors(2)           # has a sealed room
    planner = planner_on(occupancy_map, beacons, samples=120)
    region = reference_regions(occupancy_map, planner.world.robot_radius)
    assert region.max() >= 1
    rng = np.random.default_rng(3)
    for start, goal in random_pairs(occupancy_map, region, rng, 5, connected=False):
        with pytest.raises(PlanningError) as caught:
            planner.plan((*start, 0.0), goal)
        assert caught.value.code == "NO_VALID_PATH"
        assert "not connected to the start in the map" in caught.value.detail


#: Roadmap seeds on which the demo's query failed before (3, 9, 14, 16, 19, 20 of 1-20) and two that worked.
DEMO_SEEDS = (1, 2, 3, 9, 14, 16, 19, 20)


def test_the_demo_query_plans_on_the_seeds_that_failed():
    """The bundled office, (3, 12, 0) -> (37, 12), every default but the seed. Seeds 1-50 (0.5 s each, more
    than this suite can spend on one query): ``benchmarks/bench_connectivity.py``, 50 of 50 planned."""
    office, beacons = config_file("maps/office.yaml"), config_file("maps/office_beacons.yaml")
    bridged = 0
    for seed in DEMO_SEEDS:
        planner = BeliefPlanner.from_files(office, beacons, seed=seed, notice=None)
        plan = planner.plan((3.0, 12.0, 0.0), (37.0, 12.0))
        assert plan.length_m >= 34.0 - 1e-9                  # never shorter than the straight line
        bridged += planner.roadmap.bridge_nodes > 0
        assert planner.roadmap.components().max() == 0, seed
    assert bridged > 0                                       # the join was exercised


# ------------------------------------------------------------------------- exactness of bridges
def test_plans_through_bridges_replay_exactly_on_the_formulas():
    """A bridge edge is a roadmap edge like any other: the trace re-propagates from the formulas."""
    occupancy_map, beacons = rooms_and_doors(4, rotated=False)
    values = resolve_parameters(None, {"samples": 50, "sampler": "uniform", "seed": 2})
    world = world_from_parameters(occupancy_map, beacons, values)
    roadmap = build_roadmap(world, RoadmapParams.from_parameters(values))
    assert roadmap.bridge_nodes > 0
    first_bridge = roadmap.node_count - roadmap.bridge_nodes
    obstacles = (occupancy_map.data >= 65) | (occupancy_map.data < 0)
    beacon_ids = {int(i): tuple(xy) for i, xy in zip(world.beacon_ids, world.beacons)}
    used = 0
    rng = np.random.default_rng(0)
    region = reference_regions(occupancy_map, world.robot_radius)
    for start, goal in random_pairs(occupancy_map, region, rng, 12):
        query = attach_query(roadmap, (*start, 0.0), goal)
        plan = plan_query(query, START_COV, "brm")
        nodes = np.asarray(plan.nodes)
        used += bool(np.any((nodes >= first_bridge) & (nodes < roadmap.node_count)))
        replay = ref.replay_trace(
            plan_steps(query, plan), START_COV, world.noise, world.range_model, beacon_ids,
            lambda p, b: ref.grid_line_of_sight(obstacles, occupancy_map.resolution, occupancy_map.origin[:2], p, b,
                                                tolerance=1e-6))
        np.testing.assert_allclose(replay["covariances"][-1], plan.goal_covariance, rtol=1e-9)
    assert used >= 2


def test_bridge_edges_are_free_and_join_what_was_apart():
    occupancy_map, beacons = rooms_and_doors(1)
    values = resolve_parameters(None, {"samples": 60, "sampler": "medial_axis", "seed": 4})
    world = world_from_parameters(occupancy_map, beacons, values)
    params = RoadmapParams.from_parameters(values)
    apart = build_roadmap(world, RoadmapParams(**{**params.__dict__, "join_components": False}))
    joined = build_roadmap(world, params)
    assert apart.components().max() > 0 and joined.components().max() == 0
    assert apart.bridge_nodes == 0 and joined.bridge_nodes == joined.node_count - apart.node_count > 0
    np.testing.assert_array_equal(joined.nodes[:apart.node_count], apart.nodes)
    a, b = joined.nodes[joined.edge_source], joined.nodes[joined.edge_target]
    assert np.all(world.segments_free(a, b))
    # Every sampled edge is still there with its transfer, bit for bit.
    old = {(s, t): e for e, (s, t) in enumerate(zip(apart.edge_source, apart.edge_target))}
    for e, (s, t) in enumerate(zip(joined.edge_source, joined.edge_target)):
        if (s, t) in old:
            np.testing.assert_array_equal(joined.transfers[e], apart.transfers[old[(s, t)]])
    assert all(joined.statistics()[key] == value for key, value in
               {"bridge_nodes": joined.bridge_nodes, "components": 1, "nodes": joined.node_count}.items())


# ------------------------------------------------------------------------- query ends
def test_an_end_no_node_sees_gets_a_bridge_for_that_query_only():
    occupancy_map, beacons = dead_end_corridors(0)
    planner = planner_on(occupancy_map, beacons, samples=40, seed=3)
    region = reference_regions(occupancy_map, planner.world.robot_radius)
    rng = np.random.default_rng(11)
    bridged = 0
    for start, goal in random_pairs(occupancy_map, region, rng, 60):
        lonely = not _nearest_connectable(planner.roadmap, goal, towards=True).size
        before = planner.roadmap.node_count
        plan = planner.plan((*start, 0.0), goal)
        assert planner.roadmap.node_count == before            # the persistent roadmap is untouched
        assert np.allclose(plan.waypoints[-1, :2], goal)
        bridged += lonely
    assert bridged >= 3


def test_start_and_goal_in_a_region_without_nodes():
    """A room with no node: the grid path between the two ends gives the query its own nodes."""
    data = np.full((60, 120), 100, np.int8)
    data[5:55, 5:55] = 0              # a room ...
    data[5:55, 65:115] = 0            # ... and another, sealed from it
    occupancy_map = OccupancyMap(data, 0.05, (1.0, -2.0, 0.4))
    beacons = occupancy_map.cell_to_world(np.array([[30, 30], [30, 90]]))
    world = world_from_parameters(occupancy_map, beacons, resolve_parameters(None, {}))
    nodes = occupancy_map.cell_to_world(np.array([[10, 70], [40, 100], [20, 90]]))      # all in the east room
    roadmap = build_roadmap(world, RoadmapParams(k=5), nodes=nodes)
    start, goal = occupancy_map.cell_to_world(np.array([[10, 10], [45, 40]]))
    plan = plan_query(attach_query(roadmap, (*start, 0.0), goal), START_COV, "brm")
    assert np.allclose(plan.waypoints[0, :2], start) and np.allclose(plan.waypoints[-1, :2], goal)
    assert np.all(world.segments_free(plan.waypoints[:-1, :2], plan.waypoints[1:, :2]))
    with pytest.raises(PlanningError, match="not connected to the start in the map"):
        attach_query(roadmap, (*start, 0.0), nodes[0])


# ------------------------------------------------------------------------- updates
def test_map_updates_keep_the_roadmap_connected_and_equal_a_full_build():
    occupancy_map, beacons = rooms_and_doors(2, rotated=False)
    values = resolve_parameters(None, {"samples": 70, "sampler": "uniform", "seed": 5})
    world = world_from_parameters(occupancy_map, beacons, values)
    params = RoadmapParams.from_parameters(values)
    roadmap = build_roadmap(world, params)
    data = occupancy_map.data.copy()
    # Close every door of the first inner wall column and open a new one elsewhere.
    wall = int(round(5.0 / 0.05)) + 3
    data[:, wall:wall + 3] = 100
    data[40:52, wall:wall + 3] = 0
    changed = OccupancyMap(data, occupancy_map.resolution, occupancy_map.origin)
    updated, _ = update_map(roadmap, changed)
    rebuilt = build_roadmap(world.with_map(changed), params, density=roadmap.density)
    for name in ("nodes", "edge_source", "edge_target", "transfers", "out_start"):
        np.testing.assert_array_equal(getattr(updated, name), getattr(rebuilt, name), err_msg=name)
    assert updated.bridge_nodes == rebuilt.bridge_nodes
    region = reference_regions(changed, world.robot_radius)
    cells = changed.world_to_cell(updated.nodes)
    node_region, components = region[cells[:, 0], cells[:, 1]], updated.components()
    for r in np.unique(node_region):
        assert np.unique(components[node_region == r]).size == 1


def test_turning_the_join_off_keeps_the_sampled_roadmap():
    occupancy_map, beacons = rooms_and_doors(1)
    planner = planner_on(occupancy_map, beacons, samples=60, seed=4, join_components=False)
    assert planner.roadmap.bridge_nodes == 0 and planner.roadmap.components().max() > 0


# ------------------------------------------------------------------------- the grid search
@pytest.mark.parametrize("seed", range(6))
def test_compiled_grid_search_equals_the_scipy_one(seed):
    rng = np.random.default_rng(seed)
    mask = rng.random((70, 90)) > 0.35
    free = np.argwhere(mask)
    sources = free[rng.choice(len(free), size=3, replace=False)]
    targets = free[rng.choice(len(free), size=5, replace=False)]
    compiled = nearest_by_grid(mask, sources, targets, reach=4, compiled=True)
    scipy = nearest_by_grid(mask, sources, targets, reach=4, compiled=False)
    assert (compiled is None) == (scipy is None)
    if compiled is not None:
        np.testing.assert_array_equal(compiled[0], scipy[0])
        assert compiled[1] == scipy[1]
        path = compiled[0]
        assert np.all(mask[path[:, 0], path[:, 1]])
        assert np.all(np.abs(np.diff(path, axis=0)).sum(axis=1) == 1)          # 4-connected steps
        # Shortest: the path's length is the breadth-first distance written here.
        distance = np.full(mask.shape, -1)
        queue = deque()
        for r, c in sources:
            distance[r, c] = 0
            queue.append((r, c))
        while queue:
            r, c = queue.popleft()
            for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                if 0 <= rr < mask.shape[0] and 0 <= cc < mask.shape[1] and mask[rr, cc] and distance[rr, cc] < 0:
                    distance[rr, cc] = distance[r, c] + 1
                    queue.append((rr, cc))
        reached = distance[targets[:, 0], targets[:, 1]]
        assert len(path) - 1 == reached[reached >= 0].min()


@pytest.mark.parametrize("isolated", [False, True])
def test_region_labels_fit_in_two_bytes_until_they_cannot(isolated):
    """Up to 65,535 regions the labels are uint16 (issue #24: 2 B per cell kept); a grid of 90,000 isolated
    free cells needs int32. Either way the labels are those of a 4-connected labelling of the free cells."""
    from brm_ros.planning.world.planning_world import PlanningWorld

    rng = np.random.default_rng(7)
    if isolated:
        data = np.full((600, 600), 100, np.int8)
        data[1::2, 1::2] = 0                                     # every free cell alone: 90,000 regions
    else:
        data = np.where(rng.random((300, 400)) < 0.3, 100, 0).astype(np.int8)
    world = PlanningWorld(OccupancyMap(data, 0.1), np.empty((0, 2)), robot_radius=0.0)
    labels, count = world.free_regions()
    want, want_count = ndimage.label(data == 0, structure=[[0, 1, 0], [1, 1, 1], [0, 1, 0]])
    assert labels.dtype == (np.int32 if isolated else np.uint16)
    assert count == want_count and (count == 90_000) == isolated
    assert np.array_equal(labels, want)
