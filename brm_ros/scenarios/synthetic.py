"""Synthetic worlds for benchmarks, experiments and tests (deterministic by seed)."""
from __future__ import annotations

import numpy as np

from brm_ros.planning.world.occupancy_map import OccupancyMap


def rectangles_map(size_m: float = 100.0, resolution: float = 0.1, obstacles: int = 40,
                   min_side_m: float = 2.0, max_side_m: float = 8.0, seed: int = 0,
                   keep_clear: tuple = ()) -> OccupancyMap:
    """Square map with a border wall and random axis-aligned rectangular obstacles.

    Parameters
    ----------
    size_m : float
        Side of the square map (m).
    resolution : float
        Cell size (m).
    obstacles : int
        Number of rectangles.
    min_side_m, max_side_m : float
        Range of rectangle sides (m).
    seed : int
    keep_clear : sequence of (x, y, radius)
        Discs kept free of obstacles (e.g. around start and goal).

    Returns
    -------
    OccupancyMap
        Origin (0, 0, 0); 0 free, 100 occupied.
    """
    rng = np.random.default_rng(seed)
    cells = int(round(size_m / resolution))
    data = np.zeros((cells, cells), dtype=np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    centers = (np.arange(cells) + 0.5) * resolution
    for _ in range(obstacles):
        w, h = rng.uniform(min_side_m, max_side_m, size=2)
        x, y = rng.uniform(0, size_m - w), rng.uniform(0, size_m - h)
        cols = (centers >= x) & (centers < x + w)
        rows = (centers >= y) & (centers < y + h)
        data[np.ix_(rows, cols)] = 100
    if keep_clear:
        yy, xx = np.meshgrid(centers, centers, indexing="ij")
        for cx, cy, radius in keep_clear:
            clear = (xx - cx) ** 2 + (yy - cy) ** 2 <= radius ** 2
            data[clear & (data != 100) | clear] = 0
        data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    return OccupancyMap(data, resolution, (0.0, 0.0, 0.0))


def random_free_beacons(occupancy_map: OccupancyMap, count: int, seed: int = 0) -> np.ndarray:
    """``count`` beacon positions on free cells, uniform over the map. Shape (count, 2)."""
    rng = np.random.default_rng(seed)
    free = np.argwhere(occupancy_map.data == 0)
    picked = free[rng.choice(len(free), size=count, replace=False)]
    return occupancy_map.cell_to_world(picked)
