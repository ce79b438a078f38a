"""``bounded``: the shortest walk whose σ = √tr Σxy stays ≤ S after every EKF step, against brute force.

The brute force is written here from the model: every walk (revisits
allowed) from the start, shorter than bounded's answer, driven step by step —
the turn in place at each node (``reference_turn``: n = max(round(|T| /
turn_step), 1) steps of G = I, R = V W Vᵀ, a sweep after each when the turn
takes sweeps) and then the edge's straight steps Σ̄ = G Σ Gᵀ + R,
Σ = (Σ̄⁻¹ + M)⁻¹ — with a prefix dropped as soon as one step has σ > S (the
bound is per step, so no continuation of it can be feasible). No such walk
may exist, and bounded's own walk, re-driven here, must keep the bound and
have the length it reports.
"""
import dataclasses

import numpy as np
import pytest

from brm_ros.planning.errors import PlanningError
from brm_ros.planning.search.bounded_search import bounded_search, least_achievable_sigma
from brm_ros.planning.search.dispatch import plan_query
from brm_ros.planning.search.plan import plan_steps
from planning_fixtures import edge_heading, random_query

START_COV = np.diag([0.02, 0.02, 0.005])
#: σ [m] compared with this slack: the test's inverse-form EKF and the kernel's solve differ by round-off.
SLACK = 1e-9


def _query(seed, samples, k=4, beacons=5):
    return random_query(seed, samples, k, beacons)


def _sigma(covariance):
    return float(np.sqrt(covariance[0, 0] + covariance[1, 1]))


def _drive(query, edge, covariance, bound):
    """The edge's straight steps from ``covariance``: (Σ at its end, largest σ on the way), or None past ``bound``."""
    store, steps = query.edge_steps(edge)
    peak = 0.0
    for G, R, M in zip(store.G[steps], store.R[steps], store.M[steps]):
        predicted = G @ covariance @ G.T + R
        covariance = np.linalg.inv(np.linalg.inv(predicted) + M)
        peak = max(peak, _sigma(covariance))
        if peak > bound + SLACK:
            return None
    return covariance, peak


def _turn(query, node, heading_in, heading_out, covariance, bound):
    """``reference_turn`` one step at a time, every step's σ checked: (Σ after it, largest σ), or None past ``bound``."""
    turn = (heading_out - heading_in + np.pi) % (2 * np.pi) - np.pi
    if turn == -np.pi:
        turn = np.pi
    if turn == 0.0:
        return covariance, 0.0
    sweeps = int(np.rint(abs(turn) / query.roadmap.params.turn_step))
    n = max(sweeps, 1)
    noise = query.roadmap.world.noise
    xy = query.position(node)
    M = query.roadmap.world.information(np.array([[xy[0], xy[1], 0.0]]))[0] if sweeps else np.zeros((3, 3))
    peak = 0.0
    for k in range(n):
        phi = heading_in + (k + 0.5) * turn / n
        V = np.array([[np.cos(phi), np.cos(phi + np.pi / 2), 0.0], [np.sin(phi), np.sin(phi + np.pi / 2), 0.0],
                      [0.0, 0.0, 1.0]])
        W = np.diag([noise.down_floor ** 2, noise.cross_floor ** 2,
                     noise.turn_floor ** 2 + noise.turn_per_sqrt_radian ** 2 * abs(turn / n)])
        covariance = np.linalg.inv(np.linalg.inv(covariance + V @ W @ V.T) + M)
        peak = max(peak, _sigma(covariance))
        if peak > bound + SLACK:
            return None
    return covariance, peak


def _edge(query, a, b):
    ids, targets = query.out_edges(a)
    return int(ids[list(targets).index(b)])


def drive_walk(query, nodes, start_cov, bound=np.inf):
    """(largest σ [m] after any step of the walk through ``nodes``, the start's own included; its length [m]),
    or None when a step has σ > ``bound``."""
    covariance, heading, peak, length = start_cov, query.start_pose[2], _sigma(start_cov), 0.0
    for a, b in zip(nodes[:-1], nodes[1:]):
        edge, out = _edge(query, a, b), edge_heading(query, a, b)
        turned = _turn(query, a, heading, out, covariance, bound)
        driven = None if turned is None else _drive(query, edge, turned[0], bound)
        if driven is None:
            return None
        covariance, heading = driven[0], out
        peak, length = max(peak, turned[1], driven[1]), length + query.edge_length(edge)
    return peak, length


