"""Occupancy-grid map: the planner's model of free space.

Conventions follow ``nav_msgs/OccupancyGrid``: ``data[row, col]`` is an int8 in
0..100 (occupancy probability in percent) or -1 (unknown); row 0 is the bottom
of the map (smallest y), column 0 the left (smallest x); ``origin`` is the world
pose (x, y, yaw) of the lower-left corner of cell (0, 0).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class MapError(ValueError):
    """A map that cannot be used; the message names the offending field."""


@dataclass(frozen=True)
class OccupancyMap:
    """An occupancy grid with its placement in the world.

    Parameters
    ----------
    data : ndarray, shape (H, W), int8
        Occupancy in percent (0 free .. 100 occupied), -1 unknown. Row 0 is the
        bottom row (y = origin y).
    resolution : float
        Cell edge length in metres (> 0).
    origin : tuple of float, (x, y, yaw)
        World pose of the lower-left corner of cell (0, 0), metres and radians.
    frame_id : str
        Frame of the map (``map``).
    """

    data: np.ndarray
    resolution: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    frame_id: str = "map"

    def __post_init__(self) -> None:
        data = np.asarray(self.data)
        if data.ndim != 2 or data.shape[0] < 1 or data.shape[1] < 1:
            raise MapError(f"data: expected a non-empty 2-D grid, got shape {data.shape}")
        if not np.isfinite(self.resolution) or self.resolution <= 0:
            raise MapError(f"resolution: must be a positive number of metres, got {self.resolution!r}")
        origin = tuple(float(v) for v in self.origin)
        if len(origin) != 3 or not all(np.isfinite(origin)):
            raise MapError(f"origin: expected finite [x, y, yaw], got {self.origin!r}")
        data = data.astype(np.int8, copy=False)
        if np.any((data < -1) | (data > 100)):
            raise MapError("data: values must be -1 (unknown) or 0..100")
        object.__setattr__(self, "data", data)
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "resolution", float(self.resolution))

    @property
    def height(self) -> int:
        """Number of rows (cells along y)."""
        return int(self.data.shape[0])

    @property
    def width(self) -> int:
        """Number of columns (cells along x)."""
        return int(self.data.shape[1])
