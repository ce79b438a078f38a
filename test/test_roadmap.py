"""Roadmap build: free edges, determinism, transfers equal the sequential EKF along each edge."""
import numpy as np
import pytest

import reference_models as ref

from brm_ros.core import star_product
from brm_ros.planning.world import collision
from brm_ros.planning.roadmap.edges import discretise_edges, edge_transfers
from brm_ros.planning.roadmap.query import attach_query
from brm_ros.planning.roadmap.belief_roadmap import PlanningError, RoadmapParams, build_roadmap, candidate_pairs
from brm_ros.planning.roadmap.sampling import medial_axis_cells
from planning_fixtures import random_world, two_corridor_world


def _dense_free(world, a, b, spacing_cells=0.02):
    """Reference: sample the segment densely and look up the inflated grid."""
    length = np.linalg.norm(b - a)
    count = max(2, int(np.ceil(length / (spacing_cells * world.occupancy_map.resolution))) + 1)
    points = a + np.linspace(0, 1, count)[:, None] * (b - a)
    rc = world.occupancy_map.world_to_cell(points)
    return not world.inflated[rc[:, 0], rc[:, 1]].any()


@pytest.mark.parametrize("sampler", ["uniform", "medial_axis", "beacon_biased"])
def test_nodes_free_and_edges_collision_free(sampler):
    world = random_world(3)
    roadmap = build_roadmap(world, RoadmapParams(samples=150, k=6, sampler=sampler, seed=4))
    assert roadmap.node_count == 150
    assert world.is_free(roadmap.nodes).all()
    for e in range(0, roadmap.edge_count, 7):
        a, b = roadmap.nodes[roadmap.edge_source[e]], roadmap.nodes[roadmap.edge_target[e]]
        assert _dense_free(world, a, b)


def test_medial_axis_samples_keep_away_from_walls():
    world = two_corridor_world()
    cells = medial_axis_cells(world)
    uniform = build_roadmap(world, RoadmapParams(samples=200, sampler="uniform", seed=1)).nodes
    medial = build_roadmap(world, RoadmapParams(samples=200, sampler="medial_axis", seed=1)).nodes
    from scipy import ndimage
    distance = ndimage.distance_transform_edt(~world.obstacles) * world.occupancy_map.resolution
    clearance = lambda xy: distance[tuple(world.occupancy_map.world_to_cell(xy).T)]
    assert len(cells) > 0
    assert clearance(medial).mean() > 1.3 * clearance(uniform).mean()


def test_beacon_biased_samples_concentrate_where_beacons_are_seen():
    world = two_corridor_world()
    biased = build_roadmap(world, RoadmapParams(samples=300, sampler="beacon_biased", seed=2)).nodes
    uniform = build_roadmap(world, RoadmapParams(samples=300, sampler="uniform", seed=2)).nodes
    seen = lambda xy: world.visible(xy).any(axis=-1).mean()
    assert seen(biased) > seen(uniform) + 0.1


def test_same_seed_same_roadmap_other_seed_other_roadmap():
    world = random_world(5)
    a = build_roadmap(world, RoadmapParams(sampler="uniform", samples=80, seed=7))
    b = build_roadmap(world, RoadmapParams(sampler="uniform", samples=80, seed=7))
    c = build_roadmap(world, RoadmapParams(sampler="uniform", samples=80, seed=8))
    np.testing.assert_array_equal(a.nodes, b.nodes)
    np.testing.assert_array_equal(a.edge_source, b.edge_source)
    np.testing.assert_array_equal(a.transfers, b.transfers)
    assert not np.array_equal(a.nodes, c.nodes)


def test_k_nearest_candidates_contain_each_nodes_neighbours():
    rng = np.random.default_rng(0)
    nodes = rng.uniform(0, 10, (40, 2))
    pairs = {tuple(p) for p in candidate_pairs(nodes, 3, 0.0)}
    for i in range(len(nodes)):
        nearest = np.argsort(np.linalg.norm(nodes - nodes[i], axis=1))[1:4]
        for j in nearest:
            assert (min(i, j), max(i, j)) in pairs
    radius_pairs = candidate_pairs(nodes, 3, 2.0)
    distances = np.linalg.norm(nodes[radius_pairs[:, 0]] - nodes[radius_pairs[:, 1]], axis=1)
    assert (distances <= 2.0).all()
    brute = sum(1 for i in range(40) for j in range(i + 1, 40) if np.linalg.norm(nodes[i] - nodes[j]) <= 2.0)
    assert len(radius_pairs) == brute


