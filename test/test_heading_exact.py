"""Heading-exact predictions: the plan's covariances are the EKF along the trajectory the robot drives.

The reference here is written from the model's formulas (doc/models.md "The models",
the paper §8), not from brm_ros: the motion Jacobian G and R = V W Vᵀ from each
step's pose and control, the range information M from the beacon positions,
and a textbook predict + Kalman-gain (Joseph) update per reading. The worlds
are open floors (only a border wall, beacons inside), so every beacon within
range is in line of sight.
"""
import math

import numpy as np
import pytest

from brm_ros.core.motion_model import ControlNoise
from brm_ros.core.range_model import RangeModel
from brm_ros.planning.world.occupancy_map import OccupancyMap
from brm_ros.planning.planner import plan_steps
from brm_ros.planning.roadmap.query import attach_query
from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams, build_roadmap
from brm_ros.planning.search.dispatch import METHODS, plan_query
from brm_ros.planning.world.planning_world import PlanningWorld
from planning_fixtures import empty_grid

START_COV = np.diag([0.02, 0.02, 0.005])
NOISE = ControlNoise()
RANGE = RangeModel(max_range=7.0, line_of_sight=True)
BEACONS = np.array([[4.0, 8.5], [10.0, 1.5], [16.0, 8.5], [18.5, 2.0]])


def open_world() -> PlanningWorld:
    return PlanningWorld(OccupancyMap(empty_grid(20.0, 10.0, 0.1), 0.1, (0.0, 0.0, 0.0)), BEACONS, noise=NOISE,
                 range_model=RANGE, robot_radius=0.2)


# ---------------------------------------------------------------- the reference, from the formulas
def wrap(angle):
    wrapped = (angle + math.pi) % (2 * math.pi) - math.pi
    return math.pi if wrapped == -math.pi else wrapped


def reference_step(pose, control):
    """g(s, u), G and R = V W Vᵀ of paper §8 with the random-walk noise law of doc/models.md."""
    x, y, theta = pose
    D, C, T = control
    down, cross = theta + T / 2, theta + (T + math.pi) / 2
    b = D * math.cos(down) + C * math.cos(cross)
    a = D * math.sin(down) + C * math.sin(cross)
    G = np.array([[1.0, 0.0, -a], [0.0, 1.0, b], [0.0, 0.0, 1.0]])
    V = np.array([[math.cos(down), math.cos(cross), -a / 2], [math.sin(down), math.sin(cross), b / 2],
                  [0.0, 0.0, 1.0]])
    rho, turned = math.hypot(D, C), abs(T)
    W = np.diag([NOISE.down_floor ** 2 + NOISE.down_per_sqrt_meter ** 2 * rho,
                 NOISE.cross_floor ** 2 + NOISE.cross_per_sqrt_meter ** 2 * rho,
                 NOISE.turn_floor ** 2 + NOISE.turn_per_sqrt_meter ** 2 * rho
                 + NOISE.turn_per_sqrt_radian ** 2 * turned])
    return np.array([x + b, y + a, wrap(theta + T)]), G, V @ W @ V.T


def reference_readings(position):
    """(H row, variance) of every beacon within range: r = d + μ_m d + μ_c, σ = σ_m d + σ_c."""
    readings = []
    for beacon in BEACONS:
        dx, dy = position[0] - beacon[0], position[1] - beacon[1]
        d = math.hypot(dx, dy)
        if 1e-9 < d <= RANGE.max_range:
            H = (1 + RANGE.bias_slope) * np.array([dx / d, dy / d, 0.0])
            readings.append((H, (RANGE.std_slope * d + RANGE.std_offset) ** 2))
    return readings


def reference_ekf(covariance, pose_before, control, pose_after, reads: bool):
    """Predict, then one scalar Kalman-gain Joseph update per reading (when the step ends in a sweep)."""
    _, G, R = reference_step(pose_before, control)
    covariance = G @ covariance @ G.T + R
    if reads:
        for H, variance in reference_readings(pose_after):
            S = H @ covariance @ H + variance
            K = covariance @ H / S
            A = np.eye(3) - np.outer(K, H)
            covariance = A @ covariance @ A.T + variance * np.outer(K, K)
    return covariance


