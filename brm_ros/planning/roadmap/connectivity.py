"""A roadmap as connected as the free space: regions, components, and the bridges that join them.

Random sampling can leave a roadmap in pieces where the free space is one piece
(a doorway or an aisle end without a node on each side, a narrow passage the
k nearest neighbours do not span). A grid planner never answers "no path" for a
goal the map connects to the start; this module gives the roadmap the same
property.

Free-space regions
    The connected components of the free cells of the inflated grid, 4-connected
    (:meth:`PlanningWorld.free_regions`). Two cells that share an edge are joined by the
    straight segment between their centres, which touches only those two cells
    (:mod:`.collision`'s supercover), so every region is connected by
    collision-free straight motions; two cells that share only a corner are not
    (the diagonal through the corner touches the two other cells as well).

Joining components (:func:`join_paths`)
    While a region holds nodes of several roadmap components, the smallest
    component is joined to the geodesically nearest node of another one: a
    grid search (4-connected cells of the region, from the cells of all its
    nodes at once, in a window that grows only as far as needed) gives a
    collision-free polyline of cell centres between them. Each polyline is shortened to few waypoints (:func:`shortcut`:
    the farthest point visible by a free straight segment, no hop longer than
    ``max_hop``), whose interior points become *bridge nodes*
    (:func:`bridge_extension`, added by
    :func:`brm_ros.planning.roadmap.belief_roadmap.extend_roadmap`), connected along the polyline and to their k nearest
    connectable nodes, with a transfer per edge like every roadmap edge.

The join is a deterministic function of the sampled roadmap and the world, so
an incrementally updated roadmap (bridges removed, the sampled roadmap
updated, joined again) equals a full build bit for bit.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import breadth_first_order, connected_components

from brm_ros.planning import jit
from brm_ros.planning.world.planning_world import PlanningWorld

def roadmap_components(node_count: int, source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Component of every node of a graph with the given (directed, symmetric) edges. Shape (N,), int."""
    if node_count == 0:
        return np.empty(0, np.int64)
    graph = sparse.csr_matrix((np.ones(len(source), np.int8), (source, target)), shape=(node_count, node_count))
    return connected_components(graph, directed=False)[1].astype(np.int64)


def _grid_graph(cells_mask: np.ndarray, sources: np.ndarray) -> tuple[np.ndarray, sparse.csr_matrix]:
    """Index of each masked cell (-1 elsewhere, (h, w)) and the directed 4-neighbour graph of the masked cells
    (both directions of every pair), with one more vertex, the last, that has an edge to each ``sources`` cell
    (flat indices into the mask)."""
    height, width = cells_mask.shape
    index = np.full((height + 2, width + 2), -1, np.int64)        # padded: every cell has four neighbours
    flat = np.flatnonzero(cells_mask.ravel())
    count = len(flat)
    rows, cols = np.divmod(flat, width)
    rows, cols = rows + 1, cols + 1
    index[rows, cols] = np.arange(count)
    # Neighbours in increasing index order (up, left, right, down): the CSR rows come out sorted.
    neighbours = np.stack([index[rows - 1, cols], index[rows, cols - 1], index[rows, cols + 1],
                           index[rows + 1, cols]], axis=1)
    valid = neighbours >= 0
    source_rows, source_cols = np.divmod(np.asarray(sources, np.int64), width)
    virtual_targets = np.unique(index[source_rows + 1, source_cols + 1])
    indptr = np.concatenate([[0], np.cumsum(valid.sum(axis=1)), [0]])
    indptr[-1] = indptr[-2] + len(virtual_targets)
    indices = np.concatenate([neighbours[valid], virtual_targets])
    graph = sparse.csr_matrix((np.ones(len(indices), np.int8), indices, indptr), shape=(count + 1, count + 1))
    return index[1:-1, 1:-1], graph


