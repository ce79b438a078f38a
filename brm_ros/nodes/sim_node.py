"""``brm_sim``: a simulated UWB/odometry robot following the planner's path.

Thin ROS wrapper around :mod:`brm_ros.sim` (all simulation logic is there).

Publishes (see ``config/brm_sim.yaml`` for the names):

* ``/odom`` ``nav_msgs/Odometry``: dead-reckoned pose (frame ``odom``, which
  coincides with ``map`` at the start) and its covariance, grown by the
  planner's noise law; twist = mean velocity over the odometry period.
* ``/ground_truth`` ``nav_msgs/Odometry``: the true pose in ``map``.
* ``/uwb/range`` ``sensor_msgs/Range``: one message per reading,
  ``header.frame_id = uwb_<beacon index>``, ``range`` = the biased noisy reading.
* ``/beacons`` ``geometry_msgs/PoseArray`` and ``/map`` ``nav_msgs/OccupancyGrid``
  (reliable, transient local), from the configured files.
* ``/clock`` ``rosgraph_msgs/Clock`` when ``simulated_time`` (every step).

Subscribes to the plan (``nav_msgs/Path``, reliable + transient local, depth 1)
and, with ``steer_on: belief``, to the localizer's belief.

Faults (``faults.*``, :mod:`brm_ros.sim.faults`, read-only, all off by
default) change what ``/uwb/range`` and ``/odom`` carry and where the truth
goes; ``/beacons`` always publishes the configured positions (a moved or dead
beacon is not announced). With ``faults.wall_contact`` a robot that hits an
obstacle stops there for good, with one warning.

With ``step_mode: true`` no timer runs: :meth:`SimNode.step` advances one
control period (tests, demos); otherwise a steady-clock timer steps at
``control_rate · real_time_factor``.
"""
from __future__ import annotations

import sys
from typing import Optional

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseArray, PoseWithCovarianceStamped, Twist, TwistWithCovariance, Vector3
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.node import Node

from brm_ros.nodes.entry import run_node
from brm_ros.nodes.qos import LATCHED_QOS, reliable_volatile
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Range
from std_msgs.msg import Header

from brm_ros.core.motion_model import control_noise_covariance
from brm_ros.core.range_model import RangeModel
from brm_ros.localization.odometry import odometry_increment
from brm_ros.nodes.ros_parameters import declare_schema, handle_parameter_changes, refuse_read_only
from brm_ros.nodes.schemas import node_schema
from brm_ros.sim.settings import SimSettings, sim_settings_from
from brm_ros.sim.simulation import SimulationStep
from brm_ros.sim.uwb import RangeReadings, reading_limits
from brm_ros.sim.world import build_simulation, load_world
from msg_adapters import (
    beacons_to_pose_array,
    gaussian_to_pose_with_covariance,
    map_to_occupancy_grid,
    path_to_poses,
    pose_with_covariance_stamped_to_gaussian,
    seconds_to_time,
)
from msg_adapters.covariance import covariance_6x6_from_planar

#: sensor_msgs/Range has no UWB type; ULTRASOUND is the other time-of-flight ranger.
RADIATION_TYPE = Range.ULTRASOUND
#: A UWB range is omnidirectional.
FIELD_OF_VIEW = 2.0 * np.pi

ODOMETRY_QOS = reliable_volatile(50)
RANGE_QOS = reliable_volatile(200)
CLOCK_QOS = reliable_volatile(10)
BELIEF_QOS = reliable_volatile(1)


def odometry_message(header: Header, child_frame_id: str, pose: np.ndarray, covariance: np.ndarray,
                     increment: np.ndarray, increment_covariance: np.ndarray, interval: float) -> Odometry:
    """``nav_msgs/Odometry`` of a planar pose and the increment since the previous one.

    Parameters
    ----------
    header : Header
    child_frame_id : str
    pose : ndarray, shape (3,)
    covariance : ndarray, shape (3, 3)
        Pose covariance (indices 0, 1, 5 of the 6x6).
    increment : ndarray, shape (3,)
        (D, C, T) over the last ``interval`` seconds; the twist is ``increment / interval``
        (body frame at mid-turn).
    increment_covariance : ndarray, shape (3, 3)
        Covariance of the increment; the twist's is divided by ``interval²``.
    interval : float
        Seconds the increment spans (> 0).
    """
    twist = Twist(linear=Vector3(x=float(increment[0] / interval), y=float(increment[1] / interval), z=0.0),
                  angular=Vector3(x=0.0, y=0.0, z=float(increment[2] / interval)))
    return Odometry(
        header=header,
        child_frame_id=child_frame_id,
        pose=gaussian_to_pose_with_covariance(pose, covariance),
        twist=TwistWithCovariance(twist=twist,
                                  covariance=covariance_6x6_from_planar(increment_covariance / interval ** 2)),
    )


