"""brm_ros: belief-space planning with the Belief Roadmap (Prentice & Roy, IJRR 2009) for ROS 2.

The Python front door (no ROS needed)::

    from brm_ros import BeliefPlanner
    planner = BeliefPlanner.from_files("map.yaml", "beacons.yaml", seed=5)
    plan = planner.plan(start=(3.0, 12.0, 0.0), goal=(37.0, 12.0))
"""
from brm_ros.planning.errors import FailureCode, PlanningError
from brm_ros.planning.search.plan import Plan
from brm_ros.planning.planner import BeliefPlanner

__all__ = ["BeliefPlanner", "FailureCode", "Plan", "PlanningError"]
