"""The compiled label search against the Python reference loop: same plans, same expansion counts, same labels."""
import os
import subprocess
import sys

import numpy as np
import pytest

from brm_ros.planning.search import compiled_search
from brm_ros.planning.roadmap.query import attach_query
from brm_ros.planning.roadmap.belief_roadmap import PlanningError, RoadmapParams, build_roadmap
from brm_ros.planning.search.label_search import label_search
from brm_ros.planning.search.propagation import drive_by_transfer, make_propagate
from brm_ros.planning.search.plan import edge_between
from brm_ros.planning.search.dispatch import plan_query
from brm_ros.planning.search.measures import make_measure
from brm_ros.core.range_model import RangeModel
from brm_ros.planning.world.occupancy_map import OccupancyMap
from brm_ros.planning.world.planning_world import PlanningWorld
from planning_fixtures import empty_grid, random_world, two_corridor_world

pytestmark = pytest.mark.skipif(not compiled_search.available(),
                                reason="numba is not importable here; the reference search is used instead")

START_COV = np.diag([0.02, 0.02, 0.005])
CASES = [("trace", "full"), ("trace", "position"), ("determinant", "full"), ("determinant", "position"),
         ("max_eigenvalue", "position")]


def _queries(count):
    for seed in range(count):
        world = random_world(seed, beacons=6)
        roadmap = build_roadmap(world, RoadmapParams(sampler="uniform", samples=40 + 10 * (seed % 3), k=6, seed=seed))
        rng = np.random.default_rng(seed)
        start, goal = rng.choice(roadmap.node_count, 2, replace=False)
        yield attach_query(roadmap, [*roadmap.nodes[start] + 0.01, rng.uniform(-np.pi, np.pi)],
                           roadmap.nodes[goal] - 0.01)


def _same_brm_plan_as_the_reference(query) -> bool:
    """Assert the compiled brm plan is the reference loop's (nodes, expansions, covariances to round-off);
    False when the reference finds no plan."""
    try:
        reference = plan_query(query, START_COV, "brm", compiled=False)
    except PlanningError:
        return False
    fast = plan_query(query, START_COV, "brm", compiled=True)
    assert fast.nodes == reference.nodes and fast.expansions == reference.expansions
    np.testing.assert_allclose(fast.covariances, reference.covariances, rtol=1e-12, atol=1e-18)
    return True


@pytest.mark.parametrize("measure,block", CASES)
@pytest.mark.parametrize("method", ["brm", "minmax"])
def test_compiled_equals_the_reference_loop(method, measure, block):
    compared = 0
    for query in _queries(8):
        try:
            reference = plan_query(query, START_COV, method, measure, block, compiled=False)
        except PlanningError as error:
            with pytest.raises(PlanningError, match=error.code):
                plan_query(query, START_COV, method, measure, block, compiled=True)
            continue
        fast = plan_query(query, START_COV, method, measure, block, compiled=True)
        assert fast.nodes == reference.nodes
        assert fast.expansions == reference.expansions             # the same FIFO expansions
        np.testing.assert_allclose(fast.covariances, reference.covariances, rtol=1e-12, atol=1e-18)
        compared += 1
    assert compared >= 5


def test_every_final_label_equals_the_reference():
    metric = make_measure()
    for query in _queries(4):
        reference, fast = {}, {}
        try:
            label_search(query, START_COV, metric, make_propagate(drive_by_transfer), labels_out=reference)
        except PlanningError:
            pass
        compiled_search.label_search(query, START_COV, "trace", "full", False, labels_out=fast)
        assert fast["path"] == reference["path"]
        np.testing.assert_array_equal(fast["edge"], reference["edge"])
        labelled = list(reference["path"])
        np.testing.assert_allclose(fast["covariance"][labelled], reference["covariance"][labelled],
                                   rtol=1e-12, atol=1e-18)


def test_compiled_detours_through_beacon_coverage_like_the_reference():
    world = two_corridor_world()
    roadmap = build_roadmap(world, RoadmapParams(sampler="uniform", samples=250, k=8, seed=2))
    query = attach_query(roadmap, [1.5, 3.5, 0.0], [28.5, 3.5])
    fast = plan_query(query, START_COV, "brm", compiled=True)
    shortest = plan_query(query, START_COV, "shortest")
    assert fast.nodes == plan_query(query, START_COV, "brm", compiled=False).nodes
    assert fast.goal_uncertainty < shortest.goal_uncertainty
    assert fast.waypoints[:, 1].max() > 9.0                           # it took the northern loop


