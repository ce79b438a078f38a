"""brm_planner as a Nav2 planner, driven by Nav2's own Python client (``nav2_simple_commander.BasicNavigator``).

The planner and the test's probe spin in the test's thread (the executor of
test_planner_node); ``BasicNavigator`` spins itself on rclpy's global
executor, so each of its blocking calls runs in a helper thread while the
test spins the planner until it returns. ``BasicNavigator`` lives in the
default context, so this module's ``ros_context`` is the default one.

Truth: the ``~/plan`` GetPlan service for the same request (the same planner state,
an independent message path), and the offline ``BeliefPlanner`` on the map
as the node decoded it.
"""
import dataclasses
import threading

import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter

nav2_msgs = pytest.importorskip("nav2_msgs", reason="nav2_msgs is not installed (../shared/nav2-tools/install.sh "
                                                    ".venv, or ros-<distro>-nav2-msgs)")
pytest.importorskip("nav2_simple_commander", reason="nav2_simple_commander is not installed "
                                                    "(../shared/nav2-tools/install.sh .venv)")

from action_msgs.msg import GoalStatus  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from lifecycle_msgs.msg import Transition  # noqa: E402
from lifecycle_msgs.srv import ChangeState, GetState  # noqa: E402
from nav2_msgs.action import ComputePathThroughPoses, ComputePathToPose  # noqa: E402
from nav2_simple_commander.robot_navigator import BasicNavigator  # noqa: E402
from rclpy.action import ActionClient, ActionServer  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

from brm_ros.nodes.schemas import load_node_parameters  # noqa: E402
from brm_ros.nodes.planner import node as planner_node_module  # noqa: E402
from brm_ros.nodes.executors import PromptMultiThreadedExecutor  # noqa: E402
from brm_ros.nodes.qos import KEEP_ALL_QOS  # noqa: E402
from brm_ros.nodes.planner.node import PlannerNode  # noqa: E402
from brm_ros.planning.planner import BeliefPlanner, world_from_parameters  # noqa: E402
from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams  # noqa: E402
from brm_ros.planning.search.plan import step_covariances  # noqa: E402
from msg_adapters import cloud_to_covariances, occupancy_grid_to_map, path_to_poses  # noqa: E402
from test_planner_state import BEACONS, GOAL, POCKET, SMALL, START, corridor_grid  # noqa: E402
from test_planner_node import (DEFAULT_COVARIANCE, DISCOVERY_TIMEOUT, Probe, System, belief_message,  # noqa: E402
                               raw_pose, start_system, stop)

__all__ = ["start_system"]           # the fixture, with this module's ros_context

#: A BasicNavigator call (it waits for the server itself) or an action result.
CALL_TIMEOUT = 60.0


@pytest.fixture
def ros_context():
    """The default context (``BasicNavigator`` creates its node there), initialised for one test."""
    rclpy.init()
    yield rclpy.get_default_context()
    rclpy.shutdown()


@pytest.fixture
def navigator(ros_context):
    node = BasicNavigator("brm_test_navigator")
    yield node
    node.destroy_node()


def in_thread(system: System, call, what: str):
    """Run a blocking ``BasicNavigator`` call in a thread while the planner spins; its return value."""
    box: dict = {}

    def run():
        try:
            box["value"] = call()
        except BaseException as error:  # noqa: BLE001 - re-raised in the test's thread
            box["error"] = error
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    system.spin_until(lambda: not thread.is_alive(), CALL_TIMEOUT, what)
    if "error" in box:
        raise box["error"]
    return box["value"]


def stamped(x: float, y: float, theta: float = 0.0, frame: str = "map") -> PoseStamped:
    return PoseStamped(header=Header(frame_id=frame), pose=raw_pose(x, y, theta))


def get_path(system: System, navigator: BasicNavigator, goal, start=START, planner_id: str = "",
             use_start: bool = True, goal_frame: str = "map", start_frame: str = "map"):
    """``BasicNavigator.getPath``: (the Path or None, the full result, the error code)."""
    def call():
        navigator.clearTaskError()
        result = navigator._getPathImpl(stamped(*start, frame=start_frame), stamped(goal[0], goal[1], 0.0, goal_frame),
                                        planner_id, use_start)
        return result, navigator.status
    result, status = in_thread(system, call, "ComputePathToPose result")
    # getPath's own logic on the same result (it returns the path only when the goal succeeded)
    return (result.path if status == GoalStatus.STATUS_SUCCEEDED else None), result, status


