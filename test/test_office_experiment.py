"""The office Monte Carlo: the planner's predicted σ against executed runs, at the goal and along the path.

What is checked, and why 12 seeded runs per method are enough
--------------------------------------------------------------
The acceptance figure of issue #20 is predicted σ / rms |true − believed| in
[0.9, 1.1] for every method. That ratio is the product of two factors:

1. predicted σ / the localizer's own σ (sqrt of the mean over runs of its
   final tr Σ_xy). Nearly noise-free: the localizer's σ hardly depends on the
   noise draw (relative sd between runs 0.9–1.6 %, measured over 100 runs in
   ``doc/office_experiment_runs.csv``), so over N = 12 runs its mean is known
   to ≤ 0.5 %, and FILTER_BAND (±5 %) is ≥ 5 sd from the measured values
   (1.015 brm, 1.022 shortest, 1.007 minmax over 100 runs). Without the
   follower's expected steering (``roadmap.steering_per_meter`` = 0) this
   factor is 0.99 / 0.91 / 0.91 (test_expected_steering.py): outside.
2. the localizer's σ / rms true error, i.e. its consistency, which does not
   depend on the plan: test_localizer_consistency.py (NEES over 30 runs).

The true error is also checked end to end against the plan's predicted
covariance Σ_p (2 × 2, x-y): if Σ_p is the error's covariance, the squared
Mahalanobis distances q_i = e_iᵀ Σ_p⁻¹ e_i of N independent runs sum to a
χ²(2N) variable, whatever the ellipse's shape. Their mean must lie in the
two-sided 99 % interval of χ²(2N)/N ([0.82, 3.80] for N = 12, mean 2),
i.e. a uniform scale error of the prediction outside about [0.73, 1.56] is
caught. The ±10 % band itself cannot be resolved by a test of seconds: the rms
of N final errors has a relative sd of 0.6–0.7/sqrt(N) (bootstrap of 100
office runs), ~6–7 % at N = 100 and ~19 % at N = 12. The 100-run figure is
measured by ``python -m brm_ros.demo.office_experiment --runs 100`` (0.98 brm,
1.03 shortest, 1.01 minmax; doc/closed_loop.md). 12 runs of each method take
~25 CPU-seconds (100 took ~210).
"""
import numpy as np
import pytest
from scipy import stats

from brm_ros.demo import office_experiment
from brm_ros.demo.figures import find_artist
from brm_ros.demo.prediction import (PredictedProfile, Trace, arrival_states, path_progress, position_sigma,
                                     states_at, targets_from_follower_indices)

RUNS = 12
METHODS = office_experiment.METHODS
#: predicted σ / the localizer's own σ (factor 1 above).
FILTER_BAND = (0.95, 1.05)
#: Two-sided confidence of the χ² checks: at the goal (one per method) and at three waypoints per method
#: (nine checks: 99.9 % each keeps the chance that a right prediction fails any of them near 1 %).
GOAL_CONFIDENCE = 0.99
ALONG_CONFIDENCE = 0.999
FOLLOWER_TOLERANCE = 0.1   # config/brm_sim.yaml controller.waypoint_tolerance


@pytest.fixture(scope="module")
def experiment():
    return office_experiment.run(runs=RUNS, workers=2, methods=METHODS, say=lambda text: None)


def rms(values):
    return float(np.sqrt(np.mean(np.square(values))))


def mean_squared_mahalanobis(errors, covariance) -> float:
    """Mean of eᵀ Σ⁻¹ e over the rows of ``errors`` (N, 2) for one covariance (2, 2)."""
    errors = np.asarray(errors)
    return float(np.mean(np.einsum("ni,ni->n", errors, np.linalg.solve(covariance, errors.T).T)))


def chi2_mean_interval(runs: int, confidence: float, dof: int = 2) -> tuple[float, float]:
    """Interval holding the mean of ``runs`` independent χ²(dof) draws with probability ``confidence``."""
    tail = (1.0 - confidence) / 2.0
    low, high = stats.chi2.ppf([tail, 1.0 - tail], dof * runs) / runs
    return float(low), float(high)


