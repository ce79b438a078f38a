"""Exact belief-space search on the roadmap: label-correcting best-first search with PSD dominance.

Why the paper's search is not exact
-----------------------------------
Alg. 2 keeps one covariance per node and replaces it when the trace drops.
Covariances are only partially ordered: a label with a larger trace can still
be the one that leads to the best goal covariance (it may be small in the
direction the next beacon does not observe), and forbidding a node twice on a
path excludes plans that must return to an information-rich area. This search
keeps, per node, every label (Σ, path length, hop count, parent) that no other
label dominates, and allows revisits.

Objective and constraints
-------------------------
A walk W from the start to the goal costs

    J(W) = uncertainty_weight · measure(Σ_goal) + length_weight · length(W)

(uncertainty_weight is 1 for ``method="exact"``; 0 with length_weight 1 gives
the shortest walk, used for the constrained ``shortest`` baseline). A walk is
feasible when every node after the start has measure(Σ) ≤ ``max_uncertainty``,
every edge is admissible from the belief at its start (the collision
probability bound, :mod:`brm_ros.planning.search.collision_risk`), and it has at most
``max_edges`` edges when that hop limit is given.

Monotonicity (the lemma everything rests on)
--------------------------------------------
Write Σa ⪯ Σb for "Σb − Σa is positive semi-definite". One EKF step is
f(Σ) = u(GΣGᵀ + R) with u(Σ̄) = (I + Σ̄M)⁻¹Σ̄ = (Σ̄⁻¹ + M)⁻¹.

* prediction: xᵀG(Σb − Σa)Gᵀx = (Gᵀx)ᵀ(Σb − Σa)(Gᵀx) ≥ 0, so Σa ⪯ Σb ⇒
  GΣaGᵀ + R ⪯ GΣbGᵀ + R;
* update: for 0 ≺ Σ̄a ⪯ Σ̄b, inversion reverses the order, Σ̄a⁻¹ ⪰ Σ̄b⁻¹, so
  Σ̄a⁻¹ + M ⪰ Σ̄b⁻¹ + M ≻ 0 and inverting again gives u(Σ̄a) ⪯ u(Σ̄b); singular
  Σ̄ follow by continuity of (I + Σ̄M)⁻¹Σ̄ (take Σ̄ + ηI, η → 0);
* a composition of monotone maps is monotone, so every edge map f_e (which
  the scattering transfer computes exactly) and every prefix F_t of an edge's
  steps is monotone;
* trace, determinant and largest eigenvalue are monotone on PSD matrices
  (Σa ⪯ Σb ⇒ λ_i(Σa) ≤ λ_i(Σb) for every i, Courant–Fischer), and so is any
  principal block (the ``position`` measures).

States: a node and the edge the robot arrived on
------------------------------------------------
What happens after a node depends on the heading the robot arrives with: the
turn onto the next edge (:mod:`brm_ros.planning.roadmap.turns`) is that of the pair
(arrival edge, next edge). So labels live on the states (node, arrival edge)
(the start: its own state with the requested heading), and only labels of the
same state are compared: two labels at one node that arrived along different
edges face different turns, and one of them being smaller says nothing about
their continuations. The turn is itself a sequence of EKF steps (G = I, R,
and the sweeps at the node), so the map "turn onto e, then drive e" is
monotone like any EKF step sequence, and the argument below holds per state.
(Keying by the arrival heading would merge collinear arrivals too; keying by
the edge is simpler and equally exact.)

Dominance is exact
------------------
Label a dominates label b at the same state when Σa ⪯ Σb, and (if the objective
weighs length) length_a ≤ length_b, and (if a hop limit is set) hops_a ≤ hops_b.
Then for every continuation W from that node: every node constraint holds for
a·W if it holds for b·W (the measure at each later node is no larger), every
edge of W admissible from b's beliefs is admissible from a's (admissibility is
monotone in the PSD order, see collision_risk), the hop limit holds, and J(a·W) ≤ J(b·W).
So dropping b loses nothing: by induction along an optimal walk, some kept
(or expanded) label at each of its nodes dominates the optimal walk's label
there, and at the goal the search finds an objective no larger than the
optimum; since it only ever finds feasible walks, it finds the optimum.

Lower bound pruning. Every arrival at the goal is Σ_goal = f_e(Σ) over one of
the goal's in-edges e from some Σ ⪰ 0 (the belief after the turn onto e), so by monotonicity measure(Σ_goal) ≥
h0 = min_e measure(f_e(0)); and the remaining path is at least the Euclidean
distance to the goal. So LB = uncertainty_weight·h0 + length_weight·(length +
distance to goal) never exceeds the cost of any completion, and a label with
LB ≥ the incumbent's cost cannot lead to a better plan. The incumbent starts as
the ``brm`` plan (when it is feasible) and improves whenever a label reaches
the goal with a lower cost. Labels are expanded best-first by (LB, measure),
many per vectorised call (one batched transfer application for all out-edges
of up to ``batch_size`` labels).

What the tolerance ε (``dominance_tolerance``) costs
-----------------------------------------------------
A new label b is dropped when a label stored earlier has Σa ⪯ Σb + εI (and
the length / hop conditions); a stored label is removed only when a new one
dominates it exactly (up to a relative 1e-12 round-off allowance τ), and labels
of the same batch drop each other only exactly. So every dropped label has a
kept one within εI (the ε-steps never chain). Then f(Σa) ⪯ f(Σb + εI): the
plan found is at least as good as the best walk evaluated with an extra εI of
covariance injected at each of its nodes. The loss is at most ε times the sum,
over the walk's nodes, of the gain of the measure through the rest of the
walk — about ε·(number of nodes)·3 for the trace where the filter does not
contract, and ≈ 3ε near beacons, where updates shrink perturbations. Returned
plans are always feasible (constraints are tested on the real labels); a
feasible plan whose constraint margin is below the perturbation may be
missed. ε = 0 is exact up to τ. In exchange ε bounds the work: on a cycle the
filter converges to the cycle's fixed point and a lap that improves no
direction by more than ε adds no label, and in a bounded set of covariances
only finitely many labels can be pairwise not ε-dominated, so the label sets
stay finite (the hop limit, ``label_budget`` and the planning time bound the
work in any case).

Bounded work. When ``label_budget`` labels have been created or the deadline
passes, the search stops and returns the best plan found so far with
``complete = False`` (it is then no better than proven, but never worse than
the ``brm`` incumbent).

Seeds. Besides the incumbent walk, the final label of every node of the
``brm`` search (one real walk from the start per node, admissible under the
same collision bound) is stored before the search starts. Seeds are expanded
like any label, so they change nothing about exactness; they dominate many
labels early.

Scale (measured, see ``benchmarks/bench_exact.py``). Covariances of walks
arriving from different directions are mostly incomparable, so the
non-dominated sets grow quickly with the graph: graphs of up to a few dozen
nodes complete in well under a second at ε = 1e-5; on the 2,000-node
benchmark map (objective: uncertainty only) no query completes within 20,000
labels, and the search is then an anytime improvement on ``brm``. A length
weight tightens the lower bound (A*-like), a hop limit or a coarser ε shrinks
the label sets.
"""
from __future__ import annotations

