"""``brm_localizer``: EKF belief from odometry increments and UWB ranges.

Thin ROS wrapper around :class:`brm_ros.localization.fusion.StreamFusion` and
:class:`brm_ros.localization.ekf_localizer.EkfLocalizer`.

Subscribes (names from ``config/brm_localizer.yaml``):

* ``/odom`` ``nav_msgs/Odometry``: consecutive poses give the increments
  (D, C, T); the message's covariance is not used (the motion law is).
* ``/uwb/range`` ``sensor_msgs/Range``: ``header.frame_id = uwb_<beacon index>``;
  readings outside a message's [min_range, max_range] (when max > min) or
  non-finite ones are discarded, as the message definition asks.
* ``/beacons`` ``geometry_msgs/PoseArray`` (transient local): pose i = beacon i.
* ``/initialpose`` ``geometry_msgs/PoseWithCovarianceStamped``: resets the belief.
* ``/map`` ``nav_msgs/OccupancyGrid`` (transient local): walls for the
  NLOS-aware update (``nlos_aware``) and for which beacons should be heard.

Publishes ``belief`` ``geometry_msgs/PoseWithCovarianceStamped`` (reliable,
transient local, depth 1) after every change of the belief (and once at
start), stamped with the latest odometry (or reset) time; and, once per
second of odometry time, ``/diagnostics`` with the beacon health
(:mod:`brm_ros.localization.beacon_health`: WARN naming the silent beacons). Malformed messages
are logged and skipped; the node never stops for its input.
"""
from __future__ import annotations

import sys
from typing import Optional

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray, PoseWithCovarianceStamped
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.node import Node

from brm_ros.nodes.entry import run_node
from brm_ros.nodes.qos import LATCHED_QOS, reliable_volatile
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Range
from std_msgs.msg import Header

from brm_ros.core.walls import grid_wall_count
from brm_ros.localization.beacon_health import BeaconHealth
from brm_ros.localization.ekf_localizer import EkfLocalizer
from brm_ros.localization.fusion import StreamFusion
from brm_ros.localization.settings import localizer_settings_from
from brm_ros.nodes.ros_parameters import declare_schema, handle_parameter_changes, refuse_read_only
from brm_ros.nodes.schemas import node_schema
from msg_adapters import (
    diagnostic_array,
    gaussian_to_pose_with_covariance_stamped,
    occupancy_grid_to_map,
    planning_status,
    pose_array_to_beacons,
    pose_to_xytheta,
    pose_with_covariance_stamped_to_gaussian,
    time_to_seconds,
)

INITIALPOSE_QOS = reliable_volatile(10)
DIAGNOSTICS_QOS = reliable_volatile(10)
#: Seconds of odometry time between two beacon-health reports.
DIAGNOSTICS_PERIOD = 1.0
#: History depth of the sensor subscriptions (a sweep is one message per beacon).
SENSOR_DEPTH = 200


def beacon_index_from_frame(frame_id: str, prefix: str) -> Optional[int]:
    """Beacon index of a range's ``frame_id`` (``prefix`` + decimal index), or None if malformed."""
    if not frame_id.startswith(prefix):
        return None
    digits = frame_id[len(prefix):]
    if not digits.isdigit() or not digits.isascii():
        return None
    return int(digits)


def sensor_qos(reliability: str) -> QoSProfile:
    """Volatile QoS for /odom and the ranges, reliable or best effort."""
    policy = ReliabilityPolicy.RELIABLE if reliability == "reliable" else ReliabilityPolicy.BEST_EFFORT
    return QoSProfile(depth=SENSOR_DEPTH, reliability=policy, durability=DurabilityPolicy.VOLATILE)