def brute_force_shorter(query, start_cov, bound, shorter_than):
    """Every walk start → goal of length < ``shorter_than`` [m] keeping σ ≤ ``bound`` at every step (DFS)."""
    found = []
    if _sigma(start_cov) > bound:
        return found

    def visit(node, covariance, heading, length, walk):
        if node == query.goal:
            found.append((length, walk))
            return
        ids, targets = query.out_edges(node)
        for edge, target in zip(ids.tolist(), targets.tolist()):
            new_length = length + query.edge_length(edge)
            if new_length >= shorter_than - 1e-9:
                continue
            out = edge_heading(query, node, target)
            turned = _turn(query, node, heading, out, covariance, bound)
            if turned is None:
                continue
            driven = _drive(query, edge, turned[0], bound)
            if driven is None:
                continue
            visit(target, driven[0], out, new_length, walk + (target,))

    visit(query.start, start_cov, query.start_pose[2], 0.0, (query.start,))
    return found


def _shortest_sigma_peak(query):
    shortest = plan_query(query, START_COV, "shortest")
    return drive_walk(query, shortest.nodes, START_COV)[0], shortest.length_m


CASES = [(seed, 7 + seed % 4) for seed in range(9)]      # seed 9: 25 s of brute force


def _cases():
    cases = []
    for seed, samples in CASES:
        query = _query(seed, samples)
        try:
            peak, shortest = _shortest_sigma_peak(query)
        except PlanningError:
            continue                                  # goal not reachable on this small roadmap
        cases.append((seed, query, peak, shortest))
    return cases


@pytest.fixture(scope="module")
def cases():
    return _cases()


def test_bounded_is_the_shortest_walk_keeping_the_bound_by_brute_force(cases):
    assert len(cases) >= 6
    answered = refused = 0
    for seed, query, shortest_peak, shortest_length in cases:
        floor = _sigma(START_COV)
        for fraction in (1.01, 0.9, 0.75, 0.6):
            bound = floor + fraction * (shortest_peak - floor)
            try:
                result = bounded_search(query, START_COV, bound)
            except PlanningError as error:
                assert error.code == "NO_VALID_PATH", (seed, bound, error)
                assert f"{bound:g}" in str(error) and "least achievable bound" in str(error)
                # nothing shorter than a generous horizon keeps the bound (the search proved: none at all)
                assert not brute_force_shorter(query, START_COV, bound, 1.5 * shortest_length), (seed, bound)
                refused += 1
                continue
            assert result.nodes[0] == query.start and result.nodes[-1] == query.goal
            peak, length = drive_walk(query, list(result.nodes), START_COV)
            assert length == pytest.approx(result.length, rel=1e-12)
            assert peak == pytest.approx(result.peak_sigma, rel=1e-7)
            # bounded's walk keeps the bound at every step (the test's own EKF, turn steps included)
            assert drive_walk(query, list(result.nodes), START_COV, bound) is not None, (seed, bound)
            assert brute_force_shorter(query, START_COV, bound, result.length) == [], (seed, bound)
            assert length >= shortest_length - 1e-9
            if fraction > 1:
                assert length == pytest.approx(shortest_length, rel=1e-12)   # shortest itself is feasible
            answered += 1
    assert answered >= 8 and refused >= 1, (answered, refused)


def test_the_bound_holds_along_the_trace(cases):
    checked = 0
    for seed, query, shortest_peak, _ in cases[:6]:
        bound = _sigma(START_COV) + 0.8 * (shortest_peak - _sigma(START_COV))
        try:
            plan = plan_query(query, START_COV, "bounded", max_position_sigma=bound)
        except PlanningError:
            continue
        assert plan.complete and plan.labels > 0 and plan.max_position_sigma == bound
        covariance = START_COV
        assert _sigma(covariance) <= bound
        for step in plan_steps(query, plan):         # re-run the trace's steps with this test's EKF
            G, R, M = (np.array(step[name]) for name in ("G", "R", "M"))
            covariance = np.linalg.inv(np.linalg.inv(G @ covariance @ G.T + R) + M)
            assert _sigma(covariance) <= bound + SLACK, (seed, step["leg"], step["kind"])
        checked += 1
    assert checked >= 3


def test_a_bound_below_the_start_or_unreachable_is_no_valid_path_naming_both_bounds(cases):
    _, query, _, _ = cases[0]
    with pytest.raises(PlanningError) as error:
        bounded_search(query, START_COV, 0.5 * _sigma(START_COV))
    assert error.value.code == "NO_VALID_PATH" and "exceeds" in str(error.value)
    # a case whose least bound is set by the walk, not by the start belief itself
    least, query = next((value, q) for value, q in ((least_achievable_sigma(q, START_COV), q) for _, q, _, _ in cases)
                        if value > 1.01 * _sigma(START_COV))
    # just above the least bound a walk exists, and no walk's peak is below the least bound
    result = bounded_search(query, START_COV, least * (1 + 1e-6))
    assert drive_walk(query, list(result.nodes), START_COV)[0] >= least * (1 - 1e-9)
    below = least * (1 - 1e-3)
    with pytest.raises(PlanningError) as error:
        plan_query(query, START_COV, "bounded", max_position_sigma=below)
    assert error.value.code == "NO_VALID_PATH"
    assert f"{below:g}" in str(error.value) and f"least achievable bound is {least:.4f}" in str(error.value)


