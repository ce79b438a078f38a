"""brm_planner answers first and publishes after: companions with the answer's stamp, markers on demand."""
import numpy as np
import rclpy
from rclpy.parameter import Parameter

from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Path
from sensor_msgs.msg import PointCloud2
from visualization_msgs.msg import Marker, MarkerArray

from brm_ros.nodes.executors import PromptMultiThreadedExecutor
from brm_ros.nodes.planner.node import LATCHED_QOS, MARKER_CATCH_UP_S, PlannerNode
from msg_adapters import path_to_poses

from test_planner_state import GOAL, SMALL
from test_planner_node import (DISCOVERY_TIMEOUT, Probe, System, belief_message, goal_message, stop, values_of,
                               DEFAULT_COVARIANCE)


def stamp_of(msg) -> tuple:
    header = msg.markers[0].header if isinstance(msg, MarkerArray) else msg.header
    return header.stamp.sec, header.stamp.nanosec


def start_without_marker_subscriber(context, **parameters) -> System:
    """The planner and a probe subscribed to ~/plan and ~/plan_covariance only (nobody wants markers)."""
    planner = PlannerNode(context=context, parameter_overrides=[Parameter(name, value=value)
                                                                for name, value in {**SMALL, **parameters}.items()])
    probe = Probe(context, outputs=False)
    for topic, kind in (("plan", Path), ("plan_covariance", PointCloud2)):
        probe.node.create_subscription(kind, f"/brm_planner/{topic}", probe.received[topic].append, LATCHED_QOS)
    executor = PromptMultiThreadedExecutor(num_threads=4, context=context)
    executor.add_node(planner)
    executor.add_node(probe.node)
    system = System(planner, probe, executor)
    system.spin_until(lambda: (probe.client.service_is_ready()
                               and planner._diagnostics_pub.get_subscription_count() >= 1
                               and planner._plan_pub.get_subscription_count() >= 1
                               and planner._covariance_pub.get_subscription_count() >= 1
                               and probe.map_pub.get_subscription_count() >= 1
                               and probe.beacons_pub.get_subscription_count() >= 1
                               and probe.goal_pub.get_subscription_count() >= 1
                               and probe.belief_pub.get_subscription_count() >= 1), what="discovery")
    return system


def test_markers_wait_for_a_subscriber_and_reach_a_late_one(ros_context):  # noqa: F811
    system = start_without_marker_subscriber(ros_context)
    late = None
    try:
        system.publish_world()
        since = len(system.probe.statuses)
        path = system.call(GOAL)
        assert len(path.poses) >= 2
        status = system.status_with("OK", since, trigger="service")
        assert status.level == DiagnosticStatus.OK
        cloud = system.latest("plan_covariance", path.header.stamp)
        assert cloud.width == len(path.poses)
        assert system.latest("plan", path.header.stamp).poses == path.poses
        assert system.planner._markers_pub.get_subscription_count() == 0
        assert system.planner._stale_markers is not None          # skipped, kept for a subscriber
        late = rclpy.create_node("brm_test_markers", context=ros_context)
        markers: list = []
        late.create_subscription(MarkerArray, "/brm_planner/plan_markers", markers.append, LATCHED_QOS)
        system.executor.add_node(late)
        # discovery, then at most one catch-up period
        system.spin_until(lambda: markers and stamp_of(markers[-1]) == stamp_of(path),
                          DISCOVERY_TIMEOUT + 2 * MARKER_CATCH_UP_S, "markers for the late subscriber")
        assert markers[-1].markers[0].action == Marker.DELETEALL
        assert len(markers[-1].markers) == 2 + 2 * len(path.poses)
        assert {(m.header.stamp.sec, m.header.stamp.nanosec) for m in markers[-1].markers} == {stamp_of(path)}
        assert system.planner._stale_markers is None
        # with a subscriber, the next plan's markers come with it
        since = len(system.probe.statuses)
        again = system.call(GOAL, start=[3.0, 3.5, 0.5])
        system.status_with("OK", since, trigger="service")
        system.spin_until(lambda: stamp_of(markers[-1]) == stamp_of(again), DISCOVERY_TIMEOUT, "markers")
    finally:
        if late is not None:
            system.executor.remove_node(late)
            late.destroy_node()
        stop(system.executor, (system.planner, system.probe.node))


def test_replans_publish_the_path_then_companions_and_one_status_each(ros_context):  # noqa: F811
    system = start_without_marker_subscriber(ros_context, replan_on_belief=True, replan_min_interval=0.0)
    try:
        system.publish_world()
        system.probe.belief_pub.publish(belief_message([2.0, 3.5, 0.0], DEFAULT_COVARIANCE))
        system.spin_until(lambda: system.planner.state.belief is not None, what="belief")
        since = len(system.probe.statuses)
        system.probe.goal_pub.publish(goal_message(GOAL))
        status = system.status_with("OK", since, trigger="goal")
        stamps = {stamp_of(p) for p in system.probe.received["plan"] if p.poses}
        system.spin_until(lambda: any(stamp_of(c) in stamps for c in system.probe.received["plan_covariance"]),
                          what="cloud with the plan's stamp")
        plans = [p for p in system.probe.received["plan"] if p.poses]
        assert plans and np.allclose(path_to_poses(plans[-1])[0], [2.0, 3.5, 0.0])
        assert int(values_of(status)["waypoints"]) == len(plans[-1].poses)
        beliefs = [[2.5, 3.4, 0.1], [3.0, 3.6, 0.2], [3.5, 3.5, 0.0]]
        for mean in beliefs:
            system.probe.belief_pub.publish(belief_message(mean, DEFAULT_COVARIANCE))
            system.spin_until(lambda m=mean: any(p.poses and np.allclose(path_to_poses(p)[0], m)
                                                 for p in system.probe.received["plan"]), what="replanned ~/plan")
        outcomes = sum(system.planner.outcomes.values())

        def statuses():
            return [s for s in system.probe.statuses if s.name == "brm_planner: plan"]
        system.spin_until(lambda: len(statuses()) >= outcomes, what="one status per outcome")
        assert system.planner.plans_published >= 1 + len(beliefs)
    finally:
        stop(system.executor, (system.planner, system.probe.node))
