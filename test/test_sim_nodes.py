"""In-process ROS test: brm_sim follows a hand-made Path on the office map, brm_localizer tracks it.

The simulator runs in step mode (no timers): the test advances it one control
period at a time and spins the executor until the localizer has consumed
everything published, so the run is deterministic. The belief is checked
against the ground truth the simulator publishes: each coordinate within
3σ of its own variance.
"""
import math

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from geometry_msgs.msg import PoseArray, PoseWithCovarianceStamped
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Range
from std_msgs.msg import Header

from brm_ros.core.motion_model import wrap_angle
from brm_ros.nodes.localizer_node import LocalizerNode, beacon_index_from_frame
from brm_ros.nodes.sim_node import SimNode
from brm_ros.planning.world.beacons import load_beacons_yaml
from brm_ros.planning.world.occupancy_map import load_map_yaml
from brm_ros.sim.settings import config_directory
from msg_adapters import (gaussian_to_pose_with_covariance_stamped, pose_to_xytheta,
                          pose_with_covariance_stamped_to_gaussian, poses_to_path, time_to_seconds)
import ros_helpers

ROUTE = np.array([[3.0, 12.0, 0.0], [3.0, 22.4, 0.0], [12.0, 22.4, 0.0]])
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
DEEP = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
DISCOVERY_TIMEOUT = 15.0


class Probe:
    """A helper node that records what the simulator and the localizer publish."""

    def __init__(self, context):
        self.node = rclpy.create_node("brm_test_probe", context=context)
        self.truth, self.odometry, self.ranges, self.beliefs, self.clock = {}, [], [], [], []
        self.beacons = self.grid = None
        node = self.node
        node.create_subscription(Odometry, "/ground_truth", lambda m: self.truth.__setitem__(
            time_to_seconds(m.header.stamp), pose_to_xytheta(m.pose.pose)), DEEP)
        node.create_subscription(Odometry, "/odom", self.odometry.append, DEEP)
        node.create_subscription(Range, "/uwb/range", self.ranges.append, DEEP)
        node.create_subscription(PoseWithCovarianceStamped, "belief", self.beliefs.append, DEEP)
        node.create_subscription(Clock, "/clock", self.clock.append, DEEP)
        node.create_subscription(PoseArray, "/beacons", lambda m: setattr(self, "beacons", m), LATCHED)
        node.create_subscription(OccupancyGrid, "/map", lambda m: setattr(self, "grid", m), LATCHED)
        self.plan_pub = node.create_publisher(Path, "/brm_planner/plan", LATCHED)
        self.initialpose_pub = node.create_publisher(PoseWithCovarianceStamped, "/initialpose", 10)
        self.range_pub = node.create_publisher(Range, "/uwb/range", 10)
        self.odom_pub = node.create_publisher(Odometry, "/odom", 10)


