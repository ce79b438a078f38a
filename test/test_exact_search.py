"""Exact search: brute force over every walk, monotonicity, bounds, budgets, and never worse than brm."""
import numpy as np
import pytest

from brm_ros.core.star_product import apply_scattering
from brm_ros.planning.search.collision_risk import QueryRisk
from brm_ros.planning.search.exact_search import _psd, exact_search
from brm_ros.planning.search.measures import make_measure
from brm_ros.planning.roadmap.belief_roadmap import PlanningError
from brm_ros.planning.search.dispatch import METHODS, plan_query
from planning_fixtures import edge_heading, random_query, reference_turn

START_COV = np.diag([0.02, 0.02, 0.005])


def _query(seed, samples, k=3, beacons=6):
    return random_query(seed, samples, k, beacons)


def _reachable_query(seed, samples, k=6, beacons=8):
    """The first query from ``seed`` on whose goal is reachable."""
    for attempt in range(seed, seed + 50):
        query = _query(attempt, samples, k=k, beacons=beacons)
        try:
            plan_query(query, START_COV, "shortest")
            return query
        except PlanningError:
            continue
    raise AssertionError("no reachable query")


def brute_force_by_hops(query, start_cov, max_edges, measure, length_weight=0.0, max_uncertainty=np.inf, risk=None):
    """Best cost over ALL walks start → goal of exactly h edges, h = 0 .. ``max_edges`` (revisits allowed;
    a walk ends where it first reaches the goal), by DFS: ``costs[h]`` (inf where there is none).

    One enumeration serves every hop limit: the best walk of at most h edges is the best of ``costs[:h + 1]``.
    """
    costs = np.full(max_edges + 1, np.inf)
    information = {}                        # node -> its sweep information, the same at every visit

    def visit(node, covariance, heading, length, edges):
        if node == query.goal:
            costs[edges] = min(costs[edges], float(measure(covariance)) + length_weight * length)
            return
        if edges == max_edges:
            return
        ids, targets = query.out_edges(node)
        for edge, target in zip(ids.tolist(), targets.tolist()):
            out = edge_heading(query, node, target)
            turned = reference_turn(query, node, heading, out, covariance, information)
            if risk is not None and not risk.admissible(np.array([edge]), turned[None])[0]:
                continue
            after = apply_scattering(query.transfers(np.array([edge])), turned[None], validate=False)[0]
            if float(measure(after)) > max_uncertainty:
                continue
            visit(target, after, out, length + query.edge_length(edge), edges + 1)

    visit(query.start, start_cov, query.start_pose[2], 0.0, 0)
    return costs


def brute_force(query, start_cov, max_edges, measure, **options):
    """Best cost over ALL walks start → goal of at most ``max_edges`` edges (inf if there is none)."""
    return float(brute_force_by_hops(query, start_cov, max_edges, measure, **options).min())


def _cost(plan, length_weight=0.0):
    return plan.goal_uncertainty + length_weight * plan.length_m


SMALL_GRAPHS = [(seed, 6 + seed % 4) for seed in range(12)]


def _small_cases(limit):
    """Small graphs where the goal is reachable, with their brute-force optima for hop limits 1..limit."""
    cases = []
    metric = make_measure()
    for seed, samples in SMALL_GRAPHS:
        query = _query(seed, samples)
        # optima[h - 1]: the best walk of at most h edges, h = 1 .. limit
        optima = np.minimum.accumulate(brute_force_by_hops(query, START_COV, limit, metric))[1:]
        if np.isfinite(optima[-1]):
            cases.append((seed, query, optima))
    return cases


@pytest.fixture(scope="module")
def small_cases():
    return _small_cases(6)


def test_exact_with_a_hop_limit_equals_brute_force_over_all_walks(small_cases):
    assert len(small_cases) >= 5
    compared = 0
    for seed, query, optima in small_cases:
        for hops in (len(optima) - 2, len(optima)):
            expected = optima[hops - 1]
            if not np.isfinite(expected):
                with pytest.raises(PlanningError, match="NO_VALID_PATH"):
                    plan_query(query, START_COV, "exact", max_edges=hops, dominance_tolerance=0.0)
                continue
            plan = plan_query(query, START_COV, "exact", max_edges=hops, dominance_tolerance=0.0)
            assert plan.complete
            assert len(plan.edges) <= hops
            assert plan.goal_uncertainty == pytest.approx(expected, rel=1e-9), (seed, hops)
            compared += 1
    # Every case has a finite optimum at the full hop limit (that is how the cases were chosen).
    assert compared >= len(small_cases) + 2, compared


