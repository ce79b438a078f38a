"""Searches against independent references: a plain re-implementation of Alg. 2/3, brute force."""
from collections import deque

import numpy as np
import pytest

import reference_models as ref
from brm_ros.planning.search.measures import make_measure
from brm_ros.planning.planner import BeliefPlanner, plan_steps, step_covariances
from brm_ros.planning.roadmap.query import attach_query
from brm_ros.planning.roadmap.belief_roadmap import PlanningError, RoadmapParams, build_roadmap
from brm_ros.planning.search.dispatch import plan_query
from planning_fixtures import edge_heading, random_world, reference_turn, two_corridor_world

START_COV = np.diag([0.02, 0.02, 0.005])


def _ekf_along(query, edge, covariance):
    """Reference propagation: inverse-form EKF, one step at a time."""
    store, run = query.edge_steps(edge)
    for t in range(run.start, run.stop):
        predicted = store.G[t] @ covariance @ store.G[t].T + store.R[t]
        covariance = np.linalg.inv(np.linalg.inv(predicted) + store.M[t])
    return covariance


def _along_path(query, nodes, edges, covariance):
    """Reference propagation along a node path: the turn at each node, then the edge."""
    heading = query.start_pose[2]
    for a, b, edge in zip(nodes[:-1], nodes[1:], edges):
        covariance = _ekf_along(query, edge, reference_turn(query, a, heading, edge_heading(query, a, b), covariance))
        heading = edge_heading(query, a, b)
    return covariance


def _all_edges(query):
    edges = {}
    for node in range(query.node_count):
        ids, targets = query.out_edges(node)
        edges[node] = list(zip(ids.tolist(), targets.tolist()))
    return edges


def reference_alg2(query, start_cov, minmax=False, measure=None):
    """Prentice & Roy Alg. 2 / 3 written plainly: FIFO, one label per node, no revisits.

    ``measure(Σ) -> float`` orders the labels (the trace by default)."""
    edges = _all_edges(query)
    trace = measure or (lambda c: float(np.trace(c)))
    label = {query.start: (start_cov, (query.start,), trace(start_cov))}
    queue = deque([query.start])
    while queue:
        node = queue.popleft()
        covariance, path, worst = label[node]
        arrival = query.start_pose[2] if len(path) == 1 else edge_heading(query, path[-2], node)
        for edge, target in edges[node]:
            if target in path:
                continue
            turned = reference_turn(query, node, arrival, edge_heading(query, node, target), covariance)
            new = _ekf_along(query, edge, turned)
            value = trace(new)
            if minmax:
                key = (max(value, worst), value)
                old = (label[target][2], trace(label[target][0])) if target in label else (np.inf, np.inf)
            else:
                key, old = value, trace(label[target][0]) if target in label else np.inf
            if key < old:
                label[target] = (new, path + (target,), max(value, worst))
                if target != query.goal and target not in queue:
                    queue.append(target)
    return label[query.goal]


def _query(world, samples, seed, k=5, join_components=True):
    roadmap = build_roadmap(world, RoadmapParams(sampler="uniform", samples=samples, k=k, seed=seed,
                                                 join_components=join_components))
    rng = np.random.default_rng(seed)
    start, goal = rng.choice(roadmap.node_count, 2, replace=False)
    return attach_query(roadmap, [*roadmap.nodes[start] + 0.01, 0.3], roadmap.nodes[goal] - 0.01)


@pytest.mark.parametrize("minmax", [False, True], ids=["alg2-brm", "alg3-minmax"])
def test_searches_reproduce_a_plain_implementation_of_the_paper(minmax):
    method = "minmax" if minmax else "brm"
    reached = 0
    for seed in range(12):
        query = _query(random_world(seed), samples=12, seed=seed, k=4)
        try:
            covariance, path, worst = reference_alg2(query, START_COV, minmax=minmax)
        except KeyError:  # the reference never labelled the goal: unreachable
            with pytest.raises(PlanningError, match="NO_VALID_PATH"):
                plan_query(query, START_COV, method)
            continue
        reached += 1
        plan = plan_query(query, START_COV, method)
        assert tuple(plan.nodes) == path
        np.testing.assert_allclose(plan.goal_covariance, covariance, rtol=1e-9)
        if minmax:
            assert plan.uncertainty.max() == pytest.approx(worst, rel=1e-9)
    assert reached >= 6  # the comparison was made on most graphs, not skipped


@pytest.mark.parametrize("seed", range(5))
def test_brm_and_brm_ekf_give_identical_answers(seed):
    query = _query(random_world(20 + seed, beacons=8), samples=120, seed=seed, k=8)
    fast = plan_query(query, START_COV, "brm")
    slow = plan_query(query, START_COV, "brm-ekf")
    assert fast.nodes == slow.nodes
    np.testing.assert_allclose(fast.covariances, slow.covariances, rtol=1e-9)


