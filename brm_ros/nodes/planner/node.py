"""``brm_planner``: Belief Roadmap planning as a ROS 2 node.

Thin glue around :class:`brm_ros.nodes.planner.state.PlannerState` (state,
validation, replanning decisions, background roadmap builds) and
:mod:`msg_adapters` (every message conversion).

Subscribes (names are parameters)

* ``/map`` ``nav_msgs/OccupancyGrid`` (reliable, transient local, depth 1);
* ``/beacons`` ``geometry_msgs/PoseArray`` (reliable, transient local): pose i = beacon i;
* ``/initialpose`` and ``belief`` ``geometry_msgs/PoseWithCovarianceStamped``:
  the latest start belief (``belief`` is transient local, as ``brm_localizer`` publishes it);
* ``/goal_pose`` ``geometry_msgs/PoseStamped``: plan from the current belief
  and keep the goal active (replanned when the roadmap changes).

Serves ``~/plan`` ``nav_msgs/srv/GetPlan`` (its own callback group, so it is
answered while a roadmap is being built) and publishes every plan on latched
``~/plan`` (``nav_msgs/Path``, poses stamped with the expected arrival),
``~/plan_covariance`` (``sensor_msgs/PointCloud2``), ``~/goal_belief``
(``PoseWithCovarianceStamped``) and ``~/plan_markers`` (``MarkerArray``), all
with the plan's header, plus one status per request on ``/diagnostics``. A
new goal, or the active goal on a new roadmap, that cannot be planned clears
``~/plan`` (empty Path, empty cloud, markers deleted) so that a follower stops.

Answer first, publish after: the service response carries the Path as soon
as the search is done; the topics and the status follow from a guard
condition in the service's own (mutually exclusive) callback group, which the
executor runs only once the response has been sent. A plan for a belief, a
goal or a new roadmap goes out on ``~/plan`` at once, its companions and
status follow from the publication group. Markers (the costliest message) are
built only while ``~/plan_markers`` has a subscriber; one that subscribes
later gets the current plan's markers within :data:`MARKER_CATCH_UP_S`.

With ``nav2_msgs`` importable it also serves Nav2's ``ComputePathToPose`` and
``ComputePathThroughPoses`` actions (:mod:`brm_ros.nodes.planner.nav2_actions`), as
Nav2's ``planner_server`` does.

A managed (lifecycle) node: configure reads the parameters and files and
creates the subscriptions, services and actions; activate serves; deactivate
refuses requests (INACTIVE) while inputs are still taken; cleanup frees the
roadmap. ``autostart`` (default true) configures and activates it at
construction, so a plain ``ros2 run`` serves as before.

There is no tf2 lookup: poses must be in ``frame_id`` (others get INVALID_FRAME).
Run with a multi-threaded executor: :func:`main` uses
:class:`~brm_ros.nodes.executors.PromptMultiThreadedExecutor` (rclpy's
``MultiThreadedExecutor`` busy-loops while a callback waits for a worker and
delays it by up to a second; see that module).
"""
from __future__ import annotations

import sys
import threading
from collections import Counter, deque
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray, PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import OccupancyGrid, Path
from nav_msgs.srv import GetPlan
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from brm_ros.nodes.entry import run_node
from brm_ros.nodes.executors import PromptMultiThreadedExecutor
from brm_ros.nodes.qos import KEEP_ALL_QOS, LATCHED_QOS, reliable_volatile
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header
from visualization_msgs.msg import MarkerArray

from brm_ros.nodes.planner.nav2_actions import NAV2_AVAILABLE, NAV2_UNAVAILABLE_REASON, Nav2PlannerActions
from brm_ros.nodes.planner.state import QUERY_TRIGGERS, GraphEvent, PlanOutcome, PlannerState, planner_settings_from
from brm_ros.nodes.ros_parameters import declare_schema, handle_parameter_changes
from brm_ros.nodes.schemas import node_schema
from msg_adapters import (
    covariance_markers,
    covariances_to_cloud,
    diagnostic_array,
    gaussian_to_pose_with_covariance_stamped,
    occupancy_grid_to_map,
    planning_status,
    pose_array_to_beacons,
    pose_to_xytheta,
    pose_with_covariance_stamped_to_gaussian,
    poses_to_path,
)

