"""brm-experiments: the closed-loop executor, every sub-command at --quick size, and Dask.

Each quick run goes through ``main()`` and the assertions read the CSV it
wrote. The trend checks are the paper's claims (§9.3-9.4) on the numbers of
that run; sizes and seeds were checked offline over seeds 1-6 (see
``doc/experiments/README.md``), and every tolerance is stated where it is used.
"""
from __future__ import annotations

import os
import sys

import numpy as np
import pytest

import figure_checks as figures
from brm_ros.cli.experiments import main
from brm_ros.core.motion_model import ControlNoise
from brm_ros.core.range_model import RangeModel
from brm_ros.experiments.execute import execute_plan, trial_seed
from brm_ros.experiments.noise import config as noise_config
from brm_ros.experiments.runner import read_csv

#: In process: the quick runs are small, and worker pools (tested below against in-process numbers) would only add
#: process start-up to every sub-command.
WORKERS = "1"


#: (sub-command, *extra) -> the matplotlib figures its quick run saved: (figure, path, dpi).
SAVED_FIGURES: dict = {}


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    """Run a sub-command at --quick size once per module; returns its output folder."""
    done = {}

    def run(name: str, *extra: str):
        key = (name, *extra)
        if key not in done:
            out = tmp_path_factory.mktemp(name)
            with pytest.MonkeyPatch.context() as patch:
                SAVED_FIGURES[key] = figures.saved_figures(patch)
                assert main([name, "--quick", "--workers", WORKERS, "--out", str(out), *extra]) == 0
            done[key] = out
        return done[key]

    return run


def saved_figure(name: str, file_name: str):
    (figure,) = [f for f, path, _ in SAVED_FIGURES[(name,)] if os.path.basename(str(path)) == file_name]
    return figure


def rows_of(folder, name="summary.csv"):
    return read_csv(os.path.join(folder, name))


def pick(rows, **match):
    found = [r for r in rows if all(r[k] == v for k, v in match.items())]
    assert len(found) == 1, (match, rows)
    return found[0]


def assert_files(folder, *names):
    for name in names:
        path = os.path.join(folder, name)
        assert os.path.isfile(path) and os.path.getsize(path) > 0, path


# --- the executor ---------------------------------------------------------------------------

def small_case():
    beacons = np.array([[5.0, 3.0], [12.0, -3.0], [20.0, 2.5]])
    waypoints = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 5.0], [22.0, 5.0]])
    model = RangeModel(max_range=9.0, line_of_sight=False)
    return waypoints, beacons, model


def test_execution_is_seeded_and_ends_at_the_goal_within_the_belief():
    waypoints, beacons, model = small_case()
    start, covariance = np.array([0.0, 0.0, 0.0]), np.diag([0.01, 0.01, 0.0025])
    first = execute_plan(waypoints, start, covariance, beacons, ControlNoise(), model, seed=trial_seed(7, 3))
    again = execute_plan(waypoints, start, covariance, beacons, ControlNoise(), model, seed=trial_seed(7, 3))
    other = execute_plan(waypoints, start, covariance, beacons, ControlNoise(), model, seed=trial_seed(7, 4))
    assert np.array_equal(first.true_poses, again.true_poses)
    assert not np.array_equal(first.true_poses, other.true_poses)
    # The follower stops when the *belief* is within its 0.1 m tolerance of the goal.
    assert np.hypot(*(first.believed_poses[-1, :2] - waypoints[-1])) < 0.1 + 1e-9
    assert first.goal_error == pytest.approx(np.hypot(*(first.true_poses[-1, :2] - waypoints[-1])))


# --- the experiments at --quick size -------------------------------------------------------

# The quick noise/range runs use 3 layouts x 1 execution per level, with beacon trajectories that detour at
# least 25 m from the start-goal line (quality.QUICK): there the paper's effect is large (predicted goal σ
# 2-8 m for the shortest path vs 0.1-0.4 m for the BRM, seeds 1-3 and 2009), so a handful of executions
# resolves it. (With the full design's spread the executed gap is a few tenths of the error and needs the
# full-size run: doc/experiments/README.md.)


