"""Wall contact of the true robot: its disc against the map's obstacles.

The robot is a disc of radius ``r`` about its true position. It touches an
obstacle when the cell under its centre lies within ``r`` of the centre of an
obstacle cell (inclusive): the rule the planner inflates obstacles by
(:func:`brm_ros.planning.world.collision.inflate`), so a robot that stays on a plan
made with ``roadmap.robot_radius >= r`` never touches, and one that leaves it
touches where the planner's free space ends. Leaving the grid is contact too
(the map says nothing beyond it).
"""
from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.ndimage import distance_transform_edt

#: ``touches(position (2,)) -> bool``.
ContactTest = Callable[[np.ndarray], bool]


def obstacle_clearance(blocked) -> np.ndarray:
    """Distance in cells from each cell centre to the nearest obstacle-cell centre, shape (H, W).

    0 on obstacle cells; ``inf`` everywhere when there is no obstacle.
    """
    blocked = np.asarray(blocked, dtype=bool)
    if not blocked.any():
        return np.full(blocked.shape, np.inf)
    return distance_transform_edt(~blocked)


def footprint_contact(grid, blocked, radius_m: float) -> ContactTest:
    """A contact test for a disc of ``radius_m`` on ``grid``.

    Parameters
    ----------
    grid : OccupancyMap
        Has ``world_to_cell``, ``width``, ``height``, ``resolution``.
    blocked : array_like, shape (H, W), bool
        Obstacle cells (raw, not inflated).
    radius_m : float
        Footprint radius, m (>= 0; 0: contact only on an obstacle cell).

    Returns
    -------
    callable
        ``touches(position) -> bool`` for a world position (x, y[, θ]).
    """
    if not radius_m >= 0.0:
        raise ValueError(f"radius_m: must be >= 0, got {radius_m!r}")
    clearance_m = obstacle_clearance(blocked) * grid.resolution

    def touches(position) -> bool:
        row, col = grid.world_to_cell(np.asarray(position, dtype=float)[:2])
        if not (0 <= row < grid.height and 0 <= col < grid.width):
            return True
        return bool(clearance_m[row, col] <= radius_m + 1e-9)

    return touches
