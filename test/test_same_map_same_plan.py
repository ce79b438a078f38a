"""One map, one plan: a map file and the same map received on /map give the same roadmap (issue #25).

``nav_msgs/MapMetaData.resolution`` is a float32 (map_server's 0.05 arrives as
0.05000000074505806) and the origin's yaw travels as a quaternion; both
sources must give the same :class:`OccupancyMap`, and the roadmap must not
depend on bits far below the map's resolution.
"""
import math

import numpy as np
import pytest
import yaml
from PIL import Image

from brm_ros import BeliefPlanner
from brm_ros.planning.world.collision import inflate
from brm_ros.planning.world.occupancy_map import MapError, OccupancyMap, canonical_resolution, load_map_yaml
from brm_ros.planning.planner import (RoadmapParams, SearchParams, default_start_covariance, resolve_parameters,
                                      world_from_parameters)
from brm_ros.resources import config_file
from brm_ros.scenarios.narrow_passages import rooms_and_doors


def write_map_files(tmp_path, occupancy_map: OccupancyMap, yaw_as_written: float, resolution_as_written: float):
    """A map_server YAML + PGM of a grid of 0 / 100 cells (image rows top-down)."""
    pixels = np.where(np.flipud(occupancy_map.data) >= 65, 0, 254).astype(np.uint8)
    Image.fromarray(pixels).save(tmp_path / "map.pgm")
    x, y, _ = occupancy_map.origin
    (tmp_path / "map.yaml").write_text(yaml.safe_dump({
        "image": "map.pgm", "resolution": resolution_as_written, "origin": [x, y, yaw_as_written], "negate": 0,
        "occupied_thresh": 0.65, "free_thresh": 0.196}))
    return tmp_path / "map.yaml"


def as_map_server_publishes(yaml_path) -> OccupancyMap:
    """The map the node decodes from /map: the message map_server fills from the YAML (float32 resolution,
    tf2's quaternion of the yaw, written here), through the node's own conversion."""
    import array

    from geometry_msgs.msg import Point, Pose, Quaternion
    from nav_msgs.msg import MapMetaData, OccupancyGrid
    from std_msgs.msg import Header

    from msg_adapters import occupancy_grid_to_map

    document = yaml.safe_load(open(yaml_path))
    cells = load_map_yaml(yaml_path).data                   # the cells (map_server's thresholds)
    x, y, yaw = (float(v) for v in document["origin"])
    # tf2::Quaternion::setRPY(0, 0, yaw): (0, 0, sin(yaw / 2), cos(yaw / 2)).
    orientation = Quaternion(x=0.0, y=0.0, z=math.sin(yaw * 0.5), w=math.cos(yaw * 0.5))
    info = MapMetaData(resolution=float(document["resolution"]), width=cells.shape[1], height=cells.shape[0],
                       origin=Pose(position=Point(x=x, y=y, z=0.0), orientation=orientation))
    msg = OccupancyGrid(header=Header(frame_id="map"), info=info, data=array.array("b", cells.tobytes()))
    msg.info.resolution = float(np.float32(msg.info.resolution))   # what the float32 field carries
    return occupancy_grid_to_map(msg)


# ----------------------------------------------------------------------------- the map itself
@pytest.mark.parametrize("written", [0.05, 0.1, 0.025, 0.03, 0.123456789, 0.0127])
def test_resolution_as_written_and_as_float32_give_the_same_map(written):
    data = np.zeros((4, 5), np.int8)
    from_file = OccupancyMap(data, written)
    from_topic = OccupancyMap(data, float(np.float32(written)))
    assert from_file.resolution == from_topic.resolution
    assert np.float32(from_file.resolution) == np.float32(written)           # within a float32 ulp
    assert canonical_resolution(from_file.resolution) == from_file.resolution   # idempotent
    assert abs(from_file.resolution - written) <= 6e-8 * written


def test_a_resolution_no_float32_can_carry_is_refused():
    with pytest.raises(MapError, match="float32"):
        OccupancyMap(np.zeros((2, 2), np.int8), 1e39)
    with pytest.raises(MapError, match="float32"):
        OccupancyMap(np.zeros((2, 2), np.int8), 1e-50)


@pytest.mark.parametrize("yaw", [0.0, 0.3, -1.2, 2.9, math.pi / 2, -math.pi])
def test_a_map_file_and_the_map_on_the_topic_are_equal(tmp_path, yaw):
    grid, _ = rooms_and_doors(1, rotated=False)
    shifted = OccupancyMap(grid.data, 0.05, (-7.35, 12.1, yaw))
    yaml_path = write_map_files(tmp_path, shifted, yaw, 0.05)
    from_file, from_topic = load_map_yaml(yaml_path), as_map_server_publishes(yaml_path)
    assert from_file.resolution == from_topic.resolution
    assert from_file.origin == from_topic.origin                       # bit for bit, yaw included
    np.testing.assert_array_equal(from_file.data, from_topic.data)


