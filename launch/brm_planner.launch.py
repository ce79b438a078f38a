"""The BRM planner node alone: ``ros2 launch brm_ros brm_planner.launch.py``.

Starts ``brm_planner`` (service ``/brm_planner/plan``, ``nav_msgs/srv/GetPlan``;
topics ``/brm_planner/plan`` ...) with its parameters file. By default the
world comes from the topics ``/map`` and ``/beacons`` (a map_server, the
simulator); ``map_yaml`` / ``beacons_yaml`` load files instead, e.g. the
bundled office world::

    ros2 launch brm_ros brm_planner.launch.py \\
        map_yaml:=maps/office.yaml beacons_yaml:=maps/office_beacons.yaml

Relative file names are relative to the package's config folder
(``share/brm_ros/config`` of the install).
"""
from __future__ import annotations

import tempfile

import yaml

from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from brm_ros.resources import config_file

#: Planner parameters that a launch argument sets only when it is not empty,
#: so that an empty argument keeps the value of the parameters file.
WORLD_FILE_ARGUMENTS = ("map_yaml", "beacons_yaml")


def _planner_node(context: LaunchContext) -> list[Node]:
    # The overrides go into a params file of the node's own section, passed last. (rcl gives a
    # node-name section of a params file precedence over "-p" and launch-dict values, which it files
    # under "/**", once any params file has a "/**" section, as the shared model file does.)
    overrides = {"use_sim_time": LaunchConfiguration("use_sim_time").perform(context) == "true"}
    for name in WORLD_FILE_ARGUMENTS:
        value = LaunchConfiguration(name).perform(context)
        if value:
            overrides[name] = value
    with tempfile.NamedTemporaryFile("w", prefix="brm_planner_launch_", suffix=".yaml", delete=False) as file:
        yaml.safe_dump({"brm_planner": {"ros__parameters": overrides}}, file)
    return [Node(package="brm_ros", executable="brm_planner", name="brm_planner", output="screen",
                 parameters=[LaunchConfiguration("model_file"), LaunchConfiguration("params_file"), file.name])]


def generate_launch_description() -> LaunchDescription:
    """The launch arguments and the planner node."""
    return LaunchDescription([
        DeclareLaunchArgument("model_file", default_value=str(config_file("brm_model.yaml")),
                              description="motion and range model shared by every node (read first)"),
        DeclareLaunchArgument("params_file", default_value=str(config_file("brm_planner.yaml")),
                              description="ROS 2 parameters file of brm_planner"),
        DeclareLaunchArgument("use_sim_time", default_value="false", choices=["true", "false"],
                              description="run on /clock (true when a simulator or a bag publishes it)"),
        DeclareLaunchArgument("map_yaml", default_value="",
                              description="Nav2 map_server YAML to load, relative to the config folder or "
                                          "absolute ('' = the params file's value: the shipped file waits "
                                          "for /map)"),
        DeclareLaunchArgument("beacons_yaml", default_value="",
                              description="beacons YAML to load, as map_yaml ('' = the params file's value: "
                                          "the shipped file waits for /beacons)"),
        OpaqueFunction(function=_planner_node),
    ])
