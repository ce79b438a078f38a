"""Steps recomputed on demand equal the steps a build used to store; grids derived on demand equal stored ones.

The roadmap keeps each edge's geometry instead of its EKF steps (issue #24).
Truth here is the eager discretisation of every edge at once (what the
roadmap stored before: ``discretise_edge_pairs`` of all pairs, reordered),
the straight-line poses and a sequential EKF written in the test, and the
clearance and medial-axis formulas on the whole grid. Maps of 20 m × 12 m at
5–10 cm, four seeds: large enough to have edges of 1 to ~15 steps, blocked
and lit sight lines, and both directions of every pair.
"""
import numpy as np
import pytest

from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams, build_roadmap, directed_order
from brm_ros.planning.roadmap.edge_geometry import STEP_FIELDS
from brm_ros.planning.roadmap.edges import discretise_edge_pairs, edge_transfers, select_edges
from brm_ros.planning.roadmap.query import attach_query
from brm_ros.planning.roadmap.sampling import medial_axis_mask
from brm_ros.planning.search.dispatch import plan_query
from brm_ros.planning.search.plan import plan_steps
from brm_ros.planning.world.planning_world import PlanningWorld, obstacle_distance, trace_clear
from brm_ros.scenarios.synthetic import random_free_beacons, rectangles_map
from planning_fixtures import random_world

SEEDS = (0, 1, 2, 3)


def eager_steps(roadmap):
    """Every edge's steps computed at once, as the roadmap stored them before (sampled roadmap, no bridges)."""
    forward = roadmap.edge_source < roadmap.edge_target
    pairs = np.column_stack([roadmap.edge_source[forward], roadmap.edge_target[forward]])
    order, source, target = directed_order(pairs)
    assert np.array_equal(source, roadmap.edge_source) and np.array_equal(target, roadmap.edge_target)
    steps = discretise_edge_pairs(roadmap.world, roadmap.nodes[pairs[:, 0]], roadmap.nodes[pairs[:, 1]],
                                  roadmap.params.step_length)
    return select_edges(steps, order)


@pytest.fixture(scope="module", params=SEEDS[:3])
def roadmap(request):
    world = random_world(request.param)
    return build_roadmap(world, RoadmapParams(samples=120, k=6, seed=request.param, tile_size=2.0,
                                              join_components=False))


def test_steps_of_any_subset_equal_the_stored_steps_bit_for_bit(roadmap):
    want = eager_steps(roadmap)
    rng = np.random.default_rng(0)
    E = roadmap.edge_count
    for edges in (np.arange(E), rng.permutation(E)[:25], np.array([E - 1]), np.array([3, 3, 0]),
                  rng.integers(0, E, 40)):
        got, expected = roadmap.steps.select(edges), select_edges(want, edges)
        for name in ("lengths", "offsets") + STEP_FIELDS:
            a, b = getattr(got, name), getattr(expected, name)
            assert a.dtype == b.dtype and np.array_equal(a, b), name


def test_transfers_built_chunk_by_chunk_equal_the_transfers_of_the_stored_steps(roadmap):
    want = edge_transfers(eager_steps(roadmap))
    assert np.array_equal(roadmap.transfers, want)
    for chunk in (150,):                              # many chunks of a few pairs
        assert np.array_equal(roadmap.geometry.transfers(roadmap.world, chunk_steps=chunk), want)
    subset = np.array([5, 2, 2, roadmap.edge_count - 1])
    assert np.array_equal(roadmap.geometry.transfers(roadmap.world, subset), want[subset])


def test_recomputed_poses_follow_the_straight_edge(roadmap):
    """Poses from the formula: n = ceil(|q - p| / step) equal steps from p to q along atan2(q - p)."""
    steps = roadmap.steps.select(np.arange(roadmap.edge_count))
    for e in range(0, roadmap.edge_count, 7):
        p, q = roadmap.nodes[roadmap.edge_source[e]], roadmap.nodes[roadmap.edge_target[e]]
        n = int(np.ceil(np.linalg.norm(q - p) / roadmap.params.step_length - 1e-9))
        run = steps.edge(e)
        assert run.stop - run.start == max(n, 1)
        fractions = np.arange(1, n + 1) / n
        np.testing.assert_allclose(steps.states_after[run, :2], p + fractions[:, None] * (q - p), atol=1e-12)
        np.testing.assert_allclose(steps.states_before[run, :2], p + (fractions - 1 / n)[:, None] * (q - p),
                                   atol=1e-12)
        np.testing.assert_allclose(steps.states_after[run, 2], np.arctan2(*(q - p)[::-1]), atol=1e-12)
        np.testing.assert_allclose(roadmap.geometry.points_after([e]), steps.states_after[run, :2], rtol=0,
                                   atol=0)