def test_every_run_arrives_and_runs_are_reproducible(experiment):
    assert len(experiment.executions) == RUNS * len(METHODS)
    assert all(e.arrived and e.goal_distance < 0.3 for e in experiment.executions)
    first = experiment.of("brm")[0]
    again = office_experiment.execute("brm", experiment.plans["brm"].waypoints, first.seed)
    assert again.final_error == first.final_error
    np.testing.assert_array_equal(again.trace.truth, first.trace.truth)
    np.testing.assert_array_equal(again.trace.covariance, first.trace.covariance)


def test_predicted_goal_sigma_matches_the_executed_error(experiment):
    rows = {row["method"]: row for row in office_experiment.summarise(experiment)}
    low, high = chi2_mean_interval(RUNS, GOAL_CONFIDENCE)
    for method in METHODS:
        runs = experiment.of(method)
        # Independent of summarise: the plan's goal covariance and the raw final states.
        covariance = experiment.plans[method].goal_covariance[:2, :2]
        predicted = float(np.sqrt(np.trace(covariance)))
        errors = np.array([e.trace.truth[-1, :2] - e.trace.belief[-1, :2] for e in runs])
        executed = rms(np.linalg.norm(errors, axis=1))
        localizer = float(np.sqrt(np.mean([np.trace(e.trace.covariance[-1][:2, :2]) for e in runs])))
        assert FILTER_BAND[0] <= predicted / localizer <= FILTER_BAND[1], (method, predicted, localizer)
        q = mean_squared_mahalanobis(errors, covariance)
        assert low <= q <= high, (method, q, (low, high), predicted / executed)
        assert rows[method]["ratio"] == pytest.approx(predicted / executed)
        assert rows[method]["localizer_sigma_m"] == pytest.approx(localizer)
        assert rows[method]["arrived"] == RUNS
    # BRM's plan is predicted, and executed, to end better localised.
    assert rows["brm"]["predicted_sigma_m"] < rows["shortest"]["predicted_sigma_m"]
    assert rows["brm"]["rms_error_m"] < rows["shortest"]["rms_error_m"]


def first_arrivals(truth: np.ndarray, waypoints: np.ndarray, tolerance: float) -> list[int]:
    """Independently of the follower's bookkeeping: the first state within ``tolerance`` of each
    waypoint in turn (the follower's rule), or the last state."""
    found, start = [], 0
    for waypoint in waypoints[:, :2]:
        close = np.flatnonzero(np.linalg.norm(truth[start:, :2] - waypoint, axis=1) < tolerance)
        start = start + int(close[0]) if close.size else len(truth) - 1
        found.append(start)
    return found


