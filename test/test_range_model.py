"""UWB range model: formulas at sampled distances, H by finite differences, M by summation."""
import numpy as np
import pytest

import reference_models as ref
from brm_ros.core.range_model import (RangeModel, beacon_distances, measurement_information, range_jacobians,
                                      visible_beacons)

MODEL = RangeModel(bias_slope=0.02, bias_offset=0.1, std_slope=0.015, std_offset=0.04, max_range=10.0)


@pytest.mark.parametrize("distance", [0.5, 1.0, 3.7, 7.0, 14.0])
def test_bias_and_noise_are_the_linear_fits(distance):
    assert MODEL.bias_mean(distance) == pytest.approx(0.02 * distance + 0.1)
    assert MODEL.noise_std(distance) == pytest.approx(0.015 * distance + 0.04)
    assert MODEL.expected_range(distance) == pytest.approx(distance + 0.02 * distance + 0.1)
    assert MODEL.unbiased_distance(MODEL.expected_range(distance)) == pytest.approx(distance)


def _expected_reading(state, beacon):
    return MODEL.expected_range(np.hypot(state[0] - beacon[0], state[1] - beacon[1]))


@pytest.mark.parametrize("seed", range(10))
def test_jacobian_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    beacons = rng.uniform(-5, 5, size=(4, 2))
    state = np.array([*rng.uniform(-5, 5, 2), rng.uniform(-np.pi, np.pi)])
    H, Q = range_jacobians(state, beacons, MODEL)
    eps = 1e-6
    for b, beacon in enumerate(beacons):
        numeric = [(_expected_reading(state + eps * e, beacon) - _expected_reading(state - eps * e, beacon)) / (2 * eps)
                   for e in np.eye(3)]
        np.testing.assert_allclose(H[b], numeric, atol=1e-8)
        assert H[b, 2] == 0.0  # a range says nothing about heading
        assert Q[b] == pytest.approx(MODEL.noise_std(np.linalg.norm(state[:2] - beacon)) ** 2)


def test_information_is_sum_over_visible_beacons():
    beacons = np.array([[0.0, 0.0], [3.0, 4.0], [20.0, 0.0], [1.0, 1.0]])
    state = np.array([1.0, 1.0 + 1e-12, 0.0])
    visible = visible_beacons(state, beacons, MODEL)
    # beacon 2 is 19 m away (> max_range); beacon 3 is at the robot (no bearing).
    np.testing.assert_array_equal(visible, [True, True, False, False])
    M = measurement_information(state, beacons, MODEL, visible)
    expected = np.zeros((3, 3))
    for b in (0, 1):
        offset = state[:2] - beacons[b]
        d = np.linalg.norm(offset)
        h = np.array([*(1 + 0.02) * offset / d, 0.0])                 # (1 + μ_m) [cos β, sin β, 0]
        expected += np.outer(h, h) / (0.015 * d + 0.04) ** 2          # Q = (σ_m d + σ_c)²
    np.testing.assert_allclose(M, expected, rtol=1e-12)
    np.testing.assert_allclose(M, ref.measurement_information(state, beacons, MODEL, [0, 1]), rtol=1e-12)
    assert np.all(M[2] == 0) and np.all(M[:, 2] == 0)


@pytest.mark.parametrize("seed", range(10))
def test_range_model_equals_the_formulas(seed):
    """H, Q, visibility and M against the reference models (test/reference_models.py)."""
    rng = np.random.default_rng(50 + seed)
    model = RangeModel(bias_slope=rng.uniform(-0.05, 0.05), bias_offset=rng.uniform(-0.1, 0.2),
                       std_slope=rng.uniform(0, 0.05), std_offset=rng.uniform(0.01, 0.2), max_range=6.0)
    beacons = rng.uniform(-8, 8, size=(7, 2))
    compared = 0
    for state in np.column_stack([rng.uniform(-8, 8, (15, 2)), rng.uniform(-np.pi, np.pi, 15)]):
        H, Q = range_jacobians(state, beacons, model)
        for b, beacon in enumerate(beacons):
            H_ref, Q_ref = ref.range_jacobian(state, beacon, model)
            np.testing.assert_allclose(H[b], H_ref, rtol=1e-13, atol=1e-15)
            np.testing.assert_allclose(Q[b], Q_ref, rtol=1e-13)
            distance = np.hypot(*(state[:2] - beacon))
            assert model.expected_range(distance) == pytest.approx(ref.expected_range(distance, model), rel=1e-14)
        visible = visible_beacons(state, beacons, model)
        assert np.flatnonzero(visible).tolist() == ref.visible_beacons(state, beacons, model)
        compared += int(visible.sum())
        np.testing.assert_allclose(measurement_information(state, beacons, model, visible),
                                   ref.measurement_information(state, beacons, model), rtol=1e-12, atol=1e-12)
    assert compared > 10                    # some beacons were in range: M was not just zero


