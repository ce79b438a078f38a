"""The closed-loop Monte Carlo with failures: few runs, checked against the map, the recorded runs and the formulas.

Independent truths: the office map's obstacle cells (read with the reference
reader of test/reference_models.py, distances computed here by brute force),
the recorded fault-free runs in doc/office_experiment_runs.csv (with a
tolerance), and the χ² quantile of the lost rule from scipy.
"""
import csv
from pathlib import Path

import numpy as np
import pytest
from scipy import stats
from scipy.spatial import cKDTree

import reference_models as ref
from brm_ros.demo import fault_experiment, office_experiment
from brm_ros.demo.fault_sets import FAULT_SETS, fault_overrides
from brm_ros.resources import config_file

REPO = Path(__file__).resolve().parent.parent
#: The simulator's default footprint (config/brm_sim.yaml faults.footprint_radius).
FOOTPRINT = 0.15


@pytest.fixture(scope="module")
def plans():
    return office_experiment.plan_methods(("brm", "shortest"))


def test_the_lost_rule_is_one_metre_from_the_goal_or_outside_3_sigma():
    threshold = stats.chi2.ppf(1 - 2 * stats.norm.sf(3.0), 2)          # 3σ two-sided in 1-D, as χ²(2)
    assert office_experiment.LOST_MAHALANOBIS2 == pytest.approx(threshold)
    covariance = np.diag([0.04, 0.01])
    goal = np.array([10.0, 0.0])
    # 0.5 m off the goal; believed 0.3 m off in x: (0.3)²/0.04 = 2.25 < 11.83 → not lost.
    assert not office_experiment.is_lost([10.5, 0.0], goal, [10.2, 0.0], covariance)
    # The same, 1.1 m off the goal → lost.
    assert office_experiment.is_lost([11.1, 0.0], goal, [10.8, 0.0], covariance)
    # At the goal but 0.35 m off in y: 0.35²/0.01 = 12.25 > 11.83 → lost.
    assert office_experiment.is_lost([10.0, 0.35], goal, [10.0, 0.0], covariance)


def recorded_runs():
    with open(REPO / "doc" / "office_experiment_runs.csv") as handle:
        return {(row["method"], int(row["seed"])): row for row in csv.DictReader(handle)}


def test_without_faults_the_runs_are_the_recorded_ones(plans):
    _, by_method = plans
    recorded = recorded_runs()
    for method in ("brm", "shortest"):
        for seed in (0, 1):
            run = office_experiment.execute(method, by_method[method].waypoints, seed, faults="none")
            row = recorded[(method, seed)]
            assert run.final_error == pytest.approx(float(row["final_error_m"]), abs=1e-4)
            assert run.nees == pytest.approx(float(row["nees"]), abs=1e-4)
            assert run.arrived and not run.collided and not run.lost


def obstacle_centres():
    obstacles, resolution, origin = ref.read_map_obstacles(config_file("maps/office.yaml"))
    rows, cols = np.nonzero(obstacles)
    return np.column_stack([origin[0] + (cols + 0.5) * resolution, origin[1] + (rows + 0.5) * resolution]), resolution


def test_runs_under_all_faults_are_reproducible_and_collide_only_against_walls(plans):
    _, by_method = plans
    centres, resolution = obstacle_centres()
    tree = cKDTree(centres)
    outcomes = []
    for seed in range(3):
        for method in ("brm", "shortest"):
            run = office_experiment.execute(method, by_method[method].waypoints, seed, faults="all")
            again = office_experiment.execute(method, by_method[method].waypoints, seed, faults="all")
            np.testing.assert_array_equal(run.trace.truth, again.trace.truth)
            np.testing.assert_array_equal(run.trace.covariance, again.trace.covariance)
            assert (run.collided, run.lost, run.arrived) == (again.collided, again.lost, again.arrived)
            # Every true position is clear of the obstacles by the footprint; a collided run's last one
            # within a step (0.05 m) and a cell diagonal of touching.
            truth = run.trace.truth[:, :2]
            nearest = tree.query(np.vstack([truth[::10], truth[-1:]]))[0]
            assert np.all(nearest > FOOTPRINT - resolution), (method, seed, nearest.min())
            if run.collided:
                assert nearest[-1] < FOOTPRINT + 0.05 + resolution * np.sqrt(2)
                assert not run.arrived
            outcomes.append(run)
    assert {e.faults for e in outcomes} == {"all"}
    # Steering on the belief under every fault, seeds 0-2 include a collision: the contact branch ran.
    assert any(e.collided for e in outcomes)


def test_the_table_and_summary_gain_collided_and_lost(tmp_path):
    out = tmp_path / "mc"
    assert office_experiment.main(["--runs", "1", "--methods", "shortest", "--faults", "outliers",
                                   "--workers", "1", "--out", str(out)]) == 0
    with open(out / "summary.csv") as handle:
        row = next(csv.DictReader(handle))
    assert {"collided", "lost", "arrived", "runs", "ratio", "median_nees"} <= set(row)
    assert int(row["collided"]) + int(row["lost"]) <= int(row["runs"]) == 1


def test_the_failure_experiment_prints_writes_and_draws_every_set(tmp_path, capsys):
    out = tmp_path / "fe"
    sets = ["none", "odometry"]
    assert fault_experiment.main(["--runs", "1", "--methods", "shortest", "--sets", *sets, "--workers", "1",
                                  "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    with open(out / "failures.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [r["faults"] for r in rows] == sets and all(r["localizer"] == "gated" for r in rows)
    for r in rows:
        assert f"{r['faults']:<17} gated     shortest" in printed
    assert (out / "failures.png").stat().st_size > 10000
    table = (out / "failures.md").read_text().splitlines()
    assert table[2].startswith("| none | gated | shortest | ") and table[3].startswith("| odometry | gated | shortest")
    compact = table[len(rows) + 3:]
    assert compact[0].startswith("| faults | localizer | shortest failed") and len(compact) == 2 + len(sets)


def test_unknown_fault_sets_are_refused_and_none_keeps_only_wall_contact():
    with pytest.raises(ValueError, match="faults: expected one of"):
        fault_overrides("gremlins")
    assert fault_overrides("none") == {"faults.wall_contact": True}
    assert set(FAULT_SETS) >= {"none", "nlos", "outliers", "dropout", "odometry", "all"}


def test_indoor_fault_runs_without_faults_are_the_experiments_runs():
    """The indoor experiment's own trial and the fault runner's, fault set none minus wall contact, agree."""
    from brm_ros.demo import indoor_faults
    from brm_ros.experiments.examples import example_world, execution_trial
    from brm_ros.sim.faults import FaultParameters

    config, plans = indoor_faults.indoor_plans(("shortest",))
    waypoints = plans["shortest"].waypoints
    mine = indoor_faults.indoor_trial((config, "shortest", waypoints, 0, FaultParameters(), "gated"))
    theirs = execution_trial((config, "shortest", waypoints, 0))
    assert mine["final_error_m"] == pytest.approx(theirs["localization_error_m"], abs=1e-12)
    assert mine["arrived"] == theirs["arrived"] and not mine["collided"]
    # The beacon faults hit the beacon the BRM plan sees most: a beacon of the world, by index.
    world, _, _ = example_world(config)
    assert indoor_faults.indoor_faults("dropout", 3).dropout_beacon == 3
    assert indoor_faults.indoor_faults("moved", 2).moved_beacon == 2
    assert 0 <= indoor_faults.most_read_beacon(world, waypoints) < len(world.beacons)