@pytest.mark.parametrize("seed", SEEDS[:2])
def test_trace_recomputed_on_demand_equals_the_stored_trace(seed):
    """plan_steps of a plan: every drive step is the stored step of its edge, and each covariance is the
    sequential EKF (written here) from the previous one."""
    world = random_world(seed)
    roadmap = build_roadmap(world, RoadmapParams(samples=150, k=6, seed=seed, tile_size=2.0))
    free = roadmap.nodes[roadmap.components() == np.bincount(roadmap.components()).argmax()]
    start, goal = free[np.argmin(free[:, 0])], free[np.argmax(free[:, 0])]
    query = attach_query(roadmap, np.array([start[0], start[1], 0.0]), goal)
    plan = plan_query(query, np.diag([0.05, 0.05, 0.01]))
    trace = plan_steps(query, plan)
    base = roadmap.edge_count
    eager = roadmap.geometry.steps(world)            # all edges at once: what a build stored
    covariance = plan.covariances[0]
    checked = 0
    for leg, edge in enumerate(plan.edges):
        drives = [step for step in trace if step["leg"] == leg and step["kind"] == "drive"]
        if edge < base:
            run = eager.edge(edge)
            for name, field in (("G", "G"), ("R", "R"), ("M", "M"), ("pose_after", "states_after"),
                                ("pose_before", "states_before"), ("control", "controls")):
                assert np.array_equal(np.array([d[name] for d in drives]), getattr(eager, field)[run]), name
            ids = np.array(world.beacon_ids)
            assert all(step["visible_beacons"] == ids[eager.visible[t]].tolist()
                       for step, t in zip(drives, range(run.start, run.stop)))
            checked += 1
    assert checked >= 1
    for step in trace:
        G, R, M = (np.array(step[k]) for k in ("G", "R", "M"))
        predicted = G @ covariance @ G.T + R
        covariance = np.linalg.solve(np.eye(3) + predicted @ M, predicted)        # (Σ̄⁻¹ + M)⁻¹
        scale = np.abs(covariance).max()
        np.testing.assert_allclose(step["covariance"], covariance, rtol=0, atol=1e-12 * scale)
        covariance = np.array(step["covariance"])


@pytest.mark.parametrize("seed", SEEDS)
def test_clearance_derived_per_cell_equals_the_clearance_grid(seed):
    occupancy_map = rectangles_map(12.0, 0.05, obstacles=10, seed=seed)
    world = PlanningWorld(occupancy_map, random_free_beacons(occupancy_map, 5, seed))
    distance = obstacle_distance(world.obstacles)
    resolution = occupancy_map.resolution
    grid = np.maximum(distance * resolution - resolution * (np.sqrt(2.0) + 1e-6), 0.0)
    assert np.array_equal(world.clearance, grid)
    rng = np.random.default_rng(seed)
    points, targets = rng.uniform(0, 12, (400, 2)), rng.uniform(0, 12, (400, 2))
    for compiled in (False, True):
        want = trace_clear(occupancy_map, grid, points, targets, compiled=compiled)
        got = trace_clear(occupancy_map, None, points, targets, compiled=compiled, distance_squared=world.distance_squared)
        assert np.array_equal(got, want) and 0 < want.sum() < len(want)


@pytest.mark.parametrize("seed", SEEDS)
def test_medial_axis_in_bands_equals_the_whole_grid_formula(seed):
    occupancy_map = rectangles_map(12.0, 0.05, obstacles=12, seed=seed)
    world = PlanningWorld(occupancy_map, np.empty((0, 2)))
    padded = np.pad(world.distance, 1, mode="constant", constant_values=0.0)
    core = padded[1:-1, 1:-1]
    ridge = np.zeros(core.shape, bool)
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        before = padded[1 - dr:padded.shape[0] - 1 - dr, 1 - dc:padded.shape[1] - 1 - dc]
        after = padded[1 + dr:padded.shape[0] - 1 + dr, 1 + dc:padded.shape[1] - 1 + dc]
        ridge |= (core >= before) & (core >= after) & ((core > before) | (core > after))
    want = ridge & ~world.inflated
    for band in (1, 5, 64, 100_000):
        assert np.array_equal(medial_axis_mask(world, band), want), band