def test_minmax_is_no_worse_than_brm_on_its_own_criterion():
    query = _query(random_world(31, beacons=8), samples=150, seed=2, k=8)
    assert plan_query(query, START_COV, "minmax").uncertainty.max() <= \
        plan_query(query, START_COV, "brm").uncertainty.max() + 1e-12


def _simple_path_lengths(query):
    """Brute force: the length of every simple path start → goal, by depth-first enumeration."""
    edges = _all_edges(query)
    lengths = []

    def visit(node, visited, length):
        if node == query.goal:
            lengths.append(length)
            return
        for edge, target in edges[node]:
            if target not in visited:
                visit(target, visited | {target}, length + query.edge_length(edge))

    visit(query.start, {query.start}, 0.0)
    return lengths


#: Seeds of 11-node graphs (9 samples, k = 4) on which the goal is reachable, by several hundred paths.
SHORTEST_SEEDS = (0, 2, 5, 8)


@pytest.mark.parametrize("seed", SHORTEST_SEEDS)
def test_shortest_is_the_shortest_by_brute_force(seed):
    query = _query(random_world(40 + seed), samples=9, seed=seed, k=4)
    lengths = _simple_path_lengths(query)
    assert len(lengths) >= 100, len(lengths)           # compared against hundreds of paths, not skipped
    plan = plan_query(query, START_COV, "shortest")
    assert plan.length_m == pytest.approx(min(lengths), rel=1e-12)
    # Its covariance is propagated along the path afterwards.
    covariance = _along_path(query, plan.nodes, plan.edges, START_COV)
    np.testing.assert_allclose(plan.goal_covariance, covariance, rtol=1e-9)


def test_shortest_reports_no_path_when_brute_force_finds_none():
    # The goal's component is cut off (a roadmap left in pieces: joining them is off).
    query = _query(random_world(41), samples=9, seed=1, k=4, join_components=False)
    assert _simple_path_lengths(query) == []
    with pytest.raises(PlanningError, match="NO_VALID_PATH"):
        plan_query(query, START_COV, "shortest")


def test_brm_detours_through_beacon_coverage():
    world = two_corridor_world()
    planner = BeliefPlanner.build(world, RoadmapParams(sampler="uniform", samples=300, k=10, seed=3))
    query = planner.attach([2.0, 3.5, 0.0], [28.0, 3.5])
    brm = planner.plan_attached(query, START_COV, "brm")
    shortest = planner.plan_attached(query, START_COV, "shortest")
    assert shortest.waypoints[:, 1].max() < 5.0                 # the southern corridor
    assert brm.waypoints[:, 1].max() > 9.0                      # the northern, beacon-covered loop
    assert brm.length_m > 1.2 * shortest.length_m
    assert brm.goal_uncertainty < 0.5 * shortest.goal_uncertainty


def test_without_beacons_brm_takes_the_short_way():
    planner = BeliefPlanner.build(two_corridor_world(beacons_on_detour=False),
                                  RoadmapParams(sampler="uniform", samples=300, k=10, seed=3))
    query = planner.attach([2.0, 3.5, 0.0], [28.0, 3.5])
    assert planner.plan_attached(query, START_COV, "brm").waypoints[:, 1].max() < 5.0


def test_trace_steps_re_propagate_to_the_reported_covariances():
    """plan_steps rebuilt from the world and the formulas (test/reference_models.py): G, R from the poses and
    controls, the readings from the beacon positions, max range and line of sight on the grid."""
    world = random_world(53, beacons=8)               # a world where obstacles hide beacons along the plan
    roadmap = build_roadmap(world, RoadmapParams(sampler="uniform", samples=100, k=8, seed=5))
    query = attach_query(roadmap, [*roadmap.nodes[0], 0.0], roadmap.nodes[1])
    plan = plan_query(query, START_COV, "brm")
    steps = plan_steps(query, plan)
    grid = world.occupancy_map
    obstacles = (grid.data >= 65) | (grid.data < 0)          # the fixture's walls (100) block sight
    beacons = {int(i): tuple(xy) for i, xy in zip(world.beacon_ids, world.beacons)}
    replay = ref.replay_trace(
        steps, START_COV, world.noise, world.range_model, beacons,
        lambda p, b: ref.grid_line_of_sight(obstacles, grid.resolution, grid.origin[:2], p, b, tolerance=1e-6))
    np.testing.assert_allclose(replay["covariances"][-1], plan.goal_covariance, rtol=1e-9)
    assert replay["undecided"] == 0 and replay["readings"] > 100 and replay["blocked"] > 100, replay
    positions, covariances = step_covariances(query, plan)
    assert len(positions) == len(steps)
    np.testing.assert_allclose(covariances, np.array([s["covariance"] for s in steps]), rtol=1e-12)