import heapq
import itertools
import time
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from brm_ros.core.star_product import apply_scattering
from brm_ros.planning.search.measures import Measure
from brm_ros.planning.search.propagation import admissible
from brm_ros.planning.roadmap.query import Query, turn_onto_edges

#: Relative round-off allowance τ of the "exact" dominance tests.
ROUND_OFF = 1e-12


@dataclass
class ExactResult:
    """Outcome of :func:`exact_search`.

    Attributes
    ----------
    nodes : tuple of int or None
        Best walk found (query node ids, revisits allowed), None if none.
    objective : float
        Its cost J (inf if none).
    complete : bool
        True when the search ran to the end (the walk is optimal).
    stop_reason : str
        "" when complete, else ``LABEL_BUDGET`` or ``TIMEOUT``.
    labels_created, labels_pruned, expansions : int
        Labels stored, labels dropped (dominated, over a bound, removed, or cut
        by the lower bound), labels expanded.
    from_incumbent : bool
        The walk is the initial incumbent (no better one was found).
    """

    nodes: Optional[tuple]
    objective: float
    complete: bool
    stop_reason: str
    labels_created: int
    labels_pruned: int
    expansions: int
    from_incumbent: bool


def _psd(D: np.ndarray, tolerance: np.ndarray) -> np.ndarray:
    """D + tolerance·I is positive semi-definite, for a batch of symmetric 3 × 3 matrices.

    All seven principal minors non-negative (the criterion for semi-definiteness).
    """
    t = tolerance
    a, b, c = D[:, 0, 0] + t, D[:, 1, 1] + t, D[:, 2, 2] + t
    d, e, f = D[:, 0, 1], D[:, 0, 2], D[:, 1, 2]
    ok = (a >= 0) & (b >= 0) & (c >= 0)
    ab, ac, bc = a * b - d * d, a * c - e * e, b * c - f * f
    ok &= (ab >= 0) & (ac >= 0) & (bc >= 0)
    det = a * bc - d * (d * c - e * f) + e * (d * f - b * e)
    return ok & (det >= 0)


