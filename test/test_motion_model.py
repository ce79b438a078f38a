"""Motion model: the formula on known geometry, Jacobians against finite differences."""
import numpy as np
import pytest

import reference_models as ref
from brm_ros.core.motion_model import (ControlNoise, control_noise_covariance, control_noise_std,
                                       linearize_motion, motion, motion_jacobians, process_noise, wrap_angle)


def test_straight_ahead_moves_along_heading():
    # Heading 90°: down-range goes +y, cross-range goes -x (to the left is +90° from heading).
    out = motion([1.0, 2.0, np.pi / 2], [3.0, 0.0, 0.0])
    np.testing.assert_allclose(out, [1.0, 5.0, np.pi / 2], atol=1e-15)
    out = motion([0.0, 0.0, np.pi / 2], [0.0, 2.0, 0.0])
    np.testing.assert_allclose(out, [-2.0, 0.0, np.pi / 2], atol=1e-15)


def test_turn_in_place_and_half_turn_translation():
    np.testing.assert_allclose(motion([0, 0, 0], [0, 0, 1.0]), [0, 0, 1.0])
    # Translating during a turn T goes along θ + T/2.
    out = motion([0, 0, 0], [1.0, 0, np.pi / 2])
    np.testing.assert_allclose(out, [np.cos(np.pi / 4), np.sin(np.pi / 4), np.pi / 2], atol=1e-15)


def test_heading_wraps_to_half_open_interval():
    assert motion([0, 0, 3.0], [0, 0, 0.5])[2] == pytest.approx(3.5 - 2 * np.pi)
    assert wrap_angle(np.pi) == np.pi
    assert wrap_angle(-np.pi) == np.pi
    np.testing.assert_allclose(wrap_angle(np.array([7.0, -7.0])), [7 - 2 * np.pi, -7 + 2 * np.pi])


def _numeric_jacobian(function, point, eps=1e-6):
    columns = []
    for i in range(point.size):
        step = np.zeros_like(point)
        step[i] = eps
        difference = function(point + step) - function(point - step)
        difference[2] = wrap_angle(difference[2])
        columns.append(difference / (2 * eps))
    return np.stack(columns, axis=-1)


@pytest.mark.parametrize("seed", range(20))
def test_jacobians_match_finite_differences(seed):
    rng = np.random.default_rng(seed)
    state = np.array([*rng.uniform(-5, 5, 2), rng.uniform(-np.pi, np.pi)])
    control = np.array([rng.uniform(-1, 1), rng.uniform(-0.5, 0.5), rng.uniform(-np.pi, np.pi)])
    G, V = motion_jacobians(state, control)
    np.testing.assert_allclose(G, _numeric_jacobian(lambda s: motion(s, control), state), atol=1e-8)
    np.testing.assert_allclose(V, _numeric_jacobian(lambda u: motion(state, u), control), atol=1e-8)
    assert np.linalg.det(G) == pytest.approx(1.0)


def test_jacobians_broadcast_over_batches():
    rng = np.random.default_rng(1)
    states = rng.normal(size=(4, 5, 3))
    controls = rng.normal(size=(5, 3))
    G, V = motion_jacobians(states, controls)
    assert G.shape == V.shape == (4, 5, 3, 3)
    G_one, V_one = motion_jacobians(states[2, 3], controls[3])
    np.testing.assert_array_equal(G[2, 3], G_one)
    np.testing.assert_array_equal(V[2, 3], V_one)


def test_noise_law_and_process_noise():
    noise = ControlNoise(down_floor=0.01, down_per_sqrt_meter=0.1, cross_floor=0.02, cross_per_sqrt_meter=0.05,
                         turn_floor=0.003, turn_per_sqrt_meter=0.01, turn_per_sqrt_radian=0.2)
    control = np.array([3.0, 4.0, -0.5])  # travels 5 m, turns 0.5 rad
    np.testing.assert_allclose(control_noise_std(control, noise) ** 2,
                               [0.01 ** 2 + 0.1 ** 2 * 5, 0.02 ** 2 + 0.05 ** 2 * 5,
                                0.003 ** 2 + 0.01 ** 2 * 5 + 0.2 ** 2 * 0.5])
    W = control_noise_covariance(control, noise)
    np.testing.assert_allclose(W, np.diag([0.01 ** 2 + 0.1 ** 2 * 5, 0.02 ** 2 + 0.05 ** 2 * 5,
                                           0.003 ** 2 + 0.01 ** 2 * 5 + 0.2 ** 2 * 0.5]), rtol=1e-14)
    state = np.array([1.0, -1.0, 0.3])
    # R = V W Vᵀ with V and W from the formulas (test/reference_models.py), not from the library.
    R = process_noise(state, control, noise)
    np.testing.assert_allclose(R, ref.process_noise_R(state, control, noise), rtol=1e-12, atol=1e-18)
    assert np.all(np.linalg.eigvalsh(R) > 0)