@pytest.fixture
def system(ros_context):
    sim = SimNode(context=ros_context, parameter_overrides=[
        Parameter("step_mode", value=True), Parameter("seed", value=5)])
    localizer = LocalizerNode(context=ros_context)
    probe = Probe(ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    for node in (sim, localizer, probe.node):
        executor.add_node(node)
    yield sim, localizer, probe, executor
    executor.shutdown()
    for node in (sim, localizer, probe.node):
        node.destroy_node()


def spin_until(executor, condition, timeout=DISCOVERY_TIMEOUT):
    ros_helpers.spin_until(executor, condition, timeout, "condition", period_s=0.01)


def connect(sim, localizer, probe, executor):
    """Wait for discovery, the latched world and the plan."""
    probe.plan_pub.publish(poses_to_path(Header(frame_id="map"), ROUTE))
    spin_until(executor, lambda: (
        sim.simulation.follower.has_path and localizer.fusion.beacons is not None
        and probe.beacons is not None and probe.grid is not None
        and sim._odom_pub.get_subscription_count() >= 2 and sim._range_pub.get_subscription_count() >= 2
        and sim._truth_pub.get_subscription_count() >= 1 and probe.initialpose_pub.get_subscription_count() >= 1
        and localizer._belief_pub.get_subscription_count() >= 1))
    # The probe's belief subscription is volatile: it counts beliefs published from now on.
    probe.beliefs_before = localizer.beliefs_published - len(probe.beliefs)


def step_and_settle(sim, localizer, probe, executor):
    result = sim.step()
    spin_until(executor, lambda: (
        localizer.fusion.counters.odometry == sim.odometry_published
        and localizer.fusion.counters.ranges_processed + localizer.discarded_ranges
        + localizer.fusion.pending >= sim.ranges_published
        and localizer.fusion.pending == 0
        and len(probe.truth) >= sim.odometry_published
        and len(probe.odometry) >= sim.odometry_published
        and len(probe.clock) > 0 and time_to_seconds(probe.clock[-1].clock) >= result.time - 1e-6
        and len(probe.beliefs) == localizer.beliefs_published - probe.beliefs_before))
    return result


def test_belief_follows_ground_truth_while_the_sim_follows_a_path(system):
    sim, localizer, probe, executor = system
    connect(sim, localizer, probe, executor)
    # The latched world is the configured one.
    _, beacons = load_beacons_yaml(config_directory() / "maps" / "office_beacons.yaml")
    assert len(probe.beacons.poses) == beacons.shape[0]
    office = load_map_yaml(config_directory() / "maps" / "office.yaml")
    assert (probe.grid.info.width, probe.grid.info.height) == (office.width, office.height)
    assert bytes(probe.grid.data) == office.data.tobytes()
    violations = checked = 0
    for _ in range(900):
        result = step_and_settle(sim, localizer, probe, executor)
        mean, covariance = pose_with_covariance_stamped_to_gaussian(probe.beliefs[-1])
        truth = probe.truth[time_to_seconds(probe.beliefs[-1].header.stamp)]
        error = truth - mean
        error[2] = wrap_angle(error[2])
        violations += int(np.any(np.abs(error) > 3 * np.sqrt(np.diag(covariance))))
        checked += 1
        if result.arrived:
            break
    assert result.arrived, "the simulator did not reach the end of the path"
    assert np.hypot(*(result.true_pose[:2] - ROUTE[-1, :2])) < sim.settings.follower.waypoint_tolerance + 1e-9
    # Each coordinate within 3σ: 0.27 % of checks may fail for a consistent filter; allow 2 %.
    assert violations <= 0.02 * checked, (violations, checked)
    assert not np.any(np.abs(error) > 3 * np.sqrt(np.diag(covariance))), "final belief outside 3σ"
    # What was published: one odometry per step (+ the start), ranges with the right frames and limits.
    assert len(probe.odometry) == sim.odometry_published == result.index + 1
    assert len(probe.ranges) == sim.ranges_published > 0
    assert all(beacon_index_from_frame(r.header.frame_id, "uwb_") is not None for r in probe.ranges)
    assert all(r.min_range <= r.range <= r.max_range and r.radiation_type == Range.ULTRASOUND for r in probe.ranges)
    assert localizer.fusion.counters.ranges_applied > 0.9 * sim.ranges_published
    assert time_to_seconds(probe.clock[-1].clock) == pytest.approx(result.index * 0.1)
    # Odometry covariance uses the 6x6 layout, yaw at index 35, and grew.
    last = probe.odometry[-1].pose.covariance
    assert last[35] > 0 and last[0] > 0 and last[14] == 0
    # The belief message carries the localizer's state.
    np.testing.assert_allclose(mean, localizer.localizer.mean, atol=1e-12)


def test_nodes_survive_bad_input_and_initialpose_resets(system):
    sim, localizer, probe, executor = system
    connect(sim, localizer, probe, executor)
    for _ in range(5):
        step_and_settle(sim, localizer, probe, executor)
    # A broken plan is ignored: the simulator keeps its path.
    bad_path = poses_to_path(Header(frame_id="map"), ROUTE)
    bad_path.poses[1].pose.orientation.w = 0.0
    bad_path.poses[1].pose.orientation.z = 0.0
    probe.plan_pub.publish(bad_path)
    # Ranges with a foreign frame, an unknown beacon, a non-finite value.
    stamp = probe.odometry[-1].header.stamp
    for frame, value in (("lidar", 3.0), ("uwb_99", 3.0), ("uwb_0", math.nan)):
        probe.range_pub.publish(Range(header=Header(stamp=stamp, frame_id=frame), range=value,
                                      min_range=0.0, max_range=20.0))
    # Odometry with a degenerate quaternion.
    broken = Odometry(header=Header(stamp=stamp, frame_id="odom"))
    broken.pose.pose.orientation.w = 0.0
    probe.odom_pub.publish(broken)
    ignored_before = localizer.discarded_ranges + localizer.fusion.counters.ranges_ignored
    spin_until(executor, lambda: localizer.discarded_ranges + localizer.fusion.counters.ranges_ignored
               >= ignored_before + 3)
    assert sim.simulation.follower.has_path and sim.simulation.follower.next_index >= 1
    # A reset in the wrong frame is ignored, a good one replaces the belief.
    reset = gaussian_to_pose_with_covariance_stamped(Header(stamp=stamp, frame_id="odom"),
                                                     np.array([9.0, 9.0, 0.0]), np.eye(3) * 0.2)
    probe.initialpose_pub.publish(reset)
    reset.header.frame_id = "map"
    probe.initialpose_pub.publish(reset)
    spin_until(executor, lambda: np.allclose(localizer.localizer.mean, [9.0, 9.0, 0.0]))
    np.testing.assert_allclose(localizer.localizer.covariance, np.eye(3) * 0.2)
    # Both nodes keep working.
    before = len(probe.beliefs)
    step_and_settle(sim, localizer, probe, executor)
    assert len(probe.beliefs) > before


@pytest.fixture
def params_file_context():
    context = Context()
    rclpy.init(context=context, args=[
        "--ros-args", "--params-file", str(config_directory() / "brm_model.yaml"),
        "--params-file", str(config_directory() / "brm_sim.yaml"),
        "--params-file", str(config_directory() / "brm_localizer.yaml"),
        "-p", "brm_sim:step_mode:=true"])
    yield context
    rclpy.shutdown(context=context)


def test_shipped_params_files_load_through_ros(params_file_context):
    from brm_ros.nodes.schemas import load_node_parameters
    from brm_ros.localization.settings import localizer_settings_from
    from brm_ros.sim.settings import sim_settings_from
    sim = SimNode(context=params_file_context)
    localizer = LocalizerNode(context=params_file_context)
    try:
        expected_sim = sim_settings_from({**load_node_parameters("brm_sim"), "step_mode": True})
        expected_localizer = localizer_settings_from(load_node_parameters("brm_localizer"))
        for got, expected in ((sim.settings, expected_sim), (localizer.settings, expected_localizer)):
            for field in type(got).__dataclass_fields__:
                assert np.array_equal(np.asarray(getattr(got, field), dtype=object),
                                      np.asarray(getattr(expected, field), dtype=object)), field
    finally:
        sim.destroy_node()
        localizer.destroy_node()


def test_timer_mode_steps_on_its_own_and_publishes_the_clock(ros_context):
    sim = SimNode(context=ros_context, parameter_overrides=[Parameter("real_time_factor", value=20.0),
                                                            Parameter("map_yaml", value="")])
    probe = rclpy.create_node("brm_test_clock", context=ros_context)
    clocks = []
    probe.create_subscription(Clock, "/clock", clocks.append, DEEP)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(sim)
    executor.add_node(probe)
    try:
        spin_until(executor, lambda: sim.simulation.index >= 20 and clocks)
        spin_until(executor, lambda: time_to_seconds(clocks[-1].clock) >= 1.0)
        assert sim.world.grid is None                   # no map: open space
    finally:
        executor.shutdown()
        sim.destroy_node()
        probe.destroy_node()


@pytest.mark.parametrize("main, argument", [
    ("brm_ros.nodes.sim_node", "control_rate:=0.0"),
    ("brm_ros.nodes.localizer_node", "gate:=-1.0"),
])
def test_main_reports_bad_parameters_and_exits_nonzero(main, argument, capsys):
    import importlib
    module = importlib.import_module(main)
    assert module.main(["prog", "--ros-args", "-p", argument]) == 1
    assert argument.split(":=")[0] in capsys.readouterr().err


def test_a_beacon_that_dies_shows_on_diagnostics_after_the_timeout():
    """brm_sim with faults.dropout_beacon: the localizer's /diagnostics names the beacon beacon_timeout after."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from brm_ros.nodes.schemas import load_node_parameters
    from brm_ros.sim.settings import sim_settings_from
    from brm_ros.sim.world import build_simulation, load_world

    seed, death, timeout = 5, 2.0, 5.0
    # Independently of the nodes: the beacon the fault-free run (same seed) hears most between 2 and 10 s.
    settings = sim_settings_from({**load_node_parameters("brm_sim"), "seed": seed})
    simulation = build_simulation(settings, load_world(settings))
    simulation.set_path(ROUTE)
    heard = {}
    for _ in range(100):
        step = simulation.step()
        if step.ranges is not None and step.time > death:
            for index in step.ranges.beacon_indices:
                heard[int(index)] = heard.get(int(index), 0) + 1
    victim = max(heard, key=heard.get)
    assert heard[victim] >= 15                                      # heard all along before it dies

    context = Context()
    rclpy.init(context=context)
    try:
        sim = SimNode(context=context, parameter_overrides=[
            Parameter("step_mode", value=True), Parameter("seed", value=seed),
            Parameter("faults.dropout_beacon", value=victim), Parameter("faults.dropout_time", value=death)])
        localizer = LocalizerNode(context=context, parameter_overrides=[
            Parameter("beacon_timeout", value=timeout)])
        probe = Probe(context)
        statuses = []
        probe.node.create_subscription(DiagnosticArray, "/diagnostics",
                                       lambda m: statuses.extend((time_to_seconds(m.header.stamp), s)
                                                                 for s in m.status), DEEP)
        executor = SingleThreadedExecutor(context=context)
        for node in (sim, localizer, probe.node):
            executor.add_node(node)
        connect(sim, localizer, probe, executor)
        spin_until(executor, lambda: localizer._wall_count is not None)     # the map arrived: walls known
        for _ in range(100):
            step_and_settle(sim, localizer, probe, executor)
        spin_until(executor, lambda: statuses and statuses[-1][0] >= 9.0)
        mine = [(t, s) for t, s in statuses if s.name == "brm_localizer: beacons"]
        silent = [(t, {kv.key: kv.value for kv in s.values}["silent"], s.level) for t, s in mine]
        last_heard = max(time_to_seconds(r.header.stamp) for r in probe.ranges if r.header.frame_id == f"uwb_{victim}")
        assert last_heard < death
        named = [t for t, ids, _ in silent if str(victim) in ids.split(", ")]
        # Named from the first report (one per second of odometry time) after last_heard + timeout on.
        assert named and last_heard + timeout < min(named) <= last_heard + timeout + 1.0 + 1e-6, silent
        assert all(level == DiagnosticStatus.WARN for t, ids, level in silent if ids)
        assert any(level == DiagnosticStatus.OK for t, ids, level in silent if t < min(named))
        executor.shutdown()
        for node in (sim, localizer, probe.node):
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
