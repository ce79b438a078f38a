"""The ``brm_planner`` node: its ROS glue and the ROS-free state machine behind it.

* :mod:`.node` — :class:`PlannerNode`, the lifecycle node (topics, services, parameters, diagnostics).
* :mod:`.nav2_actions` — Nav2's ``ComputePathToPose`` / ``ComputePathThroughPoses`` servers.
* :mod:`.state` — :class:`PlannerState`: settings, world, goal, belief, replanning (no ROS).
* :mod:`.settings` — the node's parameters as typed settings.
* :mod:`.outcomes` — what a request is and what it gives (no ROS).
* :mod:`.graph_keeper` — the roadmap rebuilt or updated in the background.
* :mod:`.nav2_protocol` — Nav2's planner ids and error codes in the planner's terms (no ROS).

Nothing is imported here, so that the ROS-free modules load without rclpy.
"""