class LocalizerNode(Node):
    """The ``brm_localizer`` node; keyword arguments go to :class:`rclpy.node.Node`.

    Raises
    ------
    ValueError
        Bad parameters (at construction only).
    """

    def __init__(self, node_name: str = "brm_localizer", **node_kwargs) -> None:
        super().__init__(node_name, **node_kwargs)
        self._schema = node_schema("brm_localizer")
        self._params = declare_schema(self, self._schema)      # brm_ros.localization.schema.LOCALIZER: one declaration
        self.settings = localizer_settings_from(self._params)
        settings = self.settings
        localizer = EkfLocalizer(settings.initial_pose, settings.initial_covariance,
                                 settings.control_noise, settings.range_model, settings.gate, nlos=settings.nlos)
        self.fusion = StreamFusion(localizer, warn=self._warn, skip_stationary=settings.skip_stationary,
                                   max_pending=settings.max_pending)
        self.discarded_ranges = 0
        self.beliefs_published = 0
        self._warned: set = set()
        self._belief_stamp: Time = self.get_clock().now().to_msg()
        self.beacon_health = BeaconHealth(settings.beacon_timeout, settings.range_model.max_range)
        self.silent_beacons: list[int] = []
        self._wall_count = None
        self._last_report: Optional[float] = None

        self._belief_pub = self.create_publisher(PoseWithCovarianceStamped, settings.belief_topic, LATCHED_QOS)
        qos = sensor_qos(settings.sensor_reliability)
        self.create_subscription(Odometry, settings.odom_topic, self._on_odometry, qos)
        self.create_subscription(Range, settings.range_topic, self._on_range, qos)
        self.create_subscription(PoseArray, settings.beacons_topic, self._on_beacons, LATCHED_QOS)
        self.create_subscription(PoseWithCovarianceStamped, settings.initialpose_topic, self._on_initialpose,
                                 INITIALPOSE_QOS)
        self.create_subscription(OccupancyGrid, settings.map_topic, self._on_map, LATCHED_QOS)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, settings.diagnostics_topic, DIAGNOSTICS_QOS)
        self.publish_belief()
        handle_parameter_changes(self, self._schema, self._apply_parameters)
        self.get_logger().info(f"belief starts at {np.round(localizer.mean, 3).tolist()}, gate {settings.gate}")

    @property
    def localizer(self) -> EkfLocalizer:
        """The filter (its ``mean`` and ``covariance`` are the published belief)."""
        return self.fusion.localizer

    def publish_belief(self) -> None:
        """Publish the current belief, stamped with the latest odometry or reset time."""
        header = Header(stamp=Time(sec=self._belief_stamp.sec, nanosec=self._belief_stamp.nanosec),
                        frame_id=self.settings.frame_id)
        self._belief_pub.publish(gaussian_to_pose_with_covariance_stamped(
            header, self.localizer.mean, self.localizer.covariance))
        self.beliefs_published += 1

    # ------------------------------------------------------------- parameters
    def _apply_parameters(self, changes: dict) -> Optional[str]:
        """A run-time change, applied from the next message, or ``ValueError`` (refused, with the reason).

        The model, ``gate``, ``skip_stationary``, ``max_pending`` and
        ``range_frame_prefix`` change the running filter; the others are
        read-only (the initial belief is reset through ``/initialpose``).
        """
        refuse_read_only(self._schema, self._params, changes)
        candidate = {**self._params, **changes}
        settings = localizer_settings_from(candidate)
        localizer = self.localizer
        localizer.control_noise = settings.control_noise
        localizer.range_model = settings.range_model
        localizer.gate = settings.gate
        localizer.nlos = settings.nlos
        self.beacon_health.timeout_s = settings.beacon_timeout
        self.beacon_health.max_range = settings.range_model.max_range
        self.fusion.skip_stationary = settings.skip_stationary
        self.fusion.max_pending = settings.max_pending
        self.settings = settings
        self._params = candidate
        return f"parameters {', '.join(sorted(changes))} applied"

    # ------------------------------------------------------------- callbacks
    def _on_odometry(self, msg: Odometry) -> None:
        try:
            seconds = time_to_seconds(msg.header.stamp)
            pose = pose_to_xytheta(msg.pose.pose, field="pose.pose")
            changed = self.fusion.on_odometry(seconds, pose)
        except ValueError as error:
            self.get_logger().warning(f"odometry message skipped: {error}", throttle_duration_sec=10.0)
            return
        self._belief_stamp = msg.header.stamp
        if changed:
            self.publish_belief()
        self._report_beacon_health(seconds)

    def _on_range(self, msg: Range) -> None:
        beacon = beacon_index_from_frame(msg.header.frame_id, self.settings.range_frame_prefix)
        if beacon is None:
            self.discarded_ranges += 1
            self._warn_once(("frame", msg.header.frame_id),
                            f"range with frame_id {msg.header.frame_id!r} skipped: expected "
                            f"'{self.settings.range_frame_prefix}<beacon index>'")
            return
        reading = float(msg.range)
        limits_set = msg.max_range > msg.min_range
        if not np.isfinite(reading) or (limits_set and not msg.min_range <= reading <= msg.max_range):
            self.discarded_ranges += 1
            self._warn_once(("limits", beacon),
                            f"range {reading} of beacon {beacon} outside [{msg.min_range}, {msg.max_range}] "
                            "skipped (shown once per beacon)")
            return
        self.beacon_health.heard(beacon, time_to_seconds(msg.header.stamp))
        try:
            changed = self.fusion.on_range(time_to_seconds(msg.header.stamp), beacon, reading)
        except ValueError as error:
            self.get_logger().warning(f"range message skipped: {error}", throttle_duration_sec=10.0)
            return
        if changed:
            self.publish_belief()

    def _on_beacons(self, msg: PoseArray) -> None:
        if not self._frame_ok(msg.header.frame_id, "beacons"):
            return
        try:
            beacons = pose_array_to_beacons(msg)
        except ValueError as error:
            self.get_logger().warning(f"beacons skipped: {error}", throttle_duration_sec=10.0)
            return
        self.fusion.set_beacons(beacons)
        self.get_logger().info(f"{beacons.shape[0]} beacons")

    def _on_initialpose(self, msg: PoseWithCovarianceStamped) -> None:
        if not self._frame_ok(msg.header.frame_id, "initial pose"):
            return
        try:
            mean, covariance = pose_with_covariance_stamped_to_gaussian(msg)
            self.fusion.reset(mean, covariance, time_to_seconds(msg.header.stamp))
        except ValueError as error:
            self.get_logger().warning(f"initial pose skipped: {error}")
            return
        self._belief_stamp = msg.header.stamp
        self.get_logger().info(f"belief reset to {np.round(mean, 3).tolist()}")
        self.publish_belief()

    def _on_map(self, msg: OccupancyGrid) -> None:
        if not self._frame_ok(msg.header.frame_id, "map"):
            return
        try:
            grid = occupancy_grid_to_map(msg)
        except ValueError as error:
            self.get_logger().warning(f"map skipped: {error}", throttle_duration_sec=10.0)
            return
        self._wall_count = grid_wall_count(grid, grid.obstacle_mask())
        self.localizer.wall_count = self._wall_count
        self.get_logger().info(f"map {grid.width} x {grid.height} cells: walls known"
                               + (" (NLOS-aware update on)" if self.settings.nlos_aware else ""))

    def _report_beacon_health(self, stamp: float) -> None:
        """Publish the beacon health once per DIAGNOSTICS_PERIOD of odometry time."""
        beacons = self.fusion.beacons
        if beacons is None or (self._last_report is not None and stamp - self._last_report < DIAGNOSTICS_PERIOD):
            return
        self._last_report = stamp
        silent = self.beacon_health.update(stamp, self.localizer.mean, beacons, self._wall_count)
        if silent != self.silent_beacons and silent:
            self.get_logger().warning(f"beacons {silent} not heard for {self.settings.beacon_timeout} s "
                                      "although in range of the belief")
        self.silent_beacons = silent
        level = "WARN" if silent else "OK"
        message = (f"{len(silent)} beacon(s) in range not heard for {self.settings.beacon_timeout:g} s"
                   if silent else "every beacon in range answers")
        status = planning_status(f"{self.get_name()}: beacons", level, message, {
            "silent": ", ".join(map(str, silent)), "beacons": int(beacons.shape[0]),
            "walls_known": self._wall_count is not None})
        header = Header(stamp=Time(sec=self._belief_stamp.sec, nanosec=self._belief_stamp.nanosec),
                        frame_id=self.settings.frame_id)
        self._diagnostics_pub.publish(diagnostic_array(header, [status]))

    # ------------------------------------------------------------- helpers
    def _frame_ok(self, frame: str, what: str) -> bool:
        if frame and frame != self.settings.frame_id:
            self._warn_once(("frame", what, frame),
                            f"{what} in frame {frame!r} skipped: expected {self.settings.frame_id!r}")
            return False
        return True

    def _warn(self, message: str) -> None:
        self.get_logger().warning(message)

    def _warn_once(self, key, message: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warning(message)


def main(args=None) -> int:
    """Console entry point ``brm_localizer``."""
    return run_node("brm_localizer", LocalizerNode, args)


if __name__ == "__main__":
    sys.exit(main())