def offline_planner(map_msg) -> tuple:
    params = {**load_node_parameters("brm_planner"), **SMALL}
    world = world_from_parameters(occupancy_grid_to_map(map_msg), BEACONS, params)
    return world, BeliefPlanner.build(world, RoadmapParams.from_parameters(params))


def arrival_offsets(path) -> list:
    """Each pose's stamp after the path's, in integer nanoseconds (exact)."""
    def ns(stamp):
        return stamp.sec * 1_000_000_000 + stamp.nanosec
    return [ns(pose.header.stamp) - ns(path.header.stamp) for pose in path.poses]


# ----------------------------------------------------------------------------- ComputePathToPose
def test_get_path_returns_the_get_plan_path_and_its_covariance_on_plan_covariance(start_system, navigator):
    system = start_system()
    map_msg = system.publish_world()
    path, result, status = get_path(system, navigator, GOAL)
    assert status == GoalStatus.STATUS_SUCCEEDED and result.error_code == ComputePathToPose.Result.NONE
    assert path.header.frame_id == "map" and len(path.poses) >= 2
    assert result.planning_time.sec + result.planning_time.nanosec > 0
    # the companions carry the action path's stamp (read before the next plan replaces them on the
    # latched topics); the covariances are the offline planner's
    _, covariances, _ = cloud_to_covariances(system.latest("plan_covariance", path.header.stamp))
    belief = system.latest("goal_belief", path.header.stamp)
    status_values = {kv.key: kv.value for kv in system.status_with("OK", trigger="action").values}
    assert status_values["method"] == "brm"
    _, offline = offline_planner(map_msg)
    plan = offline.plan(START, GOAL, DEFAULT_COVARIANCE)
    np.testing.assert_allclose(path_to_poses(path), plan.waypoints, atol=1e-12)
    np.testing.assert_allclose(covariances, plan.covariances, rtol=1e-9)
    assert belief.pose.pose.position.x == pytest.approx(plan.waypoints[-1, 0])
    reference = system.call(GOAL)                                       # GetPlan, the same request
    np.testing.assert_array_equal(path_to_poses(path), path_to_poses(reference))
    assert arrival_offsets(path) == arrival_offsets(reference) and arrival_offsets(path)[-1] > 0


def test_the_real_get_path_and_planner_ids(start_system, navigator):
    system = start_system()
    map_msg = system.publish_world()
    _, offline = offline_planner(map_msg)
    # brm-ekf: the same plan as brm (sequential EKF instead of transfers; equal to 1e-9, test_search)
    for planner_id, method in (("", "brm"), ("GridBased", "brm"), ("brm", "brm"), ("minmax", "minmax"),
                               ("shortest", "shortest"), ("brm-ekf", "brm")):
        path = in_thread(system, lambda: navigator.getPath(stamped(*START), stamped(*GOAL), planner_id, True),
                         f"getPath {planner_id!r}")
        expected = offline.plan(START, GOAL, DEFAULT_COVARIANCE, method)
        np.testing.assert_allclose(path_to_poses(path), expected.waypoints, atol=1e-9, err_msg=planner_id)
        assert system.planner.last_outcome.plan.method == (planner_id if planner_id not in ("", "GridBased")
                                                           else "brm")
    shortest = offline.plan(START, GOAL, DEFAULT_COVARIANCE, "shortest")
    assert shortest.length_m < offline.plan(START, GOAL, DEFAULT_COVARIANCE).length_m   # the ids differ in effect
    path = in_thread(system, lambda: navigator.getPath(stamped(*START), stamped(*GOAL), "NavfnPlanner", True),
                     "getPath unknown id")
    assert path is None
    code, message = navigator.getTaskError()
    assert code == ComputePathToPose.Result.INVALID_PLANNER and "NavfnPlanner" in message


