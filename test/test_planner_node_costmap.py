"""The Nav2 preset (``config/brm_planner_nav2.yaml``): brm_planner on Nav2's global costmap.

A costmap is already inflated (99 inscribed, 100 lethal, a cost gradient
around): the preset counts cells >= 99 as obstacles and does not inflate
again. The test's costmap has a doorway whose middle carries only inflation
cost: open to the preset, closed to the shipped parameters (cost >= 65 is an
obstacle, then inflated by 0.2 m: the costmap's inflation counted twice).
"""
import numpy as np
import pytest
import yaml
from rclpy.parameter import Parameter
from scipy import ndimage
from nav_msgs.msg import OccupancyGrid
from std_msgs.msg import Header

from brm_ros.nodes.executors import PromptMultiThreadedExecutor
from brm_ros.nodes.planner.node import PlannerNode
from brm_ros.nodes.schemas import load_node_parameters
from brm_ros.parameters.files import load_parameters
from brm_ros.nodes.schemas import node_schema
from brm_ros.planning.errors import PlanningError
from brm_ros.planning.world.occupancy_map import OccupancyMap
from brm_ros.planning.planner import BeliefPlanner, world_from_parameters
from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams
from brm_ros.resources import config_file
from msg_adapters import beacons_to_pose_array, map_to_occupancy_grid, occupancy_grid_to_map, path_to_poses
from test_planner_state import BEACONS, GOAL, SMALL, START, corridor_grid
from test_planner_node import LATCHED_QOS, Probe, System, stop

RESOLUTION = 0.1
#: A 2 m doorway, y 1.0-3.0 m.
DOORWAY_ROWS = slice(10, 30)
PRESET = config_file("brm_planner_nav2.yaml")


def costmap_grid() -> np.ndarray:
    """The corridor map as a Nav2 costmap: the north corridor closed, a 2 m doorway in a wall (0.2 m
    thick at x = 14 m) across the south one; around lethal cells (100) 99 within 0.2 m (inscribed), then
    inflation cost decaying: 80 to 0.6 m, 70 to 1.0 m, 30 to 1.3 m, else 0."""
    lethal = corridor_grid(block_north=True) >= 100
    lethal[0:50, 140:142] = True                                   # x 14.0-14.2 m
    lethal[DOORWAY_ROWS, 140:142] = False
    distance = ndimage.distance_transform_edt(~lethal) * RESOLUTION
    grid = np.select([distance <= 0.2, distance <= 0.6, distance <= 1.0, distance <= 1.3], [99, 80, 70, 30],
                     0).astype(np.int8)
    grid[lethal] = 100
    return grid


def preset_parameters() -> dict:
    return {**load_node_parameters("brm_planner"), **load_parameters(PRESET, "brm_planner"), **SMALL}


def test_the_preset_names_only_planner_parameters_and_overrides_the_shipped_file():
    preset = load_parameters(PRESET, "brm_planner")
    node_schema("brm_planner").check(preset)                 # every name known, every value valid
    assert preset["map_topic"] == "/global_costmap/costmap"
    assert preset["roadmap.occupied_min"] == 99 and preset["roadmap.robot_radius"] == 0.0
    assert set(yaml.safe_load(PRESET.read_text())) == {"brm_planner"}


def test_inflated_once_the_doorway_is_open_inflated_twice_it_is_closed():
    occupancy_map = OccupancyMap(costmap_grid(), RESOLUTION, (0.0, 0.0, 0.0), "map")
    twice = {**load_node_parameters("brm_planner"), **SMALL}     # the shipped file: >= 65 inflated by 0.2 m
    world = world_from_parameters(occupancy_map, BEACONS, twice)
    with pytest.raises(PlanningError) as failure:
        BeliefPlanner.build(world, RoadmapParams.from_parameters(twice)).plan(START, GOAL)
    assert failure.value.code == "NO_VALID_PATH"
    params = preset_parameters()
    world = world_from_parameters(occupancy_map, BEACONS, params)
    plan = BeliefPlanner.build(world, RoadmapParams.from_parameters(params)).plan(START, GOAL)
    assert np.all(world.segments_free(plan.waypoints[:-1, :2], plan.waypoints[1:, :2]))


def test_the_node_with_the_preset_plans_on_the_costmap_topic(ros_context):
    files = [str(config_file("brm_model.yaml")), str(config_file("brm_planner.yaml")), str(PRESET)]
    arguments = ["--ros-args"] + [a for f in files for a in ("--params-file", f)]
    planner = PlannerNode(context=ros_context, cli_args=arguments,
                          parameter_overrides=[Parameter(name, value=value) for name, value in SMALL.items()])
    probe = Probe(ros_context, outputs=False)
    costmap = probe.node.create_publisher(OccupancyGrid, "/global_costmap/costmap", LATCHED_QOS)
    executor = PromptMultiThreadedExecutor(num_threads=4, context=ros_context)
    executor.add_node(planner)
    executor.add_node(probe.node)
    system = System(planner, probe, executor)
    try:
        assert planner.state.params["roadmap.samples"] == SMALL["roadmap.samples"]
        system.spin_until(lambda: costmap.get_subscription_count() >= 1 and probe.client.service_is_ready()
                          and probe.beacons_pub.get_subscription_count() >= 1, what="discovery")
        msg = map_to_occupancy_grid(OccupancyMap(costmap_grid(), RESOLUTION, (0.0, 0.0, 0.0), "map"),
                                    Header(frame_id="map"))
        msg.info.resolution = float(np.float32(msg.info.resolution))
        costmap.publish(msg)
        probe.beacons_pub.publish(beacons_to_pose_array(Header(frame_id="map"), BEACONS))
        state = planner.state
        system.spin_until(lambda: state.graph is not None and state.keeper.status().idle, 60.0,
                          "roadmap on the costmap")
        assert np.array_equal(state.graph.inputs.occupancy_map.data, costmap_grid())
        poses = path_to_poses(system.call(GOAL))
        params = preset_parameters()
        world = world_from_parameters(occupancy_grid_to_map(msg), BEACONS, params)
        expected = BeliefPlanner.build(world, RoadmapParams.from_parameters(params)).plan(START, GOAL)
        np.testing.assert_allclose(poses, expected.waypoints, atol=1e-12)
        assert np.any((poses[:-1, 0] < 14.0) & (poses[1:, 0] > 14.2))         # through the doorway
    finally:
        stop(executor, (planner, probe.node))
