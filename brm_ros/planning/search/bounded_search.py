"""The shortest path that stays localised: ``bounded``, exact and complete on the roadmap.

An operator rarely asks for "the least uncertain path at any length"; the
question is "the shortest path on which the robot stays localised to within
S metres": the position uncertainty σ = √tr Σxy [m] must stay ≤ S after every
EKF step of the driven trajectory — every step of every turn in place and every
step along an edge, exactly the steps ``brm-plan --trace`` lists — from the
start belief to the goal.

Search
------
A label is (length g, Σ, the walk so far); it lives on a state (node, arrival
edge), because the arrival edge fixes the heading the robot turns from.
Labels are taken in order of g + h(node), with h the exact shortest roadmap
distance to the goal (Dijkstra on the reversed graph: A* with a consistent,
tight estimate). Expanding a label turns onto each out-edge and drives it by
its sequential EKF steps (:mod:`brm_ros.planning.search._kernels.bounded_loop`), dropping a
move as soon as one step has tr Σxy > S². Walks may revisit nodes (a loop
past a beacon can be the only way to stay localised).

Pruning (exact): a move is dropped when an earlier one is no longer and no
more uncertain in the PSD order at the same point of the trajectory, checked
twice:

* on the **departing state** (the out-edge, after the turn onto it): labels
  that reached the node by different edges meet here, with the same heading;
* on the **arrival state** (the edge, at its end).

The EKF's predict (G Σ Gᵀ + R) and update ((Σ̄⁻¹ + M)⁻¹) are monotone in the
PSD order, so from Σ' ⪯ Σ every later step of every continuation is at least
as certain, and a g' ≤ g walk is no longer: nothing is lost. The first goal
label taken is therefore the shortest feasible walk (``complete = True``);
when the labels run out, no walk keeps the bound and ``NO_VALID_PATH`` says so,
with the least bound that is achievable (the same loop ordered by the largest
tr Σxy so far: a bottleneck search whose first goal label has the least
largest σ of all walks, within the label budget).

Tolerances: PSD comparisons accept differences down to −1e-12 of the larger
covariance's entries (round-off only). An optional ``dominance_ratio`` ρ
accepts Σ' ⪯ (1 + ρ) Σ: the EKF step is sub-homogeneous (f(cΣ) ⪯ c f(Σ) for
c ≥ 1: c G Σ Gᵀ + R ⪯ c (G Σ Gᵀ + R), ((cΣ̄)⁻¹ + M)⁻¹ ⪯ c (Σ̄⁻¹ + M)⁻¹), so the
answer is then no longer than the shortest walk of n edges that keeps
σ ≤ S / (1 + ρ)^n; the returned plan itself always keeps S (its own steps are
the ones checked). Measured on the office roadmap, ρ up to 2 % (and a length
tolerance of 1 mm in the kernel) does not stop the label explosion of a bound
near the least achievable one; see doc/methods.md.

When ``label_budget`` ends the exact run, what it proved is kept: no walk
that keeps the bound is shorter than the length + distance to go of the last
label it took (A* with a consistent estimate and exact pruning). Walks that
keep the bound are then looked for two ways: the same exact search on the
sub-roadmap of other searches' paths (``candidate_walks``: plan_query passes
``minmax``'s and ``brm``'s, which often keep a tight bound where a beam loses
them; a beam there when that search runs out of labels as well), and beam runs (the same loop keeping at most :data:`BEAM_WIDTHS`
labels per state, the least uncertain ones; width 1, then 4 if nothing was
found). The shortest walk found keeps the bound at every step and is returned
with ``complete = False`` and that lower bound, so the gap to the shortest
feasible walk is known (no gap: it is the shortest, ``complete = True``).
When neither finds one, the search ends with TIMEOUT, never with a walk that
breaks the bound.

The covariances a plan reports are those of the roadmap's transfers, as for
every method; the bound is checked on the sequential steps, the same numbers
to round-off (tested).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from brm_ros.planning.errors import PlanningError
from brm_ros.planning.roadmap.query import Query

#: PSD comparisons accept differences down to −ROUND_OFF × the larger covariance's largest entry.
ROUND_OFF = 1e-12
#: Labels stored before a search gives up (OUT_OF_LABELS: TIMEOUT, not a proof either way); about 0.1-0.6 s
#: on the bundled office (2 cores), as ``search.label_budget``'s default.
DEFAULT_LABEL_BUDGET = 20_000
#: A beam walk no longer than the exact run's lower bound × (1 + this) is the shortest (sums of edge lengths
#: in another order differ by round-off).
LENGTH_ROUND_OFF = 1e-12
#: Labels kept per state by the beam runs that follow an exact run out of labels, tried in this order (a
#: heuristic; measured on the bundled office and the 100 m field: width 1 finds a walk within 0.2 s in most
#: cases, 4 finds one a little shorter or where 1 does not, at ~4x the labels).
BEAM_WIDTHS = (1, 4)
#: Each beam run's label budget: this multiple of the exact run's, or the roadmap's number of edges (states)
#: if that is more (a width-1 beam on the 20,000-node 100 m field needs ~0.7 labels per state).
BEAM_BUDGET_FACTOR = 2


@dataclass(frozen=True)
class BoundedResult:
    """What one :func:`bounded_search` found.

    Attributes
    ----------
    nodes, edges : tuple of int
        The walk: query node ids from start to goal, query edge ids between them.
    length : float
        Walk length [m].
    peak_sigma : float
        Largest σ = √tr Σxy after any step of the walk [m] (the start's included).
    labels_created, labels_pruned, expansions : int
        Labels stored, moves dropped (over the bound or dominated), labels expanded
        (all runs, when beam runs followed).
    complete : bool
        True: ``length`` is the least of all walks that keep the bound (found
        by the exact run, or by a beam run and as long as the exact run's
        lower bound). False: the exact run reached its label budget and the
        walk comes from a beam run (it keeps the bound; a shorter one may exist).
    length_lower_bound : float
        No walk that keeps the bound is shorter [m] (proven by the exact run:
        the length + distance to go of the last label it took); equals
        ``length`` when complete.
    """

    nodes: tuple
    edges: tuple
    length: float
    peak_sigma: float
    labels_created: int
    labels_pruned: int
    expansions: int
    complete: bool = True
    length_lower_bound: float = 0.0


class SearchGraph:
    """The query graph as the kernel reads it: one CSR of out-slots, the step stores and the distance to go.

    Parameters
    ----------
    query : Query
    """

    def __init__(self, query: Query) -> None:
        roadmap = query.roadmap
        count, base = query.node_count, roadmap.edge_count
        sources = np.concatenate([roadmap.edge_source, query.extra_source]).astype(np.int64)
        order = np.argsort(sources, kind="stable")             # per node: roadmap edges, then the query's
        self.out_start = np.searchsorted(sources[order], np.arange(count + 1)).astype(np.int64)
        self.out_edge = order.astype(np.int64)
        targets = np.concatenate([roadmap.edge_target, query.extra_target]).astype(np.int64)
        self.out_target = targets[order]
        lengths = np.concatenate([roadmap.edge_length, query.extra_length]).astype(float)
        self.out_length = lengths[order]
        self.out_heading = np.concatenate([roadmap.edge_heading, query.extra_heading]).astype(float)[order]
        is_extra = order >= base
        self.out_store = is_extra.astype(np.int64)
        local = np.where(is_extra, order - base, order)
        first = np.where(is_extra, query.extra_steps.offsets[np.minimum(local, len(query.extra_length))],
                         roadmap.steps.offsets[np.minimum(local, base)])
        last = np.where(is_extra, query.extra_steps.offsets[np.minimum(local + 1, len(query.extra_length))],
                        roadmap.steps.offsets[np.minimum(local + 1, base)])
        self.out_first, self.out_last = first.astype(np.int64), last.astype(np.int64)
        self.stores = tuple(np.ascontiguousarray(array, float) for store in (roadmap.steps, query.extra_steps)
                            for array in (store.G, store.R, store.M))
        self.sweep_information = np.ascontiguousarray(query.sweep_information(np.arange(count)), float)
        noise = roadmap.world.noise
        self.noise = np.array([noise.down_floor ** 2, noise.cross_floor ** 2, noise.turn_floor ** 2,
                               noise.turn_per_sqrt_radian ** 2])
        self.turn_step = float(roadmap.params.turn_step)
        self.edge_count = base + len(query.extra_length)
        self._edge_source, self._edge_target, self._edge_length = sources, targets, lengths
        self.goal = query.goal
        self.to_goal = distance_to_goal(count, sources, targets, lengths, query.goal)
        self._floor: Optional[np.ndarray] = None

    @property
    def floor_peak(self) -> np.ndarray:
        """Per out-slot: the largest tr Σxy [m²] of the edge's drive from Σ = 0 (a lower bound from any belief)."""
        if self._floor is None:
            self._floor = np.asarray(kernel().floor_peaks(self.out_first, self.out_last, self.out_store,
                                                          *self.stores), float)
        return self._floor

    def distance_to_goal(self, usable: np.ndarray) -> np.ndarray:
        """:func:`distance_to_goal` over the usable out-slots only [m]. Shape (N,)."""
        edges = self.out_edge[usable]
        return distance_to_goal(len(self.out_start) - 1, self._edge_source[edges], self._edge_target[edges],
                                self._edge_length[edges], self.goal)


def distance_to_goal(count: int, sources: np.ndarray, targets: np.ndarray, lengths: np.ndarray,
                     goal: int) -> np.ndarray:
    """Shortest distance [m] from every node to ``goal`` along directed edges (inf: none). Shape (count,).

    Parallel edges keep their shortest length (a sparse matrix would add them).
    """
    key = sources * count + targets
    order = np.lexsort((lengths, key))
    first = np.ones(len(order), bool)
    first[1:] = key[order][1:] != key[order][:-1]
    keep = order[first]
    # reversed graph: edge (s → t) becomes (t → s); zero lengths kept as tiny weights (a sparse zero vanishes)
    graph = csr_matrix((np.maximum(lengths[keep], 1e-300), (targets[keep], sources[keep])), shape=(count, count))
    return np.asarray(dijkstra(graph, directed=True, indices=goal), float)


def kernel():
    """The label loop (:mod:`brm_ros.planning.search._kernels.bounded_loop`), compiled on first use when numba is available."""
    from brm_ros.planning.search._kernels import bounded_loop
    return bounded_loop


def warm_up() -> None:
    """Compile the label loop (or load it from numba's cache) now, on a two-node graph.

    :func:`brm_ros.planning.search.dispatch.plan_query` calls this before a
    ``bounded`` search starts its clock, so that ``max_planning_time``
    measures searching, not a first run's compilation (~9 CPU-s on 2 cores).
    """
    global _warm
    if _warm:
        return
    module = kernel()
    steps = np.tile(np.eye(3), (1, 1, 1))
    slots = np.zeros(1, np.int64)
    module.floor_peaks(slots, np.ones(1, np.int64), slots, steps, steps, steps, steps, steps, steps)
    module.bounded_labels(module.BY_LENGTH, 1.0, 0, 1, np.eye(3) * 0.01, 0.0, np.array([0, 1, 1], np.int64),
                          slots, np.ones(1, np.int64), np.ones(1), np.zeros(1), slots, slots, np.ones(1, np.int64),
                          steps, steps, steps, steps, steps, steps, np.zeros((2, 3, 3)), np.zeros(4), 0.4,
                          np.array([1.0, 0.0]), 1, 0.0, ROUND_OFF, 0.0, 10, 0)
    _warm = True


_warm = False


def _run(graph: SearchGraph, query: Query, start_covariance: np.ndarray, mode: int, bound: float,
         dominance_ratio: float, label_budget: int, usable: Optional[np.ndarray] = None,
         cost_tolerance: float = 0.0, beam: int = 0):
    """One kernel run; ``usable`` (per out-slot, bool): the slots the walk may take (default all);
    ``beam``: live labels kept per arrival state (0: all, the exact search)."""
    module = kernel()
    out_start = graph.out_start
    if usable is not None and not usable.all():
        out_start, slots = _restrict(graph, usable)
    else:
        slots = slice(None)
    estimate = graph.to_goal if usable is None else graph.distance_to_goal(usable)
    if mode != module.BY_LENGTH:                                # inf still marks the nodes with no way on
        estimate = np.where(np.isfinite(estimate), 0.0, np.inf)
    return module.bounded_labels(
        mode, float(bound), int(query.start), int(query.goal), np.ascontiguousarray(start_covariance, float),
        float(query.start_pose[2]), out_start, graph.out_edge[slots], graph.out_target[slots],
        graph.out_length[slots], graph.out_heading[slots], graph.out_store[slots], graph.out_first[slots],
        graph.out_last[slots], *graph.stores, graph.sweep_information, graph.noise, graph.turn_step,
        np.ascontiguousarray(estimate, float), int(graph.edge_count), float(dominance_ratio), ROUND_OFF,
        float(cost_tolerance), int(label_budget), int(beam))


def _restrict(graph: SearchGraph, usable: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The CSR of the usable slots only: (out_start (N + 1,), the kept slot indices)."""
    kept = np.flatnonzero(usable)
    # usable slots before each node's first slot (nodes without slots included: reduceat would misread them)
    before = np.concatenate([[0], np.cumsum(usable.astype(np.int64))])
    return before[graph.out_start].astype(np.int64), kept


def _walk(result) -> tuple[tuple, tuple]:
    _, goal_label, _, _, _, label_node, label_edge, label_parent = result[:8]
    nodes, edges = [], []
    label = int(goal_label)
    while label >= 0:
        nodes.append(int(label_node[label]))
        if label_edge[label] >= 0:
            edges.append(int(label_edge[label]))
        label = int(label_parent[label])
    return tuple(reversed(nodes)), tuple(reversed(edges))


def least_achievable_sigma(query: Query, start_covariance, *, label_budget: int = DEFAULT_LABEL_BUDGET,
                           graph: Optional[SearchGraph] = None) -> Optional[float]:
    """The least S for which a walk to the goal keeps σ ≤ S at every step [m]; None if the goal is unreachable.

    The bounded loop ordered by the largest tr Σxy so far (a bottleneck
    search with the same PSD pruning); its first goal label has the least
    largest σ of all walks.

    Raises
    ------
    PlanningError
        TIMEOUT when the label budget runs out first.
    """
    graph = graph or SearchGraph(query)
    module = kernel()
    result = _run(graph, query, np.asarray(start_covariance, float), module.BY_PEAK, np.inf, 0.0, label_budget)
    if result[0] == module.OUT_OF_LABELS:
        raise PlanningError("TIMEOUT", f"bounded: label budget {label_budget} reached before the least σ bound")
    if result[0] == module.EXHAUSTED:
        return None
    return float(np.sqrt(result[9][result[1]]))


def bounded_search(query: Query, start_covariance, max_position_sigma: float, *,
                   deadline: Optional[float] = None, label_budget: int = DEFAULT_LABEL_BUDGET,
                   dominance_ratio: float = 0.0,
                   candidate_walks: Optional[Callable[[], Sequence[Sequence[int]]]] = None) -> BoundedResult:
    """The shortest walk on which σ = √tr Σxy stays ≤ ``max_position_sigma`` after every EKF step.

    Parameters
    ----------
    query : Query
    start_covariance : array_like, shape (3, 3)
        Σ0 [m², m², rad²]; its own σ must keep the bound too.
    max_position_sigma : float
        S [m], > 0.
    deadline : float, optional
        ``time.perf_counter()`` value: a search that ends past it raises
        TIMEOUT (the compiled loop is not interrupted: ``label_budget`` bounds
        it; the deadline is checked when it returns).
    label_budget : int
        Labels stored before the search gives up (TIMEOUT).
    dominance_ratio : float
        ρ of the dominance test Σ' ⪯ (1 + ρ) Σ (0: exact; see the module docstring).
    candidate_walks : callable, optional
        Called only when the exact run reaches ``label_budget``: walks (query
        node ids, start to goal) of other searches, e.g. ``minmax``'s; the
        exact search on the sub-roadmap of their edges then competes with the
        beam runs for the returned walk.

    Returns
    -------
    BoundedResult

    Raises
    ------
    PlanningError
        INVALID_PARAMETER for a bad bound; NO_VALID_PATH when no walk keeps
        the bound (the search is complete), naming the least achievable
        bound; TIMEOUT at the label budget or past ``deadline``.
    """
    sigma = float(max_position_sigma)
    if not np.isfinite(sigma) or sigma <= 0:
        raise PlanningError("INVALID_PARAMETER", "bounded: max_position_sigma must be a finite number of metres > 0, "
                                                 f"got {max_position_sigma!r}")
    if not np.isfinite(dominance_ratio) or dominance_ratio < 0:
        raise PlanningError("INVALID_PARAMETER", "bounded: dominance_ratio must be a finite number >= 0, got "
                                                 f"{dominance_ratio!r}")
    start_covariance = np.asarray(start_covariance, float)
    start_sigma = float(np.sqrt(start_covariance[0, 0] + start_covariance[1, 1]))
    if start_sigma > sigma:
        raise PlanningError("NO_VALID_PATH", f"the start belief's σ {start_sigma:.4f} m already exceeds "
                                             f"max_position_sigma {sigma:g} m")
    graph = SearchGraph(query)
    module = kernel()
    bound = sigma * sigma
    usable = graph.floor_peak <= bound                     # edges some belief could still drive within the bound
    if not np.isfinite(graph.distance_to_goal(usable)[query.start]):
        raise PlanningError("NO_VALID_PATH", f"no path keeps the position σ <= {sigma:g} m at every step (even "
                                             "from a perfectly known pose at each edge's start); "
                                             + _least_hint(query, start_covariance, label_budget, graph, candidate_walks))
    result = _run(graph, query, start_covariance, module.BY_LENGTH, bound, dominance_ratio, label_budget,
                  usable)
    outcome, goal_label, labels, expansions, pruned = (int(v) for v in result[:5])
    if deadline is not None and time.perf_counter() > deadline:
        raise PlanningError("TIMEOUT", "planning took longer than max_planning_time")
    if outcome == module.EXHAUSTED:
        raise PlanningError("NO_VALID_PATH", f"no path keeps the position σ <= {sigma:g} m at every step; "
                                             + _least_hint(query, start_covariance, label_budget, graph, candidate_walks))
    if outcome == module.FOUND:
        nodes, edges = _walk(result)
        length = float(result[8][goal_label])
        return BoundedResult(nodes, edges, length, float(np.sqrt(result[9][goal_label])), labels, pruned,
                             expansions, True, length)
    # The exact run's budget is spent: what it proved is a lower bound on the length. Then walks that keep the
    # bound are looked for, returned as incomplete: the exact search on the sub-roadmap of the other searches'
    # paths (``candidate_walks``; a beam there if it runs out of labels too), and beam runs (at most
    # BEAM_WIDTHS labels per state) on the whole roadmap; the shortest walk found is returned.
    lower = float(result[12]) if dominance_ratio == 0 else 0.0
    found = []
    runs = []
    walks = candidate_walks() if candidate_walks is not None else []
    between = _slots_between(graph, walks) if walks else None
    if walks:
        on_walks = usable & between
        if on_walks.any():                          # exact there (it can run out of labels too), then a beam
            runs += [(0, label_budget, on_walks),
                     (max(BEAM_WIDTHS), max(BEAM_BUDGET_FACTOR * label_budget, graph.edge_count), on_walks)]
    runs += [(width, max(BEAM_BUDGET_FACTOR * label_budget, graph.edge_count), usable) for width in BEAM_WIDTHS]
    for width, budget, slots in runs:
        if found and width > BEAM_WIDTHS[0]:
            continue                                # the wider beams only where nothing was found yet
        run = _run(graph, query, start_covariance, module.BY_LENGTH, bound, 0.0, budget, slots, beam=width)
        labels, pruned, expansions = labels + int(run[2]), pruned + int(run[4]), expansions + int(run[3])
        if deadline is not None and time.perf_counter() > deadline:
            raise PlanningError("TIMEOUT", "planning took longer than max_planning_time")
        if int(run[0]) == module.FOUND:
            goal_label = int(run[1])
            found.append((float(run[8][goal_label]), float(np.sqrt(run[9][goal_label])), _walk(run)))
    if found:
        length, peak, (nodes, edges) = min(found, key=lambda item: item[0])
        # as long as the proven bound (to round-off in the sum of lengths): the shortest after all
        proven = length <= lower + LENGTH_ROUND_OFF * max(1.0, lower)
        return BoundedResult(nodes, edges, length, peak, labels, pruned, expansions, proven, min(lower, length))
    raise PlanningError("TIMEOUT", f"bounded: label budget {label_budget} reached before the goal under "
                                   f"max_position_sigma {sigma:g} m (no path that keeps it is shorter than "
                                   f"{lower:.2f} m), and neither the other searches' paths nor the beam searches "
                                   f"({', '.join(map(str, BEAM_WIDTHS))} labels per state) keep it: too many "
                                   "mutually non-dominated walks (a bound close to the least achievable one, or "
                                   "below it); raise search.label_budget or loosen the bound"
                                   + _walks_hint(graph, query, start_covariance, between, label_budget))


def _walks_hint(graph: SearchGraph, query: Query, start_covariance, between: Optional[np.ndarray],
                label_budget: int) -> str:
    """A bound some path on the sub-roadmap ``between`` (:func:`_slots_between` of other searches' walks; None:
    no walks) keeps, as a hint: the bottleneck search there with a beam (:data:`BEAM_WIDTHS`' widest; the exact
    one can explode like the length search, measured 40 s)."""
    if between is None:
        return ""
    module = kernel()
    result = _run(graph, query, np.asarray(start_covariance, float), module.BY_PEAK, np.inf, 0.0,
                  max(label_budget, graph.edge_count), between, beam=max(BEAM_WIDTHS))
    if int(result[0]) != module.FOUND:
        return ""
    return (f" (a path that keeps σ <= {np.sqrt(result[9][int(result[1])]):.4f} m exists, on the sub-roadmap of "
            "minmax's and brm's paths)")


def _slots_between(graph: SearchGraph, walks) -> np.ndarray:
    """Per out-slot, bool: the slot joins two nodes that follow each other on one of ``walks`` (node ids)."""
    count = len(graph.out_start) - 1
    pairs = {int(a) * count + int(b) for walk in walks for a, b in zip(walk[:-1], walk[1:])}
    sources = np.repeat(np.arange(count, dtype=np.int64), np.diff(graph.out_start))
    return np.isin(sources * count + graph.out_target, np.fromiter(pairs, np.int64, len(pairs)))


def _least_hint(query, start_covariance, label_budget, graph, candidate_walks=None) -> str:
    try:
        least = least_achievable_sigma(query, start_covariance, label_budget=label_budget, graph=graph)
    except PlanningError:
        walks = candidate_walks() if candidate_walks is not None else []
        return ("the least achievable bound was not found within the label budget"
                + _walks_hint(graph, query, start_covariance, _slots_between(graph, walks) if walks else None,
                              label_budget))
    if least is None:
        return "the goal is not reachable on the roadmap"
    return f"the least achievable bound is {least:.4f} m"


__all__ = ["BEAM_WIDTHS", "BoundedResult", "DEFAULT_LABEL_BUDGET", "ROUND_OFF", "SearchGraph", "bounded_search",
           "distance_to_goal", "kernel", "least_achievable_sigma"]
