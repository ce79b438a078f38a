"""Where roadmap nodes go: samplers of mean poses in free space (paper Alg. 1).

* ``uniform``: uniform over the free area (the usual PRM baseline);
* ``medial_axis``: on the ridge of the distance-to-obstacle map, i.e. as far
  from walls as possible (the paper's choice; corridors get a centre line);
* ``beacon_biased``: half uniform, half drawn in proportion to the number of
  beacons a cell sees, so that beacon-covered areas are densely connected.

Tiles: spatially local, deterministic sampling
----------------------------------------------
The grid is split into square tiles of ``tile_size`` metres (a whole number of
cells, at least one; the last row and column of tiles may be smaller). Tile
``t`` (row-major over tiles) has its own generator
``numpy.random.default_rng((seed, t))`` and its own node count, so the nodes of
a tile depend only on the seed, the tile index and the grid inside the tile
(plus, for ``medial_axis``, the global ridge restricted to the tile). A map
change therefore only resamples the tiles whose *candidate cells* or node
count changed (see :mod:`brm_ros.planning.roadmap.incremental`); every other tile gives
bit-identical nodes.

Each sampler defines its candidate cells per tile:

* ``uniform``: free cells of the inflated grid;
* ``medial_axis``: free cells on the ridge (from a *global* distance transform
  of the raw obstacles: after a map change the ridge is recomputed and every
  tile whose ridge ∩ free changed is resampled). A tile with free cells but no
  ridge cell falls back to its free cells;
* ``beacon_biased``: free cells, drawn with weight ½ + ½ c / c̄ (c = beacons
  seen from the cell's block, c̄ its mean over the free cells), which is the
  same distribution as "half uniform, half ∝ coverage". Weights depend on the
  beacons and on c̄ over the whole map, so updates of a roadmap built with
  this sampler are full rebuilds.

Node count per tile: ``n_t = floor(d · a_t + u_t)`` where ``a_t`` is the free
area of the tile (m², free cells of the inflated grid × resolution²; weighted
by the cell weights for ``beacon_biased``), ``u_t`` the first draw of the
tile's generator (randomised rounding: E[n_t] = d · a_t) and ``d`` the node
density (nodes per m² of free area). On the first build ``d`` is derived from
``samples``: samples / free area, moved just as far as needed for Σ n_t to
equal ``samples`` exactly (:func:`calibrate_density`; with many tiles the
shift is small, with very few nodes it can be large). The density is then kept fixed across incremental updates, so a map
that gains free area gains nodes and vice versa; pass it to
:func:`sample_tiles` (``density=``) to reproduce an updated roadmap by a full
build.

Within a tile, ``n_t`` candidate cells are drawn with replacement and the node
is jittered inside its cell (± 0.45 cells, ± 0.2 on the medial axis); nodes
are ordered by tile, then by draw. Every node satisfies :meth:`PlanningWorld.is_free`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
from scipy import ndimage

from brm_ros.planning.world.planning_world import PlanningWorld

SAMPLERS = ("uniform", "medial_axis", "beacon_biased")

#: Default tile side (m).
DEFAULT_TILE_SIZE = 5.0
#: Jitter (cells, either side of the cell centre) of each sampler.
JITTER = {"uniform": 0.45, "medial_axis": 0.2, "beacon_biased": 0.45}


# --- tiles ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class TileGrid:
    """Square tiles of ``cells`` × ``cells`` grid cells over an (H, W) grid."""

    cells: int
    height: int
    width: int

    @property
    def rows(self) -> int:
        return -(-self.height // self.cells)

    @property
    def cols(self) -> int:
        return -(-self.width // self.cells)

    @property
    def count(self) -> int:
        return self.rows * self.cols

    def window(self, tile: int) -> tuple[slice, slice]:
        """Row and column slices of tile ``tile`` in the grid."""
        r, c = divmod(int(tile), self.cols)
        return (slice(r * self.cells, min((r + 1) * self.cells, self.height)),
                slice(c * self.cells, min((c + 1) * self.cells, self.width)))

    def per_tile(self, values: np.ndarray, reduce=np.add) -> np.ndarray:
        """Reduce an (H, W) array over each tile (``np.add`` sums, ``np.logical_or`` any). Shape (count,)."""
        padded_h, padded_w = self.rows * self.cells, self.cols * self.cells
        fill = False if values.dtype == bool else 0
        padded = np.full((padded_h, padded_w), fill, dtype=values.dtype)
        padded[:self.height, :self.width] = values
        blocks = padded.reshape(self.rows, self.cells, self.cols, self.cells)
        return reduce.reduce(reduce.reduce(blocks, axis=3), axis=1).reshape(-1)


def tile_grid(world: PlanningWorld, tile_size: float) -> TileGrid:
    """Tiles of ``tile_size`` metres (rounded to whole cells, at least one) over the world's grid."""
    cells = max(1, int(round(float(tile_size) / world.occupancy_map.resolution)))
    return TileGrid(cells, world.occupancy_map.height, world.occupancy_map.width)


