"""Stateful EKF localizer: predict with odometry increments, update with ranges.

A thin wrapper (filterpy-like ``predict`` / ``update_range``) around the pure
functions of :mod:`brm_ros.core` and :mod:`.innovation`, with the same motion
and range models the planner uses, so the planner's predicted covariances are
what this filter would report along a plan::

    predict:  μ ← g(μ, u),  Σ ← G Σ Gᵀ + V W(u) Vᵀ      (core.motion_model, core.ekf)
    update:   ν = r - (d + μ_bias(d)),  Joseph update, gated on ν²/S ≤ gate

NLOS-aware (optional: an :class:`~.nlos.NlosModel` and a wall counter on the
map): a reading whose line from the mean to the beacon crosses ``k`` walls
expects ``h + k b`` with variance ``Q + k (b² + s²)`` (:mod:`.nlos`); the gate
then judges it against that.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from brm_ros.core.ekf import predict_covariance
from brm_ros.core.motion_model import ControlNoise, linearize_motion, wrap_angle
from brm_ros.core.range_model import RangeModel
from brm_ros.core.validation import covariance_array, finite_array, positive

from .innovation import RangeInnovation, apply_range_update, range_innovation_unchecked, within_gate
from .nlos import NlosModel, walls_to_beacon

#: Default gate: the 99.73 % (3σ) point of χ²(1).
DEFAULT_GATE = 9.0


@dataclass(frozen=True)
class RangeUpdateResult:
    """Outcome of :meth:`EkfLocalizer.update_range`.

    Attributes
    ----------
    accepted : bool
        False when the gate rejected the reading (the belief is unchanged).
    innovation : RangeInnovation
        Innovation, its variance and NIS at the prior belief.
    """

    accepted: bool
    innovation: RangeInnovation


class EkfLocalizer:
    """Planar EKF over (x, y, θ).

    Parameters
    ----------
    mean : array_like, shape (3,)
        Initial mean (x, y, θ), metres and radians.
    covariance : array_like, shape (3, 3)
        Initial covariance (symmetric PSD; may be singular).
    control_noise : ControlNoise
        Control-noise law W(u) for the prediction.
    range_model : RangeModel
        Bias and noise of the ranges.
    gate : float
        Mahalanobis gate on the NIS of a reading (χ² 1-dof threshold, finite,
        > 0; a huge value such as 1e12 is a plain, ungated EKF).
    nlos : NlosModel, optional
        Expected extra delay per wall; used with ``wall_count``.
    wall_count : callable, optional
        ``(points (P, 2), beacons (P, 2)) -> walls (P,)`` on the map
        (:func:`brm_ros.core.walls.grid_wall_count`); None: no map, no NLOS correction.
    """

    def __init__(self, mean, covariance, control_noise: ControlNoise, range_model: RangeModel,
                 gate: float = DEFAULT_GATE, nlos: Optional[NlosModel] = None, wall_count=None) -> None:
        self.control_noise = control_noise
        self.range_model = range_model
        self.gate = positive("gate", gate)
        self.nlos = nlos
        self.wall_count = wall_count
        self.reset(mean, covariance)

    def reset(self, mean, covariance) -> None:
        """Replace the belief.

        Parameters
        ----------
        mean : array_like, shape (3,)
        covariance : array_like, shape (3, 3)
        """
        mean = finite_array("mean", mean)
        if mean.shape != (3,):
            raise ValueError(f"mean: expected shape (3,), got {mean.shape}")
        covariance = covariance_array("covariance", covariance)
        self._mean = mean.copy()
        self._mean[2] = wrap_angle(self._mean[2])
        self._covariance = covariance.copy()

    @property
    def mean(self) -> np.ndarray:
        """Belief mean (x, y, θ), θ in (-π, π], shape (3,) (a copy)."""
        return self._mean.copy()

    @property
    def covariance(self) -> np.ndarray:
        """Belief covariance, shape (3, 3) (a copy)."""
        return self._covariance.copy()

    def predict(self, odometry_increment) -> None:
        """Propagate the belief by one odometry increment.

        Parameters
        ----------
        odometry_increment : array_like, shape (3,)
            ``(D, C, T)`` from :func:`~brm_ros.localization.odometry.odometry_increment`.
        """
        control = finite_array("odometry_increment", odometry_increment)
        if control.shape != (3,):
            raise ValueError(f"odometry_increment: expected shape (3,), got {control.shape}")
        mean, G, R = linearize_motion(self._mean, control, self.control_noise)
        self._covariance = predict_covariance(self._covariance, G, R)
        self._mean = mean

    def update_range(self, beacon_xy, reading: float) -> RangeUpdateResult:
        """Fuse one range reading, unless the gate rejects it.

        Parameters
        ----------
        beacon_xy : array_like, shape (2,)
            Position of the beacon that answered.
        reading : float
            Measured (biased) range, metres.

        Returns
        -------
        RangeUpdateResult
        """
        beacon = finite_array("beacon_xy", beacon_xy)
        if beacon.shape != (2,):
            raise ValueError(f"beacon_xy: expected shape (2,), got {beacon.shape}")
        reading = float(finite_array("reading", reading))
        extra_bias = extra_variance = 0.0
        if self.nlos is not None and self.wall_count is not None:
            extra_bias, extra_variance = self.nlos.moments(walls_to_beacon(self.wall_count, self._mean, beacon))
        # The reading is checked here, at the boundary; the belief is the filter's own, valid by construction.
        innovation = range_innovation_unchecked(self._mean, self._covariance, beacon, reading, self.range_model,
                                                extra_bias, extra_variance)
        if not within_gate(innovation.nis, self.gate):
            return RangeUpdateResult(False, innovation)
        self._mean, self._covariance = apply_range_update(self._mean, self._covariance, innovation)
        return RangeUpdateResult(True, innovation)
