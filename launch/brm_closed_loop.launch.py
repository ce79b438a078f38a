"""The closed loop on the bundled office world: ``ros2 launch brm_ros brm_closed_loop.launch.py``.

Starts three nodes:

* ``brm_sim``: the simulated UWB/odometry robot on the office map with its 9
  beacons (``maps/office.yaml``, ``maps/office_beacons.yaml`` in its
  parameters file). It publishes ``/map``, ``/beacons``, ``/odom``,
  ``/uwb/range``, ``/ground_truth`` and ``/clock``, and follows
  ``/brm_planner/plan``.
* ``brm_localizer``: the EKF belief (``/belief``) from ``/odom`` and the ranges.
* ``brm_planner``: plans on the world it receives on ``/map`` and ``/beacons``,
  from the localizer's belief; service ``/brm_planner/plan``.

Send a goal the way RViz's "2D Goal Pose" does::

    ros2 topic pub --once /goal_pose geometry_msgs/msg/PoseStamped \\
        "{header: {frame_id: map}, pose: {position: {x: 37.0, y: 12.0}, orientation: {w: 1.0}}}"

``use_sim_time`` (default true, since the simulator publishes ``/clock``)
applies to the planner and the localizer. The simulator is the clock source
and never runs on ``/clock`` itself.
"""
from __future__ import annotations

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

from brm_ros.resources import config_file

#: Node name -> the launch argument of its parameters file.
PARAMS_FILE_ARGUMENTS = {
    "brm_planner": "planner_params_file",
    "brm_sim": "sim_params_file",
    "brm_localizer": "localizer_params_file",
}


def _params_file_argument(node_name: str) -> DeclareLaunchArgument:
    return DeclareLaunchArgument(PARAMS_FILE_ARGUMENTS[node_name],
                                 default_value=str(config_file(f"{node_name}.yaml")),
                                 description=f"ROS 2 parameters file of {node_name}")


def generate_launch_description() -> LaunchDescription:
    """The launch arguments and the three nodes."""
    use_sim_time = {"use_sim_time": ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)}

    def node(name: str, *overrides: dict) -> Node:
        return Node(package="brm_ros", executable=name, name=name, output="screen",
                    parameters=[LaunchConfiguration("model_file"), LaunchConfiguration(PARAMS_FILE_ARGUMENTS[name]),
                                *overrides])

    return LaunchDescription([
        DeclareLaunchArgument("model_file", default_value=str(config_file("brm_model.yaml")),
                              description="motion and range model shared by all three nodes (read first)"),
        *(_params_file_argument(name) for name in PARAMS_FILE_ARGUMENTS),
        DeclareLaunchArgument("use_sim_time", default_value="true", choices=["true", "false"],
                              description="planner and localizer run on the simulator's /clock"),
        node("brm_sim"),
        node("brm_localizer", use_sim_time),
        node("brm_planner", use_sim_time),
    ])