def main_build(roadmap):
    """The steps and transfers a build stored before issue #24 (main at e24c4a2, build_roadmap's code path):
    candidate pairs, the collision check, every pair's steps discretised at once, reordered, composed."""
    from brm_ros.planning.roadmap.belief_roadmap import candidate_pairs

    world, nodes, params = roadmap.world, roadmap.nodes, roadmap.params
    pairs = candidate_pairs(nodes, int(params.k), float(params.connection_radius))
    pairs = pairs[world.segments_free(nodes[pairs[:, 0]], nodes[pairs[:, 1]])].reshape(-1, 2)
    order, source, target = directed_order(pairs)
    assert np.array_equal(source, roadmap.edge_source) and np.array_equal(target, roadmap.edge_target)
    steps = select_edges(discretise_edge_pairs(world, nodes[pairs[:, 0]], nodes[pairs[:, 1]], params.step_length),
                         order)
    return steps, edge_transfers(steps)


def generated_world(seed):
    """Even seeds: 20 m × 12 m at 10 cm, 6 beacons of 8 m; odd seeds: 12 m square at 5 cm, 5 beacons of 12 m."""
    if seed % 2 == 0:
        return random_world(seed)
    occupancy_map = rectangles_map(12.0, 0.05, obstacles=10, seed=seed)
    return PlanningWorld(occupancy_map, random_free_beacons(occupancy_map, 5, seed))


@pytest.mark.parametrize("seed", SEEDS)
def test_trace_recomputed_on_demand_equals_the_trace_of_the_stored_steps(seed):
    """The acceptance test of issue #24: the same plan, trace and covariances as a roadmap holding the
    steps that today's build stored; G and R also from the motion formulas, the covariances also from a
    sequential Joseph-form EKF with a line of sight of its own (reference_models)."""
    import reference_models as ref

    world = generated_world(seed)
    roadmap = build_roadmap(world, RoadmapParams(samples=150, k=6, seed=seed, tile_size=2.0,
                                                 join_components=False))
    stored_steps, stored_transfers = main_build(roadmap)
    assert np.array_equal(roadmap.transfers, stored_transfers)

    free = roadmap.nodes[roadmap.components() == np.bincount(roadmap.components()).argmax()]
    start = np.array([*free[np.argmin(free.sum(axis=1))], 0.3])
    goal = free[np.argmax(free.sum(axis=1))]
    start_covariance = np.diag([0.05, 0.05, 0.01])

    def plan_and_trace(road):
        query = attach_query(road, start, goal)
        plan = plan_query(query, start_covariance)
        return plan, plan_steps(query, plan)

    plan, trace = plan_and_trace(roadmap)                                    # steps recomputed on demand
    stored = build_roadmap(world, roadmap.params)
    stored.steps._all = stored_steps                                        # the steps kept, as before #24
    stored_plan, stored_trace = plan_and_trace(stored)
    assert np.array_equal(plan.nodes, stored_plan.nodes) and np.array_equal(plan.edges, stored_plan.edges)
    assert np.array_equal(plan.covariances, stored_plan.covariances)
    assert len(trace) == len(stored_trace) and sum(step["kind"] == "drive" for step in trace) > 10
    for step, want in zip(trace, stored_trace):
        assert step == want                                                  # every field, bit for bit

    for step in trace:
        before, control = step["pose_before"], step["control"]
        scale = np.abs(step["R"]).max()
        np.testing.assert_allclose(step["G"], ref.motion_G(before, control), rtol=0, atol=1e-12)
        np.testing.assert_allclose(step["R"], ref.process_noise_R(before, control, world.noise), rtol=0,
                                   atol=1e-12 * scale)
    obstacles = world.occupancy_map.data >= world.occupied_min
    origin = world.occupancy_map.origin[:2]
    beacons = dict(zip(world.beacon_ids, map(tuple, world.beacons)))
    replay = ref.replay_trace(trace, start_covariance, world.noise, world.range_model, beacons,
                              lambda p, b: ref.grid_line_of_sight(obstacles, world.occupancy_map.resolution, origin,
                                                                  p, b, tolerance=1e-6))
    assert replay["readings"] > 10 and replay["undecided"] <= 0.01 * max(replay["pairs"], 1), replay
    np.testing.assert_allclose(replay["covariances"][-1], plan.goal_covariance, rtol=1e-9)
