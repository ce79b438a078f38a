"""Waypoint follower: turn toward the next waypoint, then drive; reaches waypoints on an empty grid."""
import numpy as np
import pytest

from brm_ros.core.motion_model import ControlNoise, motion, wrap_angle
from brm_ros.planning.world.collision import points_free
from brm_ros.planning.world.occupancy_map import OccupancyMap
from brm_ros.sim.controller import FollowerParameters, WaypointFollower, control_toward
from brm_ros.sim.simulation import Simulation, seeded_generators
from brm_ros.core.range_model import RangeModel

NO_NOISE = ControlNoise(0, 0, 0, 0, 0, 0, 0)
SQUARE = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0], [0.0, 0.5]])


def test_turns_in_place_before_driving():
    parameters = FollowerParameters(speed=0.5, max_turn_rate=1.0, heading_tolerance=0.05)
    u = control_toward([0.0, 0.0, 0.0], [0.0, 5.0], 0.1, parameters)
    np.testing.assert_allclose(u, [0.0, 0.0, 0.1])            # 90° off: turn at the limit
    u = control_toward([0.0, 0.0, np.pi / 2 - 0.01], [0.0, 5.0], 0.1, parameters)
    np.testing.assert_allclose(u, [0.05, 0.0, 0.01])         # aligned: drive, correct the heading
    u = control_toward([0.0, 0.0, np.pi / 2], [0.0, 0.02], 0.1, parameters)
    np.testing.assert_allclose(u, [0.02, 0.0, 0.0], atol=1e-15)  # never overshoots the waypoint


def drive(waypoints, noise, steps, seed=0, parameters=FollowerParameters()):
    motion_rng, range_rng, _ = seeded_generators(seed)
    sim = Simulation([0.0, 0.0, 0.0], noise, RangeModel(), np.zeros((0, 2)), parameters, 0.1,
                     motion_rng, range_rng)
    sim.set_path(waypoints)
    trajectory, controls = [sim.robot.true_pose], []
    for _ in range(steps):
        result = sim.step()
        trajectory.append(result.true_pose)
        controls.append(result.control)
        if result.arrived:
            break
    return sim, np.array(trajectory), np.array(controls)


def expected_duration(waypoints, start_heading, parameters, period):
    """Upper bound from geometry: drive each leg at full speed, turn each corner at full rate."""
    legs = np.diff(waypoints, axis=0)
    headings = np.arctan2(legs[:, 1], legs[:, 0])
    turns = np.abs(wrap_angle(np.diff(np.concatenate([[start_heading], headings]))))
    return (np.linalg.norm(legs, axis=1).sum() / parameters.speed
            + turns.sum() / parameters.max_turn_rate + len(legs) * 2 * period)


def test_reaches_every_waypoint_in_order_without_noise():
    parameters = FollowerParameters()
    sim, trajectory, controls = drive(SQUARE, NO_NOISE, 2000)
    assert sim.follower.arrived
    # Each waypoint is passed within the tolerance, in order.
    reached_at = []
    for waypoint in SQUARE:
        distance = np.linalg.norm(trajectory[:, :2] - waypoint, axis=1)
        hits = np.flatnonzero(distance < parameters.waypoint_tolerance)
        assert hits.size, waypoint
        reached_at.append(hits[hits >= (reached_at[-1] if reached_at else 0)][0])
    assert reached_at == sorted(reached_at)
    # No faster than the limits allow, and no slower than the geometry needs.
    assert np.all(np.abs(controls[:, 0]) <= parameters.speed * 0.1 + 1e-12)
    assert np.all(np.abs(controls[:, 2]) <= parameters.max_turn_rate * 0.1 + 1e-12)
    assert np.all(controls[:, 1] == 0.0)
    assert len(controls) * 0.1 <= expected_duration(SQUARE, 0.0, parameters, 0.1) + 0.5


