"""Collision and line-of-sight checks on an occupancy grid (pure numpy).

Which cells does a segment touch?
---------------------------------
A straight segment *touches* every cell whose **closed** square (edges and
corners included) it meets. So, conservatively:

* a segment through a cell corner touches all four cells sharing that corner;
* a segment running along a grid line touches the cells on both sides;
* an endpoint lying on a cell edge or corner touches every cell sharing it.

This is the "supercover" of the segment. Geometry is done in grid-local cell
units (see :meth:`OccupancyMap.world_to_local`), with squares grown by
``TOUCH_EPS`` cells so that a corner hit is not lost to rounding: a segment
passing within 1e-9 cells of a cell counts as touching it.

The traversal is exact (not sampled): each segment is swept along its major
axis one unit slab (a column or a row of cells) at a time; within a slab the
segment's extent along the minor axis covers at most three cells. The numpy
implementation processes all segments' slabs as flat arrays with no Python
loop per segment; where numba is importable (and ``BRM_ROS_DISABLE_JIT`` is
not set) :func:`segments_free` runs the same sweep as a compiled loop that
stops at a segment's first blocked cell, with the same floating-point
operations in the same order, so the answers are the same bit for bit
(``test_collision_compiled.py`` compares the two).
"""
from __future__ import annotations

import math
from typing import Iterator, Optional

import numpy as np
from scipy.ndimage import distance_transform_edt

from brm_ros.core.walls import ENDPOINT_EPS
from brm_ros.planning import jit
from brm_ros.planning.world.occupancy_map import MapError, OccupancyMap

#: Cells are grown by this many cells before intersecting (robust corner hits).
TOUCH_EPS = 1e-9
#: With ``ignore_endpoint_cells``, cells within this many cells of an endpoint are the endpoint's
#: (:data:`brm_ros.core.walls.ENDPOINT_EPS`). Larger than TOUCH_EPS on purpose: a beacon at a round
#: coordinate sits on a cell corner, and a map origin or resolution off by round-off (1e-9 relative of a
#: 100 m coordinate is ~2e-6 cells at 5 cm) must not move it out of the cells it is mounted in.
#: Slabs handled per vectorised pass; bounds the temporary arrays (~40 MB).
_SLABS_PER_PASS = 1 << 19
#: (point, beacon) pairs handled per pass in :func:`line_of_sight`.
_PAIRS_PER_PASS = 1 << 16


def compiled_available() -> bool:
    """Whether :func:`segments_free` uses the compiled sweep (:func:`brm_ros.planning.jit.available`)."""
    return jit.available()


def _jit(function):
    return jit.njit(function) if jit.available() else function


#: Slack (cells) of the inflation radius: far below any physical size, far above round-off.
INFLATION_TOLERANCE_CELLS = 1e-6


def inflate(mask: np.ndarray, radius_m: float, resolution: float,
            distance_cells: Optional[np.ndarray] = None) -> np.ndarray:
    """Grow obstacles by a radius.

    Parameters
    ----------
    mask : array_like, shape (H, W), bool
        Obstacle cells.
    radius_m : float
        Radius in metres (>= 0). A cell is marked when its centre lies within
        ``radius_m`` (inclusive) of the centre of an obstacle cell.
    resolution : float
        Cell edge length in metres (> 0).

    distance_cells : ndarray, shape (H, W), optional
        ``distance_transform_edt(~mask)`` when the caller has it (saves a
        second transform of the grid).

    Returns
    -------
    ndarray, shape (H, W), bool
        A new array; equal to ``mask`` for ``radius_m == 0``.
    """
    mask = np.asarray(mask, dtype=bool)
    if mask.ndim != 2:
        raise MapError(f"mask: expected a 2-D grid, got shape {mask.shape}")
    if not np.isfinite(radius_m) or radius_m < 0:
        raise MapError(f"radius_m: must be a finite radius >= 0 m, got {radius_m!r}")
    if not np.isfinite(resolution) or resolution <= 0:
        raise MapError(f"resolution: must be > 0, got {resolution!r}")
    if radius_m == 0 or not mask.any():
        return mask.copy()
    # Distance (in cells) from every cell centre to the nearest obstacle centre.
    dist_cells = distance_transform_edt(~mask) if distance_cells is None else distance_cells
    # The tolerance keeps radii that are whole multiples of the cell size inclusive, also when the
    # resolution is off by round-off (a float32 0.05 makes 0.2 m 3.99999994 cells).
    return dist_cells <= radius_m / resolution + INFLATION_TOLERANCE_CELLS


