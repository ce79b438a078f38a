"""Searches over a query graph (paper Alg. 2 and 3, and the PRM baseline).

* ``brm``      — Alg. 2: FIFO queue from the start, one label (covariance, path)
  per node, a neighbour takes the new label when it lowers the uncertainty
  measure, no node twice on a path, the goal is not expanded. Each expansion
  applies the precomputed transfers of all out-edges in one vectorised call.
* ``brm-ekf``  — the same search, propagating every out-edge by sequential EKF
  steps instead (the paper's speed baseline). Same answers, slower.
* ``minmax``   — Alg. 3: each node keeps the path minimising the largest
  uncertainty over the path's nodes; ties on that maximum are broken by the
  node's own uncertainty (an addition: the paper leaves ties open).
* ``shortest`` — PRM shortest path by length (Dijkstra), with its covariance
  propagated afterwards so that both can be compared.
"""
from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from ..core import ekf
from ..core.star_product import apply_scattering
from ..core.validation import covariance_array
from .measures import Measure, make_measure
from .query import Query
from .roadmap import PlanningError

METHODS = ("brm", "brm-ekf", "minmax", "shortest")

#: ``propagate(query, node, covariance (3, 3)) -> (targets (d,), covariances (d, 3, 3))``.
Propagate = Callable[[Query, int, np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass
class Plan:
    """A path through the query graph with the predicted belief at every waypoint.

    Attributes
    ----------
    method : str
    nodes : list of int
        Query node ids, start first, goal last.
    edges : list of int
        Query edge ids, one per leg.
    waypoints : ndarray, shape (K, 3)
        Mean poses: the start pose, then each node with the heading of arrival.
    covariances : ndarray, shape (K, 3, 3)
        Predicted covariance on arrival at each waypoint (Σ0 first).
    uncertainty : ndarray, shape (K,)
        The search's measure of each covariance.
    length_m : float
    expansions : int
        Nodes popped from the queue.
    search_s : float
        Search time, seconds.
    """

    method: str
    nodes: list
    edges: list
    waypoints: np.ndarray
    covariances: np.ndarray
    uncertainty: np.ndarray
    length_m: float
    expansions: int
    search_s: float

    @property
    def goal_covariance(self) -> np.ndarray:
        return self.covariances[-1]

    @property
    def goal_uncertainty(self) -> float:
        return float(self.uncertainty[-1])


def propagate_by_transfer(query: Query, node: int, covariance: np.ndarray):
    """Covariances after every out-edge of ``node``: one transfer application each."""
    ids, targets = query.out_edges(node)
    if ids.size == 0:
        return targets, np.empty((0, 3, 3))
    return targets, apply_scattering(query.transfers(ids), covariance, validate=False)


def propagate_by_ekf(query: Query, node: int, covariance: np.ndarray):
    """Covariances after every out-edge of ``node``: sequential EKF steps (batched over edges)."""
    ids, targets = query.out_edges(node)
    if ids.size == 0:
        return targets, np.empty((0, 3, 3))
    G, R, M = query.padded_steps(node)
    current = np.broadcast_to(covariance, (len(ids), 3, 3))
    for t in range(G.shape[1]):
        current = ekf.covariance_step(current, G[:, t], R[:, t], M[:, t])
    return targets, current


def _edge_between(query: Query, source: int, target: int) -> int:
    ids, targets = query.out_edges(source)
    return int(ids[np.flatnonzero(targets == target)[0]])


def _deadline_check(deadline: Optional[float]) -> None:
    if deadline is not None and time.perf_counter() > deadline:
        raise PlanningError("TIMEOUT", "planning took longer than max_planning_time")


def label_search(query: Query, start_covariance: np.ndarray, measure: Measure,
                 propagate: Propagate = propagate_by_transfer, minmax: bool = False,
                 deadline: Optional[float] = None) -> tuple[tuple[int, ...], int]:
    """Paper Alg. 2 (``minmax=False``) or Alg. 3 (``minmax=True``).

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
    covariance: dict[int, np.ndarray] = {start: start_covariance}
    path: dict[int, tuple[int, ...]] = {start: (start,)}
    value[start] = worst[start] = float(measure(start_covariance))
    queue = deque([start])
    queued = {start}
    expansions = 0
    while queue:
        node = queue.popleft()
        queued.discard(node)
        expansions += 1
        if expansions % 64 == 0:
            _deadline_check(deadline)
        targets, covariances = propagate(query, node, covariance[node])
        if targets.size == 0:
            continue
        values = measure(covariances)
        own_path = path[node]
        for target, new_value, new_covariance in zip(targets.tolist(), values.tolist(), covariances):
            if target in own_path:
                continue
            if minmax:
                new_worst = max(new_value, worst[node])
                better = (new_worst, new_value) < (worst[target], value[target])
            else:
                new_worst = 0.0
                better = new_value < value[target]
            if better:
                value[target] = new_value
                worst[target] = new_worst
                covariance[target] = new_covariance
                path[target] = own_path + (target,)
                if target != goal and target not in queued:
                    queue.append(target)
                    queued.add(target)
    if goal not in path:
        raise PlanningError("NO_VALID_PATH", "the goal is not reachable on the roadmap")
    return path[goal], expansions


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


def follow_path(query: Query, nodes: tuple[int, ...], start_covariance: np.ndarray, measure: Measure,
                method: str, expansions: int, search_s: float,
                propagate: Propagate = propagate_by_transfer) -> Plan:
    """Propagate the belief along a node path and package it as a :class:`Plan`."""
    edges = [_edge_between(query, a, b) for a, b in zip(nodes[:-1], nodes[1:])]
    covariances = [start_covariance]
    waypoints = [query.start_pose.copy()]
    for a, b, edge in zip(nodes[:-1], nodes[1:], edges):
        targets, after = propagate(query, a, covariances[-1])
        covariances.append(after[np.flatnonzero(targets == b)[0]])
        delta = query.position(b) - query.position(a)
        heading = np.arctan2(delta[1], delta[0]) if np.any(delta) else waypoints[-1][2]
        waypoints.append(np.array([*query.position(b), heading]))
    covariances = np.array(covariances)
    length = float(sum(query.edge_length(e) for e in edges))
    return Plan(method, list(nodes), edges, np.array(waypoints), covariances, measure(covariances),
                length, expansions, search_s)


def plan_query(query: Query, start_covariance, method: str = "brm", measure: str = "trace",
               block: str = "full", max_planning_time: Optional[float] = None) -> Plan:
    """Run one search method on an attached query.

    Parameters
    ----------
    query : Query
    start_covariance : array_like, shape (3, 3)
        Σ0 of the start belief.
    method : str
        One of :data:`METHODS`.
    measure, block : str
        Uncertainty measure (see :func:`make_measure`).
    max_planning_time : float, optional
        Seconds; past it the search stops with TIMEOUT.

    Returns
    -------
    Plan

    Raises
    ------
    PlanningError
        INVALID_START_COVARIANCE, NO_VALID_PATH, TIMEOUT, or an unknown method.
    """
    try:
        start_covariance = covariance_array("start_covariance", start_covariance)
    except ValueError as error:
        raise PlanningError("INVALID_START_COVARIANCE", str(error)) from None
    if method not in METHODS:
        raise PlanningError("UNKNOWN_METHOD", f"method {method!r} (choose from {', '.join(METHODS)})")
    metric = make_measure(measure, block)
    clock = time.perf_counter()
    deadline = None if not max_planning_time else clock + float(max_planning_time)
    propagate = propagate_by_ekf if method == "brm-ekf" else propagate_by_transfer
    if method == "shortest":
        nodes, expansions = shortest_path(query)
    else:
        nodes, expansions = label_search(query, start_covariance, metric, propagate,
                                         minmax=(method == "minmax"), deadline=deadline)
    search_s = time.perf_counter() - clock
    return follow_path(query, nodes, start_covariance, metric, method, expansions, search_s, propagate)