def test_noise_quick_brm_beats_shortest_path_at_high_noise(quick):
    out = quick("noise")
    assert_files(out, "trials.csv", "summary.csv", "noise.png", "summary.md")
    summary = rows_of(out)
    low, high = min(r["level"] for r in summary), max(r["level"] for r in summary)
    brm, shortest = pick(summary, level=high, method="brm"), pick(summary, level=high, method="shortest")
    assert brm["arrived_fraction"] == shortest["arrived_fraction"] == 1.0
    # Paper Fig. 5a: at high noise the BRM's true goal error is below the shortest path's (executed; the
    # prediction agrees).
    assert brm["mean_goal_error_m"] < shortest["mean_goal_error_m"]
    assert brm["mean_predicted_std_m"] < shortest["mean_predicted_std_m"]
    # Both degrade with noise (predicted: the same roadmap and beacons at both levels).
    for method in ("brm", "shortest"):
        assert pick(summary, level=high, method=method)["mean_predicted_std_m"] > \
            pick(summary, level=low, method=method)["mean_predicted_std_m"]
    # Execution agrees with the prediction for the BRM: a consistent filter's RMS error is the predicted σ
    # and its mean error 0.8-0.9 of it; a lost filter is off by 10x and more. Factor 2 either way.
    assert 0.5 * brm["mean_predicted_std_m"] < brm["mean_goal_error_m"] < 2 * brm["mean_predicted_std_m"]


def test_range_quick_brm_wins_at_short_range_and_the_gap_closes_at_long_range(quick):
    out = quick("range")
    assert_files(out, "trials.csv", "summary.csv", "range.png")
    summary = rows_of(out)
    short, long = min(r["level"] for r in summary), max(r["level"] for r in summary)
    brm_short, sp_short = pick(summary, level=short, method="brm"), pick(summary, level=short, method="shortest")
    brm_long, sp_long = pick(summary, level=long, method="brm"), pick(summary, level=long, method="shortest")
    # Paper Fig. 5b: with a short range (5 m) the BRM stays near the beacons and keeps a good accuracy ...
    # (At 3 m a BRM plan that passes within 3 m of each beacon is fragile in execution: a robot a metre off
    # its plan misses the readings; the full-size run shows it, doc/experiments/README.md.)
    assert brm_short["mean_goal_error_m"] < sp_short["mean_goal_error_m"]
    # ... with a long range (20 m) both converge: the executed gap is less than half the short-range one, and
    # the predicted relative gap less than a quarter.
    assert abs(brm_long["paired_gap_m"]) < 0.5 * brm_short["paired_gap_m"]

    def relative_gap(brm, shortest):
        return (shortest["mean_predicted_std_m"] - brm["mean_predicted_std_m"]) / brm["mean_predicted_std_m"]

    assert relative_gap(brm_long, sp_long) < 0.25 * relative_gap(brm_short, sp_short)
    assert sp_long["mean_goal_error_m"] < sp_short["mean_goal_error_m"]


def test_speed_quick_transfers_do_the_same_search_with_less_work(quick):
    out = quick("speed")
    assert_files(out, "trials.csv", "summary.csv", "speed.png")
    trials = rows_of(out, "trials.csv")
    assert trials and all(r["error"] == "" for r in trials)
    # Same answers: the speed-up costs nothing in the plan.
    assert all(r["same_path"] is True for r in trials)
    assert max(r["max_covariance_difference"] for r in trials) < 1e-8
    # The same search (the same expansions), where brm applies one stored transfer per edge and brm-ekf
    # runs every EKF step of it: the work per expansion differs by the steps per edge. The wall-clock
    # ratio this buys (paper: "a consistent improvement"; measured 11-19x at quick size) depends on the
    # machine and its load, so it is reported, not asserted here: benchmarks/bench_test_timings.py and
    # benchmarks/bench_roadmap.py print it.
    assert all(r["brm_expansions"] == r["brm_ekf_expansions"] > 0 for r in trials)
    # Less work, counted: per expanded edge brm applies one transfer, brm-ekf runs every EKF step of the edge.
    assert all(r["steps_per_edge"] > 5 for r in trials), [r["steps_per_edge"] for r in trials]
    # The wall-clock speed-up (paper: "a consistent improvement") is a benchmark number, not a test: it is
    # printed here and reported in doc/experiments/README.md from the full-size run.
    print("speed-up per query (brm-ekf / brm):", [round(r["ratio"], 1) for r in trials])
    # The larger map has more nodes and the search does more work (expansions are deterministic).
    sizes = sorted({r["size_m"] for r in trials})
    work = {size: np.mean([r["brm_expansions"] for r in trials if r["size_m"] == size]) for size in sizes}
    assert work[sizes[-1]] > work[sizes[0]]
    summary = rows_of(out)
    assert summary[-1]["nodes"] > summary[0]["nodes"] and all(r["same_path"] is True for r in summary)


