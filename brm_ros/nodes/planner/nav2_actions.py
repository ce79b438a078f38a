"""Nav2's planner actions on ``brm_planner``: ``ComputePathToPose`` and ``ComputePathThroughPoses``.

Thin glue, only when ``nav2_msgs`` is importable (:data:`NAV2_AVAILABLE`;
without it :data:`NAV2_UNAVAILABLE_REASON` says why). A goal becomes one
:class:`~brm_ros.nodes.planner.outcomes.PlanRequest` (through poses: one per
leg), the planner state plans it in a worker thread while the goal's executor thread
watches for a cancel request, and the outcome goes through the node's
``report`` like a ``~/plan`` call: the same Path (poses and stamps), the
same companions (``~/plan_covariance``, ``~/goal_belief``, markers,
``/diagnostics``) with the Path's stamp. Error codes and ``planner_id``
follow :mod:`brm_ros.nodes.planner.nav2_protocol`.

Both servers are in one reentrant callback group: goals are served
concurrently (one executor thread each), and a cancel request is taken
while a goal plans. A canceled goal ends CANCELED at once; its plan, if the
search finishes later, is dropped.
"""
from __future__ import annotations

import concurrent.futures
from collections.abc import Callable
from typing import Any, Optional

from builtin_interfaces.msg import Duration
from nav_msgs.msg import Path
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from brm_ros.nodes.qos import KEEP_ALL_QOS
from brm_ros.nodes.planner.nav2_protocol import method_for_planner_id, nav2_error_name
from brm_ros.nodes.planner.outcomes import INACTIVE, INVALID_PLANNER, PlanOutcome, PlanRequest
from msg_adapters import pose_to_xytheta

try:
    from nav2_msgs.action import ComputePathThroughPoses, ComputePathToPose
except ImportError as _error:          # nav2_msgs is optional
    ComputePathToPose = ComputePathThroughPoses = None
    NAV2_AVAILABLE = False
    NAV2_UNAVAILABLE_REASON = (f"nav2_msgs is not importable ({_error}); install ros-<distro>-nav2-msgs or "
                               "../shared/nav2-tools")
else:
    NAV2_AVAILABLE = True
    NAV2_UNAVAILABLE_REASON = ""

#: A goal's executor thread looks for a cancel request this often while its plan runs [s].
CANCEL_POLL_S = 0.005
#: Planning threads (goals beyond this wait for one).
PLANNING_WORKERS = 4

#: ``report(outcome, publish) -> Path``: count the outcome and queue its companions and status (published
#: now, or with ``publish`` False at the next ``publish_queued()``); the Path of the result.
Report = Callable[[PlanOutcome, bool], Path]


