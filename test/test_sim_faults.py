"""Simulator faults: each one's statistics against its parameters, in geometry the test lays out.

Independent truths: wall positions drawn in the test's own grids, the range
law written out here (h(d) = d + μ_m d + μ_c, σ(d) = σ_m d + σ_c), the moments
of the fault laws from their definitions (a sum of k exponentials of mean b has
mean k b and variance k b²), and binomial / normal 99.9 % bounds (±3.29 σ) on
seeded draws.
"""
import numpy as np
import pytest
from scipy import stats

from brm_ros.core.motion_model import ControlNoise
from brm_ros.core.range_model import RangeModel
from brm_ros.core.walls import count_wall_crossings, grid_wall_count
from brm_ros.planning.world.occupancy_map import OccupancyMap
from brm_ros.sim.contact import footprint_contact
from brm_ros.sim.controller import FollowerParameters
from brm_ros.sim.faults import BeaconFaults, FaultParameters, fault_generator
from brm_ros.sim.faulty_uwb import sample_faulty_ranges
from brm_ros.sim.robot import SimulatedRobot
from brm_ros.sim.settings import sim_settings_from
from brm_ros.sim.simulation import Simulation
from brm_ros.sim.uwb import grid_line_of_sight

Z = stats.norm.ppf(0.9995)   # 3.29


def h(d, model):
    return d + model.bias_slope * d + model.bias_offset


def sigma(d, model):
    return model.std_slope * d + model.std_offset


def two_wall_grid():
    """10 m x 4 m, 0.1 m cells; walls (2 cells thick) at x in [3.0, 3.2) and [6.0, 6.2), full height."""
    data = np.zeros((40, 100), dtype=np.int8)
    data[:, 30:32] = 100
    data[:, 60:62] = 100
    return OccupancyMap(data, 0.1, (0.0, 0.0, 0.0))


# (robot, beacon, walls): the walls are the vertical bands x ∈ [3, 3.2) and [6, 6.2).
WALL_COUNT_CASES = [
    ((1.0, 2.0), (2.5, 3.0), 0),
    ((1.0, 2.0), (4.0, 1.0), 1),
    ((1.0, 2.0), (8.0, 3.5), 2),
    ((4.0, 0.5), (5.5, 3.9), 0),      # between the walls
    ((8.0, 2.0), (3.1, 2.0), 1),      # beacon mounted in the first wall, seen across the second
]


@pytest.mark.parametrize("robot, beacon, walls", WALL_COUNT_CASES)
def test_walls_crossed_are_counted_once_each_and_not_in_the_endpoint_cells(robot, beacon, walls):
    grid = two_wall_grid()
    got = count_wall_crossings(grid, grid.obstacle_mask(), np.array([robot]), np.array([beacon]))
    assert got.tolist() == [walls]


def test_the_wall_counter_is_pairwise():
    grid = two_wall_grid()
    robots = np.array([c[0] for c in WALL_COUNT_CASES])
    beacons = np.array([c[1] for c in WALL_COUNT_CASES])
    assert grid_wall_count(grid, grid.obstacle_mask())(robots, beacons).tolist() == [c[2] for c in WALL_COUNT_CASES]


def _asked_once(geometry):
    """``geometry`` (line of sight, wall count) answered once per distinct question: every sweep here asks about
    the same robot and beacon, and what is tested is the sampling, not the grid traversal."""
    answers = {}

    def cached(*arrays):
        key = tuple(np.asarray(a).tobytes() for a in arrays)
        if key not in answers:
            answers[key] = geometry(*arrays)
        return np.array(answers[key], copy=True)
    return cached


def nlos_sweeps(faults, walls_case, sweeps=20000, seed=3, model=RangeModel()):
    grid = two_wall_grid()
    blocked = grid.obstacle_mask()
    robot, beacon = np.array(walls_case[0]), np.array([walls_case[1]])
    range_rng, fault_rng = np.random.default_rng(seed), np.random.default_rng(seed + 1)
    line_of_sight = _asked_once(grid_line_of_sight(grid, blocked))
    wall_count = _asked_once(grid_wall_count(grid, blocked))
    readings = [sample_faulty_ranges(robot, beacon, [True], model, faults, range_rng, fault_rng,
                                     line_of_sight, wall_count)
                for _ in range(sweeps)]
    return np.array([r.ranges[0] for r in readings if len(r)]), float(np.hypot(*(robot - beacon[0]))), len(readings)


