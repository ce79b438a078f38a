"""EKF localizer: innovation on known geometry, gating, and the update against independent forms."""
import numpy as np
import pytest
from scipy import stats

import reference_models as ref
from brm_ros.core.motion_model import ControlNoise
from brm_ros.core.range_model import RangeModel
from brm_ros.localization.ekf_localizer import EkfLocalizer
from brm_ros.localization.innovation import range_innovation, within_gate

MODEL = RangeModel()
NOISE = ControlNoise()
SIGMA = np.diag([0.04, 0.09, 0.01])


def test_innovation_on_a_3_4_5_triangle():
    mean = np.array([3.0, 4.0, 0.2])
    beacon = np.array([0.0, 0.0])
    reading = 5.3
    result = range_innovation(mean, SIGMA, beacon, reading, MODEL)
    expected_reading = 5.0 + (MODEL.bias_slope * 5.0 + MODEL.bias_offset)       # d + μ_bias(d)
    assert result.innovation == pytest.approx(reading - expected_reading)
    H = (1 + MODEL.bias_slope) * np.array([[0.6, 0.8, 0.0]])                    # from the beacon toward the robot
    np.testing.assert_allclose(result.H, H)
    Q = (MODEL.std_slope * 5.0 + MODEL.std_offset) ** 2
    np.testing.assert_allclose(result.Q, [Q])
    S = (H @ SIGMA @ H.T).item() + Q
    assert result.S == pytest.approx(S)
    assert result.nis == pytest.approx(result.innovation ** 2 / S)


def test_update_equals_the_reference_gain_form_and_the_information_form():
    """The localizer's update vs the reference Joseph update (test/reference_models.py) on H, Q, h from the
    formulas, and vs Σ⁺ = (Σ⁻¹ + Hᵀ Q⁻¹ H)⁻¹, μ⁺ = μ + Σ⁺ Hᵀ Q⁻¹ ν."""
    compared = 0
    rng = np.random.default_rng(8)
    for _ in range(10):
        mean = np.array([*rng.uniform(-3, 3, 2), rng.uniform(-np.pi, np.pi)])
        beacon = rng.uniform(-6, 6, 2)
        distance = np.hypot(*(mean[:2] - beacon))
        reading = ref.expected_range(distance, MODEL) + rng.normal(0, 0.5 * ref.range_std(distance, MODEL))
        localizer = EkfLocalizer(mean, SIGMA, NOISE, MODEL)
        result = localizer.update_range(beacon, reading)
        assert result.accepted
        H, Q = ref.range_jacobian(mean, beacon, MODEL)
        posterior, K = ref.joseph_update(SIGMA, H, Q)
        innovation = reading - ref.expected_range(distance, MODEL)
        expected_mean = mean + K * innovation
        expected_mean[2] = ref.wrap(expected_mean[2])
        np.testing.assert_allclose(localizer.covariance, posterior, rtol=1e-10, atol=1e-15)
        np.testing.assert_allclose(localizer.mean, expected_mean, rtol=1e-10, atol=1e-12)
        information_form = np.linalg.inv(np.linalg.inv(SIGMA) + np.outer(H, H) / Q)
        np.testing.assert_allclose(localizer.covariance, information_form, rtol=1e-9)
        np.testing.assert_allclose(localizer.mean[:2], (mean + information_form @ H / Q * innovation)[:2],
                                   rtol=1e-9, atol=1e-12)
        compared += 1
    assert compared == 10


def test_gate_rejects_outliers_and_keeps_the_belief():
    mean = np.array([1.0, 2.0, 0.5])
    localizer = EkfLocalizer(mean, SIGMA, NOISE, MODEL, gate=9.0)
    beacon = np.array([4.0, 6.0])
    probe = range_innovation(mean, SIGMA, beacon, 0.0, MODEL)
    expected = 0.0 - probe.innovation               # h(μ)
    outlier = localizer.update_range(beacon, expected + 3.2 * np.sqrt(probe.S))
    assert not outlier.accepted and outlier.innovation.nis > 9.0
    np.testing.assert_array_equal(localizer.mean, mean)
    np.testing.assert_array_equal(localizer.covariance, SIGMA)
    inlier = localizer.update_range(beacon, expected + 2.8 * np.sqrt(probe.S))
    assert inlier.accepted
    assert within_gate(9.0, 9.0) and not within_gate(9.0 + 1e-12, 9.0)


def test_nis_of_consistent_readings_is_chi2_1():
    """Truth ~ N(μ, Σ), reading from the model at the truth: NIS ~ χ²(1) (linearisation is good here)."""
    rng = np.random.default_rng(4)
    mean = np.array([2.0, 1.0, 0.0])
    sigma = np.diag([0.01, 0.02, 0.01])
    beacon = np.array([8.0, 5.0])
    n = 4000
    truths = rng.multivariate_normal(mean, sigma, size=n)
    distances = np.linalg.norm(truths[:, :2] - beacon, axis=1)
    readings = MODEL.expected_range(distances) + MODEL.noise_std(distances) * rng.standard_normal(n)
    nis = np.array([range_innovation(mean, sigma, beacon, r, MODEL).nis for r in readings])
    low, high = stats.chi2.ppf([0.0005, 0.9995], n)
    assert low < nis.sum() < high


def test_predict_is_the_motion_model_and_core_prediction():
    mean = np.array([1.0, -1.0, 3.0])
    localizer = EkfLocalizer(mean, SIGMA, NOISE, MODEL)
    u = np.array([0.3, 0.05, 0.4])
    localizer.predict(u)
    # g, G and R = V W(u) Vᵀ from the formulas (test/reference_models.py).
    G, R = ref.motion_G(mean, u), ref.process_noise_R(mean, u, NOISE)
    np.testing.assert_allclose(localizer.mean, ref.motion(mean, u), atol=1e-15)
    np.testing.assert_allclose(localizer.covariance, G @ SIGMA @ G.T + R, rtol=1e-12)
    assert -np.pi < localizer.mean[2] <= np.pi            # 3.4 rad wrapped


def test_heading_stays_wrapped_after_updates():
    localizer = EkfLocalizer([0.0, 0.0, np.pi - 1e-3], np.array([[0.04, 0, 0.05], [0, 0.04, 0], [0.05, 0, 0.1]]),
                             NOISE, MODEL)
    for reading in (4.0, 4.3, 3.9):
        localizer.update_range([3.0, 0.0], reading)
        assert -np.pi < localizer.mean[2] <= np.pi


@pytest.mark.parametrize("kwargs, match", [
    (dict(mean=[0.0, np.nan, 0.0]), "mean"),
    (dict(covariance=-np.eye(3)), "covariance"),
    (dict(gate=0.0), "gate"),
])
def test_bad_construction_is_a_clear_error(kwargs, match):
    arguments = dict(mean=[0.0, 0.0, 0.0], covariance=SIGMA, control_noise=NOISE, range_model=MODEL)
    arguments.update(kwargs)
    with pytest.raises(ValueError, match=match):
        EkfLocalizer(**arguments)


def test_reading_at_the_beacon_position_is_a_clear_error():
    localizer = EkfLocalizer([1.0, 1.0, 0.0], SIGMA, NOISE, MODEL)
    with pytest.raises(ValueError, match="beacon"):
        localizer.update_range([1.0, 1.0], 0.1)
    with pytest.raises(ValueError, match="reading"):
        localizer.update_range([2.0, 1.0], np.nan)