def test_inflation_does_not_depend_on_the_float32_rounding_of_the_resolution():
    rng = np.random.default_rng(0)
    obstacles = rng.random((80, 80)) > 0.97
    for radius in (0.2, 0.25, 0.1, 0.15):
        exact = inflate(obstacles, radius, 0.05)
        rounded = inflate(obstacles, radius, float(np.float32(0.05)))
        np.testing.assert_array_equal(exact, rounded)


# ----------------------------------------------------------------------------- the roadmap
def planner_on(occupancy_map, beacons, **overrides) -> BeliefPlanner:
    values = resolve_parameters(None, overrides)
    world = world_from_parameters(occupancy_map, beacons, values)
    return BeliefPlanner.build(world, RoadmapParams.from_parameters(values), SearchParams.from_parameters(values),
                               start_covariance=default_start_covariance(values))


def office():
    from brm_ros.planning.world.beacons import load_beacons_yaml

    _, beacons = load_beacons_yaml(config_file("maps/office_beacons.yaml"))
    return load_map_yaml(config_file("maps/office.yaml")), beacons


def rotate(origin, points):
    c, s = math.cos(origin[2]), math.sin(origin[2])
    points = np.asarray(points, float)
    return np.column_stack([origin[0] + c * points[:, 0] - s * points[:, 1],
                            origin[1] + s * points[:, 0] + c * points[:, 1]])


CASES = [("office", (0.0, 0.0, 0.0)), ("office", (3.7, -2.2, 0.5)), ("office", (-31.4, 15.9, -2.4)),
         ("rooms", (12.5, -8.25, 1.1))]


@pytest.mark.parametrize("name,origin", CASES)
def test_a_perturbation_far_below_the_resolution_moves_nothing_and_keeps_the_plan(name, origin):
    """Resolution and origin off by 1e-9 relative: nodes within 1e-6 m, the same edges, the same route."""
    if name == "office":
        grid, local_beacons = office()
        start_local, goal_local = np.array([[3.0, 12.0]]), np.array([[37.0, 12.0]])
    else:
        grid, world_beacons = rooms_and_doors(3, rotated=False)
        local_beacons = world_beacons
        start_local, goal_local = np.array([[1.0, 1.0]]), np.array([[14.0, 9.0]])
    base = OccupancyMap(grid.data, grid.resolution, origin)
    eps = 1e-9
    bumped = OccupancyMap(grid.data, grid.resolution * (1 + eps),
                          tuple(v * (1 + eps) if v else eps for v in origin))
    beacons = rotate(origin, local_beacons)
    a, b = planner_on(base, beacons), planner_on(bumped, beacons)
    assert a.roadmap.node_count == b.roadmap.node_count
    assert np.abs(a.roadmap.nodes - b.roadmap.nodes).max() < 1e-6
    np.testing.assert_array_equal(a.roadmap.edge_source, b.roadmap.edge_source)
    np.testing.assert_array_equal(a.roadmap.edge_target, b.roadmap.edge_target)
    np.testing.assert_array_equal(a.roadmap.node_visible, b.roadmap.node_visible)
    start, goal = rotate(origin, start_local)[0], rotate(origin, goal_local)[0]
    plan_a, plan_b = a.plan((*start, origin[2]), goal), b.plan((*start, origin[2]), goal)
    np.testing.assert_array_equal(plan_a.nodes, plan_b.nodes)
    np.testing.assert_allclose(plan_a.waypoints, plan_b.waypoints, rtol=0, atol=1e-6)
    scale = np.abs(plan_a.covariances).max(axis=(1, 2), keepdims=True)
    assert np.all(np.abs(plan_a.covariances - plan_b.covariances) <= 1e-5 * scale)


def test_brm_plan_on_the_file_equals_the_plan_on_the_float32_map():
    grid, beacons = office()
    as_topic = OccupancyMap(grid.data, float(np.float32(grid.resolution)), grid.origin)
    a, b = planner_on(grid, beacons), planner_on(as_topic, beacons)
    plan_a, plan_b = a.plan((3.0, 12.0, 0.0), (37.0, 12.0)), b.plan((3.0, 12.0, 0.0), (37.0, 12.0))
    np.testing.assert_array_equal(plan_a.waypoints, plan_b.waypoints)
    np.testing.assert_array_equal(plan_a.covariances, plan_b.covariances)