def test_planner_id_bounded_keeps_the_nodes_max_position_sigma(start_system, navigator):
    """planner_id "bounded" (issue 22): the offline planner's bounded plan for the node's
    search.max_position_sigma, set at run time; while it is unset (0) the goal is refused, naming it."""
    system = start_system()
    map_msg = system.publish_world()
    _, offline = offline_planner(map_msg)
    _, result, status = get_path(system, navigator, GOAL, planner_id="bounded")
    assert status == GoalStatus.STATUS_ABORTED and result.path.poses == []
    assert result.error_code == ComputePathToPose.Result.UNKNOWN and "max_position_sigma" in result.error_msg
    query = offline.attach(START, GOAL)
    brm = offline.plan_attached(query, DEFAULT_COVARIANCE)
    shortest = offline.plan_attached(query, DEFAULT_COVARIANCE, "shortest")
    def peak_sigma(plan) -> float:                    # the largest sqrt(tr Σxy) over the plan's EKF steps
        covariances = step_covariances(query, plan)[1]
        return float(np.sqrt(covariances[:, 0, 0] + covariances[:, 1, 1]).max())
    brm_peak, shortest_peak = peak_sigma(brm), peak_sigma(shortest)
    assert brm_peak < shortest_peak
    bound = 0.5 * (brm_peak + shortest_peak)          # brm's path keeps it, the shortest does not
    assert system.planner.set_parameters([Parameter("search.max_position_sigma", value=bound)])[0].successful
    path = in_thread(system, lambda: navigator.getPath(stamped(*START), stamped(*GOAL), "bounded", True),
                     "getPath 'bounded'")
    expected = offline.plan(START, GOAL, DEFAULT_COVARIANCE,
                            dataclasses.replace(offline.search, method="bounded", max_position_sigma=bound))
    np.testing.assert_allclose(path_to_poses(path), expected.waypoints, atol=1e-9)
    served = system.planner.last_outcome.plan
    assert served.method == "bounded" and served.max_position_sigma == bound
    # (this bound ends the exact run at its label budget on this map: the plan keeps it, with a proven lower bound)
    assert served.complete == expected.complete and served.peak_sigma <= bound
    assert shortest.length_m - 1e-9 <= served.length_lower_bound_m <= served.length_m <= brm.length_m + 1e-9


def test_every_error_code_from_its_cause(start_system, navigator):
    system = start_system()
    codes = ComputePathToPose.Result
    _, result, status = get_path(system, navigator, GOAL)              # no map yet
    assert status == GoalStatus.STATUS_ABORTED and result.error_code == codes.UNKNOWN
    assert "no map" in result.error_msg and result.path.poses == []
    system.publish_world()
    cases = [
        (codes.START_OUTSIDE_MAP, dict(goal=GOAL, start=[-2.0, 3.5, 0.0])),
        (codes.GOAL_OUTSIDE_MAP, dict(goal=[40.0, 3.5])),
        (codes.START_OCCUPIED, dict(goal=GOAL, start=[10.0, 7.0, 0.0])),
        (codes.GOAL_OCCUPIED, dict(goal=[10.0, 7.0])),
        (codes.NO_VALID_PATH, dict(goal=POCKET)),
        (codes.INVALID_PLANNER, dict(goal=GOAL, planner_id="SmacPlanner2D")),
        (codes.TF_ERROR, dict(goal=GOAL, use_start=False)),               # no belief to start from
        (codes.TF_ERROR, dict(goal=GOAL, goal_frame="odom")),              # no tf2 to transform it
        (codes.UNKNOWN, dict(goal=[float("nan"), 3.5])),
    ]
    for code, request in cases:
        _, result, status = get_path(system, navigator, **request)
        assert status == GoalStatus.STATUS_ABORTED, request
        assert result.error_code == code and result.error_msg and result.path.poses == [], (request, result)
    result = system.planner.set_parameters([Parameter("max_planning_time", value=1e-6)])[0]
    assert result.successful
    _, result, status = get_path(system, navigator, GOAL)
    assert result.error_code == codes.TIMEOUT and "TIMEOUT" in result.error_msg
    assert system.planner.outcomes["OK"] == 0


def test_use_start_false_plans_from_the_published_belief(start_system, navigator):
    system = start_system()
    map_msg = system.publish_world()
    mean, covariance = np.array([2.5, 3.0, 0.3]), np.diag([0.04, 0.03, 0.01])
    system.probe.belief_pub.publish(belief_message(mean, covariance))
    system.spin_until(lambda: system.planner.state.belief is not None, what="belief")
    path, result, status = get_path(system, navigator, GOAL, start=[9.0, 9.0, 0.0], use_start=False)
    assert status == GoalStatus.STATUS_SUCCEEDED
    _, offline = offline_planner(map_msg)
    plan = offline.plan(mean, GOAL, covariance)
    np.testing.assert_allclose(path_to_poses(path), plan.waypoints, atol=1e-9)
    _, covariances, _ = cloud_to_covariances(system.latest("plan_covariance", path.header.stamp))
    np.testing.assert_allclose(covariances, plan.covariances, rtol=1e-9)


