"""Range innovation, its covariance and Mahalanobis gating, as pure functions.

For a reading ``r`` of a beacon at ``b`` and a belief ``N(μ, Σ)``, with the
bias-corrected expectation of the range model (doc/models.md)::

    d = |μ_xy - b|,   h = d + μ_bias(d),   ν = r - h,
    H = (1 + μ_m) [cos β, sin β, 0],   Q = σ_bias(d)²,
    S = H Σ Hᵀ + Q,   NIS = ν² / S.

For a consistent filter NIS ~ χ²(1); a reading whose NIS exceeds the gate
(9.0 ⇔ 3σ, 0.27 % of valid readings) is rejected as an outlier.

A reading known to pass walls (:mod:`.nlos`) expects the extra NLOS mean and
variance on top: ``h += extra_bias``, ``Q += extra_variance``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from brm_ros.core.motion_model import wrap_angle
from brm_ros.core.range_model import MIN_BEARING_DISTANCE, RangeModel, range_jacobians
from brm_ros.core.validation import covariance_array, finite_array


@dataclass(frozen=True)
class RangeInnovation:
    """Everything the update and the gate need about one reading.

    Attributes
    ----------
    innovation : float
        ν = r - h(μ), metres.
    H : ndarray, shape (1, 3)
        Measurement Jacobian at the mean.
    Q : ndarray, shape (1,)
        Reading variance σ_bias(d)², m².
    S : float
        Innovation variance H Σ Hᵀ + Q, m².
    nis : float
        Normalised innovation squared ν² / S.
    """

    innovation: float
    H: np.ndarray
    Q: np.ndarray
    S: float
    nis: float


def range_innovation(mean, covariance, beacon_xy, reading: float, model: RangeModel,
                     extra_bias: float = 0.0, extra_variance: float = 0.0) -> RangeInnovation:
    """Innovation of one range reading against the belief.

    Parameters
    ----------
    mean : array_like, shape (3,)
    covariance : array_like, shape (3, 3)
    beacon_xy : array_like, shape (2,)
    reading : float
        Measured (biased) range, metres.
    model : RangeModel
    extra_bias : float
        Mean of the reading beyond the line-of-sight model's, m (NLOS; 0: none).
    extra_variance : float
        Variance beyond the model's σ_bias(d)², m² (>= 0).

    Returns
    -------
    RangeInnovation

    Raises
    ------
    ValueError
        Non-finite inputs, wrong shapes, or a mean on top of the beacon (the
        bearing, hence H, is undefined there).
    """
    mean = finite_array("mean", mean)
    if mean.shape != (3,):
        raise ValueError(f"mean: expected shape (3,), got {mean.shape}")
    covariance = covariance_array("covariance", covariance)
    beacon = finite_array("beacon_xy", beacon_xy)
    if beacon.shape != (2,):
        raise ValueError(f"beacon_xy: expected shape (2,), got {beacon.shape}")
    reading = float(finite_array("reading", reading))
    return range_innovation_unchecked(mean, covariance, beacon, reading, model, extra_bias, extra_variance)


def range_innovation_unchecked(mean: np.ndarray, covariance: np.ndarray, beacon: np.ndarray, reading: float,
                               model: RangeModel, extra_bias: float = 0.0,
                               extra_variance: float = 0.0) -> RangeInnovation:
    """:func:`range_innovation` for inputs already valid: a filter's own state and a checked reading.

    Parameters are those of :func:`range_innovation`, as float arrays of the
    right shapes (``mean`` (3,), ``covariance`` (3, 3) PSD, ``beacon`` (2,)) and a
    finite ``reading``. The validation skipped here (a PSD check with an
    eigendecomposition) was most of the cost of a reading.

    Raises
    ------
    ValueError
        A mean on top of the beacon, or a negative ``extra_variance``.
    """
    dx, dy = float(mean[0] - beacon[0]), float(mean[1] - beacon[1])
    distance = math.hypot(dx, dy)
    if distance <= MIN_BEARING_DISTANCE:
        raise ValueError("mean: on top of the beacon, the range Jacobian is undefined")
    H, Q = range_jacobians(mean, beacon[None, :], model)
    innovation = reading - float(model.expected_range(distance))
    if extra_bias or extra_variance:
        if not extra_variance >= 0.0:
            raise ValueError(f"extra_variance: must be >= 0, got {extra_variance!r}")
        innovation -= float(extra_bias)
        Q = Q + float(extra_variance)
    h = H[0]
    S = float(h @ covariance @ h) + float(Q[0])
    return RangeInnovation(innovation, H, Q, S, normalized_innovation_squared(innovation, S))


def innovation_variance(covariance, H, Q) -> np.ndarray:
    """Innovation covariance ``S = H Σ Hᵀ + diag(Q)``.

    Parameters
    ----------
    covariance : array_like, shape (n, n)
    H : array_like, shape (k, n)
    Q : array_like, shape (k,)

    Returns
    -------
    ndarray, shape (k, k)
    """
    H = np.asarray(H, float)
    return H @ np.asarray(covariance, float) @ H.T + np.diag(np.asarray(Q, float))


def normalized_innovation_squared(innovation: float, variance: float) -> float:
    """NIS ``ν² / S`` of a scalar innovation (``S > 0``)."""
    if not variance > 0:
        raise ValueError(f"variance: innovation variance must be > 0, got {variance!r}")
    return float(innovation) ** 2 / float(variance)


def within_gate(nis: float, gate: float) -> bool:
    """Whether a reading passes the χ²(1) gate: ``NIS <= gate``."""
    return bool(nis <= gate)


def apply_range_update(mean, covariance, update: RangeInnovation) -> tuple[np.ndarray, np.ndarray]:
    """Kalman update with one reading (Joseph form), heading wrapped.

    Parameters
    ----------
    mean : array_like, shape (3,)
    covariance : array_like, shape (3, 3)
    update : RangeInnovation
        From :func:`range_innovation` at the same belief.

    Returns
    -------
    mean : ndarray, shape (3,)
        ``μ + K ν``.
    covariance : ndarray, shape (3, 3)
        ``(I - KH) Σ (I - KH)ᵀ + K Q Kᵀ``.
    """
    # One scalar reading: K = Σ Hᵀ / S with the innovation's S, the Joseph form of
    # brm_ros.core.ekf.joseph_update written for k = 1 (a test checks they agree).
    covariance = np.asarray(covariance, float)
    h = update.H[0]
    gain = covariance @ h / update.S
    A = _IDENTITY - gain[:, None] * h[None, :]
    updated = A @ covariance @ A.T + float(update.Q[0]) * (gain[:, None] * gain[None, :])
    mean = np.asarray(mean, float) + gain * update.innovation
    mean[2] = wrap_angle(mean[2])
    return mean, 0.5 * (updated + updated.T)


_IDENTITY = np.eye(3)