@pytest.mark.parametrize("method", METHODS)
def test_prediction_along_the_path_at_waypoints(experiment, method):
    plan = experiment.plans[method]
    runs = experiment.of(method)
    cumulative = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(plan.waypoints[:, :2], axis=0), axis=1))])
    # The waypoints nearest a quarter, half and three quarters of the way (the goal is checked above).
    picks = sorted({int(np.argmin(np.abs(cumulative - f * cumulative[-1]))) for f in (0.25, 0.5, 0.75)})
    states = [first_arrivals(e.trace.truth, plan.waypoints, FOLLOWER_TOLERANCE) for e in runs]
    low, high = chi2_mean_interval(RUNS, ALONG_CONFIDENCE)
    for k in picks:
        covariance = plan.covariances[k][:2, :2]                    # the search's own per-waypoint output
        predicted = float(position_sigma(plan.covariances[k]))
        errors = np.array([e.trace.truth[i[k], :2] - e.trace.belief[i[k], :2] for e, i in zip(runs, states)])
        localizer = float(np.sqrt(np.mean([np.trace(e.trace.covariance[i[k]][:2, :2]) for e, i in zip(runs, states)])))
        q = mean_squared_mahalanobis(errors, covariance)
        assert low <= q <= high, (method, k, q, (low, high))
        assert FILTER_BAND[0] <= predicted / localizer <= FILTER_BAND[1], (method, k, predicted, localizer)
    # The module's matching (follower target, projection on the leg) gives the same comparison.
    comparison = experiment.along_path(method, cumulative[picks])
    np.testing.assert_allclose(comparison.predicted, position_sigma(plan.covariances[picks]), rtol=1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_step_profile_reproduces_the_plan(experiment, method):
    plan, profile = experiment.plans[method], experiment.profiles[method]
    assert profile.length == pytest.approx(plan.length_m, rel=1e-9)
    # On arrival at each waypoint (before turning there) the step profile holds the search's covariance.
    np.testing.assert_allclose(profile.covariances[profile.index_at(profile.waypoint_s)], plan.covariances,
                               rtol=1e-8, atol=1e-12)
    assert profile.sigma[-1] == pytest.approx(position_sigma(plan.goal_covariance))
    assert np.all(np.diff(profile.s) >= 0)


def test_figure_shows_the_computed_profiles(experiment):
    import matplotlib.pyplot as plt

    figure = office_experiment.make_figure(experiment)
    try:
        for method in METHODS:
            profile = experiment.profiles[method]
            line = find_artist(figure, f"{method}:predicted")
            np.testing.assert_allclose(line.get_xdata(), profile.s)
            np.testing.assert_allclose(line.get_ydata(), profile.sigma)
            comparison = experiment.along_path(method)
            error = find_artist(figure, f"{method}:error")
            np.testing.assert_allclose(error.get_xdata(), comparison.s)
            # At the last abscissa (the goal) the rms line is the rms final error of the runs.
            assert error.get_ydata()[-1] == pytest.approx(rms([e.final_error for e in experiment.of(method)]))
            bar = find_artist(figure, f"{method}:predicted_goal")
            np.testing.assert_allclose(bar.get_ydata(), position_sigma(experiment.plans[method].goal_covariance))
            plan = find_artist(figure, f"{method}:plan")
            np.testing.assert_allclose(plan.get_xydata(), experiment.plans[method].waypoints[:, :2])
    finally:
        plt.close(figure)


# ---- the matching, on hand-made data --------------------------------------------------------------


def test_progress_projects_onto_the_leg_being_driven():
    waypoints = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0]])          # legs of 4 m and 3 m
    positions = np.array([[1.0, 0.2], [3.95, 0.05], [3.92, 0.0], [4.1, 1.0], [4.0, 2.95], [4.0, 2.97]])
    target = np.array([1, 1, 2, 2, 2, 3])
    # 1; 3.95; the corner cut (turning toward leg 2 from 8 cm short: clipped to its start, 4);
    # 4 + 1; 4 + 2.95; arrived: last leg.
    np.testing.assert_allclose(path_progress(waypoints, positions, target), [1.0, 3.95, 4.0, 5.0, 6.95, 6.97])
    assert list(states_at([0.0, 1.0, 4.0, 5.5, 9.0], [0.0, 4.0, 6.95, 7.5])) == [0, 2, 4, 4]


def test_targets_and_arrivals_follow_the_followers_index():
    # next_index read after each step; the state after step i is judged at step i + 1.
    assert list(targets_from_follower_indices([1, 1, 2, 2, 3])) == [1, 2, 2, 3, 3]
    trace = Trace(np.zeros((5, 3)), np.zeros((5, 3)), np.zeros((5, 3, 3)), np.array([1, 2, 2, 3, 3]))
    assert list(arrival_states(trace, 3)) == [0, 1, 3]


def test_prediction_on_arrival_excludes_the_turn_made_there():
    # start, two drive steps to a node at s = 0.4, two turn steps there, one drive step.
    sigma2 = np.array([0.04, 0.05, 0.06, 0.03, 0.02, 0.025])
    covariances = np.zeros((6, 3, 3))
    covariances[:, 0, 0] = covariances[:, 1, 1] = sigma2 / 2
    profile = PredictedProfile(s=np.array([0.0, 0.2, 0.4, 0.4, 0.4, 0.6]), positions=np.zeros((6, 2)),
                               covariances=covariances, turning=np.array([0, 0, 0, 1, 1, 0], bool),
                               reads=np.zeros(6, bool), readings=np.zeros(6, int),
                               waypoint_s=np.array([0.0, 0.4, 0.6]))
    np.testing.assert_allclose(profile.sigma_at([0.0, 0.1, 0.4, 0.5, 0.6]) ** 2, [0.04, 0.04, 0.06, 0.02, 0.025])
