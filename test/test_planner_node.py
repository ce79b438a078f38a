"""In-process ROS tests of brm_planner: the node, a probe node and its executor in one process.

Every test has its own rclpy context (the fixture), waits for discovery by
spinning until a condition holds, and uses the small two-corridor map of
test_planner_state (30 m x 14 m at 0.1 m, 4 beacons, 200 roadmap samples).
"""
import json
import math
import time
from dataclasses import dataclass, field

import numpy as np
import pytest
import rclpy
import yaml
from PIL import Image
from rclpy.parameter import Parameter

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Point, Pose, PoseArray, PoseStamped, PoseWithCovarianceStamped, Quaternion
from nav_msgs.msg import OccupancyGrid, Path
from nav_msgs.srv import GetPlan
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from brm_ros.cli.plan import main as brm_plan
from brm_ros.nodes.schemas import load_node_parameters
from brm_ros.nodes.executors import PromptMultiThreadedExecutor
from brm_ros.nodes.planner.state import PLANNER_DEFAULTS, arrival_times
from brm_ros.nodes.planner.node import COMMAND_QOS, LATCHED_QOS, PlannerNode
from brm_ros.planning.world.occupancy_map import OccupancyMap
from brm_ros.planning.planner import BeliefPlanner, world_from_parameters
from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams
from brm_ros.sim.settings import config_directory
from msg_adapters import (beacons_to_pose_array, cloud_to_covariances, gaussian_to_pose_with_covariance_stamped,
                          map_to_occupancy_grid, occupancy_grid_to_map, path_to_poses,
                          pose_with_covariance_stamped_to_gaussian, time_to_seconds)
from test_planner_state import BEACONS, GOAL, POCKET, SMALL, START, corridor_grid, corridor_map
import ros_helpers

DISCOVERY_TIMEOUT = 20.0
BUILD_TIMEOUT = 60.0
DEFAULT_COVARIANCE = np.diag([0.01, 0.01, 0.0025])
DEEP = rclpy.qos.QoSProfile(depth=1000, reliability=rclpy.qos.ReliabilityPolicy.RELIABLE)


class Probe:
    """The test's node: publishes the planner's inputs, calls ~/plan and records its outputs."""

    def __init__(self, context, name: str = "brm_test_probe", outputs: bool = True) -> None:
        self.node = node = rclpy.create_node(name, context=context)
        self.map_pub = node.create_publisher(OccupancyGrid, "/map", LATCHED_QOS)
        self.beacons_pub = node.create_publisher(PoseArray, "/beacons", LATCHED_QOS)
        self.belief_pub = node.create_publisher(PoseWithCovarianceStamped, "belief", LATCHED_QOS)
        self.initialpose_pub = node.create_publisher(PoseWithCovarianceStamped, "/initialpose", COMMAND_QOS)
        self.goal_pub = node.create_publisher(PoseStamped, "/goal_pose", COMMAND_QOS)
        self.client = node.create_client(GetPlan, "/brm_planner/plan")
        self.statuses: list[DiagnosticStatus] = []
        self.status_stamps: list = []                 # the DiagnosticArray header stamp of each status

        def on_diagnostics(msg: DiagnosticArray) -> None:
            self.status_stamps.extend(msg.header.stamp for _ in msg.status)
            self.statuses.extend(msg.status)
        node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, DEEP)
        self.received = {"plan": [], "plan_covariance": [], "goal_belief": [], "plan_markers": []}
        if outputs:
            for topic, kind in (("plan", Path), ("plan_covariance", PointCloud2),
                                ("goal_belief", PoseWithCovarianceStamped), ("plan_markers", MarkerArray)):
                node.create_subscription(kind, f"/brm_planner/{topic}", self.received[topic].append, LATCHED_QOS)