def test_bad_bounds_are_refused(cases):
    _, query, _, _ = cases[0]
    for bad in (0.0, -1.0, np.nan, np.inf):
        with pytest.raises(PlanningError) as error:
            bounded_search(query, START_COV, bad)
        assert error.value.code == "INVALID_PARAMETER"
    with pytest.raises(PlanningError) as error:
        plan_query(query, START_COV, "bounded")
    assert error.value.code == "INVALID_PARAMETER" and "max_position_sigma" in str(error.value)
    with pytest.raises(PlanningError) as error:                # not combined with a collision bound (yet)
        plan_query(query, START_COV, "bounded", max_position_sigma=1.0, max_collision_probability=0.5)
    assert error.value.code == "INVALID_PARAMETER" and "max_collision_probability" in str(error.value)


def test_the_label_budget_ends_a_search_with_timeout_not_a_hang(cases):
    """Budget spent and no walk keeps the bound (just below the least achievable one): TIMEOUT, not a plan."""
    least, query = next((value, q) for value, q in ((least_achievable_sigma(q, START_COV), q) for _, q, _, _ in cases)
                        if value > 1.01 * _sigma(START_COV))
    with pytest.raises(PlanningError) as error:
        plan_query(query, START_COV, "bounded", max_position_sigma=least * (1 - 1e-3), label_budget=1)
    assert error.value.code == "TIMEOUT" and "label budget 1" in str(error.value)
    assert "no path that keeps it is shorter than" in str(error.value)
    # the hint names a bound that some path keeps: never below the least achievable one
    hinted = float(str(error.value).split("a path that keeps σ <= ")[1].split(" m")[0])
    assert hinted >= least * (1 - 1e-4)