def test_reaches_waypoints_with_noise_steering_on_ground_truth_and_stays_on_an_empty_grid():
    grid = OccupancyMap(np.zeros((100, 100), dtype=np.int8), 0.1, (-2.0, -2.0, 0.0))
    sim, trajectory, _ = drive(SQUARE, ControlNoise(), 3000, seed=3)
    assert sim.follower.arrived
    np.testing.assert_array_less(np.linalg.norm(trajectory[-1, :2] - SQUARE[-1]), 0.1 + 1e-9)
    assert points_free(grid, grid.obstacle_mask(), trajectory[:, :2]).all()


def test_idle_and_arrived_command_zero_and_an_empty_path_stops():
    follower = WaypointFollower(FollowerParameters(), 0.1)
    np.testing.assert_array_equal(follower.control([0.0, 0.0, 0.0]), 0.0)
    assert not follower.arrived and not follower.has_path
    follower.set_path([[0.05, 0.0, 0.0]])          # already within tolerance
    np.testing.assert_array_equal(follower.control([0.0, 0.0, 0.0]), 0.0)
    assert follower.arrived
    follower.set_path(np.zeros((0, 3)))
    assert not follower.has_path and follower.target is None


def test_controls_are_what_the_motion_model_needs_to_hit_a_waypoint_ahead():
    """Driving straight ahead by D lands exactly D further along the heading."""
    parameters = FollowerParameters(speed=1.0)
    pose = np.array([1.0, 1.0, np.pi / 4])
    target = pose[:2] + 0.05 * np.array([np.cos(pose[2]), np.sin(pose[2])])
    u = control_toward(pose, target, 0.1, parameters)
    np.testing.assert_allclose(motion(pose, u)[:2], target, atol=1e-12)


@pytest.mark.parametrize("bad", [[[np.nan, 0.0]], [1.0, 2.0], np.zeros((2, 4))])
def test_bad_waypoints_are_a_clear_error(bad):
    with pytest.raises(ValueError, match="waypoints"):
        WaypointFollower(FollowerParameters(), 0.1).set_path(bad)


def test_bad_parameters_are_a_clear_error():
    with pytest.raises(ValueError, match="speed"):
        FollowerParameters(speed=0.0)


def test_steering_on_odometry_brings_the_odometry_to_the_goal_while_the_truth_drifts():
    motion_rng, range_rng, _ = seeded_generators(8)
    sim = Simulation([0.0, 0.0, 0.0], ControlNoise(), RangeModel(), np.zeros((0, 2)), FollowerParameters(), 0.1,
                     motion_rng, range_rng, steer_on="odometry")
    sim.set_path([[6.0, 0.0], [6.0, 6.0]])
    for _ in range(1000):
        result = sim.step()
        if result.arrived:
            break
    assert result.arrived
    assert np.hypot(*(result.odometry_pose[:2] - [6.0, 6.0])) < 0.1
    # The truth is off by the accumulated noise, of the size the odometry covariance predicts.
    error = result.true_pose[:2] - result.odometry_pose[:2]
    assert 0 < error @ np.linalg.solve(result.odometry_covariance[:2, :2], error) < 13.8  # χ²(2) 99.9 %


def test_steering_on_a_passed_belief_uses_it():
    motion_rng, range_rng, _ = seeded_generators(0)
    sim = Simulation([0.0, 0.0, 0.0], NO_NOISE, RangeModel(), np.zeros((0, 2)), FollowerParameters(), 0.1,
                     motion_rng, range_rng, steer_on="belief")
    sim.set_path([[5.0, 0.0]])
    # A belief claiming the robot faces +y makes it turn right (negative T) although it faces +x.
    assert sim.step(steer_pose=[0.0, 0.0, np.pi / 2]).control[2] < 0
    # Without a belief it falls back to odometry, which says it now faces -0.1 rad: it turns back left.
    assert sim.step().control[2] == pytest.approx(0.1)