#: Latched outputs and the map/beacons/belief inputs.
# LATCHED_QOS (brm_ros.nodes.qos) for latched outputs and the map/beacons/belief inputs.
#: ``/initialpose`` and ``/goal_pose`` (as RViz publishes them).
COMMAND_QOS = reliable_volatile(10)
DIAGNOSTICS_QOS = reliable_volatile(100)
#: ``~/plan`` service: keep every request of a burst (the default depth 10 may drop some).
SERVICE_QOS = KEEP_ALL_QOS
#: Failures of these triggers clear the latched topics (a new goal, the active goal on a new roadmap).
CLEARING_TRIGGERS = ("goal", "roadmap")
#: Ellipses drawn on ``~/plan_markers`` [σ].
MARKER_SIGMAS = (1.0, 3.0)
#: A build running longer than this [s] is reported every this many seconds.
BUILD_HEARTBEAT_S = 5.0
#: Markers skipped for want of a subscriber are published this often [s] once one subscribes.
MARKER_CATCH_UP_S = 0.5


@dataclass
class Publication:
    """One outcome waiting for its latched topics and its ``/diagnostics`` status.

    Attributes
    ----------
    header : std_msgs.msg.Header
        The header of the Path (service response or ``~/plan``) and of every companion.
    path : nav_msgs.msg.Path
    outcome : PlanOutcome
    latched : bool
        Whether the outcome goes on the latched topics (a plan, or clearing them).
    path_published : bool
        ``~/plan`` is already out (plans for a belief, a goal or a new roadmap).
    sequence : int
        Order of the outcomes; only the newest latched one has its companions published.
    """

    header: Header
    path: Path
    outcome: PlanOutcome
    latched: bool
    path_published: bool
    sequence: int