def test_exact_without_hop_limit_is_no_worse_than_any_bounded_optimum(small_cases):
    improved_by_revisit = 0
    for seed, query, optima in small_cases:
        plan = plan_query(query, START_COV, "exact")
        assert plan.complete
        tolerance = 1e-5 * len(plan.nodes) * 3      # what the default ε = 1e-5 may cost (module docstring)
        assert plan.goal_uncertainty <= min(optima) + tolerance, seed
        brm = plan_query(query, START_COV, "brm")
        assert plan.goal_uncertainty <= brm.goal_uncertainty + 1e-12
        if plan.goal_uncertainty < brm.goal_uncertainty - 1e-9 and len(set(plan.nodes)) < len(plan.nodes):
            improved_by_revisit += 1
    # The point of the exercise: some optimal plans go back to a node, which Alg. 2 forbids.
    assert improved_by_revisit >= 1


def test_exact_with_length_weight_and_uncertainty_bound_equals_brute_force(small_cases):
    metric = make_measure()
    compared = 0
    for seed, query, optima in small_cases[:5]:
        weight = 2e-4
        bound = 1.5 * optima[-1]
        expected = brute_force(query, START_COV, 5, metric, length_weight=weight, max_uncertainty=bound)
        if not np.isfinite(expected):
            continue
        plan = plan_query(query, START_COV, "exact", max_edges=5, dominance_tolerance=0.0, length_weight=weight,
                          max_uncertainty=bound)
        assert _cost(plan, weight) == pytest.approx(expected, rel=1e-9)
        assert np.all(plan.uncertainty[1:] <= bound)
        compared += 1
    assert compared >= 3


def test_exact_under_a_collision_bound_equals_brute_force_on_the_admissible_graph(small_cases):
    metric = make_measure()
    compared = 0
    for seed, query, optima in small_cases:
        risk = QueryRisk(query, 0.2)
        expected = brute_force(query, START_COV, 5, metric, risk=risk)
        if not np.isfinite(expected):
            with pytest.raises(PlanningError, match="NO_VALID_PATH"):
                plan_query(query, START_COV, "exact", max_edges=5, dominance_tolerance=0.0,
                           max_collision_probability=0.2)
            continue
        plan = plan_query(query, START_COV, "exact", max_edges=5, dominance_tolerance=0.0,
                          max_collision_probability=0.2)
        assert plan.goal_uncertainty == pytest.approx(expected, rel=1e-9)
        compared += 1
    assert compared >= 2


