"""Where roadmap nodes go: samplers of mean poses in free space (paper Alg. 1).

* ``uniform``: uniform over the free area (the usual PRM baseline);
* ``medial_axis``: on the ridge of the distance-to-obstacle map, i.e. as far
  from walls as possible (the paper's choice; corridors get a centre line);
* ``beacon_biased``: half uniform, half drawn in proportion to the number of
  beacons a cell sees, so that beacon-covered areas are densely connected.

Each returns positions (N, 2) that :meth:`World.is_free` accepts; the same
seed gives the same samples.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage

from .world import World

SAMPLERS = ("uniform", "medial_axis", "beacon_biased")


def _free_cells(world: World) -> np.ndarray:
    """(F, 2) int (row, col) of free cells of the inflated grid."""
    return np.argwhere(~world.inflated)


def _draw(world: World, cells: np.ndarray, weights: np.ndarray | None, count: int,
          rng: np.random.Generator, jitter: float = 0.45) -> np.ndarray:
    """Draw ``count`` free positions from ``cells`` (weighted), jittered inside the cell."""
    if count <= 0 or len(cells) == 0:
        return np.empty((0, 2))
    p = None if weights is None else weights / weights.sum()
    accepted: list[np.ndarray] = []
    have = 0
    for _ in range(20):  # jitter may leave the free cell; redraw the few that do
        picked = cells[rng.choice(len(cells), size=2 * (count - have) + 8, p=p)]
        local = picked[:, ::-1] + 0.5 + rng.uniform(-jitter, jitter, size=picked.shape)
        xy = _local_to_world(world, local)
        xy = xy[world.is_free(xy)]
        accepted.append(xy[:count - have])
        have += len(accepted[-1])
        if have >= count:
            break
    return np.concatenate(accepted)[:count]


def _local_to_world(world: World, local_uv: np.ndarray) -> np.ndarray:
    """Grid-local (u, v) in cells → world (x, y)."""
    ox, oy, yaw = world.occupancy_map.origin
    res = world.occupancy_map.resolution
    c, s = np.cos(yaw), np.sin(yaw)
    lx, ly = local_uv[:, 0] * res, local_uv[:, 1] * res
    return np.column_stack([ox + c * lx - s * ly, oy + s * lx + c * ly])


def sample_uniform(world: World, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` positions uniform over the free area. Shape (count, 2)."""
    return _draw(world, _free_cells(world), None, count, rng)


def medial_axis_cells(world: World) -> np.ndarray:
    """(K, 2) (row, col) of free cells on the ridge of the obstacle distance map.

    A cell is on the ridge when its distance to the nearest obstacle is not
    smaller than both neighbours' along at least one of the four directions
    (horizontal, vertical, two diagonals) and strictly larger than one of them
    — a discrete medial axis, one to two cells wide.
    """
    free = ~world.inflated
    distance = ndimage.distance_transform_edt(~world.obstacles)
    padded = np.pad(distance, 1, mode="constant", constant_values=0.0)
    core = padded[1:-1, 1:-1]
    ridge = np.zeros_like(free)
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        before = padded[1 - dr:padded.shape[0] - 1 - dr, 1 - dc:padded.shape[1] - 1 - dc]
        after = padded[1 + dr:padded.shape[0] - 1 + dr, 1 + dc:padded.shape[1] - 1 + dc]
        ridge |= (core >= before) & (core >= after) & ((core > before) | (core > after))
    return np.argwhere(ridge & free)


def sample_medial_axis(world: World, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` positions on the medial axis of free space (uniform along it)."""
    cells = medial_axis_cells(world)
    if len(cells) == 0:
        return sample_uniform(world, count, rng)
    return _draw(world, cells, None, count, rng, jitter=0.2)


def beacon_coverage(world: World, cells: np.ndarray, stride: int = 8) -> np.ndarray:
    """Number of beacons visible from each cell, evaluated on a coarse lattice.

    Parameters
    ----------
    world : World
    cells : ndarray, shape (F, 2)
        (row, col) of the cells to weigh.
    stride : int
        Visibility is computed once per ``stride`` × ``stride`` block (at the
        block's first free cell) and shared by the block.

    Returns
    -------
    ndarray, shape (F,), float
    """
    if len(world.beacons) == 0:
        return np.zeros(len(cells))
    block = cells // stride
    keys, first, inverse = np.unique(block, axis=0, return_index=True, return_inverse=True)
    positions = world.occupancy_map.cell_to_world(cells[first])
    counts = world.visible(positions).sum(axis=-1).astype(float)
    return counts[inverse.reshape(-1)]


def sample_beacon_biased(world: World, count: int, rng: np.random.Generator) -> np.ndarray:
    """Half of ``count`` uniform, half weighted by beacon coverage (cells seeing no beacon excluded)."""
    cells = _free_cells(world)
    coverage = beacon_coverage(world, cells)
    biased = count // 2
    if coverage.sum() == 0:
        return sample_uniform(world, count, rng)
    return np.concatenate([_draw(world, cells, None, count - biased, rng),
                           _draw(world, cells, coverage, biased, rng)])


def sample_nodes(world: World, count: int, sampler: str, rng: np.random.Generator) -> np.ndarray:
    """Dispatch to a sampler by name. Returns (≤ count, 2) free positions."""
    if sampler == "uniform":
        return sample_uniform(world, count, rng)
    if sampler == "medial_axis":
        return sample_medial_axis(world, count, rng)
    if sampler == "beacon_biased":
        return sample_beacon_biased(world, count, rng)
    raise ValueError(f"sampler: unknown sampler {sampler!r} (choose from {', '.join(SAMPLERS)})")