class PlannerNode(LifecycleNode):
    """The ``brm_planner`` node; keyword arguments go to :class:`rclpy.node.Node`.

    Attributes
    ----------
    state : PlannerState
        State, graph and decisions (tests and benchmarks may read it).
    outcomes : collections.Counter
        Requests served, by outcome code.
    rejected_inputs : collections.Counter
        Malformed input messages, by input.
    last_outcome : PlanOutcome or None
    plans_published : int
        Plans published on the latched topics.
    plans_cleared : int
        Times the latched topics were cleared (a new goal or the active goal could not be planned).

    Raises
    ------
    ValueError
        Bad parameters or unreadable ``map_yaml`` / ``beacons_yaml`` (at construction only).
    """

    def __init__(self, node_name: str = "brm_planner", **node_kwargs) -> None:
        super().__init__(node_name, **node_kwargs)
        self._schema = node_schema("brm_planner")
        params = declare_schema(self, self._schema)      # brm_ros.planning.schema.PLANNER: one declaration
        self.outcomes: Counter = Counter()
        self.rejected_inputs: Counter = Counter()
        self.last_outcome: Optional[PlanOutcome] = None
        self.plans_published = 0
        self.plans_cleared = 0
        self._stats_lock = threading.Lock()
        self._frame_id = str(params["frame_id"])
        self._graph_events: deque = deque()
        self._publication_lock = threading.Lock()       # one thread publishes at a time
        self._queue_lock = threading.Lock()             # _pending, _sequence, _latest_latched, _stale_markers
        self._path_lock = threading.Lock()              # ~/plan publications in outcome order
        self._pending: deque = deque()
        self._sequence = 0
        self._latest_latched = -1
        self._stale_markers: Optional[Publication] = None
        self._diagnostics_lock = threading.Lock()
        self._closing = False
        self.state: Optional[PlannerState] = None
        self.nav2_actions: Optional[Nav2PlannerActions] = None
        self._entities: list = []                       # (destroy, entity) of what configure created
        self._configure_error: Optional[Exception] = None
        handle_parameter_changes(self, self._schema, self._apply_parameters)
        if params["autostart"]:
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                raise self._configure_error or RuntimeError("configure failed")
            self.trigger_activate()
        else:
            self.get_logger().info("autostart is false: unconfigured until a lifecycle manager configures and "
                                   f"activates it ({self.get_fully_qualified_name()}/change_state)")

    # ------------------------------------------------------------- lifecycle
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Read the parameters and the world files, create the subscriptions, services and actions."""
        self._configure_error = None
        try:
            self._configure({name: self.get_parameter(name).value for name in self._schema.names})
        except Exception as error:  # noqa: BLE001 - bad parameters or files (ValueError), or a shutdown
            self._configure_error = error if isinstance(error, ValueError) else \
                RuntimeError(f"configure failed: {type(error).__name__}: {error}")
            if self.context.ok():
                self.get_logger().error(f"configure failed: {error}")
            self._teardown()
            return TransitionCallbackReturn.FAILURE
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Serve requests (``~/plan``, the Nav2 actions, ``/goal_pose``)."""
        self.state.set_serving(True)
        self.get_logger().info("active: serving requests")
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop serving: requests get INACTIVE (Nav2: UNKNOWN, "inactive"); inputs are still taken."""
        self.state.set_serving(False)
        self.get_logger().info("inactive: requests are refused until activated")
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Free the roadmap and destroy what configure created (the Nav2 action servers only refuse goals)."""
        self._teardown()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._teardown()
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._teardown()
        return TransitionCallbackReturn.SUCCESS

    def _keep(self, destroy: Callable, entity):
        self._entities.append((destroy, entity))
        return entity

    def _teardown(self, final: bool = False) -> None:
        """Stop the roadmap thread; destroy the configured entities. The Nav2 action servers are detached
        (they refuse goals) and destroyed only with the node (``final``): see Nav2PlannerActions.detach."""
        state, self.state = self.state, None
        if state is not None:
            state.close()
        if self.nav2_actions is not None:
            if final:
                actions, self.nav2_actions = self.nav2_actions, None
                actions.destroy()
            else:
                self.nav2_actions.detach()
        while self._entities:
            destroy, entity = self._entities.pop()
            try:
                destroy(entity)
            except Exception as error:  # noqa: BLE001 - already gone
                self.get_logger().debug(f"cleanup: {type(error).__name__}: {error}")

    def _configure(self, params: dict) -> None:
        keep = self._keep
        self._input_group = MutuallyExclusiveCallbackGroup()
        self._service_group = MutuallyExclusiveCallbackGroup()
        self._publish_group = MutuallyExclusiveCallbackGroup()
        self._plan_pub = keep(self.destroy_publisher, self.create_publisher(Path, "~/plan", LATCHED_QOS))
        self._covariance_pub = keep(self.destroy_publisher,
                                    self.create_publisher(PointCloud2, "~/plan_covariance", LATCHED_QOS))
        self._goal_belief_pub = keep(self.destroy_publisher, self.create_publisher(
            PoseWithCovarianceStamped, "~/goal_belief", LATCHED_QOS))
        self._markers_pub = keep(self.destroy_publisher,
                                 self.create_publisher(MarkerArray, "~/plan_markers", LATCHED_QOS))
        self._diagnostics_pub = keep(self.destroy_publisher, self.create_publisher(
            DiagnosticArray, str(params["diagnostics_topic"]), DIAGNOSTICS_QOS))
        self._graph_event_guard = keep(self.destroy_guard_condition, self.create_guard_condition(
            self._guarded("roadmap event", self._handle_graph_events), self._input_group))
        publish = self._guarded("plan publication", self._publish_pending)
        self._publish_guard = keep(self.destroy_guard_condition,
                                   self.create_guard_condition(publish, self._publish_group))
        # In the service's mutually exclusive group: runs only after the response has been sent.
        self._after_response_guard = keep(self.destroy_guard_condition,
                                          self.create_guard_condition(publish, self._service_group))
        self._markers_timer = keep(self.destroy_timer, self.create_timer(
            MARKER_CATCH_UP_S, self._guarded("plan markers", self._publish_stale_markers),
            callback_group=self._publish_group))

        self._closing = False
        self.state = PlannerState(params, log=self._log, on_graph_event=self._queue_graph_event)
        self.state.set_serving(False)                     # until activated
        topics = self.state.settings.topics
        group = self._input_group
        subscribe = lambda *args, **kwargs: keep(self.destroy_subscription,  # noqa: E731
                                                 self.create_subscription(*args, **kwargs))
        subscribe(OccupancyGrid, topics["map_topic"], self._guarded("map", self._on_map), LATCHED_QOS,
                  callback_group=group)
        subscribe(PoseArray, topics["beacons_topic"], self._guarded("beacons", self._on_beacons), LATCHED_QOS,
                  callback_group=group)
        subscribe(PoseWithCovarianceStamped, topics["initialpose_topic"],
                  self._guarded("initial pose", self._on_belief), COMMAND_QOS, callback_group=group)
        subscribe(PoseWithCovarianceStamped, topics["belief_topic"], self._guarded("belief", self._on_belief),
                  LATCHED_QOS, callback_group=group)
        subscribe(PoseStamped, topics["goal_topic"], self._guarded("goal", self._on_goal), COMMAND_QOS,
                  callback_group=group)
        self._service = keep(self.destroy_service, self.create_service(
            GetPlan, "~/plan", self._on_plan_service, qos_profile=SERVICE_QOS, callback_group=self._service_group))
        self._heartbeat = keep(self.destroy_timer, self.create_timer(
            BUILD_HEARTBEAT_S, self._guarded("heartbeat", self._log_long_build), callback_group=group))
        if NAV2_AVAILABLE:
            if self.nav2_actions is not None:
                self.nav2_actions.attach(self.state)       # a configure after a cleanup: the same servers
            else:
                self.nav2_actions = Nav2PlannerActions(self, self.state, self._report, self.publish_queued,
                                                       str(params["compute_path_to_pose_action"]),
                                                       str(params["compute_path_through_poses_action"]))
            actions = (f"actions {self.nav2_actions.to_pose_name} and {self.nav2_actions.through_poses_name}")
        else:
            actions = "no Nav2 actions"
            self.get_logger().info(f"Nav2 actions off: {NAV2_UNAVAILABLE_REASON}")
        settings = self.state.settings
        map_source = settings.map_yaml if self.state.occupancy_map is not None else topics["map_topic"]
        beacon_source = (settings.beacons_yaml or "the beacons parameter") if self.state.beacons is not None \
            else topics["beacons_topic"]
        self.get_logger().info(f"planning in frame {settings.frame_id!r} with {settings.search.method} / "
                               f"{settings.search.measure}; map from {map_source}, beacons from {beacon_source}; "
                               f"{actions}")

    def destroy_node(self) -> None:
        """Stop the roadmap thread and the action servers, then destroy the node."""
        self._closing = True
        self._teardown(final=True)
        super().destroy_node()

    # ------------------------------------------------------------- inputs
    def _on_map(self, msg: OccupancyGrid) -> None:
        try:
            occupancy_map = occupancy_grid_to_map(msg)
            generation = self.state.set_map(occupancy_map)
        except ValueError as error:
            self._reject("map", error)
            return
        if generation is not None:
            self.get_logger().info(f"map {occupancy_map.width}x{occupancy_map.height} at "
                                   f"{occupancy_map.resolution:g} m: rebuilding the roadmap (#{generation})")

    def _on_beacons(self, msg: PoseArray) -> None:
        try:
            self._check_frame(msg.header.frame_id, "beacons")
            beacons = pose_array_to_beacons(msg)
            generation = self.state.set_beacons(beacons)
        except ValueError as error:
            self._reject("beacons", error)
            return
        if generation is not None:
            self.get_logger().info(f"{len(beacons)} beacons: rebuilding the roadmap (#{generation})")

    def _on_belief(self, msg: PoseWithCovarianceStamped) -> None:
        try:
            self._check_frame(msg.header.frame_id, "belief")
            mean, covariance = pose_with_covariance_stamped_to_gaussian(msg)
            request = self.state.set_belief(mean, covariance)
        except ValueError as error:
            self._reject("belief", error)
            return
        if request is not None:
            self._report(self.state.plan(request))

    def _on_goal(self, msg: PoseStamped) -> None:
        try:
            goal = pose_to_xytheta(msg.pose, field="pose")
        except ValueError as error:
            self._report(self.state.failure("goal", "INVALID_POSE", str(error)))
            return
        self._report(self.state.plan(self.state.set_goal(goal[:2], msg.header.frame_id)))

    # ------------------------------------------------------------- service
    def _on_plan_service(self, request: GetPlan.Request, response: GetPlan.Response) -> GetPlan.Response:
        try:
            response.plan = self._report(self._serve(request))
        except Exception as error:  # noqa: BLE001 - answer with an empty path, never die
            self.get_logger().error(f"~/plan: internal error {type(error).__name__}: {error}")
            response.plan = Path(header=Header(stamp=self.get_clock().now().to_msg(), frame_id=self._frame_id))
        return response

    def _serve(self, request: GetPlan.Request) -> PlanOutcome:
        try:
            goal = pose_to_xytheta(request.goal.pose, field="goal.pose")
            start_frame = request.start.header.frame_id
            start = pose_to_xytheta(request.start.pose, field="start.pose") if start_frame else None
        except ValueError as error:
            return self.state.failure("service", "INVALID_POSE", str(error))
        return self.state.plan(self.state.service_request(goal[:2], request.goal.header.frame_id, start,
                                                        start_frame))

    # ------------------------------------------------------------- outputs
    def _report(self, outcome: PlanOutcome, publish: bool = True) -> Path:
        """Count an outcome, queue its publication and status; the Path (for the service response).

        ``publish`` False queues it only: the caller calls :meth:`publish_queued`
        once its answer is out (the Nav2 actions, after the result is sent).

        Plans are published on the latched topics. So is a failure to plan a
        new goal or the active goal on a new roadmap: the topics are then
        cleared (an empty Path stops a follower rather than leave it on a
        stale plan). A failed service query or belief-triggered replan leaves
        them as they are. Only ``~/plan`` of a non-service outcome is
        published here; the rest follows from :meth:`_publish_pending` (after
        the response, for the service).
        """
        header = Header(stamp=self.get_clock().now().to_msg(), frame_id=self._frame_id)
        with self._stats_lock:
            self.outcomes[outcome.code] += 1
            self.last_outcome = outcome
        if outcome.ok:
            path = poses_to_path(header, outcome.plan.waypoints, outcome.arrival_s)
        else:
            path = Path(header=header)
        latched = outcome.ok or outcome.trigger in CLEARING_TRIGGERS
        service = outcome.trigger == "service"
        with self._queue_lock:
            self._sequence += 1
            item = Publication(header, path, outcome, latched, False, self._sequence)
            if latched:
                self._latest_latched = item.sequence
        if latched and outcome.trigger not in QUERY_TRIGGERS:
            self._publish_path(item)
        with self._queue_lock:
            self._pending.append(item)
        if publish:
            self._trigger(self._after_response_guard if service else self._publish_guard)
        return path

    def publish_queued(self) -> None:
        """Publish the queued outcomes' topics and statuses (from the publication group)."""
        self._trigger(self._publish_guard)

    def _publish_path(self, item: Publication) -> None:
        """``~/plan`` of a latched outcome (unless a newer one has been published)."""
        with self._path_lock:
            with self._queue_lock:
                if item.sequence != self._latest_latched or item.path_published:
                    return
                item.path_published = True
            self._plan_pub.publish(item.path)
            with self._stats_lock:
                if item.outcome.plan is None:
                    self.plans_cleared += 1
                else:
                    self.plans_published += 1

    def _superseded(self, item: Publication) -> bool:
        with self._queue_lock:
            return item.sequence != self._latest_latched

    def _publish_pending(self) -> None:
        """Publish the queued outcomes: the newest latched one's topics, then every outcome's log line and status."""
        with self._publication_lock:
            while True:
                with self._queue_lock:
                    if not self._pending:
                        return
                    item = self._pending.popleft()
                if item.latched and not self._superseded(item):
                    self._publish_latched(item)
                self._log_outcome(item.outcome)
                outcome = item.outcome
                self._publish_status("plan", "OK" if outcome.ok else "ERROR",
                                     outcome.summary() if outcome.ok else f"{outcome.code}: {outcome.message}",
                                     outcome.diagnostic_values(), item.header)

    def _publish_latched(self, item: Publication) -> None:
        """``~/plan`` (if not out yet), cloud, goal belief and markers of one outcome, stopping if superseded."""
        self._publish_path(item)
        header, plan = item.header, item.outcome.plan
        if plan is None:                                   # cleared: no plan for the active goal
            waypoints, covariances, uncertainty = np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros(0)
        else:
            waypoints, covariances, uncertainty = plan.waypoints, plan.covariances, plan.uncertainty
        if self._superseded(item):
            return
        self._covariance_pub.publish(covariances_to_cloud(header, waypoints, covariances, uncertainty))
        if plan is not None and not self._superseded(item):
            self._goal_belief_pub.publish(gaussian_to_pose_with_covariance_stamped(header, waypoints[-1],
                                                                                   covariances[-1]))
        if self.state.settings.publish_markers and not self._superseded(item):
            if self._markers_pub.get_subscription_count() > 0:
                self._publish_markers(item)
            else:
                with self._queue_lock:
                    self._stale_markers = item

    def _publish_markers(self, item: Publication) -> None:
        plan = item.outcome.plan
        waypoints, covariances = (np.zeros((0, 3)), np.zeros((0, 3, 3))) if plan is None else \
            (plan.waypoints, plan.covariances)
        with self._queue_lock:
            if self._stale_markers is not None and self._stale_markers.sequence <= item.sequence:
                self._stale_markers = None
        self._markers_pub.publish(covariance_markers(item.header, waypoints, covariances, sigmas=MARKER_SIGMAS))

    def _publish_stale_markers(self) -> None:
        """Markers of the latest latched outcome, skipped when nobody subscribed, once someone does."""
        with self._queue_lock:
            item = self._stale_markers
        if item is None or self._markers_pub.get_subscription_count() == 0:
            return
        with self._publication_lock:
            if not self._superseded(item) and self.state.settings.publish_markers:
                self._publish_markers(item)
            else:
                with self._queue_lock:
                    if self._stale_markers is item:
                        self._stale_markers = None

    def _log_outcome(self, outcome: PlanOutcome) -> None:
        logger = self.get_logger()
        if not outcome.ok:
            logger.warning(outcome.summary())
        elif outcome.trigger == "service":
            logger.debug(outcome.summary())
        else:
            logger.info(outcome.summary())

    def _publish_status(self, component: str, level: str, message: str, values: dict,
                        header: Optional[Header] = None) -> None:
        header = header or Header(stamp=self.get_clock().now().to_msg(), frame_id=self._frame_id)
        status = planning_status(f"{self.get_name()}: {component}", level, message, values)
        with self._diagnostics_lock:
            self._diagnostics_pub.publish(diagnostic_array(header, [status]))

    def _reject(self, what: str, error: Exception) -> None:
        self.rejected_inputs[what] += 1
        self.get_logger().warning(f"{what} message rejected, keeping the previous one: {error}")
        self._publish_status("inputs", "WARN", f"{what} rejected: {error}",
                             {"input": what, "reason": str(error), "rejected": self.rejected_inputs[what]})

    def _check_frame(self, frame: str, what: str) -> None:
        if frame and frame != self._frame_id:
            raise ValueError(f"INVALID_FRAME: {what} in frame {frame!r}, expected {self._frame_id!r}")

    # ------------------------------------------------------------- roadmap events
    def _queue_graph_event(self, event: GraphEvent) -> None:
        """From the build thread: hand the event to the executor."""
        if event.kind != "progress" and not self._closing:
            self._graph_events.append(event)
            self._trigger(self._graph_event_guard)

    def _handle_graph_events(self) -> None:
        swapped = None                                 # the newest roadmap swapped in
        while self._graph_events:
            event = self._graph_events.popleft()
            level = {"ready": "OK", "failed": "ERROR"}.get(event.kind, "OK")
            values: dict = {"event": event.kind, "generation": event.generation}
            if event.graph is not None:
                roadmap = event.graph.planner.roadmap
                values.update({"nodes": roadmap.node_count, "edges": roadmap.edge_count,
                               "bridge_nodes": roadmap.bridge_nodes, "build_s": event.graph.build_s})
            self._publish_status("roadmap", level, event.message, values)
            if event.kind == "ready":
                swapped = event.generation if swapped is None else max(swapped, event.generation)
        if swapped is not None:
            request = self.state.on_graph_ready(swapped)
            if request is not None:
                self._report(self.state.plan(request))

    def _log_long_build(self) -> None:
        status = self.state.keeper.status()
        if status.building is not None and status.build_elapsed_s >= BUILD_HEARTBEAT_S:
            self.get_logger().info(f"roadmap #{status.building} still building: {status.phase} done, "
                                   f"{status.build_elapsed_s:.0f} s so far")

    # ------------------------------------------------------------- parameters
    def _apply_parameters(self, changes: dict) -> Optional[str]:
        """A run-time change: the planner state applies it as a whole or raises ``ValueError`` (refused, with the reason)."""
        if self.state is None:                              # unconfigured: checked now, read at configure
            current = {name: self.get_parameter(name).value for name in self._schema.names}
            planner_settings_from({**current, **changes})
            return f"parameters {', '.join(sorted(changes))} set (read at configure)"
        update = self.state.update_parameters(changes)
        if not update.names:
            return None
        return (f"parameters {', '.join(update.names)} changed"
                + (f"; rebuilding the roadmap (#{update.rebuild_generation})"
                   if update.rebuild_generation is not None else ""))

    # ------------------------------------------------------------- helpers
    def _log(self, level: str, message: str) -> None:
        logger = self.get_logger()
        {"debug": logger.debug, "info": logger.info, "warning": logger.warning,
         "error": logger.error}.get(level, logger.info)(message)

    def _trigger(self, guard) -> None:
        try:
            guard.trigger()
        except Exception:  # noqa: BLE001 - the node is being destroyed
            pass

    def _guarded(self, what: str, callback: Callable) -> Callable:
        """``callback`` with every exception logged instead of raised (the node never dies from input)."""
        def run(*args):
            try:
                callback(*args)
            except Exception as error:  # noqa: BLE001
                if self.context.ok() and not self._closing:        # else: shutting down, publishers are gone
                    self.get_logger().error(f"{what}: internal error {type(error).__name__}: {error}")
        return run


def main(args=None) -> int:
    """Console entry point ``brm_planner``."""
    return run_node("brm_planner", PlannerNode, args,
                    make_executor=lambda: PromptMultiThreadedExecutor(num_threads=4))


if __name__ == "__main__":
    sys.exit(main())
