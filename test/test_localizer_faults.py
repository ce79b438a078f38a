"""The localizer under the simulator's faults: gating against outliers, NLOS-aware update, silent beacons.

NEES test as in test_localizer_consistency: over N seeded runs the average
NEES at a step, times N, is χ²(3N) for a consistent filter; the 95 % interval
of that law is the bound. The NLOS expectation is checked against the
formulas written out here on a grid whose wall the test places.
"""

import numpy as np
import pytest
from scipy import stats

from brm_ros.core.motion_model import wrap_angle
from brm_ros.core.range_model import RangeModel
from brm_ros.core.walls import grid_wall_count
from brm_ros.localization.beacon_health import BeaconHealth
from brm_ros.localization.ekf_localizer import EkfLocalizer
from brm_ros.localization.fusion import StreamFusion
from brm_ros.localization.nlos import NlosModel
from brm_ros.localization.settings import localizer_settings_from
from brm_ros.planning.world.occupancy_map import OccupancyMap
from brm_ros.sim.settings import sim_settings_from
from brm_ros.sim.world import build_simulation, load_world
from parameter_fixtures import shipped_parameters


ROUTE = np.array([[3.0, 12.0], [3.0, 22.4], [12.0, 22.4], [12.0, 21.9]])
RUNS = 20
#: The plain EKF's runs: it only has to be shown inconsistent, by a mean NEES over its runs above 3x the
#: upper 95 % bound of that many runs. Its NEES is huge, not marginal: over seeds 500-559, every one of the
#: 51 windows of 10 consecutive seeds has a mean NEES of 18.8 or more at each check step, against
#: 3 x 4.70 = 14.1 for 10 runs; seeds 500-509 give 65-159. (The gated filter keeps RUNS: there the test
#: is that it stays inside the bounds, and fewer runs would widen them.) Half the plain runs: -2.5 CPU-s.
PLAIN_RUNS = 10
CHECK_STEPS = (100, 200, 300)
#: As in test_localizer_consistency: at 5 Hz the fault-free filter is consistent (2.5 Hz: mildly over-confident).
RANGE_RATE = 5.0
#: 10 % of the readings get a N(0, (2 m)²) error.
OUTLIERS = {"faults.outlier_probability": 0.1, "faults.outlier_std": 2.0, "range_rate": RANGE_RATE}
#: A plain EKF: every reading is fused.
NO_GATE = 1e12


@pytest.fixture(scope="module")
def office_world():
    return load_world(sim_settings_from(shipped_parameters("brm_sim")))


def closed_loop(seed, world, steps, gate, sim_overrides):
    sim_settings = sim_settings_from({**shipped_parameters("brm_sim"), "seed": seed, **sim_overrides})
    loc_settings = localizer_settings_from(shipped_parameters("brm_localizer"))
    simulation = build_simulation(sim_settings, world)
    simulation.set_path(ROUTE)
    localizer = EkfLocalizer(sim_settings.initial_pose, loc_settings.initial_covariance,
                             loc_settings.control_noise, loc_settings.range_model, gate)
    fusion = StreamFusion(localizer)
    fusion.set_beacons(world.beacons)
    fusion.on_odometry(simulation.time, simulation.robot.odometry_pose)
    values = []
    for _ in range(steps):
        step = simulation.step()
        fusion.on_sweep(step.time, step.odometry_pose, *step.readings)
        error = step.true_pose - localizer.mean
        error[2] = wrap_angle(error[2])
        values.append(float(error @ np.linalg.solve(localizer.covariance, error)))
    return np.array(values), fusion.counters


def nees_bounds(runs, dof=3, confidence=0.95):
    tail = (1 - confidence) / 2
    return stats.chi2.ppf([tail, 1 - tail], dof * runs) / runs


