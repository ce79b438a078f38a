"""A dead beacon end to end in ROS (issue #20): brm_sim, brm_localizer and brm_planner in one process.

The simulator (step mode, office map) starts the robot at (30, 19), where
beacon 8 is the only one in sight, and kills beacon 8 from the start
(``faults.dropout_beacon``). Then, as an operator (or a watchdog) would:

1. the planner plans a goal from the localizer's belief on the nine beacons
   the simulator announces on ``/beacons``;
2. the localizer's ``/diagnostics`` names beacon 8 silent once it has not
   answered for ``beacon_timeout`` of odometry time;
3. the test republishes ``/beacons`` without it (beacon 8 is the last one, so
   the others keep their indices, which name their ``/uwb/range`` frames);
4. the planner rebuilds its roadmap for eight beacons and replans the active
   goal unasked (trigger ``roadmap``); that plan is the offline planner's on
   the same map with the eight beacons, from the same start belief, and the
   localizer stops reporting a silent beacon.

Executors only, no sleeps; discovery and builds wait with generous timeouts.
"""
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseArray, PoseStamped
from nav_msgs.msg import OccupancyGrid
from std_msgs.msg import Header

from brm_ros.nodes.schemas import load_node_parameters
from brm_ros.nodes.executors import PromptMultiThreadedExecutor
from brm_ros.nodes.localizer_node import LocalizerNode
from brm_ros.nodes.planner.node import PlannerNode
from brm_ros.nodes.sim_node import SimNode
from brm_ros.planning.planner import BeliefPlanner, world_from_parameters
from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams
from msg_adapters import beacons_to_pose_array, occupancy_grid_to_map, pose_array_to_beacons, time_to_seconds
import ros_helpers

START = [30.0, 19.0, 0.0]
GOAL = (37.0, 12.0)
DEAD = 8
BEACON_TIMEOUT = 2.0
DISCOVERY_TIMEOUT = 20.0
BUILD_TIMEOUT = 180.0
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
DEEP = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def silent_of(status: DiagnosticStatus) -> list:
    text = {kv.key: kv.value for kv in status.values}.get("silent", "")
    return [int(i) for i in text.split(", ") if i]


@pytest.fixture
def system(ros_context):
    sim = SimNode(context=ros_context, parameter_overrides=[
        Parameter("step_mode", value=True), Parameter("seed", value=3), Parameter("initial_pose", value=START),
        Parameter("faults.dropout_beacon", value=DEAD), Parameter("faults.dropout_time", value=0.0)])
    localizer = LocalizerNode(context=ros_context, parameter_overrides=[
        Parameter("initial_pose", value=START), Parameter("beacon_timeout", value=BEACON_TIMEOUT)])
    planner = PlannerNode(context=ros_context)
    probe = rclpy_node(ros_context)
    executor = PromptMultiThreadedExecutor(num_threads=4, context=ros_context)
    nodes = (sim, localizer, planner, probe.node)
    for node in nodes:
        executor.add_node(node)
    yield sim, localizer, planner, probe, executor
    for node in nodes:
        executor.remove_node(node)
    executor.shutdown()
    for node in nodes:
        node.destroy_node()


class Probe:
    def __init__(self, node):
        self.node = node
        self.grid = self.sim_beacons = None
        self.beacon_reports = []
        node.create_subscription(OccupancyGrid, "/map", lambda m: setattr(self, "grid", m), LATCHED)
        node.create_subscription(PoseArray, "/beacons", self._on_beacons, LATCHED)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, DEEP)
        self.goal_pub = node.create_publisher(PoseStamped, "/goal_pose", 10)
        self.beacons_pub = node.create_publisher(PoseArray, "/beacons", LATCHED)

    def _on_beacons(self, msg):
        if self.sim_beacons is None:
            self.sim_beacons = pose_array_to_beacons(msg)

    def _on_diagnostics(self, msg):
        self.beacon_reports.extend((time_to_seconds(msg.header.stamp), s) for s in msg.status
                                   if s.name == "brm_localizer: beacons")


def rclpy_node(context):
    import rclpy
    return Probe(rclpy.create_node("brm_test_dead_beacon_probe", context=context))


def spin_until(executor, condition, timeout=DISCOVERY_TIMEOUT, what="condition"):
    ros_helpers.spin_until(executor, condition, timeout, what, period_s=0.01)