def test_edges_are_sorted_both_ways_and_csr_consistent():
    roadmap = build_roadmap(random_world(1), RoadmapParams(sampler="uniform", samples=60, k=5, seed=3))
    assert np.all(np.diff(roadmap.edge_source) >= 0)
    pairs = set(zip(roadmap.edge_source.tolist(), roadmap.edge_target.tolist()))
    assert all((b, a) in pairs for a, b in pairs)
    for n in range(roadmap.node_count):
        run = slice(roadmap.out_start[n], roadmap.out_start[n + 1])
        assert (roadmap.edge_source[run] == n).all()


def test_stored_transfers_equal_sequential_ekf_along_each_edge():
    roadmap = build_roadmap(random_world(2), RoadmapParams(sampler="uniform", samples=60, k=5, seed=1))
    rng = np.random.default_rng(0)
    start = np.diag([0.04, 0.03, 0.01])
    for e in rng.choice(roadmap.edge_count, 20, replace=False):
        run = roadmap.steps.edge(e)
        truth = start
        for t in range(run.start, run.stop):
            predicted = roadmap.steps.G[t] @ truth @ roadmap.steps.G[t].T + roadmap.steps.R[t]
            truth = np.linalg.inv(np.linalg.inv(predicted) + roadmap.steps.M[t])
        np.testing.assert_allclose(star_product.apply_scattering(roadmap.transfers[e], start), truth, rtol=1e-9)


def test_edge_discretisation_geometry():
    world = two_corridor_world()
    steps = discretise_edges(world, [[1.0, 1.0]], [[2.0, 2.0]], step_length=0.3)
    length = np.sqrt(2)
    n = int(np.ceil(length / 0.3))
    assert steps.lengths[0] == n                                             # no turn: straight steps only
    np.testing.assert_allclose(steps.controls[:, 0], length / n)             # equal straight steps
    np.testing.assert_array_equal(steps.controls[:, 1:], 0.0)
    np.testing.assert_array_equal(steps.states_before[0], [1.0, 1.0, np.arctan2(1.0, 1.0)])
    np.testing.assert_array_equal(steps.states_after[-1, :2], [2.0, 2.0])   # ends exactly on the node
    np.testing.assert_array_equal(steps.states_before[1:], steps.states_after[:-1])   # one continuous drive
    np.testing.assert_allclose(steps.states_after[:, 2], np.pi / 4)


