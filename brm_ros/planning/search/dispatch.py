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
  monotone measures (:mod:`brm_ros.planning.search.exact_search`), with an optional
  length weight, uncertainty bound, hop limit and label budget.
* ``bounded``  — the shortest path whose position σ = √tr Σxy stays ≤
  ``max_position_sigma`` after every EKF step of the driven trajectory: exact
  and complete (:mod:`brm_ros.planning.search.bounded_search`).

Collision-probability bound (``max_collision_probability`` δ < 1, every
method): an edge exists for a search only when it is admissible from the
belief at its start (:mod:`brm_ros.planning.search.collision_risk`): the label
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

import time
from typing import Optional

import numpy as np

from brm_ros.core.validation import covariance_array
from brm_ros.planning.search import compiled_search
from brm_ros.planning.search.baselines import admissible_shortest, shortest_path
from brm_ros.planning.search.bounded_search import bounded_search
from brm_ros.planning.search.bounded_search import warm_up as bounded_warm_up
from brm_ros.planning.search.collision_risk import QueryRisk
from brm_ros.planning.errors import PlanningError, no_path
from brm_ros.planning.search.exact_search import exact_search
from brm_ros.planning.search.label_search import deadline_check, label_search
from brm_ros.planning.search.measures import make_measure
from brm_ros.planning.search.plan import Plan, follow_path
from brm_ros.planning.search.propagation import drive_by_ekf, drive_by_transfer, make_propagate
from brm_ros.planning.roadmap.query import Query

METHODS = ("brm", "brm-ekf", "minmax", "shortest", "exact", "bounded")

