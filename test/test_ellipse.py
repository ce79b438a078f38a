"""Tests for brm_ros.core.ellipse (pure numpy geometry)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from brm_ros.core.ellipse import covariance_ellipse, ellipse_polygon


def rotated(eigenvalues: tuple[float, float], angle: float) -> np.ndarray:
    """Covariance with the given eigenvalues whose first eigenvector is at ``angle``."""
    c, s = np.cos(angle), np.sin(angle)
    rotation = np.array([[c, -s], [s, c]])
    return rotation @ np.diag(eigenvalues) @ rotation.T


def test_diag_4_1_rotated_30_degrees():
    cov = rotated((4.0, 1.0), np.deg2rad(30.0))
    for n_sigma in (1.0, 2.0, 3.0):
        major, minor, angle = covariance_ellipse(cov, n_sigma)
        assert major == pytest.approx(2.0 * n_sigma)
        assert minor == pytest.approx(1.0 * n_sigma)
        assert np.rad2deg(angle) == pytest.approx(30.0)


def test_axis_aligned_and_vertical_major_axis():
    major, minor, angle = covariance_ellipse(np.diag([4.0, 1.0]), 1.0)
    assert (major, minor, angle) == pytest.approx((2.0, 1.0, 0.0))
    major, minor, angle = covariance_ellipse(np.diag([1.0, 9.0]), 1.0)
    assert (major, minor, angle) == pytest.approx((3.0, 1.0, np.pi / 2))


def test_circle_and_singular():
    major, minor, angle = covariance_ellipse(np.eye(2) * 0.25, 2.0)
    assert (major, minor, angle) == pytest.approx((1.0, 1.0, 0.0))
    major, minor, _ = covariance_ellipse(np.array([[1.0, 1.0], [1.0, 1.0]]), 1.0)
    assert major == pytest.approx(np.sqrt(2.0))
    assert minor == pytest.approx(0.0, abs=1e-12)


def test_broadcasts_over_leading_axes():
    stack = np.stack([rotated((4.0, 1.0), a) for a in (0.0, 0.5, -1.0)]).reshape(3, 1, 2, 2)
    major, minor, angle = covariance_ellipse(stack, 1.0)
    assert major.shape == minor.shape == angle.shape == (3, 1)
    np.testing.assert_allclose(angle.ravel(), [0.0, 0.5, -1.0])


@settings(max_examples=200, deadline=None)
@given(
    lam_a=st.floats(1e-6, 1e3),
    lam_b=st.floats(1e-6, 1e3),
    theta=st.floats(-np.pi, np.pi),
    n_sigma=st.floats(0.1, 5.0),
)
def test_axes_match_eigenvalues(lam_a, lam_b, theta, n_sigma):
    cov = rotated((lam_a, lam_b), theta)
    major, minor, angle = covariance_ellipse(cov, n_sigma)
    eigenvalues = np.linalg.eigvalsh(cov)
    assert major == pytest.approx(n_sigma * np.sqrt(eigenvalues[1]), rel=1e-6)
    assert minor == pytest.approx(n_sigma * np.sqrt(max(eigenvalues[0], 0.0)), rel=1e-6, abs=1e-9)
    assert -np.pi / 2 < angle <= np.pi / 2
    # The major axis direction is an eigenvector of the largest eigenvalue.
    direction = np.array([np.cos(angle), np.sin(angle)])
    if eigenvalues[1] - eigenvalues[0] > 1e-6 * eigenvalues[1]:
        np.testing.assert_allclose(cov @ direction, eigenvalues[1] * direction,
                                   atol=1e-6 * eigenvalues[1])


def test_polygon_is_closed_and_on_the_ellipse():
    cov = rotated((4.0, 1.0), np.deg2rad(30.0))
    center = np.array([1.5, -2.0])
    polygon = ellipse_polygon(center, cov, n_sigma=3.0, n_points=36)
    assert polygon.shape == (37, 2)
    np.testing.assert_array_equal(polygon[0], polygon[-1])
    offsets = polygon - center
    mahalanobis_squared = np.einsum("ni,ij,nj->n", offsets, np.linalg.inv(cov), offsets)
    np.testing.assert_allclose(mahalanobis_squared, 9.0)
    # First vertex at the end of the major axis (length 3 sigma * 2).
    assert np.linalg.norm(offsets[0]) == pytest.approx(6.0)
    assert len(np.unique(polygon[:-1].round(12), axis=0)) == 36


@pytest.mark.parametrize(
    "cov, message",
    [
        (np.eye(3), "shape"),
        (np.array([[1.0, np.nan], [np.nan, 1.0]]), "non-finite"),
        (np.array([[1.0, 0.5], [0.0, 1.0]]), "symmetric"),
        (np.array([[1.0, 2.0], [2.0, 1.0]]), "positive semi-definite"),
    ],
)
def test_bad_covariances_raise(cov, message):
    with pytest.raises(ValueError, match=message):
        covariance_ellipse(cov, 1.0)


@pytest.mark.parametrize("n_sigma", [0.0, -1.0, np.nan, np.inf])
def test_bad_n_sigma_raises(n_sigma):
    with pytest.raises(ValueError, match="n_sigma"):
        covariance_ellipse(np.eye(2), n_sigma)


def test_polygon_validation():
    with pytest.raises(ValueError, match="center"):
        ellipse_polygon([0.0, np.nan], np.eye(2), 1.0)
    with pytest.raises(ValueError, match="center"):
        ellipse_polygon([0.0, 0.0, 0.0], np.eye(2), 1.0)
    with pytest.raises(ValueError, match="n_points"):
        ellipse_polygon([0.0, 0.0], np.eye(2), 1.0, n_points=2)
    with pytest.raises(ValueError, match="cov_xy"):
        ellipse_polygon([0.0, 0.0], np.ones((2, 2, 2)), 1.0)