def test_a_large_length_weight_gives_the_shortest_path():
    query = _reachable_query(3, 60)
    shortest = plan_query(query, START_COV, "shortest")
    plan = plan_query(query, START_COV, "exact", length_weight=1e3)
    assert plan.complete
    assert plan.length_m == pytest.approx(shortest.length_m, rel=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_exact_is_never_worse_than_brm(seed):
    query = _reachable_query(100 + 10 * seed, 80)
    brm = plan_query(query, START_COV, "brm")
    exact = plan_query(query, START_COV, "exact", label_budget=3000)
    assert exact.goal_uncertainty <= brm.goal_uncertainty + 1e-12
    assert exact.labels_created > 0
    if not exact.complete:
        assert exact.stop_reason == "LABEL_BUDGET"
    # The reported covariances are the plain propagation along the returned walk.
    covariance, heading = START_COV, query.start_pose[2]
    for a, b, edge in zip(exact.nodes[:-1], exact.nodes[1:], exact.edges):
        covariance = reference_turn(query, a, heading, edge_heading(query, a, b), covariance)
        heading = edge_heading(query, a, b)
        store, run = query.edge_steps(edge)
        for t in range(run.start, run.stop):
            covariance = np.linalg.inv(np.linalg.inv(store.G[t] @ covariance @ store.G[t].T + store.R[t])
                                       + store.M[t])
    np.testing.assert_allclose(exact.goal_covariance, covariance, rtol=1e-8)


def test_budget_and_time_limits_return_the_best_plan_so_far_marked_incomplete():
    query = _reachable_query(150, 80)
    brm = plan_query(query, START_COV, "brm")
    plan = plan_query(query, START_COV, "exact", label_budget=10)
    assert not plan.complete and plan.stop_reason == "LABEL_BUDGET"
    assert plan.goal_uncertainty <= brm.goal_uncertainty + 1e-12
    # A deadline that expires during the incumbent search is a TIMEOUT (no plan yet) ...
    with pytest.raises(PlanningError, match="TIMEOUT"):
        plan_query(query, START_COV, "exact", max_planning_time=1e-9)
    # ... and one that expires in the label search returns the incumbent, marked.
    metric = make_measure()
    result = exact_search(query, START_COV, metric, deadline=0.0, incumbent=tuple(brm.nodes))
    assert not result.complete and result.stop_reason == "TIMEOUT"
    assert result.nodes == tuple(brm.nodes) and result.from_incumbent


def test_other_methods_report_complete_plans():
    query = _reachable_query(102, 40, k=5)
    for method in set(METHODS) - {"exact"}:
        options = {"max_position_sigma": 100.0} if method == "bounded" else {}    # bounded needs its bound
        plan = plan_query(query, START_COV, method, **options)
        assert plan.complete and plan.stop_reason == "" and plan.max_collision_probability == 1.0


def test_riccati_map_is_monotone_and_the_goal_bound_holds():
    """Σa ⪯ Σb ⇒ f_e(Σa) ⪯ f_e(Σb) on real edges; f_e(0) is below every arrival (the lower bound)."""
    query = _reachable_query(104, 40, k=5)
    rng = np.random.default_rng(0)
    edges = rng.choice(query.roadmap.edge_count, 60)
    A = rng.normal(size=(60, 3, 3)) * 0.1
    low = A @ np.swapaxes(A, 1, 2)
    B = rng.normal(size=(60, 3, 3)) * 0.05
    high = low + B @ np.swapaxes(B, 1, 2)
    S = query.transfers(np.sort(edges))
    f_low, f_high = apply_scattering(S, low), apply_scattering(S, high)
    f_zero = apply_scattering(S, np.zeros((60, 3, 3)))
    assert np.all(np.linalg.eigvalsh(f_high - f_low)[:, 0] >= -1e-12)
    assert np.all(np.linalg.eigvalsh(f_low - f_zero)[:, 0] >= -1e-12)
    for name in ("trace", "determinant", "max_eigenvalue"):
        for block in ("full", "position"):
            m = make_measure(name, block)
            assert np.all(m(f_low) <= m(f_high) + 1e-15)


def test_psd_test_matches_eigenvalues():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(2000, 3, 3))
    D = A + np.swapaxes(A, 1, 2)
    D[:1000] = D[:1000] @ D[:1000]                      # half PSD
    tolerance = rng.uniform(0, 2, 2000)
    expected = np.linalg.eigvalsh(D)[:, 0] + tolerance >= 0
    got = _psd(D, tolerance)
    margin = np.abs(np.linalg.eigvalsh(D)[:, 0] + tolerance) > 1e-9
    np.testing.assert_array_equal(got[margin], expected[margin])


def test_invalid_parameters_are_reported():
    query = _reachable_query(105, 30, k=5)
    for kwargs in ({"length_weight": -1.0}, {"max_uncertainty": 0.0}, {"dominance_tolerance": -1e-3},
                   {"label_budget": 0}, {"max_edges": 0}, {"max_collision_probability": 0.0},
                   {"max_collision_probability": 1.5}):
        with pytest.raises(PlanningError, match="INVALID_PARAMETER"):
            plan_query(query, START_COV, "exact", **kwargs)


def test_an_unreachable_uncertainty_bound_is_no_valid_path():
    query = _reachable_query(106, 40, k=5)
    with pytest.raises(PlanningError, match="NO_VALID_PATH"):
        plan_query(query, START_COV, "exact", max_uncertainty=1e-6)
