"""Collision-probability bound: the Gaussian estimate, the clearance, the edge tables, and plans under it."""
import json
import math
import time

import numpy as np
import pytest

from brm_ros.planning import collision_risk as cr
from brm_ros.planning.query import attach_query
from brm_ros.planning.roadmap import PlanningError, RoadmapParams, build_roadmap
from brm_ros.planning.search import METHODS, plan_query
from planning_fixtures import random_world, two_corridor_world

START_COV = np.diag([0.02, 0.02, 0.005])


def exact_clearance(world, xy):
    """Brute force: distance from each point to the nearest inflated (or off-map) cell square."""
    grid = world.occupancy_map
    blocked = np.pad(world.inflated, 1, constant_values=True)
    rows, cols = np.nonzero(blocked)
    rows, cols = rows - 1, cols - 1                      # cell indices (off-map ring included)
    uv = grid.world_to_local(np.asarray(xy, float).reshape(-1, 2))
    out = np.empty(len(uv))
    for i, (u, v) in enumerate(uv):
        dx = np.maximum(np.maximum(cols - u, u - (cols + 1)), 0.0)
        dy = np.maximum(np.maximum(rows - v, v - (rows + 1)), 0.0)
        out[i] = np.hypot(dx, dy).min() * grid.resolution
    return out


def plain_ekf_steps(query, plan):
    """Positions and covariances after every EKF step, inverse form, independent of the library's EKF."""
    covariance = plan.covariances[0]
    positions, covariances = [], []
    for edge in plan.edges:
        store, run = query.edge_steps(edge)
        for t in range(run.start, run.stop):
            predicted = store.G[t] @ covariance @ store.G[t].T + store.R[t]
            covariance = np.linalg.inv(np.linalg.inv(predicted) + store.M[t])
            positions.append(store.states_after[t, :2])
            covariances.append(covariance)
    return np.array(positions), np.array(covariances)


def _query(seed, samples=60, k=6):
    world = random_world(seed, beacons=8)
    roadmap = build_roadmap(world, RoadmapParams(sampler="uniform", samples=samples, k=k, seed=seed))
    for attempt in range(40):
        rng = np.random.default_rng(seed * 100 + attempt)
        start, goal = rng.choice(roadmap.node_count, 2, replace=False)
        query = attach_query(roadmap, [*roadmap.nodes[start] + 0.01, 0.3], roadmap.nodes[goal] - 0.01)
        try:
            plan_query(query, START_COV, "shortest")
            return query
        except PlanningError:
            continue
    raise AssertionError("no reachable query")


@pytest.fixture(scope="module")
def queries():
    return [_query(seed) for seed in (1, 2, 3)]


def test_sigma_multiplier_and_the_gaussian_mass_outside_the_ellipse():
    for delta in (0.5, 0.1, 0.01, 1e-4):
        k = cr.sigma_multiplier(delta)
        assert math.exp(-k * k / 2) == pytest.approx(delta)
    assert cr.sigma_multiplier(1.0) == 0.0
    for bad in (0.0, -0.1, 1.01, float("nan")):
        with pytest.raises(ValueError, match="max_collision_probability"):
            cr.sigma_multiplier(bad)
    # Monte Carlo: the mass outside the k-σ ellipse of a 2-D Gaussian is exp(-k²/2),
    # and outside the disc of radius k sqrt(λ_max) it is less.
    rng = np.random.default_rng(0)
    P = np.array([[0.5, 0.2], [0.2, 0.1]])
    x = rng.multivariate_normal([0, 0], P, size=200_000)
    mahalanobis = np.einsum("ni,ij,nj->n", x, np.linalg.inv(P), x)
    k = cr.sigma_multiplier(0.05)
    assert np.mean(mahalanobis > k * k) == pytest.approx(0.05, abs=0.003)
    radius = k * np.sqrt(np.linalg.eigvalsh(P)[-1])
    assert np.mean(np.hypot(x[:, 0], x[:, 1]) > radius) < 0.05