def tile_offsets(seed: int, count: int) -> np.ndarray:
    """u_t, the first draw of every tile's generator (randomised rounding of the counts). Shape (count,)."""
    return np.array([np.random.default_rng((int(seed), t)).random() for t in range(count)])


# --- candidate cells -------------------------------------------------------------------------

def medial_axis_mask(world: PlanningWorld, band_rows: int = 512) -> np.ndarray:
    """(H, W) bool: free cells on the ridge of the obstacle distance map (see :func:`medial_axis_cells`).

    Computed in bands of ``band_rows`` rows (each with its neighbour rows), so
    the temporaries are a band's, not the grid's; every cell compares the same
    values as on the whole grid, so the mask is the same.
    """
    source = world.distance_squared if world.obstacles.any() else ndimage.distance_transform_edt(~world.obstacles)
    root = world.obstacles.any()                 # the world keeps squared distances: the root, band by band
    height = source.shape[0]
    ridge = np.zeros(source.shape, dtype=bool)
    for r0 in range(0, height, max(int(band_rows), 1)):
        r1 = min(r0 + max(int(band_rows), 1), height)
        block = source[max(r0 - 1, 0):min(r1 + 1, height)]
        block = np.sqrt(block, dtype=float) if root else block
        padded = np.pad(block, ((int(r0 == 0), int(r1 == height)), (1, 1)), mode="constant", constant_values=0.0)
        core = padded[1:-1, 1:-1]
        band = np.zeros(core.shape, dtype=bool)
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            before = padded[1 - dr:padded.shape[0] - 1 - dr, 1 - dc:padded.shape[1] - 1 - dc]
            after = padded[1 + dr:padded.shape[0] - 1 + dr, 1 + dc:padded.shape[1] - 1 + dc]
            band |= (core >= before) & (core >= after) & ((core > before) | (core > after))
        ridge[r0:r1] = band & ~world.inflated[r0:r1]
    return ridge


def medial_axis_cells(world: PlanningWorld) -> np.ndarray:
    """(K, 2) (row, col) of free cells on the ridge of the obstacle distance map.

    A cell is on the ridge when its distance to the nearest obstacle is not
    smaller than both neighbours' along at least one of the four directions
    (horizontal, vertical, two diagonals) and strictly larger than one of them
    — a discrete medial axis, one to two cells wide.
    """
    return np.argwhere(medial_axis_mask(world))