def test_paired_discretisation_equals_general_one():
    roadmap = build_roadmap(random_world(4), RoadmapParams(sampler="uniform", samples=50, k=5, seed=2))
    general = discretise_edges(roadmap.world, roadmap.nodes[roadmap.edge_source],
                               roadmap.nodes[roadmap.edge_target], 0.2)
    np.testing.assert_array_equal(general.lengths, roadmap.steps.lengths)
    np.testing.assert_array_equal(general.visible, roadmap.steps.visible)
    np.testing.assert_allclose(general.states_after, roadmap.steps.states_after, atol=1e-12)
    np.testing.assert_allclose(general.M, roadmap.steps.M, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(edge_transfers(general), roadmap.transfers, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(roadmap.edge_heading, general.states_after[roadmap.steps.offsets[:-1], 2])


def test_sphere_traced_line_of_sight_equals_exact_traversal():
    world = random_world(9, beacons=10)
    rng = np.random.default_rng(1)
    points = rng.uniform(0.05, 19.95, (5000, 2))
    # Half the targets are beacons placed in walls (their cell is ignored).
    targets = np.where(rng.random((5000, 1)) < 0.5, rng.uniform(0.05, 19.95, (5000, 2)),
                       world.occupancy_map.cell_to_world(np.argwhere(world.obstacles)[
                           rng.integers(0, world.obstacles.sum(), 5000)]))
    points[:, 1] = np.minimum(points[:, 1], 11.95)
    targets[:, 1] = np.minimum(targets[:, 1], 11.95)
    exact = collision.segments_free(world.occupancy_map, world.obstacles, points, targets,
                                    ignore_endpoint_cells=True)
    np.testing.assert_array_equal(world.line_of_sight(points, targets), exact)
    assert 0.1 < exact.mean() < 0.9


def test_line_of_sight_equals_the_reference_on_the_grid():
    """PlanningWorld.line_of_sight against a per-cell clipping of the segment on the raw grid (test/reference_models.py),
    beacons in free space and mounted in wall cells; pairs within 1 µm of a corner are left out (counted)."""
    world = random_world(9, beacons=10)
    grid = world.occupancy_map
    obstacles = (grid.data >= 65) | (grid.data < 0)
    rng = np.random.default_rng(3)
    points = rng.uniform([0.15, 0.15], [19.85, 11.85], (1500, 2))
    points = points[world.is_free(points)]
    walls = np.argwhere(obstacles[1:-1, 1:-1]) + 1                  # wall cells inside the border
    in_walls = grid.cell_to_world(walls[rng.integers(0, len(walls), len(points))])
    targets = np.where(rng.random((len(points), 1)) < 0.5, rng.uniform([0.15, 0.15], [19.85, 11.85],
                                                                        (len(points), 2)), in_walls)
    library = world.line_of_sight(points, targets)
    decided = 0
    for point, target, seen in zip(points, targets, library):
        expected = ref.grid_line_of_sight(obstacles, grid.resolution, grid.origin[:2], point, target, 1e-6)
        if expected is not None:
            assert seen == expected, (point, target)
            decided += 1
    assert decided >= 0.99 * len(points) and len(points) > 1000
    assert 0.1 < library.mean() < 0.9


def test_query_attachment_leaves_the_roadmap_untouched():
    world = random_world(6)
    roadmap = build_roadmap(world, RoadmapParams(sampler="uniform", samples=80, seed=1))
    before = roadmap.transfers.copy(), roadmap.edge_source.copy()
    free = roadmap.nodes[:2] + 0.05
    query = attach_query(roadmap, [*free[0], 0.0], free[1])
    assert query.start == roadmap.node_count and query.goal == roadmap.node_count + 1
    assert len(query.extra_source) > 0
    np.testing.assert_array_equal(roadmap.transfers, before[0])
    np.testing.assert_array_equal(roadmap.edge_source, before[1])


@pytest.mark.parametrize("start,goal,code", [
    ([-5.0, 5.0, 0.0], [10.0, 3.0], "START_OUTSIDE_MAP"),
    ([2.0, 3.0, 0.0], [100.0, 3.0], "GOAL_OUTSIDE_MAP"),
    ([10.0, 7.0, 0.0], [2.0, 3.0], "START_OCCUPIED"),
    ([2.0, 3.0, 0.0], [10.0, 7.0], "GOAL_OCCUPIED"),
    ([2.0, 3.0, 0.0], [0.05, 3.0], "GOAL_OCCUPIED"),   # inside the inflated border
    ([np.nan, 3.0, 0.0], [10.0, 3.0], "INVALID_POSE"),
])
def test_bad_queries_name_the_reason(start, goal, code):
    roadmap = build_roadmap(two_corridor_world(), RoadmapParams(sampler="uniform", samples=100, seed=1))
    with pytest.raises(PlanningError) as error:
        attach_query(roadmap, start, goal)
    assert error.value.code == code


@pytest.mark.parametrize("field,value", [("samples", 0), ("k", 0), ("sampler", "grid"), ("step_length", 0.0),
                                         ("step_length", 1e-9), ("turn_step", 1e-9), ("turn_step", float("nan"))])
def test_bad_roadmap_params_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        RoadmapParams(**{field: value})


def test_world_clones_carry_every_attribute_but_the_changed_ones():
    """with_beacons / with_map copy the whole world (no hand-kept field list that a new field could miss)."""
    from brm_ros.planning.world.occupancy_map import OccupancyMap
    from brm_ros.planning.world.planning_world import PlanningWorld

    data = np.zeros((40, 60), np.int8)
    data[10:30, 25:28] = 100
    world = PlanningWorld(OccupancyMap(data, 0.1, (1.0, 2.0, 0.3)), np.array([[2.0, 3.0], [4.0, 5.0]]), robot_radius=0.15)
    world.free_regions()
    moved = world.with_beacons(np.array([[3.0, 3.0]]), [7])
    assert moved.beacon_ids == (7,) and moved.beacons.shape == (1, 2)
    for name, value in vars(world).items():
        if name not in ("beacons", "beacon_ids"):
            assert vars(moved)[name] is value, name
    changed = data.copy()
    changed[10:30, 40:43] = 100
    rebuilt = world.with_map(OccupancyMap(changed, 0.1, (1.0, 2.0, 0.3)))
    fresh = PlanningWorld(OccupancyMap(changed, 0.1, (1.0, 2.0, 0.3)), world.beacons, robot_radius=0.15)
    assert set(vars(rebuilt)) >= set(vars(fresh))
    for name in ("obstacles", "inflated", "distance", "clearance"):
        np.testing.assert_array_equal(getattr(rebuilt, name), getattr(fresh, name), err_msg=name)
    np.testing.assert_array_equal(rebuilt.free_regions()[0], fresh.free_regions()[0])
