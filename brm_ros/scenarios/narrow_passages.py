"""Generated maps with the narrow places users' maps have: doors, aisles, dead ends, rotated origins.

Each generator is deterministic by seed and returns an :class:`OccupancyMap`
(0 free, 100 wall) plus beacon positions on free cells. Sizes are in metres
and rounded to whole cells; ``rotated=True`` places the grid at a random
origin (x, y, yaw), as a SLAM map often is. Used by the connectivity tests
and ``benchmarks/bench_connectivity.py``.
"""
from __future__ import annotations

import math

import numpy as np

from brm_ros.planning.world.occupancy_map import OccupancyMap

WALL = 100


def _origin(rng: np.random.Generator, rotated: bool) -> tuple[float, float, float]:
    if not rotated:
        return (0.0, 0.0, 0.0)
    return (float(rng.uniform(-20, 20)), float(rng.uniform(-20, 20)), float(rng.uniform(-math.pi, math.pi)))


def _beacons(occupancy_map: OccupancyMap, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` beacon positions at free cell centres, uniform over the map. Shape (count, 2)."""
    free = np.argwhere(occupancy_map.data == 0)
    picked = free[rng.choice(len(free), size=min(count, len(free)), replace=False)]
    return occupancy_map.cell_to_world(picked)


def door_cells(robot_radius: float, resolution: float, rng: np.random.Generator) -> int:
    """A door width (cells) just wider than the robot: 2 r plus one to three cells of free passage."""
    return int(math.floor(2 * robot_radius / resolution)) + 1 + int(rng.integers(0, 3))


def rooms_and_doors(seed: int, resolution: float = 0.05, rooms: tuple[int, int] = (2, 3), room_m: float = 5.0,
                    wall_m: float = 0.15, robot_radius: float = 0.2, rotated: bool = True,
                    beacons: int = 6) -> tuple[OccupancyMap, np.ndarray]:
    """A grid of rooms; each inner wall has a door just wider than the robot at a random place.

    Some doors are left out (never all those of a room), so routes wind; a few
    rooms get a pillar.
    """
    rng = np.random.default_rng(seed)
    rows, cols = rooms
    room, wall = int(round(room_m / resolution)), max(1, int(round(wall_m / resolution)))
    height, width = rows * (room + wall) + wall, cols * (room + wall) + wall
    data = np.zeros((height, width), np.int8)
    for r in range(rows + 1):
        data[r * (room + wall):r * (room + wall) + wall, :] = WALL
    for c in range(cols + 1):
        data[:, c * (room + wall):c * (room + wall) + wall] = WALL
    # Doors: a spanning tree of the rooms (always), plus some extra doors.
    parent = list(range(rows * cols))

    def find(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    walls = [(r, c, "east") for r in range(rows) for c in range(cols - 1)] + \
            [(r, c, "north") for r in range(rows - 1) for c in range(cols)]
    for k in rng.permutation(len(walls)):
        r, c, side = walls[k]
        a, b = r * cols + c, (r * cols + c + 1) if side == "east" else ((r + 1) * cols + c)
        if find(a) == find(b) and rng.random() > 0.3:
            continue
        parent[find(a)] = find(b)
        door = door_cells(robot_radius, resolution, rng)
        offset = int(rng.integers(wall + 2, room - door - 2))
        if side == "east":
            x0 = (c + 1) * (room + wall)
            y0 = r * (room + wall) + offset
            data[y0:y0 + door, x0:x0 + wall] = 0
        else:
            y0 = (r + 1) * (room + wall)
            x0 = c * (room + wall) + offset
            data[y0:y0 + wall, x0:x0 + door] = 0
    for r in range(rows):
        for c in range(cols):
            if rng.random() < 0.4:
                side = int(rng.integers(room // 8, room // 4))
                y0 = r * (room + wall) + wall + int(rng.integers(room // 4, room - room // 4 - side))
                x0 = c * (room + wall) + wall + int(rng.integers(room // 4, room - room // 4 - side))
                data[y0:y0 + side, x0:x0 + side] = WALL
    occupancy_map = OccupancyMap(data, resolution, _origin(rng, rotated))
    return occupancy_map, _beacons(occupancy_map, beacons, rng)


def warehouse(seed: int, resolution: float = 0.05, size_m: tuple[float, float] = (20.0, 15.0),
              aisle_m: tuple[float, float] = (1.0, 1.5), rack_m: float = 1.0, rotated: bool = True,
              beacons: int = 8) -> tuple[OccupancyMap, np.ndarray]:
    """Racks in rows with aisles of 1–1.5 m between them, cross aisles at both ends and some in the middle;
    some rack rows run into the end wall (dead-end aisles)."""
    rng = np.random.default_rng(seed)
    width, height = (int(round(v / resolution)) for v in size_m)
    data = np.zeros((height, width), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = WALL
    rack = int(round(rack_m / resolution))
    end = int(round(float(rng.uniform(1.2, 2.0)) / resolution))
    y = int(round(float(rng.uniform(1.0, 2.0)) / resolution))
    while y + rack < height - int(round(1.0 / resolution)):
        x0, x1 = end, width - end
        if rng.random() < 0.3:                      # a dead-end aisle: the rack row reaches one wall
            if rng.random() < 0.5:
                x0 = 0
            else:
                x1 = width
        data[y:y + rack, x0:x1] = WALL
        for _ in range(int(rng.integers(0, 2))):   # a cross aisle through the rack row
            gap = int(round(float(rng.uniform(*aisle_m)) / resolution))
            gx = int(rng.integers(x0 + gap + 1, max(x0 + gap + 2, x1 - 2 * gap)))
            data[y:y + rack, gx:gx + gap] = 0
        y += rack + int(round(float(rng.uniform(*aisle_m)) / resolution))
    occupancy_map = OccupancyMap(data, resolution, _origin(rng, rotated))
    return occupancy_map, _beacons(occupancy_map, beacons, rng)


def dead_end_corridors(seed: int, resolution: float = 0.05, size_m: float = 16.0, corridor_m: tuple = (0.5, 1.2),
                       rotated: bool = True, beacons: int = 6) -> tuple[OccupancyMap, np.ndarray]:
    """A main corridor with side corridors of random widths (some just wider than the robot) ending in
    dead ends or small rooms, and a sealed room (free space not connected to the rest)."""
    rng = np.random.default_rng(seed)
    cells = int(round(size_m / resolution))
    data = np.full((cells, cells), WALL, np.int8)

    def carve(r0: int, r1: int, c0: int, c1: int) -> None:
        data[max(r0, 1):min(r1, cells - 1), max(c0, 1):min(c1, cells - 1)] = 0

    main = int(round(float(rng.uniform(1.0, 1.6)) / resolution))
    mid = cells // 2
    carve(mid - main // 2, mid + main - main // 2, 2, cells - 2)
    for c in range(int(round(1.0 / resolution)), cells - int(round(1.5 / resolution)),
                   int(round(float(rng.uniform(1.6, 2.4)) / resolution))):
        width = int(round(float(rng.uniform(*corridor_m)) / resolution))
        length = int(rng.integers(cells // 6, cells // 2 - main))
        if rng.random() < 0.5:
            carve(mid + main // 2, mid + main // 2 + length, c, c + width)
            if rng.random() < 0.4:
                carve(mid + main // 2 + length - width * 2, mid + main // 2 + length, c - width, c + 2 * width)
        else:
            carve(mid - main // 2 - length, mid - main // 2, c, c + width)
    # A sealed room in a corner (own free-space region).
    side = int(round(1.5 / resolution))
    carve(2, 2 + side, 2, 2 + side)
    data[2 + side:2 + side + 2, :2 + side + 2] = WALL
    data[:2 + side + 2, 2 + side:2 + side + 2] = WALL
    occupancy_map = OccupancyMap(data, resolution, _origin(rng, rotated))
    return occupancy_map, _beacons(occupancy_map, beacons, rng)


GENERATORS = {"rooms_and_doors": rooms_and_doors, "warehouse": warehouse, "dead_end_corridors": dead_end_corridors}