def test_a_goal_while_the_first_roadmap_builds_is_answered_at_once(start_system, navigator, monkeypatch):
    system = start_system()
    release = threading.Event()
    state = system.planner.state
    build = state.keeper._build

    def gated(*args, **kwargs):
        assert release.wait(CALL_TIMEOUT)
        return build(*args, **kwargs)
    gated.incremental = True
    monkeypatch.setattr(state.keeper, "_build", gated)
    from msg_adapters import beacons_to_pose_array, map_to_occupancy_grid
    from brm_ros.planning.world.occupancy_map import OccupancyMap
    system.probe.map_pub.publish(map_to_occupancy_grid(OccupancyMap(corridor_grid(), 0.1, (0.0, 0.0, 0.0), "map"),
                                                       Header(frame_id="map")))
    system.probe.beacons_pub.publish(beacons_to_pose_array(Header(frame_id="map"), BEACONS))
    system.spin_until(lambda: state.keeper.status().building is not None, what="build started")
    _, result, status = get_path(system, navigator, GOAL)
    assert result.error_code == ComputePathToPose.Result.UNKNOWN and "ROADMAP_BUILDING" in result.error_msg
    release.set()
    system.spin_until(lambda: state.graph is not None, what="roadmap")
    path, result, status = get_path(system, navigator, GOAL)
    assert status == GoalStatus.STATUS_SUCCEEDED and len(path.poses) >= 2


# ----------------------------------------------------------------------------- cancel, concurrency
def test_cancel_ends_the_goal_canceled_and_the_node_keeps_serving(start_system, navigator, monkeypatch):
    system = start_system()
    system.publish_world()
    planner = system.planner.state.graph.planner
    entered, release = threading.Event(), threading.Event()
    plan = planner.plan_attached

    def blocking_plan(*args, **kwargs):
        entered.set()
        assert release.wait(CALL_TIMEOUT)
        return plan(*args, **kwargs)
    monkeypatch.setattr(planner, "plan_attached", blocking_plan)
    client = ActionClient(system.probe.node, ComputePathToPose, "/compute_path_to_pose")
    system.spin_until(client.server_is_ready, DISCOVERY_TIMEOUT, "action server")
    goal = ComputePathToPose.Goal(start=stamped(*START), goal=stamped(*GOAL), use_start=True)
    sent = client.send_goal_async(goal)
    system.spin_until(sent.done, CALL_TIMEOUT, "goal accepted")
    handle = sent.result()
    assert handle.accepted
    system.spin_until(entered.is_set, CALL_TIMEOUT, "planning started")
    canceling = handle.cancel_goal_async()
    system.spin_until(canceling.done, CALL_TIMEOUT, "cancel response")
    assert len(canceling.result().goals_canceling) == 1
    result = handle.get_result_async()
    system.spin_until(result.done, CALL_TIMEOUT, "canceled result")
    assert result.result().status == GoalStatus.STATUS_CANCELED
    assert system.planner.nav2_actions.canceled == 1
    release.set()
    monkeypatch.undo()
    path, _, status = get_path(system, navigator, GOAL)
    assert status == GoalStatus.STATUS_SUCCEEDED and len(path.poses) >= 2