@dataclass
class System:
    planner: PlannerNode
    probe: Probe
    executor: PromptMultiThreadedExecutor
    service_clients: dict = field(default_factory=dict)     # service name -> the probe's client

    def service_client(self, kind, name: str):
        """The probe's client of service ``name``, created once per test and matched once (a new client per
        call once waited 20 s in vain for ``service_is_ready`` in a CI run under load: Fast DDS matching a
        freshly created client while the planner was serving)."""
        if name not in self.service_clients:
            self.service_clients[name] = self.probe.node.create_client(kind, name)
        self.spin_until(self.service_clients[name].service_is_ready, DISCOVERY_TIMEOUT, name)
        return self.service_clients[name]

    def spin_until(self, condition, timeout: float = DISCOVERY_TIMEOUT, what: str = "condition") -> None:
        ros_helpers.spin_until(self.executor, condition, timeout, what)

    def publish_world(self, grid: np.ndarray | None = None, beacons: np.ndarray = BEACONS) -> OccupancyGrid:
        """Publish a map (and the beacons) and wait until a roadmap of exactly this map is in use."""
        grid = corridor_grid() if grid is None else grid
        msg = map_to_occupancy_grid(OccupancyMap(grid, 0.1, (0.0, 0.0, 0.0), "map"), Header(frame_id="map"))
        # MapMetaData.resolution is float32 on the wire; the local message would keep the float64 0.1
        msg.info.resolution = float(np.float32(msg.info.resolution))
        self.publish_map(msg, beacons, lambda graph: np.array_equal(graph.inputs.occupancy_map.data, grid))
        return msg

    def publish_map(self, msg: OccupancyGrid, beacons: np.ndarray, is_this_world) -> None:
        """Publish a map message and beacons; wait until a roadmap for which ``is_this_world(graph)`` is in use."""
        self.probe.map_pub.publish(msg)
        self.probe.beacons_pub.publish(beacons_to_pose_array(Header(frame_id="map"), beacons))
        state = self.planner.state

        def ready():
            graph, status = state.graph, state.keeper.status()
            return (graph is not None and status.idle and graph.generation == status.requested
                    and is_this_world(graph))
        self.spin_until(ready, BUILD_TIMEOUT, "roadmap of the published map")

    def call(self, goal, start=START, goal_frame: str = "map", start_frame: str = "map") -> Path:
        future = self.probe.client.call_async(plan_request(goal, start, goal_frame, start_frame))
        self.spin_until(future.done, DISCOVERY_TIMEOUT, "~/plan answer")
        return future.result().plan

    def status_with(self, code: str, since: int = 0, component: str = "plan", **values) -> DiagnosticStatus:
        """Wait for a /diagnostics status of ``component`` with ``code`` and ``values`` (after ``since``)."""
        def find():
            for status in self.probe.statuses[since:]:
                found = values_of(status)
                if (status.name == f"brm_planner: {component}" and found.get("code") == code
                        and all(found.get(key) == value for key, value in values.items())):
                    return status
            return None
        self.spin_until(lambda: find() is not None, DISCOVERY_TIMEOUT, f"/diagnostics status {code}")
        return find()

    def latest(self, topic: str, stamp=None, since: int = 0):
        """Wait for a message on a latched output (with this header stamp, when given; after index ``since``)."""
        def find():
            for msg in reversed(self.probe.received[topic][since:]):
                header = msg.markers[0].header if isinstance(msg, MarkerArray) else msg.header
                if stamp is None or (header.stamp.sec, header.stamp.nanosec) == (stamp.sec, stamp.nanosec):
                    return msg
            return None
        self.spin_until(lambda: find() is not None, DISCOVERY_TIMEOUT, f"~/{topic}")
        return find()


def values_of(status: DiagnosticStatus) -> dict:
    return {kv.key: kv.value for kv in status.values}


def plan_request(goal, start=START, goal_frame="map", start_frame="map") -> GetPlan.Request:
    request = GetPlan.Request()
    request.goal = PoseStamped(header=Header(frame_id=goal_frame), pose=raw_pose(goal[0], goal[1], 0.0))
    request.start = PoseStamped(header=Header(frame_id=start_frame), pose=raw_pose(*start))
    return request


def raw_pose(x: float, y: float, theta: float) -> Pose:
    """A Pose that may hold NaN (the adapters refuse to write one)."""
    return Pose(position=Point(x=float(x), y=float(y), z=0.0),
                orientation=Quaternion(x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2)))


def belief_message(mean, covariance) -> PoseWithCovarianceStamped:
    return gaussian_to_pose_with_covariance_stamped(Header(frame_id="map"), np.asarray(mean, float),
                                                    np.asarray(covariance, float))


def goal_message(xy, frame="map") -> PoseStamped:
    return PoseStamped(header=Header(frame_id=frame), pose=raw_pose(xy[0], xy[1], 0.0))


