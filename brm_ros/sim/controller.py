"""Waypoint follower: turn toward the next waypoint, then drive straight.

This matches the planner's nominal motion (turn at a node, then a straight
edge). Each control period of length ``period`` it issues ``u = (D, 0, T)``:

* heading error ``e = wrap(atan2(Δy, Δx) - θ)`` toward the current waypoint;
* ``|e| > heading_tolerance``: turn in place, ``T = clip(e, ±max_turn_rate·period)``, ``D = 0``;
* otherwise drive, ``D = min(speed·period, distance)``, with the small heading
  correction ``T = clip(e, ...)``;
* a waypoint closer than ``waypoint_tolerance`` is reached and the next one
  becomes the target; after the last one the follower reports arrival and
  commands zeros (standing still).

Waypoint headings are ignored: the planner's path fixes positions only.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from brm_ros.core.motion_model import wrap_angle
from brm_ros.core.validation import finite_array, positive


@dataclass(frozen=True)
class FollowerParameters:
    """Limits and tolerances of the waypoint follower.

    Attributes
    ----------
    speed : float
        Nominal forward speed, m/s (> 0).
    max_turn_rate : float
        Largest turn rate, rad/s (> 0).
    waypoint_tolerance : float
        A waypoint within this distance (m, > 0) is reached.
    heading_tolerance : float
        Turn in place while the heading error exceeds this (rad, > 0).
    """

    speed: float = 0.5
    max_turn_rate: float = 1.0
    waypoint_tolerance: float = 0.1
    heading_tolerance: float = 0.05

    def __post_init__(self) -> None:
        for field in fields(self):
            positive(field.name, getattr(self, field.name))


def control_toward(pose, target, period: float, parameters: FollowerParameters) -> np.ndarray:
    """Control of one period that turns toward ``target`` or drives to it.

    Parameters
    ----------
    pose : array_like, shape (3,)
        Current pose (x, y, θ).
    target : array_like, shape (2,)
        Waypoint position.
    period : float
        Control period, seconds (> 0).
    parameters : FollowerParameters

    Returns
    -------
    ndarray, shape (3,)
        ``(D, 0, T)``; ``D = 0`` while turning in place.
    """
    pose = finite_array("pose", pose)
    target = finite_array("target", target)
    period = positive("period", period)
    offset = target[:2] - pose[:2]
    distance = float(np.hypot(*offset))
    error = float(wrap_angle(np.arctan2(offset[1], offset[0]) - pose[2]))
    max_turn = parameters.max_turn_rate * period
    turn = float(np.clip(error, -max_turn, max_turn))
    if abs(error) > parameters.heading_tolerance:
        return np.array([0.0, 0.0, turn])
    return np.array([min(parameters.speed * period, distance), 0.0, turn])


class WaypointFollower:
    """Stateful follower of a list of waypoints.

    Parameters
    ----------
    parameters : FollowerParameters
    period : float
        Control period, seconds (> 0).
    """

    def __init__(self, parameters: FollowerParameters, period: float) -> None:
        self.parameters = parameters
        self.period = positive("period", period)
        self._waypoints = np.zeros((0, 2))
        self._next = 0

    def set_path(self, waypoints) -> None:
        """Follow new waypoints from the first (replaces any previous path).

        Parameters
        ----------
        waypoints : array_like, shape (N, 2) or (N, 3)
            Positions (headings ignored), metres. ``N = 0`` stops the robot.
        """
        waypoints = finite_array("waypoints", waypoints)
        if waypoints.size == 0:
            waypoints = np.zeros((0, 2))
        if waypoints.ndim != 2 or waypoints.shape[1] not in (2, 3):
            raise ValueError(f"waypoints: expected shape (N, 2) or (N, 3), got {waypoints.shape}")
        self._waypoints = waypoints[:, :2].copy()
        self._next = 0

    @property
    def has_path(self) -> bool:
        """Whether a non-empty path was set."""
        return self._waypoints.shape[0] > 0

    @property
    def arrived(self) -> bool:
        """Whether every waypoint of a non-empty path has been reached."""
        return self.has_path and self._next >= self._waypoints.shape[0]

    @property
    def target(self) -> np.ndarray | None:
        """Current waypoint, shape (2,), or None when idle or arrived."""
        if self._next < self._waypoints.shape[0]:
            return self._waypoints[self._next].copy()
        return None

    @property
    def next_index(self) -> int:
        """Index of the current waypoint (= number of waypoints reached)."""
        return self._next

    def control(self, pose) -> np.ndarray:
        """Control of the next period, advancing past reached waypoints.

        Parameters
        ----------
        pose : array_like, shape (3,)
            Pose the follower steers on.

        Returns
        -------
        ndarray, shape (3,)
            ``(D, 0, T)``; zeros when idle or arrived.
        """
        pose = finite_array("pose", pose)
        tolerance = self.parameters.waypoint_tolerance
        while self._next < self._waypoints.shape[0] and \
                np.hypot(*(self._waypoints[self._next] - pose[:2])) < tolerance:
            self._next += 1
        if self._next >= self._waypoints.shape[0]:
            return np.zeros(3)
        return control_toward(pose, self._waypoints[self._next], self.period, self.parameters)
