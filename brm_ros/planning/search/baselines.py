"""The PRM baseline: the shortest path by length (Dijkstra), with and without the collision bound."""
from __future__ import annotations

import heapq

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from brm_ros.planning.errors import PlanningError, no_path
from brm_ros.planning.search.label_search import deadline_check
from brm_ros.planning.search.plan import follow_path
from brm_ros.planning.search.propagation import admissible, drive_by_transfer
from brm_ros.planning.roadmap.query import Query, turn_onto_edges


def shortest_path(query: Query) -> tuple[tuple[int, ...], int]:
    """PRM baseline: Dijkstra on edge length from start to goal."""
    roadmap = query.roadmap
    source = np.concatenate([roadmap.edge_source, query.extra_source])
    target = np.concatenate([roadmap.edge_target, query.extra_target])
    # Zero-length edges would vanish from a sparse matrix; keep them as tiny weights.
    length = np.maximum(np.concatenate([roadmap.edge_length, query.extra_length]), 1e-12)
    graph = csr_matrix((length, (source, target)), shape=(query.node_count, query.node_count))
    distance, predecessor = dijkstra(graph, directed=True, indices=query.start, return_predecessors=True)
    if not np.isfinite(distance[query.goal]):
        raise PlanningError("NO_VALID_PATH", "the goal is not reachable on the roadmap")
    nodes = [query.goal]
    while nodes[-1] != query.start:
        nodes.append(int(predecessor[nodes[-1]]))
    return tuple(reversed(nodes)), int(np.isfinite(distance).sum())


def admissible_shortest(query, nodes, start_covariance, metric, risk, deadline, extra):
    """Shortest path under the collision bound: Dijkstra with the covariance carried along its tree.

    The unconstrained Dijkstra path is returned when it passes the edge test
    (it is then the shortest admissible path). Otherwise Dijkstra runs again
    on length with each node settled by its shortest admissible path so far,
    whose covariance (propagated along the tree) decides which out-edges are
    admissible. This is the PRM baseline with the constraint, cheap and
    label-setting; like the paper's search it keeps one belief per node, so it
    can miss an admissible walk whose prefix is longer but better localised
    (``exact`` with a length weight covers that case).
    """
    plan = follow_path(query, nodes, start_covariance, metric, "shortest", 0, 0.0)
    edges = np.array(plan.edges, np.int64)
    sources = np.array(nodes[:-1], np.int64)
    turned = turn_onto_edges(query, edges, sources, plan.covariances[:-1], plan.waypoints[:-1, 2])
    if admissible(query, risk, edges, sources, plan.covariances[:-1], plan.waypoints[:-1, 2], turned).all():
        return nodes, len(nodes), extra
    count = query.node_count
    distance = np.full(count, np.inf)
    parent = np.full(count, -1, np.int64)
    covariance = np.zeros((count, 3, 3))
    heading = np.zeros(count)
    settled = np.zeros(count, bool)
    start, goal = query.start, query.goal
    distance[start], covariance[start], heading[start] = 0.0, start_covariance, query.start_pose[2]
    heap = [(0.0, start)]
    expansions = 0
    while heap:
        deadline_check(deadline)
        d, node = heapq.heappop(heap)
        if settled[node]:
            continue
        settled[node] = True
        expansions += 1
        if node == goal:
            break
        ids, targets = query.out_edges(node)
        if ids.size == 0:
            continue
        unsettled = ~settled[targets]
        ids, targets = ids[unsettled], targets[unsettled]
        turned = turn_onto_edges(query, ids, np.full(ids.size, node), np.broadcast_to(covariance[node], (ids.size, 3, 3)),
                                 np.full(ids.size, heading[node]))
        ok = admissible(query, risk, ids, np.full(ids.size, node), np.broadcast_to(covariance[node], (ids.size, 3, 3)),
                        np.full(ids.size, heading[node]), turned)
        lengths = np.array([query.edge_length(int(e)) for e in ids[ok]])
        better = d + lengths < distance[targets[ok]]
        if not better.any():
            continue
        chosen, to = ids[ok][better], targets[ok][better]
        after = drive_by_transfer(query, chosen, turned[ok][better])
        for target, length, cov, edge_heading in zip(to.tolist(), (d + lengths[better]).tolist(), after,
                                                     query.headings(chosen)):
            distance[target], parent[target], covariance[target], heading[target] = length, node, cov, edge_heading
            heapq.heappush(heap, (length, target))
    if not settled[goal]:
        raise no_path(risk)
    path = [goal]
    while path[-1] != start:
        path.append(int(parent[path[-1]]))
    return tuple(reversed(path)), expansions, extra


__all__ = ["admissible_shortest", "shortest_path"]
