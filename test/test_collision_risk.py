"""Collision-probability bound: the Gaussian estimate, the clearance, the block bound, and plans under it.

Truth is written here from the formulas: a plain inverse-form EKF over an
edge's steps, the grid S_MIN·√2**j, dominance by the eigenvalues of D − Σ0.
"""
import copy
import dataclasses
import json
import math

import numpy as np
import pytest

from brm_ros.planning.search import collision_risk as cr
from brm_ros.planning.roadmap.query import attach_query
from brm_ros.planning.roadmap.belief_roadmap import PlanningError, RoadmapParams, build_roadmap
from brm_ros.planning.search.dispatch import METHODS, plan_query

#: The methods that take a collision bound (bounded refuses one: INVALID_PARAMETER, test_bounded_search).
RISK_METHODS = tuple(m for m in METHODS if m != "bounded")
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


#: The grid as specified: start variances 1e-8 · √2**j, j = 0..80 (m² and rad² alike).
SPEC_GRID = 1e-8 * math.sqrt(2.0) ** np.arange(81)


def edge_truth(query, edge, start, clearance):
    """max over the edge's steps of λ_max(Σ_t,xy) / c_t², by a plain inverse-form EKF from ``start``.

    ``clearance`` is the module's clearance map (its own test compares it
    with brute force); everything else is independent of the code under test.
    """
    store, run = query.edge_steps(int(edge))
    covariance, worst = np.asarray(start, float), 0.0
    for t in range(run.start, run.stop):
        predicted = store.G[t] @ covariance @ store.G[t].T + store.R[t]
        covariance = np.linalg.inv(np.linalg.inv(predicted) + store.M[t])
        spread = np.linalg.eigvalsh(covariance[:2, :2])[-1]
        worst = max(worst, spread / clearance(store.states_after[t, :2])[0] ** 2)
    return worst


def grid_up(value):
    """The specified grid value at or above ``value``."""
    return SPEC_GRID[np.searchsorted(SPEC_GRID, value)]


def random_covariances(rng, count):
    """Start covariances over orders of magnitude, half of them strongly position–heading correlated.

    Σ0 = S C S with position std 0.01–1 m, heading std 0.001–1 rad, and C a
    correlation matrix: rank one plus a 1e-3 ridge (|ρ| ≈ 1), or of a random
    3 × 3 factor (moderate ρ), or the identity.
    """
    out = []
    for n in range(count):
        scales = np.array([*np.exp(rng.uniform(np.log(0.01), np.log(1.0), 2)),
                           np.exp(rng.uniform(np.log(0.001), np.log(1.0)))])
        kind = n % 4
        if kind < 2:
            v = rng.normal(size=(3, 1))
            corr = v @ v.T + 1e-3 * np.eye(3)
        elif kind == 2:
            v = rng.normal(size=(3, 3))
            corr = v @ v.T
        else:
            corr = np.eye(3)
        corr /= np.sqrt(np.outer(np.diag(corr), np.diag(corr)))
        out.append(scales[:, None] * corr * scales[None, :])
    return np.array(out)


