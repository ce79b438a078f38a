"""The bundled office map (config/maps/office.*): layout, routes and beacons.

Routes are checked with a shortest-path search (Dijkstra, i.e. a weighted
BFS) over the 8-connected free cells of the map inflated by a 0.2 m robot
radius; diagonal moves may not cut an obstacle corner.
"""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from brm_ros.planning.world.beacons import load_beacons_yaml
from brm_ros.planning.world.collision import inflate, line_of_sight
from brm_ros.planning.world.occupancy_map import load_map_yaml

REPO = Path(__file__).resolve().parents[1]
MAPS = REPO / "config" / "maps"
ROBOT_RADIUS = 0.2      # [m] roadmap.robot_radius in config/brm_planner.yaml
BEACON_RANGE = 12.0     # [m] range.max_range in config/brm_planner.yaml
START, GOAL = (3.0, 12.0), (37.0, 12.0)


@pytest.fixture(scope="module")
def office():
    return load_map_yaml(MAPS / "office.yaml")


@pytest.fixture(scope="module")
def beacons():
    return load_beacons_yaml(MAPS / "office_beacons.yaml")


@pytest.fixture(scope="module")
def free(office):
    """Cells the robot centre may occupy: not within 0.2 m of a wall."""
    return ~inflate(office.obstacle_mask(), ROBOT_RADIUS, office.resolution)


def shortest_path(grid, free: np.ndarray, start, goal) -> tuple[float, np.ndarray]:
    """Length (m) and cell-centre waypoints (K, 2) of the shortest 8-connected path."""
    h, w = free.shape
    index = -np.ones((h, w), np.int64)
    index[free] = np.arange(int(free.sum()))
    src, dst, length = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        rs, cs = slice(max(0, -dr), h - max(0, dr)), slice(max(0, -dc), w - max(0, dc))
        rt, ct = slice(max(0, dr), h - max(0, -dr)), slice(max(0, dc), w - max(0, -dc))
        a, b = index[rs, cs], index[rt, ct]
        ok = (a >= 0) & (b >= 0)
        if dr and dc:  # a diagonal step needs both side cells free
            ok &= free[rt, cs] & free[rs, ct]
        src.append(a[ok])
        dst.append(b[ok])
        length.append(np.full(int(ok.sum()), np.hypot(dr, dc) * grid.resolution))
    n = int(free.sum())
    graph = coo_matrix((np.concatenate(length), (np.concatenate(src), np.concatenate(dst))),
                       shape=(n, n)).tocsr()
    s = index[tuple(grid.world_to_cell(start))]
    g = index[tuple(grid.world_to_cell(goal))]
    assert s >= 0 and g >= 0, "start and goal must be free for the robot"
    dist, pred = dijkstra(graph, directed=False, indices=s, return_predecessors=True)
    if not np.isfinite(dist[g]):
        return float("inf"), np.zeros((0, 2))
    chain = [g]
    while chain[-1] != s:
        chain.append(pred[chain[-1]])
    cells = np.argwhere(free)  # row-major, the same order as ``index``
    return float(dist[g]), grid.cell_to_world(cells[chain[::-1]])


def cut(free: np.ndarray, grid, x: float, y0: float, y1: float) -> np.ndarray:
    """``free`` with the column at world x blocked between y0 and y1."""
    out = free.copy()
    col = int(x / grid.resolution)
    out[int(y0 / grid.resolution):int(y1 / grid.resolution) + 1, col] = False
    return out


@pytest.fixture(scope="module")
def short_route(office, free):
    return shortest_path(office, free, START, GOAL)


@pytest.fixture(scope="module")
def long_route(office, free):
    # Close the central corridor (y 11..13) at x = 20: the other way round remains.
    return shortest_path(office, cut(free, office, 20.0, 10.0, 14.0), START, GOAL)


# ------------------------------------------------------------------ the files

def test_generator_reproduces_the_committed_files(tmp_path):
    spec = importlib.util.spec_from_file_location("make_office_map", REPO / "tools" / "make_office_map.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--out-dir", str(tmp_path), "--no-png"]) == 0
    for name in ("office.pgm", "office.yaml", "office_beacons.yaml"):
        assert (tmp_path / name).read_bytes() == (MAPS / name).read_bytes(), name