@pytest.fixture
def start_system(ros_context):
    """``start_system(**parameters)`` -> a connected :class:`System` (torn down after the test)."""
    systems = []

    def start(cli_args=None, **parameters):
        overrides = [Parameter(name, value=value) for name, value in {**SMALL, **parameters}.items()]
        planner = PlannerNode(context=ros_context, parameter_overrides=[] if cli_args else overrides,
                              cli_args=cli_args)
        probe = Probe(ros_context)
        executor = PromptMultiThreadedExecutor(num_threads=4, context=ros_context)
        executor.add_node(planner)
        executor.add_node(probe.node)
        system = System(planner, probe, executor)
        systems.append(system)
        system.spin_until(lambda: (
            probe.client.service_is_ready()
            and planner._diagnostics_pub.get_subscription_count() >= 1
            and planner._plan_pub.get_subscription_count() >= 1
            and planner._covariance_pub.get_subscription_count() >= 1
            and planner._markers_pub.get_subscription_count() >= 1
            and planner._goal_belief_pub.get_subscription_count() >= 1
            and probe.map_pub.get_subscription_count() >= 1 and probe.beacons_pub.get_subscription_count() >= 1
            and probe.goal_pub.get_subscription_count() >= 1 and probe.belief_pub.get_subscription_count() >= 1
            and probe.initialpose_pub.get_subscription_count() >= 1), what="discovery")
        return system

    yield start
    for system in systems:
        stop(system.executor, (system.planner, system.probe.node))


def stop(executor: PromptMultiThreadedExecutor, nodes) -> None:
    """Shut an executor down after the callbacks it already dispatched have finished.

    ``Executor.shutdown`` destroys its guard condition without waiting for
    running callbacks, which then fail to trigger it (rclpy prints "exception
    was never retrieved"); so no new work is taken first and the running work
    is waited for.
    """
    for node in nodes:
        executor.remove_node(node)
    deadline = time.monotonic() + DISCOVERY_TIMEOUT
    while any(not task.done() for task in list(getattr(executor, "_futures", []))) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    executor.shutdown()
    for node in nodes:
        node.destroy_node()


def offline_plan(map_msg: OccupancyGrid, start=START, goal=GOAL, covariance=DEFAULT_COVARIANCE):
    """BeliefPlanner on the map as the node decoded it, with the shipped parameters + SMALL."""
    params = {**load_node_parameters("brm_planner"), **SMALL}
    world = world_from_parameters(occupancy_grid_to_map(map_msg), BEACONS, params)
    planner = BeliefPlanner.build(world, RoadmapParams.from_parameters(params))
    return world, planner.plan(start, goal, covariance)


def uses_north(poses: np.ndarray) -> bool:
    return bool(np.any(poses[:, 1] > 9.0))


# ----------------------------------------------------------------------------- plans
def test_a_service_plan_is_collision_free_and_equals_the_offline_planner(start_system):
    system = start_system()
    map_msg = system.publish_world()
    path = system.call(GOAL)
    world, reference = offline_plan(map_msg)
    poses = path_to_poses(path)
    assert path.header.frame_id == "map" and len(poses) == len(reference.waypoints) >= 2
    np.testing.assert_allclose(poses, reference.waypoints, rtol=0, atol=1e-12)
    assert np.all(world.segments_free(poses[:-1, :2], poses[1:, :2]))
    cloud = system.latest("plan_covariance", path.header.stamp)
    cloud_poses, covariances, uncertainty = cloud_to_covariances(cloud)
    np.testing.assert_allclose(covariances, reference.covariances, rtol=1e-9, atol=0)
    np.testing.assert_allclose(cloud_poses, reference.waypoints, rtol=1e-6, atol=1e-5)     # float32 fields
    np.testing.assert_allclose(uncertainty, np.trace(reference.covariances, axis1=1, axis2=2), rtol=1e-6)
    status = system.status_with("OK")
    assert status.level == DiagnosticStatus.OK
    values = values_of(status)
    assert values["method"] == "brm" and values["trigger"] == "service"
    assert int(values["waypoints"]) == len(poses) and float(values["length_m"]) == pytest.approx(reference.length_m)