def test_200_concurrent_goals_during_a_map_swap_are_all_answered(start_system):
    system = start_system()
    system.publish_world()
    before = path_to_poses(system.call(GOAL))
    client = ActionClient(system.probe.node, ComputePathToPose, "/compute_path_to_pose",
                          goal_service_qos_profile=KEEP_ALL_QOS, result_service_qos_profile=KEEP_ALL_QOS)
    system.spin_until(client.server_is_ready, DISCOVERY_TIMEOUT, "action server")
    goal = ComputePathToPose.Goal(start=stamped(*START), goal=stamped(*GOAL), use_start=True)
    sent = [client.send_goal_async(goal) for _ in range(100)]
    from msg_adapters import map_to_occupancy_grid
    from brm_ros.planning.world.occupancy_map import OccupancyMap
    blocked = corridor_grid(block_north=True)
    system.probe.map_pub.publish(map_to_occupancy_grid(OccupancyMap(blocked, 0.1, (0.0, 0.0, 0.0), "map"),
                                                       Header(frame_id="map")))
    sent += [client.send_goal_async(goal) for _ in range(100)]
    # Each result is asked for as soon as its goal is accepted, as a Nav2 client does: the server keeps
    # a finished goal's result for rclpy's result_timeout (10 s) only, and on a loaded machine
    # accepting all 200 took longer (the early goals' results had expired: status UNKNOWN).
    requested: dict = {}

    def request_accepted_results() -> bool:
        for k, future in enumerate(sent):
            if k not in requested and future.done():
                requested[k] = future.result().get_result_async()
        return len(requested) == len(sent)

    system.spin_until(request_accepted_results, CALL_TIMEOUT, "200 goals accepted")
    results = [requested[k] for k in range(len(sent))]
    system.spin_until(lambda: all(f.done() for f in results), 4 * CALL_TIMEOUT, "200 results")
    state = system.planner.state
    system.spin_until(lambda: state.keeper.status().idle and np.array_equal(state.graph.inputs.occupancy_map.data,
                                                                           blocked), CALL_TIMEOUT, "swap")
    after = path_to_poses(system.call(GOAL))
    statuses = [f.result().status for f in results]
    assert statuses == [GoalStatus.STATUS_SUCCEEDED] * len(results), sorted(set(statuses))
    paths = [path_to_poses(f.result().result.path) for f in results]
    # every answer is the plan of one of the two roadmaps, whole
    assert all(np.array_equal(p, before) or np.array_equal(p, after) for p in paths)
    assert system.planner.outcomes["OK"] >= 200


# ----------------------------------------------------------------------------- through poses
def test_path_through_two_via_poses_equals_the_legs_planned_one_by_one_with_the_carried_covariance(start_system,
                                                                                                 navigator):
    system = start_system()
    map_msg = system.publish_world()
    vias, goal = [np.array([15.0, 11.0]), np.array([24.0, 11.5])], np.array([28.0, 3.5])
    path = in_thread(system, lambda: navigator.getPathThroughPoses(
        stamped(*START), [stamped(*vias[0]), stamped(*vias[1]), stamped(*goal)], "", True), "getPathThroughPoses")
    assert path is not None
    _, offline = offline_planner(map_msg)
    legs, start, covariance = [], START, DEFAULT_COVARIANCE       # one by one, each from the last one's end
    for target in (*vias, goal):
        legs.append(offline.plan(start, target, covariance))
        start, covariance = legs[-1].waypoints[-1], legs[-1].covariances[-1]
    expected = np.concatenate([legs[0].waypoints] + [leg.waypoints[1:] for leg in legs[1:]])
    np.testing.assert_allclose(path_to_poses(path), expected, atol=1e-9)
    _, covariances, _ = cloud_to_covariances(system.latest("plan_covariance", path.header.stamp))
    np.testing.assert_allclose(covariances, np.concatenate([legs[0].covariances]
                                                           + [leg.covariances[1:] for leg in legs[1:]]), rtol=1e-9)
    for via in vias:                                                # passes each via pose, in order
        assert np.any(np.all(np.isclose(path_to_poses(path)[:, :2], via, atol=1e-9), axis=1))
    via = vias[0]
    # errors: no via poses; a failing leg names itself
    empty = in_thread(system, lambda: navigator.getPathThroughPoses(stamped(*START), [], "", True), "empty")
    assert empty is None
    assert navigator.getTaskError()[0] == ComputePathThroughPoses.Result.NO_VIAPOINTS_GIVEN
    failed = in_thread(system, lambda: navigator.getPathThroughPoses(stamped(*START), [stamped(*via),
                                                                                     stamped(*POCKET)], "", True),
                       "unreachable second leg")
    assert failed is None
    code, message = navigator.getTaskError()
    assert code == ComputePathThroughPoses.Result.NO_VALID_PATH and "leg 2 of 2" in message


# ----------------------------------------------------------------------------- lifecycle
def lifecycle(system: System, transition: int) -> bool:
    client = system.service_client(ChangeState, "/brm_planner/change_state")
    future = client.call_async(ChangeState.Request(transition=Transition(id=transition)))
    system.spin_until(future.done, CALL_TIMEOUT, "change_state answer")
    return future.result().success


def state(system: System) -> str:
    client = system.service_client(GetState, "/brm_planner/get_state")
    future = client.call_async(GetState.Request())
    system.spin_until(future.done, CALL_TIMEOUT, "get_state answer")
    return future.result().current_state.label