def test_picture_exists():
    png = REPO / "doc" / "office_map.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_map_metadata(office):
    assert (office.width, office.height) == (800, 480)  # 40 m x 24 m
    assert office.resolution == 0.05
    assert office.origin == (0.0, 0.0, 0.0)
    # world (0, 0) is the lower-left corner: cell (0, 0) is centred at (0.025, 0.025)
    np.testing.assert_allclose(office.cell_to_world([0, 0]), [0.025, 0.025])
    assert set(np.unique(office.data).tolist()) == {0, 100}  # trinary, nothing unknown


def test_outer_walls_are_closed_and_about_0_2_m_thick(office):
    walls = office.obstacle_mask()
    for band in (walls[:4, :], walls[-4:, :], walls[:, :4], walls[:, -4:]):
        assert band.all()
    # the floor just inside the walls is free somewhere on each side
    assert not walls[4, :].all() and not walls[-5, :].all()
    assert not walls[:, 4].all() and not walls[:, -5].all()


# ------------------------------------------------------------------ the routes

def test_start_and_goal_regions_are_free(office, free):
    for xy in (START, GOAL):
        assert free[tuple(office.world_to_cell(xy))]


def test_short_route_is_the_central_corridor(short_route):
    length, path = short_route
    assert 34.0 <= length <= 34.0 * 1.05  # straight line start -> goal is 34 m
    in_corridor_block = (path[:, 0] > 6.2) & (path[:, 0] < 34.0)
    assert np.all((path[in_corridor_block, 1] > 11.0) & (path[in_corridor_block, 1] < 13.0))


def test_long_route_is_at_least_25_percent_longer(short_route, long_route):
    short_length, _ = short_route
    long_length, path = long_route
    assert np.isfinite(long_length)
    assert long_length >= 1.25 * short_length
    # it uses the north corridor and goes through the hall (x 14.2..22)
    assert path[:, 1].max() > 21.0
    in_hall = (path[:, 0] > 14.2) & (path[:, 0] < 22.0)
    assert in_hall.any() and np.all(path[in_hall, 1] > 13.2)


def test_there_are_exactly_two_routes(office, free):
    # Closing the central corridor and the hall disconnects start from goal.
    closed = cut(cut(free, office, 20.0, 10.0, 14.0), office, 18.0, 13.0, 24.0)
    length, _ = shortest_path(office, closed, START, GOAL)
    assert length == float("inf")


# ------------------------------------------------------------------ the beacons

def test_beacons_are_few_and_sit_in_free_space_or_on_a_wall_face(office, beacons):
    ids, xy = beacons
    assert 8 <= len(ids) <= 12
    assert ids == list(range(len(ids)))
    walls = office.obstacle_mask()
    for beacon_id, rc in zip(ids, office.world_to_cell(xy)):
        r, c = rc
        assert office.contains(office.cell_to_world(rc))
        if walls[r, c]:  # wall-mounted: a 4-neighbour must be open floor
            neighbours = walls[[r - 1, r + 1, r, r], [c, c, c - 1, c + 1]]
            assert not neighbours.all(), f"beacon {beacon_id} is buried in a wall"


def test_no_beacon_is_seen_from_the_middle_of_the_short_route(office, beacons, short_route):
    _, xy = beacons
    _, path = short_route
    middle = path[(path[:, 0] >= 8.0) & (path[:, 0] <= 32.0)]
    assert len(middle) > 400  # about 24 m of 5 cm cells
    visible = line_of_sight(office, office.obstacle_mask(), middle, xy)
    assert not visible.any()
    distance = np.linalg.norm(middle[:, None, :] - xy[None, :, :], axis=2)
    assert distance.min() >= 5.0


def test_beacons_cover_the_long_route(office, beacons, long_route):
    _, xy = beacons
    _, path = long_route
    before_goal_room = path[path[:, 0] < 34.0]
    visible = line_of_sight(office, office.obstacle_mask(), before_goal_room, xy)
    in_range = np.linalg.norm(before_goal_room[:, None, :] - xy[None, :, :], axis=2) <= BEACON_RANGE
    assert (visible & in_range).sum(axis=1).min() >= 2


def test_beacons_cluster_near_start_and_none_sees_the_goal(office, beacons):
    _, xy = beacons
    near = lambda p: int((np.linalg.norm(xy - p, axis=1) <= 9.0).sum())  # noqa: E731
    assert near(START) >= 3
    # The goal room is dark: arrival uncertainty depends on the route taken.
    sight = line_of_sight(office, office.obstacle_mask(), np.array([GOAL]), xy)[0]
    in_range = np.linalg.norm(xy - GOAL, axis=1) <= BEACON_RANGE
    assert not (sight & in_range).any()