class _Labels:
    """Growable label store (structure of arrays)."""

    def __init__(self, capacity: int = 4096) -> None:
        self.size = 0
        self.seed_paths: dict[int, tuple] = {}
        self.cov = np.empty((capacity, 3, 3))
        self.node = np.empty(capacity, np.int64)
        self.length = np.empty(capacity)
        self.hops = np.empty(capacity, np.int64)
        self.parent = np.empty(capacity, np.int64)
        self.value = np.empty(capacity)
        self.trace = np.empty(capacity)
        self.diag = np.empty((capacity, 3))
        self.alive = np.empty(capacity, bool)
        self.edge = np.empty(capacity, np.int64)        # arrival edge (-1: the start)
        self.heading = np.empty(capacity)               # arrival heading

    def add(self, cov, node, length, hops, parent, value, edge, heading) -> np.ndarray:
        count = len(node)
        need = self.size + count
        if need > len(self.node):
            capacity = max(need, 2 * len(self.node))
            for name in ("cov", "node", "length", "hops", "parent", "value", "trace", "diag", "alive", "edge",
                         "heading"):
                old = getattr(self, name)
                new = np.empty((capacity,) + old.shape[1:], old.dtype)
                new[:self.size] = old[:self.size]
                setattr(self, name, new)
        ids = np.arange(self.size, need)
        self.cov[ids] = cov
        self.node[ids] = node
        self.length[ids] = length
        self.hops[ids] = hops
        self.parent[ids] = parent
        self.value[ids] = value
        self.trace[ids] = np.trace(cov, axis1=1, axis2=2)
        self.diag[ids] = np.einsum("nii->ni", cov)
        self.alive[ids] = True
        self.edge[ids] = edge
        self.heading[ids] = heading
        self.size = need
        return ids

    def walk(self, label: int) -> tuple:
        nodes = []
        while label >= 0:
            if label in self.seed_paths:                 # a seed carries its whole walk
                return tuple(self.seed_paths[label]) + tuple(reversed(nodes))
            nodes.append(int(self.node[label]))
            label = int(self.parent[label])
        return tuple(reversed(nodes))


