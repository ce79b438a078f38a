"""Walls between two points on an occupancy grid: the count a radio signal crosses.

A *wall crossing* is one maximal run of blocked cells met while walking the
straight segment from a point to a beacon; a wall two cells thick is one
crossing, a corridor between two walls is two. The cells holding the two
endpoints (closed squares: all four cells around a corner) never count (a beacon mounted in a wall cell, a robot whose centre
is in a cell of an inflated map), as in the line-of-sight test of
:func:`brm_ros.sim.uwb.grid_line_of_sight`.

The segment is sampled every ``resolution / SAMPLES_PER_CELL`` metres, so a
wall corner clipped by less than that may be missed: what a radio cares about
is the material it passes, not a grazing corner. Samples outside the grid
count as free (the map says nothing there).

Only numpy: the grid is any object with ``world_to_local`` (world metres to
continuous cell coordinates ``(u, v)``), ``width`` and ``height``, e.g.
:class:`brm_ros.planning.world.occupancy_map.OccupancyMap`.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

#: Samples per cell edge along a segment.
SAMPLES_PER_CELL = 4
#: A cell within this many cells of an endpoint holds it (closed squares, grown): a beacon at a round
#: coordinate sits on a cell corner and is held by all four cells there, whatever the round-off of the
#: map's resolution and origin (the planner's line of sight uses the same rule).
ENDPOINT_EPS = 1e-5

#: ``wall_count(points (P, 2), beacons (P, 2)) -> (P,) int``, pairwise.
WallCount = Callable[[np.ndarray, np.ndarray], np.ndarray]


def count_wall_crossings(grid, blocked, points, beacons) -> np.ndarray:
    """Walls crossed on each straight segment ``points[p] → beacons[p]``.

    Parameters
    ----------
    grid : OccupancyMap-like
        Has ``world_to_local(xy (..., 2)) -> (..., 2)`` in cells, ``width``, ``height``.
    blocked : array_like, shape (H, W), bool
        Cells that stop or slow the radio.
    points, beacons : array_like, shape (P, 2)
        Segment endpoints, world metres.

    Returns
    -------
    ndarray, shape (P,), int64
        Number of maximal runs of blocked cells along each segment, the two
        endpoint cells excluded.
    """
    blocked = np.asarray(blocked, dtype=bool)
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    beacons = np.asarray(beacons, dtype=float).reshape(-1, 2)
    if points.shape != beacons.shape:
        raise ValueError(f"points {points.shape} and beacons {beacons.shape}: expected the same shape (P, 2)")
    if points.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    uv0 = grid.world_to_local(points)
    uv1 = grid.world_to_local(beacons)
    length_cells = np.hypot(*(uv1 - uv0).T)
    samples = int(np.ceil(length_cells.max() * SAMPLES_PER_CELL)) + 1
    fraction = np.linspace(0.0, 1.0, max(samples, 2))
    # (P, N, 2) sample positions in cells; every segment gets the same N (the longest needs them).
    uv = uv0[:, None, :] + fraction[None, :, None] * (uv1 - uv0)[:, None, :]
    col = np.floor(uv[..., 0]).astype(np.int64)
    row = np.floor(uv[..., 1]).astype(np.int64)
    inside = (col >= 0) & (col < grid.width) & (row >= 0) & (row < grid.height)
    hit = np.zeros(inside.shape, dtype=bool)
    hit[inside] = blocked[row[inside], col[inside]]
    endpoint = _holds(row, col, uv0) | _holds(row, col, uv1)
    hit &= ~endpoint
    # A crossing starts where a sample is blocked and the one before it is not.
    rising = hit[:, 1:] & ~hit[:, :-1]
    return (rising.sum(axis=1) + hit[:, 0]).astype(np.int64)


def _holds(row: np.ndarray, col: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(P, N) True where cell (row, col), its closed square grown by ENDPOINT_EPS, holds the point uv[p]."""
    u, v = uv[:, 0, None], uv[:, 1, None]
    return ((col - ENDPOINT_EPS <= u) & (u <= col + 1 + ENDPOINT_EPS)
            & (row - ENDPOINT_EPS <= v) & (v <= row + 1 + ENDPOINT_EPS))


def grid_wall_count(grid, blocked) -> WallCount:
    """:func:`count_wall_crossings` bound to one grid: ``(points, beacons) -> walls``."""
    blocked = np.asarray(blocked, dtype=bool)

    def wall_count(points: np.ndarray, beacons: np.ndarray) -> np.ndarray:
        return count_wall_crossings(grid, blocked, points, beacons)

    return wall_count