def plan_query(query: Query, start_covariance, method: str = "brm", measure: str = "trace",
               block: str = "full", max_planning_time: Optional[float] = None, *,
               max_collision_probability: float = 1.0, length_weight: float = 0.0,
               max_uncertainty: Optional[float] = None, dominance_tolerance: float = 1e-5,
               label_budget: int = 20_000, max_edges: Optional[int] = None,
               max_position_sigma: Optional[float] = None, compiled: Optional[bool] = None,
               collision_bound: str = "block") -> Plan:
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
        ``exact``: stop after this many labels (incomplete plan); ``bounded``:
        labels of the exact run (then a plan that keeps the bound, returned
        incomplete with a proven lower bound on the length, or TIMEOUT; it
        never returns a plan that breaks the bound).
    max_edges : int, optional
        ``exact``: only walks of at most this many edges.
    max_position_sigma : float, optional
        ``bounded`` (required there): S [m], the largest position σ = √tr Σxy
        allowed after any EKF step; ``dominance_tolerance`` is not used by
        ``bounded`` (its pruning is exact).
    compiled : bool, optional
        ``brm`` / ``minmax`` (and ``exact``'s incumbent): None (default) runs
        the compiled loop (:mod:`brm_ros.planning.search.compiled_search`) where it
        applies, False always the Python reference, True requires the
        compiled loop (INVALID_PARAMETER where it does not apply).
    collision_bound : {"block", "isotropic"}
        Which conservative collision bound :class:`QueryRisk` uses when
        ``max_collision_probability`` < 1 (``isotropic``: the older bound, for comparisons).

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
        risk = QueryRisk(query, max_collision_probability, collision_bound)
        _check_exact_parameters(length_weight, max_uncertainty, dominance_tolerance, label_budget, max_edges)
    except ValueError as error:
        raise PlanningError("INVALID_PARAMETER", str(error)) from None
    metric = make_measure(measure, block)
    if compiled is not False and method != "brm-ekf":
        compiled_search.warm_up()               # compile (once per install) before the clock starts
    if method == "bounded":
        bounded_warm_up()                       # the same for the bounded label loop
    if method in ("brm-ekf", "bounded") and hasattr(query.roadmap.steps, "materialise"):
        query.roadmap.steps.materialise()       # these read every EKF step: computed once, before the clock
    clock = time.perf_counter()
    deadline = None if not max_planning_time else clock + float(max_planning_time)
    drive = drive_by_ekf if method == "brm-ekf" else drive_by_transfer
    edges = None                                # the path's edges, when the search knows them
    search_propagate = make_propagate(drive, risk)
    extra: dict = {"max_collision_probability": float(max_collision_probability)}
    if method == "bounded":
        nodes, expansions, edges, extra = _bounded(query, start_covariance, max_position_sigma, risk, deadline,
                                                   extra, label_budget, compiled)
    elif method == "shortest":
        nodes, expansions = shortest_path(query)
        if risk.active:
            nodes, expansions, extra = admissible_shortest(query, nodes, start_covariance, metric, risk,
                                                            deadline, extra)
    elif method == "exact":
        nodes, expansions, extra = _exact(query, start_covariance, metric, (measure, block), risk, deadline, extra,
                                          compiled, length_weight, max_uncertainty, dominance_tolerance,
                                          label_budget, max_edges)
    else:
        try:
            nodes, expansions, edges = _best_label_search(query, start_covariance, metric, (measure, block), risk,
                                                          method == "minmax", deadline, compiled,
                                                          propagate=search_propagate if method == "brm-ekf" else None)
        except PlanningError as error:
            if error.code == "NO_VALID_PATH" and risk.active:
                raise no_path(risk) from None
            raise
    search_s = time.perf_counter() - clock
    plan = follow_path(query, nodes, start_covariance, metric, method, expansions, search_s, drive,
                       compiled=compiled is not False and compiled_search.available(), edges=edges)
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


def _best_label_search(query, start_covariance, metric, measure_block, risk, minmax, deadline, compiled,
                       propagate=None, labels_out=None):
    """Alg. 2 / 3 by the compiled loop when it applies (and ``compiled`` is not False), else the reference.

    ``propagate`` given (``brm-ekf``'s sequential baseline) always runs the reference loop with it.
    Returns (nodes, expansions, the path's edge ids or None).
    """
    use_compiled = (propagate is None and compiled is not False and not risk.active
                    and compiled_search.available() and compiled_search.supports(*measure_block))
    if compiled and not use_compiled:
        raise PlanningError("INVALID_PARAMETER", "the compiled search does not cover this request "
                                                 "(numba missing, a collision bound, brm-ekf or this measure)")
    if not use_compiled:
        nodes, expansions = label_search(query, start_covariance, metric,
                                         propagate or make_propagate(drive_by_transfer, risk), minmax=minmax,
                                         deadline=deadline, labels_out=labels_out)
        return nodes, expansions, None
    result = compiled_search.label_search(query, start_covariance, *measure_block, minmax, labels_out)
    deadline_check(deadline)
    if result is None:
        raise PlanningError("NO_VALID_PATH", "the goal is not reachable on the roadmap")
    return result


def _bounded(query, start_covariance, max_position_sigma, risk, deadline, extra, label_budget, compiled):
    if max_position_sigma is None:
        raise PlanningError("INVALID_PARAMETER", "bounded: max_position_sigma [m] is required "
                                                 "(search.max_position_sigma, --max-position-sigma)")
    if risk.active:
        raise PlanningError("INVALID_PARAMETER", "bounded: not combined with max_collision_probability < 1")

    def candidate_walks():
        """minmax's paths (the worst node σ least: full Σ and x-y block) and brm's, for bounded's fallback."""
        walks = []
        for minmax, measure_block in ((True, ("trace", "position")), (True, ("trace", "full")),
                                      (False, ("trace", "full"))):
            try:
                nodes, _, _ = _best_label_search(query, start_covariance, make_measure(*measure_block),
                                                 measure_block, risk, minmax, deadline, compiled)
            except PlanningError:
                continue
            walks.append(nodes)
        return walks

    result = bounded_search(query, start_covariance, max_position_sigma, deadline=deadline,
                            label_budget=int(label_budget), candidate_walks=candidate_walks)
    extra.update(complete=result.complete, stop_reason="" if result.complete else "LABEL_BUDGET",
                 labels_created=result.labels_created, labels_pruned=result.labels_pruned,
                 max_position_sigma=float(max_position_sigma), peak_sigma=result.peak_sigma,
                 length_lower_bound_m=result.length_lower_bound)
    return result.nodes, result.expansions, np.asarray(result.edges, np.int64), extra


def _exact(query, start_covariance, metric, measure_block, risk, deadline, extra, compiled, length_weight,
           max_uncertainty, dominance_tolerance, label_budget, max_edges):
    seeds: dict = {}
    try:
        incumbent, _, _ = _best_label_search(query, start_covariance, metric, measure_block, risk, False, deadline,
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
        raise no_path(risk, " (under the given bounds)")
    extra.update(complete=result.complete, stop_reason=result.stop_reason, labels_created=result.labels_created,
                 labels_pruned=result.labels_pruned)
    return result.nodes, result.expansions, extra


__all__ = ["METHODS", "Plan", "plan_query"]