def test_a_spent_label_budget_returns_a_walk_that_keeps_the_bound_and_a_proven_lower_bound(cases):
    """The exact run cut at part of the labels it needs: the beam run's walk keeps the bound (this test's EKF)
    and no walk shorter than the reported lower bound does (brute force)."""
    returned = timeouts = 0
    for seed, query, shortest_peak, shortest_length in cases:
        floor = _sigma(START_COV)
        for fraction in (1.01, 0.9, 0.75):
            bound = floor + fraction * (shortest_peak - floor)
            try:
                full = bounded_search(query, START_COV, bound)
            except PlanningError:
                continue                               # no walk keeps it (tested above)
            if full.labels_created < 4:
                continue
            try:
                cut = bounded_search(query, START_COV, bound, label_budget=full.labels_created // 2)
            except PlanningError as error:
                assert error.code == "TIMEOUT" and "shorter than" in str(error), (seed, bound, error)
                timeouts += 1
                continue
            assert cut.length_lower_bound <= full.length + 1e-9 <= cut.length + 2e-9, (seed, bound)
            if cut.complete:                           # the beam's walk reached the proven bound: the shortest
                assert cut.length == pytest.approx(full.length, rel=1e-12), (seed, bound)
            assert brute_force_shorter(query, START_COV, bound, cut.length_lower_bound) == [], (seed, bound)
            assert cut.nodes[0] == query.start and cut.nodes[-1] == query.goal
            driven = drive_walk(query, list(cut.nodes), START_COV, bound)
            assert driven is not None, (seed, bound)  # every step of the returned walk keeps the bound
            assert driven[1] == pytest.approx(cut.length, rel=1e-12)
            returned += 1
    assert returned >= 5, (returned, timeouts)


def test_a_spent_label_budget_returns_no_longer_a_walk_than_minmax_when_minmax_keeps_the_bound():
    """On the office at 2,000 nodes, S halfway between minmax's largest σ and shortest's: the exact run spends
    its budget and a beam finds nothing (measured), but minmax's own path keeps S (this test's EKF), so the
    plan returned — the exact search on the sub-roadmap of the other searches' paths — is no longer."""
    from brm_ros.planning.planner import BeliefPlanner
    from brm_ros.resources import config_file

    planner = BeliefPlanner.from_files(config_file("maps/office.yaml"), config_file("maps/office_beacons.yaml"),
                                       notice=None, samples=2000)
    query = planner.attach((3.0, 12.0, 0.0), (37.0, 12.0))
    start_cov = planner.start_covariance
    minmax = planner.plan_attached(query, search=dataclasses.replace(planner.search, method="minmax",
                                                                     measure_block="position"))
    shortest = planner.plan_attached(query, search="shortest")
    minmax_peak, minmax_length = drive_walk(query, list(minmax.nodes), start_cov)
    shortest_peak, _ = drive_walk(query, list(shortest.nodes), start_cov)
    assert minmax_peak < shortest_peak
    bound = 0.5 * (minmax_peak + shortest_peak)
    plan = plan_query(query, start_cov, "bounded", max_position_sigma=bound)
    assert plan.length_m <= minmax_length + 1e-9
    assert shortest.length_m - 1e-9 <= plan.length_lower_bound_m <= plan.length_m
    assert drive_walk(query, list(plan.nodes), start_cov, bound) is not None


def test_near_the_least_bound_on_the_office_a_plan_keeps_it_and_says_how_far_from_proven_it_is():
    """S just under the shortest path's own largest σ on the bundled office: the exact run does not finish
    within the default budget; the plan returned keeps S along its trace (this test's EKF) and is no shorter
    than the lower bound it reports, which is no shorter than the shortest path."""
    from brm_ros.planning.planner import BeliefPlanner
    from brm_ros.planning.search.plan import step_covariances
    from brm_ros.resources import config_file

    planner = BeliefPlanner.from_files(config_file("maps/office.yaml"), config_file("maps/office_beacons.yaml"),
                                       notice=None)
    query = planner.attach((3.0, 12.0, 0.0), (37.0, 12.0))
    shortest = planner.plan_attached(query, search="shortest")
    _, covariances = step_covariances(query, shortest)
    bound = 0.98 * float(np.sqrt(covariances[:, 0, 0] + covariances[:, 1, 1]).max())
    plan = plan_query(query, planner.start_covariance, "bounded", max_position_sigma=bound)
    assert not plan.complete and plan.stop_reason == "LABEL_BUDGET"
    assert shortest.length_m - 1e-9 <= plan.length_lower_bound_m <= plan.length_m
    covariance = planner.start_covariance
    for step in plan_steps(query, plan):             # the trace's steps, re-run with this test's EKF
        G, R, M = (np.array(step[name]) for name in ("G", "R", "M"))
        covariance = np.linalg.inv(np.linalg.inv(G @ covariance @ G.T + R) + M)
        assert _sigma(covariance) <= bound + SLACK, (step["leg"], step["kind"])
    assert "not proven" not in plan.summary() and "no path keeping the bound is shorter than" in plan.summary()


def test_acceptance_on_the_bundled_office_with_the_bound_of_brms_own_plan():
    """S = the largest σ along brm's own driven plan: bounded is no longer than brm, no shorter than shortest."""
    from brm_ros.planning.planner import BeliefPlanner
    from brm_ros.planning.search.plan import step_covariances
    from brm_ros.resources import config_file

    planner = BeliefPlanner.from_files(config_file("maps/office.yaml"), config_file("maps/office_beacons.yaml"),
                                       notice=None)
    query = planner.attach((3.0, 12.0, 0.0), (37.0, 12.0))
    brm = planner.plan_attached(query, search="brm")
    shortest = planner.plan_attached(query, search="shortest")
    _, covariances = step_covariances(query, brm)
    bound = float(np.sqrt(covariances[:, 0, 0] + covariances[:, 1, 1]).max())
    plan = plan_query(query, planner.start_covariance, "bounded", max_position_sigma=bound)
    assert plan.complete and plan.labels > 0
    assert shortest.length_m - 1e-9 <= plan.length_m <= brm.length_m + 1e-9
    assert plan.peak_sigma <= bound


def test_brm_plan_bounded_and_pareto_json(capsys):
    import json

    from brm_ros.cli.plan import run

    assert run(["--method", "bounded", "--max-position-sigma", "1.3552", "--json", "--quiet"]) == 0
    document = json.loads(capsys.readouterr().out)
    assert document["method"] == "bounded" and document["complete"] is True and document["labels"] > 0
    assert document["max_position_sigma"] == 1.3552 and document["peak_sigma"] <= 1.3552
    assert run(["--pareto", "--json", "--quiet"]) == 0
    front = json.loads(capsys.readouterr().out)["pareto"]
    assert front[0]["method"] == "shortest"
    lengths = [p["path_length_m"] for p in front]
    sigmas = [np.sqrt(p["goal_covariance"][0][0] + p["goal_covariance"][1][1]) for p in front]
    assert np.all(np.diff(lengths) > 0) and np.all(np.diff(sigmas) < 0)
