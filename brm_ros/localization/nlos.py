"""What the localizer expects of a reading that passes walls (NLOS-aware update).

With a map, the walls on the straight line from the belief mean to the beacon
are counted (:func:`brm_ros.core.walls.count_wall_crossings`); a reading
through ``k`` walls is expected long by ``k b`` with ``k (b² + s²)`` more
variance, ``b`` the mean bias per wall and ``s`` the extra std per √wall: the
first two moments of the simulator's NLOS law (:mod:`brm_ros.sim.faults`),
which the EKF matches with a Gaussian (:class:`brm_ros.core.nlos.NlosModel`,
shared with the planner). At the mean is where the EKF linearises anyway;
near a wall the count can be wrong by one, which the larger variance and the
gate absorb.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from brm_ros.core.nlos import NlosModel
from brm_ros.core.walls import WallCount

__all__ = ["NlosModel", "walls_to_beacon"]


def walls_to_beacon(wall_count: Optional[WallCount], mean, beacon_xy) -> int:
    """Walls between the belief mean and a beacon (0 without a map)."""
    if wall_count is None:
        return 0
    return int(wall_count(np.asarray(mean, dtype=float)[None, :2], np.asarray(beacon_xy, dtype=float)[None, :])[0])