def duration_from_seconds(seconds: float) -> Duration:
    """``builtin_interfaces/Duration`` of a non-negative number of seconds."""
    total_ns = max(0, int(round(float(seconds) * 1e9)))
    return Duration(sec=total_ns // 1_000_000_000, nanosec=total_ns % 1_000_000_000)


def resolved_name(node: Node, name: str) -> str:
    """``name`` as rcl resolves an action name of ``node`` (relative: in the node's namespace)."""
    resolve = getattr(node, "resolve_service_name", None)       # rclpy >= Humble; guarded all the same
    if resolve is not None:
        return resolve(name)
    if name.startswith("/"):
        return name
    return f"{node.get_namespace().rstrip('/')}/{name}"


#: What a goal gets between a lifecycle cleanup and the next configure (Nav2: UNKNOWN, as when inactive).
_UNCONFIGURED = PlanOutcome("action", INACTIVE, "unconfigured: configure and activate the node first")

class Nav2PlannerActions:
    """The ``ComputePathToPose`` and ``ComputePathThroughPoses`` servers of one planner node.

    Parameters
    ----------
    node : rclpy.node.Node
    state : PlannerState
        Plans the requests (``plan``, ``plan_through``).
    report : callable
        ``report(outcome, publish) -> Path`` (:data:`Report`).
    publish_queued : callable
        Publishes what ``report(outcome, False)`` queued; called once the
        goal's result has been sent (the companions cost a few milliseconds
        that the client would otherwise wait for, as with ``~/plan``).
    to_pose_name, through_poses_name : str
        Action names, resolved as Nav2 resolves them (relative: in the node's namespace).

    Raises
    ------
    RuntimeError
        ``nav2_msgs`` is not importable (check :data:`NAV2_AVAILABLE` first).
    """

    def __init__(self, node: Node, state: Any, report: Report, publish_queued: Callable[[], None],
                 to_pose_name: str = "compute_path_to_pose",
                 through_poses_name: str = "compute_path_through_poses") -> None:
        if not NAV2_AVAILABLE:
            raise RuntimeError(NAV2_UNAVAILABLE_REASON)
        self._node = node
        self._state = state
        self._report = report
        self._publish_queued = publish_queued
        self._pool = concurrent.futures.ThreadPoolExecutor(PLANNING_WORKERS, thread_name_prefix="brm_nav2_plan")
        group = ReentrantCallbackGroup()
        # KEEP_ALL on the goal, result and cancel services: a burst of goals beyond rclpy's default depth
        # of 10 would otherwise lose requests (as the ~/plan service keeps every request).
        common = dict(goal_callback=lambda goal: GoalResponse.ACCEPT,
                      cancel_callback=lambda goal_handle: CancelResponse.ACCEPT, callback_group=group,
                      goal_service_qos_profile=KEEP_ALL_QOS, result_service_qos_profile=KEEP_ALL_QOS,
                      cancel_service_qos_profile=KEEP_ALL_QOS)
        self.to_pose = ActionServer(node, ComputePathToPose, to_pose_name, self._guarded(self._execute_to_pose,
                                                                                        ComputePathToPose),
                                    **common)
        self.through_poses = ActionServer(node, ComputePathThroughPoses, through_poses_name,
                                          self._guarded(self._execute_through_poses, ComputePathThroughPoses),
                                          **common)
        #: The resolved action names (``/compute_path_to_pose`` in the root namespace).
        self.to_pose_name = resolved_name(node, to_pose_name)
        self.through_poses_name = resolved_name(node, through_poses_name)
        self.canceled = 0

    def attach(self, state: Any) -> None:
        """Serve goals from ``state`` (a new configure: the servers outlive a lifecycle cleanup)."""
        self._state = state

    def detach(self) -> None:
        """Refuse goals (INACTIVE, "unconfigured") until :meth:`attach`; the servers stay.

        A lifecycle cleanup detaches instead of destroying: rclpy's executor may be
        adding an action server to its wait set in another thread at that moment,
        and a destroyed one makes it raise (``action server pointer is invalid``).
        """
        self._state = None

    def destroy(self) -> None:
        """Destroy both servers and stop the planning threads (running plans finish, unread); with the node."""
        self._state = None
        for server in (self.to_pose, self.through_poses):
            server.destroy()
        self._pool.shutdown(wait=False, cancel_futures=True)

    # ------------------------------------------------------------- goals -> requests
    def _to_pose_request(self, goal) -> PlanRequest | PlanOutcome:
        try:
            method = method_for_planner_id(goal.planner_id)
        except ValueError as error:
            return PlanOutcome("action", INVALID_PLANNER, str(error))
        try:
            target = pose_to_xytheta(goal.goal.pose, field="goal.pose")
            start = pose_to_xytheta(goal.start.pose, field="start.pose") if goal.use_start else None
        except ValueError as error:
            return PlanOutcome("action", "INVALID_POSE", str(error))
        return PlanRequest("action", target[:2], goal.goal.header.frame_id, start,
                           goal.start.header.frame_id if goal.use_start else "", method)

    def _through_poses_requests(self, goal) -> list[PlanRequest] | PlanOutcome:
        try:
            method = method_for_planner_id(goal.planner_id)
        except ValueError as error:
            return PlanOutcome("action", INVALID_PLANNER, str(error))
        try:
            start = pose_to_xytheta(goal.start.pose, field="start.pose") if goal.use_start else None
            targets = [pose_to_xytheta(pose.pose, field=f"goals[{i}].pose") for i, pose in enumerate(goal.goals.goals)]
        except ValueError as error:
            return PlanOutcome("action", "INVALID_POSE", str(error))
        default_frame = goal.goals.header.frame_id
        return [PlanRequest("action", target[:2], pose.header.frame_id or default_frame,
                            start if i == 0 else None,
                            goal.start.header.frame_id if goal.use_start else "", method)
                for i, (target, pose) in enumerate(zip(targets, goal.goals.goals))]

    # ------------------------------------------------------------- execution
    def _execute_to_pose(self, goal_handle):
        request = self._to_pose_request(goal_handle.request)
        if isinstance(request, PlanOutcome):
            return self._finish(goal_handle, ComputePathToPose, request)
        state = self._state
        if state is None:
            return self._finish(goal_handle, ComputePathToPose, _UNCONFIGURED)
        return self._finish(goal_handle, ComputePathToPose, self._run(goal_handle, state.plan, request))

    def _execute_through_poses(self, goal_handle):
        legs = self._through_poses_requests(goal_handle.request)
        if isinstance(legs, PlanOutcome):
            return self._finish(goal_handle, ComputePathThroughPoses, legs)
        state = self._state
        if state is None:
            return self._finish(goal_handle, ComputePathThroughPoses, _UNCONFIGURED)
        return self._finish(goal_handle, ComputePathThroughPoses, self._run(goal_handle, state.plan_through, legs))

    def _run(self, goal_handle, plan: Callable, request) -> Optional[PlanOutcome]:
        """``plan(request)`` in a planning thread; None when the goal is canceled first."""
        future = self._pool.submit(plan, request)
        while True:
            try:
                return future.result(timeout=CANCEL_POLL_S)
            except concurrent.futures.TimeoutError:
                if goal_handle.is_cancel_requested:
                    return None

    def _finish(self, goal_handle, action, outcome: Optional[PlanOutcome]):
        """End the goal (succeeded, aborted or canceled) and return its result."""
        result = action.Result()
        if outcome is None:
            self.canceled += 1
            self._node.get_logger().info(f"{action.__name__} goal canceled")
            result.error_code = action.Result.UNKNOWN
            result.error_msg = "canceled"
            goal_handle.canceled()
            return result
        result.path = self._report(outcome, False)
        self._publish_after_result(action, goal_handle)
        result.planning_time = duration_from_seconds(outcome.planning_s)
        result.error_code = getattr(action.Result, nav2_error_name(outcome.code))
        result.error_msg = "" if outcome.ok else f"{outcome.code}: {outcome.message}"
        if outcome.ok:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return result

    def _publish_after_result(self, action, goal_handle) -> None:
        """Publish the queued companions once the result is sent (rclpy sends it from a done callback
        of the goal's result future, registered before this one); at once if that future is not found."""
        server = self.to_pose if action is ComputePathToPose else self.through_poses
        future = getattr(server, "_result_futures", {}).get(bytes(goal_handle.goal_id.uuid))   # rclpy internal
        if future is None:
            self._publish_queued()
        else:
            future.add_done_callback(lambda _: self._publish_queued())

    def _guarded(self, execute: Callable, action) -> Callable:
        """``execute`` that ends its goal aborted with UNKNOWN instead of raising (the node never dies)."""
        def run(goal_handle):
            try:
                return execute(goal_handle)
            except Exception as error:  # noqa: BLE001
                self._node.get_logger().error(f"{action.__name__}: internal error {type(error).__name__}: {error}")
                result = action.Result(error_code=action.Result.UNKNOWN,
                                       error_msg=f"INTERNAL_ERROR: {type(error).__name__}: {error}")
                try:
                    goal_handle.abort()
                except Exception:  # noqa: BLE001 - already ended
                    pass
                return result
        return run


__all__ = ["resolved_name", "CANCEL_POLL_S", "ComputePathThroughPoses", "ComputePathToPose", "NAV2_AVAILABLE",
           "NAV2_UNAVAILABLE_REASON", "Nav2PlannerActions", "duration_from_seconds"]