# ---------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def roadmap():
    return build_roadmap(open_world(), RoadmapParams(samples=120, k=8, seed=3, sampler="uniform"))


def _plan(roadmap, start, goal, method="brm"):
    query = attach_query(roadmap, start, goal)
    options = {"max_position_sigma": 100.0} if method == "bounded" else {}    # bounded needs its bound
    return query, plan_query(query, START_COV, method, **options)


# ---------------------------------------------------------------- tests
@pytest.mark.parametrize("method", [m for m in METHODS if m != "exact"] + ["exact"])
def test_trace_is_one_continuous_trajectory_from_the_requested_start(roadmap, method):
    start = (1.5, 1.5, 2.5)
    query, plan = _plan(roadmap, start, (18.0, 8.0), method)
    steps = plan_steps(query, plan)
    assert steps[0]["pose_before"] == list(start)                 # the requested pose, heading included
    for previous, step in zip(steps[:-1], steps[1:]):
        assert step["pose_before"] == previous["pose_after"]      # bit for bit: one trajectory
    for step in steps:                                            # each control moves one into the next
        moved, _, _ = reference_step(step["pose_before"], step["control"])
        np.testing.assert_allclose(moved[:2], step["pose_after"][:2], atol=1e-12)
        assert abs(wrap(moved[2] - step["pose_after"][2])) < 1e-12
    assert steps[-1]["pose_after"][:2] == list(plan.waypoints[-1][:2])
    # Every leg starts with a turn from the heading of arrival (unless it is exactly straight on).
    assert {s["kind"] for s in steps} == {"turn", "drive"}


@pytest.mark.parametrize("method", METHODS)
def test_independent_ekf_along_the_trace_gives_the_plan_covariances(roadmap, method):
    query, plan = _plan(roadmap, (1.5, 8.0, -1.0), (18.5, 5.0), method)
    steps = plan_steps(query, plan)
    covariance = START_COV
    per_leg = {}
    for step in steps:
        reads = step["sweep"]
        covariance = reference_ekf(covariance, step["pose_before"], step["control"], step["pose_after"], reads)
        np.testing.assert_allclose(step["covariance"], covariance, rtol=1e-9, atol=1e-15)
        per_leg[step["leg"]] = covariance
    for leg, covariance in per_leg.items():                       # the waypoints' predicted covariances
        np.testing.assert_allclose(plan.covariances[leg + 1], covariance, rtol=1e-9, atol=1e-15)


def test_turns_take_round_abs_turn_over_turn_step_sweeps(roadmap):
    query, plan = _plan(roadmap, (1.5, 1.5, 0.0), (18.0, 8.0))
    steps = plan_steps(query, plan)
    turn_step = roadmap.params.turn_step
    legs = sorted({s["leg"] for s in steps})
    checked = 0
    for leg in legs:
        turn = [s for s in steps if s["leg"] == leg and s["kind"] == "turn"]
        if not turn:
            continue
        total = sum(s["control"][2] for s in turn)
        sweeps = int(np.rint(abs(total) / turn_step))
        assert len(turn) == max(sweeps, 1)
        with_reading = [s for s in turn if s["visible_beacons"]]
        expected_visible = len(reference_readings(turn[0]["pose_before"])) > 0
        assert len(with_reading) == (sweeps if expected_visible else 0)
        assert all(s["control"][0] == 0.0 and s["control"][1] == 0.0 for s in turn)
        checked += 1
    assert checked >= 2


