"""attach_query with an AttachCache equals a fresh attach (both ends computed now), bit for bit."""
from __future__ import annotations

import threading

import numpy as np
import pytest

from brm_ros.planning.roadmap.edges import EdgeSteps
from brm_ros.planning.planner import BeliefPlanner
from brm_ros.planning.roadmap.query import AttachCache, Query, attach_query
from brm_ros.planning.roadmap.belief_roadmap import PlanningError, RoadmapParams, build_roadmap
from brm_ros.planning.search.dispatch import plan_query

from planning_fixtures import random_world, two_corridor_world

START_COV = np.diag([0.02, 0.02, 0.004])
STEP_FIELDS = ("lengths", "offsets", "states_before", "controls", "states_after", "G", "R", "M", "visible")


def attach_fresh(roadmap, start_pose, goal_xy) -> Query:
    """What a cache must reproduce: both ends computed now, without a cache."""
    return attach_query(roadmap, start_pose, goal_xy)


def assert_same_query(got: Query, want: Query) -> None:
    """Every array of the query (and of its extra steps) equal, same shape and dtype."""
    assert got.roadmap is want.roadmap
    for name in ("start_pose", "goal_xy", "extra_source", "extra_target", "extra_length", "extra_transfers",
                 "extra_heading", "end_information", "end_visible"):
        a, b = getattr(got, name), getattr(want, name)
        assert a.shape == b.shape and a.dtype == b.dtype, name
        assert np.array_equal(a, b), name
    for name in STEP_FIELDS:
        a, b = getattr(got.extra_steps, name), getattr(want.extra_steps, name)
        assert a.shape == b.shape and a.dtype == b.dtype, name
        assert np.array_equal(a, b), name


@pytest.fixture(scope="module")
def roadmap():
    return build_roadmap(random_world(3), RoadmapParams(samples=250, k=8, seed=2))


