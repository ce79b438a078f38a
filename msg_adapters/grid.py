"""``nav_msgs/OccupancyGrid`` <-> :class:`brm_ros.planning.world.occupancy_map.OccupancyMap`.

Both share the same cell order: ``data`` is row-major starting at the origin
cell, so row 0 is the bottom row.  The conversion is a single buffer copy each
way (``np.frombuffer`` on the message's ``array.array('b')``, and
``array.array('b', bytes)`` back), with no per-cell Python.
"""
from __future__ import annotations

import array

import numpy as np
from geometry_msgs.msg import Point, Pose
from nav_msgs.msg import MapMetaData, OccupancyGrid
from std_msgs.msg import Header

from brm_ros.planning.world.occupancy_map import MapError, OccupancyMap

from ._checks import copy_header, message_bytes
from .poses import quaternion_from_yaw, yaw_from_quaternion


def _checked_origin(origin: Pose) -> tuple[float, float, float]:
    """``(x, y, yaw)`` of ``info.origin``, raising :class:`MapError` naming the field."""
    x, y = float(origin.position.x), float(origin.position.y)
    if not (np.isfinite(x) and np.isfinite(y) and np.isfinite(float(origin.position.z))):
        raise MapError(f"info.origin.position: must be finite, got ({x}, {y}, {origin.position.z})")
    try:
        yaw = yaw_from_quaternion(origin.orientation, "info.origin.orientation")
    except ValueError as exc:
        raise MapError(str(exc)) from None
    return x, y, yaw


def occupancy_grid_to_map(msg: OccupancyGrid) -> OccupancyMap:
    """Convert a ``nav_msgs/OccupancyGrid`` into an :class:`OccupancyMap`.

    Parameters
    ----------
    msg : nav_msgs.msg.OccupancyGrid

    Returns
    -------
    OccupancyMap
        ``data`` of shape (info.height, info.width), int8, an independent copy
        of the message's cells; ``origin`` = (x, y, yaw of the origin
        quaternion); ``frame_id`` = ``msg.header.frame_id``.

    Raises
    ------
    MapError
        (a ``ValueError``) naming the field: empty ``header.frame_id``,
        ``info.width``/``info.height`` of 0, ``info.resolution`` not finite
        and > 0, non-finite or degenerate ``info.origin``, ``data`` length not
        width x height, or cell values outside -1..100.
    """
    info = msg.info
    width, height = int(info.width), int(info.height)
    if width <= 0:
        raise MapError(f"info.width: must be > 0, got {width}")
    if height <= 0:
        raise MapError(f"info.height: must be > 0, got {height}")
    resolution = float(info.resolution)
    if not np.isfinite(resolution) or resolution <= 0:
        raise MapError(f"info.resolution: must be a finite number > 0, got {resolution!r}")
    origin = _checked_origin(info.origin)
    if not msg.header.frame_id:
        raise MapError("header.frame_id: empty; a map needs a frame")
    try:
        cells = message_bytes(msg.data, "data").view(np.int8)
    except ValueError as exc:
        raise MapError(str(exc)) from None
    if cells.size != width * height:
        raise MapError(
            f"data: length {cells.size} does not match info.width * info.height = "
            f"{width} * {height} = {width * height}"
        )
    if np.any((cells < -1) | (cells > 100)):
        bad = int(np.flatnonzero((cells < -1) | (cells > 100))[0])
        raise MapError(f"data: values must be -1 (unknown) or 0..100, got {int(cells[bad])} at index {bad}")
    return OccupancyMap(
        data=cells.reshape(height, width).copy(),
        resolution=resolution,
        origin=origin,
        frame_id=msg.header.frame_id,
    )


def map_to_occupancy_grid(occupancy_map: OccupancyMap, header: Header | None = None) -> OccupancyGrid:
    """Convert an :class:`OccupancyMap` into a ``nav_msgs/OccupancyGrid``.

    Parameters
    ----------
    occupancy_map : OccupancyMap
    header : std_msgs.msg.Header, optional
        Stamp and frame (copied).  An empty ``frame_id`` (or no header) takes
        ``occupancy_map.frame_id``; ``info.map_load_time`` = ``header.stamp``.

    Returns
    -------
    nav_msgs.msg.OccupancyGrid
        ``info`` filled with resolution, width, height and the origin pose
        (z = 0, yaw-only quaternion).

    Raises
    ------
    ValueError
        If ``header.frame_id`` is non-empty and differs from the map's frame.
    """
    out_header = Header(frame_id=occupancy_map.frame_id) if header is None else copy_header(header)
    if not out_header.frame_id:
        out_header.frame_id = occupancy_map.frame_id
    elif out_header.frame_id != occupancy_map.frame_id:
        raise ValueError(
            f"header.frame_id: {out_header.frame_id!r} differs from the map's frame "
            f"{occupancy_map.frame_id!r}"
        )
    x, y, yaw = occupancy_map.origin
    info = MapMetaData(
        map_load_time=copy_header(out_header).stamp,
        resolution=float(occupancy_map.resolution),
        width=occupancy_map.width,
        height=occupancy_map.height,
        origin=Pose(position=Point(x=float(x), y=float(y), z=0.0), orientation=quaternion_from_yaw(yaw)),
    )
    cells = np.ascontiguousarray(occupancy_map.data, dtype=np.int8)
    return OccupancyGrid(header=out_header, info=info, data=array.array("b", cells.tobytes()))
