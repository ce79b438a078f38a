"""ROS-free simulation of the robot the planner models.

* :mod:`.robot` — ground truth driven by the planner's motion model with noise
  drawn from its control-noise law, and drifting dead-reckoned odometry.
* :mod:`.uwb` — UWB range readings from the planner's range model, limited by
  range and walls.
* :mod:`.controller` — waypoint follower: turn toward the next waypoint, then drive.
* :mod:`.simulation` — the three stepped together, one control period at a time.
* :mod:`.settings` — the ``brm_sim`` parameters, validated.
"""
