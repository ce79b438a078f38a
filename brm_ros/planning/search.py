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
* ``exact``    — label-correcting best-first search keeping every label not
  dominated in the PSD order, revisits allowed: optimal on the roadmap for the
  monotone measures (:mod:`brm_ros.planning.exact_search`), with an optional
  length weight, uncertainty bound, hop limit and label budget.

Collision-probability bound (``max_collision_probability`` δ < 1, every
method): an edge exists for a search only when it is admissible from the
belief at its start (:mod:`brm_ros.planning.collision_risk`): the label
searches see it through a filtered ``propagate``; ``exact`` tests it per
label. ``shortest`` cannot use Dijkstra directly, because admissibility depends
on the covariance at the edge's start, which Dijkstra does not track: the
Dijkstra path is returned when it passes the test (it is then the shortest
admissible path), and otherwise Dijkstra runs with the covariance propagated
along its own tree, each node keeping the belief of its shortest admissible
path (label-setting, one belief per node like the paper's search; the exact
length-only label search was tried and is far too slow on 2,000 nodes: many
walks shorter than the answer are mutually non-dominated). δ = 1 (the
default) is no check at all: every method returns exactly its unconstrained
plan.
"""
from __future__ import annotations

import heapq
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
from . import compiled_search
from .collision_risk import QueryRisk
from .exact_search import exact_search
from .measures import Measure, make_measure
from .query import Query, turn_onto_edges
from .roadmap import PlanningError

METHODS = ("brm", "brm-ekf", "minmax", "shortest", "exact")

#: ``propagate(query, nodes (w,), covariances (w, 3, 3), headings (w,)) ->
#: [(edge_ids (d,), targets (d,), covariances (d, 3, 3)), ...]``: the beliefs after
#: turning at each node (from its label's arrival heading) onto every out-edge and
#: driving it, for a batch of nodes at once.
Propagate = Callable[[Query, list, np.ndarray, np.ndarray], list]
#: ``drive(query, edge_ids (d,), covariances (d, 3, 3)) -> (d, 3, 3)``: Σ after each
#: edge's straight drive from Σ at its start (after the turn).
Drive = Callable[[Query, np.ndarray, np.ndarray], np.ndarray]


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
    complete : bool
        False when a bounded search (``exact``) stopped at its label budget or
        time limit and returns the best plan found so far (not proven optimal).
    stop_reason : str
        Why an incomplete search stopped (``LABEL_BUDGET`` or ``TIMEOUT``), else "".
    labels_created, labels_pruned : int
        ``exact``: labels stored / dropped (dominated, over a bound, or cut by
        the lower bound).
    max_collision_probability : float
        The bound δ the plan was searched under (1.0: none).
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
    complete: bool = True
    stop_reason: str = ""
    labels_created: int = 0
    labels_pruned: int = 0
    max_collision_probability: float = 1.0

    @property
    def goal_covariance(self) -> np.ndarray:
        return self.covariances[-1]

    @property
    def goal_uncertainty(self) -> float:
        return float(self.uncertainty[-1])


def _split(ids_per_node: list, targets_per_node: list, covariances: np.ndarray) -> list:
    bounds = np.cumsum([0] + [len(ids) for ids in ids_per_node])
    return [(ids, targets, covariances[bounds[i]:bounds[i + 1]])
            for i, (ids, targets) in enumerate(zip(ids_per_node, targets_per_node))]


def _out_edges_of(query: Query, nodes: list):
    pairs = [query.out_edges(node) for node in nodes]
    counts = [len(ids) for ids, _ in pairs]
    return [ids for ids, _ in pairs], [targets for _, targets in pairs], counts


def _expand(query: Query, nodes: list, covariances: np.ndarray, headings: np.ndarray, drive: "Drive",
            risk: Optional[QueryRisk] = None) -> list:
    """Turn onto every out-edge of each node and drive it; edges inadmissible under ``risk`` are left out."""
    ids, targets, counts = _out_edges_of(query, nodes)
    edge_ids = np.concatenate(ids) if ids else np.empty(0, np.int64)
    if edge_ids.size == 0:
        return _split(ids, targets, np.empty((0, 3, 3)))
    sources = np.repeat(np.asarray(nodes, np.int64), counts)
    turned = turn_onto_edges(query, edge_ids, sources, np.repeat(np.asarray(covariances), counts, axis=0),
                             np.repeat(np.asarray(headings, float), counts))
    if risk is not None and risk.active:
        keep = risk.admissible(edge_ids, turned)
        bounds = np.cumsum([0] + counts)
        ids = [i[keep[bounds[n]:bounds[n + 1]]] for n, i in enumerate(ids)]
        targets = [t[keep[bounds[n]:bounds[n + 1]]] for n, t in enumerate(targets)]
        edge_ids, turned = edge_ids[keep], turned[keep]
    return _split(ids, targets, drive(query, edge_ids, turned) if edge_ids.size else np.empty((0, 3, 3)))


def make_propagate(drive: "Drive", risk: Optional[QueryRisk] = None) -> Propagate:
    """The search's ``propagate`` for a way of driving edges and an optional collision bound.

    Inadmissible edges (from the belief after the turn at their start) do not
    exist for the search, which is how the bound enters ``brm``, ``brm-ekf``
    and ``minmax`` without touching their logic.
    """
    def propagate(query: Query, nodes: list, covariances: np.ndarray, headings: np.ndarray) -> list:
        return _expand(query, nodes, covariances, headings, drive, risk)

    return propagate


def drive_by_transfer(query: Query, edge_ids: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """Σ after driving each edge from Σ at its start: one transfer application per edge. Shape (d, 3, 3)."""
    return apply_scattering(query.transfers(edge_ids), covariances, validate=False)


def _sequential_ekf(store, edges: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """Run each edge's EKF steps from its start covariance, all edges advanced together."""
    lengths = store.lengths[edges]
    order = np.argsort(-lengths, kind="stable")           # longest first: active edges are a prefix
    offsets = store.offsets[edges][order]
    lengths = lengths[order]
    current = covariances[order].copy()
    for t in range(int(lengths[0]) if lengths.size else 0):
        active = int(np.count_nonzero(lengths > t))
        index = offsets[:active] + t
        current[:active] = ekf.covariance_step(current[:active], store.G[index], store.R[index], store.M[index])
    out = np.empty_like(current)
    out[order] = current
    return out