def test_dominating_points_dominate_and_form_the_staircase():
    rng = np.random.default_rng(11)
    covariances = random_covariances(rng, 200)
    rows, i, j = cr.dominating_points(covariances)
    assert np.all(np.diff(rows) >= 0) and set(rows.tolist()) == set(range(200))
    for row in range(200):
        sigma = covariances[row]
        mine = rows == row
        # Every point dominates: diag(p, p, q) − Σ0 is PSD (eigenvalues of the stack at once: LAPACK per matrix).
        points = [np.diag([SPEC_GRID[a], SPEC_GRID[a], SPEC_GRID[b]]) for a, b in zip(i[mine], j[mine])]
        if points:
            assert np.all(np.linalg.eigvalsh(np.array(points) - sigma)[:, 0] >= -1e-12 * SPEC_GRID[i[mine]])
        # A staircase: i increasing, j decreasing.
        assert np.all(np.diff(i[mine]) > 0) and np.all(np.diff(j[mine]) < 0)
        # And it is the Pareto front: for each grid p above λ_max(P), the least dominating grid q (by
        # bisection on PSD-ness, not by the Schur formula) is never below the staircase.
        lam = np.linalg.eigvalsh(sigma[:2, :2])[-1]
        for a in np.flatnonzero(SPEC_GRID > lam * 1.001)[:12]:
            every_q = np.array([np.diag([SPEC_GRID[a], SPEC_GRID[a], SPEC_GRID[b]]) for b in range(81)])
            feasible = np.flatnonzero(np.linalg.eigvalsh(every_q - sigma)[:, 0] >= 0)
            if not feasible.size:
                continue
            least = feasible[0]
            covered = j[mine][i[mine] <= a]
            assert covered.size and covered.min() <= least
    # Uncorrelated starts have exactly one point: (λ_max(P)↑, h↑).
    rows, i, j = cr.dominating_points(np.diag([0.01, 0.02, 0.003])[None])
    assert rows.tolist() == [0]
    assert SPEC_GRID[i[0]] == grid_up(0.02) and SPEC_GRID[j[0]] == grid_up(0.003)


def test_edge_table_is_monotone_in_both_grid_axes(queries):
    query = queries[0]
    risk = cr.QueryRisk(query, 0.1)
    rng = np.random.default_rng(5)
    edges = np.sort(rng.choice(query.roadmap.edge_count, 10, replace=False))
    i, j = np.meshgrid(np.arange(20, 61, 4), np.arange(10, 61, 5), indexing="ij")
    for edge in edges.tolist():
        table = risk.roadmap_table.ratios(np.full(i.size, edge), i.ravel(), j.ravel()).reshape(i.shape)
        assert np.all(np.diff(table, axis=0) >= -1e-12 * table[1:])        # non-decreasing in p
        assert np.all(np.diff(table, axis=1) >= -1e-12 * table[:, 1:])     # non-decreasing in q
    # Over the top of the grid: +inf.
    assert np.all(np.isinf(risk.roadmap_table.ratios(edges[:2], np.array([81, 3]), np.array([3, 81]))))


def test_block_bound_is_conservative_against_a_plain_ekf(queries):
    """Ratio ≥ the true max_t λ_max(Σ_t,xy)/c_t² for starts over orders of magnitude, correlated ones included."""
    rng = np.random.default_rng(6)
    checked = 0
    for query in queries:
        clearance = cr.ClearanceMap(query.roadmap.world)
        risk = cr.QueryRisk(query, 0.1)
        count = query.roadmap.edge_count + len(query.extra_length)
        edges = rng.choice(count, 60, replace=False)
        starts = random_covariances(rng, 60)
        bound = risk.ratios(edges, starts)
        truth = np.array([edge_truth(query, e, s, clearance) for e, s in zip(edges, starts)])
        assert np.all(bound >= truth * (1 - 1e-9))
        checked += int(np.sum(np.isfinite(bound)))
        # admissible() decides exactly what the ratios say, cold or warm table.
        for delta in (0.5, 0.1, 0.01):
            fresh = copy.copy(query)
            fresh.roadmap = copy.copy(query.roadmap)
            fresh.roadmap.caches.pop("collision_risk", None)
            fresh.caches.pop("collision_risk", None)
            cold = cr.QueryRisk(fresh, delta).admissible(edges, starts)
            warm = cr.QueryRisk(query, delta).admissible(edges, starts)
            np.testing.assert_array_equal(cold, bound <= 1 / cr.sigma_multiplier(delta) ** 2)
            np.testing.assert_array_equal(warm, cold)
            # Admitted: every step of the real EKF keeps k σ_max within the clearance.
            k = cr.sigma_multiplier(delta)
            assert np.all(k * k * truth[cold] <= 1 + 1e-9)
    assert checked >= 100