def test_line_of_sight_callable_masks_beacons():
    beacons = np.array([[0.0, 0.0], [5.0, 0.0]])
    positions = np.array([[1.0, 0.0], [4.0, 0.0]])

    def east_blocked(points, beacon_xy):  # a wall at x = 2.5 blocks pairs on opposite sides
        assert points.shape == beacon_xy.shape  # asked pairwise
        return (points[:, 0] < 2.5) == (beacon_xy[:, 0] < 2.5)

    visible = visible_beacons(positions, beacons, MODEL, line_of_sight=east_blocked)
    np.testing.assert_array_equal(visible, [[True, False], [False, True]])
    no_los = RangeModel(max_range=10.0, line_of_sight=False)
    assert visible_beacons(positions, beacons, no_los, line_of_sight=east_blocked).all()


def test_batched_shapes():
    rng = np.random.default_rng(0)
    states = rng.uniform(0, 5, size=(7, 3, 3))
    beacons = rng.uniform(0, 5, size=(4, 2))
    assert beacon_distances(states, beacons).shape == (7, 3, 4)
    assert measurement_information(states, beacons, MODEL).shape == (7, 3, 3, 3)


@pytest.mark.parametrize("field,value", [("std_offset", 0.0), ("std_slope", -0.1), ("max_range", -1.0),
                                         ("bias_slope", -1.5), ("bias_offset", float("nan"))])
def test_bad_coefficients_are_rejected_by_name(field, value):
    with pytest.raises(ValueError, match=field):
        RangeModel(**{field: value})


def test_non_finite_beacons_are_rejected():
    with pytest.raises(ValueError, match="beacons"):
        measurement_information([0, 0, 0], [[np.nan, 0.0]], MODEL)


@pytest.mark.parametrize("seed", range(8))
def test_many_beacons_mask_equals_the_pairwise_distance_test(seed):
    """Large inputs take the k-d tree path; the mask must be the dense test's, boundaries included."""
    from brm_ros.core.range_model import MIN_BEARING_DISTANCE, SPARSE_BEACONS, SPARSE_PAIRS

    rng = np.random.default_rng(seed)
    size = rng.uniform(5.0, 200.0)
    count = int(rng.integers(SPARSE_BEACONS, 300))
    beacons = rng.uniform(0.0, size, (count, 2))
    points = rng.uniform(0.0, size, (SPARSE_PAIRS // count + 500, 2))
    half = count // 2
    points[:half] = beacons[:half]                               # on a beacon: no bearing, no reading
    angle = rng.uniform(-np.pi, np.pi, half)                     # on the range circle (rounding either way)
    points[half:2 * half] = beacons[:half] + MODEL.max_range * np.column_stack([np.cos(angle), np.sin(angle)])

    def sight(p, b):                                             # any pairwise rule: a few pairs hidden
        return np.floor(p[:, 0] + b[:, 1]) % 3 != 0

    expected = np.zeros((len(points), count), dtype=bool)
    for j, beacon in enumerate(beacons):
        dx, dy = points[:, 0] - beacon[0], points[:, 1] - beacon[1]
        squared = dx ** 2 + dy ** 2
        in_range = (squared <= MODEL.max_range ** 2) & (squared > MIN_BEARING_DISTANCE ** 2)
        expected[:, j] = in_range & sight(points, np.broadcast_to(beacon, points.shape))
    assert expected.any() and not expected.all()
    assert np.array_equal(visible_beacons(points, beacons, MODEL, sight), expected)
    assert np.array_equal(visible_beacons(points.reshape(-1, 1, 2), beacons, MODEL, sight),
                          expected.reshape(-1, 1, count))
