"""The planning world: free space, beacons and the two models, in one place.

Everything the roadmap needs to know about the environment: the occupancy map
(raw obstacles block line of sight; obstacles inflated by the robot radius
block motion), the beacons, and the motion and range models.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from scipy import ndimage

from brm_ros.core.motion_model import ControlNoise
from brm_ros.core.range_model import RangeModel, measurement_information, visible_beacons
from brm_ros.core.validation import finite_array, nonnegative
from brm_ros.planning.world import collision
from brm_ros.planning.world.distance_transform import distance_transform, squared_distance_transform
from brm_ros.planning.world.occupancy_map import OccupancyMap


#: Positions per batch of :meth:`PlanningWorld.visible` (bounds its positions × beacons temporaries).
VISIBLE_CHUNK = 16_384
#: Cells sharing an edge (the connectivity of free space for straight motions).
FOUR_CONNECTED = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], bool)


def obstacle_distance(obstacles: np.ndarray) -> np.ndarray:
    """Distance (cells) from every cell centre to the nearest obstacle cell centre (EDT). Shape (H, W).

    ``inf`` everywhere when there is no obstacle. The values of
    ``scipy.ndimage.distance_transform_edt(~obstacles)``, computed without its
    full-size temporaries (:mod:`~brm_ros.planning.world.distance_transform`).
    """
    if not obstacles.any():
        return np.full(obstacles.shape, np.inf)
    return distance_transform(obstacles)


def obstacle_distance_squared(obstacles: np.ndarray) -> np.ndarray:
    """:func:`obstacle_distance` squared (cells², exact integers; uint32 up to 46,340 cells a side). Shape (H, W).

    ``np.sqrt`` of it is :func:`obstacle_distance` bit for bit; float64 ``inf``
    everywhere when there is no obstacle.
    """
    if not obstacles.any():
        return np.full(obstacles.shape, np.inf)
    return squared_distance_transform(obstacles)


def _squared(distance: np.ndarray, dtype) -> np.ndarray:
    """Squared distances back from :func:`obstacle_distance` values (exact: each is the root of an integer)."""
    if not np.isfinite(distance).all():
        return np.full(distance.shape, np.inf)
    return np.rint(distance * distance).astype(dtype if np.issubdtype(dtype, np.integer) else np.int64)


def _inflate_banded(obstacles: np.ndarray, squared: np.ndarray, radius_m: float, resolution: float,
                    band_rows: int = 1024) -> np.ndarray:
    """:func:`collision.inflate` of ``obstacles`` from their squared distances, ``band_rows`` rows at a time.

    A cell is inflated iff ``sqrt(squared) <= radius / resolution + tolerance``, the comparison
    :func:`collision.inflate` makes on the same distances; banded, no full-size float64 grid is formed.
    """
    if radius_m == 0 or not obstacles.any():
        return collision.inflate(obstacles, radius_m, resolution)
    threshold = radius_m / resolution + collision.INFLATION_TOLERANCE_CELLS
    out = np.empty(obstacles.shape, dtype=bool)
    for r0 in range(0, obstacles.shape[0], band_rows):
        out[r0:r0 + band_rows] = np.sqrt(squared[r0:r0 + band_rows], dtype=float) <= threshold
    return out


def sight_clearance(occupancy_map: OccupancyMap, obstacles: np.ndarray,
                    distance_cells: np.ndarray | None = None) -> np.ndarray:
    """Radius (m) of a disc around any point of each cell that touches no obstacle cell. Shape (H, W).

    The distance between cell centres (EDT) minus one cell diagonal: the point
    may sit anywhere in its cell and the obstacle is a whole square. Never
    negative; 0 on and next to obstacles, and outside the map.
    ``distance_cells`` is :func:`obstacle_distance` of ``obstacles`` if known.
    """
    resolution = occupancy_map.resolution
    if distance_cells is None:
        distance_cells = obstacle_distance(obstacles)
    distance = distance_cells * resolution
    return np.maximum(distance - clearance_margin(resolution), 0.0)


def clearance_margin(resolution: float) -> float:
    """What :func:`sight_clearance` takes off the centre distance (m): one cell diagonal and 1e-6 cells.

    The 1e-6 cells of margin on top of the diagonal keeps the disc strictly clear.
    """
    return float(resolution * (np.sqrt(2.0) + 1e-6))


def trace_clear(occupancy_map: OccupancyMap, clearance: Optional[np.ndarray], points: np.ndarray,
                targets: np.ndarray, iterations: int = 16, *, compiled: Optional[bool] = None,
                distance_squared: Optional[np.ndarray] = None) -> np.ndarray:
    """Segments certainly free of obstacles, by sphere tracing on the clearance map.

    March from each point toward its target by the clearance at the current
    position; a segment is certified when the march reaches the target. A
    False result means "not certified" (decide exactly), never "blocked".

    Parameters
    ----------
    occupancy_map : OccupancyMap
    clearance : ndarray, shape (H, W), or None
        From :func:`sight_clearance`; None with ``distance_squared``.
    points, targets : ndarray, shape (P, 2)
    iterations : int
    compiled : bool, optional
        Run the march as a compiled loop (None: where numba is available, as
        :func:`collision.segments_free`); the same floating-point operations in
        the same order as the numpy version, so the same answers.
    distance_squared : ndarray, shape (H, W), optional
        :func:`obstacle_distance_squared` of the obstacles instead of
        ``clearance``: the clearance of a visited cell is derived from it by
        the formula of :func:`sight_clearance` (the same bits: the root of the
        same integer, then the same operations), so no clearance grid is held.

    Returns
    -------
    ndarray, shape (P,), bool
    """
    delta = targets - points
    length = np.hypot(delta[:, 0], delta[:, 1])
    direction = delta / np.where(length > 0, length, 1.0)[:, None]
    certified = np.zeros(len(points), dtype=bool)
    derive = clearance is None
    grid = distance_squared if derive else clearance
    margin = clearance_margin(occupancy_map.resolution)
    if compiled is None:
        compiled = collision.compiled_available()
    if compiled:
        if len(points):
            ox, oy, yaw = occupancy_map.origin
            _march(np.ascontiguousarray(points, float), np.ascontiguousarray(direction), length,
                   np.ascontiguousarray(grid), float(ox), float(oy), math.cos(yaw), math.sin(yaw),
                   float(occupancy_map.resolution), int(iterations), certified, derive, margin)
        return certified
    travelled = np.zeros(len(points))
    active = np.ones(len(points), dtype=bool)
    height, width = grid.shape
    for _ in range(iterations):
        index = np.flatnonzero(active)
        if index.size == 0:
            break
        here = points[index] + travelled[index, None] * direction[index]
        rc = occupancy_map.world_to_cell(here)
        inside = (rc[:, 0] >= 0) & (rc[:, 0] < height) & (rc[:, 1] >= 0) & (rc[:, 1] < width)
        radius = np.zeros(index.size)
        if derive:
            cells = np.sqrt(grid[rc[inside, 0], rc[inside, 1]], dtype=float)
            radius[inside] = np.maximum(cells * occupancy_map.resolution - margin, 0.0)
        else:
            radius[inside] = grid[rc[inside, 0], rc[inside, 1]]
        done = radius >= length[index] - travelled[index]
        certified[index[done]] = True
        stuck = radius < 1e-3 * occupancy_map.resolution
        active[index[done | stuck]] = False
        travelled[index] += radius
    return certified


@collision._jit
def _march(points: np.ndarray, direction: np.ndarray, length: np.ndarray, clearance: np.ndarray, ox: float,
           oy: float, c: float, s: float, resolution: float, iterations: int, certified: np.ndarray,
           derive: bool = False, margin: float = 0.0) -> None:
    """The loop of :func:`trace_clear`, one segment at a time (``OccupancyMap.world_to_cell`` written out).

    With ``derive``, ``clearance`` holds squared obstacle distances (cells²) and the clearance is derived per
    cell.
    """
    height, width = clearance.shape
    stuck_below = 1e-3 * resolution
    for i in range(points.shape[0]):
        travelled = 0.0
        for _ in range(iterations):
            dx = (points[i, 0] + travelled * direction[i, 0]) - ox
            dy = (points[i, 1] + travelled * direction[i, 1]) - oy
            col = math.floor((c * dx + s * dy) / resolution)
            row = math.floor((-s * dx + c * dy) / resolution)
            radius = 0.0
            if row >= 0 and row < height and col >= 0 and col < width:
                if derive:
                    radius = math.sqrt(float(clearance[row, col])) * resolution - margin
                    if radius < 0.0:
                        radius = 0.0
                else:
                    radius = clearance[row, col]
            if radius >= length[i] - travelled:
                certified[i] = True
                break
            if radius < stuck_below:
                break
            travelled += radius


#: The fields of :class:`PlanningWorld` that are parameters (``roadmap.*`` of the planner's schema).
WORLD_PARAMETERS = ("robot_radius", "unknown_is_occupied", "occupied_min")


@dataclass(frozen=True)
class PlanningWorld:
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
    #: Squared :func:`obstacle_distance` of ``obstacles`` (cells², exact integers, uint32: half the bytes of the
    #: float64 distance; float64 ``inf`` without obstacles). Its root (:attr:`distance`, the same bits as the
    #: distance transform) serves the inflation, the clearance (derived per cell where line of sight needs
    #: it, see :attr:`clearance`) and the medial axis.
    distance_squared: np.ndarray = field(init=False, repr=False)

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
        if int(self.occupied_min) != self.occupied_min or not 1 <= self.occupied_min <= 100:
            # 0 would make every free cell (0 %) an obstacle; above 100 none would be one.
            raise ValueError(f"occupied_min: must be an integer in [1, 100] %, got {self.occupied_min!r}")
        obstacles = self.occupancy_map.obstacle_mask(self.unknown_is_occupied, self.occupied_min)
        object.__setattr__(self, "obstacles", obstacles)
        squared = obstacle_distance_squared(obstacles)     # one transform serves inflation and clearance
        object.__setattr__(self, "inflated", _inflate_banded(obstacles, squared, self.robot_radius,
                                                             self.occupancy_map.resolution))
        object.__setattr__(self, "distance_squared", squared)

    @property
    def distance(self) -> np.ndarray:
        """:func:`obstacle_distance` of the obstacles (cells), shape (H, W) float64: computed on each call."""
        return np.sqrt(self.distance_squared, dtype=float)

    @property
    def clearance(self) -> np.ndarray:
        """:func:`sight_clearance` of the obstacles (m), shape (H, W): computed on each call, not kept.

        Line of sight derives the clearance of the cells it visits from
        :attr:`distance_squared` instead (:func:`trace_clear` with ``distance_squared``).
        """
        return sight_clearance(self.occupancy_map, self.obstacles, self.distance)

    def free_regions(self) -> tuple[np.ndarray, int]:
        """4-connected regions of the free (not inflated) cells: labels (H, W), 0 blocked, and their count.

        Labels are uint16 when there are fewer than 65,536 regions (2 B per cell kept), else int32.

        Cells sharing an edge are joined by the straight segment between their centres, which touches
        only those two cells; cells sharing only a corner are not (see :mod:`brm_ros.planning.roadmap.connectivity`).
        Computed on first use and kept.
        """
        regions = getattr(self, "_regions", None)
        if regions is None:
            free = ~self.inflated
            labels = np.empty(free.shape, np.uint16)
            try:
                count = ndimage.label(free, structure=FOUR_CONNECTED, output=labels)
            except RuntimeError:                 # more regions than uint16 labels
                labels, count = ndimage.label(free, structure=FOUR_CONNECTED, output=np.int32)
            regions = (labels, int(count))
            object.__setattr__(self, "_regions", regions)
        return regions

    def with_beacons(self, beacons, beacon_ids=None) -> "PlanningWorld":
        """The same world with other beacons (masks are reused, not recomputed)."""
        beacons = finite_array("beacons", np.reshape(beacons, (-1, 2)), trailing_shape=(2,))
        ids = tuple(range(len(beacons))) if beacon_ids is None else tuple(int(i) for i in beacon_ids)
        if len(ids) != len(beacons):
            raise ValueError(f"beacon_ids: {len(ids)} ids for {len(beacons)} beacons")
        return self._clone(beacons=beacons, beacon_ids=ids)

    def _clone(self, **changes) -> "PlanningWorld":
        """A shallow copy with some attributes replaced: every field and derived mask is carried over unless
        named, so a field added later cannot be forgotten here (``__post_init__`` is not run again)."""
        clone = copy.copy(self)
        for name, value in changes.items():
            object.__setattr__(clone, name, value)
        return clone

    def with_map(self, occupancy_map: OccupancyMap) -> "PlanningWorld":
        """The same beacons and models on another grid: masks equal to ``PlanningWorld(occupancy_map, ...)``'s.

        For a grid of the same shape and resolution, the inflated mask is recomputed only
        around the cells whose obstacle state changed. That is exact: a cell
        is inflated iff an obstacle cell centre lies within ``robot_radius``
        of its centre, and every such obstacle lies in the window (the
        window's distance transform then finds the same nearest distance,
        the same ``sqrt`` of the same integer). The distance transform behind
        the clearance map is recomputed only where it can change
        (:func:`_redistance`), also exactly.
        """
        if (occupancy_map.data.shape != self.occupancy_map.data.shape
                or occupancy_map.resolution != self.occupancy_map.resolution):
            return PlanningWorld(occupancy_map, self.beacons, self.noise, self.range_model, self.robot_radius,
                         self.unknown_is_occupied, self.occupied_min, self.beacon_ids)
        obstacles = occupancy_map.obstacle_mask(self.unknown_is_occupied, self.occupied_min)
        changed = obstacles != self.obstacles
        if not changed.any():
            return self._clone(occupancy_map=occupancy_map, obstacles=obstacles)
        inflated = _reinflate(self.inflated, obstacles, changed, self.robot_radius, occupancy_map.resolution)
        distance = _redistance(self.distance, obstacles, changed)
        return self._clone(occupancy_map=occupancy_map, obstacles=obstacles, inflated=inflated,
                           distance_squared=_squared(distance, self.distance_squared.dtype), _regions=None)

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
        clear = trace_clear(self.occupancy_map, None, points, beacons, distance_squared=self.distance_squared)
        visible = clear.copy()
        rest = np.flatnonzero(~clear)
        if rest.size:
            visible[rest] = collision.segments_free(self.occupancy_map, self.obstacles, points[rest],
                                                    beacons[rest], ignore_endpoint_cells=True)
        return visible

    def visible(self, positions) -> np.ndarray:
        """(..., B) bool: beacons giving a reading at each position.

        Evaluated :data:`VISIBLE_CHUNK` positions at a time (each position's
        row depends on that position only), so the (positions × beacons)
        temporaries of :func:`visible_beacons` stay bounded.
        """
        positions = np.asarray(positions, dtype=float)
        if positions.ndim < 2 or positions.shape[0] <= VISIBLE_CHUNK:
            return visible_beacons(positions, self.beacons, self.range_model, self.line_of_sight)
        out = np.empty(positions.shape[:-1] + (len(self.beacons),), dtype=bool)
        for start in range(0, positions.shape[0], VISIBLE_CHUNK):
            out[start:start + VISIBLE_CHUNK] = visible_beacons(positions[start:start + VISIBLE_CHUNK], self.beacons,
                                                               self.range_model, self.line_of_sight)
        return out

    def information(self, states, visible=None) -> np.ndarray:
        """(..., 3, 3): measurement information M at each state."""
        if visible is None:
            visible = self.visible(states)
        return measurement_information(states, self.beacons, self.range_model, visible)


def _reinflate(inflated: np.ndarray, obstacles: np.ndarray, changed: np.ndarray, radius_m: float,
               resolution: float, block: int = 128) -> np.ndarray:
    """``collision.inflate(obstacles, ...)``, recomputed only around the ``changed`` cells.

    Changed cells are grouped by ``block`` × ``block`` blocks; for each group
    the cells within the radius of its bounding box are recomputed from a
    window grown by the radius once more (which holds every obstacle that can
    reach them).
    """
    if radius_m == 0:
        return obstacles.copy()
    out = inflated.copy()
    reach = int(np.ceil(radius_m / resolution + 1e-9)) + 1
    height, width = obstacles.shape
    rc = np.argwhere(changed)
    group = (rc[:, 0] // block) * (width // block + 1) + rc[:, 1] // block
    order = np.argsort(group, kind="stable")
    rc, group = rc[order], group[order]
    starts = np.flatnonzero(np.concatenate([[True], group[1:] != group[:-1]]))
    for r0, r1, c0, c1 in zip(np.minimum.reduceat(rc[:, 0], starts), np.maximum.reduceat(rc[:, 0], starts),
                              np.minimum.reduceat(rc[:, 1], starts), np.maximum.reduceat(rc[:, 1], starts)):
        ir0, ir1 = max(r0 - reach, 0), min(r1 + reach + 1, height)
        ic0, ic1 = max(c0 - reach, 0), min(c1 + reach + 1, width)
        or0, or1 = max(ir0 - reach, 0), min(ir1 + reach, height)
        oc0, oc1 = max(ic0 - reach, 0), min(ic1 + reach, width)
        window = collision.inflate(obstacles[or0:or1, oc0:oc1], radius_m, resolution)
        out[ir0:ir1, ic0:ic1] = window[ir0 - or0:ir1 - or0, ic0 - oc0:ic1 - oc0]
    return out


def _redistance(old: np.ndarray, obstacles: np.ndarray, changed: np.ndarray) -> np.ndarray:
    """:func:`obstacle_distance` of ``obstacles``, given ``old`` (that of the grid before ``changed`` flipped).

    A cell whose old distance is smaller than its distance to the box of
    changed cells keeps it (its nearest obstacle survives and nothing new is
    closer). The other cells are recomputed from a window around them, grown
    until every recomputed distance is no larger than the distance to any
    cell outside the window — then no obstacle outside can be nearer, and the
    window's value is the global one (the same ``sqrt`` of the same integer).
    Falls back to the global transform when the window reaches the whole grid.
    """
    height, width = obstacles.shape
    if not obstacles.any() or not np.isfinite(old).all():
        return obstacle_distance(obstacles)
    rows, cols = np.flatnonzero(changed.any(axis=1)), np.flatnonzero(changed.any(axis=0))
    r0, r1, c0, c1 = rows[0], rows[-1], cols[0], cols[-1]
    row_gap = np.maximum(np.maximum(r0 - np.arange(height), np.arange(height) - r1), 0)
    col_gap = np.maximum(np.maximum(c0 - np.arange(width), np.arange(width) - c1), 0)
    gap = np.hypot(row_gap[:, None], col_gap[None, :])
    maybe = old >= gap - 1e-6                      # may change (a superset: margin for rounding)
    mr, mc = np.flatnonzero(maybe.any(axis=1)), np.flatnonzero(maybe.any(axis=0))
    sr0, sr1, sc0, sc1 = mr[0], mr[-1] + 1, mc[0], mc[-1] + 1
    grow = int(np.ceil(old[maybe].max())) + 2
    while True:
        wr0, wr1 = max(sr0 - grow, 0), min(sr1 + grow, height)
        wc0, wc1 = max(sc0 - grow, 0), min(sc1 + grow, width)
        if (wr0, wr1, wc0, wc1) == (0, height, 0, width):
            return obstacle_distance(obstacles)
        window = obstacles[wr0:wr1, wc0:wc1]
        if window.any():
            local = ndimage.distance_transform_edt(~window)
            inner = local[sr0 - wr0:sr1 - wr0, sc0 - wc0:sc1 - wc0]
            # Distance (cells, along one axis) to the nearest cell outside the window, per side.
            r = np.arange(sr0, sr1)[:, None]
            c = np.arange(sc0, sc1)[None, :]
            bound = np.full(inner.shape, np.inf)
            if wr0 > 0:
                bound = np.minimum(bound, r - wr0 + 1)
            if wr1 < height:
                bound = np.minimum(bound, wr1 - r)
            if wc0 > 0:
                bound = np.minimum(bound, c - wc0 + 1)
            if wc1 < width:
                bound = np.minimum(bound, wc1 - c)
            region = maybe[sr0:sr1, sc0:sc1]
            if np.all(inner[region] <= bound[region]):
                out = old.copy()
                out[sr0:sr1, sc0:sc1][region] = inner[region]
                return out
        grow *= 2
