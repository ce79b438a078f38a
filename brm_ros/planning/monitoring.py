"""How far the robot's belief has left the plan's prediction (for replanning in the loop).

A plan predicts, at each waypoint, a covariance Σ_pred of the position. While
the plan is executed, the localizer's belief N(μ, Σ) should stay inside it:

* the mean should lie near the planned path: the squared Mahalanobis distance
  d² = eᵀ Σ_pred⁻¹ e of e = μ − (closest point of the path), with Σ_pred
  interpolated along the closest segment, is χ²(2)-distributed when the
  prediction holds;
* the belief should be no more uncertain than predicted: the largest
  generalised eigenvalue of (Σ, Σ_pred), i.e. the largest ratio of variances
  in any direction, should not exceed 1 by much.

Both in the x, y block; pure numpy.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigh

from brm_ros.core.validation import covariance_array, finite_array


@dataclass(frozen=True)
class Deviation:
    """Belief vs plan.

    Attributes
    ----------
    mahalanobis2 : float
        d² of the belief mean from the closest point of the path.
    covariance_ratio : float
        Largest variance ratio of the belief to the prediction.
    segment : int
        Index of the closest path segment (waypoints segment..segment + 1).
    """

    mahalanobis2: float
    covariance_ratio: float
    segment: int


def plan_deviation(waypoints, covariances, mean, covariance) -> Deviation:
    """Compare a belief with a plan's predicted covariances.

    Parameters
    ----------
    waypoints : array_like, shape (K, 2) or (K, 3)
        Planned poses (K >= 1).
    covariances : array_like, shape (K, 3, 3) or (K, 2, 2)
        Predicted covariance at each waypoint.
    mean : array_like, shape (2,) or (3,)
        Belief mean.
    covariance : array_like, shape (3, 3) or (2, 2)
        Belief covariance.

    Returns
    -------
    Deviation
    """
    points = finite_array("waypoints", waypoints)[:, :2]
    predicted = covariance_array("covariances", np.asarray(covariances, float)[:, :2, :2], dim=2)
    position = finite_array("mean", mean).reshape(-1)[:2]
    belief = covariance_array("covariance", np.asarray(covariance, float)[:2, :2], dim=2)
    if len(points) == 1:
        starts, ends = points, points
    else:
        starts, ends = points[:-1], points[1:]
    delta = ends - starts
    length2 = np.einsum("ij,ij->i", delta, delta)
    t = np.clip(np.einsum("ij,ij->i", position - starts, delta) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    closest = starts + t[:, None] * delta
    segment = int(np.argmin(np.linalg.norm(position - closest, axis=1)))
    lower = predicted[min(segment, len(predicted) - 1)]
    upper = predicted[min(segment + 1, len(predicted) - 1)]
    expected = (1 - t[segment]) * lower + t[segment] * upper
    # A singular prediction (a perfectly known pose) gets a tiny floor instead of an inverse of 0.
    expected = expected + 1e-12 * np.eye(2) * max(1.0, np.trace(expected))
    error = position - closest[segment]
    mahalanobis2 = float(error @ np.linalg.solve(expected, error))
    ratio = float(eigh(belief, expected, eigvals_only=True)[-1])
    return Deviation(mahalanobis2, ratio, segment)
