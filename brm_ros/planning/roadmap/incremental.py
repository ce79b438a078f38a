"""Incremental roadmap updates after a beacon or map change (issue #8, part 3).

:func:`update_beacons` and :func:`update_map` return a **new** roadmap equal to
what a full build would give on the changed world — same nodes, same edges in
the same order, bit-identical steps and transfers (``np.array_equal``) — while
recomputing only what the change can affect. The old roadmap is left intact
(readers holding it keep a consistent graph; the ROS node swaps the reference).
Unchanged arrays are shared between the two roadmaps, so treat both as
read-only.

"Full build" means ``build_roadmap(new_world, roadmap.params,
density=roadmap.density)``: the node density (nodes per m² of free area) of
the first build is kept across updates (:mod:`brm_ros.planning.roadmap.sampling`), so
after a map change the node count follows the free area instead of staying at
``params.samples``.

Beacon change (add, move, remove; a move is a removal plus an addition)
    Nodes and edges do not change. A step's readings change only if a
    changed beacon was visible from it before (its column says so) or is
    visible after: the latter is evaluated only on edges passing within
    ``max_range`` of the new position. Those steps get new visibility and
    information; only their edges get new transfers.

Map change (same size, resolution and origin)
    * Nodes: the tiles whose candidate cells or node count changed are
      resampled from their own generators; the other tiles keep their nodes
      bit for bit (and their relative order, so kept edges keep their
      orientation).
    * Edges: the k-nearest candidate pairs of the new nodes are diffed against
      the old ones. New pairs are collision-checked, discretised and get
      transfers; dropped pairs disappear; kept pairs are re-checked only if
      their segment touches changed cells of the inflated grid (a pair that
      becomes free is treated as new).
    * Readings along kept edges: line of sight to a beacon can only change if
      the sight line crosses a changed raw-obstacle cell. Such (step, beacon)
      pairs are found geometrically (the triangle spanned by the edge and the
      beacon, then each sight line, against boxes around the changed cells)
      and re-evaluated; steps whose visibility changed get new information,
      their edges new transfers.
    * A map of another size, resolution or origin is a full rebuild (with the
      density recomputed for the new map).

Why the result is bit-identical
    Every quantity of a full build is a function of its own inputs only, not
    of the batch it is computed in: sampling per tile; collision and line of
    sight per segment (the exact supercover test; sphere tracing only
    certifies segments that the exact test passes); step geometry per pair
    (a kept pair has the same end points in the same orientation, because
    kept nodes keep their relative order); information per step (the sum runs
    over the visible beacons in beacon order); transfers per edge
    (:func:`~brm_ros.planning.roadmap.edges.edge_transfers` pads with exact identity
    layers and keeps every batch large enough that the same inverse formula
    is always used). Whatever the update does not recompute has unchanged
    inputs; whatever it recomputes goes through the same functions. The
    geometric filters only decide what to *re-evaluate*; they are conservative
    (one cell of margin) and the re-evaluation itself is exact.

Bridge nodes (:mod:`brm_ros.planning.roadmap.connectivity`)
    A map update removes the bridge nodes and their edges, updates the sampled
    roadmap as above, and joins its components again (a change can split or
    join free-space regions); a full build joins the same sampled roadmap the
    same way, so the results agree. Beacons do not change connectivity: a
    beacon update keeps the bridges and treats their edges like any other.

Samplers: ``uniform`` and ``medial_axis`` update incrementally (the ridge is
a global distance transform, recomputed after a map change: every tile whose
ridge ∩ free changed is resampled). ``beacon_biased`` weighs cells by beacon
coverage normalised over the whole map, so any update of a roadmap built with
it is a full rebuild (``UpdateStats.full_rebuild``). A roadmap built from
given nodes (``build_roadmap(..., nodes=...)``) keeps those nodes.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from brm_ros.core.range_model import MIN_BEARING_DISTANCE
from brm_ros.planning.roadmap.edge_geometry import EdgeGeometry
from brm_ros.planning.roadmap.edges import _along
from brm_ros.planning.world.geometry2d import (box_box_distance, point_box_distance, point_segment_distance,
                                               segments_meet_boxes, segments_meet_boxes_pairwise, triangles_meet_box)
from brm_ros.planning.world.occupancy_map import OccupancyMap
from brm_ros.planning.roadmap.belief_roadmap import (BeliefRoadmap, build_roadmap, candidate_pairs, directed_order, edge_lengths, join_components,
                      without_bridges)
from brm_ros.planning.roadmap.sampling import TileGrid, TileSampling, candidates, draw_tiles, nominal_counts, tile_grid
from brm_ros.planning.world.planning_world import PlanningWorld

#: Margin (cells) around changed cells in the geometric filters.
MARGIN_CELLS = 1.0
#: Above this fraction of tiles resampled, :func:`update_map` rebuilds instead (same result).
REBUILD_ABOVE = 0.5


@dataclass(frozen=True)
class UpdateStats:
    """What an update recomputed.

    Attributes
    ----------
    kind : str
        ``beacons`` or ``map``.
    full_rebuild : bool
        The update fell back to a full build (``reason`` says why).
    reason : str
    beacons_changed : int
        Beacons removed plus beacons added (a move counts 2).
    cells_changed, inflated_cells_changed : int
        Changed cells of the raw and of the inflated obstacle grid.
    tiles_resampled, nodes_resampled, nodes_removed : int
        Tiles drawn again, nodes drawn in them, old nodes dropped with them.
    pairs_checked : int
        Collision checks run (new candidate pairs plus re-checks).
    edges_rechecked : int
        Kept pairs re-checked because their segment touches changed inflated cells.
    sight_lines_rechecked : int
        (step, beacon) visibilities re-evaluated.
    steps_updated : int
        Steps whose visibility and information were recomputed (kept edges).
    edges_added, edges_removed : int
        Directed edges.
    transfers_recomputed : int
    edge_count : int
        Directed edges of the new roadmap.
    seconds : float
    """

    kind: str
    full_rebuild: bool = False
    reason: str = ""
    beacons_changed: int = 0
    cells_changed: int = 0
    inflated_cells_changed: int = 0
    tiles_resampled: int = 0
    nodes_resampled: int = 0
    nodes_removed: int = 0
    pairs_checked: int = 0
    edges_rechecked: int = 0
    sight_lines_rechecked: int = 0
    steps_updated: int = 0
    edges_added: int = 0
    edges_removed: int = 0
    transfers_recomputed: int = 0
    edge_count: int = 0
    seconds: float = 0.0

    @property
    def transfer_fraction(self) -> float:
        """Transfers recomputed / edges of the new roadmap."""
        return self.transfers_recomputed / self.edge_count if self.edge_count else 0.0


# --- beacons ---------------------------------------------------------------------------------

def update_beacons(roadmap: BeliefRoadmap, new_beacons, beacon_ids=None) -> tuple[BeliefRoadmap, UpdateStats]:
    """The roadmap with the beacon set replaced by ``new_beacons``.

    Parameters
    ----------
    roadmap : BeliefRoadmap
    new_beacons : array_like, shape (B, 2)
        The complete new beacon set (m, map frame).
    beacon_ids : sequence of int, optional
        Their identifiers. Given: a beacon is unchanged when an old beacon has
        the same id and the same position. Omitted: the new world numbers the
        beacons 0..B-1 and a beacon is unchanged when an old beacon sits at
        exactly the same position.

    Returns
    -------
    BeliefRoadmap
        Equal to ``build_roadmap(roadmap.world.with_beacons(new_beacons,
        beacon_ids), roadmap.params, density=roadmap.density)``.
    UpdateStats
    """
    clock = time.perf_counter()
    old_world = roadmap.world
    world = old_world.with_beacons(new_beacons, beacon_ids)
    kept_old, kept_new = _match_beacons(old_world, world, by_id=beacon_ids is not None)
    removed = np.setdiff1d(np.arange(len(old_world.beacons)), kept_old)
    added = np.setdiff1d(np.arange(len(world.beacons)), kept_new)
    changed = len(removed) + len(added)
    if changed and roadmap.sampling is not None and roadmap.sampling.sampler == "beacon_biased":
        rebuilt = build_roadmap(world, roadmap.params, density=roadmap.density)
        return rebuilt, _rebuild_stats("beacons", rebuilt, clock, beacons_changed=changed,
                                       reason="beacon_biased sampler: node weights depend on the beacons")

    geometry = roadmap.geometry
    total = geometry.step_count
    affected = np.zeros(total, dtype=bool)
    rechecked = 0
    if changed and total:
        forward, reverse = _forward_and_reverse(roadmap)
        a, b = roadmap.nodes[roadmap.edge_source[forward]], roadmap.nodes[roadmap.edge_target[forward]]
        # A step's readings change iff a removed beacon was read there (old world) or an added one is (new
        # world): both evaluated only on the points of edges within max_range of the beacon.
        for seen_in, beacons in ((old_world, removed), (world, added)):
            if not len(beacons):
                continue
            reach = seen_in.range_model.max_range * (1 + 1e-9) + 1e-9
            near = point_segment_distance(seen_in.beacons[beacons], a, b) <= reach       # (P, A)
            pair, which = np.nonzero(near)
            if not len(pair):
                continue
            step, mirror = _pair_steps(geometry, forward[pair], reverse[pair])
            beacon = np.repeat(beacons[which], geometry.lengths[forward[pair]] + 1)
            seen = _pairwise_visible(seen_in, _pair_points(geometry, forward[pair]), seen_in.beacons[beacon])
            affected[step[seen]] = True
            affected[mirror[(mirror >= 0) & seen]] = True
            rechecked += len(step)
    if len(kept_old) > 1 and np.any(np.diff(kept_old) < 0):
        # Kept beacons changed order: information sums them in beacon order (any step reading two of them).
        affected[:] = True

    rows = np.flatnonzero(affected)
    edges = np.unique(np.searchsorted(geometry.offsets, rows, side="right") - 1)
    transfers = roadmap.transfers
    if len(edges):
        transfers = roadmap.transfers.copy()
        transfers[edges] = geometry.transfers(world, edges)
    seconds = time.perf_counter() - clock
    updated = BeliefRoadmap(world, roadmap.params, roadmap.nodes, roadmap.edge_source, roadmap.edge_target,
                            roadmap.edge_length, roadmap.out_start, transfers, geometry,
                            {"update": seconds}, roadmap._tree, sampling=roadmap.sampling,
                            bridge_nodes=roadmap.bridge_nodes)
    return updated, UpdateStats("beacons", beacons_changed=changed, sight_lines_rechecked=rechecked,
                                steps_updated=len(rows), transfers_recomputed=len(edges),
                                edge_count=updated.edge_count, seconds=seconds)


def _match_beacons(old: PlanningWorld, new: PlanningWorld, by_id: bool) -> tuple[np.ndarray, np.ndarray]:
    """Indices (old, new) of unchanged beacons, ``new`` ascending."""
    available: dict = {}
    for i, (beacon_id, xy) in enumerate(zip(old.beacon_ids, old.beacons)):
        key = (beacon_id if by_id else None, float(xy[0]), float(xy[1]))
        available.setdefault(key, []).append(i)
    kept_old, kept_new = [], []
    for j, (beacon_id, xy) in enumerate(zip(new.beacon_ids, new.beacons)):
        match = available.get((beacon_id if by_id else None, float(xy[0]), float(xy[1])))
        if match:
            kept_old.append(match.pop(0))
            kept_new.append(j)
    return np.array(kept_old, dtype=np.int64), np.array(kept_new, dtype=np.int64)


# --- map -------------------------------------------------------------------------------------

def update_map(roadmap: BeliefRoadmap, new_occupancy_map: OccupancyMap) -> tuple[BeliefRoadmap, UpdateStats]:
    """The roadmap on a changed occupancy grid.

    The bridge nodes that joined components (:mod:`.connectivity`) are
    removed first, the sampled roadmap is updated, and the components are
    joined again on the new map (a change can split or join regions), as a
    full build does.

    Parameters
    ----------
    roadmap : BeliefRoadmap
    new_occupancy_map : OccupancyMap
        Same size, resolution and origin for an incremental update; anything
        else is a full rebuild on the new map (density from its free area).

    Returns
    -------
    BeliefRoadmap
        Equal to ``build_roadmap(world, roadmap.params, density=roadmap.density)``
        (``nodes=roadmap.nodes`` for a roadmap built from given nodes), where
        ``world`` is ``roadmap.world`` on the new grid.
    UpdateStats
    """
    updated, stats = _update_sampled(without_bridges(roadmap), new_occupancy_map)
    if updated.params.join_components and updated.sampling is not None and not updated.bridge_nodes:
        updated = join_components(updated)
    return updated, stats


def _update_sampled(roadmap: BeliefRoadmap, new_occupancy_map: OccupancyMap) -> tuple[BeliefRoadmap, UpdateStats]:
    """:func:`update_map` of a roadmap without bridge nodes, before joining."""
    clock = time.perf_counter()
    old_world = roadmap.world
    old_map = old_world.occupancy_map
    params = roadmap.params
    sampling = roadmap.sampling
    same_geometry = (new_occupancy_map.data.shape == old_map.data.shape
                     and new_occupancy_map.resolution == old_map.resolution
                     and tuple(new_occupancy_map.origin) == tuple(old_map.origin))
    if not same_geometry:
        world = _world_on(old_world, new_occupancy_map)
        rebuilt = build_roadmap(world, params, nodes=None if sampling is not None else roadmap.nodes)
        return rebuilt, _rebuild_stats("map", rebuilt, clock,
                                       reason="map size, resolution or origin changed (density recomputed)")
    world = old_world.with_map(new_occupancy_map)
    changed_raw = old_world.obstacles != world.obstacles
    changed_inflated = old_world.inflated != world.inflated
    cells, inflated_cells = int(changed_raw.sum()), int(changed_inflated.sum())
    if cells == 0 and inflated_cells == 0:
        # Same obstacles (e.g. only occupancy values below the threshold changed): same graph.
        seconds = time.perf_counter() - clock
        same = BeliefRoadmap(world, params, roadmap.nodes, roadmap.edge_source, roadmap.edge_target,
                             roadmap.edge_length, roadmap.out_start, roadmap.transfers, roadmap.geometry,
                             {"update": seconds}, roadmap._tree, sampling=sampling)
        return same, UpdateStats("map", edge_count=same.edge_count, seconds=seconds)
    if sampling is not None and sampling.sampler == "beacon_biased" and (cells or inflated_cells):
        rebuilt = build_roadmap(world, params, density=roadmap.density)
        return rebuilt, _rebuild_stats("map", rebuilt, clock, cells_changed=cells,
                                       inflated_cells_changed=inflated_cells,
                                       reason="beacon_biased sampler: coverage weights are normalised map-wide")
    counters = dict(cells_changed=cells, inflated_cells_changed=inflated_cells)
    tiles = sampling.tiles if sampling is not None else tile_grid(world, params.tile_size)

    # 1. Nodes: resample the tiles whose candidates or counts changed.
    timing = {}
    phase = time.perf_counter()
    if sampling is None:
        nodes, old_to_new, new_sampling = roadmap.nodes, np.arange(roadmap.node_count), None
    else:
        cand = candidates(world, sampling.sampler, tiles)
        counts = nominal_counts(sampling.density, cand, tiles, sampling.offsets)
        resample = tiles.per_tile(cand.mask != sampling.candidates.mask, np.logical_or) | (counts != sampling.counts)
        if resample.mean() > REBUILD_ABOVE:
            rebuilt = build_roadmap(world, params, density=roadmap.density)
            return rebuilt, _rebuild_stats("map", rebuilt, clock, tiles_resampled=int(resample.sum()),
                                           reason=f"more than {REBUILD_ABOVE:.0%} of the tiles changed", **counters)
        nodes, old_to_new, new_sampling, drawn = _resample(roadmap, world, cand, counts, resample)
        counters.update(tiles_resampled=int(resample.sum()), nodes_resampled=drawn,
                        nodes_removed=int((old_to_new < 0).sum()))
    timing["sample"] = time.perf_counter() - phase

    # 2. Candidate pairs, diffed against the old ones; kept pairs re-checked only near changed cells.
    phase = time.perf_counter()
    diff = _diff_pairs(roadmap, world, nodes, old_to_new, changed_inflated, tiles)
    counters.update(pairs_checked=diff.checked, edges_rechecked=diff.rechecked)
    timing["connect"] = time.perf_counter() - phase

    # 3. Readings along reused edges whose sight lines cross changed raw cells.
    phase = time.perf_counter()
    reused = np.flatnonzero(diff.reuse)
    rows, sight = _sight_patches(
        roadmap, world, diff.old_forward[reused], diff.old_reverse[reused], diff.a_uv[reused], diff.b_uv[reused],
        *_change_boxes(changed_raw, tiles))
    counters.update(sight_lines_rechecked=sight, steps_updated=len(rows))

    # 4. The directed edges in full-build order: reused geometry and transfers, fresh ones, patched readings.
    source, target, geometry, transfers, added, kept, recomputed = _directed_edges(roadmap, world, nodes, diff, rows)
    timing["transfers"] = time.perf_counter() - phase
    out_start = np.searchsorted(source, np.arange(len(nodes) + 1)).astype(np.int64)
    seconds = time.perf_counter() - clock
    timing["update"] = seconds
    updated = BeliefRoadmap(world, params, nodes, source, target, edge_lengths(nodes, source, target), out_start,
                            transfers, geometry, timing, sampling=new_sampling)
    return updated, UpdateStats(
        "map", edges_added=added, edges_removed=roadmap.edge_count - kept, transfers_recomputed=recomputed,
        edge_count=updated.edge_count, seconds=seconds, **counters)


@dataclass(frozen=True)
class _PairDiff:
    """The new map's candidate pairs against the old roadmap's edges (:func:`_diff_pairs`).

    Attributes
    ----------
    pairs : ndarray of int, shape (P, 2)
        Candidate pairs in the new node numbering.
    free : ndarray of bool, shape (P,)
        The pair's segment is free on the new map.
    reuse : ndarray of bool, shape (P,)
        Free before and after, its segment untouched: the old steps and transfers serve.
    old_forward, old_reverse : ndarray of int, shape (P,)
        The old roadmap's two directed edges of a pair that was free (meaningless elsewhere).
    a_uv, b_uv : ndarray, shape (P, 2)
        The pair's end points in map cells.
    checked, rechecked : int
        Segments checked, of which pairs kept from the old roadmap.
    """

    pairs: np.ndarray
    free: np.ndarray
    reuse: np.ndarray
    old_forward: np.ndarray
    old_reverse: np.ndarray
    a_uv: np.ndarray
    b_uv: np.ndarray
    checked: int
    rechecked: int


def _diff_pairs(roadmap: BeliefRoadmap, world: PlanningWorld, nodes: np.ndarray, old_to_new: np.ndarray,
                changed_inflated: np.ndarray, tiles: TileGrid) -> _PairDiff:
    """Candidate pairs of ``nodes``, diffed against the old ones (old pairs in the new numbering)."""
    params = roadmap.params
    old_map = roadmap.world.occupancy_map
    n_new = len(nodes)
    pairs = candidate_pairs(nodes, int(params.k), float(params.connection_radius))
    keys = pairs[:, 0] * n_new + pairs[:, 1]
    old_candidates, _ = _renumbered_keys(candidate_pairs(roadmap.nodes, int(params.k),
                                                         float(params.connection_radius)), old_to_new, n_new)
    forward_old, reverse_old = _forward_and_reverse(roadmap)
    old_free = np.column_stack([roadmap.edge_source[forward_old], roadmap.edge_target[forward_old]])
    old_free_keys, mapped = _renumbered_keys(old_free, old_to_new, n_new)
    old_free_forward, old_free_reverse = forward_old[mapped], reverse_old[mapped]
    sort = np.argsort(old_free_keys, kind="stable")
    old_free_keys, old_free_forward, old_free_reverse = old_free_keys[sort], old_free_forward[sort], old_free_reverse[sort]
    was_candidate = np.isin(keys, old_candidates)
    if len(old_free_keys):
        position = np.minimum(np.searchsorted(old_free_keys, keys), len(old_free_keys) - 1)
        was_free = old_free_keys[position] == keys
        old_forward, old_reverse = old_free_forward[position], old_free_reverse[position]
    else:
        was_free = np.zeros(len(keys), bool)
        old_forward = old_reverse = np.full(len(keys), -1, np.int64)
    a_uv = old_map.world_to_local(nodes[pairs[:, 0]]) if len(pairs) else np.empty((0, 2))
    b_uv = old_map.world_to_local(nodes[pairs[:, 1]]) if len(pairs) else np.empty((0, 2))
    lo, hi = _change_boxes(changed_inflated, tiles)
    recheck = was_candidate & segments_meet_boxes(a_uv, b_uv, lo, hi)
    check = np.flatnonzero(~was_candidate | recheck)
    free = was_free.copy()
    if len(check):
        free[check] = world.segments_free(nodes[pairs[check, 0]], nodes[pairs[check, 1]])
    return _PairDiff(pairs, free, was_free & free, old_forward, old_reverse, a_uv, b_uv, len(check),
                     int(recheck.sum()))


def _directed_edges(roadmap: BeliefRoadmap, world: PlanningWorld, nodes: np.ndarray, diff: _PairDiff, rows: np.ndarray):
    """The free pairs as directed edges in full-build order, with their geometry and transfers.

    Reused edges keep their geometry and transfers, except the edges of
    ``rows`` (old steps whose readings changed), whose transfers are
    recomputed on the new world like those of the fresh edges. Returns
    (source, target, geometry, transfers, edges added, edges kept,
    transfers recomputed).
    """
    final = np.flatnonzero(diff.free)
    final_pairs = diff.pairs[final]
    order, source, target = directed_order(final_pairs)
    count = len(final_pairs)
    pair_of_edge, is_forward = order % max(count, 1), order < count
    reuse_pair = diff.reuse[final]
    old_forward_of_pair = np.full(count, -1, dtype=np.int64)
    old_reverse_of_pair = np.full(count, -1, dtype=np.int64)
    old_forward_of_pair[reuse_pair] = diff.old_forward[final[reuse_pair]]
    old_reverse_of_pair[reuse_pair] = diff.old_reverse[final[reuse_pair]]
    old_edge = np.where(is_forward, old_forward_of_pair[pair_of_edge], old_reverse_of_pair[pair_of_edge])
    from_new = old_edge < 0
    fresh_pairs = np.flatnonzero(~reuse_pair)
    rank = np.full(count, -1, dtype=np.int64)
    rank[fresh_pairs] = np.arange(len(fresh_pairs))
    fresh = EdgeGeometry.of_pairs(nodes[final_pairs[fresh_pairs, 0]], nodes[final_pairs[fresh_pairs, 1]],
                                  roadmap.params.step_length)
    fresh_edge = np.where(is_forward, rank[pair_of_edge], len(fresh_pairs) + rank[pair_of_edge])[from_new]
    old_count = roadmap.edge_count
    geometry = roadmap.geometry.concatenate(fresh.select(fresh_edge)).select(
        np.where(from_new, old_count + np.cumsum(from_new) - 1, old_edge))
    old_edge_to_new = np.full(old_count, -1, dtype=np.int64)
    old_edge_to_new[old_edge[~from_new]] = np.flatnonzero(~from_new)

    patched_edges = np.empty(0, dtype=np.int64)
    if len(rows):
        patched_edges = np.unique(old_edge_to_new[np.searchsorted(roadmap.geometry.offsets, rows, side="right") - 1])
    transfers = np.empty((len(source), 6, 6))
    kept = np.flatnonzero(~from_new)
    transfers[kept] = roadmap.transfers[old_edge[kept]]
    recompute = np.union1d(np.flatnonzero(from_new), patched_edges)
    if len(recompute):
        transfers[recompute] = geometry.transfers(world, recompute)
    return source, target, geometry, transfers, int(from_new.sum()), len(kept), len(recompute)


def _world_on(world: PlanningWorld, occupancy_map: OccupancyMap) -> PlanningWorld:
    """``world`` with another occupancy grid (all masks computed from scratch)."""
    return PlanningWorld(occupancy_map, world.beacons, noise=world.noise, range_model=world.range_model,
                 robot_radius=world.robot_radius, unknown_is_occupied=world.unknown_is_occupied,
                 occupied_min=world.occupied_min, beacon_ids=world.beacon_ids)


def _resample(roadmap: BeliefRoadmap, world: PlanningWorld, cand, counts: np.ndarray, resample: np.ndarray):
    """New nodes (kept tiles' nodes copied, ``resample`` tiles drawn again), old → new index (-1: dropped)."""
    sampling: TileSampling = roadmap.sampling
    tiles = sampling.tiles
    which = np.flatnonzero(resample & (counts > 0))
    parts = draw_tiles(world, tiles, which, counts, cand, sampling.seed, sampling.sampler)
    old_drawn = np.diff(sampling.tile_start)
    drawn = old_drawn.copy()
    drawn[resample] = 0
    drawn[which] = [len(p) for p in parts]
    tile_start = np.concatenate([[0], np.cumsum(drawn)]).astype(np.int64)
    keep = np.flatnonzero(~resample)
    old_index = _ranges(sampling.tile_start[keep], old_drawn[keep])
    new_index = _ranges(tile_start[keep], old_drawn[keep])
    nodes = np.empty((int(tile_start[-1]), 2))
    nodes[new_index] = roadmap.nodes[old_index]
    for t, part in zip(which, parts):
        nodes[tile_start[t]:tile_start[t] + len(part)] = part
    old_to_new = np.full(roadmap.node_count, -1, dtype=np.int64)
    old_to_new[old_index] = new_index
    new_sampling = TileSampling(sampling.sampler, sampling.seed, tiles, sampling.density, sampling.offsets,
                                counts, tile_start, cand)
    return nodes, old_to_new, new_sampling, int(sum(len(p) for p in parts))


def _renumbered_keys(pairs: np.ndarray, old_to_new: np.ndarray, n_new: int) -> tuple[np.ndarray, np.ndarray]:
    """Keys i·N + j of old pairs whose both nodes survive (new numbering), and which pairs those are."""
    if len(pairs) == 0:
        return np.empty(0, dtype=np.int64), np.zeros(0, bool)
    i, j = old_to_new[pairs[:, 0]], old_to_new[pairs[:, 1]]
    mapped = (i >= 0) & (j >= 0)
    return i[mapped] * n_new + j[mapped], mapped


def _sight_patches(roadmap: BeliefRoadmap, world: PlanningWorld, forward: np.ndarray, reverse: np.ndarray,
                   a_uv: np.ndarray, b_uv: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """Steps of reused edges whose beacon visibility changed, with their new visibility and information.

    Parameters
    ----------
    forward, reverse : ndarray of int, shape (P,)
        Old edge indices of both directions of each reused pair.
    a_uv, b_uv : ndarray, shape (P, 2)
        The pair's end points in grid cells.
    lo, hi : ndarray, shape (K, 2)
        Boxes (cells) around the changed raw-obstacle cells.

    Returns
    -------
    rows : ndarray of int
        Old step indices (both directions) whose visibility changed, ascending.
    rechecked : int
        (step, beacon) sight lines evaluated (on the old and on the new map).
    """
    geometry = roadmap.geometry
    B = len(world.beacons)
    empty = (np.empty(0, dtype=np.int64), 0)
    if B == 0 or len(lo) == 0 or len(forward) == 0 or not world.range_model.line_of_sight:
        return empty
    grid = world.occupancy_map
    beacon_uv = grid.world_to_local(world.beacons)
    reach = world.range_model.max_range / grid.resolution + MARGIN_CELLS
    found_pair, found_beacon, found_box = [], [], []
    for k in range(len(lo)):
        beacons = np.flatnonzero(point_box_distance(beacon_uv, lo[k], hi[k]) <= reach)
        if len(beacons) == 0:
            continue
        near = np.flatnonzero(box_box_distance(np.minimum(a_uv, b_uv), np.maximum(a_uv, b_uv), lo[k], hi[k]) <= reach)
        if len(near) == 0:
            continue
        pair = np.repeat(near, len(beacons))
        beacon = np.tile(beacons, len(near))
        hit = triangles_meet_box(a_uv[pair], b_uv[pair], beacon_uv[beacon], lo[k], hi[k])
        found_pair.append(pair[hit])
        found_beacon.append(beacon[hit])
        found_box.append(np.full(int(hit.sum()), k))
    if not found_pair or sum(len(p) for p in found_pair) == 0:
        return empty
    pair, beacon, box = (np.concatenate(x) for x in (found_pair, found_beacon, found_box))
    # Each sight line from a point of the pair (the step of one direction ending there, and the
    # step of the other direction ending at the same point, where there is one).
    step, mirror = _pair_steps(geometry, forward[pair], reverse[pair])
    points = _pair_points(geometry, forward[pair])
    repeat = geometry.lengths[forward[pair]] + 1
    beacon, box = np.repeat(beacon, repeat), np.repeat(box, repeat)
    meets = segments_meet_boxes_pairwise(grid.world_to_local(points), beacon_uv[beacon], lo[box], hi[box])
    step, mirror, beacon, points = step[meets], mirror[meets], beacon[meets], points[meets]
    if len(step) == 0:
        return empty
    unique = np.unique(step * B + beacon, return_index=True)[1]
    step, mirror, beacon, points = step[unique], mirror[unique], beacon[unique], points[unique]
    # The roadmap keeps no visibility: the old reading is evaluated on the old map.
    seen = _pairwise_visible(world, points, world.beacons[beacon])
    was_seen = _pairwise_visible(roadmap.world, points, roadmap.world.beacons[beacon])
    differs = seen != was_seen
    if not differs.any():
        return empty[:1] + (len(step),)
    mirror = mirror[differs]
    rows = np.unique(np.concatenate([step[differs], mirror[mirror >= 0]]))
    return rows, len(step)


# --- shared helpers --------------------------------------------------------------------------

def _rebuild_stats(kind: str, rebuilt: BeliefRoadmap, clock: float, reason: str, **counts) -> UpdateStats:
    return UpdateStats(kind, full_rebuild=True, reason=reason, transfers_recomputed=rebuilt.edge_count,
                       edge_count=rebuilt.edge_count, seconds=time.perf_counter() - clock, **counts)


def _forward_and_reverse(roadmap: BeliefRoadmap) -> tuple[np.ndarray, np.ndarray]:
    """Edges with source < target and the index of their reverse edge."""
    n = max(roadmap.node_count, 1)
    keys = roadmap.edge_source * n + roadmap.edge_target
    forward = np.flatnonzero(roadmap.edge_source < roadmap.edge_target)
    reverse = np.searchsorted(keys, roadmap.edge_target[forward] * n + roadmap.edge_source[forward])
    return forward, reverse


def _ranges(starts: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Concatenated ``arange(s, s + n)`` for each (s, n)."""
    lengths = np.asarray(lengths, dtype=np.int64)
    total = int(lengths.sum())
    if total == 0:
        return np.empty(0, dtype=np.int64)
    base = np.repeat(np.asarray(starts, dtype=np.int64) - (np.cumsum(lengths) - lengths), lengths)
    return base + np.arange(total)


def _pair_points(geometry: EdgeGeometry, forward: np.ndarray) -> np.ndarray:
    """Points k = 0..n of each pair (its forward edge given), pair after pair, as the steps reach them. Shape (T, 2).

    The same bits as the steps' ``states_after`` (:func:`~brm_ros.planning.edges.discretise_edge_pairs`
    computes every point from the pair's end points by the same formula).
    """
    n = geometry.lengths[forward]
    point = _ranges(np.zeros(len(n), dtype=np.int64), n + 1)
    owner = np.repeat(np.arange(len(forward)), n + 1)
    a, b = geometry.a[forward], geometry.b[forward]
    return _along(a[owner], b[owner], (b - a)[owner], point, n[owner])


def _pair_steps(steps: EdgeGeometry, forward: np.ndarray, reverse: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For every point k = 0..n of each pair, a step ending there and the other direction's one (or -1).

    The forward edge's step j ends at point j + 1 (j = 0..n-1), the reverse
    edge's step j at point n - 1 - j: point 0 is reached only by the reverse
    edge, point n only by the forward one.

    Returns
    -------
    step, mirror : ndarray of int, shape (sum(n + 1),)
        Pair after pair, points 0..n.
    """
    n = steps.lengths[forward]
    point = _ranges(np.zeros(len(n), dtype=np.int64), n + 1)              # 0..n per pair
    n_each = np.repeat(n, n + 1)
    f_first = np.repeat(steps.offsets[forward], n + 1)
    r_first = np.repeat(steps.offsets[reverse], n + 1)
    forward_step = np.where(point >= 1, f_first + point - 1, -1)
    reverse_step = np.where(point <= n_each - 1, r_first + n_each - 1 - point, -1)
    step = np.where(forward_step >= 0, forward_step, reverse_step)
    mirror = np.where(forward_step >= 0, reverse_step, -1)
    return step, mirror


def _pairwise_visible(world: PlanningWorld, points: np.ndarray, beacons: np.ndarray) -> np.ndarray:
    """(P,) bool: beacon p gives a reading at point p — :func:`visible_beacons` for one pair each."""
    model = world.range_model
    offset = points - beacons
    squared = offset[:, 0] ** 2 + offset[:, 1] ** 2
    seen = (squared <= model.max_range ** 2) & (squared > MIN_BEARING_DISTANCE ** 2)
    if model.line_of_sight and seen.any():
        index = np.flatnonzero(seen)
        seen[index] = world.line_of_sight(points[index], beacons[index])
    return seen


def _change_boxes(changed: np.ndarray, tiles: TileGrid) -> tuple[np.ndarray, np.ndarray]:
    """Boxes (u, v in cells, lower and upper corners) around the changed cells, one per tile, grown by the margin."""
    rc = np.argwhere(changed)
    if len(rc) == 0:
        return np.empty((0, 2)), np.empty((0, 2))
    tile = (rc[:, 0] // tiles.cells) * tiles.cols + rc[:, 1] // tiles.cells
    order = np.argsort(tile, kind="stable")
    rc, tile = rc[order], tile[order]
    starts = np.flatnonzero(np.concatenate([[True], tile[1:] != tile[:-1]]))
    rmin, rmax = np.minimum.reduceat(rc[:, 0], starts), np.maximum.reduceat(rc[:, 0], starts)
    cmin, cmax = np.minimum.reduceat(rc[:, 1], starts), np.maximum.reduceat(rc[:, 1], starts)
    lo = np.column_stack([cmin, rmin]).astype(float) - MARGIN_CELLS
    hi = np.column_stack([cmax + 1, rmax + 1]).astype(float) + MARGIN_CELLS
    return lo, hi
