"""The office Monte Carlo: the planner's predicted σ against executed runs, at the goal and along the path.

Statistics: the rms of N final errors |true − believed| has a relative
standard deviation of about c/sqrt(N), c between 1/2 (isotropic 2-D error)
and 1/sqrt(2) (1-D); bootstrapping 100 office runs gives c ≈ 0.59 (brm) and
0.70 (shortest). With N = 100 that is 5.9 % / 7 %: a prediction off by the
band's 20–25 % is ≥ 2.9 sd away from 1, the pre-heading-exact predictions
(×1.5 brm, ×2.65 shortest) are ≥ 6 sd outside it. 100 runs of each method take
~110 CPU-seconds (two worker processes).

Measured with the heading-exact planner and the follower's expected steering
(``roadmap.steering_per_meter``, test_expected_steering.py): predicted σ / rms
error 0.97 (brm) and 1.03 (shortest) over seeds 0–99; without the steering
term 0.94 / 0.92, the planner then ~2 % (brm) to ~9 % (shortest) below the
localizer's own σ, because the follower's heading corrections while driving
(about 0.085 rad per metre) are charged turn noise by the control-noise law.
The pred / localizer checks below pin that down (the localizer itself is
consistent: its σ matches the rms error, see test_localizer_consistency.py).
"""
import numpy as np
import pytest

from brm_ros.demo import office_experiment
from brm_ros.demo.figures import find_artist
from brm_ros.demo.prediction import (PredictedProfile, Trace, arrival_states, path_progress, position_sigma,
                                     states_at, targets_from_follower_indices)

RUNS = 100
METHODS = ("brm", "shortest")
#: Acceptance band of predicted σ / rms |true − believed| (issue #11).
BAND = (0.8, 1.25)
#: Along the path (six comparisons, each with the same ~8 % sd): about ±3 sd.
ALONG_BAND = (0.75, 1.33)
#: predicted σ / the localizer's own σ: nearly noise-free (the localizer's σ hardly depends on the
#: noise draw: 1-1.6 % relative sd per run); measured 1.015 (brm), 1.022 (shortest).
FILTER_BAND = (0.95, 1.05)
FOLLOWER_TOLERANCE = 0.1   # config/brm_sim.yaml controller.waypoint_tolerance


@pytest.fixture(scope="module")
def experiment():
    return office_experiment.run(runs=RUNS, workers=2, methods=METHODS, say=lambda text: None)


def rms(values):
    return float(np.sqrt(np.mean(np.square(values))))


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
    for method in METHODS:
        runs = experiment.of(method)
        # Independent of summarise: the plan's goal covariance and the raw final states.
        predicted = float(np.sqrt(np.trace(experiment.plans[method].goal_covariance[:2, :2])))
        executed = rms([np.linalg.norm(e.trace.truth[-1, :2] - e.trace.belief[-1, :2]) for e in runs])
        localizer = float(np.sqrt(np.mean([np.trace(e.trace.covariance[-1][:2, :2]) for e in runs])))
        assert BAND[0] <= predicted / executed <= BAND[1], (method, predicted, executed)
        assert FILTER_BAND[0] <= predicted / localizer <= FILTER_BAND[1], (method, predicted, localizer)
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
    for k in picks:
        predicted = float(position_sigma(plan.covariances[k]))      # the search's own per-waypoint output
        executed = rms([np.linalg.norm(e.trace.truth[i[k], :2] - e.trace.belief[i[k], :2])
                        for e, i in zip(runs, states)])
        localizer = float(np.sqrt(np.mean([np.trace(e.trace.covariance[i[k]][:2, :2]) for e, i in zip(runs, states)])))
        assert ALONG_BAND[0] <= predicted / executed <= ALONG_BAND[1], (method, k, predicted, executed)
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