def drive_by_ekf(query: Query, edge_ids: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """Σ after driving each edge by its sequential EKF steps (the paper's baseline). Shape (d, 3, 3)."""
    out = np.empty((edge_ids.size, 3, 3))
    base = edge_ids < query.roadmap.edge_count
    if base.any():
        out[base] = _sequential_ekf(query.roadmap.steps, edge_ids[base], covariances[base])
    if (~base).any():
        out[~base] = _sequential_ekf(query.extra_steps, edge_ids[~base] - query.roadmap.edge_count,
                                     covariances[~base])
    return out


def propagate_by_transfer(query: Query, nodes: list, covariances: np.ndarray, headings: np.ndarray) -> list:
    """Beliefs after every out-edge of each node: the turn, then one transfer application per edge."""
    return _expand(query, nodes, covariances, headings, drive_by_transfer)


def propagate_by_ekf(query: Query, nodes: list, covariances: np.ndarray, headings: np.ndarray) -> list:
    """Beliefs after every out-edge of each node by sequential EKF steps (the paper's baseline).

    Batched exactly like :func:`propagate_by_transfer` (the same turn; all
    out-edges of all nodes advance together, step by step), so that the two
    differ only in how an edge is driven.
    """
    return _expand(query, nodes, covariances, headings, drive_by_ekf)


def _edge_between(query: Query, source: int, target: int) -> int:
    ids, targets = query.out_edges(source)
    return int(ids[np.flatnonzero(targets == target)[0]])


def _deadline_check(deadline: Optional[float]) -> None:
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
        _deadline_check(deadline)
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
                method: str, expansions: int, search_s: float, drive: Drive = drive_by_transfer) -> Plan:
    """Propagate the belief along a node path (turn at each node, then the edge) and package it as a :class:`Plan`."""
    edges = [_edge_between(query, a, b) for a, b in zip(nodes[:-1], nodes[1:])]
    covariances = [np.asarray(start_covariance, float)]
    waypoints = [query.start_pose.copy()]
    headings = query.headings(np.array(edges, np.int64))
    for a, b, edge, heading in zip(nodes[:-1], nodes[1:], edges, headings):
        edge_id = np.array([edge])
        turned = turn_onto_edges(query, edge_id, np.array([a]), covariances[-1][None],
                                 np.array([waypoints[-1][2]]))
        covariances.append(drive(query, edge_id, turned)[0])
        waypoints.append(np.array([*query.position(b), heading]))
    covariances = np.array(covariances)
    length = float(sum(query.edge_length(e) for e in edges))
    return Plan(method, list(nodes), edges, np.array(waypoints), covariances, measure(covariances),
                length, expansions, search_s)


