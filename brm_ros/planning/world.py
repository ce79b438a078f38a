"""The planning world: free space, beacons and the two models, in one place.

Everything the roadmap needs to know about the environment: the occupancy map
(raw obstacles block line of sight; obstacles inflated by the robot radius
block motion), the beacons, and the motion and range models.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from ..core.motion_model import ControlNoise
from ..core.range_model import RangeModel, measurement_information, visible_beacons
from ..core.validation import finite_array, nonnegative
from . import collision
from .occupancy_map import OccupancyMap


def sight_clearance(occupancy_map: OccupancyMap, obstacles: np.ndarray) -> np.ndarray:
    """Radius (m) of a disc around any point of each cell that touches no obstacle cell. Shape (H, W).

    The distance between cell centres (EDT) minus one cell diagonal: the point
    may sit anywhere in its cell and the obstacle is a whole square. Never
    negative; 0 on and next to obstacles, and outside the map.
    """
    resolution = occupancy_map.resolution
    if not obstacles.any():
        distance = np.full(obstacles.shape, np.inf)
    else:
        distance = ndimage.distance_transform_edt(~obstacles) * resolution
    # 1e-6 cells of margin on top of the diagonal keeps the disc strictly clear.
    return np.maximum(distance - resolution * (np.sqrt(2.0) + 1e-6), 0.0)


def trace_clear(occupancy_map: OccupancyMap, clearance: np.ndarray, points: np.ndarray,
                targets: np.ndarray, iterations: int = 16) -> np.ndarray:
    """Segments certainly free of obstacles, by sphere tracing on the clearance map.

    March from each point toward its target by the clearance at the current
    position; a segment is certified when the march reaches the target. A
    False result means "not certified" (decide exactly), never "blocked".

    Parameters
    ----------
    occupancy_map : OccupancyMap
    clearance : ndarray, shape (H, W)
        From :func:`sight_clearance`.
    points, targets : ndarray, shape (P, 2)
    iterations : int

    Returns
    -------
    ndarray, shape (P,), bool
    """
    delta = targets - points
    length = np.hypot(delta[:, 0], delta[:, 1])
    direction = delta / np.where(length > 0, length, 1.0)[:, None]
    travelled = np.zeros(len(points))
    active = np.ones(len(points), dtype=bool)
    certified = np.zeros(len(points), dtype=bool)
    height, width = clearance.shape
    for _ in range(iterations):
        index = np.flatnonzero(active)
        if index.size == 0:
            break
        here = points[index] + travelled[index, None] * direction[index]
        rc = occupancy_map.world_to_cell(here)
        inside = (rc[:, 0] >= 0) & (rc[:, 0] < height) & (rc[:, 1] >= 0) & (rc[:, 1] < width)
        radius = np.zeros(index.size)
        radius[inside] = clearance[rc[inside, 0], rc[inside, 1]]
        done = radius >= length[index] - travelled[index]
        certified[index[done]] = True
        stuck = radius < 1e-3 * occupancy_map.resolution
        active[index[done | stuck]] = False
        travelled[index] += radius
    return certified


@dataclass(frozen=True)
class World:
    """Occupancy map, beacons and models, with the obstacle masks derived once.

    Parameters
    ----------
    occupancy_map : OccupancyMap
    beacons : array_like, shape (B, 2)
        Beacon positions (m), in the map frame.
    noise : ControlNoise
    range_model : RangeModel
    robot_radius : float
        Obstacles are inflated by this (m) for motion.
    unknown_is_occupied : bool
        Unknown cells count as obstacles.
    occupied_min : int
        Occupancy (percent) at or above which a cell is an obstacle.
    beacon_ids : sequence of int, optional
        Beacon identifiers (default: 0..B-1).
    """

    occupancy_map: OccupancyMap
    beacons: np.ndarray
    noise: ControlNoise = field(default_factory=ControlNoise)
    range_model: RangeModel = field(default_factory=RangeModel)
    robot_radius: float = 0.2
    unknown_is_occupied: bool = True
    occupied_min: int = 65
    beacon_ids: tuple[int, ...] | None = None
    obstacles: np.ndarray = field(init=False, repr=False)
    inflated: np.ndarray = field(init=False, repr=False)
    clearance: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        beacons = finite_array("beacons", np.reshape(self.beacons, (-1, 2)) if np.size(self.beacons) == 0
                               else self.beacons, trailing_shape=(2,))
        if beacons.ndim != 2:
            raise ValueError(f"beacons: expected shape (B, 2), got {beacons.shape}")
        object.__setattr__(self, "beacons", beacons)
        ids = tuple(range(len(beacons))) if self.beacon_ids is None else tuple(int(i) for i in self.beacon_ids)
        if len(ids) != len(beacons):
            raise ValueError(f"beacon_ids: {len(ids)} ids for {len(beacons)} beacons")
        object.__setattr__(self, "beacon_ids", ids)
        nonnegative("robot_radius", self.robot_radius)
        obstacles = self.occupancy_map.obstacle_mask(self.unknown_is_occupied, self.occupied_min)
        object.__setattr__(self, "obstacles", obstacles)
        object.__setattr__(self, "inflated",
                           collision.inflate(obstacles, self.robot_radius, self.occupancy_map.resolution))
        object.__setattr__(self, "clearance", sight_clearance(self.occupancy_map, obstacles))

    def with_beacons(self, beacons, beacon_ids=None) -> "World":
        """The same world with other beacons (masks are reused, not recomputed)."""
        clone = object.__new__(World)
        for name in ("occupancy_map", "noise", "range_model", "robot_radius", "unknown_is_occupied",
                     "occupied_min", "obstacles", "inflated", "clearance"):
            object.__setattr__(clone, name, getattr(self, name))
        beacons = finite_array("beacons", np.reshape(beacons, (-1, 2)), trailing_shape=(2,))
        object.__setattr__(clone, "beacons", beacons)
        ids = tuple(range(len(beacons))) if beacon_ids is None else tuple(int(i) for i in beacon_ids)
        if len(ids) != len(beacons):
            raise ValueError(f"beacon_ids: {len(ids)} ids for {len(beacons)} beacons")
        object.__setattr__(clone, "beacon_ids", ids)
        return clone

    # --- free space -------------------------------------------------------------------------

    def contains(self, xy) -> np.ndarray:
        """(...,) bool: points inside the map bounds."""
        return self.occupancy_map.contains(xy)

    def is_free(self, xy) -> np.ndarray:
        """(N,) bool: points the robot (inflated obstacles) may occupy."""
        return collision.points_free(self.occupancy_map, self.inflated, np.reshape(xy, (-1, 2)))

    def segments_free(self, p0, p1) -> np.ndarray:
        """(N,) bool: straight motions p0 → p1 that touch no inflated obstacle."""
        return collision.segments_free(self.occupancy_map, self.inflated, p0, p1)

    # --- sensing ----------------------------------------------------------------------------

    def line_of_sight(self, points, beacons) -> np.ndarray:
        """(P,) bool, pairwise: no raw obstacle (not inflated) between point p and beacon p.

        Exactly :func:`collision.segments_free` with ``ignore_endpoint_cells``;
        pairs whose whole segment is covered by obstacle-free discs (sphere
        tracing on the clearance map) are decided without the cell traversal.
        """
        points = np.asarray(points, float).reshape(-1, 2)
        beacons = np.asarray(beacons, float).reshape(-1, 2)
        clear = trace_clear(self.occupancy_map, self.clearance, points, beacons)
        visible = clear.copy()
        rest = np.flatnonzero(~clear)
        if rest.size:
            visible[rest] = collision.segments_free(self.occupancy_map, self.obstacles, points[rest],
                                                    beacons[rest], ignore_endpoint_cells=True)
        return visible

    def visible(self, positions) -> np.ndarray:
        """(..., B) bool: beacons giving a reading at each position."""
        return visible_beacons(positions, self.beacons, self.range_model, self.line_of_sight)

    def information(self, states, visible=None) -> np.ndarray:
        """(..., 3, 3): measurement information M at each state."""
        if visible is None:
            visible = self.visible(states)
        return measurement_information(states, self.beacons, self.range_model, visible)