def test_admissibility_is_monotone_in_the_psd_order(queries):
    """Σa ⪯ Σb ⇒ ratio(a) ≤ ratio(b), and admissible(b) ⇒ admissible(a), right at the threshold."""
    rng = np.random.default_rng(7)
    query = queries[2]
    probe = cr.QueryRisk(query, 0.1)
    edges = rng.choice(query.roadmap.edge_count, 80, replace=False)
    small = random_covariances(rng, 80)
    extra = random_covariances(rng, 80) * rng.uniform(0.01, 1.0, (80, 1, 1))
    rank_one = rng.normal(size=(80, 3, 1)) * 0.1
    extra[::2] = rank_one[::2] @ np.swapaxes(rank_one[::2], 1, 2)        # Σb − Σa of rank one
    large = small + extra
    ra, rb = probe.ratios(edges, small), probe.ratios(edges, large)
    assert np.all(ra <= rb * (1 + 1e-12))
    strict = 0
    for edge, a, b, limit in zip(edges, small, large, rb):
        k = 1 / math.sqrt(limit * (1 + 1e-9))
        if not np.isfinite(limit) or 1.5 * k * k / 2 > 700:          # δ would underflow
            continue
        # δ at which Σb is just admissible: then Σa must be too.
        risk = cr.QueryRisk(query, math.exp(-k * k / 2))
        assert risk.admissible(np.array([edge, edge]), np.array([b, a])).tolist() == [True, True]
        strict += int(not cr.QueryRisk(query, math.exp(-k * k / 2 * 1.5)).admissible(
            np.array([edge]), b[None])[0])
    assert strict >= 20                                 # the thresholds were really tested


def isotropic_truth(query, edge, start, clearance):
    """The isotropic bound as specified: the plain EKF from s↑ I, s = λ_max(Σ0)."""
    return edge_truth(query, edge, grid_up(np.linalg.eigvalsh(start)[-1]) * np.eye(3), clearance)


@pytest.mark.parametrize("start, tighter", [(np.diag([0.01, 0.01, 0.5]), 20), (np.diag([0.5, 0.5, 0.0025]), 4)],
                         ids=["heading-dominates", "position-dominates"])
def test_block_bound_is_tighter_than_the_isotropic_one(queries, start, tighter):
    """Σ0 = diag(0.01, 0.01, 0.5): the old bound charged 0.5 m² of position variance, the block bound does not.

    (With diag(0.5, 0.5, 0.0025) the old bound charged 0.5 rad² of heading;
    there the largest ratio is mostly at the first step, before the heading
    matters, so fewer edges gain.)
    """
    query = queries[0]
    clearance = cr.ClearanceMap(query.roadmap.world)
    rng = np.random.default_rng(8)
    edges = rng.choice(query.roadmap.edge_count, 40, replace=False)
    block = cr.QueryRisk(query, 0.1).ratios(edges, np.broadcast_to(start, (40, 3, 3)))
    old = np.array([isotropic_truth(query, e, start, clearance) for e in edges])
    truth = np.array([edge_truth(query, e, start, clearance) for e in edges])
    assert np.all(truth <= block * (1 + 1e-9))
    assert np.all(block <= old * (1 + 1e-9))
    assert np.sum(block < 0.9 * old) >= tighter
    # The isotropic mode kept for comparisons is exactly that old bound.
    iso = cr.QueryRisk(query, 0.1, bound="isotropic").ratios(edges, np.broadcast_to(start, (40, 3, 3)))
    np.testing.assert_allclose(iso, old, rtol=1e-9)
    # So some edges are admissible only under the block bound, at the δ between the two ratios.
    between = np.sqrt(block * old)
    gained = 0
    for edge, limit in zip(edges[block < 0.9 * old], between[block < 0.9 * old]):
        k = 1 / math.sqrt(limit)
        delta = math.exp(-k * k / 2)
        assert cr.QueryRisk(query, delta).admissible(np.array([edge]), start[None])[0]
        assert not cr.QueryRisk(query, delta, bound="isotropic").admissible(np.array([edge]), start[None])[0]
        gained += 1
    assert gained >= tighter


