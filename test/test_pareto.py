"""The trade-off curve: non-dominated in (length, goal σ), shortest's plan at the short end, brm's at the other."""
import numpy as np

from brm_ros.planning.errors import PlanningError
from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams
from brm_ros.planning.search.dispatch import plan_query
from brm_ros.planning.search.pareto import non_dominated, pareto_plans
from planning_fixtures import random_query, random_world

START_COV = np.diag([0.02, 0.02, 0.005])


def _query(seed, samples=14, k=5):
    return random_query(seed, samples, k, beacons=5)


def _dominates(a, b):
    return (a.length_m <= b.length_m and a.goal_sigma <= b.goal_sigma
            and (a.length_m < b.length_m or a.goal_sigma < b.goal_sigma))


def test_the_pareto_set_is_non_dominated_with_shortest_and_brm_at_its_ends():
    checked = 0
    ends = [0, 0]                                          # far end: [not brm, brm]
    for seed in range(6):
        query = _query(seed)
        try:
            shortest = plan_query(query, START_COV, "shortest")
        except PlanningError:
            continue
        brm = plan_query(query, START_COV, "brm")
        front = pareto_plans(query, START_COV)
        for a in front:                                   # no member dominates another
            assert not any(_dominates(b, a) for b in front if b is not a), seed
        lengths, sigmas = [p.length_m for p in front], [p.goal_sigma for p in front]
        assert np.all(np.diff(lengths) > 0) and np.all(np.diff(sigmas) < 0), seed
        # the short end is shortest's plan (nothing on the roadmap is shorter); brm's plan is on the curve or
        # dominated (or equalled) by a member: it is the far end unless exact found a goal σ below brm's
        assert front[0].length_m == shortest.length_m, seed
        assert any(p.method == "brm" for p in front) or any(
            p.length_m <= brm.length_m and p.goal_sigma <= brm.goal_sigma for p in front), seed
        if all(p.goal_sigma >= brm.goal_sigma for p in front if p.method != "brm"):
            assert front[-1].method == "brm", seed
        ends[front[-1].method == "brm"] += 1
        checked += 1
    assert checked >= 3, ends            # (on these maps exact, which minimises goal σ, always beats brm there)


def test_non_dominated_filter_against_pairwise_brute_force():
    rng = np.random.default_rng(3)

    class P:                                              # just the two numbers the filter reads
        def __init__(self, length, sigma):
            self.length_m, self.goal_sigma = length, sigma

    for _ in range(50):
        points = [P(*xy) for xy in np.round(rng.uniform(0, 3, (12, 2)), 1)]
        front = non_dominated(points)
        expected = {(p.length_m, p.goal_sigma) for p in points if not any(_dominates(q, p) for q in points)}
        assert {(p.length_m, p.goal_sigma) for p in front} == expected


def test_the_planners_pareto_call_gives_the_curve_from_start_and_goal():
    """``BeliefPlanner.pareto``: the same curve properties from a start pose and a goal, as a user calls it."""
    from brm_ros.planning.planner import BeliefPlanner

    checked = 0
    for seed in range(6):
        world = random_world(seed, beacons=5)
        planner = BeliefPlanner.build(world, RoadmapParams(sampler="uniform", samples=14, k=5, seed=seed),
                                      start_covariance=START_COV, notice=None)
        nodes = planner.roadmap.nodes
        rng = np.random.default_rng(seed)
        a, b = rng.choice(planner.roadmap.node_count, 2, replace=False)
        start, goal = [*nodes[a] + 0.01, 0.3], nodes[b] - 0.01
        try:
            shortest = planner.plan(start, goal, search="shortest")
        except PlanningError:
            continue
        front = planner.pareto(start, goal)
        for p in front:
            assert not any(_dominates(q, p) for q in front if q is not p), seed
        assert front[0].length_m == shortest.length_m
        assert front[-1].goal_sigma <= planner.plan(start, goal, search="brm").goal_sigma
        checked += 1
    assert checked >= 3