def beacon_coverage(world: PlanningWorld, cells: np.ndarray, stride: int = 8) -> np.ndarray:
    """Number of beacons visible from each cell, evaluated on a coarse lattice.

    Parameters
    ----------
    world : PlanningWorld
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


@dataclass(frozen=True)
class Candidates:
    """Where a sampler may put nodes: per-cell mask (and weights), and the free area behind the counts.

    Attributes
    ----------
    mask : ndarray, shape (H, W), bool
        Candidate cells, after the per-tile fallback to free cells.
    weights : ndarray, shape (H, W), float, or None
        Draw weights (``beacon_biased``); None means uniform over the candidates.
    area : ndarray, shape (tiles,)
        Free area per tile (m²), weighted for ``beacon_biased``: a_t of the counts.
    """

    mask: np.ndarray
    weights: Optional[np.ndarray]
    area: np.ndarray


def candidates(world: PlanningWorld, sampler: str, tiles: TileGrid) -> Candidates:
    """Candidate cells, weights and free area per tile of ``sampler`` on ``world``."""
    if sampler not in SAMPLERS:
        raise ValueError(f"sampler: unknown sampler {sampler!r} (choose from {', '.join(SAMPLERS)})")
    free = ~world.inflated
    cell_area = world.occupancy_map.resolution ** 2
    weights = None
    if sampler == "medial_axis":
        mask = medial_axis_mask(world)
        # Tiles with free cells but no ridge cell sample their free cells.
        bare = tiles.per_tile(free, np.logical_or) & ~tiles.per_tile(mask, np.logical_or)
        for t in np.flatnonzero(bare):                  # tile by tile: no (H, W) tile-index grid
            rows, cols = tiles.window(t)
            mask[rows, cols] |= free[rows, cols]
        area = tiles.per_tile(free) * cell_area          # counts (int64) summed from the bool grid
    elif sampler == "beacon_biased":
        mask = free
        cells = np.argwhere(free)
        coverage = beacon_coverage(world, cells)
        weights = np.zeros(free.shape)
        if coverage.sum() > 0:
            weights[free] = 0.5 + 0.5 * coverage / coverage.mean()
        else:
            weights[free] = 1.0
        area = tiles.per_tile(weights) * cell_area
    else:
        mask = free
        area = tiles.per_tile(free) * cell_area
    return Candidates(mask, weights, area)


# --- counts ----------------------------------------------------------------------------------

def tile_counts(density: float, area: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """n_t = floor(d · a_t + u_t) (0 for tiles without free area). Shape (tiles,), int64."""
    counts = np.floor(density * area + offsets).astype(np.int64)
    counts[area <= 0] = 0
    return counts


def nominal_counts(density: float, cand: Candidates, tiles: TileGrid, offsets: np.ndarray) -> np.ndarray:
    """n_t of every tile for these candidates (0 where a tile has no candidate cell). Shape (tiles,)."""
    counts = tile_counts(density, cand.area, offsets)
    counts[~tiles.per_tile(cand.mask, np.logical_or)] = 0
    return counts


def calibrate_density(samples: int, area: np.ndarray, offsets: np.ndarray) -> float:
    """A density d with Σ floor(d · a_t + u_t) = ``samples``, as close to samples / Σ a_t as possible.

    The total is a step function of d that rises by one at every jump point
    (m - u_t) / a_t; the densities giving exactly ``samples`` nodes form the
    interval between the ``samples``-th and the next jump point. d is
    samples / Σ a_t clamped to the middle half of that interval (so it stays
    clear of the jumps). If several jump points coincide (a total of exactly
    ``samples`` is impossible), the smallest d reaching at least ``samples``
    is returned.
    """
    total_area = float(area.sum())
    if total_area <= 0 or samples <= 0:
        return 0.0
    positive = area > 0
    a, u = area[positive], offsets[positive]
    guess = samples / total_area
    scale = 2.0
    while True:
        top = np.floor(scale * guess * a + u).astype(np.int64) + 1
        if top.sum() > samples + 1:
            break
        scale *= 2.0
    tile = np.repeat(np.arange(len(a)), top)
    m = np.arange(len(tile)) - np.repeat(np.cumsum(top) - top, top) + 1
    jumps = np.sort((m - u[tile]) / a[tile])
    low, high = jumps[samples - 1], jumps[samples]
    quarter = 0.25 * (high - low)
    density = min(max(guess, low + quarter), high - quarter)
    if int(tile_counts(density, area, offsets).sum()) == samples:
        return float(density)
    # Coincident jumps or rounding at a jump: bisect for the smallest d reaching ``samples``.
    lo, hi = 0.0, float(high) * (1 + 1e-9) + 1e-300
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if int(tile_counts(mid, area, offsets).sum()) >= samples:
            hi = mid
        else:
            lo = mid
    return float(hi)


# --- drawing ---------------------------------------------------------------------------------

def _local_to_world(world: PlanningWorld, local_uv: np.ndarray) -> np.ndarray:
    """Grid-local (u, v) in cells → world (x, y)."""
    ox, oy, yaw = world.occupancy_map.origin
    res = world.occupancy_map.resolution
    c, s = np.cos(yaw), np.sin(yaw)
    lx, ly = local_uv[:, 0] * res, local_uv[:, 1] * res
    return np.column_stack([ox + c * lx - s * ly, oy + s * lx + c * ly])


def draw_tiles(world: PlanningWorld, tiles: TileGrid, which: np.ndarray, counts: np.ndarray,
               cand: Candidates, seed: int, sampler: str) -> list[np.ndarray]:
    """Nodes of the tiles ``which`` (each (n_t, 2)), from each tile's own generator.

    The generator of tile t is ``default_rng((seed, t))``; its first draw is u_t
    (the count's rounding offset), then cells and jitter are drawn. A jittered
    position that :meth:`PlanningWorld.is_free` rejects (it cannot happen for a point
    strictly inside a free cell, but rounding is not assumed away) is redrawn
    from the same generator.
    """
    jitter = JITTER[sampler]
    rngs, cells, probabilities, draws = [], [], [], []
    for t in which:
        t = int(t)
        rng = np.random.default_rng((int(seed), t))
        rng.random()  # u_t
        rows, cols = tiles.window(t)
        local = np.argwhere(cand.mask[rows, cols])
        tile_cells = local + (rows.start, cols.start)
        p = None
        if cand.weights is not None and len(tile_cells):
            w = cand.weights[tile_cells[:, 0], tile_cells[:, 1]]
            p = w / w.sum() if w.sum() > 0 else None
        rngs.append(rng)
        cells.append(tile_cells)
        probabilities.append(p)
        draws.append(_draw_positions(world, tile_cells, p, int(counts[t]), rng, jitter))
    # One free-space test for all tiles; redraw per tile only where something failed.
    sizes = np.array([len(d) for d in draws])
    if sizes.sum():
        ok = world.is_free(np.concatenate(draws))
        ok_parts = np.split(ok, np.cumsum(sizes)[:-1])
    else:
        ok_parts = [np.ones(0, bool) for _ in draws]
    out = []
    for i, t in enumerate(which):
        xy, ok = draws[i], ok_parts[i]
        if ok.all():
            out.append(xy)
            continue
        accepted, have, want = [xy[ok]], int(ok.sum()), int(counts[int(t)])
        for _ in range(20):
            extra = _draw_positions(world, cells[i], probabilities[i], want - have, rngs[i], jitter)
            extra = extra[world.is_free(extra)] if len(extra) else extra
            accepted.append(extra)
            have += len(extra)
            if have >= want:
                break
        out.append(np.concatenate(accepted)[:want])
    return out


def _draw_positions(world: PlanningWorld, cells: np.ndarray, p: Optional[np.ndarray], count: int,
                    rng: np.random.Generator, jitter: float) -> np.ndarray:
    """``count`` cells of ``cells`` (with replacement, weighted by ``p``) jittered inside the cell."""
    if count <= 0 or len(cells) == 0:
        return np.empty((0, 2))
    if p is None:
        picked = cells[rng.integers(len(cells), size=count)]
    else:
        picked = cells[rng.choice(len(cells), size=count, p=p)]
    local = picked[:, ::-1] + 0.5 + rng.uniform(-jitter, jitter, size=picked.shape)
    return _local_to_world(world, local)


@dataclass(frozen=True)
class TileSampling:
    """How a roadmap's nodes were sampled: what an incremental update needs to resample locally.

    Attributes
    ----------
    sampler : str
    seed : int
    tiles : TileGrid
    density : float
        Nodes per m² of free area (kept fixed across updates).
    offsets : ndarray, shape (tiles,)
        u_t of every tile.
    counts : ndarray of int, shape (tiles,)
        Nominal nodes per tile, n_t (0 for tiles without candidate cells).
    tile_start : ndarray of int, shape (tiles + 1,)
        Node indices of tile t are ``tile_start[t]:tile_start[t + 1]`` (fewer
        than n_t only if free-space rejection kept failing).
    candidates : Candidates
        Candidate cells, weights and areas the nodes were drawn from.
    """

    sampler: str
    seed: int
    tiles: TileGrid
    density: float
    offsets: np.ndarray
    counts: np.ndarray
    tile_start: np.ndarray
    candidates: Candidates


def sample_tiles(world: PlanningWorld, samples: int, sampler: str, seed: int, tile_size: float = DEFAULT_TILE_SIZE,
                 density: Optional[float] = None) -> tuple[np.ndarray, TileSampling]:
    """Nodes of every tile (see the module docstring) and the sampling record.

    Parameters
    ----------
    world : PlanningWorld
    samples : int
        Total node count wanted when ``density`` is not given (then met exactly,
        unless the map has no free cell).
    sampler : str
    seed : int
    tile_size : float
        Tile side (m).
    density : float, optional
        Nodes per m² of free area (that of an earlier build, to reproduce an
        incrementally updated roadmap).

    Returns
    -------
    nodes : ndarray, shape (N, 2)
    sampling : TileSampling
    """
    tiles = tile_grid(world, tile_size)
    cand = candidates(world, sampler, tiles)
    offsets = tile_offsets(seed, tiles.count)
    if density is None:
        density = calibrate_density(int(samples), cand.area, offsets)
    counts = nominal_counts(float(density), cand, tiles, offsets)
    which = np.flatnonzero(counts)
    parts = draw_tiles(world, tiles, which, counts, cand, seed, sampler)
    drawn = np.zeros(tiles.count, dtype=np.int64)
    drawn[which] = [len(p) for p in parts]
    nodes = np.concatenate(parts) if parts else np.empty((0, 2))
    tile_start = np.concatenate([[0], np.cumsum(drawn)]).astype(np.int64)
    return nodes, TileSampling(sampler, int(seed), tiles, float(density), offsets, counts, tile_start, cand)