def test_units_heading_variance_is_never_charged_as_position_variance(queries):
    """Heading and position variances are bounded separately, so their units never mix.

    (1) For an uncorrelated diagonal start the bound is sandwiched by the
    truth: truth(Σ0) ≤ ratio ≤ truth(√2 Σ0) (the grid rounds each variance up
    by less than √2), whatever the heading variance — 1e-6 to 1 rad², i.e.
    also after a change of units — while the isotropic bound leaves that band
    as soon as the heading variance differs from the position variance
    enough. (2) Where the position spread cannot depend on the heading (the
    same edges with G = I, no heading → position coupling), scaling the
    heading variance alone does not change admissibility at all.
    """
    query = queries[1]
    clearance = cr.ClearanceMap(query.roadmap.world)
    rng = np.random.default_rng(9)
    edges = rng.choice(query.roadmap.edge_count, 12, replace=False)
    headings = 10.0 ** np.arange(-6, 0.5, 1.5)
    risk = cr.QueryRisk(query, 0.1)
    outside_old = 0
    for edge in edges:
        for h in headings:
            start = np.diag([0.02, 0.02, h])
            got = risk.ratios(np.array([edge]), start[None])[0]
            assert edge_truth(query, edge, start, clearance) <= got * (1 + 1e-9)
            assert got <= edge_truth(query, edge, math.sqrt(2) * start, clearance) * (1 + 1e-9)
            outside_old += isotropic_truth(query, edge, start, clearance) > \
                edge_truth(query, edge, math.sqrt(2) * start, clearance) * (1 + 1e-9)
    assert outside_old >= len(edges)
    # (2) The same roadmap with every motion Jacobian G = I.
    roadmap = copy.copy(query.roadmap)
    roadmap.caches.pop("collision_risk", None)
    steps = roadmap.steps.materialise()
    roadmap.steps = dataclasses.replace(steps, G=np.broadcast_to(np.eye(3), steps.G.shape).copy())
    flat = dataclasses.replace(query, roadmap=roadmap)
    for delta in (0.5, 0.05, 0.005):
        masks = [cr.QueryRisk(flat, delta).admissible(edges, np.broadcast_to(np.diag([0.02, 0.02, h]), (12, 3, 3)))
                 for h in headings]
        assert all(np.array_equal(mask, masks[0]) for mask in masks)
    changed = [cr.QueryRisk(flat, 0.05, bound="isotropic").admissible(
        edges, np.broadcast_to(np.diag([0.02, 0.02, h]), (12, 3, 3))) for h in headings]
    assert not all(np.array_equal(mask, changed[0]) for mask in changed)   # the old bound did mix them


def test_sorted_store_matches_a_dict():
    rng = np.random.default_rng(10)
    store, truth = cr._SortedStore(), {}
    for _ in range(60):
        keys = np.unique(rng.integers(0, 10 ** 7, rng.integers(1, 3000)))
        keys = keys[[key not in truth for key in keys.tolist()]]
        values = rng.normal(size=keys.size)
        store.put(keys, values)
        truth.update(zip(keys.tolist(), values.tolist()))
        wanted = rng.integers(0, 10 ** 7, 500)
        wanted[:250] = rng.choice(np.fromiter(truth, np.int64), 250)
        got = store.get(wanted)
        expected = np.array([truth.get(key, np.nan) for key in wanted.tolist()])
        np.testing.assert_array_equal(got, expected)
    assert len(store) == len(truth)


@pytest.mark.parametrize("method", RISK_METHODS)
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


@pytest.mark.parametrize("method", RISK_METHODS)
def test_delta_one_and_delta_to_one_give_the_unconstrained_plan(queries, method):
    kwargs = {"label_budget": 2000} if method == "exact" else {}
    for query in queries:
        free = plan_query(query, START_COV, method, **kwargs)
        for delta in (1.0, 1.0 - 1e-12):
            plan = plan_query(query, START_COV, method, max_collision_probability=delta, **kwargs)
            assert plan.nodes == free.nodes
            np.testing.assert_array_equal(plan.covariances, free.covariances)