def step_settled(sim, localizer, executor):
    """One control period, then spin until the localizer has taken every odometry and range message of it."""
    sim.step()
    spin_until(executor, lambda: (localizer.fusion.counters.odometry == sim.odometry_published
                                  and localizer.fusion.counters.ranges_processed + localizer.discarded_ranges
                                  + localizer.fusion.pending >= sim.ranges_published
                                  and localizer.fusion.pending == 0), what="localizer caught up")


def offline_plan(grid_msg, beacons, start_pose, start_covariance):
    params = load_node_parameters("brm_planner")
    world = world_from_parameters(occupancy_grid_to_map(grid_msg), beacons, params)
    planner = BeliefPlanner.build(world, RoadmapParams.from_parameters(params))
    return planner.plan(start_pose, GOAL, start_covariance)


def test_a_dead_beacon_is_diagnosed_and_a_republished_beacon_list_replans_the_goal(system):
    sim, localizer, planner, probe, executor = system
    spin_until(executor, lambda: (probe.grid is not None and probe.sim_beacons is not None
                                  and localizer._wall_count is not None
                                  and probe.goal_pub.get_subscription_count() >= 1
                                  and probe.beacons_pub.get_subscription_count() >= 2
                                  and sim._odom_pub.get_subscription_count() >= 1), what="discovery")
    assert len(probe.sim_beacons) == DEAD + 1
    spin_until(executor, lambda: planner.state.graph is not None and planner.state.keeper.status().idle
               and planner.state.belief is not None, BUILD_TIMEOUT, "roadmap on the nine beacons")
    probe.goal_pub.publish(PoseStamped(header=Header(frame_id="map"), pose=goal_pose()))
    spin_until(executor, lambda: planner.last_outcome is not None and planner.last_outcome.ok, what="first plan")
    spin_until(executor, lambda: sim.simulation.follower.has_path, what="the simulator follows the plan")

    # Beacon 8 never answers: named silent after the timeout (reports once per second of odometry time).
    for _ in range(int(10 * (BEACON_TIMEOUT + 3.0))):
        step_settled(sim, localizer, executor)
        if any(DEAD in silent_of(s) for _, s in probe.beacon_reports):
            break
    named = [(t, s) for t, s in probe.beacon_reports if DEAD in silent_of(s)]
    assert named, [(t, silent_of(s)) for t, s in probe.beacon_reports]
    assert named[0][1].level == DiagnosticStatus.WARN and named[0][0] >= BEACON_TIMEOUT

    # The operator drops it from /beacons; the planner replans the active goal on its own.
    alive = probe.sim_beacons[:DEAD]
    nine = planner.last_outcome
    reports_before = len(probe.beacon_reports)
    probe.beacons_pub.publish(beacons_to_pose_array(Header(frame_id="map"), alive))
    def replanned_on_eight():
        graph, outcome = planner.state.graph, planner.last_outcome
        return (graph is not None and len(graph.inputs.beacons) == DEAD and outcome.trigger == "roadmap"
                and outcome.generation == graph.generation)
    spin_until(executor, replanned_on_eight, BUILD_TIMEOUT, "replan on eight beacons")
    replanned = planner.last_outcome
    assert replanned.ok
    want = offline_plan(probe.grid, alive, replanned.start_pose, replanned.start_covariance)
    np.testing.assert_allclose(replanned.plan.waypoints, want.waypoints, atol=1e-9)
    np.testing.assert_allclose(replanned.plan.goal_covariance, want.goal_covariance, rtol=1e-9, atol=1e-12)
    # Not the plan on nine beacons again: beacon 8 is the start's only one, its loss shows in the prediction.
    print(f"nine beacons: {nine.plan.length_m:.2f} m, goal trace {np.trace(nine.plan.goal_covariance):.4f}; "
          f"eight: {replanned.plan.length_m:.2f} m, goal trace {np.trace(replanned.plan.goal_covariance):.4f}")
    assert np.trace(replanned.plan.goal_covariance) > np.trace(nine.plan.goal_covariance)

    # The localizer took the new table too: beacon 8 is no longer expected, nobody is silent.
    spin_until(executor, lambda: len(localizer.fusion.beacons) == DEAD, what="localizer beacon table")
    for _ in range(15):
        step_settled(sim, localizer, executor)
    later = probe.beacon_reports[reports_before:]
    assert later and not silent_of(later[-1][1]) and later[-1][1].level == DiagnosticStatus.OK


def goal_pose():
    from geometry_msgs.msg import Point, Pose, Quaternion
    return Pose(position=Point(x=GOAL[0], y=GOAL[1], z=0.0), orientation=Quaternion(w=1.0))
