"""Small hand-made worlds for the planning tests."""
from __future__ import annotations

import numpy as np

from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams, build_roadmap
from brm_ros.planning.roadmap.query import attach_query
from brm_ros.planning.world.occupancy_map import OccupancyMap
from brm_ros.planning.world.planning_world import PlanningWorld
from brm_ros.core.range_model import RangeModel


def empty_grid(width_m: float = 20.0, height_m: float = 10.0, resolution: float = 0.1) -> np.ndarray:
    """Free grid with a one-cell border wall (int8, OccupancyGrid convention)."""
    data = np.zeros((int(round(height_m / resolution)), int(round(width_m / resolution))), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    return data


def two_corridor_world(beacons_on_detour: bool = True) -> PlanningWorld:
    """A 30 m × 14 m floor split by a wall block: a short southern corridor
    (y ≈ 2..5 m) without beacons and a longer northern loop (y ≈ 9..13 m)
    with beacons; start in the west, goal in the east, neither seen by a beacon
    that the short route passes."""
    resolution = 0.1
    data = empty_grid(30.0, 14.0, resolution)
    # Central wall block between the corridors: x 4..26 m, y 5..9 m.
    data[int(5 / resolution):int(9 / resolution), int(4 / resolution):int(26 / resolution)] = 100
    beacons = np.array([[8.0, 12.5], [15.0, 12.5], [22.0, 12.5], [26.5, 11.0]]) if beacons_on_detour \
        else np.empty((0, 2))
    model = RangeModel(max_range=6.0)
    return PlanningWorld(OccupancyMap(data, resolution, (0.0, 0.0, 0.0)), beacons, range_model=model, robot_radius=0.2)


def random_world(seed: int, beacons: int = 6, obstacles: int = 6) -> PlanningWorld:
    """20 m × 12 m with random rectangles and beacons."""
    rng = np.random.default_rng(seed)
    resolution = 0.1
    data = empty_grid(20.0, 12.0, resolution)
    for _ in range(obstacles):
        w, h = rng.uniform(1.0, 3.0, 2)
        x, y = rng.uniform(1.0, 19.0 - w), rng.uniform(1.0, 11.0 - h)
        data[int(y / resolution):int((y + h) / resolution), int(x / resolution):int((x + w) / resolution)] = 100
    free = np.argwhere(data == 0)
    cells = free[rng.choice(len(free), beacons, replace=False)]
    xy = (cells[:, ::-1] + 0.5) * resolution
    return PlanningWorld(OccupancyMap(data, resolution, (0.0, 0.0, 0.0)), xy, range_model=RangeModel(max_range=8.0))


def random_query(seed: int, samples: int, k: int, beacons: int):
    """A uniform roadmap of ``samples`` nodes on :func:`random_world` and a query between two of its nodes
    (chosen by ``seed``; just off them, the start heading 0.3 rad)."""
    world = random_world(seed, beacons=beacons)
    roadmap = build_roadmap(world, RoadmapParams(sampler="uniform", samples=samples, k=k, seed=seed))
    rng = np.random.default_rng(seed)
    start, goal = rng.choice(roadmap.node_count, 2, replace=False)
    return attach_query(roadmap, [*roadmap.nodes[start] + 0.01, 0.3], roadmap.nodes[goal] - 0.01)


def reference_turn(query, node, heading_in, heading_out, covariance, information=None):
    """The turn in place at ``node``, written from the model: n = max(round(|T| / turn_step), 1) steps of
    T / n with G = I and R = V W Vᵀ, each followed by one sweep (information of the node's beacons) when
    round(|T| / turn_step) >= 1; no step at all for T = 0.

    ``information``: a dict node -> the node's sweep information (3, 3), filled on first use (a brute force
    turns at the same nodes many times; the sweep there is always the same).
    """
    noise, turn_step = query.roadmap.world.noise, query.roadmap.params.turn_step
    turn = (heading_out - heading_in + np.pi) % (2 * np.pi) - np.pi
    if turn == -np.pi:
        turn = np.pi
    if turn == 0.0:
        return covariance
    sweeps = int(np.rint(abs(turn) / turn_step))
    n = max(sweeps, 1)
    xy = query.position(node)
    if not sweeps:
        M = np.zeros((3, 3))
    elif information is not None and node in information:
        M = information[node]
    else:
        M = query.roadmap.world.information(np.array([[xy[0], xy[1], 0.0]]))[0]
        if information is not None:
            information[node] = M
    for k in range(n):
        phi = heading_in + k * turn / n + 0.5 * turn / n
        V = np.array([[np.cos(phi), np.cos(phi + np.pi / 2), 0.0], [np.sin(phi), np.sin(phi + np.pi / 2), 0.0],
                      [0.0, 0.0, 1.0]])
        W = np.diag([noise.down_floor ** 2, noise.cross_floor ** 2,
                     noise.turn_floor ** 2 + noise.turn_per_sqrt_radian ** 2 * abs(turn / n)])
        predicted = covariance + V @ W @ V.T
        covariance = np.linalg.inv(np.linalg.inv(predicted) + M)
    return covariance


def edge_heading(query, a, b):
    delta = query.position(b) - query.position(a)
    return float(np.arctan2(delta[1], delta[0]))
