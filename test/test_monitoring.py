"""Belief-vs-plan deviation: known geometry."""
import numpy as np
import pytest

from brm_ros.planning.monitoring import plan_deviation

WAYPOINTS = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [10.0, 10.0, np.pi / 2]])
COVARIANCES = np.array([np.diag([0.04, 0.04, 0.01]), np.diag([0.16, 0.16, 0.01]), np.diag([0.04, 0.01, 0.01])])


def test_mahalanobis_distance_to_the_closest_segment_with_interpolated_covariance():
    # Halfway along the first segment, 1 m to the side: Σ interpolates to 0.1 m².
    deviation = plan_deviation(WAYPOINTS, COVARIANCES, [5.0, 1.0, 0.0], np.eye(3) * 0.01)
    assert deviation.segment == 0
    assert deviation.mahalanobis2 == pytest.approx(1.0 / 0.1)
    # Beyond the corner, closest to the second segment: lateral offset along x.
    deviation = plan_deviation(WAYPOINTS, COVARIANCES, [10.5, 10.0, 0.0], np.eye(3) * 0.01)
    assert deviation.segment == 1
    assert deviation.mahalanobis2 == pytest.approx(0.25 / 0.04)


def test_covariance_ratio_is_the_largest_variance_ratio():
    deviation = plan_deviation(WAYPOINTS, COVARIANCES, [0.0, 0.0, 0.0], np.diag([0.04, 0.36, 1.0]))
    assert deviation.mahalanobis2 == pytest.approx(0.0)
    assert deviation.covariance_ratio == pytest.approx(9.0)   # heading is not compared


def test_single_waypoint_and_bad_input():
    deviation = plan_deviation(WAYPOINTS[:1], COVARIANCES[:1], [0.2, 0.0], np.eye(2) * 0.04)
    assert deviation.mahalanobis2 == pytest.approx(1.0)
    with pytest.raises(ValueError, match="covariance"):
        plan_deviation(WAYPOINTS, COVARIANCES, [0.0, 0.0], -np.eye(2))
    with pytest.raises(ValueError, match="mean"):
        plan_deviation(WAYPOINTS, COVARIANCES, [np.nan, 0.0], np.eye(2))
