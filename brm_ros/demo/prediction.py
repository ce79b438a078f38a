"""Predicted vs executed localisation along a plan, by distance travelled.

The planner predicts a covariance after every EKF step of a plan (turns in
place and 0.2 m drives, :func:`brm_ros.planning.planner.plan_steps`). An
executed run gives, every control period, the true pose, the localizer's
belief (mean and covariance) and the waypoint the follower steers to. Both are
put on one abscissa, the distance ``s`` travelled along the plan's polyline:

* predicted: ``s`` grows with every drive step; a turn in place keeps ``s``
  (the covariance changes at one ``s``: the profile has vertical steps);
* executed: the robot's position projected onto the leg it is driving (from
  the waypoint it last reached to the one it steers to), made non-decreasing.
  Projection rather than odometer distance, because the follower cuts corners
  by up to its 0.1 m waypoint tolerance at every node, so the odometer drifts
  ahead of or behind the plan's ``s``.

The scalar compared is σ = sqrt(tr Σ_xy), in metres: the rms position error a
consistent Gaussian belief describes (E|true − believed|² = tr Σ_xy).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

#: Two abscissae closer than this are the same place along the path (m).
S_TOLERANCE = 1e-6


def position_sigma(covariances) -> np.ndarray:
    """sqrt(tr Σ_xy) of covariances of shape (..., 3, 3); shape (...)."""
    covariances = np.asarray(covariances, float)
    return np.sqrt(covariances[..., 0, 0] + covariances[..., 1, 1])


@dataclass(frozen=True)
class PredictedProfile:
    """The planner's prediction after every EKF step, with the start first.

    Attributes
    ----------
    s : ndarray, shape (n + 1,)
        Distance driven along the plan after each step (0 for the start), m.
    positions : ndarray, shape (n + 1, 2)
        Mean position after each step.
    covariances : ndarray, shape (n + 1, 3, 3)
        Predicted covariance after each step (Σ0 first).
    turning : ndarray of bool, shape (n + 1,)
        The step is a turn in place (False for the start entry).
    reads : ndarray of bool, shape (n + 1,)
        A UWB sweep with at least one beacon in range follows the step.
    readings : ndarray of int, shape (n + 1,)
        Beacons read after the step.
    waypoint_s : ndarray, shape (K,)
        ``s`` of every waypoint (0 for the start).
    """

    s: np.ndarray
    positions: np.ndarray
    covariances: np.ndarray
    turning: np.ndarray
    reads: np.ndarray
    readings: np.ndarray
    waypoint_s: np.ndarray

    @property
    def sigma(self) -> np.ndarray:
        """sqrt(tr Σ_xy) after each step, m."""
        return position_sigma(self.covariances)

    @property
    def length(self) -> float:
        """Distance driven along the plan, m."""
        return float(self.s[-1])

    def index_at(self, s) -> np.ndarray:
        """Index of the prediction a robot carries on *arriving* at ``s``.

        The last step ending at or before ``s``, except that turns in place at
        ``s`` itself are not yet made (the robot arrives at a node before it
        turns there). Shape of ``s``, int.
        """
        s = np.atleast_1d(np.asarray(s, float))
        done = self.s[None, :] <= s[:, None] + S_TOLERANCE
        turning_here = self.turning[None, :] & (self.s[None, :] > s[:, None] - S_TOLERANCE)
        eligible = done & ~turning_here
        eligible[:, 0] = True                       # the start is always known
        return eligible.shape[1] - 1 - np.argmax(eligible[:, ::-1], axis=1)

    def sigma_at(self, s) -> np.ndarray:
        """Predicted σ on arriving at ``s`` (see :meth:`index_at`), m."""
        return self.sigma[self.index_at(s)]


def predicted_profile(query, plan) -> PredictedProfile:
    """:class:`PredictedProfile` of a plan from its EKF steps (:func:`~brm_ros.planning.planner.plan_steps`).

    Parameters
    ----------
    query : brm_ros.planning.roadmap.query.Query
        The query the plan was searched on.
    plan : brm_ros.planning.search.dispatch.Plan

    Returns
    -------
    PredictedProfile
    """
    from brm_ros.planning.planner import plan_steps

    steps = plan_steps(query, plan)
    before = np.array([step["pose_before"] for step in steps], float).reshape(-1, 3)
    after = np.array([step["pose_after"] for step in steps], float).reshape(-1, 3)
    turning = np.array([step["kind"] == "turn" for step in steps], bool)
    driven = np.where(turning, 0.0, np.linalg.norm(after[:, :2] - before[:, :2], axis=1))
    readings = np.array([len(step["visible_beacons"]) for step in steps], int)
    start = np.asarray(plan.waypoints[0, :2], float)
    legs = np.linalg.norm(np.diff(plan.waypoints[:, :2], axis=0), axis=1)
    return PredictedProfile(
        s=np.concatenate([[0.0], np.cumsum(driven)]),
        positions=np.vstack([start, after[:, :2]]),
        covariances=np.concatenate([np.asarray(plan.covariances[:1], float),
                                    np.array([step["covariance"] for step in steps], float).reshape(-1, 3, 3)]),
        turning=np.concatenate([[False], turning]),
        reads=np.concatenate([[False], readings > 0]),
        readings=np.concatenate([[0], readings]),
        waypoint_s=np.concatenate([[0.0], np.cumsum(legs)]),
    )


@dataclass(frozen=True)
class Trace:
    """One executed run, one entry per control period.

    Attributes
    ----------
    truth : ndarray, shape (T, 3)
        True pose.
    belief : ndarray, shape (T, 3)
        Localizer mean.
    covariance : ndarray, shape (T, 3, 3)
        Localizer covariance.
    target : ndarray of int, shape (T,)
        Waypoint the follower steers to from this state (= waypoints reached;
        K once it has arrived).
    """

    truth: np.ndarray
    belief: np.ndarray
    covariance: np.ndarray
    target: np.ndarray

    @property
    def error(self) -> np.ndarray:
        """|true − believed| position, m, shape (T,)."""
        return np.linalg.norm(self.truth[:, :2] - self.belief[:, :2], axis=1)

    @property
    def sigma(self) -> np.ndarray:
        """The localizer's own sqrt(tr Σ_xy), m, shape (T,)."""
        return position_sigma(self.covariance)