@pytest.mark.parametrize("name", ["noise", "range"])
def test_quality_figures_plot_the_summary_numbers(quick, name):
    """What the figure shows is what summary.csv says: per method, the median error and the predicted σ at
    each level (right panel), the mean error (left panel), in the method's colour."""
    summary = rows_of(quick(name))
    figure = saved_figure(name, f"{name}.png")
    left, right = figure.axes[:2]
    checked = 0
    for method, colour in (("brm", "tab:blue"), ("shortest", "tab:red")):
        rows = sorted((r for r in summary if r["method"] == method), key=lambda r: r["level"])
        levels = np.array([r["level"] for r in rows], float)
        for ax, key in ((right, "median_goal_error_m"), (right, "mean_predicted_std_m"), (left, "mean_goal_error_m")):
            expected = np.column_stack([levels, [r[key] for r in rows]])
            drawn = [figures.line_data(line) for line in figures.lines_of_colour(ax, colour)]
            assert any(d.shape == expected.shape and np.allclose(d, expected, rtol=1e-12) for d in drawn), (method, key)
            checked += 1
    assert checked == 6 and len(levels) >= 2


def test_speed_figure_plots_every_query(quick):
    trials = [r for r in rows_of(quick("speed"), "trials.csv") if r["error"] == ""]
    figure = saved_figure("speed", "speed.png")
    depth, length, ratio = figure.axes[:3]
    for ax, key in ((depth, "path_edges"), (length, "path_length_m")):
        for column, colour in (("brm_ekf_search_s", "tab:red"), ("brm_search_s", "tab:blue")):
            expected = np.array([[r[key], r[column]] for r in trials], float)
            drawn = [figures.line_data(line) for line in figures.lines_of_colour(ax, colour)]
            assert any(d.shape == expected.shape and np.allclose(d, expected, rtol=1e-12) for d in drawn), (key, column)
    offsets = ratio.collections[0].get_offsets()
    np.testing.assert_allclose(offsets, [[r["path_length_m"], r["ratio"]] for r in trials], rtol=1e-12)


def test_indoor_quick_brm_is_better_localised(quick):
    out = quick("indoor")
    assert_files(out, "trials.csv", "summary.csv", "indoor.png", "indoor_sigma.png")
    summary = rows_of(out)
    brm, shortest = pick(summary, method="brm"), pick(summary, method="shortest")
    assert brm["path_length_m"] >= shortest["path_length_m"] - 1e-9
    # Paper Fig. 7: the BRM detours through beacon coverage and arrives better localised; the shortest
    # path's uncertainty peaks in the dark middle corridor. Predictions: deterministic for the seed. The quick
    # executions (2 per plan) only check that every plan runs to the goal.
    assert brm["predicted_std_m"] < shortest["predicted_std_m"]
    assert brm["max_predicted_std_m"] < shortest["max_predicted_std_m"]
    assert all(r["runs"] == brm["runs"] > 0 and r["arrived_fraction"] == 1.0 for r in summary)
    # The predicted-vs-executed columns are what the trials say (independent recomputation).
    trials = rows_of(out, "trials.csv")
    for row in summary:
        errors = np.array([t["localization_error_m"] for t in trials if t["method"] == row["method"]])
        assert row["rms_localization_error_m"] == pytest.approx(np.sqrt(np.mean(errors ** 2)), rel=1e-12)
        assert row["predicted_over_rms"] == pytest.approx(row["predicted_std_m"] / row["rms_localization_error_m"])