def _group_pairs(groups: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All pairs (i, j), i < j, of positions with equal group value."""
    n = len(groups)
    if n < 2:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    order = np.argsort(groups, kind="stable")
    sorted_groups = groups[order]
    _, start, size = np.unique(sorted_groups, return_index=True, return_counts=True)
    if size.max() < 2:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    size_each = np.repeat(size, size)
    start_each = np.repeat(start, size)
    i_pos = np.repeat(np.arange(n), size_each)
    within = np.arange(int(size_each.sum())) - np.repeat(np.cumsum(size_each) - size_each, size_each)
    j_pos = np.repeat(start_each, size_each) + within
    i, j = order[i_pos], order[j_pos]
    keep = i < j
    return i[keep], j[keep]


def _hops_to_goal(query: Query) -> np.ndarray:
    """Fewest edges from every query node to the goal (inf when unreachable)."""
    roadmap = query.roadmap
    source = np.concatenate([roadmap.edge_source, query.extra_source])
    target = np.concatenate([roadmap.edge_target, query.extra_target])
    n = query.node_count
    reverse = csr_matrix((np.ones(len(source)), (target, source)), shape=(n, n))
    return dijkstra(reverse, directed=True, indices=query.goal, unweighted=True)


def exact_search(query: Query, start_covariance: np.ndarray, measure: Measure, *,
                 uncertainty_weight: float = 1.0, length_weight: float = 0.0,
                 max_uncertainty: Optional[float] = None, dominance_tolerance: float = 1e-5,
                 label_budget: int = 20_000, max_edges: Optional[int] = None,
                 deadline: Optional[float] = None, risk=None, incumbent: Optional[Sequence[int]] = None,
                 seeds: Optional[dict] = None, batch_size: int = 128) -> ExactResult:
    """Label-correcting best-first search, exact on the roadmap for monotone measures.

    Parameters
    ----------
    query : Query
    start_covariance : ndarray, shape (3, 3)
    measure : callable
        A monotone uncertainty measure (:func:`make_measure`).
    uncertainty_weight, length_weight : float
        J = uncertainty_weight · measure(Σ_goal) + length_weight · length (both ≥ 0).
    max_uncertainty : float, optional
        Hard bound on the measure at every node after the start.
    dominance_tolerance : float
        ε of the dominance test Σa ⪯ Σb + εI (m², rad²); see the module docstring.
    label_budget : int
        Stop (incomplete) after this many labels were created.
    max_edges : int, optional
        Hop limit: only walks of at most this many edges.
    deadline : float, optional
        ``time.perf_counter()`` value after which the search stops (incomplete).
    risk : QueryRisk, optional
        Edge admissibility (collision probability bound).
    incumbent : sequence of int, optional
        A start-to-goal walk (e.g. the ``brm`` plan) used as the initial best
        plan when it is feasible.
    seeds : dict, optional
        Labels of another search to start from (``labels_out`` of
        :func:`label_search`: ``{"path": {node: walk}, "covariance": (N, 3, 3)}``).
        They must be real walks from the start whose edges are admissible; they
        are stored and expanded like any label, so they only speed up pruning.
        Ignored with ``max_uncertainty`` (their prefixes are not checked).
    batch_size : int
        Labels expanded per vectorised step.

    Returns
    -------
    ExactResult
    """
    search = ExactSearch(query, start_covariance, measure, uncertainty_weight=uncertainty_weight,
                         length_weight=length_weight, max_uncertainty=max_uncertainty,
                         dominance_tolerance=dominance_tolerance, max_edges=max_edges, risk=risk,
                         batch_size=batch_size)
    if incumbent is not None:
        search.seed_incumbent(np.asarray(incumbent, np.int64))
    if seeds is not None and max_uncertainty is None:
        search.seed_labels(seeds)
    return search.run(label_budget, deadline)


class ExactSearch:
    """One exact search on one query: the label store, the queue, the incumbent (see :func:`exact_search`)."""

    def __init__(self, query: Query, start_covariance: np.ndarray, measure: Measure, *,
                 uncertainty_weight: float = 1.0, length_weight: float = 0.0,
                 max_uncertainty: Optional[float] = None, dominance_tolerance: float = 1e-5,
                 max_edges: Optional[int] = None, risk=None, batch_size: int = 128) -> None:
        if uncertainty_weight < 0 or length_weight < 0 or not (uncertainty_weight > 0 or length_weight > 0):
            raise ValueError("exact search: weights must be >= 0 and not both 0")
        if dominance_tolerance < 0 or not np.isfinite(dominance_tolerance):
            raise ValueError(f"dominance_tolerance: must be a finite number >= 0, got {dominance_tolerance!r}")
        if max_edges is not None and int(max_edges) < 1:
            raise ValueError(f"max_edges: must be >= 1, got {max_edges!r}")
        self.query, self.measure = query, measure
        self.uncertainty_weight, self.length_weight = uncertainty_weight, length_weight
        self.tolerance, self.max_edges, self.risk, self.batch_size = dominance_tolerance, max_edges, risk, batch_size
        roadmap = query.roadmap
        self.edge_length = np.concatenate([roadmap.edge_length, query.extra_length])
        self.positions = np.vstack([roadmap.nodes.reshape(-1, 2), query.start_pose[None, :2], query.goal_xy[None]])
        self.to_goal = np.linalg.norm(self.positions - query.goal_xy, axis=1)
        self.hop_bound = _hops_to_goal(query) if max_edges is not None else None
        self.risk_active = risk is not None and risk.active
        self.compare_cov = uncertainty_weight > 0 or self.risk_active or max_uncertainty is not None
        self.compare_length = length_weight > 0
        self.compare_hops = max_edges is not None
        self.upper = np.inf if max_uncertainty is None else float(max_uncertainty)
        # h0: the best possible arrival at the goal, from a perfectly known belief.
        goal_in = roadmap.edge_count + np.flatnonzero(query.extra_target == query.goal)
        if uncertainty_weight > 0 and goal_in.size:
            self.h0 = float(np.min(measure(apply_scattering(query.transfers(goal_in), np.zeros((goal_in.size, 3, 3)),
                                                            validate=False))))
        else:
            self.h0 = 0.0
        self.labels = _Labels()
        self.at: dict[int, list[int]] = {}       # stored labels per state: arrival edge (-1: the start)
        self.heap: list = []
        self.best = {"J": np.inf, "nodes": None, "incumbent": False}
        self.created = self.pruned = self.expansions = 0
        self.start_cov = np.asarray(start_covariance, float)[None]
        self.insert(np.array([-1]), np.array([query.start]), self.start_cov, np.zeros(1), np.zeros(1, np.int64),
                    measure(self.start_cov), np.array([-1]))

    # ----------------------------------------------------------------- dominance and storage
    def bound(self, lengths: np.ndarray, nodes: np.ndarray) -> np.ndarray:
        """Lower bound on the cost of any completion of labels at ``nodes`` (module docstring)."""
        return self.uncertainty_weight * self.h0 + self.length_weight * (lengths + self.to_goal[nodes])

    def _dominated(self, cov_new, len_new, hops_new, cov_old, len_old, hops_old, tolerance) -> np.ndarray:
        """Old labels dominate the new ones (pairwise, same shapes)."""
        mask = np.ones(len(len_new), bool)
        if self.compare_length:
            mask &= len_old <= len_new + 1e-9
        if self.compare_hops:
            mask &= hops_old <= hops_new
        if self.compare_cov and mask.any():
            index = np.flatnonzero(mask)
            new, old = cov_new[index], cov_old[index]
            scale = np.maximum(np.trace(new, axis1=1, axis2=2), np.trace(old, axis1=1, axis2=2))
            mask[index] = _psd(new - old, tolerance + ROUND_OFF * scale)
        return mask

    def _dominated_by_stored(self, owner, stored, cov, length, hops, tolerance) -> np.ndarray:
        """Stored labels ``stored`` dominate the new labels ``owner`` (pairwise)? Diagonal pre-test first."""
        labels = self.labels
        mask = np.ones(len(owner), bool)
        if self.compare_length:
            mask &= labels.length[stored] <= length[owner] + 1e-9
        if self.compare_hops:
            mask &= labels.hops[stored] <= hops[owner]
        if self.compare_cov:
            slack = tolerance + 1e-9 * (1.0 + labels.trace[stored])
            diag_new = np.einsum("nii->ni", cov)
            mask &= np.all(labels.diag[stored] <= diag_new[owner] + slack[:, None], axis=1)
        index = np.flatnonzero(mask)
        if index.size and self.compare_cov:
            mask[index] = self._dominated(cov[owner[index]], length[owner[index]], hops[owner[index]],
                                          labels.cov[stored[index]], labels.length[stored[index]],
                                          labels.hops[stored[index]], tolerance)
        return mask

    def insert(self, parent, node, cov, length, hops, value, edge) -> np.ndarray:
        """Dominance filtering against stored labels of the same state and within the batch; store and queue survivors."""
        labels, at = self.labels, self.at
        count = len(node)
        if count == 0:
            return np.empty(0, np.int64)
        lists = [at.get(e, []) for e in edge.tolist()]
        sizes = [len(entry) for entry in lists]
        total = sum(sizes)
        drop = np.zeros(count, bool)
        if total:
            stored = np.fromiter(itertools.chain.from_iterable(lists), np.int64, total)
            owner = np.repeat(np.arange(count), sizes)
            hit = self._dominated_by_stored(owner, stored, cov, length, hops, self.tolerance)
            drop[owner[hit]] = True
        # Within the batch: exact dominance, the lower index wins ties.
        alive = np.flatnonzero(~drop)
        i, j = _group_pairs(edge[alive])
        if i.size:
            i, j = alive[i], alive[j]
            i_over_j = self._dominated(cov[j], length[j], hops[j], cov[i], length[i], hops[i], 0.0)
            j_over_i = self._dominated(cov[i], length[i], hops[i], cov[j], length[j], hops[j], 0.0)
            drop[j[i_over_j]] = True
            drop[i[j_over_i & ~i_over_j]] = True
        keep = np.flatnonzero(~drop)
        self.pruned += count - keep.size
        if keep.size == 0:
            return keep
        if total:
            self._remove_dominated(owner, stored, drop, cov, length, hops)
        heading = np.where(edge[keep] >= 0, self.query.headings(np.maximum(edge[keep], 0)), self.query.start_pose[2])
        ids = labels.add(cov[keep], node[keep], length[keep], hops[keep], parent[keep], value[keep], edge[keep],
                         heading)
        self.created += ids.size
        keys = self.bound(length[keep], node[keep])
        for label, key, v, e in zip(ids.tolist(), keys.tolist(), value[keep].tolist(), edge[keep].tolist()):
            at.setdefault(e, []).append(label)
            heapq.heappush(self.heap, (key, v, label))
        return ids

    def _remove_dominated(self, owner, stored, drop, cov, length, hops) -> None:
        """Stored labels exactly dominated by a survivor of this batch are removed."""
        labels = self.labels
        survivor = ~drop[owner]
        if not survivor.any():
            return
        s_owner, s_stored = owner[survivor], stored[survivor]
        if self.compare_cov:                      # necessary: diagonal of the survivor below the stored one's
            slack = 1e-9 * (1.0 + labels.trace[s_stored])
            near = np.all(np.einsum("nii->ni", cov)[s_owner] <= labels.diag[s_stored] + slack[:, None], axis=1)
            s_owner, s_stored = s_owner[near], s_stored[near]
        gone = self._dominated(labels.cov[s_stored], labels.length[s_stored], labels.hops[s_stored],
                               cov[s_owner], length[s_owner], hops[s_owner], 0.0)
        removed = np.unique(s_stored[gone])
        if removed.size:
            labels.alive[removed] = False
            self.pruned += removed.size
            for e in np.unique(labels.edge[removed]).tolist():
                self.at[e] = [label for label in self.at[e] if labels.alive[label]]

    def _arrive(self, parent, length, value) -> None:
        """Goal candidates: keep the best as the incumbent."""
        if parent.size == 0:
            return
        cost = self.uncertainty_weight * value + self.length_weight * length
        i = int(np.argmin(cost))
        if cost[i] < self.best["J"]:
            self.best.update(J=float(cost[i]), nodes=self.labels.walk(int(parent[i])) + (self.query.goal,),
                             incumbent=False)

    # ----------------------------------------------------------------- the search
    def _next_batch(self) -> list:
        """Up to ``batch_size`` live labels whose bound beats the incumbent, best first."""
        heap, best, labels = self.heap, self.best, self.labels
        batch = []
        while heap and len(batch) < self.batch_size:
            key, _, label = heap[0]
            if key >= best["J"]:
                break
            heapq.heappop(heap)
            if labels.alive[label]:
                batch.append(label)
        if not batch and heap and heap[0][0] >= best["J"]:
            self.pruned += sum(1 for entry in heap if labels.alive[entry[2]])
            heap.clear()
        return batch

    def _expand(self, batch: list) -> None:
        """Turn onto and drive every out-edge of each label of the batch; store the survivors."""
        query, labels = self.query, self.labels
        ids = np.array(batch, np.int64)
        pairs = [query.out_edges(n) for n in labels.node[ids].tolist()]
        counts = [len(e) for e, _ in pairs]
        if sum(counts) == 0:
            return
        edge_ids = np.concatenate([e for e, _ in pairs]).astype(np.int64)
        targets = np.concatenate([t for _, t in pairs]).astype(np.int64)
        parent = np.repeat(ids, counts)
        hops = labels.hops[parent] + 1
        if self.hop_bound is not None:
            keep = hops + self.hop_bound[targets] <= self.max_edges
            edge_ids, targets, parent, hops = edge_ids[keep], targets[keep], parent[keep], hops[keep]
        if edge_ids.size == 0:
            return
        turned = turn_onto_edges(query, edge_ids, labels.node[parent], labels.cov[parent], labels.heading[parent])
        if self.risk_active:
            keep = admissible(query, self.risk, edge_ids, labels.node[parent], labels.cov[parent],
                              labels.heading[parent], turned)
            edge_ids, targets, parent, hops, turned = (edge_ids[keep], targets[keep], parent[keep], hops[keep],
                                                       turned[keep])
            if edge_ids.size == 0:
                return
        cov = apply_scattering(query.transfers(edge_ids), turned, validate=False)
        value = self.measure(cov)
        length = labels.length[parent] + self.edge_length[edge_ids]
        ok = value <= self.upper
        self.pruned += int(np.count_nonzero(~ok))
        at_goal = ok & (targets == query.goal)
        self._arrive(parent[at_goal], length[at_goal], value[at_goal])
        rest_index = np.flatnonzero(ok & (targets != query.goal))
        cut = self.bound(length[rest_index], targets[rest_index]) >= self.best["J"]
        self.pruned += int(np.count_nonzero(cut))
        rest_index = rest_index[~cut]
        if rest_index.size:
            rank = rest_index[np.lexsort((value[rest_index], targets[rest_index]))]
            self.insert(parent[rank], targets[rank], cov[rank], length[rank], hops[rank], value[rank],
                        edge_ids[rank])

    def run(self, label_budget: int = 20_000, deadline: Optional[float] = None) -> ExactResult:
        """Expand best-first until the queue is empty (complete) or the budget or deadline is reached."""
        complete, reason = True, ""
        while self.heap:
            if deadline is not None and time.perf_counter() > deadline:
                complete, reason = False, "TIMEOUT"
                break
            if self.created >= label_budget:
                complete, reason = False, "LABEL_BUDGET"
                break
            batch = self._next_batch()
            if batch:
                self.expansions += len(batch)
                self._expand(batch)
        best = self.best
        return ExactResult(best["nodes"], best["J"], complete, reason, self.created, self.pruned, self.expansions,
                           bool(best["incumbent"]))

    # ----------------------------------------------------------------- seeds
    def seed_labels(self, seeds: dict) -> None:
        """Store another search's final labels (one walk per node) as initial labels."""
        _seed_labels(seeds, self.query.start, self.query.goal, self.measure, self.positions, self.max_edges,
                     self.hop_bound, self.labels, self.insert)

    def seed_incumbent(self, walk: np.ndarray) -> None:
        """Make a feasible walk the incumbent and store its labels (they prune early)."""
        _seed(self.query, self.labels, walk, self.start_cov[0], self.measure, self.edge_length, self.upper,
              self.risk, self.max_edges, self.uncertainty_weight, self.length_weight, self.insert, self.best)


def _seed_labels(seeds, start, goal, measure, positions, max_edges, hop_bound, labels, insert) -> None:
    """Store another search's final labels (one walk per node) as initial labels."""
    paths = seeds["path"]
    nodes = [n for n, walk in paths.items() if n not in (start, goal) and len(walk) >= 2]
    if not nodes:
        return
    walks = [paths[n] for n in nodes]
    # Edge length is the distance between its end nodes: sum the legs of all walks at once.
    flat = np.fromiter(itertools.chain.from_iterable(walks), np.int64)
    sizes = np.array([len(w) for w in walks])
    legs = np.linalg.norm(np.diff(positions[flat], axis=0), axis=1)
    ends = np.cumsum(sizes) - 1
    total = np.concatenate([[0.0], np.cumsum(legs)])
    lengths = total[ends] - total[ends - sizes + 1]
    hops = np.array([len(w) - 1 for w in walks], np.int64)
    nodes = np.array(nodes, np.int64)
    keep = np.ones(len(nodes), bool)
    if max_edges is not None:
        keep &= hops + hop_bound[nodes] <= max_edges
    index = np.flatnonzero(keep)
    if index.size == 0:
        return
    cov = np.asarray(seeds["covariance"])[nodes[index]]
    first = labels.size
    ids = insert(np.full(index.size, -1), nodes[index], cov, lengths[index], hops[index], measure(cov),
                 np.asarray(seeds["edge"])[nodes[index]])
    # insert() keeps the survivors in order: map them back to their walks.
    survivors = labels.node[first:labels.size]
    walk_of = {int(n): walks[i] for i, n in zip(index.tolist(), nodes[index].tolist())}
    for label, node in zip(ids.tolist(), survivors.tolist()):
        labels.seed_paths[label] = tuple(int(v) for v in walk_of[node])


def _seed(query, labels, walk, start_cov, measure, edge_length, upper, risk, max_edges,
          uncertainty_weight, length_weight, insert, best) -> None:
    """Make a feasible initial walk the incumbent and store its labels (they prune early)."""
    if len(walk) < 2 or walk[0] != query.start or walk[-1] != query.goal:
        return
    if max_edges is not None and len(walk) - 1 > max_edges:
        return
    edges = []
    for a, b in zip(walk[:-1], walk[1:]):
        ids, targets = query.out_edges(int(a))
        hit = np.flatnonzero(targets == b)
        if hit.size == 0:
            return
        edges.append(int(ids[hit[0]]))
    covariance, heading, length, chain = start_cov, float(query.start_pose[2]), 0.0, []
    for source, edge, node in zip(walk[:-1], edges, walk[1:]):
        edge_id = np.array([edge])
        turned = turn_onto_edges(query, edge_id, np.array([source]), covariance[None], np.array([heading]))
        if risk is not None and risk.active and not admissible(query, risk, edge_id, np.array([source]),
                                                                covariance[None], np.array([heading]), turned)[0]:
            return
        covariance = apply_scattering(query.transfers(edge_id), turned, validate=False)[0]
        heading = float(query.headings(edge_id)[0])
        value = float(measure(covariance[None])[0])
        if value > upper:
            return
        length += edge_length[edge]
        chain.append((int(node), edge, covariance, length, value))
    cost = uncertainty_weight * chain[-1][4] + length_weight * chain[-1][3]
    if cost < best["J"]:
        best.update(J=float(cost), nodes=tuple(int(n) for n in walk), incumbent=True)
    parent = 0                                   # the start label
    for hops, (node, edge, covariance, length, value) in enumerate(chain[:-1], start=1):
        ids = insert(np.array([parent]), np.array([node]), covariance[None], np.array([length]),
                     np.array([hops]), np.array([value]), np.array([edge]))
        if ids.size == 0:                        # dominated: the rest of the chain is covered by others
            break
        parent = int(ids[0])


__all__ = ["ExactResult", "ExactSearch", "exact_search"]