def _write_map_files(tmp_path, grid: np.ndarray) -> tuple:
    pixels = np.where(np.flipud(grid) >= 65, 0, 254).astype(np.uint8)      # image rows run top-down
    Image.fromarray(pixels).save(tmp_path / "map.pgm")
    (tmp_path / "map.yaml").write_text(yaml.safe_dump({
        "image": "map.pgm", "resolution": 0.1, "origin": [0.0, 0.0, 0.0], "negate": 0,
        "occupied_thresh": 0.65, "free_thresh": 0.196}))
    (tmp_path / "beacons.yaml").write_text(yaml.safe_dump({"beacons": [[float(x), float(y)] for x, y in BEACONS]}))
    document = yaml.safe_load((config_directory() / "brm_planner.yaml").read_text())
    section = document["brm_planner"]["ros__parameters"]
    section["roadmap"]["samples"] = SMALL["roadmap.samples"]
    section["range"] = {"max_range": SMALL["range.max_range"]}      # over config/brm_model.yaml's
    section["map_yaml"] = str(tmp_path / "map.yaml")
    section["beacons_yaml"] = str(tmp_path / "beacons.yaml")
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(document))
    return tmp_path / "map.yaml", tmp_path / "beacons.yaml", tmp_path / "params.yaml"


def test_on_map_files_the_node_gives_the_plan_of_brm_plan(start_system, tmp_path, capsys):
    map_yaml, beacons_yaml, params_file = _write_map_files(tmp_path, corridor_grid())
    assert brm_plan(["--map", str(map_yaml), "--beacons", str(beacons_yaml), "--params", str(params_file),
                     "--start", *map(str, START), "--goal", *map(str, GOAL), "--json"]) == 0
    offline = json.loads(capsys.readouterr().out)
    system = start_system(cli_args=["--ros-args", "--params-file", str(config_directory() / "brm_model.yaml"),
                                    "--params-file", str(params_file)])
    assert system.planner.get_parameter("roadmap.samples").value == SMALL["roadmap.samples"]
    system.spin_until(lambda: system.planner.state.graph is not None, BUILD_TIMEOUT, "roadmap from the files")
    path = system.call(GOAL)
    _, covariances, _ = cloud_to_covariances(system.latest("plan_covariance", path.header.stamp))
    np.testing.assert_allclose(path_to_poses(path), offline["waypoints"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(covariances, offline["covariances"], rtol=1e-9, atol=0)


def test_the_shipped_parameters_files_declare_every_parameter(start_system):
    system = start_system(cli_args=["--ros-args", "--params-file", str(config_directory() / "brm_model.yaml"),
                                    "--params-file", str(config_directory() / "brm_planner.yaml")])
    expected = load_node_parameters("brm_planner")
    for name in PLANNER_DEFAULTS:
        value = system.planner.get_parameter(name).value
        if name in expected:
            assert np.array_equal(np.asarray(value, dtype=object), np.asarray(expected[name], dtype=object)), name
    assert list(system.planner.get_parameter("beacons").value) == []


def test_latched_plan_topics_reach_a_late_subscriber_with_one_stamp(start_system):
    system = start_system()
    system.publish_world()
    path = system.call(GOAL)
    system.latest("plan_markers", path.header.stamp)                   # everything is published
    late = Probe(system.planner.context, name="brm_test_late")
    system.executor.add_node(late.node)
    try:
        system.spin_until(lambda: all(late.received.values()), DISCOVERY_TIMEOUT, "latched outputs")
        stamps = {topic: (msgs[-1].header.stamp.sec, msgs[-1].header.stamp.nanosec)
                  for topic, msgs in late.received.items() if topic != "plan_markers"}
        stamps["plan_markers"] = {(m.header.stamp.sec, m.header.stamp.nanosec)
                                  for m in late.received["plan_markers"][-1].markers}
        expected = (path.header.stamp.sec, path.header.stamp.nanosec)
        assert stamps["plan"] == stamps["plan_covariance"] == stamps["goal_belief"] == expected
        assert stamps["plan_markers"] == {expected}
        plan = late.received["plan"][-1]
        poses = path_to_poses(plan)
        np.testing.assert_array_equal(poses, path_to_poses(path))
        assert late.received["plan_covariance"][-1].width == len(poses)
        goal_mean, goal_covariance = pose_with_covariance_stamped_to_gaussian(late.received["goal_belief"][-1])
        _, covariances, _ = cloud_to_covariances(late.received["plan_covariance"][-1])
        np.testing.assert_allclose(goal_mean, poses[-1], atol=1e-12)
        np.testing.assert_allclose(goal_covariance, covariances[-1], rtol=1e-12)
        markers = late.received["plan_markers"][-1].markers
        assert markers[0].action == Marker.DELETEALL and len(markers) == 2 + 2 * len(poses)   # path + 1σ, 3σ
        # poses are stamped with the expected arrival at nominal_speed 0.5 m/s, turns at 1 rad/s
        offsets = [time_to_seconds(p.header.stamp) - time_to_seconds(plan.header.stamp) for p in plan.poses]
        np.testing.assert_allclose(offsets, arrival_times(poses, 0.5, 1.0), atol=2e-9)
    finally:
        system.executor.remove_node(late.node)
        late.node.destroy_node()


def test_goal_pose_plans_from_the_current_belief(start_system):
    system = start_system()
    system.publish_world()
    covariance = np.diag([0.03, 0.02, 0.004])
    system.probe.belief_pub.publish(belief_message([2.5, 3.0, 0.3], covariance))
    system.spin_until(lambda: system.planner.state.belief is not None, what="belief")
    system.probe.goal_pub.publish(goal_message(GOAL))
    status = system.status_with("OK")
    assert values_of(status)["trigger"] == "goal" and values_of(status)["start_covariance"] == "belief"
    path = system.latest("plan")
    poses = path_to_poses(path)
    np.testing.assert_allclose(poses[0], [2.5, 3.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(poses[-1, :2], GOAL, atol=1e-12)
    _, covariances, _ = cloud_to_covariances(system.latest("plan_covariance", path.header.stamp))
    np.testing.assert_allclose(covariances[0], covariance, rtol=1e-12)


def test_the_service_start_takes_the_covariance_of_a_nearby_belief(start_system):
    system = start_system(start_tolerance=0.5)
    system.publish_world()
    covariance = np.diag([0.05, 0.04, 0.01])
    system.probe.initialpose_pub.publish(belief_message([2.0, 3.5, 0.0], covariance))
    system.spin_until(lambda: system.planner.state.belief is not None, what="initial pose")
    for start, start_frame, expected_start, expected_covariance in (
            ([2.3, 3.7, 0.0], "map", [2.3, 3.7, 0.0], covariance),                 # within start_tolerance
            ([3.0, 3.5, 0.0], "map", [3.0, 3.5, 0.0], DEFAULT_COVARIANCE),         # farther
            ([9.0, 9.0, 0.0], "", [2.0, 3.5, 0.0], covariance)):                   # "" = from the belief
        path = system.call(GOAL, start, start_frame=start_frame)
        poses = path_to_poses(path)
        np.testing.assert_allclose(poses[0], expected_start, atol=1e-12)
        _, covariances, _ = cloud_to_covariances(system.latest("plan_covariance", path.header.stamp))
        np.testing.assert_allclose(covariances[0], expected_covariance, rtol=1e-12)


def test_a_map_update_blocking_the_corridor_reroutes_the_active_goal_and_the_next_plan(start_system):
    system = start_system()
    system.publish_world()
    system.probe.belief_pub.publish(belief_message(START, DEFAULT_COVARIANCE))
    system.spin_until(lambda: system.planner.state.belief is not None, what="belief")
    system.probe.goal_pub.publish(goal_message(GOAL))
    system.status_with("OK", trigger="goal")
    first = path_to_poses(system.latest("plan"))
    north = uses_north(first)
    received = len(system.probe.received["plan"])
    since = len(system.probe.statuses)
    blocked = corridor_grid(block_north=north, block_south=not north)
    map_msg = system.publish_world(blocked)
    # the active goal is replanned on the new roadmap without being asked
    system.status_with("OK", since, trigger="roadmap")

    def newest_plan():
        """The newest ~/plan since the map update (the node publishes only the newest of outcomes that
        follow each other closely, so the Path of that very status may have been superseded)."""
        plans = system.probe.received["plan"][received:]
        return path_to_poses(plans[-1]) if plans and plans[-1].poses else None

    system.spin_until(lambda: newest_plan() is not None and uses_north(newest_plan()) != north, DISCOVERY_TIMEOUT,
                      "a plan around the blocked side")
    rerouted = newest_plan()
    world = world_from_parameters(occupancy_grid_to_map(map_msg), BEACONS,
                                  {**load_node_parameters("brm_planner"), **SMALL})
    assert np.all(world.segments_free(rerouted[:-1, :2], rerouted[1:, :2]))
    served = path_to_poses(system.call(GOAL))
    assert uses_north(served) != north and np.all(world.segments_free(served[:-1, :2], served[1:, :2]))


def test_replan_on_belief(start_system):
    system = start_system(replan_on_belief=True, replan_min_interval=0.0)
    system.publish_world()
    system.probe.belief_pub.publish(belief_message(START, DEFAULT_COVARIANCE))
    system.probe.goal_pub.publish(goal_message(GOAL))
    system.spin_until(lambda: system.planner.outcomes["OK"] >= 1, what="first plan")
    system.status_with("OK")                     # its status is in (it may be a replan on the first belief)
    system.latest("plan")
    received, since = len(system.probe.received["plan"]), len(system.probe.statuses)
    system.probe.belief_pub.publish(belief_message([3.0, 2.0, 0.5], DEFAULT_COVARIANCE))
    # The replan this belief triggers, found by its status (on a loaded machine a roadmap or beacon update can
    # replan after it, so the last outcome need not be this one).
    system.status_with("OK", since, trigger="belief")
    # Its Path, or a newer one that superseded it (the node publishes only the newest of outcomes that follow
    # each other closely; a later replan also starts from the newest belief).
    system.spin_until(lambda: any(np.allclose(path_to_poses(msg)[0], [3.0, 2.0, 0.5])
                                  for msg in system.probe.received["plan"][received:] if msg.poses),
                      DISCOVERY_TIMEOUT, "a plan from the new belief")


# ----------------------------------------------------------------------------- failures
def test_no_map_yet(start_system):
    system = start_system()
    path = system.call(GOAL)
    # Answered at once with the reason (no wall-clock bound: the answer's code says no build or search ran).
    assert path.poses == [] and path.header.frame_id == "map"
    assert system.planner.last_outcome.code == "NO_MAP" and system.planner.last_outcome.plan is None
    status = system.status_with("NO_MAP")
    assert status.level == DiagnosticStatus.ERROR and "no map" in status.message
    since = len(system.probe.statuses)
    system.probe.goal_pub.publish(goal_message(GOAL))
    assert values_of(system.status_with("NO_MAP", since))["trigger"] == "goal"


def test_every_failure_gives_an_empty_path_and_its_reason_on_diagnostics(start_system):
    system = start_system()
    system.publish_world()
    cases = [
        ("INVALID_FRAME", dict(goal=GOAL, goal_frame="odom")),
        ("INVALID_FRAME", dict(goal=GOAL, start_frame="base_link")),
        ("START_OUTSIDE_MAP", dict(goal=GOAL, start=[-2.0, 3.5, 0.0])),
        ("START_OCCUPIED", dict(goal=GOAL, start=[10.0, 7.0, 0.0])),
        ("GOAL_OUTSIDE_MAP", dict(goal=[40.0, 3.5])),
        ("GOAL_OCCUPIED", dict(goal=[10.0, 7.0])),
        ("NO_VALID_PATH", dict(goal=POCKET)),
        ("INVALID_POSE", dict(goal=[math.nan, 3.5])),
        ("INVALID_POSE", dict(goal=GOAL, start=[2.0, math.inf, 0.0])),
        ("NO_BELIEF", dict(goal=GOAL, start_frame="")),
    ]
    for code, request in cases:
        since = len(system.probe.statuses)
        path = system.call(**request)
        # The failure itself, not a TIMEOUT of max_planning_time (the bound a wall clock used to stand for).
        assert path.poses == [] and system.planner.last_outcome.code == code, (code, system.planner.last_outcome)
        status = system.status_with(code, since)
        assert status.level == DiagnosticStatus.ERROR and code in status.message and values_of(status)["reason"]
    since = len(system.probe.statuses)
    system.probe.goal_pub.publish(goal_message(GOAL))                   # no belief yet
    assert values_of(system.status_with("NO_BELIEF", since))["trigger"] == "goal"
    result = system.planner.set_parameters([Parameter("max_planning_time", value=1e-6)])[0]
    assert result.successful
    since = len(system.probe.statuses)
    assert system.call(GOAL).poses == []
    system.status_with("TIMEOUT", since)
    assert system.planner.outcomes["OK"] == 0 and system.planner.plans_published == 0
    # the goal that could not be planned cleared the latched topics; the service failures did not
    system.spin_until(lambda: system.probe.received["plan"] and system.probe.received["plan_covariance"],
                      what="cleared ~/plan")
    assert system.planner.plans_cleared == 1
    assert all(path.poses == [] for path in system.probe.received["plan"])
    assert all(cloud.width == 0 for cloud in system.probe.received["plan_covariance"])


def test_malformed_inputs_are_rejected_and_keep_the_last_good_state(start_system):
    system = start_system()
    good = system.publish_world()
    state = system.planner.state
    system.probe.belief_pub.publish(belief_message(START, DEFAULT_COVARIANCE))
    system.spin_until(lambda: state.belief is not None, what="belief")
    generation = state.graph.generation

    short = map_to_occupancy_grid(corridor_map(), Header(frame_id="map"))
    short.data = short.data[:-7]
    flat = map_to_occupancy_grid(corridor_map(), Header(frame_id="map"))
    flat.info.resolution = 0.0
    odom = map_to_occupancy_grid(corridor_map(), Header(frame_id="map"))
    odom.header.frame_id = "odom"
    nan_beacon = beacons_to_pose_array(Header(frame_id="map"), BEACONS)
    nan_beacon.poses[1].position.x = math.nan
    nan_belief = belief_message([1.0, 1.0, 0.0], DEFAULT_COVARIANCE)
    nan_belief.pose.pose.position.y = math.nan
    indefinite = belief_message([1.0, 1.0, 0.0], DEFAULT_COVARIANCE)
    indefinite.pose.covariance[0] = -1.0
    rejected = system.planner.rejected_inputs
    publishers = system.probe
    # one at a time: the latched subscriptions keep only the latest message
    for publisher, msg, kind in ((publishers.map_pub, short, "map"), (publishers.map_pub, flat, "map"),
                                 (publishers.map_pub, odom, "map"),
                                 (publishers.beacons_pub, PoseArray(header=Header(frame_id="map")), "beacons"),
                                 (publishers.beacons_pub, nan_beacon, "beacons"),
                                 (publishers.belief_pub, nan_belief, "belief"),
                                 (publishers.initialpose_pub, indefinite, "belief")):
        count = rejected[kind]
        publisher.publish(msg)
        system.spin_until(lambda: rejected[kind] > count, what=f"malformed {kind} rejected")
    def input_statuses():
        return [s for s in system.probe.statuses if s.name == "brm_planner: inputs"]
    system.spin_until(lambda: len(input_statuses()) == 7, what="7 input warnings on /diagnostics")
    messages = [s.message for s in input_statuses()]
    for fragment in ("data: length", "info.resolution", "INVALID_FRAME", "empty", "poses[1].position.x",
                     "must be finite", "positive semi-definite"):
        assert any(fragment in message for message in messages), fragment
    assert all(s.level == DiagnosticStatus.WARN for s in input_statuses())
    assert state.graph.generation == generation and state.keeper.status().idle
    assert np.array_equal(state.occupancy_map.data, occupancy_grid_to_map(good).data)
    np.testing.assert_array_equal(state.beacons, BEACONS)
    np.testing.assert_array_equal(state.belief.mean, START)
    assert len(system.call(GOAL).poses) >= 2


def test_run_time_parameters(start_system):
    system = start_system()
    system.publish_world()
    planner = system.planner
    for parameter, fragment in ((Parameter("search.method", value="astar"), "search.method"),
                                (Parameter("nominal_speed", value=-1.0), "nominal_speed"),
                                (Parameter("frame_id", value="odom"), "read-only"),
                                (Parameter("roadmap.samples", value="many"), "type")):
        result = planner.set_parameters([parameter])[0]
        assert not result.successful and fragment in result.reason, (parameter.name, result.reason)
    assert planner.get_parameter("search.method").value == "brm"
    assert planner.set_parameters([Parameter("search.method", value="shortest")])[0].successful
    since = len(system.probe.statuses)
    assert len(system.call(GOAL).poses) >= 2
    assert values_of(system.status_with("OK", since))["method"] == "shortest"
    generation = planner.state.graph.generation
    assert planner.set_parameters([Parameter("range.max_range", value=7.0)])[0].successful
    system.spin_until(lambda: planner.state.graph.generation > generation and planner.state.keeper.status().idle,
                      BUILD_TIMEOUT, "rebuilt roadmap")
    assert planner.state.graph.inputs.model["range.max_range"] == 7.0
    assert len(system.call(GOAL).poses) >= 2


# ----------------------------------------------------------------------------- one map, one plan (#25)
def _cloud_covariances(cloud: PointCloud2) -> np.ndarray:
    """The cloud's covariances (N, 3, 3), read here by field name (not by the adapter under test)."""
    fields = {f.name: f for f in cloud.fields}
    assert all(fields[name].datatype == 8 for name in ("cov_xx", "cov_xy", "cov_xyaw", "cov_yy", "cov_yyaw",
                                                        "cov_yawyaw"))          # FLOAT64
    raw = bytes(cloud.data)
    order = ">" if cloud.is_bigendian else "<"
    out = np.empty((cloud.width, 3, 3))
    for name, (i, j) in (("cov_xx", (0, 0)), ("cov_xy", (0, 1)), ("cov_xyaw", (0, 2)), ("cov_yy", (1, 1)),
                         ("cov_yyaw", (1, 2)), ("cov_yawyaw", (2, 2))):
        values = [np.frombuffer(raw, f"{order}f8", count=1, offset=k * cloud.point_step + fields[name].offset)[0]
                  for k in range(cloud.width)]
        out[:, i, j] = out[:, j, i] = values
    return out


def _map_server_message(map_yaml) -> OccupancyGrid:
    """What map_server publishes for a YAML: the cells, float32 resolution, tf2's yaw quaternion."""
    from brm_ros.planning.world.occupancy_map import load_map_yaml

    document = yaml.safe_load(open(map_yaml))
    cells = load_map_yaml(map_yaml).data
    x, y, yaw = (float(v) for v in document["origin"])
    msg = OccupancyGrid(header=Header(frame_id="map"))
    msg.info.resolution = float(np.float32(document["resolution"]))
    msg.info.width, msg.info.height = cells.shape[1], cells.shape[0]
    msg.info.origin = Pose(position=Point(x=x, y=y, z=0.0),
                           orientation=Quaternion(x=0.0, y=0.0, z=math.sin(yaw * 0.5), w=math.cos(yaw * 0.5)))
    msg.data = cells.reshape(-1).tolist()
    return msg


def _generated_map_files(tmp_path):
    """A generated map (rooms, doors just wider than the robot, rotated origin) as map_server files."""
    from brm_ros.scenarios.narrow_passages import rooms_and_doors

    grid, beacons = rooms_and_doors(5, rotated=True)
    pixels = np.where(np.flipud(grid.data) >= 65, 0, 254).astype(np.uint8)
    Image.fromarray(pixels).save(tmp_path / "rooms.pgm")
    (tmp_path / "rooms.yaml").write_text(yaml.safe_dump({
        "image": "rooms.pgm", "resolution": 0.05, "origin": list(grid.origin), "negate": 0,
        "occupied_thresh": 0.65, "free_thresh": 0.196}))
    (tmp_path / "rooms_beacons.yaml").write_text(yaml.safe_dump(
        {"beacons": [[float(x), float(y)] for x, y in beacons]}))
    start, goal = grid.cell_to_world(np.array([[12, 12], [grid.height - 14, grid.width - 14]]))
    return tmp_path / "rooms.yaml", tmp_path / "rooms_beacons.yaml", (*start, 0.4), tuple(goal)


@pytest.mark.parametrize("which", ["office", "generated"])
def test_a_map_and_beacons_on_topics_give_the_plan_of_brm_plan_on_the_files(start_system, tmp_path, capsys, which):
    """The node fed as Nav2 feeds it (/map from map_server, /beacons) plans what brm-plan plans on the files."""
    from brm_ros.planning.world.beacons import load_beacons_yaml

    if which == "office":
        map_yaml, beacons_yaml = config_directory() / "maps" / "office.yaml", \
            config_directory() / "maps" / "office_beacons.yaml"
        start, goal = (3.0, 12.0, 0.0), (37.0, 12.0)
    else:
        map_yaml, beacons_yaml, start, goal = _generated_map_files(tmp_path)
    assert brm_plan(["--map", str(map_yaml), "--beacons", str(beacons_yaml), "--start", *map(str, start),
                     "--goal", *map(str, goal), "--json"]) == 0
    offline = json.loads(capsys.readouterr().out)
    system = start_system(cli_args=["--ros-args", "--params-file", str(config_directory() / "brm_model.yaml"),
                                    "--params-file", str(config_directory() / "brm_planner.yaml")])
    msg = _map_server_message(map_yaml)
    _, beacons = load_beacons_yaml(beacons_yaml)
    system.publish_map(msg, beacons, lambda graph: graph.inputs.occupancy_map.data.size == len(msg.data)
                       and len(graph.inputs.beacons) == len(beacons))
    path = system.call(goal, start)
    poses = path_to_poses(path)
    np.testing.assert_allclose(poses, offline["waypoints"], rtol=0, atol=1e-9)
    covariances = _cloud_covariances(system.latest("plan_covariance", path.header.stamp))
    want = np.asarray(offline["covariances"])
    scale = np.abs(want).max(axis=(1, 2), keepdims=True)
    assert covariances.shape == want.shape and np.all(np.abs(covariances - want) <= 1e-9 * scale)
