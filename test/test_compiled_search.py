"""The compiled label search against the Python reference loop: same plans, same expansion counts, same labels."""
import os
import subprocess
import sys

import numpy as np
import pytest

from brm_ros.planning import compiled_search
from brm_ros.planning.query import attach_query
from brm_ros.planning.roadmap import PlanningError, RoadmapParams, build_roadmap
from brm_ros.planning.label_search import label_search
from brm_ros.planning.propagation import drive_by_transfer, make_propagate
from brm_ros.planning.search import plan_query
from brm_ros.planning.measures import make_measure
from planning_fixtures import random_world, two_corridor_world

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
    code = ("import numpy as np; from brm_ros.planning import compiled_search as c; "
            "print(c.available())")
    env = {**os.environ, "BRM_ROS_DISABLE_JIT": "1"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