def test_campus_design_only_the_gateway_lights_the_goal_pocket():
    """The redesigned campus: no beacon within 100 m of the goal except the gateway, which is out of range."""
    from brm_ros.experiments import campus

    for quick_size in (True, False):
        world, start, goal = campus.build(campus.config(quick=quick_size))
        distance = np.hypot(*(world.beacons - goal).T)
        gateway = world.beacons[-campus.GATEWAY_BEACONS:]
        assert np.all(distance[:-campus.GATEWAY_BEACONS] > campus.GOAL_DARK)
        # The gateway is north of the goal on the west street, beyond the radio range of the goal itself.
        assert np.all(np.hypot(*(gateway - goal).T) > world.range_model.max_range)
        assert np.all(gateway[:, 1] > goal[1]) and np.all(np.abs(gateway[:, 0] - goal[0]) < 12.0)


def test_campus_quick_route_decides_the_goal_belief(quick):
    out = quick("campus")
    assert_files(out, "trials.csv", "summary.csv", "campus.png", "campus_sigma.png")
    summary = rows_of(out)
    brm, minmax, shortest = (pick(summary, method=m) for m in ("brm", "minmax", "shortest"))
    # Paper Fig. 8: the BRM detours through beacon coverage (here: down the west street past the gateway) and
    # arrives far better localised than the shortest path, which drives its last ~100 m in the dark.
    # Predictions, deterministic for the seed: 1.124 m (brm), 1.124 m (minmax), 6.90 m (shortest).
    for plan in (brm, minmax):
        assert plan["predicted_std_m"] < 0.5 * shortest["predicted_std_m"]
        assert plan["path_length_m"] > shortest["path_length_m"]
    # Min-max minimises the largest σ on the way: none of the others does better on that.
    assert minmax["max_predicted_std_m"] <= min(brm["max_predicted_std_m"], shortest["max_predicted_std_m"]) + 1e-9
    # Every prediction stays where an EKF linearisation means something: σ below a quarter of the 40 m range
    # all along every plan (the old design predicted 64 m on the way).
    assert all(r["max_predicted_std_m"] < 10.0 for r in summary)
    # (Plain BRM is not guaranteed to beat min-max on its own objective: one label per node, pruned by trace,
    # is a heuristic under the covariances' partial order; full size, min-max's goal is the better one,
    # quick size they tie to 4e-5. At full size the plain BRM also crosses the dark goal pocket on the way to
    # the gateway (σ 6.4 m) and most executions are lost: doc/experiments/README.md.)
    assert all(r["runs"] == brm["runs"] > 0 and r["arrived_fraction"] == 1.0 for r in summary)


# --- executors ------------------------------------------------------------------------------

#: The quick noise run cut to its first layout (--runs 1 is the quick size already).
SMALL = ["noise", "--quick", "--layouts", "1", "--runs", "1"]


@pytest.fixture(scope="module")
def small_inline(quick):
    """trials.csv of the SMALL run in this process (--workers 1): the first layout's rows of the quick noise run.

    A layout (beacons, roadmap, execution seeds) is a function of (seed, layout index) only (:mod:`.quality`), so
    the one-layout run computes exactly those rows; taking them from the run the noise test made anyway saves
    running it again (and checks that property on the way: a one-layout run elsewhere must equal them).
    """
    rows = [r for r in rows_of(quick("noise"), "trials.csv") if r["layout"] == 0]
    assert rows and {r["level"] for r in rows} == set(noise_config(quick=True).levels)
    return rows


def test_same_numbers_in_process_and_in_worker_processes(tmp_path, small_inline):
    assert main([*SMALL, "--workers", "2", "--out", str(tmp_path)]) == 0
    assert rows_of(tmp_path, "trials.csv") == small_inline


def test_same_numbers_on_a_dask_cluster(tmp_path, small_inline):
    distributed = pytest.importorskip("dask.distributed", reason="the optional 'dask' extra is not installed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        assert main([*SMALL, "--dask", cluster.scheduler_address, "--out", str(tmp_path)]) == 0
    assert rows_of(tmp_path, "trials.csv") == small_inline


def test_dask_missing_gives_a_clear_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)     # import fails as if not installed
    assert main([*SMALL, "--dask", "tcp://127.0.0.1:1", "--out", str(tmp_path)]) == 2
    assert "pip install 'brm_ros[dask]'" in capsys.readouterr().err


def test_bad_arguments_exit_with_usage():
    with pytest.raises(SystemExit):
        main(["noise", "--workers", "0"])
    with pytest.raises(SystemExit):
        main(["no-such-experiment"])
