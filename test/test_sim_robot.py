"""Simulated robot: the executed noise follows the planner's law W(u), odometry drifts by it.

Monte Carlo bounds
------------------
With n independent draws of a N(0, σ²) variable, Σ (w/σ)² ~ χ²(n); the test
accepts the two-sided 99.9 % interval of that law. Whitened sample means are
N(0, 1/n) and sample correlations of independent components are
approximately N(0, 1/n); both are accepted within ±3.29/√n (two-sided 99.9 %).
All draws are seeded, so the tests are deterministic; the bounds say how
surprising a failure would be for a correct sampler.
"""
import numpy as np
import pytest
from scipy import stats

import reference_models as ref
from brm_ros.core.motion_model import ControlNoise, motion
from brm_ros.localization.odometry import odometry_increment
from brm_ros.sim.robot import SimulatedRobot, perturb_control

Z_999 = stats.norm.ppf(0.9995)  # 3.29


def assert_standard_normal_columns(whitened: np.ndarray) -> None:
    """Columns of ``whitened`` (n, k) look like independent N(0, 1) draws (99.9 % bounds)."""
    n, k = whitened.shape
    low, high = stats.chi2.ppf([0.0005, 0.9995], n)
    sums = (whitened ** 2).sum(axis=0)
    assert np.all((low < sums) & (sums < high)), (sums / n, low / n, high / n)
    assert np.all(np.abs(whitened.mean(axis=0)) < Z_999 / np.sqrt(n))
    correlation = np.corrcoef(whitened, rowvar=False)
    off_diagonal = correlation[~np.eye(k, dtype=bool)]
    assert np.all(np.abs(off_diagonal) < Z_999 / np.sqrt(n)), correlation


@pytest.mark.parametrize("control", [[0.05, 0.0, 0.02], [0.5, 0.1, -0.8], [0.0, 0.0, 0.3]])
def test_perturbed_control_has_covariance_W_of_u(control):
    noise = ControlNoise()
    rng = np.random.default_rng(11)
    n = 20000
    executed = perturb_control(np.broadcast_to(control, (n, 3)), noise, rng)
    whitened = (executed - control) / np.sqrt(ref.control_variances(control, noise))    # W(u) of the formulas
    assert_standard_normal_columns(whitened)


def test_robot_truth_moves_by_the_model_with_noise_W_of_u():
    """Recover the executed control from consecutive true poses and whiten it by W(u)."""
    noise = ControlNoise()
    robot = SimulatedRobot([1.0, -2.0, 0.4], noise, np.random.default_rng(5))
    control = np.array([0.05, 0.0, 0.03])
    n = 4000
    noise_draws = np.empty((n, 3))
    for k in range(n):
        before = robot.true_pose
        robot.step(control)
        noise_draws[k] = odometry_increment(before, robot.true_pose) - control
    assert_standard_normal_columns(noise_draws / np.sqrt(ref.control_variances(control, noise)))


def test_one_step_state_covariance_matches_R_for_small_noise():
    """Across many robots from one pose, Cov(g(s, u + w)) ≈ V W Vᵀ (first order; noise is small)."""
    noise = ControlNoise()
    state, control = np.array([0.0, 0.0, 1.0]), np.array([0.5, 0.0, 0.2])
    n = 20000
    rng = np.random.default_rng(2)
    next_states = motion(state, perturb_control(np.broadcast_to(control, (n, 3)), noise, rng))
    R = ref.process_noise_R(state, control, noise)                          # V W Vᵀ of the formulas
    whitened = np.linalg.solve(np.linalg.cholesky(R), (next_states - ref.motion(state, control)).T).T
    # Second-order terms are O(σ_T²) ≈ 1e-3 relative; the sampling bounds dominate.
    assert_standard_normal_columns(whitened)


def test_odometry_is_dead_reckoned_from_commands_with_covariance_grown_by_the_law():
    noise = ControlNoise()
    start = np.array([2.0, 3.0, -0.5])
    robot = SimulatedRobot(start, noise, np.random.default_rng(0))
    controls = np.column_stack([np.linspace(0.0, 0.1, 40), np.zeros(40), np.linspace(-0.1, 0.1, 40)])
    controls[0] = [0.05, 0.0, 0.0]
    pose, expected = start, np.zeros((3, 3))
    for u in controls:
        robot.step(u)
        # Σ' = G Σ Gᵀ + V W(u) Vᵀ along the commanded poses, from the formulas (test/reference_models.py).
        expected = ref.predict(expected, ref.motion_G(pose, u), ref.process_noise_R(pose, u, noise))
        pose = ref.motion(pose, u)
    np.testing.assert_allclose(robot.odometry_pose, pose, atol=1e-12)
    np.testing.assert_allclose(robot.odometry_covariance, expected, rtol=1e-10, atol=1e-15)
    # The truth drifted away from the odometry (noise was executed).
    assert not np.allclose(robot.true_pose, robot.odometry_pose, atol=1e-6)


def test_zero_command_stands_still_without_noise():
    robot = SimulatedRobot([1.0, 1.0, 0.0], ControlNoise(), np.random.default_rng(0))
    executed = robot.step([0.0, 0.0, 0.0])
    np.testing.assert_array_equal(executed, 0.0)
    np.testing.assert_array_equal(robot.true_pose, [1.0, 1.0, 0.0])
    np.testing.assert_array_equal(robot.odometry_covariance, 0.0)


def test_same_seed_same_truth():
    def run(seed):
        robot = SimulatedRobot([0.0, 0.0, 0.0], ControlNoise(), np.random.default_rng(seed))
        return np.array([robot.step([0.1, 0.0, 0.05]) for _ in range(50)])
    np.testing.assert_array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))


@pytest.mark.parametrize("bad", [[np.nan, 0, 0], [0, 0], [[0, 0, 0]]])
def test_bad_control_is_a_clear_error(bad):
    robot = SimulatedRobot([0.0, 0.0, 0.0], ControlNoise(), np.random.default_rng(0))
    with pytest.raises(ValueError, match="control"):
        robot.step(bad)
