"""Random trajectories with their EKF linearisation, for the core's tests.

The measurement side is returned twice: as the information matrices M the
transfer functions consume, and as the raw (H, Q, visible) of every reading,
so the reference filter can run the textbook Kalman gain form instead.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from brm_ros.core import ekf
from brm_ros.core.motion_model import ControlNoise, linearize_motion
from brm_ros.core.range_model import RangeModel, measurement_information, range_jacobians, visible_beacons


@dataclass
class Trajectory:
    G: np.ndarray        # (L, 3, 3)
    R: np.ndarray        # (L, 3, 3)
    M: np.ndarray        # (L, 3, 3)
    H: np.ndarray        # (L, B, 3)
    Q: np.ndarray        # (L, B)
    visible: np.ndarray  # (L, B) bool


def random_trajectory(rng: np.random.Generator, steps: int, *, beacons: int = 6,
                      noise: ControlNoise | None = None, model: RangeModel | None = None,
                      step_length: float = 0.2, area: float = 20.0) -> Trajectory:
    """Drive a random walk through a field of random beacons."""
    noise = noise or ControlNoise()
    model = model or RangeModel(max_range=8.0)
    beacon_xy = rng.uniform(0.0, area, size=(beacons, 2))
    state = np.array([area / 2, area / 2, rng.uniform(-np.pi, np.pi)])
    G, R, M, H, Q, V = [], [], [], [], [], []
    for _ in range(steps):
        control = np.array([rng.uniform(0.2, 1.0) * step_length, rng.normal(0, 0.02), rng.normal(0, 0.3)])
        state, g, r = linearize_motion(state, control, noise)
        visible = visible_beacons(state, beacon_xy, model)
        h, q = range_jacobians(state, beacon_xy, model)
        G.append(g), R.append(r), H.append(h), Q.append(q), V.append(visible)
        M.append(measurement_information(state, beacon_xy, model, visible))
    return Trajectory(*(np.array(a) for a in (G, R, M, H, Q, V)))


def joseph_reference(initial: np.ndarray, trajectory: Trajectory) -> np.ndarray:
    """Sequential EKF in the textbook gain form (Joseph update), one step at a time."""
    covariance = np.array(initial, dtype=float)
    for t in range(trajectory.G.shape[0]):
        covariance = ekf.predict_covariance(covariance, trajectory.G[t], trajectory.R[t])
        seen = trajectory.visible[t]
        if seen.any():
            covariance, _ = ekf.joseph_update(covariance, trajectory.H[t][seen], trajectory.Q[t][seen])
    return covariance


def information_reference(initial_information: np.ndarray, trajectory: Trajectory) -> np.ndarray:
    """Sequential EKF in information form; returns the final covariance Λ_L⁻¹."""
    information = np.array(initial_information, dtype=float)
    for t in range(trajectory.G.shape[0]):
        information = ekf.predict_information(information, trajectory.G[t], trajectory.R[t])
        information = ekf.update_information(information, trajectory.M[t])
    return np.linalg.inv(information)


def random_covariance(rng: np.random.Generator, eigenvalues=None) -> np.ndarray:
    """Random SPD 3×3 with given (or random log-uniform) eigenvalues."""
    if eigenvalues is None:
        eigenvalues = 10.0 ** rng.uniform(-4, 1, size=3)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return (q * np.asarray(eigenvalues)) @ q.T


def relative_error(value: np.ndarray, truth: np.ndarray) -> float:
    """Frobenius-norm relative error."""
    return float(np.linalg.norm(value - truth) / np.linalg.norm(truth))
