"""Deterministic maps and beacon layouts of the example experiments (paper Figs. 7-8).

* :func:`indoor_map`: a building about 70 m across: a ring of corridors
  (south, central and north corridors joined by west, middle and east ones),
  rooms off the central corridor, one door each.
* :func:`campus_map`: a campus-scale grid of city blocks (about 1 km a
  side at 1 m): streets between blocks, one to three buildings per block,
  some open quads; the robot must go around the buildings.
"""
from __future__ import annotations

import numpy as np

from brm_ros.planning.world.occupancy_map import OccupancyMap

WALL = 100


def _box(data: np.ndarray, resolution: float, x0: float, y0: float, x1: float, y1: float, value: int) -> None:
    """Set the cells whose centres lie in [x0, x1) × [y0, y1) (metres)."""
    c0, c1 = int(round(x0 / resolution)), int(round(x1 / resolution))
    r0, r1 = int(round(y0 / resolution)), int(round(y1 / resolution))
    data[max(r0, 0):max(r1, 0), max(c0, 0):max(c1, 0)] = value


#: Indoor corridors (x0, y0, x1, y1), metres.
INDOOR_SIZE = (70.0, 36.0)
INDOOR_CORRIDORS = (
    (1.0, 1.0, 69.0, 4.0),     # south
    (1.0, 16.0, 69.0, 19.0),   # central
    (1.0, 32.0, 69.0, 35.0),   # north
    (1.0, 1.0, 4.0, 35.0),     # west
    (24.0, 1.0, 27.0, 35.0),   # middle
    (66.0, 1.0, 69.0, 35.0),   # east
)
INDOOR_START = (12.0, 2.5, 0.0)
INDOOR_GOAL = (30.0, 33.5)
#: Beacons: along the west corridor, the north-west corridor and the south-west, none near the
#: middle corridor or the goal's stretch of the north corridor.
INDOOR_BEACONS = np.array([
    [2.0, 6.0], [3.2, 11.0], [2.0, 14.5], [3.2, 21.0], [2.0, 25.0], [3.2, 29.5],
    [3.0, 33.0], [8.0, 34.2], [13.0, 32.8], [18.0, 34.2],
    [7.0, 2.0], [12.0, 17.5], [45.0, 10.0], [58.0, 25.0], [67.5, 10.0],
])


def indoor_map(resolution: float = 0.1) -> OccupancyMap:
    """Rooms and corridors, about 70 m × 36 m (deterministic)."""
    width, height = INDOOR_SIZE
    data = np.full((int(round(height / resolution)), int(round(width / resolution))), WALL, np.int8)
    for corridor in INDOOR_CORRIDORS:
        _box(data, resolution, *corridor, 0)
    wall = 0.2
    # Blocks between the corridors, cut into rooms with one door onto the central corridor.
    for x0, x1 in ((4.0, 24.0), (27.0, 66.0)):
        for y0, y1, door_y in ((4.0, 16.0, 16.0), (19.0, 32.0, 19.0)):
            count = max(1, int(round((x1 - x0) / 7.0)))
            edges = np.linspace(x0, x1, count + 1)
            for a, b in zip(edges[:-1], edges[1:]):
                _box(data, resolution, a + wall, y0 + wall, b - wall, y1 - wall, 0)
                middle = 0.5 * (a + b)
                lo, hi = (y1 - wall - 0.05, y1 + 0.05) if door_y == y1 else (y0 - 0.05, y0 + wall + 0.05)
                _box(data, resolution, middle - 0.6, lo, middle + 0.6, hi, 0)
    _box(data, resolution, 0.0, 0.0, width, 0.2, WALL)
    _box(data, resolution, 0.0, height - 0.2, width, height, WALL)
    _box(data, resolution, 0.0, 0.0, 0.2, height, WALL)
    _box(data, resolution, width - 0.2, 0.0, width, height, WALL)
    return OccupancyMap(data, resolution, (0.0, 0.0, 0.0))


def campus_map(size: float = 1000.0, resolution: float = 1.0, block: float = 110.0, street: float = 16.0,
               seed: int = 8) -> OccupancyMap:
    """City blocks of buildings with streets between them, ``size`` m a side (deterministic by seed).

    Each block (``block`` m pitch, ``street`` m streets) holds one to three
    rectangular buildings, or is an open quad (one block in six); a border
    wall closes the map.
    """
    rng = np.random.default_rng(seed)
    cells = int(round(size / resolution))
    data = np.zeros((cells, cells), np.int8)
    count = int(size // block)
    offset = 0.5 * (size - count * block)
    for i in range(count):
        for j in range(count):
            x0 = offset + i * block + 0.5 * street
            y0 = offset + j * block + 0.5 * street
            inner = block - street
            if rng.random() < 1.0 / 6.0:
                continue                                   # open quad
            kind = rng.integers(1, 4)
            if kind == 1:                                  # one big building
                m = rng.uniform(0.05, 0.2, 4) * inner
                _box(data, resolution, x0 + m[0], y0 + m[1], x0 + inner - m[2], y0 + inner - m[3], WALL)
            else:                                          # two or three buildings with passages
                cuts = np.sort(rng.uniform(0.3, 0.7, kind - 1)) * inner
                bounds = np.concatenate([[0.0], cuts, [inner]])
                vertical = rng.random() < 0.5
                for a, b in zip(bounds[:-1], bounds[1:]):
                    gap = 4.0 + rng.uniform(0, 6.0)
                    m = rng.uniform(0.05, 0.15, 2) * inner
                    if vertical:
                        _box(data, resolution, x0 + a + gap / 2, y0 + m[0], x0 + b - gap / 2, y0 + inner - m[1],
                             WALL)
                    else:
                        _box(data, resolution, x0 + m[0], y0 + a + gap / 2, x0 + inner - m[1], y0 + b - gap / 2,
                             WALL)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = WALL
    return OccupancyMap(data, resolution, (0.0, 0.0, 0.0))


def clustered_beacons(occupancy_map: OccupancyMap, centres, per_cluster: int, spread: float,
                      seed: int) -> np.ndarray:
    """Beacons in Gaussian clusters (std ``spread`` m) around ``centres``, on free cells only."""
    rng = np.random.default_rng(seed)
    free = occupancy_map.data == 0
    beacons = []
    for centre in np.asarray(centres, float):
        placed, attempts = 0, 0
        while placed < per_cluster and attempts < 100 * per_cluster:
            attempts += 1
            point = centre + rng.normal(0.0, spread, 2)
            rc = occupancy_map.world_to_cell(point[None, :])[0]
            if 0 <= rc[0] < free.shape[0] and 0 <= rc[1] < free.shape[1] and free[rc[0], rc[1]]:
                beacons.append(point)
                placed += 1
    return np.array(beacons).reshape(-1, 2)


__all__ = ["INDOOR_BEACONS", "INDOOR_GOAL", "INDOOR_START", "campus_map", "clustered_beacons", "indoor_map"]