def targets_from_follower_indices(indices) -> np.ndarray:
    """Target of each state from ``follower.next_index`` read after each step.

    The follower advances its index inside ``control(pose)`` from the pose
    *before* the step, so the index read after step ``i + 1`` is the target of
    the state after step ``i``. The last state keeps the last index.

    Parameters
    ----------
    indices : array_like of int, shape (T,)
        ``next_index`` after each of the T steps that produced the T states.

    Returns
    -------
    ndarray of int, shape (T,)
    """
    indices = np.asarray(indices, int).reshape(-1)
    return np.append(indices[1:], indices[-1:]) if indices.size else indices


def path_progress(waypoints, positions, target) -> np.ndarray:
    """Distance along the plan's polyline of each executed position, non-decreasing.

    Parameters
    ----------
    waypoints : array_like, shape (K, 2) or (K, 3)
    positions : array_like, shape (T, 2) or (T, 3)
    target : array_like of int, shape (T,)
        Waypoint steered to; the position is projected onto the leg
        ``target − 1 → target`` (clipped to the leg; the last leg after arrival).

    Returns
    -------
    ndarray, shape (T,)
    """
    points = np.asarray(waypoints, float)[:, :2]
    positions = np.asarray(positions, float)[:, :2]
    if len(points) < 2:
        return np.zeros(len(positions))
    leg = np.clip(np.asarray(target, int) - 1, 0, len(points) - 2)
    start, end = points[leg], points[leg + 1]
    length = np.linalg.norm(end - start, axis=1)
    direction = (end - start) / np.maximum(length, 1e-12)[:, None]
    along = np.clip(np.einsum("ij,ij->i", positions - start, direction), 0.0, length)
    cumulative = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    return np.maximum.accumulate(cumulative[leg] + along)