def supercover_cells(
    grid: OccupancyMap, p0: np.ndarray, p1: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """All cells touched by each segment (see the module docstring).

    Parameters
    ----------
    grid : OccupancyMap
        Supplies origin, yaw and resolution.
    p0, p1 : array_like, shape (N, 2)
        Segment endpoints in world coordinates (metres).

    Returns
    -------
    segment : ndarray, shape (M,), int64
        Index of the segment each touched cell belongs to (sorted).
    rc : ndarray, shape (M, 2), int64
        ``(row, col)`` of the touched cells; may lie outside the grid. Each
        cell appears once per segment.
    """
    uv0, uv1 = _segment_endpoints_local(grid, p0, p1)
    # Cells outside the grid are listed too, so bound the work explicitly.
    limit = 4 * (grid.width + grid.height) + 8
    for field, uv in (("p0", uv0), ("p1", uv1)):
        if np.any(np.abs(uv) > limit):
            raise MapError(f"{field}: more than {limit} cells away from the map; too far to rasterise")
    segments, rows, cols = [], [], []
    for chunk in _chunks_by_slab_count(uv0, uv1):
        seg, row, col = _supercover(uv0[chunk], uv1[chunk])
        segments.append(chunk[seg])
        rows.append(row)
        cols.append(col)
    if not segments:
        return np.zeros(0, np.int64), np.zeros((0, 2), np.int64)
    return np.concatenate(segments), np.stack([np.concatenate(rows), np.concatenate(cols)], axis=1)


def segments_free(
    grid: OccupancyMap,
    blocked: np.ndarray,
    p0: np.ndarray,
    p1: np.ndarray,
    ignore_endpoint_cells: bool = False,
) -> np.ndarray:
    """Whether straight segments avoid blocked cells and stay in the map.

    Parameters
    ----------
    grid : OccupancyMap
        Geometry of the grid.
    blocked : array_like, shape (H, W), bool
        Cells a segment must not touch (e.g. inflated obstacles).
    p0, p1 : array_like, shape (N, 2)
        Segment endpoints in world coordinates (metres), finite.
    ignore_endpoint_cells : bool
        Skip the blocked test for cells that contain ``p0`` or ``p1`` (closed
        squares grown by ``ENDPOINT_EPS`` cells, so an endpoint on or next to
        an edge skips both neighbours). Used for line of sight to a beacon
        mounted in a wall.

    Returns
    -------
    ndarray, shape (N,), bool
        True where every cell the segment touches is inside the grid and not
        blocked (endpoint cells excepted when ``ignore_endpoint_cells``).
        A segment touching a cell beyond the grid edge is never free.
    """
    return _segments_free(grid, blocked, p0, p1, ignore_endpoint_cells, compiled=None)


def _segments_free(grid: OccupancyMap, blocked: np.ndarray, p0: np.ndarray, p1: np.ndarray,
                   ignore_endpoint_cells: bool = False, compiled: Optional[bool] = None) -> np.ndarray:
    """:func:`segments_free` by the compiled sweep (``compiled`` None: where available, True) or numpy (False)."""
    blocked = _check_blocked(grid, blocked)
    uv0, uv1 = _segment_endpoints_local(grid, p0, p1)
    # Both endpoints strictly inside (with margin) <=> every touched cell is in
    # the grid (the segment is their convex hull); this also bounds the work.
    inside = _strictly_inside(grid, uv0) & _strictly_inside(grid, uv1)
    free = inside.copy()
    candidates = np.flatnonzero(inside)
    if compiled is None:
        compiled = jit.available()
    if compiled:
        if candidates.size:
            _sweep_free(uv0, uv1, candidates, np.ascontiguousarray(blocked), bool(ignore_endpoint_cells), free)
        return free
    blocked_flat = blocked.ravel()
    for chunk in _chunks_by_slab_count(uv0[candidates], uv1[candidates]):
        seg_ids = candidates[chunk]
        seg, flat = _slab_flat_cells(uv0[seg_ids], uv1[seg_ids], grid.width)
        for cells in flat:
            hit = np.flatnonzero(blocked_flat[cells])
            hit_seg = seg[hit]
            if ignore_endpoint_cells and len(hit):
                # Only the (few) blocked cells need the endpoint test.
                r, c = np.divmod(cells[hit], grid.width)
                at_end = (_cell_holds_point(r, c, uv0[seg_ids[hit_seg]])
                          | _cell_holds_point(r, c, uv1[seg_ids[hit_seg]]))
                hit_seg = hit_seg[~at_end]
            free[seg_ids[hit_seg]] = False
    return free


def points_free(grid: OccupancyMap, blocked: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Whether points lie in the grid on unblocked cells.

    Parameters
    ----------
    grid : OccupancyMap
    blocked : array_like, shape (H, W), bool
    xy : array_like, shape (N, 2)
        World points (metres), finite.

    Returns
    -------
    ndarray, shape (N,), bool
        Same rule as a zero-length segment: a point on a cell edge or corner
        must have all cells sharing it unblocked.
    """
    xy = _as_segment_points(xy, "xy")
    return segments_free(grid, blocked, xy, xy)


def line_of_sight(
    grid: OccupancyMap, blocked: np.ndarray, points: np.ndarray, beacons: np.ndarray
) -> np.ndarray:
    """Visibility between points and beacons.

    Parameters
    ----------
    grid : OccupancyMap
    blocked : array_like, shape (H, W), bool
        Cells that block sight (usually the raw, un-inflated obstacle mask).
    points : array_like, shape (N, 2)
        Observer positions, world metres.
    beacons : array_like, shape (B, 2)
        Beacon positions, world metres.

    Returns
    -------
    ndarray, shape (N, B), bool
        ``segments_free(..., ignore_endpoint_cells=True)`` for every pair: the
        cells holding the observer and the beacon do not block (a beacon inside
        a wall cell is still visible), any other blocked cell does. Pairs are
        processed in chunks, so memory stays bounded for large N x B.
    """
    blocked = _check_blocked(grid, blocked)
    points = _as_segment_points(points, "points")
    beacons = _as_segment_points(beacons, "beacons")
    n, b = len(points), len(beacons)
    visible = np.zeros((n, b), dtype=bool)
    if n == 0 or b == 0:
        return visible
    points_per_pass = max(1, _PAIRS_PER_PASS // b)
    for start in range(0, n, points_per_pass):
        block = points[start:start + points_per_pass]
        p0 = np.repeat(block, b, axis=0)
        p1 = np.tile(beacons, (len(block), 1))
        visible[start:start + len(block)] = segments_free(
            grid, blocked, p0, p1, ignore_endpoint_cells=True
        ).reshape(len(block), b)
    return visible


# --------------------------------------------------------------------------
# Internals
# --------------------------------------------------------------------------

def _as_segment_points(xy: np.ndarray, field: str) -> np.ndarray:
    """``xy`` as a finite float array of shape (N, 2), or a MapError naming ``field``."""
    try:
        arr = np.asarray(xy, dtype=float)
    except (TypeError, ValueError) as exc:
        raise MapError(f"{field}: expected numbers of shape (N, 2): {exc}") from None
    if arr.ndim == 1 and arr.size == 0:
        arr = arr.reshape(0, 2)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise MapError(f"{field}: expected shape (N, 2), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise MapError(f"{field}: coordinates must be finite")
    return arr


def _segment_endpoints_local(
    grid: OccupancyMap, p0: np.ndarray, p1: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Validated endpoints in grid-local cell units, each (N, 2)."""
    p0 = _as_segment_points(p0, "p0")
    p1 = _as_segment_points(p1, "p1")
    if p0.shape != p1.shape:
        raise MapError(f"p1: shape {p1.shape} does not match p0 {p0.shape}")
    return grid.world_to_local(p0), grid.world_to_local(p1)


def _check_blocked(grid: OccupancyMap, blocked: np.ndarray) -> np.ndarray:
    """``blocked`` as a bool (H, W) array matching ``grid``."""
    blocked = np.asarray(blocked)
    if blocked.shape != grid.data.shape:
        raise MapError(f"blocked: expected shape {grid.data.shape} like the map, got {blocked.shape}")
    return blocked.astype(bool, copy=False)


def _strictly_inside(grid: OccupancyMap, uv: np.ndarray) -> np.ndarray:
    """(N,) True where a point touches only cells of the grid."""
    return (
        (uv[:, 0] > TOUCH_EPS) & (uv[:, 0] < grid.width - TOUCH_EPS)
        & (uv[:, 1] > TOUCH_EPS) & (uv[:, 1] < grid.height - TOUCH_EPS)
    )


def _cell_holds_point(row: np.ndarray, col: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(M,) True where the closed cell ``(row, col)``, grown by ENDPOINT_EPS, contains ``uv`` (M, 2)."""
    return (
        (col - ENDPOINT_EPS <= uv[:, 0]) & (uv[:, 0] <= col + 1 + ENDPOINT_EPS)
        & (row - ENDPOINT_EPS <= uv[:, 1]) & (uv[:, 1] <= row + 1 + ENDPOINT_EPS)
    )


def _major_axis_view(uv0: np.ndarray, uv1: np.ndarray):
    """Per segment: major-axis coordinates ``a0 <= a1``, minor ``b0, b1``, and
    whether the major axis is u (columns). All (n,)."""
    d = uv1 - uv0
    u_major = np.abs(d[:, 0]) >= np.abs(d[:, 1])
    a0 = np.where(u_major, uv0[:, 0], uv0[:, 1])
    a1 = np.where(u_major, uv1[:, 0], uv1[:, 1])
    b0 = np.where(u_major, uv0[:, 1], uv0[:, 0])
    b1 = np.where(u_major, uv1[:, 1], uv1[:, 0])
    # The touched set does not depend on direction: sweep with a increasing.
    flip = a1 < a0
    a0, a1 = np.where(flip, a1, a0), np.where(flip, a0, a1)
    b0, b1 = np.where(flip, b1, b0), np.where(flip, b0, b1)
    return a0, a1, b0, b1, u_major


def _slab_range(a0: np.ndarray, a1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and last unit slab ``[k, k+1]`` (grown by eps) meeting ``[a0, a1]``."""
    return np.ceil(a0 - 1 - TOUCH_EPS).astype(np.int64), np.floor(a1 + TOUCH_EPS).astype(np.int64)


def _chunks_by_slab_count(uv0: np.ndarray, uv1: np.ndarray) -> Iterator[np.ndarray]:
    """Index arrays splitting the segments into passes of bounded total slabs."""
    n = len(uv0)
    if n == 0:
        return
    a0, a1, _, _, _ = _major_axis_view(uv0, uv1)
    k_min, k_max = _slab_range(a0, a1)
    cumulative = np.cumsum(k_max - k_min + 1)
    start = 0
    while start < n:
        done_before = cumulative[start - 1] if start else 0
        # Take at least one segment, then as many as fit in the pass budget.
        stop = int(np.searchsorted(cumulative, done_before + _SLABS_PER_PASS, side="right"))
        stop = min(max(stop, start + 1), n)
        yield np.arange(start, stop)
        start = stop


def _slab_geometry(uv0: np.ndarray, uv1: np.ndarray):
    """Slab-by-slab sweep of segments given in cell units.

    Parameters
    ----------
    uv0, uv1 : ndarray, shape (n, 2)
        Endpoints in grid-local cell coordinates.

    Returns
    -------
    segment : ndarray, shape (S,), int64
        Segment of each slab (non-decreasing).
    k : ndarray, shape (S,), int64
        Major-axis index of the slab (a column if ``u_major`` else a row).
    j_first, j_last : ndarray, shape (S,), int64
        Minor-axis indices of the cells touched in the slab: ``j_first`` ..
        ``j_last``, one to three cells.
    u_major : ndarray, shape (S,), bool
        Whether the slab is a column (the segment's major axis is u).
    """
    a0, a1, b0, b1, u_major = _major_axis_view(uv0, uv1)
    k_min, k_max = _slab_range(a0, a1)
    counts = k_max - k_min + 1
    segment = np.repeat(np.arange(len(a0)), counts)
    first_slab_of_segment = np.cumsum(counts) - counts
    k = k_min[segment] + (np.arange(len(segment)) - first_slab_of_segment[segment])

    # The part of the segment inside slab k (grown by eps on both sides).
    a0s, a1s, b0s = a0[segment], a1[segment], b0[segment]
    run = a1 - a0
    # |slope| <= 1 because a is the major axis; run == 0 means a single point.
    slope = np.divide(b1 - b0, run, out=np.zeros_like(run), where=run > 0)[segment]
    a_lo = np.maximum(a0s, k - TOUCH_EPS)
    a_hi = np.minimum(a1s, k + 1 + TOUCH_EPS)
    b_at_lo = b0s + (a_lo - a0s) * slope
    b_at_hi = b0s + (a_hi - a0s) * slope
    b_lo = np.minimum(b_at_lo, b_at_hi)
    b_hi = np.maximum(b_at_lo, b_at_hi)

    # Minor-axis cells whose grown extent meets [b_lo, b_hi]: at most three,
    # since b_hi - b_lo <= 1 + 2 eps.
    j_first = np.ceil(b_lo - 1 - TOUCH_EPS).astype(np.int64)
    j_last = np.floor(b_hi + TOUCH_EPS).astype(np.int64)
    return segment, k, j_first, j_last, u_major[segment]


def _slab_flat_cells(uv0: np.ndarray, uv1: np.ndarray, width: int):
    """Touched cells as flat indices ``row * width + col`` (cells must be in the grid).

    Returns
    -------
    segment : ndarray, shape (S,), int64
    flat : list of 3 ndarrays, shape (S,), int64
        The first, second and third cell of each slab; slabs touching fewer
        cells repeat their last one, so every entry is a touched cell.
    """
    segment, k, j_first, j_last, u_major = _slab_geometry(uv0, uv1)
    # A column slab walks rows (stride width); a row slab walks columns (stride 1).
    base = np.where(u_major, k, k * width)
    stride = np.where(u_major, width, 1)
    flat = [base + np.minimum(j_first + step, j_last) * stride for step in range(3)]
    return segment, flat


@_jit
def _sweep_free(uv0: np.ndarray, uv1: np.ndarray, candidates: np.ndarray, blocked: np.ndarray,
                ignore_endpoint_cells: bool, free: np.ndarray) -> None:
    """The slab sweep of :func:`_slab_geometry` / :func:`_slab_flat_cells`, one segment at a time.

    Sets ``free[i] = False`` for each candidate segment ``i`` (all cells in the
    grid) that touches a blocked cell (endpoint cells excepted when
    ``ignore_endpoint_cells``), stopping at the first one. Every
    floating-point operation is the numpy version's, in the same order.
    """
    height, width = blocked.shape
    eps = TOUCH_EPS
    for n in range(candidates.shape[0]):
        i = candidates[n]
        u0, v0, u1, v1 = uv0[i, 0], uv0[i, 1], uv1[i, 0], uv1[i, 1]
        u_major = abs(u1 - u0) >= abs(v1 - v0)
        if u_major:
            a0, a1, b0, b1 = u0, u1, v0, v1
        else:
            a0, a1, b0, b1 = v0, v1, u0, u1
        if a1 < a0:
            a0, a1, b0, b1 = a1, a0, b1, b0
        k_min = math.ceil(a0 - 1 - eps)
        k_max = math.floor(a1 + eps)
        run = a1 - a0
        slope = (b1 - b0) / run if run > 0 else 0.0
        hit = False
        for k in range(k_min, k_max + 1):
            a_lo = max(a0, k - eps)
            a_hi = min(a1, k + 1 + eps)
            b_at_lo = b0 + (a_lo - a0) * slope
            b_at_hi = b0 + (a_hi - a0) * slope
            b_lo = min(b_at_lo, b_at_hi)
            b_hi = max(b_at_lo, b_at_hi)
            j_first = math.ceil(b_lo - 1 - eps)
            j_last = math.floor(b_hi + eps)
            for step in range(3):
                j = min(j_first + step, j_last)
                if u_major:
                    row, col = j, k
                else:
                    row, col = k, j
                if row < 0 or row >= height or col < 0 or col >= width:
                    hit = True                   # never for candidates (strictly inside); kept safe
                    break
                if not blocked[row, col]:
                    continue
                if ignore_endpoint_cells:
                    e = ENDPOINT_EPS
                    if (col - e <= u0 and u0 <= col + 1 + e and row - e <= v0 and v0 <= row + 1 + e) or \
                            (col - e <= u1 and u1 <= col + 1 + e and row - e <= v1 and v1 <= row + 1 + e):
                        continue
                hit = True
                break
            if hit:
                break
        if hit:
            free[i] = False


def _supercover(uv0: np.ndarray, uv1: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Touched cells of segments in cell units, each once: (segment, row, col), each (M,)."""
    segment, k, j_first, j_last, u_major = _slab_geometry(uv0, uv1)
    j = j_first[:, None] + np.arange(3)
    used = j <= j_last[:, None]
    k = np.broadcast_to(k[:, None], j.shape)[used]
    u_major = np.broadcast_to(u_major[:, None], j.shape)[used]
    j = j[used]
    segment = np.broadcast_to(segment[:, None], used.shape)[used]
    return segment, np.where(u_major, j, k), np.where(u_major, k, j)