def test_clearance_is_a_positive_lower_bound_of_the_true_distance():
    world = random_world(7)
    clearance = cr.ClearanceMap(world)
    rng = np.random.default_rng(3)
    xy = rng.uniform([0.05, 0.05], [19.95, 11.95], size=(400, 2))
    truth = exact_clearance(world, xy)
    got = clearance(xy)
    assert np.all(got <= truth + 1e-12)
    assert np.all(got >= truth - math.sqrt(2) * 0.1 - 1e-9)           # at most a cell diagonal below
    assert np.all(got[truth > 1e-9] > 0)                              # positive wherever truly clear
    # Points right next to a wall (within a cell) are still measured exactly by the window.
    near = (truth > 0) & (truth < 0.15)
    np.testing.assert_allclose(got[near], truth[near], atol=1e-12)


def test_edge_table_is_conservative_and_monotone(queries):
    query = queries[0]
    risk = cr.QueryRisk(query, 0.1)
    rng = np.random.default_rng(5)
    edges = np.sort(rng.choice(query.roadmap.edge_count, 40, replace=False))
    table = risk.roadmap_table
    clearance = cr.ClearanceMap(query.roadmap.world)
    for edge in edges.tolist():
        ratios = table.ratios(np.full(cr.S_COUNT, edge), np.arange(cr.S_COUNT))
        assert np.all(np.diff(ratios) >= -1e-12 * ratios[1:])        # r_e(s) non-decreasing in s
        # Any (anisotropic) start below the grid value: every step within the table's ratio.
        A = rng.normal(size=(3, 3)) * rng.uniform(0.01, 0.3)
        start = A @ A.T
        ratio = table.ratios(np.array([edge]), cr.grid_index(cr.lambda_max(start[None])))[0]
        store, run = query.edge_steps(edge)
        covariance, worst = start, 0.0
        for t in range(run.start, run.stop):
            predicted = store.G[t] @ covariance @ store.G[t].T + store.R[t]
            covariance = np.linalg.inv(np.linalg.inv(predicted) + store.M[t])
            spread = np.linalg.eigvalsh(covariance[:2, :2])[-1]
            worst = max(worst, spread / clearance(store.states_after[t, :2])[0] ** 2)
        assert worst <= ratio * (1 + 1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_plans_under_the_bound_keep_k_sigma_clear_of_walls(queries, method):
    """Re-propagated by a plain EKF: k σ_max ≤ the true clearance at every step, for every method."""
    kwargs = {"label_budget": 2000} if method == "exact" else {}
    checked = 0
    for query in queries:
        for delta in (0.3, 0.01):
            k = cr.sigma_multiplier(delta)
            try:
                plan = plan_query(query, START_COV, method, max_collision_probability=delta, **kwargs)
            except PlanningError as error:
                assert error.code == "NO_VALID_PATH"
                continue
            positions, covariances = plain_ekf_steps(query, plan)
            sigma = np.sqrt(np.linalg.eigvalsh(covariances[:, :2, :2])[:, -1])
            assert np.all(k * sigma <= exact_clearance(query.roadmap.world, positions))
            assert plan.max_collision_probability == delta
            checked += 1
    assert checked >= 3


@pytest.mark.parametrize("method", METHODS)
def test_delta_one_and_delta_to_one_give_the_unconstrained_plan(queries, method):
    kwargs = {"label_budget": 2000} if method == "exact" else {}
    for query in queries:
        free = plan_query(query, START_COV, method, **kwargs)
        for delta in (1.0, 1.0 - 1e-12):
            plan = plan_query(query, START_COV, method, max_collision_probability=delta, **kwargs)
            assert plan.nodes == free.nodes
            np.testing.assert_array_equal(plan.covariances, free.covariances)


@pytest.mark.parametrize("method", METHODS)
def test_a_tiny_delta_is_no_valid_path_quickly(queries, method):
    clock = time.perf_counter()
    with pytest.raises(PlanningError, match="NO_VALID_PATH") as error:
        plan_query(queries[0], START_COV, method, max_collision_probability=1e-300)
    assert "collision probability" in error.value.detail
    assert time.perf_counter() - clock < 5.0


def test_a_tighter_bound_keeps_further_from_walls():
    """A bound the free plan violates moves the plan away from the walls, and the new plan satisfies it."""
    world = two_corridor_world()
    roadmap = build_roadmap(world, RoadmapParams(sampler="uniform", samples=250, k=10, seed=3))
    query = attach_query(roadmap, [2.0, 3.5, 0.0], [28.0, 3.5])
    free = plan_query(query, START_COV, "brm")
    positions, covariances = plain_ekf_steps(query, free)
    sigma = np.sqrt(np.linalg.eigvalsh(covariances[:, :2, :2])[:, -1])
    clearance = exact_clearance(world, positions)
    # k_free: the largest k the free plan passes; ask for 1.5 k_free.
    k_free = float(np.min(clearance / sigma))
    delta = math.exp(-(1.5 * k_free) ** 2 / 2)
    plan = plan_query(query, START_COV, "brm", max_collision_probability=delta)
    assert plan.nodes != free.nodes
    positions, covariances = plain_ekf_steps(query, plan)
    sigma = np.sqrt(np.linalg.eigvalsh(covariances[:, :2, :2])[:, -1])
    assert np.all(1.5 * k_free * sigma <= exact_clearance(world, positions))


def test_tables_are_cached_on_the_roadmap_and_reused(queries):
    query = queries[1]
    first = plan_query(query, START_COV, "brm", max_collision_probability=0.3)
    table = query.roadmap._collision_risk["entry"][2]
    computed = table.entries_computed
    assert computed > 0
    assert plan_query(query, START_COV, "brm", max_collision_probability=0.3).nodes == first.nodes
    assert table.entries_computed == computed                    # nothing recomputed
    again = attach_query(query.roadmap, query.start_pose, query.goal_xy)
    plan_query(again, START_COV, "minmax", max_collision_probability=0.2)
    assert query.roadmap._collision_risk["entry"][2] is table     # same roadmap table for a new query


def test_plot_draws_the_k_sigma_ellipses(tmp_path, queries):
    from PIL import Image

    from brm_ros.planning.plotting import plot_plans

    query = queries[0]
    plan = plan_query(query, START_COV, "brm", max_collision_probability=0.2)
    out = tmp_path / "risk.png"
    plot_plans(str(out), query, [plan], risk_sigma=cr.sigma_multiplier(0.2))
    assert Image.open(out).size[0] > 500


def test_brm_plan_cli_flags(tmp_path, capsys):
    from brm_ros.cli.plan import main

    import yaml
    from PIL import Image as PILImage

    world = two_corridor_world()
    pixels = np.where(world.occupancy_map.data[::-1] >= 65, 0, 254).astype(np.uint8)
    PILImage.fromarray(pixels).save(tmp_path / "map.pgm")
    (tmp_path / "map.yaml").write_text(yaml.safe_dump({
        "image": "map.pgm", "resolution": 0.1, "origin": [0.0, 0.0, 0.0], "negate": 0,
        "occupied_thresh": 0.65, "free_thresh": 0.196}))
    (tmp_path / "beacons.yaml").write_text(yaml.safe_dump({"beacons": [
        {"id": i, "x": float(x), "y": float(y)} for i, (x, y) in enumerate(world.beacons)]}))
    params = yaml.safe_load(open("config/brm_planner.yaml"))
    params["brm_planner"]["ros__parameters"]["range"]["max_range"] = 6.0
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    argv = ["--map", str(tmp_path / "map.yaml"), "--beacons", str(tmp_path / "beacons.yaml"),
            "--params", str(tmp_path / "params.yaml"), "--start", "2", "3.5", "0", "--goal", "28", "3.5",
            "--samples", "150", "--k", "8", "--seed", "2", "--json"]
    assert main(argv + ["--method", "exact", "--compare", "brm", "--max-collision-probability", "0.9",
                        "--label-budget", "3000", "--plot", str(tmp_path / "p.png")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["method"] == "exact" and out["max_collision_probability"] == 0.9
    assert {"complete", "stop_reason", "labels_created", "labels_pruned"} <= set(out)
    assert out["uncertainty_at_goal"] <= out["comparison"][0]["uncertainty_at_goal"] + 1e-12
    assert (tmp_path / "p.png").exists()
    assert main(argv + ["--max-collision-probability", "1e-300"]) == 1
    assert "NO_VALID_PATH" in capsys.readouterr().err
    assert main(argv + ["--max-collision-probability", "2"]) == 1
    assert "INVALID_PARAMETER" in capsys.readouterr().err