@pytest.mark.parametrize("case", [1, 2])
def test_nlos_readings_are_long_by_the_mean_bias_per_wall_with_the_larger_variance(case):
    walls = WALL_COUNT_CASES[case][2]
    faults = FaultParameters(nlos_bias_per_wall=0.3, nlos_std_per_wall=0.1, nlos_max_walls=2)
    model = RangeModel()
    readings, d, sweeps = nlos_sweeps(faults, WALL_COUNT_CASES[case], model=model)
    assert readings.size == sweeps                      # through the walls instead of dropped
    mean = h(d, model) + walls * 0.3
    variance = sigma(d, model) ** 2 + walls * (0.3 ** 2 + 0.1 ** 2)
    n = readings.size
    assert abs(readings.mean() - mean) < Z * np.sqrt(variance / n)
    # The sample variance of a gamma + normal mix: a 5 % band is > 5 of its standard errors at n = 20000.
    assert readings.var() == pytest.approx(variance, rel=0.05)
    # The bias is positive: the readings' excess over line of sight is skewed long.
    assert stats.skew(readings) > 0.2


def test_without_nlos_a_wall_drops_the_beacon_and_beyond_max_walls_nlos_drops_it_too():
    readings, _, _ = nlos_sweeps(FaultParameters(outlier_probability=1e-9), WALL_COUNT_CASES[1], sweeps=50)
    assert readings.size == 0
    readings, _, _ = nlos_sweeps(FaultParameters(nlos_bias_per_wall=0.3, nlos_max_walls=1), WALL_COUNT_CASES[2],
                                 sweeps=50)
    assert readings.size == 0
    readings, _, _ = nlos_sweeps(FaultParameters(nlos_bias_per_wall=0.3, nlos_max_walls=1), WALL_COUNT_CASES[1],
                                 sweeps=50)
    assert readings.size == 50


def test_outliers_come_at_the_configured_rate_with_the_configured_spread():
    p, outlier_std, d = 0.1, 2.0, 5.0
    model = RangeModel()
    faults = FaultParameters(outlier_probability=p, outlier_std=outlier_std)
    range_rng, fault_rng = np.random.default_rng(5), np.random.default_rng(6)
    beacons = np.array([[d, 0.0]])
    n = 40000
    readings = np.array([sample_faulty_ranges(np.zeros(2), beacons, [True], model, faults, range_rng,
                                              fault_rng).ranges[0] for _ in range(n)])
    residual = readings - h(d, model)
    s = sigma(d, model)
    # Residuals beyond 6 σ are outliers (clean ones essentially never are); P = p · P(|N(0, s² + σo²)| > 6 s).
    far = np.abs(residual) > 6 * s
    expected = p * 2 * stats.norm.sf(6 * s / np.hypot(s, outlier_std)) + (1 - p) * 2 * stats.norm.sf(6)
    assert abs(far.mean() - expected) < Z * np.sqrt(expected * (1 - expected) / n)
    # The overall variance is the mixture's: σ² + p σo².
    assert residual.var() == pytest.approx(s ** 2 + p * outlier_std ** 2, rel=0.05)


def open_simulation(faults, beacons, seed=0, waypoints=None, control_period=0.1, range_every=1, grid=None):
    touches = None
    if grid is not None:
        touches = footprint_contact(grid, grid.obstacle_mask(), faults.footprint_radius)
    simulation = Simulation(np.array([1.0, 1.0, 0.0]), ControlNoise(), RangeModel(), beacons,
                            FollowerParameters(), control_period, np.random.default_rng(seed),
                            np.random.default_rng(seed + 1), range_every=range_every,
                            faults=faults, fault_rng=fault_generator(seed), touches=touches)
    if waypoints is not None:
        simulation.set_path(waypoints)
    return simulation


def test_a_dropped_beacon_answers_until_its_time_and_never_after():
    beacons = np.array([[3.0, 1.0], [1.0, 4.0]])
    simulation = open_simulation(FaultParameters(dropout_beacon=0, dropout_time=3.0), beacons)
    heard = {0: [], 1: []}
    for _ in range(60):
        step = simulation.step()
        for index in step.ranges.beacon_indices:
            heard[int(index)].append(step.time)
    assert len(heard[1]) == 60                                   # the other beacon keeps answering
    assert max(heard[0]) < 3.0 and len(heard[0]) == 29           # t = 0.1 .. 2.9 s


def test_random_beacon_deaths_are_exponential_with_the_configured_rate():
    rate, count = 0.02, 5000
    schedule = BeaconFaults(np.zeros((count, 2)), FaultParameters(dropout_rate=rate), np.random.default_rng(9))
    # Mean 1/rate, std of the mean 1/(rate √n); and P(alive at t) = exp(-rate t).
    assert abs(schedule.death_time.mean() - 1 / rate) < Z / (rate * np.sqrt(count))
    q = np.exp(-rate * 30.0)
    assert abs(schedule.alive(30.0).mean() - q) < Z * np.sqrt(q * (1 - q) / count)