def test_requests_it_does_not_cover_fall_back_or_are_refused():
    query = next(_queries(1))
    with pytest.raises(PlanningError, match="INVALID_PARAMETER"):
        plan_query(query, START_COV, "brm", "max_eigenvalue", "full", compiled=True)
    auto = plan_query(query, START_COV, "brm", "max_eigenvalue", "full")        # falls back to the reference
    assert auto.nodes == plan_query(query, START_COV, "brm", "max_eigenvalue", "full", compiled=False).nodes
    with pytest.raises(PlanningError, match="INVALID_PARAMETER"):
        plan_query(query, START_COV, "brm", max_collision_probability=0.1, compiled=True)


def test_without_numba_the_reference_answers():
    code = ("import numpy as np; from brm_ros.planning.search import compiled_search as c; "
            "print(c.available())")
    env = {**os.environ, "BRM_ROS_DISABLE_JIT": "1"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


def test_unequal_noise_floors_take_the_rotated_floors_like_the_reference():
    """With down_floor != cross_floor the turn's x-y noise depends on the heading (the kernel's trig branch)."""
    from dataclasses import replace
    compared = 0
    for seed in range(4):
        world = random_world(seed, beacons=6)
        world = replace(world, noise=replace(world.noise, down_floor=0.05, cross_floor=0.002))
        roadmap = build_roadmap(world, RoadmapParams(sampler="uniform", samples=50, k=6, seed=seed))
        rng = np.random.default_rng(seed)
        start, goal = rng.choice(roadmap.node_count, 2, replace=False)
        query = attach_query(roadmap, [*roadmap.nodes[start] + 0.01, rng.uniform(-np.pi, np.pi)],
                             roadmap.nodes[goal] - 0.01)
        compared += _same_brm_plan_as_the_reference(query)
    assert compared >= 2


def test_a_plans_covariances_are_the_labels_its_search_compared():
    """The follow kernel redoes the search's arithmetic: bit for bit the goal label, every node on the path."""
    for query in _queries(3):
        labels = {}
        found = compiled_search.label_search(query, START_COV, "trace", "position", False, labels_out=labels)
        if found is None:
            continue
        path, _, path_edges = found
        edges = [edge_between(query, a, b) for a, b in zip(path[:-1], path[1:])]
        assert path_edges.tolist() == edges                              # the edges the search took
        followed = compiled_search.follow(query, path, edges, START_COV)
        np.testing.assert_array_equal(followed[-1], labels["covariance"][path[-1]])
        for position, node in enumerate(path):
            if labels["path"][node] == path[:position + 1]:          # the node's label is still this prefix
                np.testing.assert_array_equal(followed[position], labels["covariance"][node])


@pytest.mark.parametrize("information", [
    np.zeros((3, 3)),                                                    # nothing in range
    np.array([[40.0, 12.0, 0.0], [12.0, 9.0, 0.0], [0.0, 0.0, 0.0]]),   # ranges: x-y only
    np.array([[40.0, 12.0, 3.0], [12.0, 9.0, -2.0], [3.0, -2.0, 5.0]]),  # any M (heading observed)
])
def test_the_sweep_update_is_the_ekf_update(information):
    """Σ⁺ = Σ − Σ Hᵀ (H Σ Hᵀ + Q)⁻¹ H Σ with M = Hᵀ Q⁻¹ H, written here from the formula."""
    from brm_ros.planning.search._kernels import label_loop
    rng = np.random.default_rng(3)
    root = rng.normal(size=(3, 3))
    sigma = root @ root.T * 0.1 + 0.01 * np.eye(3)
    values, vectors = np.linalg.eigh(information)
    keep = values > 1e-12
    H = (vectors[:, keep] * np.sqrt(values[keep])).T                    # M = Hᵀ H, Q = I
    expected = sigma - sigma @ H.T @ np.linalg.solve(H @ sigma @ H.T + np.eye(H.shape[0]), H @ sigma)
    kinds = compiled_search.information_kinds(information[None])
    assert kinds[0] == (0 if not information.any() else 1 if not information[2].any() else 2)
    updated = sigma.copy()
    label_loop.sweep_update(updated, information, int(kinds[0]), np.empty((2, 3, 3)))
    np.testing.assert_allclose(updated, expected, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(updated, updated.T)


def test_the_compiled_plan_is_the_one_ekf_step_chained_over_its_trajectory():
    """The kernels keep their own arithmetic (upper triangles, 2 × 2 sweeps, transfers); what they give at each
    waypoint is core.ekf.covariance_step (the localizer's step) run over every turn and drive step of the
    plan's trajectory (plan_steps: G, R, M per step), to round-off."""
    from brm_ros.core import ekf
    from brm_ros.planning.search.plan import plan_steps

    compared = 0
    for query in _queries(8):
        for method in ("brm", "minmax"):
            try:
                plan = plan_query(query, START_COV, method, compiled=True)
            except PlanningError:
                continue
            covariance, arrivals, legs = np.array(START_COV, float), [np.array(START_COV, float)], 0
            steps = plan_steps(query, plan)
            for position, step in enumerate(steps):
                covariance = ekf.covariance_step(covariance, np.array(step["G"]), np.array(step["R"]),
                                                 np.array(step["M"]))
                if position + 1 == len(steps) or steps[position + 1]["leg"] != step["leg"]:
                    arrivals.append(covariance)                 # the leg's last step: arrival at its node
                    legs += 1
            assert legs == len(plan.nodes) - 1
            scale = np.abs(plan.covariances).max(axis=(1, 2), keepdims=True)
            np.testing.assert_allclose(plan.covariances / scale, np.array(arrivals) / scale, rtol=0, atol=1e-12)
            compared += 1
    assert compared >= 10


def _long_double_follow(query, nodes, start_covariance):
    """The plan's covariances in 80-bit arithmetic, from the formulas (turn steps, then X + W (I − Σ Y)⁻¹ Σ Z)."""
    L = np.longdouble
    noise, turn_step = query.roadmap.world.noise, query.roadmap.params.turn_step
    edges = np.array([edge_between(query, a, b) for a, b in zip(nodes[:-1], nodes[1:])])
    S, headings = query.transfers(edges).astype(L), query.headings(edges)
    cov, heading, out = np.asarray(start_covariance, L), float(query.start_pose[2]), []
    out.append(cov)

    def inverse(a):                       # 3 × 3 by cofactors: in 80 bits the cancellation is harmless here
        cof = np.array([[a[(i + 1) % 3, (j + 1) % 3] * a[(i + 2) % 3, (j + 2) % 3]
                         - a[(i + 1) % 3, (j + 2) % 3] * a[(i + 2) % 3, (j + 1) % 3] for j in range(3)]
                        for i in range(3)], L)
        return cof.T / (a[0] @ cof[0])
    for leg, node in enumerate(nodes[:-1]):
        turn = (headings[leg] - heading + np.pi) % (2 * np.pi) - np.pi
        turn = np.pi if turn == -np.pi else turn
        if turn != 0.0:
            sweeps = int(np.rint(abs(turn) / turn_step))
            steps = max(sweeps, 1)
            M = query.sweep_information(np.array([node]))[0].astype(L)
            for k in range(steps):
                phi = heading + (k + 0.5) * turn / steps
                V = np.array([[np.cos(phi), -np.sin(phi), 0.0], [np.sin(phi), np.cos(phi), 0.0], [0, 0, 1]], L)
                W = np.diag([noise.down_floor ** 2, noise.cross_floor ** 2,
                             noise.turn_floor ** 2 + noise.turn_per_sqrt_radian ** 2 * abs(turn / steps)]).astype(L)
                cov = cov + V @ W @ V.T
                if sweeps:
                    cov = inverse(np.eye(3, dtype=L) + cov @ M) @ cov
        W, X, Y, Z = S[leg, :3, :3], S[leg, :3, 3:], S[leg, 3:, :3], S[leg, 3:, 3:]
        cov = X + W @ inverse(np.eye(3, dtype=L) - cov @ Y) @ cov @ Z
        cov = 0.5 * (cov + cov.T)
        out.append(cov)
        heading = headings[leg]
    return np.array(out)


@pytest.mark.parametrize("length,start_sigma,bound", [(100.0, 0.14, 1e-13), (50.0, 10.0, 5e-13)])
def test_after_a_dark_stretch_the_compiled_covariances_are_exact_to_round_off(length, start_sigma, bound):
    """A corridor without beacons, then beacons at its end: Σ spans 5 orders of magnitude and the drive's
    I − Σ Y is badly conditioned; the plan's covariances stay at round-off of an 80-bit evaluation of the same
    formulas (the adjugate inverse the kernel first had was 4e-13 and 1.7e-12 off here)."""
    data = empty_grid(length, 4.0, 0.1)
    beacons = np.array([[length - 4.0, 1.0], [length - 2.0, 3.0], [length - 6.0, 3.0]])
    world = PlanningWorld(OccupancyMap(data, 0.1, (0.0, 0.0, 0.0)), beacons, range_model=RangeModel(max_range=8.0))
    roadmap = build_roadmap(world, RoadmapParams(sampler="uniform", samples=int(2.4 * length), k=8, seed=4))
    query = attach_query(roadmap, [1.0, 2.0, 0.0], [length - 3.0, 2.0])
    start_covariance = np.diag([start_sigma ** 2, start_sigma ** 2, 0.05])
    plan = plan_query(query, start_covariance, "brm", compiled=True)
    truth = _long_double_follow(query, plan.nodes, start_covariance)
    scale = np.abs(truth).max(axis=(1, 2))
    assert scale.max() / scale.min() > 1e4                              # the belief spans orders of magnitude
    error = np.abs(plan.covariances - truth.astype(float)).max(axis=(1, 2)) / scale
    assert error.max() < bound, error.max()


def test_the_warm_up_compiles_the_one_signature_real_calls_use():
    """A call with other argument types (a non-contiguous array, int32 ids) would compile again, seconds inside
    a query's clock: searches, follow-ups and attaches of every kind reuse the warm-up's machine code."""
    from brm_ros.planning.roadmap import _transfer_kernel
    from brm_ros.planning.search._kernels import label_loop
    compiled_search.warm_up()
    # exact's compiled part is its incumbent (a recorded brm search), run before any label of its own: its
    # label search (numpy) stops at the budget here as it did at the default 20,000 labels (~7 s) on these queries.
    budget = {"brm": {}, "minmax": {}, "exact": {"label_budget": 300}}
    for method in ("brm", "minmax", "exact"):
        for query in _queries(2):
            try:
                plan_query(query, START_COV, method, "determinant", "position", **budget[method])
            except PlanningError:
                pass
    assert len(label_loop.label_search.signatures) == 1
    assert len(_transfer_kernel.compose.signatures) == 1


def test_a_long_warm_up_says_it_is_compiling(monkeypatch):
    """warm_up(notice) tells the user one line when loading the kernels takes long (it compiles), none when
    quick, and re-raises a failure of the work thread."""
    said = []
    monkeypatch.setattr(compiled_search, "_warm", False)
    monkeypatch.setattr(compiled_search, "NOTICE_AFTER_S", 0.05)
    told = __import__("threading").Event()
    monkeypatch.setattr(compiled_search, "_warm_up_now", lambda: told.wait(60))   # "compiles" until told
    assert compiled_search.warm_up(lambda line: (said.append(line), told.set()))
    assert len(said) == 1 and "compiling" in said[0]
    said.clear()
    monkeypatch.setattr(compiled_search, "NOTICE_AFTER_S", 60.0)
    monkeypatch.setattr(compiled_search, "_warm_up_now", lambda: None)               # a cached load
    assert compiled_search.warm_up(said.append) and said == []

    def fail():
        raise RuntimeError("no compiler today")
    monkeypatch.setattr(compiled_search, "_warm_up_now", fail)
    with pytest.raises(RuntimeError, match="no compiler today"):
        compiled_search.warm_up(said.append)


def test_the_turn_wrap_is_pythons_float_modulo_bit_for_bit():
    """wrap_turn skips fmod where it can; it must give (t + π) % 2π − π to the last bit, everywhere."""
    wrap_turn = compiled_search._kernels().wrap_turn
    rng = np.random.default_rng(3)
    headings = np.concatenate([rng.uniform(-np.pi, np.pi, 4000), [-np.pi, np.pi, 0.0, np.nextafter(np.pi, 0.0),
                                                                  np.nextafter(-np.pi, 0.0)]])
    turns = list(rng.choice(headings, 4000) - rng.choice(headings, 4000))           # two headings: (-2π, 2π]
    turns += [2 * np.pi, -2 * np.pi, np.pi, -np.pi, 3 * np.pi, -3 * np.pi, 0.0, -0.0, 1e-300, 40.0, -40.0, 1e9,
              np.nextafter(np.pi, 4.0), np.nextafter(-np.pi, -4.0), np.nextafter(3 * np.pi, 0.0)]
    turns += list(rng.uniform(-50.0, 50.0, 2000))                                   # a start heading given outside
    for turn in turns:
        expected = (float(turn) + np.pi) % (2.0 * np.pi) - np.pi                     # Python's float %
        assert wrap_turn(float(turn)).hex() == expected.hex(), turn


def _records(rng, size):
    """A random tree of label records (node ids may repeat across branches, never on one path)."""
    node, parent, depth = [0], [-1], [0]
    for r in range(1, size):
        p = int(rng.integers(0, r))
        on_path, walk = set(), p
        while walk >= 0:
            on_path.add(node[walk])
            walk = parent[walk]
        free = [n for n in range(12) if n not in on_path]
        node.append(int(rng.choice(free)) if free else node[p])
        parent.append(p)
        depth.append(depth[p] + 1)
    return np.array(node), np.array(parent), np.array(depth)


def test_on_path_is_the_walk_up_the_records():
    """on_path (jump pointers) against walking each record's parents, on random record trees."""
    on_path = compiled_search._kernels().on_path
    rng = np.random.default_rng(5)
    for trial in range(30):
        node, parent, depth = _records(rng, 60)
        size = len(node)
        jump = np.zeros(size, np.int64)            # any ancestor will do; on_path must be exact whatever they are
        for r in range(1, size):
            ancestors, walk = [], parent[r]
            while walk >= 0:
                ancestors.append(walk)
                walk = parent[walk]
            jump[r] = ancestors[int(rng.integers(0, len(ancestors)))] if trial % 3 else ancestors[-1]
        latest, previous = np.full(12, -1, np.int64), np.full(size, -1, np.int64)
        for r in range(size):                      # each node's newest record, and the one before
            previous[r], latest[node[r]] = latest[node[r]], r
        for r in range(size):
            walked, walk = set(), r
            while walk >= 0:
                walked.add(int(node[walk]))
                walk = parent[walk]
            for target in range(12):
                if target == node[r]:
                    continue                       # the kernel never asks about the expanding node itself
                assert on_path(target, r, latest, previous, depth.astype(np.int64), jump,
                               parent.astype(np.int64)) == (target in walked), (trial, r, target)


def test_deep_paths_take_the_reference_labels():
    """A long corridor: paths of 100+ edges, where the jump pointers are many levels deep."""
    resolution = 0.1
    data = empty_grid(60.0, 3.0, resolution)
    beacons = np.array([[x, 1.5] for x in np.arange(3.0, 60.0, 12.0)])
    world = PlanningWorld(OccupancyMap(data, resolution, (0.0, 0.0, 0.0)), beacons, range_model=RangeModel(max_range=6.0))
    roadmap = build_roadmap(world, RoadmapParams(sampler="uniform", samples=220, k=5, seed=2))
    query = attach_query(roadmap, [0.6, 1.5, 0.3], [59.4, 1.4])
    assert len(plan_query(query, START_COV, "brm", compiled=True).nodes) >= 40
    assert _same_brm_plan_as_the_reference(query)


def test_a_start_heading_given_outside_the_circle_turns_like_the_reference():
    compared = 0
    for query in list(_queries(6))[:4]:
        heading = float(query.start_pose[2]) + 6 * np.pi            # the same heading, 3 turns on
        compared += _same_brm_plan_as_the_reference(
            attach_query(query.roadmap, [*query.start_pose[:2], heading], query.goal_xy))
    assert compared >= 2