def nearest_by_grid(region_mask: np.ndarray, sources: np.ndarray, targets: np.ndarray,
                    reach: int = 64, *, compiled: bool | None = None) -> tuple[np.ndarray, int] | None:
    """The shortest 4-connected cell path from any source cell to the nearest target cell.

    A breadth-first search from all sources at once, in increasing cell
    order, visiting neighbours up, left, right, down; the first target
    reached wins. Where numba is available (``compiled`` None) it runs as a
    compiled loop on the whole grid that stops at that target; otherwise (or
    ``compiled=False``) by scipy, as follows, with the same traversal order
    and so the same answer. A breadth-first search from all sources at once (a virtual vertex joined
    to each) runs in a window around the sources grown by ``reach`` cells; if
    the nearest target found lies more than ``reach`` steps away, the window
    doubles. A path of at most ``reach`` steps cannot leave the window, so the
    answer is the one a search of the whole grid gives, at the cost of the
    area around the sources.

    Parameters
    ----------
    region_mask : ndarray, shape (H, W), bool
        Cells the path may use.
    sources, targets : ndarray of int, shape (S, 2), (T, 2)
        (row, col) cells, in ``region_mask``.
    reach : int
        First window margin (cells).

    Returns
    -------
    (path, target) or None
        ``path`` (L, 2) cells from a source to the target, and the index of
        that target in ``targets`` (the nearest; ties: the first reached in
        breadth-first order); None when no target is connected to the sources.
    """
    height, width = region_mask.shape
    if compiled is None:
        compiled = jit.available()
    if compiled:
        return _nearest_compiled(region_mask, sources, targets)
    low, high = sources.min(axis=0), sources.max(axis=0)
    reach = max(int(reach), 1)
    while True:
        r0, c0 = max(int(low[0]) - reach, 0), max(int(low[1]) - reach, 0)
        r1, c1 = min(int(high[0]) + reach + 1, height), min(int(high[1]) + reach + 1, width)
        whole = (r0, c0, r1, c1) == (0, 0, height, width)
        window = region_mask[r0:r1, c0:c1]
        local_sources = np.ravel_multi_index((sources[:, 0] - r0, sources[:, 1] - c0), window.shape)
        index, graph = _grid_graph(window, local_sources)
        virtual = graph.shape[0] - 1
        order, predecessors = breadth_first_order(graph, virtual, directed=True, return_predecessors=True)
        inside = (targets[:, 0] >= r0) & (targets[:, 0] < r1) & (targets[:, 1] >= c0) & (targets[:, 1] < c1)
        candidates = np.flatnonzero(inside)
        if candidates.size:
            ids = index[targets[candidates, 0] - r0, targets[candidates, 1] - c0]
            rank = np.full(graph.shape[0], np.iinfo(np.int64).max)
            rank[order] = np.arange(len(order))
            reached = rank[ids] < len(order)
            if reached.any():
                first = np.flatnonzero(reached)[np.argmin(rank[ids[reached]])]
                path = _backtrack(predecessors, int(ids[first]), virtual)[::-1]
                if whole or len(path) - 1 <= reach:
                    flat_cells = np.flatnonzero(index.ravel() >= 0)
                    local = np.column_stack(np.unravel_index(flat_cells[path], index.shape))
                    return local + (r0, c0), int(candidates[first])
        if whole:
            return None
        reach *= 2


def _nearest_compiled(region_mask: np.ndarray, sources: np.ndarray,
                      targets: np.ndarray) -> tuple[np.ndarray, int] | None:
    """:func:`nearest_by_grid` by the compiled breadth-first search."""
    height, width = region_mask.shape
    source_flat = np.unique(np.ravel_multi_index((sources[:, 0], sources[:, 1]), (height, width)))
    target_flat = np.ravel_multi_index((targets[:, 0], targets[:, 1]), (height, width))
    is_target = np.zeros(height * width, bool)
    is_target[target_flat] = True
    # int32 cells where they fit: the search touches up to 2 × 4 B per cell reached instead of 2 × 8 B.
    predecessors = np.empty(height * width, np.int32 if height * width < 2 ** 31 else np.int64)
    found = _bfs_first_target(np.ascontiguousarray(region_mask).ravel(), width, source_flat, is_target,
                              predecessors)
    if found < 0:
        return None
    path = [found]
    while predecessors[path[-1]] >= 0:
        path.append(int(predecessors[path[-1]]))
    cells = np.column_stack(np.unravel_index(np.asarray(path[::-1], np.int64), (height, width)))
    first = np.flatnonzero(target_flat == found)[0]
    return cells, int(first)


def _bfs_first_target_python(mask: np.ndarray, width: int, sources: np.ndarray, is_target: np.ndarray,
                             predecessors: np.ndarray) -> int:
    """Breadth-first search over the flat ``mask`` from ``sources``: the first target cell, or -1.

    ``predecessors`` (filled here) gives each reached cell's predecessor, -1 at the sources.
    """
    count = mask.shape[0]
    seen = np.zeros(count, np.bool_)
    queue = np.empty(count, predecessors.dtype)
    head = 0
    tail = 0
    for s in sources:
        seen[s] = True
        predecessors[s] = -1
        queue[tail] = s
        tail += 1
    while head < tail:
        cell = queue[head]
        head += 1
        if is_target[cell]:
            return cell
        column = cell % width
        for step in range(4):
            if step == 0:
                n = cell - width
                ok = n >= 0
            elif step == 1:
                n = cell - 1
                ok = column > 0
            elif step == 2:
                n = cell + 1
                ok = column < width - 1
            else:
                n = cell + width
                ok = n < count
            if ok and mask[n] and not seen[n]:
                seen[n] = True
                predecessors[n] = cell
                queue[tail] = n
                tail += 1
    return -1