def free_points(roadmap, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    world = roadmap.world
    width, height = world.occupancy_map.size_m
    points = []
    while len(points) < count:
        xy = rng.uniform([0.0, 0.0], [width, height])
        if world.is_free(xy)[0]:
            points.append(xy)
    return np.array(points)


def test_a_fresh_attach_has_the_geometry_and_transfers_of_its_edges(roadmap):
    """The reference the cached attaches are compared with, checked from the definitions: each new edge leaves
    the start or enters the goal, its length and heading are those of its end points, and its transfer is the
    numpy star-product composition of its steps (the roadmap's own, not the compiled kernel)."""
    from brm_ros.planning.roadmap.edges import edge_transfers

    points = free_points(roadmap, 24, 0)
    rng = np.random.default_rng(1)
    n = roadmap.node_count
    for start, goal in zip(points[:12], points[12:]):
        pose = [*start, rng.uniform(-np.pi, np.pi)]
        query = attach_fresh(roadmap, pose, goal)
        source, target = query.extra_source, query.extra_target
        assert np.all((source == n) | (target == n + 1)) and np.any(source == n) and np.any(target == n + 1)
        ends = {n: np.asarray(start), n + 1: np.asarray(goal)}
        p0 = np.array([ends[i] if i >= n else roadmap.nodes[i] for i in source.tolist()])
        p1 = np.array([ends[i] if i >= n else roadmap.nodes[i] for i in target.tolist()])
        np.testing.assert_allclose(query.extra_length, np.hypot(*(p1 - p0).T), rtol=1e-12)
        np.testing.assert_allclose(query.extra_heading, np.arctan2((p1 - p0)[:, 1], (p1 - p0)[:, 0]), atol=1e-12)
        reference = edge_transfers(query.extra_steps)
        scale = np.abs(reference).max(axis=(1, 2), keepdims=True)
        np.testing.assert_allclose(query.extra_transfers / scale, reference / scale, rtol=0, atol=1e-12)


def test_cached_attach_equals_a_fresh_attach(roadmap):
    """New starts towards one goal (the node's replans), new goals from one start, repeats, alternations."""
    points = free_points(roadmap, 16, 2)
    cache = AttachCache(size=3)
    rng = np.random.default_rng(3)
    goal = points[0]
    pairs = [(start, goal) for start in points[1:8]]                 # replans: the goal end is reused
    pairs += [(points[1], g) for g in points[8:13]]                   # one start, several goals
    pairs += [(points[2], points[9]), (points[2], points[9]), (points[3], goal), (points[1], points[8])]
    pairs += [(points[13], points[14]), (points[14], points[13])]     # a start becomes a goal
    for start, goal_xy in pairs:
        pose = [*start, rng.uniform(-np.pi, np.pi)]
        got = attach_query(roadmap, pose, goal_xy, cache=cache)
        assert_same_query(got, attach_fresh(roadmap, pose, goal_xy))
    assert cache.hits > 0 and cache.misses > 0


def test_cached_queries_plan_identically(roadmap):
    points = free_points(roadmap, 6, 4)
    cache = AttachCache()
    goal = points[0]
    for start in points[1:]:
        pose = [*start, 0.4]
        first = attach_query(roadmap, pose, goal, cache=cache)
        again = attach_query(roadmap, pose, goal, cache=cache)        # both ends from the cache
        want = attach_fresh(roadmap, pose, goal)
        assert_same_query(again, want)
        for method in ("brm", "shortest", "minmax"):
            plans = [plan_query(query, START_COV, method) for query in (first, again, want)]
            for plan in plans[1:]:
                assert plan.nodes == plans[0].nodes and plan.edges == plans[0].edges
                assert np.array_equal(plan.covariances, plans[0].covariances)


def test_a_cached_end_is_used_and_not_recomputed(roadmap, monkeypatch):
    points = free_points(roadmap, 3, 5)
    cache = AttachCache()
    attach_query(roadmap, [*points[0], 0.0], points[2], cache=cache)
    assert (cache.hits, cache.misses) == (0, 2)
    calls = []
    import brm_ros.planning.roadmap.query as query_module
    original = query_module.attach_end
    monkeypatch.setattr(query_module, "attach_end", lambda *a, **k: calls.append(a[2]) or original(*a, **k))
    attach_query(roadmap, [*points[1], 1.0], points[2], cache=cache)
    assert calls == ["start"] and (cache.hits, cache.misses) == (1, 3)
    attach_query(roadmap, [*points[1], -2.0], points[2], cache=cache)   # another heading, same position
    assert calls == ["start"] and cache.hits == 3


def test_queries_do_not_share_arrays_with_the_cache(roadmap):
    points = free_points(roadmap, 2, 6)
    cache = AttachCache()
    pose = [*points[0], 0.0]
    first = attach_query(roadmap, pose, points[1], cache=cache)
    first.extra_transfers[:] = 0.0
    first.extra_steps.M[:] = 0.0
    first.end_information[:] = 0.0
    assert_same_query(attach_query(roadmap, pose, points[1], cache=cache), attach_fresh(roadmap, pose, points[1]))


def test_a_new_roadmap_starts_a_new_cache(roadmap):
    other = build_roadmap(roadmap.world.with_beacons(roadmap.world.beacons[:3]), roadmap.params)
    assert np.array_equal(other.nodes, roadmap.nodes) and other is not roadmap
    points = free_points(roadmap, 2, 7)
    pose = [*points[0], 0.0]
    cache = AttachCache()
    attach_query(roadmap, pose, points[1], cache=cache)
    assert cache.roadmap is roadmap
    got = attach_query(other, pose, points[1], cache=cache)
    assert cache.roadmap is other and cache.hits == 0
    assert_same_query(got, attach_fresh(other, pose, points[1]))
    assert not np.array_equal(got.end_information, attach_fresh(roadmap, pose, points[1]).end_information)


def test_least_recently_used_ends_are_dropped(roadmap):
    points = free_points(roadmap, 5, 8)
    cache = AttachCache(size=2)
    goal = points[4]
    for start in points[:3]:
        attach_query(roadmap, [*start, 0.0], goal, cache=cache)
    misses = cache.misses
    attach_query(roadmap, [*points[0], 0.0], goal, cache=cache)   # dropped: recomputed
    assert cache.misses == misses + 1
    attach_query(roadmap, [*points[2], 0.0], goal, cache=cache)   # kept
    assert cache.misses == misses + 1
    with pytest.raises(ValueError):
        AttachCache(size=0)


@pytest.mark.parametrize("start, goal, code", [
    ((-5.0, 5.0, 0.0), (15.0, 5.0), "START_OUTSIDE_MAP"),
    ((2.0, 3.5, 0.0), (50.0, 5.0), "GOAL_OUTSIDE_MAP"),
    ((15.0, 7.0, 0.0), (28.0, 3.5), "START_OCCUPIED"),
    ((2.0, 3.5, 0.0), (15.0, 7.0), "GOAL_OCCUPIED"),
    ((-5.0, 5.0, 0.0), (15.0, 7.0), "START_OUTSIDE_MAP"),
])
def test_errors_are_those_of_the_one_go_attach(start, goal, code):
    roadmap = build_roadmap(two_corridor_world(), RoadmapParams(samples=120, k=6, seed=1))
    cache = AttachCache()
    with pytest.raises(PlanningError) as want:
        attach_fresh(roadmap, start, goal)
    assert want.value.code == code
    for _ in range(2):
        for use in (None, cache):
            with pytest.raises(PlanningError) as got:
                attach_query(roadmap, start, goal, cache=use)
            assert (got.value.code, got.value.detail) == (want.value.code, want.value.detail)


def test_an_occupied_goal_is_reported_even_when_the_start_is_cached():
    roadmap = build_roadmap(two_corridor_world(), RoadmapParams(samples=120, k=6, seed=1))
    cache = AttachCache()
    attach_query(roadmap, (2.0, 3.5, 0.0), (28.0, 3.5), cache=cache)
    with pytest.raises(PlanningError, match="GOAL_OCCUPIED"):
        attach_query(roadmap, (2.0, 3.5, 0.0), (15.0, 7.0), cache=cache)


def test_no_connection_is_reported_like_the_one_go_attach():
    # Bridging an end no node sees is off: the failure itself is compared.
    roadmap = build_roadmap(two_corridor_world(), RoadmapParams(samples=4, k=2, seed=1, join_components=False),
                            nodes=np.array([[2.0, 3.0], [3.0, 3.0], [2.5, 2.5], [3.5, 3.2]]))
    cache = AttachCache()
    for start, goal in (((15.0, 11.0, 0.0), (2.5, 3.5)), ((2.5, 3.5, 0.0), (15.0, 11.0))):
        # the wall block hides every node (south-west) from (15, 11)
        with pytest.raises(PlanningError) as want:
            attach_fresh(roadmap, start, goal)
        for use in (None, cache):
            with pytest.raises(PlanningError) as got:
                attach_query(roadmap, start, goal, cache=use)
            assert (got.value.code, got.value.detail) == (want.value.code, want.value.detail) == \
                ("NO_VALID_PATH", want.value.detail)


def test_threads_sharing_a_cache_get_the_uncached_queries(roadmap):
    points = free_points(roadmap, 10, 9)
    goal = points[0]
    want = {i: attach_fresh(roadmap, [*points[i], 0.0], goal) for i in range(1, 10)}
    cache = AttachCache(size=2)
    failures: list = []

    def work(offset: int) -> None:
        try:
            for round_ in range(3):
                for i in range(1, 10):
                    j = 1 + (i + offset + round_) % 9
                    assert_same_query(attach_query(roadmap, [*points[j], 0.0], goal, cache=cache), want[j])
        except Exception as error:  # noqa: BLE001 - reported below
            failures.append(error)

    threads = [threading.Thread(target=work, args=(offset,)) for offset in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not failures


def test_belief_planner_attach_uses_its_cache(roadmap):
    planner = BeliefPlanner(roadmap)
    points = free_points(roadmap, 3, 10)
    for start in points[:2]:
        assert_same_query(planner.attach([*start, 0.0], points[2]), attach_fresh(roadmap, [*start, 0.0], points[2]))
    assert planner.attach_cache.roadmap is roadmap and planner.attach_cache.hits == 1
    assert isinstance(planner.attach_cache, AttachCache)
    assert isinstance(planner.attach([*points[0], 0.0], points[2]).extra_steps, EdgeSteps)