@pytest.mark.parametrize("method", RISK_METHODS)
def test_a_tiny_delta_is_no_valid_path(queries, method):
    with pytest.raises(PlanningError, match="NO_VALID_PATH") as error:
        plan_query(queries[0], START_COV, method, max_collision_probability=1e-300)
    assert "collision probability" in error.value.detail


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
    table = query.roadmap.caches["collision_risk"]["entry"][2]
    computed = table.entries_computed
    assert computed > 0
    assert plan_query(query, START_COV, "brm", max_collision_probability=0.3).nodes == first.nodes
    assert table.entries_computed == computed                    # nothing recomputed
    again = attach_query(query.roadmap, query.start_pose, query.goal_xy)
    plan_query(again, START_COV, "minmax", max_collision_probability=0.2)
    assert query.roadmap.caches["collision_risk"]["entry"][2] is table     # same roadmap table for a new query


def test_plot_draws_the_k_sigma_ellipses(tmp_path, queries, monkeypatch):
    """Every EKF step of the plan gets its dashed k-σ outline, k = √(−2 ln δ), at that step's covariance."""
    import figure_checks as figures
    from brm_ros.planning.search.plan import plan_steps
    from brm_ros.planning.plotting import plot_plans

    query = queries[0]
    plan = plan_query(query, START_COV, "brm", max_collision_probability=0.2)
    k = float(np.sqrt(-2.0 * np.log(0.2)))
    saved = figures.saved_figures(monkeypatch)
    plot_plans(str(tmp_path / "risk.png"), query, [plan], risk_sigma=k)
    (figure, _, _), = saved
    steps = plan_steps(query, plan)
    centres = np.array([step["pose_after"][:2] for step in steps])
    covariances = np.array([step["covariance"] for step in steps])
    dashed = [line for line in figure.axes[0].get_lines() if line.get_linestyle() == "--"]
    outlines = figures.closed_outlines(dashed)
    matched = {figures.ellipse_match(outline, centres, covariances, sigmas=(k,), rtol=1e-6) for outline in outlines}
    assert None not in matched
    assert {index for index, _ in matched} == set(range(len(steps)))        # one outline per step, all at k σ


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
    params["brm_planner"]["ros__parameters"]["range"] = {"max_range": 6.0}    # over config/brm_model.yaml's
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
    assert main(argv + ["--max-collision-probability", "2"]) == 2          # a bad flag: a usage error
    assert "max_collision_probability: must be in (0, 1]" in capsys.readouterr().err


def test_turn_check_bounds_every_step_of_the_turn():
    """turns_admissible's spread, λ_max(Σ_xy) + steps · floor², is at least the largest λ_max(Σ_xy) over the
    steps of the real turn (predict with R, sweep at the node), written out here from the model."""
    from brm_ros.core.motion_model import ControlNoise

    noise = ControlNoise(down_floor=0.003, cross_floor=0.001)
    rng = np.random.default_rng(4)
    M = np.diag([50.0, 20.0, 0.0])
    for _ in range(200):
        A = rng.normal(size=(3, 3))
        covariance = A @ A.T * 10 ** rng.uniform(-4, -1)
        turn = rng.uniform(-np.pi, np.pi)
        sweeps = int(np.rint(abs(turn) / 0.4))
        steps = max(sweeps, 1)
        worst, current, heading = 0.0, covariance.copy(), rng.uniform(-np.pi, np.pi)
        for k in range(steps):
            phi = heading + (k + 0.5) * turn / steps
            c, s = np.cos(phi), np.sin(phi)
            V = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            W = np.diag([noise.down_floor ** 2, noise.cross_floor ** 2,
                         noise.turn_floor ** 2 + noise.turn_per_sqrt_radian ** 2 * abs(turn / steps)])
            current = current + V @ W @ V.T
            worst = max(worst, np.linalg.eigvalsh(current[:2, :2])[-1])
            if sweeps:
                current = np.linalg.inv(np.linalg.inv(current) + M)
                worst = max(worst, np.linalg.eigvalsh(current[:2, :2])[-1])
        bound = np.linalg.eigvalsh(covariance[:2, :2])[-1] + steps * max(noise.down_floor, noise.cross_floor) ** 2
        assert worst <= bound * (1 + 1e-12)