_bfs_first_target = jit.njit(_bfs_first_target_python) if jit.available() else _bfs_first_target_python


def _backtrack(predecessors: np.ndarray, cell: int, virtual: int) -> list[int]:
    """Cells from ``cell`` back to its search source (inclusive; the virtual vertex excluded), in that order."""
    path = [int(cell)]
    while predecessors[path[-1]] != virtual:
        path.append(int(predecessors[path[-1]]))
    return path


@dataclass(frozen=True)
class Bridge:
    """A collision-free polyline to add to a roadmap.

    Attributes
    ----------
    points : ndarray, shape (P, 2)
        World points, first and last possibly existing nodes.
    first_node, last_node : int
        Roadmap node at each end, or -1 where the end is not a node (a query end).
    """

    points: np.ndarray
    first_node: int
    last_node: int


def join_paths(world: PlanningWorld, nodes: np.ndarray, components: np.ndarray) -> list[Bridge]:
    """Grid polylines that join every two roadmap components sharing a free-space region.

    While a region holds nodes of several components, the one with the fewest
    nodes (ties: the lowest component id) is joined to the geodesically
    nearest node of another component (:func:`nearest_by_grid` from all its
    node cells at once); the two then count as one.

    Parameters
    ----------
    world : PlanningWorld
    nodes : ndarray, shape (N, 2)
        Node positions (each on a free cell).
    components : ndarray of int, shape (N,)
        Roadmap component of every node.

    Returns
    -------
    list of Bridge
        Raw grid polylines (node, cell centres..., node); empty when every
        region's nodes are in one component already.
    """
    if len(nodes) < 2:
        return []
    labels = world.free_regions()[0]
    rc = world.occupancy_map.world_to_cell(nodes)
    region = labels[rc[:, 0], rc[:, 1]]
    component = np.asarray(components, np.int64).copy()
    bridges: list[Bridge] = []
    for r in np.unique(region):
        mine = np.flatnonzero(region == r)
        if r == 0 or np.unique(component[mine]).size < 2:
            continue
        mask = labels == r
        while True:
            ids, sizes = np.unique(component[mine], return_counts=True)
            if ids.size < 2:
                break
            smallest = ids[np.lexsort((ids, sizes))[0]]
            inside = mine[component[mine] == smallest]
            outside = mine[component[mine] != smallest]
            found = nearest_by_grid(mask, rc[inside], rc[outside])
            if found is None:           # cannot happen within one region; kept safe
                break
            path, target = found
            node_b = int(outside[target])
            # The path starts in a cell of one of the component's nodes: the lowest such node.
            start_cell = path[0]
            here = inside[np.all(rc[inside] == start_cell, axis=1)]
            node_a = int(here.min())
            points = np.concatenate([nodes[node_a][None], world.occupancy_map.cell_to_world(path),
                                     nodes[node_b][None]])
            bridges.append(Bridge(points, node_a, node_b))
            component[component == component[node_b]] = smallest
    return bridges


def path_to_nearest_node(world: PlanningWorld, xy: np.ndarray, nodes: np.ndarray) -> Bridge | None:
    """A grid polyline from ``xy`` to the geodesically nearest node in its free-space region.

    Returns
    -------
    Bridge or None
        Points from ``xy`` (first, ``first_node`` -1) to the node (last); None
        when the region holds no node.
    """
    labels = world.free_regions()[0]
    here = world.occupancy_map.world_to_cell(np.reshape(xy, (1, 2)))
    region = labels[here[0, 0], here[0, 1]]
    if region == 0 or not len(nodes):
        return None
    rc = world.occupancy_map.world_to_cell(nodes)
    mine = np.flatnonzero(labels[rc[:, 0], rc[:, 1]] == region)
    if not mine.size:
        return None
    path, target = nearest_by_grid(labels == region, here, rc[mine])
    best = int(mine[target])
    points = np.concatenate([np.reshape(xy, (1, 2)), world.occupancy_map.cell_to_world(path), nodes[best][None]])
    return Bridge(points, -1, best)


