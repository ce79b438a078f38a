"""Conversions between ROS 2 messages and the planner core's numpy types.

Nothing here plans or publishes; every function is a pure conversion that
validates its input and raises ``ValueError`` (naming the offending field) on
malformed data rather than returning NaN.
"""
from .beacons import beacons_to_pose_array, pose_array_to_beacons
from .covariance import (
    gaussian_to_pose_with_covariance,
    gaussian_to_pose_with_covariance_stamped,
    pose_with_covariance_stamped_to_gaussian,
    pose_with_covariance_to_gaussian,
)
from .covariance_cloud import cloud_to_covariances, covariances_to_cloud
from .diagnostics import diagnostic_array, planning_status
from .grid import map_to_occupancy_grid, occupancy_grid_to_map
from .markers import covariance_markers
from .poses import (
    path_to_poses,
    pose_to_xytheta,
    poses_to_path,
    quaternion_from_yaw,
    xytheta_to_pose,
    yaw_from_quaternion,
)
from .stamps import add_seconds, seconds_to_time, time_to_seconds

__all__ = [
    "add_seconds",
    "beacons_to_pose_array",
    "cloud_to_covariances",
    "covariance_markers",
    "covariances_to_cloud",
    "diagnostic_array",
    "gaussian_to_pose_with_covariance",
    "gaussian_to_pose_with_covariance_stamped",
    "map_to_occupancy_grid",
    "occupancy_grid_to_map",
    "path_to_poses",
    "planning_status",
    "pose_array_to_beacons",
    "pose_to_xytheta",
    "pose_with_covariance_stamped_to_gaussian",
    "pose_with_covariance_to_gaussian",
    "poses_to_path",
    "quaternion_from_yaw",
    "seconds_to_time",
    "time_to_seconds",
    "xytheta_to_pose",
    "yaw_from_quaternion",
]
