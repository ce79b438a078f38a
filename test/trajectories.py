"""Random trajectories with their EKF linearisation, for the core's tests.

The linearisation (G, R, H, Q, M) comes from the reference models of
``reference_models.py`` (the formulas, not the library). The measurement side
is returned twice: as the information matrices M the transfer functions
consume, and as the raw (H, Q, visible) of every reading, so the reference
filter can run the textbook Kalman gain form instead.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import reference_models as ref
from brm_ros.core.motion_model import ControlNoise
from brm_ros.core.range_model import RangeModel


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
        g, r = ref.motion_G(state, control), ref.process_noise_R(state, control, noise)
        state = ref.motion(state, control)
        seen = ref.visible_beacons(state, beacon_xy, model)
        visible = np.zeros(beacons, dtype=bool)
        visible[seen] = True
        pairs = [ref.range_jacobian(state, b, model) for b in beacon_xy]
        h = np.array([p[0] for p in pairs]).reshape(beacons, 3)
        q = np.array([p[1] for p in pairs])
        G.append(g), R.append(r), H.append(h), Q.append(q), V.append(visible)
        M.append(ref.measurement_information(state, beacon_xy, model, seen))
    return Trajectory(*(np.array(a) for a in (G, R, M, H, Q, V)))


def joseph_reference(initial: np.ndarray, trajectory: Trajectory) -> np.ndarray:
    """Sequential EKF in the textbook gain form (Joseph update), one step and one reading at a time."""
    covariance = np.array(initial, dtype=float)
    for t in range(trajectory.G.shape[0]):
        covariance = ref.predict(covariance, trajectory.G[t], trajectory.R[t])
        for b in np.flatnonzero(trajectory.visible[t]):
            covariance, _ = ref.joseph_update(covariance, trajectory.H[t][b], trajectory.Q[t][b])
    return covariance


def information_reference(initial_information: np.ndarray, trajectory: Trajectory) -> np.ndarray:
    """Sequential EKF in information form, Λ̄ = (G Λ⁻¹ Gᵀ + R)⁻¹ written as
    Λ̄ = G⁻ᵀ Λ G⁻¹ - G⁻ᵀ Λ G⁻¹ (R⁻¹ + G⁻ᵀ Λ G⁻¹)⁻¹ G⁻ᵀ Λ G⁻¹ (defined for a singular Λ too), then
    Λ = Λ̄ + M; returns the final covariance Λ_L⁻¹."""
    information = np.array(initial_information, dtype=float)
    for t in range(trajectory.G.shape[0]):
        G_inv = np.linalg.inv(trajectory.G[t])
        moved = G_inv.T @ information @ G_inv
        information = moved - moved @ np.linalg.inv(np.linalg.inv(trajectory.R[t]) + moved) @ moved
        information = information + trajectory.M[t]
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
