"""The paper's searches, Alg. 2 (BRM) and Alg. 3 (min-max BRM), as the readable reference loop.

:mod:`brm_ros.planning.search.compiled_search` runs the same algorithm as one
compiled loop; the tests hold the two to the same plans and expansions.
"""
from __future__ import annotations

import time
from collections import deque
from typing import Optional

import numpy as np

from brm_ros.planning.errors import PlanningError
from brm_ros.planning.search.measures import Measure
from brm_ros.planning.search.propagation import Propagate, propagate_by_transfer
from brm_ros.planning.roadmap.query import Query


def deadline_check(deadline: Optional[float]) -> None:
    if deadline is not None and time.perf_counter() > deadline:
        raise PlanningError("TIMEOUT", "planning took longer than max_planning_time")


def label_search(query: Query, start_covariance: np.ndarray, measure: Measure,
                 propagate: Propagate = propagate_by_transfer, minmax: bool = False,
                 deadline: Optional[float] = None, labels_out: Optional[dict] = None) -> tuple[tuple[int, ...], int]:
    """Paper Alg. 2 (``minmax=False``) or Alg. 3 (``minmax=True``).

    A label is (covariance, path) as in the paper; the path's last edge fixes
    the heading the robot arrives with (the start: the requested heading), from
    which the turn onto each out-edge is applied when the node is expanded.

    The FIFO order of the paper is kept exactly. For speed, the beliefs after
    the out-edges of every node waiting in the queue are computed in one
    vectorised batch ("wave"); a node whose label improves while it waits is
    recomputed at its turn, so every expansion uses the node's label at the
    moment it is popped, as in the sequential algorithm.

    ``labels_out``, when given a dict, receives every node's final label:
    ``{"path": {node: path}, "covariance": (N, 3, 3), "edge": (N,)}`` (the
    arrival edge, -1 for the start and unreached nodes; the exact search seeds
    its label sets with them).

    Returns
    -------
    path : tuple of int
        Query node ids from start to goal.
    expansions : int

    Raises
    ------
    PlanningError
        NO_VALID_PATH if the goal is never reached, TIMEOUT past ``deadline``.
    """
    start, goal = query.start, query.goal
    count = query.node_count
    value = np.full(count, np.inf)       # measure of each node's label
    worst = np.full(count, np.inf)       # Alg. 3: largest measure along the label's path
    version = np.zeros(count, np.int64)  # bumped whenever a node's label changes
    covariance = np.zeros((count, 3, 3))
    heading = np.zeros(count)            # arrival heading of each node's label
    distance = np.full(count, np.inf)    # path length of each node's label (breaks exact ties)
    arrival = np.full(count, -1, np.int64)
    path: dict[int, tuple[int, ...]] = {start: (start,)}
    covariance[start] = start_covariance
    heading[start] = query.start_pose[2]
    distance[start] = 0.0
    value[start] = worst[start] = float(measure(start_covariance))
    queue = deque([start])
    queued = np.zeros(count, dtype=bool)
    queued[start] = True
    expansions = 0

    def improves(values, new_worst, targets):
        """Mask of candidate labels at least as good as the targets' current ones (ties: see relax)."""
        if minmax:
            return (new_worst < worst[targets]) | ((new_worst == worst[targets]) & (values <= value[targets]))
        return values <= value[targets]

    def relax(node: int, edges: list, headings: list, lengths: list, targets: list, values: list,
              new_worst: list, covariances: np.ndarray, candidates) -> None:
        """Give each improving target its new label (Alg. 2 / 3 inner loop).

        A label improves on the target's when its measure is lower (Alg. 3: its
        path maximum, then its measure); an exact tie goes to the shorter path,
        so that the answer does not depend on the queue order.
        """
        own_path = path[node]
        for i in candidates:
            target = targets[i]
            if target in own_path:                      # no node twice on a path
                continue
            if minmax:
                if not (new_worst[i], values[i], lengths[i]) < (worst[target], value[target], distance[target]):
                    continue
            elif not (values[i], lengths[i]) < (value[target], distance[target]):
                continue
            distance[target] = lengths[i]
            value[target] = values[i]
            worst[target] = new_worst[i]
            covariance[target] = covariances[i]
            arrival[target] = edges[i]
            heading[target] = headings[i]
            version[target] += 1
            path[target] = own_path + (target,)
            if target != goal and not queued[target]:
                queue.append(target)
                queued[target] = True

    def labels_after(results, nodes):
        """Flat (edges, headings, lengths, targets, values, worst, covariances, bounds) of per-node results."""
        counts = [len(t) for _, t, _ in results]
        bounds = np.cumsum([0] + counts)
        edges = np.concatenate([e for e, _, _ in results]).astype(np.int64) if results else np.empty(0, int)
        targets = np.concatenate([t for _, t, _ in results]).astype(np.int64) if results else np.empty(0, int)
        covariances = np.concatenate([c for _, _, c in results]) if results else np.empty((0, 3, 3))
        values = measure(covariances)
        new_worst = np.maximum(values, np.repeat(worst[nodes], counts)) if minmax else np.zeros_like(values)
        lengths = np.repeat(distance[nodes], counts) + query.edge_lengths(edges)
        return edges, query.headings(edges), lengths, targets, values, new_worst, covariances, bounds

    while queue:
        deadline_check(deadline)
        wave = list(queue)
        wave_versions = version[wave].copy()
        results = propagate(query, wave, covariance[wave], heading[wave])
        flat_edges, flat_headings, flat_lengths, flat_targets, flat_values, flat_worst, flat_covariances, bounds = \
            labels_after(results, wave)
        # Labels only improve, so what does not beat a target's label now never
        # will during this wave: only these candidates are looked at below.
        candidates = np.flatnonzero(improves(flat_values, flat_worst, flat_targets))
        first = np.searchsorted(candidates, bounds[:-1]).tolist()
        last = np.searchsorted(candidates, bounds[1:]).tolist()
        candidates = candidates.tolist()
        refreshed: dict[int, tuple] = {}
        lists = (flat_edges.tolist(), flat_headings.tolist(), flat_lengths.tolist(), flat_targets.tolist(),
                 flat_values.tolist(), flat_worst.tolist())
        for position, node in enumerate(wave):
            queue.popleft()
            queued[node] = False
            expansions += 1
            if position in refreshed and version[node] == wave_versions[position]:
                relax(node, *refreshed.pop(position))
                continue
            if version[node] == wave_versions[position]:
                relax(node, *lists, flat_covariances, candidates[first[position]:last[position]])
                continue
            # Improved while waiting in the queue: expand from the new label. Every
            # later node of the wave that is stale by now is recomputed in the same batch.
            stale = [p for p in range(position, len(wave)) if version[wave[p]] != wave_versions[p]]
            stale_nodes = [wave[p] for p in stale]
            fresh = propagate(query, stale_nodes, covariance[stale_nodes], heading[stale_nodes])
            for p, result in zip(stale, fresh):
                wave_versions[p] = version[wave[p]]
                edges, headings, lengths, targets, values, node_worst, covariances, _ = \
                    labels_after([result], [wave[p]])
                refreshed[p] = (edges.tolist(), headings.tolist(), lengths.tolist(), targets.tolist(),
                                values.tolist(), node_worst.tolist(), covariances,
                                np.flatnonzero(improves(values, node_worst, targets)).tolist())
            relax(node, *refreshed.pop(position))
    if labels_out is not None:
        labels_out["path"], labels_out["covariance"], labels_out["edge"] = path, covariance, arrival
    if goal not in path:
        raise PlanningError("NO_VALID_PATH", "the goal is not reachable on the roadmap")
    return path[goal], expansions


__all__ = ["deadline_check", "label_search"]