def test_a_moved_beacon_ranges_from_its_new_place_while_the_published_one_stays():
    beacons = np.array([[5.0, 1.0]])
    faults = FaultParameters(moved_beacon=0, moved_offset=(0.0, 2.0), moved_time=1.0)
    simulation = open_simulation(faults, beacons)
    before, after = [], []
    for _ in range(400):
        step = simulation.step()
        (before if step.time < 1.0 else after).append(step.ranges.ranges[0])
    model = RangeModel()
    d_old, d_new = 4.0, np.hypot(4.0, 2.0)                      # the robot stands at (1, 1)
    for readings, d in ((before, d_old), (after, d_new)):
        readings = np.array(readings)
        assert abs(readings.mean() - h(d, model)) < Z * sigma(d, model) / np.sqrt(readings.size)
    np.testing.assert_array_equal(simulation.beacons, beacons)   # what /beacons publishes


def test_odometry_reports_the_scaled_distance_and_slips_come_at_their_rate():
    faults = FaultParameters(odometry_scale_error=0.03, slip_probability=0.2, slip_fraction=0.5)
    noise = ControlNoise(down_per_sqrt_meter=1e-4, cross_per_sqrt_meter=1e-4, turn_per_sqrt_meter=1e-4)
    robot = SimulatedRobot([0.0, 0.0, 0.0], noise, np.random.default_rng(1))
    rng = np.random.default_rng(2)
    step_length, n = 0.05, 4000
    executed = np.array([robot.step([step_length, 0.0, 0.0], faults, rng) for _ in range(n)])
    # The odometry integrates (1 + e) D, noise-free: exactly (1 + e) n D along x.
    assert robot.odometry_pose[0] == pytest.approx(1.03 * n * step_length, rel=1e-9)
    slipped = executed[:, 0] < 0.75 * step_length
    assert abs(slipped.mean() - 0.2) < Z * np.sqrt(0.2 * 0.8 / n)
    np.testing.assert_allclose(executed[slipped, 0], 0.5 * step_length, rtol=0.01)
    # The truth covers (1 - p f) of the commanded distance on average.
    assert robot.true_pose[0] == pytest.approx(n * step_length * (1 - 0.2 * 0.5), rel=0.02)


def walled_grid():
    """4 m x 2 m, 0.1 m cells, one wall at x in [2.0, 2.2)."""
    data = np.zeros((20, 40), dtype=np.int8)
    data[:, 20:22] = 100
    return OccupancyMap(data, 0.1, (0.0, 0.0, 0.0))


def test_driving_into_a_wall_stops_the_true_robot_at_its_footprint_and_ends_the_run_collided():
    faults = FaultParameters(wall_contact=True, footprint_radius=0.2)
    simulation = open_simulation(faults, np.zeros((0, 2)), waypoints=[[3.5, 1.0]], grid=walled_grid())
    for _ in range(200):
        step = simulation.step()
        if step.collided:
            break
    assert step.collided and not step.arrived
    # Wall cell centres at x = 2.05; contact when the robot's cell centre is within 0.2 m of
    # one: cells from [1.8, 1.9) on. The last free position is short of 1.8 by at most a step.
    x = step.true_pose[0]
    assert 1.8 - 0.06 < x < 1.8
    stopped = step.true_pose
    for _ in range(5):
        later = simulation.step()
        np.testing.assert_array_equal(later.true_pose, stopped)
        assert later.collided
    # Without wall contact the same robot drives through the wall to its goal.
    free = open_simulation(FaultParameters(), np.zeros((0, 2)), waypoints=[[3.5, 1.0]], grid=walled_grid())
    for _ in range(200):
        if free.step().arrived:
            break
    assert free.robot.true_pose[0] > 3.3 and not free.collided


def test_a_fault_that_does_not_bite_leaves_the_run_bit_for_bit_unchanged():
    """Wall contact in open space draws nothing: truth, odometry and readings equal the ideal run's."""
    beacons = np.array([[3.0, 1.0], [1.0, 4.0]])
    path = [[2.0, 1.0], [2.0, 2.0]]
    ideal = Simulation(np.array([1.0, 1.0, 0.0]), ControlNoise(), RangeModel(), beacons, FollowerParameters(), 0.1,
                       np.random.default_rng(0), np.random.default_rng(1))
    ideal.set_path(path)
    faulty = open_simulation(FaultParameters(wall_contact=True), beacons, waypoints=path,
                             grid=OccupancyMap(np.zeros((60, 60), dtype=np.int8), 0.1))
    for _ in range(80):
        a, b = ideal.step(), faulty.step()
        np.testing.assert_array_equal(a.true_pose, b.true_pose)
        np.testing.assert_array_equal(a.odometry_pose, b.odometry_pose)
        np.testing.assert_array_equal(a.ranges.ranges, b.ranges.ranges)


def test_fault_parameters_reach_the_simulation_and_bad_ones_are_refused_by_name():
    settings = sim_settings_from({"faults.outlier_probability": 0.05, "faults.moved_offset": [1.0, -2.0]})
    assert settings.faults.outlier_probability == 0.05 and settings.faults.moved_offset == (1.0, -2.0)
    assert not sim_settings_from({}).faults.active
    with pytest.raises(ValueError, match="faults.slip_fraction"):
        sim_settings_from({"faults.slip_fraction": 1.5})