@pytest.mark.parametrize("seed", range(10))
def test_motion_jacobians_and_process_noise_equal_the_formulas(seed):
    """motion, G, V, W and R (and linearize_motion, which the planner uses) against the reference models."""
    rng = np.random.default_rng(100 + seed)
    noise = ControlNoise(**dict(zip(ref.NOISE_FIELDS, rng.uniform(0.0, 0.1, 7))))
    for _ in range(20):
        state = np.array([*rng.uniform(-10, 10, 2), rng.uniform(-np.pi, np.pi)])
        control = np.array([rng.uniform(-1, 1), rng.uniform(-0.3, 0.3), rng.uniform(-np.pi, np.pi)])
        if rng.random() < 0.3:
            control[rng.integers(0, 3)] = 0.0           # pure turns, pure translations
        G, V = motion_jacobians(state, control)
        np.testing.assert_allclose(motion(state, control), ref.motion(state, control), rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(G, ref.motion_G(state, control), rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(V, ref.motion_V(state, control), rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(control_noise_covariance(control, noise), ref.control_noise_W(control, noise),
                                   rtol=1e-14, atol=0)
        R_ref = ref.process_noise_R(state, control, noise)
        scale = np.abs(R_ref).max()
        np.testing.assert_allclose(process_noise(state, control, noise), R_ref, rtol=1e-12, atol=1e-14 * scale)
        after, G_lin, R_lin = linearize_motion(state, control, noise)
        np.testing.assert_allclose(after, ref.motion(state, control), rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(G_lin, ref.motion_G(state, control), rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(R_lin, R_ref, rtol=1e-12, atol=1e-14 * scale)


def test_one_pose_gives_the_bits_of_the_batched_path():
    """The simulator's and the localizer's one-step path (Python floats) against the batched arrays, bit for bit."""
    rng = np.random.default_rng(7)
    noise = ControlNoise(**dict(zip(ref.NOISE_FIELDS, rng.uniform(0.0, 0.1, 7))))
    states = np.column_stack([rng.uniform(-50, 50, (400, 2)), rng.uniform(-np.pi, np.pi, 400)])
    controls = np.column_stack([rng.uniform(-1, 1, 400), rng.uniform(-0.3, 0.3, 400), rng.uniform(-4, 4, 400)])
    controls[::7] = 0.0                                   # standing still
    controls[1::7, 2] = np.pi - states[1::7, 2]           # headings landing on ±π, where the wrap decides
    controls[2::7, 2] = -np.pi - states[2::7, 2]
    controls[3::7, :2] = 0.0                              # turns in place
    batch_after, batch_G, _ = linearize_motion(states, controls, noise)
    batch_V = motion_jacobians(states, controls)[1]
    batch_W = control_noise_covariance(controls, noise)
    batch_std = control_noise_std(controls, noise)
    for i in range(len(states)):
        after, G, R = linearize_motion(states[i], controls[i], noise)
        assert after.shape == (3,) and G.shape == R.shape == (3, 3)
        assert np.array_equal(after, batch_after[i]) and np.array_equal(G, batch_G[i]), i
        # R as one (3, 3) product (a stack of them may take another BLAS path, rounded otherwise on another CPU)
        expected_R = batch_V[i] @ batch_W[i] @ batch_V[i].T
        assert np.array_equal(R, expected_R) and np.array_equal(process_noise(states[i], controls[i], noise),
                                                               expected_R), i
        assert np.array_equal(motion(states[i], controls[i]), batch_after[i]), i
        assert np.array_equal(control_noise_std(controls[i], noise), batch_std[i]), i
    assert np.any(batch_after[1::7, 2] == np.pi)          # the ±π cases did land there


def test_spread_does_not_depend_on_step_length():
    """Random-walk law: 1 m in 1, 5 or 50 straight steps gives the same covariance (floors aside)."""
    from brm_ros.core.ekf import propagate_covariance
    noise = ControlNoise(down_floor=0.0, cross_floor=0.0, turn_floor=0.0)
    results = []
    for steps in (1, 5, 50):
        state, G, R = np.array([0.0, 0.0, 0.4]), [], []
        for _ in range(steps):
            control = np.array([1.0 / steps, 0.0, 0.0])
            G.append(motion_jacobians(state, control)[0])
            R.append(process_noise(state, control, noise))
            state = motion(state, control)
        results.append(propagate_covariance(np.zeros((3, 3)), np.array(G), np.array(R), np.zeros((steps, 3, 3))))
    # Translation variances add up exactly; the heading-to-position coupling
    # converges as the steps shrink (first-order in the step).
    np.testing.assert_allclose(results[1][2, 2], results[0][2, 2], rtol=1e-12)
    np.testing.assert_allclose(results[2], results[1], rtol=0.25, atol=1e-12)
    np.testing.assert_allclose(np.trace(results[2][:2, :2]), np.trace(results[1][:2, :2]), rtol=0.02)


@pytest.mark.parametrize("field", ["down_floor", "cross_per_sqrt_meter", "turn_per_sqrt_radian"])
def test_negative_noise_is_rejected_by_name(field):
    with pytest.raises(ValueError, match=field):
        ControlNoise(**{field: -0.1})


def test_non_finite_inputs_are_rejected():
    with pytest.raises(ValueError, match="state"):
        motion([0, np.nan, 0], [1, 0, 0])
    with pytest.raises(ValueError, match="control"):
        motion_jacobians([0, 0, 0], [np.inf, 0, 0])
    with pytest.raises(ValueError, match="control"):
        motion([0, 0, 0], [1, 0])


def test_wrap_angle_one_gives_the_bits_of_the_batched_wrap():
    from brm_ros.core.motion_model import wrap_angle, wrap_angle_one

    rng = np.random.default_rng(5)
    angles = np.concatenate([rng.uniform(-20.0, 20.0, 4000), rng.uniform(-1e6, 1e6, 1000),
                             np.pi * np.arange(-6, 7), [0.0, -0.0, np.nextafter(np.pi, 4), np.nextafter(-np.pi, -4)]])
    ones = np.array([wrap_angle_one(a) for a in angles.tolist()])
    np.testing.assert_array_equal(ones, wrap_angle(angles))
    assert all(-np.pi < w <= np.pi for w in ones.tolist())
    assert wrap_angle_one(-np.pi) == np.pi and wrap_angle_one(3 * np.pi) == np.pi
    assert abs(wrap_angle_one(2 * np.pi + 0.5) - 0.5) < 1e-12