def states_at(progress, s) -> np.ndarray:
    """Index of the first state with ``progress >= s`` (the last state if never). Shape of ``s``."""
    progress = np.asarray(progress, float)
    index = np.searchsorted(progress, np.atleast_1d(np.asarray(s, float)) - S_TOLERANCE, side="left")
    return np.minimum(index, len(progress) - 1)


def arrival_states(trace: Trace, waypoint_count: int) -> np.ndarray:
    """State index at which the follower has reached each waypoint (before it turns there).

    The first state whose target is past waypoint ``k``; the last state for a
    waypoint never reached. Shape (K,), int.
    """
    k = np.arange(waypoint_count)
    index = np.searchsorted(trace.target, k, side="right")
    return np.minimum(index, len(trace.target) - 1)


@dataclass(frozen=True)
class AlongPath:
    """Prediction vs execution over several runs at common abscissae ``s``.

    Attributes
    ----------
    s : ndarray, shape (P,)
    predicted : ndarray, shape (P,)
        Planner's σ on arriving at ``s``.
    localizer_rms : ndarray, shape (P,)
        sqrt(mean over runs of the localizer's tr Σ_xy): what it believes its rms error is.
    error_rms : ndarray, shape (P,)
        rms over runs of |true − believed|.
    error_low, error_high : ndarray, shape (P,)
        10th / 90th percentile of |true − believed| over runs (one run: both equal it).
    runs : int
    """

    s: np.ndarray
    predicted: np.ndarray
    localizer_rms: np.ndarray
    error_rms: np.ndarray
    error_low: np.ndarray
    error_high: np.ndarray
    runs: int

    @property
    def ratio(self) -> np.ndarray:
        """Predicted σ / rms |true − believed| at each ``s``."""
        return self.predicted / self.error_rms


def along_path(profile: PredictedProfile, waypoints, traces: Sequence[Trace], s) -> AlongPath:
    """Compare a plan's prediction with executed runs at distances ``s`` along it.

    Parameters
    ----------
    profile : PredictedProfile
    waypoints : array_like, shape (K, 2) or (K, 3)
        The plan's waypoints (what the follower drove).
    traces : sequence of Trace
        Executions of that plan.
    s : array_like, shape (P,)
        Where to compare, m (each run contributes its first state at or past
        ``s``; at the plan's end, its last state: the arrival, since the
        follower stops up to its tolerance short of the goal).

    Returns
    -------
    AlongPath
    """
    s = np.asarray(s, float).reshape(-1)
    errors, variances = [], []
    at_end = s >= profile.length - S_TOLERANCE
    for trace in traces:
        index = states_at(path_progress(waypoints, trace.truth, trace.target), s)
        index[at_end] = len(trace.target) - 1
        errors.append(trace.error[index])
        variances.append(trace.sigma[index] ** 2)
    errors, variances = np.array(errors), np.array(variances)
    return AlongPath(s, profile.sigma_at(s), np.sqrt(variances.mean(axis=0)),
                     np.sqrt(np.mean(errors ** 2, axis=0)), np.percentile(errors, 10, axis=0),
                     np.percentile(errors, 90, axis=0), len(traces))


def waypoint_profile(waypoints, covariances) -> PredictedProfile:
    """A coarse :class:`PredictedProfile` from a plan's waypoints only (no EKF steps between them).

    For a plan known only from its published path and per-waypoint
    covariances; σ(s) is then known at the waypoints alone.
    """
    points = np.asarray(waypoints, float)[:, :2]
    covariances = np.asarray(covariances, float).reshape(-1, 3, 3)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    none = np.zeros(len(points), bool)
    return PredictedProfile(s, points.copy(), covariances.copy(), none, none.copy(), np.zeros(len(points), int),
                            s.copy())