def test_the_start_heading_is_honoured(roadmap):
    goal = (18.0, 8.0)
    query_east = attach_query(roadmap, (1.5, 1.5, 0.0), goal)
    query_west = attach_query(roadmap, (1.5, 1.5, math.pi), goal)
    east = plan_query(query_east, START_COV, "shortest")
    west = plan_query(query_west, START_COV, "shortest")
    assert east.nodes == west.nodes                               # same route, different first turn
    first_east, first_west = plan_steps(query_east, east)[0], plan_steps(query_west, west)[0]
    assert first_east["pose_before"][2] == 0.0 and first_west["pose_before"][2] == math.pi
    heading = math.atan2(*(roadmap.nodes[east.nodes[1]] - (1.5, 1.5))[::-1])
    turned_east = sum(s["control"][2] for s in plan_steps(query_east, east) if s["leg"] == 0 and s["kind"] == "turn")
    assert turned_east == pytest.approx(wrap(heading - 0.0), abs=1e-12)
    # Turning further (more heading noise) leaves more heading variance after the first leg.
    bigger = abs(wrap(heading - math.pi)) > abs(wrap(heading))
    assert (west.covariances[1][2, 2] > east.covariances[1][2, 2]) == bigger


def _line_roadmap(nodes):
    """Each node connected to its nearest neighbour only (and start / goal to their nearest node)."""
    return build_roadmap(open_world(), RoadmapParams(sampler="uniform", k=1, seed=0), nodes=np.array(nodes, float))


def test_a_straight_through_node_takes_no_extra_reading():
    # Nodes on one line: the headings are exactly equal, so the middle node has no turn step at all.
    straight = _line_roadmap([[2.0, 5.0], [9.0, 5.0], [15.0, 5.0]])
    query = attach_query(straight, (1.0, 5.0, 0.0), (17.0, 5.0))
    plan = plan_query(query, START_COV, "shortest")
    steps = plan_steps(query, plan)
    assert [s for s in steps if s["kind"] == "turn"] == []
    readings = sum(1 for s in steps if s["visible_beacons"])
    drives = [s for s in steps if s["kind"] == "drive"]
    assert readings == sum(1 for s in drives if reference_readings(s["pose_after"]))   # one sweep per step


@pytest.mark.parametrize("offset", [0.0, 1e-3])
def test_splitting_a_straight_edge_by_a_node_leaves_the_prediction_unchanged(offset):
    # A → C directly, against A → B → C with B on the segment (offset 0: exactly; else 1 mm off it).
    a, c = np.array([2.0, 2.0]), np.array([17.0, 7.0])
    b = a + 0.47 * (c - a) + offset * np.array([-0.3, 1.0])
    direct = _line_roadmap([a, c])
    split = _line_roadmap([a, b, c])
    start, goal = (*(a - 0.5 * (c - a) / np.linalg.norm(c - a)), 0.3), c + 0.3 * (c - a) / np.linalg.norm(c - a)
    plan_direct = plan_query(attach_query(direct, start, goal), START_COV, "shortest")
    plan_split = plan_query(attach_query(split, start, goal), START_COV, "shortest")
    assert len(plan_split.nodes) == len(plan_direct.nodes) + 1
    difference = np.linalg.norm(plan_split.goal_covariance - plan_direct.goal_covariance)
    assert difference <= 0.01 * np.linalg.norm(plan_direct.goal_covariance)
    assert plan_split.goal_uncertainty == pytest.approx(plan_direct.goal_uncertainty, rel=0.01)


def test_simulator_defaults_take_the_sweeps_the_planner_predicts():
    """One sweep per step_length of driving and per turn_step of turning, in the shipped configs."""
    from brm_ros.nodes.schemas import load_node_parameters

    planner = load_node_parameters("brm_planner")
    sim = load_node_parameters("brm_sim")
    assert sim["controller.speed"] / sim["range_rate"] == pytest.approx(planner["roadmap.step_length"])
    assert sim["controller.max_turn_rate"] / sim["range_rate"] == pytest.approx(planner["roadmap.turn_step"])
    assert RoadmapParams().step_length == planner["roadmap.step_length"]
    assert RoadmapParams().turn_step == planner["roadmap.turn_step"]