@pytest.mark.parametrize("measure", ["trace", "determinant", "max_eigenvalue"])
@pytest.mark.parametrize("block", ["full", "position"])
def test_measures(measure, block):
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    covariance = (q * [0.3, 0.2, 0.1]) @ q.T
    size = 3 if block == "full" else 2
    sub = covariance[:size, :size]
    expected = {"trace": np.trace(sub), "determinant": np.linalg.det(sub),
                "max_eigenvalue": np.linalg.eigvalsh(sub).max()}[measure]
    assert make_measure(measure, block)(covariance) == pytest.approx(expected)
    # The search orders labels by the measure: the plain Alg. 2 ordering by the same measure (written here)
    # gives the same path and goal covariance.
    written = {"trace": lambda c: float(np.trace(c[:size, :size])),
               "determinant": lambda c: float(np.linalg.det(c[:size, :size])),
               "max_eigenvalue": lambda c: float(np.linalg.eigvalsh(c[:size, :size]).max())}[measure]
    compared = 0
    for seed in range(8):
        query = _query(random_world(60 + seed), samples=14, seed=seed, k=4)
        try:
            want_covariance, want_path, _ = reference_alg2(query, START_COV, measure=written)
        except KeyError:
            continue
        plan = plan_query(query, START_COV, "brm", measure=measure, block=block)
        assert tuple(plan.nodes) == want_path, seed
        np.testing.assert_allclose(plan.goal_covariance, want_covariance, rtol=1e-9)
        compared += 1
    assert compared >= 4


def test_the_measure_changes_the_choice():
    """On these small graphs the trace and the determinant prefer different paths at least once (so the
    measure test above would notice a search that ignored its measure)."""
    differ = 0
    for seed in range(8):
        query = _query(random_world(60 + seed), samples=14, seed=seed, k=4)
        try:
            by_trace = plan_query(query, START_COV, "brm", measure="trace")
        except PlanningError:
            continue
        by_determinant = plan_query(query, START_COV, "brm", measure="determinant")
        differ += by_trace.nodes != by_determinant.nodes
    assert differ >= 1


def test_search_failures_have_reasons():
    world = two_corridor_world()
    # Wall off the east end completely: the goal side is unreachable.
    data = world.occupancy_map.data.copy()
    data[:, 250:253] = 100
    from brm_ros.planning.world.occupancy_map import OccupancyMap
    from brm_ros.planning.world.planning_world import PlanningWorld
    cut = PlanningWorld(OccupancyMap(data, 0.1), world.beacons, range_model=world.range_model)
    roadmap = build_roadmap(cut, RoadmapParams(sampler="uniform", samples=200, seed=1))
    with pytest.raises(PlanningError, match="NO_VALID_PATH: the goal .* is not connected to the start in the map"):
        attach_query(roadmap, [2.0, 3.5, 0.0], [28.0, 3.5])
    # A roadmap in two pieces in one free space (given nodes are never joined): the search says so.
    near_start = np.array([[2.0, 3.0], [3.0, 3.5], [2.5, 4.0]])
    pieces = build_roadmap(world, RoadmapParams(k=2), nodes=np.concatenate([near_start, near_start + [25.0, 0.0]]))
    query = attach_query(pieces, [2.0, 3.5, 0.0], [28.0, 3.5])
    for method in ("brm", "minmax", "shortest"):
        with pytest.raises(PlanningError, match="NO_VALID_PATH: the goal is not reachable on the roadmap"):
            plan_query(query, START_COV, method)
    with pytest.raises(PlanningError, match="INVALID_START_COVARIANCE"):
        plan_query(query, -START_COV, "brm")
    with pytest.raises(PlanningError, match="INVALID_START_COVARIANCE"):
        plan_query(query, np.full((3, 3), np.nan), "brm")
    big = build_roadmap(random_world(70), RoadmapParams(sampler="uniform", samples=400, k=12, seed=1))
    q = attach_query(big, [*big.nodes[0], 0.0], big.nodes[1])
    with pytest.raises(PlanningError, match="TIMEOUT"):
        plan_query(q, START_COV, "brm-ekf", max_planning_time=1e-6)


def test_query_transfers_follow_the_order_of_the_ids():
    # Out-edges of several nodes can cover a run of consecutive ids out of order; each id must get its own
    # transfer (a view of the run is only right when the ids are consecutive and increasing).
    roadmap = build_roadmap(random_world(3), RoadmapParams(sampler="uniform", samples=30, k=4, seed=1))
    query = attach_query(roadmap, [*roadmap.nodes[0] + 0.01, 0.0], roadmap.nodes[1] - 0.01)
    ids = np.concatenate([np.arange(roadmap.out_start[2], roadmap.out_start[3]),
                          np.arange(roadmap.out_start[1], roadmap.out_start[2])])
    np.testing.assert_array_equal(query.transfers(ids), roadmap.transfers[ids])
    run = np.arange(roadmap.out_start[1], roadmap.out_start[3])
    np.testing.assert_array_equal(query.transfers(run), roadmap.transfers[run])
