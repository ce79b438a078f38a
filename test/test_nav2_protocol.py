"""What the Nav2 actions need of the planner, without ROS: planner ids, error codes, per-request method,
serving on and off, and paths through poses with the belief carried across legs."""
import numpy as np
import pytest

from brm_ros.nodes.schemas import load_node_parameters
from brm_ros.nodes.planner import nav2_protocol as nav2
from brm_ros.nodes.planner.state import INACTIVE, INVALID_PLANNER, PlannerState, PlanRequest
from brm_ros.planning.planner import BeliefPlanner, world_from_parameters
from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams
from brm_ros.planning.search.dispatch import METHODS
from test_planner_state import BEACONS, GOAL, POCKET, SMALL, START, corridor_map

DEFAULT_COVARIANCE = np.diag([0.01, 0.01, 0.0025])
#: Nav2's ComputePathToPose error codes (nav2_msgs 1.3 / 1.4, the issue's list).
NAV2_CODES = {"NONE": 0, "UNKNOWN": 200, "INVALID_PLANNER": 201, "TF_ERROR": 202, "START_OUTSIDE_MAP": 203,
              "GOAL_OUTSIDE_MAP": 204, "START_OCCUPIED": 205, "GOAL_OCCUPIED": 206, "TIMEOUT": 207,
              "NO_VALID_PATH": 208}


@pytest.fixture(scope="module")
def core():
    core = PlannerState(SMALL)
    core.set_map(corridor_map())
    core.set_beacons(BEACONS)
    assert core.keeper.wait_until_idle(60)
    yield core
    core.close()


@pytest.fixture(scope="module")
def offline():
    params = {**load_node_parameters("brm_planner"), **SMALL}
    world = world_from_parameters(corridor_map(), BEACONS, params)
    return BeliefPlanner.build(world, RoadmapParams.from_parameters(params))


def test_planner_ids():
    assert nav2.method_for_planner_id("") is None and nav2.method_for_planner_id("GridBased") is None
    for method in METHODS:
        assert nav2.method_for_planner_id(method) == method
    with pytest.raises(ValueError, match="NavfnPlanner.*GridBased.*shortest"):
        nav2.method_for_planner_id("NavfnPlanner")


def test_error_names_are_nav2_codes_and_everything_else_is_unknown():
    assert set(nav2.NAV2_ERROR_NAMES.values()) - {nav2.NO_VIAPOINTS_GIVEN} <= set(NAV2_CODES)
    assert nav2.nav2_error_name("OK") == "NONE" and nav2.nav2_error_name("NO_BELIEF") == "TF_ERROR"
    assert nav2.nav2_error_name("INVALID_FRAME") == "TF_ERROR"
    for code in nav2.UNKNOWN_CAUSES + ("SOMETHING_NEW",):
        assert nav2.nav2_error_name(code) == "UNKNOWN"
    for code in ("START_OUTSIDE_MAP", "GOAL_OUTSIDE_MAP", "START_OCCUPIED", "GOAL_OCCUPIED", "TIMEOUT",
                 "NO_VALID_PATH", "INVALID_PLANNER"):
        assert nav2.nav2_error_name(code) == code


def test_the_names_are_the_numbers_of_the_installed_nav2_msgs():
    action = pytest.importorskip("nav2_msgs.action", reason="nav2_msgs is not installed "
                                                            "(../shared/nav2-tools/install.sh .venv)")
    for name, number in NAV2_CODES.items():
        assert getattr(action.ComputePathToPose.Result, name) == number
        assert getattr(action.ComputePathThroughPoses.Result, name) == (number + 100 if number else 0)
    assert action.ComputePathThroughPoses.Result.NO_VIAPOINTS_GIVEN == 309


def test_a_request_method_overrides_search_method_for_that_request_only(core, offline):
    for method in ("minmax", "shortest"):
        outcome = core.plan(PlanRequest("action", GOAL, "map", START, "map", method))
        expected = offline.plan(START, GOAL, DEFAULT_COVARIANCE, method)
        assert outcome.ok and outcome.plan.method == method and outcome.search.method == method
        np.testing.assert_array_equal(outcome.plan.waypoints, expected.waypoints)
    assert core.plan(PlanRequest("action", GOAL, "map", START, "map")).plan.method == "brm"
    refused = core.plan(PlanRequest("action", GOAL, "map", START, "map", "NavFn"))
    assert refused.code == INVALID_PLANNER and "NavFn" in refused.message


def test_not_serving_refuses_every_request_and_replans_nothing(core):
    core.set_goal(GOAL)
    try:
        core.set_serving(False)
        assert not core.serving
        assert core.plan(PlanRequest("action", GOAL, "map", START, "map")).code == INACTIVE
        assert core.plan(core.service_request(GOAL, "map", START, "map")).code == INACTIVE
        assert core.set_belief([25.0, 3.5, 0.0], DEFAULT_COVARIANCE) is None and core.on_graph_ready() is None
        core.set_serving(True)
        assert core.plan(PlanRequest("action", GOAL, "map", START, "map")).ok
        assert core.on_graph_ready() is not None
    finally:
        core.set_serving(True)


def test_a_path_through_poses_carries_the_belief_across_legs(core, offline):
    via = np.array([15.0, 11.0])
    outcome = core.plan_through([PlanRequest("action", via, "map", START, "map"),
                                 PlanRequest("action", GOAL, "map")])
    first = offline.plan(START, via, DEFAULT_COVARIANCE)
    second = offline.plan(first.waypoints[-1], GOAL, first.covariances[-1])
    assert outcome.ok and outcome.start_source == "default_start_covariance"
    np.testing.assert_array_equal(outcome.plan.waypoints, np.concatenate([first.waypoints, second.waypoints[1:]]))
    np.testing.assert_allclose(outcome.plan.covariances,
                               np.concatenate([first.covariances, second.covariances[1:]]), rtol=1e-12)
    assert outcome.plan.length_m == pytest.approx(first.length_m + second.length_m)
    assert len(outcome.arrival_s) == len(outcome.plan.waypoints) and np.all(np.diff(outcome.arrival_s) >= 0)
    # the second leg starts from the first leg's prediction, not from a fresh Σ0
    joint = len(first.waypoints) - 1
    np.testing.assert_array_equal(outcome.plan.covariances[joint], first.covariances[-1])
    assert not np.allclose(first.covariances[-1], DEFAULT_COVARIANCE)


def test_through_poses_failures(core):
    assert core.plan_through([]).code == nav2.NO_VIAPOINTS_GIVEN
    outcome = core.plan_through([PlanRequest("action", GOAL, "map", START, "map"),
                                 PlanRequest("action", POCKET, "map")])
    assert outcome.code == "NO_VALID_PATH" and outcome.message.startswith("leg 2 of 2:")
