"""EKF covariance functions against each other's independent forms."""
import numpy as np
import pytest

import reference_models as ref
from brm_ros.core import ekf
from trajectories import random_covariance


def test_information_update_equals_joseph_gain_form():
    rng = np.random.default_rng(0)
    for _ in range(20):
        predicted = random_covariance(rng)
        H = rng.normal(size=(4, 3))
        Q = rng.uniform(0.01, 1.0, size=4)
        joseph, K = ekf.joseph_update(predicted, H, Q)
        M = H.T @ np.diag(1 / Q) @ H
        np.testing.assert_allclose(ekf.update_covariance(predicted, M), joseph, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(joseph, np.linalg.inv(np.linalg.inv(predicted) + M), rtol=1e-8)
        # Optimal gain: K = Σ Hᵀ Q⁻¹ with the posterior Σ.
        np.testing.assert_allclose(K, joseph @ H.T @ np.diag(1 / Q), rtol=1e-8, atol=1e-12)
        # One reading at a time, by the reference (test/reference_models.py): the same posterior.
        sequential = predicted
        for h, q in zip(H, Q):
            sequential, _ = ref.joseph_update(sequential, h, q)
        np.testing.assert_allclose(joseph, sequential, rtol=1e-8, atol=1e-14)


def test_update_with_singular_prediction():
    predicted = np.diag([1.0, 0.0, 2.0])
    M = np.eye(3)
    np.testing.assert_allclose(ekf.update_covariance(predicted, M), np.diag([0.5, 0.0, 2 / 3]))


def test_information_prediction_is_inverse_of_covariance_prediction():
    rng = np.random.default_rng(1)
    covariance = random_covariance(rng)
    G = np.array([[1, 0, -0.3], [0, 1, 0.2], [0, 0, 1.0]])
    R = random_covariance(rng, [0.01, 0.02, 0.001])
    predicted = ekf.predict_covariance(covariance, G, R)
    np.testing.assert_allclose(G @ covariance @ G.T + R, predicted, rtol=1e-14)
    np.testing.assert_allclose(ekf.predict_information(np.linalg.inv(covariance), G, R),
                               np.linalg.inv(predicted), rtol=1e-9)
    np.testing.assert_array_equal(ekf.predict_information(np.zeros((3, 3)), G, R), np.zeros((3, 3)))


def test_propagate_returns_history_and_validates():
    G = np.broadcast_to(np.eye(3), (5, 3, 3))
    R = np.broadcast_to(0.1 * np.eye(3), (5, 3, 3))
    M = np.zeros((5, 3, 3))
    history = ekf.propagate_covariance(np.eye(3), G, R, M, return_all=True)
    np.testing.assert_allclose(np.diagonal(history, axis1=-2, axis2=-1)[:, 0], 1 + 0.1 * np.arange(1, 6))
    with pytest.raises(ValueError, match="initial"):
        ekf.propagate_covariance(-np.eye(3), G, R, M)
    with pytest.raises(ValueError, match="R"):
        ekf.propagate_covariance(np.eye(3), G, -R, M)