def test_a_map_recorded_in_a_bag_gives_the_plan_of_the_file(tmp_path):
    """The office map as the node records it (an OccupancyGrid in an MCAP bag), read back: the same plan."""
    from brm_ros.bag.reader import BagReader
    from brm_ros.bag.writer import BagWriter
    from msg_adapters import map_to_occupancy_grid, occupancy_grid_to_map

    grid, beacons = office()
    with BagWriter(tmp_path / "bag") as bag:
        bag.write("/map", map_to_occupancy_grid(grid), 1_700_000_000_000_000_000)
    (message,) = [m.message for m in BagReader(tmp_path / "bag").read_messages(["/map"])]
    assert message.info.resolution != 0.05                      # float32 on the wire: 0.05000000074505806
    replayed = occupancy_grid_to_map(message)
    assert (replayed.resolution, replayed.origin) == (grid.resolution, grid.origin)
    np.testing.assert_array_equal(replayed.data, grid.data)
    a, b = planner_on(grid, beacons), planner_on(replayed, beacons)
    plan_a, plan_b = a.plan((3.0, 12.0, 0.0), (37.0, 12.0)), b.plan((3.0, 12.0, 0.0), (37.0, 12.0))
    np.testing.assert_array_equal(plan_a.waypoints, plan_b.waypoints)
    np.testing.assert_array_equal(plan_a.covariances, plan_b.covariances)


@pytest.mark.parametrize("name", ["office", "rooms"])
def test_the_roadmap_alone_shrugs_off_the_float32_rounding(monkeypatch, name):
    """Without the canonical resolution, 0.05 vs 0.05000000074505806 (1.5e-8 relative): nodes within 1e-6 m,
    the same edges, readings and route; so the robustness does not rest on the rounding alone."""
    import brm_ros.planning.world.occupancy_map as occupancy_map_module

    monkeypatch.setattr(occupancy_map_module, "canonical_resolution", float)
    if name == "office":
        grid, beacons = office()
        start, goal = (3.0, 12.0, 0.0), (37.0, 12.0)
    else:
        grid, beacons = rooms_and_doors(5, rotated=True)
        start_xy, goal = grid.cell_to_world(np.array([[12, 12], [grid.height - 14, grid.width - 14]]))
        start = (*start_xy, 0.0)
    decimal = OccupancyMap(grid.data, 0.05, grid.origin)
    single = OccupancyMap(grid.data, float(np.float32(0.05)), grid.origin)
    assert decimal.resolution != single.resolution
    a, b = planner_on(decimal, beacons), planner_on(single, beacons)
    assert a.roadmap.node_count == b.roadmap.node_count
    assert np.abs(a.roadmap.nodes - b.roadmap.nodes).max() < 1e-6
    np.testing.assert_array_equal(a.roadmap.edge_target, b.roadmap.edge_target)
    np.testing.assert_array_equal(a.roadmap.node_visible, b.roadmap.node_visible)
    plan_a, plan_b = a.plan(start, goal), b.plan(start, goal)
    np.testing.assert_array_equal(plan_a.nodes, plan_b.nodes)
    np.testing.assert_allclose(plan_a.waypoints, plan_b.waypoints, rtol=0, atol=1e-6)


def test_a_beacon_on_a_cell_corner_counts_the_same_walls_whatever_the_round_off():
    """The localizer's wall count (and the planner's line of sight) treat the four cells around a beacon on a
    cell corner as its own: a map origin off by 1e-9 m, or a float32 resolution, changes nothing."""
    from brm_ros.core.walls import count_wall_crossings
    from brm_ros.planning.world.planning_world import PlanningWorld

    data = np.zeros((40, 40), np.int8)
    data[:, 20:23] = 100                      # a wall 3 cells thick from x = 1.0 to 1.15 m
    beacon = np.array([[1.0, 1.0]])           # on the wall's west face, a cell corner
    points = np.array([[0.32, 0.41], [1.73, 1.61], [0.5, 1.9]])
    counts, seen = [], []
    for origin_x, resolution in ((0.0, 0.05), (1e-9, 0.05), (-1e-9, 0.05), (0.0, float(np.float32(0.05)))):
        grid = OccupancyMap(data, resolution, (origin_x, 0.0, 0.0))
        counts.append(count_wall_crossings(grid, grid.obstacle_mask(), points, np.repeat(beacon, 3, axis=0)))
        seen.append(PlanningWorld(grid, beacon, robot_radius=0.0).line_of_sight(points, np.repeat(beacon, 3, axis=0)))
    for other in counts[1:]:
        np.testing.assert_array_equal(other, counts[0])
    for other in seen[1:]:
        np.testing.assert_array_equal(other, seen[0])
    np.testing.assert_array_equal(counts[0], [0, 1, 0])       # the west side sees it; the east is behind the wall
    np.testing.assert_array_equal(seen[0], [True, False, True])