def test_under_ten_percent_outliers_the_gated_filter_stays_consistent_and_a_plain_ekf_does_not(office_world):
    steps = max(CHECK_STEPS)
    gated = [closed_loop(seed, office_world, steps, 9.0, OUTLIERS) for seed in range(500, 500 + RUNS)]
    plain = [closed_loop(seed, office_world, steps, NO_GATE, OUTLIERS) for seed in range(500, 500 + PLAIN_RUNS)]
    low, high = nees_bounds(RUNS)
    plain_high = nees_bounds(PLAIN_RUNS)[1]
    gated_nees = np.mean([v for v, _ in gated], axis=0)
    plain_nees = np.mean([v for v, _ in plain], axis=0)
    report = {k: (round(float(gated_nees[k - 1]), 2), round(float(plain_nees[k - 1]), 2)) for k in CHECK_STEPS}
    print(f"average NEES (gated over {RUNS} runs, plain over {PLAIN_RUNS}): {report}; 95 % bounds "
          f"[{low:.2f}, {high:.2f}], plain's upper {plain_high:.2f}")
    for k in CHECK_STEPS:
        assert low <= gated_nees[k - 1] <= high, (k, report)
        assert plain_nees[k - 1] > 3 * plain_high, (k, report)
    # The gate rejected about the outliers: 10 % of the readings, minus the small ones it cannot tell apart.
    rejected = sum(c.ranges_rejected for _, c in gated) / sum(c.ranges_applied + c.ranges_rejected for _, c in gated)
    assert 0.05 < rejected < 0.11
    assert all(c.ranges_rejected == 0 for _, c in plain)


def one_wall_grid():
    """8 m x 4 m, 0.1 m cells, a wall at x in [4.0, 4.2)."""
    data = np.zeros((40, 80), dtype=np.int8)
    data[:, 40:42] = 100
    return OccupancyMap(data, 0.1, (0.0, 0.0, 0.0))


def test_the_nlos_aware_update_expects_the_bias_and_variance_of_the_walls_crossed():
    grid = one_wall_grid()
    model, nlos = RangeModel(), NlosModel(bias_per_wall=0.3, std_per_wall=0.1)
    covariance = np.diag([0.04, 0.04, 0.01])
    mean = np.array([2.0, 2.0, 0.0])
    reading = 4.6
    for beacon, walls in (((6.0, 2.0), 1), ((2.0, 3.5), 0)):
        d = float(np.hypot(*(mean[:2] - beacon)))
        aware = EkfLocalizer(mean, covariance, None, model, 9.0, nlos=nlos,
                             wall_count=grid_wall_count(grid, grid.obstacle_mask()))
        result = aware.update_range(beacon, reading)
        h = d + model.bias_slope * d + model.bias_offset + walls * 0.3
        Q = (model.std_slope * d + model.std_offset) ** 2 + walls * (0.3 ** 2 + 0.1 ** 2)
        assert result.innovation.innovation == pytest.approx(reading - h)
        np.testing.assert_allclose(result.innovation.Q, [Q])
    # Without the map (no wall counter) the same reading is judged by the line-of-sight model.
    blind = EkfLocalizer(mean, covariance, None, model, 9.0, nlos=nlos)
    d = 4.0
    assert blind.update_range((6.0, 2.0), reading).innovation.innovation == pytest.approx(
        reading - (d + model.bias_slope * d + model.bias_offset))


def test_a_beacon_that_stops_answering_is_reported_after_the_timeout_and_only_then():
    health = BeaconHealth(timeout_s=5.0, max_range=10.0)
    beacons = np.array([[2.0, 0.0], [30.0, 0.0], [6.0, 2.0]])   # in range; out of range; behind the wall
    grid = one_wall_grid()
    walls = grid_wall_count(grid, grid.obstacle_mask())
    mean = np.array([2.0, 2.0, 0.0])
    reports = {}
    for k in range(0, 100):                 # 0.2 s apart; beacon 0 is heard until t = 8 s
        t = 0.2 * k
        if t <= 8.0:
            health.heard(0, t)
        reports[round(t, 1)] = health.update(t, mean, beacons, walls)
    assert all(reports[t] == [] for t in reports if t <= 13.0)
    assert all(reports[t] == [0] for t in reports if t >= 13.2)
    # Without the map the beacon behind the wall is expected too: not heard from the start, reported after 5 s.
    blind = BeaconHealth(timeout_s=5.0, max_range=10.0)
    assert blind.update(0.0, mean, beacons) == [] and blind.update(5.2, mean, beacons) == [0, 2]