def path_between(world: PlanningWorld, a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """A grid polyline from point ``a`` to point ``b`` (shape (P, 2)), None in different regions."""
    labels = world.free_regions()[0]
    cells = world.occupancy_map.world_to_cell(np.stack([a, b]))
    region = labels[cells[0, 0], cells[0, 1]]
    if region == 0 or labels[cells[1, 0], cells[1, 1]] != region:
        return None
    path, _ = nearest_by_grid(labels == region, cells[:1], cells[1:])
    return np.concatenate([np.reshape(a, (1, 2)), world.occupancy_map.cell_to_world(path), np.reshape(b, (1, 2))])


def shortcut(world: PlanningWorld, points: np.ndarray, max_hop: float) -> np.ndarray:
    """Few waypoints along a collision-free polyline: each the farthest point reachable by a free straight hop.

    Parameters
    ----------
    world : PlanningWorld
    points : ndarray, shape (P, 2)
        A polyline whose consecutive segments are free.
    max_hop : float
        Longest hop (m); a hop between two consecutive points is kept even if longer.

    Returns
    -------
    ndarray, shape (Q, 2)
        A sub-sequence of ``points`` with the same first and last point and
        free segments between consecutive points.
    """
    kept = [0]
    last = len(points) - 1
    while kept[-1] < last:
        i = kept[-1]
        ahead = np.arange(i + 1, last + 1)
        reach = np.linalg.norm(points[ahead] - points[i], axis=1) <= max_hop
        reach[0] = True
        ahead = ahead[reach]
        free = world.segments_free(np.broadcast_to(points[i], (len(ahead), 2)), points[ahead])
        free[0] = True                      # consecutive points: free by construction
        kept.append(int(ahead[np.flatnonzero(free)[-1]]))
    return points[kept]


def ensure_interior(points: np.ndarray) -> np.ndarray:
    """The polyline with at least one interior point (the midpoint of a single hop is added). Shape (Q, 2)."""
    if len(points) > 2:
        return points
    return np.stack([points[0], 0.5 * (points[0] + points[-1]), points[-1]])


@dataclass(frozen=True)
class Extension:
    """What :func:`add_bridges` appends to a roadmap.

    Attributes
    ----------
    nodes : ndarray, shape (M, 2)
        New nodes (indices N..N+M-1), bridge after bridge.
    pairs : ndarray of int, shape (P, 2)
        New undirected edges (i < j), each with at least one new node, all free.
    segments : tuple of int
        New nodes per bridge, in order.
    """

    nodes: np.ndarray
    pairs: np.ndarray
    segments: tuple = ()


def bridge_extension(world: PlanningWorld, nodes: np.ndarray, bridges: list[Bridge], k: int, max_hop: float,
                     query_ends: bool = False) -> Extension:
    """New nodes and edges that realise ``bridges`` on a roadmap with ``nodes``.

    Each bridge is shortened (:func:`shortcut`); its interior points become
    nodes, joined along the polyline and to their ``k`` nearest nodes (old or
    new) where the straight segment is free. A polyline end that is not a node
    (``first_node`` or ``last_node`` -1, a query end) is not connected: the
    query attaches it.
    """
    count = len(nodes)
    new_points: list[np.ndarray] = []
    chain: list[tuple[int, int]] = []
    for bridge in bridges:
        points = shortcut(world, bridge.points, max_hop)
        if query_ends:
            points = ensure_interior(points)
        interior = points[1:-1]
        first = count + sum(len(p) for p in new_points)
        ids = list(range(first, first + len(interior)))
        new_points.append(interior)
        chain_ids = [bridge.first_node] + ids + [bridge.last_node]
        chain.extend((a, b) for a, b in zip(chain_ids[:-1], chain_ids[1:]) if a >= 0 and b >= 0 and a != b)
    added = np.concatenate(new_points) if new_points else np.empty((0, 2))
    all_nodes = np.concatenate([nodes, added])
    pairs = [np.sort(np.asarray(chain, np.int64).reshape(-1, 2), axis=1)]
    if len(added):
        from scipy.spatial import cKDTree

        ask = min(k + 1, len(all_nodes))
        _, neighbours = cKDTree(all_nodes).query(added, k=ask)
        neighbours = np.asarray(neighbours).reshape(len(added), ask)
        near = np.column_stack([np.repeat(np.arange(count, len(all_nodes)), ask), neighbours.reshape(-1)])
        near = np.sort(near, axis=1)
        near = near[near[:, 0] != near[:, 1]]
        near = np.unique(near, axis=0)
        near = near[world.segments_free(all_nodes[near[:, 0]], all_nodes[near[:, 1]])] if len(near) else near
        pairs.append(near)
    pairs = np.unique(np.concatenate(pairs).reshape(-1, 2), axis=0) if sum(len(p) for p in pairs) else \
        np.empty((0, 2), np.int64)
    # Zero-length hops (two nodes on one point) have no heading: dropped.
    if len(pairs):
        pairs = pairs[np.any(all_nodes[pairs[:, 0]] != all_nodes[pairs[:, 1]], axis=1)]
    return Extension(added, pairs.astype(np.int64), tuple(len(p) for p in new_points))