def range_messages(stamp: Time, prefix: str, readings: RangeReadings, model: RangeModel) -> list[Range]:
    """One ``sensor_msgs/Range`` per reading, ``frame_id = prefix + beacon index``.

    ``variance`` is the model's σ_bias² at the distance the reading implies
    (what a calibrated sensor would report); ``min_range``/``max_range`` from
    :func:`brm_ros.sim.uwb.reading_limits`.
    """
    low, high = reading_limits(model)
    messages = []
    for index, reading in zip(readings.beacon_indices.tolist(), readings.ranges.tolist()):
        variance = float(model.noise_std(max(float(model.unbiased_distance(reading)), 0.0)) ** 2)
        messages.append(Range(
            header=Header(stamp=Time(sec=stamp.sec, nanosec=stamp.nanosec), frame_id=f"{prefix}{index}"),
            radiation_type=RADIATION_TYPE, field_of_view=FIELD_OF_VIEW,
            min_range=low, max_range=high, range=float(reading), variance=variance))
    return messages


class SimNode(Node):
    """The ``brm_sim`` node; all keyword arguments go to :class:`rclpy.node.Node`.

    Raises
    ------
    ValueError
        Bad parameters or unreadable map/beacon files (at construction only).
    """

    def __init__(self, node_name: str = "brm_sim", **node_kwargs) -> None:
        super().__init__(node_name, **node_kwargs)
        self._schema = node_schema("brm_sim")
        self._params = declare_schema(self, self._schema)      # brm_ros.sim.schema.SIM: one declaration
        self.settings = sim_settings_from(self._params)
        settings = self.settings
        self.world = load_world(settings)
        self.simulation = build_simulation(settings, self.world)
        if self.world.beacon_ids != list(range(len(self.world.beacon_ids))):
            self.get_logger().warning(
                "beacon file ids are not 0..B-1 in order; topics name beacons by list index "
                f"({settings.range_frame_prefix}<index>), file ids {self.world.beacon_ids}")
        if self.get_parameter("use_sim_time").value:
            self.get_logger().warning("use_sim_time is set on the simulator itself; it is the clock source "
                                      "and stamps with its own simulated time (simulated_time)")
        self.odometry_published = 0
        self.ranges_published = 0
        self._steer_pose: Optional[np.ndarray] = None
        self._start_published = False
        self._collision_reported = False
        self._last_odometry_pose = self.simulation.robot.odometry_pose
        self._last_true_pose = self.simulation.robot.true_pose

        self._odom_pub = self.create_publisher(Odometry, settings.odom_topic, ODOMETRY_QOS)
        self._truth_pub = self.create_publisher(Odometry, settings.ground_truth_topic, ODOMETRY_QOS)
        self._range_pub = self.create_publisher(Range, settings.range_topic, RANGE_QOS)
        self._beacons_pub = self.create_publisher(PoseArray, settings.beacons_topic, LATCHED_QOS)
        self._map_pub = self.create_publisher(OccupancyGrid, settings.map_topic, LATCHED_QOS)
        self._clock_pub = (self.create_publisher(ClockMsg, "/clock", CLOCK_QOS)
                           if settings.simulated_time else None)
        self.create_subscription(Path, settings.plan_topic, self._on_plan, LATCHED_QOS)
        self._belief_subscription = None
        if settings.steer_on == "belief":
            self._subscribe_belief()
        self._publish_clock(self.simulation.time)
        self._publish_world()
        self._timer = None
        if not settings.step_mode:
            self._start_timer()
        handle_parameter_changes(self, self._schema, self._apply_parameters)
        self.get_logger().info(
            f"simulating from {np.round(self.simulation.robot.true_pose, 3).tolist()} with "
            f"{self.world.beacons.shape[0]} beacons, {'a map' if self.world.grid is not None else 'no map'}, "
            f"{settings.control_rate} Hz, seed {settings.seed}"
            + (", step mode" if settings.step_mode else ""))

    # ------------------------------------------------------------- parameters
    def _apply_parameters(self, changes: dict) -> Optional[str]:
        """A run-time change, applied from the next step, or ``ValueError`` (refused, with the reason).

        The controller, the model (the simulated robot's noise and its
        radio), ``steer_on``, ``real_time_factor`` and ``range_frame_prefix``
        change the running simulation; the others are read-only.
        """
        refuse_read_only(self._schema, self._params, changes)
        candidate = {**self._params, **changes}
        settings = sim_settings_from(candidate)
        self._apply_settings(settings)
        self._params = candidate
        return f"parameters {', '.join(sorted(changes))} applied"

    def _apply_settings(self, settings: SimSettings) -> None:
        previous, simulation = self.settings, self.simulation
        simulation.follower.parameters = settings.follower
        simulation.robot.noise = settings.control_noise
        simulation.range_model = settings.range_model
        simulation.steer_on = settings.steer_on
        self.settings = settings
        if settings.steer_on == "belief" and self._belief_subscription is None:
            self._subscribe_belief()
        if self._timer is not None and settings.real_time_factor != previous.real_time_factor:
            self.destroy_timer(self._timer)
            self._start_timer()

    def _subscribe_belief(self) -> None:
        self._belief_subscription = self.create_subscription(
            PoseWithCovarianceStamped, self.settings.belief_topic, self._on_belief, BELIEF_QOS)

    def _start_timer(self) -> None:
        period = self.settings.control_period / self.settings.real_time_factor
        self._timer = self.create_timer(period, self._on_timer, clock=Clock(clock_type=ClockType.STEADY_TIME))

    # ------------------------------------------------------------- stepping
    def step(self) -> SimulationStep:
        """Advance one control period and publish what it produced.

        Before the first period the starting odometry is published too, so a
        localizer that is already listening has the reference pose of the
        first increment.
        """
        if self.simulation.index == 0 and not self._start_published:
            self._start_published = True
            self._publish_odometry(self._stamp(self.simulation.time), self.simulation.snapshot())
        result = self.simulation.step(self._steer_pose)
        if result.collided and not self._collision_reported:
            self._collision_reported = True
            self.get_logger().warning(f"the robot hit an obstacle at {np.round(result.true_pose[:2], 2).tolist()} "
                                      f"(t = {result.time:.1f} s): it stays there (faults.wall_contact)")
        stamp = self._stamp(result.time)
        self._publish_clock(result.time)
        if result.odometry_due:
            self._publish_odometry(stamp, result)
        if result.ranges is not None and len(result.ranges):
            for message in range_messages(stamp, self.settings.range_frame_prefix, result.ranges,
                                          self.settings.range_model):
                self._range_pub.publish(message)
                self.ranges_published += 1
        return result

    def _on_timer(self) -> None:
        try:
            self.step()
        except Exception as error:  # noqa: BLE001 - the simulator must keep running
            self.get_logger().error(f"simulation step failed: {error}", throttle_duration_sec=5.0)

    # ------------------------------------------------------------- inputs
    def _on_plan(self, msg: Path) -> None:
        frame = msg.header.frame_id
        if frame and frame != self.settings.frame_id:
            self.get_logger().warning(f"plan ignored: frame {frame!r}, expected {self.settings.frame_id!r}")
            return
        try:
            waypoints = path_to_poses(msg)
        except ValueError as error:
            self.get_logger().warning(f"plan ignored: {error}")
            return
        self.simulation.set_path(waypoints)
        self.get_logger().info(f"following a plan of {waypoints.shape[0]} waypoints")

    def _on_belief(self, msg: PoseWithCovarianceStamped) -> None:
        frame = msg.header.frame_id
        if frame and frame != self.settings.frame_id:
            self.get_logger().warning(f"belief ignored: frame {frame!r}, expected {self.settings.frame_id!r}",
                                      throttle_duration_sec=5.0)
            return
        try:
            self._steer_pose, _ = pose_with_covariance_stamped_to_gaussian(msg)
        except ValueError as error:
            self.get_logger().warning(f"belief ignored: {error}", throttle_duration_sec=5.0)

    # ------------------------------------------------------------- outputs
    def _stamp(self, sim_seconds: float) -> Time:
        if self.settings.simulated_time:
            return seconds_to_time(sim_seconds)
        return self.get_clock().now().to_msg()

    def _publish_clock(self, sim_seconds: float) -> None:
        if self._clock_pub is not None:
            self._clock_pub.publish(ClockMsg(clock=seconds_to_time(sim_seconds)))

    def _publish_world(self) -> None:
        header = Header(stamp=self._stamp(self.simulation.time), frame_id=self.settings.frame_id)
        self._beacons_pub.publish(beacons_to_pose_array(header, self.world.beacons))
        if self.world.grid is not None:
            self._map_pub.publish(map_to_occupancy_grid(self.world.grid, header))

    def _publish_odometry(self, stamp: Time, result: SimulationStep) -> None:
        settings = self.settings
        interval = settings.control_period * settings.odometry_every
        increment = odometry_increment(self._last_odometry_pose, result.odometry_pose)
        true_increment = odometry_increment(self._last_true_pose, result.true_pose)
        self._last_odometry_pose, self._last_true_pose = result.odometry_pose, result.true_pose
        self._odom_pub.publish(odometry_message(
            Header(stamp=stamp, frame_id=settings.odom_frame_id), settings.base_frame_id,
            result.odometry_pose, result.odometry_covariance,
            increment, control_noise_covariance(increment, settings.control_noise), interval))
        self._truth_pub.publish(odometry_message(
            Header(stamp=Time(sec=stamp.sec, nanosec=stamp.nanosec), frame_id=settings.frame_id),
            settings.base_frame_id, result.true_pose, np.zeros((3, 3)),
            true_increment, np.zeros((3, 3)), interval))
        self.odometry_published += 1


def main(args=None) -> int:
    """Console entry point ``brm_sim``."""
    return run_node("brm_sim", SimNode, args)


if __name__ == "__main__":
    sys.exit(main())
