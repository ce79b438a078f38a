"""Odometry increments invert the motion model."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from brm_ros.core.motion_model import motion, wrap_angle
from brm_ros.localization.odometry import odometry_increment

coordinate = st.floats(-50.0, 50.0)
heading = st.floats(-np.pi, np.pi)
distance = st.floats(-2.0, 2.0)
# |T| < π: a turn of exactly ±π is ambiguous with its complement (see the module docstring).
turn = st.floats(-np.pi + 1e-6, np.pi - 1e-6)


@settings(max_examples=500, deadline=None)
@given(coordinate, coordinate, heading, distance, distance, turn)
def test_increment_inverts_motion(x, y, theta, down, cross, turn_angle):
    start = np.array([x, y, theta])
    control = np.array([down, cross, turn_angle])
    recovered = odometry_increment(start, motion(start, control))
    np.testing.assert_allclose(recovered, control, rtol=0, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(coordinate, coordinate, heading, coordinate, coordinate, heading)
def test_motion_of_the_increment_reaches_the_second_pose(x0, y0, t0, x1, y1, t1):
    start, end = np.array([x0, y0, t0]), np.array([x1, y1, t1])
    reached = motion(start, odometry_increment(start, end))
    np.testing.assert_allclose(reached[:2], end[:2], atol=1e-9)
    assert abs(wrap_angle(reached[2] - end[2])) < 1e-9


def test_known_geometry_and_frame_invariance():
    # Facing +y, moving 1 m to +y and 0.5 m to -x: 1 m down-range, 0.5 m cross-range (left).
    np.testing.assert_allclose(odometry_increment([0, 0, np.pi / 2], [-0.5, 1.0, np.pi / 2]),
                               [1.0, 0.5, 0.0], atol=1e-15)
    # A rigid motion of both poses leaves the increment unchanged.
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=3), rng.normal(size=3)
    angle, shift = 0.7, np.array([3.0, -2.0])
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])

    def moved(pose):
        return np.array([*(rotation @ pose[:2] + shift), pose[2] + angle])
    np.testing.assert_allclose(odometry_increment(moved(a), moved(b)), odometry_increment(a, b), atol=1e-12)


def test_batches_and_bad_input():
    starts = np.zeros((4, 3))
    controls = np.column_stack([np.arange(4.0), np.zeros(4), np.linspace(-1, 1, 4)])
    np.testing.assert_allclose(odometry_increment(starts, motion(starts, controls)), controls, atol=1e-12)
    with pytest.raises(ValueError, match="current_pose"):
        odometry_increment([0, 0, 0], [0, np.inf, 0])


def test_one_pair_gives_the_bits_of_the_batched_path():
    """The localizer's one-message path (Python floats) against the batched arrays, bit for bit."""
    rng = np.random.default_rng(3)
    previous = np.column_stack([rng.uniform(-50, 50, (500, 2)), rng.uniform(-np.pi, np.pi, 500)])
    current = previous + np.column_stack([rng.uniform(-1, 1, (500, 2)), rng.uniform(-4, 4, 500)])
    current[:, 2] = wrap_angle(current[:, 2])
    current[::9] = previous[::9]                                    # standing still
    current[1::9, 2] = wrap_angle(previous[1::9, 2] + np.pi)        # half turns, where the wrap decides
    batch = odometry_increment(previous, current)
    for i in range(len(previous)):
        assert np.array_equal(odometry_increment(previous[i], current[i]), batch[i]), i
