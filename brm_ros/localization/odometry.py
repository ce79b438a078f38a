"""Odometry increments: the inverse of the motion model (doc/models.md).

The motion model moves a pose by ``u = (D, C, T)`` as "half the turn,
translate, the other half"::

    x' = x + D cos φ - C sin φ,   y' = y + D sin φ + C cos φ,   θ' = θ + T,
    φ = θ + T/2

so from two consecutive poses the control is recovered by

    T = wrap(θ' - θ),   φ = θ + T/2,
    D =  Δx cos φ + Δy sin φ,   C = -Δx sin φ + Δy cos φ.

``T`` is recovered in (-π, π]: a step turning by more than π is
indistinguishable from its complement. The increment is invariant to a rigid
motion of both poses, so the odometry frame's origin does not matter.
"""
from __future__ import annotations

import numpy as np

from brm_ros.core.motion_model import wrap_angle, wrap_angle_one
from brm_ros.core.validation import finite_array


def odometry_increment(previous_pose, current_pose) -> np.ndarray:
    """The control ``u`` with ``motion(previous_pose, u) == current_pose``.

    Parameters
    ----------
    previous_pose : array_like, shape (..., 3)
        Earlier odometry poses (x, y, θ).
    current_pose : array_like, shape (..., 3)
        Later odometry poses, same frame.

    Returns
    -------
    ndarray, shape (..., 3)
        ``(D, C, T)``, metres and radians, ``T`` in (-π, π].
    """
    previous_pose = finite_array("previous_pose", previous_pose, trailing_shape=(3,))
    current_pose = finite_array("current_pose", current_pose, trailing_shape=(3,))
    if previous_pose.shape == current_pose.shape == (3,):
        return _one_increment(previous_pose.tolist(), current_pose.tolist())
    turn = wrap_angle(current_pose[..., 2] - previous_pose[..., 2])
    half_way = previous_pose[..., 2] + 0.5 * turn
    dx = current_pose[..., 0] - previous_pose[..., 0]
    dy = current_pose[..., 1] - previous_pose[..., 1]
    cos_h, sin_h = np.cos(half_way), np.sin(half_way)
    return np.stack([dx * cos_h + dy * sin_h, -dx * sin_h + dy * cos_h, turn], axis=-1)


def _one_increment(previous_pose: list, current_pose: list) -> np.ndarray:
    """:func:`odometry_increment` of one pair, on Python floats: the same operations (numpy's cos and sin), ~5x faster.

    The localizer calls this on every odometry message, where numpy's
    per-call overhead on 0-d arrays was most of the cost.
    """
    x0, y0, theta0 = previous_pose
    x1, y1, theta1 = current_pose
    turn = wrap_angle_one(theta1 - theta0)
    half_way = theta0 + 0.5 * turn
    dx, dy = x1 - x0, y1 - y0
    cos_h, sin_h = float(np.cos(half_way)), float(np.sin(half_way))
    return np.array((dx * cos_h + dy * sin_h, -dx * sin_h + dy * cos_h, turn))
