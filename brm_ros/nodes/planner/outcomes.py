"""What a planning request is and what it gives: the node's requests, outcomes and failure codes (no ROS).

Failure codes (``PlanOutcome.code``) are those of
:class:`~brm_ros.planning.errors.PlanningError` and the node's own below.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Optional

import numpy as np

from brm_ros.core.motion_model import wrap_angle
from brm_ros.core.validation import finite_array
from brm_ros.planning.planner import SearchParams
from brm_ros.planning.search.dispatch import Plan


# --------------------------------------------------------------------------- failure codes
#: No map received (``/map``) or loaded (``map_yaml``) yet.
NO_MAP = "NO_MAP"
#: A map but no beacons yet (``/beacons``, ``beacons_yaml`` or ``beacons``).
NO_BEACONS = "NO_BEACONS"
#: Map and beacons are known but the first roadmap is still being built.
ROADMAP_BUILDING = "ROADMAP_BUILDING"
#: Every roadmap build so far failed (the message says why).
ROADMAP_FAILED = "ROADMAP_FAILED"
#: The request starts "from the current belief" but none was received.
NO_BELIEF = "NO_BELIEF"
#: A pose in a frame other than ``frame_id`` (there is no tf2 lookup).
INVALID_FRAME = "INVALID_FRAME"
#: A bug, reported instead of crashing the node.
INTERNAL_ERROR = "INTERNAL_ERROR"
#: The node is not serving (lifecycle state inactive or unconfigured).
INACTIVE = "INACTIVE"
#: ``PlanRequest.method`` names no search method (a Nav2 ``planner_id`` brm_planner does not know).
INVALID_PLANNER = "INVALID_PLANNER"
#: ``PlanOutcome.code`` of a plan.
OK = "OK"

#: What caused a plan: a ``~/plan`` service call, a Nav2 action goal
#: (``compute_path_to_pose``, ``compute_path_through_poses``), a ``/goal_pose``,
#: a new roadmap with an active goal, or a new belief with ``replan_on_belief``.
TRIGGERS = ("service", "action", "goal", "roadmap", "belief")
#: Triggers of one-off queries: answered to the caller, never the active goal's plan.
QUERY_TRIGGERS = ("service", "action")


# --------------------------------------------------------------------------- requests and outcomes
@dataclass(frozen=True)
class Belief:
    """A Gaussian belief over (x, y, θ)."""

    mean: np.ndarray
    covariance: np.ndarray


@dataclass(frozen=True)
class PlanRequest:
    """One planning request.

    Attributes
    ----------
    trigger : str
        One of :data:`TRIGGERS`.
    goal_xy : ndarray, shape (2,)
    goal_frame : str
        "" means ``frame_id``.
    start_pose : ndarray, shape (3,), optional
        None: start from the current belief (mean and covariance).
    start_frame : str
        Frame of ``start_pose`` ("" means ``frame_id``).
    method : str, optional
        Search method for this request only (None: ``search.method``).
    start_covariance : ndarray, shape (3, 3), optional
        Σ0 of ``start_pose`` for this request only (None: the nearby belief's,
        else ``default_start_covariance``); a leg of a path through poses
        starts with the previous leg's predicted covariance.
    """

    trigger: str
    goal_xy: np.ndarray
    goal_frame: str = ""
    start_pose: Optional[np.ndarray] = None
    start_frame: str = ""
    method: Optional[str] = None
    start_covariance: Optional[np.ndarray] = None


@dataclass(frozen=True)
class PlanOutcome:
    """The answer to a :class:`PlanRequest`: a plan, or a failure code and reason.

    Attributes
    ----------
    trigger : str
    code : str
        :data:`OK` or a failure code (module docstring).
    message : str
        One line for the log and ``/diagnostics``.
    plan : Plan, optional
    arrival_s : ndarray, shape (K,), optional
        Expected time of arrival at each waypoint after the start [s].
    start_pose, start_covariance : ndarray, optional
        The start belief used.
    start_source : str
        ``belief`` or ``default_start_covariance``.
    generation : int, optional
        Of the graph used.
    planning_s : float
        Attaching start and goal plus the search.
    search : SearchParams, optional
    """

    trigger: str
    code: str
    message: str
    plan: Optional[Plan] = None
    arrival_s: Optional[np.ndarray] = None
    start_pose: Optional[np.ndarray] = None
    start_covariance: Optional[np.ndarray] = None
    start_source: str = ""
    generation: Optional[int] = None
    planning_s: float = 0.0
    search: Optional[SearchParams] = None

    @property
    def ok(self) -> bool:
        return self.code == OK

    def summary(self) -> str:
        """The one log line of this outcome."""
        if not self.ok:
            return f"plan ({self.trigger}) failed [{self.code}]: {self.message}"
        plan = self.plan
        return (f"plan ({self.trigger}) {plan.method}: {len(plan.waypoints)} waypoints, {plan.length_m:.2f} m, "
                f"goal {self.search.measure} {plan.goal_uncertainty:.4g}, {self.planning_s * 1e3:.1f} ms "
                f"on roadmap #{self.generation}")

    def diagnostic_values(self) -> dict:
        """Key/values for the ``/diagnostics`` status."""
        values: dict = {"code": self.code, "trigger": self.trigger}
        if self.generation is not None:
            values["roadmap"] = self.generation
        if not self.ok:
            values["reason"] = self.message
            return values
        plan = self.plan
        sigma_x, sigma_y = np.sqrt(np.maximum(np.diag(plan.goal_covariance)[:2], 0.0))
        values.update({
            "method": plan.method,
            "measure": f"{self.search.measure} ({self.search.measure_block})",
            "start_covariance": self.start_source,
            "waypoints": len(plan.waypoints),
            "length_m": float(plan.length_m),
            "duration_s": float(self.arrival_s[-1]),
            "goal_uncertainty": float(plan.goal_uncertainty),
            "goal_sigma_x_m": float(sigma_x),
            "goal_sigma_y_m": float(sigma_y),
            "planning_ms": self.planning_s * 1e3,
            "search_ms": plan.search_s * 1e3,
            "expansions": int(plan.expansions),
        })
        return values


def arrival_times(waypoints: np.ndarray, nominal_speed: float, nominal_turn_rate: float = 0.0) -> np.ndarray:
    """Expected arrival time at each waypoint when driving at a nominal speed.

    Parameters
    ----------
    waypoints : array_like, shape (K, 3)
        ``[x, y, θ]``; θ of a waypoint is the heading on arrival (the start's is its own).
    nominal_speed : float
        [m/s], > 0.
    nominal_turn_rate : float
        [rad/s]; turning in place from one heading to the next takes
        ``|Δθ| / nominal_turn_rate`` (0: turns take no time).

    Returns
    -------
    ndarray, shape (K,)
        Seconds after the start, ``0`` first, non-decreasing.
    """
    waypoints = finite_array("waypoints", waypoints, trailing_shape=(3,)).reshape(-1, 3)
    if not nominal_speed > 0:
        raise ValueError(f"nominal_speed: must be > 0, got {nominal_speed!r}")
    if len(waypoints) == 0:
        return np.zeros(0)
    legs = np.linalg.norm(np.diff(waypoints[:, :2], axis=0), axis=1) / nominal_speed
    if nominal_turn_rate > 0:
        legs = legs + np.abs(wrap_angle(np.diff(waypoints[:, 2]))) / nominal_turn_rate
    return np.concatenate([[0.0], np.cumsum(legs)])


#: ``log(level, message)`` with level ``debug``, ``info``, ``warning`` or ``error``.
Log = Callable[[str, str], None]
