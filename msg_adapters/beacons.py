"""UWB beacon positions: ``geometry_msgs/PoseArray`` <-> ``(B, 2)`` array.

Beacon ``i`` is ``poses[i]``; only its position x, y is used (z and the
orientation are ignored when reading; written as 0 and identity).
"""
from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point, Pose, PoseArray, Quaternion
from std_msgs.msg import Header

from ._checks import copy_header, finite_array


def pose_array_to_beacons(msg: PoseArray) -> np.ndarray:
    """Beacon positions of a ``geometry_msgs/PoseArray``.

    Returns
    -------
    ndarray, shape (B, 2)
        Row ``i`` is ``[poses[i].position.x, poses[i].position.y]``.

    Raises
    ------
    ValueError
        If some position is non-finite (the message names ``poses[i]``).
    """
    xy = np.array([[pose.position.x, pose.position.y] for pose in msg.poses], dtype=np.float64)
    xy = xy.reshape(len(msg.poses), 2)
    finite = np.isfinite(xy)
    if not np.all(finite):
        i, j = (int(k) for k in np.argwhere(~finite)[0])
        raise ValueError(f"poses[{i}].position.{'xy'[j]}: must be finite, got {xy[i, j]}")
    return xy


def beacons_to_pose_array(header: Header, xy: np.ndarray) -> PoseArray:
    """``geometry_msgs/PoseArray`` with one pose per beacon.

    Parameters
    ----------
    header : std_msgs.msg.Header
        Frame and stamp (copied).
    xy : array_like, shape (B, 2)
        Beacon positions, metres.

    Raises
    ------
    ValueError
        On a wrong shape or non-finite positions.
    """
    xy = finite_array(xy, (None, 2), "xy")
    poses = [
        Pose(position=Point(x=float(x), y=float(y), z=0.0), orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))
        for x, y in xy
    ]
    return PoseArray(header=copy_header(header), poses=poses)