def test_autostart_false_waits_for_a_lifecycle_manager_and_basic_navigator_sees_it_active(ros_context, navigator,
                                                                                       tmp_path):
    from test_planner_node import _write_map_files
    _, _, params = _write_map_files(tmp_path, corridor_grid())
    planner = PlannerNode(context=ros_context, cli_args=["--ros-args", "--params-file", str(params),
                                                         "-p", "autostart:=false"])
    probe = Probe(ros_context, outputs=False)
    executor = PromptMultiThreadedExecutor(num_threads=4, context=ros_context)
    executor.add_node(planner)
    executor.add_node(probe.node)
    system = System(planner, probe, executor)
    try:
        assert planner.state is None and state(system) == "unconfigured"
        assert lifecycle(system, Transition.TRANSITION_CONFIGURE) and state(system) == "inactive"
        system.spin_until(lambda: planner.state.graph is not None, CALL_TIMEOUT, "roadmap built while inactive")
        _, result, status = get_path(system, navigator, GOAL)
        assert status == GoalStatus.STATUS_ABORTED and result.error_code == ComputePathToPose.Result.UNKNOWN
        assert "inactive" in result.error_msg
        assert lifecycle(system, Transition.TRANSITION_ACTIVATE)
        in_thread(system, lambda: navigator.waitUntilNav2Active(navigator="brm_planner",
                                                                localizer="robot_localization"),
                  "BasicNavigator.waitUntilNav2Active")
        path, _, status = get_path(system, navigator, GOAL)
        assert status == GoalStatus.STATUS_SUCCEEDED and len(path.poses) >= 2
        assert system.call(GOAL).poses                                            # GetPlan served too
        assert lifecycle(system, Transition.TRANSITION_DEACTIVATE) and state(system) == "inactive"
        _, result, _ = get_path(system, navigator, GOAL)
        assert result.error_code == ComputePathToPose.Result.UNKNOWN and "inactive" in result.error_msg
        assert system.call(GOAL).poses == [] and planner.last_outcome.code == "INACTIVE"
        assert lifecycle(system, Transition.TRANSITION_ACTIVATE)
        again, _, status = get_path(system, navigator, GOAL)
        assert status == GoalStatus.STATUS_SUCCEEDED
        np.testing.assert_array_equal(path_to_poses(again), path_to_poses(path))
        # cleanup frees the roadmap (the action servers stay and refuse goals); configure + activate serve again
        assert lifecycle(system, Transition.TRANSITION_DEACTIVATE)
        assert lifecycle(system, Transition.TRANSITION_CLEANUP) and state(system) == "unconfigured"
        assert planner.state is None
        _, result, status = get_path(system, navigator, GOAL)
        assert status == GoalStatus.STATUS_ABORTED and result.error_code == ComputePathToPose.Result.UNKNOWN
        assert "unconfigured" in result.error_msg
        assert lifecycle(system, Transition.TRANSITION_CONFIGURE) and lifecycle(system, Transition.TRANSITION_ACTIVATE)
        system.spin_until(lambda: planner.state.graph is not None, CALL_TIMEOUT, "roadmap after cleanup")
        path, _, status = get_path(system, navigator, GOAL)
        assert status == GoalStatus.STATUS_SUCCEEDED
        np.testing.assert_array_equal(path_to_poses(path), path_to_poses(again))
    finally:
        stop(executor, (planner, probe.node))


def test_bad_parameters_fail_configure_with_the_reason_and_the_node_stays_unconfigured(ros_context):
    planner = PlannerNode(context=ros_context, parameter_overrides=[Parameter("autostart", value=False),
                                                                    Parameter("map_yaml", value="/no/such.yaml")])
    try:
        assert planner.trigger_configure() != rclpy.lifecycle.TransitionCallbackReturn.SUCCESS
        assert planner.state is None and "map_yaml" in str(planner._configure_error)
    finally:
        planner.destroy_node()
    with pytest.raises(ValueError, match="map_yaml"):                   # autostart: the constructor says why
        PlannerNode(context=ros_context, parameter_overrides=[Parameter("map_yaml", value="/no/such.yaml")])


def test_without_nav2_msgs_the_actions_are_off_and_get_plan_works(start_system, monkeypatch):
    monkeypatch.setattr(planner_node_module, "NAV2_AVAILABLE", False)
    system = start_system()
    assert system.planner.nav2_actions is None
    assert not any(isinstance(waitable, ActionServer) for waitable in system.planner.waitables)
    system.publish_world()
    assert len(system.call(GOAL).poses) >= 2