def plan_query(query: Query, start_covariance, method: str = "brm", measure: str = "trace",
               block: str = "full", max_planning_time: Optional[float] = None, *,
               max_collision_probability: float = 1.0, length_weight: float = 0.0,
               max_uncertainty: Optional[float] = None, dominance_tolerance: float = 1e-5,
               label_budget: int = 20_000, max_edges: Optional[int] = None,
               compiled: Optional[bool] = None) -> Plan:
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
        Seconds; past it the search stops with TIMEOUT (``exact``: returns the
        best plan so far with ``complete=False`` once it has one).
    max_collision_probability : float
        δ in (0, 1]: every EKF step of the plan keeps its k-σ disc,
        k = sqrt(−2 ln δ), clear of inflated obstacles (every method; 1 = off).
    length_weight : float
        ``exact``: cost = measure(Σ_goal) + length_weight · length [1/m].
    max_uncertainty : float, optional
        ``exact``: bound on the measure at every node after the start.
    dominance_tolerance : float
        ``exact``: ε of the dominance test Σa ⪯ Σb + εI.
    label_budget : int
        ``exact``: stop after this many labels (incomplete plan).
    max_edges : int, optional
        ``exact``: only walks of at most this many edges.
    compiled : bool, optional
        ``brm`` / ``minmax`` (and ``exact``'s incumbent): None (default) runs
        the compiled loop (:mod:`brm_ros.planning.compiled_search`) where it
        applies, False always the Python reference, True requires the
        compiled loop (INVALID_PARAMETER where it does not apply).

    Returns
    -------
    Plan

    Raises
    ------
    PlanningError
        INVALID_START_COVARIANCE, INVALID_PARAMETER, NO_VALID_PATH, TIMEOUT, or
        an unknown method.
    """
    try:
        start_covariance = covariance_array("start_covariance", start_covariance)
    except ValueError as error:
        raise PlanningError("INVALID_START_COVARIANCE", str(error)) from None
    if method not in METHODS:
        raise PlanningError("UNKNOWN_METHOD", f"method {method!r} (choose from {', '.join(METHODS)})")
    try:
        risk = QueryRisk(query, max_collision_probability)
        _check_exact_parameters(length_weight, max_uncertainty, dominance_tolerance, label_budget, max_edges)
    except ValueError as error:
        raise PlanningError("INVALID_PARAMETER", str(error)) from None
    metric = make_measure(measure, block)
    clock = time.perf_counter()
    deadline = None if not max_planning_time else clock + float(max_planning_time)
    drive = drive_by_ekf if method == "brm-ekf" else drive_by_transfer
    search_propagate = make_propagate(drive, risk)
    extra: dict = {"max_collision_probability": float(max_collision_probability)}
    if method == "shortest":
        nodes, expansions = shortest_path(query)
        if risk.active:
            nodes, expansions, extra = _admissible_shortest(query, nodes, start_covariance, metric, risk,
                                                            deadline, extra)
    elif method == "exact":
        nodes, expansions, extra = _exact(query, start_covariance, metric, (measure, block), risk, deadline, extra,
                                          compiled, length_weight, max_uncertainty, dominance_tolerance,
                                          label_budget, max_edges)
    else:
        try:
            nodes, expansions = _best_label_search(query, start_covariance, metric, (measure, block), risk,
                                                   method == "minmax", deadline, compiled,
                                                   propagate=search_propagate if method == "brm-ekf" else None)
        except PlanningError as error:
            if error.code == "NO_VALID_PATH" and risk.active:
                raise _no_path(risk) from None
            raise
    search_s = time.perf_counter() - clock
    plan = follow_path(query, nodes, start_covariance, metric, method, expansions, search_s, drive)
    for name, value in extra.items():
        setattr(plan, name, value)
    return plan


def _check_exact_parameters(length_weight, max_uncertainty, dominance_tolerance, label_budget, max_edges) -> None:
    if not np.isfinite(length_weight) or length_weight < 0:
        raise ValueError(f"length_weight: must be a finite number >= 0, got {length_weight!r}")
    if max_uncertainty is not None and not max_uncertainty > 0:
        raise ValueError(f"max_uncertainty: must be > 0 (or None for no bound), got {max_uncertainty!r}")
    if not np.isfinite(dominance_tolerance) or dominance_tolerance < 0:
        raise ValueError(f"dominance_tolerance: must be a finite number >= 0, got {dominance_tolerance!r}")
    if int(label_budget) != label_budget or label_budget < 1:
        raise ValueError(f"label_budget: must be a positive integer, got {label_budget!r}")
    if max_edges is not None and (int(max_edges) != max_edges or max_edges < 1):
        raise ValueError(f"max_edges: must be a positive integer (or None), got {max_edges!r}")


def _no_path(risk, what: str = "") -> PlanningError:
    if risk.active:
        return PlanningError("NO_VALID_PATH", f"no path keeps the collision probability per step <= "
                                              f"{risk.delta:g} (k = {risk.k:.3g} sigma clear of obstacles){what}")
    return PlanningError("NO_VALID_PATH", f"the goal is not reachable on the roadmap{what}")


def _best_label_search(query, start_covariance, metric, measure_block, risk, minmax, deadline, compiled,
                       propagate=None, labels_out=None):
    """Alg. 2 / 3 by the compiled loop when it applies (and ``compiled`` is not False), else the reference.

    ``propagate`` given (``brm-ekf``'s sequential baseline) always runs the reference loop with it.
    """
    use_compiled = (propagate is None and compiled is not False and not risk.active
                    and compiled_search.available() and compiled_search.supports(*measure_block))
    if compiled and not use_compiled:
        raise PlanningError("INVALID_PARAMETER", "the compiled search does not cover this request "
                                                 "(numba missing, a collision bound, brm-ekf or this measure)")
    if not use_compiled:
        return label_search(query, start_covariance, metric, propagate or make_propagate(drive_by_transfer, risk),
                            minmax=minmax, deadline=deadline, labels_out=labels_out)
    result = compiled_search.label_search(query, start_covariance, *measure_block, minmax, labels_out)
    _deadline_check(deadline)
    if result is None:
        raise PlanningError("NO_VALID_PATH", "the goal is not reachable on the roadmap")
    return result


def _exact(query, start_covariance, metric, measure_block, risk, deadline, extra, compiled, length_weight,
           max_uncertainty, dominance_tolerance, label_budget, max_edges):
    seeds: dict = {}
    try:
        incumbent, _ = _best_label_search(query, start_covariance, metric, measure_block, risk, False, deadline,
                                          compiled, labels_out=seeds)
    except PlanningError as error:
        if error.code != "NO_VALID_PATH":
            raise
        incumbent = None                   # brm misses it; the exact search may still find one
    result = exact_search(query, start_covariance, metric, length_weight=length_weight,
                          max_uncertainty=max_uncertainty, dominance_tolerance=dominance_tolerance,
                          label_budget=label_budget, max_edges=max_edges, deadline=deadline, risk=risk,
                          incumbent=incumbent, seeds=seeds or None)
    return _exact_outcome(result, risk, extra)


def _exact_outcome(result, risk, extra):
    if result.nodes is None:
        if not result.complete:
            code = "TIMEOUT" if result.stop_reason == "TIMEOUT" else "NO_VALID_PATH"
            raise PlanningError(code, f"no path found before the search stopped ({result.stop_reason})")
        raise _no_path(risk, " (under the given bounds)")
    extra.update(complete=result.complete, stop_reason=result.stop_reason, labels_created=result.labels_created,
                 labels_pruned=result.labels_pruned)
    return result.nodes, result.expansions, extra


def _admissible_shortest(query, nodes, start_covariance, metric, risk, deadline, extra):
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
    if risk.path_admissible(edges, turned):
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
        _deadline_check(deadline)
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
        ok = risk.admissible(ids, turned)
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
        raise _no_path(risk)
    path = [goal]
    while path[-1] != start:
        path.append(int(parent[path[-1]]))
    return tuple(reversed(path)), expansions, extra
