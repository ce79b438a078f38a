"""What Nav2's planner actions mean to ``brm_planner`` (no ROS): planner ids and error codes.

Nav2's ``planner_server`` serves ``nav2_msgs/action/ComputePathToPose`` and
``ComputePathThroughPoses``; a goal names its planner plugin by
``planner_id`` and a result carries one of the action's error codes. This
module maps both onto the planner's own terms, by name, so that it needs no
``nav2_msgs`` import: :mod:`brm_ros.nodes.planner.nav2_actions` looks the numbers up
on the result class (``ComputePathToPose.Result.NO_VALID_PATH`` = 208,
``ComputePathThroughPoses.Result.NO_VALID_PATH`` = 308).
"""
from __future__ import annotations

from typing import Optional

from brm_ros.nodes.planner.outcomes import (INACTIVE, INTERNAL_ERROR, INVALID_FRAME, INVALID_PLANNER, NO_BEACONS,
                                         NO_BELIEF, NO_MAP, OK, ROADMAP_BUILDING, ROADMAP_FAILED)
from brm_ros.planning.search.dispatch import METHODS

#: The ``planner_id`` of Nav2's default planner configuration (``planner_plugins: ["GridBased"]``).
NAV2_DEFAULT_PLANNER_ID = "GridBased"
#: ``planner_id`` values that select the configured ``search.method``.
DEFAULT_PLANNER_IDS = ("", NAV2_DEFAULT_PLANNER_ID)
#: No via poses in a ``ComputePathThroughPoses`` goal (Nav2's NO_VIAPOINTS_GIVEN).
NO_VIAPOINTS_GIVEN = "NO_VIAPOINTS_GIVEN"

#: The node's failure code -> the name of the Nav2 error code (the rest is UNKNOWN).
NAV2_ERROR_NAMES = {
    OK: "NONE",
    INVALID_PLANNER: "INVALID_PLANNER",
    "UNKNOWN_METHOD": "INVALID_PLANNER",
    NO_BELIEF: "TF_ERROR",            # Nav2 looks the robot pose up in TF; here it is the latest belief
    INVALID_FRAME: "TF_ERROR",        # a pose in another frame: Nav2 would transform it, there is no tf2 here
    "START_OUTSIDE_MAP": "START_OUTSIDE_MAP",
    "GOAL_OUTSIDE_MAP": "GOAL_OUTSIDE_MAP",
    "START_OCCUPIED": "START_OCCUPIED",
    "GOAL_OCCUPIED": "GOAL_OCCUPIED",
    "TIMEOUT": "TIMEOUT",
    "NO_VALID_PATH": "NO_VALID_PATH",
    NO_VIAPOINTS_GIVEN: NO_VIAPOINTS_GIVEN,
}
#: Failure codes answered with UNKNOWN (documentation; anything not in :data:`NAV2_ERROR_NAMES` is).
UNKNOWN_CAUSES = (NO_MAP, NO_BEACONS, ROADMAP_BUILDING, ROADMAP_FAILED, INACTIVE, INTERNAL_ERROR,
                  "INVALID_POSE", "INVALID_START_COVARIANCE", "INVALID_PARAMETER")


def method_for_planner_id(planner_id: str) -> Optional[str]:
    """The search method a Nav2 ``planner_id`` selects.

    Parameters
    ----------
    planner_id : str
        ``""`` or ``GridBased`` (Nav2's default id): the configured
        ``search.method``; ``brm``, ``brm-ekf``, ``minmax``, ``shortest``,
        ``exact``, ``bounded`` (with the node's ``search.max_position_sigma``):
        that method.

    Returns
    -------
    str or None
        The method, or None for the configured one.

    Raises
    ------
    ValueError
        Any other id (the goal is answered with INVALID_PLANNER and this message).
    """
    if planner_id in DEFAULT_PLANNER_IDS:
        return None
    if planner_id in METHODS:
        return planner_id
    raise ValueError(f"unknown planner_id {planner_id!r}: brm_planner knows "
                     f"{', '.join(repr(i) for i in DEFAULT_PLANNER_IDS)} (the configured search.method) and "
                     f"{', '.join(METHODS)}")


def nav2_error_name(code: str) -> str:
    """The name of the Nav2 error code for the node's failure code (``UNKNOWN`` for the rest)."""
    return NAV2_ERROR_NAMES.get(code, "UNKNOWN")


__all__ = ["DEFAULT_PLANNER_IDS", "NAV2_DEFAULT_PLANNER_ID", "NAV2_ERROR_NAMES", "NO_VIAPOINTS_GIVEN",
           "UNKNOWN_CAUSES", "method_for_planner_id", "nav2_error_name"]
